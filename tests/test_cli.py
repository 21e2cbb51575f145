"""The ``knotwork`` command line, run as a real subprocess: convert, info, verify, and bad input.

Bad input must give exit status 2, exactly one line on standard error, no
traceback, and no output file (partial or temporary) left behind.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from geometry import primitives

ROOT = Path(__file__).resolve().parents[1]
from shared_corpus import CORPUS  # noqa: E402


def knotwork(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "service.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})


def assert_bad_input(result: subprocess.CompletedProcess[str], directory: Path, before: set[str]) -> None:
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("knotwork: error: "), result.stderr
    assert "Traceback" not in result.stderr
    assert result.stdout == ""
    assert {p.name for p in directory.iterdir()} == before  # nothing written, no .part files


@pytest.fixture
def workdir(tmp_path: Path) -> Path:
    (tmp_path / "torus.json").write_text(json.dumps(primitives.torus(5.0, 1.5).to_dict()))
    model = {"type": "model", "name": "parts", "faces": [primitives.sphere(2.0).to_dict()], "color": "#3366cc"}
    (tmp_path / "model.json").write_text(json.dumps(model))
    (tmp_path / "circle.json").write_text(json.dumps({"type": "circle", "center": [0, 0, 0], "radius": 2.0}))
    return tmp_path


def test_convert_json_to_step_and_back(workdir):
    result = knotwork("convert", "torus.json", "torus.step", "--schema", "AP242", "--unit", "inch",
                      "--timestamp", "2024-01-01T00:00:00", cwd=workdir)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["format"] == "step" and report["schema"] == "AP242" and report["unit"] == "inch"
    text = (workdir / "torus.step").read_bytes()
    assert b"AP242_MANAGED_MODEL_BASED_3D_ENGINEERING" in text and b"RATIONAL_B_SPLINE_SURFACE" in text
    result = knotwork("info", "torus.step", cwd=workdir)
    assert result.returncode == 0, result.stderr
    info = json.loads(result.stdout)
    assert info["volume"] == pytest.approx(2 * math.pi**2 * 5 * 1.5**2, rel=1e-9)
    assert info["unit"] == "inch" and info["valid"] is True
    result = knotwork("convert", "torus.step", "again.json", cwd=workdir)
    assert result.returncode == 0, result.stderr
    document = json.loads((workdir / "again.json").read_text())
    # an imported B-rep's JSON is its trimmed body (issue 14); the torus's periodic surface comes unclamped
    from geometry.brep import BRepBody

    body = BRepBody.from_dict(document["parts"][0]["body"])
    assert body.n_faces == 1 and document["parts"][0]["faces"] == []
    np.testing.assert_allclose(body.faces[0].surface.clamp().control_points,
                               primitives.torus(5.0, 1.5).control_points, rtol=5e-16, atol=1e-15)


@pytest.mark.parametrize("output,options", [("m.stl", ()), ("m.stl", ("--ascii",)), ("m.obj", ()), ("m.ply", ()),
                                            ("m.glb", ()), ("m.3mf", ()), ("m.stl", ("--mesher", "occ")),
                                            ("m.obj", ("--tolerance", "0.002", "--relative")),
                                            ("m.iges", ("--iges-mode", "brep")), ("m.brep", ())])
def test_convert_to_each_format(workdir, output, options):
    result = knotwork("convert", "model.json", output, *options, cwd=workdir)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    path = workdir / output
    assert path.stat().st_size == report["bytes"] > 0
    if path.suffix in (".stl", ".obj", ".ply", ".glb", ".3mf"):
        loaded = trimesh.load(path, force="mesh")
        assert loaded.is_watertight
        assert abs(loaded.volume - 4 / 3 * math.pi * 8) <= report["tolerance"] * 4 * math.pi * 4 * 1.01
    assert not list(workdir.glob(".*.part"))


def test_verify(workdir):
    result = knotwork("verify", "circle.json", "--samples", "64", cwd=workdir)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["passed"] is True and report["type"] == "circle"
    assert report["construction"]["length"]["relative_error"] <= 1e-12


@pytest.mark.skipif(not CORPUS.is_dir(), reason="the shared corpus is not present")
def test_info_and_convert_corpus_file(tmp_path):
    result = knotwork("info", str(CORPUS / "cube-units_cube-in.step"), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["volume"] == pytest.approx(1e9, rel=1e-12) and report["unit"] == "inch"
    result = knotwork("convert", str(CORPUS / "cax-if_sg1-c5-214.stp"), "sg1.glb", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["mesher"] == "knotwork"  # the default for imported B-reps (issue 14)


def test_bad_inputs_exit_2_with_one_line(workdir):
    (workdir / "empty.step").write_bytes(b"")
    (workdir / "garbage.step").write_bytes(np.random.default_rng(1).integers(0, 256, 4096, np.uint8).tobytes())
    (workdir / "truncated.step").write_bytes(b"ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION(('x'),")
    (workdir / "deep.step").write_bytes(b"ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION(('x'),'2;1');\n"
                                        b"FILE_NAME('a','b',('c'),('d'),'e','f','g');\nFILE_SCHEMA(('X'));\nENDSEC;\n"
                                        b"DATA;\n#1=CARTESIAN_POINT(''," + b"(" * 100_000 + b")" * 100_000
                                        + b");\nENDSEC;\nEND-ISO-10303-21;\n")
    (workdir / "bad.json").write_text('{"type": "bspline_curve", "degree": 3}')
    (workdir / "notjson.json").write_text("{")
    before = {p.name for p in workdir.iterdir()}
    cases = [
        ("convert", "empty.step", "out.stl"),
        ("convert", "garbage.step", "out.stl"),
        ("convert", "truncated.step", "out.glb"),
        ("convert", "deep.step", "out.obj"),
        ("convert", "bad.json", "out.step"),
        ("convert", "notjson.json", "out.step"),
        ("convert", "missing.step", "out.stl"),
        ("convert", "torus.json", "out.xyz"),
        ("convert", "torus.json", "out.step", "--schema", "AP999"),
        ("convert", "torus.json", "out.stl", "--tolerance", "-1"),
        ("convert", "torus.json", "out.stl", "--tolerance", "abc"),
        ("convert", "torus.json", "nodir/out.stl"),
        ("info", "garbage.step"),
        ("info", "empty.step"),
        ("verify", "bad.json"),
        ("verify", "notjson.json"),
    ]
    for args in cases:
        assert_bad_input(knotwork(*args, cwd=workdir), workdir, before)


def test_failed_conversion_leaves_no_file_but_keeps_an_existing_one(workdir):
    (workdir / "out.stl").write_bytes(b"previous")
    (workdir / "garbage.stl").write_bytes(b"\x01" * 1000)
    before = {p.name for p in workdir.iterdir()}
    assert_bad_input(knotwork("convert", "garbage.stl", "out.stl", cwd=workdir), workdir, before)
    assert (workdir / "out.stl").read_bytes() == b"previous"
