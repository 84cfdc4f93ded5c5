"""Raw physics on the states a control path visits: what ``bench perf env --controller`` compares
the native and robosuite control steps against.

``record_states`` runs seeded scripted-expert episodes and keeps the full physics state (and the
actuator commands) at the start of every control step; ``raw_physics`` then times, from each of
those states, ``substeps`` bare ``mj_step`` calls made from Rust (no controller, no Python per
substep) and reports where the physics time goes: contacts and constraint-solver iterations per
``mj_step``.
"""

from __future__ import annotations

import time
from typing import Any

import mujoco
import numpy as np

from envs import native_control

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def record_states(env: Any, seeds: list[int]) -> list[np.ndarray]:
    """Full integration states at every control step of the experts' episodes on ``seeds``."""
    m, d = env.sim.model._model, env.sim.data._data
    size = mujoco.mj_stateSize(m, _STATE)
    states: list[np.ndarray] = []
    for seed in seeds:
        obs = env.reset(int(seed))
        expert = env.expert()
        expert.reset(obs, int(seed))
        for _ in range(env.max_steps):
            s = np.empty(size)
            mujoco.mj_getState(m, d, s, _STATE)
            states.append(s)
            obs, _, done, info = env.step(expert.act(obs))
            if done or info.get("error"):
                break
    return states


def raw_physics(env: Any, seeds: list[int], repeats: int = 1) -> dict[str, Any]:
    """Times ``substeps`` raw ``mj_step`` calls from each recorded state; one control step's
    worth of physics per state. Returns control steps, seconds per repetition, and the mean
    contacts and solver iterations per ``mj_step``."""
    states = record_states(env, seeds)
    m, d = env.sim.model._model, env.sim.data._data
    substeps = int(env.env.control_timestep / env.env.model_timestep)
    secs: list[float] = []
    ncon = niter = 0
    for r in range(repeats):
        total = 0.0
        for s in states:
            mujoco.mj_setState(m, d, s, _STATE)
            t = time.perf_counter()
            native_control.raw_steps(env.env, substeps)
            total += time.perf_counter() - t
            if r == 0:
                ncon += int(d.ncon)
                niter += int(d.solver_niter[0])
        secs.append(total)
    n = max(len(states), 1)
    return {
        "control_steps": len(states),
        "substeps": substeps,
        "secs": secs,
        "contacts_per_step": ncon / n,
        "solver_iterations_per_step": niter / n,
    }
