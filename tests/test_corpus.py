"""Real third-party files (../shared/corpus/): import, measure, convert to every mesh format and to NURBS.

Oracles: an independent OpenCascade read of each file in this process (the
plain ``STEPControl_Reader`` / ``IGESControl_Reader`` / ``BRepTools.Read``,
not the XDE reader the importer uses) integrated with the adaptive
``BRepGProp`` form (1e-10) - the report's volume and area must be the same;
the mesh volume bound ``|V_mesh - V| <= deviation * area``; independent
readers for the meshes (trimesh, lxml); and, for the NURBS faces, points of
each trimmed B-rep face (a UV grid classified inside the face) projected
onto the kernel face made from it.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
import trimesh
from lxml import etree
from OCP.BRep import BRep_Builder
from OCP.BRepAdaptor import BRepAdaptor_Surface
from OCP.BRepGProp import BRepGProp
from OCP.BRepTools import BRepTools
from OCP.BRepTopAdaptor import BRepTopAdaptor_FClass2d
from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
from OCP.gp import gp_Pnt, gp_Pnt2d
from OCP.GProp import GProp_GProps
from OCP.IGESControl import IGESControl_Reader
from OCP.STEPControl import STEPControl_Reader
from OCP.TopAbs import TopAbs_FACE, TopAbs_IN
from OCP.TopoDS import TopoDS_Shape
from shared_corpus import CORPUS  # noqa: E402

from service.exchange import ExportOptions, export_model, format_from_filename, import_model
from service.exchange.kernel_json import model_to_json
from service.occ import bridge

FILES = sorted(p.name for p in CORPUS.glob("*") if p.suffix.lower() in (".step", ".stp", ".igs", ".iges", ".brep")) \
    if CORPUS.is_dir() else []

pytestmark = pytest.mark.skipif(not CORPUS.is_dir(), reason=f"the shared corpus {CORPUS} is not present")

#: Mesh tolerance for the conversions: relative to the model's size (the corpus spans 10 mm to 5 m).
MESH = ExportOptions(tolerance=2e-3, relative=True, angular_tolerance=0.5)


def independent_shape(path: Path) -> TopoDS_Shape:
    suffix = path.suffix.lower()
    if suffix in (".step", ".stp"):
        reader = STEPControl_Reader()
        assert str(reader.ReadFile(str(path))).endswith("RetDone")
        reader.TransferRoots()
        return reader.OneShape()
    if suffix in (".igs", ".iges"):
        reader = IGESControl_Reader()
        assert str(reader.ReadFile(str(path))).endswith("RetDone")
        reader.TransferRoots()
        return reader.OneShape()
    shape = TopoDS_Shape()
    BRepTools.Read_s(shape, str(path), BRep_Builder())
    return shape


def adaptive(shape: TopoDS_Shape) -> tuple[float, float]:
    volume, area = GProp_GProps(), GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, volume, 1e-10, True)
    BRepGProp.SurfaceProperties_s(shape, area, 1e-10)
    return volume.Mass(), area.Mass()


@pytest.fixture(scope="module")
def imported():
    results = {}
    for name in FILES:
        path = CORPUS / name
        results[name] = import_model(path.read_bytes(), format_from_filename(name))
    return results


def test_corpus_is_complete():
    assert len(FILES) >= 15, FILES


@pytest.mark.parametrize("name", FILES)
def test_import_reports_what_opencascade_integrates(imported, name):
    result = imported[name]
    report = result.report
    shape = independent_shape(CORPUS / name)
    volume, area = adaptive(shape)
    assert report["valid"] is True
    assert report["faces"] == bridge.count(shape, TopAbs_FACE)
    assert report["volume"] == pytest.approx(volume, rel=1e-9)
    assert report["area"] == pytest.approx(area, rel=1e-9)
    assert report["solids"] >= 1
    assert result.model.parts[0].brep is not None and result.model.name


def test_unit_variants_of_the_cube_are_the_same_millimetre_cube(imported):
    reports = [imported[f"cube-units_cube-{unit}.step"].report for unit in ("mm", "m", "in")]
    assert [r["unit"] for r in reports] == ["mm", "m", "inch"]
    for report in reports:
        assert report["volume"] == pytest.approx(1e9, rel=1e-12)  # a 1 m cube in mm^3
        assert report["area"] == pytest.approx(6e6, rel=1e-12)
        np.testing.assert_allclose(report["bbox"]["min"], [0, 0, 0], atol=1e-6)
        np.testing.assert_allclose(report["bbox"]["max"], [1000, 1000, 1000], rtol=1e-12, atol=1e-6)


def test_as1_files_from_different_systems_agree(imported):
    oc = imported["cax-if_as1-oc-214.stp"].report
    tu = imported["cax-if_as1-tu-203.stp"].report
    assert oc["solids"] == tu["solids"] == 18 and oc["faces"] == tu["faces"] == 160
    assert oc["volume"] == pytest.approx(tu["volume"], rel=1e-8)
    pe = imported["cax-if_as1_pe_203.stp"].report
    brep = imported["cax-if-brep_as1_pe_203.brep"].report
    assert pe["unit"] == "inch" and pe["volume"] == pytest.approx(brep["volume"], rel=1e-9)
    span = np.subtract(pe["bbox"]["max"], pe["bbox"]["min"])
    assert span.max() == pytest.approx(200 * 25.4, rel=1e-6)  # the 200-inch span, in millimetres


def _check_mesh_file(fmt: str, data: bytes, report: dict, exact_volume: float | None, exact_area: float) -> None:
    if fmt in ("stl", "obj", "ply", "glb", "3mf"):
        loaded = trimesh.load(io.BytesIO(data), file_type=fmt, force="mesh", process=False)
        assert len(loaded.faces) == report["triangles"]
    elif fmt == "amf":
        assert len(list(etree.fromstring(data).iter("triangle"))) == report["triangles"]
    else:
        assert data.startswith(b"#VRML V2.0") and b"IndexedFaceSet" in data
    assert report["mesher"] == "knotwork"  # the kernel meshes imported B-reps by default (issue 14)
    assert report["fallback_faces"] == []  # every corpus face meshed by the kernel
    assert report["watertight"] is True
    assert report["deviation"] <= report["tolerance"] * (1 + 1e-9) + 1e-6
    if exact_volume is not None:
        rounding = 1e-12 * abs(exact_volume)  # the sums themselves
        assert abs(report["volume"] - exact_volume) <= report["deviation"] * exact_area * (1 + 1e-6) + rounding


@pytest.mark.slow
@pytest.mark.parametrize("name", FILES)
def test_converts_to_every_mesh_format(imported, name):
    model = imported[name].model
    exact_volume, exact_area = imported[name].report["volume"], imported[name].report["area"]
    for fmt in ("stl", "obj", "ply", "glb", "3mf", "amf", "wrl"):
        result = export_model(model, fmt, MESH)
        _check_mesh_file(fmt, result.data, result.report, exact_volume, exact_area)


def face_samples(face, count: int = 7) -> np.ndarray:
    """Points inside a trimmed B-rep face: a UV grid over its bounds, kept where the face classifies IN."""
    u0, u1, v0, v1 = BRepTools.UVBounds_s(face)
    adaptor = BRepAdaptor_Surface(face)
    classifier = BRepTopAdaptor_FClass2d(face, 1e-9)
    points = []
    for u in np.linspace(u0, u1, count + 2)[1:-1]:
        for v in np.linspace(v0, v1, count + 2)[1:-1]:
            if classifier.Perform(gp_Pnt2d(u, v)) == TopAbs_IN:
                p = adaptor.Value(u, v)
                points.append([p.X(), p.Y(), p.Z()])
    return np.array(points).reshape(-1, 3)


@pytest.mark.parametrize("name", FILES)
def test_converts_to_one_trimmed_nurbs_face_per_brep_face(imported, name):
    """The JSON of an imported part is its trimmed body (issue 14; it was one untrimmed patch per face): one
    body face per B-rep face, in ``TopExp`` order, on a surface the face's own points lie on. An assembly is a
    document of parts: every part of every file is checked."""
    from geometry.brep import BRepBody

    model = imported[name].model
    document = model_to_json(model)
    report = imported[name].report
    diagonal = float(np.linalg.norm(np.subtract(report["bbox"]["max"], report["bbox"]["min"])))
    bound = 1e-9 * diagonal  # conversions to NURBS are exact for the analytic surfaces in these files
    sampled = total = 0
    by_id = {part["id"]: part for part in document["parts"]}
    for part, part_report in zip(model.parts, report["parts"], strict=True):
        assert part_report["id"] == part.id
        faces = bridge.iter_faces(bridge.brep_from_bytes(part.brep))
        if not faces:  # a wireframe part: its edges are curves
            continue
        record = by_id[part.id]
        assert record["faces"] == []
        body = BRepBody.from_dict(record["body"])
        assert body.n_faces == len(faces) == part_report["faces"]
        total += len(faces)
        for face, kernel_face in zip(faces, body.faces):
            occ = bridge.surface_to_occ(kernel_face.surface.clamp())
            for point in face_samples(face):
                projection = GeomAPI_ProjectPointOnSurf(gp_Pnt(*point), occ)
                assert projection.NbPoints() > 0
                assert projection.LowerDistance() <= bound, (name, projection.LowerDistance(), bound)
                sampled += 1
    assert sampled >= total  # at least one interior point per face on average


def test_converted_json_reimports(imported):
    result = export_model(imported["cax-if_sg1-c5-214.stp"].model, "json")
    back = import_model(result.data, "json")
    assert back.model.parts[0].kind == "body" and back.model.parts[0].body.n_faces == 16
