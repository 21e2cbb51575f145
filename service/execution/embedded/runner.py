"""The embedded job runner: a SQLite job table under the data dir, tasks on the local worker pool.

No external server: ``knotwork serve`` on a fresh machine runs jobs with
this. Each job is a row (status, progress, stage, times, params, result,
error) updated from the pool's supervisor threads as the task starts,
reports progress and ends, so ``GET /v1/jobs/{id}`` shows progress while it
runs. Rows survive restarts; a job that was queued or running in a process
that is gone is marked failed (``interrupted``) when the next one starts.

The runner keeps its own queue: it hands the pool at most one job per
worker at a time (the pool's bounded queue stays free for the synchronous
routes, which jump ahead of jobs) and keeps the rest waiting, in order, up
to ``max_queued``; a burst of uploads beyond that gets 429.
"""

from __future__ import annotations

import contextlib
import functools
import json
import logging
import os
import socket
import sqlite3
import threading
import uuid
from collections import deque
from collections.abc import Iterator
from concurrent.futures import Future
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from ..contract import (
    INTERRUPTED,
    PHASE_STARTED,
    PRIORITY_JOB,
    Job,
    JobBackendUnavailable,
    JobError,
    JobLimitReached,
    JobStatus,
    PoolClosed,
    PoolFull,
    TaskError,
    TaskExecutor,
    job_error,
)

log = logging.getLogger("knotwork.jobs")

#: Seconds before a job the pool could not take (its queue full of synchronous work) is offered again.
RETRY_DISPATCH = 0.5

