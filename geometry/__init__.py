"""Knotwork's NURBS kernel: exact B-spline and NURBS geometry in NumPy and numba.

Pure mathematics: nothing here imports OpenCascade, a web framework or files.
"""

from __future__ import annotations

from typing import Any

from .basis import (
    basis_function_derivatives,
    basis_functions,
    basis_matrix,
    design_matrix,
    find_span,
)
from .curve import BSplineCurve, de_boor
from .errors import (
    ControlPointsError,
    DegreeError,
    FitError,
    FormatError,
    GeometryError,
    KnotRemovalError,
    KnotVectorError,
    ParameterError,
    WeightsError,
)
from .fit import (
    Approximation,
    approximate,
    approximation_knots,
    averaging_knots,
    interpolate,
    parametrize,
)
from .knots import (
    check_knots,
    distinct_knots,
    knots_from_multiplicities,
    open_uniform_knots,
    uniform_knots,
)
from .primitives import arc, circle, join_bezier, plane_frame
from .tolerances import MAX_DEGREE

__version__ = "0.1.0"


def from_dict(data: Any) -> BSplineCurve:
    """Geometry from its wire format (``{"type": "bspline_curve", ...}``)."""
    if not isinstance(data, dict):
        raise FormatError(f"geometry must be an object, got {type(data).__name__}", None)
    kind = data.get("type")
    if kind == "bspline_curve":
        return BSplineCurve.from_dict(data)
    raise FormatError(f"type must be 'bspline_curve', got {kind!r}", "type")


def warmup() -> None:
    """Compile (or load from numba's cache) every kernel, so no user call pauses."""
    from ._warmup import run

    run()


__all__ = [
    "MAX_DEGREE",
    "Approximation",
    "BSplineCurve",
    "ControlPointsError",
    "DegreeError",
    "FitError",
    "FormatError",
    "GeometryError",
    "KnotRemovalError",
    "KnotVectorError",
    "ParameterError",
    "WeightsError",
    "approximate",
    "approximation_knots",
    "arc",
    "averaging_knots",
    "basis_function_derivatives",
    "basis_functions",
    "basis_matrix",
    "check_knots",
    "circle",
    "de_boor",
    "design_matrix",
    "distinct_knots",
    "find_span",
    "from_dict",
    "interpolate",
    "join_bezier",
    "knots_from_multiplicities",
    "open_uniform_knots",
    "parametrize",
    "plane_frame",
    "uniform_knots",
    "warmup",
]
