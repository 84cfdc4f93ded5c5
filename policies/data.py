"""Frames of one or many datasets as contiguous float32 tensors, ready to be gathered into batches.

Row order: datasets in the order given, inside a dataset (episode_index, frame_index) order. The
Rust scheduler draws *local* indices ``0 <= i < n_k`` per dataset (``FrameData.sizes``); with a
held-out split the local index space covers the training frames only.

Observation history (``history = H``): the H most recent observations of the same episode,
oldest first, padded at an episode's start by repeating its first frame. Action chunking
(``chunk = C``): the actions of frames t .. t+C-1 of the same episode, padded at its end by
repeating its last action.

Held-out split (``heldout_episodes``): episode-level and deterministic: the episodes of a dataset
are permuted by ``numpy.random.default_rng(seed)`` and the first ``ceil(fraction * n_episodes)``
are held out (at least one, and at least one kept for training when the dataset has two or
more episodes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from envs.collect.lerobot_v3 import RawDataset
from policies.errors import PolicyError
from policies.normalize import Normalizer

Batch = dict[str, torch.Tensor]


def heldout_episodes(episodes: np.ndarray, fraction: float, seed: int) -> np.ndarray:
    """The held-out episode ids (sorted) of one dataset, given its per-frame episode ids."""
    if not 0.0 < fraction < 1.0:
        raise PolicyError(f"held-out fraction {fraction}: expected 0 < fraction < 1")
    ids = np.unique(episodes)
    n = ids.size
    k = max(1, math.ceil(fraction * n))
    if n >= 2:
        k = min(k, n - 1)
    perm = np.random.default_rng(seed).permutation(n)
    return np.sort(ids[perm[:k]])


def split_mask(ds: RawDataset, fraction: float, seed: int) -> np.ndarray:
    """Boolean mask over ``ds``'s frames: True for held-out frames."""
    return np.isin(ds.episode, heldout_episodes(ds.episode, fraction, seed))


def episode_subset(episodes: np.ndarray, n_keep: int, seed: int) -> np.ndarray:
    """The kept episode ids (sorted) among the per-frame ids ``episodes``: the first ``n_keep`` of
    a ``numpy.random.default_rng(seed)`` permutation of the distinct ids (all of them when there
    are at most ``n_keep``). The subset for ``n`` is contained in the one for ``n + 1``."""
    if n_keep < 1:
        raise PolicyError(f"episode subset of {n_keep}: expected at least 1 episode")
    ids = np.unique(episodes)
    perm = np.random.default_rng(seed).permutation(ids.size)
    return np.sort(ids[perm[:n_keep]])


def subset_mask(ds: RawDataset, n_keep: int, seed: int, among: np.ndarray | None = None
                ) -> np.ndarray:
    """Boolean mask over ``ds``'s frames: the frames of ``episode_subset`` of the episodes that
    have a frame in ``among`` (a frame mask; default every frame), intersected with ``among``."""
    among = np.ones(ds.n_frames, bool) if among is None else among
    kept = episode_subset(ds.episode[among], n_keep, seed)
    return among & np.isin(ds.episode, kept)


def task_vocab(datasets: list[RawDataset]) -> list[str]:
    """The sorted union of the datasets' task strings."""
    return sorted({t for ds in datasets for t in ds.tasks})


@dataclass
class FrameData:
    obs: torch.Tensor  # float32 [N, S], normalised
    action: torch.Tensor  # float32 [N, A], normalised
    task: torch.Tensor  # int64 [N], index into the task vocabulary
    embodiment: torch.Tensor  # int64 [N], normaliser row (last row = unseen embodiment)
    episode: torch.Tensor  # int64 [N], unique over all datasets
    dataset: torch.Tensor  # int64 [N], position in the dataset list
    ep_start: torch.Tensor  # int64 [N], row of the episode's first frame
    ep_end: torch.Tensor  # int64 [N], row of the episode's last frame
    offsets: np.ndarray  # int64 [K + 1], first row of each dataset
    episodes_per_dataset: list[int]
    names: list[str]

    @property
    def sizes(self) -> list[int]:
        return np.diff(self.offsets).astype(int).tolist()

    @property
    def n_rows(self) -> int:
        return int(self.obs.shape[0])

    def rows(self, dataset: int, local: np.ndarray) -> np.ndarray:
        """Global rows for ``local`` indices of dataset ``dataset`` (bounds checked)."""
        local = np.asarray(local, np.int64)
        n = int(self.offsets[dataset + 1] - self.offsets[dataset])
        if local.size and (local.min() < 0 or local.max() >= n):
            raise PolicyError(
                f"dataset {dataset} ({self.names[dataset]}): index out of range 0..{n - 1}"
            )
        return local + self.offsets[dataset]

    def batch(self, rows: torch.Tensor, history: int = 1, chunk: int = 1) -> Batch:
        """Gather a batch: obs [B, S] or [B, H, S]; action [B, A] or [B, C, A]; task; embodiment."""
        if history > 1:
            back = torch.arange(history - 1, -1, -1, dtype=torch.int64)
            idx = torch.maximum(rows[:, None] - back, self.ep_start[rows][:, None])
            obs = self.obs[idx]
        else:
            obs = self.obs[rows]
        if chunk > 1:
            fwd = torch.arange(chunk, dtype=torch.int64)
            idx = torch.minimum(rows[:, None] + fwd, self.ep_end[rows][:, None])
            action = self.action[idx]
        else:
            action = self.action[rows]
        return {"obs": obs, "action": action, "task": self.task[rows],
                "embodiment": self.embodiment[rows]}


