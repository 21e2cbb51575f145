"""Mesh formats with the document's structure (issue 13): GLB node trees, 3MF components, OBJ groups, STL/PLY flat.

Oracles
-------
- The Khronos glTF-Validator (npm ``gltf-validator``, run through node by
  ``tests/validate_gltf.js``): 0 errors on every GLB written.
- Independent readers of what is written: pygltflib (the GLB's JSON and
  buffers), trimesh (scenes with shared geometry), lib3mf (the 3MF's objects,
  components, build items and colour groups).
- The document itself: node names, parents, world transforms, effective
  colours (:meth:`service.model.Model.instances`) and its part meshes.
- OpenCascade's XCAF read of the CAx-IF assemblies (``service.occ.xcaf``:
  28 nodes, 18 instances, 5 colours for as1) and OpenCascade's exact box of
  each located prototype (``BRepBndLib.AddOptimal``) against each instance's
  written vertices.
- ``RWGltf_CafWriter``'s GLB of the same assembly: our file's bytes per
  stored triangle at most 1.2x OpenCascade's.
"""

from __future__ import annotations

import io
import json
import re
import shutil
import struct
import subprocess
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pygltflib
import pytest
import trimesh
from hypothesis import HealthCheck, Phase, given, settings
from shared_corpus import CORPUS
from strategies import documents

from service.exchange import ExportOptions, export_model
from service.exchange.gltf import Z_UP_TO_Y_UP
from service.model import Color, Model, Node, Part, make_mesh

REPO = Path(__file__).resolve().parents[1]
VALIDATOR = REPO / "node_modules" / "gltf-validator"
AS1 = ["cax-if_as1-oc-214.stp", "cax-if_as1-tu-203.stp", "cax-if_as1_pe_203.stp"]
ASSEMBLIES = [*AS1, "cax-if_io1-cm-214.stp", "cax-if_io1-tu-203.stp", "cax-if_dm1-id-214.stp",
              "cax-if_sg1-c5-214.stp"]
COARSE = ExportOptions(tolerance=0.05)
#: Random documents place parts up to 500 mm apart, scaled up to 25.4: a tolerance relative to their size.
RELATIVE = ExportOptions(tolerance=0.002, relative=True)
#: Each example exports (and validates) a whole document: Hypothesis's shrinking would take minutes.
FAST = (Phase.explicit, Phase.reuse, Phase.generate)


# -- helpers ----------------------------------------------------------------------------------------


def validate(tmp_path: Path, data: bytes) -> dict:
    """The glTF-Validator's report of GLB ``data`` (errors, warnings, the error and warning messages)."""
    if shutil.which("node") is None or not VALIDATOR.is_dir():
        pytest.fail("the glTF-Validator needs node and `npm ci` (package.json devDependencies)")
    path = tmp_path / "validated.glb"
    path.write_bytes(data)
    done = subprocess.run(["node", str(REPO / "tests" / "validate_gltf.js"), str(path)], capture_output=True,
                          text=True, timeout=120, check=True)
    return json.loads(done.stdout.splitlines()[-1])


def linear(channel: float) -> float:
    return channel / 12.92 if channel <= 0.04045 else ((channel + 0.055) / 1.055) ** 2.4


def gltf_local(node: pygltflib.Node) -> np.ndarray:
    """The local (4, 4) matrix of a pygltflib node (TRS or matrix), written independently of service/."""
    if node.matrix is not None:
        return np.array(node.matrix, dtype=float).reshape(4, 4).T
    x, y, z, w = node.rotation or [0.0, 0.0, 0.0, 1.0]
    rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    matrix = np.eye(4)
    matrix[:3, :3] = rotation * np.array(node.scale or [1.0, 1.0, 1.0])
    matrix[:3, 3] = node.translation or [0.0, 0.0, 0.0]
    return matrix


def gltf_walk(gltf: pygltflib.GLTF2) -> list[tuple[int, np.ndarray, int | None]]:
    """``(node index, world matrix in CAD Z-up, parent index)`` depth first from the scene's roots."""
    back = np.eye(4)
    back[:3, :3] = Z_UP_TO_Y_UP.T
    out = []
    stack = [(root, back, None) for root in reversed(gltf.scenes[gltf.scene].nodes)]
    while stack:
        index, parent, up = stack.pop()
        node = gltf.nodes[index]
        world = parent @ gltf_local(node)
        out.append((index, world, up))
        stack.extend((child, world, index) for child in reversed(node.children or []))
    # Y-up world -> CAD: the rotation back on the left; the positions are rotated on the right.
    rotate = np.eye(4)
    rotate[:3, :3] = Z_UP_TO_Y_UP
    return [(i, w @ rotate, p) for i, w, p in out]


