"""Mesh formats read back by independent readers (trimesh, numpy-stl, pygltflib, lxml).

Oracles: the implicit distance of the exact torus and sphere (a point's
distance to the surface in closed form), the closed-form volume with the
bound a mesh within ``tol`` of the surface must meet (``|V_mesh - V| <= tol *
area``), and the readers' own watertightness, winding and volume checks.
"""

from __future__ import annotations

import io
import json
import math
import struct
import zipfile

import numpy as np
import pygltflib
import pytest
import trimesh
from lxml import etree
from stl import mesh as numpy_stl

from geometry import primitives
from service.exchange import ExchangeError, ExportOptions, export_model, import_model
from service.model import Model

R, r = 5.0, 1.5
TORUS_VOLUME = 2 * math.pi**2 * R * r**2
TORUS_AREA = 4 * math.pi**2 * R * r
TOL = 0.01
#: float32 formats (STL, GLB) round coordinates by up to |x| 2**-24: 4e-7 here.
FLOAT32 = 6.5 * 2.0**-24


def torus_model() -> Model:
    return Model.single("ring", faces=(primitives.torus(R, r),), color=(0.8, 0.3, 0.1))


def torus_distance(points: np.ndarray) -> np.ndarray:
    """Exact distance from points to the torus (axis z, centre at the origin)."""
    radial = np.hypot(points[:, 0], points[:, 1]) - R
    return np.abs(np.hypot(radial, points[:, 2]) - r)


