"""The task functions the workers run: import, export, convert, verify, mesh, model geometry.

Every task is a plain function ``task(storage, progress, **params) -> dict``:
inputs are storage keys and JSON-able options, outputs are storage keys and
a JSON-able report, and ``progress(fraction, stage)`` reports how far it got.
The embedded pool (:mod:`service.execution.embedded`) calls them in its worker
processes; the Celery workers (:mod:`service.execution.celery`) call the same
functions with their own storage and a progress callback that updates the
job's record. :mod:`service.tasks` registers them by name.

Where models, exports and meshes live in storage is :mod:`service.repository`'s;
reading and writing files is :mod:`service.exchange`'s. Importing this module
loads no OpenCascade (the cross-check imports it when it runs).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from service import repository
from service.exchange import FORMATS, ExportOptions, export_model, import_model, mesh_model, normalize_options
from service.exchange.kernel_json import model_to_json
from service.mesh import mesh_json
from service.repository import ModelNotFound, UploadMissing, load_model, mesh_key, save_model
from service.storage import NotFound, Storage, get_json, put_json

#: ``progress(fraction, stage)``: how far a task got (0 to 1) and what it is doing.
Progress = Callable[[float, str], None]
#: ``task(storage, progress, **params) -> dict``.
Task = Callable[..., dict[str, Any]]


def job_result_key(job_id: str, target: str) -> str:
    """The ``result_key`` of a conversion job to ``target``: where the job keeps its own copy of its file."""
    return repository.job_file_key(job_id, FORMATS[target].extensions[0])


def import_upload(
    storage: Storage, progress: Progress, upload_key: str, source: str, name: str | None = None
) -> dict[str, Any]:
    """Import an uploaded file as a model (reused when the same bytes were imported as the same format)."""
    record_key = repository.import_record_key(upload_key, source, name)
    if storage.exists(record_key):
        record = get_json(storage, record_key)
        if repository.model_exists(storage, record["model_id"]):
            progress(0.5, "imported (cached)")
            return {**record, "cached": True}
    progress(0.05, "reading")
    try:
        data = storage.get_bytes(upload_key)
    except NotFound:
        raise UploadMissing(upload_key) from None
    progress(0.1, f"importing {source}")
    result = import_model(data, source, name)
    progress(0.45, "storing model")
    meta = save_model(storage, result.model, result.report, {"upload": upload_key, "format": source})
    record = {"model_id": meta["id"], "report": dict(result.report)}
    put_json(storage, record_key, record)
    progress(0.5, "imported")
    return {**record, "cached": False}


def export(
    storage: Storage,
    progress: Progress,
    model_id: str,
    format: str,
    options: Mapping[str, Any] | None = None,
    max_triangles: int | None = None,
    node: str | None = None,
) -> dict[str, Any]:
    """Export a stored model; the file lands at :func:`service.repository.export_key` (served from there next time).

    ``node``: export that node's subtree alone (:meth:`service.model.Model.subtree`: placed where it
    sits in the whole document), cached under its own key.

    ``max_triangles`` is the triangle budget of a mesh format (``Settings.max_triangles`` of the node
    that asked; :mod:`service.budget`). It is not part of the cache key: it decides whether the export
    may be made, never what it contains.
    """
    normalized = normalize_options(format, options or {})
    key = repository.export_key(model_id, format, normalized, FORMATS[format].extensions[0], node)
    sidecar = key + ".json"
    if storage.exists(key) and storage.exists(sidecar):
        progress(1.0, "exported (cached)")
        return {**get_json(storage, sidecar), "cached": True}
    progress(0.55, "loading model")
    model = load_model(storage, model_id)
    if node is not None:
        model = model.subtree(node)
    progress(0.6, f"exporting {format}")
    result = export_model(model, format, ExportOptions(**normalized), max_triangles)
    storage.put_bytes(key, result.data)
    info = {
        "key": key,
        "format": result.format,
        "media_type": result.media_type,
        "extension": result.extension,
        "size": len(result.data),
        "options": normalized,
        "report": dict(result.report),
    }
    put_json(storage, sidecar, info)
    progress(1.0, "exported")
    return {**info, "cached": False}


def convert(
    storage: Storage,
    progress: Progress,
    upload_key: str,
    source: str,
    target: str,
    options: Mapping[str, Any] | None = None,
    name: str | None = None,
    result_key: str | None = None,
    max_triangles: int | None = None,
) -> dict[str, Any]:
    """Import an upload and export it as ``target``: ``{model_id, export: {...}, report}``.

    ``max_triangles`` is the triangle budget of a mesh target (see :func:`export`): the job's
    submitter sets it from its settings, and the export checks it before meshing.

    Models and exports are content-addressed and shared: two users converting the same file share
    one model, and ``DELETE /v1/models/{id}`` removes it for both. So a job keeps its own copy of its
    result at ``result_key`` (:func:`job_result_key`; a hard link on local storage, a server-side
    copy on S3), and ``export.key`` names that copy: the file stays downloadable until the job itself
    goes, whatever happens to the model. A model deleted between the export and the copy is imported
    and exported again once.
    """
    normalize_options(target, options or {})  # refuse bad options before the (slow) import
    for attempt in (1, 2):
        imported = import_upload(storage, progress, upload_key, source, name)
        exported = export(storage, progress, imported["model_id"], target, options, max_triangles)
        if result_key is None:
            break
        try:
            storage.copy(exported["key"], result_key)
        except NotFound:
            if attempt == 2:
                raise ModelNotFound(imported["model_id"]) from None
            continue
        exported = {**exported, "key": result_key}
        break
    return {
        "model_id": imported["model_id"],
        "export": exported,
        "report": {"import": imported["report"], "export": exported["report"]},
    }


def verify(storage: Storage, progress: Progress, geometry: Mapping[str, Any], samples: int) -> dict[str, Any]:
    """The OpenCascade cross-check report of kernel geometry (``service.verify.verify``)."""
    from service.verify import verify as cross_check

    progress(0.1, "verifying")
    report = cross_check(dict(geometry), samples)
    progress(1.0, "verified")
    return dict(report)


def mesh(
    storage: Storage,
    progress: Progress,
    model_id: str,
    tolerance: float,
    angular_tolerance: float = 0.5,
    relative: bool = False,
    max_triangles: int | None = None,
) -> dict[str, Any]:
    """Triangulate a stored model (B-reps with OpenCascade's BRepMesh) into mesh JSON at :func:`mesh_key`.

    ``max_triangles`` is the triangle budget (:mod:`service.budget`), checked before the mesh is built.
    """
    key = mesh_key(model_id, tolerance, angular_tolerance, relative)
    if storage.exists(key):
        return {"key": key, "cached": True}
    model = load_model(storage, model_id)
    progress(0.2, "meshing")
    # mesh_model meshes imported B-reps in the sandbox, like every OpenCascade step on imported data.
    data, _ = mesh_model(
        model,
        ExportOptions(tolerance=tolerance, angular_tolerance=angular_tolerance, relative=relative),
        max_triangles,
    )
    count = int(np.asarray(data.triangles).shape[0])
    put_json(
        storage,
        key,
        mesh_json(data.vertices, data.triangles, data.normals, None, data.face_index, data.deviation, data.tolerance),
    )
    progress(1.0, "meshed")
    return {"key": key, "triangles": count, "cached": False}


def model_geometry(storage: Storage, progress: Progress, model_id: str) -> dict[str, Any]:
    """The kernel JSON of an imported model (a B-rep becomes one NURBS face per face); stored next to it."""
    key = repository.geometry_key(model_id)
    if not storage.exists(key):
        put_json(storage, key, model_to_json(load_model(storage, model_id)))
    return {"key": key}
