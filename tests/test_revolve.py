"""Surfaces of revolution against OpenCascade (Geom_SurfaceOfRevolution, BRepPrimAPI_MakeRevol,
BRepGProp) and closed forms; the sphere, cylinder, cone and torus."""

from __future__ import annotations

from math import pi, sqrt

import numpy as np
import pytest
from occ_oracle import occ_curve
from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge
from OCP.BRepGProp import BRepGProp
from OCP.BRepPrimAPI import BRepPrimAPI_MakeRevol
from OCP.Geom import Geom_SurfaceOfRevolution
from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
from OCP.gp import gp_Ax1, gp_Dir, gp_Pnt
from OCP.GProp import GProp_GProps

import geometry
from geometry import BSplineCurve

#: relative accuracy of the quadrature area/volume against closed forms and BRepGProp (adaptive, 1e-10)
INTEGRAL_RTOL = 1e-9


def profile_curve(rng: np.random.Generator, rational: bool = True, offset: float = 1.0) -> BSplineCurve:
    """A cubic profile in the half-plane x > 0 of the XZ plane, rising along z."""
    count = 7
    x = offset + rng.uniform(0.2, 2.0, count)
    z = np.sort(rng.uniform(-2.0, 2.0, count))
    y = np.zeros(count)
    knots = np.concatenate((np.zeros(4), np.sort(rng.uniform(0.1, 0.9, count - 4)), np.ones(4)))
    return BSplineCurve(3, knots, np.column_stack((x, y, z)), rng.uniform(0.5, 2.0, count) if rational else None)


def rotation_to(axis: np.ndarray) -> np.ndarray:
    """A rotation matrix taking +Z to ``axis``."""
    z = axis / np.linalg.norm(axis)
    x, y, _ = geometry.plane_frame(z)
    return np.column_stack((x, y, z))


def occ_revolution(profile: BSplineCurve, origin: np.ndarray, direction: np.ndarray) -> Geom_SurfaceOfRevolution:
    axis = gp_Ax1(gp_Pnt(*map(float, origin)), gp_Dir(*map(float, direction)))
    return Geom_SurfaceOfRevolution(occ_curve(profile), axis)


def distance_to(surface: object, points: np.ndarray) -> np.ndarray:
    out = []
    for p in points:
        projector = GeomAPI_ProjectPointOnSurf(gp_Pnt(*map(float, p)), surface)
        out.append(projector.LowerDistance())
    return np.array(out)


def occ_revolved_area(profile: BSplineCurve, origin: np.ndarray, direction: np.ndarray, angle: float) -> float:
    edge = BRepBuilderAPI_MakeEdge(occ_curve(profile)).Edge()
    axis = gp_Ax1(gp_Pnt(*map(float, origin)), gp_Dir(*map(float, direction)))
    shape = BRepPrimAPI_MakeRevol(edge, axis, angle).Shape()
    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(shape, props, 1e-10, False)
    return float(props.Mass())


