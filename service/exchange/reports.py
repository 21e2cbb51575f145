"""The exchange report: its keys (see :mod:`service.exchange`), the facts of a built part and of a document."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from OCP.TopAbs import TopAbs_FACE, TopAbs_REVERSED

from service.model import Model, Part, scale_of, transform_points
from service.occ.bridge import BuiltShape, count, shape_from_part
from service.occ.properties import bounding_box, faces_in_solids, shape_report, volume_properties

#: Keys every report has (values null unless the format fills them); see the package docstring.
REPORT_KEYS = (
    "format", "name", "valid", "watertight", "volume", "area", "bbox", "centroid", "faces", "solids", "shells",
    "edges", "curves", "triangles", "vertices", "tolerance", "deviation", "mesher", "angular_tolerance", "unit",
    "schema", "iges_mode", "exact_volume", "exact_area", "fallback_faces", "bytes", "warnings",
)


def empty_report(fmt: str, name: str) -> dict[str, Any]:
    """A report with every key, null values."""
    report: dict[str, Any] = dict.fromkeys(REPORT_KEYS)
    report.update(format=fmt, name=name, warnings=[])
    return report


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
    if part.brep is not None or not part.faces:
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


def document_report(model: Model, part_reports: Mapping[str, Mapping[str, Any]],
                    placed_box: dict[str, list[float]] | None) -> dict[str, Any]:
    """The report of the whole document from its parts' (:func:`part_report`), instance transforms applied.

    Per instance of scale ``s``: its volume counts ``s^3`` times its part's,
    its area ``s^2`` times; the centroid is the volume-weighted mean of the
    placed part centroids (area-weighted when nothing is closed); counts are
    summed over instances; ``valid`` holds when every part is valid.
    ``placed_box`` is the box of every instance placed (the caller measures it
    on the placed shapes, which is tighter than placing each part's box).
    Instances of parts missing from ``part_reports`` are left out.
    """
    volume = area = 0.0
    volume_moment = np.zeros(3)
    area_moment = np.zeros(3)
    has_volume = has_area = False
    counts = dict.fromkeys(("solids", "shells", "faces", "edges"), 0)
    valid: bool | None = True
    for instance in model.instances():
        report = part_reports.get(instance.part.id)
        if report is None:  # a part without B-rep facts (an imported mesh, for a mesh's source)
            continue
        scale = scale_of(instance.transform)
        if report.get("valid") is None:
            valid = None if valid is not False else False
        elif not report["valid"]:
            valid = False
        for key in counts:
            counts[key] += int(report.get(key) or 0)
        if report.get("volume") is not None and report.get("centroid") is not None:
            v = float(report["volume"]) * scale**3
            volume += v
            volume_moment += v * transform_points(instance.transform, np.array([report["centroid"]]))[0]
            has_volume = True
        if report.get("area") is not None:
            a = float(report["area"]) * scale**2
            area += a
            # A part's centroid is its area's when it has no volume: used only when no part has one.
            if report.get("centroid") is not None:
                area_moment += a * transform_points(instance.transform, np.array([report["centroid"]]))[0]
            has_area = True
    centroid = None
    if has_volume and volume != 0.0:
        centroid = (volume_moment / volume).tolist()
    elif has_area and area > 0.0:
        centroid = (area_moment / area).tolist()
    return {"valid": valid, "volume": volume if has_volume else None, "area": area if has_area else None,
            "centroid": centroid, "bbox": placed_box, **counts}


def model_report(model: Model, built: BuiltShape, parts: Mapping[str, BuiltShape] | None = None) -> dict[str, Any]:
    """The B-rep facts of a built document: :func:`part_report` of a one-part document where it is, else
    :func:`document_report` over its parts (``parts``: the built parts by id, built here when absent).

    ``built`` is the document's placed shape (:func:`service.occ.bridge.shape_from_model`).
    """
    if model.is_single:
        return part_report(model.parts[0], built)
    shapes = dict(parts or {})
    reports = {}
    for part in model.parts:
        if part.id not in shapes:
            shapes[part.id] = shape_from_part(part)
        reports[part.id] = part_report(part, shapes[part.id])
    return document_report(model, reports, bounding_box(built.shape))


def reoriented_faces(part: Part, built: BuiltShape) -> list[Any]:
    """Kernel faces turned so ``S_u x S_v`` points out of the solid they form (as the sewn B-rep says)."""
    faces = []
    for surface, face in zip(part.faces, built.faces):
        faces.append(surface.reverse("u") if face.Orientation() == TopAbs_REVERSED else surface)
    return faces
