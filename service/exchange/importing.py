"""The import pipeline behind :func:`service.exchange.import_model`.

One pipeline per kind of format (:mod:`service.exchange.registry`): a B-rep
format's reader and a mesh format's reader run in the sandbox (a hostile file
costs a forked child, not the worker) and this module makes the model and its
report from what they found; a model format reads the model itself. A B-rep
format's reader gives the file's tree (an :class:`~service.occ.xcaf.XDocument`),
which becomes the document in the child (:mod:`service.exchange.documents`),
each part measured once (:func:`service.occ.properties.shape_report`) and the
document's report made from them with the instance transforms applied
(:func:`service.exchange.reports.document_report`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from service.document_reports import document_report, parts_report, tree_counts
from service.errors import ExchangeError
from service.mesh import MeshData, mesh_summary, weld
from service.model import Model, ModelError, Node, Part, make_mesh
from service.occ.bridge import BridgeError, BuiltShape, compound_of, count, placed
from service.occ.properties import bounding_box, shape_report
from service.occ.sandbox import SandboxError, in_background, in_sandbox, isolated

from . import registry
from .documents import model_from_xdocument
from .limits import read_time_limit
from .reports import empty_report, remember_brep_reports, remember_pending_brep_reports
from .scene import ReadPart, SceneRead, scene_from_meshes

if TYPE_CHECKING:
    from .formats import FormatInfo


#: A file of at least this many faces is measured (BRepCheck, adaptive integration: 3 s of the 1,206-face plate)
#: in a child beside a conversion's mesher when asked (:func:`read_deferred`); below, a fork costs more than
#: it saves (10-20 ms against a few ms of measuring).
BACKGROUND_FACES = 200


def _measure(shapes: dict[str, BuiltShape]) -> dict[str, dict[str, Any]]:
    """:func:`shape_report` of each part, by part id."""
    return {part_id: shape_report(built.shape) for part_id, built in shapes.items()}


def _read_cad(data: bytes, fmt: str, defer: bool = False) -> dict[str, Any]:
    """In the sandbox: read the file's tree, make the document, measure each part once; picklable facts.

    With ``defer`` (only where the caller runs in place, in its sandbox child: the result is not pickled),
    a large file's parts are measured in a child beside the caller, ``"finish"`` gives the reports when
    they are needed, and the export in the same child waits for them when it first needs one.
    """
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE

    reader = registry.handler(fmt).read
    assert reader is not None
    document = reader(data)
    faces = [count(p.shape, TopAbs_FACE) for p in document.parts]
    if all(f == 0 and count(p.shape, TopAbs_EDGE) == 0 for f, p in zip(faces, document.parts)):
        raise ExchangeError(f"the {fmt.upper()} file contains no faces or edges", "file")
    model = model_from_xdocument(document)
    shapes = {f"p{k}": BuiltShape(part.shape, (), 0, 0) for k, part in enumerate(document.parts)}
    box = bounding_box(compound_of([placed(shapes[i.part.id], i.transform).shape for i in model.instances()]))
    breps = {part.brep: part.id for part in model.parts if part.brep is not None and part.id in shapes}

    def reports(part_reports: dict[str, dict[str, Any]]) -> dict[str, Any]:
        return {"report": document_report(model, part_reports, box), "parts": parts_report(model, part_reports)}

    found = {"model": model, "unit": document.unit, "schema": document.schema}
    if defer and sum(faces) >= BACKGROUND_FACES:
        pending = in_background(_measure, shapes, what=f"measuring the {fmt.upper()} file's parts")
        remember_pending_brep_reports(breps, pending)
        found["finish"] = lambda: reports(pending.result())
        return found
    part_reports = _measure(shapes)
    # The export in the same sandbox child checks and integrates no part again.
    remember_brep_reports({brep: part_reports[part_id] for brep, part_id in breps.items()})
    return {**found, **reports(part_reports)}


def _read_mesh(data: bytes, fmt: str) -> tuple[np.ndarray, np.ndarray]:
    reader = registry.handler(fmt).read
    assert reader is not None
    vertices, triangles = reader(data)
    return weld(vertices, triangles)


def _read_mesh_tree(data: bytes, fmt: str) -> SceneRead | tuple[np.ndarray, np.ndarray]:
    """In the sandbox: the file's tree with each part welded, or (vertices, triangles) when it reads flat."""
    handler = registry.handler(fmt)
    assert handler.read_scene is not None
    found: SceneRead | None = handler.read_scene(data)
    if found is not None:
        parts = [ReadPart(p.name, *weld(p.vertices, p.triangles), p.color) for p in found.parts]
        if all(p.triangles.shape[0] for p in parts):
            return SceneRead(found.nodes, tuple(parts), found.root)
    return _read_mesh(data, fmt)


