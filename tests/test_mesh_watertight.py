"""``service.mesh.is_watertight`` (every edge used twice, once in each direction) against trimesh.

trimesh's ``is_watertight and is_winding_consistent`` is the oracle, on closed meshes and on the
same meshes with a triangle removed, flipped or repeated, and on two closed meshes sharing an edge
(non-manifold).
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from service.mesh import is_watertight


def oracle(vertices: np.ndarray, triangles: np.ndarray) -> bool:
    mesh = trimesh.Trimesh(vertices, triangles, process=False)
    return bool(mesh.is_watertight and mesh.is_winding_consistent)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    subdivisions=st.integers(0, 3),
    change=st.sampled_from(["none", "remove", "flip", "repeat"]),
    index=st.integers(0, 10_000),
)
def test_agrees_with_trimesh(subdivisions: int, change: str, index: int) -> None:
    sphere = trimesh.creation.icosphere(subdivisions)
    vertices, triangles = np.asarray(sphere.vertices), np.asarray(sphere.faces, dtype=np.int64)
    k = index % triangles.shape[0]
    if change == "remove":
        triangles = np.delete(triangles, k, axis=0)
    elif change == "flip":
        triangles = triangles.copy()
        triangles[k] = triangles[k, ::-1]
    elif change == "repeat":
        triangles = np.vstack((triangles, triangles[k]))
    expected = oracle(vertices, triangles)
    assert expected == (change == "none")
    assert is_watertight(triangles) is expected


def test_two_closed_meshes_sharing_an_edge_are_not() -> None:
    first = trimesh.creation.box()
    second = trimesh.creation.box()
    vertices = np.vstack((first.vertices, second.vertices + [1.0, 1.0, 0.0]))
    # glue: the second box's vertices at the shared edge become the first box's
    shared = {j + 8: i for i in range(8) for j in range(8)
              if np.allclose(first.vertices[i], second.vertices[j] + [1.0, 1.0, 0.0])}
    triangles = np.vstack((first.faces, second.faces + 8))
    triangles = np.vectorize(lambda v: shared.get(int(v), int(v)))(triangles).astype(np.int64)
    assert len(shared) == 2
    assert is_watertight(first.faces.astype(np.int64))
    assert is_watertight(triangles) is False
    assert oracle(vertices, triangles) is False


@pytest.mark.parametrize("triangles", [np.zeros((0, 3), dtype=np.int64), np.array([[0, 1, 2]])])
def test_empty_and_single_triangles_are_not(triangles: np.ndarray) -> None:
    assert is_watertight(triangles) is False
