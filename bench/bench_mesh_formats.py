"""Mesh formats with the document's structure: every writer and reader of ours against trimesh's, side by side.

Two documents: the CAx-IF ``as1`` assembly of the shared corpus (28 nodes, 18
instances of 5 parts, 5 colours), read by OpenCascade's XCAF
(``service.occ.xcaf``) and meshed once per part (``service.exchange.mesh_parts``,
0.05 mm: 3,712 placed triangles), and a large one (:func:`torus_document`: a
57,600-triangle grid torus placed three times in three colours, 172,800 placed
triangles). Each case of :data:`CASES` (GLB, 3MF, OBJ, PLY binary and ASCII,
STL binary and ASCII) is written from the same part meshes:

- ours: the format's registered writer (``registry.handler(fmt).write``) of a
  :class:`service.exchange.scene.MeshScene`;
- trimesh: for GLB, 3MF and OBJ a ``trimesh.Scene`` holding the same node graph
  (one geometry per part and colour, instanced, named nodes with their transforms,
  a PBR material per colour) exported with ``Scene.export``; for PLY and STL
  ``trimesh.exchange.ply.export_ply`` / ``stl.export_stl(_ascii)`` of a fresh flat
  ``Trimesh`` (every instance placed, vertex normals, our PLY's vertex colours);

and our file is read back by both (ours: the registered ``read_scene``, else
``read``, as the import's sandbox runs them, welding excluded; trimesh:
``trimesh.load(..., process=False)``). ``ratio`` is trimesh's time / ours (above 1:
we are faster), the fastest of several runs in CPU time (:data:`CLOCK`); the sizes are printed too. Then the
peak traced memory (``tracemalloc``) of each reader on the large document's files,
a table of what each format must carry of the document in our output and in
trimesh's, and the GLB's bytes per stored triangle against OpenCascade's
``RWGltf_CafWriter`` (the issue's 1.2x bound). ``bench/bench_trimesh_hostile.py``
gives trimesh's readers the files our hostile tests refuse.

Verdicts (issue 13: a piece stays ours only where trimesh is more than 1.5x
slower or misses a feature we need). Ratios trimesh / ours in CPU time, as1 |
tori, the range of two runs (trimesh 5.2.5, the shared 2-core machine at a load of
5 to 12; four earlier runs in wall time gave the same verdicts with ranges twice as wide):

============  ===========================  ==============================================================
piece         ratio (as1 | tori)           verdict
============  ===========================  ==============================================================
GLB write     0.38-0.41 | 2.9              ours: trimesh 2.9x slower on the large document; its vertex
                                           buffer per (part, colour) is 1.32x our bytes
GLB read      0.91-0.96 | 3.8-3.9          ours: trimesh 3.8x slower on the large file, and it reads
                                           coordinates that are not in the upload (a negative accessor
                                           index) and NaN matrices
3MF write     1.26-1.27 | 0.63-0.68        ours: trimesh writes no colours (no basematerials/colorgroup)
3MF read      0.91-1.02 | 0.97-1.00        ours: trimesh keeps indices -1 / past the vertices, NaN
                                           transforms, lets a zip bomb grow memory by 309 MB, and reads
                                           1 of 5 colours and 19 of 28 nodes (ours was 2-3x slower on
                                           the tori until its numbers were parsed in one NumPy call)
OBJ write     0.79-0.81 | 0.54-0.55        ours: trimesh names objects after their (unique) geometry,
                                           so as1's six ``bolt_1`` cannot be written; one material per
                                           object (no ``usemtl`` groups for face colours); 8 decimals
OBJ read      0.85-0.89 | 0.92-0.93        ours: index 0 silently reads the last vertex, infinite
                                           coordinates accepted, no triangle budget, 2.4x peak memory,
                                           objects regrouped by material (5 geometries for 18 objects)
PLY write     1.88-2.15 | 1.39-1.44        ours: float32 positions (ours exact doubles)
PLY ascii     1.35-1.39 | 1.30-1.33        ours: float32 positions
PLY read      24 | 9.3-9.8                 ours: trimesh 9x slower or more
PLY ascii rd  1.71-1.79 | 1.54             ours: trimesh 1.5x slower or more; a negative list count or a
                                           list past the end reads as a triangle
STL write     3.2 | 2.1-2.2                ours: trimesh 2.1x slower or more
STL ascii     1.58-1.64 | 1.65-1.70        ours: trimesh 1.6x slower; one solid (we write a solid per
                                           instance, named)
STL read      58-62 | 9.9-11.5             ours: trimesh 9.9x slower or more; a count that disagrees with
                                           the size reads as an empty mesh
STL ascii rd  1.71-1.72 | 1.19-1.29        ours: 4.1x peak memory (191 MB for a 46 MB file: the whole
                                           text split at once; ours parses 8 MB pieces)
============  ===========================  ==============================================================

``tests/test_trimesh_canaries.py`` holds each missing feature as an
``xfail(strict=True)`` canary, so a trimesh that gains it fails the suite and
the verdict is revisited.
"""

