"""Run every compiled kernel once on tiny inputs (fills numba's on-disk cache)."""

from __future__ import annotations

import numpy as np


def run() -> None:
    from . import approximate, circle, interpolate, open_uniform_knots
    from .basis import basis_function_derivatives, design_matrix
    from .curve import BSplineCurve
    from .tolerances import PARALLEL_MIN_POINTS

    knots = open_uniform_knots(6, 3)
    curve = BSplineCurve(3, knots, np.arange(18.0).reshape(6, 3))
    t = np.linspace(0.0, 1.0, PARALLEL_MIN_POINTS)
    curve.evaluate(t)
    curve.evaluate(0.5)
    curve.derivatives(t[:10], 2)
    ring = circle((0.0, 0.0, 0.0), 1.0)
    ring.evaluate(t)
    ring.evaluate(0.5)
    ring.derivatives(t[:10], 2)
    design_matrix(knots, 3, t[:10])
    basis_function_derivatives(knots, 3, t[:10], 2)
    points = np.column_stack((np.cos(t[:50] * 3), np.sin(t[:50] * 3), t[:50]))
    interpolate(points, 3)
    interpolate(points[:-1], 3, closed=True)
    approximate(points, 3, 10)
    from . import surface  # noqa: F401  (surfaces register their kernels on import)

    hook = getattr(surface, "_warmup", None)
    if hook is not None:
        hook()


if __name__ == "__main__":
    run()
