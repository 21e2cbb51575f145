"""GLB and STL of kernel models made in the API process (service/api/kernel_meshes.py).

Checks: no worker task runs for them (and still does for other formats, ``mesher=occ`` and relative
tolerances); the files read back with trimesh and pygltflib agree with the exact solid and with the
worker's export of the same model (``service.exchange.export_model``, OpenCascade's sewing and the
same tessellator); the cache is the export's (``/mesh?format=glb`` then ``/export/glb`` is a hit);
the triangle budget and curve-only models are refused as before.
"""

from __future__ import annotations

import io
import math
from collections.abc import Iterator

import numpy as np
import pytest
import trimesh
from api_helpers import counter, error_of, make_client

from geometry import primitives
from service.exchange import export_model
from service.exchange.formats import ExportOptions
from service.model import Model

R, r = 5.0, 1.5
VOLUME = 2 * math.pi**2 * R * r**2
AREA = 4 * math.pi**2 * R * r


@pytest.fixture
def no_worker(client) -> Iterator[list[str]]:
    """Record the tasks sent to the worker pool while the test runs (they still run)."""
    services = client.app.state.services
    sent: list[str] = []
    original = services.run_task

    async def recording(name, kwargs, **options):
        sent.append(name)
        return await original(name, kwargs, **options)

    services.run_task = recording
    yield sent
    services.run_task = original


@pytest.fixture(scope="module")
def torus_id(client) -> str:
    torus = primitives.torus(R, r, [1.0, -2.0, 0.5])
    response = client.post("/v1/models", json={"geometry": torus.to_dict(), "name": "fast torus"})
    assert response.status_code == 201, response.text
    return str(response.json()["id"])


@pytest.mark.parametrize("fmt", ["glb", "stl"])
def test_glb_and_stl_are_made_without_a_worker(client, torus_id, no_worker, fmt) -> None:
    tolerance = 0.02
    misses = counter(client, "export_cache_misses")
    response = client.get(f"/v1/models/{torus_id}/mesh", params={"format": fmt, "tolerance": tolerance})
    assert response.status_code == 200, response.text
    assert response.headers["x-knotwork-cache"] == "miss" and no_worker == []
    assert counter(client, "export_cache_misses") == misses + 1
    mesh = trimesh.load(io.BytesIO(response.content), file_type=fmt, force="mesh")
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0  # outward
    # within the tolerance of the exact torus: the volume within tolerance x area
    assert abs(mesh.volume - VOLUME) <= tolerance * AREA
    again = client.get(f"/v1/models/{torus_id}/export/{fmt}", params={"tolerance": tolerance})
    assert again.headers["x-knotwork-cache"] == "hit" and again.content == response.content
    assert no_worker == []


def test_the_glb_matches_the_worker_s_export_of_the_same_model(client, torus_id) -> None:
    """Same tessellator, same options: the same triangle count, volume and area as OpenCascade's pipeline gives."""
    import pygltflib

    tolerance = 0.05
    response = client.get(f"/v1/models/{torus_id}/mesh", params={"format": "glb", "tolerance": tolerance})
    torus = primitives.torus(R, r, [1.0, -2.0, 0.5])
    worker = export_model(Model.single("fast torus", faces=(torus,)), "glb", ExportOptions(tolerance=tolerance))
    here = trimesh.load(io.BytesIO(response.content), file_type="glb", force="mesh")
    there = trimesh.load(io.BytesIO(worker.data), file_type="glb", force="mesh")
    assert len(here.faces) == len(there.faces) == worker.report["triangles"]
    assert here.volume == pytest.approx(there.volume, rel=1e-6)
    assert here.area == pytest.approx(there.area, rel=1e-6)
    np.testing.assert_allclose(here.bounds, there.bounds, atol=1e-5)
    gltf = pygltflib.GLTF2.load_from_bytes(response.content)
    assert gltf.nodes[0].name == gltf.meshes[0].name == "fast torus"


def test_the_sidecar_report_has_the_model_s_exact_properties(client, torus_id) -> None:
    from service import repository
    from service.exchange import normalize_options
    from service.storage import get_json

    tolerance = 0.03
    response = client.get(f"/v1/models/{torus_id}/mesh", params={"format": "glb", "tolerance": tolerance})
    assert response.status_code == 200
    normalized = normalize_options("glb", {"tolerance": tolerance, "angular_tolerance": 0.5})
    key = repository.export_key(torus_id, "glb", normalized, ".glb")
    sidecar = get_json(client.app.state.services.storage, key + ".json")
    assert (sidecar["key"], sidecar["media_type"], sidecar["options"]) == (key, "model/gltf-binary", normalized)
    assert "data" not in sidecar
    report = sidecar["report"]
    assert report["exact_volume"] == pytest.approx(VOLUME, rel=1e-11)
    assert report["exact_area"] == pytest.approx(AREA, rel=1e-11)
    assert (report["faces"], report["solids"], report["mesher"], report["watertight"]) == (1, 1, "knotwork", True)
    assert report["tolerance"] == tolerance and 0 < report["deviation"] <= tolerance + 1e-5
    assert report["volume"] == pytest.approx(VOLUME, abs=tolerance * AREA)
    assert report["bytes"] == sidecar["size"] and report["triangles"] > 0


@pytest.mark.parametrize(
    ("path", "params"),
    [
        ("export/obj", {"tolerance": "0.05"}),
        ("export/glb", {"tolerance": "0.05", "mesher": "occ"}),
        ("export/glb", {"tolerance": "0.005", "relative": "true"}),
        ("export/step", {}),
    ],
)
def test_other_exports_still_go_to_a_worker(client, torus_id, no_worker, path, params) -> None:
    response = client.get(f"/v1/models/{torus_id}/{path}", params=params)
    assert response.status_code == 200, response.text
    assert no_worker == ["export"]


@pytest.fixture(scope="module")
def budget_client(tmp_path_factory):
    with make_client(tmp_path_factory.mktemp("fast-budget"), prestart_workers=False, max_triangles=500) as test_client:
        yield test_client


def test_the_budget_and_curve_models_are_refused_as_before(budget_client) -> None:
    torus = budget_client.post("/v1/models", json={"geometry": primitives.torus(R, r).to_dict()}).json()
    for fmt in ("glb", "stl"):
        error = error_of(budget_client.get(f"/v1/models/{torus['id']}/mesh", params={"format": fmt,
                                                                                    "tolerance": "0.001"}))
        assert (error["code"], error["field"]) == ("limit_exceeded", "tolerance")
    ring = budget_client.post("/v1/models", json={"geometry": primitives.circle([0, 0, 0], 1.0).to_dict()}).json()
    error = error_of(budget_client.get(f"/v1/models/{ring['id']}/mesh", params={"format": "glb"}))
    assert (error["code"], error["field"]) == ("invalid_geometry", "model_id")
    assert budget_client.get(f"/v1/models/{ring['id']}/export/stl").status_code == 422
