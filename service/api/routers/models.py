"""``/v1/models``: create, read and delete models (content-addressed by their digest)."""

from __future__ import annotations

from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Path, Response
from fastapi.responses import FileResponse

from service import repository
from service.api.deps import RequestIdDep, ServicesDep
from service.api.errors import JSON, APIError, StrictJSONRoute
from service.api.inputs import check_geometry_limits, curve_from, model_from, surface_from
from service.api.schemas.common import error_responses
from service.api.schemas.geometry import CurveSchema, DocumentSchema, ModelGeometrySchema, SurfaceSchema
from service.api.schemas.models import MODEL_ID, CreateModelRequest, ModelResponse
from service.document_reports import document_report, parts_report, placed_box, tree_counts
from service.model import IDENTITY, transform_points
from service.reports import kernel_report
from service.storage import NotFound, Storage

router = APIRouter(
    prefix="/v1/models", tags=["models"], route_class=StrictJSONRoute, responses=error_responses(404, 422)
)

ModelId = Annotated[str, Path(pattern=MODEL_ID, description="sha256 hex digest of the model.")]


def model_links(model_id: str) -> dict[str, str]:
    base = f"/v1/models/{model_id}"
    return {"self": base, "geometry": f"{base}/geometry", "export": f"{base}/export/{{format}}", "mesh": f"{base}/mesh"}


def model_view(meta: dict[str, Any], tree: dict[str, Any] | None = None) -> dict[str, Any]:
    """The model's summary, with its document tree (:func:`service.repository.tree_view`) when stored."""
    return {
        "id": meta["id"],
        "name": meta["name"],
        "kind": meta["kind"],
        "faces": meta["faces"],
        "curves": meta["curves"],
        "color": meta.get("color"),
        "created_at": meta["created_at"],
        "report": meta.get("report", {}),
        "root": None if tree is None else tree["root"],
        "nodes": None if tree is None else tree["nodes"],
        "parts": None if tree is None else tree["parts"],
        "links": model_links(meta["id"]),
    }


def require_meta(storage: Storage, model_id: str) -> dict[str, Any]:
    try:
        return repository.load_meta(storage, model_id)
    except NotFound:
        raise APIError(404, "not_found", f"no model {model_id}", "model_id") from None


def require_node(storage: Storage, model_id: str, node_id: str) -> dict[str, Any]:
    """The node ``node_id`` of the model's stored tree; 404 when the model has no such node."""
    tree = repository.load_tree(storage, model_id)
    if tree is None:  # a model stored before trees: one node, named n0
        if node_id == "n0":
            return {"id": "n0", "name": require_meta(storage, model_id)["name"]}
    else:
        for node in tree["nodes"]:
            if node["id"] == node_id:
                return dict(node)
    raise APIError(404, "not_found", f"model {model_id} has no node {node_id!r}", "node")


def _control_box(model: Any) -> dict[str, Any]:
    """Counts and the box around all control points, instances placed (the geometry lies inside: convex hull)."""
    nets = []
    faces = curves = 0
    for instance in model.instances():
        placed = [np.asarray(f.control_points).reshape(-1, f.dim) for f in instance.part.faces]
        placed += [np.asarray(c.control_points) for c in instance.part.curves]
        if instance.transform is not IDENTITY:
            placed = [transform_points(instance.transform, n) if n.shape[1] == 3 else n for n in placed]
        nets += placed
        faces += len(instance.part.faces)
        curves += len(instance.part.curves)
    report: dict[str, Any] = {"faces": faces, "curves": curves, "control_points": int(sum(n.shape[0] for n in nets))}
    if nets and len({n.shape[1] for n in nets}) == 1:
        stacked = np.vstack(nets)
        report["control_box"] = [stacked.min(axis=0).tolist(), stacked.max(axis=0).tolist()]
    return report


def _report(model: Any) -> dict[str, Any]:
    """A kernel document's report: counts, the control box, and the kernel's own report
    (:func:`service.reports.kernel_report`: closedness, volume, area, centroid, exact box).

    A one-part document's report is its part's. A document of several parts or placed parts
    reports each part once (``parts``) and the whole with the instance transforms applied
    (:func:`service.document_reports.document_report`; the box is each instance's exact part
    box placed, :func:`service.document_reports.placed_box`). A model stored already keeps the
    report it has (``save_model`` returns its metadata).
    """
    if model.is_single:
        part = model.parts[0]
        own = kernel_report(part.faces, part.curves)
        return {**_control_box(model), **own, "parts": parts_report(model, {part.id: own}), **tree_counts(model)}
    reports = {part.id: kernel_report(part.faces, part.curves) for part in model.parts if part.faces or part.curves}
    whole = document_report(model, reports, placed_box(model, {k: r.get("bbox") for k, r in reports.items()}))
    whole.pop("edges")  # the kernel's report counts no edges
    closed = [r["closed"] for r in reports.values() if r["faces"]]
    warnings = [f"part {k}: {w}" for k, r in reports.items() for w in r.get("warnings", [])]
    return {**_control_box(model), **whole, "closed": all(closed) if closed else None, "warnings": warnings,
            "parts": parts_report(model, reports), **tree_counts(model)}


