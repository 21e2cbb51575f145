"""End to end: a real ``knotwork serve`` (uvicorn) process on a free port converts a STEP file from the
shared corpus; the STL and GLB it returns are read back with trimesh; the server stops cleanly."""

from __future__ import annotations

import io
import sys
import time
from pathlib import Path

import httpx
import pytest
import trimesh

sys.path.insert(0, str(Path(__file__).parent / "api"))

from api_helpers import CORPUS, LiveServer  # noqa: E402

pytestmark = pytest.mark.slow

STEP_FILE = "cax-if_io1-tu-203.stp"  # one solid, 29 faces, written by another CAD system


@pytest.fixture
def step_file() -> Path:
    path = CORPUS / STEP_FILE
    if not path.is_file():
        pytest.skip(f"the shared CAD corpus is not at {CORPUS}")
    return path


def poll(client: httpx.Client, location: str, timeout: float = 300.0) -> tuple[dict, list[tuple[str, float]]]:
    seen: list[tuple[str, float]] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = client.get(location).json()
        seen.append((job["status"], job["progress"]["fraction"]))
        if job["status"] in ("succeeded", "failed"):
            return job, seen
        time.sleep(0.1)
    raise AssertionError(f"the job did not finish: {seen[-3:]}")


def test_convert_a_step_file_through_a_real_server(tmp_path, step_file) -> None:
    data_dir = tmp_path / "var"
    with LiveServer(data_dir, tmp_path) as server:
        health = server.wait_ready()
        assert health["opencascade"] == "7.9.3"
        with httpx.Client(base_url=server.url, timeout=120) as client:
            with step_file.open("rb") as handle:
                response = client.post("/v1/conversions", files={"file": (step_file.name, handle)},
                                       data={"target": "stl", "tolerance": "0.05"})
            assert response.status_code == 202, response.text
            assert response.headers["x-request-id"]
            job, seen = poll(client, response.headers["location"])
            assert job["status"] == "succeeded", job
            assert [p for _, p in seen] == sorted(p for _, p in seen)
            imported = job["result"]["report"]["import"]
            assert imported["solids"] == 1 and imported["faces"] == 29

            stl = client.get(job["result"]["download_url"])
            assert stl.status_code == 200 and stl.headers["content-type"] == "model/stl"
            stl_mesh = trimesh.load(io.BytesIO(stl.content), file_type="stl")
            assert stl_mesh.is_watertight
            exact = imported["volume"]
            # Meshing within 0.05 mm changes the volume by at most 0.05 mm times the area.
            assert abs(stl_mesh.volume - exact) <= 0.05 * imported["area"]

            glb = client.get(f"/v1/models/{job['result']['model_id']}/mesh", params={"format": "glb",
                                                                                   "tolerance": "0.05"})
            assert glb.status_code == 200 and glb.headers["content-type"] == "model/gltf-binary"
            glb_mesh = trimesh.load(io.BytesIO(glb.content), file_type="glb", force="mesh")
            assert glb_mesh.volume == pytest.approx(stl_mesh.volume, rel=1e-4)
            # glTF is Y-up: the STL's z extent is the GLB's y extent.
            assert glb_mesh.extents[1] == pytest.approx(stl_mesh.extents[2], rel=1e-4)

            metrics = client.get("/metrics").text
            assert 'knotwork_jobs{status="succeeded"} 1' in metrics
            assert "knotwork_unhandled_errors_total 0" in metrics
        code = server.stop()
    assert code == 0, server.log()[-3000:]
    log = server.log()
    assert "Application shutdown complete" in log
    assert "Traceback" not in log
    assert (data_dir / "jobs.sqlite3").is_file()
