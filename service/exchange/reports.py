"""The exchange report: its keys (see :mod:`service.exchange`), the facts of a built part and of a document."""

from __future__ import annotations

import copy
import hashlib
from collections.abc import Mapping
from typing import Any

import numpy as np
from OCP.TopAbs import TopAbs_FACE, TopAbs_REVERSED

from service.document_reports import document_report, parts_report, tree_counts
from service.model import Model, Part
from service.occ.bridge import BuiltShape, count, shape_from_part
from service.occ.properties import bounding_box, faces_in_solids, shape_report, volume_properties
from service.occ.sandbox import Pending

#: Keys every report has (values null unless the format fills them); see the package docstring.
REPORT_KEYS = (
    "format", "name", "valid", "watertight", "volume", "area", "bbox", "centroid", "faces", "solids", "shells",
    "edges", "curves", "triangles", "vertices", "tolerance", "deviation", "mesher", "angular_tolerance", "unit",
    "schema", "iges_mode", "exact_volume", "exact_area", "fallback_faces", "bytes", "warnings", "nodes",
    "instances", "parts",
)


def empty_report(fmt: str, name: str) -> dict[str, Any]:
    """A report with every key, null values."""
    report: dict[str, Any] = dict.fromkeys(REPORT_KEYS)
    report.update(format=fmt, name=name, warnings=[])
    return report


#: :func:`shape_report` of the parts of the last file read in this process, by the SHA-256 of their BRep bytes;
#: or, while they are measured beside this process, a part's id and the measurement to wait for.
_BREP_REPORTS: dict[bytes, dict[str, Any] | tuple[str, Pending[dict[str, dict[str, Any]]]]] = {}


def remember_brep_reports(reports: Mapping[bytes, Mapping[str, Any]]) -> None:
    """Keep the :func:`shape_report` an import made of each part's ``brep`` (its BRep bytes) for the export.

    A job reads, meshes and writes in one sandbox child (:mod:`service.tasks`), so the export of the document
    just read finds each part's validity, volume and area here instead of checking and integrating the same
    B-rep again (9 s of BRepCheck and 8 s of adaptive integration on the 1,206-face plate). Same bytes, same
    shape, same report. Only the last import's parts are kept (one file per child; the reports are the size
    of the import's own report).
    """
    _BREP_REPORTS.clear()
    for brep, report in reports.items():
        _BREP_REPORTS[hashlib.sha256(brep).digest()] = copy.deepcopy(dict(report))


def remember_pending_brep_reports(parts: Mapping[bytes, str], pending: Pending[dict[str, dict[str, Any]]]) -> None:
    """As :func:`remember_brep_reports`, for reports still being made: ``pending`` gives them by part id,
    ``parts`` maps each part's BRep bytes to its id. The export waits for them when it first needs one."""
    _BREP_REPORTS.clear()
    for brep, part_id in parts.items():
        _BREP_REPORTS[hashlib.sha256(brep).digest()] = (part_id, pending)


def _remembered_brep_report(brep: bytes) -> dict[str, Any] | None:
    report = _BREP_REPORTS.get(hashlib.sha256(brep).digest())
    if isinstance(report, tuple):
        part_id, pending = report
        report = pending.result()[part_id]
    return None if report is None else copy.deepcopy(report)


def part_report(part: Part, built: BuiltShape) -> dict[str, Any]:
    """:func:`shape_report` of one built part; kernel faces are integrated by the kernel.

    The kernel's Gauss quadrature on the exact NURBS (:meth:`BSplineSurface.mass_properties`)
    converges to 1e-13 and is several times faster than OpenCascade's adaptive integration,
    which is moreover 1e-6 off on rational patches (see ``tests/test_bridge.py``). It gives the
    volume when every face lies in one of the solids the sewing formed (the usual case: a
    closed part); a part mixing solids with open faces, and imported B-reps (trimmed faces),
    are integrated by OpenCascade.
    """
    if part.body is not None:
        return shape_report(built.shape, body_properties(part.body))
    if part.brep is not None:
        remembered = _remembered_brep_report(part.brep)
        return remembered if remembered is not None else shape_report(built.shape)
    if not part.faces:
        return shape_report(built.shape)
    faces = reoriented_faces(part, built)
    properties = [face.mass_properties() for face in faces]
    area = sum(p["area"] for p in properties)
    area_moment = np.sum([p["area_moment"] for p in properties], axis=0)
    surface = (area, (area_moment / area).tolist()) if area > 0 else None
    in_solids = faces_in_solids(built.shape)
    if built.solids == 0:
        volume = None
    elif in_solids == len(faces) == count(built.shape, TopAbs_FACE):
        total = sum(p["signed_volume"] for p in properties)
        moment = np.sum([p["volume_moment"] for p in properties], axis=0)
        volume = (total, (moment / total).tolist()) if total != 0 else None
    else:
        volume = volume_properties(built.shape)
    return shape_report(built.shape, (volume, surface))


def body_properties(body: Any) -> tuple[tuple[float, list[float]] | None, tuple[float, list[float]]]:
    """``(volume, area)`` of a kernel body as :func:`shape_report` takes them, by the kernel's quadrature.

    :meth:`geometry.brep.BRepBody.mass_properties` integrates over the trimmed faces (converged to
    ``TRIMMED_QUADRATURE_RTOL``); the volume is that of the body's solids (None when it has none), the
    centroid the volume's, or the area's (from the faces' area moments) when there is no solid.
    """
    properties = body.mass_properties()
    if len(body.solids):
        volume = (float(properties.volume), np.asarray(properties.centroid, dtype=float).tolist())
        return volume, (float(properties.area), volume[1])
    from geometry.brep_properties import integrate_faces

    values = integrate_faces(body.faces)[0]
    area = float(values[:, 0].sum())
    centroid = (values[:, 2:5].sum(axis=0) / area).tolist() if area > 0 else [0.0, 0.0, 0.0]
    return None, (area, centroid)


def model_report(model: Model, built: BuiltShape, parts: Mapping[str, BuiltShape] | None = None) -> dict[str, Any]:
    """The B-rep facts of a built document: :func:`part_report` of a one-part document where it is, else
    :func:`document_report` over its parts (``parts``: the built parts by id, built here when absent).

    ``built`` is the document's placed shape (:func:`service.occ.bridge.shape_from_model`). The
    report's ``parts`` holds each part's own (:func:`parts_report`), ``nodes`` and ``instances``
    count the tree (:func:`tree_counts`).
    """
    if model.is_single:
        only = part_report(model.parts[0], built)
        return {**only, "parts": parts_report(model, {model.parts[0].id: only}), **tree_counts(model)}
    shapes = dict(parts or {})
    reports = {}
    for part in model.parts:
        if part.id not in shapes:
            shapes[part.id] = shape_from_part(part)
        reports[part.id] = part_report(part, shapes[part.id])
    return {**document_report(model, reports, bounding_box(built.shape)), "parts": parts_report(model, reports),
            **tree_counts(model)}


def reoriented_faces(part: Part, built: BuiltShape) -> list[Any]:
    """Kernel faces turned so ``S_u x S_v`` points out of the solid they form (as the sewn B-rep says)."""
    faces = []
    for surface, face in zip(part.faces, built.faces):
        faces.append(surface.reverse("u") if face.Orientation() == TopAbs_REVERSED else surface)
    return faces
