"""The step-wise trainer the Rust scheduler drives through pyo3.

Rust owns the schedule: at every step it decides how many samples each dataset contributes and
which (local) frame indices they are, and calls ``Trainer.step``; every Δ steps it calls
``Trainer.gradient_gram`` (the inner products of the per-tier gradients, and of the held-out
split's for the held-out target), from which Rust forms G_k. Python does the tensors.

Index spaces:

* ``step(indices_per_dataset)`` and ``per_dataset_loss``: one int array per dataset (order of
  ``dataset_paths``), local indices ``0 <= i < frames`` (``dataset_sizes()``; with
  ``heldout_fraction > 0`` only the training frames are indexable).
* ``per_group_gradients`` / ``alignment``: one array per *group*. With ``tiers`` given, group g is
  the g-th smallest tier id and its index space is the concatenation of its datasets' frames in
  ``dataset_paths`` order (``group_sizes()``); without tiers, groups are the datasets (local
  indices).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from envs.collect.lerobot_v3 import RawDataset, read_frames
from policies import registry
from policies.config import TrainConfig
from policies.data import Batch, FrameData, load_frames, split_mask, subset_mask, task_vocab
from policies.errors import PolicyError
from policies.export import Policy, save_policy
from policies.files import atomic_torch_save
from policies.gram import cross_gram, gram
from policies.models.base import ModelSpec
from policies.normalize import build_normalizer

torch.set_num_threads(1)

CHECKPOINT_FORMAT = "pyramidbench-checkpoint-v1"


def cosine_factor(step: int, cfg: TrainConfig) -> float:
    """LR multiplier after ``step`` optimiser steps: linear warm-up, then cosine to min_lr_ratio."""
    if step < cfg.warmup_steps:
        return (step + 1) / cfg.warmup_steps
    span = max(1, cfg.total_steps - cfg.warmup_steps)
    progress = min(1.0, (step - cfg.warmup_steps) / span)
    return cfg.min_lr_ratio + (1.0 - cfg.min_lr_ratio) * 0.5 * (1.0 + math.cos(math.pi * progress))


class Trainer:
    def __init__(
        self,
        config: dict[str, Any],
        dataset_paths: list[str],
        tiers: list[int] | None = None,
        reader: Callable[[str], RawDataset] = read_frames,
    ) -> None:
        """``reader`` reads a dataset folder into its training view (every dataset, the
        statistics' and the evaluation ones): ``read_frames`` (PyramidBench's columns) or
        ``policies.own_data.reader(state_key, action_key)`` (a user's own features)."""
        torch.set_num_threads(1)
        self.reader = reader
        self.cfg = TrainConfig.from_dict(config)
        if not dataset_paths:
            raise PolicyError("Trainer: no dataset paths")
        self.paths = [str(p) for p in dataset_paths]
        raws = [reader(p) for p in self.paths]
        stats_raws = [reader(p) for p in self.cfg.stats_paths or []]
        self.normalizer = build_normalizer(
            stats_raws or raws, self.cfg.action_norm, fallback=raws if stats_raws else None,
            pooled_only=self.cfg.normalizer == "pooled",
        )
        self.tasks = list(self.cfg.tasks) if self.cfg.tasks else task_vocab(raws + stats_raws)
        train_keep: list[np.ndarray] | None = None
        self.split_data: FrameData | None = None
        if self.cfg.heldout_fraction > 0:
            held = [split_mask(r, self.cfg.heldout_fraction, self.cfg.split_seed) for r in raws]
            train_keep = [~m for m in held]
            self.split_data = load_frames(raws, self.normalizer, self.tasks, keep=held)
        caps = self.cfg.episode_caps(len(raws))
        if caps is not None:
            among: list[np.ndarray | None] = list(train_keep or [None] * len(raws))
            train_keep = [subset_mask(r, cap, self.cfg.subset_seed, keep)
                          for r, cap, keep in zip(raws, caps, among, strict=True)]
        self.data = load_frames(raws, self.normalizer, self.tasks, keep=train_keep)
        self._eval_cache: dict[tuple[str, ...], FrameData] = {}
        self.spec = ModelSpec(
            obs_dim=int(self.data.obs.shape[1]),
            action_dim=int(self.data.action.shape[1]),
            n_tasks=len(self.tasks),
            n_embodiments=len(self.normalizer.embodiments) + 1,
            history=self.cfg.history,
            chunk=self.cfg.chunk,
            loss=self.cfg.loss,
        )
        torch.manual_seed(self.cfg.seed)
        self.model = registry.build(self.cfg.model, self.spec, self.cfg.model_params)
        self.model.train()
        self.params = [p for p in self.model.parameters() if p.requires_grad]
        if not self.params:
            raise PolicyError(f"policy {self.cfg.model!r}: has no trainable parameters")
        # fused AdamW: the same update as the reference implementation, ~1.5x faster on CPU.
        self.optimizer = torch.optim.AdamW(
            self.params, lr=self.cfg.lr, betas=self.cfg.betas,
            weight_decay=self.cfg.weight_decay, fused=True,
        )
        cfg = self.cfg
        self.scheduler = torch.optim.lr_scheduler.LambdaLR(
            self.optimizer, lambda s: cosine_factor(s, cfg)
        )
        self.rng = np.random.default_rng(self.cfg.seed)
        self._noise_gen = torch.Generator().manual_seed(self.cfg.seed + 1)
        self.step_count = 0
        self._set_groups(tiers)
        self._policy: Policy | None = None

    # -- index spaces -----------------------------------------------------------------------

    def _set_groups(self, tiers: list[int] | None) -> None:
        n = len(self.paths)
        if tiers is None:
            self.tiers = None
            self.group_rows = [
                torch.arange(int(self.data.offsets[k]), int(self.data.offsets[k + 1]))
                for k in range(n)
            ]
            return
        tiers = [int(t) for t in tiers]
        if len(tiers) != n:
            raise PolicyError(f"Trainer: {len(tiers)} tiers for {n} datasets")
        self.tiers = tiers
        self.group_rows = [
            torch.cat([torch.arange(int(self.data.offsets[k]), int(self.data.offsets[k + 1]))
                       for k in range(n) if tiers[k] == t])
            for t in sorted(set(tiers))
        ]

    def dataset_sizes(self) -> list[dict[str, Any]]:
        """Per dataset (order of dataset_paths): name, indexable frames, episodes."""
        return [
            {"name": name, "frames": f, "episodes": e}
            for name, f, e in zip(
                self.data.names, self.data.sizes, self.data.episodes_per_dataset, strict=True
            )
        ]

    def episode_bounds(self) -> list[list[tuple[int, int]]]:
        """Per dataset (order of dataset_paths), its episodes as (first local frame, frames),
        in order: they tile the local index space of ``step`` (episodes are contiguous rows)."""
        out = []
        for k in range(len(self.paths)):
            lo, hi = int(self.data.offsets[k]), int(self.data.offsets[k + 1])
            starts = np.unique(self.data.ep_start[lo:hi].numpy()) - lo
            ends = np.r_[starts[1:], hi - lo]
            out.append([(int(a), int(b - a)) for a, b in zip(starts, ends, strict=True)])
        return out

    def group_sizes(self) -> list[int]:
        return [int(r.numel()) for r in self.group_rows]

    def _rows(self, indices_per_dataset: list[np.ndarray]) -> torch.Tensor:
        if len(indices_per_dataset) != len(self.paths):
            raise PolicyError(
                f"got {len(indices_per_dataset)} index arrays for {len(self.paths)} datasets"
            )
        rows = [self.data.rows(k, idx) for k, idx in enumerate(indices_per_dataset)]
        return torch.from_numpy(np.concatenate(rows))

    def _group_rows(self, g: int, idx: np.ndarray) -> torch.Tensor:
        space = self.group_rows[g]
        t = torch.as_tensor(np.asarray(idx, np.int64))
        if t.numel() == 0:
            raise PolicyError(f"group {g}: empty index array")
        if int(t.min()) < 0 or int(t.max()) >= space.numel():
            raise PolicyError(f"group {g}: index out of range 0..{space.numel() - 1}")
        return space[t]

    def _batch(self, rows: torch.Tensor, data: FrameData | None = None) -> Batch:
        return (data or self.data).batch(rows, self.cfg.history, self.cfg.chunk)

    # -- training ---------------------------------------------------------------------------

    def step(self, indices_per_dataset: list[np.ndarray]) -> float:
        """One AdamW step on the union batch; returns its mean loss (before the update)."""
        rows = self._rows(indices_per_dataset)
        if rows.numel() == 0:
            raise PolicyError("step: empty batch")
        batch = self._batch(rows)
        if self.cfg.obs_noise > 0:
            noise = torch.randn(batch["obs"].shape, generator=self._noise_gen)
            batch["obs"] = batch["obs"] + self.cfg.obs_noise * noise
        self.optimizer.zero_grad(set_to_none=True)
        loss = self.model.loss(batch)
        loss.backward()
        if self.cfg.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(self.params, self.cfg.grad_clip)
        self.optimizer.step()
        self.scheduler.step()
        self.step_count += 1
        return float(loss.detach())

    def lr(self) -> float:
        return float(self.optimizer.param_groups[0]["lr"])

    def sample_indices(self, counts: list[int]) -> list[np.ndarray]:
        """Uniform local indices (with replacement), ``counts[k]`` from dataset k, from the
        trainer's own seeded generator (for Python-only use; Rust draws its own)."""
        return [self.rng.integers(0, n, size=int(c)) for n, c in
                zip(self.data.sizes, counts, strict=True)]

    # -- gradients and alignment ------------------------------------------------------------

    # Rows per backward pass of ``_flat_grad``: a whole-trajectory alignment batch (128 episodes
    # of ~150 frames per tier) is taken in chunks so memory stays bounded.
    grad_chunk: int = 4096

    def _flat_grad(
        self, rows: torch.Tensor, data: FrameData | None = None
    ) -> tuple[torch.Tensor, float]:
        """(gradient of the mean loss over ``rows``, that mean loss). Over more than
        ``grad_chunk`` rows, the sum of each chunk's mean-loss gradient times its share of the
        rows: the same gradient, since every model's loss is a mean over rows."""
        n = rows.numel()
        flat = torch.zeros(sum(p.numel() for p in self.params))
        total = 0.0
        for s in range(0, n, max(1, self.grad_chunk)):
            r = rows[s: s + self.grad_chunk]
            loss = self.model.loss(self._batch(r, data))
            grads = torch.autograd.grad(loss, self.params, allow_unused=True)
            part = torch.cat([
                (g if g is not None else torch.zeros_like(p)).reshape(-1)
                for g, p in zip(grads, self.params, strict=True)
            ])
            if r.numel() == n:
                return part, float(loss.detach())
            flat += part * (r.numel() / n)
            total += float(loss.detach()) * r.numel()
        return flat, total / max(n, 1)

    def per_group_gradients(self, indices_per_group: list[np.ndarray]) -> np.ndarray:
        """[G, P] float32: the gradient of each group's mean loss, flattened over all trainable
        parameters (in ``model.parameters()`` order). Parameters and optimiser are untouched."""
        return self._group_grads(indices_per_group)[0].numpy()

    def _group_grads(self, indices_per_group: list[np.ndarray]) -> tuple[torch.Tensor, np.ndarray]:
        if len(indices_per_group) != len(self.group_rows):
            raise PolicyError(
                f"got {len(indices_per_group)} index arrays for {len(self.group_rows)} groups"
            )
        out, losses = [], []
        for g, idx in enumerate(indices_per_group):
            flat, loss = self._flat_grad(self._group_rows(g, idx))
            out.append(flat)
            losses.append(loss)
        return torch.stack(out), np.asarray(losses, np.float64)

    def alignment(
        self, indices_per_group: list[np.ndarray], weights: np.ndarray | list[float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """(G, losses): g_k = gradient of group k's mean loss, g = sum_k w_k g_k,
        G_k = <g_k, g> / (|g_k| |g|) (0 where a norm is 0), in float64; losses[k] = group k's
        mean loss. Does not step."""
        w = np.asarray(weights, np.float64)
        if w.shape != (len(self.group_rows),):
            raise PolicyError(f"alignment: {w.size} weights for {len(self.group_rows)} groups")
        grads, losses = self._group_grads(indices_per_group)
        g64 = grads.to(torch.float64)
        full = (torch.from_numpy(w)[:, None] * g64).sum(0)
        dots = g64 @ full
        norms = torch.linalg.vector_norm(g64, dim=1) * torch.linalg.vector_norm(full)
        cos = torch.where(norms > 0, dots / torch.where(norms > 0, norms, 1.0), 0.0)
        return cos.numpy(), losses

    def frame_count(self, paths: list[str]) -> int:
        """Frames of the datasets at ``paths`` (the index space of ``gradient_gram``'s held-out
        indices), loaded under this trainer's normaliser."""
        return int(self.eval_data(list(paths)).n_rows)

    def gradient_gram(
        self,
        indices_per_group: list[np.ndarray],
        heldout: tuple[list[str], np.ndarray] | None = None,
        second: list[np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(M, losses): M, flattened row-major in float64, is the Gram matrix <g_i, g_j> of the
        groups' mean-loss gradients (``per_group_gradients``), with one more row and column when
        ``heldout = (paths, indices)`` gives frames of held-out datasets (indices into their
        concatenated frames, ``frame_count``): the gradient of their mean loss. Every alignment
        target (Eq. 7's mixture, leave-one-out, held-out) is a function of M. With ``second``
        (a second, independent index array per group) M is instead the symmetrised cross Gram
        ``(G_A G_Bᵀ + G_B G_Aᵀ)/2`` of the two batches' gradients (``policies.gram``: unbiased
        for the true gradients' Gram, the diagonal included; not always PSD); losses are batch
        A's. Does not step."""
        grads, losses = self._group_grads(indices_per_group)
        if second is not None:
            if heldout is not None:
                raise PolicyError("gradient_gram: a two-batch Gram with a held-out gradient "
                                  "is not built")
            grads_b, _ = self._group_grads(second)
            return cross_gram(grads, grads_b).reshape(-1).numpy(), losses
        if heldout is not None:
            paths, idx = heldout
            data = self.eval_data(list(paths))
            t = torch.as_tensor(np.asarray(idx, np.int64))
            if t.numel() == 0 or int(t.min()) < 0 or int(t.max()) >= data.n_rows:
                raise PolicyError(f"held-out indices must lie in 0..{data.n_rows - 1}")
            flat, _ = self._flat_grad(t, data)
            grads = torch.cat([grads, flat[None, :]])
        return gram(grads).reshape(-1).numpy(), losses

    # -- evaluation -------------------------------------------------------------------------

    @torch.no_grad()
    def _mean_loss(self, rows: torch.Tensor, data: FrameData) -> float:
        was = self.model.training
        self.model.eval()
        total, n = 0.0, 0
        try:
            for s in range(0, rows.numel(), self.cfg.eval_batch):
                r = rows[s: s + self.cfg.eval_batch]
                total += float(self.model.loss(self._batch(r, data))) * r.numel()
                n += r.numel()
        finally:
            self.model.train(was)
        return total / max(n, 1)

    def per_dataset_loss(self, indices_per_dataset: list[np.ndarray]) -> np.ndarray:
        """Mean loss per dataset on the given local indices (NaN for an empty array); no grad."""
        if len(indices_per_dataset) != len(self.paths):
            raise PolicyError(
                f"got {len(indices_per_dataset)} index arrays for {len(self.paths)} datasets"
            )
        out = []
        for k, idx in enumerate(indices_per_dataset):
            rows = torch.from_numpy(self.data.rows(k, idx))
            out.append(self._mean_loss(rows, self.data) if rows.numel() else float("nan"))
        return np.asarray(out, np.float64)

    def eval_data(
        self, paths: list[str], split: tuple[float, int] | None = None
    ) -> FrameData:
        """Frames of ``paths`` under this trainer's normaliser and task vocabulary (cached); with
        ``split = (fraction, seed)`` only their held-out episodes (``policies.data.split_mask``)."""
        key = (*(str(p) for p in paths), repr(split))
        if key not in self._eval_cache:
            raws = [self.reader(p) for p in paths]
            keep = None if split is None else [split_mask(r, split[0], split[1]) for r in raws]
            self._eval_cache[key] = load_frames(raws, self.normalizer, self.tasks, keep=keep)
        return self._eval_cache[key]

    def heldout_loss(
        self, source: str | list[str] = "split", split: tuple[float, int] | None = None
    ) -> float:
        """Mean per-frame loss on the held-out split of the training datasets (``"split"``) or
        on the datasets at the given paths (every frame, or with ``split = (fraction, seed)``
        their held-out episodes only), normalised with this trainer's normaliser."""
        if source == "split":
            if self.split_data is None:
                raise PolicyError("heldout_loss('split'): config has heldout_fraction = 0")
            data = self.split_data
        else:
            if isinstance(source, str):
                source = [source]
            data = self.eval_data(list(source), split)
        return self._mean_loss(torch.arange(data.n_rows), data)

    # -- checkpoints ------------------------------------------------------------------------

    def _fingerprint(self) -> list[Any]:
        return [[n, s] for n, s in zip(self.data.names, self.data.sizes, strict=True)]

    def save_checkpoint(self, path: str | os.PathLike[str]) -> None:
        """Everything a resumed run needs, written atomically (temp file, fsync, rename)."""
        atomic_torch_save(
            {
                "format": CHECKPOINT_FORMAT,
                "step": self.step_count,
                "config": self.cfg.to_dict(),
                "fingerprint": self._fingerprint(),
                "model": self.model.state_dict(),
                "optimizer": self.optimizer.state_dict(),
                "scheduler": self.scheduler.state_dict(),
                "torch_rng": torch.get_rng_state(),
                "numpy_rng": self.rng.bit_generator.state,
                "noise_rng": self._noise_gen.get_state(),
            },
            path,
        )

    def load_checkpoint(self, path: str | os.PathLike[str]) -> None:
        try:
            ck = torch.load(path, map_location="cpu", weights_only=True)
        except FileNotFoundError:
            raise PolicyError(f"{path}: checkpoint not found") from None
        except Exception as e:  # noqa: BLE001 - any unpickling failure is a bad file
            raise PolicyError(f"{path}: not a readable checkpoint ({e})") from None
        if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
            raise PolicyError(f"{path}: not a {CHECKPOINT_FORMAT} file")
        if ck["config"] != self.cfg.to_dict():
            diff = sorted(k for k, v in self.cfg.to_dict().items() if ck["config"].get(k) != v)
            raise PolicyError(f"{path}: checkpoint config differs in {', '.join(diff)}")
        if ck["fingerprint"] != self._fingerprint():
            raise PolicyError(f"{path}: checkpoint was trained on other datasets")
        self.model.load_state_dict(ck["model"])
        self.optimizer.load_state_dict(ck["optimizer"])
        self.scheduler.load_state_dict(ck["scheduler"])
        torch.set_rng_state(ck["torch_rng"])
        self.rng.bit_generator.state = ck["numpy_rng"]
        if "noise_rng" in ck:  # checkpoints written before obs_noise existed have none
            self._noise_gen.set_state(ck["noise_rng"])
        self.step_count = int(ck["step"])

    # -- evaluation policy ------------------------------------------------------------------

    def policy(self) -> Policy:
        """An evaluation ``policies.export.Policy`` sharing this trainer's model."""
        return Policy(self.model, self.spec, self.normalizer, self.tasks,
                      execution=self.cfg.execution, ensemble_decay=self.cfg.ensemble_decay)

    def act(self, obs: dict[str, np.ndarray] | np.ndarray, task: str | None = None,
            embodiment: str | None = None) -> np.ndarray:
        """Action for one raw observation (``{"state": ...}`` or the state array); keeps the
        observation history between calls (``reset_policy`` clears it)."""
        if self._policy is None:
            self._policy = self.policy()
        if task is not None or embodiment is not None:
            self._policy.set_context(task, embodiment)
        return self._policy.act(obs)

    def reset_policy(self, task: str | None = None, embodiment: str | None = None) -> None:
        if self._policy is None:
            self._policy = self.policy()
        self._policy.reset(task, embodiment)

    def export_policy(self, path: str | os.PathLike[str]) -> None:
        save_policy(path, self)
