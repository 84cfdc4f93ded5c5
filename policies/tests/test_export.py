from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from envs.collect.lerobot_v3 import read_frames
from policies.errors import PolicyError
from policies.export import load_policy
from policies.trainer import Trainer

TRANSFORMER = {
    "model": "transformer", "history": 3, "chunk": 2, "total_steps": 30,
    "model_params": {"d_model": 32, "layers": 2, "heads": 2, "ff": 64},
}


def _trained(cfg: dict, paths: list[str]) -> Trainer:
    tr = Trainer(cfg, paths)
    rng = np.random.default_rng(0)
    for _ in range(30):
        tr.step([rng.integers(0, n, 64) for n in tr.data.sizes])
    return tr


def test_exported_policy_reproduces_training_frames(corpus: dict[str, str], tmp_path: Path) -> None:
    """Replaying an episode through Policy.act gives the model's output on the training batch
    (history padding and normalisation identical), denormalised, first action of the chunk."""
    tr = _trained(TRANSFORMER, [corpus["clean"]])
    tr.export_policy(tmp_path / "p.pt")
    pol = load_policy(tmp_path / "p.pt")
    raw = read_frames(corpus["clean"])
    ep = 1
    rows = np.flatnonzero(raw.episode == ep)
    task, emb = raw.tasks[raw.task_index[rows[0]]], raw.embodiment[rows[0]]
    pol.reset(task=task, embodiment=emb)
    got = np.stack([pol.act({"state": raw.state[r].astype(np.float64)}) for r in rows])
    tr.model.eval()
    with torch.no_grad():
        out = tr.model.act(tr.data.batch(torch.from_numpy(rows), 3, 2))
    norm_rows = tr.normalizer.rows([emb] * len(rows))
    expect = np.clip(tr.normalizer.denormalize_action(out, norm_rows)[:, 0], -1, 1)
    np.testing.assert_allclose(got, expect, atol=1e-5)
    assert got.dtype == np.float64 and got.shape == (len(rows), 7)
    # reset() clears the history: the first action again equals the first frame's.
    pol.reset()
    np.testing.assert_allclose(pol.act(raw.state[rows[0]]), expect[0], atol=1e-5)


def test_policy_context_errors(corpus: dict[str, str], tmp_path: Path) -> None:
    tr = _trained({"total_steps": 30}, [corpus["clean"]])
    tr.export_policy(tmp_path / "p.pt")
    pol = load_policy(tmp_path / "p.pt")
    with pytest.raises(PolicyError, match="reset\\(task"):
        pol.act(np.zeros(40))
    with pytest.raises(PolicyError, match="vocabulary"):
        pol.reset(task="pour")
    pol.reset(task="lift", embodiment="Jaco")  # unseen robot: pooled statistics
    a = pol.act(np.zeros(40))
    assert a.shape == (7,) and np.all(np.abs(a) <= 1)
    with pytest.raises(PolicyError, match="40"):
        pol.act(np.zeros(39))
    (tmp_path / "bad.pt").write_bytes(b"not a policy")
    with pytest.raises(PolicyError, match="bad.pt"):
        load_policy(tmp_path / "bad.pt")


def test_loading_a_policy_sets_one_torch_thread(corpus: dict[str, str], tmp_path: Path) -> None:
    tr = _trained(TRANSFORMER, [corpus["clean"]])
    tr.export_policy(tmp_path / "p.pt")
    torch.set_num_threads(2)  # what a fresh worker process that never imported the trainer has
    try:
        load_policy(tmp_path / "p.pt")
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(1)


def test_temporal_ensemble_averages_overlapping_chunks(
    corpus: dict[str, str], tmp_path: Path
) -> None:
    """execution = "temporal_ensemble": at step t the action is sum_j w_j a_{t-j}[j] / sum_j w_j
    over the chunks still covering t (j = steps since that chunk was predicted, j < C), with
    w = exp(-m * i) and i = 0 for the oldest chunk (ACT); checked against the model's own chunk
    outputs on the training batch, worked out here from that definition."""
    decay, chunk = 0.3, 3
    cfg = {**TRANSFORMER, "chunk": chunk, "execution": "temporal_ensemble",
           "ensemble_decay": decay}
    tr = _trained(cfg, [corpus["clean"]])
    tr.export_policy(tmp_path / "p.pt")
    pol = load_policy(tmp_path / "p.pt")
    assert pol.execution == "temporal_ensemble" and pol.ensemble_decay == decay
    raw = read_frames(corpus["clean"])
    rows = np.flatnonzero(raw.episode == 1)[:8]
    task, emb = raw.tasks[raw.task_index[rows[0]]], raw.embodiment[rows[0]]
    pol.reset(task=task, embodiment=emb)
    got = np.stack([pol.act({"state": raw.state[r].astype(np.float64)}) for r in rows])
    tr.model.eval()
    with torch.no_grad():
        out = tr.model.act(tr.data.batch(torch.from_numpy(rows), 3, chunk))  # [T, C, A]
    norm_rows = tr.normalizer.rows([emb] * len(rows))
    chunks = tr.normalizer.denormalize_action(out, norm_rows)
    for t in range(len(rows)):
        js = list(range(min(t, chunk - 1), -1, -1))  # oldest (largest j) first
        w = np.exp(-decay * np.arange(len(js)))
        expect = sum(wi * chunks[t - j][j] for wi, j in zip(w, js, strict=True)) / w.sum()
        np.testing.assert_allclose(got[t], np.clip(expect, -1, 1), atol=1e-5)
    assert not np.allclose(got[2], np.clip(chunks[2][0], -1, 1), atol=1e-4)  # not "first"
    # reset() forgets the old chunks: the first action is the fresh chunk's first row again.
    pol.reset()
    np.testing.assert_allclose(pol.act(raw.state[rows[0]]), np.clip(chunks[0][0], -1, 1),
                               atol=1e-5)


def test_unknown_execution_mode_is_refused() -> None:
    from policies.config import TrainConfig

    with pytest.raises(PolicyError, match="execution"):
        TrainConfig.from_dict({"execution": "all-at-once"})


def test_the_outside_factory_acts_as_the_policy_on_the_trial_robot(
        corpus: dict[str, str], tmp_path: Path) -> None:
    """``policies.export:make`` (``bench eval --policy``) is the loaded policy behind the outside
    protocol: reset(task_text, robot) sets the task string and the robot's normaliser row, as a
    bench run trial does."""
    from policies.export import make
    from policies.outside import OutsideAdapter

    tr = _trained({"total_steps": 30}, [corpus["clean"]])
    tr.export_policy(tmp_path / "p.pt")
    raw = read_frames(corpus["clean"])
    task, emb = raw.tasks[raw.task_index[0]], raw.embodiment[0]
    direct = load_policy(tmp_path / "p.pt")
    direct.reset(task=task, embodiment=emb)
    # As bench eval calls it: the task's id and its language string (the policy's vocabulary).
    ep = OutsideAdapter("policies.export:make", str(tmp_path / "p.pt")).episode(
        "robosuite", "some_task_id", emb, task)
    ep.reset({}, seed=3)
    for r in range(5):
        obs = {"state": raw.state[r].astype(np.float64)}
        np.testing.assert_array_equal(ep.act(obs), direct.act(obs))
    with pytest.raises(PolicyError, match="--checkpoint"):
        make()
