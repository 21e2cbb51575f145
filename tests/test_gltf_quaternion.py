"""The GLB writer's rotation quaternions against scipy's ``Rotation`` (the oracle)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from service.exchange.gltf import quaternion


def _agree(matrix: np.ndarray) -> None:
    ours = quaternion(matrix)
    expected = Rotation.from_matrix(matrix).as_quat()
    assert np.linalg.norm(ours) == pytest.approx(1.0, abs=1e-15)
    # q and -q are the same rotation
    assert min(np.abs(ours - expected).max(), np.abs(ours + expected).max()) < 1e-14
    assert np.abs(Rotation.from_quat(ours).as_matrix() - matrix).max() < 1e-14


def test_random_rotations_match_scipy() -> None:
    for matrix in Rotation.random(2000, random_state=np.random.default_rng(7)).as_matrix():
        _agree(matrix)


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("angle", [0.0, 1e-9, np.pi / 2, np.pi - 1e-9, np.pi, -np.pi / 2])
def test_each_branch_of_the_method(axis: int, angle: float) -> None:
    # half turns make the trace -1 and pick each diagonal branch; small angles the trace branch
    vector = np.zeros(3)
    vector[axis] = angle
    _agree(Rotation.from_rotvec(vector).as_matrix())
    _agree(Rotation.from_rotvec(angle * np.array([1.0, 1.0, 1.0]) / np.sqrt(3.0)).as_matrix())
