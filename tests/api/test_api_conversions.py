"""``/v1/conversions`` and ``/v1/jobs``: real CAD files from the shared corpus converted by worker
processes, results read back with trimesh and OpenCascade; uploads refused while streaming."""

from __future__ import annotations

import io
import time

import numpy as np
import pytest
import trimesh
from api_helpers import error_of, make_client

CUBE_STEP = "cube-10x10mm_Cube_10x10.stp"
CUBE_IGES = "cube-10x10mm_Cube_10x10.igs"


#: The phases a job shows, in the order it goes through them.
PHASE_ORDER = ("queued", "started", "read", "mesh", "write")


def wait_for(client, job_id: str, timeout: float = 180.0) -> dict:
    deadline = time.monotonic() + timeout
    seen = []
    while time.monotonic() < deadline:
        job = client.get(f"/v1/jobs/{job_id}").json()
        seen.append((job["status"], job["progress"]["fraction"], PHASE_ORDER.index(job["progress"]["phase"])))
        if job["status"] in ("succeeded", "failed"):
            progress = [(phase, fraction) for _, fraction, phase in seen]
            assert [f for _, f in progress] == sorted(f for _, f in progress), "progress never goes back"
            assert [p for p, _ in progress] == sorted(p for p, _ in progress), "phases come in order"
            return job
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} did not finish in {timeout} s: {seen[-5:]}")


def upload(client, data: bytes, filename: str, **fields):
    return client.post("/v1/conversions", files={"file": (filename, data, "application/octet-stream")},
                       data={k: str(v) for k, v in fields.items()})


def test_step_to_stl(client, corpus) -> None:
    data = (corpus / CUBE_STEP).read_bytes()
    response = upload(client, data, CUBE_STEP, target="stl", tolerance=0.01)
    assert response.status_code == 202, response.text
    job = response.json()["job"]
    assert response.headers["location"] == f"/v1/jobs/{job['id']}"
    assert job["status"] in ("queued", "running") and job["source"] == "step" and job["target"] == "stl"
    done = wait_for(client, job["id"])
    assert done["status"] == "succeeded", done
    # A conversion to a mesh format ends in its last phase, all done.
    assert done["progress"] == {"phase": "write", "fraction": 1.0} and done["finished_at"] >= done["created_at"]
    result = done["result"]
    assert result["download_url"] == f"/v1/jobs/{job['id']}/result" and result["format"] == "stl"
    assert result["report"]["import"]["solids"] == 1
    stl = client.get(result["download_url"])
    assert stl.status_code == 200 and stl.headers["content-type"] == "model/stl"
    assert len(stl.content) == result["size"]
    assert 'filename="cube-10x10mm_Cube_10x10.stl"' in stl.headers["content-disposition"]
    mesh = trimesh.load(io.BytesIO(stl.content), file_type="stl")
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(1000.0, rel=1e-6)  # planar faces: the mesh is exact
    np.testing.assert_allclose(mesh.extents, [10, 10, 10], atol=1e-5)
    # The upload became a model: export it again in another format.
    model = client.get(f"/v1/models/{result['model_id']}").json()
    assert model["kind"] == "brep"
    glb = client.get(f"/v1/models/{result['model_id']}/export/glb")
    assert glb.status_code == 200 and glb.headers["content-type"] == "model/gltf-binary"
    scene = trimesh.load(io.BytesIO(glb.content), file_type="glb", force="mesh")
    assert scene.volume == pytest.approx(1000.0, rel=1e-5)
    # The kernel JSON of an imported B-rep: its trimmed kernel body (issue 14; was one untrimmed patch per face).
    geometry = client.get(f"/v1/models/{result['model_id']}/geometry").json()
    assert geometry["parts"][0]["faces"] == [] and len(geometry["parts"][0]["body"]["faces"]) == 6
    mesh_json = client.get(f"/v1/models/{result['model_id']}/mesh?tolerance=0.1").json()
    assert mesh_json["triangle_count"] >= 12