@pytest.mark.parametrize("rational", [False, True])
def test_row_zero_is_the_profile_and_the_net_is_the_lectures_construction(rational: bool) -> None:
    profile = profile_curve(np.random.default_rng(1), rational)
    surface = geometry.revolve(profile)
    np.testing.assert_array_equal(surface.control_points[0], profile.control_points)
    np.testing.assert_array_equal(surface.control_points[-1], profile.control_points)  # the seam, exactly
    np.testing.assert_array_equal(surface.knots_u, [0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1])
    np.testing.assert_array_equal(surface.knots_v, profile.knots)
    assert (surface.degree_u, surface.degree_v) == (2, profile.degree)
    circle_weights = np.where(np.arange(9) % 2 == 0, 1.0, sqrt(0.5))
    profile_weights = np.ones(profile.n_control) if profile.weights is None else profile.weights
    np.testing.assert_array_equal(surface.weights, np.outer(circle_weights, profile_weights))
    # S(0, v) is the profile: the u basis at 0 is exactly (1, 0, ...) and row 0 is the profile's net
    # (checked bitwise above and through the isocurve below); the evaluation itself runs on the
    # Bezier patches (the profile cut at its knots) and divides by the weight sum, which rounds by a
    # few ulp: 1e-15 of the size
    v = np.linspace(0, 1, 101)
    size = float(np.max(np.abs(profile.control_points)))
    np.testing.assert_allclose(surface.evaluate(np.zeros_like(v), v), profile.evaluate(v), rtol=0, atol=1e-15 * size)
    np.testing.assert_allclose(surface.evaluate(np.ones_like(v), v), profile.evaluate(v), rtol=0, atol=1e-15 * size)
    iso = surface.isocurve("u", 0.0)
    np.testing.assert_array_equal(iso.control_points, profile.control_points)
    np.testing.assert_array_equal(iso.weights, profile_weights)  # type: ignore[arg-type]
    np.testing.assert_array_equal(iso.knots, profile.knots)
    # every v isocurve is a circle about the axis through the profile point
    for t in (0.0, 0.37, 1.0):
        point = profile.evaluate(t)
        ring = surface.isocurve("v", t).evaluate(np.linspace(0, 1, 50))
        np.testing.assert_allclose(np.hypot(ring[:, 0], ring[:, 1]), np.hypot(point[0], point[1]), rtol=1e-14)
        np.testing.assert_allclose(ring[:, 2], point[2], rtol=0, atol=1e-14)


@pytest.mark.parametrize("seed", range(4))
def test_points_lie_on_opencascades_surface_of_revolution(seed: int) -> None:
    rng = np.random.default_rng(seed)
    origin = rng.uniform(-3, 3, 3)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    # the profile placed in a plane through the tilted axis
    local = profile_curve(rng, rational=seed % 2 == 1)
    rotation = rotation_to(direction)
    profile = local.transform(rotation, origin)
    angle = [2 * pi, 1.0, 2.5, 4.0][seed]
    surface = geometry.revolve(profile, origin, direction, angle)
    occ = occ_revolution(profile, origin, direction)
    u, v = rng.random(300), rng.random(300)
    points = surface.evaluate(u, v)
    size = float(np.max(np.abs(points)))
    # OpenCascade's S(theta, v) is the profile point P(v) turned by theta: find theta from our point
    # (the angle from P(v) to it about the axis) and compare the two points
    start = profile.evaluate(v) - origin
    mine = points - origin
    radial_a = start - np.outer(start @ direction, direction)
    radial_b = mine - np.outer(mine @ direction, direction)
    theta = np.arctan2(
        np.einsum("ij,ij->i", np.cross(radial_a, radial_b), np.broadcast_to(direction, radial_a.shape)),
        np.einsum("ij,ij->i", radial_a, radial_b),
    )
    theta = np.mod(theta, 2 * pi)
    assert np.all(theta <= angle + 1e-9)  # the surface spans exactly the swept angle
    theirs = np.array([[q.X(), q.Y(), q.Z()] for q in (occ.Value(float(t), float(w)) for t, w in zip(theta, v))])
    np.testing.assert_allclose(points, theirs, rtol=0, atol=1e-12 * size)
    # and they lie on it by OpenCascade's own projection where that converges (it can stop at a
    # local minimum near the boundary; the pointwise comparison above is the strict check)
    assert np.median(distance_to(occ, points[:60])) <= 1e-12 * size
    # the swept angle: u = 1 is the profile turned by `angle` (Rodrigues' rotation)
    k = direction
    p = profile.control_points - origin
    turned = p * np.cos(angle) + np.cross(k, p) * np.sin(angle) + np.outer(p @ k, k) * (1 - np.cos(angle)) + origin
    np.testing.assert_allclose(surface.control_points[-1], turned, rtol=0, atol=1e-12 * size)


