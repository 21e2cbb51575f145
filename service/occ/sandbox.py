"""Run OpenCascade on foreign data in a forked child process.

OpenCascade's STEP parser and its shape algorithms crash the process on some
malformed files (measured on OCP 7.9.3: a STEP entity nested 100,000
parentheses deep, and a face whose surface is itself, both end in SIGSEGV),
and a C++ crash cannot be caught in Python. :func:`isolated` runs such work in
a child forked from the calling process (OpenCascade is already loaded, so it
costs milliseconds), with an address-space limit and a time limit, and
returns its picklable result. In the child the kernel's numba kernels run
serially (see :func:`_prepare_child`). A crash, a timeout or running out of memory
becomes a :class:`SandboxError`; an exception raised by the work is re-raised
in the caller as the same ``ValueError`` subclass when it has a ``field``.

Where ``os.fork`` does not exist the work runs in the calling process, and so
does work asked for inside a sandbox child (:func:`in_sandbox`): a job whose
read, mesh and write run in one child forks once.
"""

from __future__ import annotations

import os
import pickle
import resource
import select
import signal
import struct
import sys
import time
from collections.abc import Callable
from typing import Any, Generic, TypeVar

T = TypeVar("T")

#: Seconds a sandboxed task may run before the child is killed.
DEFAULT_TIME_LIMIT = 300.0

#: Extra address space (bytes) the child may map beyond what the parent uses.
DEFAULT_MEMORY_HEADROOM = 4 * 1024**3


#: Whether this process is a sandbox child (set in the child right after the fork).
_IN_CHILD = False
#: In a child whose caller takes progress reports: the pipe's write end (:func:`report`).
_REPORT_FD: int | None = None

#: A frame on the child's pipe: kind (``b"P"`` progress, ``b"R"`` the outcome) and payload length, then the pickle.
_FRAME = struct.Struct("<cQ")


def in_sandbox() -> bool:
    """Whether this process is a child :func:`isolated` forked (a conversion's one child, or one forked from it).

    Such a child may itself fork workers beside it (:func:`in_background`, :mod:`service.occ.forked_map`),
    which run only serial OpenCascade algorithms and the kernel's serial numba code: none of them uses a
    thread pool a child inherits broken (see :func:`service.occ.meshing.mesh_shape`)."""
    return _IN_CHILD


def _enter_child(report_fd: int | None) -> None:
    global _IN_CHILD, _REPORT_FD
    _IN_CHILD = True
    _REPORT_FD = report_fd


def _write_frame(fd: int, kind: bytes, payload: bytes) -> None:
    view = memoryview(_FRAME.pack(kind, len(payload)) + payload)
    while view:
        written = os.write(fd, view)
        view = view[written:]


def report(fraction: float, stage: str = "", phase: str = "") -> None:
    """From work running in a sandbox: pass ``progress(fraction, stage, phase)`` to the caller of :func:`isolated`.

    Does nothing where nobody listens (outside a sandbox, or a caller that gave no ``progress``).
    """
    if _REPORT_FD is not None:
        _write_frame(_REPORT_FD, b"P", pickle.dumps((float(fraction), str(stage), str(phase))))


class SandboxError(ValueError):
    """The sandboxed work crashed, timed out or ran out of memory."""

    def __init__(self, message: str, field: str | None = "file") -> None:
        super().__init__(message)
        self.message = message
        self.field = field


def _address_space() -> int:
    try:
        with open("/proc/self/statm") as handle:
            pages = int(handle.read().split()[0])
        return pages * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def _prepare_child() -> None:
    """Make the forked child safe and quiet.

    numba's parallel kernels must not run in it: with the OpenMP threading
    layer, a child forked after the parent ran a parallel region is killed
    (measured: SIGTERM, from libgomp's fork check). The kernel enters every
    parallel kernel through ``geometry.parallel.lock`` with a non-blocking
    acquire and runs serially when it is taken, so the child takes it and
    keeps it. The child reports through its pipe only: no fault dumps or C++
    prints on the caller's terminal.
    """
    import faulthandler

    from geometry import parallel

    parallel.lock.acquire(blocking=False)
    faulthandler.disable()
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
    finally:
        os.close(devnull)


