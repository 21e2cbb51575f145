"""The kernel's independent work (a body's edges, its faces) spread over this machine's cores by forking.

:func:`forked_map` has the contract of the builtin ``map`` returning a list (the
:data:`geometry.tessellate_brep.Mapper` the kernel's B-rep mesher takes): the items are split into
interleaved shares (item ``i`` to share ``i mod n``; the faces of a part vary in cost, and their order
mixes cheap and dear ones), share 0 runs in the calling process and every other share in a child forked
from it, which sends its results back pickled through a pipe. The children inherit the items (nothing
is pickled on the way in), the caller's address-space limit and its numba lock (taken in the child, so
their numba kernels run serially: one process per core).

It behaves like :func:`service.occ.sandbox.isolated`: a child that raises has its exception re-raised
here (the same ``ValueError`` subclass and message, for the lowest failing item, as the serial map
would raise), a child that crashes or is killed becomes a :class:`service.occ.sandbox.SandboxError`,
every child is reaped before the call returns or raises (no zombies), every pipe is closed, children
leave through ``os._exit`` and die with the process that forked them (``PR_SET_PDEATHSIG``), so a
sandbox killed at its time limit takes its children along.

Forking is safe here because the children run only the kernel's Python and numba code, never
OpenCascade: a child forked after OpenCascade's thread pool started inherits the pool without its
threads (see :func:`service.occ.meshing.mesh_shape`), which matters only to parallel OpenCascade work.
The exporter maps through it inside a sandbox child (:func:`kernel_mapper`), where the caller already
runs on one core.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import select
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any

from geometry.tessellate_brep import Mapper

from .sandbox import SandboxError, die_with_parent, in_sandbox, rebuild_error, usable_cores

#: Below this many items the map runs serially. Forking the sandbox child of the 1,206-face plate (540 MB
#: resident) and collecting one child's results took 50 ms (median of 5, on a loaded 2-core machine); an edge
#: of that part takes about 1.3 ms to discretize and a face 7 ms to mesh, so two processes win on 64 edges
#: about even and on 64 faces by 0.15 s.
MIN_FORKED_ITEMS = 64

def kernel_mapper() -> Mapper | None:
    """The mapper of the kernel's B-rep mesher in this process: :func:`forked_map` in a sandbox child, where a
    job's work runs and forking is safe (:func:`service.occ.sandbox.in_sandbox`), else None (serial)."""
    return forked_map if in_sandbox() and hasattr(os, "fork") else None


def forked_map(
    function: Callable[[Any], Any], items: Sequence[Any], processes: int | None = None,
    what: str = "the kernel's mesher",
) -> list[Any]:
    """``[function(item) for item in items]``, the work shared by up to ``processes`` processes.

    Parameters
    ----------
    function : callable
        ``function(item)``; its results must be picklable.
    items : sequence
        Inherited by the children (not pickled).
    processes : int, optional
        Processes in all, the caller's included (default :func:`usable_cores`); never more than the items.
        Serial below :data:`MIN_FORKED_ITEMS` items, with one process, or without ``os.fork``.
    what : str
        Names the work in error messages.

    Returns
    -------
    list
        The results in the order of ``items``.

    Raises
    ------
    ValueError
        What ``function`` raised on the lowest item it failed on (a ``ValueError`` subclass with a ``field``,
        such as a :class:`geometry.errors.GeometryError`, keeps its class; others become a
        :class:`SandboxError` with the message).
    SandboxError
        A child crashed, was killed or sent nothing.
    """
    count = min(usable_cores() if processes is None else max(1, int(processes)), len(items))
    if count < 2 or len(items) < MIN_FORKED_ITEMS or not hasattr(os, "fork"):
        return [function(item) for item in items]
    shares = [range(k, len(items), count) for k in range(count)]
    children: dict[int, tuple[int, int]] = {}  # pid -> (share, read end)
    outcomes: dict[int, tuple[Any, ...]] = {}
    parent = os.getpid()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        for k in range(1, count):
            read_end, write_end = os.pipe()
            pid = os.fork()
            if pid == 0:  # never returns into the caller
                os.close(read_end)
                _child(function, items, shares[k], write_end, parent)
            os.close(write_end)
            children[pid] = (k, read_end)
        outcomes[0] = _run_share(function, items, shares[0])
        outcomes.update(_collect(children, what))
    finally:
        _reap(children)
    failures = [outcome for outcome in outcomes.values() if outcome[0] != "ok"]
    if failures:
        failed = min(failures, key=lambda outcome: outcome[1])
        if failed[0] == "error":
            _, _, cls, message, field = failed
            raise rebuild_error(cls, message, field)
        raise SandboxError(f"{what} failed: {failed[2]}")
    results: list[Any] = [None] * len(items)
    for k, share in enumerate(shares):
        for i, result in zip(share, outcomes[k][1]):
            results[i] = result
    return results


