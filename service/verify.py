"""Cross-checks of kernel geometry against OpenCascade.

:func:`verify` evaluates a kernel curve or surface and the same NURBS data as
OpenCascade's ``Geom_BSplineCurve`` / ``Geom_BSplineSurface`` (through
:mod:`service.occ.bridge`) at the same parameters, points and first
derivatives, and reports the largest differences. For the named
constructions it also builds OpenCascade's own version through build123d and
compares the geometry both ways (the kernel's points projected onto
OpenCascade's shape and OpenCascade's points projected onto the kernel's),
and length, area and volume:

===========  ==============================================  =============================
type         OpenCascade's construction                      compared
===========  ==============================================  =============================
circle       ``Edge.make_circle(r, Plane(center, x, n))``    points, length
arc          ``Edge.make_circle(r, plane, a0, a1)``          points, length
revolve      ``Face.revolve(edge, angle, Axis)``; a closed   points, area, volume (closed
             planar profile turned 360 degrees also as       profile, full turn)
             ``Solid.revolve(face, 360, Axis)``
extrude      ``Face.extrude(edge, vector)``                  points, area
sphere       ``Solid.make_sphere(r, plane)``                 points, area, volume
torus        ``Solid.make_torus(R, r, plane)``               points, area, volume
===========  ==============================================  =============================

Input (``geometry``) is a ``BSplineCurve``, a ``BSplineSurface``, or a dict:
a curve or surface in the wire format, or a construction::

    {"type": "circle", "center": [x, y, z], "radius": r, "normal": [...], "reference": [...]}
    {"type": "arc", "center", "radius", "normal", "start_angle", "end_angle", "reference"}   (radians)
    {"type": "revolve", "profile": curve, "axis_origin", "axis_direction", "angle"}          (radians)
    {"type": "extrude", "curve": curve, "vector": [x, y, z]}
    {"type": "sphere", "radius", "center", "axis"}
    {"type": "torus", "major_radius", "minor_radius", "center", "axis"}

Report keys
-----------
``type``                        what was checked (``bspline_curve``, ``bspline_surface`` or a construction)
``samples``                     parameters evaluated (a grid for surfaces)
``tolerance``                   pass threshold for distances: ``VERIFY_RTOL`` times the control net's extent (min 1)
``points_max_deviation``        max ``|kernel(t) - occ(t)|``, same NURBS data
``derivatives_max_deviation``   max difference of first derivatives (``C'``, or ``S_u`` and ``S_v``)
``derivatives_max_relative``    the same over the largest derivative magnitude
``construction``                null, or {``builder``, ``kernel_to_occ_max_distance``,
                                ``occ_to_kernel_max_distance``, ``length`` / ``area`` / ``volume``}
                                where each measure is {``kernel`` (the kernel's own quadrature:
                                ``length()``, ``area()``, ``signed_volume()``), ``occ`` (OpenCascade's
                                construction: ``GCPnts_AbscissaPoint``, adaptive ``BRepGProp``),
                                ``bridge`` (OpenCascade's integration of the kernel's NURBS),
                                ``reference`` and ``reference_source`` (a closed form; Pappus'
                                theorems for a revolved planar profile, by Gauss quadrature of
                                OpenCascade's evaluation of the profile; for an extrusion ``|V|``
                                times the length of the curve projected along ``V``; otherwise
                                OpenCascade's construction),
                                ``relative_error`` (kernel vs reference), ``occ_relative_error``,
                                ``bridge_relative_error``}
``warnings``                    where OpenCascade's own construction disagrees with the reference
``passed``                      every distance below ``tolerance`` and the kernel's every measure
                                within ``MEASURE_RTOL`` of its reference
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from OCP.BRepAdaptor import BRepAdaptor_Surface
from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeWire
from OCP.BRepGProp import BRepGProp
from OCP.GCPnts import GCPnts_AbscissaPoint
from OCP.GeomAdaptor import GeomAdaptor_Curve
from OCP.GeomAPI import GeomAPI_ProjectPointOnCurve, GeomAPI_ProjectPointOnSurf
from OCP.gp import gp_Pnt, gp_Vec
from OCP.GProp import GProp_GProps

from geometry.curve import BSplineCurve
from geometry.errors import GeometryError

from .occ.bridge import curve_to_occ, shape_from_faces, surface_to_occ
from .occ.tolerances import PROPERTIES_EPS

FloatArray = NDArray[np.float64]

#: Distances (kernel vs OpenCascade) pass below ``VERIFY_RTOL`` times the
#: geometry's extent: both evaluate the same rational polynomials in double
#: precision, so they agree to rounding (1e-15 relative) amplified by the
#: conditioning of the weights; 1e-9 leaves room for that and for the
#: projections' convergence.
VERIFY_RTOL = 1e-9

#: Lengths, areas and volumes pass within this relative error (adaptive
#: integration is asked for 1e-10; the kernel's Gauss quadrature is exact to
#: rounding on polynomial spans and spectrally convergent on rational ones).
MEASURE_RTOL = 1e-7

#: Default number of samples.
DEFAULT_SAMPLES = 256

#: Most samples one verification may ask for.
MAX_SAMPLES = 100_000


class VerifyError(GeometryError):
    """The verification input is invalid (its ``field`` says where)."""


def _vec(p: Any) -> list[float]:
    return [p.X(), p.Y(), p.Z()]


def _params(domain: tuple[float, float], count: int) -> FloatArray:
    """The two ends and ``count - 2`` midpoints of equal cells (they avoid the knots of uniform vectors)."""
    a, b = domain
    inner = a + (np.arange(max(count - 2, 0)) + 0.5) / max(count - 2, 1) * (b - a)
    return np.concatenate(([a], inner, [b]))


def _extent(points: FloatArray) -> float:
    flat = points.reshape(-1, points.shape[-1])
    return max(float(np.max(np.ptp(flat, axis=0))), 1.0)


def _measure(kernel: float, occ: float, reference: float | None = None, source: str | None = None,
             bridge: float | None = None) -> dict[str, Any]:
    """Compare the kernel's measure with a reference (closed form or independent OpenCascade route).

    Without a separate reference, OpenCascade's construction is the reference.
    """
    if reference is None:
        reference, source = occ, "OpenCascade's construction"
    def error(value: float | None) -> float | None:
        if value is None:
            return None
        return abs(value - reference) / abs(reference) if reference != 0 else abs(value)
    return {
        "kernel": kernel,
        "occ": occ,
        "bridge": bridge,
        "reference": reference,
        "reference_source": source,
        "relative_error": error(kernel),
        "occ_relative_error": error(occ),
        "bridge_relative_error": error(bridge),
    }


# -- kernel vs the same data in OpenCascade -------------------------------------------------
def _check_curve(curve: BSplineCurve, samples: int) -> dict[str, Any]:
    if curve.dim not in (2, 3):
        raise VerifyError(f"OpenCascade curves are 2D or 3D, got dimension {curve.dim}", "control_points")
    occ = curve_to_occ(curve)
    t = _params(curve.domain, samples)
    ders = curve.derivatives(t, 1)
    ours_p, ours_d = ders[0], ders[1]
    if curve.dim == 2:
        ours_p = np.column_stack((ours_p, np.zeros(t.size)))
        ours_d = np.column_stack((ours_d, np.zeros(t.size)))
    theirs_p = np.empty_like(ours_p)
    theirs_d = np.empty_like(ours_d)
    point, vector = gp_Pnt(), gp_Vec()
    for i, value in enumerate(t.tolist()):
        occ.D1(value, point, vector)
        theirs_p[i] = _vec(point)
        theirs_d[i] = _vec(vector)
    scale = max(float(np.max(np.linalg.norm(ours_d, axis=1))), 1e-300)
    deviation_d = float(np.max(np.linalg.norm(ours_d - theirs_d, axis=1)))
    return {
        "type": "bspline_curve",
        "samples": int(t.size),
        "tolerance": VERIFY_RTOL * _extent(np.asarray(curve.control_points)),
        "points_max_deviation": float(np.max(np.linalg.norm(ours_p - theirs_p, axis=1))),
        "derivatives_max_deviation": deviation_d,
        "derivatives_max_relative": deviation_d / scale,
    }


def _grid(surface: Any, samples: int) -> tuple[FloatArray, FloatArray]:
    side = max(int(math.ceil(math.sqrt(samples))), 2)
    u = _params(surface.domain_u, side)
    v = _params(surface.domain_v, side)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    return uu.reshape(-1), vv.reshape(-1)


def _check_surface(surface: Any, samples: int) -> dict[str, Any]:
    if surface.dim not in (2, 3):
        raise VerifyError(f"OpenCascade surfaces are 2D or 3D, got dimension {surface.dim}", "control_points")
    occ = surface_to_occ(surface)
    u, v = _grid(surface, samples)
    ders = surface.derivatives(u, v, 1)
    ours = [ders[0, 0], ders[1, 0], ders[0, 1]]
    if surface.dim == 2:
        ours = [np.column_stack((a, np.zeros(u.size))) for a in ours]
    theirs = [np.empty_like(a) for a in ours]
    point, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
    for i, (a, b) in enumerate(zip(u.tolist(), v.tolist())):
        occ.D1(a, b, point, du, dv)
        theirs[0][i] = _vec(point)
        theirs[1][i] = _vec(du)
        theirs[2][i] = _vec(dv)
    scale = max(float(np.max(np.linalg.norm(np.concatenate(ours[1:]), axis=1))), 1e-300)
    deviation_d = max(float(np.max(np.linalg.norm(ours[k] - theirs[k], axis=1))) for k in (1, 2))
    return {
        "type": "bspline_surface",
        "samples": int(u.size),
        "tolerance": VERIFY_RTOL * _extent(np.asarray(surface.control_points)),
        "points_max_deviation": float(np.max(np.linalg.norm(ours[0] - theirs[0], axis=1))),
        "derivatives_max_deviation": deviation_d,
        "derivatives_max_relative": deviation_d / scale,
    }


# -- distances between the kernel's and OpenCascade's shapes ------------------------------------
def _distance_to_curve(points: FloatArray, curve: Any) -> float:
    worst = 0.0
    for p in points.tolist():
        projection = GeomAPI_ProjectPointOnCurve(gp_Pnt(*p), curve)
        if projection.NbPoints() == 0:
            return float("inf")
        worst = max(worst, projection.LowerDistance())
    return worst


def _distance_to_surface(points: FloatArray, surface: Any) -> float:
    worst = 0.0
    for p in points.tolist():
        projection = GeomAPI_ProjectPointOnSurf(gp_Pnt(*p), surface)
        if projection.NbPoints() == 0:
            return float("inf")
        worst = max(worst, projection.LowerDistance())
    return worst


def _occ_face_points(face: Any, side: int) -> FloatArray:
    adaptor = BRepAdaptor_Surface(face)
    u = _params((adaptor.FirstUParameter(), adaptor.LastUParameter()), side)
    v = _params((adaptor.FirstVParameter(), adaptor.LastVParameter()), side)
    return np.array([_vec(adaptor.Value(a, b)) for a in u.tolist() for b in v.tolist()])


def _occ_faces(shape: Any) -> list[Any]:
    from .occ.bridge import iter_faces

    return iter_faces(shape)


def _adaptive_area(shape: Any) -> float:
    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(shape, props, PROPERTIES_EPS)
    return float(props.Mass())


def _adaptive_volume(shape: Any) -> float:
    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props, PROPERTIES_EPS, False)
    return float(props.Mass())


def _curve_construction(curve: BSplineCurve, edge: Any, builder: str, samples: int,
                        exact_length: float) -> dict[str, Any]:
    from OCP.BRep import BRep_Tool
    from OCP.BRepAdaptor import BRepAdaptor_Curve

    ours = curve.evaluate(_params(curve.domain, samples))
    adaptor = BRepAdaptor_Curve(edge.wrapped)
    geom = BRep_Tool.Curve_s(edge.wrapped, adaptor.FirstParameter(), adaptor.LastParameter())
    theirs_t = _params((adaptor.FirstParameter(), adaptor.LastParameter()), samples)
    theirs = np.array([_vec(adaptor.Value(t)) for t in theirs_t.tolist()])
    occ_length = float(GCPnts_AbscissaPoint.Length_s(adaptor, 1e-12))
    kernel_curve = curve_to_occ(curve)
    return {
        "builder": builder,
        "kernel_to_occ_max_distance": _distance_to_curve(ours, geom),
        "occ_to_kernel_max_distance": _distance_to_curve(theirs, kernel_curve),
        "length": _measure(curve.length(), occ_length, exact_length, "closed form",
                           float(GCPnts_AbscissaPoint.Length_s(GeomAdaptor_Curve(kernel_curve), 1e-12))),
    }


Reference = tuple[float, str] | None


def _surface_construction(surface: Any, occ_shape: Any, builder: str, samples: int,
                          area: Reference, volume: Reference, closed: bool) -> dict[str, Any]:
    """Compare a kernel surface with OpenCascade's shape: distances both ways, area, volume."""
    from OCP.BRep import BRep_Tool

    u, v = _grid(surface, samples)
    ours = surface.evaluate(u, v)
    faces = _occ_faces(occ_shape)
    side = max(int(math.ceil(math.sqrt(samples / max(len(faces), 1)))), 2)
    surfaces = [BRep_Tool.Surface_s(f) for f in faces]
    # kernel -> OpenCascade: distance to the nearest of OpenCascade's faces
    worst = 0.0
    for p in ours.tolist():
        best = float("inf")
        for geom in surfaces:
            projection = GeomAPI_ProjectPointOnSurf(gp_Pnt(*p), geom)
            if projection.NbPoints():
                best = min(best, projection.LowerDistance())
        worst = max(worst, best)
    theirs = np.concatenate([_occ_face_points(f, side) for f in faces])
    from_occ = _distance_to_surface(theirs, surface_to_occ(surface))
    ours_shape = shape_from_faces([surface])
    result: dict[str, Any] = {
        "builder": builder,
        "kernel_to_occ_max_distance": worst,
        "occ_to_kernel_max_distance": from_occ,
        "area": _measure(surface.area(), _adaptive_area(occ_shape), area[0] if area else None,
                         area[1] if area else None, _adaptive_area(ours_shape.shape)),
    }
    if closed:
        bridge = abs(_adaptive_volume(ours_shape.shape)) if ours_shape.solids else None
        result["volume"] = _measure(abs(surface.signed_volume()), abs(_adaptive_volume(occ_shape)),
                                    volume[0] if volume else None, volume[1] if volume else None, bridge)
    return result


