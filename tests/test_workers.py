"""The worker pool and the embedded job runner under failure: a task that kills its worker, one that
hangs past its time limit, one that runs out of memory, a full queue; the pool replaces the worker and
keeps serving, and through HTTP the job fails with a clear error while the server stays healthy.

The failing tasks exist only with ``test_tasks=True`` (``KNOTWORK_TEST_TASKS=1``); a default app has
neither the tasks nor the routes that submit them.
"""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "api"))

from api_helpers import error_of, make_client  # noqa: E402

from service.execution.contract import (  # noqa: E402
    JobStatus,  # noqa: E402
    MemoryLimitExceeded,
    PoolFull,
    TaskFailed,
    TaskInvalid,
    TaskTimeout,
    WorkerCrashed,
)
from service.execution.embedded import EmbeddedJobRunner, WorkerPool  # noqa: E402
from service.storage import LocalStorage  # noqa: E402


@pytest.fixture(scope="module")
def pool(tmp_path_factory):
    workers = WorkerPool(1, LocalStorage(tmp_path_factory.mktemp("pool")), time_limit=30, memory_limit_mib=3072,
                         queue_size=2, test_tasks=True, warm=False)
    workers.start()
    assert workers.wait_ready(120)
    yield workers
    workers.stop()


def test_a_task_runs_in_another_process(pool) -> None:
    import os

    result = pool.run("test_echo", {"value": [1, "two"]})
    assert result["value"] == [1, "two"] and result["pid"] != os.getpid()


def test_crash_fails_the_task_and_the_worker_is_replaced(pool) -> None:
    before = pool.worker_pids()
    with pytest.raises(WorkerCrashed, match="SIGSEGV"):
        pool.run("test_crash")
    with pytest.raises(WorkerCrashed, match="SIGKILL"):
        pool.run("test_crash", {"signal_number": int(signal.SIGKILL)})
    assert pool.run("test_echo", {"value": 1})["value"] == 1
    assert pool.worker_pids() != before
    assert pool.stats().restarts.get("crash", 0) >= 2


def test_time_limit_kills_the_worker(pool) -> None:
    start = time.monotonic()
    with pytest.raises(TaskTimeout, match="time limit of 1 s"):
        pool.run("test_sleep", {"seconds": 60}, time_limit=1)
    assert time.monotonic() - start < 30  # killed, not waited out (a generous bound, not a speed check)
    assert pool.run("test_echo", {"value": 2})["value"] == 2
    assert pool.stats().restarts.get("timeout", 0) >= 1


def test_memory_limit(pool) -> None:
    with pytest.raises(MemoryLimitExceeded, match="3072 MiB"):
        pool.run("test_allocate", {"mib": 8192})
    assert pool.run("test_allocate", {"mib": 64})["sum"] == 10.0


def test_task_errors_come_back_typed(pool) -> None:
    with pytest.raises(TaskFailed, match="RuntimeError"):
        pool.run("test_fail")
    with pytest.raises(TaskInvalid) as info:
        pool.run("no_such_task")
    assert info.value.field == "task"
    with pytest.raises(TaskInvalid) as info:
        pool.run("export", {"model_id": "0" * 64, "format": "step"})
    # The model's id, never the storage key it would live under (issue 10).
    assert info.value.message == f"no model {'0' * 64}" and info.value.field == "model_id"


def test_bounded_queue(pool) -> None:
    running = pool.submit("test_sleep", {"seconds": 1.5})
    time.sleep(0.3)  # let the worker take it
    queued = [pool.submit("test_echo", {"value": i}) for i in range(2)]
    with pytest.raises(PoolFull):
        pool.submit("test_echo")
    assert running.result(30) == {"slept": 1.5}
    assert [f.result(30)["value"] for f in queued] == [0, 1]


def test_test_tasks_are_off_by_default(tmp_path) -> None:
    default = WorkerPool(1, LocalStorage(tmp_path), warm=False)
    try:
        with pytest.raises(TaskInvalid, match="unknown task 'test_crash'"):
            default.run("test_crash")
    finally:
        default.stop()


