"""STEP, IGES, BREP and kernel JSON: exact NURBS round trips, schemas, units, names, colors, statics.

Oracles: the kernel data itself (control points, knots and weights must come
back bit for bit), closed-form volumes and areas (through OpenCascade's
adaptive integration, 1e-9 relative), the STEP and IGES text (entity names
and numbers, header fields), and an independent OpenCascade read
(``STEPControl_Reader``) where the test needs one.
"""

from __future__ import annotations

import math
import multiprocessing
import re
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from OCP.Interface import Interface_Static

from geometry import primitives
from geometry.surface import BSplineSurface
from service.exchange import (
    FORMATS,
    ExchangeError,
    ExportOptions,
    convert,
    export_model,
    format_from_filename,
    import_model,
)
from service.exchange.kernel_json import model_to_json
from service.model import Model
from service.occ.statics import STATICS_LOCK

STAMP = "2024-01-01T00:00:00"
TORUS = (5.0, 1.5)
TORUS_VOLUME = 2 * math.pi**2 * 5.0 * 1.5**2
TORUS_AREA = 4 * math.pi**2 * 5.0 * 1.5
SPHERE_VOLUME = 4 / 3 * math.pi * 2.0**3
SPHERE_AREA = 4 * math.pi * 2.0**2


def torus() -> Model:
    return Model.single("ring", faces=(primitives.torus(*TORUS),), color=(1.0, 0.5, 0.25))


def sphere() -> Model:
    return Model.single("ball", faces=(primitives.sphere(2.0),))


def patch(rational: bool, seed: int = 2) -> BSplineSurface:
    rng = np.random.default_rng(seed)
    knots_u = np.array([0, 0, 0, 0, 0.3, 0.3, 0.7, 1, 1, 1, 1.0])
    knots_v = np.array([0, 0, 0, 0.5, 1, 1, 1.0])
    # a smooth graph-like patch (a random net folds over itself, and area integrals of folds converge badly)
    x, y = np.meshgrid(np.linspace(0, 6, 7), np.linspace(0, 3, 4), indexing="ij")
    points = np.stack((x, y, rng.uniform(-0.5, 0.5, x.shape)), axis=-1)
    weights = rng.uniform(0.5, 2.0, (7, 4)) if rational else None
    return BSplineSurface(3, 2, knots_u, knots_v, points, weights)


def faces_back(result) -> list[BSplineSurface]:
    """The surfaces of an imported part's kernel JSON: its trimmed body's faces (issue 14; the JSON held one
    untrimmed patch per face before, a reversed face's u direction flipped, where a body face says ``reversed``)."""
    from geometry.brep import BRepBody

    document = model_to_json(result.model)
    body = BRepBody.from_dict(document["parts"][0]["body"])
    surfaces = [face.surface.clamp() for face in body.faces]  # periodic sources come unclamped
    return [s.reverse("u") if face.reversed else s for s, face in zip(surfaces, body.faces)]


#: The files carry every digit (17 significant, see service.occ.text), but OpenCascade's STEP and
#: IGES readers convert each coordinate by the file's unit factor, which moves some by one or two ulps
#: (measured: 6.5 -> 6.500000000000001). Knots and weights come back bit for bit.
READER_RTOL = 5e-16


def assert_same_nurbs(a: BSplineSurface, b: BSplineSurface, rtol: float = 0.0) -> None:
    assert (a.degree_u, a.degree_v) == (b.degree_u, b.degree_v)
    np.testing.assert_array_equal(a.knots_u, b.knots_u)
    np.testing.assert_array_equal(a.knots_v, b.knots_v)
    scale = float(np.abs(b.control_points).max())
    np.testing.assert_allclose(a.control_points, b.control_points, rtol=rtol, atol=rtol * scale)
    if a.weights is None:
        assert b.weights is None
    else:
        np.testing.assert_array_equal(a.weights, b.weights)


