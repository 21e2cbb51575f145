"""OpenCascade shapes to kernel B-rep bodies and back (service/occ/brep_bridge.py).

Oracles: closed-form volumes and areas of bodies built in the kernel (boxes with holes, cylinders, cones,
spheres, tori); OpenCascade's own ``BRepGProp`` (adaptive, 1e-10), ``BRepCheck_Analyzer`` and
``TopExp.MapShapes`` counts on the source shapes, read here with the plain ``STEPControl_Reader`` /
``IGESControl_Reader`` / ``BRepTools.Read``; and OpenCascade's own whole-shape
``BRepBuilderAPI_NurbsConvert`` (the NURBS form of the source the round trip must reproduce).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from brep_bodies import SMOOTH_KINDS, box, cone, cylinder, drum, known_bodies, sphere, torus
from hypothesis import given, settings
from OCP.BRep import BRep_Builder, BRep_Tool
from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert
from OCP.BRepCheck import BRepCheck_Analyzer
from OCP.BRepGProp import BRepGProp
from OCP.BRepTools import BRepTools
from OCP.Geom import Geom_BSplineCurve, Geom_BSplineSurface
from OCP.Geom2d import Geom2d_BSplineCurve
from OCP.gp import gp_Pnt, gp_Pnt2d, gp_Vec
from OCP.GProp import GProp_GProps
from OCP.Standard import Standard_DomainError
from OCP.TColgp import TColgp_Array1OfPnt2d, TColgp_Array2OfPnt
from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal
from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_FORWARD, TopAbs_INTERNAL, TopAbs_REVERSED, TopAbs_SHELL
from OCP.TopExp import TopExp
from OCP.TopLoc import TopLoc_Location
from OCP.TopoDS import (
    TopoDS,
    TopoDS_Compound,
    TopoDS_Edge,
    TopoDS_Face,
    TopoDS_Shape,
    TopoDS_Shell,
    TopoDS_Vertex,
    TopoDS_Wire,
)
from OCP.TopTools import TopTools_IndexedMapOfShape
from shared_corpus import CORPUS
from test_corpus import independent_shape as read

from geometry.brep import BRepBody
from service.occ.brep_bridge import body_from_shape, shape_from_body

FILES = sorted(p.name for p in CORPUS.glob("*") if p.suffix.lower() in (".step", ".stp", ".igs", ".iges", ".brep")) \
    if CORPUS.is_dir() else []

#: Round trip against OpenCascade's own NURBS form of the source: the same data, so rounding only.
ROUND_TRIP_RTOL = 1e-9


def properties(shape: TopoDS_Shape) -> tuple[float, float]:
    """Volume and area, adaptive (NOTES.md: the default form is 0.44 % off on a rational torus)."""
    volume, area = GProp_GProps(), GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, volume, 1e-10, False)
    BRepGProp.SurfaceProperties_s(shape, area, 1e-10)
    return volume.Mass(), area.Mass()


def count(shape: TopoDS_Shape, kind) -> int:
    found = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, kind, found)
    return found.Size()


def relative(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def json_round_trip(body: BRepBody) -> BRepBody:
    """Through the wire format and its full validation."""
    return BRepBody.from_dict(json.loads(json.dumps(body.to_dict())))


# -- kernel bodies to OpenCascade: exact volumes and areas ------------------------------------------------------
def assert_same_geometry(body: BRepBody, shape: TopoDS_Shape) -> None:
    """Each face of ``shape`` has the kernel face's surface (points at a grid of parameters), in order."""
    faces = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, TopAbs_FACE, faces)
    assert faces.Size() == body.n_faces
    for f, face in enumerate(body.faces):
        occ = BRep_Tool.Surface_s(TopoDS.Face_s(faces.FindKey(f + 1)))
        (u0, u1), (v0, v1) = face.surface.domain_u, face.surface.domain_v
        u, v = np.meshgrid(np.linspace(u0, u1, 7), np.linspace(v0, v1, 5))
        expected = face.surface.evaluate(u.ravel(), v.ravel())
        got = np.array([occ.Value(float(a), float(b)).Coord() for a, b in zip(u.ravel(), v.ravel())])
        assert np.allclose(got, expected, rtol=0, atol=1e-12 * (1 + np.abs(expected).max()))


