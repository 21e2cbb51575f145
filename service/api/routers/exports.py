"""``/v1/models/{id}/export/{format}`` and ``/v1/models/{id}/mesh``: files from models, cached by content.

The export of a model in a format with given options is stored under a key
made of the model digest, the format and the options that format uses
(:func:`service.repository.export_key`), so asking twice serves the stored file
(``X-Knotwork-Cache: hit``, counted in ``knotwork_export_cache_hits_total``).
Identical requests that arrive while the first is still exporting wait for
it instead of exporting again. Exports run in a worker process
(OpenCascade); JSON meshes of kernel models, and their GLB and STL files, run in the server's
thread pool (:mod:`service.api.kernel_meshes`: the kernel's tessellator, no OpenCascade).
"""

from __future__ import annotations

import asyncio
import re
from collections.abc import Awaitable
from typing import Annotated, Any

from fastapi import APIRouter, Query, Response
from fastapi.responses import FileResponse
from starlette.concurrency import run_in_threadpool

from geometry import GeometryError
from service import repository
from service.api.deps import RequestIdDep, Services, ServicesDep
from service.api.errors import APIError, StrictJSONRoute, field_error
from service.api.inputs import check_document_budget, check_mesh_size, check_triangle_budget
from service.api.kernel_meshes import export_kernel_mesh, made_here
from service.api.schemas.common import error_responses
from service.api.schemas.models import ExportFormat, ExportQuery, MeshQuery
from service.exchange import BUNDLE_MEDIA_TYPE, FORMATS, ExchangeError, normalize_options
from service.mesh import mesh_json
from service.storage import get_json, put_json

from .models import ModelId, require_meta, require_node

router = APIRouter(
    prefix="/v1/models",
    tags=["exports"],
    route_class=StrictJSONRoute,
    responses=error_responses(404, 422, 502, 503, 504),
)

_BINARY = {"schema": {"type": "string", "format": "binary"}}
#: Every export format's media type, and a ZIP for an export bundled with its companions (an OBJ with its .mtl).
_EXPORT_CONTENT = {**{info.media_type: _BINARY for info in FORMATS.values() if info.can_export},
                   BUNDLE_MEDIA_TYPE: _BINARY}


def _filename(name: str, extension: str) -> str:
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._")[:100] or "model"
    return f"{stem}{extension}"


async def cached_export(
    services: Services,
    model_id: str,
    fmt: str,
    normalized: dict[str, Any],
    request_id: str | None,
    kind: str = "geometry",
    single: bool = True,
    node: str | None = None,
) -> tuple[dict[str, Any], bool]:
    """The stored export's info (``key``, ``media_type``, ``extension``...), exporting first if needed; and hit?

    An export just made in this process (:mod:`service.api.kernel_meshes`) also hands over its bytes
    (``data``), so they are sent without reading the file back; only one-part kernel documents
    (``single``) are made there, a document of placed parts goes to a worker (each part meshed once).
    ``node``: the export of that node's subtree alone (cached apart; made in a worker).
    """
    key = repository.export_key(model_id, fmt, normalized, FORMATS[fmt].extensions[0], node)
    storage = services.storage
    if storage.exists(key) and storage.exists(key + ".json"):
        services.counters.increment("export_cache_hits")
        return dict(get_json(storage, key + ".json")), True
    pending = services.inflight.get(key)
    if pending is None:
        work: Awaitable[Any]
        if single and node is None and made_here(kind, fmt, normalized):
            work = run_in_threadpool(export_kernel_mesh, storage, model_id, fmt, normalized,
                                     services.settings.max_triangles)
        else:
            if FORMATS[fmt].mesh and kind == "geometry":
                await run_in_threadpool(_check_export_budget, services, model_id, normalized, node)
            work = services.run_task(
                "export",
                {
                    "model_id": model_id,
                    "format": fmt,
                    "options": normalized,
                    "max_triangles": services.settings.max_triangles,
                    **({} if node is None else {"node": node}),
                },
                field_prefix=None,
                request_id=request_id,
            )
        services.counters.increment("export_cache_misses")
        pending = asyncio.ensure_future(work)
        services.inflight[key] = pending
        pending.add_done_callback(lambda _: services.inflight.pop(key, None))
    else:
        services.counters.increment("export_inflight_joins")
    info = await asyncio.shield(pending)
    return dict(info), False


def _check_export_budget(
    services: Services, model_id: str, normalized: dict[str, Any], node: str | None = None
) -> None:
    """Refuse a mesh export of kernel faces that would need more triangles than the budget (before a worker runs).

    The worker checks again (with the same :mod:`service.budget`), and counts BRepMesh's output for
    imported B-reps, whose size is not known here.
    """
    model = repository.load_model(services.storage, model_id)
    if node is not None:
        model = model.subtree(node)
    check_document_budget(model, float(normalized.get("tolerance", 0.01)), bool(normalized.get("relative")),
                          services.settings.max_triangles)


