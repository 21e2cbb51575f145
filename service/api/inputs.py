"""From request schemas to kernel objects, with limits checked first and errors pointing at fields."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
from starlette.concurrency import run_in_threadpool

from geometry import BSplineCurve, GeometryError
from service.api.errors import APIError, field_error, join_field, limit_exceeded
from service.api.schemas.geometry import CurveSchema, DocumentSchema, ModelGeometrySchema, SurfaceSchema
from service.budget import TriangleBudgetExceeded, check_kernel_faces, check_placed_faces, check_triangle_count
from service.settings import Settings

T = TypeVar("T")

#: Kernel requests up to this many values (parameters, points, control points) run on the event loop:
#: they take well under a millisecond, less than a hand-off to the thread pool and back costs under load
#: (measured here: the hand-off and the GIL contention of 8 concurrent threads tripled the p99 latency).
INLINE_WORK = 20_000


async def kernel_call(work: int, function: Callable[..., T], *args: Any) -> T:
    """``function(*args)`` inline when ``work`` is small, else in the thread pool (the kernel releases the GIL)."""
    if work <= INLINE_WORK:
        return function(*args)
    return await run_in_threadpool(function, *args)


#: Rows converted to an array per NumPy call: each call holds the interpreter lock (a million [u, v]
#: pairs in one call held it for 0.3 s here), so long lists are converted in blocks of this many rows.
ARRAY_ROWS = 100_000


def as_array(rows: list[list[float]]) -> Any:
    """Validated rows of numbers as one float64 array (once per request), or the rows themselves when
    they are ragged, so the kernel's check names the row at fault."""
    try:
        if len(rows) <= ARRAY_ROWS:
            return np.asarray(rows, dtype=np.float64)
        blocks = [np.asarray(rows[i : i + ARRAY_ROWS], dtype=np.float64) for i in range(0, len(rows), ARRAY_ROWS)]
        return np.concatenate(blocks)
    except ValueError:
        return rows


def curve_json(curve: BSplineCurve) -> dict[str, Any]:
    """The wire format of a curve with its arrays as they are (``JSON`` writes numpy arrays natively)."""
    return {
        "type": "bspline_curve",
        "degree": curve.degree,
        "knots": np.ascontiguousarray(curve.knots),
        "control_points": np.ascontiguousarray(curve.control_points),
        "weights": None if curve.weights is None else np.ascontiguousarray(curve.weights),
    }


def check_count(field: str, what: str, count: int, limit: int) -> None:
    """422 ``limit_exceeded`` when ``count`` is above ``limit``."""
    if count > limit:
        raise limit_exceeded(field, what, count, limit)


def curve_from(schema: CurveSchema, prefix: str, settings: Settings) -> BSplineCurve:
    """The kernel curve of a request field (its control points counted against the limit first)."""
    check_count(f"{prefix}.control_points", "control points", len(schema.control_points), settings.max_control_points)
    try:
        return BSplineCurve(schema.degree, schema.knots, schema.control_points, schema.weights)
    except GeometryError as exc:
        raise field_error(exc, prefix) from None


def surface_count(schema: SurfaceSchema) -> int:
    return sum(len(row) for row in schema.control_points)


def surface_from(schema: SurfaceSchema, prefix: str, settings: Settings) -> Any:
    """The kernel surface of a request field."""
    check_count(f"{prefix}.control_points", "control points", surface_count(schema), settings.max_control_points)
    from geometry.surface import BSplineSurface

    try:
        return BSplineSurface.from_dict(schema.model_dump())
    except GeometryError as exc:
        raise field_error(exc, prefix) from None


