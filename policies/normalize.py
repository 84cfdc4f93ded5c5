"""Per-embodiment observation/action normalisation from the datasets' per-embodiment statistics.

How statistics combine:

* Per dataset and embodiment, the source is ``RawDataset.stats_by_embodiment[emb]`` (exact: from
  ``meta/stats_by_embodiment.json``, or computed from the frames the same way for a dataset
  without that file; see ``envs.collect.lerobot_v3.read_frames``), with that embodiment's frame
  count as weight.
* Across datasets of one embodiment the statistics pool exactly as if the frames were
  concatenated: count-weighted mean, variance by the law of total variance
  (``sum n_i (s_i^2 + (m_i - m)^2) / sum n_i``), min of the mins, max of the maxes (q01/q99 are not
  used).
* An extra row ``"*"`` pools every embodiment; an embodiment the normaliser has never seen (an
  unseen robot at evaluation) uses it.
* ``x_norm = (x - mean) / std_eff`` with ``std_eff = 1`` where ``std < 1e-6`` (constant features
  such as zero padding) and ``max(std, 1e-3)`` elsewhere. ``action_norm = "none"`` keeps actions
  as they are (they are already in [-1, 1]).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from envs.collect.lerobot_v3 import ACTION, STATE, STATS_BY_EMBODIMENT_PATH, RawDataset
from policies.errors import PolicyError

POOLED = "*"


@dataclass
class FeatureStats:
    count: float
    mean: np.ndarray
    var: np.ndarray
    min: np.ndarray
    max: np.ndarray

    @staticmethod
    def from_json(d: dict[str, Any], count: float, where: str) -> FeatureStats:
        try:
            mean = np.asarray(d["mean"], np.float64)
            std = np.asarray(d["std"], np.float64)
            lo = np.asarray(d.get("min", mean), np.float64)
            hi = np.asarray(d.get("max", mean), np.float64)
        except KeyError as e:
            raise PolicyError(f"{where}: statistics lack {e.args[0]!r}") from None
        if mean.shape != std.shape:
            raise PolicyError(f"{where}: mean and std have different shapes")
        return FeatureStats(count, mean, std**2, lo, hi)


def combine(parts: list[FeatureStats]) -> FeatureStats:
    """Pool statistics as if the underlying frames were concatenated."""
    if not parts:
        raise PolicyError("no statistics to combine")
    n = np.array([p.count for p in parts], np.float64)
    total = n.sum()
    if total <= 0:
        raise PolicyError("statistics with zero total count")
    w = (n / total)[:, None]
    means = np.stack([p.mean for p in parts])
    mean = (w * means).sum(0)
    var = (w * (np.stack([p.var for p in parts]) + (means - mean) ** 2)).sum(0)
    return FeatureStats(
        total,
        mean,
        var,
        np.min(np.stack([p.min for p in parts]), 0),
        np.max(np.stack([p.max for p in parts]), 0),
    )


def effective_std(var: np.ndarray) -> np.ndarray:
    std = np.sqrt(np.maximum(var, 0.0))
    return np.where(std < 1e-6, 1.0, np.maximum(std, 1e-3))


def dataset_stats(ds: RawDataset, feature: str) -> dict[str, FeatureStats]:
    """Per-embodiment statistics of one dataset for ``feature`` (see the module doc)."""
    emb = np.asarray(ds.embodiment)
    out: dict[str, FeatureStats] = {}
    for e in sorted(set(ds.embodiment)):
        count = float((emb == e).sum())
        where = f"{ds.root / STATS_BY_EMBODIMENT_PATH}[{e}]"
        d = ds.stats_by_embodiment[e].get(feature)
        if d is None:
            raise PolicyError(f"{where}: no statistics for feature {feature!r}")
        out[e] = FeatureStats.from_json(d, count, where)
    return out


@dataclass
class Normalizer:
    """Rows per embodiment (last row: the pooled ``"*"``)."""

    embodiments: list[str]
    obs_mean: np.ndarray  # [E+1, S]
    obs_std: np.ndarray
    act_mean: np.ndarray  # [E+1, A]
    act_std: np.ndarray

    def row(self, embodiment: str) -> int:
        try:
            return self.embodiments.index(embodiment)
        except ValueError:
            return len(self.embodiments)  # pooled row

    def rows(self, embodiments: list[str]) -> np.ndarray:
        lookup = {e: i for i, e in enumerate(self.embodiments)}
        pooled = len(self.embodiments)
        return np.array([lookup.get(e, pooled) for e in embodiments], np.int64)

    def normalize_obs(self, x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        return ((x - self.obs_mean[rows]) / self.obs_std[rows]).astype(np.float32)

    def denormalize_obs(self, x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        return (x * self.obs_std[rows] + self.obs_mean[rows]).astype(np.float32)

    def normalize_action(self, a: np.ndarray, rows: np.ndarray) -> np.ndarray:
        return ((a - self.act_mean[rows]) / self.act_std[rows]).astype(np.float32)

    def denormalize_action(self, a: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """``a``: [N, A] or [N, C, A] (chunks) with ``rows``: [N]."""
        mean, std = self.act_mean[rows], self.act_std[rows]
        if a.ndim == 3:
            mean, std = mean[:, None, :], std[:, None, :]
        return (a * std + mean).astype(np.float32)

    def to_dict(self) -> dict[str, Any]:
        return {
            "embodiments": list(self.embodiments),
            "obs_mean": self.obs_mean.tolist(),
            "obs_std": self.obs_std.tolist(),
            "act_mean": self.act_mean.tolist(),
            "act_std": self.act_std.tolist(),
        }

    @staticmethod
    def from_dict(d: dict[str, Any]) -> Normalizer:
        return Normalizer(
            list(d["embodiments"]),
            *(np.asarray(d[k], np.float64) for k in ("obs_mean", "obs_std", "act_mean", "act_std")),
        )


def build_normalizer(
    datasets: list[RawDataset],
    action_norm: str = "meanstd",
    fallback: list[RawDataset] | None = None,
    pooled_only: bool = False,
) -> Normalizer:
    """Normaliser pooled over ``datasets``; embodiments found only in ``fallback`` datasets take
    their statistics from those (used by the quality proxy, whose normaliser is the held-out
    split's). ``pooled_only``: the ``"*"`` row alone, so every embodiment, seen or unseen, is
    normalised alike."""
    if action_norm not in ("meanstd", "none"):
        raise PolicyError(f"action_norm {action_norm!r}: expected 'meanstd' or 'none'")
    obs: dict[str, list[FeatureStats]] = {}
    act: dict[str, list[FeatureStats]] = {}
    for ds in datasets:
        for e, s in dataset_stats(ds, STATE).items():
            obs.setdefault(e, []).append(s)
        for e, s in dataset_stats(ds, ACTION).items():
            act.setdefault(e, []).append(s)
    primary = set(obs)
    for ds in fallback or []:
        so, sa = dataset_stats(ds, STATE), dataset_stats(ds, ACTION)
        for e in so:
            if e not in primary:
                obs.setdefault(e, []).append(so[e])
                act.setdefault(e, []).append(sa[e])
    if not obs:
        raise PolicyError("no datasets to build a normaliser from")
    embodiments = sorted(obs)
    o = [combine(obs[e]) for e in embodiments]
    a = [combine(act[e]) for e in embodiments]
    o.append(combine(o))
    a.append(combine(a))
    if pooled_only:
        embodiments, o, a = [], o[-1:], a[-1:]
    obs_mean = np.stack([s.mean for s in o])
    obs_std = np.stack([effective_std(s.var) for s in o])
    if action_norm == "none":
        act_mean = np.zeros((len(a), a[0].mean.size))
        act_std = np.ones_like(act_mean)
    else:
        act_mean = np.stack([s.mean for s in a])
        act_std = np.stack([effective_std(s.var) for s in a])
    return Normalizer(embodiments, obs_mean, obs_std, act_mean, act_std)
