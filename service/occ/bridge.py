"""Kernel geometry to OpenCascade and back.

The kernel's canonical form is a flat knot vector with repeats, control
points ``(n + 1, dim)`` (``(n_u, n_v, dim)`` for surfaces) and optional
weights. OpenCascade's ``Geom_BSplineCurve`` / ``Geom_BSplineSurface`` take
distinct knots with multiplicities and 1-based arrays of poles and weights.
:func:`knots_to_occ` and :func:`knots_from_occ` are the one conversion of knot
vectors each way; :func:`curve_to_occ` / :func:`curve_from_occ` and
:func:`surface_to_occ` / :func:`surface_from_occ` the one conversion of
geometry each way. The data is exact both ways: the same knots, control
points and weights (an unclamped kernel curve stays unclamped: OpenCascade
accepts end multiplicities below ``degree + 1`` on non-periodic splines).

Topology: :func:`edge_from_curve`, :func:`face_from_surface` (the untrimmed
patch on its natural bounds; degenerate boundaries, such as a sphere's poles,
become degenerate edges), :func:`shape_from_faces` (sewing, then every closed
shell becomes a solid oriented outward), :func:`shape_from_part`, :func:`shape_from_model` (a
document's instances placed: :func:`placed`),
:func:`faceted_shape` (a mesh as planar triangles), and the way back,
:func:`faces_from_shape` / :func:`curves_from_shape` (any analytic or spline
face or edge to kernel NURBS through ``BRepBuilderAPI_NurbsConvert`` and
``GeomConvert``).
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from OCP.BRep import BRep_Builder, BRep_Tool
from OCP.BRepAdaptor import BRepAdaptor_Curve
from OCP.BRepBuilderAPI import (
    BRepBuilderAPI_MakeEdge,
    BRepBuilderAPI_MakeFace,
    BRepBuilderAPI_MakeVertex,
    BRepBuilderAPI_MakeWire,
    BRepBuilderAPI_NurbsConvert,
    BRepBuilderAPI_Sewing,
)
from OCP.BRepClass3d import BRepClass3d_SolidClassifier
from OCP.BRepTools import BRepTools
from OCP.Geom import Geom_BSplineCurve, Geom_BSplineSurface, Geom_Curve, Geom_Surface, Geom_TrimmedCurve
from OCP.GeomConvert import GeomConvert
from OCP.gp import gp_Pnt, gp_Trsf
from OCP.Precision import Precision
from OCP.ShapeFix import ShapeFix_Solid
from OCP.TColgp import TColgp_Array1OfPnt, TColgp_Array2OfPnt
from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal, TColStd_Array2OfReal
from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_IN, TopAbs_REVERSED, TopAbs_SHELL, TopAbs_SOLID
from OCP.TopExp import TopExp, TopExp_Explorer
from OCP.TopoDS import TopoDS, TopoDS_Compound, TopoDS_Edge, TopoDS_Face, TopoDS_Shape, TopoDS_Shell
from OCP.TopTools import TopTools_IndexedMapOfShape

from geometry.curve import BSplineCurve
from geometry.knots import distinct_knots

from .failures import OCC_FAILURES
from .tolerances import DEGENERATE_TOLERANCE, SEWING_MIN, SEWING_RTOL

if TYPE_CHECKING:
    from geometry.surface import BSplineSurface
    from geometry.tessellate import Mesh
    from service.model import Model, Part

FloatArray = NDArray[np.float64]




class BridgeError(ValueError):
    """Geometry that OpenCascade cannot represent or refused; ``field`` names what."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.field = field


# -- knot vectors ---------------------------------------------------------------
def knots_to_occ(knots: ArrayLike) -> tuple[TColStd_Array1OfReal, TColStd_Array1OfInteger]:
    """A full knot vector as OpenCascade's distinct knots and multiplicities (1-based).

    Parameters
    ----------
    knots : (m,) float
        Non-decreasing, with repeats.

    Returns
    -------
    values : TColStd_Array1OfReal, indices 1 .. k
    multiplicities : TColStd_Array1OfInteger, indices 1 .. k
    """
    values, multiplicities = distinct_knots(knots)
    occ_values = TColStd_Array1OfReal(1, values.size)
    occ_multiplicities = TColStd_Array1OfInteger(1, values.size)
    for i, (value, count) in enumerate(zip(values.tolist(), multiplicities.tolist()), start=1):
        occ_values.SetValue(i, value)
        occ_multiplicities.SetValue(i, count)
    return occ_values, occ_multiplicities


