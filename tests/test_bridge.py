"""The OpenCascade bridge: kernel <-> Geom_BSplineCurve / Geom_BSplineSurface, shapes, solids.

Oracles: OpenCascade's own evaluation of the converted geometry (``D1``), exact
equality of the data after a round trip, closed-form volumes and areas through
OpenCascade's adaptive integration (``BRepGProp.VolumeProperties_s(shape,
props, 1e-10, False)``), and OpenCascade's analytic primitives.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from OCP.BRepCheck import BRepCheck_Analyzer
from OCP.BRepGProp import BRepGProp
from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeCylinder
from OCP.GC import GC_MakeCircle, GC_MakeEllipse
from OCP.Geom import Geom_BSplineCurve, Geom_CylindricalSurface, Geom_Plane, Geom_SphericalSurface
from OCP.GeomAPI import GeomAPI_Interpolate, GeomAPI_ProjectPointOnCurve, GeomAPI_ProjectPointOnSurf
from OCP.gp import gp_Ax2, gp_Ax3, gp_Dir, gp_Elips, gp_Pnt, gp_Vec
from OCP.GProp import GProp_GProps
from OCP.TColgp import TColgp_HArray1OfPnt
from OCP.TopAbs import TopAbs_FACE, TopAbs_SOLID

import geometry
from geometry import primitives
from geometry.surface import BSplineSurface
from service.occ import bridge
from tests.strategies import curves, knot_vectors

ADAPTIVE = 1e-10


def volume(shape) -> float:
    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props, ADAPTIVE, False)
    return props.Mass()


def area(shape) -> float:
    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(shape, props, ADAPTIVE)
    return props.Mass()


def occ_curve_values(occ, t):
    points, firsts = [], []
    p, v = gp_Pnt(), gp_Vec()
    for x in t:
        occ.D1(float(x), p, v)
        points.append([p.X(), p.Y(), p.Z()])
        firsts.append([v.X(), v.Y(), v.Z()])
    return np.array(points), np.array(firsts)


def random_surface(rng, degree_u, degree_v, n_u, n_v, rational, clamped=True):
    def knots(n, p):
        inner = np.sort(rng.uniform(0.05, 0.95, n - p - 1))
        if clamped:
            return np.concatenate((np.zeros(p + 1), inner, np.ones(p + 1)))
        left, right = np.sort(rng.uniform(-1, -0.01, p)), np.sort(rng.uniform(1.01, 2, p))
        return np.concatenate((left, [0.0], inner, [1.0], right))
    points = rng.uniform(-5, 5, (n_u, n_v, 3))
    weights = rng.uniform(0.3, 3.0, (n_u, n_v)) if rational else None
    return BSplineSurface(degree_u, degree_v, knots(n_u, degree_u), knots(n_v, degree_v), points, weights)


# -- knot vectors ----------------------------------------------------------------------
@given(st.integers(1, 6).flatmap(lambda p: st.tuples(st.just(p), st.integers(p + 1, p + 9))).flatmap(
    lambda pn: knot_vectors(pn[0], pn[1], clamped=True)))
def test_knots_round_trip_exactly(knots):
    values, multiplicities = bridge.knots_to_occ(knots)
    assert values.Lower() == 1 and multiplicities.Lower() == 1  # OpenCascade arrays are 1-based
    back = bridge.knots_from_occ(values, multiplicities)
    np.testing.assert_array_equal(back, knots)


def test_knots_to_occ_groups_repeats():
    values, multiplicities = bridge.knots_to_occ([0, 0, 0, 0.5, 0.5, 1, 1, 1])
    assert [values.Value(i) for i in range(1, 4)] == [0.0, 0.5, 1.0]
    assert [multiplicities.Value(i) for i in range(1, 4)] == [3, 2, 3]


# -- curves ----------------------------------------------------------------------------
@settings(max_examples=40)
@given(curves(max_degree=8, dims=(2, 3), rational=None, clamped=None))
def test_curve_to_occ_evaluates_like_the_kernel(curve):
    occ = bridge.curve_to_occ(curve)
    a, b = curve.domain
    assert occ.FirstParameter() == a and occ.LastParameter() == b
    t = np.linspace(a, b, 41)
    ours = curve.derivatives(t, 1)
    points, firsts = occ_curve_values(occ, t)
    if curve.dim == 2:
        assert np.all(points[:, 2] == 0.0)
        points, firsts = points[:, :2], firsts[:, :2]
    scale = max(1.0, float(np.abs(curve.control_points).max()))
    # Same rational polynomials in double precision: agreement to rounding (1e-12 of the scale).
    np.testing.assert_allclose(points, ours[0], rtol=0, atol=1e-12 * scale)
    # Derivatives: at knots OpenCascade and the kernel may take different sides of a C0 joint, so
    # compare off the knots only.
    off_knot = np.min(np.abs(t[:, None] - curve.knots[None, :]), axis=1) > 1e-9
    dscale = max(1.0, float(np.abs(ours[1]).max()))
    np.testing.assert_allclose(firsts[off_knot], ours[1][off_knot], rtol=0, atol=1e-10 * dscale)


@settings(max_examples=40)
@given(curves(max_degree=8, dims=(3,), rational=None, clamped=None))
def test_curve_round_trip_keeps_the_data_exactly(curve):
    back = bridge.curve_from_occ(bridge.curve_to_occ(curve))
    assert back.degree == curve.degree
    np.testing.assert_array_equal(back.knots, curve.knots)
    np.testing.assert_array_equal(back.control_points, curve.control_points)
    if curve.weights is None:
        assert back.weights is None
    else:
        np.testing.assert_array_equal(back.weights, curve.weights)


def test_occ_data_is_the_kernels():
    circle = primitives.circle((1.0, 2.0, 3.0), 2.0, (0.0, 0.0, 1.0))
    occ = bridge.curve_to_occ(circle)
    assert occ.NbPoles() == 9 and occ.Degree() == 2 and occ.IsRational()
    for i in range(9):
        pole = occ.Pole(i + 1)
        assert [pole.X(), pole.Y(), pole.Z()] == circle.control_points[i].tolist()
        assert occ.Weight(i + 1) == circle.weights[i]
    assert [occ.Multiplicity(i) for i in range(1, occ.NbKnots() + 1)] == [3, 2, 2, 2, 3]


def test_analytic_occ_curves_become_exact_nurbs():
    axis = gp_Ax2(gp_Pnt(1, 2, 3), gp_Dir(0, 0.6, 0.8))
    ellipse = GC_MakeEllipse(gp_Elips(axis, 5.0, 2.0)).Value()
    circle = GC_MakeCircle(axis, 3.0).Value()
    for occ, length in ((circle, 2 * math.pi * 3.0), (ellipse, None)):
        ours = bridge.curve_from_occ(occ)
        assert ours.is_rational
        points = ours.evaluate(np.linspace(*ours.domain, 57))
        for p in points:
            projection = GeomAPI_ProjectPointOnCurve(gp_Pnt(*p), occ)
            assert projection.LowerDistance() < 1e-12 * 5
        if length is not None:
            assert ours.length() == pytest.approx(length, rel=1e-12)


def test_periodic_occ_curve_keeps_shape_and_parametrization():
    rng = np.random.default_rng(7)
    points = TColgp_HArray1OfPnt(1, 7)
    for i, p in enumerate(rng.uniform(-3, 3, (7, 3)).tolist(), start=1):
        points.SetValue(i, gp_Pnt(*p))
    interpolate = GeomAPI_Interpolate(points, True, 1e-9)
    interpolate.Perform()
    occ = interpolate.Curve()
    assert occ.IsPeriodic()
    ours = bridge.curve_from_occ(occ)
    t = np.linspace(occ.FirstParameter(), occ.LastParameter(), 101)
    expected, _ = occ_curve_values(occ, t)
    np.testing.assert_allclose(ours.evaluate(t), expected, atol=1e-12)


def test_trimmed_range_of_a_spline():
    curve = geometry.interpolate(np.random.default_rng(3).uniform(-1, 1, (12, 3)), 3)
    occ = bridge.curve_to_occ(curve)
    part = bridge.curve_from_occ(occ, 0.2, 0.7)
    assert part.domain == pytest.approx((0.2, 0.7))
    t = np.linspace(0.2, 0.7, 31)
    np.testing.assert_allclose(part.evaluate(t), curve.evaluate(t), atol=1e-12)


def test_curve_of_dimension_four_is_refused():
    curve = geometry.BSplineCurve(1, [0, 0, 1, 1], np.zeros((2, 4)))
    with pytest.raises(bridge.BridgeError) as info:
        bridge.curve_to_occ(curve)
    assert info.value.field == "control_points"
    assert isinstance(info.value, ValueError)


# -- surfaces ----------------------------------------------------------------------------
@pytest.mark.parametrize("rational", [False, True])
@pytest.mark.parametrize("clamped", [True, False])
@pytest.mark.parametrize("seed", range(4))
def test_surface_to_occ_evaluates_like_the_kernel(seed, rational, clamped):
    rng = np.random.default_rng(seed)
    degree_u, degree_v = int(rng.integers(1, 5)), int(rng.integers(1, 5))
    surface = random_surface(rng, degree_u, degree_v, degree_u + 4, degree_v + 3, rational, clamped)
    occ = bridge.surface_to_occ(surface)
    u = rng.uniform(*surface.domain_u, 60)
    v = rng.uniform(*surface.domain_v, 60)
    ours = surface.derivatives(u, v, 1)
    p, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
    theirs = np.empty((3, 60, 3))
    for i in range(60):
        occ.D1(float(u[i]), float(v[i]), p, du, dv)
        theirs[:, i] = [[p.X(), p.Y(), p.Z()], [du.X(), du.Y(), du.Z()], [dv.X(), dv.Y(), dv.Z()]]
    np.testing.assert_allclose(theirs[0], ours[0, 0], rtol=0, atol=1e-11)
    scale = max(1.0, float(np.abs(ours[1, 0]).max()), float(np.abs(ours[0, 1]).max()))
    np.testing.assert_allclose(theirs[1], ours[1, 0], rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(theirs[2], ours[0, 1], rtol=0, atol=1e-10 * scale)


@pytest.mark.parametrize("rational", [False, True])
def test_surface_round_trip_keeps_the_data_exactly(rational):
    surface = random_surface(np.random.default_rng(11), 3, 2, 7, 5, rational)
    back = bridge.surface_from_occ(bridge.surface_to_occ(surface))
    assert (back.degree_u, back.degree_v) == (3, 2)
    np.testing.assert_array_equal(back.knots_u, surface.knots_u)
    np.testing.assert_array_equal(back.knots_v, surface.knots_v)
    np.testing.assert_array_equal(back.control_points, surface.control_points)
    if rational:
        np.testing.assert_array_equal(back.weights, surface.weights)
    else:
        assert back.weights is None


def test_analytic_occ_surfaces_become_nurbs_on_their_bounds():
    frame = gp_Ax3(gp_Pnt(1, -2, 0.5), gp_Dir(0.0, 0.6, 0.8))
    cases = [
        (Geom_Plane(frame), (-2.0, 3.0, -1.0, 4.0)),
        (Geom_CylindricalSurface(frame, 2.5), (0.0, 2 * math.pi, -1.0, 3.0)),
        (Geom_SphericalSurface(frame, 1.5), None),
    ]
    for occ, bounds in cases:
        ours = bridge.surface_from_occ(occ, bounds)
        uu, vv = np.meshgrid(np.linspace(*ours.domain_u, 15), np.linspace(*ours.domain_v, 15))
        points = ours.evaluate(uu.ravel(), vv.ravel())
        for p in points:
            projection = GeomAPI_ProjectPointOnSurf(gp_Pnt(*p), occ)
            assert projection.LowerDistance() < 1e-11
    sphere = bridge.surface_from_occ(Geom_SphericalSurface(frame, 1.5))
    assert sphere.area() == pytest.approx(4 * math.pi * 1.5**2, rel=1e-12)


# -- shapes --------------------------------------------------------------------------------
CLOSED = [
    ("torus", lambda: primitives.torus(5.0, 1.5), 2 * math.pi**2 * 5 * 1.5**2, 4 * math.pi**2 * 5 * 1.5),
    ("sphere", lambda: primitives.sphere(2.0, (1.0, -1.0, 0.5)), 4 / 3 * math.pi * 8, 4 * math.pi * 4),
    ("cylinder", lambda: primitives.cylinder(1.5, 4.0), math.pi * 1.5**2 * 4,
     2 * math.pi * 1.5 * 4 + 2 * math.pi * 1.5**2),
    ("cone", lambda: primitives.cone(2.0, 3.0), math.pi * 4 * 3 / 3, math.pi * 4 + math.pi * 2 * math.sqrt(13)),
]


@pytest.mark.parametrize("name,make,exact_volume,exact_area", CLOSED, ids=[c[0] for c in CLOSED])
def test_closed_surface_becomes_a_valid_outward_solid(name, make, exact_volume, exact_area):
    surface = make()
    built = bridge.shape_from_faces([surface])
    assert built.solids == 1 and built.shells == 0
    assert built.shape.ShapeType().name == "TopAbs_SOLID"
    assert BRepCheck_Analyzer(built.shape).IsValid()
    # The kernel's own quadrature is exact to rounding on these (second oracle, 1e-12).
    assert surface.signed_volume() == pytest.approx(exact_volume, rel=1e-12)
    assert surface.area() == pytest.approx(exact_area, rel=1e-12)
    props = GProp_GProps()
    estimate = BRepGProp.VolumeProperties_s(built.shape, props, ADAPTIVE, False)
    # OpenCascade's adaptive integration reaches 1e-9 on the smooth torus and sphere; on the
    # cylinder and cone (C0 creases in the profile) it stops at its own error estimate (measured
    # 1.6e-7 for the cylinder, actual error 3.8e-8), which it returns: hold it to that.
    bound = 1e-9 if name in ("torus", "sphere") else max(1e-9, estimate)
    assert props.Mass() == pytest.approx(exact_volume, rel=bound)
    assert area(built.shape) == pytest.approx(exact_area, rel=1e-9)


def test_inward_surface_is_turned_outward():
    inward = primitives.torus(5.0, 1.5).reverse("u")
    built = bridge.shape_from_faces([inward])
    assert built.faces[0].Orientation().name == "TopAbs_REVERSED"
    assert volume(built.shape) == pytest.approx(2 * math.pi**2 * 5 * 1.5**2, rel=1e-9)


def _patch(a, b, c, d):
    return BSplineSurface(1, 1, [0, 0, 1, 1], [0, 0, 1, 1], np.array([[a, b], [c, d]], dtype=float))


def cube_patches(size=2.0, flip=(0, 3)):
    s = size
    patches = [
        _patch([0, 0, 0], [0, s, 0], [s, 0, 0], [s, s, 0]), _patch([0, 0, s], [s, 0, s], [0, s, s], [s, s, s]),
        _patch([0, 0, 0], [s, 0, 0], [0, 0, s], [s, 0, s]), _patch([0, s, 0], [0, s, s], [s, s, 0], [s, s, s]),
        _patch([0, 0, 0], [0, 0, s], [0, s, 0], [0, s, s]), _patch([s, 0, 0], [s, s, 0], [s, 0, s], [s, s, s]),
    ]
    return [p.reverse("u") if i in flip else p for i, p in enumerate(patches)]


def test_six_patches_with_mixed_orientations_sew_into_a_cube():
    built = bridge.shape_from_faces(cube_patches())
    assert built.solids == 1
    assert BRepCheck_Analyzer(built.shape).IsValid()
    assert volume(built.shape) == pytest.approx(8.0, rel=1e-12)
    assert len(built.faces) == 6 and len({f.__hash__() for f in built.faces}) == 6


def test_open_faces_stay_an_open_shell():
    built = bridge.shape_from_faces(cube_patches()[:5])
    assert built.solids == 0 and built.shells == 1
    assert bridge.count(built.shape, TopAbs_SOLID) == 0


def test_separate_closed_surfaces_give_separate_solids():
    built = bridge.shape_from_faces(cube_patches() + [primitives.sphere(1.0, (10.0, 0.0, 0.0))])
    assert built.solids == 2
    assert volume(built.shape) == pytest.approx(8.0 + 4 / 3 * math.pi, rel=1e-9)


def test_faces_of_an_occ_box_come_back_outward():
    box = BRepPrimAPI_MakeBox(gp_Pnt(-1, -2, -3), 2.0, 4.0, 6.0).Shape()
    faces = bridge.faces_from_shape(box)
    assert len(faces) == 6
    for surface in faces:
        a, b = surface.domain_u
        c, d = surface.domain_v
        mid = surface.evaluate(0.5 * (a + b), 0.5 * (c + d))
        normal = surface.normal(0.5 * (a + b), 0.5 * (c + d))
        assert np.dot(normal, mid) > 0  # the box is centred on the origin: outward normals point away
        corners = surface.evaluate(np.array([a, b, a, b]), np.array([c, c, d, d]))
        assert np.all(np.isin(np.abs(corners).round(12), [1.0, 2.0, 3.0]))


def test_cylinder_faces_cover_the_trimmed_faces_exactly():
    shape = BRepPrimAPI_MakeCylinder(2.0, 5.0).Shape()
    faces = bridge.faces_from_shape(shape)
    assert len(faces) == bridge.count(shape, TopAbs_FACE) == 3
    side = max(faces, key=lambda s: s.area())
    assert side.area() == pytest.approx(2 * math.pi * 2.0 * 5.0, rel=1e-12)


def test_brep_text_round_trip_is_exact():
    built = bridge.shape_from_faces([primitives.torus(3.0, 1.0)])
    text = bridge.brep_to_bytes(built.shape)
    back = bridge.brep_from_bytes(text)
    surface = bridge.faces_from_shape(back)[0]
    torus = primitives.torus(3.0, 1.0)
    np.testing.assert_array_equal(surface.control_points, torus.control_points)
    np.testing.assert_array_equal(surface.weights, torus.weights)


def test_brep_garbage_is_a_bridge_error():
    with pytest.raises(bridge.BridgeError):
        bridge.brep_from_bytes(b"not a brep at all")


def test_faceted_shape_of_a_closed_mesh_is_a_solid():
    class Octahedron:
        vertices = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)
        triangles = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])

    shape = bridge.faceted_shape(Octahedron())
    assert shape.ShapeType().name == "TopAbs_SOLID"
    assert BRepCheck_Analyzer(shape).IsValid()
    assert volume(shape) == pytest.approx(4 / 3, rel=1e-12)


def test_edges_of_model_curves_and_back():
    from service.model import Model

    curve = geometry.interpolate(np.random.default_rng(5).uniform(-2, 2, (9, 3)), 3)
    built = bridge.shape_from_model(Model.single("wire", curves=(curve,)))
    back = bridge.curves_from_shape(built.shape)
    assert len(back) == 1
    assert back[0] == curve


def test_spline_curve_type_check():
    occ = bridge.curve_to_occ(primitives.circle((0, 0, 0), 1.0))
    assert isinstance(occ, Geom_BSplineCurve)


# -- canaries: known OpenCascade 7.9.3 inaccuracies (strict xfail: we hear when they are fixed) -------
def _rational_patch():
    rng = np.random.default_rng(2)
    x, y = np.meshgrid(np.linspace(0, 6, 7), np.linspace(0, 3, 4), indexing="ij")
    points = np.stack((x, y, rng.uniform(-0.5, 0.5, x.shape)), axis=-1)
    rng.uniform(size=(7, 4))  # keep the same stream as the exchange tests' patch
    weights = rng.uniform(0.5, 2.0, (7, 4))
    return BSplineSurface(3, 2, [0, 0, 0, 0, 0.3, 0.3, 0.7, 1, 1, 1, 1.0], [0, 0, 0, 0.5, 1, 1, 1.0], points, weights)


def _gauss_area_with_occ_evaluation(occ, knots_u, knots_v, nodes=24):
    """Area by tensor Gauss-Legendre on every knot span pair, evaluating with OpenCascade's D1."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    total = 0.0
    p, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
    ub, vb = np.unique(knots_u), np.unique(knots_v)
    for a, b in zip(ub[:-1], ub[1:]):
        for c, d in zip(vb[:-1], vb[1:]):
            for xi, wi in zip(x, w):
                for yj, wj in zip(x, w):
                    occ.D1(0.5 * (b - a) * xi + 0.5 * (a + b), 0.5 * (d - c) * yj + 0.5 * (c + d), p, du, dv)
                    total += wi * wj * 0.25 * (b - a) * (d - c) * du.Crossed(dv).Magnitude()
    return total