@pytest.mark.parametrize(
    ("angle", "pieces"), [(pi / 3, 1), (pi / 2, 1), (2.0, 2), (pi, 2), (4.0, 3), (5.0, 4), (2 * pi, 4)]
)
def test_partial_revolutions_use_the_fewest_arcs(angle: float, pieces: int) -> None:
    profile = profile_curve(np.random.default_rng(2))
    surface = geometry.revolve(profile, angle=angle)
    assert surface.n_control_u == 2 * pieces + 1
    end = surface.isocurve("u", 1.0).control_points
    start = profile.control_points
    # turned by `angle` about +Z
    c, s = np.cos(angle), np.sin(angle)
    expected = np.column_stack((c * start[:, 0] - s * start[:, 1], s * start[:, 0] + c * start[:, 1], start[:, 2]))
    np.testing.assert_allclose(end, expected, rtol=0, atol=1e-13 * 4)


@pytest.mark.parametrize("seed", range(3))
def test_area_matches_brepgprop_of_brepprimapi_makerevol(seed: int) -> None:
    rng = np.random.default_rng(10 + seed)
    profile = profile_curve(rng, rational=seed > 0)
    origin = np.array([0.5, -0.25, 1.0]) * seed
    direction = np.array([0.0, 0.0, 1.0])
    placed = profile.transform(np.eye(3), origin)
    angle = [2 * pi, 3.0, 1.2][seed]
    ours = geometry.revolve(placed, origin, direction, angle).area()
    theirs = occ_revolved_area(placed, origin, direction, angle)
    assert ours == pytest.approx(theirs, rel=INTEGRAL_RTOL)
    # Pappus: the area swept is angle * integral of r(t) |C'(t)| dt, by quadrature on the profile alone
    x, w = np.polynomial.legendre.leggauss(64)
    breaks = np.unique(placed.knots)
    total = 0.0
    for a, b in zip(breaks[:-1], breaks[1:]):
        t = 0.5 * (b - a) * x + 0.5 * (a + b)
        ders = placed.derivatives(t, 1)
        radius = np.hypot(ders[0][:, 0] - origin[0], ders[0][:, 1] - origin[1])
        total += 0.5 * (b - a) * float(np.sum(w * radius * np.linalg.norm(ders[1], axis=1)))
    assert ours == pytest.approx(angle * total, rel=1e-12)


def test_closed_forms_of_the_primitives() -> None:
    r, h, big, small, top = 1.7, 2.3, 5.0, 1.5, 0.6
    cases = [
        (geometry.sphere(r, center=(1, 2, 3), axis=(1, 1, 1)), 4 * pi * r * r, 4 / 3 * pi * r**3),
        (geometry.torus(big, small, axis=(0, 1, 0)), 4 * pi**2 * big * small, 2 * pi**2 * big * small**2),
        (geometry.cylinder(r, h, origin=(1, 0, 0)), 2 * pi * r * h + 2 * pi * r * r, pi * r * r * h),
        (geometry.cone(r, h), pi * r * r + pi * r * sqrt(r * r + h * h), pi * r * r * h / 3),
        (
            geometry.cone(r, h, top_radius=top),
            pi * r * r + pi * top * top + pi * (r + top) * sqrt((r - top) ** 2 + h * h),
            pi * h * (r * r + r * top + top * top) / 3,
        ),
    ]
    for surface, area, volume in cases:
        assert surface.area() == pytest.approx(area, rel=INTEGRAL_RTOL)
        # outward normals: the divergence theorem gives the volume with a plus sign
        assert surface.signed_volume() == pytest.approx(volume, rel=INTEGRAL_RTOL)


def test_primitives_have_poles_and_seams_where_documented() -> None:
    sphere = geometry.sphere(2.0)
    for row in (0, -1):
        column = sphere.control_points[:, row]
        np.testing.assert_array_equal(column, np.broadcast_to(column[0], column.shape))  # a pole: one point
    np.testing.assert_array_equal(sphere.control_points[:, 0, :], np.tile([0.0, 0.0, -2.0], (9, 1)))
    torus = geometry.torus(3.0, 1.0)
    np.testing.assert_array_equal(torus.control_points[0], torus.control_points[-1])
    np.testing.assert_array_equal(torus.control_points[:, 0], torus.control_points[:, -1])
    cylinder = geometry.cylinder(1.0, 2.0)
    assert cylinder.degree_v == 1 and cylinder.n_control_v == 4
    # the rim and the top are corners of the profile: interior knots of multiplicity 1 = degree
    assert np.count_nonzero((cylinder.knots_v > 0) & (cylinder.knots_v < 1)) == 2