KNOWN = {
    "box": lambda: box(), "reversed box": lambda: box(transposed=[True, False, True, False, True, True]),
    "holed box": lambda: box(hole=(1.0, 1.5, 0.5)), "holed reversed box": lambda: box(hole=(0.7, 2.0, 0.4),
                                                                                       transposed=[True] * 6),
    "drum": lambda: drum(), "sphere": lambda: sphere(), "torus": lambda: torus(),
    "one-face cylinder": lambda: cylinder(1.0, 2.0), "one-face cone": lambda: cone(1.0, 3.0),
}


def check_exact_solid(known) -> TopoDS_Shape:
    """The body as OpenCascade: valid, the same counts and surfaces, the closed-form volume and area."""
    shape = shape_from_body(known.body)
    assert BRepCheck_Analyzer(shape).IsValid()
    assert (count(shape, TopAbs_FACE), count(shape, TopAbs_EDGE)) == (known.body.n_faces, known.body.n_edges)
    assert_same_geometry(known.body, shape)
    volume, area = properties(shape)
    assert volume == pytest.approx(known.volume, rel=1e-9)
    assert area == pytest.approx(known.area, rel=1e-9)
    return shape


@pytest.mark.parametrize("name", sorted(KNOWN))
def test_kernel_bodies_become_valid_solids_of_the_exact_volume(name):
    known = KNOWN[name]()
    back = body_from_shape(check_exact_solid(known))
    assert not back.failures
    assert (back.body.n_faces, back.body.n_edges, back.body.n_vertices) == (
        known.body.n_faces, known.body.n_edges, known.body.n_vertices)
    assert back.body.is_closed(0)
    assert back.body.seams.sum() == known.body.seams.sum()
    assert back.body.degenerate.sum() == known.body.degenerate.sum()


@given(known_bodies(SMOOTH_KINDS))
@settings(max_examples=25)
def test_random_kernel_bodies_round_trip_through_opencascade(known):
    shape = check_exact_solid(known)
    back = body_from_shape(shape)
    assert not back.failures
    again = shape_from_body(json_round_trip(back.body))
    assert BRepCheck_Analyzer(again).IsValid()
    assert properties(again) == pytest.approx(properties(shape), rel=1e-12)


@given(known_bodies(("cylinder", "cone")))
@settings(max_examples=10)
def test_one_face_primitives_with_bent_profiles_round_trip_too(known):
    shape = shape_from_body(known.body)
    assert BRepCheck_Analyzer(shape).IsValid()
    assert_same_geometry(known.body, shape)
    back = json_round_trip(body_from_shape(shape).body)
    assert (back.n_faces, back.n_edges, int(back.degenerate.sum()), int(back.seams.sum())) == (1, 3, 2, 1)
    assert_same_geometry(back, shape_from_body(back))
    assert back.faces[0].surface.signed_volume() == pytest.approx(known.volume, rel=1e-12)  # the kernel's own


@pytest.mark.xfail(strict=True, reason="OpenCascade's adaptive BRepGProp does not converge across the C0 knots "
                   "at 1/3 and 2/3 of a one-face cylinder's profile: 7e-7 off at any eps (the kernel's Gauss "
                   "quadrature per knot span is exact)")
def test_canary_brepgprop_integrates_a_face_with_interior_c0_knots():
    known = cylinder(1.0, 1.0)
    assert known.body.faces[0].surface.signed_volume() == pytest.approx(math.pi, rel=1e-14)
    volume, _ = properties(shape_from_body(known.body))
    assert volume == pytest.approx(math.pi, rel=1e-9)


