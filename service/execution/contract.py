"""What every execution backend promises, and the one table of how a task fails.

The routes see two things (:mod:`service.api.deps` holds them): a
:class:`TaskExecutor` that runs a task while a request waits, and a
:class:`JobRunner` that runs tasks as :class:`Job` s that outlive the request.
The embedded backend (:mod:`service.execution.embedded`: local worker
processes and SQLite) and the scale-out backend (:mod:`service.execution.celery`:
Celery on Redis) implement both; :func:`service.execution.create_backend`
chooses.

How a task fails is written down once, here, for every backend and every
caller: :data:`FAILURES` maps each failure to the error code a job records
and a request answers with, and the HTTP status of that request. A worker
turns the exception its task raised into a reply (:func:`failure_reply`),
the side that waits turns the reply into a :class:`TaskError`
(:func:`task_error`), a job runner records it as a :class:`JobError`
(:func:`job_error`), and the API answers with :func:`http_failure`.

Standard library only: both backends and the API import this, nothing else.
"""

from __future__ import annotations

import resource
import time
from collections.abc import Callable, Mapping
from concurrent.futures import Future
from dataclasses import dataclass, field
from enum import StrEnum
from types import MappingProxyType
from typing import Any, Protocol, runtime_checkable

#: Priorities of an executor's queue: lower runs first (a waiting request before a job).
PRIORITY_SYNC = 0
PRIORITY_JOB = 1

#: Least time between two progress reports of one task (seconds); stage changes and 100 % always go.
PROGRESS_INTERVAL = 0.2

#: The phase of a job before a worker took it, and once a worker started it (before its task named one).
PHASE_QUEUED = "queued"
PHASE_STARTED = "started"
#: (The tasks' own phases are :mod:`service.progress`'s.)

#: ``progress(fraction, stage, phase)``: the job's fraction done (0 to 1, never going back), what it is doing
#: (a sentence) and its phase (:mod:`service.progress`: read, mesh, write...; ``""`` for "the phase it is in").
ProgressCallback = Callable[[float, str, str], None]


class ThrottledProgress:
    """The ``progress(fraction, stage="", phase="")`` handed to a task: clamps to [0, 1], passes on at most every
    ``interval`` s.

    A change of stage or phase and completion (1.0) always go through; ``phase=""`` keeps the current phase
    (:data:`PHASE_STARTED` until the task names one). ``send(fraction, stage, phase)`` does the reporting (a
    pipe message, a job record update).
    """

    def __init__(self, send: ProgressCallback, interval: float = PROGRESS_INTERVAL) -> None:
        self.send = send
        self.interval = interval
        self.last_time = 0.0
        self.last_stage: str | None = None
        self.phase = PHASE_STARTED

    def __call__(self, fraction: float, stage: str = "", phase: str = "") -> None:
        fraction = min(max(float(fraction), 0.0), 1.0)
        now = time.monotonic()
        phase = phase or self.phase
        if (stage == self.last_stage and phase == self.phase and fraction < 1.0
                and now - self.last_time < self.interval):
            return
        self.last_time, self.last_stage, self.phase = now, stage, phase
        self.send(fraction, stage, phase)


def limit_memory(mib: int) -> None:
    """Cap this process's address space (``RLIMIT_AS``) at ``mib`` MiB, within the hard limit; 0 for none.

    Every worker process of either backend runs its tasks under it: a runaway allocation then fails the
    task with ``memory_limit`` (:class:`MemoryLimitExceeded`) instead of the machine.
    """
    if mib <= 0:
        return
    limit = mib * 1024 * 1024
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


# -- jobs ---------------------------------------------------------------------------------------------
class JobStatus(StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"

    @property
    def finished(self) -> bool:
        return self in (JobStatus.SUCCEEDED, JobStatus.FAILED)


@dataclass(frozen=True)
class JobError:
    """Why a job failed: ``code`` (a code of :data:`FAILURES`: ``invalid_file``, ``invalid_input``,
    ``limit_exceeded``, ``timeout``, ``worker_crashed``, ``memory_limit``, ``internal_error``; or
    ``interrupted``), a message for people, the input field at fault."""

    code: str
    message: str
    field: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"code": self.code, "message": self.message, "field": self.field}


