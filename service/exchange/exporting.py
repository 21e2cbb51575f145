"""The export pipeline behind :func:`service.exchange.export_model` and :func:`service.exchange.mesh_model`.

One pipeline per kind of format (:mod:`service.exchange.registry`): a B-rep
format writes the document's parts built and placed
(:func:`service.occ.bridge.shape_from_model`), a mesh format writes
:func:`make_mesh`'s mesh (each part meshed once by :func:`mesh_parts`, its
instances placed by :func:`place_meshes`), a model format writes the model
itself. What the
format's own writer does is in its module; the report around it is made here.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from service.budget import budget_of, check_placed_faces, check_triangle_count
from service.document_reports import document_report, tree_counts
from service.errors import ExchangeError
from service.mesh import MeshData, concatenated, from_kernel_mesh, mesh_summary, placed_mesh
from service.model import Model, scale_of
from service.occ import sandbox
from service.occ.bridge import (
    BridgeError,
    BuiltShape,
    compound_of,
    shape_from_faces,
    shape_from_model,
    shape_from_part,
)
from service.occ.bridge import placed as placed_shape
from service.occ.kernel_meshing import mesh_body_kernel, mesh_faces_in_order, mesh_shape_kernel
from service.occ.meshing import mesh_shape
from service.occ.properties import bounding_box
from service.occ.sandbox import SandboxError, isolated
from service.occ.tolerances import MIN_BREPMESH_RTOL

from . import limits, registry
from .reports import model_report, part_report, reoriented_faces
from .scene import MeshScene

if TYPE_CHECKING:
    from .formats import ExportOptions, FormatInfo
    from .registry import Handler


def in_sandbox(model: Model, mesh_format: bool, options: ExportOptions) -> bool:
    """True when exporting ``model`` runs OpenCascade on imported geometry, or BRepMesh: contained in the sandbox.

    An imported B-rep part (or a kernel body, built into OpenCascade topology) is always written by
    OpenCascade; BRepMesh has no triangle budget of its own (``mesher="occ"`` on kernel faces).
    """
    if any(part.brep is not None or part.body is not None for part in model.parts):
        return True
    return mesh_format and options.mesher == "occ" and any(part.faces for part in model.parts)


def export(
    model: Model, info: FormatInfo, options: ExportOptions, max_triangles: int | None = None
) -> tuple[bytes, dict[str, Any]]:
    """Bytes and report; OpenCascade work on an imported B-rep runs in the sandbox.

    ``max_triangles`` is the triangle budget of a mesh format (:mod:`service.budget`; None: its cap).
    """
    handler = registry.handler(info.name)
    if handler.kind == "model":
        assert handler.write is not None
        written = handler.write(model, options)
        report = dict(written.report)
        if written.warnings:
            report["warnings"] = [*report.get("warnings", ()), *written.warnings]
        return written.data, report
    try:
        if in_sandbox(model, info.mesh, options):
            prepare_for_fork(info.name)
            return isolated(
                _write, model, info.name, options, max_triangles, what=f"the {info.name.upper()} export"
            )
        return _write(model, info.name, options, max_triangles)
    except BridgeError as exc:
        raise ExchangeError(exc.message, "model" if exc.field in (None, "file", "brep") else exc.field) from None
    except SandboxError as exc:
        raise ExchangeError(exc.message, "model") from None


@functools.cache
def prepare_for_fork(fmt: str) -> None:
    """Load, once per process, what a sandboxed export would otherwise load in every child.

    A forked child starts from the parent's memory: numba kernels and modules
    loaded here are there at once, while whatever the child loads is lost
    when it exits (measured: 0.55 s of numba cache loading per export, 2 s
    importing cadquery for AMF and VRML). This changes no result.
    Imports warm their readers' own code and need nothing here. In a sandbox child (a job's or
    ``knotwork convert``'s one child for its read, mesh and write) nothing is forked any more, so there is
    nothing to warm: the child loads what its own conversion uses.
    """
    if sandbox.in_sandbox():
        return
    from geometry import primitives

    # Everything OpenCascade meshing and measuring touches in the kernel (a sphere has poles, which
    # take the limit-normal path). A kernel compiled in the child would also run under the child's
    # address-space limit, where LLVM can fail (seen when numba's on-disk cache was stale).
    sphere = primitives.sphere(1.0)
    for order in (0, 1, 2):
        sphere.derivatives(np.array([0.3, 0.0]), np.array([0.4, 0.0]), order)
    shape = shape_from_faces([sphere]).shape
    mesh_shape(shape, 0.5, 0.5)
    mesh_shape_kernel(shape, 0.5, 0.5)  # the default for imported B-reps: the bridge and the trimmed tessellator
    if fmt in ("amf", "wrl"):
        import cadquery  # noqa: F401
        from cadquery.occ_impl.exporters import export  # noqa: F401


def _write(
    model: Model, fmt: str, options: ExportOptions, max_triangles: int | None = None
) -> tuple[bytes, dict[str, Any]]:
    handler = registry.handler(fmt)
    if handler.kind == "brep":
        return _export_brep(model, handler, options)
    return _export_mesh(model, fmt, handler, options, max_triangles)


def curve_count(model: Model) -> int:
    """Wire curves the document places: each part's curves, once per instance."""
    return sum(len(instance.part.curves) for instance in model.instances())


