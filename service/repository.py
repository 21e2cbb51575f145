"""Where the service keeps uploads, models, exports, meshes and jobs' files in storage, and the models themselves.

The routes and the task functions (:mod:`service.tasks`) both go through
here, so the layout below is written down once. Keys are content-addressed
where that makes sense: an upload is stored under the sha256 of its bytes, a
model under its digest (:func:`service.model.model_digest`), an export under
the model digest, the format and the normalized options, so the same upload
with the same options always lands on the same key.

Layout::

    uploads/<sha256>                                  uploaded bytes
    imports/<sha256>-<format>-<name digest>.json      what importing that upload as that format (under that
                                                      name) gave: model id, report
    models/<id>/meta.json                             name, kind, counts, colour, report, source, created_at
    models/<id>/model.json                            the document's JSON (service.model.model_record): the
                                                      tree, the parts, each B-rep part by its text's sha256
    models/<id>/breps/<sha256>.brep                   one B-rep part (OpenCascade BREP text)
    models/<id>/geometry.json                         an imported model's kernel JSON (B-rep faces as NURBS)
    models/<id>/exports/<format>-<options digest><ext>   an export (+ ``.json`` sidecar: media type, report)
    models/<id>/meshes/<options digest>.json          a mesh JSON (service.mesh.mesh_json)
    jobs/<job id>/result<ext>                         a conversion job's own copy of its file

Models are stored losslessly: the document (its tree, kernel faces, curves and
imported meshes) as the JSON of :mod:`service.model`, each imported B-rep part
as OpenCascade's BREP text next to it. The record and the metadata answer
``GET /v1/models/{id}`` without reading any BREP. Nothing here imports OpenCascade or the exchange
layer: a key that needs a format's file extension takes it as an argument
(``FormatInfo.extensions[0]`` of :data:`service.exchange.FORMATS`).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from datetime import UTC, datetime
from typing import Any

import numpy as np

from service.model import Model, model_digest, model_from_json, model_from_record, model_record, parse_color
from service.storage import NotFound, Storage, digest, get_json, put_json


# -- missing inputs ----------------------------------------------------------
class ModelNotFound(NotFound):
    """No stored model with this id (never stored, or deleted). The message names the model, not a storage key."""

    def __init__(self, model_id: str) -> None:
        super().__init__(model_prefix(model_id))
        self.message = f"no model {model_id}"
        self.field = "model_id"
        self.args = (self.message,)


class UploadMissing(NotFound):
    """The uploaded file a job was to convert is no longer stored."""

    def __init__(self, upload_key: str) -> None:
        super().__init__(upload_key)
        self.message = "the uploaded file is no longer stored; upload it again"
        self.field = "file"
        self.args = (self.message,)


# -- keys --------------------------------------------------------------------
def upload_key(sha256: str) -> str:
    """Where the uploaded bytes with this sha256 (hex) are kept."""
    return f"uploads/{sha256}"


def import_record_key(upload_key: str, source: str, name: str | None) -> str:
    """Where what importing an upload as ``source`` under ``name`` gave is recorded (model id, report)."""
    upload_digest = upload_key.rsplit("/", 1)[-1]
    return f"imports/{upload_digest}-{source}-{digest(name)[:16]}.json"


def model_prefix(model_id: str) -> str:
    """Everything of one model is under this prefix (deleting the model deletes it)."""
    return f"models/{model_id}"


def meta_key(model_id: str) -> str:
    return f"{model_prefix(model_id)}/meta.json"


def record_key(model_id: str) -> str:
    """The model's own JSON (:func:`service.model.model_record`)."""
    return f"{model_prefix(model_id)}/model.json"


def brep_key(model_id: str) -> str:
    """Where a model stored before documents kept its one B-rep (read, never written)."""
    return f"{model_prefix(model_id)}/model.brep"


def brep_part_key(model_id: str, sha256: str) -> str:
    """Where a B-rep part's BREP text is kept, by its sha256 (hex): a part's key holds nothing from a file."""
    return f"{model_prefix(model_id)}/breps/{sha256}.brep"


