"""Rotation conversions on the per-step paths (observations, the scripted experts), done by
MuJoCo's C functions: scipy's ``Rotation`` costs about 0.1-0.2 ms per call against ~2 us here,
which was a tenth of a policy step. Same conventions as scipy (quaternions x, y, z, w; rotation
vectors = axis * angle, angle in [0, pi]); ``envs/tests/test_rotations.py`` checks them against
scipy itself.
"""

from __future__ import annotations

import mujoco
import numpy as np

Q_REF = np.array([np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0])
"""The reference orientation (x, y, z, w) whose hemisphere fixes a quaternion's sign: the gripper
pointing straight down, yaw 45 deg (the home orientation of Panda, IIWA, Jaco, Kinova3 and, within
3 deg, UR5e). ``w >= 0`` was the convention before: top-down grasps have w ~ 0, so the sign of
(x, y, z, w) flipped between robots and inside episodes (45% of the corpus frames in the other
hemisphere, 9,000 flips inside episodes)."""


def mat_to_quat_xyzw(rot: np.ndarray) -> np.ndarray:
    """The unit quaternion (x, y, z, w) of a 3x3 rotation matrix, in the hemisphere of ``Q_REF``
    (``q . Q_REF >= 0``): continuous over every orientation less than 180 deg from the top-down
    reference, so over the grasps these tasks make (the sign flips only for a gripper turned to
    point up or yawed 90 deg past the reference)."""
    wxyz = np.empty(4)
    mujoco.mju_mat2Quat(wxyz, np.ascontiguousarray(rot, dtype=np.float64).reshape(9))
    q = np.array([wxyz[1], wxyz[2], wxyz[3], wxyz[0]])
    return -q if q @ Q_REF < 0 else q


def quat_xyzw_to_mat(quat: np.ndarray) -> np.ndarray:
    """The 3x3 rotation matrix of a quaternion (x, y, z, w); normalised first, as scipy does."""
    q = np.asarray(quat, dtype=np.float64).reshape(4)
    n = np.linalg.norm(q)
    if not np.isfinite(n) or n == 0.0:
        raise ValueError(f"quaternion {q} has no rotation")
    wxyz = np.array([q[3], q[0], q[1], q[2]]) / n
    out = np.empty(9)
    mujoco.mju_quat2Mat(out, wxyz)
    return out.reshape(3, 3)


def mat_to_rotvec(rot: np.ndarray) -> np.ndarray:
    """The rotation vector (axis * angle, angle in [0, pi]) of a 3x3 rotation matrix."""
    wxyz = np.empty(4)
    mujoco.mju_mat2Quat(wxyz, np.ascontiguousarray(rot, dtype=np.float64).reshape(9))
    if wxyz[0] < 0:
        wxyz = -wxyz
    out = np.empty(3)
    mujoco.mju_quat2Vel(out, wxyz, 1.0)
    return out