def _plane_through_axis(curve: BSplineCurve, origin: FloatArray, direction: FloatArray) -> bool:
    """True when the curve's control points lie in one plane with the axis (so Pappus' theorems apply)."""
    axis = direction / np.linalg.norm(direction)
    offsets = np.asarray(curve.control_points) - origin
    radial = offsets - np.outer(offsets @ axis, axis)
    extent = _extent(offsets)
    if np.max(np.linalg.norm(radial, axis=1)) <= VERIFY_RTOL * extent:
        return False
    side = radial[np.argmax(np.linalg.norm(radial, axis=1))]
    normal = np.cross(axis, side)
    normal /= np.linalg.norm(normal)
    return bool(np.max(np.abs(offsets @ normal)) <= VERIFY_RTOL * extent)


def _pappus(curve: BSplineCurve, origin: FloatArray, direction: FloatArray, angle: float,
            closed: bool) -> tuple[Reference, Reference]:
    """Area and volume of a revolution by Pappus-Guldin, as 1D integrals over OpenCascade's profile.

    Area ``= angle * integral of r(t) |C'(t)| dt``; for a closed planar
    profile in a plane through the axis, volume ``= angle * |closed integral
    of r^2 / 2 dz|`` (Green's theorem on ``integral of r dA``). ``r`` and
    ``z`` are the distance from and the height along the axis. The integrals
    take 32 Gauss-Legendre nodes per knot span of ``C`` evaluated by
    OpenCascade (``Geom_BSplineCurve.D1``): a route independent of the
    kernel's surface quadrature.
    """
    axis = direction / np.linalg.norm(direction)
    occ = curve_to_occ(curve)
    nodes, weights = np.polynomial.legendre.leggauss(32)
    breaks = np.unique(np.asarray(curve.knots)[curve.degree:curve.n_control + 1])
    area = 0.0
    volume = 0.0
    point, tangent = gp_Pnt(), gp_Vec()
    for a, b in zip(breaks[:-1].tolist(), breaks[1:].tolist()):
        for x, w in zip(nodes.tolist(), weights.tolist()):
            occ.D1(0.5 * (b - a) * x + 0.5 * (a + b), point, tangent)
            offset = np.array(_vec(point)) - origin
            derivative = np.array(_vec(tangent))
            height = float(offset @ axis)
            radius = float(np.linalg.norm(offset - height * axis))
            scale = 0.5 * (b - a) * w
            area += scale * radius * float(np.linalg.norm(derivative))
            volume += scale * 0.5 * radius * radius * float(derivative @ axis)
    source = "Pappus-Guldin: Gauss quadrature over OpenCascade's evaluation of the profile"
    return (angle * area, source), ((angle * abs(volume), source) if closed else None)


