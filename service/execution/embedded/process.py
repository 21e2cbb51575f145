"""The body of one worker process: its memory limit, warm-up, then a loop of tasks.

The parent (:mod:`service.execution.embedded.pool`) starts this with the
``spawn`` context, so the worker shares nothing with the server but the pipe.
Messages from the parent are ``(task_id, name, kwargs, request_id)`` or
``None`` (exit); messages back are

* ``("ready", info)`` once, after warm-up (``info``: pid, OpenCascade version);
* ``("progress", task_id, fraction, stage, phase)`` any number of times while a task runs;
* ``("result", task_id, value)`` or ``("error", task_id, reply)``.

``reply`` is :func:`service.execution.contract.failure_reply`'s: ``kind``
``"invalid"`` (the input is wrong: a ``ValueError`` with a ``field``, such as
``ExchangeError`` or ``GeometryError``, with its ``code``), ``"memory"`` (the
address-space limit was hit) or ``"internal"`` (anything else; the traceback
is logged here with the request id, only the exception's class goes back).
"""

from __future__ import annotations

import functools
import logging
import os
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

from service.storage import Storage

from ..contract import ThrottledProgress, failure_reply, limit_memory, unknown_task_reply


@dataclass(frozen=True)
class WorkerConfig:
    """What a worker needs to know; must pickle (the spawn context sends it)."""

    storage: Storage
    memory_limit_mib: int = 0
    test_tasks: bool = False
    warm: bool = True
    log_level: str = "INFO"


def _send_progress(conn: Connection, task_id: str, fraction: float, stage: str, phase: str) -> None:
    conn.send(("progress", task_id, fraction, stage, phase))


def main(conn: Connection, config: WorkerConfig) -> None:
    """Entry point of a worker process (runs until the parent sends ``None`` or closes the pipe)."""
    # Own process group: a timeout kills the worker and whatever it forked (OpenCascade sandboxes).
    os.setpgrp()
    limit_memory(config.memory_limit_mib)
    from service import tasks
    from service.logging import configure_logging, request_id_var
    from service.tasks import runtime

    configure_logging(config.log_level)
    log = logging.getLogger("knotwork.worker")
    registry = tasks.registry(test_tasks=config.test_tasks)
    info: dict[str, Any] = {"pid": os.getpid()}
    if config.warm:
        info.update(runtime.warm_up())
    conn.send(("ready", info))
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        if message is None:
            return
        task_id, name, kwargs, request_id = message
        token = request_id_var.set(request_id)
        try:
            function = registry.get(name)
            if function is None:
                conn.send(("error", task_id, unknown_task_reply(name)))
                continue
            progress = ThrottledProgress(functools.partial(_send_progress, conn, task_id))
            result = function(config.storage, progress, **kwargs)
            conn.send(("result", task_id, result))
        except Exception as exc:  # the task's own failure: reported as the failure table says
            reply = failure_reply(exc, config.memory_limit_mib)
            if reply["kind"] == "memory":
                log.warning("task %s ran out of memory", name, extra={"task": name})
            elif reply["kind"] == "internal":
                log.exception("task %s failed", name, extra={"task": name})
            conn.send(("error", task_id, reply))
        finally:
            request_id_var.reset(token)