# -- registry ---------------------------------------------------------------------------
def test_registry():
    assert set(FORMATS) == {"step", "iges", "brep", "stl", "obj", "ply", "glb", "3mf", "amf", "wrl", "json"}
    for name, info in FORMATS.items():
        assert info.name == name
        for ext in info.extensions:
            assert format_from_filename(f"Some.Model{ext.upper()}") == name
    assert not FORMATS["amf"].can_import and FORMATS["amf"].can_export
    with pytest.raises(ExchangeError) as info:
        format_from_filename("model.xyz")
    assert info.value.field == "format"


def test_every_format_module_registers_what_its_row_says():
    from service.exchange import registry

    for name, info in FORMATS.items():
        handler = registry.handler(name)
        assert (handler.read is not None) == info.can_import, name
        assert (handler.write is not None) == info.can_export, name
        assert (handler.kind == "mesh") == info.mesh, name
    assert registry.handler("json").kind == "model" and registry.handler("step").kind == "brep"


def test_a_format_whose_module_is_missing_is_not_available(monkeypatch):
    from service.exchange import registry
    from service.exchange.formats import FormatInfo

    ghost = FormatInfo("ghost", (".ghost",), "model/ghost", True, True, True, (), "no_such_format_module")
    monkeypatch.setattr(registry, "FORMATS", {**FORMATS, "ghost": ghost})
    with pytest.raises(ExchangeError, match="the ghost format is not available here") as info:
        registry.handler("ghost")
    assert info.value.field == "format"


