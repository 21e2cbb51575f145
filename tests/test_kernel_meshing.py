"""The kernel as the mesher of imported B-reps (issue 14): face mapping, watertight exports, the BRepMesh fallback.

Oracles: OpenCascade's ``BRepExtrema_DistShapeShape`` (a triangle's centroid lies on the source face its
``face_index`` names, within the measured deviation), ``BRepGProp`` (the exact volume; the mesh volume
bound ``|V_mesh - V| <= deviation * area``), trimesh as an independent reader of the STL and GLB files
(watertight per connected body), and the analytic cylinder (the distance of a fallback face's points
from the axis).
"""

from __future__ import annotations

import io

import build123d as bd
import numpy as np
import pytest
import trimesh
from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
from OCP.BRepExtrema import BRepExtrema_DistShapeShape
from OCP.BRepGProp import BRepGProp
from OCP.gp import gp_Pnt
from OCP.GProp import GProp_GProps
from OCP.STEPControl import STEPControl_Reader
from OCP.TopAbs import TopAbs_INTERNAL
from OCP.TopoDS import TopoDS_Compound
from shared_corpus import CORPUS

from service.exchange import ExportOptions, export_model, import_model
from service.occ.bridge import brep_to_bytes, iter_faces
from service.occ.kernel_meshing import mesh_shape_kernel

TOL = 1e-2
CORPUS_FILES = ["cax-if_sg1-c5-214.stp", "cax-if_io1-cm-214.stp", "conical-surface_conical-surface.step"]


def read_step(path) -> object:
    reader = STEPControl_Reader()
    assert str(reader.ReadFile(str(path))).endswith("RetDone")
    reader.TransferRoots()
    return reader.OneShape()


def exact(shape) -> tuple[float, float]:
    """Volume and area by OpenCascade's adaptive integration (1e-10)."""
    volume, area = GProp_GProps(), GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, volume, 1e-10, False)
    BRepGProp.SurfaceProperties_s(shape, area, 1e-10, False)
    return volume.Mass(), area.Mass()


def distance_to(face, point: np.ndarray) -> float:
    vertex = BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, point))).Vertex()
    extrema = BRepExtrema_DistShapeShape(vertex, face)
    assert extrema.IsDone()
    return extrema.Value()


def holed_plate_step(tmp_path) -> bytes:
    """A 20 x 20 x 5 plate with a radius-4 hole through it (6 planes and one cylinder), as STEP bytes."""
    part = bd.Box(20, 20, 5) - bd.Cylinder(4, 5)
    path = tmp_path / "plate.step"
    bd.export_step(part, str(path))
    return path.read_bytes()


PLATE_VOLUME = 20 * 20 * 5 - np.pi * 16 * 5


@pytest.mark.skipif(not CORPUS.is_dir(), reason=f"the shared corpus {CORPUS} is not present")
@pytest.mark.parametrize("name", CORPUS_FILES)
def test_face_index_names_the_source_face(name):
    """Every face is meshed by the kernel, and sampled triangles lie on the source face their index names."""
    shape = read_step(CORPUS / name)
    result = mesh_shape_kernel(shape, TOL, 0.5)
    mesh = result.mesh
    assert mesh.mesher == "knotwork" and result.fallback_faces == () and result.warnings == ()
    assert mesh.deviation <= TOL
    faces = iter_faces(shape)
    assert set(np.unique(mesh.face_index).tolist()) == set(range(len(faces)))
    rng = np.random.default_rng(7)
    for f, face in enumerate(faces):
        mine = np.flatnonzero(mesh.face_index == f)
        for t in rng.choice(mine, size=min(3, mine.size), replace=False):
            centroid = mesh.vertices[mesh.triangles[t]].mean(axis=0)
            assert distance_to(face, centroid) <= mesh.deviation * (1 + 1e-6) + 1e-7, (f, t)


@pytest.mark.skipif(not CORPUS.is_dir(), reason=f"the shared corpus {CORPUS} is not present")
@pytest.mark.parametrize("fmt", ["stl", "glb"])
def test_assembly_exports_are_watertight_per_solid(fmt):
    """as1 (18 solids): each solid's mesh in the STL / GLB is closed, and the volume is within the bound."""
    path = CORPUS / "cax-if_as1-oc-214.stp"
    volume, area = exact(read_step(path))
    model = import_model(path.read_bytes(), "step").model
    result = export_model(model, fmt, ExportOptions(tolerance=TOL))
    report = result.report
    assert report["mesher"] == "knotwork" and report["fallback_faces"] == [] and report["watertight"] is True
    loaded = trimesh.load(io.BytesIO(result.data), file_type=fmt, force="mesh")
    bodies = loaded.split(only_watertight=False)
    assert len(bodies) == 18 and all(body.is_watertight for body in bodies)
    assert abs(report["volume"] - volume) <= report["deviation"] * area
    assert abs(sum(body.volume for body in bodies) - volume) <= report["deviation"] * area * 1.01


def refuse_rational_faces(monkeypatch) -> None:
    """The kernel refuses every face on a rational surface (here: the plate's cylinder), as if it could not mesh it
    (the hook ``tests/test_tessellate_brep.py`` uses to refuse a face)."""
    import geometry.tessellate_brep as module

    original = module._mesh_face

    def refusing(face, boundary, points3d, tol, angular):
        if face.surface.weights is not None:
            return module._failed("refused by the test")
        return original(face, boundary, points3d, tol, angular)

    monkeypatch.setattr(module, "_mesh_face", refusing)