from __future__ import annotations

import io
import os
import tempfile
import time
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import best_time, table
from service.exchange.scene import MeshScene

TOLERANCE = 0.05
#: Readers and writers are timed in this process's CPU seconds: both sides are single-threaded, and the
#: shared machine's load (5 to 12 here) doubles wall times from one run to the next.
CLOCK = time.process_time
#: (row name, format, ASCII): every writer and reader of the mesh formats.
CASES = (("glb", "glb", False), ("3mf", "3mf", False), ("obj", "obj", False), ("ply", "ply", False),
         ("ply ascii", "ply", True), ("stl", "stl", False), ("stl ascii", "stl", True))
#: The large document: a grid torus mesh part (TORUS_GRID quads, two triangles each) placed three times.
TORUS_GRID = (240, 120)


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


def torus_document():  # type: ignore[no-untyped-def]
    """A large document: one grid torus mesh (R = 50, r = 15 mm) placed three times in three colours."""
    from service.model import Model, Node, Part, make_mesh

    rows, columns = TORUS_GRID
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, rows, endpoint=False),
                       np.linspace(0, 2 * np.pi, columns, endpoint=False), indexing="ij")
    vertices = np.stack(((50 + 15 * np.cos(v)) * np.cos(u), (50 + 15 * np.cos(v)) * np.sin(u), 15 * np.sin(v)),
                        axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(rows), np.arange(columns), indexing="ij")
    a, b = i * columns + j, ((i + 1) % rows) * columns + j
    c, d = ((i + 1) % rows) * columns + (j + 1) % columns, i * columns + (j + 1) % columns
    triangles = np.concatenate((np.stack((a, b, c), -1).reshape(-1, 3), np.stack((a, c, d), -1).reshape(-1, 3)))
    part = Part("p0", "torus", mesh=make_mesh(vertices, triangles))
    colors = ((0.8, 0.1, 0.1), (0.1, 0.7, 0.2), (0.2, 0.3, 0.9))
    nodes = [Node("n0", "tori", children=("n1", "n2", "n3"))]
    for k, color in enumerate(colors):
        matrix = np.eye(4)
        matrix[0, 3] = 150.0 * k
        nodes.append(Node(f"n{k + 1}", f"torus_{k + 1}", matrix, color, part="p0"))
    return Model("tori", (part,), tuple(nodes), "n0")


def scene_of(model) -> MeshScene:  # type: ignore[no-untyped-def]
    from service.exchange import ExportOptions, mesh_parts
    from service.exchange.exporting import place_meshes

    parts = mesh_parts(model, ExportOptions(tolerance=TOLERANCE))
    return MeshScene(model, parts.meshes, place_meshes(model, parts))


def flat_trimesh(scene: MeshScene) -> Any:
    """``scene.flat`` as a fresh trimesh.Trimesh (vertex normals, and vertex colours as our PLY writes them)."""
    import trimesh

    from service.exchange.ply import vertex_colors

    return trimesh.Trimesh(scene.flat.vertices, scene.flat.triangles, vertex_normals=scene.flat.normals,
                           vertex_colors=vertex_colors(scene), process=False)


