"""What the import report and the B-rep bridge cost, and what a cheaper form would give up (issue 13).

- The report of an imported part (:func:`service.occ.properties.shape_report`): ``BRepCheck_Analyzer``,
  ``BRepGProp.VolumeProperties_s`` and ``SurfaceProperties_s`` (adaptive, ``PROPERTIES_EPS``), timed on the
  1,206-face plate and the corpus files of the issue.
- The integration's ``eps`` against what it buys: relative error of volume, area and centroid against a
  tight reference (eps 1e-12) on the plate and the corpus, and against closed forms on an exact rational
  B-spline torus and sphere (``BRepBuilderAPI_NurbsConvert`` of build123d's analytic ones), with the time.
- ``BRepCheck_Analyzer`` in its other strict-enough forms (``isExact``) and without geometric controls, and
  the share of its time spent on the plate's most expensive face (how many wires it has).
- :func:`service.occ.brep_bridge.body_from_shape` on the plate and the share of it that is
  ``BRepBuilderAPI_NurbsConvert`` of the faces that need it (the same calls, timed alone).

CPU seconds (``time.process_time``), best of a few runs: the machine is shared, so compare within a row.
The plate is cached as STEP by :mod:`bench.parts`; the corpus is ``$KNOTWORK_CORPUS`` (skipped when absent).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

from bench.common import table

CORPUS_FILES = ("cax-if_as1-oc-214.stp", "cax-if_sg1-c5-214.stp", "cax-if_dm1-id-214.stp", "cax-if_io1-cm-214.stp")
EPS_SWEEP = (1e-10, 1e-9, 1e-8, 1e-7, 1e-6)
REFERENCE_EPS = 1e-12


def cpu(function: Callable[[], Any], repeat: int = 2) -> tuple[Any, float]:
    """``function()``'s result and its best CPU time in seconds over ``repeat`` runs."""
    best, result = float("inf"), None
    for _ in range(repeat):
        start = time.process_time()
        result = function()
        best = min(best, time.process_time() - start)
    return result, best


def read_step(path: Path) -> Any:
    from OCP.STEPControl import STEPControl_Reader

    reader = STEPControl_Reader()
    if not str(reader.ReadFile(str(path))).endswith("RetDone"):
        raise RuntimeError(f"cannot read {path}")
    reader.TransferRoots()
    return reader.OneShape()


def shapes() -> list[tuple[str, Any]]:
    from bench.parts import cached_step

    out = [("plate (1,206 faces)", read_step(Path(cached_step())))]
    corpus = Path(os.environ.get("KNOTWORK_CORPUS", "../shared/corpus"))
    out += [(name, read_step(corpus / name)) for name in CORPUS_FILES if (corpus / name).is_file()]
    return out


def integrate(shape: Any, eps: float) -> tuple[float, float, tuple[float, float, float], float]:
    """Volume, area, volume centroid and the CPU time of both integrations at ``eps``."""
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    volume, area = GProp_GProps(), GProp_GProps()
    start = time.process_time()
    BRepGProp.VolumeProperties_s(shape, volume, eps, True)
    BRepGProp.SurfaceProperties_s(shape, area, eps)
    seconds = time.process_time() - start
    c = volume.CentreOfMass()
    return volume.Mass(), area.Mass(), (c.X(), c.Y(), c.Z()), seconds


def report_costs(parts: list[tuple[str, Any]]) -> None:

    from service.occ.tolerances import PROPERTIES_EPS

    rows: list[tuple[str, ...]] = []
    for name, shape in parts:
        _, seconds_check = cpu(partial(check, shape))
        *_, seconds = integrate(shape, PROPERTIES_EPS)
        rows.append((name, f"{seconds_check:.3f}", f"{seconds:.3f}"))
    print(f"\nThe import report (CPU s; integration at PROPERTIES_EPS = {PROPERTIES_EPS:g})")
    table(rows, ("part", "BRepCheck_Analyzer", "volume + area"))


