"""envs.rotations against scipy's Rotation, the reference it replaces on the per-step paths."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from envs.rotations import mat_to_quat_xyzw, mat_to_rotvec, quat_xyzw_to_mat


def _rotations() -> list[Rotation]:
    rs = list(Rotation.random(500, random_state=7))
    # Near-identity, quarter turns and angles close to pi, where conversions branch.
    for axis in np.eye(3):
        for angle in (0.0, 1e-9, np.pi / 2, np.pi - 1e-6):
            rs.append(Rotation.from_rotvec(axis * angle))
    return rs


def test_matrix_to_quaternion_matches_scipy_with_w_non_negative() -> None:
    for r in _rotations():
        want = r.as_quat()
        if want[3] < 0:
            want = -want
        got = mat_to_quat_xyzw(r.as_matrix())
        np.testing.assert_allclose(got, want, atol=1e-12)
        assert got[3] >= 0


def test_quaternion_to_matrix_matches_scipy_and_normalises() -> None:
    for r in _rotations():
        q = r.as_quat()
        np.testing.assert_allclose(quat_xyzw_to_mat(q), r.as_matrix(), atol=1e-12)
        np.testing.assert_allclose(quat_xyzw_to_mat(3.0 * q), r.as_matrix(), atol=1e-12)
    with pytest.raises(ValueError, match="no rotation"):
        quat_xyzw_to_mat(np.zeros(4))


def test_rotation_vector_matches_scipy() -> None:
    for r in _rotations():
        np.testing.assert_allclose(mat_to_rotvec(r.as_matrix()), r.as_rotvec(), atol=1e-9)
