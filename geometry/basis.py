"""B-spline basis functions, vectorized over parameters.

``find_span`` (The NURBS Book A2.1), the non-zero basis functions (A2.2) and
their derivatives (A2.3) for arrays of parameters, plus the dense and sparse
basis matrices used for plots and least squares. The loops themselves live
in :mod:`geometry._kernels`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _kernels
from .errors import KnotVectorError, ParameterError
from .knots import check_degree
from .tolerances import DOMAIN_RTOL

if TYPE_CHECKING:
    import scipy.sparse

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def check_parameters(t: ArrayLike, domain: tuple[float, float], field: str = "t") -> FloatArray:
    """Parameters as a float64 array inside ``domain``.

    Values outside by at most ``DOMAIN_RTOL`` times the domain's length are
    clamped onto it; farther ones, NaN and infinities raise :class:`ParameterError`.
    """
    try:
        array = np.asarray(t, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{field} must be numbers ({exc})", field) from None
    flat = array.reshape(-1)
    bad = np.flatnonzero(~np.isfinite(flat))
    if bad.size:
        i = int(bad[0])
        raise ParameterError(f"{field}[{i}] must be finite, got {flat[i]}", f"{field}[{i}]" if array.ndim else field)
    start, end = domain
    slack = DOMAIN_RTOL * (end - start)
    outside = np.flatnonzero((flat < start - slack) | (flat > end + slack))
    if outside.size:
        i = int(outside[0])
        where = f"{field}[{i}]" if array.ndim else field
        raise ParameterError(
            f"{where}={float(flat[i])!r} is outside the domain [{float(start)!r}, {float(end)!r}]", where
        )
    if flat.size and (flat.min() < start or flat.max() > end):
        array = np.clip(array, start, end)
    return array


def _prepare(knots: ArrayLike, degree: int, t: ArrayLike) -> tuple[FloatArray, int, int, FloatArray]:
    degree = check_degree(degree)
    k = np.ascontiguousarray(knots, dtype=np.float64)
    n = k.size - degree - 2
    if k.ndim != 1 or n < degree:
        raise KnotVectorError(
            f"knots must have at least 2 * (degree + 1) = {2 * degree + 2} values, got {k.size}", "knots"
        )
    params = check_parameters(t, (float(k[degree]), float(k[n + 1])))
    return k, degree, n, np.ascontiguousarray(params.reshape(-1))


def find_span(knots: ArrayLike, degree: int, t: ArrayLike) -> IntArray | int:
    """Knot span index of each parameter (The NURBS Book A2.1).

    ``knots[i] <= t < knots[i + 1]``; the last of a run of equal knots; the last
    non-empty span at the domain's end.
    """
    k, degree, n, params = _prepare(knots, degree, t)
    spans = np.empty(params.size, dtype=np.int64)
    values = np.empty((params.size, degree + 1))
    _kernels.basis_table(k, degree, n, params, spans, values)
    if np.ndim(t) == 0:
        return int(spans[0])
    return spans.reshape(np.shape(t))


def basis_functions(knots: ArrayLike, degree: int, t: ArrayLike) -> tuple[IntArray, FloatArray]:
    """Non-zero basis functions at each parameter (A2.2).

    Returns
    -------
    spans : S int64
        ``values[..., j]`` is ``N_{spans - degree + j, degree}(t)``.
    values : S + (degree + 1,) float64
    """
    k, degree, n, params = _prepare(knots, degree, t)
    spans = np.empty(params.size, dtype=np.int64)
    values = np.empty((params.size, degree + 1))
    _kernels.basis_table(k, degree, n, params, spans, values)
    shape = np.shape(t)
    return spans.reshape(shape), values.reshape(shape + (degree + 1,))


def basis_function_derivatives(knots: ArrayLike, degree: int, t: ArrayLike, order: int) -> tuple[IntArray, FloatArray]:
    """Non-zero basis functions and derivatives up to ``order`` (A2.3).

    Returns
    -------
    spans : S int64
    ders : S + (order + 1, degree + 1) float64
        ``ders[..., k, j]`` is the k-th derivative of ``N_{spans - degree + j}``.
    """
    k, degree, n, params = _prepare(knots, degree, t)
    order = check_order(order)
    spans = np.empty(params.size, dtype=np.int64)
    ders = np.empty((params.size, order + 1, degree + 1))
    _kernels.basis_derivative_table(k, degree, n, params, order, spans, ders)
    shape = np.shape(t)
    return spans.reshape(shape), ders.reshape(shape + (order + 1, degree + 1))


def basis_matrix(knots: ArrayLike, degree: int, t: ArrayLike) -> FloatArray:
    """Dense matrix ``B[i, j] = N_{j, degree}(t[i])`` of all basis functions.

    Returns
    -------
    (len(t), n_control) float64
    """
    return design_matrix(knots, degree, t).toarray()


def design_matrix(knots: ArrayLike, degree: int, t: ArrayLike) -> scipy.sparse.csr_array:
    """Sparse CSR matrix ``B[i, j] = N_{j, degree}(t[i])`` (as scipy's ``BSpline.design_matrix``)."""
    import scipy.sparse  # scipy loads where it is used: see geometry/__init__

    k, degree, n, params = _prepare(knots, degree, t)
    spans = np.empty(params.size, dtype=np.int64)
    values = np.empty((params.size, degree + 1))
    _kernels.basis_table(k, degree, n, params, spans, values)
    columns = spans[:, None] - degree + np.arange(degree + 1)
    indptr = np.arange(0, params.size * (degree + 1) + 1, degree + 1)
    return scipy.sparse.csr_array((values.reshape(-1), columns.reshape(-1), indptr), shape=(params.size, n + 1))


def check_order(order: object) -> int:
    """A derivative order: a non-negative integer, else :class:`ParameterError` on ``order``."""
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 0:
        raise ParameterError(f"order must be a non-negative integer, got {order!r}", "order")
    return int(order)
