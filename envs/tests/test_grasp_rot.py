"""grasp_rot: the grasp yaw lines the closing axis up with a face and, near another object,
picks the equivalent yaw whose closing axis points across the direction to it."""

import numpy as np
import pytest

from envs.rs_base import top_down
from envs.rs_pick import AVOID_RADIUS, grasp_rot


def _yaw_of_axis(R: np.ndarray, col: int) -> float:
    a = R[:2, col]
    return float(np.arctan2(a[1], a[0]))


def _mod(angle: float, period: float) -> float:
    """Distance of ``angle`` to the nearest multiple of ``period``."""
    return abs((angle + period / 2) % period - period / 2)


@pytest.mark.parametrize("col", [0, 1])
@pytest.mark.parametrize("obj_yaw", [0.0, 0.3, -0.7, 1.2])
def test_without_neighbour_the_smallest_turn_lines_up_a_face(col: int, obj_yaw: float) -> None:
    rot0 = top_down(np.eye(3))
    R = grasp_rot(rot0, col, np.zeros(3), obj_yaw, np.pi / 2, None)
    # the closing axis is parallel to a face normal (modulo a quarter turn for a square) ...
    assert _mod(_yaw_of_axis(R, col) - obj_yaw, np.pi / 2) < 1e-9
    # ... reached by the smallest turn about world z (at most 45 degrees), top-down kept
    turn = R @ rot0.T
    assert abs(np.arctan2(turn[1, 0], turn[0, 0])) <= np.pi / 4 + 1e-9
    np.testing.assert_allclose(R[:, 2], rot0[:, 2], atol=1e-12)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)


@pytest.mark.parametrize("direction", [0.0, 0.4, np.pi / 2, 2.5, -1.0])
def test_near_neighbour_the_closing_axis_points_across_it(direction: float) -> None:
    rot0 = top_down(np.eye(3))
    obj = np.array([0.02, -0.05, 0.82])
    d = np.array([np.cos(direction), np.sin(direction)])
    other = obj + np.array([*(0.09 * d), 0.0])
    obj_yaw = direction  # a face points at the neighbour: one closing line would hit it
    steered = grasp_rot(rot0, 0, obj, obj_yaw, np.pi / 2, [other])
    assert abs(float(steered[:2, 0] @ d)) == pytest.approx(0.0, abs=1e-9)  # across: misses
    assert _mod(_yaw_of_axis(steered, 0) - obj_yaw, np.pi / 2) < 1e-9        # still on a face


@pytest.mark.parametrize("direction", [0.0, 0.4, -0.6])
def test_steering_overrides_the_smallest_turn_when_it_points_at_the_neighbour(
        direction: float) -> None:
    rot0 = top_down(np.eye(3))  # closing axis at yaw 0: within 45 degrees of ``direction``
    obj = np.zeros(3)
    d = np.array([np.cos(direction), np.sin(direction)])
    other = np.array([*(0.09 * d), 0.0])
    plain = grasp_rot(rot0, 0, obj, direction, np.pi / 2, None)
    steered = grasp_rot(rot0, 0, obj, direction, np.pi / 2, [other])
    assert abs(float(plain[:2, 0] @ d)) == pytest.approx(1.0, abs=1e-9)    # along: would hit
    assert abs(float(steered[:2, 0] @ d)) == pytest.approx(0.0, abs=1e-9)  # across


def test_far_neighbour_and_two_finger_period_change_nothing() -> None:
    rot0 = top_down(np.eye(3))
    obj = np.zeros(3)
    far = np.array([AVOID_RADIUS + 0.01, 0.0, 0.0])
    near = np.array([0.08, 0.0, 0.0])
    np.testing.assert_allclose(grasp_rot(rot0, 0, obj, 0.0, np.pi / 2, [far]),
                               grasp_rot(rot0, 0, obj, 0.0, np.pi / 2, None))
    # period pi (a bar grasped across): only one closing line exists, nothing to choose
    np.testing.assert_allclose(grasp_rot(rot0, 0, obj, 0.0, np.pi, [near]),
                               grasp_rot(rot0, 0, obj, 0.0, np.pi, None))
