"""A user's own LeRobot v3.0 datasets (``policies.own_data``, ``bench mix``): other feature keys
and shapes than PyramidBench's, through the one writer (``envs.collect.lerobot_v3``), then given
other keys and stripped of PyramidBench's own columns as a dataset of another tool would be."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from envs.collect.lerobot_v3 import (
    DATA_PATH,
    INFO_PATH,
    DatasetError,
    EpisodeData,
    read_frames,
    write_dataset,
)
from policies.errors import PolicyError
from policies.own_data import resolve_keys
from policies.quality import quality_score

FAST = {"model": "mlp", "model_params": {"hidden": [32, 32]}, "history": 1,
        "total_steps": 40, "warmup_steps": 2, "batch_size": 32}


def write(root: Path, sdim: int, adim: int, seed: int, noise: float = 0.0) -> Path:
    """Episodes whose action is a fixed linear map of the state (plus label noise)."""
    rng = np.random.default_rng(seed)
    w = np.random.default_rng(0).normal(size=(sdim, adim)) / np.sqrt(sdim)
    eps = []
    for i, t in enumerate((18, 22, 15, 20)):
        s = rng.normal(size=(t, sdim)).astype(np.float32)
        a = np.tanh(s @ w + noise * rng.normal(size=(t, adim))).astype(np.float32)
        eps.append(EpisodeData("reach the cup", "so100", s, a, np.zeros(t, bool), seed=i))
    return write_dataset(root, eps, fps=30, profile="synthetic", robot_type="so100")


def as_other_tool(root: Path, state_key: str) -> Path:
    """``root`` with its state under ``state_key`` and no embodiment/success/profile columns (a
    LeRobot dataset another tool wrote), rewritten in place."""
    data = root / DATA_PATH.format(chunk_index=0, file_index=0)
    t = pq.read_table(data).drop_columns(["embodiment", "success", "profile"])
    t = t.rename_columns([state_key if c == "observation.state" else c for c in t.column_names])
    pq.write_table(t, data)
    info = json.loads((root / INFO_PATH).read_text())
    feats = info["features"]
    for c in ("embodiment", "success", "profile"):
        feats.pop(c)
    feats[state_key] = feats.pop("observation.state")
    (root / INFO_PATH).write_text(json.dumps(info))
    (root / "meta" / "stats_by_embodiment.json").unlink()
    return root


def test_other_keys_read_as_the_frames_the_writer_was_given(tmp_path: Path) -> None:
    ours = write(tmp_path / "ours", 9, 3, seed=1)
    want = read_frames(ours)
    other = as_other_tool(write(tmp_path / "other", 9, 3, seed=1), "observation.joints")
    with pytest.raises(DatasetError, match="missing column"):
        read_frames(other)
    got = read_frames(other, "observation.joints", "action")
    np.testing.assert_array_equal(got.state, want.state)
    np.testing.assert_array_equal(got.action, want.action)
    np.testing.assert_array_equal(got.episode, want.episode)
    assert got.embodiment == ["so100"] * want.n_frames  # robot_type stands in
    assert not got.success.any()
    assert got.stats_by_embodiment == want.stats_by_embodiment
    info = json.loads((other / INFO_PATH).read_text())
    assert resolve_keys(info) == ("observation.joints", "action")
    info["features"]["observation.velocity"] = {"dtype": "float32", "shape": [9]}
    with pytest.raises(DatasetError, match="2 other observation"):
        resolve_keys(info)
    with pytest.raises(DatasetError, match="'observation.qpos' is no 1-D float"):
        read_frames(other, "observation.qpos", "action")
    with pytest.raises(DatasetError, match="give both state_key and action_key"):
        read_frames(other, "observation.joints")
    # the keyed read of our own columns is the default read, field by field
    keyed = read_frames(ours, "observation.state", "action")
    for field in ("state", "action", "episode", "frame_index", "task_index", "success"):
        np.testing.assert_array_equal(getattr(keyed, field), getattr(want, field))
    assert (keyed.embodiment, keyed.tasks) == (want.embodiment, want.tasks)
    assert keyed.stats_by_embodiment == want.stats_by_embodiment


def test_the_proxy_on_own_keys_is_the_proxy_on_ours(tmp_path: Path) -> None:
    """The definition of q does not change: on a dataset of our columns the keyed reader gives
    the same q (bit for bit) as the default one, under another cache key; and q = 1 / loss."""
    clean, held = write(tmp_path / "clean", 9, 3, seed=2), write(tmp_path / "held", 9, 3, seed=9)
    base = quality_score(str(clean), [str(held)], FAST, seed=0)
    keyed = quality_score(str(clean), [str(held)], FAST, seed=0,
                          state_key="observation.state", action_key="action")
    assert keyed["q"] == base["q"] and keyed["key"] != base["key"]
    assert keyed["q"] == pytest.approx(1 / keyed["heldout_loss"])


def test_other_shapes_score_and_rank_by_label_noise(tmp_path: Path) -> None:
    """State float32[12] under another key, action float32[4] (MetaWorld's width): noisy labels
    score lower on a clean held-out dataset."""
    mk = lambda name, seed, noise: as_other_tool(  # noqa: E731
        write(tmp_path / name, 12, 4, seed=seed, noise=noise), "observation.joints")
    clean, noisy, held = mk("clean", 3, 0.0), mk("noisy", 4, 1.5), mk("held", 11, 0.0)
    keys = {"state_key": "observation.joints", "action_key": "action"}
    cfg = {**FAST, "total_steps": 150}
    q_clean = quality_score(str(clean), [str(held)], cfg, seed=0, **keys)["q"]
    q_noisy = quality_score(str(noisy), [str(held)], cfg, seed=0, **keys)["q"]
    assert q_clean > q_noisy


def test_mismatched_features_are_refused(tmp_path: Path) -> None:
    four = write(tmp_path / "four", 9, 4, seed=1)
    seven = write(tmp_path / "seven", 9, 7, seed=2)
    with pytest.raises(PolicyError, match="four: action has 4 dims, the normaliser 7"):
        quality_score(str(four), [str(seven)], FAST, seed=0,
                      state_key="observation.state", action_key="action")
    with pytest.raises(PolicyError, match="both state_key and action_key"):
        quality_score(str(four), [str(four)], FAST, seed=0, state_key="observation.state")
