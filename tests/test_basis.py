"""Basis functions against the recursive definition and their identities."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from oracles import naive_basis
from scipy.interpolate import BSpline
from strategies import knot_vectors

import geometry

NAIVE_ATOL = 1e-14


@st.composite
def knots_and_parameters(draw: st.DrawFn) -> tuple[int, np.ndarray, int, np.ndarray]:
    degree = draw(st.integers(1, 8))
    n_control = draw(st.integers(degree + 1, degree + 9))
    knots = draw(knot_vectors(degree, n_control, clamped=draw(st.booleans())))
    a, b = knots[degree], knots[n_control]
    inner = draw(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=20))
    # every knot in the domain (including repeated ones and both ends), and random points
    t = np.concatenate((knots[(knots >= a) & (knots <= b)], a + (b - a) * np.array(inner)))
    return degree, knots, n_control, t


@given(knots_and_parameters())
def test_basis_matches_recursive_definition(case: tuple[int, np.ndarray, int, np.ndarray]) -> None:
    degree, knots, n_control, t = case
    dense = geometry.basis_matrix(knots, degree, t)
    naive = np.array([naive_basis(degree, knots, n_control, float(x)) for x in t])
    np.testing.assert_allclose(dense, naive, rtol=0, atol=NAIVE_ATOL)


@given(knots_and_parameters())
def test_partition_of_unity_non_negativity_and_local_support(case: tuple[int, np.ndarray, int, np.ndarray]) -> None:
    degree, knots, n_control, t = case
    spans, values = geometry.basis_functions(knots, degree, t)
    np.testing.assert_allclose(values.sum(axis=-1), 1.0, rtol=0, atol=1e-14)
    assert np.all(values >= -1e-15)
    # local support: the non-zero functions at t are span-p .. span, and knots[span] <= t <= knots[span+1]
    assert np.all(knots[spans] <= t) and np.all(t <= knots[spans + 1])
    dense = geometry.basis_matrix(knots, degree, t)
    columns = np.arange(n_control)
    outside = (columns[None, :] < (spans - degree)[:, None]) | (columns[None, :] > spans[:, None])
    assert np.all(dense[outside] == 0.0)


def test_find_span_special_cases() -> None:
    # The NURBS Book's example vector: U = {0,0,0,1,2,3,4,4,5,5,5}, p = 2.
    knots = np.array([0, 0, 0, 1, 2, 3, 4, 4, 5, 5, 5], dtype=float)
    assert geometry.find_span(knots, 2, 2.5) == 4
    # at a repeated knot: the last of the run
    assert geometry.find_span(knots, 2, 4.0) == 7
    # at the domain's end: the last non-empty span, not the index past it
    assert geometry.find_span(knots, 2, 5.0) == 7
    assert geometry.find_span(knots, 2, 0.0) == 2
    np.testing.assert_array_equal(geometry.find_span(knots, 2, [0.0, 0.5, 1.0, 5.0]), [2, 2, 3, 7])


def test_book_example_basis_values() -> None:
    # The NURBS Book Ex2.3: at u = 5/2, N_{2,2} = 1/8, N_{3,2} = 6/8, N_{4,2} = 1/8.
    knots = np.array([0, 0, 0, 1, 2, 3, 4, 4, 5, 5, 5], dtype=float)
    span, values = geometry.basis_functions(knots, 2, 2.5)
    assert span == 4
    np.testing.assert_allclose(values, [1 / 8, 6 / 8, 1 / 8], rtol=0, atol=1e-15)


@given(knots_and_parameters(), st.integers(0, 4))
def test_derivatives_match_scipy(case: tuple[int, np.ndarray, int, np.ndarray], order: int) -> None:
    degree, knots, n_control, t = case
    # away from knots (derivatives jump there), compare with scipy basis derivatives
    a, b = knots[degree], knots[n_control]
    inner = np.linspace(a, b, 23)[1:-1]
    gaps = np.min(np.abs(inner[:, None] - knots[None, :]), axis=1)
    inner = inner[gaps > 1e-6]
    if inner.size == 0:
        return
    spans, ders = geometry.basis_function_derivatives(knots, degree, inner, order)
    eye = np.eye(n_control)
    for k in range(order + 1):
        if k > degree:
            reference = np.zeros((inner.size, n_control))
        else:
            reference = np.stack([BSpline(knots, eye[i], degree)(inner, nu=k) for i in range(n_control)], axis=1)
        ours = np.zeros_like(reference)
        for r in range(degree + 1):
            ours[np.arange(inner.size), spans - degree + r] = ders[:, k, r]
        scale = max(1.0, float(np.max(np.abs(reference))))
        np.testing.assert_allclose(ours, reference, rtol=0, atol=1e-9 * scale)


def test_derivatives_above_degree_are_zero() -> None:
    knots = geometry.open_uniform_knots(6, 2)
    _, ders = geometry.basis_function_derivatives(knots, 2, [0.1, 0.5, 0.9], 4)
    assert np.all(ders[:, 3:, :] == 0.0)


def test_design_matrix_is_sparse_and_equals_dense() -> None:
    knots = geometry.open_uniform_knots(12, 3)
    t = np.linspace(0, 1, 50)
    sparse = geometry.design_matrix(knots, 3, t)
    assert sparse.nnz == 50 * 4
    reference = BSpline.design_matrix(t, knots, 3).toarray()
    np.testing.assert_allclose(sparse.toarray(), reference, rtol=0, atol=1e-15)


@pytest.mark.parametrize(
    ("t", "field"),
    [([0.5, np.nan], "t[1]"), ([1.5], "t[0]"), (-0.1, "t")],
)
def test_bad_parameters_are_refused_with_their_index(t: object, field: str) -> None:
    knots = geometry.open_uniform_knots(5, 2)
    with pytest.raises(geometry.ParameterError) as error:
        geometry.basis_functions(knots, 2, t)
    assert error.value.field == field
    assert field in str(error.value)