def test_a_face_the_kernel_refuses_is_filled_from_brepmesh_and_stays_stitched(monkeypatch, tmp_path):
    model = import_model(holed_plate_step(tmp_path), "step").model
    plain = export_model(model, "stl", ExportOptions(tolerance=TOL))
    assert plain.report["fallback_faces"] == []
    refuse_rational_faces(monkeypatch)
    result = export_model(model, "stl", ExportOptions(tolerance=TOL))  # the sandbox forks: it sees the patch
    report = result.report
    assert report["mesher"] == "knotwork" and len(report["fallback_faces"]) == 1
    assert any("BRepMesh" in w and "refused by the test" in w for w in report["warnings"])
    assert report["watertight"] is True
    loaded = trimesh.load(io.BytesIO(result.data), file_type="stl")
    assert loaded.is_watertight and len(loaded.split(only_watertight=False)) == 1
    assert abs(loaded.volume - PLATE_VOLUME) <= report["deviation"] * report["exact_area"] * 1.01
    # the hole's triangles (every corner on the cylinder) stay within the reported deviation of it
    vertices, triangles = np.asarray(loaded.vertices), np.asarray(loaded.faces)
    radius = np.hypot(vertices[:, 0], vertices[:, 1])
    on_hole = np.all(np.abs(radius[triangles] - 4.0) < 1e-5, axis=1)
    assert on_hole.sum() > 10
    rng = np.random.default_rng(3)
    weights = rng.dirichlet(np.ones(3), size=(int(on_hole.sum()), 8))
    samples = np.einsum("tsk,tkd->tsd", weights, vertices[triangles[on_hole]]).reshape(-1, 3)
    float32 = 1e-5
    assert np.abs(np.hypot(samples[:, 0], samples[:, 1]) - 4.0).max() <= report["deviation"] + float32
    assert report["deviation"] <= 2 * TOL  # BRepMesh asked for TOL; measured, not assumed


def test_a_face_the_kernel_refuses_keeps_its_colour_index(monkeypatch, tmp_path):
    """The fallback face's triangles carry its source face index (what face colours are looked up by)."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_Cylinder

    part = bd.Box(20, 20, 5) - bd.Cylinder(4, 5)
    faces = iter_faces(part.wrapped)
    cylinder = [i for i, f in enumerate(faces) if BRepAdaptor_Surface(f).GetType() == GeomAbs_Cylinder]
    refuse_rational_faces(monkeypatch)
    result = mesh_shape_kernel(part.wrapped, TOL, 0.5)
    assert result.fallback_faces == tuple(cylinder) and result.mesh.mesher == "knotwork"
    mesh = result.mesh
    hole = mesh.triangles[mesh.face_index == cylinder[0]]
    assert hole.shape[0] > 10
    radius = np.hypot(mesh.vertices[hole, 0], mesh.vertices[hole, 1])
    np.testing.assert_allclose(radius, 4.0, atol=1e-9)  # every vertex on the exact surface
    # stitched: every edge of the whole mesh is used twice, once in each direction
    edges = np.concatenate([mesh.triangles[:, [0, 1]], mesh.triangles[:, [1, 2]], mesh.triangles[:, [2, 0]]])
    forward = {tuple(e) for e in edges.tolist()}
    assert len(forward) == edges.shape[0] and all((b, a) in forward for a, b in forward)


def test_a_part_the_bridge_cannot_convert_is_meshed_by_brepmesh_whole():
    """An INTERNAL face fails the conversion: the part falls back to BRepMesh, with a warning, not an error."""
    from OCP.BRep import BRep_Builder

    part = bd.Box(20, 20, 5) - bd.Cylinder(4, 5)
    builder, compound = BRep_Builder(), TopoDS_Compound()
    builder.MakeCompound(compound)
    builder.Add(compound, part.wrapped)
    builder.Add(compound, bd.Box(1, 1, 1).faces()[0].wrapped.Oriented(TopAbs_INTERNAL))
    result = mesh_shape_kernel(compound, TOL, 0.5)
    assert result.mesh.mesher == "occ" and result.fallback_faces == tuple(range(8))
    assert "INTERNAL" in result.warnings[0] and "BRepMesh" in result.warnings[0]


def test_occ_mesher_is_still_brepmesh(tmp_path):
    model = import_model(holed_plate_step(tmp_path), "step").model
    report = export_model(model, "stl", ExportOptions(tolerance=TOL, mesher="occ")).report
    assert report["mesher"] == "occ" and report["fallback_faces"] == []
    assert any("mesher=occ" in w for w in report["warnings"])


def test_brep_part_round_trip_bytes_mesh_the_same(tmp_path):
    """A BREP upload is meshed by the kernel too; the same part from STEP gives the same triangles."""
    step = holed_plate_step(tmp_path)
    model = import_model(step, "step").model
    brep = import_model(brep_to_bytes(bd.import_step(str(tmp_path / "plate.step")).wrapped), "brep").model
    a = export_model(model, "stl", ExportOptions(tolerance=TOL)).report
    b = export_model(brep, "stl", ExportOptions(tolerance=TOL)).report
    assert a["mesher"] == b["mesher"] == "knotwork" and a["triangles"] == b["triangles"]
    assert a["volume"] == pytest.approx(b["volume"], rel=1e-12)


@pytest.mark.skipif(not CORPUS.is_dir(), reason=f"the shared corpus {CORPUS} is not present")
def test_a_body_the_kernel_refuses_falls_back_to_brepmesh_not_to_an_error():
    """dm1-id-214 at 1e-3 mm: an edge needs more segments than the kernel allows; the part is BRepMesh's, watertight."""
    shape = read_step(CORPUS / "cax-if_dm1-id-214.stp")
    result = mesh_shape_kernel(shape, 1e-3, 0.5)
    assert result.mesh.mesher == "occ" and "edge segments" in result.warnings[0]
    assert result.fallback_faces == tuple(range(len(iter_faces(shape))))
    assert result.mesh.triangles.shape[0] > 0
