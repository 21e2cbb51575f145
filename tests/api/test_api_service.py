"""Health, metrics, the API key, request ids and JSON logs, the error envelope of routing errors, and
the rule that OpenCascade never loads in the server process."""

from __future__ import annotations

import io
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from api_helpers import error_of, make_client

from service.logging import configure_logging


def test_healthz(client) -> None:
    body = client.get("/healthz").json()
    assert body["status"] == "ok"
    assert body["version"] == "0.1.0"
    assert body["opencascade"] == "7.9.3"
    assert body["ocp"].startswith("7.9.3")
    assert body["jobs"] == "embedded"
    assert body["workers"]["size"] == 1


def test_docs_are_served(client) -> None:
    assert client.get("/docs").status_code == 200
    assert client.get("/openapi.json").json()["info"]["title"] == "Knotwork"


def test_metrics_prometheus_text(client) -> None:
    client.post("/v1/curves/circle", json={"center": [0, 0], "radius": 1})
    client.get("/v1/models/" + "a" * 64)
    text = client.get("/metrics").text
    lines = [line for line in text.splitlines() if line and not line.startswith("#")]
    samples = {}
    for line in lines:
        name_labels, value = line.rsplit(" ", 1)
        samples[name_labels] = float(value)  # every sample line is "name{labels} number"
    circle = 'knotwork_http_requests_total{method="POST",route="/v1/curves/circle",status="200"}'
    assert samples[circle] >= 1
    # Routes are labelled by template, not by the raw path.
    assert samples['knotwork_http_requests_total{method="GET",route="/v1/models/{model_id}",status="404"}'] >= 1
    assert not any("aaaaaaaa" in key for key in samples)
    bucket = 'knotwork_http_request_duration_seconds_bucket{method="POST",route="/v1/curves/circle",le="+Inf"}'
    assert samples[bucket] == samples[circle] or samples[bucket] >= samples[circle]
    for status in ("queued", "running", "succeeded", "failed"):
        assert f'knotwork_jobs{{status="{status}"}}' in samples
    assert 'knotwork_worker_restarts_total{reason="crash"}' in samples
    assert "knotwork_unhandled_errors_total" in samples
    assert client.get("/metrics").headers["content-type"].startswith("text/plain")


def test_request_id_is_echoed(client) -> None:
    response = client.get("/healthz", headers={"X-Request-ID": "abc-123"})
    assert response.headers["x-request-id"] == "abc-123"
    generated = client.get("/healthz").headers["x-request-id"]
    assert len(generated) == 32
    hostile = client.get("/healthz", headers={"X-Request-ID": "evil\tid with spaces"})
    assert hostile.headers["x-request-id"] != "evil\tid with spaces" and len(hostile.headers["x-request-id"]) == 32


def test_logs_are_json_with_the_request_id(tmp_path) -> None:
    with make_client(tmp_path, prestart_workers=False) as client:
        stream = io.StringIO()
        configure_logging("INFO", stream)
        client.post("/v1/curves/circle", json={"center": [0, 0], "radius": 1}, headers={"X-Request-ID": "req-42"})
        client.post("/v1/curves/circle", json={"center": [0, 0], "radius": -1}, headers={"X-Request-ID": "req-43"})
    records = [json.loads(line) for line in stream.getvalue().splitlines()]
    access = [r for r in records if r["logger"] == "knotwork.access"]
    assert {r["request_id"] for r in access} >= {"req-42", "req-43"}
    first = next(r for r in access if r["request_id"] == "req-42")
    assert first["route"] == "/v1/curves/circle" and first["status"] == 200 and first["duration_ms"] >= 0
    assert next(r for r in access if r["request_id"] == "req-43")["status"] == 422


def test_routing_errors_use_the_envelope(client) -> None:
    error = error_of(client.get("/v1/nothing-here"))
    assert error["code"] == "not_found"
    response = client.get("/v1/curves/evaluate")
    assert response.status_code == 405
    assert error_of(response)["code"] == "method_not_allowed"


@pytest.fixture(scope="module")
def keyed(tmp_path_factory):
    with make_client(tmp_path_factory.mktemp("keyed"), prestart_workers=False, api_key="s3cret") as client:
        yield client


@pytest.mark.parametrize(
    ("method", "path"),
    [("post", "/v1/curves/circle"), ("get", "/metrics"), ("get", "/v1/jobs"), ("get", "/docs"),
     ("get", "/openapi.json"), ("get", "/v1/nothing")],
)
def test_api_key_protects_everything_but_healthz(keyed, method, path) -> None:
    kwargs = {"json": {"center": [0, 0], "radius": 1}} if method == "post" else {}
    response = getattr(keyed, method)(path, **kwargs)
    assert response.status_code == 401
    assert error_of(response) == {"code": "unauthorized", "message": "a valid X-API-Key header is required",
                                  "field": "X-API-Key"}
    wrong = getattr(keyed, method)(path, headers={"X-API-Key": "guess"}, **kwargs)
    assert wrong.status_code == 401
    right = getattr(keyed, method)(path, headers={"X-API-Key": "s3cret"}, **kwargs)
    assert right.status_code != 401


def test_healthz_is_open_with_a_key(keyed) -> None:
    assert keyed.get("/healthz").status_code == 200


def test_opencascade_never_loads_in_the_server_process(tmp_path) -> None:
    """Kernel routes, models and cached lookups run in the server; only workers import OpenCascade."""
    script = textwrap.dedent(f"""
        import sys
        sys.path[:0] = [{str(Path(__file__).parent)!r}, {str(Path(__file__).parents[1])!r}]
        from api_helpers import make_client
        with make_client({str(tmp_path)!r}, prestart_workers=False) as c:
            curve = c.post("/v1/curves/circle", json={{"center": [5, 0, 0], "radius": 1, "normal": [0, 1, 0]}})
            curve = curve.json()["curve"]
            assert c.post("/v1/curves/evaluate", json={{"curve": curve, "params": {{"count": 10}}}}).status_code == 200
            surface = c.post("/v1/surfaces/revolve", json={{"profile": curve, "axis_origin": [0, 0, 0],
                                                             "axis_direction": [0, 0, 1]}}).json()["surface"]
            assert c.post("/v1/tessellate", json={{"geometry": surface, "tolerance": 0.1}}).status_code == 200
            model = c.post("/v1/models", json={{"geometry": surface}}).json()
            assert c.get("/v1/models/" + model["id"] + "/mesh?tolerance=0.1").status_code == 200
            assert c.get("/v1/models/" + model["id"] + "/geometry").status_code == 200
            assert c.get("/healthz").status_code == 200
        loaded = sorted(m for m in sys.modules if m == "OCP" or m.startswith("OCP.") or m.startswith("build123d"))
        print("LOADED", loaded)
        sys.exit(1 if loaded else 0)
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                            cwd=Path(__file__).resolve().parents[2])
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
