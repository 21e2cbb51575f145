"""``openapi.yaml`` is what the app serves, with stable operation ids, documented errors and examples."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).parent / "api"))

from api_helpers import make_client  # noqa: E402

from service.commands.server import openapi_document, render_yaml  # noqa: E402

COMMITTED = Path(__file__).resolve().parents[1] / "openapi.yaml"

#: Operations and their ids: renaming one breaks generated clients, so it must be deliberate.
OPERATIONS = {
    ("get", "/healthz"): "health",
    ("get", "/metrics"): "metrics",
    ("post", "/v1/curves/evaluate"): "evaluateCurve",
    ("post", "/v1/curves/interpolate"): "interpolateCurve",
    ("post", "/v1/curves/approximate"): "approximateCurve",
    ("post", "/v1/curves/circle"): "makeCircle",
    ("post", "/v1/curves/arc"): "makeArc",
    ("post", "/v1/curves/insert-knot"): "insertKnot",
    ("post", "/v1/curves/join-bezier"): "joinBezier",
    ("post", "/v1/surfaces/revolve"): "revolveProfile",
    ("post", "/v1/surfaces/evaluate"): "evaluateSurface",
    ("post", "/v1/tessellate"): "tessellate",
    ("post", "/v1/verify"): "verify",
    ("post", "/v1/models"): "createModel",
    ("get", "/v1/models/{model_id}"): "getModel",
    ("delete", "/v1/models/{model_id}"): "deleteModel",
    ("get", "/v1/models/{model_id}/geometry"): "getModelGeometry",
    ("get", "/v1/models/{model_id}/export/{format}"): "exportModel",
    ("get", "/v1/models/{model_id}/mesh"): "meshModel",
    ("post", "/v1/conversions"): "createConversion",
    ("get", "/v1/jobs/{job_id}"): "getJob",
    ("get", "/v1/jobs/{job_id}/result"): "getJobResult",
    ("get", "/v1/jobs"): "listJobs",
}


@pytest.fixture(scope="module")
def document() -> dict:
    return openapi_document()


def test_committed_file_matches_what_the_app_serves(tmp_path) -> None:
    committed = yaml.safe_load(COMMITTED.read_text())
    with make_client(tmp_path, prestart_workers=False) as client:
        served = client.get("/openapi.json").json()
    if committed != served:
        changed = sorted(set(committed.get("paths", {})) ^ set(served.get("paths", {})))
        pytest.fail(f"openapi.yaml is out of date (run `make openapi`); paths added or removed: {changed}")
    assert COMMITTED.read_text() == render_yaml(served), "openapi.yaml is not formatted as `make openapi` writes it"


def test_document_does_not_depend_on_settings(tmp_path, document) -> None:
    with make_client(tmp_path, prestart_workers=False, api_key="k", test_tasks=True, max_points=3,
                     workers=3) as client:
        served = client.get("/openapi.json", headers={"X-API-Key": "k"}).json()
    assert served == document


def test_operation_ids_are_explicit_and_stable(document) -> None:
    found = {(method, path): op["operationId"] for path, ops in document["paths"].items() for method, op in ops.items()}
    for key, operation_id in OPERATIONS.items():
        assert found.get(key) == operation_id, key
    ids = list(found.values())
    assert len(ids) == len(set(ids)), "operation ids are unique"
    for operation_id in ids:
        # FastAPI's generated ids look like "evaluate_curve_v1_curves_evaluate_post".
        assert re.fullmatch(r"[a-z][A-Za-z0-9]*", operation_id), operation_id


def test_errors_and_examples_are_documented(document) -> None:
    schemas = document["components"]["schemas"]
    assert "ErrorResponse" in schemas and schemas["ErrorResponse"]["examples"]
    for (method, path) in OPERATIONS:
        operation = document["paths"][path][method]
        if path != "/healthz":
            assert operation["security"] == [{"ApiKey": []}, {}]
        if method == "post" or "{" in path:
            assert "422" in operation["responses"], (method, path)
            assert operation["responses"]["422"]["content"]["application/json"]["schema"]["$ref"].endswith(
                "/ErrorResponse")
        body = operation.get("requestBody", {}).get("content", {}).get("application/json")
        if body is not None:
            name = body["schema"]["$ref"].rsplit("/", 1)[-1]
            assert schemas[name].get("examples"), f"request schema {name} has no examples"
        for status, response in operation["responses"].items():
            content = response.get("content", {}).get("application/json", {})
            ref = content.get("schema", {}).get("$ref")
            if status.startswith("2") and ref:
                name = ref.rsplit("/", 1)[-1]
                assert schemas[name].get("examples"), f"response schema {name} has no examples"


def test_examples_are_valid_requests(tmp_path, document) -> None:
    """Every request example in the document is accepted by the app (a wrong example misleads users)."""
    schemas = document["components"]["schemas"]
    with make_client(tmp_path, prestart_workers=False) as client:
        for (method, path) in OPERATIONS:
            operation = document["paths"][path][method]
            body = operation.get("requestBody", {}).get("content", {}).get("application/json")
            if body is None or path == "/v1/verify":  # verify needs a worker; its examples are checked in tests/api
                continue
            name = body["schema"]["$ref"].rsplit("/", 1)[-1]
            for example in schemas[name]["examples"]:
                response = getattr(client, method)(path, json=example)
                assert response.status_code < 300, (path, example, response.text)


def test_conversion_form_is_multipart_with_a_binary_file(document) -> None:
    body = document["paths"]["/v1/conversions"]["post"]["requestBody"]
    schema = body["content"]["multipart/form-data"]["schema"]
    assert schema["properties"]["file"] == {"type": "string", "format": "binary", "description": "The CAD file."}
    assert set(schema["required"]) == {"file", "target"}
    assert "step" in schema["properties"]["target"]["enum"]
