"""GLB with Draco compression (``compression="draco"``, KHR_draco_mesh_compression; issue 13).

Oracles
-------
- The Khronos glTF-Validator: 0 errors on every compressed GLB.
- DracoPy's decoder and the uncompressed GLB of the same export: every compressed primitive
  decodes to the uncompressed primitive's triangles (same count, the same vertex positions per
  triangle corner up to rotation, the same winding), each decoded position within the promised
  bound of the written one (the report's ``compression.position_error``, placed: divided by the
  part's largest instance scale), each decoded normal within
  :data:`service.exchange.draco.NORMAL_ANGLE`; the accessors describe the decoded data.
- The uncompressed file's JSON: node tree, transforms, scenes, materials and the meshes'
  primitive materials identical.
- The quantization bound itself (:meth:`service.exchange.draco.Grid.bound`) against DracoPy on
  seeded random soups, and the fewest bits for a budget (Hypothesis).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import DracoPy
import numpy as np
import pygltflib
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree
from strategies import documents
from test_mesh_scene import COARSE, FAST, RELATIVE, accessor_array, colored_document, corpus_document, validate

from service.exchange import ExchangeError, ExportOptions, export_model, import_model, normalize_options
from service.exchange import draco as draco_module
from service.exchange.draco import EXTENSION, MAX_POSITION_BITS, MIN_POSITION_BITS, NORMAL_ANGLE, Grid
from service.model import Model, Node, Part, make_mesh

DRACO = {"compression": "draco"}


# -- helpers ----------------------------------------------------------------------------------------


def canonical(triangles: np.ndarray) -> np.ndarray:
    """Each row rotated so its smallest entry comes first (the same triangle, the same winding)."""
    shift = np.argmin(triangles, axis=1)
    rows = np.arange(triangles.shape[0])[:, None]
    return triangles[rows, (shift[:, None] + np.arange(3)) % 3]


def match_primitive(positions: np.ndarray, normals: np.ndarray, triangles: np.ndarray,
                    decoded: DracoPy.DracoMesh, bound: float) -> float:
    """Check a decoded primitive against the written one; the largest position error found.

    Written vertices at one point form a class; distinct classes must lie more than ``2 bound``
    apart (so the nearest class of a decoded vertex is its own). Every decoded vertex is within
    ``bound`` of its class, the decoded triangles are the written ones as class triples (same
    count, same winding), and the normals of corresponding corners within ``NORMAL_ANGLE``.
    """
    classes, of_vertex = np.unique(positions, axis=0, return_inverse=True)
    of_vertex = of_vertex.reshape(-1)
    tree = cKDTree(classes)
    if classes.shape[0] > 1:
        apart, _ = tree.query(classes, k=2)
        assert apart[:, 1].min() > 2 * bound, "written vertices too close to tell apart at this bound"
    points = np.asarray(decoded.points, dtype=np.float64)
    faces = np.asarray(decoded.faces, dtype=np.int64).reshape(-1, 3)
    distance, of_point = tree.query(points)
    assert distance.max() <= bound, (distance.max(), bound)
    assert faces.shape == triangles.shape
    written_keys = canonical(of_vertex[triangles])
    decoded_keys = canonical(of_point[faces])
    order_w = np.lexsort(written_keys.T[::-1])
    order_d = np.lexsort(decoded_keys.T[::-1])
    np.testing.assert_array_equal(written_keys[order_w], decoded_keys[order_d])
    # Corresponding corners: the rotation canonical() applied to each row, undone on the vertices.
    def rotated(tri: np.ndarray, keys_of: np.ndarray) -> np.ndarray:
        shift = np.argmin(keys_of, axis=1)
        return tri[np.arange(tri.shape[0])[:, None], (shift[:, None] + np.arange(3)) % 3]

    written_corners = rotated(triangles, of_vertex[triangles])[order_w].reshape(-1)
    decoded_corners = rotated(faces, of_point[faces])[order_d].reshape(-1)
    written_normals = normals[written_corners].astype(np.float64)
    decoded_normals = np.asarray(decoded.normals, dtype=np.float64)[decoded_corners]
    cosine = np.sum(written_normals * decoded_normals, axis=1) / (
        np.linalg.norm(written_normals, axis=1) * np.linalg.norm(decoded_normals, axis=1))
    # Two written vertices at one point with different normals (a sharp edge) are one class: a
    # corner may pair with the other's normal only when the triangles' key repeats, which the
    # corpus and the documents here never have.
    assert np.arccos(np.clip(cosine, -1.0, 1.0)).max() <= NORMAL_ANGLE
    return float(distance.max())


def part_scales(model: Model) -> dict[str, float]:
    """The largest scale each part is placed with (from the instances' world transforms)."""
    scales: dict[str, float] = {}
    for instance in model.instances():
        scale = float(np.cbrt(abs(np.linalg.det(instance.transform[:3, :3]))))
        scales[instance.part.id] = max(scales.get(instance.part.id, 0.0), scale)
    return scales


def check_compressed(tmp_path: Path, model: Model, options: ExportOptions) -> tuple[bytes, bytes]:
    """Export ``model`` with and without Draco and check the compressed file against the other."""
    plain = export_model(model, "glb", options)
    packed = export_model(model, "glb", replace(options, compression="draco"))
    report = validate(tmp_path, packed.data)
    assert report["errors"] == 0, report["issues"]
    a = pygltflib.GLTF2.load_from_bytes(plain.data)
    b = pygltflib.GLTF2.load_from_bytes(packed.data)
    assert EXTENSION not in (a.extensionsUsed or [])
    assert b.extensionsUsed == [EXTENSION] and b.extensionsRequired == [EXTENSION]
    # The tree, transforms and materials are the uncompressed file's.
    assert [n.to_dict() for n in a.nodes] == [n.to_dict() for n in b.nodes]
    assert [s.to_dict() for s in a.scenes] == [s.to_dict() for s in b.scenes]
    assert [m.to_dict() for m in a.materials] == [m.to_dict() for m in b.materials]
    assert [m.name for m in a.meshes] == [m.name for m in b.meshes]
    assert [[p.material for p in m.primitives] for m in a.meshes] == [[p.material for p in m.primitives]
                                                                       for m in b.meshes]
    compression = packed.report["compression"]
    promised = compression["position_error"]
    # Within a tenth of the tolerance promised (absolute: after relative scaling; an imported mesh
    # promises none, then the options' absolute tolerance is the export's).
    tolerance = packed.report["tolerance"]
    if tolerance is None and not options.relative:
        tolerance = options.tolerance
    if tolerance is not None:
        assert promised <= draco_module.QUANTIZATION_SHARE * tolerance * (1 + 1e-12)
    # The deviation promise stays honest: the mesh's own deviation (3MF writes coordinates exactly)
    # plus the quantization bound.
    exact = export_model(model, "3mf", options).report["deviation"]
    if exact is None:
        assert packed.report["deviation"] is None
    else:
        assert packed.report["deviation"] == pytest.approx(exact + promised, rel=1e-12)
    scales = part_scales(model)
    mesh_parts = {}
    for node, part_node in zip(a.nodes, model.nodes, strict=True):
        if node.mesh is not None:
            mesh_parts[node.mesh] = part_node.part
    blob = b.binary_blob()
    for k, (mesh_a, mesh_b) in enumerate(zip(a.meshes, b.meshes, strict=True)):
        scale = scales[mesh_parts[k]]
        for p, q in zip(mesh_a.primitives, mesh_b.primitives, strict=True):
            extension = q.extensions[EXTENSION]
            view = b.bufferViews[extension["bufferView"]]
            decoded = DracoPy.decode(blob[view.byteOffset:view.byteOffset + view.byteLength])
            # Accessors without data of their own, describing the decoded primitive.
            position = b.accessors[q.attributes.POSITION]
            assert all(b.accessors[i].bufferView is None for i in (q.attributes.POSITION, q.attributes.NORMAL,
                                                                    q.indices))
            assert position.count == b.accessors[q.attributes.NORMAL].count == len(decoded.points)
            assert b.accessors[q.indices].count == 3 * len(decoded.faces)
            np.testing.assert_array_equal(position.min, decoded.points.min(axis=0))
            np.testing.assert_array_equal(position.max, decoded.points.max(axis=0))
            positions = accessor_array(a, p.attributes.POSITION).astype(np.float64)
            normals = accessor_array(a, p.attributes.NORMAL)
            triangles = accessor_array(a, p.indices).reshape(-1, 3).astype(np.int64)
            match_primitive(positions, normals, triangles, decoded, promised / scale * (1 + 1e-9))
    return plain.data, packed.data


# -- the quantization bound -------------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(st.floats(1e-3, 1e4), st.floats(0.0, 1e4), st.floats(1e-6, 10.0))
def test_position_bits_are_the_fewest_within_the_budget(extent: float, offset: float, budget: float) -> None:
    origin = np.array([offset, -offset, 0.0])
    magnitude = offset + extent
    bits = draco_module.position_bits(extent, magnitude, budget)
    assert MIN_POSITION_BITS <= bits <= MAX_POSITION_BITS
    if bits < MAX_POSITION_BITS:
        assert Grid(origin, extent, bits).bound() <= budget * (1 + 1e-12)
    if MIN_POSITION_BITS < bits < MAX_POSITION_BITS:
        assert Grid(origin, extent, bits - 1).bound() > budget


@pytest.mark.parametrize("seed", range(4))
def test_decoded_soup_is_within_the_grid_bound(seed: int) -> None:
    """A random triangle soup (every vertex its own): DracoPy's decode within Grid.bound, same topology."""
    rng = np.random.default_rng(seed)
    scale = 10.0 ** rng.uniform(-1, 3)
    positions = rng.uniform(-scale, scale, (3 * 400, 3)) + rng.uniform(-5 * scale, 5 * scale, 3)
    normals = rng.normal(size=positions.shape)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    triangles = np.arange(positions.shape[0]).reshape(-1, 3)
    budget = scale * 10.0 ** rng.uniform(-6, -3)
    grid = draco_module.part_grid(positions, budget)
    assert grid.bound() <= budget
    encoded = draco_module.encode(positions, normals, triangles, grid)
    decoded = DracoPy.decode(encoded.data)
    error = match_primitive(positions, normals, triangles, decoded, grid.bound())
    assert error > grid.step / 4  # the decoded positions are quantized, not the written ones
    assert set(encoded.attribute_ids) == {"POSITION", "NORMAL"}


# -- GLB files --------------------------------------------------------------------------------------


def test_colored_document_compressed(tmp_path: Path) -> None:
    """Mesh parts, one placed twice (one instance its own colour, its own glTF mesh), one scaled 2x."""
    plain, packed = check_compressed(tmp_path, colored_document(), COARSE)
    assert len(packed) < len(plain) * 1.5  # tiny meshes: the JSON dominates, Draco adds its headers


def test_face_colours_and_curved_faces_compressed(tmp_path: Path) -> None:
    """Kernel spheres with face colours: one primitive per colour on one part grid, no crack between them."""
    from geometry import primitives

    faces = (primitives.sphere(1.0), primitives.sphere(2.0, (5.0, 0.0, 0.0)))
    green, blue = (0.0, 0.5, 0.0), (0.0, 0.0, 1.0)
    far = np.eye(4)
    far[:3, 3] = (0.0, 30.0, 0.0)
    model = Model("spheres", (Part("p0", "spheres", None, face_colors=(green, None), faces=faces),),
                  (Node("n0", "top", children=("n1", "n2")), Node("n1", "plain", part="p0"),
                   Node("n2", "blue", far, blue, part="p0")))
    check_compressed(tmp_path, model, ExportOptions(tolerance=0.01))


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow], phases=FAST)
@given(documents(max_depth=3))
def test_random_documents_compressed(tmp_path_factory, model: Model) -> None:
    check_compressed(tmp_path_factory.mktemp("draco"), model, RELATIVE)