def knots_from_occ(values: TColStd_Array1OfReal, multiplicities: TColStd_Array1OfInteger) -> FloatArray:
    """The full knot vector with repeats from OpenCascade's knots and multiplicities.

    Returns
    -------
    (sum(multiplicities),) float64
    """
    distinct = np.array([values.Value(i) for i in range(values.Lower(), values.Upper() + 1)])
    counts = np.array([multiplicities.Value(i) for i in range(multiplicities.Lower(), multiplicities.Upper() + 1)])
    return np.repeat(distinct, counts)


def _points3(control_points: FloatArray, field: str) -> FloatArray:
    """Control points as 3D: 2D lie in the plane z = 0; other dimensions are refused."""
    dim = control_points.shape[-1]
    if dim == 3:
        return control_points
    if dim == 2:
        return np.concatenate((control_points, np.zeros(control_points.shape[:-1] + (1,))), axis=-1)
    raise BridgeError(f"{field}: OpenCascade geometry is 2D or 3D, got dimension {dim}", field)


# -- curves -------------------------------------------------------------------------
def curve_to_occ(curve: BSplineCurve) -> Geom_BSplineCurve:
    """The kernel curve as ``Geom_BSplineCurve``, with the same knots, control points and weights.

    A 2D curve lies in the plane z = 0. The OpenCascade curve is non-periodic
    and is defined on the same domain (its ``FirstParameter`` is ``knots[p]``).
    """
    points = _points3(np.asarray(curve.control_points), "control_points")
    poles = TColgp_Array1OfPnt(1, points.shape[0])
    for i, (x, y, z) in enumerate(points.tolist(), start=1):
        poles.SetValue(i, gp_Pnt(x, y, z))
    values, multiplicities = knots_to_occ(curve.knots)
    try:
        if curve.weights is None:
            return Geom_BSplineCurve(poles, values, multiplicities, curve.degree, False)
        weights = TColStd_Array1OfReal(1, points.shape[0])
        for i, w in enumerate(curve.weights.tolist(), start=1):
            weights.SetValue(i, w)
        return Geom_BSplineCurve(poles, weights, values, multiplicities, curve.degree, False)
    except OCC_FAILURES as exc:
        raise BridgeError(f"OpenCascade refused the curve: {exc}", "curve") from None


def curve_from_occ(curve: Geom_Curve, first: float | None = None, last: float | None = None) -> BSplineCurve:
    """Any OpenCascade curve (analytic, trimmed, offset, spline) as a kernel NURBS curve.

    Parameters
    ----------
    curve : Geom_Curve
    first, last : float, optional
        Restrict to this parameter range (an edge's range); default the
        curve's own (which must then be finite).

    A B-spline keeps its data exactly (a periodic one is first made
    non-periodic, which keeps its shape and parametrization); other curves go
    through ``GeomConvert.CurveToBSplineCurve`` (exact for conics).
    """
    try:
        spline = _as_bspline_curve(curve, first, last)
        if spline.IsPeriodic():
            spline.SetNotPeriodic()
        n = spline.NbPoles()
        poles = spline.Poles()
        points = np.array([[poles.Value(i).X(), poles.Value(i).Y(), poles.Value(i).Z()] for i in range(1, n + 1)])
        knots = knots_from_occ(spline.Knots(), spline.Multiplicities())
        weights = np.array([spline.Weight(i) for i in range(1, n + 1)]) if spline.IsRational() else None
        degree = spline.Degree()
    except OCC_FAILURES as exc:
        raise BridgeError(f"OpenCascade could not convert the curve to a B-spline: {exc}", "curve") from None
    if first is not None:
        knots = _align(knots, degree, points.shape[0], first)  # a periodic segment may come back shifted
    return BSplineCurve(degree, knots, points, weights)


