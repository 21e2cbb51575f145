"""Compiled inner loops of the kernel (numba), on already validated arrays.

Nothing here checks its input: the public layer (``basis``, ``curve``, ``fit``)
validates once and calls these with contiguous float64 arrays whose
parameters lie inside the domain. Rational geometry arrives in homogeneous
coordinates ``(w * P, w)``; the division happens here or in the caller.

Every kernel is compiled with ``cache=True`` so a user's first call loads
machine code from ``__pycache__`` instead of compiling (see ``warmup``).
"""

from __future__ import annotations

import numba as nb
import numpy as np

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}


@nb.njit(**_JIT)
def find_span(knots, degree, n, t):  # type: ignore[no-untyped-def]
    """Knot span index ``i`` with ``knots[i] <= t < knots[i+1]`` (The NURBS Book A2.1).

    ``n + 1`` is the number of control points. At the domain's end
    ``t == knots[n + 1]`` the last non-empty span is returned; in a run of
    equal knots the last of the run.
    """
    end = knots[n + 1]
    if t >= end:
        i = n
        while i > degree and knots[i] >= end:
            i -= 1
        return i
    lo = degree
    hi = n + 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if t < knots[mid]:
            hi = mid
        else:
            lo = mid
    return lo


@nb.njit(**_JIT)
def last_span(knots, degree, n):  # type: ignore[no-untyped-def]
    """The last non-empty span, used for ``t == knots[n + 1]``."""
    end = knots[n + 1]
    i = n
    while i > degree and knots[i] >= end:
        i -= 1
    return i


@nb.njit(**_JIT)
def next_span(knots, degree, n, t, span):  # type: ignore[no-untyped-def]
    """Span of ``t`` starting from the previous one: O(1) for sorted parameters.

    Walks forward a few spans and falls back to bisection otherwise.
    """
    if knots[span] <= t:
        if t >= knots[n + 1]:
            return last_span(knots, degree, n)
        steps = 0
        while t >= knots[span + 1]:
            span += 1
            steps += 1
            if steps > 8:
                return find_span(knots, degree, n, t)
        return span
    return find_span(knots, degree, n, t)


def span_table(knots: np.ndarray, degree: int, n: int) -> np.ndarray:
    """Span of the left edge of each of ``2 * (n - degree + 1)`` equal cells of the domain.

    With it :func:`locate` finds any parameter's span in O(1) on average
    (a bucketed search), instead of bisecting the knot vector.
    """
    a, b = knots[degree], knots[n + 1]
    cells = 2 * (n - degree + 1)
    edges = a + (b - a) * (np.arange(cells) / cells)
    table = np.searchsorted(knots[degree + 1 : n + 1], edges, side="right") + degree
    table = table.astype(np.int64)
    table.setflags(write=False)
    return table


@nb.njit(**_JIT)
def locate(knots, degree, n, table, t):  # type: ignore[no-untyped-def]
    """Span of ``t`` by the bucket ``table`` (no dependence on the previous parameter,
    so the CPU overlaps consecutive evaluations)."""
    a = knots[degree]
    b = knots[n + 1]
    if t >= b:
        return last_span(knots, degree, n)
    cells = table.shape[0]
    c = int((t - a) * (cells / (b - a)))
    if c >= cells:
        c = cells - 1
    elif c < 0:
        c = 0
    span = table[c]
    while knots[span + 1] <= t:
        span += 1
    while knots[span] > t:
        span -= 1
    return span


@nb.njit(**_JIT)
def basis_funs(knots, degree, span, t, values, left, right):  # type: ignore[no-untyped-def]
    """Non-zero basis functions ``N[span-p .. span]`` at ``t`` into ``values`` (A2.2)."""
    values[0] = 1.0
    for j in range(1, degree + 1):
        left[j] = t - knots[span + 1 - j]
        right[j] = knots[span + j] - t
        saved = 0.0
        for r in range(j):
            temp = values[r] / (right[r + 1] + left[j - r])
            values[r] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        values[j] = saved


