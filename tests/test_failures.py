"""The one failure table (``service.execution.contract``) against what every backend answered before it.

The oracle is the vocabulary the routes, the job records and the workers' replies have always used
(README "Errors", the API tests): each exception a task can raise becomes one reply, one ``TaskError``,
one job error and one HTTP answer, whichever backend ran it.
"""

from __future__ import annotations

import pytest

from service.api.errors import execution_error
from service.budget import TriangleBudgetExceeded
from service.errors import ExchangeError
from service.execution.contract import (
    FAILURES,
    BrokerUnavailable,
    JobBackendUnavailable,
    JobError,
    JobLimitReached,
    MemoryLimitExceeded,
    NoWorker,
    PoolClosed,
    PoolFull,
    TaskError,
    TaskFailed,
    TaskInvalid,
    TaskTimeout,
    ThrottledProgress,
    WorkerCrashed,
    failure_reply,
    http_failure,
    job_error,
    task_error,
    task_failure,
    unknown_task_reply,
)
from service.model import ModelError


@pytest.mark.parametrize(
    ("raised", "reply"),
    [
        (ExchangeError("bad schema", "schema"),
         {"kind": "invalid", "message": "bad schema", "field": "schema", "code": "invalid_input"}),
        (ExchangeError("not a GLB file", "file"),
         {"kind": "invalid", "message": "not a GLB file", "field": "file", "code": "invalid_file"}),
        (TriangleBudgetExceeded("too many"),
         {"kind": "invalid", "message": "too many", "field": "tolerance", "code": "limit_exceeded"}),
        (ModelError("faces[2]: bad", None),
         {"kind": "invalid", "message": "faces[2]: bad", "field": None, "code": "invalid_input"}),
        (MemoryError(), {"kind": "memory", "message": "the task exceeded the worker memory limit of 512 MiB",
                         "field": None}),
        (ValueError("no field"), {"kind": "internal", "message": "ValueError", "field": None}),
        (RuntimeError("a bug"), {"kind": "internal", "message": "RuntimeError", "field": None}),
    ],
)
def test_a_task_exception_becomes_one_reply(raised: BaseException, reply: dict) -> None:
    assert failure_reply(raised, 512) == reply


def test_replies_become_task_errors_and_job_errors() -> None:
    invalid = task_failure(TriangleBudgetExceeded("too many"), "export", 0)
    assert type(invalid) is TaskInvalid and invalid.code == "limit_exceeded" and invalid.field == "tolerance"
    assert job_error(invalid) == JobError("limit_exceeded", "too many", "tolerance")
    internal = task_failure(KeyError("x"), "convert", 0)
    assert type(internal) is TaskFailed and internal.message == "task convert failed unexpectedly (KeyError)"
    assert job_error(internal) == JobError("internal_error", "task convert failed unexpectedly (KeyError)")
    memory = task_failure(MemoryError(), "mesh", 64)
    assert job_error(memory) == JobError("memory_limit", "the task exceeded the worker memory limit of 64 MiB")
    assert job_error(TaskTimeout("late")) == JobError("timeout", "late")
    assert job_error(WorkerCrashed("died")) == JobError("worker_crashed", "died")
    assert job_error(PoolClosed("bye")).code == "interrupted"
    assert job_error(OSError("?")) == JobError("internal_error", "the job failed unexpectedly")
    unknown = task_error("nope", unknown_task_reply("nope"))
    assert type(unknown) is TaskInvalid and unknown.field == "task" and unknown.code == "invalid_input"
    # a Celery soft-limit reply (kind timeout) and a kind nobody sends
    assert type(task_error("x", {"kind": "timeout", "message": "late"})) is TaskTimeout
    assert type(task_error("x", {"kind": "???", "message": "M"})) is TaskFailed


@pytest.mark.parametrize(
    ("error", "answer"),
    [
        (TaskInvalid("knots[3] bad", "knots[3]"), (422, "invalid_input", "knots[3] bad", "curve.knots[3]", None)),
        (TaskInvalid("over", "tolerance", "limit_exceeded"), (422, "limit_exceeded", "over", "curve.tolerance", None)),
        (MemoryLimitExceeded("too big"), (422, "memory_limit", "too big", "curve", None)),
        (TaskTimeout("late"), (504, "timeout", "late", None, None)),
        (WorkerCrashed("died"), (502, "worker_crashed", "died", None, None)),
        (TaskFailed("boom"), (500, "internal_error", "boom; report the request id r1", None, None)),
        (PoolFull("2 tasks wait"), (503, "queue_full", "all workers are busy (2 tasks wait); retry shortly", None,
                                    {"Retry-After": "1"})),
        (PoolClosed("stopped"), (503, "shutting_down", "the server is shutting down", None, None)),
        (JobLimitReached("8 wait"), (429, "too_many_jobs", "8 wait", None, {"Retry-After": "5"})),
        (JobBackendUnavailable("down"), (503, "backend_unavailable", "down", None, {"Retry-After": "5"})),
        (JobBackendUnavailable("stopping", code="queue_full"), (503, "queue_full", "stopping", None,
                                                                 {"Retry-After": "5"})),
        (BrokerUnavailable("redis down"), (503, "broker_unavailable", "redis down", None, {"Retry-After": "5"})),
        (BrokerUnavailable("redis down", retry=False), (503, "broker_unavailable", "redis down", None, None)),
        (NoWorker("nobody"), (503, "no_worker", "nobody", None, {"Retry-After": "5"})),
    ],
)
def test_each_failure_is_one_http_answer(error: Exception, answer: tuple) -> None:
    api = execution_error(error, "curve", "r1")
    assert (api.status_code, api.code, api.message, api.field, api.headers) == answer


def test_every_task_error_has_a_row_and_other_exceptions_none() -> None:
    for cls in (TaskInvalid, MemoryLimitExceeded, TaskTimeout, WorkerCrashed, TaskFailed, TaskError):
        assert cls in FAILURES
    with pytest.raises(TypeError):
        http_failure(ValueError("not an execution error"))


def test_progress_is_throttled_but_stages_phases_and_the_end_always_go() -> None:
    sent: list[tuple[float, str, str]] = []
    progress = ThrottledProgress(lambda f, s, p: sent.append((f, s, p)), interval=3600.0)
    progress(0.1, "reading")  # no phase named yet: the job is "started"
    progress(0.2, "reading")  # same stage, too soon: dropped
    progress(0.3, "reading", "read")  # a new phase goes
    progress(0.4, "reading")  # same stage and phase (kept), too soon: dropped
    progress(-1.0, "writing")  # a new stage goes, clamped, in the phase it is in
    progress(7.0, "writing", "write")  # the end always goes, clamped
    assert sent == [(0.1, "reading", "started"), (0.3, "reading", "read"), (0.0, "writing", "read"),
                    (1.0, "writing", "write")]
