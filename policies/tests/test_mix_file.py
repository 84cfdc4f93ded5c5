"""``policies.mix_file``: a ``bench mix`` output (the binary's, on datasets of several robots, so
Eq. 2's coverage floor binds, μ > 0) rebuilt as a ``Mixture`` with the file's weights; without
the file's embodiments and strategy settings the rebuild would differ; a tampered file is
refused in one line."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from envs.collect.lerobot_v3 import EpisodeData, write_dataset
from policies.mix_file import GAP, MixFileError, load_mix
from policies.mixture import Mixture, bench_binary


def write(root: Path, robots: list[str], seed: int, noise: float) -> Path:
    """Episodes (one per robot in ``robots``, cycled) whose action is a fixed linear map of the
    state plus label noise."""
    rng = np.random.default_rng(seed)
    w = np.random.default_rng(0).normal(size=(9, 3)) / 3.0
    eps = []
    for i in range(4):
        s = rng.normal(size=(20, 9)).astype(np.float32)
        a = np.tanh(s @ w + noise * rng.normal(size=(20, 3))).astype(np.float32)
        eps.append(EpisodeData("reach", robots[i % len(robots)], s, a, np.zeros(20, bool), seed=i))
    return write_dataset(root, eps, fps=20, profile="synthetic", robot_type=robots[0])


@pytest.fixture(scope="module")
def mix_json(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("mix")
    specs = [  # clean one-robot datasets, noisy many-robot ones
        ("clean-a", ["Panda"], 0.0),
        ("clean-b", ["Panda"], 0.05),
        ("mid-a", ["Sawyer", "IIWA"], 0.8),
        ("mid-b", ["IIWA", "Sawyer"], 0.9),
        ("noisy-a", ["Jaco", "XArm7", "Kinova3"], 2.0),
        ("noisy-b", ["XArm7", "Jaco", "UR5e"], 2.2),
    ]
    dirs = [write(tmp / n, r, seed=i + 1, noise=z) for i, (n, r, z) in enumerate(specs)]
    held = write(tmp / "held", ["Panda", "Sawyer"], seed=99, noise=0.0)
    out = tmp / "out" / "mix.json"
    cmd = [bench_binary(), "mix", *map(str, dirs), "--heldout", str(held), "--proxy-steps",
           "60", "--workers", "1", "--out", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900,
                       env={**os.environ, "PYRAMIDBENCH_CACHE": str(tmp / "cache")})
    assert r.returncode == 0, r.stderr[-3000:]
    return out


def test_the_file_rebuilds_to_its_weights_with_the_coverage_floor(mix_json: Path) -> None:
    out = json.loads(mix_json.read_text())
    assert out["mu"] > 0.0  # the floor binds: plain (q, sizes, β, K) would not give these weights
    assert out["strategy"]["coverage"] == "equal-tiers"
    mf = load_mix(mix_json)
    want = [r["weight"] for r in out["datasets"]]
    assert mf.gap <= GAP
    np.testing.assert_allclose(mf.mixture.dataset_weights, want, rtol=0, atol=GAP)
    assert mf.mixture.tier_of == [r["tier"] for r in out["datasets"]]
    assert mf.names == [r["name"] for r in out["datasets"]]
    assert (mf.state_key, mf.action_key) == ("observation.state", "action")
    plain = Mixture(out["method"], [r["q"] for r in out["datasets"]],
                    sizes=[r["episodes"] for r in out["datasets"]], beta=out["beta"], k=out["k"])
    assert max(abs(a - b) for a, b in zip(plain.dataset_weights, want, strict=True)) > 1e-6
    # Eq. 7 moves the rebuilt mixture: weights shift toward the better-aligned tier
    before = mf.mixture.tier_weights
    mf.mixture.update([1.0, 0.0, 0.0])
    assert mf.mixture.tier_weights[0] > before[0]


def test_a_tampered_or_broken_file_is_refused_in_one_line(mix_json: Path,
                                                          tmp_path: Path) -> None:
    out = json.loads(mix_json.read_text())
    out["datasets"][0]["weight"] += 0.01
    bad = tmp_path / "tampered.json"
    bad.write_text(json.dumps(out))
    with pytest.raises(MixFileError, match="tampered.json: Mixture gives other weights") as e:
        load_mix(bad)
    assert "\n" not in str(e.value)
    out["datasets"][0]["path"] = str(tmp_path / "gone")
    bad.write_text(json.dumps(out))
    with pytest.raises(MixFileError, match="dataset folder .*gone does not exist"):
        load_mix(bad)
    bad.write_text("{}")
    with pytest.raises(MixFileError, match="not a bench mix output"):
        load_mix(bad)


ROOT = Path(__file__).resolve().parents[2]
LEROBOT_PY = Path(os.environ.get("PYRAMIDBENCH_LEROBOT_PYTHON")
                  or ROOT / ".venv-lerobot" / "bin" / "python")


@pytest.mark.skipif(not LEROBOT_PY.is_file(),
                    reason=f"no LeRobot venv at {LEROBOT_PY}: make it with scripts/lerobot-venv "
                    "(lerobot 0.6.1 needs Python >= 3.12 and numpy >= 2, so it cannot join the "
                    "project's venv)")
def test_the_lerobot_example_trains_act_under_the_file_twice_alike(mix_json: Path,
                                                                   tmp_path: Path) -> None:
    """``train_lerobot_with_mixture.py`` in the LeRobot venv: LeRobotDataset objects drawn by the
    batch sampler, LeRobot's ACT trained, Eq. 7 applied after every pass; the same output twice
    (the wall time aside)."""
    hf = tmp_path / "hf-home"
    env = {**os.environ, "HF_HOME": str(hf), "HF_LEROBOT_HOME": str(hf / "lerobot")}
    cmd = [str(LEROBOT_PY), str(ROOT / "policies/examples/train_lerobot_with_mixture.py"),
           "--mix", str(mix_json), "--steps", "6", "--delta", "3", "--batch", "8", "--chunk", "4"]
    runs = []
    for _ in range(2):
        r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, r.stderr[-4000:]
        runs.append([x for x in r.stdout.splitlines() if not x.startswith("wall ")])
    assert runs[0] == runs[1]
    out = "\n".join(runs[0])
    assert "weights as in the file" in out and "ACT: state 9, environment state 9, action 3" in out
    steps = [x for x in runs[0] if x.startswith("step ")]
    assert [x.split(":")[0] for x in steps] == ["step 3", "step 6"]
    assert "loss first -> last step" in out
    tiers = json.loads(mix_json.read_text())["tiers"]
    first = [round(t["weight"], 4) for t in tiers]
    assert f"tier weights {first}" not in steps[0]  # Eq. 7 moved them