def test_as1_compressed(tmp_path: Path) -> None:
    """The CAx-IF as1 assembly: 28 nodes, 18 instances, 5 colours kept; much smaller than without."""
    _, model = corpus_document("cax-if_as1-oc-214.stp")
    plain, packed = check_compressed(tmp_path, model, COARSE)
    assert len(packed) < len(plain) / 2


def test_a_triangle_that_repeats_a_vertex_is_left_out_and_said(tmp_path: Path) -> None:
    tetra = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3], [1, 1, 2]])
    model = Model("d", (Part("p0", "tetra", None, mesh=make_mesh(tetra, faces)),), (Node("n0", "tetra", part="p0"),))
    result = export_model(model, "glb", ExportOptions(compression="draco"))
    assert validate(tmp_path, result.data)["errors"] == 0
    assert any("1 stored triangles repeat a vertex" in w for w in result.report["warnings"])
    gltf = pygltflib.GLTF2.load_from_bytes(result.data)
    view = gltf.bufferViews[gltf.meshes[0].primitives[0].extensions[EXTENSION]["bufferView"]]
    decoded = DracoPy.decode(gltf.binary_blob()[view.byteOffset:view.byteOffset + view.byteLength])
    assert len(decoded.faces) == 4


def test_compressed_glb_import_is_refused_clearly() -> None:
    """Knotwork's GLB reader does not decode Draco: a clear error naming it, not a crash."""
    data = export_model(colored_document(), "glb", ExportOptions(compression="draco")).data
    with pytest.raises(ExchangeError, match="(?i)draco"):
        import_model(data, "glb")