def test_runner_records_progress_and_failures(pool, tmp_path) -> None:
    runner = EmbeddedJobRunner(tmp_path / "jobs.sqlite3", pool, time_limit=1.0, max_queued=4)
    runner.start()
    try:
        job = runner.submit("test_sleep", {"seconds": 0.6, "steps": 6})
        assert job.status is JobStatus.QUEUED
        seen = set()
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            current = runner.get(job.id)
            seen.add((current.status, round(current.progress, 2)))
            if current.status.finished:
                break
            time.sleep(0.02)
        assert current.status is JobStatus.SUCCEEDED and current.result == {"slept": 0.6}
        assert any(status is JobStatus.RUNNING and 0 < p < 1 for status, p in seen), seen
        hung = runner.submit("test_sleep", {"seconds": 30})
        while not runner.get(hung.id).status.finished:
            time.sleep(0.05)
        failed = runner.get(hung.id)
        assert failed.status is JobStatus.FAILED and failed.error.code == "timeout"
        assert runner.counts()["failed"] == 1 and runner.counts()["succeeded"] == 1
    finally:
        runner.stop()


#: The phases of a job in the order it goes through them (service.progress and the contract's first two).
PHASE_ORDER = ("queued", "started", "read", "mesh", "write")


def watch(runner, job_id: str, timeout: float = 30.0) -> list:
    """Every distinct (status, phase, progress) the runner showed of a job until it finished."""
    seen: list = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        current = runner.get(job_id)
        state = (current.status, current.phase, current.progress)
        if not seen or seen[-1] != state:
            seen.append(state)
        if current.status.finished:
            return seen
        time.sleep(0.005)
    raise AssertionError(f"job {job_id} did not finish: {seen[-3:]}")


def test_runner_records_phases_in_order_and_ends_in_the_last_with_fraction_one(pool, tmp_path) -> None:
    runner = EmbeddedJobRunner(tmp_path / "jobs.sqlite3", pool, time_limit=10.0, max_queued=4)
    runner.start()
    try:
        job = runner.submit("test_phases", {"steps": 3, "pause": 0.1})
        assert (job.phase, job.progress) == ("queued", 0.0)
        seen = watch(runner, job.id)
    finally:
        runner.stop()
    assert seen[-1] == (JobStatus.SUCCEEDED, "write", 1.0), seen
    order = [PHASE_ORDER.index(phase) for _, phase, _ in seen]
    fractions = [fraction for _, _, fraction in seen]
    assert order == sorted(order) and fractions == sorted(fractions), seen  # the late read report changed nothing
    running = {phase for status, phase, _ in seen if status is JobStatus.RUNNING}
    assert {"read", "mesh", "write"} <= running, seen  # 0.1 s per report against 5 ms polling


def test_runner_adds_the_phase_to_a_database_from_before_phases(pool, tmp_path) -> None:
    import sqlite3

    database = tmp_path / "old.sqlite3"
    with sqlite3.connect(database) as db:  # the table as it was, with one finished job
        db.execute("CREATE TABLE jobs (id TEXT PRIMARY KEY, kind TEXT NOT NULL, status TEXT NOT NULL, "
                   "progress REAL NOT NULL DEFAULT 0, stage TEXT NOT NULL DEFAULT '', created_at TEXT NOT NULL, "
                   "started_at TEXT, finished_at TEXT, params TEXT NOT NULL, result TEXT, error TEXT, "
                   "owner TEXT NOT NULL, request_id TEXT)")
        db.execute("INSERT INTO jobs (id, kind, status, progress, stage, created_at, params, owner) VALUES "
                   "('old', 'convert', 'succeeded', 1, 'done', '2026-01-01T00:00:00', '{}', 'gone:1')")
    runner = EmbeddedJobRunner(database, pool, time_limit=10.0, max_queued=4)
    runner.start()
    try:
        old = runner.get("old")
        assert (old.status, old.phase, old.progress) == (JobStatus.SUCCEEDED, "queued", 1.0)
        seen = watch(runner, runner.submit("test_phases", {"steps": 1, "pause": 0.0}).id)
        assert seen[-1] == (JobStatus.SUCCEEDED, "write", 1.0), seen
    finally:
        runner.stop()