def accessor_array(gltf: pygltflib.GLTF2, index: int) -> np.ndarray:
    accessor = gltf.accessors[index]
    view = gltf.bufferViews[accessor.bufferView]
    blob = gltf.binary_blob()
    dtype = {5126: "<f4", 5125: "<u4", 5123: "<u2"}[accessor.componentType]
    width = {"VEC3": 3, "SCALAR": 1}[accessor.type]
    start = view.byteOffset + (accessor.byteOffset or 0)
    return np.frombuffer(blob, dtype=dtype, count=accessor.count * width, offset=start).reshape(accessor.count, width)


def stored_triangles(gltf: pygltflib.GLTF2) -> int:
    """Triangles stored in the buffer: each index accessor counted once, however many meshes use it."""
    accessors = {p.indices for mesh in gltf.meshes for p in mesh.primitives if p.mode in (None, 4)}
    return sum(gltf.accessors[a].count // 3 for a in accessors)


def material_color(gltf: pygltflib.GLTF2, index: int) -> tuple[float, float, float] | None:
    material = gltf.materials[index]
    if material.name == "default":
        return None
    return tuple(material.pbrMetallicRoughness.baseColorFactor[:3])


def expected_colors(part: Part, color: Color | None, face_index: np.ndarray | None) -> set:
    """The linear colours an instance's primitives must show: face colours, else the instance colour."""
    shown: set = set()
    faces = range(len(part.face_colors)) if face_index is None else sorted(set(face_index.tolist()))
    if not part.face_colors:
        return {None if color is None else tuple(linear(c) for c in color)}
    for face in faces:
        c = part.face_colors[face] if face < len(part.face_colors) else None
        c = c if c is not None else color
        shown.add(None if c is None else tuple(linear(v) for v in c))
    return shown


def check_glb_tree(model: Model, data: bytes) -> pygltflib.GLTF2:
    """The GLB holds the document: nodes, names, parents, world transforms, one mesh's data per part, colours."""
    gltf = pygltflib.GLTF2.load_from_bytes(data)
    walk = gltf_walk(gltf)
    assert len(gltf.nodes) == len(model.nodes) == len(walk)
    assert [gltf.nodes[i].name for i, _, _ in walk] == [node.name for node in model.nodes]
    parents = [model.parent(node.id) for node in model.nodes]
    by_id = {node.id: k for k, node in enumerate(model.nodes)}
    assert [None if p is None else walk[by_id[p]][0] for p in parents] == [p for _, _, p in walk]
    worlds = {model.nodes[k].id: w for k, (_, w, _) in enumerate(walk)}
    positions_of_part: dict[str, set[int]] = {}
    for instance in model.instances():
        node_id = instance.path[-1]
        np.testing.assert_allclose(worlds[node_id], instance.transform, atol=1e-9 * max(1.0, np.abs(
            instance.transform).max()))
        node = gltf.nodes[walk[by_id[node_id]][0]]
        if node.mesh is None:
            continue
        primitives = gltf.meshes[node.mesh].primitives
        positions_of_part.setdefault(instance.part.id, set()).update(p.attributes.POSITION for p in primitives)
        shown = {material_color(gltf, p.material) for p in primitives}
        expected = expected_colors(instance.part, instance.color, None)
        assert shown <= expected, (node.name, shown, expected)
    # One set of vertex data per part, shared by every instance of it.
    assert all(len(ids) == 1 for ids in positions_of_part.values())
    assert len({next(iter(ids)) for ids in positions_of_part.values()}) == len(positions_of_part)
    return gltf


def cube_mesh(size: float = 1.0):
    box = trimesh.creation.box((size, size, size))
    return make_mesh(np.asarray(box.vertices), np.asarray(box.faces))


# -- GLB: random documents --------------------------------------------------------------------------


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow], phases=FAST)
@given(documents(max_depth=3))
def test_glb_of_random_documents_keeps_the_tree_and_validates(tmp_path_factory, model: Model) -> None:
    tmp_path = tmp_path_factory.mktemp("glb")
    result = export_model(model, "glb", RELATIVE)
    report = validate(tmp_path, result.data)
    assert report["errors"] == 0, report["issues"]
    gltf = check_glb_tree(model, result.data)
    # trimesh reads the same scene: one geometry per glTF mesh (a part, or a part in an instance's colour).
    scene = trimesh.load(io.BytesIO(result.data), file_type="glb", force="scene")
    assert len(scene.geometry) == len(gltf.meshes)
    assert len(scene.graph.nodes_geometry) == sum(1 for _ in model.instances())
    assert gltf.accessors[gltf.meshes[0].primitives[0].attributes.POSITION].componentType == 5126


