"""The task functions the workers run: import, export, convert, verify, mesh, model geometry.

Every task is a plain function ``task(storage, progress, **params) -> dict``:
inputs are storage keys and JSON-able options, outputs are storage keys and
a JSON-able report, and ``progress(fraction, stage, phase)`` reports how far it got
(:mod:`service.progress`).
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
from service.errors import ExchangeError
from service.exchange import (
    FORMATS,
    ExportOptions,
    ExportResult,
    ImportResult,
    bundled,
    export_model,
    import_model,
    import_model_deferred,
    mesh_model,
    normalize_options,
)
from service.exchange.kernel_json import model_to_json
from service.exchange.limits import read_time_limit
from service.mesh import mesh_json
from service.progress import PHASE_MESH, PHASE_READ, PHASE_VERIFY, PHASE_WRITE, Progress
from service.repository import ModelNotFound, UploadMissing, load_model, mesh_key, save_model
from service.storage import NotFound, Storage, get_json, put_json

#: ``task(storage, progress, **params) -> dict``.
Task = Callable[..., dict[str, Any]]


def job_result_key(job_id: str, target: str) -> str:
    """The ``result_key`` of a conversion job to ``target``: where the job keeps its own copy of its file."""
    return repository.job_file_key(job_id, FORMATS[target].extensions[0])


def import_upload(
    storage: Storage, progress: Progress, upload_key: str, source: str, name: str | None = None
) -> dict[str, Any]:
    """Import an uploaded file as a model (reused when the same bytes were imported as the same format)."""
    cached = _cached_import(storage, upload_key, source, name)
    if cached is not None:
        progress(0.5, "imported (cached)", PHASE_READ)
        return {**cached, "cached": True}
    data = _upload_bytes(storage, progress, upload_key, source)
    result = import_model(data, source, name)
    progress(0.45, "storing model", PHASE_READ)
    record = _store_import(storage, upload_key, source, name, result)
    progress(0.5, "imported", PHASE_READ)
    return {**record, "cached": False}


def _cached_import(storage: Storage, upload_key: str, source: str, name: str | None) -> dict[str, Any] | None:
    """The import record of this upload as ``source`` (``{model_id, report}``) while its model exists, else None."""
    record_key = repository.import_record_key(upload_key, source, name)
    if storage.exists(record_key):
        record = get_json(storage, record_key)
        if repository.model_exists(storage, record["model_id"]):
            return dict(record)
    return None


def _upload_bytes(storage: Storage, progress: Progress, upload_key: str, source: str) -> bytes:
    progress(0.05, "reading", PHASE_READ)
    try:
        data = storage.get_bytes(upload_key)
    except NotFound:
        raise UploadMissing(upload_key) from None
    progress(0.1, f"importing {source}", PHASE_READ)
    return data


def _store_import(
    storage: Storage, upload_key: str, source: str, name: str | None, result: ImportResult
) -> dict[str, Any]:
    """Save an imported model and its import record; the record ``{model_id, report}``."""
    meta = save_model(storage, result.model, result.report, {"upload": upload_key, "format": source})
    record = {"model_id": meta["id"], "report": dict(result.report)}
    put_json(storage, repository.import_record_key(upload_key, source, name), record)
    return record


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
        progress(1.0, "exported (cached)", PHASE_WRITE)
        return {**get_json(storage, sidecar), "cached": True}
    progress(0.55, "loading model", PHASE_READ)
    model = load_model(storage, model_id)
    if node is not None:
        model = model.subtree(node)
    # A mesh format's export is mostly meshing; what it then writes is stored in the write phase.
    progress(0.6, f"exporting {format}", PHASE_MESH if FORMATS[format].mesh else PHASE_WRITE)
    result = export_model(model, format, ExportOptions(**normalized), max_triangles)
    progress(0.95, f"storing {format}", PHASE_WRITE)
    info = _store_export(storage, key, result, normalized)
    progress(1.0, "exported", PHASE_WRITE)
    return {**info, "cached": False}


def _store_export(storage: Storage, key: str, result: ExportResult, normalized: Mapping[str, Any]) -> dict[str, Any]:
    """Store an export at ``key`` with its sidecar (``key + ".json"``: what :func:`export` answers).

    What is stored is what is downloaded: an export with companions (an OBJ's materials) is stored bundled
    with them (:func:`service.exchange.bundled`)."""
    result = bundled(result)
    storage.put_bytes(key, result.data)
    info = {
        "key": key,
        "format": result.format,
        "media_type": result.media_type,
        "extension": result.extension,
        "size": len(result.data),
        "options": dict(normalized),
        "report": dict(result.report),
    }
    put_json(storage, key + ".json", info)
    return info


def read_mesh_write(
    data: bytes, source: str, name: str | None, target: str, options: ExportOptions, max_triangles: int | None = None
) -> tuple[ImportResult, ExportResult]:
    """Import ``data`` and export the model: what a conversion's one sandbox child runs (the job's, and
    ``knotwork convert``'s). Each step's own sandbox runs in place there (:func:`service.occ.sandbox.isolated`),
    the export reuses the import's B-rep report (:func:`service.exchange.reports.remember_brep_reports`), and
    the phases go to the caller through the sandbox's pipe (:func:`service.occ.sandbox.report`)."""
    from service.occ.sandbox import report

    model, imported = import_model_deferred(data, source, name)  # a large file measured beside the mesher
    report(0.45, f"exporting {target}", PHASE_MESH if FORMATS[target].mesh else PHASE_WRITE)
    exported = export_model(model, target, options, max_triangles)
    report(0.9, f"exported {target}", PHASE_WRITE)
    return imported(), exported


def convert_bytes(
    data: bytes, source: str, name: str | None, target: str, options: ExportOptions, max_triangles: int | None = None
) -> ExportResult:
    """:func:`read_mesh_write` for a caller that keeps only the export (``knotwork convert``): the model and its
    report are not pickled back from the sandbox child."""
    return read_mesh_write(data, source, name, target, options, max_triangles)[1]


def conversion_time_limit(size: int) -> float:
    """Seconds a conversion's one sandbox child may run on a file of ``size`` bytes: the reader's limit
    (:func:`service.exchange.limits.read_time_limit`) and the export's (the sandbox's default), as when
    each step had its own child."""
    from service.occ.sandbox import DEFAULT_TIME_LIMIT  # service.occ loads OpenCascade: never in the API process

    return read_time_limit(size) + DEFAULT_TIME_LIMIT


def _convert_in_one_sandbox(
    storage: Storage,
    progress: Progress,
    upload_key: str,
    source: str,
    target: str,
    normalized: Mapping[str, Any],
    name: str | None,
    max_triangles: int | None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Read, mesh and write an upload in one forked child (one fork and one hand-back of the model instead of a
    fork per step); the model, its import record and the export are stored as :func:`import_upload` and
    :func:`export` store them. Returns what those two return."""
    from service.exchange.exporting import prepare_for_fork
    from service.occ.sandbox import SandboxError, isolated

    data = _upload_bytes(storage, progress, upload_key, source)
    prepare_for_fork(target)  # what the export loads, loaded once in this process rather than in every child
    try:
        imported, exported = isolated(
            read_mesh_write, data, source, name, target, ExportOptions(**normalized), max_triangles,
            what=f"the {source.upper()} to {target.upper()} conversion",
            time_limit=conversion_time_limit(len(data)),
            progress=progress,
        )
    except SandboxError as exc:  # a crash, a timeout or the memory limit of the child: the file is at fault
        raise ExchangeError(exc.message, "file") from None
    progress(0.92, "storing model", PHASE_WRITE)
    record = _store_import(storage, upload_key, source, name, imported)
    progress(0.95, f"storing {target}", PHASE_WRITE)
    key = repository.export_key(record["model_id"], target, normalized, FORMATS[target].extensions[0])
    info = _store_export(storage, key, exported, normalized)
    progress(1.0, "exported", PHASE_WRITE)
    return {**record, "cached": False}, {**info, "cached": False}


#: The one source read in the calling process (validated data, never handed to OpenCascade's readers), so its
#: conversions keep a sandbox only where the export needs one (and the kernel's parallel kernels elsewhere).
KERNEL_JSON = "json"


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

    A file not imported before (any source but kernel JSON) is read, meshed and written in one sandbox
    child (:func:`_convert_in_one_sandbox`), with the same limits and failure mapping as the steps' own;
    a file imported before reuses its stored model and exports it (in a sandbox of its own if needed).
    """
    normalized = normalize_options(target, options or {})  # refuse bad options before the (slow) import
    for attempt in (1, 2):
        if source != KERNEL_JSON and _cached_import(storage, upload_key, source, name) is None:
            imported, exported = _convert_in_one_sandbox(
                storage, progress, upload_key, source, target, normalized, name, max_triangles
            )
        else:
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

    progress(0.1, "verifying", PHASE_VERIFY)
    report = cross_check(dict(geometry), samples)
    progress(1.0, "verified", PHASE_VERIFY)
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
    progress(0.2, "meshing", PHASE_MESH)
    # mesh_model meshes imported B-reps in the sandbox, like every OpenCascade step on imported data.
    data, _ = mesh_model(
        model,
        ExportOptions(tolerance=tolerance, angular_tolerance=angular_tolerance, relative=relative),
        max_triangles,
    )
    count = int(np.asarray(data.triangles).shape[0])
    progress(0.9, "storing the mesh", PHASE_WRITE)
    put_json(
        storage,
        key,
        mesh_json(data.vertices, data.triangles, data.normals, None, data.face_index, data.deviation, data.tolerance),
    )
    progress(1.0, "meshed", PHASE_WRITE)
    return {"key": key, "triangles": count, "cached": False}


def model_geometry(storage: Storage, progress: Progress, model_id: str) -> dict[str, Any]:
    """The kernel JSON of an imported model (a B-rep becomes one NURBS face per face); stored next to it."""
    key = repository.geometry_key(model_id)
    if not storage.exists(key):
        put_json(storage, key, model_to_json(load_model(storage, model_id)))
    return {"key": key}
