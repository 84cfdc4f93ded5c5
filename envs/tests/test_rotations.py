"""envs.rotations against scipy's Rotation, the reference it replaces on the per-step paths."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from envs.rotations import Q_REF, mat_to_quat_xyzw, mat_to_rotvec, quat_xyzw_to_mat


def _rotations() -> list[Rotation]:
    rs = list(Rotation.random(500, random_state=7))
    # Near-identity, quarter turns and angles close to pi, where conversions branch.
    for axis in np.eye(3):
        for angle in (0.0, 1e-9, np.pi / 2, np.pi - 1e-6):
            rs.append(Rotation.from_rotvec(axis * angle))
    return rs


def test_matrix_to_quaternion_matches_scipy_in_the_top_down_hemisphere() -> None:
    for r in _rotations():
        want = r.as_quat()
        if want @ Q_REF < 0:
            want = -want
        got = mat_to_quat_xyzw(r.as_matrix())
        np.testing.assert_allclose(got, want, atol=1e-12)
        assert got @ Q_REF >= 0


def _top_down(yaw: float, tilt: float = 0.0) -> np.ndarray:
    """The gripper pointing down (a half turn about x), yawed about the world z, tilted about y."""
    return (Rotation.from_euler("z", yaw) * Rotation.from_euler("y", tilt)
            * Rotation.from_euler("x", np.pi)).as_matrix()


def test_quaternions_of_top_down_grasps_are_continuous_within_90_degrees_of_the_reference() -> None:
    # Yaw swept across +-89 deg around the reference's 45 deg, with small tilts: neighbouring
    # orientations (0.5 deg apart) get neighbouring quaternions, no sign flip. Under the old
    # w >= 0 convention the same sweep flips sign (w crosses 0 at every top-down grasp).
    for tilt in (-0.1, 0.0, 0.1):
        yaws = np.deg2rad(45.0 + np.arange(-89.0, 89.5, 0.5))
        qs = np.stack([mat_to_quat_xyzw(_top_down(y, tilt)) for y in yaws])
        steps = np.linalg.norm(np.diff(qs, axis=0), axis=1)
        assert steps.max() < 0.01, steps.max()
        old = np.where(qs[:, 3:4] < 0, -qs, qs)
        assert tilt == 0.0 or np.linalg.norm(np.diff(old, axis=0), axis=1).max() > 1.0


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
