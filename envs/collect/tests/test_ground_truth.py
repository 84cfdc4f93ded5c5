"""Ground truth recorded at collection time (issue 28): label error against the clean expert."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from envs.collect.collect import collect_dataset
from envs.collect.ground_truth import (
    CLEAN_ACTIONS_PATH,
    EpisodeTruth,
    frame_label_error,
    summary,
)
from envs.collect.lerobot_v3 import content_hash, read_dataset
from envs.collect.manifest import DatasetEntry
from envs.collect.profiles import load_profiles
from envs.collect.tests.fake_env import MakeCounter, clean_action

PROFILES = load_profiles()


def test_label_error_of_a_toy_dataset_is_the_hand_derived_value() -> None:
    # two episodes, A = 2. Episode 1: frame errors (|0.5-0| + |0|)/2 = 0.25 and
    # (|0| + |1-(-1)|)/2 = 1.0;
    # episode 2: one frame, (|-0.2-0.2| + |0.4-0.1|)/2 = 0.35. Mean over the 3 frames:
    # (0.25 + 1.0 + 0.35) / 3 = 1.6 / 3.
    rec = [np.array([[0.5, 1.0], [0.0, 1.0]]), np.array([[-0.2, 0.4]])]
    clean = [np.array([[0.0, 1.0], [0.0, -1.0]]), np.array([[0.2, 0.1]])]
    truths = [EpisodeTruth(clean[0], True, False), EpisodeTruth(clean[1], False, True)]
    assert frame_label_error(rec[0], clean[0]) == pytest.approx([0.25, 1.0])
    s = summary(rec, truths, attempts=4, truncated_attempts=1, failed_attempts=2)
    assert s["label_error_mean"] == pytest.approx(1.6 / 3)
    assert s["frames"] == 3
    assert s["failed_share"] == pytest.approx(0.5) and s["kept_failed_share"] == pytest.approx(0.5)
    assert [e["label_error"] for e in s["episodes"]] == pytest.approx([0.625, 0.35])


def test_shapes_that_disagree_are_refused() -> None:
    with pytest.raises(ValueError, match="same"):
        frame_label_error(np.zeros((3, 2)), np.zeros((2, 2)))


def test_a_clean_profile_has_no_label_error_and_a_noisy_one_has(tmp_path: Path) -> None:
    # the fake expert with noise 0 is a pure function of the state, so a dataset of the clean
    # expert is its own clean label (error 0 up to float32), and the recorded clean_actions.npy
    # equals clean_action(state) frame by frame
    entry = DatasetEntry("k", "kinesthetic", ("Panda",), ("pick_place",), 3, 7)
    plain = PROFILES["kinesthetic"]
    clean_prof = type(plain)(**{**plain.__dict__, "expert": {}})
    collect_dataset(entry, clean_prof, tmp_path, make_env=MakeCounter())
    meta = json.loads((tmp_path / "k" / "meta" / "pyramidbench.json").read_text())
    assert meta["ground_truth"]["label_error_mean"] == pytest.approx(0.0, abs=1e-6)
    data = read_dataset(tmp_path / "k")
    labels = np.load(tmp_path / "k" / CLEAN_ACTIONS_PATH)
    states = np.asarray(data.frames["observation.state"], dtype=np.float64)
    want = np.array([clean_action(s) for s in states])
    assert np.abs(labels - want).max() < 1e-4  # states stored as float32
    assert labels.shape[0] == meta["ground_truth"]["frames"]

    noisy = DatasetEntry("n", "crowd", ("Panda",), ("pick_place",), 3, 7)
    collect_dataset(noisy, PROFILES["crowd"], tmp_path, make_env=MakeCounter())
    gt = json.loads((tmp_path / "n" / "meta" / "pyramidbench.json").read_text())["ground_truth"]
    assert gt["label_error_mean"] > 0.01


def test_the_clean_expert_leaves_the_recorded_episodes_unchanged(tmp_path: Path) -> None:
    # same dataset collected with and without the clean expert queried: same bytes
    from envs.collect import collect as mod

    entry = DatasetEntry("t", "teleop", ("Panda",), ("pick_place",), 3, 9)
    collect_dataset(entry, PROFILES["teleop"], tmp_path / "a", make_env=MakeCounter())
    real = mod.run_episode

    def without_clean(env: Any, expert: Any, profile: Any, seed: int, clean: Any = None) -> Any:
        return real(env, expert, profile, seed, None)

    mod.run_episode = without_clean
    try:
        collect_dataset(entry, PROFILES["teleop"], tmp_path / "b", make_env=MakeCounter())
    finally:
        mod.run_episode = real
    assert content_hash(tmp_path / "a" / "t") == content_hash(tmp_path / "b" / "t")
