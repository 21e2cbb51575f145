"""Knot vectors: constructors, validation messages, OpenCascade's form."""

from __future__ import annotations

import numpy as np
import pytest

import geometry
from geometry.knots import check_knots, is_clamped, knot_tolerance


def test_uniform_knots() -> None:
    knots = geometry.uniform_knots(5, 3)
    np.testing.assert_array_equal(knots, np.arange(9.0))
    curve = geometry.BSplineCurve(3, knots, np.random.default_rng(0).random((5, 2)))
    assert curve.domain == (3.0, 5.0)
    assert not knots.flags.writeable


def test_open_uniform_knots() -> None:
    knots = geometry.open_uniform_knots(7, 3)
    np.testing.assert_allclose(knots, [0, 0, 0, 0, 1 / 4, 2 / 4, 3 / 4, 1, 1, 1, 1], rtol=0, atol=0)
    assert is_clamped(knots, 3)
    np.testing.assert_array_equal(geometry.open_uniform_knots(3, 2), [0, 0, 0, 1, 1, 1])


def test_distinct_knots_round_trip() -> None:
    knots = np.array([0, 0, 0, 0.25, 0.25, 0.5, 1, 1, 1])
    values, multiplicities = geometry.distinct_knots(knots)
    np.testing.assert_array_equal(values, [0, 0.25, 0.5, 1])
    np.testing.assert_array_equal(multiplicities, [3, 2, 1, 3])
    np.testing.assert_array_equal(geometry.knots_from_multiplicities(values, multiplicities), knots)


def test_knot_equality_is_relative() -> None:
    # Knots in the thousands: an absolute epsilon of 1e-12 would be below their rounding.
    base = 1000.0
    knots = np.array([base, base, base, base + 0.5, base + 0.5 + 1e-13, base + 1, base + 1, base + 1])
    values, multiplicities = geometry.distinct_knots(knots)
    np.testing.assert_array_equal(multiplicities, [3, 2, 3])
    assert knot_tolerance(knots) == pytest.approx(1e-12 * (base + 1))
    # the curve constructor snaps the near-equal pair to one value
    curve = geometry.BSplineCurve(2, knots, np.zeros((5, 1)))
    assert curve.knots[3] == curve.knots[4]


@pytest.mark.parametrize(
    ("knots", "n_control", "fragment", "field"),
    [
        ([0, 0, 0, 1, 1], 4, "must have n_control + degree + 1 = 4 + 2 + 1 = 7 values, got 5", "knots"),
        ([0, 0, 0, 0.5, 0.2, 1, 1], 4, "knots must be non-decreasing: knots[4]=0.2 < knots[3]=0.5", "knots[4]"),
        ([0, 0, 0, np.nan, 1, 1, 1], 4, "knots[3] must be finite", "knots[3]"),
        (
            [0, 0, 0, 0.5, 0.5, 0.5, 1, 1, 1],
            6,
            "an interior knot of a degree 2 curve may be repeated at most 2",
            "knots[3]",
        ),
        ([1, 1, 1, 1, 1, 1, 1], 4, "empty domain", "knots"),
        ([0, 0, 0, 0, 1, 1, 1], 4, "repeated 4 times", "knots[0]"),
    ],
)
def test_bad_knots_name_the_field(knots: list[float], n_control: int, fragment: str, field: str) -> None:
    with pytest.raises(geometry.KnotVectorError) as error:
        check_knots(knots, 2, n_control)
    assert fragment in str(error.value)
    assert error.value.field == field
    assert isinstance(error.value, ValueError)


def test_counts_and_degrees_are_checked() -> None:
    with pytest.raises(geometry.DegreeError, match="between 1 and 25"):
        geometry.open_uniform_knots(30, 26)
    with pytest.raises(geometry.DegreeError, match="integer"):
        geometry.open_uniform_knots(5, 2.5)  # type: ignore[arg-type]
    with pytest.raises(geometry.KnotVectorError, match="at least degree \\+ 1 = 4"):
        geometry.uniform_knots(3, 3)