def build_parts(model: Model) -> dict[str, BuiltShape]:
    """Every part of ``model`` as an OpenCascade shape, by part id (each built once, however often placed).

    A mesh part is written as a faceted B-rep (one planar face per triangle) up to
    :data:`limits.MAX_FACETED_TRIANGLES` triangles in all.
    """
    facets = sum(int(np.asarray(p.mesh.triangles).shape[0]) for p in model.parts if p.mesh is not None)
    if facets > limits.MAX_FACETED_TRIANGLES:
        raise ExchangeError(
            f"a mesh of {facets} triangles is too large to write as a faceted B-rep "
            f"(limit {limits.MAX_FACETED_TRIANGLES}); export it to a mesh format instead", "model")
    return {part.id: shape_from_part(part) for part in model.parts}


def _export_brep(model: Model, handler: Handler, options: ExportOptions) -> tuple[bytes, dict[str, Any]]:
    parts = build_parts(model)
    built = shape_from_model(model, parts)
    report = model_report(model, built, parts)
    report["curves"] = curve_count(model)
    report["unit"] = "mm"
    warnings: list[str] = []
    if any(part.mesh is not None for part in model.parts):
        warnings.append("the mesh was written as a faceted B-rep: one planar face per triangle")
    assert handler.write is not None
    written = handler.write(built, parts, model, options)
    report.update(written.report)
    report["warnings"] = [*warnings, *written.warnings]
    return written.data, report


def _diagonal(box: dict[str, list[float]] | None) -> float:
    if box is None:
        return 0.0
    return float(np.linalg.norm(np.subtract(box["max"], box["min"])))


@dataclass(frozen=True)
class PartMeshes:
    """The mesh of each part of a document, made once however often the part is placed.

    Attributes
    ----------
    meshes : dict of str to MeshData
        By part id, in the part's own coordinates; a part of curves only has none.
    face_counts : dict of str to int
        By part id: how many faces the part has (a mesh part: 1), to number placed faces.
    source : dict
        The B-rep facts of the document's source (``valid``, ``faces``, ``solids``, ``shells``,
        ``exact_volume``, ``exact_area``), instances placed; empty when no part is a B-rep.
    tolerance : float
        The deviation promised in the document's coordinates (absolute, after ``relative`` scaling);
        NaN when every part is an imported mesh.
    fallback_faces : dict of str to tuple of int
        By part id: the faces of an imported B-rep part that ``mesher="knotwork"`` left to BRepMesh
        (see :mod:`service.occ.kernel_meshing`); parts without any are absent.
    warnings : tuple of str
        What the meshers reported (faces that fell back, and why).
    """

    meshes: dict[str, MeshData]
    face_counts: dict[str, int]
    source: dict[str, Any]
    tolerance: float
    fallback_faces: dict[str, tuple[int, ...]] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()


def _max_scales(model: Model) -> dict[str, float]:
    """The largest scale each part is placed with: its mesh is made finer by that factor."""
    scales: dict[str, float] = {}
    for instance in model.instances():
        scales[instance.part.id] = max(scales.get(instance.part.id, 0.0), scale_of(instance.transform))
    return scales


def kernel_faces_placed(model: Model) -> list[tuple[tuple[Any, ...], np.ndarray]]:
    """``(faces, world transform)`` of every instance of a part with kernel faces (what the budget estimates)."""
    return [(instance.part.faces, instance.transform) for instance in model.instances() if instance.part.faces]


def _instance_counts(model: Model) -> dict[str, int]:
    counts = dict.fromkeys((part.id for part in model.parts), 0)
    for instance in model.instances():
        counts[instance.part.id] += 1
    return counts


