"""The linear systems of curve and surface fitting, and the parameters and knots they are solved at.

Shared by :mod:`geometry.fit` (interpolation and least squares of points and
grids) and :mod:`geometry.primitives` (skinning sections in :func:`loft`).
The functions trust their input (validated parameters, strictly increasing,
with matching knots); the public fitting functions check it first.

The collocation matrix of a B-spline basis at parameters that satisfy the
Schoenberg-Whitney condition is banded and totally positive, so banded LU
needs no pivoting (de Boor); the least-squares normal matrix is banded and
symmetric positive definite, solved by banded Cholesky as scipy's
``make_lsq_spline`` does. No dense ``n x n`` matrix is ever formed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from . import _kernels
from .basis import basis_function_derivatives
from .errors import FitError
from .tolerances import POINT_RTOL

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def averaging_sites(sites: FloatArray, degree: int) -> FloatArray:
    """Knots by averaging ``degree`` consecutive sites (The NURBS Book eq. 9.8), for increasing ``sites``.

    Returns
    -------
    (len(sites) + degree + 1,) float64
        ``degree + 1`` copies of the first and last site at the ends.
    """
    n = sites.size - 1
    p = degree
    sums = np.cumsum(np.concatenate(([0.0], sites)))
    j = np.arange(1, n - p + 1)
    interior = (sums[j + p] - sums[j]) / p
    return np.concatenate((np.full(p + 1, sites[0]), interior, np.full(p + 1, sites[-1])))


def spread_indices(count: int, chosen: int) -> IntArray:
    """``chosen`` of the indices ``0 .. count - 1`` spread evenly, first and last included, strictly increasing.

    Index ``i`` is ``i (count - 1) / (chosen - 1)`` rounded, counted from the nearer end, so
    reversing the data reverses the choice (except for a middle index exactly halfway between
    two). Needs ``2 <= chosen <= count``.
    """
    m = count - 1
    n = chosen - 1
    i = np.arange(n + 1, dtype=np.int64)
    # floor(x + 1/2) in integers: (2 i m + n) // (2 n)
    from_start = (2 * i * m + n) // (2 * n)
    from_end = m - (2 * (n - i) * m + n) // (2 * n)
    return np.where(2 * i <= n, from_start, from_end)


def schoenberg_whitney(knots: FloatArray, degree: int, sites: FloatArray) -> int:
    """The first basis function left without a site of its own, or -1 when the condition holds.

    The Schoenberg-Whitney condition (de Boor, A Practical Guide to Splines, XIII): the
    collocation or least-squares matrix ``A[k, j] = N_j(sites[k])`` of sorted ``sites`` has full
    column rank exactly when there are sites ``s_0 < s_1 < ... < s_n`` with ``N_j(s_j) > 0`` for
    every basis function ``j``. The earliest such choice is found greedily: site ``j`` of the
    choice is ``max(previous + 1, first site in the support of N_j)`` (a cumulative maximum).
    """
    p = degree
    n = knots.size - p - 2
    spans = np.empty(sites.size, dtype=np.int64)
    values = np.empty((sites.size, p + 1))
    _kernels.basis_table(knots, p, n, np.ascontiguousarray(sites), spans, values)
    rows = np.repeat(np.arange(sites.size), p + 1)
    columns = (spans[:, None] - p + np.arange(p + 1)).reshape(-1)
    positive = values.reshape(-1) > 0.0
    first = np.full(n + 1, sites.size, dtype=np.int64)
    last = np.full(n + 1, -1, dtype=np.int64)
    np.minimum.at(first, columns[positive], rows[positive])
    np.maximum.at(last, columns[positive], rows[positive])
    index = np.arange(n + 1)
    chosen = index + np.maximum.accumulate(first - index)
    missing = np.flatnonzero(chosen > last)
    return int(missing[0]) if missing.size else -1


def grid_parameters(grid: FloatArray, method: str, axis: int, field: str) -> FloatArray:
    """Parameters of the grid's lines along ``axis``, averaged over the other direction (The NURBS Book eq. 9.18).

    Lines of zero length (a pole: every point of the line the same) do not vote.
    """
    q = np.moveaxis(grid, axis, 0)  # (m + 1, other, dim)
    m = q.shape[0] - 1
    if method == "uniform":
        return np.linspace(0.0, 1.0, m + 1)
    steps = np.linalg.norm(np.diff(q, axis=0), axis=2)  # (m, other)
    if method == "centripetal":
        steps = np.sqrt(steps)
    totals = steps.sum(axis=0)
    extent = float(np.max(np.ptp(grid.reshape(-1, grid.shape[2]), axis=0)))
    voting = totals > POINT_RTOL * max(extent, 1e-300)
    if not np.any(voting):
        raise FitError(f"{field}: every line of points in this direction has zero length", field)
    cumulative = np.concatenate((np.zeros((1, int(voting.sum()))), np.cumsum(steps[:, voting], axis=0)))
    parameters = np.mean(cumulative / totals[voting], axis=1)
    parameters[0] = 0.0
    parameters[-1] = 1.0
    short = np.flatnonzero(np.diff(parameters) <= POINT_RTOL)
    if short.size:
        i = int(short[0]) + 1
        which = f"{field}[{i}]" if axis == 0 else f"{field}[:][{i}]"
        raise FitError(f"{which} repeats the line of points before it; {method} parameters need distinct lines", which)
    return parameters


class Solution(NamedTuple):
    """Control points of a banded solve and the estimated condition number of what was solved."""

    #: ``(n + 1, columns)`` float64.
    control: FloatArray
    #: LAPACK's 1-norm estimate (``dgbcon``) of the condition number of the normal matrix
    #: ``N^T W N`` of least squares, or the square of the collocation matrix's (the normal
    #: matrix's condition for a square system); NaN where it was not estimated.
    condition: float


def _band_solve(ab: FloatArray, kl: int, ku: int, rhs: FloatArray, estimate: bool) -> tuple[FloatArray, float, int]:
    """``dgbtrf`` + ``dgbtrs`` (what ``dgbsv`` does) and, when asked, ``dgbcon``'s 1-norm condition estimate.

    ``ab`` is LAPACK's general band storage ``(2 kl + ku + 1, n)`` with the first ``kl`` rows free.
    Returns ``(solution, condition, info)``; ``info > 0`` means an exactly singular matrix.
    """
    from scipy.linalg.lapack import dgbcon, dgbtrf, dgbtrs  # scipy loads where it is used: see geometry/__init__

    norm = float(np.max(np.sum(np.abs(ab), axis=0))) if estimate else 0.0
    lu, pivots, info = dgbtrf(ab, kl, ku, overwrite_ab=True)
    if info != 0:
        return rhs, np.inf, info
    condition = float("nan")
    if estimate:
        rcond, _ = dgbcon(kl, ku, lu, pivots, norm)
        condition = np.inf if rcond == 0.0 else 1.0 / rcond
    solution, info = dgbtrs(lu, kl, ku, rhs, pivots, overwrite_b=True)
    return solution, condition, info


def _refuse_ill_conditioned(condition: float, limit: float | None, count_field: str, count: int, what: str) -> None:
    if limit is not None and not condition <= limit:
        raise FitError(
            f"{count_field}: {count} control points are not determined by these parameters: the {what} "
            f"system's condition number is about {condition:.2g}, above {limit:g} (FIT_CONDITION_LIMIT); "
            f"use fewer control points",
            count_field,
        )


def collocation_solve(
    parameters: FloatArray,
    knots: FloatArray,
    degree: int,
    data: FloatArray,
    field: str,
    condition_limit: float | None = None,
    count_field: str = "n_control",
    conditions: Sequence[tuple[int, float, int, FloatArray]] = (),
) -> Solution:
    """Control points ``P`` with ``sum_j N_j(parameters[k]) P_j = data[k]`` (banded LU, A9.1).

    ``data`` is ``(m + 1, columns)``: every column is solved with the one factorization.
    ``conditions`` add equations ``sum_j N_j^(order)(t) P_j = value`` as ``(row, t, order,
    value)``; the points fill the other rows in order, and there are ``m + 1 + len(conditions)``
    control points (the knots must count as many). With ``condition_limit`` the condition number
    is estimated and a system whose normal matrix (the collocation matrix squared) is worse
    conditioned is refused with a :class:`FitError` on ``count_field``.
    """
    p = degree
    n = parameters.size + len(conditions) - 1
    taken = np.zeros(n + 1, dtype=bool)
    taken[[row for row, _, _, _ in conditions]] = True
    rows = np.flatnonzero(~taken).astype(np.int64)
    u = np.ascontiguousarray(parameters)
    derivative_rows = [
        (row, basis_function_derivatives(knots, p, [t], order), order) for row, t, order, _ in conditions
    ]
    for band in (max(p - 1, 0), p):
        abt = np.zeros((n + 1, 3 * band + 1))
        offset = 2 * band
        if _kernels.collocation_banded(knots, p, n, u, rows, abt, offset) >= 0:
            continue
        for row, (spans, ders), order in derivative_rows:
            columns = int(spans[0]) - p + np.arange(p + 1)
            if np.any(np.abs(row - columns) > band):
                break
            abt[columns, offset + row - columns] = ders[0, order]
        else:
            break
    else:
        raise FitError(f"{field}: the collocation system is not banded for these parameters", field)
    rhs = np.zeros((n + 1, data.shape[1]), order="F")
    rhs[rows] = data
    for row, _, _, value in conditions:
        rhs[row] = value
    control, condition, info = _band_solve(abt.T, band, band, rhs, condition_limit is not None)
    if info != 0 or not np.all(np.isfinite(control)):
        raise FitError(f"{field}: the interpolation system is singular for these parameters", field)
    condition = condition**2
    _refuse_ill_conditioned(condition, condition_limit, count_field, n + 1, "interpolation")
    return Solution(np.ascontiguousarray(control), condition)


def least_squares_fixed_ends(
    parameters: FloatArray,
    knots: FloatArray,
    degree: int,
    n_control: int,
    data: FloatArray,
    field: str,
    weights: FloatArray | None = None,
    condition_limit: float | None = None,
    count_field: str = "n_control",
) -> Solution:
    """Least-squares control points of every column of ``data`` with the first and last points kept (9.4.1).

    ``weights`` (one per data row, all 1 by default) weigh the squared distances. The banded
    normal equations are factorized once (LU, ``dgbtrf``) for every column. With
    ``condition_limit`` their condition number is estimated and a worse conditioned system is
    refused with a :class:`FitError` on ``count_field``: its solution would be fixed by rounding
    and noise, not by the data (control points far outside the data, the curve swinging between
    the samples).
    """
    p = degree
    m = data.shape[0] - 1
    n = n_control - 1
    columns = data.shape[1]
    w = np.ones(m + 1) if weights is None else np.ascontiguousarray(weights)
    ab = np.zeros((p + 1, n + 1))
    rhs = np.zeros((n + 1, columns))
    _kernels.normal_equations_banded(
        knots, p, n, np.ascontiguousarray(parameters), w, np.ascontiguousarray(data), ab, rhs
    )
    control = np.empty((n + 1, columns))
    control[0] = data[0]
    control[n] = data[m]
    if n < 2:
        return Solution(control, 1.0)
    # Move the fixed end points to the right-hand side. In upper banded storage
    # column j holds M[j - r, j] at row p - r.
    interior_rhs = rhs[1:n].copy()
    for r in range(1, p + 1):
        # M[0, r] (row 0, column r) -> contribution to equation r
        if r <= n - 1:
            interior_rhs[r - 1] -= ab[p - r, r] * data[0]
        # M[n - r, n] -> contribution to equation n - r
        if n - r >= 1:
            interior_rhs[n - r - 1] -= ab[p - r, n] * data[m]
    upper = ab[:, 1:n]
    size = n - 1
    # the symmetric band in LAPACK's general band storage (kl = ku = p, the first p rows free)
    general = np.zeros((3 * p + 1, size), order="F")
    for r in range(min(p, size - 1) + 1):
        general[2 * p - r, r:] = upper[p - r, r:]
        general[2 * p + r, : size - r] = upper[p - r, r:]
    solution, condition, info = _band_solve(general, p, p, np.asfortranarray(interior_rhs), condition_limit is not None)
    if info != 0 or not np.all(np.isfinite(solution)):
        raise FitError(
            f"{count_field}: the least-squares system is singular: {n_control} control points are not "
            "determined by these parameters; use fewer control points",
            count_field,
        )
    _refuse_ill_conditioned(condition, condition_limit, count_field, n_control, "least-squares")
    control[1:n] = solution
    return Solution(control, condition)
