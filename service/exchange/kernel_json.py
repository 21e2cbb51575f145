"""The ``json`` format: a document as the kernel's NURBS JSON, imported B-reps converted to NURBS faces.

Reading gives the model of :func:`service.model.model_from_json` (a document,
or a flat model, curve or surface as a one-part document) and a report of the
B-rep its parts sew into, placed (OpenCascade); writing gives
:func:`model_to_json`.

:func:`model_to_json` is :func:`service.model.model_record` plus, for each
imported B-rep part, its kernel body (trimmed NURBS faces sharing edges,
:func:`service.occ.brep_bridge.body_from_shape`; see :func:`document_json`
for a face that cannot be converted). That conversion runs
OpenCascade on imported geometry, so it runs in the sandbox
(:mod:`service.occ.sandbox`), and OpenCascade is imported only then: a kernel
document's JSON needs none.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

import numpy as np

from service.errors import ExchangeError
from service.mesh import MeshData, mesh_summary
from service.model import Model, ModelError, model_from_json, model_record

from .registry import Handler, Written

if TYPE_CHECKING:
    from .formats import ExportOptions


def model_to_json(model: Model) -> dict[str, Any]:
    """The document's JSON (see :mod:`service.model`), each imported B-rep part as a kernel body (trimmed).

    See :func:`document_json`, which also says which faces could not be converted.
    """
    return document_json(model)[0]


def document_json(model: Model) -> tuple[dict[str, Any], list[str]]:
    """The document's JSON and the warnings of converting its imported B-rep parts.

    An imported B-rep part becomes a ``body`` part (:class:`geometry.brep.BRepBody`: every face as NURBS
    with its trims, edges shared, shells and solids; :func:`service.occ.brep_bridge.body_from_shape`),
    faces in ``TopExp`` order (the order of its ``face_colors``), so JSON -> STEP gives the same part.
    When a face cannot be converted, the part keeps the untrimmed form instead (one NURBS patch per B-rep
    face over the face's parameter box, free edges as curves: :func:`service.occ.bridge.brep_geometry`)
    and a warning names the faces: one bad face never fails the file. All B-rep parts are converted in
    one sandboxed child.
    """
    out = model_record(model, "omit")
    warnings: list[str] = []
    breps = [(i, part.brep) for i, part in enumerate(model.parts) if part.brep is not None]
    if breps:
        from service.occ.sandbox import isolated

        converted = isolated(_brep_parts_geometry, [brep for _, brep in breps], what="the NURBS conversion")
        for (i, _), (geometry, failures) in zip(breps, converted):
            out["parts"][i].update(geometry)
            if failures:
                part = model.parts[i]
                where = "" if model.is_single else f"part {part.id}: "
                warnings.append(f"{where}{len(failures)} face(s) could not be converted to trimmed kernel faces, "
                                f"so the part is written as untrimmed NURBS patches: {'; '.join(failures[:5])}")
    return out, warnings


def _brep_parts_geometry(breps: list[bytes]) -> list[tuple[dict[str, Any], list[str]]]:
    """In the sandbox: each BREP text as ``{"body": ...}`` (or ``{"faces", "curves"}`` untrimmed) and the
    faces that failed the conversion."""
    from service.occ.brep_bridge import body_from_shape
    from service.occ.bridge import brep_from_bytes, brep_geometry

    out: list[tuple[dict[str, Any], list[str]]] = []
    for brep in breps:
        conversion = body_from_shape(brep_from_bytes(brep))
        if not conversion.failures and conversion.body.n_faces:
            out.append(({"faces": [], "curves": [], "body": conversion.body.to_dict()}, []))
            continue
        faces, curves = brep_geometry(brep)
        out.append(({"faces": faces, "curves": curves}, [f"face {f.face}: {f.reason}" for f in conversion.failures]))
    return out


def read_file(data: bytes, name: str | None = None) -> tuple[Model, dict[str, Any]]:
    """A model from kernel JSON (:func:`service.model.model_from_json`) and its report.

    Errors name the field inside the file: ``"file.parts[0].faces[2].knots_u[3]"``.
    """
    try:
        parsed = json.loads(data)
    except (UnicodeDecodeError, ValueError) as exc:
        raise ExchangeError(f"not valid JSON: {exc}", "file") from None
    except RecursionError:
        raise ExchangeError("not valid JSON: nested too deeply", "file") from None
    try:
        model = model_from_json(parsed)
    except ModelError as exc:
        raise ExchangeError(exc.message, "file" if exc.field is None else f"file.{exc.field}") from None
    if name is not None:
        model = model.renamed(name)
    return model, kernel_report(model)


def kernel_report(model: Model) -> dict[str, Any]:
    """Report of a kernel-JSON document: the sewn B-rep's facts (valid, volume, area, box, counts), placed."""
    from service.occ.bridge import BridgeError, shape_from_model

    from .exporting import PartMeshes, curve_count, place_meshes
    from .reports import empty_report, model_report

    report = empty_report("json", model.name)
    report.update(curves=curve_count(model), unit="mm")
    if all(part.mesh is not None for part in model.parts):
        meshes = {part.id: MeshData(np.asarray(part.mesh.vertices), np.asarray(part.mesh.triangles), None, None,
                                    None, None, "imported") for part in model.parts if part.mesh is not None}
        flat = place_meshes(model, PartMeshes(meshes, dict.fromkeys(meshes, 1), {}, float("nan")))
        report.update(mesh_summary(flat))
        return report
    try:
        report.update(model_report(model, shape_from_model(model)))
    except BridgeError as exc:
        raise ExchangeError(exc.message, "file") from None
    return report


def write_file(model: Model, options: ExportOptions) -> Written:
    """The document's JSON (:func:`model_to_json`), compact; the report counts its faces and curves (placed)."""
    from service.occ.sandbox import SandboxError

    try:
        document, warnings = document_json(model)
    except ModelError as exc:
        raise ExchangeError(exc.message, "model") from None
    except SandboxError as exc:
        raise ExchangeError(f"the imported B-rep could not be converted to NURBS: {exc.message}", "model") from None
    data = json.dumps(document, separators=(",", ":"), allow_nan=False).encode("utf-8")
    per_part = {p["id"]: (len(p["body"]["faces"]) if p.get("body") else len(p["faces"]), len(p["curves"]))
                for p in document["parts"]}
    placed = [per_part[instance.part.id] for instance in model.instances()]
    return Written(data, {"faces": sum(f for f, _ in placed), "curves": sum(c for _, c in placed), "unit": "mm",
                          "warnings": warnings})


HANDLERS = {"json": Handler("model", read=read_file, write=write_file)}