@nb.njit(**_JIT)
def basis_funs_on_knot(knots, degree, span, t, values, left, right):  # type: ignore[no-untyped-def]
    """A2.2 with the ratios divided out first, for ``t`` on a knot or a domain end.

    There ``left`` or ``right`` vanishes and this form gives exact zeros and
    ones (``x / x == 1``), where A2.2's ``x * (1 / x)`` can be off by an ulp:
    a clamped curve then ends exactly at its end control points.
    """
    values[0] = 1.0
    for j in range(1, degree + 1):
        left[j] = t - knots[span + 1 - j]
        right[j] = knots[span + j] - t
        saved = 0.0
        for r in range(j):
            total = right[r + 1] + left[j - r]
            value = values[r]
            values[r] = saved + (right[r + 1] / total) * value
            saved = (left[j - r] / total) * value
        values[j] = saved


@nb.njit(**_JIT)
def ders_basis_funs(knots, degree, span, t, order, ders, ndu, a, left, right):  # type: ignore[no-untyped-def]
    """Basis functions and their derivatives up to ``order`` into ``ders[k, j]`` (A2.3).

    ``ders`` is ``(order + 1, degree + 1)``; rows above ``degree`` are zero.
    """
    p = degree
    ndu[0, 0] = 1.0
    for j in range(1, p + 1):
        left[j] = t - knots[span + 1 - j]
        right[j] = knots[span + j] - t
        saved = 0.0
        for r in range(j):
            ndu[j, r] = right[r + 1] + left[j - r]
            temp = ndu[r, j - 1] / ndu[j, r]
            ndu[r, j] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        ndu[j, j] = saved
    for j in range(p + 1):
        ders[0, j] = ndu[j, p]
    top = min(order, p)
    for r in range(p + 1):
        s1 = 0
        s2 = 1
        a[0, 0] = 1.0
        for k in range(1, top + 1):
            d = 0.0
            rk = r - k
            pk = p - k
            if r >= k:
                a[s2, 0] = a[s1, 0] / ndu[pk + 1, rk]
                d = a[s2, 0] * ndu[rk, pk]
            j1 = 1 if rk >= -1 else -rk
            j2 = k - 1 if r - 1 <= pk else p - r
            for j in range(j1, j2 + 1):
                a[s2, j] = (a[s1, j] - a[s1, j - 1]) / ndu[pk + 1, rk + j]
                d += a[s2, j] * ndu[rk + j, pk]
            if r <= pk:
                a[s2, k] = -a[s1, k - 1] / ndu[pk + 1, r]
                d += a[s2, k] * ndu[r, pk]
            ders[k, r] = d
            s1, s2 = s2, s1
    factor = float(p)
    for k in range(1, top + 1):
        for j in range(p + 1):
            ders[k, j] *= factor
        factor *= p - k
    for k in range(top + 1, order + 1):
        for j in range(p + 1):
            ders[k, j] = 0.0


@nb.njit(**_JIT)
def combine(values, cpts, base, degree, acc):  # type: ignore[no-untyped-def]
    """``acc = sum_j values[j] * cpts[base + j]``, unrolled for 3 and 4 coordinates."""
    width = cpts.shape[1]
    if width == 3:
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        for j in range(degree + 1):
            v = values[j]
            a0 += v * cpts[base + j, 0]
            a1 += v * cpts[base + j, 1]
            a2 += v * cpts[base + j, 2]
        acc[0] = a0
        acc[1] = a1
        acc[2] = a2
    elif width == 4:
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        a3 = 0.0
        for j in range(degree + 1):
            v = values[j]
            a0 += v * cpts[base + j, 0]
            a1 += v * cpts[base + j, 1]
            a2 += v * cpts[base + j, 2]
            a3 += v * cpts[base + j, 3]
        acc[0] = a0
        acc[1] = a1
        acc[2] = a2
        acc[3] = a3
    else:
        for d in range(width):
            a = 0.0
            for j in range(degree + 1):
                a += values[j] * cpts[base + j, d]
            acc[d] = a