# -- the periodic B-spline surface of issue 13 -------------------------------------------------------------------
def periodic_surface() -> Geom_BSplineSurface:
    """A wavy tube: periodic cubic in u (period 8, knots 0..8), linear in v over [0, 1]."""
    count = 8
    poles = TColgp_Array2OfPnt(1, count, 1, 2)
    for i in range(count):
        angle = 2 * math.pi * i / count
        radius = 10.0 + (1.0 if i % 2 else 0.0)
        for j in range(2):
            poles.SetValue(i + 1, j + 1, gp_Pnt(radius * math.cos(angle), radius * math.sin(angle), 5.0 * j))
    knots_u, mults_u = TColStd_Array1OfReal(1, count + 1), TColStd_Array1OfInteger(1, count + 1)
    for i in range(count + 1):
        knots_u.SetValue(i + 1, float(i))
        mults_u.SetValue(i + 1, 1)
    knots_v, mults_v = TColStd_Array1OfReal(1, 2), TColStd_Array1OfInteger(1, 2)
    knots_v.SetValue(1, 0.0)
    knots_v.SetValue(2, 1.0)
    mults_v.SetValue(1, 2)
    mults_v.SetValue(2, 2)
    return Geom_BSplineSurface(poles, knots_u, knots_v, mults_u, mults_v, 3, 1, True, False)


def segment(t0: float, t1: float, start: tuple[float, float], end: tuple[float, float]) -> Geom2d_BSplineCurve:
    """The straight p-curve from ``start`` (at ``t0``) to ``end`` (at ``t1``), degree 1."""
    poles = TColgp_Array1OfPnt2d(1, 2)
    poles.SetValue(1, gp_Pnt2d(*start))
    poles.SetValue(2, gp_Pnt2d(*end))
    knots, mults = TColStd_Array1OfReal(1, 2), TColStd_Array1OfInteger(1, 2)
    for i, knot in enumerate((t0, t1), start=1):
        knots.SetValue(i, knot)
        mults.SetValue(i, 2)
    return Geom2d_BSplineCurve(poles, knots, mults, 1)


def band_face(surface: Geom_BSplineSurface, start: float, widen: float = 0.0) -> TopoDS_Face:
    """The full band ``u in [start, start + 8]`` of the tube with its seam at ``start``. With ``widen`` its
    p-curves reach that far beyond the period on each side, as a file's tolerance-widened p-curves do (the
    edges' tolerance covers the difference)."""
    builder = BRep_Builder()
    period = surface.UPeriod()
    low, high = start - widen, start + period + widen
    tolerance = max(1e-7, 50.0 * widen)
    bottom, top = TopoDS_Vertex(), TopoDS_Vertex()
    builder.MakeVertex(bottom, surface.Value(start, 0.0), tolerance)
    builder.MakeVertex(top, surface.Value(start, 1.0), tolerance)

    def edge(curve, first: float, last: float, v0: TopoDS_Vertex, v1: TopoDS_Vertex) -> TopoDS_Edge:
        # BRep_Builder keeps the range as given (BRepBuilderAPI_MakeEdge folds a periodic one into the period)
        made = TopoDS_Edge()
        builder.MakeEdge(made, curve, tolerance)
        builder.Add(made, v0.Oriented(TopAbs_FORWARD))
        builder.Add(made, v1.Oriented(TopAbs_REVERSED))
        builder.Range(made, first, last)
        return made

    seam = edge(surface.UIso(start), 0.0, 1.0, bottom, top)
    lower = edge(surface.VIso(0.0), start, start + period, bottom, bottom)
    upper = edge(surface.VIso(1.0), start, start + period, top, top)
    face = TopoDS_Face()
    builder.MakeFace(face, surface, TopLoc_Location(), 1e-7)
    builder.UpdateEdge(lower, segment(start, start + period, (low, 0.0), (high, 0.0)), face, tolerance)
    builder.UpdateEdge(upper, segment(start, start + period, (low, 1.0), (high, 1.0)), face, tolerance)
    # a seam: the p-curve of its forward use (up the right side) first
    builder.UpdateEdge(seam, segment(0.0, 1.0, (high, 0.0), (high, 1.0)), segment(0.0, 1.0, (low, 0.0), (low, 1.0)),
                       face, tolerance)
    wire = TopoDS_Wire()
    builder.MakeWire(wire)
    for piece, orientation in ((lower, TopAbs_FORWARD), (seam, TopAbs_FORWARD), (upper, TopAbs_REVERSED),
                               (seam, TopAbs_REVERSED)):
        builder.Add(wire, piece.Oriented(orientation))
    builder.Add(face, wire)
    return face