def test_glb_mesh_parts_shared_colours_and_face_colours(tmp_path: Path) -> None:
    """Two parts, one placed three times with instance colours; face colours give primitives per colour."""
    from geometry import primitives

    faces = (primitives.sphere(1.0), primitives.sphere(2.0, (5.0, 0.0, 0.0)))
    red, blue, green = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.5, 0.0)
    parts = (Part("p0", "cube", red, mesh=cube_mesh(2.0)),
             Part("p1", "spheres", None, face_colors=(green, None), faces=faces))
    shift = np.eye(4)
    shift[:3, 3] = (10.0, 0.0, 0.0)
    scaled = np.diag([2.0, 2.0, 2.0, 1.0])
    scaled[:3, 3] = (20.0, 0.0, 0.0)
    far = np.eye(4)
    far[:3, 3] = (0.0, 30.0, 0.0)
    nodes = (Node("n0", "top", children=("n1", "n2", "n3", "n4")),
             Node("n1", "cube 1", part="p0"), Node("n2", "cube 2", shift, part="p0"),
             Node("n3", "cube blue", scaled, blue, part="p0"), Node("n4", "spheres", far, blue, part="p1"))
    model = Model("doc", parts, nodes)
    result = export_model(model, "glb", COARSE)
    assert validate(tmp_path, result.data)["errors"] == 0
    gltf = check_glb_tree(model, result.data)
    colors = {material_color(gltf, k) for k in range(len(gltf.materials))}
    assert colors == {tuple(linear(c) for c in color) for color in (red, blue, green)}
    # The cube's vertex data once, for three instances; the blue one has its own glTF mesh over it.
    cube_nodes = [n for n in gltf.nodes if n.name.startswith("cube")]
    assert len({n.mesh for n in cube_nodes}) == 2
    assert len({gltf.meshes[n.mesh].primitives[0].attributes.POSITION for n in cube_nodes}) == 1
    spheres = gltf.meshes[next(n.mesh for n in gltf.nodes if n.name == "spheres")]
    assert {material_color(gltf, p.material) for p in spheres.primitives} == {
        tuple(linear(c) for c in green), tuple(linear(c) for c in blue)}
    # Indexed shared vertices: uint16 indices below 65,536 vertices, unit float32 normals.
    primitive = gltf.meshes[cube_nodes[0].mesh].primitives[0]
    assert gltf.accessors[primitive.indices].componentType == 5123
    normals = accessor_array(gltf, primitive.attributes.NORMAL)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-6)


# -- GLB: the CAx-IF assemblies ---------------------------------------------------------------------


@cache
def corpus_document(name: str):
    """The XCAF document OpenCascade reads (service.occ.xcaf) and the Model of it (B-rep parts)."""
    from service.occ.bridge import brep_to_bytes
    from service.occ.xcaf import read_xcaf

    path = CORPUS / name
    if not path.is_file():
        pytest.skip(f"corpus file {path} is absent")
    document = read_xcaf(path.read_bytes(), "step")
    parts = tuple(Part(f"p{k}", part.name or "part", part.color, part.face_colors, brep=brep_to_bytes(part.shape))
                  for k, part in enumerate(document.parts))
    nodes = tuple(Node(f"n{k}", node.name or "node", node.transform, node.color, node.layer,
                       tuple(f"n{c}" for c in node.children), None if node.part is None else f"p{node.part}",
                       node.product) for k, node in enumerate(document.nodes))
    return document, Model(Path(name).stem, parts, nodes, f"n{document.root}", document.unit)


@cache
def corpus_export(name: str, fmt: str) -> bytes:
    return export_model(corpus_document(name)[1], fmt, COARSE).data


