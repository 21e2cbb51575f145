"""Kernel B-rep bodies as document parts (issue 14): JSON, reports, exports, and STEP -> JSON -> STEP round trips.

Oracles: exact volumes and areas of constructed bodies (``tests/brep_bodies.py``); OpenCascade's adaptive
``BRepGProp`` (1e-10) and ``BRepCheck_Analyzer`` on an independent read of every exported file (the plain
``STEPControl_Reader`` / ``IGESControl_Reader`` / ``BRepTools.Read``, not the importer's XCAF path); face and
edge counts of the source; trimesh for the meshes.

"The same area and volume" after STEP -> JSON -> STEP: to ``ROUND_TRIP_RTOL`` (1e-9) relative of the
source's own geometry where every face converted directly (B-splines, planes), else of what OpenCascade's
own ``BRepBuilderAPI_NurbsConvert`` of the whole source gives: analytic faces (cylinders, cones, ...) reach
the kernel through that conversion, whose p-curves are fits (3e-8 on the conical part), exactly as in
``tests/test_brep_bridge.py``.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from brep_bodies import box
from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert
from OCP.BRepCheck import BRepCheck_Analyzer
from OCP.BRepGProp import BRepGProp
from OCP.GProp import GProp_GProps
from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE
from OCP.TopoDS import TopoDS_Shape
from shared_corpus import CORPUS, REPO
from test_corpus import independent_shape

from service.exchange import ExportOptions, export_model, format_from_filename, import_model
from service.model import Model, ModelError, model_digest, model_from_json, model_record
from service.occ.bridge import count

ROUND_TRIP_RTOL = 1e-9
CORPUS_FILES = sorted(p.name for p in CORPUS.glob("*")
                      if p.suffix.lower() in (".step", ".stp", ".igs", ".iges", ".brep")) if CORPUS.is_dir() else []
needs_corpus = pytest.mark.skipif(not CORPUS.is_dir(), reason=f"the shared corpus {CORPUS} is not present")


def properties(shape: TopoDS_Shape) -> tuple[float, float]:
    volume, area = GProp_GProps(), GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, volume, 1e-10, False)
    BRepGProp.SurfaceProperties_s(shape, area, 1e-10, False)
    return volume.Mass(), area.Mass()


def relative(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def assert_same_solid(source: TopoDS_Shape, result: TopoDS_Shape) -> None:
    """Same face and edge counts, valid, same area and volume (see the module docstring)."""
    assert BRepCheck_Analyzer(result).IsValid()
    for kind in (TopAbs_FACE, TopAbs_EDGE):
        assert count(result, kind) == count(source, kind)
    volume, area = properties(result)
    source_volume, source_area = properties(source)
    nurbs_volume, nurbs_area = properties(BRepBuilderAPI_NurbsConvert(source, True).Shape())
    assert min(relative(area, source_area), relative(area, nurbs_area)) <= ROUND_TRIP_RTOL
    floor = 1e-12 * area**1.5  # shells that enclose nothing
    assert min(abs(volume - source_volume) - ROUND_TRIP_RTOL * abs(source_volume),
               abs(volume - nurbs_volume) - ROUND_TRIP_RTOL * abs(nurbs_volume)) <= floor


def holed_box_model() -> tuple[Model, float, float]:
    known = box((20.0, 10.0, 5.0), hole=(10.0, 5.0, 3.0))
    return Model.single("holed", body=known.body, color=(1.0, 0.0, 0.0)), known.volume, known.area


# -- the document ----------------------------------------------------------------------------------------------------
def test_a_body_part_round_trips_through_the_document_json():
    model, _, _ = holed_box_model()
    part = model.parts[0]
    assert part.kind == "body" and part.body is not None
    record = model_record(model)
    assert record["parts"][0]["body"]["type"] == "brep_body"
    back = model_from_json(json.loads(json.dumps(record)))
    assert back == model and model_digest(back) == model_digest(model)
    assert back.parts[0].body.to_dict() == part.body.to_dict()


def test_a_bad_body_is_refused_naming_its_field():
    model, _, _ = holed_box_model()
    record = model_record(model)
    record["parts"][0]["body"]["faces"][0]["surface"]["knots_u"][0] = "x"
    with pytest.raises(ModelError) as info:
        model_from_json(record)
    assert info.value.field.startswith("parts[0].body.faces[0]")
    record = model_record(model)
    record["parts"][0]["face_colors"] = [[1, 0, 0]]
    with pytest.raises(ModelError) as info:
        model_from_json(record)
    assert info.value.field == "parts[0].face_colors"
    record = model_record(model)
    record["parts"][0]["faces"] = model_record(Model.single("s", faces=[model.parts[0].body.faces[0].surface])
                                               )["parts"][0]["faces"]
    with pytest.raises(ModelError, match="one kind of geometry"):
        model_from_json(record)


def test_a_body_upload_reports_the_kernels_quadrature():
    model, volume, area = holed_box_model()
    data = json.dumps(model_record(model)).encode()
    imported = import_model(data, "json")
    report = imported.report
    assert imported.model.parts[0].kind == "body"
    assert report["volume"] == pytest.approx(volume, rel=1e-10)
    assert report["area"] == pytest.approx(area, rel=1e-10)
    assert report["valid"] is True and report["faces"] == 7 and report["solids"] == 1
    np.testing.assert_allclose(report["centroid"], [10.0, 5.0, 2.5], atol=1e-9)


@pytest.mark.parametrize("fmt,reader", [("step", "step"), ("iges", "iges"), ("brep", "brep")])
def test_a_body_part_exports_to_the_brep_formats(tmp_path, fmt, reader):
    model, volume, area = holed_box_model()
    result = export_model(model, fmt)
    path = tmp_path / f"out.{fmt}"
    path.write_bytes(result.data)
    shape = independent_shape(path)
    assert BRepCheck_Analyzer(shape).IsValid()
    assert count(shape, TopAbs_FACE) == 7
    if fmt != "iges":  # IGES faces mode writes trimmed surfaces, no solid
        v, a = properties(shape)
        assert v == pytest.approx(volume, rel=1e-9) and a == pytest.approx(area, rel=1e-9)
    else:
        assert properties(shape)[1] == pytest.approx(area, rel=1e-9)


def test_a_body_part_meshes_with_the_kernel_watertight():
    model, volume, area = holed_box_model()
    result = export_model(model, "stl", ExportOptions(tolerance=1e-3))
    report = result.report
    assert report["mesher"] == "knotwork" and report["fallback_faces"] == [] and report["watertight"] is True
    assert report["deviation"] <= 1e-3
    mesh = trimesh.load(io.BytesIO(result.data), file_type="stl")
    assert mesh.is_watertight
    assert abs(mesh.volume - volume) <= report["deviation"] * area * 1.01
    occ = export_model(model, "stl", ExportOptions(tolerance=1e-3, mesher="occ")).report
    assert occ["mesher"] == "occ" and occ["watertight"] is True


# -- STEP -> kernel JSON -> STEP on the corpus ------------------------------------------------------------------------
@needs_corpus
@pytest.mark.slow
@pytest.mark.parametrize("name", CORPUS_FILES)
def test_step_to_json_to_step_is_the_same_part(tmp_path, name):
    """Every corpus file (STEP, and the IGES and BREP ones too) -> kernel JSON -> STEP."""
    source_path = CORPUS / name
    source = independent_shape(source_path)
    document = export_model(import_model(source_path.read_bytes(), format_from_filename(name)).model, "json")
    assert document.report["warnings"] == []
    parts = json.loads(document.data)["parts"]
    # Trimmed bodies, not patches; an assembly's wireframe parts (as1_pe's) are their edges as curves.
    assert any(part.get("body") for part in parts)
    assert all(part["faces"] == [] and (part.get("body") or part["curves"]) for part in parts)
    back = import_model(document.data, "json").model
    step = export_model(back, "step")
    path = tmp_path / "back.step"
    path.write_bytes(step.data)
    assert_same_solid(source, independent_shape(path))


@needs_corpus
def test_json_of_an_imported_brep_with_a_bad_face_keeps_the_untrimmed_form(monkeypatch):
    """A face the bridge cannot convert: the part is written as untrimmed patches and a warning names it."""
    from service.occ import brep_bridge

    original = brep_bridge._outer_first

    def failing(face):
        if len(face.loops) > 1:
            raise brep_bridge.ConversionError("refused by the test")
        return original(face)

    monkeypatch.setattr(brep_bridge, "_outer_first", failing)
    model = import_model((CORPUS / "cax-if_io1-cm-214.stp").read_bytes(), "step").model
    result = export_model(model, "json")
    part = json.loads(result.data)["parts"][0]
    assert "body" not in part and len(part["faces"]) == 29
    assert any("refused by the test" in w for w in result.report["warnings"])


@needs_corpus
def test_cli_step_to_json_to_step(tmp_path):
    name = "conical-surface_conical-surface.step"
    env_python = [sys.executable, "-m", "service.cli"]
    for source, target in ((str(CORPUS / name), "part.json"), ("part.json", "back.step")):
        done = subprocess.run([*env_python, "convert", source, target], cwd=tmp_path, capture_output=True, text=True,
                              env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"}, timeout=300)
        assert done.returncode == 0, done.stderr
    assert json.loads((tmp_path / "part.json").read_text())["parts"][0]["body"]["type"] == "brep_body"
    assert_same_solid(independent_shape(CORPUS / name), independent_shape(tmp_path / "back.step"))