NOT_STARTED = "the server stopped before the job started; submit it again"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    status TEXT NOT NULL,
    progress REAL NOT NULL DEFAULT 0,
    stage TEXT NOT NULL DEFAULT '',
    phase TEXT NOT NULL DEFAULT 'queued',
    created_at TEXT NOT NULL,
    started_at TEXT,
    finished_at TEXT,
    params TEXT NOT NULL,
    result TEXT,
    error TEXT,
    owner TEXT NOT NULL,
    request_id TEXT
);
CREATE INDEX IF NOT EXISTS jobs_by_created ON jobs (created_at);
CREATE INDEX IF NOT EXISTS jobs_by_status ON jobs (status);
"""

def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="microseconds")


def _owner() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _owner_alive(owner: str) -> bool:
    host, _, pid = owner.rpartition(":")
    if host != socket.gethostname():
        return True  # another machine's job: not ours to judge
    try:
        os.kill(int(pid), 0)
    except (ValueError, ProcessLookupError):
        return False
    except PermissionError:
        return True
    return True


class EmbeddedJobRunner:
    """The embedded ``JobRunner``: SQLite and a task executor (:class:`~service.execution.embedded.WorkerPool`).

    Parameters
    ----------
    database : Path
        The SQLite file (created if missing).
    pool : TaskExecutor
        Runs the tasks.
    time_limit : float
        Seconds each job may run.
    max_queued : int
        Jobs waiting for a worker (queued, not handed to the pool yet); :meth:`submit` raises
        :class:`JobLimitReached` beyond.
    max_running : int, optional
        Jobs handed to the pool at once (default: the pool's size, one per worker).
    kinds : set of str, optional
        Task names that may be submitted as jobs (default: any the workers know).
    """

    def __init__(
        self,
        database: Path,
        pool: TaskExecutor,
        *,
        time_limit: float,
        max_queued: int,
        max_running: int | None = None,
        kinds: set[str] | None = None,
    ) -> None:
        self.database = Path(database)
        self.pool = pool
        self.time_limit = time_limit
        self.max_queued = max_queued
        self.max_running = max(1, max_running if max_running is not None else int(getattr(pool, "size", 1) or 1))
        self.kinds = kinds
        self.owner = _owner()
        self._lock = threading.Lock()  # the database connection
        self._state = threading.Lock()  # the queue below and the jobs in the pool
        self._waiting: deque[tuple[str, str, dict[str, Any], str | None]] = deque()
        self._futures: dict[str, Future[Any] | None] = {}  # in the pool (None: being handed over)
        self._retry: threading.Timer | None = None
        self._stopped = False
        self._conn: sqlite3.Connection | None = None

    # -- database ------------------------------------------------------------
    @contextlib.contextmanager
    def _db(self, code: str | None = None) -> Iterator[sqlite3.Connection]:
        with self._lock:
            if self._conn is None:
                raise JobBackendUnavailable("the job runner is not started", code=code)
            with self._conn:
                yield self._conn

    def start(self) -> None:
        self.database.parent.mkdir(parents=True, exist_ok=True)
        conn = sqlite3.connect(self.database, check_same_thread=False, timeout=30, isolation_level=None)
        conn.row_factory = sqlite3.Row
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA synchronous=NORMAL")
        conn.executescript(_SCHEMA)
        columns = {row["name"] for row in conn.execute("PRAGMA table_info(jobs)")}
        if "phase" not in columns:  # a database from before jobs had phases
            conn.execute("ALTER TABLE jobs ADD COLUMN phase TEXT NOT NULL DEFAULT 'queued'")
        conn.isolation_level = "DEFERRED"
        self._conn = conn
        with self._state:
            self._stopped = False
        self._recover()

    def _recover(self) -> None:
        with self._db() as db:
            rows = db.execute("SELECT id, owner FROM jobs WHERE status IN ('queued', 'running')").fetchall()
            stale = [row["id"] for row in rows if row["owner"] != self.owner and not _owner_alive(row["owner"])]
            error = JobError("interrupted", INTERRUPTED)
            for job_id in stale:
                db.execute(
                    "UPDATE jobs SET status='failed', error=?, finished_at=? WHERE id=?",
                    (json.dumps(error.to_dict()), _now(), job_id),
                )
        if stale:
            log.warning("marked %d interrupted job(s) failed", len(stale))

    def stop(self) -> None:
        with self._state:
            self._stopped = True
            pending = [(job_id, f) for job_id, f in self._futures.items() if f is not None]
            waiting = [item[0] for item in self._waiting]
            self._waiting.clear()
            if self._retry is not None:
                self._retry.cancel()
        not_started = JobError("interrupted", NOT_STARTED)
        for job_id in waiting:
            self._fail(job_id, not_started)
        for job_id, future in pending:
            if future.cancel():
                self._fail(job_id, not_started)
        with self._lock:
            if self._conn is not None:
                self._conn.close()
                self._conn = None

    # -- jobs ------------------------------------------------------------------
    def submit(
        self, kind: str, params: dict[str, Any], request_id: str | None = None, job_id: str | None = None
    ) -> Job:
        if self.kinds is not None and kind not in self.kinds:
            raise ValueError(f"unknown job kind {kind!r}")
        job_id = job_id or str(uuid.uuid4())
        with self._state:
            # A job that cannot be queued answers 503 queue_full, as it always has.
            if self._stopped:
                raise JobBackendUnavailable("the server is shutting down", code="queue_full")
            if len(self._waiting) >= self.max_queued:
                raise JobLimitReached(
                    f"{self.max_queued} jobs are already waiting for a worker; retry after the Retry-After delay"
                )
            created = _now()
            with self._db(code="queue_full") as db:
                db.execute(
                    "INSERT INTO jobs (id, kind, status, progress, stage, created_at, params, owner, request_id) "
                    "VALUES (?, ?, 'queued', 0, 'queued', ?, ?, ?, ?)",
                    (job_id, kind, created, json.dumps(params), self.owner, request_id),
                )
            self._waiting.append((job_id, kind, params, request_id))
        self._dispatch()
        job = self.get(job_id)
        assert job is not None
        return job

    def _dispatch(self) -> None:
        """Hand waiting jobs to the pool, oldest first, while fewer than ``max_running`` are there."""
        while True:
            with self._state:
                if self._stopped or not self._waiting or len(self._futures) >= self.max_running:
                    return
                job_id, kind, params, request_id = self._waiting.popleft()
                self._futures[job_id] = None
            try:
                future = self.pool.submit(
                    kind,
                    params,
                    time_limit=self.time_limit,
                    priority=PRIORITY_JOB,
                    request_id=request_id,
                    progress=functools.partial(self._progress, job_id),
                    on_start=functools.partial(self._started, job_id),
                )
            except PoolFull:
                # The pool's queue is full of synchronous work: the job waits its turn again, first in line.
                with self._state:
                    del self._futures[job_id]
                    self._waiting.appendleft((job_id, kind, params, request_id))
                    if self._retry is None and not self._stopped:
                        self._retry = threading.Timer(RETRY_DISPATCH, self._retry_dispatch)
                        self._retry.daemon = True
                        self._retry.start()
                return
            except PoolClosed:
                with self._state:
                    del self._futures[job_id]
                self._fail(job_id, JobError("interrupted", NOT_STARTED))
                continue
            with self._state:
                self._futures[job_id] = future
            future.add_done_callback(functools.partial(self._done, job_id))

    def _retry_dispatch(self) -> None:
        with self._state:
            self._retry = None
        self._dispatch()

    def _started(self, job_id: str) -> None:
        with self._db() as db:
            db.execute(
                "UPDATE jobs SET status='running', stage='running', phase=?, started_at=? "
                "WHERE id=? AND status='queued'",
                (PHASE_STARTED, _now(), job_id),
            )

    def _progress(self, job_id: str, fraction: float, stage: str, phase: str = "") -> None:
        # The phase moves with the progress: a report behind the job's progress changes only the stage.
        with self._db() as db:
            db.execute(
                "UPDATE jobs SET phase=CASE WHEN ?1 >= progress AND ?3 != '' THEN ?3 ELSE phase END, "
                "progress=MAX(progress, ?1), stage=?2 WHERE id=?4 AND status='running'",
                (float(fraction), str(stage)[:200], str(phase)[:40], job_id),
            )

    def _fail(self, job_id: str, error: JobError) -> None:
        with contextlib.suppress(JobBackendUnavailable), self._db() as db:
            db.execute(
                "UPDATE jobs SET status='failed', error=?, finished_at=? WHERE id=?",
                (json.dumps(error.to_dict()), _now(), job_id),
            )

    def _done(self, job_id: str, future: Future[Any]) -> None:
        with self._state:
            self._futures.pop(job_id, None)
        try:
            self._record(job_id, future)
        finally:
            self._dispatch()

    def _record(self, job_id: str, future: Future[Any]) -> None:
        if future.cancelled():
            return
        error = future.exception()
        if error is None:
            try:
                result = json.dumps(future.result())
            except (TypeError, ValueError):
                log.exception("job %s returned a result that is not JSON", job_id)
                self._fail(job_id, JobError("internal_error", "the job's result could not be stored"))
                return
            with contextlib.suppress(JobBackendUnavailable), self._db() as db:
                db.execute(
                    "UPDATE jobs SET status='succeeded', progress=1, stage='done', result=?, finished_at=?, "
                    "started_at=COALESCE(started_at, ?) WHERE id=?",
                    (result, _now(), _now(), job_id),
                )
            return
        if not isinstance(error, (TaskError, PoolClosed)):
            log.error("job %s failed: %r", job_id, error)
        self._fail(job_id, job_error(error))

    # -- reading ------------------------------------------------------------------
    @staticmethod
    def _job(row: sqlite3.Row) -> Job:
        error = json.loads(row["error"]) if row["error"] else None
        return Job(
            id=row["id"],
            kind=row["kind"],
            status=JobStatus(row["status"]),
            progress=float(row["progress"]),
            stage=row["stage"],
            phase=row["phase"],
            created_at=row["created_at"],
            started_at=row["started_at"],
            finished_at=row["finished_at"],
            params=json.loads(row["params"]),
            result=json.loads(row["result"]) if row["result"] else None,
            error=None if error is None else JobError(error["code"], error["message"], error.get("field")),
        )

    def get(self, job_id: str) -> Job | None:
        with self._db() as db:
            row = db.execute("SELECT * FROM jobs WHERE id=?", (job_id,)).fetchone()
        return None if row is None else self._job(row)

    def list(self, limit: int = 20, status: JobStatus | None = None) -> list[Job]:
        with self._db() as db:
            if status is None:
                rows = db.execute("SELECT * FROM jobs ORDER BY created_at DESC LIMIT ?", (limit,)).fetchall()
            else:
                rows = db.execute(
                    "SELECT * FROM jobs WHERE status=? ORDER BY created_at DESC LIMIT ?", (str(status), limit)
                ).fetchall()
        return [self._job(row) for row in rows]

    def counts(self) -> dict[str, int]:
        with self._db() as db:
            rows = db.execute("SELECT status, COUNT(*) AS n FROM jobs GROUP BY status").fetchall()
        counts = {str(s): 0 for s in JobStatus}
        counts.update({row["status"]: int(row["n"]) for row in rows})
        return counts
