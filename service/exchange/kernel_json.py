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


def model_to_json(model: Model, warnings: list[str] | None = None) -> dict[str, Any]:
    """The document's JSON (see :mod:`service.model`), each imported B-rep part as a kernel body (trimmed).

    See :func:`document_json`; its warnings (faces that could not be converted) are added to ``warnings``
    when given.
    """
    document, found = document_json(model)
    if warnings is not None:
        warnings.extend(found)
    return document


def document_json(model: Model) -> tuple[dict[str, Any], list[str]]:
    """The document's JSON and the warnings of converting its imported B-rep parts.

    An imported B-rep part becomes a ``body`` part (:class:`geometry.brep.BRepBody`: every face as NURBS
    with its trims, edges shared, shells and solids; :func:`service.occ.brep_bridge.body_from_shape`),
    faces in ``TopExp`` order (the order of its ``face_colors``), so JSON -> STEP gives the same part.
    When a face cannot be converted to a trimmed kernel face, the part keeps the untrimmed form instead:
    one NURBS patch per B-rep face over the face's parameter box, free edges as curves
    (:func:`service.occ.bridge.brep_geometry_with_warnings`); a face whose surface cannot be converted at
    all is left out (with its face colour, so the others keep theirs). Warnings name the faces: one bad
    face never fails the file, and the stored part keeps its exact B-rep. All B-rep parts are converted
    in one sandboxed child.
    """
    out = model_record(model, "omit")
    warnings: list[str] = []
    breps = [(i, part.brep) for i, part in enumerate(model.parts) if part.brep is not None]
    if breps:
        from service.occ.sandbox import isolated

        converted = isolated(_brep_parts_geometry, [brep for _, brep in breps], what="the NURBS conversion")
        for (i, _), (geometry, failures, dropped) in zip(breps, converted):
            record = out["parts"][i]
            where = "" if model.is_single else f"part {record['id']} ({record['name']}): "
            if "body" in geometry:
                record.update(geometry)
                continue
            faces = geometry["faces"]
            kept = [k for k, face in enumerate(faces) if face is not None]
            colors = record.get("face_colors") or []
            if colors and len(kept) < len(faces):
                padded = [*colors, *[None] * (len(faces) - len(colors))]
                record["face_colors"] = [padded[k] for k in kept] if any(padded[k] for k in kept) else []
            record.update(faces=[faces[k] for k in kept], curves=geometry["curves"])
            if failures:
                warnings.append(f"{where}{len(failures)} face(s) could not be converted to trimmed kernel faces, "
                                f"so the part is written as untrimmed NURBS patches: {'; '.join(failures[:5])}")
            warnings.extend(where + text for text in dropped)
    return out, warnings


def _brep_parts_geometry(breps: list[bytes]) -> list[tuple[dict[str, Any], list[str], list[str]]]:
    """In the sandbox: each BREP text as ``{"body": ...}``, or untrimmed as ``{"faces", "curves"}`` (a face
    that does not convert at all is None), the faces that failed the trimmed conversion, and those left out."""
    from service.occ.brep_bridge import body_from_shape
    from service.occ.bridge import brep_from_bytes, brep_geometry_with_warnings

    out: list[tuple[dict[str, Any], list[str], list[str]]] = []
    for brep in breps:
        conversion = body_from_shape(brep_from_bytes(brep))
        if not conversion.failures and conversion.body.n_faces:
            out.append(({"faces": [], "curves": [], "body": conversion.body.to_dict()}, [], []))
            continue
        faces, curves, dropped = brep_geometry_with_warnings(brep)
        failures = [f"face {f.face}: {f.reason}" for f in conversion.failures]  # none for a part of edges only
        out.append(({"faces": faces, "curves": curves}, failures, dropped))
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

    warnings: list[str] = []
    try:
        document, found = document_json(model)
        warnings.extend(found)
    except ModelError as exc:
        raise ExchangeError(exc.message, "model") from None
    except SandboxError as exc:
        raise ExchangeError(f"the imported B-rep could not be converted to NURBS: {exc.message}", "model") from None
    data = json.dumps(document, separators=(",", ":"), allow_nan=False).encode("utf-8")
    per_part = {p["id"]: (len(p["body"]["faces"]) if p.get("body") else len(p["faces"]), len(p["curves"]))
                for p in document["parts"]}
    placed = [per_part[instance.part.id] for instance in model.instances()]
    return Written(data, {"faces": sum(f for f, _ in placed), "curves": sum(c for _, c in placed), "unit": "mm"},
                   warnings=tuple(warnings))


HANDLERS = {"json": Handler("model", read=read_file, write=write_file)}
