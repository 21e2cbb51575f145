"""GLB and STL files of kernel models made in the API process: the kernel's tessellator, no OpenCascade.

``GET /v1/models/{id}/mesh?format=glb`` (and ``/export/glb``, ``/export/stl``) of a kernel model
went to a worker process, which sewed the faces with OpenCascade and integrated them again for the
export's report before the kernel tessellated them: measured here on a revolved 20-point profile at
tolerance 0.05, 46 ms for the route against 11 ms of tessellation (the quadrature alone took 17 ms,
the sewing 4 ms, the hand-off to the worker and back most of the rest). None of that is needed: the
kernel's tessellator shares vertices along the boundary curves faces have in common and orients a
closed result outward by itself (:func:`geometry.tessellate.tessellate_surfaces`, pure NumPy and
numba, which releases the GIL), the GLB and STL writers are NumPy, and the model's exact properties
are in its stored report (:mod:`service.reports`). So these files are made here, in the thread
pool, like the JSON meshes of kernel models; the cache key, the file and the sidecar are those of
the export (:func:`service.repository.export_key`).

Other formats, OpenCascade's mesher (``mesher=occ``), relative tolerances (scaled by the sewn
B-rep's box) and imported models still go to a worker.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from geometry import GeometryError
from service import repository
from service.api.errors import APIError, field_error
from service.api.inputs import check_mesh_size, check_triangle_budget
from service.exchange.formats import FORMATS, ExportOptions
from service.exchange.registry import handler
from service.exchange.scene import MeshScene
from service.mesh import from_kernel_mesh, mesh_summary
from service.storage import Storage, put_json

#: Mesh formats whose writers need no OpenCascade (:mod:`service.exchange.gltf`, :mod:`service.exchange.stl`).
FORMATS_HERE = frozenset({"glb", "stl"})

#: What the export report takes from the model's own report (:func:`service.reports.kernel_report`).
_SOURCE = {"faces": "faces", "solids": "solids", "shells": "shells", "exact_volume": "volume", "exact_area": "area"}


def made_here(kind: str, fmt: str, normalized: dict[str, Any]) -> bool:
    """Whether the export of a model of ``kind`` as ``fmt`` with these options is made in the API process."""
    return (
        kind == "geometry"
        and fmt in FORMATS_HERE
        and normalized.get("mesher", "knotwork") == "knotwork"
        and not normalized.get("relative", False)
    )


def export_kernel_mesh(
    storage: Storage, model_id: str, fmt: str, normalized: dict[str, Any], budget: int
) -> dict[str, Any]:
    """Tessellate a kernel model, write ``fmt`` and store it with its sidecar at the export's key.

    Returns the sidecar's info and, under ``data``, the file's bytes (so the route sends them without
    reading the file back).

    The triangle budget is checked before meshing (the estimate) and after (the count), as the
    worker's export does. Runs in a worker thread: the tessellator releases the GIL.
    """
    info = FORMATS[fmt]
    key = repository.export_key(model_id, fmt, normalized, info.extensions[0])
    model = repository.load_model(storage, model_id)
    part = model.parts[0]  # a one-part document where it is (the caller checks ``single``)
    if not part.faces:
        raise APIError(422, "invalid_geometry", "a mesh format needs faces; this model has only curves", "model_id")
    options = ExportOptions(**normalized)
    check_triangle_budget(list(part.faces), options.tolerance, budget)
    from geometry.tessellate import tessellate_surfaces

    try:
        kernel_mesh = tessellate_surfaces(list(part.faces), options.tolerance, options.angular_tolerance)
    except GeometryError as exc:
        raise field_error(exc, None) from None
    check_mesh_size(kernel_mesh, budget)
    mesh = from_kernel_mesh(kernel_mesh, "knotwork")
    if mesh.triangles.shape[0] == 0:
        raise APIError(422, "invalid_geometry", f"the model's faces have no area: no {fmt} written", "model_id")
    writer = handler(fmt).write
    assert writer is not None
    written = writer(MeshScene(model, {part.id: mesh}, mesh), options)
    storage.put_bytes(key, written.data)
    sidecar = {
        "key": key,
        "format": fmt,
        "media_type": info.media_type,
        "extension": info.extensions[0],
        "size": len(written.data),
        "options": normalized,
        "report": _report(storage, model_id, model.name, fmt, mesh, written, len(part.curves), options),
    }
    put_json(storage, key + ".json", sidecar)
    return {**sidecar, "data": written.data}


def _report(
    storage: Storage, model_id: str, name: str, fmt: str, mesh: Any, written: Any, curves: int, options: ExportOptions
) -> dict[str, Any]:
    """The export report's mesh keys (:func:`service.mesh.mesh_summary`) and the source's from the model's report."""
    stored = repository.load_meta(storage, model_id).get("report", {})
    report: dict[str, Any] = {"format": fmt, "name": name, "valid": None, **mesh_summary(mesh)}
    report.update({key: stored.get(source) for key, source in _SOURCE.items()})
    report.update(written.report)
    shift = written.rounding
    if mesh.deviation is not None:
        report["deviation"] = None if not np.isfinite(shift) else mesh.deviation + shift
    warnings = list(written.warnings)
    if shift and np.isfinite(shift):
        warnings.append(f"the format rounds coordinates (by up to {shift:.3g} mm), included in the deviation")
    report.update(
        angular_tolerance=options.angular_tolerance, unit="mm", curves=curves, bytes=len(written.data),
        warnings=warnings,
    )
    return report