def _as_bspline_curve(curve: Geom_Curve, first: float | None, last: float | None) -> Geom_BSplineCurve:
    lo = curve.FirstParameter() if first is None else first
    hi = curve.LastParameter() if last is None else last
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise BridgeError(f"curve has no finite parameter range ({lo}, {hi})", "curve")
    if isinstance(curve, Geom_BSplineCurve):
        spline = curve.Copy()
        a, b = spline.FirstParameter(), spline.LastParameter()
        tol = Precision.PConfusion_s()
        if lo > a + tol or hi < b - tol or spline.IsPeriodic():
            if spline.IsPeriodic() or (lo >= a - tol and hi <= b + tol):
                spline.Segment(lo, hi)
        return spline
    trimmed = Geom_TrimmedCurve(curve, lo, hi)
    return GeomConvert.CurveToBSplineCurve_s(trimmed)


def edge_from_curve(curve: BSplineCurve) -> TopoDS_Edge:
    """An edge on the kernel curve's whole domain."""
    maker = BRepBuilderAPI_MakeEdge(curve_to_occ(curve))
    if not maker.IsDone():
        raise BridgeError("OpenCascade could not make an edge from the curve", "curve")
    return maker.Edge()


# -- surfaces -----------------------------------------------------------------------
def surface_to_occ(surface: BSplineSurface) -> Geom_BSplineSurface:
    """The kernel surface as ``Geom_BSplineSurface``: same knots, control net and weights.

    ``control_points[i, j]`` (``(n_u, n_v, dim)``) is OpenCascade's pole
    ``(i + 1, j + 1)``; a 2D net lies in the plane z = 0.
    """
    points = _points3(np.asarray(surface.control_points), "control_points")
    n_u, n_v = points.shape[:2]
    poles = TColgp_Array2OfPnt(1, n_u, 1, n_v)
    flat = points.reshape(-1, 3).tolist()
    for k, (x, y, z) in enumerate(flat):
        poles.SetValue(k // n_v + 1, k % n_v + 1, gp_Pnt(x, y, z))
    u_values, u_multiplicities = knots_to_occ(surface.knots_u)
    v_values, v_multiplicities = knots_to_occ(surface.knots_v)
    try:
        if surface.weights is None:
            return Geom_BSplineSurface(poles, u_values, v_values, u_multiplicities, v_multiplicities,
                                       surface.degree_u, surface.degree_v, False, False)
        weights = TColStd_Array2OfReal(1, n_u, 1, n_v)
        for k, w in enumerate(np.asarray(surface.weights).reshape(-1).tolist()):
            weights.SetValue(k // n_v + 1, k % n_v + 1, w)
        return Geom_BSplineSurface(poles, weights, u_values, v_values, u_multiplicities, v_multiplicities,
                                   surface.degree_u, surface.degree_v, False, False)
    except OCC_FAILURES as exc:
        raise BridgeError(f"OpenCascade refused the surface: {exc}", "surface") from None


def surface_from_occ(
    surface: Geom_Surface, bounds: tuple[float, float, float, float] | None = None
) -> BSplineSurface:
    """Any OpenCascade surface as a kernel NURBS surface.

    Parameters
    ----------
    surface : Geom_Surface
        A B-spline keeps its data exactly (periodic directions are made
        non-periodic); other surfaces go through
        ``GeomConvert.SurfaceToBSplineSurface`` (exact for planes, quadrics,
        tori and surfaces of revolution or extrusion of conics and splines).
    bounds : (u_min, u_max, v_min, v_max), optional
        Restrict to this parameter box (a face's UV bounds). Required for
        surfaces without finite natural bounds (planes, cylinders).
    """
    from geometry.surface import BSplineSurface

    try:
        spline = _as_bspline_surface(surface, bounds)
        if spline.IsUPeriodic():
            spline.SetUNotPeriodic()
        if spline.IsVPeriodic():
            spline.SetVNotPeriodic()
        n_u, n_v = spline.NbUPoles(), spline.NbVPoles()
        poles = spline.Poles()
        points = np.array([[[poles.Value(i, j).X(), poles.Value(i, j).Y(), poles.Value(i, j).Z()]
                            for j in range(1, n_v + 1)] for i in range(1, n_u + 1)])
        knots_u = knots_from_occ(spline.UKnots(), spline.UMultiplicities())
        knots_v = knots_from_occ(spline.VKnots(), spline.VMultiplicities())
        weights = None
        if spline.IsURational() or spline.IsVRational():
            weights = np.array([[spline.Weight(i, j) for j in range(1, n_v + 1)] for i in range(1, n_u + 1)])
        degrees = spline.UDegree(), spline.VDegree()
    except OCC_FAILURES as exc:
        raise BridgeError(f"OpenCascade could not convert the surface to a B-spline: {exc}", "surface") from None
    if bounds is not None:
        # Segmenting a periodic spline may return it one period away from the face's parameters
        # (measured: bounds [0, 5.196] came back on [5.196, 10.392]); shift the knots back so the
        # face's UV (and a mesh's UV nodes) address the same points.
        knots_u = _align(knots_u, degrees[0], points.shape[0], bounds[0])
        knots_v = _align(knots_v, degrees[1], points.shape[1], bounds[2])
    return BSplineSurface(degrees[0], degrees[1], knots_u, knots_v, points, weights)


def _align(knots: FloatArray, degree: int, n_control: int, start: float) -> FloatArray:
    """``knots`` translated so the domain starts at ``start`` when it is off by more than rounding."""
    first, last = float(knots[degree]), float(knots[n_control])
    if abs(first - start) <= 1e-9 * max(1.0, abs(start), last - first):
        return knots
    return knots + (start - first)


def _as_bspline_surface(
    surface: Geom_Surface, bounds: tuple[float, float, float, float] | None
) -> Geom_BSplineSurface:
    if not isinstance(surface, Geom_BSplineSurface):
        if bounds is not None:
            from OCP.Geom import Geom_RectangularTrimmedSurface

            surface = Geom_RectangularTrimmedSurface(surface, *bounds)
        else:
            u1, u2, v1, v2 = surface.Bounds()
            if not all(np.isfinite((u1, u2, v1, v2))):
                raise BridgeError("surface is unbounded; give the face's UV bounds", "surface")
        return GeomConvert.SurfaceToBSplineSurface_s(surface)
    spline = surface.Copy()
    if bounds is not None:
        u1, u2, v1, v2 = bounds
        a1, a2, b1, b2 = spline.Bounds()
        tol = Precision.PConfusion_s()
        if not spline.IsUPeriodic():
            u1, u2 = max(u1, a1), min(u2, a2)
        else:  # Segment refuses more than one period (Standard_DomainError "Geom_BSplineSurface::Segment"): a
            # face's bounds widened by its edges' tolerance reach beyond it; one period holds the whole surface
            u2 = min(u2, u1 + spline.UPeriod())
        if not spline.IsVPeriodic():
            v1, v2 = max(v1, b1), min(v2, b2)
        else:
            v2 = min(v2, v1 + spline.VPeriod())
        inside = u1 > a1 + tol or u2 < a2 - tol or v1 > b1 + tol or v2 < b2 - tol
        if (inside or spline.IsUPeriodic() or spline.IsVPeriodic()) and u1 < u2 and v1 < v2:
            spline.Segment(u1, u2, v1, v2)
    return spline


def face_from_surface(surface: BSplineSurface) -> TopoDS_Face:
    """A face on the whole (untrimmed) kernel surface, normal ``S_u x S_v``.

    Boundaries that collapse to a point (a sphere's poles) become degenerate
    edges; a surface closed in a direction gets a seam when sewn.
    """
    occ = surface_to_occ(surface)
    maker = BRepBuilderAPI_MakeFace(occ, DEGENERATE_TOLERANCE)
    if not maker.IsDone():
        raise BridgeError(f"OpenCascade could not make a face from the surface ({maker.Error()})", "surface")
    return maker.Face()


# -- shapes ---------------------------------------------------------------------------
@dataclass(frozen=True)
class BuiltShape:
    """A shape made from kernel geometry and where each input face ended up.

    Attributes
    ----------
    shape : TopoDS_Shape
        A solid, shell, face, edge or a compound of them.
    faces : tuple of TopoDS_Face
        ``faces[i]`` is the face of the result that came from input face ``i``.
    solids, shells : int
        How many closed solids and open shells (or free faces) the faces formed.
    """

    shape: TopoDS_Shape
    faces: tuple[TopoDS_Face, ...]
    solids: int
    shells: int


def sewing_tolerance(points: FloatArray) -> float:
    """Sewing tolerance for geometry spanning ``points`` (see ``SEWING_RTOL``)."""
    if points.size == 0:
        return SEWING_MIN
    diagonal = float(np.linalg.norm(np.ptp(points.reshape(-1, points.shape[-1]), axis=0)))
    return max(SEWING_RTOL * diagonal, SEWING_MIN)


def shape_from_faces(surfaces: Sequence[BSplineSurface]) -> BuiltShape:
    """Sew kernel faces; each closed shell becomes a solid oriented outward.

    Faces are made on their natural bounds and sewn with
    :func:`sewing_tolerance`. A shell whose every edge is shared by two faces
    (or is a seam or a degenerate pole) is closed and becomes a solid through
    ``ShapeFix_Solid.SolidFromShell``, then is reversed if the point at
    infinity classifies as inside. Open shells and free faces stay as they are.
    """
    if not surfaces:
        raise BridgeError("a shape needs at least one face", "faces")
    originals = [face_from_surface(s) for s in surfaces]
    all_points = np.concatenate([_points3(np.asarray(s.control_points), "control_points").reshape(-1, 3)
                                 for s in surfaces])
    return sew_faces(originals, sewing_tolerance(all_points))


def sew_faces(originals: Sequence[TopoDS_Face], tolerance: float) -> BuiltShape:
    """Sew OpenCascade faces into shells; closed shells become outward-oriented solids.

    ``BuiltShape.faces[i]`` is the face of the result that ``originals[i]`` became.
    """
    sewing = BRepBuilderAPI_Sewing(tolerance)
    for face in originals:
        sewing.Add(face)
    sewing.Perform()
    sewn = sewing.SewedShape()
    mapped = [TopoDS.Face_s(sewing.Modified(face)) if sewing.IsModified(face) else face for face in originals]

    builder = BRep_Builder()
    shells: list[TopoDS_Shell] = []
    explorer = TopExp_Explorer(sewn, TopAbs_SHELL)
    while explorer.More():
        shells.append(TopoDS.Shell_s(explorer.Current()))
        explorer.Next()
    explorer = TopExp_Explorer(sewn, TopAbs_FACE, TopAbs_SHELL)
    while explorer.More():
        shell = TopoDS_Shell()
        builder.MakeShell(shell)
        builder.Add(shell, TopoDS.Face_s(explorer.Current()))
        shells.append(shell)
        explorer.Next()

    solids = 0
    parts: list[TopoDS_Shape] = []
    for shell in shells:
        closed = BRep_Tool.IsClosed_s(shell)
        shell.Closed(closed)
        if closed:
            parts.append(_outward_solid(shell))
            solids += 1
        else:
            parts.append(shell)
    shape: TopoDS_Shape
    if len(parts) == 1:
        shape = parts[0]
    else:
        compound = TopoDS_Compound()
        builder.MakeCompound(compound)
        for part in parts:
            builder.Add(compound, part)
        shape = compound
    return BuiltShape(shape, tuple(_find_same(shape, f) for f in mapped), solids, len(parts) - solids)


def _outward_solid(shell: TopoDS_Shell) -> TopoDS_Shape:
    """A solid bounded by the closed ``shell``, reversed if the point at infinity classifies inside."""
    solid = ShapeFix_Solid().SolidFromShell(shell)
    classifier = BRepClass3d_SolidClassifier(solid)
    classifier.PerformInfinitePoint(Precision.Confusion_s())
    if classifier.State() == TopAbs_IN:
        solid.Reverse()
    return solid


def _find_same(shape: TopoDS_Shape, face: TopoDS_Face) -> TopoDS_Face:
    """The face of ``shape`` with the same underlying face as ``face`` (orientation as in ``shape``)."""
    explorer = TopExp_Explorer(shape, TopAbs_FACE)
    while explorer.More():
        if explorer.Current().IsSame(face):
            return TopoDS.Face_s(explorer.Current())
        explorer.Next()
    return face


def shape_from_part(part: Part) -> BuiltShape:
    """One part as one OpenCascade shape, in the part's own coordinates.

    An imported B-rep is read back from its BREP text; a kernel body is built with its own topology
    (:func:`service.occ.brep_bridge.shape_from_body`, ``faces`` in body order); kernel faces are sewn
    (:func:`shape_from_faces`) and kernel curves added as edges; a mesh part
    becomes a faceted shape (:func:`faceted_shape`).
    """
    builder = BRep_Builder()
    if part.brep is not None:
        shape = brep_from_bytes(part.brep)
        return BuiltShape(shape, tuple(iter_faces(shape)), count(shape, TopAbs_SOLID), 0)
    if part.body is not None:
        from .brep_bridge import shape_and_faces_from_body

        try:
            shape, faces = shape_and_faces_from_body(part.body)
        except OCC_FAILURES as exc:
            raise BridgeError(f"OpenCascade could not build the body: {exc}", "body") from None
        return BuiltShape(shape, tuple(faces), count(shape, TopAbs_SOLID), 0)
    if not part.faces and not part.curves:
        if part.mesh is not None:
            shape = faceted_shape(part.mesh)
            return BuiltShape(shape, tuple(iter_faces(shape)), count(shape, TopAbs_SOLID), 0)
        raise BridgeError("the part has no faces, curves or mesh", "faces")
    built = shape_from_faces(part.faces) if part.faces else None
    if not part.curves and built is not None:
        return built
    compound = TopoDS_Compound()
    builder.MakeCompound(compound)
    if built is not None:
        builder.Add(compound, built.shape)
    for curve in part.curves:
        builder.Add(compound, edge_from_curve(curve))
    if built is None:
        return BuiltShape(compound, (), 0, 0)
    return BuiltShape(compound, built.faces, built.solids, built.shells)


def trsf_of(matrix: FloatArray) -> gp_Trsf:
    """The ``gp_Trsf`` of a placement (4, 4): rigid or uniformly scaled (:func:`service.model.similarity`)."""
    from service.model import similarity

    scale, rotation, translation = similarity(matrix)
    trsf = gp_Trsf()
    r, t = rotation, translation
    trsf.SetValues(float(r[0, 0]), float(r[0, 1]), float(r[0, 2]), float(t[0]),
                   float(r[1, 0]), float(r[1, 1]), float(r[1, 2]), float(t[1]),
                   float(r[2, 0]), float(r[2, 1]), float(r[2, 2]), float(t[2]))
    if scale != 1.0:
        trsf.SetScaleFactor(scale)
    return trsf


def placed(built: BuiltShape, matrix: FloatArray) -> BuiltShape:
    """``built`` placed by ``matrix`` (4, 4): its faces follow.

    A rigid placement locates the shape (``TopoDS_Shape.Moved``: the geometry
    is shared, as an assembly instance shares its part's); a scaled one
    transforms a copy (``BRepBuilderAPI_Transform``), since OpenCascade's
    checks refuse scaled locations.
    """
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
    from OCP.TopLoc import TopLoc_Location

    from service.model import IDENTITY

    if matrix is IDENTITY:
        return built
    trsf = trsf_of(matrix)
    if trsf.ScaleFactor() == 1.0:
        location = TopLoc_Location(trsf)
        return BuiltShape(built.shape.Moved(location), tuple(TopoDS.Face_s(f.Moved(location)) for f in built.faces),
                          built.solids, built.shells)
    maker = BRepBuilderAPI_Transform(built.shape, trsf, True)
    faces = tuple(TopoDS.Face_s(maker.ModifiedShape(f)) for f in built.faces)
    return BuiltShape(maker.Shape(), faces, built.solids, built.shells)


def compound_of(shapes: Sequence[TopoDS_Shape]) -> TopoDS_Shape:
    """The one shape of ``shapes``, or a compound of them."""
    if len(shapes) == 1:
        return shapes[0]
    builder = BRep_Builder()
    compound = TopoDS_Compound()
    builder.MakeCompound(compound)
    for shape in shapes:
        builder.Add(compound, shape)
    return compound


def shape_from_model(model: Model, parts: Mapping[str, BuiltShape] | None = None) -> BuiltShape:
    """The document as one OpenCascade shape: every instance of every part, placed (a flat compound).

    Each part is built once (:func:`shape_from_part`; or taken from ``parts``,
    by part id) and placed per instance (:func:`placed`); ``faces`` are the
    placed faces, instance after instance (:meth:`service.model.Model.instances`
    order). A one-part document where it is gives its part's shape itself.
    """
    built = dict(parts or {})
    if model.is_single:
        part = model.parts[0]
        return built[part.id] if part.id in built else shape_from_part(part)
    for part in model.parts:
        if part.id not in built:
            built[part.id] = shape_from_part(part)
    instances = [placed(built[instance.part.id], instance.transform) for instance in model.instances()]
    return BuiltShape(compound_of([i.shape for i in instances]), tuple(f for i in instances for f in i.faces),
                      sum(i.solids for i in instances), sum(i.shells for i in instances))


def faceted_shape(mesh: Mesh) -> TopoDS_Shape:
    """A triangle mesh as planar triangular faces sharing vertices and edges.

    Vertices are welded first, so neighbouring triangles share one edge and a
    closed mesh gives a closed shell, which becomes an oriented solid.
    Degenerate triangles (two equal corners after welding) are dropped.
    """
    from service.mesh import weld

    vertices, triangles = weld(np.asarray(mesh.vertices), np.asarray(mesh.triangles))
    builder = BRep_Builder()
    occ_vertices = [BRepBuilderAPI_MakeVertex(gp_Pnt(x, y, z)).Vertex() for x, y, z in vertices.tolist()]
    edges: dict[tuple[int, int], TopoDS_Edge] = {}
    shell = TopoDS_Shell()
    builder.MakeShell(shell)
    for a, b, c in triangles.tolist():
        maker = BRepBuilderAPI_MakeWire()
        for i, j in ((a, b), (b, c), (c, a)):
            key = (i, j) if i < j else (j, i)
            edge = edges.get(key)
            if edge is None:
                edge = BRepBuilderAPI_MakeEdge(occ_vertices[key[0]], occ_vertices[key[1]]).Edge()
                edges[key] = edge
            maker.Add(edge if i < j else TopoDS.Edge_s(edge.Reversed()))
        if not maker.IsDone():
            continue
        face_maker = BRepBuilderAPI_MakeFace(maker.Wire(), True)
        if face_maker.IsDone():
            builder.Add(shell, face_maker.Face())
    closed = BRep_Tool.IsClosed_s(shell)
    shell.Closed(closed)
    if not closed:
        return shell
    return _outward_solid(shell)


# -- OpenCascade to kernel ------------------------------------------------------------
def iter_faces(shape: TopoDS_Shape) -> list[TopoDS_Face]:
    """The distinct faces of ``shape`` in ``TopExp_Explorer`` order (a shared face once)."""
    faces = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, TopAbs_FACE, faces)
    return [TopoDS.Face_s(faces.FindKey(i)) for i in range(1, faces.Size() + 1)]


def count(shape: TopoDS_Shape, kind: Any) -> int:
    """How many distinct sub-shapes of type ``kind`` (``TopAbs_FACE``, ...) ``shape`` has."""
    found = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, kind, found)
    return int(found.Size())


