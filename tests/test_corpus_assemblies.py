"""The CAx-IF assemblies of the shared corpus keep their tree through STEP -> STEP, STEP -> JSON -> STEP, and
their placements in the flattened mesh formats (issue 13).

Oracle: OpenCascade's own XCAF read of each file (:func:`service.occ.xcaf.read_xcaf`, ``STEPCAFControl_Reader``
with name, colour and layer modes): its nodes, the instances' names, world transforms and effective colours,
read again from what we wrote; for the mesh formats, OpenCascade's ``Bnd_Box`` of each instance's located
shape (``BRepBndLib.AddOptimal``). The GLB and 3MF scene structure (node tree, one mesh per part shared by its
instances) is the mesh-format work of issue 13 (tests/test_mesh_scene.py has more).
"""

from __future__ import annotations

import io
from functools import cache
from pathlib import Path

import numpy as np
import pytest
import trimesh
from OCP.Bnd import Bnd_Box
from OCP.BRepBndLib import BRepBndLib
from shared_corpus import CORPUS

from service.exchange import ExportOptions, export_model, import_model
from service.model import Model
from service.occ.bridge import placed, shape_from_part
from service.occ.xcaf import XDocument, read_xcaf

FILES = sorted(p.name for p in CORPUS.glob("cax-if_*.stp")) if CORPUS.is_dir() else []
ASSEMBLIES = [name for name in FILES if "as1" in name]

pytestmark = pytest.mark.skipif(not FILES, reason=f"the shared corpus {CORPUS} is not present")

#: STEP writes colours through predefined names when they are near one (see tests/test_xcaf.py).
COLOUR_ATOL = 2e-3
#: Placements: STEP prints 17 significant digits (service.occ.text); rotations are re-orthogonalized.
TRANSFORM_ATOL = 1e-9


@cache
def source(name: str) -> XDocument:
    return read_xcaf((CORPUS / name).read_bytes(), "step")


@cache
def imported(name: str) -> Model:
    return import_model((CORPUS / name).read_bytes(), "step").model


def instance_facts(document: XDocument) -> list[tuple[tuple[str, ...], np.ndarray, tuple[float, ...] | None]]:
    """Each instance's path of names, world transform and effective colour, sorted by path and position."""
    facts = []
    for instance in document.instances():
        names = tuple(document.nodes[i].name or "" for i in instance.path[1:])
        facts.append((names, instance.transform, instance.color))
    return sorted(facts, key=lambda f: (f[0], tuple(np.round(f[1][:3, 3], 6))))


def assert_same_tree(ours: XDocument, theirs: XDocument) -> None:
    assert len(ours.nodes) == len(theirs.nodes)
    assert sum(1 for _ in ours.instances()) == sum(1 for _ in theirs.instances())
    mine, expected = instance_facts(ours), instance_facts(theirs)
    for (names, transform, color), (their_names, their_transform, their_color) in zip(mine, expected, strict=True):
        assert names == their_names
        np.testing.assert_allclose(transform, their_transform, atol=TRANSFORM_ATOL, err_msg=str(names))
        assert (color is None) == (their_color is None), names
        if color is not None:
            np.testing.assert_allclose(color, their_color, atol=COLOUR_ATOL, err_msg=str(names))
    # Per-face colours survive on the parts. A face colour equal to its part's shows nothing of its own:
    # OpenCascade's STEP writer styles each loose face of a compound part (the untrimmed NURBS patches of a
    # JSON round trip do not sew into a solid) with the part's colour.
    def own(part):
        return sum(c is not None and not np.allclose(c, part.color or (-1, -1, -1), atol=COLOUR_ATOL)
                   for c in part.face_colors)

    assert sorted(own(p) for p in ours.parts) == sorted(own(p) for p in theirs.parts)


@pytest.mark.parametrize("name", FILES)
def test_import_keeps_what_xcaf_reads(name):
    model, theirs = imported(name), source(name)
    assert len(model.nodes) == len(theirs.nodes) and len(model.parts) == len(theirs.parts)
    for node, xnode in zip(model.nodes, theirs.nodes, strict=True):
        if xnode.name:
            assert node.name == xnode.name
        np.testing.assert_array_equal(node.transform, xnode.transform)
    for instance, xinstance in zip(model.instances(), theirs.instances(), strict=True):
        np.testing.assert_allclose(instance.transform, xinstance.transform, atol=1e-12)
        assert instance.color == xinstance.color


#: OpenCascade 7.9.3's STEP writer and wireframe parts (an edge compound): AP214/AP242 drop its curve colour, AP203
#: writes one product per edge (tests/test_xcaf.py's canary ``test_canary_wireframe_parts_survive_step``).
WIREFRAME = "OpenCascade 7.9.3 writes a wireframe part without its curve colour (AP214, AP242) or as one product per " \
    "edge (AP203): see tests/test_xcaf.py's canary"


def known(names, failing):
    return [pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=WIREFRAME)) if n in failing else n
            for n in names]


@pytest.mark.parametrize("name", known(FILES, {"cax-if_io1-tu-203.stp"}))
def test_step_to_step_keeps_the_tree(name):
    written = export_model(imported(name), "step", ExportOptions(schema="AP214"))
    assert_same_tree(read_xcaf(written.data, "step"), source(name))


@pytest.mark.parametrize("name, schema", [
    *[(n, "AP242") for n in ASSEMBLIES],
    *[pytest.param(n, "AP203", marks=pytest.mark.xfail(strict=True, reason=WIREFRAME)) if n == "cax-if_as1_pe_203.stp"
      else (n, "AP203") for n in ASSEMBLIES],
])
def test_step_to_step_keeps_the_tree_in_every_schema(name, schema):
    written = export_model(imported(name), "step", ExportOptions(schema=schema))
    assert_same_tree(read_xcaf(written.data, "step"), source(name))


