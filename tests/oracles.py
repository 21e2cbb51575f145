"""Independent reference implementations used as test oracles.

Deliberately naive: the recursive Cox-de Boor definition, evaluated point by
point, shares no code with the kernel.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def cox_de_boor(knots: NDArray[np.float64], i: int, p: int, t: float, end_span: int | None = None) -> float:
    """N_{i,p}(t) by the recursive definition, with 0/0 taken as 0.

    Degree 0 functions are the indicators of the half-open spans
    ``[knots[i], knots[i+1])``; at the domain's right end pass ``end_span``,
    the index of the last non-empty span, whose indicator is then closed on
    the right (the limit from the left).
    """
    if p == 0:
        if end_span is not None:
            return 1.0 if i == end_span else 0.0
        return 1.0 if knots[i] <= t < knots[i + 1] else 0.0
    value = 0.0
    left = knots[i + p] - knots[i]
    if left > 0:
        value += (t - knots[i]) / left * cox_de_boor(knots, i, p - 1, t, end_span)
    right = knots[i + p + 1] - knots[i + 1]
    if right > 0:
        value += (knots[i + p + 1] - t) / right * cox_de_boor(knots, i + 1, p - 1, t, end_span)
    return value


def naive_basis(degree: int, knots: NDArray[np.float64], n_control: int, t: float) -> NDArray[np.float64]:
    """All N_{i,p}(t), i = 0 .. n, from the recursion."""
    end = knots[n_control]
    end_span = None
    if t == end:
        end_span = max(i for i in range(degree, n_control) if knots[i] < knots[i + 1])
    return np.array([cox_de_boor(knots, i, degree, t, end_span) for i in range(n_control)])


def naive_curve(
    degree: int, knots: NDArray[np.float64], points: NDArray[np.float64], weights: NDArray[np.float64] | None, t: float
) -> NDArray[np.float64]:
    """C(t) = sum N_i w_i P_i / sum N_i w_i from the recursive basis."""
    basis = naive_basis(degree, knots, points.shape[0], t)
    w = np.ones(points.shape[0]) if weights is None else weights
    return (basis * w) @ points / (basis @ w)