def exact_box(shape, matrix: np.ndarray) -> np.ndarray:
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib
    from OCP.TopLoc import TopLoc_Location

    from service.occ.xcaf import similarity, similarity_trsf

    scale, rotation, translation = similarity(matrix)
    assert scale == pytest.approx(1.0)
    located = shape.Moved(TopLoc_Location(similarity_trsf(1.0, rotation, translation)))
    box = Bnd_Box()
    BRepBndLib.AddOptimal_s(located, box, False, False)
    return np.array(box.Get()).reshape(2, 3)


@pytest.mark.parametrize("name", ASSEMBLIES)
def test_corpus_assembly_to_glb_keeps_what_xcaf_reads(name: str, tmp_path: Path) -> None:
    document, model = corpus_document(name)
    data = corpus_export(name, "glb")
    assert validate(tmp_path, data)["errors"] == 0
    gltf = check_glb_tree(model, data)
    xcaf_instances = list(document.instances())
    assert len(gltf.nodes) == len(document.nodes)
    # Transforms and colours against XCAF's own walk; each instance's box against OCC's exact box.
    walk = gltf_walk(gltf)
    index_of = {node.id: k for k, node in enumerate(model.nodes)}
    for ours, theirs in zip(model.instances(), xcaf_instances, strict=True):
        np.testing.assert_allclose(ours.transform, theirs.transform, atol=1e-9)
        assert ours.color == theirs.color
        node = gltf.nodes[walk[index_of[ours.path[-1]]][0]]
        if node.mesh is None:
            continue
        world = walk[index_of[ours.path[-1]]][1]
        position = gltf.meshes[node.mesh].primitives[0].attributes.POSITION
        local = accessor_array(gltf, position).astype(float) @ Z_UP_TO_Y_UP  # back to the part's Z-up frame
        placed = local @ world[:3, :3].T + world[:3, 3]
        box = np.array([placed.min(axis=0), placed.max(axis=0)])
        exact = exact_box(document.parts[theirs.part].shape, theirs.transform)
        np.testing.assert_allclose(box, exact, atol=COARSE.tolerance + 1e-3, err_msg=node.name)


def test_as1_glb_counts(tmp_path: Path) -> None:
    """as1: 28 nodes, 18 instances, 5 part meshes stored once, 5 colours (what OpenCascade reads)."""
    document, model = corpus_document("cax-if_as1-oc-214.stp")
    gltf = pygltflib.GLTF2.load_from_bytes(corpus_export("cax-if_as1-oc-214.stp", "glb"))
    assert len(gltf.nodes) == 28
    assert sum(1 for n in gltf.nodes if n.mesh is not None) == 18
    assert len({p.attributes.POSITION for m in gltf.meshes for p in m.primitives}) == len(document.parts) == 5
    assert len({i.color for i in document.instances()}) == len(gltf.materials) == 5


def test_as1_glb_size_per_triangle_against_rwgltf(tmp_path: Path) -> None:
    """Bytes per stored triangle at most 1.2x OpenCascade's RWGltf_CafWriter (issue 13)."""
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.Message import Message_ProgressRange
    from OCP.RWGltf import RWGltf_CafWriter
    from OCP.STEPCAFControl import STEPCAFControl_Reader
    from OCP.TCollection import TCollection_AsciiString, TCollection_ExtendedString
    from OCP.TColStd import TColStd_IndexedDataMapOfStringString
    from OCP.TDF import TDF_LabelSequence
    from OCP.TDocStd import TDocStd_Document
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    name = "cax-if_as1-oc-214.stp"
    corpus_document(name)
    occ = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    reader = STEPCAFControl_Reader()
    reader.SetColorMode(True)
    reader.SetNameMode(True)
    reader.ReadFile(str(CORPUS / name))
    assert reader.Transfer(occ)
    shapes = XCAFDoc_DocumentTool.ShapeTool_s(occ.Main())
    free = TDF_LabelSequence()
    shapes.GetFreeShapes(free)
    for k in range(1, free.Length() + 1):
        BRepMesh_IncrementalMesh(shapes.GetShape_s(free.Value(k)), COARSE.tolerance, False,
                                 COARSE.angular_tolerance, True)
    path = tmp_path / "occ.glb"
    assert RWGltf_CafWriter(TCollection_AsciiString(str(path)), True).Perform(
        occ, TColStd_IndexedDataMapOfStringString(), Message_ProgressRange())
    theirs = pygltflib.GLTF2.load_from_bytes(path.read_bytes())
    data = corpus_export(name, "glb")
    ours = pygltflib.GLTF2.load_from_bytes(data)
    ratio = (len(data) / stored_triangles(ours)) / (path.stat().st_size / stored_triangles(theirs))
    assert ratio <= 1.2, ratio