def test_the_exchange_api_and_the_mesh_formats_load_no_opencascade():
    """The server imports ``service.exchange`` for its table; the mesh readers and writers need no OCP either."""
    import subprocess
    import sys
    from pathlib import Path

    script = (
        "import sys\n"
        "import service.exchange as exchange\n"
        "assert exchange.normalize_options('stl', {'tolerance': 0.1}) == {'tolerance': 0.1, 'relative': False,"
        " 'angular_tolerance': 0.5, 'mesher': 'knotwork', 'ascii': False}\n"
        "from service.exchange import registry\n"
        "for name in ('stl', 'obj', 'ply', 'glb', '3mf'):\n"
        "    registry.handler(name)\n"
        "print(sorted(m for m in sys.modules if m == 'OCP' or m.startswith(('OCP.', 'service.occ'))))\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                          cwd=Path(__file__).resolve().parents[1], check=True)
    assert done.stdout.strip() == "[]", done.stdout + done.stderr


@pytest.mark.parametrize("kwargs,field", [
    ({"schema": "AP209"}, "schema"), ({"unit": "ft"}, "unit"), ({"iges_mode": "solid"}, "iges_mode"),
    ({"tolerance": 0.0}, "tolerance"), ({"tolerance": float("nan")}, "tolerance"), ({"tolerance": True}, "tolerance"),
    ({"relative": "yes"}, "relative"), ({"angular_tolerance": -1.0}, "angular_tolerance"),
    ({"mesher": "gmsh"}, "mesher"), ({"timestamp": "yesterday"}, "timestamp"), ({"ascii": 1}, "ascii"),
    ({"relative": True, "tolerance": 2.0}, "tolerance"),
])
def test_options_are_validated(kwargs, field):
    with pytest.raises(ExchangeError) as info:
        ExportOptions(**kwargs)
    assert info.value.field == field


def test_unknown_format_and_direction():
    with pytest.raises(ExchangeError) as info:
        export_model(torus(), "dwg")
    assert info.value.field == "format"
    with pytest.raises(ExchangeError) as info:
        import_model(b"<amf/>", "amf")
    assert info.value.field == "format"


# -- STEP -------------------------------------------------------------------------------
@pytest.mark.parametrize("make,exact_volume,exact_area", [(torus, TORUS_VOLUME, TORUS_AREA),
                                                          (sphere, SPHERE_VOLUME, SPHERE_AREA)])
def test_step_round_trip_is_exact_nurbs(make, exact_volume, exact_area):
    model = make()
    result = export_model(model, "step", ExportOptions(timestamp=STAMP))
    text = result.data
    assert text.startswith(b"ISO-10303-21;")
    assert b"B_SPLINE_SURFACE_WITH_KNOTS" in text and b"RATIONAL_B_SPLINE_SURFACE" in text
    assert b"MANIFOLD_SOLID_BREP" in text
    assert b"SURFACE_OF_REVOLUTION" not in text and b"TOROIDAL_SURFACE" not in text
    report = result.report
    assert report["valid"] is True and report["solids"] == 1
    assert report["volume"] == pytest.approx(exact_volume, rel=1e-9)
    back = import_model(text, "step")
    assert back.report["valid"] is True
    assert back.report["volume"] == pytest.approx(exact_volume, rel=1e-9)
    assert back.report["area"] == pytest.approx(exact_area, rel=1e-9)
    (surface,) = faces_back(back)
    assert_same_nurbs(surface, model.parts[0].faces[0], READER_RTOL)


@pytest.mark.parametrize("rational", [False, True])
def test_step_keeps_a_spline_patch(rational):
    surface = patch(rational)
    result = export_model(Model.single("patch", faces=(surface,)), "step")
    assert (b"RATIONAL_B_SPLINE_SURFACE" in result.data) == rational
    assert b"B_SPLINE_SURFACE_WITH_KNOTS" in result.data
    assert result.report["volume"] is None  # an open face has no volume
    # A kernel model's report integrates the exact NURBS with the kernel's quadrature (converged to 1e-13);
    # OpenCascade's adaptive integration is only ~1e-6 on this rational patch
    # (canary: test_bridge.py::test_occ_adaptive_area_of_rational_patch), so the imported file's area is held to that.
    assert result.report["area"] == pytest.approx(surface.area(), rel=1e-12)
    imported = import_model(result.data, "step")
    assert imported.report["area"] == pytest.approx(surface.area(), rel=1e-5 if rational else 1e-9)
    (back,) = faces_back(imported)
    assert_same_nurbs(back, surface, READER_RTOL)


def test_report_of_kernel_solids_matches_closed_forms():
    # Volume, area and both centroids from the kernel's quadrature, against exact values.
    import geometry

    center = np.array([4.0, -2.0, 7.0])
    sphere = geometry.sphere(1.5, tuple(center))
    report = export_model(Model.single("ball", faces=(sphere,)), "step").report
    assert report["volume"] == pytest.approx(4 / 3 * np.pi * 1.5**3, rel=1e-12)
    assert report["area"] == pytest.approx(4 * np.pi * 1.5**2, rel=1e-12)
    np.testing.assert_allclose(report["centroid"], center, rtol=0, atol=1e-12 * 10)
    # two solids: volumes add, the centroid is the volume-weighted mean
    small = geometry.sphere(0.5, (0.0, 0.0, 0.0))
    pair = export_model(Model.single("pair", faces=(sphere, small)), "step").report
    v1, v2 = 4 / 3 * np.pi * 1.5**3, 4 / 3 * np.pi * 0.5**3
    assert pair["solids"] == 2
    assert pair["volume"] == pytest.approx(v1 + v2, rel=1e-12)
    np.testing.assert_allclose(pair["centroid"], center * v1 / (v1 + v2), rtol=0, atol=1e-11)
    # a torus: Pappus
    ring = geometry.torus(5.0, 1.5)
    torus_report = export_model(Model.single("ring", faces=(ring,)), "iges").report
    assert torus_report["volume"] == pytest.approx(2 * np.pi**2 * 5.0 * 1.5**2, rel=1e-12)
    assert torus_report["area"] == pytest.approx(4 * np.pi**2 * 5.0 * 1.5, rel=1e-12)


@pytest.mark.parametrize("schema,identifier", [("AP203", "CONFIG_CONTROL_DESIGN"), ("AP214", "AUTOMOTIVE_DESIGN"),
                                               ("AP242", "AP242_MANAGED_MODEL_BASED_3D_ENGINEERING")])
def test_step_schema_in_the_header(schema, identifier):
    result = export_model(torus(), "step", ExportOptions(schema=schema))
    header = result.data[: result.data.index(b"ENDSEC;")].decode()
    assert re.search(r"FILE_SCHEMA\s*\(\s*\(\s*'" + identifier, header)
    assert result.report["schema"] == schema
    assert import_model(result.data, "step").report["schema"] == schema


def _cartesian_points(text: bytes) -> np.ndarray:
    found = re.findall(rb"CARTESIAN_POINT\('[^']*',\(([^)]*)\)\s*\)", text.replace(b"\n", b""))
    return np.array([[float(x) for x in p.split(b",")] for p in found if p.count(b",") == 2])


@pytest.mark.parametrize("unit,name,factor", [("inch", b"INCH", 25.4), ("cm", b"CENTI", 10.0), ("m", b"METRE", 1000.0)])
def test_step_units_scale_the_coordinates(unit, name, factor):
    model = Model.single("ring", faces=(primitives.torus(5.0, 1.5, center=(10.0, 20.0, 30.0)),))
    mm = export_model(model, "step", ExportOptions(unit="mm")).data
    scaled = export_model(model, "step", ExportOptions(unit=unit)).data
    assert name in scaled
    points_mm = _cartesian_points(mm)
    points_scaled = _cartesian_points(scaled)
    assert points_mm.shape == points_scaled.shape and points_mm.shape[0] > 80
    np.testing.assert_allclose(points_scaled, points_mm / factor, rtol=1e-15, atol=1e-15)
    back = import_model(scaled, "step")
    assert back.report["unit"] == unit
    assert back.report["volume"] == pytest.approx(TORUS_VOLUME, rel=1e-9)
    (surface,) = faces_back(back)
    np.testing.assert_allclose(surface.control_points, model.parts[0].faces[0].control_points, rtol=1e-15, atol=1e-13)


def test_step_keeps_name_and_colors():
    model = Model.single("two parts", faces=(primitives.sphere(1.0), primitives.torus(5.0, 1.0, (20.0, 0.0, 0.0))),
                  color=(0.1, 0.2, 0.3), face_colors=((1.0, 0.0, 0.0), (0.0, 0.5, 1.0)))
    result = export_model(model, "step")
    assert b"PRODUCT('two parts'" in result.data
    text = result.data.replace(b"\n", b"")
    colours = re.findall(rb"COLOUR_RGB\('[^']*',([^)]*)\)", text)
    values = {tuple(round(float(x), 6) for x in c.split(b",")) for c in colours}
    assert {(0.1, 0.2, 0.3), (0.0, 0.5, 1.0)} <= values
    assert b"DRAUGHTING_PRE_DEFINED_COLOUR('red')" in text  # pure red is one of STEP's predefined colours
    back = import_model(result.data, "step")
    assert back.model.name == "two parts"
    np.testing.assert_allclose(back.model.parts[0].color, model.parts[0].color, atol=1e-6)
    colors = [c for c in back.model.parts[0].face_colors if c is not None]
    assert len(colors) == 2
    assert {tuple(np.round(c, 6)) for c in colors} == {(1.0, 0.0, 0.0), (0.0, 0.5, 1.0)}
    # and they survive a re-export of the imported B-rep
    again = import_model(export_model(back.model, "step").data, "step")
    assert {tuple(np.round(c, 6)) for c in again.model.parts[0].face_colors if c is not None} == {(1.0, 0.0, 0.0),
                                                                                          (0.0, 0.5, 1.0)}


def test_step_is_reproducible_with_a_timestamp():
    first = export_model(torus(), "step", ExportOptions(timestamp=STAMP)).data
    second = export_model(torus(), "step", ExportOptions(timestamp=STAMP)).data
    assert first == second
    assert b"'2024-01-01T00:00:00'" in first[:1000]
    other = export_model(torus(), "step", ExportOptions(timestamp="2025-06-30T12:00:00")).data
    assert other != first and other.replace(b"2025-06-30T12:00:00", b"2024-01-01T00:00:00") == first


def test_statics_are_restored_and_concurrent_exports_do_not_mix():
    export_model(torus(), "step")  # registers the STEP statics
    with STATICS_LOCK:
        before = (Interface_Static.IVal_s("write.step.schema"), Interface_Static.CVal_s("write.step.unit"))
    jobs = [(schema, unit) for schema in ("AP203", "AP214", "AP242") for unit in ("mm", "inch", "m")] * 2
    model = torus()

    def run(job):
        schema, unit = job
        return job, export_model(model, "step", ExportOptions(schema=schema, unit=unit)).data

    with ThreadPoolExecutor(max_workers=6) as pool:
        results = list(pool.map(run, jobs))
    identifiers = {"AP203": b"CONFIG_CONTROL_DESIGN", "AP214": b"AUTOMOTIVE_DESIGN", "AP242": b"AP242_MANAGED"}
    unit_names = {"mm": b"SI_UNIT(.MILLI.,.METRE.)", "inch": b"'INCH'", "m": b"SI_UNIT($,.METRE.)"}
    for (schema, unit), data in results:
        header = data[: data.index(b"ENDSEC;")]
        assert identifiers[schema] in header
        assert unit_names[unit] in data.replace(b"\n", b"").replace(b" ", b"")
    with STATICS_LOCK:
        after = (Interface_Static.IVal_s("write.step.schema"), Interface_Static.CVal_s("write.step.unit"))
    assert after == before


def test_curves_export_as_edges():
    curve = primitives.arc((0, 0, 0), 3.0, (0, 0, 1), 0.0, 2.0)
    model = Model.single("wire", curves=(curve,))
    data = export_model(model, "step").data
    assert b"B_SPLINE_CURVE_WITH_KNOTS" in data and b"RATIONAL_B_SPLINE_CURVE" in data
    back = import_model(data, "step")
    document = model_to_json(back.model)
    part = document["parts"][0]
    assert len(part["curves"]) == 1 and part["faces"] == []
    np.testing.assert_allclose(part["curves"][0]["control_points"], curve.control_points, atol=1e-12)


# -- IGES -------------------------------------------------------------------------------
def _iges_entity_types(text: bytes) -> set[int]:
    lines = text.decode("ascii").splitlines()
    directory = [line for line in lines if len(line) >= 73 and line[72] == "D"]
    return {int(line[0:8]) for line in directory[::2]}


def test_iges_faces_mode_writes_trimmed_spline_surfaces():
    model = torus()
    result = export_model(model, "iges", ExportOptions(iges_mode="faces"))
    types = _iges_entity_types(result.data)
    assert {128, 144} <= types  # B-spline surface, trimmed surface (the torus has no boundary but its seams)
    assert 186 not in types and 314 in types  # no B-rep; the color is an entity 314
    # faces on their natural bounds need no trimming curves; wire geometry is B-spline curves (126)
    curve = primitives.arc((0, 0, 0), 2.0, (0, 0, 1), 0.0, 1.0)
    mixed = _iges_entity_types(export_model(Model.single("p", faces=(patch(True),), curves=(curve,)), "iges").data)
    assert {128, 144, 126} <= mixed
    back = import_model(result.data, "iges")
    # loose faces are sewn on import: the torus is a solid again
    assert back.report["solids"] == 1
    assert back.report["volume"] == pytest.approx(TORUS_VOLUME, rel=1e-9)
    (surface,) = faces_back(back)
    assert_same_nurbs(surface, model.parts[0].faces[0], READER_RTOL)


def test_iges_brep_mode_writes_solids():
    result = export_model(sphere(), "iges", ExportOptions(iges_mode="brep"))
    types = _iges_entity_types(result.data)
    assert {186, 514, 510, 128} <= types
    back = import_model(result.data, "iges")
    assert back.report["volume"] == pytest.approx(SPHERE_VOLUME, rel=1e-9)
    assert back.report["area"] == pytest.approx(SPHERE_AREA, rel=1e-9)


def test_iges_units_and_timestamp():
    model = torus()
    mm = export_model(model, "iges", ExportOptions(timestamp=STAMP)).data
    inch = export_model(model, "iges", ExportOptions(unit="inch", timestamp=STAMP)).data
    assert b"4HINCH" in inch and b"2HMM" in mm
    assert b"15H20240101.000000" in mm
    assert mm == export_model(model, "iges", ExportOptions(timestamp=STAMP)).data
    back = import_model(inch, "iges")
    assert back.report["unit"] == "inch"
    assert back.report["volume"] == pytest.approx(TORUS_VOLUME, rel=1e-9)
    box = np.array(back.report["bbox"]["max"]) - np.array(back.report["bbox"]["min"])
    # OpenCascade's optimal box is padded by Precision::Confusion (1e-7) on each side
    np.testing.assert_allclose(box, [13.0, 13.0, 3.0], rtol=0, atol=2.5e-7)


# -- BREP and JSON --------------------------------------------------------------------------
def test_brep_round_trip():
    model = torus()
    result = export_model(model, "brep")
    assert b"CASCADE Topology" in result.data[:200]
    assert "BREP keeps no names or colors" in result.report["warnings"]
    back = import_model(result.data, "brep")
    (surface,) = faces_back(back)
    assert_same_nurbs(surface, model.parts[0].faces[0])  # BREP: no unit conversion, bit for bit
    assert back.report["volume"] == pytest.approx(TORUS_VOLUME, rel=1e-9)


def test_json_round_trip_and_report():
    model = Model.single("ring", faces=(primitives.torus(*TORUS),), color=(1.0, 0.5, 0.25))
    result = export_model(model, "json")
    assert result.media_type == "application/json"
    back = import_model(result.data, "json")
    assert back.model == model
    assert back.report["volume"] == pytest.approx(TORUS_VOLUME, rel=1e-9)
    assert back.report["faces"] == 1


def test_json_errors_name_the_field():
    with pytest.raises(ExchangeError) as info:
        import_model(b'{"type": "model", "name": "x", "faces": [{"type": "bspline_surface"}]}', "json")
    assert info.value.field == "file.faces[0].degree_u"
    with pytest.raises(ExchangeError) as info:
        import_model(b"{not json", "json")
    assert info.value.field == "file"


def test_convert_step_to_json_and_iges():
    step = export_model(sphere(), "step").data
    imported, exported = convert(step, "step", "json", ExportOptions())
    assert imported.report["faces"] == 1 and exported.report["faces"] == 1
    _, iges = convert(step, "step", "iges", ExportOptions(iges_mode="brep"))
    assert 186 in _iges_entity_types(iges.data)


def test_report_keys_are_stable():
    from service.exchange.reports import REPORT_KEYS

    for fmt in ("step", "iges", "brep"):
        report = export_model(torus(), fmt).report
        assert set(report) == set(REPORT_KEYS)
    imported = import_model(export_model(torus(), "step").data, "step").report
    assert set(imported) == set(REPORT_KEYS)


def _fresh_process_round_trip(queue):
    from geometry import primitives as p
    from service.exchange import export_model as export
    from service.exchange import import_model as load
    from service.model import Model as M

    data = export(M.single("x", faces=(p.sphere(1.0),)), "step").data
    queue.put(load(data, "step").report["volume"])


def test_works_in_a_fresh_spawned_process():
    context = multiprocessing.get_context("spawn")
    queue = context.Queue()
    process = context.Process(target=_fresh_process_round_trip, args=(queue,))
    process.start()
    value = queue.get(timeout=120)
    process.join(60)
    assert process.exitcode == 0
    assert value == pytest.approx(4 / 3 * math.pi, rel=1e-9)


def test_mesh_only_and_curve_models_report_counts():
    curve = primitives.circle((0, 0, 0), 2.0)
    report = export_model(Model.single("wire", curves=(curve,)), "step").report
    assert report["curves"] == 1 and report["faces"] == 0 and report["volume"] is None and report["area"] is None
