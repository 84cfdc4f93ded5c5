"""Measure scripted-expert success and speed per (suite, task, robot).

    python -m envs.check --episodes 10 --suite robosuite --tasks pick_place,drawer --robots Panda
    python -m envs.check --episodes 10 --suite metaworld

Prints one line per pair: success rate, mean steps of successful episodes, mean final progress,
control steps per second (expert included), and simulator errors. Seeds are 0..N-1 (+ --seed0).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
import warnings
from typing import Any

import numpy as np


def run_pair(suite: str, task: str, robot: str, episodes: int, seed0: int,
             expert_params: dict[str, Any] | None = None, verbose: bool = False) -> dict[str, Any]:
    from envs import registry

    env = registry.make(suite, task, robot)
    succ, steps_ok, prog, errors, total = 0, [], [], 0, 0
    t0 = time.perf_counter()
    try:
        for ep in range(episodes):
            seed = seed0 + ep
            obs = env.reset(seed)
            ex = env.expert(expert_params)
            ex.reset(obs, seed)
            info: dict[str, Any] = {"success": False, "progress": 0.0}
            n = 0
            done = False
            while not done:
                obs, _, done, info = env.step(ex.act(obs))
                n += 1
            total += n
            errors += "error" in info
            prog.append(float(info["progress"]))
            if info["success"]:
                succ += 1
                steps_ok.append(n)
            if verbose:
                print(f"  seed {seed}: success={info['success']} progress={info['progress']:.2f} "
                      f"steps={n}{' error=' + info['error'] if 'error' in info else ''}",
                      flush=True)
    finally:
        env.close()
    dt = time.perf_counter() - t0
    return {"suite": suite, "task": task, "robot": robot, "episodes": episodes,
            "success": succ / episodes, "steps_ok": float(np.mean(steps_ok)) if steps_ok else 0.0,
            "progress": float(np.mean(prog)), "steps_per_s": total / dt, "errors": errors,
            "max_steps": env.max_steps}


def main(argv: list[str] | None = None) -> int:
    warnings.filterwarnings("ignore")
    logging.disable(logging.WARNING)
    ap = argparse.ArgumentParser(prog="python -m envs.check", description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--suite", default="robosuite")
    ap.add_argument("--tasks", default="", help="comma-separated (default: all of the suite)")
    ap.add_argument("--robots", default="", help="comma-separated (default: all of the task)")
    ap.add_argument("--seed0", type=int, default=0)
    ap.add_argument("--verbose", action="store_true")
    a = ap.parse_args(argv)
    if a.episodes <= 0:
        print("check: --episodes must be positive", file=sys.stderr)
        return 2

    from envs import registry

    try:
        tasks = [t for t in a.tasks.split(",") if t] or registry.tasks(a.suite)
        print(f"{'task':<16}{'robot':<9}{'success':>8}{'steps':>7}{'prog':>6}{'steps/s':>9}"
              f"{'err':>5}  (episodes={a.episodes})", flush=True)
        for t in tasks:
            robots = [r for r in a.robots.split(",") if r] or registry.robots(a.suite, t)
            for r in robots:
                res = run_pair(a.suite, t, r, a.episodes, a.seed0, verbose=a.verbose)
                print(f"{t:<16}{r:<9}{res['success']:>8.0%}{res['steps_ok']:>7.0f}"
                      f"{res['progress']:>6.2f}{res['steps_per_s']:>9.0f}{res['errors']:>5}",
                      flush=True)
    except ValueError as e:
        print(f"check: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