def isolated(
    work: Callable[..., T],
    *args: Any,
    what: str = "OpenCascade",
    time_limit: float = DEFAULT_TIME_LIMIT,
    memory_headroom: int = DEFAULT_MEMORY_HEADROOM,
    progress: Callable[[float, str, str], None] | None = None,
) -> T:
    """``work(*args)`` in a forked child; its result (or error) comes back pickled.

    Parameters
    ----------
    work : callable
        Must return something picklable; a ``ValueError`` it raises (with
        ``message`` / ``field`` attributes, like ``ExchangeError``) is re-raised
        here with the same class.
    what : str
        Names the work in error messages ("the STEP reader").
    time_limit : float
        Seconds before the child is killed.
    memory_headroom : int
        Bytes of address space the child may add to the parent's.
    progress : callable, optional
        ``progress(fraction, stage, phase)``, called here for every :func:`report` the work makes in the
        child, while it runs.

    Raises
    ------
    SandboxError
        The child died from a signal, exceeded its limits or returned nothing.
    """
    if not hasattr(os, "fork") or _IN_CHILD:
        # Already in a sandbox child (one sandbox for a whole job's read, mesh and write): the work runs here,
        # under the limits of the sandbox it is in, whose caller maps a crash, a timeout or running out of memory.
        return work(*args)
    pid, read_end = _start(work, args, memory_headroom, progress is not None)
    return _collect(pid, read_end, what, time_limit, progress)  # type: ignore[no-any-return]


class Pending(Generic[T]):
    """Work running in a child forked by :func:`in_background`, next to its caller; :meth:`result` waits for it."""

    def __init__(self, what: str, time_limit: float, started: tuple[int, int] | None = None,
                 value: tuple[bool, Any] = (False, None)) -> None:
        self._what, self._time_limit, self._started, self._value = what, time_limit, started, value
        self._deadline = time.monotonic() + time_limit

    def result(self) -> T:
        """The work's result, as :func:`isolated` returns it (its errors raised the same way), once."""
        if self._started is not None:
            pid, read_end = self._started
            self._started = None
            try:
                self._value = (True, _collect(pid, read_end, self._what, self._time_limit, None, self._deadline))
            except BaseException as exc:
                self._value = (False, exc)
        done, value = self._value
        if not done:
            raise value
        return value  # type: ignore[no-any-return]

    def cancel(self) -> None:
        """Stop the work if it still runs (the child killed and reaped); a later :meth:`result` raises."""
        if self._started is None:
            return
        pid, read_end = self._started
        self._started = None
        self._value = (False, SandboxError(f"{self._what} was cancelled"))
        os.close(read_end)
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        os.waitpid(pid, 0)