def test_same_upload_is_stored_once_and_reuses_the_model(client, corpus) -> None:
    import hashlib

    data = (corpus / CUBE_STEP).read_bytes()
    storage = client.app.state.services.storage
    first = wait_for(client, upload(client, data, CUBE_STEP, target="brep").json()["job"]["id"])
    uploads = storage.list("uploads")
    assert f"uploads/{hashlib.sha256(data).hexdigest()}" in uploads
    second = wait_for(client, upload(client, data, CUBE_STEP, target="brep").json()["job"]["id"])
    assert storage.list("uploads") == uploads  # content-addressed: no second copy
    assert first["id"] != second["id"]
    assert first["result"]["model_id"] == second["result"]["model_id"]
    assert client.get(second["result"]["download_url"]).content == client.get(first["result"]["download_url"]).content


def test_iges_to_step_reads_back(client, corpus, tmp_path) -> None:
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps
    from OCP.STEPControl import STEPControl_Reader

    data = (corpus / CUBE_IGES).read_bytes()
    job = wait_for(client, upload(client, data, CUBE_IGES, target="step", schema="AP203").json()["job"]["id"])
    assert job["status"] == "succeeded", job
    path = tmp_path / "cube.step"
    path.write_bytes(client.get(job["result"]["download_url"]).content)
    reader = STEPControl_Reader()
    reader.ReadFile(str(path))
    reader.TransferRoots()
    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(reader.OneShape(), props, 1e-10, False)
    assert props.Mass() == pytest.approx(1000.0, rel=1e-6)


def test_hostile_file_fails_the_job_not_the_server(client) -> None:
    rng = np.random.default_rng(7)
    garbage = b"ISO-10303-21;\nHEADER;\n" + rng.integers(0, 256, 5000, dtype=np.uint8).tobytes()
    job = wait_for(client, upload(client, garbage, "evil.stp", target="stl").json()["job"]["id"])
    assert job["status"] == "failed"
    assert job["error"]["code"] == "invalid_file" and job["error"]["field"] == "file"
    assert job["result"] is None
    error = error_of(client.get(f"/v1/jobs/{job['id']}/result"))
    assert error["code"] == "job_failed"
    assert client.get("/healthz").json()["status"] == "ok"


def test_list_jobs(client, corpus) -> None:
    data = (corpus / CUBE_STEP).read_bytes()
    job_id = upload(client, data, CUBE_STEP, target="obj").json()["job"]["id"]
    wait_for(client, job_id)
    listed = client.get("/v1/jobs?limit=5").json()["jobs"]
    assert listed[0]["id"] == job_id and len(listed) <= 5
    assert [j["created_at"] for j in listed] == sorted((j["created_at"] for j in listed), reverse=True)
    assert all(j["status"] == "succeeded" for j in client.get("/v1/jobs?status=succeeded").json()["jobs"])
    assert client.get("/v1/jobs?limit=0").status_code == 422


def test_job_lookups(client) -> None:
    assert error_of(client.get("/v1/jobs/not-a-uuid"))["code"] == "validation_error"
    missing = "00000000-0000-4000-8000-000000000000"
    assert error_of(client.get(f"/v1/jobs/{missing}"))["code"] == "not_found"
    assert error_of(client.get(f"/v1/jobs/{missing}/result"))["code"] == "not_found"


@pytest.mark.parametrize(
    ("files", "data", "field", "status"),
    [
        (None, {"target": "stl"}, "file", 422),
        ({"file": ("a.stp", b"", "application/octet-stream")}, {"target": "stl"}, "file", 422),
        ({"file": ("a.xyz", b"solid", "application/octet-stream")}, {"target": "stl"}, "source", 422),
        ({"file": ("a.stp", b"solid", "application/octet-stream")}, {"target": "dwg"}, "target", 422),
        ({"file": ("a.stp", b"solid", "application/octet-stream")}, {}, "target", 422),
        ({"file": ("a.stp", b"solid", "application/octet-stream")}, {"target": "stl", "tolerance": "-1"},
         "tolerance", 422),
        ({"file": ("a.stp", b"solid", "application/octet-stream")}, {"target": "stl", "source": "amf"},
         "source", 422),
        ({"file": ("a.stp", b"solid", "application/octet-stream")}, {"target": "stl", "bogus": "1"}, "bogus", 422),
    ],
)
def test_upload_errors(client, files, data, field, status) -> None:
    response = client.post("/v1/conversions", files=files, data=data) if files else client.post(
        "/v1/conversions", data=data, files={"other": ("x", b"1")})
    assert response.status_code == status, response.text
    assert error_of(response)["field"] == field