def _extrusion_area(edge: Any, vector: FloatArray) -> Reference:
    """|V| times the length of the curve projected onto the plane normal to V (OpenCascade's curve integral)."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.Geom import Geom_Plane
    from OCP.GeomProjLib import GeomProjLib
    from OCP.gp import gp_Dir, gp_Pln

    adaptor = BRepAdaptor_Curve(edge)
    geom = BRep_Tool.Curve_s(edge, adaptor.FirstParameter(), adaptor.LastParameter())
    direction = gp_Dir(*vector.tolist())
    plane = Geom_Plane(gp_Pln(gp_Pnt(0.0, 0.0, 0.0), direction))
    projected = GeomProjLib.ProjectOnPlane_s(geom, plane, direction, True)
    length = float(GCPnts_AbscissaPoint.Length_s(GeomAdaptor_Curve(projected), 1e-12))
    return float(np.linalg.norm(vector)) * length, "|vector| x length of the curve projected along it (OpenCascade)"


# -- constructions --------------------------------------------------------------------------
def _vector(data: dict[str, Any], key: str, default: Any = None) -> FloatArray | None:
    value = data.get(key, default)
    if value is None:
        return None
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise VerifyError(f"{key} must be a list of 3 numbers", key) from None
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise VerifyError(f"{key} must be a list of 3 finite numbers", key)
    return array


def _number(data: dict[str, Any], key: str, default: float | None = None) -> float:
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise VerifyError(f"{key} must be a finite number, got {value!r}", key)
    return float(value)


def _plane(center: FloatArray, x_dir: FloatArray, normal: FloatArray) -> Any:
    import build123d as bd

    return bd.Plane(origin=tuple(center), x_dir=tuple(x_dir), z_dir=tuple(normal))


def _construction(data: dict[str, Any], samples: int) -> tuple[Any, dict[str, Any]]:
    """The kernel geometry of a named construction and the comparison with build123d's."""
    import build123d as bd

    from geometry import primitives
    from geometry.primitives import plane_frame

    kind = data["type"]
    allowed = {
        "circle": {"center", "radius", "normal", "reference"},
        "arc": {"center", "radius", "normal", "start_angle", "end_angle", "reference"},
        "revolve": {"profile", "axis_origin", "axis_direction", "angle"},
        "extrude": {"curve", "vector"},
        "sphere": {"radius", "center", "axis"},
        "torus": {"major_radius", "minor_radius", "center", "axis"},
    }[kind]
    unknown = sorted(set(data) - allowed - {"type"})
    if unknown:
        raise VerifyError(f"{unknown[0]} is not a field of a {kind}", unknown[0])
    if kind in ("circle", "arc"):
        center = _vector(data, "center", [0.0, 0.0, 0.0])
        radius = _number(data, "radius")
        normal = _vector(data, "normal", [0.0, 0.0, 1.0])
        reference = _vector(data, "reference")
        assert center is not None and normal is not None
        if kind == "circle":
            curve = primitives.circle(center, radius, normal, reference)
            a0, a1 = 0.0, 2 * math.pi
        else:
            a0 = _number(data, "start_angle", 0.0)
            a1 = _number(data, "end_angle", math.pi / 2)
            curve = primitives.arc(center, radius, normal, a0, a1, reference)
        x, _, z = plane_frame(normal, reference)
        plane = _plane(center, x, z)
        if kind == "circle":
            edge = bd.Edge.make_circle(radius, plane)
            builder = "build123d Edge.make_circle(radius, Plane(center, x, normal))"
        else:
            edge = bd.Edge.make_circle(radius, plane, math.degrees(a0), math.degrees(a1))
            builder = "build123d Edge.make_circle(radius, plane, start_angle, end_angle)"
        return curve, _curve_construction(curve, edge, builder, samples, radius * (a1 - a0))
    if kind == "revolve":
        if "profile" not in data:
            raise VerifyError("profile is required", "profile")
        profile = _curve_from(data["profile"], "profile")
        origin = _vector(data, "axis_origin", [0.0, 0.0, 0.0])
        direction = _vector(data, "axis_direction", [0.0, 0.0, 1.0])
        angle = _number(data, "angle", 2 * math.pi)
        assert origin is not None and direction is not None
        surface = primitives.revolve(profile, origin, direction, angle)
        axis = bd.Axis(tuple(origin), tuple(direction))
        edge = bd.Edge(curve_edge(profile))
        face = bd.Face.revolve(edge, math.degrees(angle), axis)
        closed = bool(angle >= 2 * math.pi * (1 - 1e-12) and _is_closed(profile))
        occ_shape = face.wrapped
        builder = "build123d Face.revolve(edge, angle, Axis)"
        if closed:
            wire = BRepBuilderAPI_MakeWire(edge.wrapped).Wire()
            section = bd.Face(bd.Wire(wire))
            solid = bd.Solid.revolve(section, 360.0, axis)
            occ_shape = solid.wrapped
            builder = "build123d Solid.revolve(Face(Wire([edge])), 360, Axis)"
        area, volume = (None, None)
        if _plane_through_axis(profile, origin, direction):
            area, volume = _pappus(profile, origin, direction, angle, closed)
        return surface, _surface_construction(surface, occ_shape, builder, samples, area, volume, closed)
    if kind == "extrude":
        if "curve" not in data:
            raise VerifyError("curve is required", "curve")
        curve = _curve_from(data["curve"], "curve")
        vector = _vector(data, "vector")
        if vector is None:
            raise VerifyError("vector is required", "vector")
        surface = primitives.extrude(curve, vector)
        edge = bd.Edge(curve_edge(curve))
        face = bd.Face.extrude(edge, tuple(vector))
        return surface, _surface_construction(surface, face.wrapped, "build123d Face.extrude(edge, vector)",
                                              samples, _extrusion_area(edge.wrapped, vector), None, False)
    center = _vector(data, "center", [0.0, 0.0, 0.0])
    axis_vector = _vector(data, "axis", [0.0, 0.0, 1.0])
    assert center is not None and axis_vector is not None
    x, _, z = plane_frame(axis_vector)
    plane = _plane(center, x, z)
    if kind == "sphere":
        radius = _number(data, "radius", 1.0)
        surface = primitives.sphere(radius, center, axis_vector)
        solid = bd.Solid.make_sphere(radius, plane)
        return surface, _surface_construction(surface, solid.wrapped, "build123d Solid.make_sphere(radius, plane)",
                                              samples, (4 * math.pi * radius**2, "closed form"),
                                              (4 / 3 * math.pi * radius**3, "closed form"), True)
    big = _number(data, "major_radius", 2.0)
    small = _number(data, "minor_radius", 1.0)
    surface = primitives.torus(big, small, center, axis_vector)
    solid = bd.Solid.make_torus(big, small, plane)
    return surface, _surface_construction(surface, solid.wrapped, "build123d Solid.make_torus(R, r, plane)",
                                          samples, (4 * math.pi**2 * big * small, "closed form"),
                                          (2 * math.pi**2 * big * small**2, "closed form"), True)


