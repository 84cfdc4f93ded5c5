"""The gymnasium wrappers (envs/gym_env.py): gymnasium's own checker, the same episodes as the
task envs bench runs, truncation at the step limit, ids for every task."""

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import envs.gym_env as gym_env
from envs import registry

ROOT = Path(__file__).resolve().parents[2]

_CHECK = """
import logging, warnings
warnings.filterwarnings("ignore"); logging.disable(logging.WARNING)
import gymnasium as gym
from gymnasium.utils.env_checker import check_env
import envs.gym_env
env = gym.make({gid!r}, horizon=30)
check_env(env.unwrapped)  # raises on a failed check; also renders (render_mode rgb_array)
img = env.unwrapped.spec.make(render_mode="rgb_array", render_size=64)
img.reset(seed=3)
frame = img.render()
assert frame.shape == (64, 64, 3) and frame.dtype.name == "uint8" and frame.std() > 1, frame.shape
print("ok")
"""


@pytest.mark.parametrize("gid", ["PyramidBench/Stack-v0", "PyramidBench/MetaWorld-DrawerOpenV3-v0"])
def test_gymnasium_env_checker_passes(gid: str) -> None:
    """gymnasium.utils.env_checker.check_env on one task per suite, rendering included (in a
    child process: the GL backend must be chosen before mujoco is imported)."""
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin",
           "MUJOCO_GL": os.environ.get("MUJOCO_GL") or "egl"}
    out = subprocess.run([sys.executable, "-c", _CHECK.format(gid=gid)], cwd=ROOT,
                         capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-2000:]


def _task_episode(suite: str, task: str, robot: str, seed: int, horizon: int | None,
                  controller: str | None = None) -> dict:
    """One expert episode on the bare task env, stopped the way bench's loop stops it."""
    opts: dict = {"horizon": horizon} if horizon else {}
    if controller:
        opts["controller"] = controller
    env = registry.make(suite, task, robot, **opts)
    try:
        obs = env.reset(seed)
        ex = env.expert()
        ex.reset(obs, seed)
        states, actions, rewards = [obs["state"].copy()], [], []
        info: dict = {}
        for _ in range(env.max_steps):
            a = ex.act(obs)
            obs, r, done, info = env.step(a)
            states.append(obs["state"].copy())
            actions.append(np.asarray(a).copy())
            rewards.append(r)
            if info.get("success") or info.get("error") or done:
                break
    finally:
        env.close()
    return {"states": states, "actions": actions, "rewards": rewards, "info": info}


CASES = [("robosuite", "stack", "Panda", None, None), ("robosuite", "drawer", "UR5e", None, None),
         ("robosuite", "drawer", "UR5e", None, "robosuite"),
         ("metaworld", "pick-place-v3", "Sawyer", None, None),
         ("robosuite", "pick_place", "Jaco", 25, None)]


@pytest.mark.parametrize(("suite", "task", "robot", "horizon", "controller"), CASES)
def test_gym_episode_equals_the_task_env_episode(suite: str, task: str, robot: str,
                                                 horizon: int | None,
                                                 controller: str | None) -> None:
    seed = 4_611_686_018_427_387_905  # a 63-bit seed, as bench's trial seeds are
    ref = _task_episode(suite, task, robot, seed, horizon, controller)
    env = gym.make(gym_env.env_id(suite, task), robot=robot, horizon=horizon,
                   controller=controller)
    if controller:
        assert env.unwrapped.task_env.controller == controller  # passed through unchanged
    try:
        obs, info = env.reset(seed=seed)
        assert info == {"success": False, "progress": 0.0, "seed": seed}
        assert env.observation_space.contains(obs)
        ex = env.unwrapped.expert()
        raw = env.unwrapped.task_env
        ex.reset({**obs}, seed)
        states = [obs["state"]]
        terminated = truncated = False
        n = 0
        while not (terminated or truncated):
            a = ex.act(obs)
            np.testing.assert_array_equal(a, ref["actions"][n])
            obs, r, terminated, truncated, info = env.step(a)
            assert r == ref["rewards"][n]
            states.append(obs["state"])
            n += 1
        assert raw.t == n
    finally:
        env.close()
    assert len(states) == len(ref["states"])
    for got, want in zip(states, ref["states"], strict=True):
        np.testing.assert_array_equal(got, want)  # bitwise
    assert info["success"] == ref["info"]["success"]
    assert info["progress"] == ref["info"]["progress"]
    assert 0.0 <= info["progress"] <= 1.0
    assert terminated == bool(ref["info"]["success"]), "terminated = success here (no errors)"
    if truncated:
        assert n == (horizon or registry.make(suite, task, robot).max_steps)
    if (suite, robot) == ("robosuite", "Panda"):  # the clean Panda expert solves Stack (docs)
        assert terminated and info["success"]
    if horizon == 25:  # Jaco needs far more than 25 steps to pick: the limit truncates
        assert truncated and not terminated and not info["success"]


def test_unseeded_resets_follow_the_first_seed_and_flat_state_mode() -> None:
    env = gym.make("PyramidBench/MetaWorld-DrawerOpenV3-v0", obs_mode="state")
    try:
        assert env.observation_space.shape == (40,)
        o0, i0 = env.reset(seed=5)
        seeds_a = [env.reset()[1]["seed"] for _ in range(3)]
        o1, _ = env.reset(seed=5)
        seeds_b = [env.reset()[1]["seed"] for _ in range(3)]
        np.testing.assert_array_equal(o0, o1)
        assert seeds_a == seeds_b and len(set(seeds_a)) == 3 and i0["seed"] == 5
        with pytest.raises(RuntimeError, match="reset"):
            env.unwrapped._over = True
            env.step(np.zeros(4))
    finally:
        env.close()


def test_every_registry_task_has_an_id_and_bad_options_are_named() -> None:
    ids = gym_env.env_ids()
    want = {(s, t) for s in registry.suites() for t in registry.tasks(s)}
    assert set(ids.values()) == want and len(ids) == len(want)
    assert all(gid in gym.registry for gid in ids)
    assert gym_env.env_id("robosuite", "pick_place") == "PyramidBench/PickPlace-v0"
    assert gym_env.env_id("metaworld", "bin-picking-v3") == "PyramidBench/MetaWorld-BinPickingV3-v0"
    with pytest.raises(ValueError, match="obs_mode"):
        gym.make("PyramidBench/Stack-v0", obs_mode="pixels")
    with pytest.raises(ValueError, match="bogus"):
        gym.make("PyramidBench/Stack-v0", controller="bogus")
    with pytest.raises(ValueError, match="Baxter"):
        gym.make("PyramidBench/Stack-v0", robot="Baxter")