def face_to_surface(face: TopoDS_Face) -> BSplineSurface:
    """One B-rep face as the untrimmed kernel NURBS surface over the face's UV bounds.

    The face's trimming curves (holes, non-rectangular outlines) are not kept:
    the result is the underlying surface restricted to the bounding box of the
    face in parameter space. A reversed face gets its u direction reversed, so
    ``S_u x S_v`` is the face's outward normal.
    """
    try:
        converted = BRepBuilderAPI_NurbsConvert(face, True)
        nurbs = TopoDS.Face_s(converted.Shape())
        surface = BRep_Tool.Surface_s(nurbs)
        bounds = BRepTools.UVBounds_s(nurbs)
    except OCC_FAILURES as exc:
        raise BridgeError(f"OpenCascade could not convert a face to NURBS: {exc}", "faces") from None
    result = surface_from_occ(surface, bounds)
    if face.Orientation() == TopAbs_REVERSED:
        result = _reverse_u(result)
    return result


def _reverse_u(surface: BSplineSurface) -> BSplineSurface:
    from geometry.surface import BSplineSurface

    knots = np.asarray(surface.knots_u)
    reversed_knots = (knots[0] + knots[-1]) - knots[::-1]
    weights = None if surface.weights is None else np.asarray(surface.weights)[::-1]
    return BSplineSurface(surface.degree_u, surface.degree_v, reversed_knots, surface.knots_v,
                          np.asarray(surface.control_points)[::-1], weights)


