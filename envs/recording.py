"""What the Rust episode recorder needs from a live task env: its static scene (once) and, per
step, the world poses of the scene's bodies and the simulation time."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from envs.scene import BodyPoser, mujoco_handles, scene_json


def task_handles(task_env: Any) -> tuple[Any, Any]:
    """The live (MjModel, MjData) of a task env (robosuite's ``env.sim`` or MetaWorld's env)."""
    for candidate in (task_env, getattr(task_env, "env", None)):
        if candidate is None:
            continue
        try:
            return mujoco_handles(candidate)
        except TypeError:
            continue
    raise TypeError(f"recording: {type(task_env).__name__} exposes no MuJoCo model/data")


class EpisodeScene:
    """``scene`` (JSON for ``SceneDescription``) and ``poses() -> (xpos, xquat, time)`` with
    xpos/xquat flattened (3 and 4 values per scene body, quaternions w, x, y, z)."""

    def __init__(self, task_env: Any) -> None:
        self.task_env = task_env
        model, _ = task_handles(task_env)
        self.scene = scene_json(model)
        self.poser = BodyPoser(json.loads(self.scene))

    def poses(self) -> tuple[np.ndarray, np.ndarray, float]:
        # robosuite may rebuild MjData on a hard reset: look the handles up every time.
        _, data = task_handles(self.task_env)
        xpos, xquat = self.poser(data)
        return xpos.reshape(-1), xquat.reshape(-1), float(data.time)
