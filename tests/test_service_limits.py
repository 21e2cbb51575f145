"""The pieces behind issue 10's service limits, on the real components (no server process; see
``test_hostile_service.py`` for those): the triangle budget's single implementation, the response writer
that works in pieces, the schemas' bounded error reports, the body-memory budget, the settings' derivations."""

from __future__ import annotations

import asyncio
import concurrent.futures
import json
from typing import Any

import numpy as np
import orjson
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import BaseModel, ValidationError

from geometry import primitives
from service import budget
from service.api import errors
from service.api.errors import BodyLimitMiddleware, BodyMemory
from service.budget import TriangleBudgetExceeded
from service.settings import Settings, json_body_needs


# -- the triangle budget -------------------------------------------------------------------------
def test_the_estimate_is_above_the_kernels_own_count_on_a_torus() -> None:
    # Oracle: the kernel's tessellation within the same tolerance. The estimate exists to refuse work
    # before it starts, so it may err high, never far low.
    from geometry.tessellate import tessellate_surfaces

    torus = primitives.torus(5.0, 1.5)
    for tolerance in (0.1, 0.03, 0.01):
        estimate = budget.estimate_triangles(torus, tolerance)
        actual = tessellate_surfaces([torus], tolerance).triangles.shape[0]
        assert 0.5 * actual <= estimate <= 8 * actual, (tolerance, estimate, actual)


def test_the_budget_refuses_before_meshing_and_names_the_tolerance() -> None:
    torus = primitives.torus(5.0, 1.5)
    with pytest.raises(TriangleBudgetExceeded) as refused:
        budget.check_kernel_faces([torus], 1e-5, 2_000_000)
    assert refused.value.field == "tolerance" and refused.value.code == "limit_exceeded"
    assert "above the budget of 2000000" in refused.value.message
    assert budget.check_kernel_faces([torus], 0.05, 2_000_000) > 0
    with pytest.raises(TriangleBudgetExceeded, match="the mesh has 501 triangles"):
        budget.check_triangle_count(501, 500)
    budget.check_triangle_count(500, 500)
    assert budget.budget_of(None) == budget.MAX_TRIANGLES == budget.budget_of(10**12)
    assert budget.budget_of(500) == 500


def test_a_relative_tolerance_is_scaled_by_the_control_box() -> None:
    torus = primitives.torus(5.0, 1.5)  # control box 13 x 13 x 3
    assert budget.absolute_tolerance([torus], 0.001, True) == pytest.approx(0.001 * np.sqrt(13**2 + 13**2 + 3**2))
    assert budget.absolute_tolerance([torus], 0.001, False) == 0.001


def test_every_mesh_export_goes_through_the_budget() -> None:
    # The exchange layer's single entry for meshes (make_mesh: exports, the mesh route, jobs).
    from service.exchange import ExportOptions, export_model, mesh_model
    from service.model import Model

    model = Model.single("torus", faces=(primitives.torus(5.0, 1.5),))
    for mesher in ("knotwork", "occ"):
        with pytest.raises(TriangleBudgetExceeded):
            export_model(model, "stl", ExportOptions(tolerance=0.01, mesher=mesher), max_triangles=500)
    with pytest.raises(TriangleBudgetExceeded):
        mesh_model(model, ExportOptions(tolerance=1e-5))  # no budget given: the cap still holds
    mesh, _ = mesh_model(model, ExportOptions(tolerance=0.05), max_triangles=2_000_000)
    assert 0 < mesh.triangles.shape[0] <= budget.estimate_triangles(model.parts[0].faces[0], 0.05)


def test_a_worker_reports_the_budgets_code() -> None:
    from service.execution.contract import error_code

    assert error_code(TriangleBudgetExceeded("x")) == "limit_exceeded"
    assert error_code(ValueError("x")) == "invalid_input"
    from service.exchange import ExchangeError

    assert error_code(ExchangeError("not a GLB file", "file")) == "invalid_file"
    assert error_code(ExchangeError("tolerance must be positive", "tolerance")) == "invalid_input"


# -- responses written in pieces ---------------------------------------------------------------
_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=5),
    lambda children: st.lists(children, max_size=12) | st.dictionaries(st.text(max_size=4), children, max_size=5),
    max_leaves=60,
)


