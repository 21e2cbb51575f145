"""B-spline and NURBS surfaces: evaluation against independent oracles (the recursive
definition, scipy's NdBSpline, finite differences), shape-preserving operations,
the wire format and refusal of bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import NdBSpline
from test_surface_oracle import naive_surface, random_surface, scale, surfaces

import geometry
from geometry import BSplineSurface

#: shape-preserving operations must agree to this, relative to the control net's size
SHAPE_RTOL = 1e-12


def grid_samples(surface: BSplineSurface, count: int = 9) -> tuple[np.ndarray, np.ndarray]:
    """A grid of parameters over the domain including every knot (where spans change)."""
    (a, b), (c, d) = surface.domain_u, surface.domain_v
    us = np.unique(
        np.concatenate((np.linspace(a, b, count), surface.knots_u[(surface.knots_u >= a) & (surface.knots_u <= b)]))
    )
    vs = np.unique(
        np.concatenate((np.linspace(c, d, count), surface.knots_v[(surface.knots_v >= c) & (surface.knots_v <= d)]))
    )
    uu, vv = np.meshgrid(us, vs, indexing="ij")
    return uu.reshape(-1), vv.reshape(-1)


def assert_same_shape(first: BSplineSurface, second: BSplineSurface) -> None:
    u, v = grid_samples(first, 13)
    np.testing.assert_allclose(first.evaluate(u, v), second.evaluate(u, v), rtol=0, atol=SHAPE_RTOL * scale(first))


@settings(max_examples=40)
@given(surfaces(max_degree=4, rational=None, clamped=None, dim=(1, 2, 3, 4, 5)))
def test_evaluate_equals_the_recursive_definition(surface: BSplineSurface) -> None:
    u, v = grid_samples(surface, 5)
    ours = surface.evaluate(u, v)
    naive = np.array([naive_surface(surface, x, y) for x, y in zip(u, v)])
    np.testing.assert_allclose(ours, naive, rtol=0, atol=1e-12 * scale(surface))


@settings(max_examples=40)
@given(surfaces(degree=3, rational=None, clamped=None, dim=3))
def test_bicubic_fast_path_equals_the_recursive_definition(surface: BSplineSurface) -> None:
    """Bicubic 3D surfaces take their own unrolled kernel; every knot and both ends of the domain included."""
    u, v = grid_samples(surface, 7)
    ours = surface.evaluate(u, v)
    naive = np.array([naive_surface(surface, x, y) for x, y in zip(u, v)])
    np.testing.assert_allclose(ours, naive, rtol=0, atol=1e-12 * scale(surface))
    corners = surface.evaluate([surface.domain_u[0], surface.domain_u[1]], [surface.domain_v[0], surface.domain_v[1]])
    if surface.knots_u[0] == surface.knots_u[3] and surface.knots_v[0] == surface.knots_v[3]:
        np.testing.assert_allclose(corners[0], surface.control_points[0, 0], rtol=0, atol=1e-15 * scale(surface))
    if surface.knots_u[-1] == surface.knots_u[-4] and surface.knots_v[-1] == surface.knots_v[-4]:
        np.testing.assert_allclose(corners[1], surface.control_points[-1, -1], rtol=0, atol=1e-15 * scale(surface))


@given(surfaces(rational=False, clamped=None, dim=2), st.integers(0, 3))
def test_non_rational_values_and_derivatives_match_scipy_ndbspline(surface: BSplineSurface, order: int) -> None:
    (a, b), (c, d) = surface.domain_u, surface.domain_v
    rng = np.random.default_rng(0)
    u = rng.uniform(a, b, 30)
    v = rng.uniform(c, d, 30)
    spline = NdBSpline((surface.knots_u, surface.knots_v), surface.control_points, (surface.degree_u, surface.degree_v))
    ders = surface.derivatives(u, v, order)
    for k in range(order + 1):
        for m in range(order + 1 - k):
            reference = spline(np.column_stack((u, v)), nu=(k, m))
            size = max(1.0, float(np.max(np.abs(reference))))
            np.testing.assert_allclose(ders[k, m], reference, rtol=0, atol=1e-10 * size)
    # above the total order the array is zero
    if order >= 1:
        assert np.all(ders[order, 1:] == 0) and np.all(ders[1:, order] == 0)


@given(surfaces(rational=True, max_degree=4))
def test_rational_derivatives_match_finite_differences(surface: BSplineSurface) -> None:
    (a, b), (c, d) = surface.domain_u, surface.domain_v
    rng = np.random.default_rng(1)
    u = rng.uniform(a, b, 12)
    v = rng.uniform(c, d, 12)
    hu, hv = 1e-5 * (b - a), 1e-5 * (d - c)
    far = (np.min(np.abs(u[:, None] - surface.knots_u[None]), axis=1) > 10 * hu) & (
        np.min(np.abs(v[:, None] - surface.knots_v[None]), axis=1) > 10 * hv
    )
    u, v = u[far], v[far]
    if u.size == 0:
        return
    ders = surface.derivatives(u, v, 2)
    fu = (surface.evaluate(u + hu, v) - surface.evaluate(u - hu, v)) / (2 * hu)
    fv = (surface.evaluate(u, v + hv) - surface.evaluate(u, v - hv)) / (2 * hv)
    fuv = (surface.derivatives(u, v + hv, 1)[1, 0] - surface.derivatives(u, v - hv, 1)[1, 0]) / (2 * hv)
    fuu = (surface.derivatives(u + hu, v, 1)[1, 0] - surface.derivatives(u - hu, v, 1)[1, 0]) / (2 * hu)
    # central differences: O(h^2) truncation plus rounding eps / h, relative to the derivative's size
    for exact, approx in ((ders[1, 0], fu), (ders[0, 1], fv), (ders[1, 1], fuv), (ders[2, 0], fuu)):
        size = max(1.0, float(np.max(np.abs(exact))))
        np.testing.assert_allclose(exact, approx, rtol=0, atol=1e-5 * size)


def test_evaluate_shapes_broadcast_and_the_grid() -> None:
    surface = random_surface(np.random.default_rng(3))
    assert surface.evaluate(0.3, 0.4).shape == (3,)
    assert surface.evaluate(np.zeros((2, 5)), 0.5).shape == (2, 5, 3)
    assert surface.evaluate(np.zeros(4), np.zeros((3, 1))).shape == (3, 4, 3)
    assert surface.evaluate([], []).shape == (0, 3)
    assert surface.derivatives(0.3, 0.2, 2).shape == (3, 3, 3)
    assert surface.derivatives(np.zeros(7), np.zeros(7), 1).shape == (2, 2, 7, 3)
    assert surface.normal(0.3, 0.4).shape == (3,)
    us = np.linspace(0, 1, 37)
    vs = np.linspace(0, 1, 23) ** 2
    grid = surface.evaluate_grid(us, vs)
    uu, vv = np.meshgrid(us, vs, indexing="ij")
    np.testing.assert_allclose(grid, surface.evaluate(uu, vv), rtol=0, atol=1e-14 * scale(surface))
    assert surface.evaluate_grid([], vs).shape == (0, 23, 3)


def test_large_batches_use_the_parallel_kernels_and_agree() -> None:
    surface = random_surface(np.random.default_rng(4))
    rng = np.random.default_rng(5)
    u, v = rng.random(50_000), rng.random(50_000)
    big = surface.evaluate(u, v)
    small = np.concatenate([surface.evaluate(u[i : i + 1000], v[i : i + 1000]) for i in range(0, u.size, 1000)])
    np.testing.assert_array_equal(big, small)
    us, vs = np.sort(rng.random(300)), np.sort(rng.random(200))
    np.testing.assert_array_equal(
        surface.evaluate_grid(us, vs),
        np.concatenate([surface.evaluate_grid(us[i : i + 10], vs) for i in range(0, 300, 10)]),
    )


def test_clamped_corners_and_edges_are_the_control_net() -> None:
    plain = random_surface(np.random.default_rng(6), rational=False)
    net = plain.control_points
    corners = plain.evaluate([0.0, 1.0, 0.0, 1.0], [0.0, 0.0, 1.0, 1.0])
    np.testing.assert_array_equal(corners, [net[0, 0], net[-1, 0], net[0, -1], net[-1, -1]])
    # rational: (w P) / w rounds, within an ulp or two
    surface = random_surface(np.random.default_rng(6), rational=True)
    net = surface.control_points
    corners = surface.evaluate([0.0, 1.0, 0.0, 1.0], [0.0, 0.0, 1.0, 1.0])
    np.testing.assert_allclose(corners, [net[0, 0], net[-1, 0], net[0, -1], net[-1, -1]], rtol=4e-16, atol=0)
    edge = surface.isocurve("u", 0.0)
    np.testing.assert_array_equal(edge.control_points, net[0])
    np.testing.assert_array_equal(edge.weights, surface.weights[0])  # type: ignore[index]


@given(surfaces(rational=None, clamped=None), st.sampled_from(["u", "v"]), st.floats(0.05, 0.95), st.integers(1, 3))
def test_knot_insertion_keeps_the_shape(surface: BSplineSurface, direction: str, where: float, times: int) -> None:
    knots, degree = (surface.knots_u, surface.degree_u) if direction == "u" else (surface.knots_v, surface.degree_v)
    a, b = surface.domain_u if direction == "u" else surface.domain_v
    t = a + where * (b - a)
    existing = int(np.count_nonzero(knots == geometry.curve.modify.snap_to_knot(knots, t)))
    if existing + times > degree:
        with pytest.raises(geometry.KnotVectorError):
            surface.insert_knot(direction, t, times)  # type: ignore[arg-type]
        return
    refined = surface.insert_knot(direction, t, times)  # type: ignore[arg-type]
    count = refined.n_control_u if direction == "u" else refined.n_control_v
    before = surface.n_control_u if direction == "u" else surface.n_control_v
    assert count == before + times
    assert_same_shape(surface, refined)


@given(
    surfaces(rational=None, clamped=None),
    st.sampled_from(["u", "v"]),
    st.lists(st.floats(0.05, 0.95), min_size=1, max_size=6),
)
def test_refinement_keeps_the_shape(surface: BSplineSurface, direction: str, where: list[float]) -> None:
    a, b = surface.domain_u if direction == "u" else surface.domain_v
    new = [a + w * (b - a) for w in where]
    try:
        refined = surface.refine(direction, new)  # type: ignore[arg-type]
    except geometry.KnotVectorError:
        return  # a multiplicity above the degree: refused, tested below
    assert_same_shape(surface, refined)


@given(surfaces(rational=None, clamped=None, max_degree=4), st.sampled_from(["u", "v"]), st.integers(1, 2))
def test_degree_elevation_keeps_the_shape(surface: BSplineSurface, direction: str, times: int) -> None:
    elevated = surface.elevate_degree(direction, times)  # type: ignore[arg-type]
    degree = elevated.degree_u if direction == "u" else elevated.degree_v
    assert degree == (surface.degree_u if direction == "u" else surface.degree_v) + times
    assert_same_shape(surface, elevated)


@given(surfaces(rational=None, clamped=None))
def test_reverse_transpose_and_isocurves(surface: BSplineSurface) -> None:
    u, v = grid_samples(surface, 7)
    (a, b), (c, d) = surface.domain_u, surface.domain_v
    tol = SHAPE_RTOL * scale(surface)
    np.testing.assert_allclose(surface.reverse("u").evaluate(a + b - u, v), surface.evaluate(u, v), rtol=0, atol=tol)
    np.testing.assert_allclose(surface.reverse("v").evaluate(u, c + d - v), surface.evaluate(u, v), rtol=0, atol=tol)
    np.testing.assert_allclose(surface.transpose().evaluate(v, u), surface.evaluate(u, v), rtol=0, atol=tol)
    for t in (a, 0.5 * (a + b), b):
        iso = surface.isocurve("u", t)
        np.testing.assert_allclose(iso.evaluate(v), surface.evaluate(np.full_like(v, t), v), rtol=0, atol=tol)
    for t in (c, 0.3 * c + 0.7 * d, d):
        iso = surface.isocurve("v", t)
        np.testing.assert_allclose(iso.evaluate(u), surface.evaluate(u, np.full_like(u, t)), rtol=0, atol=tol)


def test_operations_return_new_immutable_surfaces() -> None:
    surface = random_surface(np.random.default_rng(7))
    for array in (surface.control_points, surface.weights, surface.knots_u, surface.knots_v):
        with pytest.raises(ValueError):
            array[0] = 0  # type: ignore[index]
    other = surface.insert_knot("u", 0.5)
    assert other is not surface and surface.n_control_u == 6
    assert surface == BSplineSurface.from_dict(surface.to_dict())
    assert surface != other


def test_wire_format_round_trip_and_dispatch() -> None:
    surface = random_surface(np.random.default_rng(8))
    data = surface.to_dict()
    assert data["type"] == "bspline_surface"
    assert np.array(data["control_points"]).shape == (6, 7, 3)
    assert np.array(data["weights"]).shape == (6, 7)
    back = geometry.from_dict(data)
    assert isinstance(back, BSplineSurface) and back == surface
    plain = random_surface(np.random.default_rng(9), rational=False)
    assert plain.to_dict()["weights"] is None
    assert geometry.from_dict(plain.to_dict()) == plain
    curve = geometry.circle((0, 0, 0), 1.0)
    assert geometry.from_dict(curve.to_dict()) == curve


GOOD = {
    "degree_u": 1,
    "degree_v": 1,
    "knots_u": [0, 0, 1, 1],
    "knots_v": [0, 0, 1, 1],
    "control_points": [[[0, 0, 0], [0, 1, 0]], [[1, 0, 0], [1, 1, 1]]],
}


@pytest.mark.parametrize(
    ("change", "error", "field", "fragment"),
    [
        ({"degree_u": 0}, geometry.DegreeError, "degree_u", "between 1"),
        ({"degree_v": 2.5}, geometry.DegreeError, "degree_v", "integer"),
        ({"knots_u": [0, 0, 1]}, geometry.KnotVectorError, "knots_u", "n_control + degree + 1"),
        ({"knots_v": [0, 1, 0.5, 1]}, geometry.KnotVectorError, "knots_v[2]", "non-decreasing"),
        ({"knots_u": [0, 0, float("nan"), 1]}, geometry.KnotVectorError, "knots_u[2]", "finite"),
        ({"control_points": [[0, 0, 0], [1, 1, 1]]}, geometry.ControlPointsError, "control_points", "(n_u, n_v, dim)"),
        (
            {"control_points": [[[0, 0, 0], [0, 1, 0]], [[1, 0, 0], [1, 1, float("inf")]]]},
            geometry.ControlPointsError,
            "control_points[1][1][2]",
            "finite",
        ),
        (
            {"control_points": [[[0, 0, 0], [0, 1]], [[1, 0, 0], [1, 1, 1]]]},
            geometry.ControlPointsError,
            "control_points",
            "grid",
        ),
        ({"weights": [[1, 1], [1, -2]]}, geometry.WeightsError, "weights[1][1]", "positive"),
        ({"weights": [[1, 1e-200], [1, 1]]}, geometry.WeightsError, "weights[0][1]", "outside"),
        (
            {"control_points": [[[0, 0, 0], [0, 1, 0]], [[1, 0, 1e300], [1, 1, 1]]]},
            geometry.ControlPointsError,
            "control_points[1][0][2]",
            "largest coordinate",
        ),
        ({"weights": [[1, 1, 1], [1, 1, 1]]}, geometry.WeightsError, "weights", "shape (2, 2)"),
        ({"degree_u": 2}, geometry.ControlPointsError, "control_points", "at least 3"),
    ],
)
def test_bad_surfaces_are_refused(change: dict, error: type, field: str, fragment: str) -> None:
    data = {**GOOD, **change}
    with pytest.raises(error) as info:
        BSplineSurface(**data)
    assert info.value.field == field  # type: ignore[attr-defined]
    assert fragment in str(info.value)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ([], None),
        ({"type": "bspline_curve", **GOOD}, "type"),
        ({k: v for k, v in GOOD.items() if k != "knots_v"}, "knots_v"),
        ({**GOOD, "colour": "red"}, "colour"),
        ({**GOOD, "control_points": "abc"}, "control_points"),
    ],
)
def test_bad_wire_format_is_refused(data: object, field: str | None) -> None:
    with pytest.raises(
        geometry.FormatError if field in (None, "type", "knots_v", "colour") else geometry.GeometryError
    ) as info:
        BSplineSurface.from_dict(data)
    assert info.value.field == field


def test_bad_operations_are_refused() -> None:
    surface = random_surface(np.random.default_rng(10))
    with pytest.raises(geometry.ParameterError) as info:
        surface.evaluate(1.5, 0.5)
    assert info.value.field == "u"
    with pytest.raises(geometry.ParameterError) as info:
        surface.evaluate([0.1, 0.2], [0.1, float("nan")])
    assert info.value.field == "v[1]"
    with pytest.raises(geometry.ParameterError):
        surface.evaluate(np.zeros(3), np.zeros(4))
    with pytest.raises(geometry.ParameterError) as info:
        surface.insert_knot("w", 0.5)  # type: ignore[arg-type]
    assert info.value.field == "direction"
    with pytest.raises(geometry.ParameterError):
        surface.insert_knot("u", 1.0)
    with pytest.raises(geometry.KnotVectorError):
        surface.insert_knot("u", 0.5, 4)
    with pytest.raises(geometry.KnotVectorError):
        surface.refine("v", [0.5] * 4)
    with pytest.raises(geometry.KnotVectorError):
        surface.elevate_degree("u", 30)
    with pytest.raises(geometry.ParameterError):
        surface.isocurve("v", 2.0)
    with pytest.raises(geometry.ParameterError):
        surface.derivatives(0.5, 0.5, -1)
    with pytest.raises(geometry.ParameterError):
        surface.evaluate_grid(np.zeros((2, 2)), [0.5])
    flat = BSplineSurface(1, 1, [0, 0, 1, 1], [0, 0, 1, 1], [[[0, 0], [0, 1]], [[1, 0], [1, 1]]])
    with pytest.raises(geometry.ControlPointsError):
        flat.normal(0.5, 0.5)


@pytest.mark.parametrize(
    ("net", "shape"),
    [
        (np.zeros((2, 3, 3)), "one point"),
        (np.array([[[0, 0, 0], [1, 1, 1]], [[2, 2, 2], [3, 3, 3]]], dtype=float), "one line"),
    ],
)
def test_a_net_without_area_is_refused(net: np.ndarray, shape: str) -> None:
    # every surface point is an affine combination of the control points: no area, no normal, nothing to mesh
    knots_v = [0, 0, 1, 1] if net.shape[1] == 2 else [0, 0, 0.5, 1, 1]
    with pytest.raises(geometry.ControlPointsError, match=f"lie on {shape}") as info:
        BSplineSurface(1, 1, [0, 0, 1, 1], knots_v, net)
    assert info.value.field == "control_points"
    # a pole (one collapsed row) is fine
    pole = np.array([[[0, 0, 0], [0, 0, 0]], [[1, 0, 0], [0, 1, 0]]], dtype=float)
    BSplineSurface(1, 1, [0, 0, 1, 1], [0, 0, 1, 1], pole)


def test_parameters_within_rounding_of_the_domain_are_clamped() -> None:
    surface = random_surface(np.random.default_rng(11))
    np.testing.assert_array_equal(surface.evaluate(1.0 + 1e-15, -1e-16), surface.evaluate(1.0, 0.0))


def test_normals_are_unit_and_orthogonal_to_the_tangents() -> None:
    surface = random_surface(np.random.default_rng(12))
    rng = np.random.default_rng(13)
    u, v = rng.random(200), rng.random(200)
    n = surface.normal(u, v)
    ders = surface.derivatives(u, v, 1)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=0, atol=1e-14)
    for tangent in (ders[1, 0], ders[0, 1]):
        cosine = np.einsum("ij,ij->i", n, tangent) / np.linalg.norm(tangent, axis=1)
        np.testing.assert_allclose(cosine, 0.0, rtol=0, atol=1e-12)
    expected = np.cross(ders[1, 0], ders[0, 1])
    assert np.all(np.einsum("ij,ij->i", n, expected) > 0)


def test_normal_at_a_pole_is_the_limit_never_nan() -> None:
    sphere = geometry.sphere(2.0, center=(1.0, 0.0, -1.0), axis=(0.0, 0.0, 1.0))
    u = np.linspace(0.0, 1.0, 17)
    south = sphere.normal(u, np.zeros_like(u))
    north = sphere.normal(u, np.ones_like(u))
    np.testing.assert_allclose(south, np.tile([0.0, 0.0, -1.0], (17, 1)), rtol=0, atol=1e-12)
    np.testing.assert_allclose(north, np.tile([0.0, 0.0, 1.0], (17, 1)), rtol=0, atol=1e-12)
    # the limit agrees with the normal just off the pole
    near = sphere.normal(u, np.full_like(u, 1e-7))
    np.testing.assert_allclose(near, south, rtol=0, atol=1e-6)
    # the same with the pole on a u side (transposed), and with u reversed (the normal flips)
    np.testing.assert_allclose(sphere.transpose().normal(np.zeros_like(u), u), -south, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sphere.reverse("u").normal(u, np.ones_like(u)), -north, rtol=0, atol=1e-12)
    # a cone's apex: the limit along each ruling (normal of the cone there), outward
    cone = geometry.cone(1.0, 1.0)
    apex = cone.normal(u, np.ones_like(u))
    nearby = cone.normal(u, np.full_like(u, 1.0 - 1e-7))
    assert np.all(np.isfinite(apex))
    np.testing.assert_allclose(apex, nearby, rtol=0, atol=1e-6)


def test_area_and_volume_quadrature() -> None:
    # a flat bilinear square of side 2: area 4; unit cube-ish volumes are tested with the primitives
    square = BSplineSurface(1, 1, [0, 0, 1, 1], [0, 0, 1, 1], [[[0, 0, 0], [0, 2, 0]], [[2, 0, 0], [2, 2, 0]]])
    assert square.area() == pytest.approx(4.0, rel=1e-15)
    # degree elevation and knot insertion do not change the area (a height field: no folds, so the
    # integrand is smooth on every span and the quadrature converges)
    rng = np.random.default_rng(14)
    x, y = np.meshgrid(np.linspace(0, 3, 6), np.linspace(0, 2, 5), indexing="ij")
    net = np.stack((x, y, rng.uniform(-0.5, 0.5, x.shape)), axis=2)
    knots_u = [0, 0, 0, 0, 0.3, 0.6, 1, 1, 1, 1]
    knots_v = [0, 0, 0, 0, 0.5, 1, 1, 1, 1]
    surface = BSplineSurface(3, 3, knots_u, knots_v, net, rng.uniform(0.8, 1.25, x.shape))
    area = surface.area()
    assert surface.insert_knot("u", 0.41).area() == pytest.approx(area, rel=1e-12)
    assert surface.elevate_degree("v").area() == pytest.approx(area, rel=1e-12)
    assert surface.area(nodes=64) == pytest.approx(area, rel=1e-12)
