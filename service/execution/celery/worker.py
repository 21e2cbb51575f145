"""The worker side of the scale-out backend: the two Celery tasks, their context, the worker's hooks.

:func:`make_worker_app` is :func:`~service.execution.celery.app.make_celery`
with the two tasks registered: :data:`~service.execution.celery.app.JOB_TASK`
(:func:`run_job`: one delivery of a conversion job, recorded in Redis by
:class:`~service.execution.celery.store.RedisJobStore`) and
:data:`~service.execution.celery.app.RUN_TASK` (:func:`run_sync`: a synchronous
route's task, answered as a reply of :mod:`service.execution.contract`).
``knotwork worker`` calls :func:`preload` before the pool forks and
:func:`install_worker_hooks` for the pool processes' start-up, logging and
the node's heartbeat. See :mod:`service.execution.celery.app` for the queues,
limits and delivery guarantees.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable, Mapping
from datetime import UTC, datetime
from typing import Any

from billiard.exceptions import SoftTimeLimitExceeded, TimeLimitExceeded
from celery import Celery, Task, signals

from service import tasks
from service.logging import configure_logging, request_id_var
from service.settings import Settings
from service.storage import digest, storage_from_url
from service.tasks import runtime

from ..contract import (
    JobError,
    ThrottledProgress,
    failure_reply,
    job_error,
    limit_memory,
    task_failure,
    unknown_task_reply,
)
from .app import JOB_TASK, RUN_TASK, make_celery
from .store import HEARTBEAT_INTERVAL, REDIS_DOWN, RedisJobStore, plain

log = logging.getLogger("knotwork.celery")

#: Seconds a lock on a result key outlives its job's hard time limit (a dead holder's lock still goes).
LOCK_MARGIN = 30.0

#: Seconds between two looks at a result-key lock held by an identical job.
LOCK_POLL = 0.25


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="microseconds")


class WorkerContext:
    """What the tasks of one worker process need: settings, storage, job store, task registry (made lazily)."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.storage = storage_from_url(settings.storage_url, settings.storage_dir)
        self.registry: dict[str, Callable[..., dict[str, Any]]] = tasks.registry(settings.test_tasks, celery=True)
        self.idempotent = frozenset(tasks.TASKS)
        self._store: RedisJobStore | None = None
        self._pid = -1

    @property
    def store(self) -> RedisJobStore:
        if self._store is None or self._pid != os.getpid():
            assert self.settings.broker_url
            self._store = RedisJobStore(self.settings.broker_url)
            self._pid = os.getpid()
        return self._store


def _context(task: Task) -> WorkerContext:
    return _context_of(task.app)


def _job_progress(store: RedisJobStore, job_id: str) -> ThrottledProgress:
    """``progress(fraction, stage, phase)`` of a job: throttled writes to its record (a Redis hiccup is not fatal).

    The record (``job:<id>`` in Redis, what ``GET /v1/jobs/{id}`` reads) is the job's state; Celery's own task
    state is not used for jobs, so the record carries the phase beside the fraction and the stage.
    """

    def record(fraction: float, stage: str, phase: str) -> None:
        try:
            store.progress(job_id, fraction, stage, phase)
        except REDIS_DOWN as exc:
            log.warning("could not record the progress of job %s: %s", job_id, exc)

    return ThrottledProgress(record)


def work_key(kind: str, params: Mapping[str, Any]) -> str:
    """The content hash of a job's inputs: upload digest, source, target, normalized options, name.

    The job's own parameters (its result key, :data:`service.tasks.JOB_OWNED_PARAMS`) are left out:
    identical conversions share the lock whoever asked for them.
    """
    shared = {name: value for name, value in params.items() if name not in tasks.JOB_OWNED_PARAMS}
    return digest({"kind": kind, "params": shared})


def _failure(exc: BaseException, name: str, hard: float | None, soft: float | None, memory_mib: int) -> JobError:
    """The :class:`JobError` of an exception raised by a task function (the failure table's, as in the embedded pool).

    Celery's soft time limit is this backend's own: the task was interrupted, the job timed out.
    """
    if isinstance(exc, SoftTimeLimitExceeded):
        return JobError("timeout", f"the job ran past its soft time limit of {soft or hard or 0:g} s and was stopped")
    return job_error(task_failure(exc, name, memory_mib))


