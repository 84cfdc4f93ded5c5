"""A tiny pure-numpy TaskEnv honouring envs/api.py, for testing the collection code.

A point "end effector" reaches an object, closes its gripper (which attaches the object when
close enough), and carries it to a goal. ``physics`` options: ``mass_scale`` divides how far an
action moves the point (a heavier arm/object), ``size_scale`` moves the grasp point (a larger
object is grasped higher); both are invisible in the state, as in a mis-calibrated simulator.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from envs.api import OBJECT_DIM, STATE_DIM, Obs

STEP_M = 0.05  # metres per unit action
GRASP_TOL = 0.015


class FakeExpert:
    """State-feedback expert; with noise 0 its action is a pure function of the state."""

    def __init__(self, params: dict[str, Any] | None) -> None:
        p = params or {}
        self.speed = float(p.get("speed", 1.0))
        self.noise = float(p.get("noise", 0.0))
        self.grasp_offset = float(np.asarray(p.get("grasp_offset", [0.0])).reshape(-1)[0])
        self.rng = np.random.default_rng(0)

    def reset(self, obs: Obs, seed: int) -> None:
        self.rng = np.random.default_rng(seed + 1)

    def act(self, obs: Obs) -> np.ndarray:
        a = clean_action(obs["state"], self.speed, self.grasp_offset)
        if self.noise > 0:
            a[:6] += self.rng.normal(0.0, self.noise, size=6)
        return np.clip(a, -1.0, 1.0)


def clean_action(state: np.ndarray, speed: float = 1.0, grasp_offset: float = 0.0) -> np.ndarray:
    s = np.asarray(state, dtype=np.float64)
    pos, grip, obj, goal, attached = s[0:3], s[7], s[8:11], s[11:14], s[14] > 0.5
    a = np.zeros(7)
    if attached:
        a[:3] = np.clip(10.0 * speed * (goal - pos), -1, 1)
        a[6] = 1.0
        return a
    target = obj + np.array([grasp_offset, 0.0, 0.0])
    err = target - pos
    if np.linalg.norm(err) > 0.01:
        a[:3] = np.clip(10.0 * speed * err, -1, 1)
        a[6] = -1.0
    else:
        a[6] = 1.0 if grip > 0.0 else -1.0
    return a


class FakeEnv:
    suite = "robosuite"
    action_dim = 7

    def __init__(self, task: str, robot: str, max_steps: int = 80, **options: Any) -> None:
        self.task = task
        self.robot = robot
        self.max_steps = max_steps
        phys = options.get("physics") or {}
        self.mass_scale = float(phys.get("mass_scale", 1.0))
        self.size_scale = float(phys.get("size_scale", 1.0))
        self.steps = 0
        self.closed = False

    def _obs(self) -> Obs:
        obj = np.zeros(OBJECT_DIM)
        obj[0:3] = self.obj
        obj[3:6] = self.goal
        obj[6] = 1.0 if self.attached else 0.0
        state = np.concatenate([self.pos, [0, 0, 0, 1.0], [self.grip], obj])
        assert state.shape == (STATE_DIM,)
        return {
            "state": state,
            "eef_pos": self.pos.copy(),
            "eef_quat": np.array([0, 0, 0, 1.0]),
            "gripper": np.array([self.grip]),
            "object": obj,
        }

    def reset(self, seed: int) -> Obs:
        rng = np.random.default_rng(seed)
        self.pos = np.array([0.0, 0.0, 0.2])
        self.obj = np.concatenate([rng.uniform(-0.15, 0.15, 2), [0.02]])
        self.goal = np.concatenate([rng.uniform(-0.15, 0.15, 2), [0.15]])
        self.grip = 1.0
        self.attached = False
        self.steps = 0
        return self._obs()

    def step(self, action: np.ndarray) -> tuple[Obs, float, bool, dict[str, Any]]:
        a = np.clip(np.asarray(action, dtype=np.float64), -1, 1)
        self.pos = self.pos + a[:3] * STEP_M / self.mass_scale
        self.grip = float(np.clip(self.grip - 0.4 * a[6], 0.0, 1.0))
        grasp_point = self.obj + np.array([0.0, 0.0, 0.01 * (self.size_scale - 1.0)])
        if not self.attached and self.grip <= 0.0:
            self.attached = bool(np.linalg.norm(self.pos - grasp_point) < GRASP_TOL)
        if self.attached:
            if self.grip > 0.5:
                self.attached = False
            else:
                self.obj = self.pos.copy()
        self.steps += 1
        success = bool(self.attached and np.linalg.norm(self.obj - self.goal) < 0.02)
        done = success or self.steps >= self.max_steps
        progress = 1.0 if success else (0.5 if self.attached else 0.0)
        return self._obs(), float(success), done, {"success": success, "progress": progress}

    def expert(self, params: dict[str, Any] | None = None) -> FakeExpert:
        return FakeExpert(params)

    def close(self) -> None:
        pass


class MakeCounter:
    """``make_env`` for tests: builds FakeEnvs and records every call."""

    def __init__(self, fail_after: int | None = None) -> None:
        self.calls: list[tuple[str, str, str, dict[str, Any]]] = []
        self.fail_after = fail_after

    def __call__(self, suite: str, task: str, robot: str, **options: Any) -> FakeEnv:
        if self.fail_after is not None and len(self.calls) >= self.fail_after:
            raise KeyboardInterrupt("simulated kill")
        self.calls.append((suite, task, robot, options))
        return FakeEnv(task, robot, **options)