@dataclass(frozen=True)
class Job:
    """A snapshot of one job; ``result`` is the task function's return value once it succeeded.

    ``progress`` is the job's fraction done (it never goes back), ``stage`` what it is doing in words and
    ``phase`` the phase it is in (:data:`PHASE_QUEUED`, :data:`PHASE_STARTED`, then the task's own:
    read, mesh, write... of :mod:`service.progress`); a job that succeeded keeps its last
    phase with progress 1.
    """

    id: str
    kind: str
    status: JobStatus
    progress: float
    stage: str
    created_at: str
    started_at: str | None = None
    finished_at: str | None = None
    params: dict[str, Any] = field(default_factory=dict)
    result: dict[str, Any] | None = None
    error: JobError | None = None
    phase: str = PHASE_QUEUED


#: The message of a job the server stopped before it ended.
INTERRUPTED = "the server stopped before the job finished; submit it again"


# -- how a task fails ---------------------------------------------------------------------------------
class TaskError(Exception):
    """A task did not produce a result. ``kind`` is the workers' word for why (their replies carry it);
    ``field`` names the input at fault, if any."""

    kind = "internal"

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.field = field


class TaskInvalid(TaskError):
    """The task refused its input (an ``ExchangeError``, ``GeometryError``... raised in the worker).

    ``code`` is the input error's own (``limit_exceeded`` for the triangle budget) or ``invalid_input``.
    """

    kind = "invalid"

    def __init__(self, message: str, field: str | None = None, code: str = "invalid_input") -> None:
        super().__init__(message, field)
        self.code = code


class TaskFailed(TaskError):
    """The task raised an unexpected exception (logged where it ran)."""

    kind = "internal"


class TaskTimeout(TaskError):
    """The task ran past its time limit; its worker was stopped."""

    kind = "timeout"


class WorkerCrashed(TaskError):
    """The worker process died while running the task."""

    kind = "crash"


class MemoryLimitExceeded(TaskError):
    """The task hit the worker's address-space limit."""

    kind = "memory"


class Unavailable(Exception):
    """The backend cannot take the work now; nothing ran. ``retry=False``: the answer suggests no retry delay."""

    def __init__(self, message: str, *, code: str | None = None, retry: bool = True) -> None:
        super().__init__(message)
        self.message = message
        if code is not None:
            self.code = code
        self.retry = retry


class PoolFull(Unavailable):
    """Every worker is busy and the queue of waiting tasks is full."""


class PoolClosed(Unavailable):
    """The executor has been stopped (the server is shutting down)."""


class JobLimitReached(Unavailable):
    """As many jobs as allowed are already waiting for a worker."""


class JobBackendUnavailable(Unavailable):
    """The job backend cannot take or show jobs now (stopped, or its store unreachable)."""


class BrokerUnavailable(JobBackendUnavailable):
    """The scale-out backend's Redis cannot be reached."""


class NoWorker(JobBackendUnavailable):
    """No worker took the task in time (all busy, or none running)."""


@dataclass(frozen=True)
class Failure:
    """One row of :data:`FAILURES`.

    Attributes
    ----------
    code : str
        The error code of the job and of the request's error envelope.
    status : int
        The HTTP status of a request that met it.
    retry_after : str or None
        The ``Retry-After`` header (seconds) of that answer.
    message : str
        The answer's message: ``{message}`` is the exception's, ``{request_id}`` the request's.
    """

    code: str
    status: int
    retry_after: str | None = None
    message: str = "{message}"