def curve_edge(curve: BSplineCurve) -> Any:
    """The kernel curve as an OpenCascade edge (for build123d's constructors)."""
    from .occ.bridge import edge_from_curve

    return edge_from_curve(curve)


def _is_closed(curve: BSplineCurve) -> bool:
    start, end = curve.evaluate(np.array(curve.domain))
    return bool(np.linalg.norm(end - start) <= VERIFY_RTOL * _extent(np.asarray(curve.control_points)))


def _curve_from(data: Any, field: str) -> BSplineCurve:
    try:
        return BSplineCurve.from_dict(data)
    except GeometryError as exc:
        where = field if exc.field is None else f"{field}.{exc.field}"
        raise VerifyError(f"{field}: {exc.message}", where) from None


# -- entry point --------------------------------------------------------------------------------
def verify(geometry: Any, samples: int = DEFAULT_SAMPLES) -> dict[str, Any]:
    """Cross-check kernel geometry against OpenCascade (see the module docstring for the report).

    Parameters
    ----------
    geometry : BSplineCurve, BSplineSurface or dict
        A wire-format curve or surface, or a named construction.
    samples : int
        Parameters evaluated (curves), or about as many on a grid (surfaces); 2 to ``MAX_SAMPLES``.

    Raises
    ------
    GeometryError
        (``ValueError``) for invalid input, naming the field.
    """
    from geometry.surface import BSplineSurface

    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or not 2 <= samples <= MAX_SAMPLES:
        raise VerifyError(f"samples must be an integer from 2 to {MAX_SAMPLES}, got {samples!r}", "samples")
    samples = int(samples)
    construction = None
    if isinstance(geometry, dict):
        kind = geometry.get("type")
        if kind == "bspline_curve":
            geometry = _curve_from(geometry, "curve")
        elif kind == "bspline_surface":
            try:
                geometry = BSplineSurface.from_dict(geometry)
            except GeometryError as exc:
                raise VerifyError(f"surface: {exc.message}", exc.field) from None
        elif kind in ("circle", "arc", "revolve", "extrude", "sphere", "torus"):
            geometry, construction = _construction(geometry, samples)
            construction["type"] = kind
        else:
            raise VerifyError(
                "type must be bspline_curve, bspline_surface, circle, arc, revolve, extrude, sphere or torus, "
                f"got {kind!r}", "type")
    if isinstance(geometry, BSplineCurve):
        report = _check_curve(geometry, samples)
    elif isinstance(geometry, BSplineSurface):
        report = _check_surface(geometry, samples)
    else:
        raise VerifyError(f"cannot verify a {type(geometry).__name__}", "type")
    if construction is not None:
        report["type"] = construction.pop("type")
    report["construction"] = construction
    warnings: list[str] = []
    tolerance = report["tolerance"]
    passed = report["points_max_deviation"] <= tolerance and report["derivatives_max_relative"] <= VERIFY_RTOL
    if construction is not None:
        passed = passed and construction["kernel_to_occ_max_distance"] <= tolerance
        passed = passed and construction["occ_to_kernel_max_distance"] <= tolerance
        for key in ("length", "area", "volume"):
            measure = construction.get(key)
            if measure is None:
                continue
            passed = passed and measure["relative_error"] is not None and measure["relative_error"] <= MEASURE_RTOL
            occ_error = measure["occ_relative_error"]
            if occ_error is not None and occ_error > MEASURE_RTOL:
                warnings.append(f"OpenCascade's {key} of its own construction is {occ_error:.3g} (relative) "
                                f"off the reference ({measure['reference_source']})")
    report["warnings"] = warnings
    report["passed"] = bool(passed)
    return report


__all__ = ["DEFAULT_SAMPLES", "MAX_SAMPLES", "MEASURE_RTOL", "VERIFY_RTOL", "VerifyError", "verify"]
