"""Why the mesh formats stay hand-written (issue 13): what trimesh lacks, as canaries.

Issue 13 moves a mesh reader or writer onto trimesh unless a benchmark shows
trimesh more than 1.5x slower or missing a feature we need
(``bench/bench_mesh_formats.py``, ``bench/bench_trimesh_hostile.py``; the
verdicts are in the README's formats section). Each test here asks trimesh for
one such missing feature and is marked ``xfail(strict=True)``: while trimesh
lacks it the test is an expected failure, and the day trimesh has it the test
passes and the suite fails, saying that the verdict must be revisited.

Oracles: the files are built by hand (the forgeries of
``tests/test_hostile_files.py``, which our readers refuse) or written by
trimesh from a document whose structure is known (two instances of one part
named alike, two colours), so what a correct reader or writer must do is
stated by the file itself.
"""

from __future__ import annotations

import io
import re
import zipfile

import numpy as np
import pytest
import trimesh
from test_hostile_files import OBJ_FORGERIES, PLY_FORGERIES, forged, model_xml, one_object, package
from trimesh.exchange.obj import export_obj
from trimesh.exchange.ply import export_ply
from trimesh.exchange.stl import export_stl_ascii
from trimesh.visual.material import PBRMaterial

from service.exchange import ExchangeError, import_model


def strict(reason: str) -> pytest.MarkDecorator:
    """Expected to fail on its assertion (any other error is a real failure) while trimesh lacks the feature."""
    return pytest.mark.xfail(strict=True, raises=AssertionError, reason=f"trimesh {trimesh.__version__}: {reason}")


def trimesh_refuses(data: bytes, fmt: str) -> bool:
    """Whether trimesh's loader raises on ``data`` (the file our reader refuses)."""
    with pytest.raises(ExchangeError):
        import_model(data, fmt)
    try:
        trimesh.load(io.BytesIO(data), file_type=fmt, force="scene" if fmt in ("glb", "3mf", "obj") else "mesh",
                     process=False)
    except Exception:  # noqa: BLE001 (any refusal will do: we only ask whether the file is read)
        return True
    return False


# -- readers: a forged file must be refused, not read as other data ---------------------------------------------
@strict("a negative accessor index reads the last accessor (Python's negative indexing)")
def test_glb_negative_accessor_index_is_refused():
    assert trimesh_refuses(forged({"meshes.0.primitives.0.attributes.POSITION": -1}), "glb")


@strict("a node matrix of NaN is accepted")
def test_glb_nan_matrix_is_refused():
    assert trimesh_refuses(forged({"nodes.0.matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, float("nan"), 0, 0, 1]}),
                           "glb")


@strict("a 3MF triangle index of -1 is kept as -1 in the faces")
def test_3mf_negative_index_is_refused():
    assert trimesh_refuses(package(model_xml(one_object('v3="2"', 'v3="-1"'))), "3mf")


@strict("a 3MF triangle index past the vertices is kept")
def test_3mf_index_past_the_vertices_is_refused():
    assert trimesh_refuses(package(model_xml(one_object('v3="2"', 'v3="3"'))), "3mf")


@strict("OBJ index 0 (indices are 1-based) becomes -1 and reads the last vertex")
def test_obj_index_zero_is_refused():
    assert trimesh_refuses(OBJ_FORGERIES["index zero"], "obj")


@strict("an infinite OBJ coordinate is accepted")
def test_obj_infinite_coordinate_is_refused():
    assert trimesh_refuses(OBJ_FORGERIES["infinite coordinate"], "obj")


@strict("an ASCII PLY face whose list count is negative is read as a triangle")
def test_ply_negative_ascii_list_count_is_refused():
    assert trimesh_refuses(PLY_FORGERIES["negative ASCII list count"], "ply")


@strict("a binary STL whose triangle count disagrees with its size reads as an empty mesh")
def test_binary_stl_with_a_wrong_count_is_refused():
    facet = np.zeros(1, dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]).tobytes()
    assert trimesh_refuses(b"solid but binary".ljust(80, b" ") + np.uint32(2).tobytes() + facet, "stl")


# -- writers: what the document needs in the file ----------------------------------------------------------------
def two_bolts() -> trimesh.Scene:
    """Two instances named ``bolt_1`` (as in the CAx-IF as1 assembly, under two parents) of one tetrahedron part,
    one red and one blue."""
    scene = trimesh.Scene()
    tetrahedron = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
                                  [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], process=False)
    for k, (parent, color) in enumerate((("bracket_1", [1, 0, 0, 1]), ("bracket_2", [0, 0, 1, 1]))):
        scene.graph.update(frame_to=parent, frame_from=scene.graph.base_frame)
        mesh = tetrahedron.copy()
        mesh.visual = trimesh.visual.TextureVisuals(material=PBRMaterial(baseColorFactor=color))
        matrix = np.eye(4)
        matrix[0, 3] = 5.0 * k
        scene.add_geometry(mesh, geom_name=f"bolt#{k}", node_name=f"bolt_1#{k}", parent_node_name=parent,
                           transform=matrix)
    return scene


@strict("export_3MF writes no colours (no basematerials or colorgroup)")
def test_3mf_export_carries_colours():
    with zipfile.ZipFile(io.BytesIO(two_bolts().export(file_type="3mf"))) as archive:
        text = archive.read("3D/3dmodel.model").decode()
    assert re.search(r"<(\w+:)?(basematerials|colorgroup)[\s>]", text)


@strict("export_obj names each object after its geometry (unique in a Scene), so two instances of one name cannot "
        "both be called bolt_1")
def test_obj_export_names_objects_like_their_nodes():
    text = export_obj(two_bolts())
    assert [line for line in text.splitlines() if line.startswith("o ")] == ["o bolt_1", "o bolt_1"]


@strict("export_ply writes float32 positions (ours are exact doubles)")
def test_ply_export_keeps_double_positions():
    mesh = trimesh.Trimesh(np.array([[0.1, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]), process=False)
    assert b"property double x" in export_ply(mesh)


@strict("export_stl_ascii writes one solid, not one per instance")
def test_ascii_stl_export_has_a_solid_per_instance():
    text = export_stl_ascii(two_bolts().to_mesh())
    assert sum(line.startswith("solid") for line in text.splitlines()) == 2
