"""Tasks that fail on purpose, for the tests of both backends (only with ``KNOTWORK_TEST_TASKS=1``).

They crash, hang, allocate or raise the way OpenCascade on a hostile file
would, so the tests can watch the pool, the job runners and the routes cope.
:data:`CELERY_TEST_TASKS` exist only on Celery workers: the hard time-limit
test needs a task that ignores Celery's soft limit, which the embedded pool
does not have.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from service.progress import CONVERSION_PHASES
from service.storage import Storage

from .functions import Progress, Task


def crash(storage: Storage, progress: Progress, signal_number: int = int(signal.SIGSEGV)) -> dict[str, Any]:
    """Kill the worker process running it (as a C++ crash in OpenCascade would)."""
    progress(0.1, "about to crash")
    os.kill(os.getpid(), signal_number)
    time.sleep(10)
    return {}


def sleep(storage: Storage, progress: Progress, seconds: float = 1.0, steps: int = 10) -> dict[str, Any]:
    """Sleep ``seconds`` in ``steps``, reporting progress after each (a hang when past the time limit)."""
    for i in range(steps):
        time.sleep(seconds / steps)
        progress((i + 1) / steps, f"step {i + 1} of {steps}")
    return {"slept": seconds}


def allocate(storage: Storage, progress: Progress, mib: int = 1024) -> dict[str, Any]:
    """Touch ``mib`` MiB (over the memory limit it raises MemoryError in the worker)."""
    block = np.ones(mib * 1024 * 1024 // 8)
    return {"sum": float(block[:10].sum())}


def fail(storage: Storage, progress: Progress) -> dict[str, Any]:
    """Raise an unexpected exception (a bug inside a task)."""
    raise RuntimeError("a bug inside a task")


def echo(storage: Storage, progress: Progress, value: Any = None) -> dict[str, Any]:
    """Return ``value`` and the worker's pid."""
    progress(1.0, "echoed")
    return {"value": value, "pid": os.getpid()}


def hang(storage: Storage, progress: Progress, seconds: float = 60.0) -> dict[str, Any]:
    """Sleep ``seconds`` ignoring Celery's soft time limit, as C++ code that never returns to Python would."""
    from billiard.exceptions import SoftTimeLimitExceeded

    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            time.sleep(0.05)
        except SoftTimeLimitExceeded:
            progress(0.5, "ignoring the soft time limit")
    return {"slept": seconds}


def phases(storage: Storage, progress: Progress, steps: int = 3, pause: float = 0.05) -> dict[str, Any]:
    """Go through a conversion's phases (read, mesh, write) in ``steps`` reports each, as a conversion reports.

    After the write phase began, one late report of the read phase with a smaller fraction arrives (as
    from a slow reader): the job's progress and phase must not go back for it.
    """
    count = len(CONVERSION_PHASES) * steps
    for index in range(count):
        phase = CONVERSION_PHASES[index // steps]
        progress((index + 1) / count, f"{phase} step {index % steps + 1} of {steps}", phase)
        if index == 2 * steps:
            progress(0.1, "a late report", CONVERSION_PHASES[0])
        time.sleep(pause)
    return {"phases": list(CONVERSION_PHASES)}


TEST_TASKS: Mapping[str, Task] = {
    "test_phases": phases,
    "test_crash": crash,
    "test_sleep": sleep,
    "test_allocate": allocate,
    "test_fail": fail,
    "test_echo": echo,
}

#: Test tasks only the Celery workers have (see the module docstring).
CELERY_TEST_TASKS: Mapping[str, Task] = {"test_hang": hang}