def tree_model(found: SceneRead, info: FormatInfo, name: str | None) -> tuple[Model, dict[str, Any]]:
    """The document of a mesh file's tree, and its report (the placed instances measured)."""
    try:
        parts = tuple(Part(f"p{k}", p.name or "part", p.color, mesh=make_mesh(p.vertices, p.triangles))
                      for k, p in enumerate(found.parts))
        nodes = tuple(Node(f"n{k}", n.name or "node", n.transform, n.color, None,
                           tuple(f"n{c}" for c in n.children), None if n.part is None else f"p{n.part}")
                      for k, n in enumerate(found.nodes))
        unit = "mm" if info.name in ("3mf", "glb") else None
        model = Model(name or "model", parts, nodes, f"n{found.root}", unit)
    except ModelError as exc:
        raise ExchangeError(exc.message, "file") from None
    meshes = {f"p{k}": MeshData(p.vertices, p.triangles, None, None, None, None, "imported")
              for k, p in enumerate(found.parts)}
    report = empty_report(info.name, model.name)
    report.update(mesh_summary(scene_from_meshes(model, meshes).flat))
    report.update(unit=unit, faces=0, solids=0, shells=0, curves=0, **tree_counts(model))
    return model, report


def read(data: bytes, info: FormatInfo, name: str | None) -> tuple[Model, dict[str, Any]]:
    """The model and report of ``data`` in format ``info``."""
    model, finish = _read(data, info, name, defer=False)
    return model, finish()


def read_deferred(data: bytes, info: FormatInfo, name: str | None) -> tuple[Model, Callable[[], dict[str, Any]]]:
    """As :func:`read`, the report given later by the callable: inside a sandbox child (a conversion's), a
    large B-rep file's parts are measured by a child of its own meanwhile (:data:`BACKGROUND_FACES`), on the
    other core, while the caller meshes. The callable raises what measuring raised."""
    return _read(data, info, name, defer=in_sandbox())


def _read(data: bytes, info: FormatInfo, name: str | None, defer: bool
          ) -> tuple[Model, Callable[[], dict[str, Any]]]:
    handler = registry.handler(info.name)
    if handler.kind == "model":
        assert handler.read is not None
        model, report = handler.read(data, name)
        return model, lambda: report
    what = f"the {info.name.upper()} reader"
    try:
        if handler.kind == "brep":
            found = isolated(_read_cad, data, info.name, defer, what=what, time_limit=read_time_limit(len(data)))
            model = found["model"] if name is None else found["model"].renamed(name)

            def finish() -> dict[str, Any]:
                try:
                    measured = found["finish"]() if "finish" in found else found
                except SandboxError as exc:  # measuring beside the caller crashed or ran out of time or memory
                    raise ExchangeError(exc.message, "file") from None
                report = empty_report(info.name, model.name)
                report.update(measured["report"])
                report.update(unit=found["unit"], schema=found["schema"], curves=0, parts=measured["parts"],
                              **tree_counts(model))
                return report

            return model, finish
        if handler.read_scene is not None:
            tree = isolated(_read_mesh_tree, data, info.name, what=what, time_limit=read_time_limit(len(data)))
            if isinstance(tree, SceneRead):
                model, report = tree_model(tree, info, name)
                return model, lambda: report
            vertices, triangles = tree
        else:
            vertices, triangles = isolated(_read_mesh, data, info.name, what=what,
                                           time_limit=read_time_limit(len(data)))
    except SandboxError as exc:
        raise ExchangeError(exc.message, "file") from None
    except BridgeError as exc:
        raise ExchangeError(exc.message, "file") from None
    if triangles.shape[0] == 0:
        raise ExchangeError(f"the {info.name.upper()} file holds no triangles (all degenerate)", "file")
    try:
        mesh = make_mesh(vertices, triangles)
    except ModelError as exc:
        raise ExchangeError(exc.message, "file") from None
    unit = "mm" if info.name in ("3mf", "glb") else None
    model = Model.single(name or "model", mesh=mesh, unit=unit)
    report = empty_report(info.name, model.name)
    report.update(mesh_summary(MeshData(vertices, triangles, None, None, None, None, "imported")))
    report.update(unit=unit, faces=0, solids=0, shells=0, curves=0, **tree_counts(model))
    return model, lambda: report
