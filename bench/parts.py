"""Generated parts for the benchmarks (and tests): real-sized B-reps made with build123d.

``fillet_plate`` is the part of issues 13 and 14: a 200 x 200 x 5 mm box with a
20 x 20 grid of 3 mm-radius through holes on a 10 mm pitch, every circular
edge filleted 0.5 mm: 1,206 faces (6 planes, 400 cylinders, 800 tori), about
4 MB of STEP. Building it takes OpenCascade 20-30 s, so :func:`cached_step`
writes it once into a cache directory and reuses the file.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

#: Faces of :func:`fillet_plate` (6 + 400 cylinders + 800 fillets).
PLATE_FACES = 1206


def fillet_plate(side: float = 200.0, holes: int = 20) -> Any:
    """The plate as a build123d ``Part``: a ``side`` x ``side`` x 5 box with a ``holes`` x ``holes`` grid of
    3 mm-radius holes 10 mm apart, their circular edges filleted 0.5 mm (the defaults: issue 13's 1,206 faces)."""
    import build123d as bd

    with bd.BuildPart() as plate:
        bd.Box(side, side, 5)
        with bd.GridLocations(10, 10, holes, holes):
            bd.Hole(3)
        bd.fillet(plate.edges().filter_by(bd.GeomType.CIRCLE), 0.5)
    return plate.part


def cache_dir() -> Path:
    """``$KNOTWORK_BENCH_CACHE``, else ``$XDG_CACHE_HOME/knotwork`` (``~/.cache/knotwork``)."""
    explicit = os.environ.get("KNOTWORK_BENCH_CACHE")
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "knotwork"


def cached_step(directory: Path | None = None) -> Path:
    """A STEP file of :func:`fillet_plate` in ``directory`` (default :func:`cache_dir`), built on first use."""
    import build123d as bd

    directory = cache_dir() if directory is None else Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "fillet-plate-1206.step"
    if not path.exists():
        fd, partial = tempfile.mkstemp(dir=directory, suffix=".step")
        os.close(fd)
        try:
            if not bd.export_step(fillet_plate(), partial):
                raise RuntimeError("build123d could not write the plate's STEP file")
            os.replace(partial, path)
        finally:
            if os.path.exists(partial):
                os.unlink(partial)
    return path
