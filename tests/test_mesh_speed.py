"""The cheap forms of the meshing promises (issue 13's speed): the same results as the plain forms.

BRepMesh in parallel gives the serial triangles (oracle: the serial run); the
distinct edges of the deviation's sample points are ``np.unique(axis=0)``'s
(oracle: numpy's row-wise unique, on seeded random meshes and Hypothesis
cases); the sandbox says where it runs and a sandbox asked for inside one
runs in place, under the outer sandbox's limits.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shared_corpus import CORPUS

from service.occ.meshing import distinct_edges, mesh_shape
from service.occ.sandbox import SandboxError, in_sandbox, isolated


def row_unique_edges(triangles: np.ndarray) -> np.ndarray:
    edges = np.sort(np.concatenate((triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]])), axis=1)
    return np.unique(edges, axis=0)


@pytest.mark.parametrize("seed", range(5))
def test_distinct_edges_are_numpys_row_unique(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_vertices = int(rng.integers(3, 5000))
    triangles = rng.integers(0, n_vertices, size=(int(rng.integers(1, 20000)), 3), dtype=np.int64)
    got = distinct_edges(triangles, n_vertices)
    np.testing.assert_array_equal(got, row_unique_edges(triangles))


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 2_000_000), st.lists(st.tuples(st.integers(0, 10**9), st.integers(0, 10**9),
                                                     st.integers(0, 10**9)), min_size=1, max_size=50))
def test_distinct_edges_on_large_indices(n_vertices: int, rows: list[tuple[int, int, int]]) -> None:
    triangles = np.array(rows, dtype=np.int64) % n_vertices
    np.testing.assert_array_equal(distinct_edges(triangles, n_vertices), row_unique_edges(triangles))


def _corpus_shape(name: str):
    from OCP.STEPControl import STEPControl_Reader

    path = CORPUS / name
    if not path.is_file():
        pytest.skip(f"the shared CAD corpus is not at {CORPUS}")
    reader = STEPControl_Reader()
    reader.ReadFile(str(path))
    reader.TransferRoots()
    return reader.OneShape()


def soup(mesh) -> np.ndarray:
    """Each face's triangles as rows of 9 corner coordinates (rounded to 1e-9 mm), sorted: order-free."""
    rows = mesh.vertices[mesh.triangles].reshape(-1, 9)
    keyed = np.column_stack((mesh.face_index, np.round(rows, 9)))
    return keyed[np.lexsort(keyed.T[::-1])]


def _mesh_both_ways(name: str) -> tuple:
    serial = mesh_shape(_corpus_shape(name), 0.01, 0.5, parallel=False)
    parallel = mesh_shape(_corpus_shape(name), 0.01, 0.5, parallel=True)
    return serial, parallel


_BOTH_WAYS_SCRIPT = r"""
import pickle, sys
sys.path.insert(0, sys.argv[1])
from test_mesh_speed import _mesh_both_ways
with open(sys.argv[3], "wb") as out:
    pickle.dump(_mesh_both_ways(sys.argv[2]), out)
"""


@pytest.mark.parametrize("name", ["cax-if_as1-oc-214.stp", "rounded-cube_rounded-cube.step"])
def test_brepmesh_in_parallel_makes_the_serial_mesh(name: str, tmp_path) -> None:
    # In a fresh interpreter: OpenCascade's thread pool must start in the process that uses it (a child forked
    # from this test process, which has run parallel booleans, would inherit the pool without its threads).
    import pickle
    import subprocess
    import sys
    from pathlib import Path

    _corpus_shape(name)  # skips without the corpus
    out = tmp_path / "meshes.pickle"
    done = subprocess.run([sys.executable, "-c", _BOTH_WAYS_SCRIPT, str(Path(__file__).parent), name, str(out)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    serial, parallel = pickle.loads(out.read_bytes())
    # The same triangles face by face. (Welding picks each shared vertex's copy by the solids' hashes, so even
    # two serial runs may order coincident vertices differently, 1e-14 apart: compared as triangle soups.)
    assert parallel.vertices.shape == serial.vertices.shape
    np.testing.assert_array_equal(parallel.face_index, serial.face_index)
    np.testing.assert_allclose(soup(parallel), soup(serial), rtol=0, atol=1e-9)
    assert parallel.deviation == serial.deviation and serial.deviation is not None
    assert 0 < serial.deviation <= 0.01 * 1.5  # BRepMesh's deflection, as measured (NOTES.md: small overshoot)


def _where() -> tuple[int, bool, tuple[int, bool]]:
    return os.getpid(), in_sandbox(), isolated(_inner)


def _inner() -> tuple[int, bool]:
    return os.getpid(), in_sandbox()


def _inner_crash() -> None:
    os.kill(os.getpid(), 9)


def _outer_crash() -> None:
    isolated(_inner_crash, what="the inner step")


def test_a_sandbox_inside_a_sandbox_runs_in_place_and_a_crash_fails_the_outer_one() -> None:
    assert not in_sandbox()
    child, inside, (inner_pid, inner_inside) = isolated(_where)
    assert child != os.getpid() and inside
    assert inner_pid == child and inner_inside  # no second fork
    with pytest.raises(SandboxError, match="the job crashed on this file"):
        isolated(_outer_crash, what="the job")
    assert not in_sandbox()


_POOL_SCRIPT = r"""
import json
import build123d as bd
from service.occ.bridge import brep_to_bytes
from service.occ.sandbox import isolated

def mesh_in_child(brep):
    from service.exchange import ExportOptions, export_model, import_model
    model = import_model(brep, "brep").model
    return export_model(model, "stl", ExportOptions(tolerance=0.01, mesher="occ")).report["triangles"]

part = bd.Box(20, 20, 5) - bd.Cylinder(4, 5)  # a boolean in the parent: OpenCascade's thread pool starts here
print(json.dumps({"triangles": isolated(mesh_in_child, brep_to_bytes(part.wrapped), time_limit=120)}))
"""


def test_an_export_forked_after_opencascade_s_pool_started_finishes() -> None:
    """A parallel BRepMesh in a sandbox child whose parent had started OpenCascade's thread pool (a build123d
    boolean) waited for the pool's threads, which a fork does not copy, until the time limit: exports mesh
    serially."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", _POOL_SCRIPT], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads(done.stdout.strip().splitlines()[-1])["triangles"] > 0
