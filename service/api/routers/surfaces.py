"""``/v1/surfaces/*``: pure kernel work on surfaces (thread pool, GIL released)."""

from __future__ import annotations

import re
from typing import Any

import numpy as np
from fastapi import APIRouter

from geometry import GeometryError, KnotRemovalError
from geometry.primitives import revolve
from service.api.deps import SettingsDep
from service.api.errors import JSON, APIError, StrictJSONRoute, field_error
from service.api.inputs import (
    as_array,
    check_count,
    curve_from,
    curve_json,
    finite_rows,
    kernel_call,
    surface_count,
    surface_from,
)
from service.api.schemas.common import error_responses
from service.api.schemas.surfaces import (
    EvaluateSurfaceRequest,
    EvaluateSurfaceResponse,
    IsocurveRequest,
    IsocurveResponse,
    ParamGrid,
    RemoveSurfaceKnotRequest,
    RevolveRequest,
    SplitSurfaceRequest,
    SplitSurfaceResponse,
    SurfaceKnotRequest,
    SurfaceResponse,
)
from service.settings import Settings

from .curves import lengths_json

router = APIRouter(tags=["surfaces"], route_class=StrictJSONRoute, responses=error_responses(413, 422))


@router.post(
    "/v1/surfaces/revolve",
    operation_id="revolveProfile",
    response_model=SurfaceResponse,
    summary="Surface of revolution (exact NURBS)",
)
def revolve_profile(body: RevolveRequest, settings: SettingsDep) -> JSON:
    """Sweep ``profile`` by ``angle`` radians about the axis (The NURBS Book A8.1): a circle gives a torus."""
    profile = curve_from(body.profile, "profile", settings)
    check_count(
        "profile.control_points", "control points of the surface", profile.n_control * 9, settings.max_control_points
    )
    try:
        surface = revolve(profile, body.axis_origin, body.axis_direction, body.angle)
    except GeometryError as exc:
        raise field_error(exc, None) from None
    return JSON({"surface": surface.to_dict()})


def _uv_error(exc: GeometryError) -> APIError:
    """A kernel error about ``u[i]`` or ``v[i]`` as one about ``params[i][0]`` or ``params[i][1]``."""
    field = exc.field or ""
    match = re.fullmatch(r"([uv])\[(\d+)\]", field)
    if match is None:
        return field_error(exc, "params")
    where = f"params[{match.group(2)}][{0 if match.group(1) == 'u' else 1}]"
    message = exc.message.replace(field, where, 1)
    return APIError(422, "invalid_geometry", message, where)


def _derivative_names(order: int) -> list[tuple[int, int]]:
    return [(k, total - k) for total in range(1, order + 1) for k in range(total, -1, -1)]


@router.post(
    "/v1/surfaces/evaluate",
    operation_id="evaluateSurface",
    response_model=EvaluateSurfaceResponse,
    summary="Points and partial derivatives of a surface",
)
def evaluate_surface(body: EvaluateSurfaceRequest, settings: SettingsDep) -> JSON:
    """``S(u, v)`` at scattered ``[u, v]`` pairs or on an evenly spaced grid, with partial derivatives."""
    surface = surface_from(body.surface, "surface", settings)
    terms = (body.derivatives + 1) * (body.derivatives + 2) // 2
    grid: list[int] | None = None
    if isinstance(body.params, ParamGrid):
        nu, nv = body.params.grid
        for i, n in enumerate((nu, nv)):
            if n < 1:
                raise APIError(
                    422, "validation_error", f"params.grid[{i}] must be at least 1, got {n}", f"params.grid[{i}]"
                )
        check_count("params.grid", "values (grid points times derivative terms)", nu * nv * terms, settings.max_params)
        us = np.linspace(surface.domain_u[0], surface.domain_u[1], nu)
        vs = np.linspace(surface.domain_v[0], surface.domain_v[1], nv)
        u, v = (a.reshape(-1) for a in np.meshgrid(us, vs, indexing="ij"))
        grid = [nu, nv]
    else:
        check_count(
            "params", "values (parameters times derivative terms)", len(body.params) * terms, settings.max_params
        )
        for i, pair in enumerate(body.params):
            if len(pair) != 2:
                raise APIError(
                    422, "validation_error", f"params[{i}] must be [u, v], got {len(pair)} numbers", f"params[{i}]"
                )
        uv = as_array(body.params).reshape(-1, 2)
        u, v = uv[:, 0].copy(), uv[:, 1].copy()
    derivatives: dict[str, Any] = {}
    try:
        if grid is not None and body.derivatives == 0:
            points = surface.evaluate_grid(us, vs).reshape(-1, surface.dim)
        elif body.derivatives == 0:
            points = surface.evaluate(u, v) if u.size else np.empty((0, surface.dim))
        else:
            ders = (
                surface.derivatives(u, v, body.derivatives)
                if u.size
                else np.empty((body.derivatives + 1, body.derivatives + 1, 0, surface.dim))
            )
            points = ders[0, 0]
            for k, l in _derivative_names(body.derivatives):
                derivatives[f"u{k}v{l}"] = finite_rows(ders[k, l], "the surface")
    except GeometryError as exc:
        raise _uv_error(exc) from None
    return JSON(
        {
            "params": np.column_stack((u, v)),  # written by orjson as rows; no million Python lists
            "points": finite_rows(points, "the surface"),
            "derivatives": derivatives,
            "grid": grid,
        }
    )


