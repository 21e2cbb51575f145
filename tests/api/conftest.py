"""Apps for the API tests: one shared app with a worker process, and small ones with tight limits.

Every app keeps its data under pytest's ``tmp_path`` and is driven through
FastAPI's ``TestClient`` used as a context manager (so the lifespan starts
and stops its worker processes). ``raise_server_exceptions=False`` makes an
unexpected exception show up as the 500 envelope the client would see; the
tests then assert that no request ever reached the catch-all handler
(``knotwork_unhandled_errors_total`` stays 0).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from api_helpers import CORPUS, make_client, unhandled_errors
from fastapi.testclient import TestClient


@pytest.fixture(scope="session")
def client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    """The shared app: one worker process (started lazily on the first OpenCascade task), default limits."""
    with make_client(tmp_path_factory.mktemp("api"), prestart_workers=False) as test_client:
        yield test_client
        assert unhandled_errors(test_client) == 0, "a request reached the catch-all 500 handler"


@pytest.fixture(scope="module")
def small_client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    """An app with tiny limits and no worker needed (the limits are checked before any work)."""
    with make_client(
        tmp_path_factory.mktemp("small"),
        prestart_workers=False,
        max_points=10,
        max_params=20,
        max_control_points=12,
        max_triangles=500,
        max_body_bytes=4096,
        max_upload_bytes=2048,
        max_verify_samples=5,
    ) as test_client:
        yield test_client
        assert unhandled_errors(test_client) == 0


@pytest.fixture
def corpus() -> Path:
    if not CORPUS.is_dir():
        pytest.skip(f"the shared CAD corpus is not at {CORPUS}")
    return CORPUS
