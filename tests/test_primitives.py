"""Exact circles and arcs, and joined Bezier pieces."""

from __future__ import annotations

from math import pi, sqrt

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import geometry

RADIUS_RTOL = 1e-13


def unit(vector: np.ndarray) -> np.ndarray:
    return vector / np.linalg.norm(vector)


@given(
    st.tuples(st.floats(-100, 100), st.floats(-100, 100), st.floats(-100, 100)),
    st.floats(1e-3, 1e3),
    st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(lambda v: np.linalg.norm(v) > 1e-3),
)
def test_circle_keeps_its_radius_in_any_plane(center: tuple, radius: float, normal: tuple) -> None:
    ring = geometry.circle(center, radius, normal)
    t = np.linspace(0.0, 1.0, 10_000)
    points = ring.evaluate(t)
    distance = np.linalg.norm(points - np.array(center), axis=1)
    np.testing.assert_allclose(distance, radius, rtol=RADIUS_RTOL, atol=1e-13 * np.max(np.abs(center)))
    # in the plane through the center orthogonal to the normal
    offsets = (points - np.array(center)) @ unit(np.array(normal))
    assert np.max(np.abs(offsets)) <= 1e-12 * max(radius, np.max(np.abs(center)))


def test_circle_is_the_nine_point_construction() -> None:
    ring = geometry.circle((0.0, 0.0, 0.0), 1.0)
    np.testing.assert_array_equal(ring.knots, [0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1])
    assert ring.weights is not None
    np.testing.assert_allclose(ring.weights, [1, sqrt(2) / 2] * 4 + [1], rtol=0, atol=1e-16)
    assert ring.degree == 2 and ring.n_control == 9
    # a quarter turn per span, counter-clockwise about +Z starting on +X
    np.testing.assert_allclose(
        ring.evaluate([0, 0.25, 0.5, 0.75, 1]), [[1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0], [1, 0, 0]], atol=1e-15
    )
    np.testing.assert_allclose(ring.evaluate(0.125), [sqrt(0.5), sqrt(0.5), 0], atol=1e-15)
    flat = geometry.circle((1.0, 1.0), 2.0)
    assert flat.dim == 2
    np.testing.assert_allclose(flat.evaluate(0.25), [1.0, 3.0], atol=1e-15)


@pytest.mark.parametrize(
    ("sweep", "pieces"),
    [(pi / 4, 1), (pi / 2, 1), (pi / 2 + 1e-3, 2), (pi, 2), (1.2 * pi, 3), (1.5 * pi, 3), (1.7 * pi, 4), (2 * pi, 4)],
)
def test_arc_uses_the_fewest_pieces(sweep: float, pieces: int) -> None:
    start = 0.3
    piece = geometry.arc((1.0, -1.0, 2.0), 3.0, (0.0, 1.0, 1.0), start, start + sweep)
    assert piece.n_control == 2 * pieces + 1
    t = np.linspace(0, 1, 2001)
    distance = np.linalg.norm(piece.evaluate(t) - [1.0, -1.0, 2.0], axis=1)
    np.testing.assert_allclose(distance, 3.0, rtol=RADIUS_RTOL)
    # the end points are at the requested angles in the frame of plane_frame
    x, y, _ = geometry.plane_frame((0.0, 1.0, 1.0))
    for t_end, angle in ((0.0, start), (1.0, start + sweep)):
        expected = np.array([1.0, -1.0, 2.0]) + 3.0 * (np.cos(angle) * x + np.sin(angle) * y)
        np.testing.assert_allclose(piece.evaluate(t_end), expected, atol=1e-14)
    # length of the arc
    assert piece.length() == pytest.approx(3.0 * sweep, rel=1e-12)


def test_arc_is_on_the_circle_from_the_reference_direction() -> None:
    quarter = geometry.arc((0.0, 0.0, 0.0), 2.0, (0, 0, 1), 0.0, pi / 2, reference=(0, 1, 0))
    np.testing.assert_allclose(quarter.evaluate(0.0), [0, 2, 0], atol=1e-15)
    np.testing.assert_allclose(quarter.evaluate(1.0), [-2, 0, 0], atol=1e-15)


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: geometry.circle((0, 0, 0), -1.0), "radius"),
        (lambda: geometry.circle((0, 0, 0), float("nan")), "radius"),
        (lambda: geometry.circle((0, 0, 0), 1.0, (0, 0, 0)), "normal"),
        (lambda: geometry.circle((0, 0), 1.0, (0, 0, 1)), "normal"),
        (lambda: geometry.circle((0, 0, 0, 0), 1.0), "center"),
        (lambda: geometry.arc((0, 0, 0), 1.0, None, 1.0, 1.0), "end_angle"),
        (lambda: geometry.arc((0, 0, 0), 1.0, None, 0.0, 7.0), "end_angle"),
        (lambda: geometry.circle((0, 0, 0), 1.0, (0, 0, 1), reference=(0, 0, 2)), "reference"),
    ],
)
def test_bad_primitives_are_refused(call: object, field: str) -> None:
    with pytest.raises(geometry.GeometryError) as raised:
        call()  # type: ignore[operator]
    assert raised.value.field == field


def test_join_bezier_example_from_the_issue() -> None:
    joined = geometry.join_bezier([[[0, 0], [1, 1], [2, 0]], [[2, 0], [3, -1], [4, 0]]])
    np.testing.assert_array_equal(joined.knots, [0, 0, 0, 1, 1, 2, 2, 2])
    assert joined.n_control == 5
    np.testing.assert_allclose(joined.evaluate([0.5, 1.0, 1.5]), [[1, 0.5], [2, 0], [3, -0.5]], atol=1e-15)


def test_join_rational_bezier_pieces_scales_weights() -> None:
    quarter = geometry.arc((0.0, 0.0), 1.0, None, 0.0, pi / 2)
    second = geometry.arc((0.0, 0.0), 1.0, None, pi / 2, pi)
    # scale the second piece's weights: same shape, different homogeneous representation
    second = geometry.BSplineCurve(2, second.knots, second.control_points, np.asarray(second.weights) * 3.0)
    joined = geometry.join_bezier([quarter, second])
    t = np.linspace(0, 2, 801)
    np.testing.assert_allclose(np.linalg.norm(joined.evaluate(t), axis=1), 1.0, rtol=1e-14)


def test_join_bezier_refuses_gaps_and_mixed_degrees() -> None:
    with pytest.raises(geometry.ControlPointsError) as raised:
        geometry.join_bezier([[[0, 0], [1, 1], [2, 0]], [[2.5, 0], [3, -1], [4, 0]]])
    assert raised.value.field == "pieces[1]"
    with pytest.raises(geometry.ControlPointsError) as raised:
        geometry.join_bezier([[[0, 0], [1, 1], [2, 0]], [[2, 0], [4, 0]]])
    assert raised.value.field == "pieces[1]"
    with pytest.raises(geometry.ControlPointsError):
        geometry.join_bezier([])
