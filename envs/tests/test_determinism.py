"""Same (suite, task, robot, seed) -> bitwise-identical observation streams."""

import hashlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from envs import registry

STEPS = 30
ROOT = Path(__file__).resolve().parents[2]


def stream(env, seed: int, steps: int = STEPS) -> list[np.ndarray]:  # noqa: ANN001
    obs = env.reset(seed)
    ex = env.expert()
    ex.reset(obs, seed)
    out = [obs["state"].copy()]
    for _ in range(steps):
        obs, _, done, _ = env.step(ex.act(obs))
        out.append(obs["state"].copy())
        if done:
            break
    return out


def digest(states: list[np.ndarray]) -> str:
    return hashlib.sha256(b"".join(s.tobytes() for s in states)).hexdigest()


# every task, a few robots (one env each to keep the test short)
CASES = [("robosuite", "pick_place", "Panda"), ("robosuite", "bin_sort", "XArm7"),
         ("robosuite", "drawer", "Sawyer"), ("robosuite", "pour", "UR5e"),
         ("robosuite", "stack", "Jaco"), ("metaworld", "drawer-open-v3", "Sawyer"),
         ("metaworld", "bin-picking-v3", "Sawyer"), ("metaworld", "pick-place-v3", "Sawyer")]


@pytest.mark.parametrize(("suite", "task", "robot"), CASES)
def test_reused_env_repeats_bitwise(suite: str, task: str, robot: str) -> None:
    env = registry.make(suite, task, robot)
    try:
        a = stream(env, 11)
        other = stream(env, 12, 10)  # a different episode in between, with random numpy state
        np.random.rand(17)
        b = stream(env, 11)
    finally:
        env.close()
    assert len(a) == len(b)
    assert digest(a) == digest(b)
    # the seed matters: another seed gives another initial object state
    assert not np.array_equal(a[0][8:], other[0][8:])


_CHILD = """
import hashlib, sys, warnings, logging
warnings.filterwarnings("ignore"); logging.disable(logging.WARNING)
from envs import registry
from envs.tests.test_determinism import stream, digest
env = registry.make(sys.argv[1], sys.argv[2], sys.argv[3])
print(digest(stream(env, int(sys.argv[4]))))
"""


@pytest.mark.parametrize(("suite", "task", "robot"), [("robosuite", "pour", "Panda"),
                                                      ("metaworld", "pick-place-v3", "Sawyer")])
def test_fresh_process_matches(suite: str, task: str, robot: str) -> None:
    env = registry.make(suite, task, robot)
    try:
        here = digest(stream(env, 5))
    finally:
        env.close()
    out = subprocess.run([sys.executable, "-c", _CHILD, suite, task, robot, "5"], cwd=ROOT,
                         capture_output=True, text=True, check=True,
                         env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert out.stdout.strip().splitlines()[-1] == here
