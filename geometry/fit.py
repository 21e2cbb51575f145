"""Curve fitting: parameters, knot placement, interpolation and least squares.

The NURBS Book, chapter 9. Interpolation solves the banded collocation
system (it is totally positive, so banded LU needs no pivoting to be
stable); least squares forms the banded normal equations and solves them by
banded Cholesky, as scipy's ``make_lsq_spline`` does. No dense ``n x n``
matrix is ever formed.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb, factorial
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _fit_kernels, _kernels
from .curve import BSplineCurve, check_control_points
from .errors import FitError
from .knots import check_degree, check_knots, snap_knot_runs
from .solvers import (
    Solution,
    averaging_sites,
    collocation_solve,
    grid_parameters,
    least_squares_fixed_ends,
    schoenberg_whitney,
    spread_indices,
)
from .surface import BSplineSurface, check_surface_points
from .tolerances import FIT_CONDITION_LIMIT, POINT_RTOL

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Parametrization = Literal["uniform", "chord", "centripetal"]
PARAMETRIZATIONS = ("uniform", "chord", "centripetal")


def check_points(points: ArrayLike, field: str = "points", minimum: int = 2) -> FloatArray:
    """Data points as a ``(m + 1, dim)`` float64 array of finite values."""
    array = check_control_points(points, field)
    if array.shape[0] < minimum:
        raise FitError(f"{field} needs at least {minimum} points, got {array.shape[0]}", field)
    return np.ascontiguousarray(array)


def parametrize(points: ArrayLike, method: str = "chord", closed: bool = False) -> FloatArray:
    """Parameters of data points on ``[0, 1]`` (The NURBS Book 9.2.1).

    ``"uniform"``: equally spaced. ``"chord"``: proportional to the distance
    between consecutive points. ``"centripetal"``: to its square root (Lee).
    The first is 0.0 and the last exactly 1.0. With ``closed=True`` the
    segment from the last point back to the first is counted too, and the
    parameter 1.0 (the first point again) is left off.

    Returns
    -------
    (m + 1,) float64
    """
    return _parameters(check_points(points), _check_method(method), closed)


def _parameters(q: FloatArray, method: str, closed: bool) -> FloatArray:
    count = q.shape[0]
    segments = count if closed else count - 1
    if method == "uniform":
        parameters = np.arange(segments + 1, dtype=np.float64) / segments
    else:
        exponent = 0.5 if method == "centripetal" else 1.0
        parameters, shortest, where = _kernels.chord_parameters(q, exponent, closed)
        extent = float(np.max(q.max(axis=0) - q.min(axis=0)))
        if shortest <= POINT_RTOL * extent:
            which = f"points[{where % count}]"
            raise FitError(
                f"{which} repeats the point before it; {method} parameters need distinct consecutive points",
                which,
            )
        parameters /= parameters[-1]
    parameters[0] = 0.0
    parameters[-1] = 1.0
    return parameters[:count] if closed else parameters


def averaging_knots(parameters: ArrayLike, degree: int) -> FloatArray:
    """Knots by averaging ``degree`` consecutive parameters (The NURBS Book eq. 9.8).

    ``u_{j+p} = (1/p) * sum(ubar[j : j + p])`` for ``j = 1 .. n - p``, with
    ``p + 1`` copies of the first and last parameter at the ends.

    Returns
    -------
    (n + p + 2,) float64 for ``n + 1`` parameters
    """
    p = check_degree(degree)
    u = np.asarray(parameters, dtype=np.float64)
    if u.ndim != 1 or u.size < p + 1:
        raise FitError(f"parameters need at least degree + 1 = {p + 1} values, got {u.size}", "parameters")
    if np.any(np.diff(u) <= 0) or not np.all(np.isfinite(u)):
        raise FitError("parameters must be finite and strictly increasing", "parameters")
    return averaging_sites(u, p)


def _check_parameters(parameters: ArrayLike, minimum: int, field: str = "parameters") -> FloatArray:
    u = np.asarray(parameters, dtype=np.float64)
    if u.ndim != 1 or u.size < minimum:
        raise FitError(f"{field} need at least {minimum} values, got {u.size}", field)
    bad = np.flatnonzero(~np.isfinite(u))
    if bad.size:
        raise FitError(f"{field}[{int(bad[0])}] must be finite, got {u[bad[0]]}", f"{field}[{int(bad[0])}]")
    steps = np.flatnonzero(np.diff(u) <= 0)
    if steps.size:
        i = int(steps[0]) + 1
        later, earlier = float(u[i]), float(u[i - 1])
        raise FitError(
            f"{field} must be strictly increasing: {field}[{i}]={later!r} <= {field}[{i - 1}]={earlier!r}",
            f"{field}[{i}]",
        )
    return np.ascontiguousarray(u)


def approximation_knots(parameters: ArrayLike, degree: int, n_control: int) -> FloatArray:
    """Knots for least squares with ``n_control`` control points on the sorted ``parameters``.

    ``n_control`` of the parameters, spread evenly over their indices (first and last
    included), are averaged as for interpolation (The NURBS Book eq. 9.8). Every basis
    function's support then holds its own parameter strictly inside, so the least-squares
    matrix has full rank (the Schoenberg-Whitney condition, see
    :func:`geometry.solvers.schoenberg_whitney`), for any ``n_control`` up to the number of
    parameters; with as many control points as parameters these are the interpolation knots
    (:func:`averaging_knots`) and the fit is the interpolant.

    The book's own choice for least squares (eq. 9.68-9.69, used here before and by geomdl)
    leaves knot spans without a parameter once ``n_control`` nears the number of points (40
    uniform parameters, degree 3 and 40 control points: the first span holds none), which makes
    the normal matrix singular or, worse, nearly singular.

    Returns
    -------
    (n_control + degree + 1,) float64
    """
    p = check_degree(degree)
    u = _check_parameters(parameters, p + 1)
    count = _check_count(n_control, p, u.size, "n_control")
    return averaging_sites(u[spread_indices(u.size, count)], p)


def _check_method(parametrization: str) -> str:
    if parametrization not in PARAMETRIZATIONS:
        raise FitError(
            f"parametrization must be one of {', '.join(PARAMETRIZATIONS)}, got {parametrization!r}",
            "parametrization",
        )
    return parametrization


def _check_derivative(value: ArrayLike | None, dim: int, field: str) -> FloatArray | None:
    if value is None:
        return None
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (dim,) or not np.all(np.isfinite(array)):
        raise FitError(f"{field} must be {dim} finite numbers, got {np.shape(value)}", field)
    return array


END_CONDITIONS = ("natural", "not-a-knot")


def interpolate(
    points: ArrayLike,
    degree: int = 3,
    parametrization: str = "chord",
    start_derivative: ArrayLike | None = None,
    end_derivative: ArrayLike | None = None,
    closed: bool = False,
    *,
    parameters: ArrayLike | None = None,
    knots: ArrayLike | None = None,
    end_condition: str | None = None,
) -> BSplineCurve:
    """The B-spline through every point (global interpolation, The NURBS Book A9.1).

    Parameters
    ----------
    points : (m + 1, dim)
    degree : int
    parametrization : "uniform" | "chord" | "centripetal"
        How parameters are computed when ``parameters`` is not given.
    start_derivative, end_derivative : (dim,), optional
        End tangents to match (The NURBS Book 9.2.2); each adds a control point.
    closed : bool
        A periodic curve through the points and back to the first, ``C^{p-1}``
        at the seam (a repeated last point equal to the first is dropped).
    parameters : (m + 1,), optional
        The parameter of each point, strictly increasing (scipy's ``x``); the curve's
        domain then runs from the first to the last.
    knots : (m + degree + 2,), optional
        The full knot vector (scipy's ``t``): checked as by the constructor, its domain must
        hold the parameters, and each basis function must have its own parameter where it is
        non-zero (the Schoenberg-Whitney condition, else the system is singular); the error
        names the first basis function and span that have none. Default: averaging (eq. 9.8).
    end_condition : "natural" | "not-a-knot", optional
        For cubics, instead of end derivatives: ``"natural"``, zero second derivative at both
        ends (knots at the parameters, two more control points: scipy's
        ``make_interp_spline(bc_type="natural")``); ``"not-a-knot"``, one cubic across each
        pair of end spans (the second and last-but-one parameters are not knots: scipy's
        ``CubicSpline(bc_type="not-a-knot")``).

    Returns
    -------
    BSplineCurve
        ``curve.evaluate(u)`` are the points, where ``u`` is ``parameters`` or
        ``parametrize(points, parametrization, closed)``. An open curve is clamped
        on ``[u_0, u_m]`` (unless ``knots`` say otherwise); a closed one is unclamped
        with wrapped control points.
    """
    degree = check_degree(degree)
    method = _check_method(parametrization)
    q = check_points(points)
    if closed:
        if start_derivative is not None or end_derivative is not None:
            raise FitError("a closed curve takes no end derivatives", "start_derivative")
        for name, value in (("parameters", parameters), ("knots", knots), ("end_condition", end_condition)):
            if value is not None:
                raise FitError(f"{name}: a closed curve takes its own periodic parameters and knots", name)
        return _interpolate_closed(_without_closing_point(q), degree, method)
    dim = q.shape[1]
    d0 = _check_derivative(start_derivative, dim, "start_derivative")
    d1 = _check_derivative(end_derivative, dim, "end_derivative")
    extra = (d0 is not None) + (d1 is not None)
    if extra and degree < 2:
        field = "start_derivative" if d0 is not None else "end_derivative"
        raise FitError(f"{field}: end derivatives need degree >= 2 (a polyline's tangent is its first leg)", field)
    # end derivatives and natural ends each add control points
    added = extra + (2 if end_condition == "natural" else 0)
    if q.shape[0] + added < degree + 1:
        raise FitError(
            f"points: a degree {degree} interpolant needs at least {degree + 1 - added} points, got {q.shape[0]}",
            "points",
        )
    if parameters is None:
        u = _parameters(q, method, False)
    else:
        u = _check_parameters(parameters, q.shape[0])
        if u.size != q.shape[0]:
            raise FitError(f"parameters must have one value per point ({q.shape[0]}), got {u.size}", "parameters")
    if end_condition is not None or knots is not None:
        if extra:
            field = "end_condition" if end_condition is not None else "knots"
            raise FitError(f"{field}: give end derivatives or {field}, not both", field)
        if end_condition is not None:
            if knots is not None:
                raise FitError("end_condition: the end conditions choose the knots; give one or the other", "knots")
            return _interpolate_end_condition(q, u, degree, end_condition)
    if knots is not None:
        return _interpolate_with_knots(q, u, degree, knots)
    # Hermite data counts as a repeated site (so the knots are eq. 9.22 with both ends).
    sites = np.concatenate(([u[0]] if d0 is not None else [], u, [u[-1]] if d1 is not None else []))
    knots = averaging_sites(sites, degree)
    n = sites.size - 1
    p = degree
    rows = np.arange(q.shape[0], dtype=np.int64)
    if d0 is not None:
        rows[1:] += 1
    if d1 is not None:
        rows[-1] += 1
    # With averaging knots N_j(u_k) = 0 for |j - k| >= p (The NURBS Book 9.2.1),
    # so the band is p - 1 wide; derivative rows may need p.
    for band in (max(p - 1, 1 if extra else 0), p):
        # Band storage as dgbsv wants it, built transposed so each column is contiguous.
        abt = np.zeros((n + 1, 3 * band + 1))
        offset = 2 * band
        bad = _kernels.collocation_banded(knots, p, n, u, rows, abt, offset)
        if bad < 0:
            break
    else:
        raise FitError(f"points[{bad}]: the collocation system is not banded for these parameters", f"points[{bad}]")
    if extra:
        rhs = np.zeros((dim, n + 1)).T  # Fortran order, solved in place
        rhs[rows] = q
    else:
        rhs = np.asfortranarray(q)
    if d0 is not None:
        # C'(u0) = p / (u_{p+1} - u_0) * (P1 - P0)
        scale = p / (knots[p + 1] - knots[0])
        abt[0, offset + 1] = -scale
        abt[1, offset] = scale
        rhs[1] = d0
    if d1 is not None:
        # C'(u_end) = p / (u_end - u_n) * (P_n - P_{n-1})
        scale = p / (knots[-1] - knots[n])
        abt[n - 1, offset] = -scale
        abt[n, offset - 1] = scale
        rhs[n - 1] = d1
    from scipy.linalg.lapack import dgbsv  # scipy loads where it is used: see geometry/__init__

    _, _, control, info = dgbsv(band, band, abt.T, rhs, overwrite_ab=True, overwrite_b=rhs is not q)
    if info != 0 or not np.all(np.isfinite(control)):
        raise FitError("points: the interpolation system is singular for these parameters", "points")
    return BSplineCurve.construct_fast(p, knots, control, None)


def _interpolate_with_knots(q: FloatArray, u: FloatArray, degree: int, knots: ArrayLike) -> BSplineCurve:
    """Interpolation on the caller's knots, after checking them against the parameters."""
    p = degree
    vector = snap_knot_runs(check_knots(knots, p, q.shape[0], "knots"))
    n = q.shape[0] - 1
    start, end = float(vector[p]), float(vector[n + 1])
    outside = np.flatnonzero((u < start) | (u > end))
    if outside.size:
        i = int(outside[0])
        raise FitError(
            f"parameters[{i}]={float(u[i])!r} lies outside the knots' domain [knots[{p}], knots[{n + 1}]] = "
            f"[{start!r}, {end!r}]",
            f"parameters[{i}]",
        )
    missing = schoenberg_whitney(vector, p, u)
    if missing >= 0:
        j = missing
        raise FitError(
            f"knots: basis function {j}, non-zero on the span [knots[{j}], knots[{j + p + 1}]] = "
            f"[{float(vector[j])!r}, {float(vector[j + p + 1])!r}], has no parameter of its own there "
            f"(parameters[{j}]={float(u[j])!r}); the Schoenberg-Whitney condition fails and the "
            "interpolation system is singular",
            "knots",
        )
    control = collocation_solve(u, vector, p, q, "points").control
    return BSplineCurve.construct_fast(p, vector, control, None)


def _interpolate_end_condition(q: FloatArray, u: FloatArray, degree: int, end_condition: object) -> BSplineCurve:
    """Cubic interpolation with natural or not-a-knot ends (de Boor, A Practical Guide to Splines, IV)."""
    if end_condition not in END_CONDITIONS:
        raise FitError(
            f"end_condition must be one of {', '.join(END_CONDITIONS)}, got {end_condition!r}", "end_condition"
        )
    if degree != 3:
        raise FitError(f"end_condition: {end_condition} ends are for cubics (degree 3), got degree {degree}", "degree")
    first, last = np.full(4, u[0]), np.full(4, u[-1])
    if end_condition == "not-a-knot":
        # the interior parameters but the second and the last-but-one are the knots: m + 1 control points
        knots = np.concatenate((first, u[2:-2], last))
        control = collocation_solve(u, knots, 3, q, "points").control
    else:
        # every interior parameter a knot: m + 3 control points, two rows for S''(u_0) = S''(u_m) = 0
        knots = np.concatenate((first, u[1:-1], last))
        zero = np.zeros(q.shape[1])
        n = q.shape[0] + 1
        conditions = [(1, float(u[0]), 2, zero), (n - 1, float(u[-1]), 2, zero)]
        control = collocation_solve(u, knots, 3, q, "points", conditions=conditions).control
    return BSplineCurve.construct_fast(3, knots, control, None)


def _without_closing_point(q: FloatArray) -> FloatArray:
    """The points of a closed interpolation: a last point repeating the first is dropped."""
    extent = float(np.max(np.ptp(q, axis=0)))
    if q.shape[0] > 2 and np.linalg.norm(q[-1] - q[0]) <= POINT_RTOL * max(extent, 1e-300):
        return q[:-1]
    return q


def interpolation_parameters(points: ArrayLike, parametrization: str = "chord", closed: bool = False) -> FloatArray:
    """Where :func:`interpolate` with the same arguments passes through each point.

    :func:`parametrize` of the points, after dropping (for ``closed``) a last point that repeats the
    first, as :func:`interpolate` does.
    """
    q = check_points(points)
    method = _check_method(parametrization)
    if closed:
        q = _without_closing_point(q)
    return _parameters(q, method, closed)


def _interpolate_closed(q: FloatArray, degree: int, method: str) -> BSplineCurve:
    p = degree
    count = q.shape[0]
    if count < p + 1:
        raise FitError(
            f"points: a closed degree {p} interpolant needs at least {p + 1} distinct points, got {count}", "points"
        )
    u = _parameters(q, method, True)
    ubar = np.append(u, 1.0)
    if p % 2 == 1:
        base = ubar.copy()  # knots at the data parameters
    else:
        # Even degrees interpolate between knots (at the data sites the periodic system can be singular).
        base = np.concatenate(
            (
                [0.5 * (ubar[-2] - 1.0)],
                0.5 * (ubar[:-2] + ubar[1:-1]),
                [0.5 * (ubar[-2] + 1.0)],
            )
        )
    spans = np.diff(base)  # one period of spans, count of them
    # Full periodic knot vector: p spans before and after the period.
    before = base[0] - np.cumsum(spans[::-1][:p])[::-1]
    after = base[-1] + np.cumsum(spans[:p])
    knots = np.concatenate((before, base, after))
    n = count + p - 1
    span_index = np.empty(count, dtype=np.int64)
    values = np.empty((count, p + 1))
    _kernels.basis_table(knots, p, n, np.ascontiguousarray(u), span_index, values)
    columns = (span_index[:, None] - p + np.arange(p + 1)) % count
    import scipy.sparse.linalg  # scipy loads where it is used: see geometry/__init__

    matrix = scipy.sparse.coo_array(
        (values.reshape(-1), (np.repeat(np.arange(count), p + 1), columns.reshape(-1))), shape=(count, count)
    ).tocsc()
    try:
        control = scipy.sparse.linalg.splu(matrix).solve(q)
    except RuntimeError as exc:
        raise FitError(f"points: the periodic interpolation system is singular ({exc})", "points") from None
    if not np.all(np.isfinite(control)):
        raise FitError("points: the periodic interpolation system is singular", "points")
    wrapped = np.vstack((control, control[:p]))
    return BSplineCurve.construct_fast(p, knots, wrapped, None)


@dataclass(frozen=True)
class Approximation:
    """A least-squares fit and how far the data lies from it.

    Attributes
    ----------
    curve : BSplineCurve
    parameters : (m + 1,) float64
        The data's parameters ``ubar_k``.
    max_error, mean_error : float
        Distances ``|Q_k - C(ubar_k)|`` of the points from the curve at their parameters.
    max_deviation : float
        An upper bound, between the samples too, of how far the curve strays from the data's
        polyline: for every ``t`` in ``[ubar_k, ubar_{k+1}]`` the point ``C(t)`` lies within
        ``max_deviation`` of the segment ``Q_k Q_{k+1}``. Measured, not sampled: the curve on
        each such interval (cut at the knots) is a Bezier curve inside the convex hull of its
        control points, and the distance to a segment is convex, so the largest distance of
        those control points bounds it.
    condition : float
        Estimated condition number of the least-squares normal matrix ``N^T W N`` (LAPACK's
        1-norm estimate; for a square fit, the collocation matrix's squared). Fits above
        ``FIT_CONDITION_LIMIT`` are refused.
    """

    curve: BSplineCurve
    parameters: FloatArray
    max_error: float
    mean_error: float
    max_deviation: float
    condition: float


def approximate(
    points: ArrayLike,
    degree: int = 3,
    n_control: int | None = None,
    parametrization: str = "chord",
    weights: ArrayLike | None = None,
) -> Approximation:
    """Least-squares B-spline with both end points fixed (The NURBS Book A9.7, 9.4.1).

    Minimizes ``sum w_k |Q_k - C(ubar_k)|^2`` with ``C(0) = Q_0`` and
    ``C(1) = Q_m``, knots by :func:`approximation_knots`. With as many control
    points as points the result is the interpolant (:func:`interpolate` with the
    same parametrization), solved as one.

    Parameters
    ----------
    points : (m + 1, dim)
    degree : int
    n_control : int
        Between ``degree + 1`` and the number of points.
    parametrization : "uniform" | "chord" | "centripetal"
    weights : (m + 1,), optional
        Positive weight of each point in the sum (all 1 by default).

    Raises
    ------
    FitError
        On ``n_control`` when the parameters do not determine that many control points: the
        system's estimated condition number exceeds ``FIT_CONDITION_LIMIT`` (the fit would be
        fixed by rounding and noise, with control points far outside the data).
    """
    p = check_degree(degree)
    method = _check_method(parametrization)
    q = check_points(points)
    m = q.shape[0] - 1
    if n_control is None:
        raise FitError("n_control is required", "n_control")
    count = _check_count(n_control, p, m + 1, "n_control")
    if weights is None:
        w = np.ones(m + 1)
    else:
        w = np.asarray(weights, dtype=np.float64)
        if w.shape != (m + 1,):
            raise FitError(f"weights must have one value per point ({m + 1}), got shape {w.shape}", "weights")
        bad = np.flatnonzero(~(np.isfinite(w) & (w > 0)))
        if bad.size:
            i = int(bad[0])
            raise FitError(f"weights[{i}] must be finite and positive, got {w[i]}", f"weights[{i}]")
    u = _parameters(q, method, False)
    knots = averaging_sites(u[spread_indices(m + 1, count)], p)
    solution = _fit_direction(u, knots, p, count, q, "points", "n_control", w)
    curve = BSplineCurve.construct_fast(p, knots, solution.control, None)
    distances = np.linalg.norm(curve.evaluate(u) - q, axis=1)
    deviation = _polyline_deviation(curve, u, q)
    return Approximation(curve, u, float(distances.max()), float(distances.mean()), deviation, solution.condition)


def _fit_direction(
    u: FloatArray,
    knots: FloatArray,
    degree: int,
    count: int,
    data: FloatArray,
    field: str,
    count_field: str,
    weights: FloatArray | None = None,
) -> Solution:
    """Least squares with fixed ends, or for as many control points as data the interpolation it then is."""
    if count == u.size:
        return collocation_solve(u, knots, degree, data, field, FIT_CONDITION_LIMIT, count_field)
    return least_squares_fixed_ends(u, knots, degree, count, data, field, weights, FIT_CONDITION_LIMIT, count_field)


def _bezier_weights(degree: int) -> FloatArray:
    """``W[k, i] = C(k, i) / (C(p, i) i!)``: Bezier control points ``b_k = sum_i W[k, i] h^i f^(i)(a)``.

    The Bezier form on ``[a, a + h]`` of a degree ``p`` polynomial from its derivatives at ``a``.
    """
    p = degree
    out = np.zeros((p + 1, p + 1))
    for k in range(p + 1):
        for i in range(k + 1):
            out[k, i] = comb(k, i) / (comb(p, i) * factorial(i))
    return out


def _breaks(parameters: FloatArray, knots: FloatArray) -> tuple[FloatArray, FloatArray, IntArray]:
    """Pieces between consecutive data parameters and knots: starts, widths and the data interval of each.

    Piece ``j`` lies in ``[parameters[k], parameters[k + 1]]`` for ``k = interval[j]`` and inside one knot span.
    """
    a, b = parameters[0], parameters[-1]
    cuts = np.unique(np.concatenate((parameters, knots[(knots > a) & (knots < b)])))
    starts = cuts[:-1]
    interval = np.clip(np.searchsorted(parameters, starts, side="right") - 1, 0, parameters.size - 2)
    return starts, np.diff(cuts), interval.astype(np.int64)


def _subdivision(degree: int, parts: int) -> FloatArray:
    """``(parts, degree + 1, degree + 1)``: Bezier control points -> those of the ``q``-th of ``parts`` equal parts.

    Row ``k`` of part ``q`` is the blossom at ``(a, .., a, b, .., b)`` (``k`` times ``b``) of ``[a, b] =
    [q / parts, (q + 1) / parts]``, by de Casteljau steps with those arguments (The NURBS Book 5.3).
    """
    out = np.empty((parts, degree + 1, degree + 1))
    for q in range(parts):
        a, b = q / parts, (q + 1) / parts
        for k in range(degree + 1):
            rows = np.eye(degree + 1)
            for x in [a] * (degree - k) + [b] * k:
                rows = (1.0 - x) * rows[:-1] + x * rows[1:]
            out[q, k] = rows[0]
    return out


def _piece_maps(knots: FloatArray, degree: int, starts: FloatArray, widths: FloatArray) -> tuple[IntArray, FloatArray]:
    """Each piece's span and ``(degree + 1, degree + 1)`` map from the span's control points to its Bezier points."""
    spans = np.empty(starts.size, dtype=np.int64)
    maps = np.empty((starts.size, degree + 1, degree + 1))
    _fit_kernels.piece_maps(knots, degree, starts, widths, _bezier_weights(degree), spans, maps)
    return spans, maps


def _polyline_deviation(curve: BSplineCurve, parameters: FloatArray, points: FloatArray) -> float:
    """The bound ``max_deviation`` of :class:`Approximation` (convex hulls of the Bezier pieces)."""
    starts, widths, interval = _breaks(parameters, curve.knots)
    spans, maps = _piece_maps(curve.knots, curve.degree, starts, widths)
    parts = _subdivision(curve.degree, _CURVE_PARTS)
    points_c = np.ascontiguousarray(curve.control_points)
    return float(_fit_kernels.polyline_deviation(points_c, spans, maps, curve.degree, interval, points, parts))


#: Each piece of a curve between data parameters and knots is measured in this many equal parts
#: (de Casteljau): on smooth fits the bound then exceeds the true largest distance by about 2 %
#: (by 4/3 with one part, as surfaces are measured: they have the square of the pieces).
_CURVE_PARTS = 4


# -- surfaces ------------------------------------------------------------------


def _check_grid(grid_points: ArrayLike, degree_u: int, degree_v: int) -> tuple[FloatArray, int, int]:
    grid = check_surface_points(grid_points, "grid_points")
    pu = check_degree(degree_u, "degree_u")
    pv = check_degree(degree_v, "degree_v")
    for name, count, degree in (("u", grid.shape[0], pu), ("v", grid.shape[1], pv)):
        if count < degree + 1:
            raise FitError(
                f"grid_points: degree_{name} = {degree} needs at least {degree + 1} points in the {name} "
                f"direction, got {count}",
                "grid_points",
            )
    return grid, pu, pv


def interpolate_surface(
    grid_points: ArrayLike, degree_u: int = 3, degree_v: int = 3, parametrization: str = "chord"
) -> BSplineSurface:
    """The B-spline surface through every point of a grid (global interpolation, The NURBS Book A9.4).

    Parameters by eq. 9.18 (each direction's parameters averaged over the
    grid's lines), knots by averaging (eq. 9.8), then one banded collocation
    solve per direction with all lines as right-hand sides.

    Parameters
    ----------
    grid_points : (m_u + 1, m_v + 1, dim)
    degree_u, degree_v : int
    parametrization : "uniform" | "chord" | "centripetal"

    Returns
    -------
    BSplineSurface
        Clamped on ``[0, 1] x [0, 1]``; ``S(ubar_k, vbar_l) = grid_points[k][l]``.
    """
    method = _check_method(parametrization)
    grid, pu, pv = _check_grid(grid_points, degree_u, degree_v)
    mu, mv, dim = grid.shape
    ubar = grid_parameters(grid, method, 0, "grid_points")
    vbar = grid_parameters(grid, method, 1, "grid_points")
    knots_u = averaging_sites(ubar, pu)
    knots_v = averaging_sites(vbar, pv)
    rows = collocation_solve(ubar, knots_u, pu, grid.reshape(mu, mv * dim), "grid_points").control
    columns = rows.reshape(mu, mv, dim).transpose(1, 0, 2).reshape(mv, mu * dim)
    net = collocation_solve(vbar, knots_v, pv, columns, "grid_points").control
    net = net.reshape(mv, mu, dim).transpose(1, 0, 2)
    return BSplineSurface.construct_fast(pu, pv, knots_u, knots_v, net, None)


@dataclass(frozen=True)
class SurfaceApproximation:
    """A least-squares surface and how far the grid lies from it.

    Attributes
    ----------
    surface : BSplineSurface
    parameters_u, parameters_v : float64 arrays
        The grid's parameters ``ubar_k``, ``vbar_l``.
    max_error, mean_error : float
        Distances ``|Q_kl - S(ubar_k, vbar_l)|`` at the grid's parameters.
    max_deviation : float
        An upper bound, between the grid points too, of how far the surface strays from the
        grid's bilinear interpolant ``L``: on every cell ``[ubar_k, ubar_{k+1}] x [vbar_l,
        vbar_{l+1}]``, ``|S(u, v) - L(u, v)| <= max_deviation`` where ``L`` interpolates the
        cell's four points bilinearly in ``(u, v)`` (so ``S(u, v)`` lies that close to the
        quadrilateral mesh of the data). Measured, not sampled: on each cell (cut at the
        knots) ``S - L`` is a polynomial patch inside the convex hull of its Bezier control
        points.
    condition_u, condition_v : float
        Estimated condition numbers of the two directions' least-squares systems (see
        :class:`Approximation`).
    """

    surface: BSplineSurface
    parameters_u: FloatArray
    parameters_v: FloatArray
    max_error: float
    mean_error: float
    max_deviation: float
    condition_u: float
    condition_v: float


def _grid_deviation(surface: BSplineSurface, ubar: FloatArray, vbar: FloatArray, grid: FloatArray) -> float:
    """The bound ``max_deviation`` of :class:`SurfaceApproximation` (convex hulls of the Bezier patches)."""
    pu, pv = surface.degree_u, surface.degree_v
    su, hu, iu = _breaks(ubar, surface.knots_u)
    sv, hv, iv = _breaks(vbar, surface.knots_v)
    spans_u, maps_u = _piece_maps(surface.knots_u, pu, su, hu)
    spans_v, maps_v = _piece_maps(surface.knots_v, pv, sv, hv)
    # the bilinear interpolant's Bezier points are its values at k / pu, l / pv of each piece
    fu = (su[:, None] + hu[:, None] * (np.arange(pu + 1) / pu) - ubar[iu, None]) / (ubar[iu + 1] - ubar[iu])[:, None]
    fv = (sv[:, None] + hv[:, None] * (np.arange(pv + 1) / pv) - vbar[iv, None]) / (vbar[iv + 1] - vbar[iv])[:, None]
    return float(
        _fit_kernels.grid_deviation(
            np.ascontiguousarray(surface.control_points),
            pu,
            pv,
            spans_u,
            maps_u,
            spans_v,
            maps_v,
            iu,
            np.ascontiguousarray(fu),
            iv,
            np.ascontiguousarray(fv),
            np.ascontiguousarray(grid),
        )
    )


def _check_count(value: object, degree: int, points: int, field: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise FitError(f"{field} must be an integer, got {value!r}", field)
    if not degree + 1 <= value <= points:
        raise FitError(
            f"{field} must be between degree + 1 = {degree + 1} and the number of points {points}, got {value}",
            field,
        )
    return int(value)


def approximate_surface(
    grid_points: ArrayLike,
    degree_u: int = 3,
    degree_v: int = 3,
    n_control_u: int | None = None,
    n_control_v: int | None = None,
    parametrization: str = "chord",
) -> SurfaceApproximation:
    """Least-squares B-spline surface of a grid of points (The NURBS Book 9.4.1 applied per direction).

    Parameters by eq. 9.18, knots by :func:`approximation_knots` in each
    direction. Every grid line along u is fitted with its end points kept (the
    curve fit of :func:`approximate`), then every resulting line of control
    points along v. The four corner points are interpolated; with as many
    control points as points in a direction that direction is interpolated
    (solved as interpolation), and data on a surface of the same degrees and
    knots is reproduced exactly. A direction whose system is worse conditioned
    than ``FIT_CONDITION_LIMIT`` is refused with a :class:`FitError` on
    ``n_control_u`` or ``n_control_v`` (see :func:`approximate`).

    Parameters
    ----------
    grid_points : (m_u + 1, m_v + 1, dim)
    degree_u, degree_v : int
    n_control_u, n_control_v : int
        Between ``degree + 1`` and the number of points in that direction.
    parametrization : "uniform" | "chord" | "centripetal"
    """
    method = _check_method(parametrization)
    grid, pu, pv = _check_grid(grid_points, degree_u, degree_v)
    mu, mv, dim = grid.shape
    if n_control_u is None or n_control_v is None:
        missing = "n_control_u" if n_control_u is None else "n_control_v"
        raise FitError(f"{missing} is required", missing)
    cu = _check_count(n_control_u, pu, mu, "n_control_u")
    cv = _check_count(n_control_v, pv, mv, "n_control_v")
    ubar = grid_parameters(grid, method, 0, "grid_points")
    vbar = grid_parameters(grid, method, 1, "grid_points")
    knots_u = averaging_sites(ubar[spread_indices(mu, cu)], pu)
    knots_v = averaging_sites(vbar[spread_indices(mv, cv)], pv)
    rows = _fit_direction(ubar, knots_u, pu, cu, grid.reshape(mu, mv * dim), "grid_points", "n_control_u")
    columns = rows.control.reshape(cu, mv, dim).transpose(1, 0, 2).reshape(mv, cu * dim)
    net = _fit_direction(vbar, knots_v, pv, cv, columns, "grid_points", "n_control_v")
    control = net.control.reshape(cv, cu, dim).transpose(1, 0, 2)
    surface = BSplineSurface.construct_fast(pu, pv, knots_u, knots_v, control, None)
    distances = np.linalg.norm(surface.evaluate_grid(ubar, vbar) - grid, axis=2)
    deviation = _grid_deviation(surface, ubar, vbar, grid)
    return SurfaceApproximation(
        surface,
        ubar,
        vbar,
        float(distances.max()),
        float(distances.mean()),
        deviation,
        rows.condition,
        net.condition,
    )
