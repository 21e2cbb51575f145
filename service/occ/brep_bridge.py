"""OpenCascade B-reps to kernel bodies (:class:`geometry.brep.BRepBody`) and back, topology and all.

OpenCascade to kernel: :func:`body_from_shape`
    Vertices, edges, faces, shells and solids are numbered by ``TopExp.MapShapes`` of the whole shape
    (``TopTools_IndexedMapOfShape``: one entry per shared sub-shape), so an edge bounding two faces is one
    kernel edge and each face's trims name it. Each face is converted on its own:

    - *directly* when its surface, its edges' 3D curves and its p-curves are B-splines, Bezier, planes,
      lines or trimmed pieces of these: conversions that keep every parameter, so a p-curve still
      addresses the points it did;
    - otherwise through ``BRepBuilderAPI_NurbsConvert`` of the face, which converts the surface, the 3D
      curves and the p-curves together (a cylinder's surface converted alone would turn its angle into a
      rational parameter and its p-curves would no longer match). How an edge's 3D curve is converted
      depends only on the edge, so every face bounding it gets the same curve; a face whose copy differs
      fails rather than disagree with its neighbours. NurbsConvert fits the p-curves of analytic faces
      (``ProjLib``), so such a face's area moves by what that fit does (measured: 6e-9 on the 1,206-face
      plate, 3e-8 on the corpus's conical part, exactly as OpenCascade's own whole-shape conversion); faces
      converted directly keep the source's geometry bit for bit.

    Periodic B-splines are made non-periodic (``SetNotPeriodic``, exact) and repeated over the parameters
    their trims or edges use (:func:`geometry.brep.unroll_periodic`); nothing is ever segmented, so the
    ``Geom_BSplineSurface::Segment`` failure of issue 13 (face bounds at or beyond the knot range of a
    periodic surface) cannot happen. A face that cannot be converted fails alone: it is listed in
    :attr:`BodyConversion.failures` with the reason, its shells lose it, edges only it used are dropped,
    and the caller keeps that face's exact OpenCascade geometry.

Kernel to OpenCascade: :func:`shape_from_body`
    ``BRep_Builder`` makes every vertex and edge once (its 3D curve and range, no curve for a degenerate
    edge), every face with wires of those edges and their p-curves (``UpdateEdge``; the two-p-curve form
    for a seam), then the shells and solids of the body; edges are SameRange and SameParameter as the body
    promises. The result is valid under ``BRepCheck_Analyzer`` when the body came from a valid shape.

Locations (instances) are applied: a located face gives kernel geometry in the global frame. A face met
both ways round in the shape (shared by two shells facing opposite ways), INTERNAL or EXTERNAL, without a
wire, or with a wire that is not a chain through shared vertices fails with its reason.

Cost: the 1,206-face plate of issue 14 reads in about 4-5 s of CPU, 61 % of it inside
``BRepBuilderAPI_NurbsConvert`` of its 1,202 analytic faces (2.5 ms a face; 5 ms a torus fillet), the rest
Python, the kernel's checks and some 430 other OCP calls a face (2006 wires, 5,624 trims, 2,812 edges;
``python -m bench report``). NurbsConvert of all those faces as one compound measured 10-20 % less but
would let one face's failure fail them all; converting faces in forked workers would need each face's
edges read once for all its neighbours (the reading is sequential). Back to OpenCascade in 0.3-0.5 s (a
shared two-core machine).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from OCP.BRep import BRep_Builder, BRep_Tool
from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert
from OCP.BRepTools import BRepTools_WireExplorer
from OCP.Geom import (
    Geom_BezierCurve,
    Geom_BezierSurface,
    Geom_BSplineCurve,
    Geom_BSplineSurface,
    Geom_Line,
    Geom_Plane,
    Geom_RectangularTrimmedSurface,
    Geom_TrimmedCurve,
)
from OCP.Geom2d import Geom2d_BezierCurve, Geom2d_BSplineCurve, Geom2d_Line, Geom2d_TrimmedCurve
from OCP.Geom2dConvert import Geom2dConvert
from OCP.GeomConvert import GeomConvert
from OCP.gp import gp_Pnt, gp_Pnt2d
from OCP.TColgp import TColgp_Array1OfPnt, TColgp_Array1OfPnt2d, TColgp_Array2OfPnt
from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal, TColStd_Array2OfReal
from OCP.TopAbs import (
    TopAbs_EDGE,
    TopAbs_FACE,
    TopAbs_FORWARD,
    TopAbs_REVERSED,
    TopAbs_SHELL,
    TopAbs_SOLID,
    TopAbs_VERTEX,
    TopAbs_WIRE,
)
from OCP.TopExp import TopExp, TopExp_Explorer
from OCP.TopLoc import TopLoc_Location
from OCP.TopoDS import (
    TopoDS,
    TopoDS_Compound,
    TopoDS_Edge,
    TopoDS_Face,
    TopoDS_Iterator,
    TopoDS_Shape,
    TopoDS_Shell,
    TopoDS_Solid,
    TopoDS_Vertex,
    TopoDS_Wire,
)
from OCP.TopTools import TopTools_IndexedMapOfShape

from geometry.brep import (
    BRepBody,
    Loop,
    TrimmedFace,
    check_face,
    check_orientation,
    curve_from_arrays,
    curves_from_arrays,
    following,
    loop_areas,
    surface_from_arrays,
    unroll_periodic,
)
from geometry.curve import BSplineCurve
from geometry.errors import GeometryError
from geometry.surface import BSplineSurface
from geometry.tolerances import DOMAIN_RTOL
from service.occ.failures import OCC_FAILURES

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Two faces' conversions of one shared edge agree when their control points differ by at most this
#: fraction of the edge's tolerance (they are the same computation on the same data, so in practice equal).
SHARED_EDGE_RTOL = 1e-3

#: A p-curve's range may differ from its edge's by this fraction of the range's scale and still count as
#: the same range (OpenCascade's SameRange, up to rounding); farther, the p-curve is reparametrized onto
#: the edge's range (an affine map of its knots, exact).
SAME_RANGE_RTOL = 1e-12


class ConversionError(ValueError):
    """A face or edge the bridge cannot represent in the kernel (the reason says why)."""


#: What converting one edge or face may raise: it fails alone, never the body.
_FACE_FAILURES: tuple[type[Exception], ...] = (ConversionError, GeometryError, *OCC_FAILURES)


@dataclass(frozen=True)
class FaceFailure:
    """A face of the source shape that stayed out of the body.

    Attributes
    ----------
    face : int
        Its index in ``TopExp.MapShapes(shape, TopAbs_FACE)`` order, from 0.
    reason : str
    """

    face: int
    reason: str


@dataclass(frozen=True)
class BodyConversion:
    """The result of :func:`body_from_shape`.

    Attributes
    ----------
    body : BRepBody
        The converted faces with their edges, vertices, shells and solids.
    source_faces : (n_faces,) int64
        ``source_faces[i]`` is the index (``TopExp.MapShapes`` order) of the shape's face that became
        ``body.faces[i]``.
    source_edges : (n_edges,) int64
        Likewise for edges.
    failures : tuple of FaceFailure
        The faces that could not be converted, each with its reason.
    """

    body: BRepBody
    source_faces: IntArray
    source_edges: IntArray
    failures: tuple[FaceFailure, ...]


# -- OpenCascade arrays -------------------------------------------------------------------------------------
def _reals(array: TColStd_Array1OfReal) -> FloatArray:
    return np.fromiter(array, dtype=np.float64, count=array.Length())


def _occ_knots(knots: FloatArray) -> tuple[TColStd_Array1OfReal, TColStd_Array1OfInteger]:
    """A full knot vector as OpenCascade's distinct knots and multiplicities (1-based).

    Runs of exactly equal knots: the kernel's checked constructors snap near-equal knots into runs, and
    knots read out of OpenCascade come back as OpenCascade had them.
    """
    values: list[float] = []
    counts: list[int] = []
    for knot in knots.tolist():
        if values and knot == values[-1]:
            counts[-1] += 1
        else:
            values.append(knot)
            counts.append(1)
    occ_values = TColStd_Array1OfReal(1, len(values))
    occ_multiplicities = TColStd_Array1OfInteger(1, len(values))
    for i, (value, count) in enumerate(zip(values, counts), start=1):
        occ_values.SetValue(i, value)
        occ_multiplicities.SetValue(i, count)
    return occ_values, occ_multiplicities


@dataclass
class _Spline:
    """A B-spline read out of OpenCascade, non-periodic (periodic ones come with their period)."""

    degree: int
    knots: FloatArray
    points: FloatArray
    weights: FloatArray | None
    periodic: bool

    def arrays(self) -> tuple[int, FloatArray, FloatArray, FloatArray | None]:
        return self.degree, self.knots, self.points, self.weights

    def cover(self, start: float, end: float) -> _Spline:
        """Repeated over the periods ``[start, end]`` needs (no-op for a non-periodic spline)."""
        if not self.periodic:
            return self
        knots, points, weights = unroll_periodic(self.degree, self.knots, self.points, self.weights, start, end)
        return _Spline(self.degree, knots, points, weights, False)


def _curve_data(spline: Any, dim: int) -> _Spline:
    """Degree, flat knots, poles and weights of a ``Geom_BSplineCurve`` / ``Geom2d_BSplineCurve`` (a copy).

    Element by element through the curve's own accessors: OpenCascade's array copies (``Poles()``,
    ``KnotSequence()``) cost more than the values, and iterating an OCP array of points is slower still
    (measured again on the corpus's B-spline edges: 11-17 us a curve this way, 13-30 us through
    ``KnotSequence()`` and ``Weights()`` with a counted ``np.fromiter``).
    """
    periodic = bool(spline.IsPeriodic())
    if periodic:
        spline = spline.Copy()
        spline.SetNotPeriodic()
    n = spline.NbPoles()
    points = np.array([spline.Pole(i).Coord() for i in range(1, n + 1)], dtype=np.float64).reshape(n, dim)
    weights = np.array([spline.Weight(i) for i in range(1, n + 1)], dtype=np.float64) if spline.IsRational() else None
    knots = []
    for i in range(1, spline.NbKnots() + 1):
        knots += [spline.Knot(i)] * spline.Multiplicity(i)
    return _Spline(spline.Degree(), np.array(knots, dtype=np.float64), points, weights, periodic)


def _as_bspline_curve(curve: Any, first: float, last: float, dim: int) -> Any:
    """``curve`` as a B-spline with the same parameters, or :class:`ConversionError` when that needs
    reparametrizing (conics and other analytic curves: those faces go through NurbsConvert)."""
    bspline, bezier, line, trimmed = (
        (Geom_BSplineCurve, Geom_BezierCurve, Geom_Line, Geom_TrimmedCurve) if dim == 3
        else (Geom2d_BSplineCurve, Geom2d_BezierCurve, Geom2d_Line, Geom2d_TrimmedCurve)
    )
    convert = GeomConvert.CurveToBSplineCurve_s if dim == 3 else Geom2dConvert.CurveToBSplineCurve_s
    while isinstance(curve, trimmed):
        curve = curve.BasisCurve()
    if isinstance(curve, bspline):
        return curve
    if isinstance(curve, bezier):
        return convert(curve)  # a Bezier is its own B-spline on [0, 1]
    if isinstance(curve, line):
        return convert(trimmed(curve, first, last))  # degree 1 on [first, last]: the same parameters
    raise ConversionError(f"a {type(curve).__name__} has no B-spline with the same parameters")


def _exact_curve(curve: Any) -> bool:
    """Whether :func:`_as_bspline_curve` converts ``curve`` without reparametrizing."""
    while isinstance(curve, (Geom_TrimmedCurve, Geom2d_TrimmedCurve)):
        curve = curve.BasisCurve()
    return isinstance(curve, (Geom_BSplineCurve, Geom_BezierCurve, Geom_Line, Geom2d_BSplineCurve,
                              Geom2d_BezierCurve, Geom2d_Line))


def _surface_data(surface: Any, uv_box: tuple[float, float, float, float]) -> tuple[_Spline, _Spline, FloatArray]:
    """The surface as a kernel-ready net: ``(u data, v data, net)``; ``u data.points`` is unused.

    ``uv_box`` (the p-curves' control-point box) bounds a plane; periodic directions are unrolled over it.
    """
    while isinstance(surface, Geom_RectangularTrimmedSurface):
        surface = surface.BasisSurface()
    if isinstance(surface, Geom_Plane):
        u0, u1, v0, v1 = uv_box
        surface = GeomConvert.SurfaceToBSplineSurface_s(Geom_RectangularTrimmedSurface(surface, u0, u1, v0, v1))
    elif isinstance(surface, Geom_BezierSurface):
        surface = GeomConvert.SurfaceToBSplineSurface_s(surface)
    elif not isinstance(surface, Geom_BSplineSurface):
        raise ConversionError(f"its surface is a {type(surface).__name__} after NURBS conversion")
    periodic_u, periodic_v = bool(surface.IsUPeriodic()), bool(surface.IsVPeriodic())
    if periodic_u or periodic_v:
        surface = surface.Copy()
        if periodic_u:
            surface.SetUNotPeriodic()
        if periodic_v:
            surface.SetVNotPeriodic()
    n_u, n_v = surface.NbUPoles(), surface.NbVPoles()
    net = np.array([surface.Pole(i, j).Coord() for i in range(1, n_u + 1) for j in range(1, n_v + 1)],
                   dtype=np.float64).reshape(n_u, n_v, 3)
    weights = None
    if surface.IsURational() or surface.IsVRational():
        weights = np.array([surface.Weight(i, j) for i in range(1, n_u + 1) for j in range(1, n_v + 1)],
                           dtype=np.float64).reshape(n_u, n_v)
    u = _Spline(surface.UDegree(), _reals(surface.UKnotSequence()), net, weights, periodic_u)
    u = u.cover(uv_box[0], uv_box[1])
    net, weights = u.points, u.weights
    v = _Spline(surface.VDegree(), _reals(surface.VKnotSequence()), net.transpose(1, 0, 2),
                None if weights is None else weights.T, periodic_v)
    v = v.cover(uv_box[2], uv_box[3])
    net = np.ascontiguousarray(v.points.transpose(1, 0, 2))
    weights = None if v.weights is None else np.ascontiguousarray(v.weights.T)
    return _Spline(u.degree, u.knots, net, weights, False), v, net


def _kernel_curve(data: _Spline, start: float, end: float) -> BSplineCurve:
    """The spline covering ``[start, end]`` as a kernel curve."""
    data = data.cover(start, end)
    return curve_from_arrays(data.degree, data.knots, data.points, data.weights)


def _fit_range(curve: BSplineCurve, first: float, last: float, what: str) -> tuple[float, float]:
    """``(first, last)`` clipped onto the curve's domain when outside by rounding only."""
    a, b = curve.domain
    slack = 1e3 * DOMAIN_RTOL * max(b - a, abs(a), abs(b))
    if first < a - slack or last > b + slack or not first < last:
        raise ConversionError(f"{what} range [{first!r}, {last!r}] leaves its curve's domain [{a!r}, {b!r}]")
    return max(first, a), min(last, b)


def _reparametrized(curve: BSplineCurve, source: tuple[float, float], target: tuple[float, float]) -> BSplineCurve:
    """``curve`` with ``source`` mapped affinely onto ``target``: its knots move, its points do not (exact).

    Knots at the ends of ``source`` land exactly on the ends of ``target``.
    """
    (a, b), (c, d) = source, target
    old = np.asarray(curve.knots)
    knots = c + (old - a) * ((d - c) / (b - a))
    knots[old == a] = c
    knots[old == b] = d
    return curve_from_arrays(curve.degree, knots, curve.control_points, curve.weights)


def _same_range(a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Whether two parameter ranges agree to rounding (``SAME_RANGE_RTOL`` of their scale)."""
    scale = max(abs(a[0]), abs(a[1]), abs(b[0]), abs(b[1]), a[1] - a[0])
    return max(abs(a[0] - b[0]), abs(a[1] - b[1])) <= SAME_RANGE_RTOL * scale


# -- OpenCascade to kernel ---------------------------------------------------------------------------------
def _shape_map(shape: TopoDS_Shape, kind: Any) -> TopTools_IndexedMapOfShape:
    found = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, kind, found)
    return found


def _children(shape: TopoDS_Shape) -> list[TopoDS_Shape]:
    out = []
    iterator = TopoDS_Iterator(shape)
    while iterator.More():
        out.append(iterator.Value())
        iterator.Next()
    return out


@dataclass
class _EdgeRead:
    """An edge as one face's conversion has it: its spline (``None``: degenerate), range and tolerance."""

    spline: _Spline | None
    first: float
    last: float
    tolerance: float


@dataclass
class _TrimRead:
    edge: int
    forward: bool
    spline: _Spline  # the p-curve, covering its range
    first: float
    last: float


@dataclass
class _FaceRead:
    """Everything one face contributes, read out of OpenCascade (arrays only; kernel values come later)."""

    reversed: bool
    surface: tuple[int, int, FloatArray, FloatArray, FloatArray, FloatArray | None]
    loops: list[list[_TrimRead]]
    tolerance: float
    edges: dict[int, _EdgeRead]
    vertex_tolerances: dict[int, float]


@dataclass
class _EdgeData:
    """A body edge: its kernel curve (``None``: degenerate), range and tolerance."""

    curve: BSplineCurve | None
    first: float
    last: float
    tolerance: float


class _Reader:
    """The state of one :func:`body_from_shape`: the shape's maps and the edges read so far."""

    def __init__(self, shape: TopoDS_Shape) -> None:
        self.faces = _shape_map(shape, TopAbs_FACE)
        self.edges = _shape_map(shape, TopAbs_EDGE)
        self.vertices = _shape_map(shape, TopAbs_VERTEX)
        n_v, n_e = self.vertices.Size(), self.edges.Size()
        vertices = [TopoDS.Vertex_s(self.vertices.FindKey(i)) for i in range(1, n_v + 1)]
        self.points = np.array([BRep_Tool.Pnt_s(v).Coord() for v in vertices], dtype=np.float64).reshape(n_v, 3)
        self.vertex_tolerances = np.array([BRep_Tool.Tolerance_s(v) for v in vertices], dtype=np.float64)
        ends = np.zeros((n_e, 2), dtype=np.int64)
        for e in range(n_e):
            edge = TopoDS.Edge_s(self.edges.FindKey(e + 1).Oriented(TopAbs_FORWARD))
            first, last = TopExp.FirstVertex_s(edge), TopExp.LastVertex_s(edge)
            if first.IsNull() or last.IsNull():
                ends[e] = -1
            else:
                ends[e] = (self.vertices.FindIndex(first) - 1, self.vertices.FindIndex(last) - 1)
        self.edge_vertices = ends
        #: the same as lists: the per-trim lookups below index them one value at a time
        self.edge_ends: list[list[int]] = ends.tolist()
        #: faces met both ways round (one face shared by two shells or solids facing opposite ways): a kernel
        #: face has one orientation, so these stay OpenCascade's
        self.two_faced: set[int] = set()
        seen: dict[int, Any] = {}
        explorer = TopExp_Explorer(shape, TopAbs_FACE)
        while explorer.More():
            occurrence = explorer.Current()
            explorer.Next()
            f = self.faces.FindIndex(occurrence) - 1
            if seen.setdefault(f, occurrence.Orientation()) != occurrence.Orientation():
                self.two_faced.add(f)
        #: the first reading of each edge; later faces must agree with it
        self.first_read: dict[int, _EdgeRead] = {}
        #: the kernel edges, built once every face is read
        self.edge_data: dict[int, _EdgeData] = {}

    # -- reading one face ---------------------------------------------------------------
    def read(self, index: int) -> _FaceRead:
        source = self.faces.FindKey(index + 1)
        orientation = source.Orientation()
        if orientation not in (TopAbs_FORWARD, TopAbs_REVERSED):
            raise ConversionError(f"it is {str(orientation).split('_')[-1]} (neither forward nor reversed)")
        if index in self.two_faced:
            raise ConversionError("it bounds two shells or solids facing opposite ways; a kernel face has one side")
        face = TopoDS.Face_s(source.Oriented(TopAbs_FORWARD))
        original_edges = _shape_map(face, TopAbs_EDGE)
        lookup = [self.edges.FindIndex(original_edges.FindKey(k)) - 1 for k in range(1, original_edges.Size() + 1)]
        if self._needs_conversion(face, original_edges):
            converter = BRepBuilderAPI_NurbsConvert(face, True)
            converted = TopoDS.Face_s(converter.Shape())
            local = TopTools_IndexedMapOfShape()
            for k in range(1, original_edges.Size() + 1):
                local.Add(converter.ModifiedShape(original_edges.FindKey(k)))
            face = TopoDS.Face_s(converted.Oriented(TopAbs_FORWARD))
        else:
            local = original_edges
        wires = [w for w in _children(face) if w.ShapeType() == TopAbs_WIRE]
        if not wires:
            raise ConversionError("it has no boundary (no wire)")
        edges: dict[int, _EdgeRead] = {}
        vertex_tolerances: dict[int, float] = {}
        loops = []
        for wire in wires:
            loop = []
            for e, forward, pcurve, (first, last), edge in self._wire(TopoDS.Wire_s(wire), face, local, lookup):
                if e not in edges:
                    edges[e] = self._edge(e, edge)
                    # a converted edge's vertices are copies: they pair with the source edge's by position
                    forward_edge = TopoDS.Edge_s(edge.Oriented(TopAbs_FORWARD))
                    for end, vertex in enumerate((TopExp.FirstVertex_s(forward_edge),
                                                  TopExp.LastVertex_s(forward_edge))):
                        at = self.edge_ends[e][end]
                        vertex_tolerances[at] = max(vertex_tolerances.get(at, 0.0), BRep_Tool.Tolerance_s(vertex))
                spline = _curve_data(_as_bspline_curve(pcurve, first, last, 2), 2).cover(first, last)
                loop.append(_TrimRead(e, forward, spline, first, last))
            loops.append(loop)
        u, v, net = _surface_data(BRep_Tool.Surface_s(face), _uv_box(loops))
        return _FaceRead(orientation == TopAbs_REVERSED, (u.degree, v.degree, u.knots, v.knots, net, u.weights),
                         loops, BRep_Tool.Tolerance_s(face), edges, vertex_tolerances)

    def _wire(self, wire: TopoDS_Wire, face: TopoDS_Face, local: TopTools_IndexedMapOfShape,
              lookup: list[int]) -> list[tuple[int, bool, Any, tuple[float, float], TopoDS_Edge]]:
        """The wire's trims in order: (source edge, forward, p-curve, p-curve range, edge).

        The stored order when it already chains through shared vertices (OpenCascade's readers and
        builders store wires so); ``BRepTools_WireExplorer``'s otherwise (a reversed wire, edges stored
        out of order).
        """
        stored = [TopoDS.Edge_s(edge) for edge in _children(wire)]
        if not stored:
            raise ConversionError("a wire has no edges")
        trims = self._trims(stored, face, local, lookup)
        if not self._chained(trims):
            explorer = BRepTools_WireExplorer(wire, face)
            ordered = []
            while explorer.More():
                ordered.append(explorer.Current())
                explorer.Next()
            if len(ordered) != len(stored):
                raise ConversionError("a wire is not a simple chain of edges (it branches or has internal edges)")
            trims = self._trims(ordered, face, local, lookup)
        return trims

    def _trims(self, edges: list[TopoDS_Edge], face: TopoDS_Face, local: TopTools_IndexedMapOfShape,
               lookup: list[int]) -> list[tuple[int, bool, Any, tuple[float, float], TopoDS_Edge]]:
        trims = []
        for edge in edges:
            orientation = edge.Orientation()
            if orientation not in (TopAbs_FORWARD, TopAbs_REVERSED):
                raise ConversionError(f"an edge of its wire is {str(orientation).split('_')[-1]}")
            k = local.FindIndex(edge)
            if k == 0:
                raise ConversionError("an edge of its wire is not one of its edges")
            pcurve = BRep_Tool.CurveOnSurface_s(edge, face, 0.0, 0.0)
            if pcurve is None:
                raise ConversionError(f"edge {lookup[k - 1]} has no p-curve on it")
            trims.append((lookup[k - 1], orientation == TopAbs_FORWARD, pcurve, BRep_Tool.Range_s(edge, face), edge))
        return trims

    def _chained(self, trims: list[tuple[int, bool, Any, tuple[float, float], TopoDS_Edge]]) -> bool:
        """Whether each trim ends at the vertex the next one starts from."""
        ends = self.edge_ends
        firsts = [ends[e][0 if forward else 1] for e, forward, *_ in trims]
        lasts = [ends[e][1 if forward else 0] for e, forward, *_ in trims]
        return lasts == firsts[1:] + firsts[:1]

    def _needs_conversion(self, face: TopoDS_Face, edges: TopTools_IndexedMapOfShape) -> bool:
        surface = BRep_Tool.Surface_s(face)
        while isinstance(surface, Geom_RectangularTrimmedSurface):
            surface = surface.BasisSurface()
        if not isinstance(surface, (Geom_BSplineSurface, Geom_BezierSurface, Geom_Plane)):
            return True
        for k in range(1, edges.Size() + 1):
            edge = TopoDS.Edge_s(edges.FindKey(k))
            if not BRep_Tool.Degenerated_s(edge):
                curve = BRep_Tool.Curve_s(edge, 0.0, 0.0)
                if curve is None or not _exact_curve(curve):
                    return True
            for orientation in (TopAbs_FORWARD, TopAbs_REVERSED):
                pcurve = BRep_Tool.CurveOnSurface_s(TopoDS.Edge_s(edge.Oriented(orientation)), face, 0.0, 0.0)
                if pcurve is None or not _exact_curve(pcurve):
                    return True
        return False

    def _edge(self, e: int, edge: TopoDS_Edge) -> _EdgeRead:
        """The edge's 3D curve and range as this face's conversion has them; an earlier face's reading when
        the two agree (NurbsConvert of every face bounding the edge converts it alike)."""
        forward = TopoDS.Edge_s(edge.Oriented(TopAbs_FORWARD))
        tolerance = BRep_Tool.Tolerance_s(forward)
        if self.edge_ends[e][0] < 0:
            raise ConversionError(f"edge {e} lacks a vertex")
        first, last = BRep_Tool.Range_s(forward)
        taken = self.first_read.get(e)
        if BRep_Tool.Degenerated_s(forward):
            mine = _EdgeRead(None, first, last, tolerance)
        else:
            curve = BRep_Tool.Curve_s(forward, 0.0, 0.0)
            if curve is None:
                raise ConversionError(f"edge {e} has no 3D curve")
            spline = _curve_data(_as_bspline_curve(curve, first, last, 3), 3).cover(first, last)
            if taken is not None and taken.spline is not None and _same_data(taken.spline, spline, tolerance):
                spline = taken.spline
            mine = _EdgeRead(spline, first, last, tolerance)
        if taken is not None:
            if (taken.spline is None) != (mine.spline is None):
                raise ConversionError(f"its conversion makes edge {e} degenerate where another face's does not")
            if mine.spline is not taken.spline:
                raise ConversionError(f"its conversion gives the shared edge {e} another 3D curve than its neighbour's")
            if not _same_range((first, last), (taken.first, taken.last)):
                raise ConversionError(f"its conversion gives edge {e} the range [{first!r}, {last!r}], another "
                                      f"face's [{taken.first!r}, {taken.last!r}]")
            mine.first, mine.last = taken.first, taken.last  # equal to rounding: NurbsConvert projects again
        return mine

    def take(self, read: _FaceRead) -> None:
        """Keep the face's edge readings (the first of each edge; the largest tolerance)."""
        for e, edge in read.edges.items():
            taken = self.first_read.get(e)
            if taken is None:
                self.first_read[e] = _EdgeRead(edge.spline, edge.first, edge.last, edge.tolerance)
            else:
                taken.tolerance = max(taken.tolerance, edge.tolerance)
        for v, tolerance in read.vertex_tolerances.items():
            self.vertex_tolerances[v] = max(self.vertex_tolerances[v], tolerance)

    # -- building and checking ---------------------------------------------------------------------------
    def build_edges(self) -> dict[int, str]:
        """Kernel curves for every edge read, all in one bulk construction; the edges that fail, with why."""
        pending = [e for e, read in self.first_read.items() if read.spline is not None]
        curves = _bulk(pending, lambda e: self.first_read[e].spline.arrays(), 3)  # type: ignore[union-attr]
        failed: dict[int, str] = {}
        for e, read in self.first_read.items():
            curve = None
            if read.spline is not None:
                built = curves[e]
                if isinstance(built, str):
                    failed[e] = built
                    continue
                curve = built
                try:
                    read.first, read.last = _fit_range(curve, read.first, read.last, f"edge {e}")
                except ConversionError as exc:
                    failed[e] = str(exc)
                    continue
            self.edge_data[e] = _EdgeData(curve, read.first, read.last, read.tolerance)
        return failed

    def junctions(self, face: TrimmedFace, read: _FaceRead) -> tuple[list[FloatArray], list[FloatArray]]:
        """Tolerances and vertex positions at each junction of each loop of ``face`` (as :class:`BRepBody`
        checks them); ``face`` still numbers edges as the source shape does."""
        tolerances, points = [], []
        for loop in face.loops:
            edges = loop.edges.tolist()
            ends = self.edge_vertices[edges]
            last = np.where(loop.forward, ends[:, 1], ends[:, 0])
            if not self._chained([(e, f) for e, f in zip(edges, loop.forward.tolist())]):  # type: ignore[misc]
                raise ConversionError("its wire is not connected through shared vertices")
            vertex_tol = np.maximum(self.vertex_tolerances[last],
                                    [read.vertex_tolerances.get(int(v), 0.0) for v in last.tolist()])
            edge_tol = np.array([max(read.edges[e].tolerance, self.edge_data[e].tolerance) for e in edges])
            tolerances.append(vertex_tol + np.maximum(edge_tol, following(edge_tol)))
            points.append(self.points[last])
        return tolerances, points


def _same_data(a: _Spline, b: _Spline, tolerance: float) -> bool:
    """Whether two readings of an edge are the same spline (knots to rounding, points within the shared-edge
    bound)."""
    if a.degree != b.degree or a.knots.shape != b.knots.shape or a.points.shape != b.points.shape:
        return False
    if (a.weights is None) != (b.weights is None):
        return False
    if np.array_equal(a.knots, b.knots) and np.array_equal(a.points, b.points) and (
            a.weights is None or np.array_equal(a.weights, b.weights)):  # type: ignore[arg-type]
        return True  # the usual case: the same conversion of the same edge, bit for bit
    return (
        float(np.max(np.abs(a.knots - b.knots))) <= SAME_RANGE_RTOL * (1 + float(np.abs(b.knots).max()))
        and float(np.max(np.abs(a.points - b.points))) <= SHARED_EDGE_RTOL * tolerance
        and (a.weights is None or float(np.max(np.abs(a.weights - b.weights))) <= 1e-12)  # type: ignore[operator]
    )


def _uv_box(loops: Sequence[Sequence[_TrimRead]]) -> tuple[float, float, float, float]:
    """The box of the p-curves' control points (of the periods their ranges use)."""
    points = np.concatenate([trim.spline.points for loop in loops for trim in loop])
    low, high = points.min(axis=0), points.max(axis=0)
    return float(low[0]), float(high[0]), float(low[1]), float(high[1])


def _bulk(keys: Sequence[Any], arrays: Any, dim: int) -> dict[Any, BSplineCurve | str]:
    """Kernel curves for ``keys`` (``arrays(key)`` gives degree, knots, points, weights) in one
    :func:`curves_from_arrays`; should it refuse one, each is built alone and a refusal is its reason."""
    items = [arrays(key) for key in keys]
    try:
        return dict(zip(keys, curves_from_arrays(items, dim)))
    except GeometryError:
        out: dict[Any, BSplineCurve | str] = {}
        for key, item in zip(keys, items):
            try:
                out[key] = curve_from_arrays(*item)
            except GeometryError as exc:
                out[key] = exc.message
        return out


def body_from_shape(shape: TopoDS_Shape) -> BodyConversion:
    """Every face of ``shape`` as kernel NURBS with its trims, sharing edges as the shape does.

    Parameters
    ----------
    shape : TopoDS_Shape
        A solid, shell, face or compound (an assembly's located parts become separate geometry).

    Returns
    -------
    BodyConversion
        The body (valid as :class:`BRepBody` checks it), which source face and edge each of its faces and
        edges came from, and the faces that failed with their reasons.

    Notes
    -----
    Four passes, so the work per curve is a handful of array operations: read every face out of
    OpenCascade (converting the ones that need it), build every kernel curve in two bulk constructions,
    check each face (closure, vertices, domain), then every loop's direction in one batched quadrature.
    """
    reader = _Reader(shape)
    failures: dict[int, str] = {}
    reads: dict[int, _FaceRead] = {}
    for index in range(reader.faces.Size()):
        try:
            read = reader.read(index)
        except (ConversionError, GeometryError) as exc:
            failures[index] = str(exc)
            continue
        except OCC_FAILURES as exc:
            failures[index] = f"OpenCascade: {type(exc).__name__}: {exc}"
            continue
        reader.take(read)
        reads[index] = read
    broken_edges = reader.build_edges()
    trims = [(index, i, k) for index, read in reads.items() for i, loop in enumerate(read.loops)
             for k in range(len(loop))]
    pcurves = _bulk(trims, lambda key: reads[key[0]].loops[key[1]][key[2]].spline.arrays(), 2)
    converted: dict[int, TrimmedFace] = {}
    for index, read in reads.items():
        try:
            face = _kernel_face(index, read, reader, pcurves, broken_edges)
            tolerances, points = reader.junctions(face, read)
            check_face(face, tolerances, f"face {index}", points, orientation=False)
        except (ConversionError, GeometryError) as exc:
            failures[index] = str(exc)
            continue
        converted[index] = face
    # the loops' directions: every trim of every face in one batched quadrature
    loop_areas([loop for face in converted.values() for loop in face.loops])
    for index in list(converted):
        try:
            converted[index] = _outer_first(converted[index])
            check_orientation(converted[index], f"face {index}")
        except (ConversionError, GeometryError) as exc:
            failures[index] = str(exc)
            del converted[index]
    free = _free_edges(reader, shape)
    listed = tuple(FaceFailure(index, failures[index]) for index in sorted(failures))
    return _assemble(reader, shape, converted, free, listed)


def _kernel_face(index: int, read: _FaceRead, reader: _Reader, pcurves: dict[Any, BSplineCurve | str],
                 broken_edges: dict[int, str]) -> TrimmedFace:
    """The kernel face (edges numbered as in the source shape), loops in the wires' order."""
    surface = surface_from_arrays(*read.surface)
    loops = []
    for i, trims in enumerate(read.loops):
        curves, ranges = [], []
        for k, trim in enumerate(trims):
            if trim.edge in broken_edges:
                raise ConversionError(f"its edge {trim.edge} cannot be built: {broken_edges[trim.edge]}")
            curve = pcurves[(index, i, k)]
            if isinstance(curve, str):
                raise ConversionError(f"the p-curve of its edge {trim.edge} cannot be built: {curve}")
            first, last = _fit_range(curve, trim.first, trim.last, f"the p-curve of edge {trim.edge}")
            edge = reader.edge_data[trim.edge]
            if (first, last) != (edge.first, edge.last):  # SameRange up to rounding, or not at all: move the knots
                curve = _reparametrized(curve, (first, last), (edge.first, edge.last))
            curves.append(curve)
            ranges.append((edge.first, edge.last))
        forward = np.array([trim.forward for trim in trims], dtype=bool)
        edges = np.array([trim.edge for trim in trims], dtype=np.int64)
        loops.append(Loop.construct_fast(tuple(curves), np.array(ranges), forward, edges))
    return TrimmedFace.construct_fast(surface, tuple(loops), read.reversed, read.tolerance)


def _outer_first(face: TrimmedFace) -> TrimmedFace:
    """``face`` with its one counter-clockwise loop first (its areas already computed in bulk)."""
    outer = np.flatnonzero(face.loop_areas() > 0)
    if outer.size != 1:
        raise ConversionError(f"it has {outer.size} counter-clockwise loops in (u, v), not one outer loop")
    if outer[0] == 0:
        return face
    order = [int(outer[0])] + [i for i in range(len(face.loops)) if i != outer[0]]
    return TrimmedFace.construct_fast(face.surface, tuple(face.loops[i] for i in order), face.reversed,
                                      face.tolerance)


def _free_edges(reader: _Reader, shape: TopoDS_Shape) -> set[int]:
    """Edges that bound no face (wire geometry): their curves need no p-curve, so any exact conversion does."""
    found: set[int] = set()
    explorer = TopExp_Explorer(shape, TopAbs_EDGE, TopAbs_FACE)
    while explorer.More():
        edge = TopoDS.Edge_s(explorer.Current().Oriented(TopAbs_FORWARD))
        explorer.Next()
        e = reader.edges.FindIndex(edge) - 1
        if e in reader.first_read or BRep_Tool.Degenerated_s(edge) or reader.edge_vertices[e, 0] < 0:
            continue
        curve = BRep_Tool.Curve_s(edge, 0.0, 0.0)
        if curve is None:
            continue
        first, last = BRep_Tool.Range_s(edge)
        try:
            spline = curve if _exact_curve(curve) else GeomConvert.CurveToBSplineCurve_s(
                Geom_TrimmedCurve(curve, first, last))
            if not _exact_curve(curve):
                first, last = spline.FirstParameter(), spline.LastParameter()
            kernel = _kernel_curve(_curve_data(_as_bspline_curve(spline, first, last, 3), 3), first, last)
            first, last = _fit_range(kernel, first, last, f"edge {e}")
        except _FACE_FAILURES:
            continue
        reader.edge_data[e] = _EdgeData(kernel, first, last, BRep_Tool.Tolerance_s(edge))
        found.add(e)
    return found


def _assemble(reader: _Reader, shape: TopoDS_Shape, converted: dict[int, TrimmedFace], free: set[int],
              failures: tuple[FaceFailure, ...]) -> BodyConversion:
    """Renumber what converted (edges only failed faces used are dropped) and build the body."""
    used = {int(e) for face in converted.values() for loop in face.loops for e in loop.edges.tolist()}
    kept_edges = sorted(used | free)
    edge_index = {e: i for i, e in enumerate(kept_edges)}
    used_vertices = sorted({int(v) for e in kept_edges for v in reader.edge_vertices[e]})
    vertex_index = np.full(len(reader.points), -1, dtype=np.int64)
    vertex_index[used_vertices] = np.arange(len(used_vertices))
    source_faces = sorted(converted)
    face_index = {f: i for i, f in enumerate(source_faces)}
    if kept_edges == list(range(reader.edges.Size())):
        faces = tuple(converted[f] for f in source_faces)
    else:
        faces = tuple(
            TrimmedFace.construct_fast(
                face.surface,
                tuple(loop.with_edges([edge_index[e] for e in loop.edges.tolist()]) for loop in face.loops),
                face.reversed,
                face.tolerance,
            )
            for face in (converted[f] for f in source_faces)
        )
    shells_map = _shape_map(shape, TopAbs_SHELL)
    shells: list[IntArray] = []
    shell_index: dict[int, int] = {}
    for s in range(1, shells_map.Size() + 1):
        members = _members(shells_map.FindKey(s), TopAbs_FACE, reader.faces, face_index)
        if members:
            shell_index[s - 1] = len(shells)
            shells.append(np.array(members, dtype=np.int64))
    solids_map = _shape_map(shape, TopAbs_SOLID)
    solids = []
    for s in range(1, solids_map.Size() + 1):
        members = _members(solids_map.FindKey(s), TopAbs_SHELL, shells_map, shell_index)
        if members:
            solids.append(np.array(members, dtype=np.int64))
    data = [reader.edge_data[e] for e in kept_edges]
    body = BRepBody.construct_fast(
        vertices=reader.points[used_vertices].reshape(-1, 3),
        vertex_tolerances=reader.vertex_tolerances[used_vertices],
        edge_curves=tuple(d.curve for d in data),
        edge_ranges=np.array([(d.first, d.last) for d in data], dtype=np.float64).reshape(-1, 2),
        edge_vertices=vertex_index[reader.edge_vertices[kept_edges]].reshape(-1, 2),
        edge_tolerances=np.array([d.tolerance for d in data], dtype=np.float64),
        faces=faces,
        shells=shells,
        solids=solids,
    )
    return BodyConversion(body, np.array(source_faces, dtype=np.int64), np.array(kept_edges, dtype=np.int64),
                          failures)


def _members(parent: TopoDS_Shape, kind: Any, source: TopTools_IndexedMapOfShape, index: dict[int, int]) -> list[int]:
    """Indices (in the body) of the distinct sub-shapes of ``kind`` under ``parent`` that were converted."""
    out: list[int] = []
    explorer = TopExp_Explorer(parent, kind)
    while explorer.More():
        i = index.get(source.FindIndex(explorer.Current()) - 1)
        explorer.Next()
        if i is not None and i not in out:
            out.append(i)
    return out


# -- kernel to OpenCascade ---------------------------------------------------------------------------------------
def _occ_curve(curve: BSplineCurve) -> Any:
    """The kernel curve as a ``Geom_BSplineCurve`` (3D) or ``Geom2d_BSplineCurve`` (a p-curve), non-periodic,
    with the same knots, control points and weights."""
    curve = curve.clamp()
    values, multiplicities = _occ_knots(np.asarray(curve.knots))
    n = curve.n_control
    kind, array, point = ((Geom_BSplineCurve, TColgp_Array1OfPnt, gp_Pnt) if curve.dim == 3
                          else (Geom2d_BSplineCurve, TColgp_Array1OfPnt2d, gp_Pnt2d))
    poles = array(1, n)
    for i, coordinates in enumerate(np.asarray(curve.control_points).tolist(), start=1):
        poles.SetValue(i, point(*coordinates))
    if curve.weights is None:
        return kind(poles, values, multiplicities, curve.degree, False)
    weights = TColStd_Array1OfReal(1, n)
    for i, w in enumerate(np.asarray(curve.weights).tolist(), start=1):
        weights.SetValue(i, w)
    return kind(poles, weights, values, multiplicities, curve.degree, False)


def _occ_surface(surface: BSplineSurface) -> Geom_BSplineSurface:
    surface = surface.clamp()
    u_values, u_multiplicities = _occ_knots(np.asarray(surface.knots_u))
    v_values, v_multiplicities = _occ_knots(np.asarray(surface.knots_v))
    n_u, n_v = surface.n_control_u, surface.n_control_v
    poles = TColgp_Array2OfPnt(1, n_u, 1, n_v)
    for k, (x, y, z) in enumerate(np.asarray(surface.control_points).reshape(-1, 3).tolist()):
        poles.SetValue(k // n_v + 1, k % n_v + 1, gp_Pnt(x, y, z))
    degrees = (surface.degree_u, surface.degree_v)
    if surface.weights is None:
        return Geom_BSplineSurface(poles, u_values, v_values, u_multiplicities, v_multiplicities, *degrees,
                                   False, False)
    weights = TColStd_Array2OfReal(1, n_u, 1, n_v)
    for k, w in enumerate(np.asarray(surface.weights).reshape(-1).tolist()):
        weights.SetValue(k // n_v + 1, k % n_v + 1, w)
    return Geom_BSplineSurface(poles, weights, u_values, v_values, u_multiplicities, v_multiplicities, *degrees,
                               False, False)


def shape_from_body(body: BRepBody) -> TopoDS_Shape:
    """The body as an OpenCascade shape with the same topology.

    Returns
    -------
    TopoDS_Shape
        The solid when the body is one solid and nothing else; otherwise a compound of its solids, the
        shells in no solid, the faces in no shell and the edges no face uses.
    """
    return shape_and_faces_from_body(body)[0]


def shape_and_faces_from_body(body: BRepBody) -> tuple[TopoDS_Shape, list[TopoDS_Face]]:
    """:func:`shape_from_body` and the shape's face made from each body face (``faces[i]`` from ``body.faces[i]``)."""
    builder = BRep_Builder()
    vertices = []
    for (x, y, z), tolerance in zip(body.vertices.tolist(), body.vertex_tolerances.tolist()):
        vertex = TopoDS_Vertex()
        builder.MakeVertex(vertex, gp_Pnt(x, y, z), tolerance)
        vertices.append(vertex)
    edges = []
    for e, curve in enumerate(body.edge_curves):
        edge = TopoDS_Edge()
        tolerance = float(body.edge_tolerances[e])
        if curve is None:
            builder.MakeEdge(edge)
            builder.Degenerated(edge, True)
        else:
            builder.MakeEdge(edge, _occ_curve(curve), tolerance)
        start, end = (int(v) for v in body.edge_vertices[e])
        builder.Add(edge, vertices[start].Oriented(TopAbs_FORWARD))
        builder.Add(edge, vertices[end].Oriented(TopAbs_REVERSED))
        edges.append(edge)
    faces = []
    for face in body.faces:
        occ_face = TopoDS_Face()
        builder.MakeFace(occ_face, _occ_surface(face.surface), TopLoc_Location(), face.tolerance)
        pcurves: dict[int, dict[bool, Any]] = {}
        for loop in face.loops:
            for curve, e, forward in zip(loop.curves, loop.edges.tolist(), loop.forward.tolist()):
                pcurves.setdefault(e, {})[forward] = _occ_curve(curve)
        for e, by_sense in pcurves.items():
            tolerance = float(body.edge_tolerances[e])
            if len(by_sense) == 2:  # a seam: the p-curve of the edge used FORWARD first
                builder.UpdateEdge(edges[e], by_sense[True], by_sense[False], occ_face, tolerance)
            else:
                builder.UpdateEdge(edges[e], next(iter(by_sense.values())), occ_face, tolerance)
        for loop in face.loops:
            wire = TopoDS_Wire()
            builder.MakeWire(wire)
            for e, forward in zip(loop.edges.tolist(), loop.forward.tolist()):
                builder.Add(wire, edges[e].Oriented(TopAbs_FORWARD if forward else TopAbs_REVERSED))
            wire.Closed(True)
            builder.Add(occ_face, wire)
        faces.append(occ_face.Oriented(TopAbs_REVERSED if face.reversed else TopAbs_FORWARD))
    for e, edge in enumerate(edges):
        builder.Range(edge, float(body.edge_ranges[e, 0]), float(body.edge_ranges[e, 1]))
        builder.SameRange(edge, True)
        builder.SameParameter(edge, True)
    shells = []
    for members in body.shells:
        shell = TopoDS_Shell()
        builder.MakeShell(shell)
        for f in members.tolist():
            builder.Add(shell, faces[f])
        shell.Closed(BRep_Tool.IsClosed_s(shell))
        shells.append(shell)
    solids = []
    for members in body.solids:
        solid = TopoDS_Solid()
        builder.MakeSolid(solid)
        for s in members.tolist():
            builder.Add(solid, shells[s])
        solids.append(solid)
    parts: list[TopoDS_Shape] = [*solids, *(shells[s] for s in body.free_shells().tolist()),
                                 *(faces[f] for f in body.free_faces().tolist()),
                                 *(edges[e] for e in body.free_edges().tolist())]
    if len(parts) == 1:
        return parts[0], faces
    compound = TopoDS_Compound()
    builder.MakeCompound(compound)
    for part in parts:
        builder.Add(compound, part)
    return compound, faces