#: THE failure table: every way a task or a request for one can fail. A subclass not listed has its
#: parent's row; an exception's own ``code`` (an input error's, set per instance) overrides the row's.
FAILURES: Mapping[type[Exception], Failure] = MappingProxyType({
    TaskInvalid: Failure("invalid_input", 422),
    MemoryLimitExceeded: Failure("memory_limit", 422),
    TaskTimeout: Failure("timeout", 504),
    WorkerCrashed: Failure("worker_crashed", 502),
    TaskFailed: Failure("internal_error", 500, message="{message}; report the request id {request_id}"),
    TaskError: Failure("internal_error", 500, message="{message}; report the request id {request_id}"),
    PoolFull: Failure("queue_full", 503, "1", "all workers are busy ({message}); retry shortly"),
    PoolClosed: Failure("shutting_down", 503, message="the server is shutting down"),
    JobLimitReached: Failure("too_many_jobs", 429, "5"),
    JobBackendUnavailable: Failure("backend_unavailable", 503, "5"),
    BrokerUnavailable: Failure("broker_unavailable", 503, "5"),
    NoWorker: Failure("no_worker", 503, "5"),
})

#: The exceptions :data:`FAILURES` knows (what a caller of an executor or a job runner catches).
EXECUTION_ERRORS: tuple[type[Exception], ...] = (TaskError, Unavailable)

#: The task errors by the ``kind`` of a worker's reply.
_BY_KIND: Mapping[str, type[TaskError]] = {
    cls.kind: cls for cls in (TaskInvalid, MemoryLimitExceeded, TaskTimeout, WorkerCrashed, TaskFailed)
}


def failure_of(exc: BaseException) -> Failure | None:
    """The row of ``exc`` in :data:`FAILURES` (its own ``code`` and ``retry`` applied); None when it has none."""
    for cls in type(exc).__mro__:
        row = FAILURES.get(cls)  # type: ignore[call-overload]
        if row is None:
            continue
        code = getattr(exc, "code", None)
        retry_after = row.retry_after if getattr(exc, "retry", True) else None
        return Failure(code if isinstance(code, str) else row.code, row.status, retry_after, row.message)
    return None


def http_failure(exc: BaseException, request_id: str | None = None) -> tuple[int, str, str, str | None, str | None]:
    """``(status, code, message, field, retry_after)`` of the answer to a request that met ``exc``.

    ``field`` is the input field at fault, for the 422s only (the caller prefixes it with where the input
    came from in the request). ``exc`` must be one of :data:`EXECUTION_ERRORS`.
    """
    row = failure_of(exc)
    if row is None:
        raise TypeError(f"{type(exc).__name__} is not an execution error")
    message = getattr(exc, "message", None) or str(exc)
    field = getattr(exc, "field", None) if row.status == 422 else None
    return row.status, row.code, row.message.format(message=message, request_id=request_id), field, row.retry_after


def error_code(exc: BaseException) -> str:
    """The code of an input error: its class's ``code`` (``TriangleBudgetExceeded``), ``invalid_file`` when
    the file itself is at fault (a reader's ``ExchangeError`` on ``field="file"``), else ``invalid_input``."""
    code = getattr(type(exc), "code", None)
    if isinstance(code, str):
        return code
    return "invalid_file" if getattr(exc, "field", None) == "file" else "invalid_input"


def is_input_error(exc: BaseException) -> bool:
    """Whether ``exc`` blames the task's input: every kernel, model, storage and exchange error is a
    ``ValueError`` with a ``field``."""
    return isinstance(exc, ValueError) and hasattr(exc, "field")


def failure_reply(exc: BaseException, memory_limit_mib: int) -> dict[str, Any]:
    """What a worker sends back for the exception its task raised: ``{"kind", "message", "field"[, "code"]}``.

    ``kind`` is ``"invalid"`` (:func:`is_input_error`; with its :func:`error_code`: ``invalid_file`` for an
    uploaded file the readers refuse), ``"memory"`` (the
    address-space limit was hit) or ``"internal"`` (anything else: only the exception's class goes back;
    the worker logs the traceback).
    """
    if isinstance(exc, MemoryError):
        message = f"the task exceeded the worker memory limit of {memory_limit_mib} MiB"
        return {"kind": "memory", "message": message, "field": None}
    if is_input_error(exc):
        message = getattr(exc, "message", None) or str(exc)
        return {"kind": "invalid", "message": message, "field": getattr(exc, "field", None), "code": error_code(exc)}
    return {"kind": "internal", "message": type(exc).__name__, "field": None}