def faces_from_shape(shape: TopoDS_Shape) -> list[BSplineSurface]:
    """Every face of ``shape`` as a kernel NURBS surface (see :func:`face_to_surface`)."""
    return [face_to_surface(face) for face in iter_faces(shape)]


def curves_from_shape(shape: TopoDS_Shape, free_only: bool = True) -> list[BSplineCurve]:
    """Edges of ``shape`` as kernel NURBS curves.

    With ``free_only`` (default) only edges that bound no face (wire
    geometry); degenerate edges are skipped.
    """
    explorer = TopExp_Explorer(shape, TopAbs_EDGE, TopAbs_FACE) if free_only else TopExp_Explorer(shape, TopAbs_EDGE)
    curves = []
    while explorer.More():
        edge = TopoDS.Edge_s(explorer.Current())
        explorer.Next()
        if BRep_Tool.Degenerated_s(edge):
            continue
        adaptor = BRepAdaptor_Curve(edge)
        geom = BRep_Tool.Curve_s(edge, adaptor.FirstParameter(), adaptor.LastParameter())
        if geom is None:
            continue
        curves.append(curve_from_occ(geom, adaptor.FirstParameter(), adaptor.LastParameter()))
    return curves


# -- BREP text ---------------------------------------------------------------------
def brep_to_bytes(shape: TopoDS_Shape) -> bytes:
    """``shape`` in OpenCascade's BREP text (no triangulations)."""
    from OCP.TopTools import TopTools_FormatVersion

    stream = io.BytesIO()
    BRepTools.Write_s(shape, stream, False, False, TopTools_FormatVersion.TopTools_FormatVersion_VERSION_1)
    return stream.getvalue()


