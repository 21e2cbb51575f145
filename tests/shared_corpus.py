"""Where the shared corpus of third-party CAD files is (read-only, never copied into the repository).

``KNOTWORK_CORPUS`` when set, else ``../shared/corpus`` beside the repository (the workplace's layout).
Tests that need it skip with this path in the reason when it is absent.
"""

from __future__ import annotations

import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CORPUS = Path(os.environ["KNOTWORK_CORPUS"]) if os.environ.get("KNOTWORK_CORPUS") else REPO.parent / "shared" / "corpus"