def check_geometry_limits(schema: Any, prefix: str | None, settings: Settings) -> None:
    """Control-point limits of every curve and surface in a geometry field."""
    where = join_field(prefix, "control_points") or "control_points"
    if isinstance(schema, CurveSchema):
        check_count(where, "control points", len(schema.control_points), settings.max_control_points)
    elif isinstance(schema, SurfaceSchema):
        check_count(where, "control points", surface_count(schema), settings.max_control_points)
    elif isinstance(schema, ModelGeometrySchema):
        for i, face in enumerate(schema.faces):
            check_geometry_limits(face, join_field(prefix, f"faces[{i}]"), settings)
        for i, curve in enumerate(schema.curves):
            check_geometry_limits(curve, join_field(prefix, f"curves[{i}]"), settings)
        total = sum(surface_count(f) for f in schema.faces) + sum(len(c.control_points) for c in schema.curves)
        check_count(prefix or "faces", "control points in all", total, settings.max_control_points)
    elif isinstance(schema, DocumentSchema):
        total = 0
        for i, part in enumerate(schema.parts):
            part_field = join_field(prefix, f"parts[{i}]")
            for k, face in enumerate(part.faces):
                check_geometry_limits(face, join_field(part_field, f"faces[{k}]"), settings)
            for k, curve in enumerate(part.curves):
                check_geometry_limits(curve, join_field(part_field, f"curves[{k}]"), settings)
            total += sum(surface_count(f) for f in part.faces) + sum(len(c.control_points) for c in part.curves)
            if part.mesh is not None:
                check_count(join_field(part_field, "mesh.vertices") or "mesh.vertices", "mesh vertices",
                            len(part.mesh.vertices), settings.max_control_points)
                total += len(part.mesh.vertices)
        check_count(join_field(prefix, "parts") or "parts", "control points and mesh vertices in all", total,
                    settings.max_control_points)


def model_from(data: dict[str, Any], prefix: str) -> Any:
    """``service.model.model_from_json`` with its errors (model or kernel) pointing into the request."""
    from service.model import ModelError, model_from_json

    try:
        return model_from_json(data)
    except (ModelError, GeometryError) as exc:
        raise field_error(exc, prefix) from None


def finite_rows(array: np.ndarray, what: str) -> np.ndarray:
    """The array, C-contiguous float64 for the JSON writer, after checking it is finite.

    A degenerate NURBS (weights summing to zero somewhere) can divide by zero; that is a 422, never a
    ``null`` in the response.
    """
    if not np.all(np.isfinite(array)):
        raise APIError(422, "non_finite_result", f"{what} has non-finite values (the geometry is degenerate there)")
    return np.ascontiguousarray(array, dtype=np.float64)


def check_triangle_budget(surfaces: list[Any], tolerance: float, budget: int, field: str = "tolerance") -> None:
    """422 ``limit_exceeded`` before meshing when the estimate exceeds the budget (:mod:`service.budget`)."""
    try:
        check_kernel_faces(surfaces, tolerance, budget, field)
    except TriangleBudgetExceeded as exc:
        raise field_error(exc, None) from None


def check_document_budget(model: Any, tolerance: float, relative: bool, budget: int) -> None:
    """422 ``limit_exceeded`` before meshing when a document's placed kernel faces would exceed the budget.

    Every instance counts (:func:`service.budget.check_placed_faces`); no OpenCascade is needed.
    """
    placed = [(i.part.faces, i.transform) for i in model.instances() if i.part.faces]
    if not placed:
        return
    try:
        check_placed_faces(placed, tolerance, relative, budget)
    except TriangleBudgetExceeded as exc:
        raise field_error(exc, None) from None


def check_mesh_size(mesh: Any, budget: int, field: str = "tolerance") -> None:
    """422 ``limit_exceeded`` for a mesh with more triangles than the budget."""
    try:
        check_triangle_count(int(np.asarray(mesh.triangles).shape[0]), budget, field)
    except TriangleBudgetExceeded as exc:
        raise field_error(exc, None) from None


def params_error(exc: GeometryError, name: str = "params", kernel_names: tuple[str, ...] = ("t",)) -> APIError:
    """A kernel parameter error (field ``t[3]``) as one about the request's ``params[3]``."""
    field = getattr(exc, "field", None) or ""
    message = getattr(exc, "message", None) or str(exc)
    for kernel_name in kernel_names:
        if field == kernel_name or field.startswith(kernel_name + "["):
            field = name + field[len(kernel_name):]
            if message.startswith(kernel_name):
                message = name + message[len(kernel_name):]
            break
    return APIError(422, "invalid_geometry", message, field or name)