def test_glb_chunks_are_aligned() -> None:
    data = corpus_export("cax-if_as1-oc-214.stp", "glb")
    magic, version, total = struct.unpack_from("<4sII", data)
    assert (magic, version, total) == (b"glTF", 2, len(data))
    length, _ = struct.unpack_from("<II", data, 12)
    assert length % 4 == 0 and (len(data) - 20 - length - 8) % 4 == 0


# -- 3MF: components, build items, colour groups (read back by lib3mf) ------------------------------


def lib3mf_model(data: bytes):
    import lib3mf

    wrapper = lib3mf.get_wrapper()
    model = wrapper.CreateModel()
    reader = model.QueryReader("3mf")
    reader.ReadFromBuffer(data)
    return model


def lib3mf_matrix(component) -> np.ndarray:
    """A lib3mf component's (or build item's) transform as our (4, 4) column-vector matrix."""
    matrix = np.eye(4)
    if component.HasTransform():
        fields = np.array([list(row) for row in component.GetTransform().Fields], dtype=float)  # (4, 3) rows
        matrix[:3, :4] = fields.T
    return matrix


def lib3mf_tree(model3mf) -> tuple[dict[int, object], list[tuple[str, np.ndarray, object]]]:
    """Every placed mesh object: ``(path of object names, world matrix, mesh object)``, depth first."""
    objects: dict[int, object] = {}
    it = model3mf.GetObjects()
    while it.MoveNext():
        obj = it.GetCurrentObject()
        objects[obj.GetResourceID()] = obj
    placed = []
    items = model3mf.GetBuildItems()
    while items.MoveNext():
        item = items.GetCurrent()
        world = np.eye(4)
        if item.HasObjectTransform():
            fields = np.array([list(row) for row in item.GetObjectTransform().Fields], dtype=float)
            world[:3, :4] = fields.T
        stack = [(item.GetObjectResourceID(), world, ())]
        while stack:
            resource, matrix, path = stack.pop()
            obj = objects[resource]
            path = (*path, obj.GetName())
            if obj.IsMeshObject():
                placed.append((path, matrix, model3mf.GetMeshObjectByID(resource)))
                continue
            components = model3mf.GetComponentsObjectByID(resource)
            for k in reversed(range(components.GetComponentCount())):
                component = components.GetComponent(k)
                stack.append((component.GetObjectResourceID(), matrix @ lib3mf_matrix(component), path))
    return objects, placed


def base_colors(model3mf) -> dict[tuple[int, int], tuple[float, float, float]]:
    colors = {}
    groups = model3mf.GetBaseMaterialGroups()
    while groups.MoveNext():
        group = groups.GetCurrentBaseMaterialGroup()
        for property_id in group.GetAllPropertyIDs():
            c = group.GetDisplayColor(property_id)
            colors[(group.GetResourceID(), property_id)] = (c.Red / 255, c.Green / 255, c.Blue / 255)
    return colors


def check_3mf(model: Model, data: bytes, meshes: dict | None = None) -> None:
    """lib3mf reads the document: node names on the way down, world transforms, colours, part meshes."""
    model3mf = lib3mf_model(data)
    assert model3mf.GetUnit() == 1  # lib3mf.ModelUnit.MilliMeter
    _, placed = lib3mf_tree(model3mf)
    colors = base_colors(model3mf)
    instances = [i for i in model.instances() if meshes is None or i.part.id in meshes]
    assert len(placed) == len(instances)
    for (path, world, mesh), instance in zip(placed, instances, strict=True):
        names = [model.node(n).name for n in instance.path]
        if not model.is_single:
            assert list(path[:-1]) == names and path[-1] == instance.part.name
        # lib3mf holds transforms as float32 (its Transform struct), composed along the path.
        np.testing.assert_allclose(world, instance.transform, atol=2e-6 * max(1.0, np.abs(instance.transform).max()))
        resource, property_id, has = mesh.GetObjectLevelProperty()
        if not instance.part.face_colors:
            shown = colors[(resource, property_id)] if has else None
            expected = None if instance.color is None else tuple(round(c * 255) / 255 for c in instance.color)
            assert shown == (None if expected is None else pytest.approx(expected)), path
        if meshes is not None:
            assert mesh.GetTriangleCount() == meshes[instance.part.id].triangles.shape[0]


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow], phases=FAST)
@given(documents(max_depth=3))
def test_3mf_of_random_documents_keeps_components_transforms_and_colours(model: Model) -> None:
    result = export_model(model, "3mf", RELATIVE)
    check_3mf(model, result.data)


