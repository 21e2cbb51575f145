"""The export pipeline behind :func:`service.exchange.export_model` and :func:`service.exchange.mesh_model`.

One pipeline per kind of format (:mod:`service.exchange.registry`): a B-rep
format writes the model sewn into a shape, a mesh format writes
:func:`make_mesh`'s mesh, a model format writes the model itself. What the
format's own writer does is in its module; the report around it is made here.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any

import numpy as np

from service.budget import absolute_tolerance, budget_of, check_kernel_faces, check_triangle_count
from service.errors import ExchangeError
from service.mesh import MeshData, from_kernel_mesh, mesh_summary
from service.model import Model
from service.occ.bridge import BridgeError, BuiltShape, shape_from_faces, shape_from_model
from service.occ.meshing import mesh_shape
from service.occ.properties import bounding_box
from service.occ.sandbox import SandboxError, in_sandbox, isolated
from service.occ.tolerances import MIN_BREPMESH_RTOL

from . import limits, registry
from .reports import model_report, reoriented_faces

if TYPE_CHECKING:
    from .formats import ExportOptions, FormatInfo
    from .registry import Handler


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
        return written.data, dict(written.report)
    try:
        if model.brep is not None or (info.mesh and options.mesher == "occ" and model.faces):
            # imported geometry, or BRepMesh (no triangle budget of its own): contained in the sandbox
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
    Imports warm their readers' own code and need nothing here.
    """
    from geometry import primitives

    # Everything OpenCascade meshing and measuring touches in the kernel (a sphere has poles, which
    # take the limit-normal path). A kernel compiled in the child would also run under the child's
    # address-space limit, where LLVM can fail (seen when numba's on-disk cache was stale).
    sphere = primitives.sphere(1.0)
    for order in (0, 1, 2):
        sphere.derivatives(np.array([0.3, 0.0]), np.array([0.4, 0.0]), order)
    mesh_shape(shape_from_faces([sphere]).shape, 0.5, 0.5)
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


def _build(model: Model) -> BuiltShape:
    if model.brep is None and not model.faces and not model.curves and model.mesh is not None:
        count = int(np.asarray(model.mesh.triangles).shape[0])
        if count > limits.MAX_FACETED_TRIANGLES:
            raise ExchangeError(
                f"a mesh of {count} triangles is too large to write as a faceted B-rep "
                f"(limit {limits.MAX_FACETED_TRIANGLES}); export it to a mesh format instead", "model")
    return shape_from_model(model)


def _export_brep(model: Model, handler: Handler, options: ExportOptions) -> tuple[bytes, dict[str, Any]]:
    built = _build(model)
    report = model_report(model, built)
    report["curves"] = len(model.curves)
    report["unit"] = "mm"
    warnings: list[str] = []
    if model.brep is None and not model.faces and not model.curves:
        warnings.append("the mesh was written as a faceted B-rep: one planar face per triangle")
    assert handler.write is not None
    written = handler.write(built, model, options)
    report.update(written.report)
    report["warnings"] = [*warnings, *written.warnings]
    return written.data, report


def _diagonal(box: dict[str, list[float]] | None) -> float:
    if box is None:
        return 0.0
    return float(np.linalg.norm(np.subtract(box["max"], box["min"])))


def make_mesh(
    model: Model, options: ExportOptions, max_triangles: int | None = None
) -> tuple[MeshData, dict[str, Any]]:
    """The mesh to write and the B-rep facts of its source (``valid``, ``faces``, exact properties).

    Runs in the calling process; :func:`service.exchange.mesh_model` is the
    public entry, which runs this in the sandbox for imported B-reps. The
    triangle budget (:mod:`service.budget`, ``max_triangles``; None: its cap)
    is checked here, for every caller: kernel faces are estimated before any
    meshing, BRepMesh's output is counted before the mesh is built, and the
    kernel tessellation's result is counted before it is written.
    """
    budget = budget_of(max_triangles)
    source: dict[str, Any] = {}
    if model.brep is None and model.faces:
        # Before sewing and integrating: a refusal costs no OpenCascade work.
        check_kernel_faces(model.faces, absolute_tolerance(model.faces, options.tolerance, options.relative), budget)
    if model.brep is not None or model.faces:
        built = shape_from_model(model)
        exact = model_report(model, built)
        source = {"valid": exact["valid"], "faces": exact["faces"], "solids": exact["solids"],
                  "shells": exact["shells"], "exact_volume": exact["volume"], "exact_area": exact["area"]}
        tolerance = options.tolerance
        if options.relative:
            tolerance *= _diagonal(exact["bbox"] or bounding_box(built.shape))
            if tolerance <= 0:
                raise ExchangeError("the model has no extent to scale a relative tolerance by", "tolerance")
        if model.brep is not None or options.mesher == "occ":
            diagonal = _diagonal(exact["bbox"])
            if tolerance < MIN_BREPMESH_RTOL * diagonal:
                raise ExchangeError(
                    f"tolerance {tolerance:.3g} mm is below {MIN_BREPMESH_RTOL:g} of the model's size "
                    f"({diagonal:.3g} mm) for OpenCascade's BRepMesh; use a larger tolerance", "tolerance")
            # In parallel only in a sandbox child: a process forked later would inherit OCCT's pool without threads.
            parallel = in_sandbox()
            return mesh_shape(built.shape, tolerance, options.angular_tolerance, budget, parallel), source
        from geometry.tessellate import tessellate_surfaces

        try:
            kernel_mesh = tessellate_surfaces(reoriented_faces(model, built), tolerance, options.angular_tolerance)
        except ValueError as exc:
            raise ExchangeError(f"tessellation failed: {getattr(exc, 'message', exc)}",
                                getattr(exc, "field", None) or "tolerance") from None
        check_triangle_count(int(kernel_mesh.triangles.shape[0]), budget)
        return from_kernel_mesh(kernel_mesh, "knotwork"), source
    if model.mesh is not None:
        mesh = from_kernel_mesh(model.mesh, "imported")
        return MeshData(mesh.vertices, mesh.triangles, mesh.normals, None, None, None, "imported"), source
    raise ExchangeError("a mesh format needs faces or a mesh; this model has only curves", "model")


def _export_mesh(
    model: Model, fmt: str, handler: Handler, options: ExportOptions, max_triangles: int | None = None
) -> tuple[bytes, dict[str, Any]]:
    mesh, source = make_mesh(model, options, max_triangles)
    if mesh.triangles.shape[0] == 0:
        # Degenerate faces (zero area everywhere) leave no triangle; an empty mesh file helps nobody.
        raise ExchangeError(f"the model's mesh has no triangles (its faces have no area); no {fmt} written", "model")
    assert handler.write is not None
    written = handler.write(mesh, model, options)
    shift = written.rounding
    warnings = list(written.warnings)
    report = mesh_summary(mesh)
    report.update(source)
    if mesh.deviation is not None:
        report["deviation"] = None if not np.isfinite(shift) else mesh.deviation + shift
    if shift and np.isfinite(shift):
        warnings.append(f"the format rounds coordinates (by up to {shift:.3g} mm), included in the deviation")
    if mesh.mesher == "occ" and model.brep is not None:
        warnings.append("imported B-rep faces are trimmed: meshed with OpenCascade's BRepMesh")
    report.update(angular_tolerance=options.angular_tolerance if mesh.mesher != "imported" else None,
                  unit="mm", curves=len(model.curves), warnings=warnings)
    return written.data, report
