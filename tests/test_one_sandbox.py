"""A conversion job forks one sandbox for its read, mesh and write, and reports its phases from inside it.

Oracles: the number of ``os.fork`` calls (one, against two before); the
same model, report and bytes as the step-by-step path (import, then export of
the stored model); phases in order ending in write with fraction 1; a crash
in the child becomes the job's own input error (the hostile STEP file whose
nesting crashes OpenCascade's parser).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest
from shared_corpus import CORPUS

from service import repository
from service.errors import ExchangeError
from service.storage import LocalStorage
from service.tasks import functions

PHASE_ORDER = ("started", "read", "mesh", "write")


def _upload(storage: LocalStorage, data: bytes) -> str:
    key = repository.upload_key(hashlib.sha256(data).hexdigest())
    storage.put_bytes(key, data)
    return key


def _corpus_bytes(name: str) -> bytes:
    path = CORPUS / name
    if not path.is_file():
        pytest.skip(f"the shared CAD corpus is not at {CORPUS}")
    return path.read_bytes()


@pytest.fixture
def forks(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    counted: list[int] = []
    real_fork = os.fork

    def fork() -> int:
        pid = real_fork()
        if pid:
            counted.append(pid)
        return pid

    monkeypatch.setattr(os, "fork", fork)
    return counted


def test_a_conversion_forks_once_and_reports_its_phases_from_the_child(tmp_path, forks) -> None:
    data = _corpus_bytes("cax-if_as1-oc-214.stp")
    storage = LocalStorage(tmp_path / "one")
    seen: list[tuple[float, str, str]] = []
    result = functions.convert(storage, lambda f, s="", p="": seen.append((f, s, p)), _upload(storage, data),
                               "step", "glb", {"tolerance": 0.05})
    assert len(forks) == 1, forks
    phases = [PHASE_ORDER.index(p) for _, _, p in seen]
    fractions = [f for f, _, _ in seen]
    assert phases == sorted(phases) and fractions == sorted(fractions), seen
    assert ("mesh" in [p for _, _, p in seen]) and seen[-1] == (1.0, "exported", "write"), seen
    assert (0.45, "exporting glb", "mesh") in seen  # reported by the child, passed on through the sandbox's pipe
    # The step-by-step path (the upload imported before: its stored model exported) gives the same.
    other = LocalStorage(tmp_path / "steps")
    upload_key = _upload(other, data)
    functions.import_upload(other, lambda *a: None, upload_key, "step")
    forks.clear()
    again = functions.convert(other, lambda *a: None, upload_key, "step", "glb", {"tolerance": 0.05})
    assert len(forks) == 1  # the export's own sandbox
    assert again["model_id"] == result["model_id"]
    assert again["report"]["import"] == result["report"]["import"]
    mine = storage.get_bytes(result["export"]["key"])
    theirs = other.get_bytes(again["export"]["key"])
    assert len(mine) == len(theirs) == result["export"]["size"]
    exported = dict(result["report"]["export"])
    expected = dict(again["report"]["export"])
    assert exported.keys() == expected.keys()
    for key in ("triangles", "vertices", "faces", "solids", "valid", "volume", "area", "bytes"):
        if key in expected:
            assert exported[key] == pytest.approx(expected[key], rel=1e-9), key
    # And the second conversion of the same upload forks nothing: model and export are reused.
    forks.clear()
    cached = functions.convert(storage, lambda *a: None, _upload(storage, data), "step", "glb", {"tolerance": 0.05})
    assert forks == [] and cached["export"]["cached"] and cached["model_id"] == result["model_id"]


def test_a_crash_in_the_one_sandbox_fails_the_job_with_its_own_error(tmp_path, forks) -> None:
    deep = (b"ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION(('x'),'2;1');\nFILE_NAME('a','b',('c'),('d'),'e','f','g');\n"
            b"FILE_SCHEMA(('X'));\nENDSEC;\nDATA;\n#1=CARTESIAN_POINT(''," + b"(" * 100_000 + b")" * 100_000
            + b");\nENDSEC;\nEND-ISO-10303-21;\n")
    storage = LocalStorage(tmp_path)
    with pytest.raises(ExchangeError) as caught:
        functions.convert(storage, lambda *a: None, _upload(storage, deep), "step", "stl", {"tolerance": 0.05})
    assert caught.value.field == "file"
    assert "the STEP to STL conversion" in caught.value.message, caught.value.message
    assert len(forks) == 1
    assert not storage.exists(repository.import_record_key(_upload(storage, deep), "step", None))  # nothing stored


def _count_brep_checks(data: bytes, target: str) -> tuple[int, int, dict, dict]:
    """In a sandbox child: how often a B-rep is checked and integrated in one conversion, the document's number
    of B-rep parts, and both reports."""
    from service.exchange import ExportOptions, importing, reports

    calls: list[int] = []
    real = reports.shape_report

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    reports.shape_report = counting
    importing.shape_report = counting
    imported, exported = functions.read_mesh_write(data, "step", None, target, ExportOptions(tolerance=0.05))
    parts = sum(part.brep is not None for part in imported.model.parts)
    return len(calls), parts, imported.report, exported.report


def _export_alone(data: bytes, target: str) -> dict:
    """The export's report when nothing was remembered (the model read in another child)."""
    from service.exchange import ExportOptions, export_model, import_model, reports

    imported = import_model(data, "step")
    reports._BREP_REPORTS.clear()
    return export_model(imported.model, target, ExportOptions(tolerance=0.05)).report