@nb.njit(**_JIT)
def _curve_points_range(knots, degree, cpts, table, rational, t, out, start, stop):  # type: ignore[no-untyped-def]
    n = cpts.shape[0] - 1
    dim = out.shape[1]
    values = np.empty(degree + 1)
    left = np.empty(degree + 1)
    right = np.empty(degree + 1)
    acc = np.empty(cpts.shape[1])
    a = knots[degree]
    b = knots[n + 1]
    cells = table.shape[0]
    scale = cells / (b - a)
    last = last_span(knots, degree, n)
    for k in range(start, stop):
        tk = t[k]
        # locate() written out: numba does not inline the call, and the call
        # costs a third of the throughput here.
        if tk >= b:
            span = last
        else:
            c = int((tk - a) * scale)
            if c >= cells:
                c = cells - 1
            elif c < 0:
                c = 0
            span = table[c]
            while knots[span + 1] <= tk:
                span += 1
            while knots[span] > tk:
                span -= 1
        if tk == knots[span] or tk >= b:
            basis_funs_on_knot(knots, degree, span, tk, values, left, right)
        else:
            basis_funs(knots, degree, span, tk, values, left, right)
        combine(values, cpts, span - degree, degree, acc)
        if rational:
            inv = 1.0 / acc[dim]
            for d in range(dim):
                out[k, d] = acc[d] * inv
        else:
            for d in range(dim):
                out[k, d] = acc[d]


@nb.njit(**_JIT)
def curve_points(knots, degree, cpts, table, rational, t, out):  # type: ignore[no-untyped-def]
    """Curve points at ``t`` into ``out`` (A3.1 / A4.1) on the calling thread."""
    _curve_points_range(knots, degree, cpts, table, rational, t, out, 0, t.shape[0])


@nb.njit(parallel=True, **_JIT)
def curve_points_parallel(knots, degree, cpts, table, rational, t, out):  # type: ignore[no-untyped-def]
    """:func:`curve_points` split into chunks over all numba threads."""
    m = t.shape[0]
    chunk = 8192
    nchunks = (m + chunk - 1) // chunk
    for c in nb.prange(nchunks):
        start = c * chunk
        stop = min(start + chunk, m)
        _curve_points_range(knots, degree, cpts, table, rational, t, out, start, stop)


@nb.njit(**_JIT)
def curve_derivatives(knots, degree, cpts, t, order, out):  # type: ignore[no-untyped-def]
    """Derivatives ``out[k, i, :]`` of the (homogeneous) curve at ``t[i]`` (A3.2).

    ``cpts`` are the control points as given (homogeneous for NURBS); the
    rational quotient rule (A4.2) is applied by the caller.
    """
    n = cpts.shape[0] - 1
    p = degree
    ders = np.empty((order + 1, p + 1))
    ndu = np.empty((p + 1, p + 1))
    a = np.empty((2, p + 1))
    left = np.empty(p + 1)
    right = np.empty(p + 1)
    span = p
    for i in range(t.shape[0]):
        ti = t[i]
        span = next_span(knots, p, n, ti, span)
        ders_basis_funs(knots, p, span, ti, order, ders, ndu, a, left, right)
        base = span - p
        for k in range(order + 1):
            for d in range(cpts.shape[1]):
                acc = 0.0
                for j in range(p + 1):
                    acc += ders[k, j] * cpts[base + j, d]
                out[k, i, d] = acc


@nb.njit(**_JIT)
def basis_table(knots, degree, n, t, spans, values):  # type: ignore[no-untyped-def]
    """Spans ``spans[i]`` and non-zero basis values ``values[i, :]`` at every ``t[i]``."""
    left = np.empty(degree + 1)
    right = np.empty(degree + 1)
    span = degree
    for i in range(t.shape[0]):
        ti = t[i]
        span = next_span(knots, degree, n, ti, span)
        spans[i] = span
        if ti == knots[span] or ti >= knots[n + 1]:
            basis_funs_on_knot(knots, degree, span, ti, values[i], left, right)
        else:
            basis_funs(knots, degree, span, ti, values[i], left, right)


