"""Samplers that draw from several datasets by mixture weights, for outside training loops.

The index space is the one of ``torch.utils.data.ConcatDataset(datasets)``: dataset k's local
index i is the global index ``offsets[k] + i``. The datasets are any objects with ``__len__``
(LeRobot's ``LeRobotDataset``, a ``TensorDataset`` of our frames, ...); only their lengths are
read, once, when the sampler is made.

* ``MixtureSampler`` (``sampler=`` of a ``DataLoader``): every draw picks dataset k with
  probability w_k, then a local index uniformly in ``0 .. len(dataset_k) - 1``.
* ``MixtureBatchSampler`` (``batch_sampler=``): every batch holds |B_k| samples of dataset k,
  |B_k| = w_k B rounded by systematic stochastic rounding (the rule of the bench trainer,
  ``harness/src/training/sampler.rs``: floor(w_k B) each, the remaining samples to datasets by
  one uniform offset over the fractional parts, so E|B_k| = w_k B exactly and the counts sum to
  B), as in the paper's Algorithm 1 (line 5). A batch lists dataset 0's samples first, then
  dataset 1's, and so on.

The weights come from ``policies.mixture.Mixture`` (the ``bench weights`` binary): nothing of a
strategy is computed here. ``from_mixture`` takes ``Mixture.dataset_weights``; ``update(G)`` calls
``Mixture.update(G)`` (Eq. 7) and takes the new weights. New weights apply from the next pass
(``iter(sampler)``, which a ``DataLoader`` calls once per ``iter(loader)``).

Determinism: pass e (e = 0, 1, ... counts the passes; ``set_epoch(e)`` sets the next one, to
replay or resume) draws from a torch generator seeded by SHA-256 of (seed, e), so the same seed,
weights and pass give the same indices. Only torch and the standard library are imported, so the
module also runs in the LeRobot venv (``scripts/lerobot-venv``).
"""

from __future__ import annotations

import bisect
import hashlib
import math
from collections.abc import Iterator, Sequence
from typing import Protocol

import torch
from torch.utils.data import Sampler

TOLERANCE = 1e-6  # |sum w - 1| allowed, as the bench trainer's


class SamplingError(ValueError):
    """Bad sampler input; the message is one line naming the culprit."""


class Sized(Protocol):
    def __len__(self) -> int: ...


class MixtureSource(Protocol):
    """What ``from_mixture`` needs of a ``policies.mixture.Mixture``."""

    @property
    def dataset_weights(self) -> list[float]: ...

    def update(self, alignment: Sequence[float]) -> list[float]: ...


def _name(ds: object, k: int, names: Sequence[str] | None) -> str:
    if names is not None:
        return f"dataset {k} ({names[k]})"
    label = getattr(ds, "repo_id", None) or getattr(ds, "root", None)
    return f"dataset {k} ({label})" if label is not None else f"dataset {k}"


def check_weights(weights: Sequence[float], sizes: Sequence[int],
                  labels: Sequence[str]) -> tuple[float, ...]:
    """The weights as floats, or a ``SamplingError`` naming the first defect."""
    w = tuple(float(x) for x in weights)
    if len(w) != len(sizes):
        raise SamplingError(f"{len(w)} weights for {len(sizes)} datasets")
    for k, x in enumerate(w):
        if not math.isfinite(x) or x < 0.0:
            raise SamplingError(f"weight of {labels[k]} is {x}: weights must be finite and >= 0")
    total = math.fsum(w)
    if abs(total - 1.0) > TOLERANCE:
        raise SamplingError(f"weights sum to {total!r}, not 1 (tolerance {TOLERANCE})")
    for k, (x, n) in enumerate(zip(w, sizes, strict=True)):
        if n == 0 and x > 0.0:
            raise SamplingError(f"{labels[k]} is empty but has weight {x}")
    return w


def pass_generator(seed: int, epoch: int) -> torch.Generator:
    """The torch generator of pass ``epoch`` under ``seed``."""
    digest = hashlib.sha256(f"pyramidbench-mixture-sampler:{seed}:{epoch}".encode()).digest()
    return torch.Generator().manual_seed(int.from_bytes(digest[:8], "little") >> 1)


def batch_counts(weights: Sequence[float], batch_size: int, u: float) -> list[int]:
    """|B_k| for one batch: floor(w_k B), plus one for dataset k iff an integer lies in
    [c_{k-1} - u, c_k - u) (c_k: cumulative fractional parts, u uniform in [0, 1))."""
    total = math.fsum(weights)
    exact = [x / total * batch_size for x in weights]
    counts = [math.floor(x) for x in exact]
    remainder = batch_size - sum(counts)
    fracs = [x - c for x, c in zip(exact, counts, strict=True)]
    last = max((k for k, f in enumerate(fracs) if f > 0.0), default=-1)
    cum = 0.0
    for k in range(last + 1):
        lo = cum
        # the last fractional part closes at R exactly, so the counts sum to B despite rounding
        cum = float(remainder) if k == last else cum + fracs[k]
        counts[k] += max(0, math.ceil(cum - u) - math.ceil(lo - u))
    return counts