def load_frames(
    datasets: list[RawDataset],
    normalizer: Normalizer,
    tasks: list[str],
    keep: list[np.ndarray] | None = None,
) -> FrameData:
    """Concatenate (the ``keep`` masked frames of) ``datasets`` into normalised tensors."""
    task_id = {t: i for i, t in enumerate(tasks)}
    obs, act, task, emb, epi, dsi, start, end, offsets = [], [], [], [], [], [], [], [], [0]
    n_eps: list[int] = []
    ep_base = 0
    for k, ds in enumerate(datasets):
        mask = np.ones(ds.n_frames, bool) if keep is None else keep[k]
        if mask.shape != (ds.n_frames,):
            raise PolicyError(f"{ds.root}: split mask has the wrong length")
        missing = sorted({ds.tasks[i] for i in np.unique(ds.task_index)} - set(task_id))
        if missing:
            raise PolicyError(f"{ds.root}: task(s) {missing} not in the task vocabulary")
        state = ds.state[mask]
        if state.shape[0] == 0:
            raise PolicyError(f"{ds.root}: no frames left after the split")
        rows = normalizer.rows([e for e, m in zip(ds.embodiment, mask, strict=True) if m])
        if state.shape[1] != normalizer.obs_mean.shape[1]:
            raise PolicyError(f"{ds.root}: observation.state has {state.shape[1]} dims, "
                              f"the normaliser {normalizer.obs_mean.shape[1]}")
        if ds.action.shape[1] != normalizer.act_mean.shape[1]:
            raise PolicyError(f"{ds.root}: action has {ds.action.shape[1]} dims, "
                              f"the normaliser {normalizer.act_mean.shape[1]}")
        obs.append(normalizer.normalize_obs(state, rows))
        act.append(normalizer.normalize_action(ds.action[mask], rows))
        local_to_global = np.array([task_id.get(t, -1) for t in ds.tasks], np.int64)
        task.append(local_to_global[ds.task_index[mask]])
        emb.append(rows)
        # Episodes: renumber 0.. inside the dataset, then shift to be unique overall.
        _, ep_local = np.unique(ds.episode[mask], return_inverse=True)
        epi.append(ep_local + ep_base)
        n_ep = int(ep_local.max()) + 1
        n_eps.append(n_ep)
        ep_base += n_ep
        dsi.append(np.full(state.shape[0], k, np.int64))
        first = np.r_[True, ep_local[1:] != ep_local[:-1]]
        last = np.r_[ep_local[1:] != ep_local[:-1], True]
        base = offsets[-1]
        start_rows = np.flatnonzero(first) + base
        end_rows = np.flatnonzero(last) + base
        start.append(start_rows[ep_local])
        end.append(end_rows[ep_local])
        offsets.append(base + state.shape[0])

    def cat(xs: list[np.ndarray], dtype: torch.dtype) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(np.concatenate(xs))).to(dtype)

    return FrameData(
        obs=cat(obs, torch.float32),
        action=cat(act, torch.float32),
        task=cat(task, torch.int64),
        embodiment=cat(emb, torch.int64),
        episode=cat(epi, torch.int64),
        dataset=cat(dsi, torch.int64),
        ep_start=cat(start, torch.int64),
        ep_end=cat(end, torch.int64),
        offsets=np.asarray(offsets, np.int64),
        episodes_per_dataset=n_eps,
        names=[ds.name for ds in datasets],
    )