@settings(max_examples=300, deadline=None)
@given(_values, st.integers(1, 4))
def test_pieces_write_the_same_bytes_as_one_call(value: Any, rows: int) -> None:
    # Oracle: orjson itself, in one call.
    saved = errors.RENDER_ROWS
    errors.RENDER_ROWS = rows
    try:
        assert errors.dumps(value) == orjson.dumps(value)
    finally:
        errors.RENDER_ROWS = saved


def test_pieces_write_numpy_arrays_as_one_call_would() -> None:
    rng = np.random.default_rng(3)
    content = {"params": rng.random((120_001, 2)), "points": rng.random((120_001, 3)), "grid": None,
               "derivatives": {"u1v0": rng.random((120_001, 3))}, "triangles": rng.integers(0, 9, (60_000, 3)).tolist()}
    assert errors.dumps(content) == orjson.dumps(content, option=orjson.OPT_SERIALIZE_NUMPY)
    assert errors.dumps(np.empty((0, 3))) == b"[]"


def test_long_rows_become_one_array_in_blocks() -> None:
    from service.api.inputs import ARRAY_ROWS, as_array

    rows = np.random.default_rng(4).random((2 * ARRAY_ROWS + 7, 2)).tolist()
    assert np.array_equal(as_array(rows), np.asarray(rows))
    ragged = rows[:ARRAY_ROWS] + [[1.0, 2.0, 3.0]] + rows[ARRAY_ROWS:]
    assert as_array(ragged) is ragged  # the kernel's check then names the row


# -- bounded error reports -----------------------------------------------------------------------
def _request_models() -> list[type[BaseModel]]:
    from service.api.schemas import curves, geometry, models, plots, surfaces
    from service.api.schemas.common import Schema

    found = []
    for module in (curves, geometry, models, surfaces, plots):
        for value in vars(module).values():
            if isinstance(value, type) and issubclass(value, Schema) and value is not Schema:
                found.append(value)
    return found


def _lists(schema: Any) -> list[dict[str, Any]]:
    if isinstance(schema, dict):
        return ([schema] if schema.get("type") == "list" else []) + [x for v in schema.values() for x in _lists(v)]
    if isinstance(schema, list):
        return [x for v in schema for x in _lists(v)]
    return []


def test_every_list_of_every_request_schema_stops_at_its_first_error() -> None:
    models = _request_models()
    assert len(models) >= 20
    for model in models:
        for schema in _lists(model.__pydantic_core_schema__):
            assert schema.get("fail_fast") is True, (model.__name__, schema)


def test_hostile_bodies_give_one_error() -> None:
    from service.api.schemas.curves import EvaluateCurveRequest, JoinBezierRequest
    from service.api.schemas.geometry import CUBIC_EXAMPLE

    cases = [
        (EvaluateCurveRequest, {"curve": CUBIC_EXAMPLE, "params": ["x"] * 200_000}),
        (EvaluateCurveRequest, {"curve": {**CUBIC_EXAMPLE, "control_points": [["a"]] * 100_000}, "params": [0.5]}),
        (EvaluateCurveRequest, {"curve": CUBIC_EXAMPLE, "params": [0.5], **{f"k{i}": 0 for i in range(50_000)}}),
        (JoinBezierRequest, {"pieces": [{"control_points": [[0, 0]], "x": 1, "y": 2}] * 50_000}),
    ]
    for model, body in cases:
        with pytest.raises(ValidationError) as refused:
            model.model_validate(body)
        # A handful (each arm of a union, each bad field of the first bad element), never one per element.
        assert refused.value.error_count() <= 4, (model.__name__, refused.value.error_count())
    # The first unknown field is the one reported, under its own name.
    with pytest.raises(ValidationError) as unknown:
        EvaluateCurveRequest.model_validate({"curve": CUBIC_EXAMPLE, "params": [0.5], "zeta": 1, "alpha": 2})
    assert [e["loc"] for e in unknown.value.errors()] == [("zeta",)]
    assert unknown.value.errors()[0]["type"] == "extra_forbidden"