class _Mixing:
    """What both samplers share: datasets, weights, the mixture, the pass counter."""

    def __init__(self, datasets: Sequence[Sized], weights: Sequence[float], *, seed: int = 0,
                 names: Sequence[str] | None = None) -> None:
        if len(datasets) == 0:
            raise SamplingError("no datasets to sample from")
        if names is not None and len(names) != len(datasets):
            raise SamplingError(f"{len(names)} names for {len(datasets)} datasets")
        self.sizes = tuple(len(d) for d in datasets)
        self.labels = tuple(_name(d, k, names) for k, d in enumerate(datasets))
        self.offsets = tuple(sum(self.sizes[:k]) for k in range(len(self.sizes)))
        self.seed = int(seed)
        self.epoch = 0
        self.mixture: MixtureSource | None = None
        self._weights = check_weights(weights, self.sizes, self.labels)

    @property
    def weights(self) -> tuple[float, ...]:
        return self._weights

    def set_weights(self, weights: Sequence[float]) -> None:
        """New weights (checked as at construction), used from the next pass."""
        self._weights = check_weights(weights, self.sizes, self.labels)

    def set_epoch(self, epoch: int) -> None:
        """The number of the next pass (passes count up by one from there)."""
        self.epoch = int(epoch)

    def update(self, alignment: Sequence[float]) -> tuple[float, ...]:
        """One Eq. (7) update of the mixture (``Mixture.update``, per-tier alignments G_k, Tier 1
        first) and its new dataset weights for the next pass; returns them."""
        if self.mixture is None:
            raise SamplingError("update needs a sampler made by from_mixture; use set_weights")
        self.set_weights(self.mixture.update(alignment))
        return self._weights

    def locate(self, index: int) -> tuple[int, int]:
        """(dataset k, local index) of a global index."""
        if not 0 <= index < sum(self.sizes):
            raise SamplingError(f"index {index} outside 0..{sum(self.sizes) - 1}")
        k = bisect.bisect_right(self.offsets, index) - 1
        while self.sizes[k] == 0:  # empty datasets share their successor's offset
            k += 1
        return k, index - self.offsets[k]

    def _next_generator(self) -> torch.Generator:
        g = pass_generator(self.seed, self.epoch)
        self.epoch += 1
        return g

    def _draw_local(self, k: int, count: int, g: torch.Generator) -> torch.Tensor:
        return self.offsets[k] + torch.randint(self.sizes[k], (count,), generator=g)


class MixtureSampler(_Mixing, Sampler[int]):
    """``num_samples`` global indices per pass (default: all datasets' frames), each from dataset
    k with probability w_k and uniform inside it."""

    def __init__(self, datasets: Sequence[Sized], weights: Sequence[float], *,
                 num_samples: int | None = None, seed: int = 0,
                 names: Sequence[str] | None = None) -> None:
        super().__init__(datasets, weights, seed=seed, names=names)
        n = sum(self.sizes) if num_samples is None else int(num_samples)
        if n < 1:
            raise SamplingError(f"num_samples is {n}: expected at least 1")
        self.num_samples = n

    @classmethod
    def from_mixture(cls, mixture: MixtureSource, datasets: Sequence[Sized], *,
                     num_samples: int | None = None, seed: int = 0,
                     names: Sequence[str] | None = None) -> MixtureSampler:
        """A sampler with ``mixture.dataset_weights`` (one per dataset, same order) that
        ``update`` keeps in step with the mixture."""
        s = cls(datasets, mixture.dataset_weights, num_samples=num_samples, seed=seed,
                names=names)
        s.mixture = mixture
        return s

    def __len__(self) -> int:
        return self.num_samples

    def __iter__(self) -> Iterator[int]:
        g = self._next_generator()
        w = torch.tensor(self._weights, dtype=torch.float64)
        which = torch.multinomial(w, self.num_samples, replacement=True, generator=g)
        out = torch.empty(self.num_samples, dtype=torch.int64)
        for k in range(len(self.sizes)):
            mask = which == k
            count = int(mask.sum())
            if count:
                out[mask] = self._draw_local(k, count, g)
        return iter(out.tolist())


class MixtureBatchSampler(_Mixing, Sampler[list[int]]):
    """``num_batches`` batches per pass, each with |B_k| = w_k B samples of dataset k (systematic
    stochastic rounding), uniform inside each dataset."""

    def __init__(self, datasets: Sequence[Sized], weights: Sequence[float], *, batch_size: int,
                 num_batches: int, seed: int = 0, names: Sequence[str] | None = None) -> None:
        super().__init__(datasets, weights, seed=seed, names=names)
        if int(batch_size) < 1:
            raise SamplingError(f"batch_size is {batch_size}: expected at least 1")
        if int(num_batches) < 1:
            raise SamplingError(f"num_batches is {num_batches}: expected at least 1")
        self.batch_size = int(batch_size)
        self.num_batches = int(num_batches)

    @classmethod
    def from_mixture(cls, mixture: MixtureSource, datasets: Sequence[Sized], *, batch_size: int,
                     num_batches: int, seed: int = 0,
                     names: Sequence[str] | None = None) -> MixtureBatchSampler:
        """A batch sampler with ``mixture.dataset_weights`` that ``update`` keeps in step with
        the mixture."""
        s = cls(datasets, mixture.dataset_weights, batch_size=batch_size,
                num_batches=num_batches, seed=seed, names=names)
        s.mixture = mixture
        return s

    def __len__(self) -> int:
        return self.num_batches

    def __iter__(self) -> Iterator[list[int]]:
        g = self._next_generator()
        w = self._weights
        batches = []
        for _ in range(self.num_batches):
            u = float(torch.rand((), dtype=torch.float64, generator=g))
            counts = batch_counts(w, self.batch_size, u)
            parts = [self._draw_local(k, c, g) for k, c in enumerate(counts) if c]
            batches.append(torch.cat(parts).tolist())
        return iter(batches)
