"""The kernel's B-rep mesher on every core: ``service.occ.forked_map`` and ``tessellate_body(mapper=...)``.

Oracles: the serial map (``[f(x) for x in items]``) and the serial mesh, compared bit for bit (every array
of the mesh equal, the same triangles in the same order); a mapper that pickles the function and every
item and result on the way (the contract the kernel states); the error the serial map raises (class,
message, field); the process's own children (``/proc``) and file descriptors before and after, for
zombies and leaks; the process table after a sandbox is killed at its time limit (its forked children go with it).
"""

from __future__ import annotations

import os
import pickle
import signal
from typing import Any

import numpy as np
import pytest
from shared_corpus import CORPUS

from geometry import tessellate_brep
from geometry.errors import GeometryError, KnotVectorError, ParameterError
from geometry.tessellate_brep import BodyMesh, tessellate_body
from service.occ import forked_map as fm
from service.occ import sandbox
from service.occ.brep_bridge import body_from_shape
from service.occ.kernel_meshing import mesh_shape_kernel
from service.occ.sandbox import SandboxError, isolated

TOL = 1e-2
ITEMS = list(range(fm.MIN_FORKED_ITEMS + 31))


def _children() -> set[int]:
    """This process's child processes (zombies included), from ``/proc``."""
    pid = os.getpid()
    found: set[int] = set()
    for task in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{task}/children") as handle:
            found.update(int(x) for x in handle.read().split())
    return found


def _fds() -> set[str]:
    return set(os.listdir("/proc/self/fd"))


@pytest.fixture
def clean() -> Any:
    """Asserts that the test leaves no child process and no open file descriptor behind."""
    children, fds = _children(), _fds()
    yield
    assert _children() == children
    assert _fds() == fds


def _square_with_pid(x: int) -> tuple[int, int]:
    return x * x, os.getpid()


def _fails_on_odd_above(x: int) -> int:
    if x % 2 == 1 and x >= 21:
        raise KnotVectorError(f"item {x} is bad", f"knots[{x}]")
    if x == 40:
        raise ParameterError(f"item {x} is worse", "tolerance")
    return x


def _killed_on(x: int) -> int:
    if x == 7:
        os.kill(os.getpid(), signal.SIGKILL)
    return x


def _type_error_on(x: int) -> int:
    if x == 5:
        raise TypeError("not a number")
    return x


def _unpicklable(x: int) -> Any:
    return (lambda: x) if x == 3 else x


def _pickling_map(function: Any, items: Any) -> list[Any]:
    """A mapper that sends the function, every item and every result through pickle (another process would)."""
    sent = pickle.loads(pickle.dumps(function))
    return [pickle.loads(pickle.dumps(sent(pickle.loads(pickle.dumps(item))))) for item in items]


