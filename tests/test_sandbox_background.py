"""Work beside the caller in a forked child (``service.occ.sandbox.in_background``), and the conversion that uses
it: a large B-rep file's parts are measured on the other core while the conversion meshes.

Oracles: the same value as the work run in the calling process; the same exception class and message; a
crash, a timeout and a cancellation become ``SandboxError`` with no child left behind (``waitpid`` finds
none); a conversion's import and export reports with the measuring deferred equal, key for key, those of the
synchronous path.
"""

from __future__ import annotations

import os
import signal
import time
from typing import Any

import pytest
from shared_corpus import CORPUS

from service.errors import ExchangeError
from service.exchange import ExportOptions, export_model, import_model, importing
from service.model import model_digest
from service.occ import sandbox
from service.occ.sandbox import SandboxError, in_background
from service.tasks import functions

needs_two_cores = pytest.mark.skipif(sandbox.usable_cores() < 2, reason="in_background runs in place on one core")


@pytest.fixture
def started(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The pid of every child the sandbox forks during the test."""
    pids: list[int] = []
    real_start = sandbox._start

    def recorded(*args: Any, **kwargs: Any) -> tuple[int, int]:
        pid, read_end = real_start(*args, **kwargs)
        pids.append(pid)
        return pid, read_end

    monkeypatch.setattr(sandbox, "_start", recorded)
    return pids


def _all_reaped(pids: list[int]) -> bool:
    """Every one of ``pids`` has ended and been waited for (no zombie, nothing running)."""
    for pid in pids:
        try:
            os.waitpid(pid, os.WNOHANG)
        except ChildProcessError:  # reaped already: what we want
            continue
        return False
    return bool(pids)


def _pid_and_sum(values: list[int]) -> tuple[int, int]:
    return os.getpid(), sum(values)


def _raise(message: str) -> None:
    raise ExchangeError(message, "tolerance")


def _crash() -> None:
    os.kill(os.getpid(), signal.SIGSEGV)


def _sleep(seconds: float) -> str:
    time.sleep(seconds)
    return "slept"


@needs_two_cores
def test_the_work_runs_in_another_process_and_its_value_comes_back(started: list[int]) -> None:
    pending = in_background(_pid_and_sum, list(range(1000)))
    pid, total = pending.result()
    assert total == sum(range(1000)) and started == [pid] != [os.getpid()]
    assert pending.result() == (pid, total)  # asked again: the same value, no second wait
    assert _all_reaped(started)


@needs_two_cores
def test_an_error_of_the_work_is_raised_with_its_class_message_and_field() -> None:
    pending = in_background(_raise, "tolerance too small")
    with pytest.raises(ExchangeError) as caught:
        pending.result()
    assert caught.value.message == "tolerance too small" and caught.value.field == "tolerance"


@needs_two_cores
def test_a_crash_becomes_a_sandbox_error_and_no_child_is_left(started: list[int]) -> None:
    pending = in_background(_crash, what="the crash test")
    with pytest.raises(SandboxError, match="the crash test crashed on this file .SIGSEGV."):
        pending.result()
    assert _all_reaped(started)


@needs_two_cores
def test_the_time_limit_counts_from_the_start_and_a_finished_result_is_read_even_when_asked_late(
    started: list[int],
) -> None:
    late = in_background(_sleep, 0.0, time_limit=0.5)
    time.sleep(1.0)  # the child finished long before its limit; the caller asks after it
    assert late.result() == "slept"
    slow = in_background(_sleep, 30.0, what="the slow work", time_limit=0.5)
    asked = time.monotonic()
    with pytest.raises(SandboxError, match="the slow work did not finish within 0.5 s"):
        slow.result()
    assert time.monotonic() - asked < 20.0  # killed at its limit, not waited for
    assert _all_reaped(started)


@needs_two_cores
def test_cancel_kills_and_reaps_the_child(started: list[int]) -> None:
    pending = in_background(_sleep, 30.0)
    pending.cancel()
    assert _all_reaped(started)
    with pytest.raises(SandboxError, match="cancelled"):
        pending.result()
    pending.cancel()  # twice: nothing more to do


def test_on_one_core_the_work_runs_in_place(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sandbox, "usable_cores", lambda: 1)
    pid, total = in_background(_pid_and_sum, [1, 2, 3]).result()
    assert (pid, total) == (os.getpid(), 6)
    with pytest.raises(ExchangeError, match="in place"):
        in_background(_raise, "in place").result()


@needs_two_cores
@pytest.mark.parametrize("name", ["cax-if_as1-oc-214.stp", "rounded-cube_rounded-cube.step"])
def test_a_conversion_measuring_its_parts_beside_the_mesher_reports_what_the_steps_do(
    name: str, monkeypatch: pytest.MonkeyPatch, started: list[int]
) -> None:
    path = CORPUS / name
    if not path.is_file():
        pytest.skip(f"the shared CAD corpus is not at {CORPUS}")
    data = path.read_bytes()
    options = ExportOptions(tolerance=0.05)
    expected_import = import_model(data, "step", "part")  # the steps, each in a sandbox of its own
    expected_export = export_model(expected_import.model, "glb", options)
    before = len(started)  # the steps' own sandboxes
    monkeypatch.setattr(importing, "BACKGROUND_FACES", 1)  # these small files measured beside, as a large one is
    monkeypatch.setattr(sandbox, "_IN_CHILD", True)  # as in the conversion's one sandbox child
    imported, exported = functions.read_mesh_write(data, "step", "part", "glb", options, None)
    forks = started[before:]
    assert len(forks) == 1  # the measuring child; the rest ran in place
    assert model_digest(imported.model) == model_digest(expected_import.model)
    assert imported.report == expected_import.report
    assert exported.report == expected_export.report
    assert exported.data == expected_export.data
    assert _all_reaped(forks)


def _soft_limit() -> int:
    import resource

    return resource.getrlimit(resource.RLIMIT_AS)[0]


def _limits_of_child_and_grandchild() -> tuple[int, int]:
    return _soft_limit(), in_background(_soft_limit).result()


@needs_two_cores
def test_a_child_of_a_sandbox_child_stays_under_its_parents_address_space_limit() -> None:
    child, grandchild = sandbox.isolated(_limits_of_child_and_grandchild)
    assert 0 < child < 2**62  # the sandbox set one
    assert grandchild == child
