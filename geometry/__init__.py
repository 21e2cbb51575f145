"""Knotwork's NURBS kernel: exact B-spline and NURBS geometry in NumPy and numba.

Pure mathematics: nothing here imports OpenCascade, a web framework or files.

scipy (sparse matrices, banded LAPACK solvers, k-d trees) is imported inside the functions that use it,
not when the kernel loads: importing it cost 0.15-0.2 s and 37 MB here, about a tenth of converting a small
STEP file, whose path (bridge, trimmed tessellation, GLB) never needs it.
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
from .brep import (
    BREP_BODY_SCHEMA,
    BRepBody,
    EdgeUses,
    Loop,
    TrimmedFace,
    check_face,
    check_orientation,
    curve_from_arrays,
    curves_from_arrays,
    loop_areas,
    surface_from_arrays,
    unroll_periodic,
)
from .brep_properties import BodyProperties, FaceProperties, body_properties, face_properties, integrate_faces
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
    TopologyError,
    TrimError,
    WeightsError,
)
from .fit import (
    Approximation,
    SurfaceApproximation,
    approximate,
    approximate_surface,
    approximation_knots,
    averaging_knots,
    interpolate,
    interpolate_surface,
    interpolation_parameters,
    parametrize,
)
from .knots import (
    check_knots,
    distinct_knots,
    knots_from_multiplicities,
    open_uniform_knots,
    uniform_knots,
)
from .primitives import (
    arc,
    circle,
    cone,
    cylinder,
    extrude,
    join_bezier,
    loft,
    make_compatible,
    plane_frame,
    revolve,
    ruled,
    sphere,
    torus,
)
from .surface import BSplineSurface
from .tessellate import Mesh, Polyline, tessellate_curve, tessellate_surface, tessellate_surfaces
from .tessellate_brep import BodyMesh, FaceFailure, tessellate_body, tessellate_face
from .tolerances import MAX_DEGREE
from .trimmed import FaceClassifier

__version__ = "0.1.0"


def from_dict(data: Any) -> BSplineCurve | BSplineSurface | TrimmedFace | BRepBody:
    """Geometry from its wire format (``{"type": "bspline_curve" | "bspline_surface" | "trimmed_face" |
    "brep_body", ...}``)."""
    if not isinstance(data, dict):
        raise FormatError(f"geometry must be an object, got {type(data).__name__}", None)
    kind = data.get("type")
    if kind == "bspline_curve":
        return BSplineCurve.from_dict(data)
    if kind == "bspline_surface":
        return BSplineSurface.from_dict(data)
    if kind == "trimmed_face":
        return TrimmedFace.from_dict(data)
    if kind == "brep_body":
        return BRepBody.from_dict(data)
    raise FormatError(
        f"type must be 'bspline_curve', 'bspline_surface', 'trimmed_face' or 'brep_body', got {kind!r}", "type"
    )


def warmup() -> None:
    """Compile (or load from numba's cache) every kernel, so no user call pauses."""
    from ._warmup import run

    run()


__all__ = [
    "BREP_BODY_SCHEMA",
    "MAX_DEGREE",
    "Approximation",
    "BRepBody",
    "BodyMesh",
    "BodyProperties",
    "BSplineCurve",
    "BSplineSurface",
    "ControlPointsError",
    "DegreeError",
    "EdgeUses",
    "FaceClassifier",
    "FaceFailure",
    "FaceProperties",
    "FitError",
    "FormatError",
    "GeometryError",
    "KnotRemovalError",
    "KnotVectorError",
    "Loop",
    "Mesh",
    "ParameterError",
    "Polyline",
    "SurfaceApproximation",
    "TopologyError",
    "TrimError",
    "TrimmedFace",
    "WeightsError",
    "approximate",
    "approximate_surface",
    "approximation_knots",
    "arc",
    "averaging_knots",
    "basis_function_derivatives",
    "basis_functions",
    "basis_matrix",
    "body_properties",
    "check_face",
    "check_knots",
    "check_orientation",
    "circle",
    "cone",
    "curve_from_arrays",
    "curves_from_arrays",
    "cylinder",
    "de_boor",
    "design_matrix",
    "distinct_knots",
    "extrude",
    "face_properties",
    "find_span",
    "from_dict",
    "integrate_faces",
    "interpolate",
    "interpolate_surface",
    "interpolation_parameters",
    "join_bezier",
    "knots_from_multiplicities",
    "loft",
    "loop_areas",
    "make_compatible",
    "open_uniform_knots",
    "parametrize",
    "plane_frame",
    "revolve",
    "ruled",
    "sphere",
    "surface_from_arrays",
    "tessellate_body",
    "tessellate_curve",
    "tessellate_face",
    "tessellate_surface",
    "tessellate_surfaces",
    "torus",
    "uniform_knots",
    "unroll_periodic",
    "warmup",
]