def _assert_same_mesh(a: BodyMesh, b: BodyMesh) -> None:
    for name in ("vertices", "triangles", "normals", "uv", "face_index", "corner_uv"):
        x, y = getattr(a.mesh, name), getattr(b.mesh, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert np.array_equal(x, y, equal_nan=True), name
    assert a.mesh.max_deviation == b.mesh.max_deviation
    np.testing.assert_array_equal(a.face_deviation, b.face_deviation)
    assert len(a.edge_vertices) == len(b.edge_vertices)
    for x, y in zip(a.edge_vertices, b.edge_vertices):
        np.testing.assert_array_equal(x, y)
    for x, y in zip(a.edge_parameters, b.edge_parameters):
        np.testing.assert_array_equal(x, y)
    assert [(f.face, f.reason) for f in a.failures] == [(f.face, f.reason) for f in b.failures]


# -- the mapper -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("processes", [2, 3])
def test_the_forked_map_is_the_serial_map_in_order(processes: int, clean: None) -> None:
    results = fm.forked_map(_square_with_pid, ITEMS, processes=processes)
    assert [r[0] for r in results] == [x * x for x in ITEMS]
    pids = {r[1] for r in results}
    assert len(pids) == processes and os.getpid() in pids  # the caller computes a share too


def test_few_items_or_one_process_run_serially(clean: None) -> None:
    few = ITEMS[: fm.MIN_FORKED_ITEMS - 1]
    assert {pid for _, pid in fm.forked_map(_square_with_pid, few, processes=2)} == {os.getpid()}
    assert {pid for _, pid in fm.forked_map(_square_with_pid, ITEMS, processes=1)} == {os.getpid()}
    assert fm.forked_map(_square_with_pid, [], processes=2) == []


def test_usable_cores_is_the_affinity_set() -> None:
    assert sandbox.usable_cores() == len(os.sched_getaffinity(0))


def test_a_child_s_geometry_error_is_raised_again_as_the_serial_map_raises_it(clean: None) -> None:
    with pytest.raises(KnotVectorError) as serial:
        [_fails_on_odd_above(x) for x in ITEMS]
    with pytest.raises(KnotVectorError) as forked:
        fm.forked_map(_fails_on_odd_above, ITEMS, processes=2)  # item 21 fails in the child, 40 in the caller
    assert forked.value.message == serial.value.message == "item 21 is bad"
    assert forked.value.field == serial.value.field == "knots[21]"
    assert isinstance(forked.value, GeometryError)


def test_a_child_killed_by_a_signal_is_a_clear_error_and_no_zombie(clean: None) -> None:
    with pytest.raises(SandboxError, match=r"the kernel's mesher crashed in a worker process \(SIGKILL\)"):
        fm.forked_map(_killed_on, ITEMS, processes=2)  # item 7: the child's share


def test_other_exceptions_and_unpicklable_results_are_clear_errors(clean: None) -> None:
    with pytest.raises(SandboxError, match="TypeError: not a number"):
        fm.forked_map(_type_error_on, ITEMS, processes=2)
    with pytest.raises(SandboxError, match="cannot be sent back"):
        fm.forked_map(_unpicklable, ITEMS, processes=2)


def test_the_kernel_mapper_forks_only_in_a_sandbox_child() -> None:
    assert fm.kernel_mapper() is None
    assert isolated(_mapper_in_child) is True


def _mapper_in_child() -> bool:
    return fm.kernel_mapper() is fm.forked_map


# -- the mesh ---------------------------------------------------------------------------------------------
def _holed_plate() -> Any:
    """A 60 x 60 x 5 plate with a 5 x 5 grid of filleted holes: 81 faces, 187 edges."""
    from bench.parts import fillet_plate

    return fillet_plate(60.0, 5).wrapped


@pytest.fixture(scope="module")
def plate_body() -> Any:
    conversion = body_from_shape(_holed_plate())
    assert not conversion.failures
    assert conversion.body.n_faces >= fm.MIN_FORKED_ITEMS
    return conversion.body


def _forked(function: Any, items: Any) -> list[Any]:
    return fm.forked_map(function, items, processes=2)


def test_the_forked_mesh_of_a_plate_is_the_serial_mesh_bit_for_bit(plate_body: Any, clean: None) -> None:
    serial = tessellate_body(plate_body, TOL, 0.5)
    _assert_same_mesh(tessellate_body(plate_body, TOL, 0.5, mapper=_forked), serial)
    _assert_same_mesh(tessellate_body(plate_body, TOL, 0.5, mapper=_pickling_map), serial)
    assert serial.mesh.max_deviation <= TOL and not serial.failures


def test_the_forked_mesh_of_a_corpus_file_is_the_serial_mesh_bit_for_bit(clean: None) -> None:
    path = CORPUS / "cax-if_as1-oc-214.stp"  # 160 faces, 354 edges: both maps fork
    if not path.is_file():
        pytest.skip(f"the shared CAD corpus is not at {CORPUS}")
    from OCP.STEPControl import STEPControl_Reader

    reader = STEPControl_Reader()
    assert str(reader.ReadFile(str(path))).endswith("RetDone")
    reader.TransferRoots()
    body = body_from_shape(reader.OneShape()).body
    assert body.n_faces >= fm.MIN_FORKED_ITEMS
    serial = tessellate_body(body, TOL, 0.5)
    _assert_same_mesh(tessellate_body(body, TOL, 0.5, mapper=_forked), serial)


def test_the_triangle_budget_holds_across_the_shares(plate_body: Any, monkeypatch: pytest.MonkeyPatch,
                                                     clean: None) -> None:
    triangles = tessellate_body(plate_body, TOL, 0.5).mesh.triangles.shape[0]
    # below the body's total but above each share's: only the total check sees it
    monkeypatch.setattr(tessellate_brep, "MAX_TESSELLATION_TRIANGLES", int(triangles * 0.8))
    with pytest.raises(ParameterError) as serial:
        tessellate_body(plate_body, TOL, 0.5)
    with pytest.raises(ParameterError) as forked:
        tessellate_body(plate_body, TOL, 0.5, mapper=_forked)
    assert forked.value.message == serial.value.message and "triangles for this body" in serial.value.message
    # below a face's share: the share stops as soon as it passes the budget
    monkeypatch.setattr(tessellate_brep, "MAX_TESSELLATION_TRIANGLES", int(triangles * 0.2))
    with pytest.raises(ParameterError, match="triangles for this body"):
        tessellate_body(plate_body, TOL, 0.5, mapper=_forked)


def test_the_exporter_s_kernel_mesh_in_a_sandbox_is_the_serial_one() -> None:
    shape = _holed_plate()
    serial = mesh_shape_kernel(shape, TOL, 0.5).mesh
    forked = isolated(_kernel_mesh_forked, shape)
    for name in ("vertices", "triangles", "normals", "face_index"):
        np.testing.assert_array_equal(getattr(forked, name), getattr(serial, name))
    assert forked.deviation == serial.deviation and forked.mesher == "knotwork"


def _kernel_mesh_forked(shape: Any) -> Any:
    calls: list[int] = []
    real = fm.forked_map

    def counting(function: Any, items: Any) -> list[Any]:
        calls.append(len(items))
        return real(function, items, processes=2)

    fm.forked_map = counting  # type: ignore[assignment]  # in the sandbox child only
    try:
        mesh = mesh_shape_kernel(shape, TOL, 0.5).mesh
    finally:
        fm.forked_map = real  # type: ignore[assignment]
    assert len(calls) == 2, calls  # the edges, then the faces
    return mesh


def _sleep_and_tell(item: tuple[str, int]) -> int:
    import time

    folder, x = item
    with open(os.path.join(folder, f"{os.getpid()}.pid"), "w") as handle:
        handle.write(str(x))
    time.sleep(60)
    return x


def _map_slowly(folder: str) -> list[int]:
    return fm.forked_map(_sleep_and_tell, [(folder, x) for x in ITEMS], processes=2)


def _gone(pid: int) -> bool:
    """Whether ``pid`` has exited (no such process, or a zombie its new parent has not reaped yet)."""
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except FileNotFoundError:
        return True


def test_children_die_with_a_sandbox_killed_at_its_time_limit(tmp_path, clean: None) -> None:
    import time

    with pytest.raises(SandboxError, match="did not finish within"):
        isolated(_map_slowly, str(tmp_path), what="the mesh", time_limit=3.0)
    # the sandbox child and its forked child each wrote their pid before sleeping
    pids = [int(p.stem) for p in tmp_path.glob("*.pid")]
    assert len(pids) == 2 and os.getpid() not in pids
    deadline = time.monotonic() + 30.0  # a wait for the kernel to deliver PR_SET_PDEATHSIG, not a timing claim
    while not all(_gone(pid) for pid in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert all(_gone(pid) for pid in pids)