def mesh_parts(model: Model, options: ExportOptions, max_triangles: int | None = None) -> PartMeshes:
    """Mesh each part of ``model`` once (see :class:`PartMeshes`); :func:`place_meshes` places them.

    Runs in the calling process; :func:`service.exchange.mesh_model` is the public entry, which runs
    this in the sandbox for imported B-reps. The triangle budget (:mod:`service.budget`,
    ``max_triangles``; None: its cap) counts every placed instance and is checked here, for every
    caller: kernel faces are estimated before any meshing, BRepMesh's output is counted before its
    mesh is built, and each part's tessellation is counted before the next part is meshed. A part
    placed with scale ``s`` is meshed within ``tolerance / s``, so every instance keeps the promise.
    """
    budget = budget_of(max_triangles)
    scales = _max_scales(model)
    # Before sewing and integrating: a refusal costs no OpenCascade work.
    check_placed_faces(kernel_faces_placed(model), options.tolerance, options.relative, budget)
    exact_parts = [part for part in model.parts if part.brep is not None or part.body is not None or part.faces]
    if not exact_parts and not any(part.mesh is not None for part in model.parts):
        raise ExchangeError("a mesh format needs faces or a mesh; this model has only curves", "model")
    built = {part.id: shape_from_part(part) for part in exact_parts}
    source: dict[str, Any] = {}
    tolerance = options.tolerance
    box: dict[str, list[float]] | None = None
    if built:
        # The box now (relative tolerances and BRepMesh's floor need it); validity and mass properties after
        # the meshing, so an import measuring the parts beside this process (service.exchange.importing) is
        # waited for only then.
        if model.is_single:
            box = bounding_box(built[model.parts[0].id].shape)
        else:
            box = bounding_box(compound_of([placed_shape(built[i.part.id], i.transform).shape
                                            for i in model.instances() if i.part.id in built]))
        if options.relative:
            tolerance *= _diagonal(box)
            if tolerance <= 0:
                raise ExchangeError("the model has no extent to scale a relative tolerance by", "tolerance")
        if any(part.brep is not None or part.body is not None for part in exact_parts) or options.mesher == "occ":
            diagonal = _diagonal(box)
            if tolerance < MIN_BREPMESH_RTOL * diagonal:
                raise ExchangeError(
                    f"tolerance {tolerance:.3g} mm is below {MIN_BREPMESH_RTOL:g} of the model's size "
                    f"({diagonal:.3g} mm) for OpenCascade's BRepMesh; use a larger tolerance", "tolerance")
    counts = _instance_counts(model)
    meshes: dict[str, MeshData] = {}
    face_counts: dict[str, int] = {}
    fallback_faces: dict[str, tuple[int, ...]] = {}
    warnings: list[str] = []
    used = 0
    for part in model.parts:
        if part.mesh is not None:
            imported = from_kernel_mesh(part.mesh, "imported")
            mesh = MeshData(imported.vertices, imported.triangles, imported.normals, None, None, None, "imported")
            face_counts[part.id] = 1
        elif part.id in built and built[part.id].faces:
            part_tolerance = tolerance / scales[part.id]
            remaining = max(0, budget - used) // counts[part.id]
            if part.body is not None and options.mesher == "knotwork":
                kernel = mesh_body_kernel(part.body, built[part.id], part_tolerance, options.angular_tolerance,
                                          remaining)
            elif part.brep is not None and options.mesher == "knotwork":
                kernel = mesh_shape_kernel(built[part.id].shape, part_tolerance, options.angular_tolerance, remaining)
            else:
                kernel = None
            if kernel is not None:
                mesh = kernel.mesh
                if kernel.fallback_faces:
                    fallback_faces[part.id] = kernel.fallback_faces
                prefix = "" if model.is_single else f"part {part.id}: "
                warnings.extend(prefix + warning for warning in kernel.warnings)
            elif part.body is not None:
                mesh = mesh_faces_in_order(built[part.id].shape, built[part.id].faces, part_tolerance,
                                           options.angular_tolerance, remaining)
            elif part.brep is not None or options.mesher == "occ":
                # Serial: see mesh_shape's ``parallel`` (a sandbox child may inherit OpenCascade's pool dead).
                mesh = mesh_shape(built[part.id].shape, part_tolerance, options.angular_tolerance, remaining)
            else:
                from geometry.tessellate import tessellate_surfaces

                try:
                    kernel_mesh = tessellate_surfaces(reoriented_faces(part, built[part.id]), part_tolerance,
                                                      options.angular_tolerance)
                except ValueError as exc:
                    raise ExchangeError(f"tessellation failed: {getattr(exc, 'message', exc)}",
                                        getattr(exc, "field", None) or "tolerance") from None
                mesh = from_kernel_mesh(kernel_mesh, "knotwork")
            face_counts[part.id] = len(built[part.id].faces)
        else:
            # Curves only (a kernel wireframe, an imported part of edges): nothing to mesh.
            face_counts[part.id] = 0
            continue
        used += counts[part.id] * int(mesh.triangles.shape[0])
        check_triangle_count(used, budget)
        meshes[part.id] = mesh
    if built:
        reports = {part.id: part_report(part, built[part.id]) for part in exact_parts}
        exact = reports[model.parts[0].id] if model.is_single else document_report(model, reports, box)
        source = {"valid": exact["valid"], "faces": exact["faces"], "solids": exact["solids"],
                  "shells": exact["shells"], "exact_volume": exact["volume"], "exact_area": exact["area"]}
    return PartMeshes(meshes, face_counts, source, tolerance if built else float("nan"), fallback_faces,
                      tuple(warnings))