def trimesh_write(name: str, peer: Any, scene: MeshScene) -> bytes:
    """trimesh's writer of row ``name``: the Scene's export for the formats with a tree, the exchange
    module's function of a fresh flat Trimesh (its normals not cached yet) for PLY and STL."""
    from trimesh.exchange import ply, stl

    if name in ("glb", "3mf", "obj"):
        data = peer.export(file_type=name)
        return data.encode("utf-8") if isinstance(data, str) else bytes(data)
    flat = flat_trimesh(scene)
    if name.startswith("ply"):
        return ply.export_ply(flat, encoding="ascii" if name.endswith("ascii") else "binary")
    return stl.export_stl_ascii(flat).encode("ascii") if name.endswith("ascii") else stl.export_stl(flat)


def ours_read(data: bytes, fmt: str) -> Any:
    """Our reader of ``fmt`` as the import's sandbox runs it: the tree for GLB, 3MF and OBJ, else the triangles."""
    from service.exchange import registry

    handler = registry.handler(fmt)
    if handler.read_scene is not None:
        found = handler.read_scene(data)
        if found is not None:
            return found
    assert handler.read is not None
    return handler.read(data)


def trimesh_read(data: bytes, fmt: str) -> Any:
    import trimesh

    tree = fmt in ("glb", "3mf", "obj")
    return trimesh.load(io.BytesIO(data), file_type=fmt, force="scene" if tree else "mesh", process=False)


def speed_table(label: str, scene: MeshScene, repeat: int) -> None:
    """Writers and readers of every case, ours and trimesh's in turn; the fastest of ``repeat`` runs."""
    from service.exchange import ExportOptions, registry

    peer = trimesh_scene(scene)
    print(f"\n{label}: {len(scene.model.nodes)} nodes, {len(scene.placed())} instances, {len(scene.model.parts)} "
          f"parts, {scene.flat.triangles.shape[0]} placed triangles (best of {repeat}, CPU ms; ratio = trimesh / ours)")
    rows = []
    for name, fmt, ascii in CASES:
        options = ExportOptions(tolerance=TOLERANCE, ascii=ascii)
        write = registry.handler(fmt).write
        assert write is not None
        ours_data, theirs_data = write(scene, options).data, trimesh_write(name, peer, scene)
        ours_w = best_time(partial(write, scene, options), repeat=repeat, budget=30.0, clock=CLOCK)
        theirs_w = best_time(partial(trimesh_write, name, peer, scene), repeat=repeat, budget=30.0, clock=CLOCK)
        ours_r = best_time(partial(ours_read, ours_data, fmt), repeat=repeat, budget=30.0, clock=CLOCK)
        theirs_r = best_time(partial(trimesh_read, ours_data, fmt), repeat=repeat, budget=30.0, clock=CLOCK)
        rows.append((name, f"{ours_w * 1e3:.1f}", f"{theirs_w * 1e3:.1f}", f"{theirs_w / ours_w:.2f}",
                     f"{ours_r * 1e3:.1f}", f"{theirs_r * 1e3:.1f}", f"{theirs_r / ours_r:.2f}",
                     f"{len(ours_data)}", f"{len(theirs_data)}"))
    table(rows, ("format", "write ms", "trimesh ms", "ratio", "read ms", "trimesh ms", "ratio", "bytes",
                 "trimesh bytes"))


def _3mf_counts(data: bytes) -> dict[str, int]:
    import re
    import zipfile

    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        name = next(n for n in archive.namelist() if n.endswith(".model"))
        text = archive.read(name).decode("utf-8")
    return {tag: len(re.findall(rf"<(?:\w+:)?{tag}[\s>/]", text))
            for tag in ("object", "component", "item", "basematerials", "colorgroup")}