@nb.njit(**_JIT)
def basis_derivative_table(knots, degree, n, t, order, spans, ders):  # type: ignore[no-untyped-def]
    """Spans and ``ders[i, k, j]``: k-th derivative of basis ``span - p + j`` at ``t[i]``."""
    p = degree
    ndu = np.empty((p + 1, p + 1))
    a = np.empty((2, p + 1))
    left = np.empty(p + 1)
    right = np.empty(p + 1)
    span = p
    for i in range(t.shape[0]):
        ti = t[i]
        span = next_span(knots, p, n, ti, span)
        spans[i] = span
        ders_basis_funs(knots, p, span, ti, order, ders[i], ndu, a, left, right)


@nb.njit(**_JIT)
def collocation_banded(knots, degree, n, t, rows, abt, offset):  # type: ignore[no-untyped-def]
    """Collocation rows ``A[rows[k], j] = N_j(t[k])`` in transposed LAPACK band storage.

    ``abt[j, offset + i - j] = A[i, j]``: ``abt.T`` is the Fortran-ordered
    ``ab`` of ``dgbsv`` with ``offset = kl + ku`` (the first ``kl`` rows are
    LU workspace). ``t`` must be sorted. Returns the index ``k`` of the first
    parameter whose row falls outside the band, -1 when all fit.
    """
    values = np.empty(degree + 1)
    left = np.empty(degree + 1)
    right = np.empty(degree + 1)
    width = abt.shape[1]
    end = knots[n + 1]
    last = last_span(knots, degree, n)
    span = degree
    for k in range(t.shape[0]):
        tk = t[k]
        if tk >= end:
            span = last
        else:
            while tk >= knots[span + 1]:
                span += 1
        basis_funs(knots, degree, span, tk, values, left, right)
        i = rows[k]
        for r in range(degree + 1):
            j = span - degree + r
            band = offset + i - j
            if values[r] != 0.0:
                if band < 0 or band >= width:
                    return k
                abt[j, band] = values[r]
    return -1


@nb.njit(**_JIT)
def chord_parameters(points, exponent, closing):  # type: ignore[no-untyped-def]
    """Cumulative ``|Q_k - Q_{k-1}| ** exponent`` (unnormalized), and the shortest step.

    With ``closing`` the step from the last point back to the first is added.
    """
    m = points.shape[0]
    dim = points.shape[1]
    count = m + 1 if closing else m
    out = np.empty(count)
    out[0] = 0.0
    shortest = np.inf
    where = -1
    for k in range(1, count):
        i = k % m
        acc = 0.0
        for d in range(dim):
            delta = points[i, d] - points[k - 1, d]
            acc += delta * delta
        step = np.sqrt(acc)
        if step < shortest:
            shortest = step
            where = k
        if exponent != 1.0:
            step = step**exponent
        out[k] = out[k - 1] + step
    return out, shortest, where


@nb.njit(**_JIT)
def normal_equations_banded(knots, degree, n, t, weights, points, ab, rhs):  # type: ignore[no-untyped-def]
    """Accumulate ``A^T W A`` (upper banded, ``ab[p + i - j, j]``) and ``A^T W Q``.

    ``A[k, j] = N_j(t[k])``; ``weights`` are per-point least-squares weights.
    This is the form ``scipy.linalg.solveh_banded`` takes (lower=False).
    """
    p = degree
    values = np.empty(p + 1)
    left = np.empty(p + 1)
    right = np.empty(p + 1)
    dim = points.shape[1]
    span = p
    for k in range(t.shape[0]):
        tk = t[k]
        span = next_span(knots, p, n, tk, span)
        basis_funs(knots, p, span, tk, values, left, right)
        w = weights[k]
        base = span - p
        for r in range(p + 1):
            i = base + r
            wr = w * values[r]
            for d in range(dim):
                rhs[i, d] += wr * points[k, d]
            for s in range(r, p + 1):
                j = base + s
                ab[p + i - j, j] += wr * values[s]
