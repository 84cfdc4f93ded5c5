from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from envs.collect.collect import collect_dataset
from envs.collect.lerobot_v3 import read_dataset
from envs.collect.manifest import DatasetEntry
from envs.collect.profiles import (
    LabelCorruption,
    Physics,
    Profile,
    ProfileError,
    corrupt_labels,
    load_profiles,
)
from envs.collect.tests.fake_env import MakeCounter, clean_action

PROFILES = load_profiles()
REQUIRED = ("kinesthetic", "teleop", "play", "scripted-suboptimal", "sim-gap", "crowd")


def test_required_profiles_documented_and_lower_ones_systematically_defective() -> None:
    for name in REQUIRED:
        p = PROFILES[name]
        assert len(p.description) > 40
        if p.intended_tier > 1:
            systematic = (
                not p.labels.is_identity()
                and (p.labels.lag or any(p.labels.bias) or p.labels.gripper_shift)
                or p.physics != Physics()
                or p.explore.segment_prob > 0
                or any(abs(x) > 0 for x in p.expert.get("grasp_offset", []))
                or any(p.expert.get(k, 0) > 0 for k in ("detour", "gripper_delay"))
            )
            assert systematic, name
    assert PROFILES["kinesthetic"].labels.is_identity()
    assert not PROFILES["kinesthetic"].keep_failures and PROFILES["crowd"].keep_failures


def test_corrupt_labels_by_hand() -> None:
    a = np.array([[0.1, 0, 0, 0, 0, 0, -1], [0.2, 0, 0, 0, 0, 0, -1], [0.3, 0, 0, 0, 0, 0, 1],
                  [0.4, 0, 0, 0, 0, 0, 1]])  # fmt: skip
    rng = np.random.default_rng(0)
    lagged = corrupt_labels(a, LabelCorruption(lag=1), rng)
    np.testing.assert_allclose(lagged[:, 0], [0.1, 0.1, 0.2, 0.3], atol=1e-7)
    late = corrupt_labels(a, LabelCorruption(gripper_shift=1), rng)
    np.testing.assert_array_equal(late[:, 6], [-1, -1, -1, 1])
    np.testing.assert_allclose(late[:, 0], a[:, 0], atol=1e-7)
    biased = corrupt_labels(a, LabelCorruption(bias=(0.7, -0.5)), rng)
    np.testing.assert_allclose(biased[:, 0], [0.8, 0.9, 1.0, 1.0], atol=1e-7)  # clipped at 1
    np.testing.assert_allclose(biased[:, 1], -0.5, atol=1e-7)
    scaled = corrupt_labels(a, LabelCorruption(scale=0.5), rng)
    np.testing.assert_allclose(scaled[:, 0], a[:, 0] / 2, atol=1e-7)
    np.testing.assert_array_equal(corrupt_labels(a, LabelCorruption(), rng), a.astype(np.float32))


def test_bad_profile_files(tmp_path: Path) -> None:
    cases = {
        "[profiles.x]\ndescription='d'\nintended_tier=1\nfoo=1\n": "unknown key 'foo'",
        "[profiles.x]\nintended_tier=1\n": "description",
        "[profiles.x]\ndescription='d'\nintended_tier=1\n[profiles.x.expert]\nwarp=1\n":
            "unknown key 'warp'",
        "[profiles.x]\ndescription='d'\nintended_tier=1\n[profiles.x.labels]\nlag=-1\n": "'lag'",
    }  # fmt: skip
    for i, (text, needle) in enumerate(cases.items()):
        f = tmp_path / f"p{i}.toml"
        f.write_text(text)
        with pytest.raises(ProfileError, match=needle) as e:
            load_profiles(f)
        assert "'x'" in str(e.value) or needle == "description"
        assert "\n" not in str(e.value)


def _collect(tmp: Path, profile: Profile, episodes: int = 16) -> tuple[list, list, list]:
    name = f"t-{profile.name}"
    entry = DatasetEntry(name, profile.name, ("Panda",), ("pick_place",), episodes, 3)
    res = collect_dataset(entry, profile, tmp / profile.name, make_env=MakeCounter())
    data = read_dataset(res.path)
    f, e = data.frames, data.episodes
    out_s, out_a, out_len = [], [], []
    for a, b in zip(e["dataset_from_index"], e["dataset_to_index"], strict=True):
        out_s.append(f["observation.state"][a:b])
        out_a.append(f["action"][a:b])
        out_len.append(b - a)
    return out_s, out_a, out_len


def _best_delay(states: list, actions: list, speed: float = 1.0) -> int:
    errs = []
    for d in range(5):
        se = []
        for s, a in zip(states, actions, strict=True):
            c = np.array([clean_action(x, speed) for x in s])
            if len(s) > 5:
                se.append(((a[5:, :3] - c[5 - d : len(s) - d, :3]) ** 2).mean())
        errs.append(np.mean(se))
    return int(np.argmin(errs))


def test_sim_gap_labels_lag_the_state_and_dynamics_differ(tmp_path: Path) -> None:
    gap = PROFILES["sim-gap"]
    nominal = dataclasses.replace(gap, name="nominal", physics=Physics())
    sg, ag, lg = _collect(tmp_path, gap)
    sn, an, ln = _collect(tmp_path, nominal)
    assert _best_delay(sn, an) == 0
    assert _best_delay(sg, ag) == gap.physics.action_latency
    # heavier dynamics: the same expert needs systematically more steps per episode
    assert np.mean(lg) > 1.3 * np.mean(ln)

    def mismatch(states: list, actions: list) -> float:
        s, a = np.concatenate(states), np.concatenate(actions)
        c = np.array([clean_action(x) for x in s])
        return float(np.sqrt(((a[:, :3] - c[:, :3]) ** 2).mean()))

    assert mismatch(sg, ag) > 3 * mismatch(sn, an)


def test_crowd_labels_carry_the_bias(tmp_path: Path) -> None:
    crowd = PROFILES["crowd"]
    unbiased = dataclasses.replace(
        crowd, name="unbiased", labels=dataclasses.replace(crowd.labels, bias=())
    )
    means = []
    for prof in (crowd, unbiased):
        s, a, _ = _collect(tmp_path, prof)
        s, a = np.concatenate(s), np.concatenate(a)
        c = np.array([clean_action(x, crowd.expert.get("speed", 1.0)) for x in s])
        means.append((a[:, :3] - c[:, :3]).mean(axis=0))
    # same seeds, same expert: the only difference is the recorded bias (clipping at +-1
    # shrinks it a little)
    shift = means[0] - means[1]
    np.testing.assert_allclose(shift, crowd.labels.bias, atol=0.02)


def test_play_keeps_unfinished_attempts_and_undirected_segments(tmp_path: Path) -> None:
    play = PROFILES["play"]
    s, a, lengths = _collect(tmp_path, play, episodes=24)
    ds = read_dataset(tmp_path / "play" / "t-play")
    success = ds.episodes["success"]
    unfinished = [n for n, ok in zip(lengths, success, strict=True) if not ok and n < 80]
    assert unfinished, "no abandoned attempt was kept"
    st, ac = np.concatenate(s), np.concatenate(a)
    c = np.array([clean_action(x) for x in st])
    far = np.linalg.norm(ac[:, :3] - c[:, :3], axis=1) > 0.5
    assert far.mean() > 0.05  # random-walk frames disagree grossly with the expert
