"""The one lock in front of every parallel numba kernel of the kernel.

numba's default threading layer (workqueue, the one available when neither
TBB nor OpenMP is installed) aborts the process when two threads enter
parallel regions at once. Every ``parallel=True`` kernel is therefore
entered through :data:`lock` with a non-blocking acquire; a thread that
finds it taken runs the serial kernel instead, so concurrent requests never
wait on each other and never run two parallel regions together.
"""

from __future__ import annotations

import threading

lock = threading.Lock()