def place_meshes(model: Model, parts: PartMeshes) -> MeshData:
    """One flat mesh of the document: each instance's part mesh placed by its world transform.

    Instances follow :meth:`service.model.Model.instances`; ``face_index`` numbers the placed faces
    instance after instance (as the placed B-rep's faces are numbered). A one-part document where it
    is gives its part's mesh itself.
    """
    if model.is_single:
        only = parts.meshes.get(model.parts[0].id)
        return only if only is not None else concatenated([])
    placed_meshes: list[MeshData] = []
    offset = 0
    for instance in model.instances():
        mesh = parts.meshes.get(instance.part.id)
        if mesh is not None:
            placed_meshes.append(placed_mesh(mesh, instance.transform, offset))
        offset += parts.face_counts.get(instance.part.id, 0)
    tolerance = None if not np.isfinite(parts.tolerance) else parts.tolerance
    return concatenated(placed_meshes, tolerance)


def placed_fallback_faces(model: Model, parts: PartMeshes) -> list[int]:
    """The placed faces (numbered as :func:`place_meshes` numbers them) that BRepMesh meshed for the kernel."""
    if model.is_single:
        return list(parts.fallback_faces.get(model.parts[0].id, ()))
    faces: list[int] = []
    offset = 0
    for instance in model.instances():
        faces.extend(offset + f for f in parts.fallback_faces.get(instance.part.id, ()))
        offset += parts.face_counts.get(instance.part.id, 0)
    return faces


def make_mesh(
    model: Model, options: ExportOptions, max_triangles: int | None = None
) -> tuple[MeshData, dict[str, Any]]:
    """The flat mesh to write and the B-rep facts of its source (``valid``, ``faces``, exact properties).

    :func:`mesh_parts` then :func:`place_meshes`; runs in the calling process (see :func:`mesh_parts`).
    """
    parts = mesh_parts(model, options, max_triangles)
    return place_meshes(model, parts), parts.source


def _export_mesh(
    model: Model, fmt: str, handler: Handler, options: ExportOptions, max_triangles: int | None = None
) -> tuple[bytes, dict[str, Any]]:
    parts = mesh_parts(model, options, max_triangles)
    mesh, source = place_meshes(model, parts), parts.source
    if mesh.triangles.shape[0] == 0:
        # Degenerate faces (zero area everywhere) leave no triangle; an empty mesh file helps nobody.
        raise ExchangeError(f"the model's mesh has no triangles (its faces have no area); no {fmt} written", "model")
    assert handler.write is not None
    written = handler.write(MeshScene(model, parts.meshes, mesh), options)
    shift = written.rounding
    warnings = [*parts.warnings, *written.warnings]
    report = mesh_summary(mesh)
    report.update(source)
    report.update(written.report)
    if mesh.deviation is not None:
        report["deviation"] = None if not np.isfinite(shift) else mesh.deviation + shift
    if shift and np.isfinite(shift):
        warnings.append(f"the format rounds coordinates (by up to {shift:.3g} mm), included in the deviation")
    if options.mesher == "occ" and any(part.brep is not None for part in model.parts):
        warnings.append("imported B-rep faces meshed with OpenCascade's BRepMesh (mesher=occ)")
    report.update(angular_tolerance=options.angular_tolerance if mesh.mesher != "imported" else None,
                  unit="mm", curves=curve_count(model), warnings=warnings, **tree_counts(model),
                  fallback_faces=placed_fallback_faces(model, parts) if parts.source else None)
    if written.companions:
        report[registry.COMPANIONS] = dict(written.companions)
    return written.data, report
