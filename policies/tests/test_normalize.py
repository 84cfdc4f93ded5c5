from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from envs.collect.lerobot_v3 import STATE, STATS_BY_EMBODIMENT_PATH, DatasetError, read_frames
from policies.normalize import POOLED, FeatureStats, build_normalizer, combine
from policies.synthetic import write_synthetic


def test_combine_equals_stats_of_concatenation() -> None:
    rng = np.random.default_rng(0)
    parts = [rng.normal(m, s, size=(n, 3)) for m, s, n in ((0, 1, 50), (2, 0.5, 20), (-1, 3, 7))]
    pooled = combine([FeatureStats(len(p), p.mean(0), p.var(0), p.min(0), p.max(0))
                      for p in parts])
    allx = np.concatenate(parts)
    np.testing.assert_allclose(pooled.mean, allx.mean(0), rtol=1e-12)
    np.testing.assert_allclose(pooled.var, allx.var(0), rtol=1e-12)
    np.testing.assert_array_equal(pooled.min, allx.min(0))
    np.testing.assert_array_equal(pooled.max, allx.max(0))
    assert pooled.count == len(allx)


def test_per_embodiment_stats_across_datasets(tmp_path: Path) -> None:
    a = read_frames(write_synthetic(tmp_path / "a", 6, 10, 0, embodiments=("Panda", "UR5e")))
    b = read_frames(write_synthetic(tmp_path / "b", 3, 12, 1, embodiments=("Panda",)))
    norm = build_normalizer([a, b])
    assert norm.embodiments == ["Panda", "UR5e"]
    for emb in ("Panda", "UR5e"):
        frames = np.concatenate([d.state[np.asarray(d.embodiment) == emb] for d in (a, b)])
        row = norm.row(emb)
        np.testing.assert_allclose(norm.obs_mean[row], frames.mean(0), atol=1e-5)
        std = frames.std(0)
        expect = np.where(std < 1e-6, 1.0, np.maximum(std, 1e-3))
        np.testing.assert_allclose(norm.obs_std[row], expect, rtol=1e-4)
    # The pooled row (unseen robots) is the statistics of every frame.
    allf = np.concatenate([a.action, b.action])
    np.testing.assert_allclose(norm.act_mean[norm.row("Jaco")], allf.mean(0), atol=1e-5)
    assert norm.row("Jaco") == norm.row(POOLED) == 2


def test_per_embodiment_file_is_read_and_a_dataset_without_it_normalises_alike(
        tmp_path: Path) -> None:
    root = write_synthetic(tmp_path / "a", 6, 10, 0, embodiments=("Panda", "UR5e"))
    path = root / STATS_BY_EMBODIMENT_PATH
    with_file = build_normalizer([read_frames(root)])
    pooled = build_normalizer([read_frames(root)], pooled_only=True)
    # A dataset written before the collector wrote the file (or an import): the same numbers.
    by_emb = json.loads(path.read_text())
    path.unlink()
    without = build_normalizer([read_frames(root)])
    for k, v in with_file.to_dict().items():
        assert without.to_dict()[k] == v, k
    assert build_normalizer([read_frames(root)], pooled_only=True).to_dict() == pooled.to_dict()
    # With the file, its numbers are the ones used.
    by_emb["UR5e"][STATE]["mean"] = [5.0] * 40
    path.write_text(json.dumps(by_emb))
    norm = build_normalizer([read_frames(root)])
    np.testing.assert_array_equal(norm.obs_mean[norm.row("UR5e")], 5.0)
    np.testing.assert_array_equal(norm.obs_mean[norm.row("Panda")],
                                  with_file.obs_mean[with_file.row("Panda")])
    # A file that misses an embodiment of the frames is refused, naming it.
    del by_emb["UR5e"]
    path.write_text(json.dumps(by_emb))
    with pytest.raises(DatasetError, match="stats_by_embodiment.json.*'UR5e'"):
        read_frames(root)


def test_normalisation_round_trip(tmp_path: Path) -> None:
    ds = read_frames(write_synthetic(tmp_path / "a", 6, 10, 0, embodiments=("Panda", "UR5e")))
    norm = build_normalizer([ds])
    rows = norm.rows(ds.embodiment)
    x = norm.normalize_obs(ds.state, rows)
    np.testing.assert_allclose(norm.denormalize_obs(x, rows), ds.state, atol=1e-5)
    a = norm.normalize_action(ds.action, rows)
    np.testing.assert_allclose(norm.denormalize_action(a, rows), ds.action, atol=1e-5)
    # Normalised non-constant features have zero mean / unit variance per embodiment.
    panda = rows == norm.row("Panda")
    np.testing.assert_allclose(x[panda][:, :8].mean(0), 0.0, atol=1e-4)
    np.testing.assert_allclose(x[panda][:, :8].std(0), 1.0, atol=1e-3)
    # Constant (zero padded) features stay finite: std_eff = 1.
    assert np.all(x[:, 8:] == 0.0)
    none = build_normalizer([ds], action_norm="none")
    np.testing.assert_array_equal(none.normalize_action(ds.action, rows), ds.action)


def test_pooled_only_normalises_every_robot_with_the_statistics_of_every_frame(
        tmp_path: Path) -> None:
    a = read_frames(write_synthetic(tmp_path / "a", 6, 10, 0, embodiments=("Panda", "UR5e")))
    b = read_frames(write_synthetic(tmp_path / "b", 3, 12, 1, embodiments=("Panda",)))
    norm = build_normalizer([a, b], pooled_only=True)
    assert norm.embodiments == [] and norm.obs_mean.shape[0] == 1
    frames = np.concatenate([a.state, b.state])
    np.testing.assert_allclose(norm.obs_mean[0], frames.mean(0), atol=1e-5)
    std = frames.std(0)
    np.testing.assert_allclose(norm.obs_std[0], np.where(std < 1e-6, 1.0, np.maximum(std, 1e-3)),
                               rtol=1e-4)
    # Seen, unseen and unknown robots all get that one row.
    assert norm.row("Panda") == norm.row("UR5e") == norm.row("Jaco") == 0
    np.testing.assert_array_equal(norm.rows(["Panda", "UR5e"]), [0, 0])