def in_background(
    work: Callable[..., T], *args: Any, what: str = "OpenCascade", time_limit: float = DEFAULT_TIME_LIMIT,
    memory_headroom: int = DEFAULT_MEMORY_HEADROOM,
) -> Pending[T]:
    """``work(*args)`` in a forked child that runs beside the caller on another core; :meth:`Pending.result`.

    The child starts from the caller's memory (its shapes and models need no pickling; only the result
    comes back), under the same limits and failure mapping as :func:`isolated`. The work must not start
    OpenCascade's thread pool or numba's parallel kernels (a sandbox child holds the kernel's parallel lock,
    and so does a child forked from it). Where forking does not exist, or on one core, the work runs now in
    the caller and :meth:`Pending.result` gives what it gave.
    """
    if not hasattr(os, "fork") or usable_cores() < 2:
        try:
            return Pending(what, time_limit, value=(True, work(*args)))
        except Exception as exc:  # raised again by result(), where the caller expects the work's errors
            return Pending(what, time_limit, value=(False, exc))
    return Pending(what, time_limit, started=_start(work, args, memory_headroom, False))


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def die_with_parent(parent: int) -> None:
    """In a child: be killed when ``parent`` ends (Linux's ``PR_SET_PDEATHSIG``), so that no child outlives a
    worker, or a sandbox child killed at its time limit, and goes on computing for nobody."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the time limits still bound the child
        return
    if os.getppid() != parent:  # the parent ended before the request took effect
        os._exit(70)


def _start(work: Callable[..., Any], args: tuple[Any, ...], memory_headroom: int, reports: bool) -> tuple[int, int]:
    """Fork a child that runs ``work(*args)`` and writes its outcome to a pipe: ``(pid, read end)``."""
    read_end, write_end = os.pipe()
    limit = _address_space() + memory_headroom
    sys.stdout.flush()
    sys.stderr.flush()
    parent = os.getpid()
    pid = os.fork()
    if pid == 0:  # child: runs the work, writes the outcome, exits; never returns into the caller
        die_with_parent(parent)
        _enter_child(write_end if reports else None)
        os.close(read_end)
        status = 70
        try:
            try:
                _prepare_child()
                if memory_headroom > 0:
                    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
                    # never above the limit this process is under (a child of a sandbox child keeps its parent's)
                    if (soft == resource.RLIM_INFINITY or limit < soft) and (
                            hard == resource.RLIM_INFINITY or limit < hard):
                        resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
                payload = pickle.dumps(("ok", work(*args)), protocol=pickle.HIGHEST_PROTOCOL)
            except MemoryError:
                payload = pickle.dumps(("crash", "ran out of memory"))
            except ValueError as exc:
                payload = pickle.dumps(("error", type(exc), getattr(exc, "message", str(exc)),
                                        getattr(exc, "field", None)))
            except Exception as exc:  # any failure on foreign data comes back as a message
                payload = pickle.dumps(("crash", f"{type(exc).__name__}: {exc}"))
            _write_frame(write_end, b"R", payload)
            status = 0
        finally:
            os._exit(status)
    os.close(write_end)
    return pid, read_end


def _collect(pid: int, read_end: int, what: str, time_limit: float,
             progress: Callable[[float, str, str], None] | None, deadline: float | None = None) -> Any:
    """Read the child's frames until it is done (passing progress on), reap it, return or raise its outcome."""
    buffer = bytearray()
    outcome: bytes | None = None
    deadline = time.monotonic() + time_limit if deadline is None else deadline
    timed_out = False
    try:
        while True:
            remaining = deadline - time.monotonic()
            # what the child wrote before the deadline is read even when the caller comes late (Pending.result)
            ready, _, _ = select.select([read_end], [], [], max(0.0, min(remaining, 1.0)))
            if not ready:
                if remaining <= 0:
                    timed_out = True
                    break
                continue
            chunk = os.read(read_end, 1 << 20)
            if not chunk:
                break
            buffer += chunk
            while len(buffer) >= _FRAME.size:  # every complete frame: progress passed on, the outcome kept
                kind, length = _FRAME.unpack_from(buffer)
                if len(buffer) < _FRAME.size + length:
                    break
                payload = bytes(buffer[_FRAME.size:_FRAME.size + length])
                del buffer[:_FRAME.size + length]
                if kind == b"R":
                    outcome = payload
                elif kind == b"P" and progress is not None:
                    try:
                        progress(*pickle.loads(payload))
                    except Exception:  # noqa: S110 - a report that cannot be passed on never fails the work
                        pass
    finally:
        os.close(read_end)
        if timed_out:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        _, status = os.waitpid(pid, 0)
    if timed_out:
        raise SandboxError(f"{what} did not finish within {time_limit:g} s on this file")
    if os.WIFSIGNALED(status):
        number = os.WTERMSIG(status)
        try:
            name = signal.Signals(number).name
        except ValueError:  # a signal number without a name here
            name = str(number)
        raise SandboxError(f"{what} crashed on this file ({name}); the file is malformed or not supported")
    if outcome is None:
        raise SandboxError(f"{what} failed on this file (exit status {os.WEXITSTATUS(status)})")
    result = pickle.loads(outcome)
    kind = result[0]
    if kind == "ok":
        return result[1]  # type: ignore[no-any-return]
    if kind == "error":
        _, cls, message, field = result
        raise rebuild_error(cls, message, field)
    raise SandboxError(f"{what} failed on this file: {result[1]}")


def rebuild_error(cls: type, message: str, field: str | None) -> ValueError:
    """The error a child process raised, to raise again here: ``cls(message, field)`` for a ``ValueError``
    subclass taking them (an ``ExchangeError``, a ``GeometryError``), else a :class:`SandboxError`."""
    if cls is ValueError or not isinstance(cls, type) or not issubclass(cls, ValueError):
        return SandboxError(message, field)
    try:
        return cls(message, field)  # type: ignore[no-any-return]
    except TypeError:
        return SandboxError(message, field)
