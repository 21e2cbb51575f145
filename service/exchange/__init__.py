"""Exchange formats: one module per format, one table (:data:`FORMATS`), one registry, one API.

``export_model(model, fmt, options)`` returns an :class:`ExportResult` (the
bytes and a report); ``import_model(data, fmt, name)`` returns an
:class:`ImportResult` (a :class:`~service.model.Model` and a report);
``convert`` does both. Errors are :class:`ExchangeError` (a ``ValueError``)
with ``field`` = ``"file"``, ``"format"``, ``"model"`` or an option name.

Importing this package loads no OpenCascade: the server uses :data:`FORMATS`,
:class:`ExportOptions` and :func:`normalize_options` (:mod:`.formats`) for its
schemas and cache keys. Each format module (``step``, ``iges``, ``brep``,
``stl``, ``obj``, ``ply``, ``gltf``, ``threemf``, ``amf``, ``vrml``,
``kernel_json``) registers its reader and writer in its ``HANDLERS``;
:mod:`.registry` imports a format's module the first time it is used, and
:mod:`.exporting` and :mod:`.importing` are the pipelines around them
(:mod:`.reports` the report, :mod:`.limits` the limits on hostile files). A
new format is a module and one line in :data:`FORMATS`.

Formats
-------
========  ======  ======  ====  ==========================================================
name      import  export  mesh  notes
========  ======  ======  ====  ==========================================================
step      yes     yes     no    AP203 / AP214 (default) / AP242, unit, XDE name and colors
iges      yes     yes     no    IGES 5.3, ``iges_mode`` faces (144/128) or brep (186)
brep      yes     yes     no    OpenCascade native text
stl       yes     yes     yes   binary (default) or ``ascii``
obj       yes     yes     yes   with vertex normals
ply       yes     yes     yes   binary little-endian or ``ascii``
glb       yes     yes     yes   glTF 2.0 binary, Y-up, normals; ``compression="draco"``
3mf       yes     yes     yes   core spec, millimetres
amf       no      yes     yes   through cadquery's AmfWriter
wrl       no      yes     yes   VRML 2.0 through cadquery's exporter (OpenCascade VrmlAPI)
json      yes     yes     no    kernel NURBS (:func:`service.exchange.kernel_json.model_to_json`)
========  ======  ======  ====  ==========================================================

Meshing
-------
Kernel faces are tessellated by the kernel (``geometry.tessellate``) with its
guaranteed tolerance; ``mesher="occ"`` uses OpenCascade's
``BRepMesh_IncrementalMesh(shape, tolerance, False, angular)`` instead (for
comparison). Imported B-reps (trimmed faces) are meshed by the kernel too by
default: the part is converted to a kernel body
(:func:`service.occ.brep_bridge.body_from_shape`) and meshed by
:func:`geometry.tessellate_brep.tessellate_body` (edges discretized once and
shared: watertight; every triangle's deviation measured by projection), in
the sandbox (:mod:`service.occ.kernel_meshing`). A face the kernel cannot
mesh is filled from BRepMesh's nodes inside the kernel's boundary polygon of
that face, so it stays stitched to its neighbours; the report's
``fallback_faces`` lists it and a warning says why. A part the kernel cannot
take at all (a face the bridge cannot convert) is meshed by BRepMesh whole,
with a warning, and ``"mesher": "occ"``. With ``mesher="occ"`` imported
B-reps are meshed by BRepMesh, their deviation measured against the exact
faces (see :mod:`service.occ.meshing`). ``relative=True`` multiplies
the tolerance by the diagonal of the model's bounding box (the enclosing box
of :func:`service.occ.properties.bounding_box`). Float32 formats (STL, GLB)
and VRML's text round vertices; the rounding is measured on the written
coordinates and added to the reported deviation. :func:`mesh_model` gives
the mesh itself (what every mesh exporter writes).

A mesh-only model (an imported STL, ...) exports to every mesh format as it
is, and to STEP, IGES and BREP as a faceted B-rep (one planar face per
triangle, sewn through shared edges, a solid when the mesh is closed) up to
``MAX_FACETED_TRIANGLES`` triangles; above that the export is refused.

Reports
-------
Every result carries a JSON-serializable ``report`` with these keys (all
lengths in millimetres, whatever the file's unit; absent values are null):

``format``       the format name
``name``         the model name
``valid``        ``BRepCheck_Analyzer`` verdict on the B-rep (null for mesh-only data)
``watertight``   meshes: every edge used twice, once in each direction (closed, consistently
                 oriented); vertices are welded per solid, so touching solids stay apart
``volume``       B-rep formats and imports: OpenCascade's adaptive integration over closed
                 shells (null when nothing is closed); meshes: the enclosed volume (divergence
                 theorem), null unless watertight
``area``         B-rep: adaptive integration; meshes: sum of triangle areas
``bbox``         ``{"min": [x, y, z], "max": [x, y, z]}``; B-rep: an enclosing box
                 (``BRepBndLib.Add``: exact for analytic faces, the control net's box for
                 splines, widened by the shape tolerance); meshes: the vertices' box
``centroid``     of the volume when there is one, else of the area
``faces``        B-rep faces (of the source model, for mesh exports)
``solids``       closed solids
``shells``       open shells and free faces
``edges``        B-rep edges (distinct)
``curves``       wire edges (kernel curves, or free B-rep edges)
``triangles``    meshes: triangle count (null otherwise)
``vertices``     meshes: vertex count after welding (null otherwise)
``tolerance``    meshes: the deviation promised (absolute, after ``relative`` scaling)
``deviation``    meshes: the largest distance measured from the written mesh to the exact
                 surface (at triangle centroids and edge midpoints, plus the coordinate
                 rounding of the format); null for an imported mesh
``mesher``       ``"knotwork"``, ``"occ"`` or ``"imported"`` (null for B-rep formats)
``angular_tolerance``  meshes: radians
``unit``         length unit of the file (export: written; import: declared by the file;
                 BREP, 3MF and GLB: mm; STL, OBJ, PLY carry none: null)
``schema``       STEP: AP203 / AP214 / AP242 (import: the file's FILE_SCHEMA)
``iges_mode``    IGES export: faces or brep
``exact_volume``, ``exact_area``  mesh exports of B-reps: the exact solid's properties
``fallback_faces``  mesh exports of B-reps: the faces (numbered as ``faces`` counts them,
                 instance after instance) that BRepMesh meshed where the kernel could not;
                 ``[]`` when the kernel meshed every face (null for other exports)
``compression``  GLB with ``compression="draco"`` only: ``method``, ``extension``,
                 ``position_bits`` (fewest and most over the parts), ``normal_bits``, ``level``,
                 ``position_error`` (mm, placed: the quantization bound included in ``deviation``)
                 and ``normal_angle`` (radians) (:mod:`.draco`)
``bytes``        size of the exported data
``warnings``     list of strings

OpenCascade work on imported data (reading STEP/IGES/BREP, meshing or
converting an imported B-rep) runs in a forked sandbox
(:mod:`service.occ.sandbox`): a file that crashes OpenCascade gives an
``ExchangeError``, not a dead process; the mesh readers run there too, under
its memory and time limits. The functions keep no module-level state except
OpenCascade's statics lock (and a once-per-process warm-up of what the
sandboxed child would otherwise load each time, which changes no result),
so they work in fresh (spawned) worker processes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from service.errors import ExchangeError
from service.model import Model

from . import limits
from .formats import (
    COMPRESSIONS,
    FORMATS,
    IGES_MODES,
    MESHERS,
    SCHEMAS,
    UNIT_MM,
    UNITS,
    ExportOptions,
    FormatInfo,
    check_compression,
    format_from_filename,
    format_info,
    normalize_options,
)

__all__ = [
    "COMPRESSIONS",
    "FORMATS",
    "IGES_MODES",
    "MESHERS",
    "SCHEMAS",
    "UNITS",
    "UNIT_MM",
    "BUNDLE_EXTENSION",
    "BUNDLE_MEDIA_TYPE",
    "ExchangeError",
    "ExportOptions",
    "ExportResult",
    "FormatInfo",
    "ImportResult",
    "bundled",
    "check_compression",
    "convert",
    "export_model",
    "format_from_filename",
    "format_info",
    "import_model",
    "mesh_model",
    "mesh_parts",
    "normalize_options",
]


@dataclass(frozen=True)
class ExportResult:
    """Exported bytes, what they are, and the report (see the module docstring)."""

    data: bytes
    format: str
    media_type: str
    extension: str
    report: dict[str, Any] = field(default_factory=dict)
    #: Files that go beside the output, by extension: an OBJ's materials as ``{"mtl": bytes}``
    #: (the CLI writes ``a.mtl`` beside ``a.obj``, see :func:`service.exchange.obj.with_material_library`).
    companions: dict[str, bytes] = field(default_factory=dict)


@dataclass(frozen=True)
class ImportResult:
    """The model read from a file and the report (see the module docstring)."""

    model: Model
    report: dict[str, Any] = field(default_factory=dict)


# -- export ---------------------------------------------------------------------------
def export_model(
    model: Model,
    fmt: str,
    options: ExportOptions = ExportOptions(),  # noqa: B008
    max_triangles: int | None = None,
) -> ExportResult:
    """Export ``model`` as ``fmt`` (see the module docstring for formats, meshing and the report).

    ``max_triangles`` is the triangle budget of a mesh format (:mod:`service.budget`: more raises
    ``TriangleBudgetExceeded``, field ``tolerance``); None applies only the budget's cap.

    Raises
    ------
    ExchangeError
        Unknown or import-only format, a model the format cannot hold, or
        OpenCascade failing on it.
    """
    from . import exporting, registry, reports

    info = format_info(fmt)
    if not info.can_export:
        raise ExchangeError(f"format {info.name!r} can be imported but not exported", "format")
    if not isinstance(model, Model):
        raise ExchangeError(f"model must be a Model, got {type(model).__name__}", "model")
    if not isinstance(options, ExportOptions):
        raise ExchangeError(f"options must be ExportOptions, got {type(options).__name__}", "options")
    data, report = exporting.export(model, info, options, max_triangles)
    companions = report.pop(registry.COMPANIONS, {})
    report = {**reports.empty_report(info.name, model.name), **report, "bytes": len(data)}
    return ExportResult(data, info.name, info.media_type, info.extensions[0], _jsonable(report), companions)


#: Media type and extension suffix of an export bundled with its companions (:func:`bundled`).
BUNDLE_MEDIA_TYPE = "application/zip"
BUNDLE_EXTENSION = ".zip"


def bundled(result: ExportResult, stem: str = "model") -> ExportResult:
    """The export as one downloadable file: itself when it has no companions, else a ZIP of it and them.

    An OBJ with colours names its materials file in its ``mtllib`` line; a download is one file, so the
    REST downloads and job results carry ``<stem>.obj`` and ``<stem>.mtl`` (its ``mtllib`` naming the
    file beside it) in a ZIP (``application/zip``, extension ``.obj.zip``). The CLI writes the two files
    side by side instead.
    """
    if not result.companions:
        return result
    import io
    import zipfile

    from .obj import with_material_library

    data = result.data
    if "mtl" in result.companions:
        data = with_material_library(data, f"{stem}.mtl")
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr(f"{stem}{result.extension}", data)
        for extension, companion in sorted(result.companions.items()):
            archive.writestr(f"{stem}.{extension}", companion)
    archive_bytes = buffer.getvalue()
    report = {**result.report, "bytes": len(archive_bytes)}
    return ExportResult(archive_bytes, result.format, BUNDLE_MEDIA_TYPE, result.extension + BUNDLE_EXTENSION,
                        report, {})


# -- import ---------------------------------------------------------------------------
def import_model(data: bytes, fmt: str, name: str | None = None) -> ImportResult:
    """Read ``data`` as ``fmt``; ``name`` overrides the name found in the file.

    Raises
    ------
    ExchangeError
        ``field="file"`` for empty, truncated, malformed or hostile data
        (the OpenCascade readers run in a sandbox), ``"format"`` for an
        unknown or export-only format.
    """
    from . import importing

    info = _importable(data, fmt, name)
    model, report = importing.read(data, info, name)
    return ImportResult(model, _jsonable(report))


def import_model_deferred(data: bytes, fmt: str, name: str | None = None) -> tuple[Model, Callable[[], ImportResult]]:
    """:func:`import_model` whose result comes from the callable: the model now, its report when asked.

    In a sandbox child (a conversion's, which meshes the model next), a large B-rep file's parts are
    validated and integrated meanwhile in a child of their own, on the other core
    (:func:`service.exchange.importing.read_deferred`); elsewhere the report is made at once.
    """
    from . import importing

    info = _importable(data, fmt, name)
    model, finish = importing.read_deferred(data, info, name)
    return model, lambda: ImportResult(model, _jsonable(finish()))


def _importable(data: bytes, fmt: str, name: str | None) -> FormatInfo:
    """The format of an import, once ``data`` and ``name`` are checked."""
    info = format_info(fmt)
    if not info.can_import:
        raise ExchangeError(f"format {info.name!r} can be exported but not imported", "format")
    if isinstance(data, (bytearray, memoryview)):
        data = bytes(data)
    if not isinstance(data, bytes):
        raise ExchangeError(f"data must be bytes, got {type(data).__name__}", "file")
    if len(data) == 0:
        raise ExchangeError("the file is empty", "file")
    if len(data) > limits.MAX_IMPORT_BYTES:
        raise ExchangeError(f"the file is larger than {limits.MAX_IMPORT_BYTES} bytes", "file")
    if name is not None and (not isinstance(name, str) or not name.strip()):
        raise ExchangeError("name must be a non-empty string", "name")
    return info


def mesh_model(  # type: ignore[no-untyped-def]
    model: Model,
    options: ExportOptions = ExportOptions(),  # noqa: B008
    max_triangles: int | None = None,
):
    """The flat triangle mesh the mesh exporters write (every instance placed), and the facts of its B-rep source.

    ``max_triangles`` is the triangle budget, as for :func:`export_model` (it counts every instance).

    Returns
    -------
    mesh : service.mesh.MeshData
        ``vertices (n, 3)``, ``triangles (m, 3)``, ``normals (n, 3)``,
        ``face_index (m,)``, ``tolerance``, ``deviation`` (measured), ``mesher``.
    source : dict
        ``valid``, ``faces``, ``solids``, ``shells``, ``exact_volume``,
        ``exact_area`` of the B-rep, instances placed (empty for a mesh-only model).

    Imported B-reps are meshed in the sandbox, like every OpenCascade step on
    imported data.
    """
    from . import exporting

    parts = mesh_parts(model, options, max_triangles)
    return exporting.place_meshes(model, parts), parts.source


def mesh_parts(  # type: ignore[no-untyped-def]
    model: Model,
    options: ExportOptions = ExportOptions(),  # noqa: B008
    max_triangles: int | None = None,
):
    """The mesh of each part, made once however often the document places it (a scene's meshes).

    Returns
    -------
    service.exchange.exporting.PartMeshes
        ``meshes`` (part id -> :class:`service.mesh.MeshData` in the part's own coordinates),
        ``face_counts``, ``source`` (as :func:`mesh_model`'s) and ``tolerance``; place them with
        :meth:`service.model.Model.instances` (``service.mesh.placed_mesh``), or flatten them with
        ``service.exchange.exporting.place_meshes``.

    Imported B-reps (and ``mesher="occ"``) are meshed in the sandbox.
    """
    from service.occ.bridge import BridgeError
    from service.occ.sandbox import SandboxError, isolated

    from . import exporting

    if not isinstance(model, Model):
        raise ExchangeError(f"model must be a Model, got {type(model).__name__}", "model")
    if not isinstance(options, ExportOptions):
        raise ExchangeError(f"options must be ExportOptions, got {type(options).__name__}", "options")
    try:
        if exporting.in_sandbox(model, True, options):
            exporting.prepare_for_fork("stl")
            return isolated(exporting.mesh_parts, model, options, max_triangles, what="meshing")
        return exporting.mesh_parts(model, options, max_triangles)
    except BridgeError as exc:
        raise ExchangeError(exc.message, "model" if exc.field in (None, "file", "brep") else exc.field) from None
    except SandboxError as exc:
        raise ExchangeError(exc.message, "model") from None


def convert(
    data: bytes, source_fmt: str, target_fmt: str, options: ExportOptions = ExportOptions()  # noqa: B008
) -> tuple[ImportResult, ExportResult]:
    """Import ``data`` as ``source_fmt`` and export the model as ``target_fmt``."""
    target = format_info(target_fmt)
    if not target.can_export:
        raise ExchangeError(f"format {target.name!r} can be imported but not exported", "format")
    imported = import_model(data, source_fmt)
    return imported, export_model(imported.model, target.name, options)


def _jsonable(value: Any) -> Any:
    """Plain JSON types (numpy scalars and arrays, tuples, non-finite floats as None)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        number = float(value)
        return number if math.isfinite(number) else None
    return value
