"""The cost of one control step on each path, on identical states: what ``bench perf env
--controller`` compares.

``record`` runs seeded scripted-expert episodes (native path) and keeps, at every control step,
the full physics state and the expert's action. ``step_costs`` then restores each state and times
one control step three ways: raw physics (``substeps`` bare ``mj_step`` calls from Rust, no
controller), the native control step, and robosuite's own ``env.step``; the order of the three
rotates across repetitions and medians are returned. It also reports where the physics time goes:
contacts and constraint-solver iterations (sampled after each control step's last substep).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from envs import native_control

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def record(env: Any, seeds: list[int]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Integration states and expert actions at every control step of ``seeds``' episodes."""
    m, d = env.sim.model._model, env.sim.data._data
    size = mujoco.mj_stateSize(m, _STATE)
    states: list[np.ndarray] = []
    actions: list[np.ndarray] = []
    for seed in seeds:
        obs = env.reset(int(seed))
        expert = env.expert()
        expert.reset(obs, int(seed))
        for _ in range(env.max_steps):
            s = np.empty(size)
            mujoco.mj_getState(m, d, s, _STATE)
            a = np.clip(np.asarray(expert.act(obs), dtype=np.float64), -1.0, 1.0)
            states.append(s)
            actions.append(a)
            obs, _, done, info = env.step(a)
            if done or info.get("error"):
                break
    return states, actions


def step_costs(env: Any, seeds: list[int], repeats: int = 3) -> dict[str, Any]:
    """Median seconds per control step of raw physics, the native step and robosuite's step
    from the same recorded states, plus contacts and solver iterations per mj_step."""
    if env.controller != "native":
        raise ValueError("step_costs needs an env built with controller='native'")
    states, actions = record(env, seeds)
    m, d = env.sim.model._model, env.sim.data._data
    substeps = int(env.env.control_timestep / env.env.model_timestep)
    native = env._native
    paths: dict[str, Callable[[np.ndarray], None]] = {
        "raw": lambda a: native_control.raw_steps(env.env, substeps),
        "native": native.step,
        "robosuite": lambda a: env.env.step(a),
    }
    names = list(paths)
    per_step: dict[str, list[float]] = {k: [] for k in names}
    ncon = niter = 0
    for r in range(repeats):
        for i in range(len(names)):
            name = names[(r + i) % len(names)]
            fn = paths[name]
            total = 0.0
            for s, a in zip(states, actions, strict=True):
                mujoco.mj_setState(m, d, s, _STATE)
                mujoco.mj_forward(m, d)
                t = time.perf_counter()
                fn(a)
                total += time.perf_counter() - t
                if r == 0 and name == "raw":
                    ncon += int(d.ncon)
                    niter += int(d.solver_niter[0])
            per_step[name].append(total / max(len(states), 1))
    n = max(len(states), 1)
    return {
        "control_steps": len(states),
        "substeps": substeps,
        "seconds_per_step": {k: statistics.median(v) for k, v in per_step.items()},
        "contacts_per_step": ncon / n,
        "solver_iterations_per_step": niter / n,
    }
