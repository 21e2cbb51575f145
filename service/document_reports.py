"""The report of a document from the reports of its parts, instance transforms applied (no OpenCascade).

Shared by the exchange reports (each part measured by OpenCascade or the kernel in a worker,
:mod:`service.exchange.reports`) and the API's report of a posted kernel document (each part by
the kernel alone, :func:`service.reports.kernel_report`): a part is measured once, however often
it is placed, and the document's facts follow from the placements.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from service.model import Model, scale_of, transform_points


def placed_box(model: Model, part_boxes: Mapping[str, Mapping[str, Any] | None]) -> dict[str, list[float]] | None:
    """The box around every instance's part box placed: the 8 corners of each part's box transformed.

    Exact when each instance's rotation maps the axes onto axes (the usual placements); for any
    other rotation it encloses the placed geometry but may be looser than the geometry's own box.
    """
    corners = []
    for instance in model.instances():
        box = part_boxes.get(instance.part.id)
        if box is None:
            continue
        low, high = np.asarray(box["min"], dtype=np.float64), np.asarray(box["max"], dtype=np.float64)
        cube = np.array([[(low, high)[(k >> axis) & 1][axis] for axis in range(3)] for k in range(8)])
        corners.append(transform_points(instance.transform, cube))
    if not corners:
        return None
    stacked = np.vstack(corners)
    return {"min": stacked.min(axis=0).tolist(), "max": stacked.max(axis=0).tolist()}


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


def tree_counts(model: Model) -> dict[str, int]:
    """``nodes`` and ``instances`` (placed parts) of the document, for its report."""
    return {"nodes": len(model.nodes), "instances": sum(1 for _ in model.instances())}


def parts_report(model: Model, part_reports: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The report's ``parts``: per part its ``id``, ``name``, ``kind``, ``instances`` and its own report."""
    counts = dict.fromkeys((part.id for part in model.parts), 0)
    for instance in model.instances():
        counts[instance.part.id] += 1
    return [{"id": part.id, "name": part.name, "kind": part.kind, "instances": counts[part.id],
             **part_reports[part.id]} for part in model.parts if part.id in part_reports]
