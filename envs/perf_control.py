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


# ---- where the physics time goes, and documented solver settings ---------------------------
SOLVER_SETTINGS: dict[str, dict[str, float]] = {
    "as built (robosuite's options)": {},
    "cone pyramidal": {"cone": 0},
    "tolerance 1e-6": {"tolerance": 1e-6},
    "iterations 20": {"iterations": 20},
    "jacobian sparse": {"jacobian": 1},
    "solver CG": {"solver": 1},
}


def physics_breakdown(env: Any, seeds: list[int]) -> dict[str, float]:
    """Share of MuJoCo's ``mjTIMER_STEP`` per pipeline stage over ``substeps`` raw ``mj_step``
    from every recorded state (MuJoCo's own stage timers, enabled by a time callback)."""
    states, _ = record(env, seeds)
    m, d = env.sim.model._model, env.sim.data._data
    substeps = int(env.env.control_timestep / env.env.model_timestep)
    mujoco.set_mjcb_time(time.perf_counter)
    try:
        total = np.zeros(len(d.timer))
        for s in states:
            mujoco.mj_setState(m, d, s, _STATE)
            before = np.array([t.duration for t in d.timer])
            for _ in range(substeps):
                mujoco.mj_step(m, d)
            total += np.array([t.duration for t in d.timer]) - before
    finally:
        mujoco.set_mjcb_time(None)
    step = total[int(mujoco.mjtTimer.mjTIMER_STEP)]
    return {mujoco.mjtTimer(i).name: float(total[i] / step) for i in range(len(total))}


def solver_settings(env: Any, seeds: list[int], repeats: int = 5) -> dict[str, dict[str, float]]:
    """Raw physics per control step from the same recorded states under each of
    ``SOLVER_SETTINGS`` (MuJoCo ``<option>`` attributes), order rotating, medians."""
    states, _ = record(env, seeds)
    m, d = env.sim.model._model, env.sim.data._data
    substeps = int(env.env.control_timestep / env.env.model_timestep)
    fields = ("cone", "tolerance", "iterations", "jacobian", "solver")
    base = {f: getattr(m.opt, f) for f in fields}
    names = list(SOLVER_SETTINGS)
    secs: dict[str, list[float]] = {k: [] for k in names}
    iters: dict[str, float] = {}
    try:
        for r in range(repeats):
            for i in range(len(names)):
                name = names[(r + i) % len(names)]
                for f, v in base.items():
                    setattr(m.opt, f, v)
                for f, v in SOLVER_SETTINGS[name].items():
                    setattr(m.opt, f, v)
                total, it = 0.0, 0
                for s in states:
                    mujoco.mj_setState(m, d, s, _STATE)
                    t = time.perf_counter()
                    native_control.raw_steps(env.env, substeps)
                    total += time.perf_counter() - t
                    it += int(d.solver_niter[0])
                secs[name].append(total / len(states))
                iters[name] = it / len(states)
    finally:
        for f, v in base.items():
            setattr(m.opt, f, v)
    return {k: {"ms_per_control_step": 1e3 * statistics.median(secs[k]),
                "solver_iterations_per_step": iters[k]} for k in names}


def main(argv: list[str] | None = None) -> int:
    import argparse

    from envs import registry

    ap = argparse.ArgumentParser(description="Where a robosuite task's physics time goes.")
    ap.add_argument("--task", default="pour")
    ap.add_argument("--robot", default="Panda")
    ap.add_argument("--episodes", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    env = registry.make("robosuite", args.task, args.robot)
    seeds = [1000 + e for e in range(args.episodes)]
    shares = physics_breakdown(env, seeds)
    print(f"{args.task}/{args.robot}: share of mj_step time by MuJoCo stage timer")
    for k, v in sorted(shares.items(), key=lambda kv: -kv[1])[:10]:
        print(f"  {k:28s} {100 * v:5.1f}%")
    print("raw physics per control step under documented solver settings (medians):")
    for k, v in solver_settings(env, seeds, args.repeats).items():
        print(f"  {k:32s} {v['ms_per_control_step']:7.3f} ms, "
              f"{v['solver_iterations_per_step']:.1f} solver iterations per mj_step")
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