def face_area(shape: TopoDS_Shape) -> float:
    area = GProp_GProps()
    BRepGProp.SurfaceProperties_s(shape, area, 1e-10)
    return area.Mass()


def test_segmenting_to_tolerance_widened_bounds_is_the_failure_of_issue_13():
    surface = periodic_surface()
    face = band_face(surface, 4.0, widen=1e-6)
    bounds = BRepTools.UVBounds_s(face)
    assert bounds[1] - bounds[0] > surface.UPeriod()  # the face's p-curves reach beyond one period
    with pytest.raises(Standard_DomainError, match="Geom_BSplineSurface::Segment"):
        surface.Copy().Segment(*bounds)


def band_area(surface: Geom_BSplineSurface, start: float, widen: float) -> float:
    """Area of ``band_face(surface, start, widen)``: one period's (OpenCascade's integration of the band in
    the first period) plus the two strips of width ``widen``, ``2 widen int_0^1 |S_u x S_v| dv`` at ``start``
    (periodicity), by Gauss-Legendre on OpenCascade's derivatives."""
    first_period = face_area(band_face(surface, 0.0))
    nodes, weights = np.polynomial.legendre.leggauss(16)
    strip = 0.0
    for x, w in zip(0.5 * (nodes + 1.0), 0.5 * weights):
        point, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
        surface.D1(start, float(x), point, du, dv)
        strip += w * du.Crossed(dv).Magnitude()
    return first_period + 2.0 * widen * strip


@pytest.mark.parametrize("start, widen", [(0.0, 0.0), (4.0, 0.0), (12.0, 0.0), (-6.0, 0.0), (0.0, 1e-6), (4.0, 1e-6)],
                         ids=["first period", "straddling the knot range", "a later period", "an earlier period",
                              "tolerance-widened", "straddling and widened"])
def test_periodic_faces_at_or_beyond_the_knot_range_convert_without_segmenting(start, widen):
    surface = periodic_surface()
    face = band_face(surface, start, widen)
    assert BRepCheck_Analyzer(face).IsValid()
    converted = body_from_shape(face)
    assert not converted.failures
    body = json_round_trip(converted.body)
    (kernel_face,) = body.faces
    low, high = kernel_face.surface.domain_u
    assert low <= start - widen + 1e-9 and high >= start + 8.0 + widen - 1e-9  # the p-curves' periods are covered
    assert body.seams.sum() == 1
    back = shape_from_body(body)
    assert BRepCheck_Analyzer(back).IsValid()
    # OpenCascade integrates its own face wrongly once it leaves the first period (straddling: 1.8e-4 low;
    # in a later period: "Bnd_Box is void"); the kernel's face comes back as one it integrates right
    assert face_area(back) == pytest.approx(band_area(surface, start, widen), rel=ROUND_TRIP_RTOL)
    # the kernel surface is the periodic one wherever the face is
    u = np.linspace(start - widen, start + 8.0 + widen, 17)
    expected = np.array([surface.Value(float(x), 0.5).Coord() for x in u])
    assert np.allclose(kernel_face.evaluate(u, np.full_like(u, 0.5)), expected, rtol=0, atol=1e-9)