def test_profile_touching_the_axis_gives_a_pole_with_a_limit_normal() -> None:
    # a quarter circle from the axis (north pole) down to the equator, plus a slightly off-axis start
    profile = geometry.arc((0, 0, 0), 1.0, (0, -1, 0), 0.0, pi / 2, reference=(0, 0, 1))
    assert abs(profile.control_points[0, 0]) < 1e-15  # starts on the axis (up to rounding)
    surface = geometry.revolve(profile)
    np.testing.assert_array_equal(surface.control_points[:, 0], np.tile(profile.control_points[0], (9, 1)))
    u = np.linspace(0, 1, 9)
    normals = surface.normal(u, np.zeros_like(u))
    assert np.all(np.isfinite(normals))
    np.testing.assert_allclose(np.abs(normals @ [0.0, 0.0, 1.0]), 1.0, rtol=0, atol=1e-12)
    # a point within AXIS_RTOL of the axis counts as on it
    nudged = BSplineCurve(2, [0, 0, 0, 1, 1, 1], [[1e-12, 0, 1], [1, 0, 1], [1, 0, 0]])
    row = geometry.revolve(nudged).control_points[:, 0]
    np.testing.assert_array_equal(row, np.tile([1e-12, 0, 1], (9, 1)))


def test_bad_revolutions_are_refused() -> None:
    crossing = BSplineCurve(1, [0, 0, 1, 1], [[1.0, 0, 0], [-1.0, 0, 1]])
    with pytest.raises(geometry.ControlPointsError) as info:
        geometry.revolve(crossing)
    assert info.value.field == "profile" and "crosses the axis" in str(info.value)
    # a control polygon across the axis whose curve stays on one side is accepted
    bulge = BSplineCurve(2, [0, 0, 0, 1, 1, 1], [[0.1, 0, 0], [-0.05, 0, 1], [0.1, 0, 2]])
    assert float(np.min(bulge.evaluate(np.linspace(0, 1, 101))[:, 0])) > 0
    geometry.revolve(bulge)
    on_axis = BSplineCurve(1, [0, 0, 1, 1], [[0, 0, 0], [0, 0, 1.0]])
    with pytest.raises(geometry.ControlPointsError, match="on the axis"):
        geometry.revolve(on_axis)
    flat = BSplineCurve(1, [0, 0, 1, 1], [[1.0, 0], [2.0, 1]])
    with pytest.raises(geometry.ControlPointsError, match="3D"):
        geometry.revolve(flat)
    profile = profile_curve(np.random.default_rng(3))
    with pytest.raises(geometry.GeometryError) as info:
        geometry.revolve(profile, axis_direction=(0, 0, 0))
    assert info.value.field == "axis_direction"
    for angle in (0.0, -1.0, 7.0, float("nan"), "x"):
        with pytest.raises(geometry.ParameterError):
            geometry.revolve(profile, angle=angle)  # type: ignore[arg-type]
    with pytest.raises(geometry.ControlPointsError):
        geometry.revolve("not a curve")  # type: ignore[arg-type]
    with pytest.raises(geometry.GeometryError) as info:
        geometry.torus(1.0, 2.0)
    assert info.value.field == "minor_radius"
    for call, field in (
        (lambda: geometry.sphere(-1.0), "radius"),
        (lambda: geometry.cylinder(1.0, 0.0), "height"),
        (lambda: geometry.cone(1.0, 1.0, top_radius=-0.5), "top_radius"),
        (lambda: geometry.sphere(1.0, center=(0, 0)), "axis_origin"),
    ):
        with pytest.raises(geometry.GeometryError) as info:
            call()
        assert info.value.field == field
