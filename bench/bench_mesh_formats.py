"""Mesh formats with the document's structure: our writers and readers against trimesh's, side by side.

The document is the CAx-IF ``as1`` assembly of the shared corpus (28 nodes,
18 instances of 5 parts, 5 colours), read by OpenCascade's XCAF
(``service.occ.xcaf``) and meshed once per part (``service.exchange.mesh_parts``,
0.05 mm). Each format is then written from the same part meshes:

- ours: the format's ``write_file`` of a :class:`service.exchange.scene.MeshScene`;
- trimesh: a ``trimesh.Scene`` holding the same node graph (one geometry per
  part, instanced, named nodes with their transforms, a PBR material per
  colour), exported with ``Scene.export(file_type=...)``.

and read back (ours: ``import_model`` without the sandbox fork, i.e. the
format's reader, welding and the document; trimesh: ``trimesh.load(...,
force="scene")``). ``ratio`` is trimesh's time / ours (above 1: we are
faster); the sizes are printed too. The GLB's bytes per stored triangle are
compared with OpenCascade's ``RWGltf_CafWriter`` on the same assembly meshed
by BRepMesh at the same tolerance (the issue's 1.2x bound).
"""

from __future__ import annotations

import io
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import best_time, table

TOLERANCE = 0.05
WRITTEN = ("glb", "3mf", "obj", "ply", "stl")


def as1_document():  # type: ignore[no-untyped-def]
    from service.model import Model, Node, Part
    from service.occ.bridge import brep_to_bytes
    from service.occ.xcaf import read_xcaf

    corpus = Path(os.environ.get("KNOTWORK_CORPUS", Path(__file__).resolve().parents[2] / "shared" / "corpus"))
    path = corpus / "cax-if_as1-oc-214.stp"
    document = read_xcaf(path.read_bytes(), "step")
    parts = tuple(Part(f"p{k}", p.name or "part", p.color, p.face_colors, brep=brep_to_bytes(p.shape))
                  for k, p in enumerate(document.parts))
    nodes = tuple(Node(f"n{k}", n.name or "node", n.transform, n.color, n.layer, tuple(f"n{c}" for c in n.children),
                       None if n.part is None else f"p{n.part}", n.product) for k, n in enumerate(document.nodes))
    return Model("as1", parts, nodes, f"n{document.root}", document.unit), path


def trimesh_scene(scene) -> Any:  # type: ignore[no-untyped-def]
    """The same document as a trimesh.Scene: a geometry per (part, colour), named nodes, local transforms."""
    import trimesh
    from trimesh.visual.material import PBRMaterial

    from service.exchange.scene import triangle_colors

    model = scene.model
    out = trimesh.Scene()
    geometry: dict[tuple[str, Any], str] = {}
    for node in model.nodes:
        parent = model.parent(node.id)
        name = f"{node.name}#{node.id}"
        parent_name = None if parent is None else f"{model.node(parent).name}#{parent}"
        if node.part is None or node.part not in scene.meshes:
            out.graph.update(frame_to=name, frame_from=parent_name or out.graph.base_frame,
                             matrix=np.asarray(node.transform))
            continue
        mesh = scene.meshes[node.part]
        color = next((i.color for i in model.instances() if i.path[-1] == node.id), None)
        key = (node.part, color)
        if key not in geometry:
            groups = triangle_colors(model.part(node.part), mesh, color)
            shown = groups[0][0]
            material = PBRMaterial(baseColorFactor=[*(shown or (1.0, 1.0, 1.0)), 1.0], metallicFactor=0.0,
                                   roughnessFactor=0.6)
            geometry[key] = f"{model.part(node.part).name}#{len(geometry)}"
            out.add_geometry(trimesh.Trimesh(mesh.vertices, mesh.triangles, vertex_normals=mesh.normals,
                                             visual=trimesh.visual.TextureVisuals(material=material), process=False),
                             geom_name=geometry[key], node_name=name, parent_node_name=parent_name,
                             transform=np.asarray(node.transform))
        else:
            out.graph.update(frame_to=name, frame_from=parent_name or out.graph.base_frame,
                             matrix=np.asarray(node.transform), geometry=geometry[key])
    return out


