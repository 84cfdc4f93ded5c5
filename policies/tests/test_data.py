from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from envs.collect.lerobot_v3 import read_frames
from policies.data import (
    episode_subset,
    heldout_episodes,
    load_frames,
    split_mask,
    subset_mask,
    task_vocab,
)
from policies.errors import PolicyError
from policies.normalize import build_normalizer
from policies.synthetic import write_synthetic


def _frames(tmp_path: Path) -> tuple[object, list]:
    a = read_frames(write_synthetic(tmp_path / "a", 3, 5, 0, tasks=("lift",)))
    b = read_frames(write_synthetic(tmp_path / "b", 2, 4, 1, tasks=("stack",)))
    norm = build_normalizer([a, b])
    return load_frames([a, b], norm, task_vocab([a, b])), [a, b]


def test_layout_offsets_tasks(tmp_path: Path) -> None:
    fd, _ = _frames(tmp_path)
    assert fd.sizes == [15, 8] and fd.episodes_per_dataset == [3, 2]
    assert fd.task[:15].unique().tolist() == [0] and fd.task[15:].unique().tolist() == [1]
    assert fd.episode.tolist() == [0] * 5 + [1] * 5 + [2] * 5 + [3] * 4 + [4] * 4
    np.testing.assert_array_equal(fd.rows(1, np.array([0, 7])), [15, 22])
    with pytest.raises(PolicyError, match="out of range"):
        fd.rows(1, np.array([8]))


def test_history_and_chunk_padding(tmp_path: Path) -> None:
    fd, _ = _frames(tmp_path)
    rows = torch.tensor([5, 6, 9, 15])  # ep 1 start, ep 1 second frame, ep 1 end, dataset b start
    b = fd.batch(rows, history=3, chunk=3)
    assert b["obs"].shape == (4, 3, 40) and b["action"].shape == (4, 3, 7)
    hist = [[5, 5, 5], [5, 5, 6], [7, 8, 9], [15, 15, 15]]  # oldest first, padded at the start
    chunk = [[5, 6, 7], [6, 7, 8], [9, 9, 9], [15, 16, 17]]  # padded at the end
    for i in range(4):
        torch.testing.assert_close(b["obs"][i], fd.obs[hist[i]])
        torch.testing.assert_close(b["action"][i], fd.action[chunk[i]])
    one = fd.batch(rows)
    assert one["obs"].shape == (4, 40) and one["action"].shape == (4, 7)


def test_heldout_split_is_deterministic_and_episode_level(tmp_path: Path) -> None:
    eps = np.repeat(np.arange(20), 3)
    h1, h2 = heldout_episodes(eps, 0.25, 7), heldout_episodes(eps, 0.25, 7)
    np.testing.assert_array_equal(h1, h2)
    assert h1.size == 5 and np.unique(h1).size == 5
    assert not np.array_equal(h1, heldout_episodes(eps, 0.25, 8))
    ds = read_frames(write_synthetic(tmp_path / "a", 6, 4, 0))
    m = split_mask(ds, 0.3, 0)
    held = set(ds.episode[m].tolist())
    assert held and held.isdisjoint(set(ds.episode[~m].tolist()))
    assert heldout_episodes(np.zeros(3, np.int64), 0.5, 0).tolist() == [0]
    with pytest.raises(PolicyError, match="fraction"):
        heldout_episodes(eps, 1.0, 0)


def test_unknown_task_rejected(tmp_path: Path) -> None:
    _, (a, b) = _frames(tmp_path)
    with pytest.raises(PolicyError, match="stack"):
        load_frames([a, b], build_normalizer([a, b]), ["lift"])


def test_episode_subset_is_seeded_nested_and_capped() -> None:
    episodes = np.repeat([3, 7, 8, 12, 20], 4)  # 5 episodes of 4 frames, non-contiguous ids
    perm = np.random.default_rng(5).permutation(5)  # the documented construction
    ids = np.array([3, 7, 8, 12, 20])
    subsets = [episode_subset(episodes, n, seed=5) for n in range(1, 7)]
    for n, sub in enumerate(subsets[:5], start=1):
        np.testing.assert_array_equal(sub, np.sort(ids[perm[:n]]))
        assert set(sub) <= set(subsets[n])  # nested
    np.testing.assert_array_equal(subsets[5], ids)  # more than there are: all
    with pytest.raises(PolicyError, match="at least 1"):
        episode_subset(episodes, 0, 5)


def test_subset_mask_respects_among(tmp_path: Path) -> None:
    ds = read_frames(write_synthetic(tmp_path / "a", 6, 3, 0, tasks=("lift",)))
    held = split_mask(ds, 0.34, 1)  # 3 episodes held out
    m = subset_mask(ds, 2, seed=4, among=~held)
    kept = np.unique(ds.episode[m])
    assert kept.size == 2 and not (m & held).any()
    assert set(kept) <= set(np.unique(ds.episode[~held]))
    # every frame of a kept episode is kept
    assert m.sum() == 3 * 2