@pytest.mark.parametrize("target", ["glb", "step"])
def test_the_export_reuses_the_import_s_brep_report_in_the_same_child(target: str) -> None:
    from service.occ.sandbox import isolated

    data = _corpus_bytes("cax-if_as1-oc-214.stp")
    checks, parts, imported, exported = isolated(_count_brep_checks, data, target)
    assert parts == 5  # as1: each distinct shape stored once, 18 instances of 5 parts
    assert checks == parts  # BRepCheck and the adaptive integration once a part per conversion, not once a step
    alone = isolated(_export_alone, data, target)
    for key in ("valid", "volume", "area", "centroid", "bbox", "solids", "shells", "faces", "exact_volume",
                "exact_area"):
        assert exported[key] == alone[key], key  # oracle: the report computed again from the same bytes
    assert exported["valid"] is True and imported["volume"] == pytest.approx(764518.028, rel=1e-8)
    if target == "glb":
        assert exported["exact_volume"] == imported["volume"]


def test_a_step_to_glb_conversion_loads_no_scipy_sparse_or_spatial(tmp_path: Path) -> None:
    """The kernel's STEP -> GLB path (bridge, trimmed tessellation, GLB writer) needs scipy's sparse
    matrices only for faces with crease lines and its k-d trees only for BRepMesh's welding, and their import
    cost 0.15-0.2 s of a small conversion here (geometry/__init__): they stay unloaded in a fresh interpreter
    converting the CAx-IF assembly (rotated instances, no crease lines) the way ``knotwork convert`` does."""
    source = CORPUS / "cax-if_as1-oc-214.stp"
    if not source.is_file():
        pytest.skip(f"the shared CAD corpus is not at {CORPUS}")
    script = (
        "import sys\n"
        "from service.exchange import ExportOptions\n"
        "from service.tasks.functions import read_mesh_write\n"
        "import service.occ.sandbox as sandbox\n"
        "sandbox._IN_CHILD = True  # the work in this process, as the CLI's one sandbox child runs it\n"
        f"data = open({str(source)!r}, 'rb').read()\n"
        "_, result = read_mesh_write(data, 'step', 'part', 'glb', ExportOptions(tolerance=0.01), None)\n"
        "assert result.data[:4] == b'glTF' and result.report['triangles'] > 0, result.report\n"
        "print(sorted(m for m in sys.modules if m in ('scipy.sparse', 'scipy.spatial')))\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                          cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])})
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().splitlines()[-1] == "[]"