def feature_table(scene: MeshScene) -> None:
    """What each format must carry of the document, in our output and in trimesh's (written from the same
    scene), and what trimesh's reader gets back from our file."""
    import pygltflib
    import trimesh
    from trimesh.exchange.obj import export_obj

    from service.exchange import ExportOptions, registry

    model = scene.model
    peer = trimesh_scene(scene)
    colors = {c for c in (i.color for i in model.instances()) if c is not None}
    print(f"\nfeatures of {model.name}: {len(model.nodes)} nodes, {len(scene.placed())} instances, "
          f"{len(model.parts)} parts, {len(colors)} instance colours")

    def ours(fmt: str, ascii: bool = False) -> bytes:
        write = registry.handler(fmt).write
        assert write is not None
        return write(scene, ExportOptions(tolerance=TOLERANCE, ascii=ascii)).data

    def glb_facts(data: bytes) -> str:
        gltf = pygltflib.GLTF2.load_from_bytes(data)
        named = sum(1 for n in gltf.nodes if n.name)
        return f"{named} named nodes, {len(gltf.meshes)} meshes, {len(gltf.materials)} materials"

    rows = [("glb write", "node per instance with names, a mesh per part, a material per colour",
             glb_facts(ours("glb")), glb_facts(trimesh_write("glb", peer, scene)))]
    counts = _3mf_counts(ours("3mf"))
    theirs = _3mf_counts(trimesh_write("3mf", peer, scene))
    rows.append(("3mf write", "components, build items, colour groups / basematerials",
                 ", ".join(f"{v} {k}" for k, v in counts.items()), ", ".join(f"{v} {k}" for k, v in theirs.items())))
    written = registry.handler("obj").write(scene, ExportOptions(tolerance=TOLERANCE))  # type: ignore[misc]
    text, files = export_obj(peer, return_texture=True, include_normals=True)
    node_names = {n.name for n in model.nodes}

    def obj_facts(obj: str, mtl: bytes | None) -> str:
        objects = [line[2:] for line in obj.splitlines() if line.startswith("o ")]
        usemtl = sum(1 for line in obj.splitlines() if line.startswith("usemtl "))
        materials = 0 if mtl is None else mtl.count(b"newmtl")
        return (f"{len(objects)} o ({sum(1 for o in objects if o in node_names)} node names), {usemtl} usemtl, "
                f"MTL of {materials} materials")

    rows.append(("obj write", "an o per instance named like its node, usemtl per colour, MTL",
                 obj_facts(written.data.decode(), written.companions.get("mtl")),
                 obj_facts(text, next((v for k, v in files.items() if k.endswith(".mtl")), None))))

    def ply_facts(data: bytes) -> str:
        header = data[:data.index(b"end_header")].decode("ascii")
        return (f"vertex colours: {'property uchar red' in header}, "
                f"double positions: {'property double x' in header}")

    rows.append(("ply write", "vertex colours, double positions", ply_facts(ours("ply")),
                 ply_facts(trimesh_write("ply", peer, scene))))

    def solids(data: bytes) -> str:
        return f"{sum(1 for line in data.splitlines() if line.startswith(b'solid '))} solids"

    rows.append(("stl ascii write", "a solid per instance named like its node", solids(ours("stl", True)),
                 solids(trimesh_write("stl ascii", peer, scene))))
    # readers: what trimesh's reader gets out of OUR file, against what our reader keeps
    loaded: Any = trimesh.load(io.BytesIO(ours("glb")), file_type="glb", force="scene")
    found = ours_read(ours("glb"), "glb")
    rows.append(("glb read", "nodes, names, instanced meshes, colours",
                 f"{len(found.nodes)} nodes, {len(found.parts)} parts",
                 f"{len(loaded.graph.nodes)} nodes, {len(loaded.geometry)} geometries"))
    loaded = trimesh.load(io.BytesIO(ours("3mf")), file_type="3mf", force="scene")
    found = ours_read(ours("3mf"), "3mf")
    rows.append(("3mf read", "components as nodes, colours",
                 f"{len(found.nodes)} nodes, {len(found.parts)} parts, "
                 f"{len({p.color for p in found.parts} | {n.color for n in found.nodes} - {None})} colours",
                 f"{len(loaded.graph.nodes)} nodes, {len(loaded.geometry)} geometries, "
                 f"{len({tuple(g.visual.main_color[:3]) for g in loaded.geometry.values()})} colours"))
    loaded = trimesh.load(io.BytesIO(written.data), file_type="obj", force="scene")
    found = ours_read(written.data, "obj")
    rows.append(("obj read", "an o object per part, named",
                 f"{len(found.parts)} parts ({sum(p.name in node_names for p in found.parts)} node names)",
                 f"{len(loaded.geometry)} geometries ({sum(g in node_names for g in loaded.geometry)} "
                 "node names)"))
    loaded = trimesh.load(io.BytesIO(ours("ply")), file_type="ply", process=False)
    rows.append(("ply read", "positions and triangles (colours are not imported)", "positions, triangles",
                 f"positions, triangles, {loaded.visual.kind} colours"))
    loaded = trimesh.load(io.BytesIO(ours("stl", True)), file_type="stl", force="scene", process=False)
    rows.append(("stl ascii read", "triangles (solid names are not imported)", "triangles",
                 f"{len(loaded.geometry)} geometries"))
    table(rows, ("what", "the document needs", "ours", "trimesh"))