def test_3mf_face_colours_are_triangle_properties() -> None:
    from geometry import primitives

    green, blue = (0.0, 0.5, 0.0), (0.0, 0.0, 1.0)
    faces = (primitives.sphere(1.0), primitives.sphere(2.0, (5.0, 0.0, 0.0)))
    part = Part("p0", "spheres", blue, face_colors=(green, None), faces=faces)
    far = np.eye(4)
    far[:3, 3] = (0.0, 30.0, 0.0)
    model = Model("doc", (part,), (Node("n0", "top", children=("n1", "n2")), Node("n1", "a", part="p0"),
                                   Node("n2", "b", far, part="p0")))
    data = export_model(model, "3mf", COARSE).data
    model3mf = lib3mf_model(data)
    colors = base_colors(model3mf)
    _, placed = lib3mf_tree(model3mf)
    assert len(placed) == 2 and placed[0][2].GetResourceID() == placed[1][2].GetResourceID()  # stored once
    mesh = placed[0][2]
    shown = {tuple(np.round(colors[(p.ResourceID, p.PropertyIDs[0])], 6))
             for p in (mesh.GetTriangleProperties(k) for k in range(mesh.GetTriangleCount()))}
    assert shown == {tuple(np.round([round(c * 255) / 255 for c in col], 6)) for col in (green, blue)}


@pytest.mark.parametrize("name", ["cax-if_as1-oc-214.stp", "cax-if_io1-cm-214.stp"])
def test_corpus_assembly_to_3mf_keeps_what_xcaf_reads(name: str) -> None:
    document, model = corpus_document(name)
    data = corpus_export(name, "3mf")
    check_3mf(model, data)
    _, placed = lib3mf_tree(lib3mf_model(data))
    for (path, world, _), theirs in zip(placed, document.instances(), strict=True):
        np.testing.assert_allclose(world, theirs.transform, atol=2e-6 * max(1.0, np.abs(theirs.transform).max()),
                                   err_msg=str(path))


# -- STL, PLY, OBJ: flattened, every instance placed --------------------------------------------------


def colored_document() -> Model:
    """Two mesh parts, one placed twice (one instance blue), a sub-assembly with a colour of its own."""
    red, blue, green = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.5, 0.0)
    tetra = make_mesh(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]),
                      np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))
    parts = (Part("p0", "cube", red, mesh=cube_mesh(2.0)), Part("p1", "tetra", None, mesh=tetra))
    shift = np.eye(4)
    shift[:3, 3] = (10.0, 0.0, 0.0)
    scaled = np.diag([2.0, 2.0, 2.0, 1.0])
    scaled[:3, 3] = (0.0, 20.0, 0.0)
    nodes = (Node("n0", "top", children=("n1", "n2", "n3")), Node("n1", "cube one", part="p0"),
             Node("n2", "cube two", shift, blue, part="p0"),
             Node("n3", "sub", scaled, green, children=("n4",)), Node("n4", "tetra one", part="p1"))
    return Model("colored doc", parts, nodes)


def placed_parts(model: Model) -> list[tuple[str, np.ndarray, np.ndarray, Color | None]]:
    """``(node name, placed vertices, triangles, effective colour)`` of every instance (the oracle)."""
    out = []
    for instance in model.instances():
        mesh = instance.part.mesh
        vertices = np.asarray(mesh.vertices) @ instance.transform[:3, :3].T + instance.transform[:3, 3]
        out.append((model.node(instance.path[-1]).name, vertices, np.asarray(mesh.triangles), instance.color))
    return out