# -- options ----------------------------------------------------------------------------------------


def test_compression_options() -> None:
    # Never by default, and the default leaves the cache keys of uncompressed GLB as they were.
    assert "compression" not in normalize_options("glb", {})
    assert "compression" not in normalize_options("glb", {"compression": "none"})
    assert normalize_options("glb", DRACO)["compression"] == "draco"
    for fmt in ("stl", "obj", "3mf", "step"):
        with pytest.raises(ExchangeError, match="cannot be compressed") as caught:
            normalize_options(fmt, DRACO)
        assert caught.value.field == "compression"
        assert "compression" not in normalize_options(fmt, {"compression": "none"})
    with pytest.raises(ExchangeError, match="compression must be one of") as caught:
        ExportOptions(compression="zip")
    assert caught.value.field == "compression"


def test_normal_angle_is_below_a_tenth_of_a_degree() -> None:
    assert math.degrees(NORMAL_ANGLE) < 0.1


# -- the command line -------------------------------------------------------------------------------


def test_cli_compression(tmp_path: Path) -> None:
    import json

    from test_cli import assert_bad_input, knotwork

    from geometry import primitives

    (tmp_path / "torus.json").write_text(json.dumps(primitives.torus(5.0, 1.5).to_dict()))
    result = knotwork("convert", "torus.json", "torus.glb", "--compression", "draco", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["compression"]["method"] == "draco"
    gltf = pygltflib.GLTF2.load_from_bytes((tmp_path / "torus.glb").read_bytes())
    assert gltf.extensionsRequired == [EXTENSION]
    before = {p.name for p in tmp_path.iterdir()}
    for target, value in (("torus.stl", "draco"), ("again.glb", "zip")):
        result = knotwork("convert", "torus.json", target, "--compression", value, cwd=tmp_path)
        assert_bad_input(result, tmp_path, before)
        assert "compression" in result.stderr
