"""The pure-Python episode loop: the reference the Rust loop is measured against.

It does exactly what the Rust loop (`harness/src/sim/episode.rs`) does per step: ask the
controller, validate the action, step, accumulate, check success/errors/finite observations.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from envs.api import Expert, TaskEnv


def _finite(obs: dict[str, np.ndarray]) -> bool:
    return all(np.isfinite(v).all() for v in obs.values() if isinstance(v, np.ndarray))


def run_episode(
    env: TaskEnv, controller: Expert, seed: int, max_steps: int | None = None
) -> dict[str, Any]:
    """One seeded episode, returning the same fields as the Rust `EpisodeOutcome`."""
    t0 = time.perf_counter()
    limit = env.max_steps if max_steps is None else max_steps
    out: dict[str, Any] = {
        "success": False, "steps": 0, "return": 0.0, "progress": 0.0, "error": None,
    }
    obs = env.reset(seed)
    controller.reset(obs, seed)
    while out["steps"] < limit:
        action = controller.act(obs)
        if action.shape != (env.action_dim,) or not np.isfinite(action).all():
            out["error"] = "controller: bad action"
            break
        obs, reward, done, info = env.step(action)
        out["steps"] += 1
        out["return"] += reward
        out["progress"] = max(out["progress"], float(info.get("progress", 0.0)))
        if info.get("error") is not None:
            out["error"] = f"simulator: {info['error']}"
            break
        if not _finite(obs):
            out["error"] = "simulator: non-finite observation"
            break
        if info.get("success", False):
            out["success"] = True
            out["progress"] = 1.0
            break
        if done:
            break
    out["wall_s"] = time.perf_counter() - t0
    return out