@pytest.mark.xfail(strict=True, reason="OCCT 7.9.3: BRepGProp's adaptive surface integration (eps 1e-10) is "
                   "1.1e-6 off on a rational B-spline patch while reporting an error estimate of 1e-16")
def test_occ_adaptive_area_of_rational_patch():
    surface = _rational_patch()
    occ = bridge.surface_to_occ(surface)
    reference = _gauss_area_with_occ_evaluation(occ, surface.knots_u, surface.knots_v)
    assert surface.area() == pytest.approx(reference, rel=1e-12)  # the kernel agrees with the reference
    built = bridge.shape_from_faces([surface])
    assert area(built.shape) == pytest.approx(reference, rel=1e-9)


@pytest.mark.xfail(strict=True, reason="OCCT 7.9.3: BRepGProp's adaptive area of a Geom_SurfaceOfLinearExtrusion "
                   "of a rational circle (build123d Face.extrude) is 1.6 % off")
def test_occ_adaptive_area_of_an_extruded_rational_circle():
    import build123d as bd

    edge = bd.Edge(bridge.edge_from_curve(primitives.circle((0, 0, 0), 1.0)))
    face = bd.Face.extrude(edge, (0, 0, 3))
    assert area(face.wrapped) == pytest.approx(2 * math.pi * 3.0, rel=1e-9)
