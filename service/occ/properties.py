"""Properties of OpenCascade shapes: validity, volume, area, centroid, bounding box, counts.

Volumes and areas come from OpenCascade's adaptive Gauss integration,
``BRepGProp.VolumeProperties_s(shape, props, PROPERTIES_EPS, True)`` and
``BRepGProp.SurfaceProperties_s(shape, props, PROPERTIES_EPS)``: the
non-adaptive form (what build123d's ``.volume`` uses) was 0.44 % off on an
exact rational torus here (NOTES.md), the adaptive form 2e-10.
"""

from __future__ import annotations

from typing import Any

from OCP.Bnd import Bnd_Box
from OCP.BRepBndLib import BRepBndLib
from OCP.BRepCheck import BRepCheck_Analyzer
from OCP.BRepGProp import BRepGProp
from OCP.GProp import GProp_GProps
from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_SHELL, TopAbs_SOLID
from OCP.TopExp import TopExp_Explorer
from OCP.TopoDS import TopoDS_Shape

from .bridge import count
from .failures import OCC_FAILURES
from .tolerances import PROPERTIES_EPS


def is_valid(shape: TopoDS_Shape) -> bool:
    """``BRepCheck_Analyzer(shape).IsValid()`` (False when the analyzer itself fails).

    The default form is the cheapest strict one (measured with ``python -m bench report`` on the 1,206-face
    plate: 1.5 s; ``isExact`` 1.8 s; even without geometric controls 1.5 s, so the time is not in the
    curve-on-surface checks). 95 % of it is the plate's two faces of 401 wires (0.74 s each alone): the
    analyzer checks a face's wires against each other. Its parallel flag is not an option: OpenCascade's
    thread pool hangs in forked children (``tests/test_mesh_speed.py``).
    """
    try:
        return bool(BRepCheck_Analyzer(shape).IsValid())
    except OCC_FAILURES:
        return False


def volume_properties(shape: TopoDS_Shape) -> tuple[float, list[float]] | None:
    """Volume and centroid of the closed shells of ``shape`` (adaptive integration), or None.

    Only faces of closed shells count (``OnlyClosed=True``), so an open
    shell or a lone face has no volume rather than a meaningless one.
    """
    if count(shape, TopAbs_SOLID) == 0 and count(shape, TopAbs_SHELL) == 0:
        return None
    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props, PROPERTIES_EPS, True)
    volume = props.Mass()
    if volume == 0.0:
        return None
    c = props.CentreOfMass()
    return float(volume), [c.X(), c.Y(), c.Z()]


def surface_properties(shape: TopoDS_Shape) -> tuple[float, list[float]] | None:
    """Total face area and the area centroid (adaptive integration), or None without faces."""
    if count(shape, TopAbs_FACE) == 0:
        return None
    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(shape, props, PROPERTIES_EPS)
    area = props.Mass()
    c = props.CentreOfMass()
    return float(area), [c.X(), c.Y(), c.Z()]


def bounding_box(shape: TopoDS_Shape) -> dict[str, list[float]] | None:
    """An axis-aligned box enclosing the geometry (``BRepBndLib.Add``), or None if void.

    Exact for planes and analytic faces; for spline faces it is the box of
    the control net (which encloses the surface), so it can be looser than
    the surface; every side is widened by the shapes' tolerances (1e-7 mm
    for kernel geometry). ``BRepBndLib.AddOptimal`` is tight but measured
    here at 10 ms per rational face (0.5 s for 50 spheres), more than the
    whole export, so the report uses the enclosing box.
    """
    box = Bnd_Box()
    BRepBndLib.Add_s(shape, box, False)
    if box.IsVoid():
        return None
    x0, y0, z0, x1, y1, z1 = box.Get()
    return {"min": [x0, y0, z0], "max": [x1, y1, z1]}


#: A volume or an area with its centroid, as :func:`volume_properties` and :func:`surface_properties` give them.
Mass = tuple[float, list[float]] | None


def shape_report(shape: TopoDS_Shape, properties: tuple[Mass, Mass] | None = None) -> dict[str, Any]:
    """The B-rep part of an exchange report.

    Keys: ``valid``, ``volume`` (None unless closed), ``area``, ``centroid``
    (of the volume when there is one, else of the area), ``bbox``
    (``{"min", "max"}``), ``solids``, ``shells``, ``faces``, ``edges``
    (distinct sub-shapes). Lengths in millimetres.

    ``properties`` = ``(volume, area)`` as :func:`volume_properties` and
    :func:`surface_properties` return them, when the caller integrated the
    exact geometry itself (the kernel's quadrature for kernel faces);
    otherwise OpenCascade's adaptive integration computes them.
    """
    try:
        volume, area = (volume_properties(shape), surface_properties(shape)) if properties is None else properties
    except OCC_FAILURES as exc:
        raise ValueError(f"OpenCascade could not integrate the shape: {exc}") from None
    centroid = volume[1] if volume is not None else (area[1] if area is not None else None)
    return {
        "valid": is_valid(shape),
        "volume": None if volume is None else volume[0],
        "area": None if area is None else area[0],
        "centroid": centroid,
        "bbox": bounding_box(shape),
        "solids": count(shape, TopAbs_SOLID),
        "shells": count(shape, TopAbs_SHELL),
        "faces": count(shape, TopAbs_FACE),
        "edges": count(shape, TopAbs_EDGE),
    }


def faces_in_solids(shape: TopoDS_Shape) -> int:
    """How many faces of ``shape`` belong to one of its solids (counted once per solid)."""
    total = 0
    explorer = TopExp_Explorer(shape, TopAbs_SOLID)
    while explorer.More():
        total += count(explorer.Current(), TopAbs_FACE)
        explorer.Next()
    return total
