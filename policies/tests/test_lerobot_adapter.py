"""``policies.adapters.lerobot_policy``: a LeRobot policy folder under ``bench eval``.

Folder checks run everywhere. Where the LeRobot venv exists (``scripts/lerobot-venv``), a tiny ACT
policy is made and saved by LeRobot 0.6.1 itself (``lerobot_make_policy.py``); the adapter, in
this venv, must return exactly the actions the policy objects computed in LeRobot's process
before they were saved, across resets; and ``bench eval`` runs it on a preset's trials.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from policies.adapters import lerobot_policy as lp
from policies.outside import OutsideAdapter

ROOT = Path(__file__).resolve().parents[2]
LEROBOT_PY = Path(os.environ.get(lp.PYTHON_ENV) or ROOT / ".venv-lerobot" / "bin" / "python")
SKIP = pytest.mark.skipif(
    not LEROBOT_PY.is_file(),
    reason=f"no LeRobot venv at {LEROBOT_PY}: make it with scripts/lerobot-venv (lerobot 0.6.1 "
    "needs Python >= 3.12 and numpy >= 2, so it cannot join the project's venv)")


def _folder(tmp: Path, inputs: dict[str, list[int]], action: list[int] | None = None,
            weights: bool = True, ptype: str | None = "act") -> Path:
    d = tmp / "policy"
    d.mkdir()
    cfg: dict[str, Any] = {
        "input_features": {k: {"type": "STATE", "shape": s} for k, s in inputs.items()},
        "output_features": {"action": {"type": "ACTION", "shape": action or [7]}},
    }
    if ptype is not None:
        cfg["type"] = ptype
    (d / "config.json").write_text(json.dumps(cfg))
    if weights:
        (d / "model.safetensors").write_bytes(b"\0" * 8)
    return d


def test_a_folder_names_what_it_needs_and_what_is_refused(tmp_path: Path) -> None:
    ok = _folder(tmp_path, {"observation.state": [40], "observation.environment_state": [32]})
    assert lp.check_folder(ok) == {
        "type": "act",
        "inputs": {"observation.state": "state", "observation.environment_state": "object"},
        "action_dim": 7,
    }
    cases = {
        "camera": ({"observation.state": [40], "observation.images.front": [3, 96, 96]}, {},
                   "input feature 'observation.images.front' [3, 96, 96] is not one "
                   "PyramidBench provides"),
        "shape": ({"observation.state": [39]}, {},
                  "input feature 'observation.state' has shape [39], PyramidBench's is [40]"),
        "weights": ({"observation.state": [40]}, {"weights": False}, "no model.safetensors"),
        "type": ({"observation.state": [40]}, {"ptype": None}, "no policy 'type'"),
        "action": ({"observation.state": [40]}, {"action": [2, 7]},
                   "output feature 'action' must be 1-D"),
        "inputs": ({}, {}, "no input_features"),
    }
    for name, (inputs, kw, needle) in cases.items():
        sub = tmp_path / name
        sub.mkdir()
        with pytest.raises(lp.LeRobotFolderError, match=None) as e:
            lp.check_folder(_folder(sub, inputs, **kw))
        assert needle in str(e.value), (name, str(e.value))
        assert "\n" not in str(e.value)
    with pytest.raises(lp.LeRobotFolderError, match="needs --checkpoint FOLDER"):
        lp.make()


def test_a_missing_lerobot_venv_is_one_line_naming_the_script(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(lp.PYTHON_ENV, str(tmp_path / "nowhere" / "python"))
    with pytest.raises(lp.LeRobotFolderError, match="scripts/lerobot-venv"):
        lp.lerobot_python()


def _observations(seed: int, episodes: int, steps: int) -> list[list[dict[str, list[float]]]]:
    rng = np.random.default_rng(seed)
    return [[{"state": rng.normal(size=40).tolist(), "object": []} for _ in range(steps)]
            for _ in range(episodes)]


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    t = tmp_path_factory.mktemp("lerobot-policy")
    obs = _observations(3, episodes=2, steps=9)
    for ep in obs:
        for o in ep:
            o["object"] = o["state"][8:40]
    (t / "obs.json").write_text(json.dumps(obs))
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_HOME": str(t / "hf")}
    for k in ("PYTHONPATH", "VIRTUAL_ENV"):
        env.pop(k, None)
    r = subprocess.run([str(LEROBOT_PY), str(Path(__file__).with_name("lerobot_make_policy.py")),
                        str(t / "policy"), str(t / "obs.json"), str(t / "ref.json")],
                       env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-4000:]
    return {"dir": t, "folder": t / "policy", "obs": obs,
            "ref": json.loads((t / "ref.json").read_text())}


@SKIP
def test_lerobot_saved_the_folder_the_adapter_reads(made: dict[str, Any]) -> None:
    names = {p.name for p in made["folder"].iterdir()}
    assert {"config.json", "model.safetensors", "policy_preprocessor.json",
            "policy_postprocessor.json"} <= names
    assert lp.check_folder(made["folder"])["type"] == "act"


@SKIP
def test_the_adapter_returns_lerobots_own_actions(made: dict[str, Any]) -> None:
    policy = lp.make(str(made["folder"]))
    try:
        assert policy.info["processors"] is True
        assert policy.info["lerobot"] == "0.6.1"
        for k, (ep, ref) in enumerate(zip(made["obs"], made["ref"], strict=True)):
            policy.reset(seed=k, robot="Panda", task_text="stack the cubes")
            got = [policy.act({"state": np.asarray(o["state"]),
                               "object": np.asarray(o["object"])}).tolist() for o in ep]
            assert np.array_equal(np.asarray(got, dtype=np.float32),
                                  np.asarray(ref, dtype=np.float32)), k
        # the reference is no constant: chunks of 4 differ, so a lost reset or queue would show
        assert len({tuple(a) for a in made["ref"][0]}) == len(made["ref"][0])
    finally:
        policy.close()
    assert policy.proc.returncode == 0


@SKIP
def test_through_the_outside_adapter_too(made: dict[str, Any]) -> None:
    ad = OutsideAdapter("policies.adapters.lerobot_policy:make", str(made["folder"]))
    ep = ad.episode("robosuite", "stack", "Panda", "stack the cubes", "native")
    obs = made["obs"][1]
    ep.reset({}, seed=1)
    got = [ep.act({"state": np.asarray(o["state"]), "object": np.asarray(o["object"])})
           for o in obs]
    assert np.array_equal(np.asarray(got, dtype=np.float32),
                          np.asarray(made["ref"][1], dtype=np.float32))
    ad.policy.close()


PRESET = """
name = "lerobot-adapter-test"
corpus = "smoke"
heldout = "envs/collect/corpus/heldout-smoke.toml"
suite = "robosuite"
seeds = 1
trials = 1
tasks = ["stack"]
robots_per_split = 1
max_steps = 30
record = 0
[quality]
steps = 20
seeds = 1
model = "mlp"
[train]
steps = 20
batch = 64
alignment_batch = 32
checkpoint_every = 10
log_every = 5
policy = { model = "mlp", lr = 1e-3 }
[strategy]
k = 3
eta = 0.1
"""


@SKIP
def test_bench_eval_runs_a_lerobot_folder(made: dict[str, Any]) -> None:
    t: Path = made["dir"]
    (t / "preset.toml").write_text(PRESET)
    bench = os.environ.get("PYRAMIDBENCH_BENCH", str(ROOT / "target" / "release" / "bench"))
    runs = []
    for k in range(2):
        out = t / f"run{k}"
        r = subprocess.run([bench, "eval", "--policy", "policies.adapters.lerobot_policy:make",
                            "--checkpoint", str(made["folder"]), "--name", "lerobot-act",
                            "--preset", str(t / "preset.toml"), "--workers", "1",
                            "--out", str(out)], cwd=ROOT, capture_output=True, text=True,
                           timeout=600)
        assert r.returncode == 0, r.stderr[-4000:]
        runs.append([json.loads(x) for x in (out / "trials.jsonl").read_text().splitlines()])
    trials = runs[0]
    assert len(trials) == 2  # stack x (one seen + one unseen robot) x 1 trial
    for tr in trials:
        assert tr["method"] == "lerobot-act"
        assert not tr.get("error") and not tr.get("fault"), tr
        assert tr["steps"] == 30 or tr["success"], tr

    # the same command twice: the same trials
    def key(rows: list[dict[str, Any]]) -> list[tuple[Any, ...]]:
        return [(r["embodiment"], r["trial_seed"], r["steps"], r["return"], r["progress"])
                for r in rows]

    assert key(trials) == key(runs[1])
