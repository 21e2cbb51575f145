"""B-spline and NURBS curves: evaluation against independent oracles, knot
operations that must leave the shape unchanged, and refusal of bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from oracles import naive_curve
from scipy.interpolate import BSpline
from strategies import curves

import geometry
from geometry import BSplineCurve

#: shape-preserving operations must agree to this, relative to the control net's size
SHAPE_RTOL = 1e-12


def scale(curve: BSplineCurve) -> float:
    return max(1.0, float(np.max(np.abs(curve.control_points))))


def samples(curve: BSplineCurve, count: int = 101) -> np.ndarray:
    a, b = curve.domain
    inner = np.linspace(a, b, count)
    knots = curve.knots[(curve.knots >= a) & (curve.knots <= b)]
    return np.concatenate((inner, knots))


def assert_same_shape(a: BSplineCurve, b: BSplineCurve, t: np.ndarray | None = None) -> None:
    t = samples(a) if t is None else t
    np.testing.assert_allclose(a.evaluate(t), b.evaluate(t), rtol=0, atol=SHAPE_RTOL * scale(a))


@given(curves(rational=False, clamped=None))
def test_non_rational_matches_scipy(curve: BSplineCurve) -> None:
    t = samples(curve)
    reference = BSpline(curve.knots, curve.control_points, curve.degree)(t)
    np.testing.assert_allclose(curve.evaluate(t), reference, rtol=0, atol=1e-13 * scale(curve))


@given(curves(clamped=None, max_degree=6))
def test_evaluate_equals_de_boor_and_the_recursive_definition(curve: BSplineCurve) -> None:
    t = samples(curve, 9)
    ours = curve.evaluate(t)
    by_insertion = np.array([geometry.de_boor(curve, x) for x in t])
    naive = np.array([naive_curve(curve.degree, curve.knots, curve.control_points, curve.weights, x) for x in t])
    np.testing.assert_allclose(ours, by_insertion, rtol=0, atol=1e-12 * scale(curve))
    np.testing.assert_allclose(ours, naive, rtol=0, atol=1e-12 * scale(curve))


def test_end_of_domain_and_repeated_knots() -> None:
    # interior knot of multiplicity p: the curve passes through a control point there
    knots = [0, 0, 0, 0.5, 0.5, 1, 1, 1]
    points = np.array([[0, 0], [1, 2], [2, 0], [3, 2], [4, 0]], dtype=float)
    curve = BSplineCurve(2, knots, points)
    np.testing.assert_array_equal(curve.evaluate(1.0), points[-1])
    np.testing.assert_array_equal(curve.evaluate(0.0), points[0])
    np.testing.assert_allclose(curve.evaluate(0.5), points[2], rtol=0, atol=1e-15)
    # an unclamped curve ends where its basis says, not at a control point
    uniform = BSplineCurve(3, geometry.uniform_knots(6, 3), np.arange(12.0).reshape(6, 2))
    end = uniform.evaluate(uniform.domain[1])
    np.testing.assert_allclose(end, (points_end := uniform.control_points[-3:]).T @ [1 / 6, 4 / 6, 1 / 6])
    assert points_end.shape == (3, 2)


def test_evaluate_shapes() -> None:
    curve = BSplineCurve(2, geometry.open_uniform_knots(4, 2), np.random.default_rng(1).random((4, 3)))
    assert curve.evaluate(0.3).shape == (3,)
    assert curve.evaluate(np.zeros((2, 5))).shape == (2, 5, 3)
    assert curve.evaluate([]).shape == (0, 3)
    assert curve.derivatives(0.3, 2).shape == (3, 3)
    assert curve.derivatives(np.zeros((4, 2)), 3).shape == (4, 4, 2, 3)
    line = BSplineCurve(1, [0, 0, 1, 1], [[0.0], [2.0]])
    np.testing.assert_array_equal(line.evaluate([0.25, 0.5]), [[0.5], [1.0]])


@given(curves(rational=False, max_degree=7), st.integers(1, 4))
def test_derivatives_match_scipy(curve: BSplineCurve, order: int) -> None:
    a, b = curve.domain
    t = np.linspace(a, b, 41)
    t = t[np.min(np.abs(t[:, None] - curve.knots[None, 1:-1]), axis=1) > 1e-6]
    ders = curve.derivatives(t, order)
    spline = BSpline(curve.knots, curve.control_points, curve.degree)
    for k in range(order + 1):
        reference = spline(t, nu=k) if k <= curve.degree else np.zeros_like(ders[0])
        size = max(1.0, float(np.max(np.abs(reference))))
        np.testing.assert_allclose(ders[k], reference, rtol=0, atol=1e-10 * size)


@given(curves(rational=True, max_degree=6))
def test_rational_derivatives_match_finite_differences(curve: BSplineCurve) -> None:
    a, b = curve.domain
    t = np.linspace(a, b, 17)
    gap = 1e-4 * (b - a)
    t = t[np.min(np.abs(t[:, None] - curve.knots[None, :]), axis=1) > 3 * gap]
    if t.size == 0:
        return
    h = 1e-6 * (b - a)
    ders = curve.derivatives(t, 2)
    first = (curve.evaluate(t + h) - curve.evaluate(t - h)) / (2 * h)
    second = (curve.evaluate(t + h * 100) - 2 * curve.evaluate(t) + curve.evaluate(t - h * 100)) / (h * 100) ** 2
    size1 = max(1.0, float(np.max(np.abs(ders[1]))))
    size2 = max(1.0, float(np.max(np.abs(ders[2]))))
    # central differences: O(h^2) truncation plus rounding eps/h
    np.testing.assert_allclose(ders[1], first, rtol=0, atol=1e-5 * size1)
    np.testing.assert_allclose(ders[2], second, rtol=0, atol=1e-3 * size2)


@given(curves(clamped=None), st.floats(0.01, 0.99), st.integers(1, 3))
def test_knot_insertion_keeps_the_shape(curve: BSplineCurve, where: float, times: int) -> None:
    a, b = curve.domain
    t = a + where * (b - a)
    existing = int(np.count_nonzero(curve.knots == geometry.curve.modify.snap_to_knot(curve.knots, t)))
    times = min(times, curve.degree - existing)
    if times < 1:
        with pytest.raises(geometry.KnotVectorError):
            curve.insert_knot(t, curve.degree - existing + 1)
        return
    inserted = curve.insert_knot(t, times)
    assert inserted.n_control == curve.n_control + times
    assert inserted.degree == curve.degree
    assert_same_shape(curve, inserted)


@given(curves(clamped=None), st.lists(st.floats(0.01, 0.99), min_size=1, max_size=6))
def test_refinement_keeps_the_shape(curve: BSplineCurve, where: list[float]) -> None:
    a, b = curve.domain
    new = a + np.array(sorted(set(where))) * (b - a)
    merged = np.sort(np.concatenate((curve.knots, new)))
    _, counts = np.unique(merged[(merged > a) & (merged < b)], return_counts=True)
    if counts.size and counts.max() > curve.degree:
        with pytest.raises(geometry.KnotVectorError):
            curve.refine(new)
        return
    refined = curve.refine(new)
    assert refined.n_control == curve.n_control + new.size
    assert_same_shape(curve, refined)
    # refinement and repeated insertion give the same control points
    one_by_one = curve
    for value in new:
        one_by_one = one_by_one.insert_knot(float(value))
    np.testing.assert_allclose(refined.control_points, one_by_one.control_points, rtol=0, atol=1e-12 * scale(curve))


@given(curves(clamped=None, max_degree=6), st.integers(1, 3))
def test_degree_elevation_keeps_the_shape(curve: BSplineCurve, times: int) -> None:
    elevated = curve.elevate_degree(times)
    assert elevated.degree == curve.degree + times
    assert_same_shape(curve, elevated)
    # every distinct interior knot's multiplicity grows by `times` (continuity unchanged)
    a, b = curve.domain
    _, before = np.unique(curve.knots[(curve.knots > a) & (curve.knots < b)], return_counts=True)
    _, after = np.unique(elevated.knots[(elevated.knots > a) & (elevated.knots < b)], return_counts=True)
    np.testing.assert_array_equal(after, before + times)


@given(curves(clamped=None), st.floats(0.05, 0.95))
def test_split_gives_two_curves_that_are_the_original(curve: BSplineCurve, where: float) -> None:
    a, b = curve.domain
    t = a + where * (b - a)
    left, right = curve.split(t)
    assert left.domain == (a, pytest.approx(t, abs=1e-12 * (b - a)))
    assert right.domain[0] == left.domain[1] and right.domain[1] == b
    size = SHAPE_RTOL * scale(curve)
    tl = np.linspace(a, left.domain[1], 31)
    tr = np.linspace(right.domain[0], b, 31)
    np.testing.assert_allclose(left.evaluate(tl), curve.evaluate(tl), rtol=0, atol=size)
    np.testing.assert_allclose(right.evaluate(tr), curve.evaluate(tr), rtol=0, atol=size)
    np.testing.assert_allclose(left.control_points[-1], right.control_points[0], rtol=0, atol=size)


@given(curves(clamped=None))
def test_reverse(curve: BSplineCurve) -> None:
    a, b = curve.domain
    reversed_curve = curve.reverse()
    ra, rb = reversed_curve.domain
    t = np.linspace(a, b, 51)
    np.testing.assert_allclose(
        reversed_curve.evaluate(ra + rb - t), curve.evaluate(t), rtol=0, atol=SHAPE_RTOL * scale(curve) * 10
    )
    assert_same_shape(curve, reversed_curve.reverse())


@given(curves(clamped=None))
def test_to_bezier_pieces_are_the_curve(curve: BSplineCurve) -> None:
    pieces = curve.to_bezier()
    a, b = curve.domain
    distinct = np.unique(curve.knots[(curve.knots >= a) & (curve.knots <= b)])
    assert len(pieces) == distinct.size - 1
    for piece in pieces:
        assert piece.n_control == curve.degree + 1
        t = np.linspace(*piece.domain, 11)
        np.testing.assert_allclose(piece.evaluate(t), curve.evaluate(t), rtol=0, atol=SHAPE_RTOL * scale(curve))
    rebuilt = geometry.join_bezier(pieces)
    # the joined pieces reproduce the curve (on the integer parametrization of join_bezier)
    for k, piece in enumerate(pieces):
        lo, hi = piece.domain
        s = np.linspace(0.0, 1.0, 7)
        np.testing.assert_allclose(
            rebuilt.evaluate(k + s), piece.evaluate(lo + s * (hi - lo)), rtol=0, atol=1e-11 * scale(curve)
        )


@given(curves(clamped=None, max_degree=6), st.floats(0.05, 0.95), st.integers(1, 3))
def test_knot_removal_round_trips(curve: BSplineCurve, where: float, times: int) -> None:
    a, b = curve.domain
    t = float(a + where * (b - a))
    t = geometry.curve.modify.snap_to_knot(curve.knots, t)
    existing = int(np.count_nonzero(curve.knots == t))
    times = min(times, curve.degree - existing)
    if times < 1:
        return
    inserted = curve.insert_knot(t, times)
    removed = inserted.remove_knot(t, times, tolerance=1e-9 * scale(curve))
    assert removed.n_control == curve.n_control
    np.testing.assert_allclose(removed.control_points, curve.control_points, rtol=0, atol=1e-8 * scale(curve))
    assert_same_shape(curve, removed)


def test_knot_removal_refuses_to_change_the_shape() -> None:
    points = np.array([[0, 0], [1, 3], [2, -1], [3, 4], [4, 0], [5, 2]], dtype=float)
    curve = BSplineCurve(3, geometry.open_uniform_knots(6, 3), points)
    with pytest.raises(geometry.KnotRemovalError, match="removed only 0 of 1 times"):
        curve.remove_knot(1 / 3)
    # with a loose tolerance the removal is allowed and the change stays below it
    loose = curve.remove_knot(1 / 3, tolerance=10.0)
    t = np.linspace(0, 1, 401)
    assert np.max(np.linalg.norm(loose.evaluate(t) - curve.evaluate(t), axis=1)) <= 10.0
    with pytest.raises(geometry.KnotRemovalError, match="not a knot"):
        curve.remove_knot(0.4)


def test_rational_knot_removal_bound_holds() -> None:
    circle = geometry.circle((0.0, 0.0, 0.0), 2.0)
    refined = circle.insert_knot(0.1).insert_knot(0.6)
    back = refined.remove_knot(0.1).remove_knot(0.6)
    assert back.n_control == circle.n_control
    t = np.linspace(0, 1, 1001)
    np.testing.assert_allclose(back.evaluate(t), circle.evaluate(t), rtol=0, atol=1e-9)


def test_operations_return_new_immutable_curves() -> None:
    curve = BSplineCurve(2, geometry.open_uniform_knots(5, 2), np.random.default_rng(3).random((5, 2)), [1, 2, 1, 2, 1])
    for array in (curve.knots, curve.control_points, curve.weights):
        assert array is not None and not array.flags.writeable
        with pytest.raises(ValueError):
            array[0] = 7.0
    before = curve.to_dict()
    curve.insert_knot(0.3)
    curve.elevate_degree()
    curve.split(0.5)
    assert curve.to_dict() == before


def test_wire_format_round_trip() -> None:
    curve = BSplineCurve(2, [0, 0, 0, 0.5, 1, 1, 1], [[0, 0], [1, 1], [2, 0], [3, 1]], [1, 0.5, 2, 1])
    data = curve.to_dict()
    assert data == {
        "type": "bspline_curve",
        "degree": 2,
        "knots": [0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0],
        "control_points": [[0.0, 0.0], [1.0, 1.0], [2.0, 0.0], [3.0, 1.0]],
        "weights": [1.0, 0.5, 2.0, 1.0],
    }
    assert geometry.from_dict(data) == curve
    assert BSplineCurve.from_dict({**data, "weights": None}).weights is None


@pytest.mark.parametrize(
    ("kwargs", "error", "field", "fragment"),
    [
        ({"degree": 0}, geometry.DegreeError, "degree", "between 1 and 25"),
        ({"degree": 26}, geometry.DegreeError, "degree", "between 1 and 25"),
        ({"degree": True}, geometry.DegreeError, "degree", "integer"),
        ({"knots": [0, 0, 0, 1, 1, 1]}, geometry.KnotVectorError, "knots", "got 6"),
        ({"knots": [0, 0, 0, 0.6, 0.4, 1, 1, 1]}, geometry.KnotVectorError, "knots[4]", "non-decreasing"),
        (
            {"control_points": [[0, 0], [1, np.inf], [2, 0], [3, 1], [4, 4]]},
            geometry.ControlPointsError,
            "control_points[1][1]",
            "finite",
        ),
        ({"control_points": [[0, 0], [1, 1]]}, geometry.ControlPointsError, "control_points", "at least 3"),
        (
            {"control_points": [[0, 0], [1], [2, 0], [3, 1], [4, 4]]},
            geometry.ControlPointsError,
            "control_points",
            "list of points",
        ),
        ({"weights": [1, 1, 0, 1, 1]}, geometry.WeightsError, "weights[2]", "positive"),
        ({"weights": [1, 1, 1]}, geometry.WeightsError, "weights", "one value per control point (5)"),
        ({"weights": [1, 1, np.nan, 1, 1]}, geometry.WeightsError, "weights[2]", "finite"),
        # products in evaluation would overflow to inf and give NaN: refused at the door
        ({"weights": [1, 1e200, 1, 1, 1]}, geometry.WeightsError, "weights[1]", "outside [1e-100, 1e+100]"),
        (
            {"control_points": [[0, 0], [1, 1], [2, 1e300], [3, 1], [4, 4]]},
            geometry.ControlPointsError,
            "control_points[2][1]",
            "beyond the largest coordinate",
        ),
        ({"knots": [0, 0, 0, 0.3, 0.6, 1e200, 1e200, 1e200]}, geometry.KnotVectorError, "knots[5]", "beyond"),
    ],
)
def test_bad_curves_are_refused(kwargs: dict, error: type, field: str, fragment: str) -> None:
    arguments = {
        "degree": 2,
        "knots": [0, 0, 0, 0.3, 0.6, 1, 1, 1],
        "control_points": [[0, 0], [1, 1], [2, 0], [3, 1], [4, 4]],
        "weights": None,
    }
    arguments.update(kwargs)
    with pytest.raises(error) as raised:
        BSplineCurve(**arguments)
    assert raised.value.field == field
    assert fragment in str(raised.value)


def test_bad_operations_are_refused() -> None:
    curve = BSplineCurve(2, [0, 0, 0, 0.5, 1, 1, 1], np.random.default_rng(0).random((4, 2)))
    with pytest.raises(geometry.ParameterError, match="outside the domain"):
        curve.evaluate([0.2, 1.5])
    with pytest.raises(geometry.ParameterError, match=r"t\[1\] must be finite"):
        curve.evaluate([0.2, np.nan])
    with pytest.raises(geometry.ParameterError, match="strictly inside"):
        curve.insert_knot(1.0)
    with pytest.raises(geometry.KnotVectorError, match="above the degree 2"):
        curve.insert_knot(0.5, 2)
    with pytest.raises(geometry.KnotVectorError, match="positive integer"):
        curve.insert_knot(0.2, 0)
    with pytest.raises(geometry.ParameterError, match="order"):
        curve.derivatives(0.2, -1)
    with pytest.raises(geometry.FormatError) as raised:
        geometry.from_dict({"type": "bspline_curve", "degree": 2, "knots": []})
    assert raised.value.field == "control_points"
    with pytest.raises(geometry.FormatError):
        geometry.from_dict({"type": "nurbs_blob"})
    with pytest.raises(geometry.FormatError, match="not a field"):
        BSplineCurve.from_dict({**curve.to_dict(), "colour": "red"})


def test_parameters_within_rounding_of_the_domain_are_clamped() -> None:
    curve = BSplineCurve(2, [0, 0, 0, 1, 1, 1], [[0.0], [1.0], [2.0]])
    np.testing.assert_array_equal(curve.evaluate(1.0 + 1e-15), [2.0])
    np.testing.assert_array_equal(curve.evaluate(-1e-15), [0.0])


def test_large_batches_use_the_parallel_kernel_and_agree() -> None:
    rng = np.random.default_rng(11)
    curve = BSplineCurve(3, geometry.open_uniform_knots(100, 3), rng.random((100, 3)), rng.uniform(0.5, 2, 100))
    t = rng.random(200_000)
    big = curve.evaluate(t)
    small = np.concatenate([curve.evaluate(chunk) for chunk in np.array_split(t, 20)])  # serial path
    np.testing.assert_array_equal(big, small)


def test_length_of_a_circle() -> None:
    ring = geometry.circle((1.0, 2.0, 3.0), 2.5, (0.3, -0.2, 1.0))
    assert ring.length() == pytest.approx(2 * np.pi * 2.5, rel=1e-13)


def test_arrays_are_c_contiguous_whatever_produced_them() -> None:
    # LAPACK returns Fortran-ordered solutions; the canonical layout of a curve is C order
    fitted = geometry.interpolate(np.random.default_rng(4).random((40, 3)), 3)
    for array in (fitted.knots, fitted.control_points):
        assert array.flags.c_contiguous