def _surface_knot(body: SurfaceKnotRequest, settings: Settings) -> JSON:
    surface = surface_from(body.surface, "surface", settings)
    across = surface.n_control_v if body.direction == "u" else surface.n_control_u
    check_count(
        "times", "new control points", surface_count(body.surface) + body.times * across, settings.max_control_points
    )
    try:
        refined = surface.insert_knot(body.direction, body.t, body.times)
    except GeometryError as exc:
        raise field_error(exc, None) from None
    return JSON({"surface": refined.to_dict()})


@router.post(
    "/v1/surfaces/insert-knot",
    operation_id="insertSurfaceKnot",
    response_model=SurfaceResponse,
    summary="Insert a knot in u or v (shape unchanged)",
)
async def insert_surface_knot(body: SurfaceKnotRequest, settings: SettingsDep) -> JSON:
    """Boehm's knot insertion on every row of the net across ``direction`` (The NURBS Book A5.3)."""
    return await kernel_call(surface_count(body.surface) * body.times, _surface_knot, body, settings)


def _split_surface(body: SplitSurfaceRequest, settings: Settings) -> JSON:
    surface = surface_from(body.surface, "surface", settings)
    try:
        first, second = surface.split(body.direction, body.t)
    except GeometryError as exc:
        raise field_error(exc, None) from None
    return JSON({"surfaces": [first.to_dict(), second.to_dict()]})


@router.post(
    "/v1/surfaces/split",
    operation_id="splitSurface",
    response_model=SplitSurfaceResponse,
    summary="Split a surface at a parameter of u or v",
)
async def split_surface(body: SplitSurfaceRequest, settings: SettingsDep) -> JSON:
    """Two surfaces on ``[start, t]`` and ``[t, end]`` of ``direction`` that together are the surface
    (the curve split on every row; OpenCascade's ``Geom_BSplineSurface::Segment`` on either side)."""
    return await kernel_call(surface_count(body.surface), _split_surface, body, settings)


def _remove_surface_knot(body: RemoveSurfaceKnotRequest, settings: Settings) -> JSON:
    surface = surface_from(body.surface, "surface", settings)
    try:
        reduced = surface.remove_knot(body.direction, body.t, body.times, body.tolerance)
    except KnotRemovalError as exc:
        raise field_error(exc, None, code="knot_not_removable") from None
    except GeometryError as exc:
        raise field_error(exc, None) from None
    return JSON({"surface": reduced.to_dict()})


@router.post(
    "/v1/surfaces/remove-knot",
    operation_id="removeSurfaceKnot",
    response_model=SurfaceResponse,
    summary="Remove a knot of u or v (within a tolerance)",
)
async def remove_surface_knot(body: RemoveSurfaceKnotRequest, settings: SettingsDep) -> JSON:
    """Knot removal (The NURBS Book A5.8) on every row of the net across ``direction``: done only if every
    row, and so the surface, stays within ``tolerance``; a knot that cannot be removed is a 422 with code
    ``knot_not_removable`` (as for curves)."""
    return await kernel_call(surface_count(body.surface) * body.times, _remove_surface_knot, body, settings)


def _isocurve(body: IsocurveRequest, settings: Settings) -> JSON:
    surface = surface_from(body.surface, "surface", settings)
    if body.lengths is not None:
        check_count("lengths", "lengths", len(body.lengths), settings.max_params)
    try:
        curve = surface.isocurve(body.direction, body.t)
    except GeometryError as exc:
        raise field_error(exc, None) from None
    return JSON({"curve": curve_json(curve), **lengths_json(curve, body.start, body.end, body.lengths, body.tolerance)})


@router.post(
    "/v1/surfaces/isocurve",
    operation_id="surfaceIsocurve",
    response_model=IsocurveResponse,
    summary="An iso-parametric curve of a surface and its arc length",
)
async def surface_isocurve(body: IsocurveRequest, settings: SettingsDep) -> JSON:
    """The exact curve where ``direction`` is held at ``t``, its arc length over ``[start, end]`` (adaptive
    Gauss-Kronrod to ``tolerance``) and, with ``lengths``, the curve parameters where they are reached."""
    work = surface_count(body.surface) + len(body.lengths or ()) * 15
    return await kernel_call(work, _isocurve, body, settings)