def tree_key(model_id: str) -> str:
    """The document's tree as ``GET /v1/models/{id}`` shows it (:func:`tree_view`); no geometry in it."""
    return f"{model_prefix(model_id)}/tree.json"


def digest_of(data: bytes) -> str:
    """sha256 hex digest of bytes (a B-rep part's text, as the record names it)."""
    return hashlib.sha256(data).hexdigest()


def geometry_key(model_id: str) -> str:
    """An imported model's kernel JSON (made once by the ``model_geometry`` task)."""
    return f"{model_prefix(model_id)}/geometry.json"


def export_key(
    model_id: str, fmt: str, normalized: Mapping[str, Any], extension: str, node: str | None = None
) -> str:
    """Where the export of a model in ``fmt`` with these (normalized) options is cached; ``extension`` is fmt's.

    ``node``: the export of that node's subtree alone (:meth:`service.model.Model.subtree`), cached apart.
    """
    keyed = dict(normalized) if node is None else {**normalized, "node": node}
    return f"{model_prefix(model_id)}/exports/{fmt}-{digest(keyed)[:32]}{extension}"


def mesh_key(model_id: str, tolerance: float, angular_tolerance: float, relative: bool) -> str:
    """Where a model's mesh JSON with these options is cached."""
    return (
        f"{model_prefix(model_id)}/meshes/"
        f"{digest({'tolerance': tolerance, 'angular': angular_tolerance, 'relative': relative})[:32]}.json"
    )


def job_file_key(job_id: str, extension: str) -> str:
    """Where a conversion job keeps its own copy of its file (see :func:`service.tasks.functions.convert`)."""
    return f"jobs/{job_id}/result{extension}"


# -- models ------------------------------------------------------------------
def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def model_kind(model: Model) -> str:
    """What the document's parts hold: ``"geometry"`` (kernel NURBS only), ``"brep"`` (an imported B-rep
    part among them), ``"body"`` (a kernel B-rep body among them, no imported B-rep: meshed and written
    through OpenCascade, like a B-rep), ``"mesh"`` (imported triangles only) or ``"mixed"`` (kernel and
    mesh parts)."""
    kinds = {part.kind for part in model.parts}
    if "brep" in kinds:
        return "brep"
    if "body" in kinds:
        return "body"
    if len(kinds) == 1:
        return kinds.pop()
    return "mixed"


