"""Worker processes for OpenCascade work (see :mod:`service.workers.pool`)."""

from __future__ import annotations

from .pool import (
    PRIORITY_JOB,
    PRIORITY_SYNC,
    MemoryLimitExceeded,
    PoolClosed,
    PoolFull,
    PoolStats,
    TaskError,
    TaskExecutor,
    TaskFailed,
    TaskInvalid,
    TaskTimeout,
    WorkerCrashed,
    WorkerPool,
)

__all__ = [
    "PRIORITY_JOB",
    "PRIORITY_SYNC",
    "MemoryLimitExceeded",
    "PoolClosed",
    "PoolFull",
    "PoolStats",
    "TaskError",
    "TaskExecutor",
    "TaskFailed",
    "TaskInvalid",
    "TaskTimeout",
    "WorkerCrashed",
    "WorkerPool",
]