def stored_triangles(data: bytes) -> int:
    import pygltflib

    gltf = pygltflib.GLTF2.load_from_bytes(data)
    accessors = {p.indices for mesh in gltf.meshes for p in mesh.primitives if p.indices is not None}
    return sum(gltf.accessors[a].count // 3 for a in accessors)


def occ_glb(path: Path, directory: str) -> bytes:
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.Message import Message_ProgressRange
    from OCP.RWGltf import RWGltf_CafWriter
    from OCP.STEPCAFControl import STEPCAFControl_Reader
    from OCP.TCollection import TCollection_AsciiString, TCollection_ExtendedString
    from OCP.TColStd import TColStd_IndexedDataMapOfStringString
    from OCP.TDF import TDF_LabelSequence
    from OCP.TDocStd import TDocStd_Document
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    document = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    reader = STEPCAFControl_Reader()
    reader.SetColorMode(True)
    reader.SetNameMode(True)
    reader.ReadFile(str(path))
    reader.Transfer(document)
    shapes = XCAFDoc_DocumentTool.ShapeTool_s(document.Main())
    free = TDF_LabelSequence()
    shapes.GetFreeShapes(free)
    for k in range(1, free.Length() + 1):
        BRepMesh_IncrementalMesh(shapes.GetShape_s(free.Value(k)), TOLERANCE, False, 0.5, True)
    out = os.path.join(directory, "occ.glb")
    RWGltf_CafWriter(TCollection_AsciiString(out), True).Perform(
        document, TColStd_IndexedDataMapOfStringString(), Message_ProgressRange())
    return Path(out).read_bytes()


def main() -> None:
    import trimesh

    from service.exchange import ExportOptions, mesh_parts, registry
    from service.exchange.exporting import place_meshes
    from service.exchange.formats import FORMATS
    from service.exchange.importing import _read_mesh, _read_mesh_tree, tree_model
    from service.exchange.scene import MeshScene, SceneRead

    model, path = as1_document()
    options = ExportOptions(tolerance=TOLERANCE)
    parts = mesh_parts(model, options)
    scene = MeshScene(model, parts.meshes, place_meshes(model, parts))
    peer = trimesh_scene(scene)
    print(f"as1: {len(model.nodes)} nodes, {sum(1 for _ in model.instances())} instances, {len(model.parts)} parts, "
          f"{scene.flat.triangles.shape[0]} placed triangles")
    rows = []
    for fmt in WRITTEN:
        handler = registry.handler(fmt)
        assert handler.write is not None
        ours_data = handler.write(scene, options).data
        theirs_data = peer.export(file_type=fmt)
        ours_write = best_time(lambda h=handler: h.write(scene, options), repeat=5, budget=20.0)
        theirs_write = best_time(lambda f=fmt: peer.export(file_type=f), repeat=5, budget=20.0)

        def ours_read(data: bytes = ours_data, name: str = fmt) -> None:
            if registry.handler(name).read_scene is not None:
                found = _read_mesh_tree(data, name)
                if isinstance(found, SceneRead):
                    tree_model(found, FORMATS[name], None)
                    return
            _read_mesh(data, name)

        ours_read_time = best_time(ours_read, repeat=5, budget=20.0)
        theirs_read = best_time(lambda d=ours_data, f=fmt: trimesh.load(io.BytesIO(d), file_type=f, force="scene"),
                                repeat=5, budget=20.0)
        rows.append((fmt, f"{ours_write * 1e3:.1f}", f"{theirs_write * 1e3:.1f}", f"{theirs_write / ours_write:.2f}",
                     f"{ours_read_time * 1e3:.1f}", f"{theirs_read * 1e3:.1f}", f"{theirs_read / ours_read_time:.2f}",
                     f"{len(ours_data)}", f"{len(theirs_data)}"))
    table(rows, ("format", "write ms", "trimesh ms", "ratio", "read ms", "trimesh ms", "ratio", "bytes",
                 "trimesh bytes"))
    with tempfile.TemporaryDirectory() as directory:
        theirs = occ_glb(path, directory)
    ours = registry.handler("glb").write(scene, options).data  # type: ignore[misc]
    per_ours, per_theirs = len(ours) / stored_triangles(ours), len(theirs) / stored_triangles(theirs)
    print(f"\nGLB bytes per stored triangle: ours {per_ours:.1f}, RWGltf_CafWriter {per_theirs:.1f}: "
          f"{per_ours / per_theirs:.2f}x (goal <= 1.2x: {'met' if per_ours <= 1.2 * per_theirs else 'MISSED'})")


if __name__ == "__main__":
    main()
