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


@pytest.mark.skipif(not (CORPUS / "cax-if_as1-oc-214.stp").is_file(), reason="the shared corpus is not present")
def test_info_prints_the_assembly_tree(tmp_path):
    """as1: the JSON's tree is XCAF's (28 nodes, 5 parts, each part's own volume); --tree prints one line a node."""
    from service.occ.xcaf import read_xcaf

    path = CORPUS / "cax-if_as1-oc-214.stp"
    xcaf = read_xcaf(path.read_bytes(), "step")
    result = knotwork("info", str(path), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    tree = report["tree"]
    assert len(tree["nodes"]) == len(xcaf.nodes) == 28 and len(tree["parts"]) == len(xcaf.parts) == 5
    assert [n["name"] for n in tree["nodes"] if n.get("part")].count("nut_3") == 6
    assert sum(p["instances"] for p in tree["parts"]) == report["instances"] == 18
    # The whole is the sum of the placed parts (rigid placements: volumes add up).
    assert report["volume"] == pytest.approx(sum(p["instances"] * p["report"]["volume"] for p in tree["parts"]),
                                             rel=1e-12)
    text = knotwork("info", "--tree", str(path), cwd=tmp_path)
    assert text.returncode == 0, text.stderr
    lines = text.stdout.splitlines()
    assert lines[0] == "cax-if_as1-oc-214: 28 nodes, 18 instances, 5 parts"
    assert sum(1 for line in lines if "[n" in line) == 28
    assert "    nut_1 [n2] -> nut (p0) at (-10, -7.5, 185)" in lines
    assert any(line.startswith("  p0 nut (brep, 8 instances)") for line in lines)
    assert lines[-1].startswith("document: volume ")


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


def run_with_terminal_stderr(*args: str, cwd: Path) -> tuple[int, str, str]:
    """Run ``knotwork`` with standard error on a pseudo-terminal (as in a shell) and standard output on a pipe."""
    import os
    import pty

    master, slave = pty.openpty()
    try:
        process = subprocess.Popen([sys.executable, "-m", "service.cli", *args], cwd=cwd, stdout=subprocess.PIPE,
                                   stderr=slave, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
        os.close(slave)
        slave = -1
        terminal = bytearray()
        while True:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # EIO: the child closed its end
                break
            if not chunk:
                break
            terminal += chunk
        out, _ = process.communicate(timeout=600)
    finally:
        os.close(master)
        if slave >= 0:
            os.close(slave)
    return process.returncode, out.decode(), terminal.decode(errors="replace")


def test_convert_draws_a_progress_bar_by_phase_on_a_terminal_only(tmp_path):
    source = CORPUS / "cube-10x10mm_Cube_10x10.stp"
    status, out, terminal = run_with_terminal_stderr("convert", str(source), "cube.stl", cwd=tmp_path)
    assert status == 0, terminal
    assert json.loads(out)["format"] == "stl"  # the report on standard output, untouched by the bar
    redraws = [part.strip() for part in terminal.replace("\r\n", "\n").split("\r") if part.strip()]
    phases = [part.split()[0] for part in redraws]
    assert sorted(set(phases), key=phases.index) == ["read", "mesh", "write"], redraws
    assert phases == sorted(phases, key=["read", "mesh", "write"].index), redraws  # in order, never back
    assert any(part.startswith("mesh") and "exporting stl" in part for part in redraws), redraws  # from the child
    fractions = [int(part.split("]")[1].split("%")[0]) for part in redraws]
    assert fractions == sorted(fractions) and fractions[-1] == 100, redraws
    assert terminal.endswith("\n")  # the line is ended: the shell prompt starts on its own line
    # Not a terminal: nothing but the report (standard error empty).
    piped = knotwork("convert", str(source), "again.stl", cwd=tmp_path)
    assert piped.returncode == 0 and piped.stderr == "" and json.loads(piped.stdout)["format"] == "stl"
    # A failure on a terminal: the bar's line is ended before the one error line.
    (tmp_path / "garbage.step").write_bytes(b"\x01" * 100)
    status, out, terminal = run_with_terminal_stderr("convert", "garbage.step", "out.stl", cwd=tmp_path)
    assert status == 2 and out == ""
    last = terminal.replace("\r\n", "\n").rstrip("\n").split("\n")[-1]
    assert last.startswith("knotwork: error: "), terminal