def _file(
    services: Services, key: str, media_type: str, filename: str | None, hit: bool, data: bytes | None = None
) -> Response:
    """The stored file at ``key``, or ``data`` when the caller holds its bytes already (just made here)."""
    headers = {
        "X-Knotwork-Cache": "hit" if hit else "miss",
        "Cache-Control": "private, max-age=3600",
        "ETag": '"' + key.rsplit("/", 1)[-1].split(".", 1)[0] + '"',
    }
    path = services.storage.local_path(key) if data is None else None
    if path is not None:
        return FileResponse(path, media_type=media_type, filename=filename, headers=headers)
    if filename is not None:
        headers["Content-Disposition"] = f'attachment; filename="{filename}"'
    return Response(services.storage.get_bytes(key) if data is None else data, media_type=media_type, headers=headers)


def normalized_options(fmt: str, options: dict[str, Any]) -> dict[str, Any]:
    try:
        return normalize_options(fmt, options)
    except ExchangeError as exc:
        raise field_error(exc, None, code="invalid_option") from None


@router.get(
    "/{model_id}/export/{format}",
    operation_id="exportModel",
    response_class=Response,
    summary="Download a model as STEP, IGES, BREP, STL, glTF...",
    responses={200: {"content": _EXPORT_CONTENT, "description": "The file, as an attachment; an OBJ with "
                     "colours comes as a ZIP of model.obj and model.mtl (named <model>.obj.zip)."}},
)
async def export_model(
    model_id: ModelId,
    format: ExportFormat,
    query: Annotated[ExportQuery, Query()],
    services: ServicesDep,
    request_id: RequestIdDep,
) -> Response:
    """The model in ``format``; options that the format does not use are ignored (and do not split the cache).

    Except ``compression``: ``draco`` is for GLB only, and 422 for another format (a file asked for
    compressed and served uncompressed would be a silent surprise).

    ``node`` exports one sub-assembly or part instance of the document alone, placed where it sits in
    the whole (:meth:`service.model.Model.subtree`); the file is named after the node.
    """
    meta = require_meta(services.storage, model_id)
    normalized = normalized_options(format, query.options())
    name = meta["name"]
    if query.node is not None:
        name = require_node(services.storage, model_id, query.node)["name"]
    info, hit = await cached_export(services, model_id, format, normalized, request_id, meta["kind"],
                                     meta.get("single", True), query.node)
    filename = _filename(name, info["extension"])
    return _file(services, info["key"], info["media_type"], filename, hit, info.get("data"))


def _kernel_mesh(services: Services, model_id: str, tolerance: float, angular_tolerance: float) -> str:
    """Tessellate a one-part kernel model's faces here (pure numba) and store the mesh JSON; returns its key.

    A document of several instances is meshed by the ``mesh`` task (each part once, then placed).
    """
    from geometry.tessellate import tessellate_surfaces

    storage = services.storage
    key = repository.mesh_key(model_id, tolerance, angular_tolerance, False)
    if storage.exists(key):
        services.counters.increment("mesh_cache_hits")
        return key
    model = repository.load_model(storage, model_id)
    faces = list(model.parts[0].faces)
    if not faces:
        raise APIError(422, "invalid_geometry", "the model has no faces to mesh (only curves)", "model_id")
    budget = services.settings.max_triangles
    check_triangle_budget(faces, tolerance, budget)
    try:
        mesh = tessellate_surfaces(faces, tolerance, angular_tolerance)
    except GeometryError as exc:
        raise field_error(exc, None) from None
    check_mesh_size(mesh, budget)
    put_json(storage, key, mesh_json(mesh.vertices, mesh.triangles, mesh.normals, mesh.uv, mesh.face_index,
                                    mesh.max_deviation, mesh.tolerance))
    return key


@router.get(
    "/{model_id}/mesh",
    operation_id="meshModel",
    response_class=Response,
    summary="A model as a triangle mesh (JSON, STL or GLB)",
    responses={
        200: {
            "content": {
                "application/json": {"schema": {"$ref": "#/components/schemas/MeshResponse"}},
                "model/stl": _BINARY,
                "model/gltf-binary": _BINARY,
            },
            "description": "Mesh JSON (vertices, triangles, normals, uv), or the STL / GLB file.",
        }
    },
)
async def mesh_model(
    model_id: ModelId,
    query: Annotated[MeshQuery, Query()],
    services: ServicesDep,
    request_id: RequestIdDep,
) -> Response:
    """Triangulate within ``tolerance``; ``format=stl|glb`` is the same as the export of that format."""
    meta = require_meta(services.storage, model_id)
    if query.format != "json":
        options = {"tolerance": query.tolerance, "angular_tolerance": query.angular_tolerance}
        normalized = normalized_options(query.format, options)
        info, hit = await cached_export(services, model_id, query.format, normalized, request_id, meta["kind"],
                                     meta.get("single", True))
        filename = _filename(meta["name"], info["extension"])
        return _file(services, info["key"], info["media_type"], filename, hit, info.get("data"))
    if meta["kind"] == "geometry" and meta.get("single", True):
        key = await run_in_threadpool(_kernel_mesh, services, model_id, query.tolerance, query.angular_tolerance)
    else:
        result = await services.run_task(
            "mesh",
            {
                "model_id": model_id,
                "tolerance": query.tolerance,
                "angular_tolerance": query.angular_tolerance,
                "max_triangles": services.settings.max_triangles,
            },
            request_id=request_id,
        )
        key = result["key"]
    return _file(services, key, "application/json", None, False)