def sample_points(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Centroids and edge midpoints of every triangle (where a flat triangle is farthest from the surface)."""
    corners = vertices[faces]
    weights = np.array([[1 / 3, 1 / 3, 1 / 3], [0.5, 0.5, 0], [0, 0.5, 0.5], [0.5, 0, 0.5]])
    return np.einsum("sk,mkd->msd", weights, corners).reshape(-1, 3)


@pytest.fixture(scope="module")
def exports():
    model = torus_model()
    results = {}
    for fmt, options in [("stl", ExportOptions()), ("stl-ascii", ExportOptions(ascii=True)), ("obj", ExportOptions()),
                         ("ply", ExportOptions()), ("ply-ascii", ExportOptions(ascii=True)), ("glb", ExportOptions()),
                         ("3mf", ExportOptions()), ("amf", ExportOptions()), ("wrl", ExportOptions())]:
        results[fmt] = export_model(model, fmt.split("-")[0], options)
    return results


def check_mesh(vertices, faces, deviation_bound, float32=False):
    loaded = trimesh.Trimesh(vertices=vertices, faces=faces, process=True)
    assert loaded.is_watertight
    assert loaded.is_winding_consistent
    assert loaded.volume > 0  # outward
    slack = FLOAT32 if float32 else 0.0
    assert abs(loaded.volume - TORUS_VOLUME) <= (TOL + slack) * TORUS_AREA
    vertex_error = torus_distance(np.asarray(loaded.vertices)).max()
    assert vertex_error <= 1e-12 + slack  # vertices lie on the exact surface
    sample_error = torus_distance(sample_points(np.asarray(loaded.vertices), np.asarray(loaded.faces))).max()
    assert sample_error <= TOL + slack
    assert sample_error <= deviation_bound + 1e-12  # the reported deviation is not an underestimate here
    return loaded


def test_report(exports):
    report = exports["stl"].report
    assert report["mesher"] == "knotwork" and report["tolerance"] == TOL
    assert report["watertight"] is True and report["valid"] is True
    assert 0 < report["deviation"] <= TOL + FLOAT32
    assert report["triangles"] > 1000
    assert report["exact_volume"] == pytest.approx(TORUS_VOLUME, rel=1e-9)
    assert abs(report["volume"] - TORUS_VOLUME) <= TOL * TORUS_AREA
    json.dumps(report)


def test_binary_stl_with_numpy_stl_and_trimesh(exports):
    result = exports["stl"]
    data = result.data
    count = struct.unpack_from("<I", data, 80)[0]
    assert len(data) == 84 + 50 * count == 84 + 50 * result.report["triangles"]
    assert not data[:5].lower().startswith(b"solid")
    read = numpy_stl.Mesh.from_file("ring.stl", fh=io.BytesIO(data))
    assert read.vectors.shape == (count, 3, 3)
    # stored facet normals are unit and outward-ish (right-hand rule of the stored vertices)
    normals = read.normals / np.linalg.norm(read.normals, axis=1, keepdims=True)
    computed = np.cross(read.vectors[:, 1] - read.vectors[:, 0], read.vectors[:, 2] - read.vectors[:, 0])
    computed /= np.linalg.norm(computed, axis=1, keepdims=True)
    assert np.all(np.einsum("ij,ij->i", normals, computed) > 0.999)
    volume, _, _ = read.get_mass_properties()
    assert abs(volume - TORUS_VOLUME) <= (TOL + FLOAT32) * TORUS_AREA
    loaded = trimesh.load(io.BytesIO(data), file_type="stl")
    check_mesh(loaded.vertices, loaded.faces, result.report["deviation"], float32=True)


def test_ascii_stl(exports):
    data = exports["stl-ascii"].data
    assert data.startswith(b"solid ring")
    read = numpy_stl.Mesh.from_file("ring.stl", fh=io.BytesIO(data))
    assert read.vectors.shape[0] == exports["stl-ascii"].report["triangles"]
    loaded = trimesh.load(io.BytesIO(data), file_type="stl")
    check_mesh(loaded.vertices, loaded.faces, exports["stl-ascii"].report["deviation"])


@pytest.mark.parametrize("fmt,file_type", [("obj", "obj"), ("ply", "ply"), ("ply-ascii", "ply"), ("3mf", "3mf")])
def test_text_and_binary_formats_with_trimesh(exports, fmt, file_type):
    result = exports[fmt]
    loaded = trimesh.load(io.BytesIO(result.data), file_type=file_type, force="mesh")
    assert len(loaded.faces) == result.report["triangles"]
    check_mesh(loaded.vertices, loaded.faces, result.report["deviation"])


def test_obj_and_ply_carry_normals(exports):
    obj_text = exports["obj"].data.decode()
    assert obj_text.count("\nvn ") == exports["obj"].report["vertices"]
    loaded = trimesh.load(io.BytesIO(exports["ply"].data), file_type="ply", process=False)
    normals = loaded.vertex_normals
    centre_dirs = loaded.vertices.copy()
    radial = centre_dirs[:, :2] / np.linalg.norm(centre_dirs[:, :2], axis=1, keepdims=True) * R
    outward = loaded.vertices - np.column_stack((radial, np.zeros(len(radial))))
    assert np.all(np.einsum("ij,ij->i", normals, outward) > 0)


def test_glb_is_valid_gltf_y_up_with_normals(exports):
    result = exports["glb"]
    gltf = pygltflib.GLTF2.load_from_bytes(result.data)
    assert gltf.asset.version == "2.0"
    primitive = gltf.meshes[0].primitives[0]
    assert primitive.attributes.NORMAL is not None
    position = gltf.accessors[primitive.attributes.POSITION]
    assert position.count == result.report["vertices"]
    assert gltf.accessors[primitive.indices].count == 3 * result.report["triangles"]
    # Y-up: the torus axis (CAD z, extent 2r) is glTF y; its plane (CAD x, y, extent 2R + 2r) is x and z
    low, high = np.array(position.min), np.array(position.max)
    np.testing.assert_allclose(high - low, [2 * (R + r), 2 * r, 2 * (R + r)], atol=1e-5)
    loaded = trimesh.load(io.BytesIO(result.data), file_type="glb", force="mesh")
    vertices = np.asarray(loaded.vertices) @ np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]])  # back to Z-up
    check_mesh(vertices, loaded.faces, result.report["deviation"], float32=True)
    base = gltf.materials[0].pbrMetallicRoughness.baseColorFactor
    assert base[0] == pytest.approx(((0.8 + 0.055) / 1.055) ** 2.4)  # sRGB 0.8 linearised


def test_amf_and_vrml(exports):
    amf = etree.fromstring(exports["amf"].data)
    assert amf.get("unit") == "millimeter"
    vertices = np.array([[float(v.findtext(f"coordinates/{a}")) for a in "xyz"] for v in amf.iter("vertex")])
    faces = np.array([[int(t.findtext(k)) for k in ("v1", "v2", "v3")] for t in amf.iter("triangle")])
    assert len(faces) == exports["amf"].report["triangles"]
    check_mesh(vertices, faces, exports["amf"].report["deviation"])
    wrl = exports["wrl"].data
    assert wrl.startswith(b"#VRML V2.0 utf8")
    assert b"IndexedFaceSet" in wrl
    points = np.array(wrl.split(b"point [")[1].split(b"]")[0].replace(b",", b" ").split(), dtype=float).reshape(-1, 3)
    assert points.shape[0] == exports["wrl"].report["vertices"]
    assert torus_distance(points).max() <= exports["wrl"].report["deviation"]


def test_occ_mesher_deviation_is_measured_honestly():
    result = export_model(torus_model(), "stl", ExportOptions(mesher="occ", tolerance=TOL))
    report = result.report
    assert report["mesher"] == "occ"
    loaded = trimesh.load(io.BytesIO(result.data), file_type="stl")
    actual = torus_distance(sample_points(np.asarray(loaded.vertices), np.asarray(loaded.faces))).max()
    # the report is an upper bound of the distance actually found at the samples, and tight (within 5 %)
    assert actual <= report["deviation"] + FLOAT32
    assert report["deviation"] <= 1.05 * actual + FLOAT32
    check_mesh(loaded.vertices, loaded.faces, report["deviation"], float32=True)


def test_relative_tolerance_scales_with_the_model():
    result = export_model(torus_model(), "obj", ExportOptions(tolerance=1e-3, relative=True))
    diagonal = math.sqrt(2 * (2 * (R + r)) ** 2 + (2 * r) ** 2)
    assert result.report["tolerance"] == pytest.approx(1e-3 * diagonal, rel=1e-6)
    assert result.report["deviation"] <= result.report["tolerance"]


def test_finer_tolerance_gives_more_triangles_and_smaller_error():
    coarse = export_model(torus_model(), "ply", ExportOptions(tolerance=0.05))
    fine = export_model(torus_model(), "ply", ExportOptions(tolerance=0.002))
    assert fine.report["triangles"] > 4 * coarse.report["triangles"]
    assert abs(fine.report["volume"] - TORUS_VOLUME) < abs(coarse.report["volume"] - TORUS_VOLUME)
    assert abs(fine.report["volume"] - TORUS_VOLUME) <= 0.002 * TORUS_AREA


def test_several_faces_are_oriented_outward_as_one_solid():
    from tests.test_bridge import cube_patches

    model = Model.single("cube", faces=tuple(cube_patches(2.0, flip=(0, 2, 5))))
    result = export_model(model, "stl")
    loaded = trimesh.load(io.BytesIO(result.data), file_type="stl")
    assert loaded.is_watertight and loaded.is_winding_consistent
    assert loaded.volume == pytest.approx(8.0, rel=1e-6)
    assert result.report["watertight"] is True and result.report["volume"] == pytest.approx(8.0, rel=1e-6)


# -- imported meshes --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def imported_stl(exports):
    return import_model(exports["stl"].data, "stl")


def test_stl_import_report(imported_stl, exports):
    report = imported_stl.report
    assert report["triangles"] == exports["stl"].report["triangles"]
    assert report["watertight"] is True
    assert report["volume"] == pytest.approx(exports["stl"].report["volume"], rel=1e-6)
    assert report["valid"] is None and report["mesher"] == "imported"


@pytest.mark.parametrize("fmt", ["stl", "obj", "ply", "glb", "3mf", "amf", "wrl"])
def test_imported_mesh_exports_to_every_mesh_format(imported_stl, fmt):
    result = export_model(imported_stl.model, fmt)
    assert result.report["triangles"] == imported_stl.report["triangles"]
    assert result.report["mesher"] == "imported"
    assert result.report["tolerance"] is None and result.report["deviation"] is None
    if fmt in ("stl", "obj", "ply", "glb", "3mf"):
        again = import_model(result.data, fmt)
        assert again.report["volume"] == pytest.approx(imported_stl.report["volume"], rel=1e-6)


@pytest.mark.parametrize("fmt", ["obj", "ply", "glb", "3mf"])
def test_mesh_round_trip_through_each_importer(exports, fmt):
    back = import_model(exports[fmt].data, fmt)
    assert back.report["triangles"] == exports[fmt].report["triangles"]
    assert back.report["watertight"] is True
    assert back.report["volume"] == pytest.approx(exports[fmt].report["volume"], rel=1e-6)


def test_small_mesh_becomes_a_faceted_solid():
    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    data = box.export(file_type="stl")
    mesh_model = import_model(data, "stl").model
    for fmt in ("step", "iges", "brep"):
        result = export_model(mesh_model, fmt)
        assert result.report["solids"] == 1 and result.report["faces"] == 12
        assert result.report["volume"] == pytest.approx(6.0, rel=1e-12)
        assert result.report["warnings"]
    back = import_model(export_model(mesh_model, "step").data, "step")
    assert back.report["volume"] == pytest.approx(6.0, rel=1e-12)


def test_large_mesh_is_refused_as_a_faceted_brep(monkeypatch):
    from service.exchange import limits

    monkeypatch.setattr(limits, "MAX_FACETED_TRIANGLES", 100)
    sphere = trimesh.creation.icosphere(subdivisions=3)
    model = import_model(sphere.export(file_type="stl"), "stl").model
    with pytest.raises(ExchangeError) as info:
        export_model(model, "step")
    assert info.value.field == "model" and "faceted" in info.value.message


def test_curves_only_model_has_no_mesh():
    model = Model.single("wire", curves=(primitives.circle((0, 0, 0), 1.0),))
    with pytest.raises(ExchangeError) as info:
        export_model(model, "stl")
    assert info.value.field == "model"


def test_3mf_is_reproducible_and_well_formed(exports):
    again = export_model(torus_model(), "3mf")
    assert again.data == exports["3mf"].data
    with zipfile.ZipFile(io.BytesIO(again.data)) as archive:
        names = set(archive.namelist())
        assert {"[Content_Types].xml", "_rels/.rels", "3D/3dmodel.model"} <= names
        model = etree.fromstring(archive.read("3D/3dmodel.model"))
        assert model.get("unit") == "millimeter"


def test_glb_import_applies_node_transforms():
    """A GLB written by trimesh with a translated node comes back placed (and Z-up)."""
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    scene = trimesh.Scene()
    scene.add_geometry(box, transform=trimesh.transformations.translation_matrix([0.0, 10.0, 0.0]))
    back = import_model(scene.export(file_type="glb"), "glb")
    centre = (np.array(back.report["bbox"]["min"]) + np.array(back.report["bbox"]["max"])) / 2
    np.testing.assert_allclose(centre, [0.0, 0.0, 10.0], atol=1e-6)  # glTF y is CAD z
    assert back.report["volume"] == pytest.approx(1.0, rel=1e-6)


def test_mesh_model_gives_the_mesh_the_exporters_write():
    from service.exchange import mesh_model

    mesh, source = mesh_model(torus_model(), ExportOptions(tolerance=TOL))
    assert mesh.mesher == "knotwork" and mesh.deviation <= TOL
    assert source["valid"] is True and source["exact_volume"] == pytest.approx(TORUS_VOLUME, rel=1e-9)
    assert torus_distance(sample_points(mesh.vertices, mesh.triangles)).max() <= TOL
    step = export_model(torus_model(), "step").data
    imported = import_model(step, "step").model
    mesh, source = mesh_model(imported, ExportOptions(tolerance=TOL))  # B-rep: the kernel, in the sandbox
    assert mesh.mesher == "knotwork" and mesh.deviation <= TOL
    assert torus_distance(sample_points(mesh.vertices, mesh.triangles)).max() <= mesh.deviation + 1e-12


def test_brepmesh_refuses_an_absurd_tolerance():
    with pytest.raises(ExchangeError) as info:
        export_model(torus_model(), "stl", ExportOptions(mesher="occ", tolerance=1e-9))
    assert info.value.field == "tolerance"
    with pytest.raises(ExchangeError) as info:
        export_model(torus_model(), "stl", ExportOptions(tolerance=1e-15))  # the kernel's own limit
    assert info.value.field == "tolerance"