def test_runner_marks_jobs_of_a_dead_server_interrupted(pool, tmp_path) -> None:
    import json
    import socket
    import sqlite3

    database = tmp_path / "jobs.sqlite3"
    runner = EmbeddedJobRunner(database, pool, time_limit=5, max_queued=4)
    runner.start()
    runner.stop()
    dead_owner = f"{socket.gethostname()}:999999999"  # this machine, a pid that does not exist
    with sqlite3.connect(database) as db:
        db.execute("INSERT INTO jobs (id, kind, status, created_at, params, owner) VALUES "
                   "('stale', 'convert', 'running', '2026-01-01T00:00:00', ?, ?)", (json.dumps({}), dead_owner))
    runner = EmbeddedJobRunner(database, pool, time_limit=5, max_queued=4)
    runner.start()
    try:
        stale = runner.get("stale")
        assert stale.status is JobStatus.FAILED and stale.error.code == "interrupted"
    finally:
        runner.stop()


# -- through HTTP ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def test_app(tmp_path_factory):
    with make_client(tmp_path_factory.mktemp("crashy"), test_tasks=True, job_time_limit=2, task_time_limit=2,
                     max_queued_jobs=1) as client:
        assert client.app.state.services.pool.wait_ready(120)
        yield client


def wait(client, job_id):
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        job = client.get(f"/v1/jobs/{job_id}").json()
        if job["status"] in ("succeeded", "failed"):
            return job
        time.sleep(0.05)
    raise AssertionError("job did not finish")


def test_crashing_job_fails_and_the_server_stays_healthy(test_app) -> None:
    response = test_app.post("/v1/_test/jobs", json={"kind": "test_crash"})
    assert response.status_code == 202
    job = wait(test_app, response.json()["job"]["id"])
    assert job["status"] == "failed"
    assert job["error"]["code"] == "worker_crashed" and "SIGSEGV" in job["error"]["message"]
    health = test_app.get("/healthz").json()
    assert health["status"] in ("ok", "degraded")  # the replacement may still be starting
    assert test_app.app.state.services.pool.wait_ready(120)
    assert test_app.get("/healthz").json()["status"] == "ok"
    echo = wait(test_app, test_app.post("/v1/_test/jobs", json={"kind": "test_echo",
                                                                "params": {"value": 5}}).json()["job"]["id"])
    assert echo["status"] == "succeeded"
    assert 'knotwork_worker_restarts_total{reason="crash"} 1' in test_app.get("/metrics").text


def test_job_over_its_time_limit_fails(test_app) -> None:
    job = wait(test_app, test_app.post("/v1/_test/jobs", json={"kind": "test_sleep",
                                                               "params": {"seconds": 30}}).json()["job"]["id"])
    assert job["status"] == "failed" and job["error"]["code"] == "timeout"
    assert "time limit of 2 s" in job["error"]["message"]
    assert test_app.get("/healthz").status_code == 200


def test_synchronous_task_errors_map_to_status_codes(test_app) -> None:
    assert test_app.app.state.services.pool.wait_ready(120)
    error = error_of(test_app.post("/v1/_test/tasks/test_crash", json={}))
    assert error["code"] == "worker_crashed"
    assert test_app.app.state.services.pool.wait_ready(120)
    response = test_app.post("/v1/_test/tasks/test_sleep", json={"seconds": 30})
    assert response.status_code == 504 and error_of(response)["code"] == "timeout"
    assert test_app.app.state.services.pool.wait_ready(120)
    response = test_app.post("/v1/_test/tasks/test_fail", json={})
    assert response.status_code == 500 and "RuntimeError" in error_of(response)["message"]


def test_too_many_jobs_gets_429(test_app) -> None:
    assert test_app.app.state.services.pool.wait_ready(120)
    sleepers = [test_app.post("/v1/_test/jobs", json={"kind": "test_sleep", "params": {"seconds": 1}})
                for _ in range(2)]
    assert [s.status_code for s in sleepers] == [202, 202]
    response = test_app.post("/v1/_test/jobs", json={"kind": "test_echo"})
    assert response.status_code == 429
    assert error_of(response)["code"] == "too_many_jobs" and response.headers["retry-after"]
    for sleeper in sleepers:
        wait(test_app, sleeper.json()["job"]["id"])


def test_test_routes_do_not_exist_by_default(client_default) -> None:
    assert client_default.post("/v1/_test/jobs", json={"kind": "test_crash"}).status_code == 404
    assert client_default.post("/v1/_test/tasks/test_crash", json={}).status_code == 404
    assert "/v1/_test" not in str(client_default.get("/openapi.json").json()["paths"])


@pytest.fixture
def client_default(tmp_path):
    with make_client(tmp_path, prestart_workers=False) as client:
        yield client
