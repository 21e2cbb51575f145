"""A pool of persistent, pre-warmed worker processes for OpenCascade work (the embedded ``TaskExecutor``).

OpenCascade runs only in these processes, never in the server's: a crash (a
C++ segfault on a hostile file), a hang or a runaway allocation costs one
worker, not the service. Each worker is a ``spawn``-context process with an
address-space limit (``RLIMIT_AS``), warmed up once (OpenCascade imported,
numba kernels loaded) and then reused for many tasks.

One supervisor thread per worker takes tasks from a bounded priority queue
(synchronous requests before jobs), sends each to its worker and waits with
the task's time limit. Then:

* the worker answers - the task's future gets the result or a :class:`~service.execution.contract.TaskError`;
* the time limit passes - the worker's process group is killed, the task
  fails with :class:`TaskTimeout` and a fresh worker replaces it;
* the worker dies (the pipe closes) - the task fails with :class:`WorkerCrashed`
  naming the signal, and a fresh worker replaces it.

A full queue makes :meth:`WorkerPool.submit` raise :class:`PoolFull` at once
(the routes answer 503), so a burst cannot pile up unbounded work.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import multiprocessing
import os
import queue
import signal
import threading
import time
import uuid
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import Any

from service.storage import Storage

from ..contract import (
    PRIORITY_SYNC,
    MemoryLimitExceeded,
    PoolClosed,
    PoolFull,
    PoolStats,
    ProgressCallback,
    TaskError,
    TaskFailed,
    TaskTimeout,
    WorkerCrashed,
    task_error,
)
from . import process

log = logging.getLogger("knotwork.workers")

#: Seconds a new worker may take to import and warm up before it counts as failed.
STARTUP_TIMEOUT = 120.0

@dataclass(order=True)
class _Task:
    priority: int
    sequence: int
    id: str = field(compare=False)
    name: str = field(compare=False)
    kwargs: dict[str, Any] = field(compare=False)
    time_limit: float = field(compare=False)
    future: Future[Any] = field(compare=False)
    progress: ProgressCallback | None = field(compare=False, default=None)
    request_id: str | None = field(compare=False, default=None)
    on_start: Callable[[], None] | None = field(compare=False, default=None)


def _signal_name(exitcode: int | None) -> str:
    if exitcode is None:
        return "unknown status"
    if exitcode < 0:
        with contextlib.suppress(ValueError):
            return signal.Signals(-exitcode).name
        return f"signal {-exitcode}"
    return f"exit status {exitcode}"


class _Slot:
    """One worker process and the supervisor thread that feeds it."""

    def __init__(self, pool: WorkerPool, index: int) -> None:
        self.pool = pool
        self.index = index
        self.process: multiprocessing.process.BaseProcess | None = None
        self.conn: Connection | None = None
        self.busy = False
        self.info: dict[str, Any] = {}
        self.failures = 0
        self.thread = threading.Thread(target=self._run, name=f"knotwork-worker-{index}", daemon=True)

    @property
    def alive(self) -> bool:
        return self.process is not None and self.process.is_alive() and bool(self.info)

    # -- process lifecycle -------------------------------------------------
    def _spawn(self) -> bool:
        """Start a worker and wait for its ready message; False if it died or stalled first."""
        ctx = multiprocessing.get_context("spawn")
        parent, child = ctx.Pipe(duplex=True)
        proc = ctx.Process(
            target=process.main, args=(child, self.pool.config), name=f"knotwork-worker-{self.index}", daemon=True
        )
        try:
            proc.start()
        except Exception:
            log.exception("could not start worker %d", self.index)
            parent.close()
            child.close()
            return False
        child.close()
        self.process, self.conn, self.info = proc, parent, {}
        deadline = time.monotonic() + STARTUP_TIMEOUT
        while time.monotonic() < deadline and not self.pool.stopping.is_set():
            try:
                if parent.poll(0.25):
                    message = parent.recv()
                    if message[0] == "ready":
                        self.info = dict(message[1])
                        return True
            except (EOFError, OSError):
                break
            if not proc.is_alive():
                break
        self._kill()
        return False

    def _kill(self) -> None:
        proc, conn = self.process, self.conn
        self.process = self.conn = None
        self.info = {}
        if conn is not None:
            conn.close()
        if proc is None:
            return
        if proc.pid is not None and proc.is_alive():
            # The worker leads its own process group (see process.main): take its children with it.
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
        proc.join(5)

    def _replace(self, reason: str) -> None:
        self.pool._count_restart(reason)
        self._kill()

    def stop(self) -> None:
        conn, proc = self.conn, self.process
        if conn is not None and proc is not None and not self.busy:
            with contextlib.suppress(OSError, ValueError):
                conn.send(None)
            proc.join(3)
        self._kill()

    # -- supervisor loop ---------------------------------------------------
    def _run(self) -> None:
        backoff = 0.5
        while not self.pool.stopping.is_set():
            if self.process is None or not self.process.is_alive():
                if self.process is not None:
                    self._replace("died")
                if not self._spawn():
                    if self.pool.stopping.is_set():
                        break
                    self.failures += 1
                    self.pool._count_restart("startup")
                    log.error("worker %d failed to start (attempt %d)", self.index, self.failures)
                    # Do not let queued work wait forever on a pool that cannot start.
                    self._fail_one(WorkerCrashed("no worker process could start; see the server log"))
                    self.pool.stopping.wait(backoff)
                    backoff = min(backoff * 2, 30.0)
                    continue
                self.failures = 0
                backoff = 0.5
            try:
                task = self.pool.queue.get(timeout=0.25)
            except queue.Empty:
                continue
            if not task.future.set_running_or_notify_cancel():
                continue
            self.busy = True
            try:
                if task.on_start is not None:
                    try:
                        task.on_start()
                    except Exception:
                        log.exception("start callback of task %s failed", task.name)
                self._execute(task)
            finally:
                self.busy = False
        self.stop()

    def _fail_one(self, error: TaskError) -> None:
        try:
            task = self.pool.queue.get_nowait()
        except queue.Empty:
            return
        if task.future.set_running_or_notify_cancel():
            self.pool._finish(task, error=error)

    def _execute(self, task: _Task) -> None:
        conn, proc = self.conn, self.process
        assert conn is not None and proc is not None
        try:
            conn.send((task.id, task.name, task.kwargs, task.request_id))
        except (OSError, ValueError):
            self._replace("crash")
            self.pool._finish(task, error=WorkerCrashed(f"task {task.name} failed: its worker was gone"))
            return
        deadline = time.monotonic() + task.time_limit
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self._replace("timeout")
                self.pool._finish(
                    task,
                    error=TaskTimeout(
                        f"task {task.name} did not finish within its time limit of {task.time_limit:g} s"
                    ),
                )
                return
            try:
                if not conn.poll(min(remaining, 0.5)):
                    if not proc.is_alive():
                        raise EOFError
                    continue
                message = conn.recv()
            except (EOFError, OSError):
                if self.pool.stopping.is_set():
                    self._kill()
                    self.pool._finish(task, error=PoolClosed("the server shut down while the task ran"))
                    return
                proc.join(1)
                how = _signal_name(proc.exitcode)
                self._replace("crash")
                self.pool._finish(
                    task,
                    error=WorkerCrashed(
                        f"the worker process running task {task.name} died ({how}); the input may be malformed"
                    ),
                )
                return
            kind = message[0]
            if kind == "progress":
                if task.progress is not None:
                    try:
                        task.progress(message[2], message[3], message[4])
                    except Exception:
                        log.exception("progress callback of task %s failed", task.name)
                continue
            if kind == "result":
                self.pool._finish(task, result=message[2])
                return
            if kind == "error":
                error = task_error(task.name, message[2])
                if isinstance(error, MemoryLimitExceeded):
                    self._replace("memory")
                self.pool._finish(task, error=error)
                return


class WorkerPool:
    """``size`` worker processes sharing one bounded queue.

    Parameters
    ----------
    size : int
        Worker processes.
    storage : Storage
        Handed to every task function (must pickle).
    time_limit : float
        Default per-task limit in seconds (``submit`` can override it).
    memory_limit_mib : int
        ``RLIMIT_AS`` of each worker; 0 for none.
    queue_size : int
        Waiting tasks beyond which ``submit`` raises :class:`PoolFull`.
    test_tasks : bool
        Let workers run the tasks that crash or hang on purpose (tests only).
    warm : bool
        Import OpenCascade and load the kernels before taking work.
    """

    def __init__(
        self,
        size: int,
        storage: Storage,
        *,
        time_limit: float = 60.0,
        memory_limit_mib: int = 0,
        queue_size: int = 32,
        test_tasks: bool = False,
        warm: bool = True,
        log_level: str = "INFO",
    ) -> None:
        if size < 1:
            raise ValueError("a worker pool needs at least one worker")
        self.size = size
        self.time_limit = time_limit
        self.config = process.WorkerConfig(storage, memory_limit_mib, test_tasks, warm, log_level)
        self.queue: queue.PriorityQueue[_Task] = queue.PriorityQueue(maxsize=queue_size)
        self.stopping = threading.Event()
        self._sequence = itertools.count()
        self._lock = threading.Lock()
        self._restarts: dict[str, int] = {}
        self._completed = 0
        self._failed = 0
        self._slots = [_Slot(self, i) for i in range(size)]
        self._started = False

    # -- lifecycle ---------------------------------------------------------
    def start(self) -> None:
        """Start the workers (in the background: :meth:`wait_ready` blocks until they are up)."""
        if self._started:
            return
        self._started = True
        for slot in self._slots:
            slot.thread.start()

    @property
    def started(self) -> bool:
        """Whether :meth:`start` ran (lazily on the first task when the server does not prestart workers)."""
        return self._started

    def wait_ready(self, timeout: float = STARTUP_TIMEOUT, count: int | None = None) -> bool:
        """Block until ``count`` (default all) workers are ready; False on timeout."""
        want = self.size if count is None else count
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if sum(slot.alive for slot in self._slots) >= want:
                return True
            time.sleep(0.05)
        return False

    def stop(self, timeout: float = 10.0) -> None:
        """Stop taking tasks, fail the queued ones with :class:`PoolClosed`, end the workers."""
        self.stopping.set()
        while True:
            try:
                task = self.queue.get_nowait()
            except queue.Empty:
                break
            if task.future.set_running_or_notify_cancel():
                task.future.set_exception(PoolClosed("the server is shutting down"))
        deadline = time.monotonic() + timeout
        for slot in self._slots:
            if slot.thread.is_alive():
                slot.thread.join(max(deadline - time.monotonic(), 0.1))
            slot.stop()

    # -- work --------------------------------------------------------------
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
        """Queue ``tasks.<name>(storage, progress, **kwargs)``; the future holds its result or a :class:`TaskError`.

        ``progress(fraction, stage, phase)`` and ``on_start()`` are called from the
        pool's supervisor thread (keep them short).

        Raises :class:`PoolFull` when the queue is full, :class:`PoolClosed` after :meth:`stop`.
        """
        if self.stopping.is_set():
            raise PoolClosed("the worker pool is stopped")
        if not self._started:
            with self._lock:
                self.start()
        future: Future[Any] = Future()
        task = _Task(
            priority,
            next(self._sequence),
            uuid.uuid4().hex,
            name,
            dict(kwargs or {}),
            self.time_limit if time_limit is None else float(time_limit),
            future,
            progress,
            request_id,
            on_start,
        )
        try:
            self.queue.put_nowait(task)
        except queue.Full:
            raise PoolFull(f"{self.queue.maxsize} tasks are already waiting for a worker") from None
        return future

    def run(self, name: str, kwargs: dict[str, Any] | None = None, **options: Any) -> Any:
        """:meth:`submit` and wait for the result (raises the task's error)."""
        return self.submit(name, kwargs, **options).result()

    def _finish(self, task: _Task, result: Any = None, error: BaseException | None = None) -> None:
        with self._lock:
            if error is None:
                self._completed += 1
            else:
                self._failed += 1
        if error is None:
            task.future.set_result(result)
        else:
            if isinstance(error, (WorkerCrashed, TaskTimeout, MemoryLimitExceeded, TaskFailed)):
                log.warning(
                    "task %s failed: %s", task.name, error, extra={"request_id": task.request_id, "task": task.name}
                )
            task.future.set_exception(error)

    def _count_restart(self, reason: str) -> None:
        with self._lock:
            self._restarts[reason] = self._restarts.get(reason, 0) + 1

    # -- introspection -----------------------------------------------------
    def stats(self) -> PoolStats:
        with self._lock:
            restarts = dict(self._restarts)
            completed, failed = self._completed, self._failed
        return PoolStats(
            size=self.size,
            alive=sum(slot.alive for slot in self._slots),
            busy=sum(slot.busy for slot in self._slots),
            queued=self.queue.qsize(),
            restarts=restarts,
            completed=completed,
            failed=failed,
        )

    def worker_info(self) -> dict[str, Any]:
        """What the first ready worker reported at start-up (pid, OpenCascade version), or ``{}``."""
        for slot in self._slots:
            if slot.info:
                return dict(slot.info)
        return {}

    def worker_pids(self) -> list[int]:
        return [slot.process.pid for slot in self._slots if slot.process is not None and slot.process.pid]
