"""``/v1/tessellate`` (kernel, in the server's thread pool) and ``/v1/verify`` (OpenCascade, in a worker)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from geometry import GeometryError
from service.api.deps import RequestIdDep, ServicesDep, SettingsDep
from service.api.errors import JSON, APIError, StrictJSONRoute, field_error
from service.api.inputs import (
    check_count,
    check_geometry_limits,
    check_mesh_size,
    check_triangle_budget,
    curve_from,
    model_from,
    surface_from,
)
from service.api.schemas.common import error_responses
from service.api.schemas.geometry import CurveSchema, ModelGeometrySchema, SurfaceSchema
from service.api.schemas.surfaces import (
    ExtrudeConstruction,
    MeshResponse,
    RevolveConstruction,
    TessellateRequest,
    VerifyRequest,
    VerifyResponse,
)
from service.mesh import mesh_json

router = APIRouter(tags=["kernel"], route_class=StrictJSONRoute, responses=error_responses(413, 422))


@router.post(
    "/v1/tessellate",
    operation_id="tessellate",
    response_model=MeshResponse,
    summary="Triangulate surfaces within a tolerance",
)
def tessellate(body: TessellateRequest, settings: SettingsDep) -> JSON:
    """A watertight-per-face triangle mesh within ``tolerance`` of each surface (Knotwork's tessellator)."""
    from geometry.tessellate import tessellate_surfaces

    check_geometry_limits(body.geometry, "geometry", settings)
    if isinstance(body.geometry, CurveSchema):
        raise APIError(
            422,
            "invalid_geometry",
            "geometry: a curve has no surface to tessellate; send a surface or a model with faces",
            "geometry.type",
        )
    if isinstance(body.geometry, SurfaceSchema):
        faces = [surface_from(body.geometry, "geometry", settings)]
    else:
        assert isinstance(body.geometry, ModelGeometrySchema)
        faces = list(model_from(body.geometry.model_dump(), "geometry").parts[0].faces)
        if not faces:
            raise APIError(422, "invalid_geometry", "geometry: the model has no faces to tessellate", "geometry.faces")
    check_triangle_budget(faces, body.tolerance, settings.max_triangles)
    try:
        mesh = tessellate_surfaces(faces, body.tolerance, body.angular_tolerance)
    except GeometryError as exc:
        raise field_error(exc, "geometry") from None
    check_mesh_size(mesh, settings.max_triangles)
    return JSON(mesh_json(mesh.vertices, mesh.triangles, mesh.normals, mesh.uv, mesh.face_index,
                          mesh.max_deviation, mesh.tolerance))


def _check_verify_geometry(schema: Any, settings: Any) -> None:
    """Limits, and the NURBS data checked here so errors name the field (constructions are checked by the worker)."""
    if isinstance(schema, CurveSchema):
        curve_from(schema, "geometry", settings)
    elif isinstance(schema, SurfaceSchema):
        surface_from(schema, "geometry", settings)
    elif isinstance(schema, RevolveConstruction):
        curve_from(schema.profile, "geometry.profile", settings)
    elif isinstance(schema, ExtrudeConstruction):
        curve_from(schema.curve, "geometry.curve", settings)


@router.post(
    "/v1/verify",
    operation_id="verify",
    response_model=VerifyResponse,
    responses=error_responses(502, 503, 504),
    summary="Cross-check geometry against OpenCascade",
)
async def verify(body: VerifyRequest, services: ServicesDep, request_id: RequestIdDep) -> JSON:
    """Knotwork and OpenCascade evaluate the same geometry at ``samples`` parameters; the report compares them.

    Runs in a worker process (OpenCascade).
    """
    settings = services.settings
    check_count("samples", "samples", body.samples, settings.max_verify_samples)
    _check_verify_geometry(body.geometry, settings)
    geometry = body.geometry.model_dump(exclude_none=True)
    report = await services.run_task(
        "verify", {"geometry": geometry, "samples": body.samples}, field_prefix="geometry", request_id=request_id
    )
    return JSON(report)