def test_upload_must_be_multipart(client) -> None:
    response = client.post("/v1/conversions", json={"target": "stl"})
    assert response.status_code == 415
    assert error_of(response)["code"] == "unsupported_media_type"
    response = client.post("/v1/conversions", content=b"--x\r\nbroken", headers={
        "content-type": "multipart/form-data; boundary=x"})
    assert response.status_code == 422


def test_upload_over_the_limit_is_refused_up_front(small_client) -> None:
    response = upload(small_client, b"x" * 400_000, "big.stp", target="stl")
    assert response.status_code == 413
    assert error_of(response)["code"] == "payload_too_large"


def test_upload_over_the_limit_is_refused_while_streaming(small_client) -> None:
    settings = small_client.app.state.services.settings
    boundary = "knotworkboundary"

    def body():
        yield (f"--{boundary}\r\nContent-Disposition: form-data; name=\"target\"\r\n\r\nstl\r\n"
               f"--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"big.stp\"\r\n"
               "Content-Type: application/octet-stream\r\n\r\n").encode()
        for _ in range(100):
            yield b"y" * 1024  # 100 KiB in total, the limit is 2 KiB (+ framing allowance)
        yield f"\r\n--{boundary}--\r\n".encode()

    # A generator body is sent chunked: no Content-Length, so only counting while reading can refuse it.
    response = small_client.post("/v1/conversions", content=body(),
                                 headers={"content-type": f"multipart/form-data; boundary={boundary}"})
    assert response.status_code == 413
    assert error_of(response)["code"] == "payload_too_large"
    assert not list(settings.tmp_dir.glob("upload-*")), "the partial upload was removed"


def test_file_part_over_the_upload_limit_inside_the_framing_allowance(tmp_path) -> None:
    with make_client(tmp_path, prestart_workers=False, max_upload_bytes=1000) as limited:
        response = upload(limited, b"z" * 5000, "big.stp", target="stl")
        assert response.status_code == 413
        assert error_of(response)["field"] == "body"
        assert not list(limited.app.state.services.settings.tmp_dir.glob("upload-*"))


def test_step_to_kernel_json_to_step_through_the_api(client, corpus, tmp_path) -> None:
    """An uploaded STEP file's kernel JSON is a trimmed body; posted back as a document it exports the same solid."""
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE

    from service.occ.bridge import count

    name = "cax-if_io1-cm-214.stp"
    done = wait_for(client, upload(client, (corpus / name).read_bytes(), name, target="brep").json()["job"]["id"])
    assert done["status"] == "succeeded", done
    source = done["result"]["report"]["import"]
    geometry = client.get(f"/v1/models/{done['result']['model_id']}/geometry").json()
    assert geometry["parts"][0]["body"]["type"] == "brep_body"
    created = client.post("/v1/models", json={"geometry": geometry, "name": "back"})
    assert created.status_code == 201, created.text
    model = created.json()
    assert model["kind"] == "body"
    step = client.get(f"/v1/models/{model['id']}/export/step")
    assert step.status_code == 200, step.text
    path = tmp_path / "back.step"
    path.write_bytes(step.content)
    reader = STEPControl_Reader()
    assert str(reader.ReadFile(str(path))).endswith("RetDone")
    reader.TransferRoots()
    shape = reader.OneShape()
    assert BRepCheck_Analyzer(shape).IsValid()
    assert count(shape, TopAbs_FACE) == source["faces"] and count(shape, TopAbs_EDGE) == source["edges"]
    volume, area = GProp_GProps(), GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, volume, 1e-10, False)
    BRepGProp.SurfaceProperties_s(shape, area, 1e-10, False)
    # measured 1.6e-10 and 1.2e-10 relative here (NurbsConvert fits analytic faces' p-curves: tests/test_body_parts.py)
    assert volume.Mass() == pytest.approx(source["volume"], rel=1e-9)
    assert area.Mass() == pytest.approx(source["area"], rel=1e-9)