def _run_share(function: Callable[[Any], Any], items: Sequence[Any], share: range) -> tuple[Any, ...]:
    """``("ok", results)``, or the first failure: ``("error", item, class, message, field)`` for a
    ``ValueError``, ``("crash", item, text)`` for anything else (as the sandbox reports them)."""
    results = []
    for i in share:
        try:
            results.append(function(items[i]))
        except MemoryError:
            return ("crash", i, "ran out of memory")
        except ValueError as exc:
            return ("error", i, type(exc), getattr(exc, "message", str(exc)), getattr(exc, "field", None))
        except Exception as exc:  # what the kernel raises on foreign data comes back as a message
            return ("crash", i, f"{type(exc).__name__}: {exc}")
    return ("ok", results)


def _child(function: Callable[[Any], Any], items: Sequence[Any], share: range, write_end: int, parent: int) -> None:
    """A child: its share's outcome pickled to ``write_end``, then ``os._exit`` (0 once it is written)."""
    status = 70
    try:
        die_with_parent(parent)
        from geometry import parallel

        parallel.lock.acquire(blocking=False)  # serial numba kernels: one process per core
        outcome = _run_share(function, items, share)
        try:
            payload = pickle.dumps(outcome, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as exc:  # a result that cannot be pickled
            payload = pickle.dumps(("crash", share[0], f"its result cannot be sent back: {exc}"))
        view = memoryview(payload)
        while view:
            view = view[os.write(write_end, view):]
        status = 0
    finally:
        os._exit(status)


def _collect(children: dict[int, tuple[int, int]], what: str) -> dict[int, tuple[Any, ...]]:
    """Every child's outcome by share, read from the pipes as they come (a full pipe would stall its child)."""
    buffers = {read_end: bytearray() for _, read_end in children.values()}
    open_ends = set(buffers)
    while open_ends:
        ready, _, _ = select.select(sorted(open_ends), [], [])
        for fd in ready:
            chunk = os.read(fd, 1 << 20)
            if chunk:
                buffers[fd] += chunk
            else:
                open_ends.discard(fd)
    outcomes: dict[int, tuple[Any, ...]] = {}
    for pid in list(children):
        share, read_end = children.pop(pid)
        os.close(read_end)
        _, status = os.waitpid(pid, 0)
        if os.WIFSIGNALED(status):
            number = os.WTERMSIG(status)
            try:
                name = signal.Signals(number).name
            except ValueError:
                name = str(number)
            raise SandboxError(f"{what} crashed in a worker process ({name})")
        if os.WEXITSTATUS(status) != 0 or not buffers[read_end]:
            raise SandboxError(f"{what} failed in a worker process (exit status {os.WEXITSTATUS(status)})")
        outcomes[share] = pickle.loads(bytes(buffers[read_end]))
    return outcomes


def _reap(children: dict[int, tuple[int, int]]) -> None:
    """Kill and reap the children still listed (the caller failed before collecting them), closing their pipes."""
    for pid, (_, read_end) in list(children.items()):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
        with contextlib.suppress(ChildProcessError):
            os.waitpid(pid, 0)
        os.close(read_end)
        del children[pid]