def _model_body(body: CreateModelRequest, services: ServicesDep) -> tuple[dict[str, Any], str | None]:
    settings = services.settings
    color = body.color
    if body.geometry is not None:
        if body.faces is not None or body.curves is not None:
            raise APIError(422, "validation_error", "send either geometry or faces/curves, not both", "geometry")
        geometry = body.geometry
        check_geometry_limits(geometry, "geometry", settings)
        if isinstance(geometry, DocumentSchema):
            if color is not None:
                raise APIError(422, "validation_error", "color is for a flat model: a document's parts and nodes "
                               "carry their own colours", "color")
            data = geometry.model_dump()
            if body.name is not None:
                data["name"] = body.name
            return data, "geometry"
        if isinstance(geometry, ModelGeometrySchema):
            data = geometry.model_dump()
            if body.name is not None:
                data["name"] = body.name
            if color is not None:
                data["color"] = color
            return data, "geometry"
        # Check the single curve or surface here, so errors say "geometry.knots[3]", not "curves[0].knots[3]".
        if isinstance(geometry, CurveSchema):
            curve_from(geometry, "geometry", settings)
            parts = {"faces": [], "curves": [geometry.model_dump()]}
        else:
            assert isinstance(geometry, SurfaceSchema)
            surface_from(geometry, "geometry", settings)
            parts = {"faces": [geometry.model_dump()], "curves": []}
        return {"type": "model", "name": body.name or "model", "color": color, "face_colors": [], **parts}, None
    faces = body.faces or []
    curves = body.curves or []
    if not faces and not curves:
        raise APIError(
            422, "validation_error", "a model needs geometry, or at least one of faces and curves", "geometry"
        )
    check_geometry_limits(ModelGeometrySchema(type="model", faces=faces, curves=curves), None, settings)
    return {
        "type": "model",
        "name": body.name or "model",
        "color": color,
        "face_colors": [],
        "faces": [f.model_dump() for f in faces],
        "curves": [c.model_dump() for c in curves],
    }, None


@router.post(
    "",
    operation_id="createModel",
    status_code=201,
    response_model=ModelResponse,
    responses=error_responses(413),
    summary="Store geometry as a model",
)
def create_model(body: CreateModelRequest, services: ServicesDep) -> JSON:
    """Validate kernel geometry and store it; the id is its content digest (posting it again gives the same id).

    The report holds the counts, the control net's box, and what the kernel finds without
    OpenCascade: whether the faces close (their boundary curves pair up exactly), the volume of
    the closed shells, area, centroid and the exact bounding box (see ``service/reports.py``).
    """
    data, prefix = _model_body(body, services)
    model = model_from(data, prefix or "")
    meta = repository.save_model(services.storage, model, _report(model), {"format": "json"})
    location = f"/v1/models/{meta['id']}"
    return JSON(model_view(meta, repository.load_tree(services.storage, meta["id"])), status_code=201,
                headers={"Location": location})


@router.get("/{model_id}", operation_id="getModel", response_model=ModelResponse, summary="A model's summary")
def get_model(model_id: ModelId, services: ServicesDep) -> JSON:
    """The model's summary and report, and its document: the tree of nodes (local transforms, colours,
    layers, part references) over its parts (each with its own report). No B-rep is read to answer."""
    meta = require_meta(services.storage, model_id)
    return JSON(model_view(meta, repository.load_tree(services.storage, model_id)))


@router.get(
    "/{model_id}/geometry",
    operation_id="getModelGeometry",
    summary="A model's kernel JSON",
    responses={
        200: {
            "content": {"application/json": {"schema": {"$ref": "#/components/schemas/DocumentSchema"}}},
            "description": "The model as its document JSON (nodes and parts, version 1); an imported B-rep part "
            "becomes a kernel body (trimmed NURBS faces sharing edges), or untrimmed NURBS patches with a warning "
            "when one of its faces cannot be converted.",
        },
        **error_responses(502, 503, 504),
    },
)
async def get_model_geometry(model_id: ModelId, services: ServicesDep, request_id: RequestIdDep) -> Response:
    meta = require_meta(services.storage, model_id)
    if meta["kind"] != "brep":  # the stored record is the document JSON itself: no B-rep to convert
        key = repository.record_key(model_id)
    else:
        key = (await services.run_task("model_geometry", {"model_id": model_id}, request_id=request_id))["key"]
    path = services.storage.local_path(key)
    if path is not None:
        return FileResponse(path, media_type="application/json")
    return Response(services.storage.get_bytes(key), media_type="application/json")


@router.delete(
    "/{model_id}",
    operation_id="deleteModel",
    status_code=204,
    summary="Delete a model and its exports",
    response_class=Response,
)
def delete_model(model_id: ModelId, services: ServicesDep) -> Response:
    require_meta(services.storage, model_id)
    repository.delete_model(services.storage, model_id)
    return Response(status_code=204)