def test_ascii_stl_has_one_solid_per_instance() -> None:
    model = colored_document()
    text = export_model(model, "stl", ExportOptions(ascii=True)).data.decode("ascii")
    solids = re.findall(r"^solid (\S+)\n(.*?)^endsolid \1$", text, flags=re.S | re.M)
    expected = placed_parts(model)
    assert [name for name, _ in solids] == [name.replace(" ", "_") for name, *_ in expected]
    for (_, body), (_, vertices, triangles, _) in zip(solids, expected, strict=True):
        corners = np.array(re.findall(r"vertex (\S+) (\S+) (\S+)", body), dtype=float)
        np.testing.assert_array_equal(corners, vertices[triangles].reshape(-1, 3))
    binary = export_model(model, "stl").data
    loaded = trimesh.load(io.BytesIO(binary), file_type="stl", process=False)
    assert len(loaded.faces) == sum(t.shape[0] for _, _, t, _ in expected)


def test_ply_has_vertex_colours_of_each_instance() -> None:
    model = colored_document()
    for options in (ExportOptions(), ExportOptions(ascii=True)):
        data = export_model(model, "ply", options).data
        assert b"property uchar red\nproperty uchar green\nproperty uchar blue\n" in data
        loaded = trimesh.load(io.BytesIO(data), file_type="ply", process=False)
        colors = np.asarray(loaded.visual.vertex_colors)[:, :3]
        expected = np.concatenate([np.tile(np.rint(np.array(c if c is not None else (1.0, 1.0, 1.0)) * 255),
                                           (v.shape[0], 1)) for _, v, _, c in placed_parts(model)])
        np.testing.assert_array_equal(colors, expected)
        np.testing.assert_allclose(loaded.vertices, np.concatenate([v for _, v, _, _ in placed_parts(model)]))


def test_obj_has_an_object_per_instance_and_its_material() -> None:
    model = colored_document()
    result = export_model(model, "obj")
    text = result.data.decode("utf-8")
    assert text.splitlines()[1] == "mtllib colored_doc.mtl"
    mtl = result.companions["mtl"].decode("utf-8")
    kd = dict(re.findall(r"newmtl (\S+)\nKd ([^\n]+)", mtl))
    blocks = re.findall(r"^o ([^\n]+)\n((?:usemtl [^\n]+\n|f [^\n]+\n)*)", text, flags=re.M)
    expected = placed_parts(model)
    assert [name for name, _ in blocks] == [name for name, *_ in expected]
    for (_, body), (_, _, triangles, color) in zip(blocks, expected, strict=True):
        used = re.findall(r"usemtl (\S+)", body)
        assert len(used) == 1 and np.allclose([float(x) for x in kd[used[0]].split()], color)
        assert body.count("\nf ") + body.startswith("f ") == triangles.shape[0]
    # trimesh reads it with its materials (the MTL given beside it).
    scene = trimesh.load(io.BytesIO(result.data), file_type="obj", force="scene", group_material=False,
                         resolver=trimesh.resolvers.ZipResolver({"colored_doc.mtl": result.companions["mtl"]}))
    loaded = {np.round(np.asarray(g.visual.material.diffuse)[:3] / 255, 3).tobytes() for g in scene.geometry.values()}
    assert len(loaded) == 3


def test_cli_writes_the_mtl_beside_the_obj(tmp_path: Path) -> None:
    source = tmp_path / "doc.json"
    source.write_bytes(export_model(colored_document(), "json").data)
    out = tmp_path / "a.obj"
    done = subprocess.run([sys.executable, "-m", "service.cli", "convert", str(source), str(out)],
                          capture_output=True, text=True, timeout=300, cwd=REPO)
    assert done.returncode == 0, done.stderr
    assert out.read_text().splitlines()[1] == "mtllib a.mtl"
    assert (tmp_path / "a.mtl").read_text().count("newmtl ") == 3


# -- import with the structure ------------------------------------------------------------------------