class JobTask(Task):
    """Base of :data:`JOB_TASK`: records failures that happen outside ``run`` (the hard time limit)."""

    def on_failure(self, exc: Exception, task_id: str, args: Any, kwargs: Any, einfo: Any) -> None:
        context = _context(self)
        job_id = (kwargs or {}).get("job_id", task_id)
        if isinstance(exc, TimeLimitExceeded):
            limit = float(exc.args[0]) if exc.args and isinstance(exc.args[0], int | float) else 0.0
            error = JobError(
                "timeout",
                f"the job did not finish within its time limit of {limit:g} s; "
                "its worker process was killed and replaced",
            )
            counter = "timeouts"
        else:
            error = JobError("internal_error", f"the job failed unexpectedly ({type(exc).__name__})")
            counter = "failed"
        try:
            context.store.fail(job_id, error, _now(), counter)
            kind, params = (kwargs or {}).get("kind"), (kwargs or {}).get("params")
            if kind in context.idempotent and isinstance(params, dict):
                context.store.release(work_key(kind, params), job_id)
        except Exception:
            log.exception("could not record the failure of job %s", job_id)


def run_job(
    self: Task, job_id: str, kind: str, params: dict[str, Any], request_id: str | None = None
) -> None:
    """Run one delivery of a job: record its start, hold its result key, run the task function, record the end."""
    context = _context(self)
    store = context.store
    settings = context.settings
    attempt = store.start(job_id, str(self.request.hostname or ""), os.getpid(), _now())
    if attempt == 0:
        log.info("job %s has already ended or expired; its message is dropped", job_id)
        return None
    if attempt > settings.job_max_deliveries:
        died = attempt - 1
        if kind in context.idempotent:
            store.release(work_key(kind, params), job_id)  # held by the delivery that died last
        store.fail(
            job_id,
            JobError(
                "worker_crashed",
                f"the worker process running this job died {died} time{'s' if died > 1 else ''}; "
                "the input may be malformed",
            ),
            _now(),
        )
        return None
    function = context.registry.get(kind)
    if function is None:
        store.fail(job_id, JobError("invalid_input", f"unknown job kind {kind!r}", "kind"), _now())
        return None
    hard, soft = (tuple(self.request.timelimit or ()) + (None, None))[:2]
    key = work_key(kind, params) if kind in context.idempotent else None
    progress = _job_progress(store, job_id)
    token = request_id_var.set(request_id)
    try:
        if key is not None:
            _hold(store, key, job_id, float(hard or settings.job_time_limit) + LOCK_MARGIN, progress)
        result = function(context.storage, progress, **params)
        store.succeed(job_id, plain(result), _now())
    except Exception as exc:  # every failure of the task function becomes the job's error
        error = _failure(exc, kind, hard, soft, settings.worker_memory_limit_mib)
        if error.code == "internal_error":
            log.exception("job %s (%s) failed", job_id, kind, extra={"task": kind})
        store.fail(job_id, error, _now(), "timeouts" if error.code == "timeout" else "failed")
    finally:
        request_id_var.reset(token)
        if key is not None:
            store.release(key, job_id)
    return None


def _hold(store: RedisJobStore, key: str, job_id: str, ttl: float, progress: Callable[..., None]) -> None:
    """Wait until this job holds the lock on its result key (an identical job may be computing it)."""
    while not store.acquire(key, job_id, ttl):
        progress(0.0, "waiting for an identical job")
        time.sleep(LOCK_POLL)


def run_sync(
    self: Task, name: str, kwargs: dict[str, Any], request_id: str | None = None
) -> dict[str, Any]:
    """A synchronous route's task: ``{"ok": true, "result": ...}``, or ``{"ok": false, **reply}``.

    ``reply`` is the embedded worker's (:func:`service.execution.contract.failure_reply`: ``kind``
    ``invalid``, ``memory`` or ``internal``), or ``kind`` ``timeout`` when Celery's soft limit interrupted it.
    """
    context = _context(self)
    function = context.registry.get(name)
    if function is None:
        return {"ok": False, **unknown_task_reply(name)}
    hard = (tuple(self.request.timelimit or ()) + (None,))[0]
    token = request_id_var.set(request_id)
    try:
        return {"ok": True, "result": plain(function(context.storage, _no_progress, **kwargs))}
    except SoftTimeLimitExceeded:
        return {
            "ok": False,
            "kind": "timeout",
            "message": f"task {name} did not finish within its time limit of {float(hard or 0):g} s",
            "field": None,
        }
    except Exception as exc:  # the task's own failure: reported as the failure table says
        reply = failure_reply(exc, context.settings.worker_memory_limit_mib)
        if reply["kind"] == "internal":
            log.exception("task %s failed", name, extra={"task": name})
        return {"ok": False, **reply}
    finally:
        request_id_var.reset(token)


