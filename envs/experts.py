"""Scripted waypoint experts for the robosuite tasks (privileged object state).

An expert is a list of waypoints planned at ``reset`` from the true object state (a waypoint's
target may also be a function evaluated each step). Each step it drives the grip site toward the
current waypoint with a PI position controller and a P orientation controller through the 7-D
OSC_POSE action, commands the waypoint's gripper state, and moves on when the target is reached
(and the waypoint's hold steps have elapsed) or its step budget ran out.

Parameters (``params`` dict; the defaults are the clean expert; unknown keys are an error):
  speed          float, 1.0   scale of the maximum commanded end-effector displacement per step
                              (1.0 = 5 cm, the full OSC range; careful segments use less)
  noise          float, 0.0   std of Gaussian noise added to every action's 6 arm components
  grasp_offset   [x, y, z], 0 metres added to every grasp point (a systematic grasp error)
  pause_prob     float, 0.0   probability, at each waypoint change, of pausing (zero motion)
  pause_len      int, 10      length of such a pause in control steps
  approach_height float, 0.10 height of the pre-grasp / pre-place point above the target (m)
  gripper_delay  int, 0       extra steps the gripper command lags behind the waypoint change
  detour         float, 0.0   lateral size (m) of a random detour inserted in transport moves
  seed-driven randomness: ``Expert.reset(obs, seed)`` seeds the noise, pauses and detour sides.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from envs.api import Obs
from envs.rotations import mat_to_rotvec, quat_xyzw_to_mat

DEFAULTS: dict[str, Any] = {
    "speed": 1.0, "noise": 0.0, "grasp_offset": (0.0, 0.0, 0.0), "pause_prob": 0.0,
    "pause_len": 10, "approach_height": 0.10, "gripper_delay": 0, "detour": 0.0,
}
MAX_STEP = 0.05  # cap of the commanded displacement per step at speed 1.0 (full OSC range)


def parse_params(params: dict[str, Any] | None) -> dict[str, Any]:
    p = dict(DEFAULTS)
    params = dict(params or {})
    bad = sorted(set(params) - set(DEFAULTS))
    if bad:
        raise ValueError(f"unknown expert parameter(s) {', '.join(bad)}; known: "
                         f"{', '.join(DEFAULTS)}")
    p.update(params)
    p["grasp_offset"] = np.asarray(p["grasp_offset"], dtype=np.float64).reshape(3)
    for k in ("speed", "noise", "pause_prob", "approach_height", "detour"):
        p[k] = float(p[k])
    for k in ("pause_len", "gripper_delay"):
        p[k] = int(p[k])
    if p["speed"] <= 0:
        raise ValueError("expert speed must be positive")
    if not 0.0 <= p["pause_prob"] <= 1.0:
        raise ValueError("expert pause_prob must be in [0, 1]")
    if p["noise"] < 0 or p["pause_len"] < 0 or p["gripper_delay"] < 0 or p["detour"] < 0:
        raise ValueError("expert noise, pause_len, gripper_delay and detour must be >= 0")
    return p


Target = np.ndarray | Callable[[], np.ndarray]


@dataclass
class Waypoint:
    pos: Target                  # grip-site goal in the world frame
    grip: float                  # -1 open, +1 closed
    rot: Target | None = None    # goal rotation matrix of the grip site; None: keep the last
    tol: float = 0.01            # position tolerance (m)
    rot_tol: float = 0.08        # orientation tolerance (rad)
    hold: int = 0                # steps to stay once reached (gripper actuation, settling)
    max_steps: int = 120         # step budget; the expert moves on when it runs out
    max_speed: float = 1.0       # cap on speed for this waypoint (fraction of MAX_STEP)


def detour_point(a: np.ndarray, b: np.ndarray, size: float, rng: np.random.Generator) -> np.ndarray:
    """Midpoint of a -> b pushed sideways (horizontally, perpendicular to the move) by ``size``."""
    mid = (a + b) / 2
    d = b - a
    perp = np.array([-d[1], d[0], 0.0])
    n = np.linalg.norm(perp)
    perp = np.array([1.0, 0.0, 0.0]) if n < 1e-9 else perp / n
    return mid + perp * size * (1.0 if rng.random() < 0.5 else -1.0)


class WaypointExpert:
    """Follows ``plan_fn(expert) -> list[Waypoint]`` on a ``RobosuiteTask``."""

    kp = 1.0
    ki = 0.05
    krot = 1.0

    def __init__(self, task: Any, plan_fn: Callable[[WaypointExpert], list[Waypoint]],
                 params: dict[str, Any] | None) -> None:
        self.task = task
        self.plan_fn = plan_fn
        self.p = parse_params(params)
        self.rng = np.random.default_rng(0)
        self.plan: list[Waypoint] = []

    def reset(self, obs: Obs, seed: int) -> None:
        self.rng = np.random.default_rng([int(seed), 7])
        self.plan = self.plan_fn(self)
        self.i = 0
        self.k = 0
        self.held = 0
        self.integral = np.zeros(3)
        self.pause = 0
        self.grip = -1.0
        self.grip_cmd = -1.0
        self.grip_lag = 0
        self.rot: np.ndarray = self.plan[0].rot if isinstance(self.plan[0].rot, np.ndarray) \
            else self.task.eef_rot()

    def _advance(self) -> None:
        self.i += 1
        self.k = 0
        self.held = 0
        self.integral[:] = 0.0
        if self.p["pause_prob"] > 0 and self.rng.random() < self.p["pause_prob"]:
            self.pause = self.p["pause_len"]

    def act(self, obs: Obs) -> np.ndarray:
        a = np.zeros(7)
        if self.i >= len(self.plan):
            a[6] = self.grip
            return a
        wp = self.plan[self.i]
        # gripper command, lagged by gripper_delay steps after a change
        if wp.grip != self.grip_cmd:
            self.grip_cmd = wp.grip
            self.grip_lag = self.p["gripper_delay"]
        if self.grip_lag > 0:
            self.grip_lag -= 1
        else:
            self.grip = self.grip_cmd
        a[6] = self.grip
        if self.pause > 0:
            self.pause -= 1
            return a
        target = wp.pos() if callable(wp.pos) else wp.pos
        if wp.rot is not None:
            self.rot = wp.rot() if callable(wp.rot) else wp.rot
        eef = np.asarray(obs["eef_pos"], dtype=np.float64)
        R = quat_xyzw_to_mat(obs["eef_quat"])
        err = target - eef
        self.integral = np.clip(self.integral + err, -0.3, 0.3)
        move = self.kp * err + self.ki * self.integral
        cap = MAX_STEP * self.p["speed"] * wp.max_speed
        n = np.linalg.norm(move)
        if n > cap:
            move *= cap / n
        a[:3] = move / 0.05
        rerr = mat_to_rotvec(self.rot @ R.T)
        a[3:6] = np.clip(self.krot * rerr / 0.5, -0.6, 0.6)
        if self.p["noise"] > 0:
            a[:6] += self.rng.normal(0.0, self.p["noise"], 6)
        a[:6] = np.clip(a[:6], -1.0, 1.0)
        self.k += 1
        reached = np.linalg.norm(err) < wp.tol and np.linalg.norm(rerr) < wp.rot_tol \
            and self.grip == self.grip_cmd
        if reached:
            self.held += 1
        if (reached and self.held > wp.hold) or self.k >= wp.max_steps:
            self._advance()
        return a

    @property
    def done(self) -> bool:
        return self.i >= len(self.plan)


def yaw_rot(angle: float) -> np.ndarray:
    return Rotation.from_euler("z", angle).as_matrix()


def align_yaw(R: np.ndarray, axis_world: np.ndarray, want: np.ndarray, period: float) -> np.ndarray:
    """R rotated about world z so that ``axis_world`` (horizontal part) lines up with ``want``
    modulo ``period`` (pi for a two-finger gripper, pi/2 to grasp a square)."""
    cur = np.arctan2(axis_world[1], axis_world[0])
    tgt = np.arctan2(want[1], want[0])
    d = (tgt - cur + period / 2) % period - period / 2
    return yaw_rot(d) @ R


class InHandOffset:
    """Where an object sits in the hand: ``eef - object - rel``, updated only while its norm is
    below ``max_off`` (really held) and ``gate()`` holds; otherwise the last value (``start``
    before any). Plans add it to transport targets so the object, not the hand,
    lands on target."""

    def __init__(self, task: Any, obj_pos: Callable[[], np.ndarray], rel: np.ndarray,
                 start: np.ndarray, max_off: float = 0.05,
                 gate: Callable[[], bool] | None = None) -> None:
        self.task, self.obj_pos, self.rel = task, obj_pos, rel
        self.max_off, self.gate = max_off, gate
        self.off = np.asarray(start, dtype=np.float64).copy()

    def __call__(self) -> np.ndarray:
        off = self.task.eef_pos() - self.obj_pos() - self.rel
        if np.linalg.norm(off) < self.max_off and (self.gate is None or self.gate()):
            self.off = off
        return self.off