def assert_same_placements(model: Model, back: Model, color_atol: float = 0.0, atol: float = 1e-9) -> None:
    """The same instances: node names along each path, world transforms, effective colours, part sharing."""
    ours, theirs = list(model.instances()), list(back.instances())
    assert len(ours) == len(theirs)
    for a, b in zip(ours, theirs, strict=True):
        assert [model.node(n).name for n in a.path] == [back.node(n).name for n in b.path]
        np.testing.assert_allclose(b.transform, a.transform, atol=atol * max(1.0, np.abs(a.transform).max()))
        if color_atol == 0.0 or a.color is None or b.color is None:
            assert b.color == a.color
        else:
            np.testing.assert_allclose(b.color, a.color, atol=color_atol)
    sharing = {(a.part.id, b.part.id) for a, b in zip(ours, theirs, strict=True)}
    assert len(sharing) == len({a for a, _ in sharing}) == len({b for _, b in sharing})  # a bijection of parts


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow], phases=FAST)
@given(documents(max_depth=3))
def test_glb_document_glb_keeps_the_tree(tmp_path_factory, model: Model) -> None:
    from service.exchange import import_model

    first = export_model(model, "glb", RELATIVE)
    back = import_model(first.data, "glb").model
    assert len(back.nodes) == len(model.nodes) and len(back.parts) == len(model.parts)
    assert [n.name for n in back.nodes] == [n.name for n in model.nodes]
    assert_same_placements(model, back)
    again = export_model(back, "glb")
    assert validate(tmp_path_factory.mktemp("again"), again.data)["errors"] == 0
    check_glb_tree(back, again.data)
    assert_same_placements(back, import_model(again.data, "glb").model)


def test_glb_of_another_writer_reads_as_a_tree() -> None:
    """trimesh's GLB of one box placed twice: one part, two instances, placed (glTF y is CAD z)."""
    from service.exchange import import_model

    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    scene = trimesh.Scene()
    scene.add_geometry(box, geom_name="box", node_name="a",
                       transform=trimesh.transformations.translation_matrix([0.0, 10.0, 0.0]))
    scene.add_geometry(box, geom_name="box", node_name="b",
                       transform=trimesh.transformations.translation_matrix([5.0, 0.0, 0.0]))
    back = import_model(scene.export(file_type="glb"), "glb")
    assert len(back.model.parts) == 1
    placed = sorted(tuple(np.round(i.transform[:3, 3], 9)) for i in back.model.instances())
    assert placed == [(0.0, 0.0, 10.0), (5.0, 0.0, 0.0)]
    assert back.report["triangles"] == 24 and back.report["volume"] == pytest.approx(2.0, rel=1e-9)


def read_3mf_tree(data: bytes) -> Model:
    """The document of 3MF ``data`` by :func:`service.exchange.threemf.read_scene` (not registered yet: see there)."""
    from service.exchange.formats import FORMATS
    from service.exchange.importing import tree_model
    from service.exchange.threemf import read_scene

    found = read_scene(data)
    assert found is not None
    return tree_model(found, FORMATS["3mf"], None)[0]


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow], phases=FAST)
@given(documents(max_depth=3))
def test_3mf_document_3mf_keeps_the_tree(model: Model) -> None:
    """3MF colours are 8-bit sRGB (half a step: 0.5 / 255); transforms are written exactly."""

    back = read_3mf_tree(export_model(model, "3mf", RELATIVE).data)
    assert len(back.parts) == len(model.parts)
    assert_same_placements(model, back, color_atol=0.5 / 255)
    check_3mf(back, export_model(back, "3mf").data)


def test_3mf_of_another_writer_reads_as_a_tree() -> None:
    """lib3mf writes a mesh object placed by two build items: one part, two instances."""
    import lib3mf


    wrapper = lib3mf.get_wrapper()
    model3mf = wrapper.CreateModel()
    mesh = model3mf.AddMeshObject()
    mesh.SetName("tetra")
    vertices, triangles = [], []
    for corner in ((0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)):
        vertices.append(lib3mf.Position())
        for k in range(3):
            vertices[-1].Coordinates[k] = corner[k]
    for triangle in ((0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)):
        triangles.append(lib3mf.Triangle())
        for k in range(3):
            triangles[-1].Indices[k] = triangle[k]
    mesh.SetGeometry(vertices, triangles)
    shifted = wrapper.GetIdentityTransform()
    shifted.Fields[3][0] = 5.0
    model3mf.AddBuildItem(mesh, wrapper.GetIdentityTransform())
    model3mf.AddBuildItem(mesh, shifted)
    buffer = bytes(model3mf.QueryWriter("3mf").WriteToBuffer())
    back = read_3mf_tree(buffer)
    assert len(back.parts) == 1 and back.parts[0].name == "tetra"
    assert sorted(float(i.transform[0, 3]) for i in back.instances()) == [0.0, 5.0]
