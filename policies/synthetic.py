"""Synthetic LeRobot v3.0 datasets with a known expert, for tests and benchmarks without a corpus.

The "expert" is a fixed random map: ``action = tanh(state[:, :8] @ W + b_task)`` (W, b from
``expert_seed``); states follow a smooth random walk (AR(1)), object features past the first 8
dimensions are zero (like the envs' zero padding). ``label_noise`` adds Gaussian noise to the
labels and ``corrupt_fraction`` replaces that fraction of labels by uniform random actions: the
noisy-label datasets of the quality tests. Every episode is a success (every frame's ``success``
is True); the datasets are written by the format's one writer, ``envs.collect.lerobot_v3``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from envs.collect.lerobot_v3 import EpisodeData, write_dataset

STATE_DIM, ACTION_DIM, ACTIVE = 40, 7, 8
FPS = 20
PROFILE = "synthetic"


def expert_params(n_tasks: int, expert_seed: int = 1234) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(expert_seed)
    w = rng.normal(0.0, 0.6, size=(ACTIVE, ACTION_DIM))
    b = rng.normal(0.0, 0.5, size=(n_tasks, ACTION_DIM))
    return w, b


def make_episodes(
    n_episodes: int,
    length: int,
    seed: int,
    embodiments: tuple[str, ...] = ("Panda",),
    tasks: tuple[str, ...] = ("lift",),
    label_noise: float = 0.0,
    corrupt_fraction: float = 0.0,
    expert_seed: int = 1234,
    all_tasks: tuple[str, ...] | None = None,
) -> list[EpisodeData]:
    rng = np.random.default_rng(seed)
    vocab = tuple(all_tasks or tasks)
    w, b = expert_params(len(vocab), expert_seed)
    episodes = []
    for i in range(n_episodes):
        emb = embodiments[i % len(embodiments)]
        task = tasks[i % len(tasks)]
        offset = 0.5 * (embodiments.index(emb))  # embodiments differ in their state statistics
        s = np.zeros((length, STATE_DIM))
        x = rng.normal(0.0, 1.0, ACTIVE)
        for t in range(length):
            x = 0.9 * x + rng.normal(0.0, 0.45, ACTIVE)
            s[t, :ACTIVE] = x + offset
        a = np.tanh((s[:, :ACTIVE] - offset) @ w + b[vocab.index(task)])
        if label_noise > 0:
            a = a + rng.normal(0.0, label_noise, a.shape)
        if corrupt_fraction > 0:
            bad = rng.random(length) < corrupt_fraction
            a[bad] = rng.uniform(-1.0, 1.0, (int(bad.sum()), ACTION_DIM))
        a = np.clip(a, -1.0, 1.0)
        episodes.append(EpisodeData(task, emb, s.astype(np.float32), a.astype(np.float32),
                                    np.ones(length, bool), seed=i))
    return episodes


def write_synthetic(root: str | os.PathLike[str], n_episodes: int = 8, length: int = 30,
                    seed: int = 0, **kwargs: object) -> Path:
    """``make_episodes`` written as a dataset folder at ``root`` (a new or empty folder)."""
    episodes = make_episodes(n_episodes, length, seed, **kwargs)  # type: ignore[arg-type]
    robots = ",".join(sorted({e.embodiment for e in episodes}))
    return write_dataset(root, episodes, fps=FPS, profile=PROFILE, robot_type=robots)