def eps_sweep(parts: list[tuple[str, Any]]) -> None:
    rows: list[tuple[str, ...]] = []
    for name, shape in parts:
        volume, area, centroid, _ = integrate(shape, REFERENCE_EPS)
        size = max(1.0, *(abs(x) for x in centroid))
        for eps in EPS_SWEEP:
            v, a, c, seconds = integrate(shape, eps)
            shift = max(abs(x - y) for x, y in zip(c, centroid)) / size
            rows.append((name, f"{eps:g}", f"{abs(v - volume) / abs(volume):.1e}", f"{abs(a - area) / area:.1e}",
                         f"{shift:.1e}", f"{seconds:.3f}"))
    for name, shape, volume, area in exact_rational_solids():
        for eps in EPS_SWEEP:
            v, a, _, seconds = integrate(shape, eps)
            rows.append((name, f"{eps:g}", f"{abs(v - volume) / volume:.1e}", f"{abs(a - area) / area:.1e}", "-",
                         f"{seconds:.4f}"))
    print(f"\nAdaptive integration: relative error against eps {REFERENCE_EPS:g} (parts) or the closed form "
          "(rational solids)")
    table(rows, ("part", "eps", "volume", "area", "centroid", "CPU s"))


def exact_rational_solids() -> list[tuple[str, Any, float, float]]:
    from build123d import Sphere, Torus
    from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert

    major, minor, radius = 5.0, 1.5, 1.5
    return [
        ("rational torus R5 r1.5", BRepBuilderAPI_NurbsConvert(Torus(major, minor).wrapped, True).Shape(),
         2 * math.pi**2 * major * minor**2, 4 * math.pi**2 * major * minor),
        ("rational sphere r1.5", BRepBuilderAPI_NurbsConvert(Sphere(radius).wrapped, True).Shape(),
         4 / 3 * math.pi * radius**3, 4 * math.pi * radius**2),
    ]


def check(shape: Any, geometric: bool = True, parallel: bool = False, exact: bool = False) -> bool:
    """``BRepCheck_Analyzer(shape, geometric, parallel, exact).IsValid()``."""
    from OCP.BRepCheck import BRepCheck_Analyzer

    return bool(BRepCheck_Analyzer(shape, geometric, parallel, exact).IsValid())


def analyzer_forms(name: str, shape: Any) -> None:
    from OCP.TopAbs import TopAbs_FACE, TopAbs_WIRE
    from OCP.TopExp import TopExp_Explorer

    from service.occ.bridge import count

    rows: list[tuple[str, ...]] = []
    for label, arguments in (("default (geometric controls, not exact)", (True, False, False)),
                             ("isExact", (True, False, True)), ("no geometric controls", (False, False, False))):
        valid, seconds = cpu(partial(check, shape, *arguments))
        rows.append((label, str(bool(valid)), f"{seconds:.3f}"))
    worst, worst_wires = 0.0, 0
    explorer = TopExp_Explorer(shape, TopAbs_FACE)
    while explorer.More():
        face = explorer.Current()
        explorer.Next()
        _, seconds = cpu(partial(check, face), repeat=1)
        if seconds > worst:
            worst, worst_wires = seconds, count(face, TopAbs_WIRE)
    rows.append((f"its slowest face alone ({worst_wires} wires)", "-", f"{worst:.3f}"))
    print(f"\nBRepCheck_Analyzer on {name} (the parallel flag is not allowed: OpenCascade's pool hangs in forks)")
    table(rows, ("form", "valid", "CPU s"))


def bridge_share(name: str, shape: Any) -> None:
    """body_from_shape's CPU time and the part of it inside ``BRepBuilderAPI_NurbsConvert`` (its own calls,
    timed by wrapping the name the bridge calls)."""
    from unittest import mock

    from service.occ import brep_bridge

    brep_bridge.body_from_shape(shape)  # numba's first compilations out of the timing
    original = brep_bridge.BRepBuilderAPI_NurbsConvert
    spent = [0.0, 0]

    def timed(*arguments: Any) -> Any:
        start = time.process_time()
        converter = original(*arguments)
        spent[0] += time.process_time() - start
        spent[1] += 1
        return converter

    with mock.patch.object(brep_bridge, "BRepBuilderAPI_NurbsConvert", timed):
        _, total = cpu(lambda: brep_bridge.body_from_shape(shape), repeat=1)
    print(f"\nbody_from_shape on {name}")
    table([(f"{total:.3f}", str(spent[1]), f"{spent[0]:.3f}", f"{spent[0] / total:.0%}")],
          ("CPU s", "NurbsConvert calls", "CPU s in them", "share"))


def main() -> None:
    parts = shapes()
    report_costs(parts)
    eps_sweep(parts)
    analyzer_forms(*parts[0])
    bridge_share(*parts[0])


if __name__ == "__main__":
    main()