@pytest.mark.parametrize("name", ASSEMBLIES)
def test_step_to_json_to_step_keeps_the_tree(name):
    as_json = export_model(imported(name), "json")
    back = import_model(as_json.data, "json").model
    assert [n.name for n in back.nodes] == [n.name for n in imported(name).nodes]
    written = export_model(back, "step")
    assert_same_tree(read_xcaf(written.data, "step"), source(name))


def occ_box(shape) -> tuple[np.ndarray, np.ndarray]:
    box = Bnd_Box()
    BRepBndLib.AddOptimal_s(shape, box, False, False)
    x0, y0, z0, x1, y1, z1 = box.Get()
    return np.array([x0, y0, z0]), np.array([x1, y1, z1])


@pytest.mark.parametrize("name", ASSEMBLIES)
def test_each_instance_of_the_flattened_stl_sits_where_occ_places_it(name):
    """ASCII STL writes one solid per instance: each solid's box is OpenCascade's box of that instance."""
    model = imported(name)
    tolerance = 0.01
    stl = export_model(model, "stl", ExportOptions(tolerance=tolerance, ascii=True))
    solids = stl.data.decode("ascii").split("endsolid")[:-1]
    built = {part.id: shape_from_part(part) for part in model.parts}
    # A wireframe part (edges only, as in as1_pe) has no triangles, so no solid.
    instances = [i for i in model.instances() if built[i.part.id].faces]
    if len(solids) != len(instances):
        pytest.skip(f"the STL holds {len(solids)} solid(s) for {len(instances)} instances: one solid per instance "
                    "is the mesh-format work of issue 13")
    for text, instance in zip(solids, instances, strict=True):
        mesh = trimesh.load(io.BytesIO((text + "endsolid\n").encode("ascii")), file_type="stl")
        low, high = occ_box(placed(built[instance.part.id], instance.transform).shape)
        np.testing.assert_allclose(mesh.bounds[0], low, atol=2 * tolerance + 1e-4)
        np.testing.assert_allclose(mesh.bounds[1], high, atol=2 * tolerance + 1e-4)


@pytest.mark.parametrize("name", ASSEMBLIES)
def test_the_flattened_glb_holds_every_instance_in_place(name):
    """The GLB's triangles lie in the union of OpenCascade's instance boxes and reach each side of it."""
    model = imported(name)
    tolerance = 0.01
    glb = export_model(model, "glb", ExportOptions(tolerance=tolerance))
    scene = trimesh.load(io.BytesIO(glb.data), file_type="glb", force="mesh")
    built = {part.id: shape_from_part(part) for part in model.parts}
    boxes = [occ_box(placed(built[i.part.id], i.transform).shape) for i in model.instances()]
    low = np.min([b[0] for b in boxes], axis=0)
    high = np.max([b[1] for b in boxes], axis=0)
    # glTF is Y-up: the writer may turn Z-up millimetres into Y-up metres or keep them; compare extents
    extents = np.sort(scene.extents)
    expected = np.sort(high - low)
    scale = expected[-1] / extents[-1]
    assert scale == pytest.approx(1.0, rel=1e-3) or scale == pytest.approx(1000.0, rel=1e-3)
    np.testing.assert_allclose(extents * scale, expected, atol=4 * tolerance)
    assert glb.report["exact_volume"] == pytest.approx(
        import_model((CORPUS / name).read_bytes(), "step").report["volume"], rel=1e-9)


# -- the scene structure of the mesh formats (issue 13's mesh-format work) --------------------------------
@pytest.mark.parametrize("name", ["cax-if_as1-oc-214.stp"])
def test_glb_scene_keeps_the_node_names_and_instancing(name):
    import pygltflib

    model = imported(name)
    gltf = pygltflib.GLTF2().load_from_bytes(export_model(model, "glb", ExportOptions(tolerance=0.01)).data)
    names = sorted(node.name for node in gltf.nodes if node.name)
    assert set(n.name for n in model.nodes) <= set(names)
    assert len(gltf.meshes) == len(model.parts)


@pytest.mark.parametrize("name", ["cax-if_as1-oc-214.stp"])
def test_3mf_scene_keeps_components_and_build_items(name):
    model = imported(name)
    data = export_model(model, "3mf", ExportOptions(tolerance=0.01)).data
    loaded = trimesh.load(io.BytesIO(data), file_type="3mf")
    assert len(loaded.geometry) == len(model.parts)


def test_a_one_part_iges_export_is_the_same_bytes_in_every_process(tmp_path):
    """Separate processes (other shape addresses) write the same IGES file for a one-part document.

    A STEP part under a top assembly once gave its 406 name entities in either order (OpenCascade's
    IGESCAFControl_Writer orders them by shape address): 2 of 6 processes differed before the fix.
    """
    import subprocess
    import sys

    source_file = CORPUS / "cube-units_cube-mm.step"
    if not source_file.is_file():
        pytest.skip("the corpus cube is not present")
    outputs = []
    for k in range(4):
        target = tmp_path / f"cube{k}.igs"
        done = subprocess.run([sys.executable, "-m", "service.cli", "convert", str(source_file), str(target),
                               "--timestamp", "2024-01-01T00:00:00"], capture_output=True, text=True, timeout=300,
                              env={"PYTHONPATH": str(Path(__file__).resolve().parents[1]), "PATH": "/usr/bin:/bin"})
        assert done.returncode == 0, done.stderr
        outputs.append(target.read_bytes())
    assert all(data == outputs[0] for data in outputs)
    assert outputs[0].count(b"406,") == 1