def save_model(
    storage: Storage, model: Model, report: Mapping[str, Any] | None = None, source: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """Store ``model`` under its digest; returns its metadata. Idempotent (same model, same id).

    The record is the document's JSON with each B-rep part's BREP text by its sha256
    (:func:`service.model.model_record`); each text goes to :func:`brep_part_key`.
    """
    model_id = model_digest(model)
    if storage.exists(meta_key(model_id)):
        return dict(get_json(storage, meta_key(model_id)))
    body = model_record(model)
    for part in model.parts:
        if part.brep is not None:
            storage.put_bytes(brep_part_key(model_id, digest_of(part.brep)), bytes(part.brep))
    put_json(storage, record_key(model_id), body)
    put_json(storage, tree_key(model_id), tree_view(model, report))
    instances = list(model.instances())
    meta = {
        "id": model_id,
        "name": model.name,
        "kind": model_kind(model),
        "faces": sum(len(instance.part.faces) if instance.part.body is None else instance.part.body.n_faces
                     for instance in instances),
        "curves": sum(len(instance.part.curves) for instance in instances),
        "color": body["parts"][0]["color"] if model.is_single else None,
        "parts": len(model.parts),
        "nodes": len(model.nodes),
        "instances": len(instances),
        "single": model.is_single,
        "unit": model.unit,
        "created_at": _now(),
        "source": dict(source or {}),
        "report": dict(report or {}),
    }
    triangles = [int(np.asarray(i.part.mesh.triangles).shape[0]) for i in instances if i.part.mesh is not None]
    if triangles:
        meta["triangles"] = sum(triangles)
    put_json(storage, meta_key(model_id), meta)
    return meta


def tree_view(model: Model, report: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The document's tree without its geometry: ``root``, ``nodes`` and ``parts`` (the REST form).

    Each node: ``id``, ``name``, ``transform`` (its local placement, 16 numbers row-major), ``color``
    (an instance colour, else null), ``layer``, ``product`` (an assembly's product name, else null) and
    ``children`` (node ids) or ``part`` (a part id). Each part: ``id``, ``name``, ``kind``, ``color``,
    ``layers``, ``instances`` (how many nodes place it) and ``report``, its own report taken from the
    document's (``report["parts"]``, :func:`service.document_reports.parts_report`), null when absent.
    """
    own = {entry.get("id"): entry for entry in (report or {}).get("parts") or () if isinstance(entry, Mapping)}
    counts = dict.fromkeys((part.id for part in model.parts), 0)
    for node in model.nodes:
        if node.part is not None:
            counts[node.part] += 1
    nodes = []
    for node in model.nodes:
        entry: dict[str, Any] = {
            "id": node.id, "name": node.name, "transform": [float(x) for x in node.transform.ravel()],
            "color": None if node.color is None else [float(c) for c in node.color], "layer": node.layer,
            "product": node.product,
        }
        if node.part is not None:
            entry["part"] = node.part
        else:
            entry["children"] = list(node.children)
        nodes.append(entry)
    parts = []
    for part in model.parts:
        found = own.get(part.id)
        part_report = None if found is None else {
            k: v for k, v in found.items() if k not in ("id", "name", "kind", "instances")}
        parts.append({"id": part.id, "name": part.name, "kind": part.kind,
                      "color": None if part.color is None else [float(c) for c in part.color],
                      "layers": list(part.layers), "instances": counts[part.id], "report": part_report})
    return {"root": model.root, "nodes": nodes, "parts": parts}


def load_tree(storage: Storage, model_id: str) -> dict[str, Any] | None:
    """The stored tree (:func:`tree_view`); None for a model stored before trees were (its GET has none)."""
    try:
        return dict(get_json(storage, tree_key(model_id)))
    except NotFound:
        return None


def model_exists(storage: Storage, model_id: str) -> bool:
    return storage.exists(meta_key(model_id))


def load_meta(storage: Storage, model_id: str) -> dict[str, Any]:
    """A stored model's metadata; :class:`ModelNotFound` when there is none."""
    try:
        return dict(get_json(storage, meta_key(model_id)))
    except NotFound:
        raise ModelNotFound(model_id) from None


def load_record(storage: Storage, model_id: str) -> dict[str, Any]:
    """A stored model's record (the document JSON, B-rep parts by the sha256 of their text); no BREP is read."""
    try:
        return dict(get_json(storage, record_key(model_id)))
    except NotFound:
        raise ModelNotFound(model_id) from None


def load_model(storage: Storage, model_id: str) -> Model:
    """The stored model (raises :class:`ModelNotFound`, also when it is deleted while being read).

    Records stored before documents (a flat ``{"type": "model"}`` with its B-rep at
    :func:`brep_key`) read as one-part documents.
    """
    meta = load_meta(storage, model_id)
    body = load_record(storage, model_id)
    try:
        if body.get("type") == "document":
            wanted = [p["brep"] for p in body.get("parts", ()) if isinstance(p, dict) and p.get("brep")]
            breps = {sha: storage.get_bytes(brep_part_key(model_id, sha)) for sha in dict.fromkeys(wanted)}
            return model_from_record(body, breps)
        brep = storage.get_bytes(brep_key(model_id)) if meta["kind"] == "brep" else None
    except NotFound:
        raise ModelNotFound(model_id) from None
    if brep is None:
        return model_from_json(body)
    return Model.single(
        body["name"],
        color=parse_color(body.get("color")),
        face_colors=tuple(parse_color(c) for c in body.get("face_colors", ())),
        brep=brep,
    )


def delete_model(storage: Storage, model_id: str) -> int:
    """Remove a model and everything made from it (exports, meshes); returns how many objects went."""
    return storage.delete_prefix(model_prefix(model_id))