# -- the body-memory budget ----------------------------------------------------------------------
def test_large_bodies_held_at_once_are_bounded() -> None:
    async def app(scope: Any, receive: Any, send: Any) -> None:
        body = b""
        while True:
            message = await receive()
            body += message.get("body", b"")
            if not message.get("more_body"):
                break
        await send({"type": "http.response.start", "status": 200, "headers": []})
        await send({"type": "http.response.body", "body": str(len(body)).encode()})

    memory = BodyMemory(300_000)
    guarded = BodyLimitMiddleware(app, lambda path: 10**9, memory, lambda path: path != "/upload")

    async def request(path: str, chunks: list[bytes], declared: bool, hold: asyncio.Event | None) -> int:
        headers = [(b"content-length", str(sum(map(len, chunks))).encode())] if declared else []
        queue = list(chunks)
        sent: list[dict[str, Any]] = []

        async def receive() -> dict[str, Any]:
            if hold is not None and len(queue) == 1:
                await hold.wait()
            chunk = queue.pop(0)
            return {"type": "http.request", "body": chunk, "more_body": bool(queue)}

        async def send(message: dict[str, Any]) -> None:
            sent.append(message)

        try:
            await guarded({"type": "http", "path": path, "headers": headers}, receive, send)
        except errors.APIError as exc:  # raised inside the app for an undeclared body
            return exc.status_code
        return int(sent[0]["status"])

    async def scenario() -> list[int]:
        hold = asyncio.Event()
        big = [b"x" * 100_000, b"x" * 100_000]
        slow = asyncio.create_task(request("/v1/curves/evaluate", big, True, hold))  # holds 200 kB
        await asyncio.sleep(0.01)
        assert memory.used == 200_000
        results = [await request("/v1/curves/evaluate", big, True, None),  # 200 kB more: refused up front
                   await request("/v1/curves/evaluate", [b"x" * 150_000] * 2, False, None),  # refused as it comes
                   await request("/v1/curves/evaluate", [b"x" * 1000], True, None),  # small: not counted
                   await request("/upload", big, True, None)]  # streamed to disk: not counted
        hold.set()
        results.append(await slow)
        results.append(await request("/v1/curves/evaluate", big, True, None))  # room again
        return results

    # A loop of its own in a thread of its own: a session-scoped Playwright browser (tests/browser) keeps an event
    # loop running in the main thread, where asyncio.run() refuses to start another.
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        assert pool.submit(asyncio.run, scenario()).result() == [503, 503, 200, 200, 200, 200]
    assert memory.used == 0


# -- settings --------------------------------------------------------------------------------------
def test_the_body_limits_follow_the_count_limits() -> None:
    default = Settings()
    small = Settings(max_params=1000, max_control_points=100, max_points=100)
    assert small.body_limit < default.body_limit
    assert Settings(max_body_bytes=4096).body_limit == 4096
    size, items = json_body_needs(default)
    assert default.body_memory_limit == 4 * size and default.body_item_limit == items
    # A body of the largest legitimate request, written compactly, fits the limits it is derived from.
    cubic = {"type": "bspline_curve", "degree": 3, "knots": [0.0] * 4 + [1.0] * 4,
             "control_points": [[-1.2345678901234567e-300] * 3] * 4}
    body = json.dumps({"curve": cubic, "params": [-2.2250738585072014e-308] * 1_000_000}).encode()
    assert len(body) <= size and body.count(b",") + 1 <= items


def test_the_old_job_limit_setting_is_refused_with_its_replacement(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ValidationError, match="replaced by max_queued_jobs"):
        Settings(max_concurrent_jobs=8)
    monkeypatch.setenv("KNOTWORK_MAX_CONCURRENT_JOBS", "8")
    with pytest.raises(ValidationError, match="KNOTWORK_MAX_QUEUED_JOBS"):
        Settings()


def test_items_are_counted_before_parsing() -> None:
    # No field to validate against is given: the count refuses the body before it is parsed or validated.
    limits = errors.JSONBodyLimits(max_items=1000)
    with pytest.raises(errors.APIError) as refused:
        errors.parse_and_validate(b"[" + b"0," * 5000 + b"0]", None, limits)
    assert refused.value.status_code == 413 and refused.value.field == "body"