def _no_progress(fraction: float, stage: str = "", phase: str = "") -> None:
    """The ``progress(fraction, stage, phase)`` of a synchronous task: nobody watches it."""
    return None


def make_worker_app(settings: Settings) -> Celery:
    """:func:`make_celery` with the two tasks registered and a :class:`WorkerContext` for them."""
    app = make_celery(settings)
    app.knotwork_context = WorkerContext(settings)  # type: ignore[attr-defined]
    app.task(
        bind=True,
        base=JobTask,
        name=JOB_TASK,
        acks_late=True,
        reject_on_worker_lost=True,
        acks_on_failure=True,
        acks_on_timeout=True,
        ignore_result=True,
        typing=False,
    )(run_job)
    app.task(
        bind=True,
        name=RUN_TASK,
        acks_late=False,  # at most once: see service.execution.celery.app
        ignore_result=False,
        track_started=True,
        typing=False,
    )(run_sync)
    return app


# -- worker process hooks -----------------------------------------------------------
class _Heartbeat:
    """The worker node's heartbeat in Redis (what ``/healthz`` and ``/metrics`` of the API nodes report)."""

    def __init__(self, context: WorkerContext, info: dict[str, Any]) -> None:
        self.context = context
        self.info = info
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, name="knotwork-heartbeat", daemon=True)

    def _run(self) -> None:
        from celery.worker import state

        node = str(self.info["node"])
        while not self.stop.is_set():
            try:
                self.context.store.heartbeat(node, {**self.info, "busy": len(state.active_requests)})
            except REDIS_DOWN as exc:
                log.warning("heartbeat failed: %s", exc)
            self.stop.wait(HEARTBEAT_INTERVAL)
        try:
            self.context.store.forget_worker(node)
        except REDIS_DOWN:
            pass


def preload() -> dict[str, Any]:
    """Import OpenCascade and the exchange layer in the worker's main process, before the pool forks.

    Imports only: no kernel runs here (see ``child_init`` in :func:`install_worker_hooks`). Every pool
    process then starts with the libraries mapped and only loads the numba kernels itself.
    """
    return runtime.warm_up(opencascade=True, kernels=False)


def install_worker_hooks(app: Celery, settings: Settings, warm_info: Mapping[str, Any]) -> None:
    """Connect the worker-process signals (only ``knotwork worker`` calls this: signals are process-global)."""
    context = _context_of(app)
    heartbeat: list[_Heartbeat] = []

    def setup_logging(**_: Any) -> None:
        configure_logging(settings.log_level)
        handlers = logging.getLogger("knotwork").handlers
        celery_log = logging.getLogger("celery")
        celery_log.handlers[:] = list(handlers)
        celery_log.setLevel(settings.log_level)
        celery_log.propagate = False

    def child_init(**_: Any) -> None:
        limit_memory(settings.worker_memory_limit_mib)
        # The numba kernels run here, after the fork: with the OpenMP threading layer a process forked
        # from one that ran a parallel region is killed by libgomp when it runs one itself (measured:
        # SIGTERM on the first mesh export), so the main process only imports.
        runtime.warm_up()

    def ready(sender: Any = None, **_: Any) -> None:
        concurrency = getattr(getattr(sender, "controller", None), "concurrency", None)
        info = {
            "node": str(getattr(sender, "hostname", "") or "unknown"),
            "pid": os.getpid(),
            "concurrency": int(concurrency or settings.workers),
            **dict(warm_info),
        }
        beat = _Heartbeat(context, info)
        heartbeat.append(beat)
        beat.thread.start()
        log.info("worker %s ready with %s processes", info["node"], info["concurrency"])

    def shutdown(**_: Any) -> None:
        for beat in heartbeat:
            beat.stop.set()
            beat.thread.join(5)

    signals.setup_logging.connect(setup_logging, weak=False)
    signals.worker_process_init.connect(child_init, weak=False)
    signals.worker_ready.connect(ready, weak=False)
    signals.worker_shutdown.connect(shutdown, weak=False)


def _context_of(app: Celery) -> WorkerContext:
    context: WorkerContext = app.knotwork_context  # type: ignore[attr-defined]
    return context