def brep_from_bytes(data: bytes) -> TopoDS_Shape:
    """A shape from BREP text we wrote ourselves (foreign files go through the sandboxed reader)."""
    shape = TopoDS_Shape()
    try:
        BRepTools.Read_s(shape, io.BytesIO(data), BRep_Builder())
    except OCC_FAILURES as exc:
        raise BridgeError(f"not a BREP shape: {exc}", "brep") from None
    if shape.IsNull():
        raise BridgeError("not a BREP shape (nothing was read)", "brep")
    return shape


def brep_geometry(brep: bytes) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """BREP text as kernel JSON: one NURBS face per B-rep face and its free edges as curves.

    Returns
    -------
    faces : list of dict
        :func:`faces_from_shape` as ``BSplineSurface.to_dict()``, in :func:`iter_faces` order.
    curves : list of dict
        :func:`curves_from_shape` (free edges) as ``BSplineCurve.to_dict()``.

    Plain dicts, so the result crosses the sandbox's pipe (see
    :func:`service.exchange.kernel_json.model_to_json`, which runs this on imported B-reps).
    """
    faces, curves, _ = brep_geometry_with_warnings(brep)
    return [face for face in faces if face is not None], curves


def brep_geometry_with_warnings(brep: bytes) -> tuple[list[dict[str, Any] | None], list[dict[str, Any]], list[str]]:
    """:func:`brep_geometry`, one face at a time: a face that cannot be converted fails alone.

    Returns
    -------
    faces : list of dict or None
        One entry per B-rep face in :func:`iter_faces` order; None for a face that could not be
        converted (the B-rep part keeps its exact geometry: STEP, IGES and BREP exports write it).
    curves : list of dict
    warnings : list of str
        One per face left out: its index and why.
    """
    from geometry import GeometryError

    shape = brep_from_bytes(brep)
    faces: list[dict[str, Any] | None] = []
    warnings: list[str] = []
    for index, face in enumerate(iter_faces(shape)):
        try:
            faces.append(face_to_surface(face).to_dict())
        except (BridgeError, GeometryError) as exc:
            faces.append(None)
            warnings.append(f"face {index} could not be converted to NURBS ({getattr(exc, 'message', exc)}): "
                            "left out of the JSON; the part keeps its exact B-rep face")
    failures: tuple[type[Exception], ...] = (BridgeError, GeometryError, *OCC_FAILURES)
    try:
        curves = [c.to_dict() for c in curves_from_shape(shape)]
    except failures as exc:
        curves = []
        warnings.append(f"the free edges could not be converted to NURBS ({exc}): left out of the JSON")
    return faces, curves, warnings