# -- one face that cannot be converted fails alone -------------------------------------------------------------
def test_a_face_that_cannot_be_converted_is_reported_and_the_rest_kept():
    good = shape_from_body(box().body)
    bare = TopoDS_Face()  # a face with a surface but no boundary: the kernel has no region to trim it to
    BRep_Builder().MakeFace(bare, periodic_surface(), TopLoc_Location(), 1e-7)
    faces = TopTools_IndexedMapOfShape()  # a face of another box, given as INTERNAL (neither side is outside)
    TopExp.MapShapes_s(shape_from_body(box(origin=(10, 0, 0)).body), TopAbs_FACE, faces)
    odd = faces.FindKey(1).Oriented(TopAbs_INTERNAL)
    compound = TopoDS_Compound()
    builder = BRep_Builder()
    builder.MakeCompound(compound)
    for part in (good, bare, odd):
        builder.Add(compound, part)
    converted = body_from_shape(compound)
    reasons = {f.face: f.reason for f in converted.failures}
    assert sorted(reasons) == [6, 7]
    assert "no boundary" in reasons[6] and "INTERNAL" in reasons[7]
    assert converted.body.n_faces == 6 and converted.source_faces.tolist() == list(range(6))
    assert converted.body.is_closed(0)
    assert json_round_trip(converted.body) == converted.body
    assert BRepCheck_Analyzer(shape_from_body(converted.body)).IsValid()


def test_a_face_shared_by_solids_facing_opposite_ways_stays_opencascades():
    solid = shape_from_body(box().body)
    faces = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(solid, TopAbs_FACE, faces)
    shared = faces.FindKey(1)
    builder = BRep_Builder()
    other = TopoDS_Shell()  # a second shell holding the same face the other way round
    builder.MakeShell(other)
    builder.Add(other, shared.Reversed())
    compound = TopoDS_Compound()
    builder.MakeCompound(compound)
    builder.Add(compound, solid)
    builder.Add(compound, other)
    converted = body_from_shape(compound)
    assert [f.face for f in converted.failures] == [0]
    assert "opposite ways" in converted.failures[0].reason
    assert converted.body.n_faces == 5 and not converted.body.is_closed(0)


# -- every face of the shared corpus -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def corpus_round_trips():
    results = {}
    for name in FILES:
        source = read(CORPUS / name)
        converted = body_from_shape(source)
        body = json_round_trip(converted.body)
        results[name] = (source, converted, body, shape_from_body(body))
    return results


def check_round_trip(source: TopoDS_Shape, converted, body: BRepBody, rebuilt: TopoDS_Shape) -> None:
    assert not converted.failures, converted.failures
    assert body == converted.body
    assert BRepCheck_Analyzer(rebuilt).IsValid()
    for kind in (TopAbs_FACE, TopAbs_EDGE):
        assert count(rebuilt, kind) == count(source, kind)
    faces = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(source, TopAbs_FACE, faces)
    reversed_faces = sum(faces.FindKey(i).Orientation() == TopAbs_REVERSED for i in range(1, faces.Size() + 1))
    assert sum(face.reversed for face in body.faces) == reversed_faces
    shells = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(source, TopAbs_SHELL, shells)
    closed = [BRep_Tool.IsClosed_s(shells.FindKey(i)) for i in range(1, shells.Size() + 1)]
    assert [body.is_closed(s) for s in range(len(body.shells))] == closed
    volume, area = properties(rebuilt)
    source_volume, source_area = properties(source)
    nurbs_volume, nurbs_area = properties(BRepBuilderAPI_NurbsConvert(source, True).Shape())
    # the source's own geometry where every face converted directly (B-splines, planes); where analytic
    # faces went through BRepBuilderAPI_NurbsConvert, what OpenCascade's own whole-shape conversion gives
    # (its p-curves are approximations: 3e-8 on the conical part, 7e-9 on the plate, against the analytic)
    assert min(relative(area, source_area), relative(area, nurbs_area)) <= ROUND_TRIP_RTOL
    floor = 1e-12 * area**1.5  # shells that enclose nothing (a volume of 0 to rounding)
    assert min(abs(volume - source_volume) - ROUND_TRIP_RTOL * abs(source_volume),
               abs(volume - nurbs_volume) - ROUND_TRIP_RTOL * abs(nurbs_volume)) <= floor