def unknown_task_reply(name: str) -> dict[str, Any]:
    """A worker's reply to a task name it does not know."""
    return {"kind": "invalid", "message": f"unknown task {name!r}", "field": "task"}


def task_error(name: str, reply: Mapping[str, Any]) -> TaskError:
    """The :class:`TaskError` of a worker's reply (:func:`failure_reply`) about task ``name``."""
    kind, message, field = reply.get("kind"), str(reply.get("message", "")), reply.get("field")
    error = _BY_KIND.get(str(kind), TaskFailed)
    if error is TaskInvalid:
        return TaskInvalid(message, field, str(reply.get("code") or "invalid_input"))
    if error is TaskFailed:
        return TaskFailed(f"task {name} failed unexpectedly ({message})")
    return error(message)


def task_failure(exc: BaseException, name: str, memory_limit_mib: int) -> TaskError:
    """The :class:`TaskError` of an exception task ``name`` raised where it ran."""
    return task_error(name, failure_reply(exc, memory_limit_mib))


def job_error(exc: BaseException) -> JobError:
    """What a job records when its task ended with ``exc`` (a :class:`TaskError`, or the executor closing)."""
    if isinstance(exc, PoolClosed):
        return JobError("interrupted", INTERRUPTED)
    if isinstance(exc, TaskError):
        row = failure_of(exc)
        assert row is not None
        return JobError(row.code, exc.message, exc.field)
    return JobError("internal_error", "the job failed unexpectedly")


# -- what the routes need ----------------------------------------------------------------------------
@dataclass(frozen=True)
class PoolStats:
    """Worker processes and tasks of an executor (``/healthz``, ``/metrics``)."""

    size: int
    alive: int
    busy: int
    queued: int
    restarts: dict[str, int]
    completed: int
    failed: int


class TaskExecutor(Protocol):
    """What the routes and the embedded job runner need of whatever runs tasks while a request waits.

    :class:`~service.execution.embedded.WorkerPool` (local worker processes) and
    :class:`~service.execution.celery.client.CeleryExecutor` both implement it.
    """

    @property
    def started(self) -> bool: ...

    def start(self) -> None: ...

    def stop(self, timeout: float = 10.0) -> None: ...

    def submit(
        self,
        name: str,
        kwargs: dict[str, Any] | None = None,
        *,
        time_limit: float | None = None,
        progress: ProgressCallback | None = None,
        priority: int = PRIORITY_SYNC,
        request_id: str | None = None,
        on_start: Callable[[], None] | None = None,
    ) -> Future[Any]:
        """Queue task ``name``; the future holds its result or a :class:`TaskError`.

        Raises :class:`PoolFull`, :class:`PoolClosed` or another :class:`Unavailable` when nothing can run it now.
        """
        ...

    def stats(self) -> PoolStats: ...

    def worker_info(self) -> dict[str, Any]: ...


@runtime_checkable
class JobRunner(Protocol):
    """Submit task functions as jobs, watch their progress, read their results."""

    def start(self) -> None:
        """Begin accepting jobs (called once, from the app's lifespan)."""
        ...

    def stop(self) -> None:
        """Stop; jobs that cannot finish are marked failed (``interrupted``)."""
        ...

    def submit(
        self, kind: str, params: dict[str, Any], request_id: str | None = None, job_id: str | None = None
    ) -> Job:
        """Queue task ``kind`` with ``params``; the job starts ``queued``.

        ``job_id`` (a UUID) is chosen by the caller when the params refer to it (the job's own result
        key); a new one otherwise. Raises :class:`JobLimitReached` or :class:`JobBackendUnavailable`.
        """
        ...

    def get(self, job_id: str) -> Job | None: ...

    def list(self, limit: int = 20, status: JobStatus | None = None) -> list[Job]:
        """The most recent jobs first."""
        ...

    def counts(self) -> dict[str, int]:
        """Number of jobs by status (for ``/metrics``)."""
        ...
