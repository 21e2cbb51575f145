"""Fuzz the API from the committed ``openapi.yaml`` with schemathesis against a real server.

Every operation gets a bounded number of generated requests (schema-valid and schema-invalid, plus the
documented examples); each response must not be a 5xx, must have a documented status code, content
type and headers, and a body that matches the documented schema. Schema-invalid requests must be
rejected with 4xx. Finally the server's ``knotwork_unhandled_errors_total`` must still be 0: no input
reached the catch-all handler.

``positive_data_acceptance`` is not checked: a request can satisfy the JSON schema and still describe
invalid geometry (knots out of order, a profile crossing its axis), which the API rightly answers with
422. Deterministic generation keeps CI reproducible; ``KNOTWORK_FUZZ_EXAMPLES`` raises the budget.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import httpx
import pytest
import schemathesis
from schemathesis import GenerationMode
from schemathesis.specs.openapi.checks import positive_data_acceptance

sys.path.insert(0, str(Path(__file__).parent / "api"))

from api_helpers import LiveServer  # noqa: E402

pytestmark = pytest.mark.slow

OPENAPI = Path(__file__).resolve().parents[1] / "openapi.yaml"
EXAMPLES = int(os.environ.get("KNOTWORK_FUZZ_EXAMPLES", "50"))

schema = schemathesis.openapi.from_path(OPENAPI)
schema.config.generation.update(
    max_examples=EXAMPLES, modes=[GenerationMode.POSITIVE, GenerationMode.NEGATIVE], deterministic=True,
)
schema.config.phases.update(phases=["examples", "fuzzing"])
schema.config.update(request_timeout=120)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    directory = tmp_path_factory.mktemp("fuzz")
    with LiveServer(directory / "var", directory) as live:
        live.wait_ready()
        yield live
        metrics = httpx.get(live.url + "/metrics", timeout=30).text
        assert "knotwork_unhandled_errors_total 0" in metrics, "some input reached the catch-all 500 handler"


@schema.parametrize()
def test_api(case, server) -> None:
    case.call_and_validate(base_url=server.url, excluded_checks=[positive_data_acceptance])