@pytest.mark.skipif(not CORPUS.is_dir(), reason=f"the shared corpus {CORPUS} is not present")
@pytest.mark.parametrize("name", FILES)
def test_every_corpus_face_round_trips_through_the_kernel(corpus_round_trips, name):
    check_round_trip(*corpus_round_trips[name])


@pytest.mark.skipif(not CORPUS.is_dir(), reason=f"the shared corpus {CORPUS} is not present")
def test_corpus_edges_are_shared_not_copied(corpus_round_trips):
    for name, (source, _, body, _) in corpus_round_trips.items():
        assert body.n_edges == count(source, TopAbs_EDGE), name
        counts = np.diff(body.uses.offsets)
        # every edge of a closed solid bounds two faces, or one face twice (a seam), or is a pole
        for s in range(len(body.shells)):
            if body.is_closed(s):
                edges = np.unique(np.concatenate([body.face_edges(int(f)) for f in body.shells[s]]))
                assert np.all((counts[edges] == 2) | body.degenerate[edges]), name



def occ_arrays(spline, dim: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Flat knots, poles and weights of a non-periodic OpenCascade B-spline, one accessor call per value
    (``Knot(i)`` repeated ``Multiplicity(i)`` times, ``Pole(i)``, ``Weight(i)``): what a body edge must hold
    whatever the bridge does on the way (its reading, the kernel's constructors, the JSON-free body)."""
    knots = np.repeat([spline.Knot(i) for i in range(1, spline.NbKnots() + 1)],
                      [spline.Multiplicity(i) for i in range(1, spline.NbKnots() + 1)])
    poles = np.array([spline.Pole(i).Coord() for i in range(1, spline.NbPoles() + 1)]).reshape(-1, dim)
    weights = np.array([spline.Weight(i) for i in range(1, spline.NbPoles() + 1)]) if spline.IsRational() else None
    return knots, poles, weights


@pytest.mark.skipif(not CORPUS.is_dir(), reason=f"the shared corpus {CORPUS} is not present")
def test_corpus_bspline_edges_keep_opencascades_data_bit_for_bit(corpus_round_trips):
    checked = rational = 0
    for name, (source, converted, _, _) in corpus_round_trips.items():
        edges = TopTools_IndexedMapOfShape()
        TopExp.MapShapes_s(source, TopAbs_EDGE, edges)
        for i, e in enumerate(converted.source_edges.tolist()):
            curve = BRep_Tool.Curve_s(TopoDS.Edge_s(edges.FindKey(e + 1)), 0.0, 0.0)
            if not isinstance(curve, Geom_BSplineCurve) or curve.IsPeriodic():
                continue
            knots, poles, weights = occ_arrays(curve, 3)
            kernel = converted.body.edge_curves[i]
            assert np.array_equal(np.asarray(kernel.knots), knots), (name, e)
            assert np.array_equal(np.asarray(kernel.control_points), poles), (name, e)
            assert (kernel.weights is None) == (weights is None), (name, e)
            if weights is not None:
                assert np.array_equal(np.asarray(kernel.weights), weights), (name, e)
                rational += 1
            checked += 1
    assert checked >= 100 and rational >= 50, (checked, rational)  # 429 and 210 in the corpus of issue 13


# -- the 1,206-face plate of the issue (the plate_step fixture: tests/conftest.py) -----------------------------------
@pytest.mark.slow
def test_the_drilled_plate_round_trips(plate_step):
    source = read(plate_step)
    assert count(source, TopAbs_FACE) == 1206
    converted = body_from_shape(source)
    body = json_round_trip(converted.body)
    check_round_trip(source, converted, body, shape_from_body(body))
    assert body.seams.sum() == 1200  # every hole's wall and both fillets of it close with a seam