#: The peak of memory traced (Python objects and NumPy arrays, ``tracemalloc``) while a child process reads a
#: file (ours or trimesh's reader, warmed up on another file first), in bytes; the file's bytes are not counted.
_MEMORY_CHILD = """
import sys, tracemalloc
from bench.bench_mesh_formats import ours_read, trimesh_read
reader = ours_read if sys.argv[1] == "ours" else trimesh_read
reader(open(sys.argv[2], "rb").read(), sys.argv[4])
data = open(sys.argv[3], "rb").read()
tracemalloc.start()
reader(data, sys.argv[4])
print(tracemalloc.get_traced_memory()[1])
"""


def memory_table(scene: MeshScene, small: MeshScene) -> None:
    """Peak memory of each reader (traced, a fresh process each, warmed up on the small document's file) reading
    the large document's file: its result and what it holds on the way."""
    import subprocess
    import sys

    from service.exchange import ExportOptions, registry

    rows = []
    with tempfile.TemporaryDirectory() as name:
        for row, fmt, ascii in CASES:
            options = ExportOptions(tolerance=TOLERANCE, ascii=ascii)
            write = registry.handler(fmt).write
            assert write is not None
            paths = [Path(name) / f"warm.{fmt}", Path(name) / f"large.{fmt}"]
            paths[0].write_bytes(write(small, options).data)
            paths[1].write_bytes(write(scene, options).data)
            growth = []
            for reader in ("ours", "trimesh"):
                done = subprocess.run([sys.executable, "-c", _MEMORY_CHILD, reader, *map(str, paths), fmt],
                                      capture_output=True, text=True, check=True,
                                      cwd=Path(__file__).resolve().parents[1])
                growth.append(int(done.stdout.split()[-1]))
            rows.append((row, f"{paths[1].stat().st_size / 1024**2:.1f}", f"{growth[0] / 1024**2:.0f}",
                         f"{growth[1] / 1024**2:.0f}", f"{growth[1] / max(growth[0], 1):.2f}"))
    print("\npeak traced memory reading the large document's file (MB; fresh processes; ratio = trimesh / ours)")
    table(rows, ("format", "file MB", "ours MB", "trimesh MB", "ratio"))


def main() -> None:
    from service.exchange import ExportOptions, registry

    model, path = as1_document()
    as1 = scene_of(model)
    speed_table("as1 (0.05 mm)", as1, repeat=7)
    tori = scene_of(torus_document())
    speed_table("three tori (large)", tori, repeat=3)
    memory_table(tori, as1)
    feature_table(as1)
    with tempfile.TemporaryDirectory() as directory:
        theirs = occ_glb(path, directory)
    ours = registry.handler("glb").write(as1, ExportOptions(tolerance=TOLERANCE)).data  # type: ignore[misc]
    per_ours, per_theirs = len(ours) / stored_triangles(ours), len(theirs) / stored_triangles(theirs)
    print(f"\nGLB bytes per stored triangle: ours {per_ours:.1f}, RWGltf_CafWriter {per_theirs:.1f}: "
          f"{per_ours / per_theirs:.2f}x (goal <= 1.2x: {'met' if per_ours <= 1.2 * per_theirs else 'MISSED'})")


if __name__ == "__main__":
    main()
