"""Proxy quality scores (paper section 4.1): q_k = 1 / held-out BC loss of a small policy trained on
dataset k alone.

The held-out split (the paper only says "a fixed 2000-trajectory held-out split shared across all
datasets"). Two modes, both fixed for all datasets:

* ``"separate"`` (default, recommended): the held-out split is its own dataset(s): clean expert
  (kinesthetic-profile) episodes on every seen embodiment and task, collected with a seed disjoint
  from the corpus. q_k then measures how well data k teaches the behaviour we evaluate against.
* ``"pooled"``: a deterministic episode-level split of every corpus dataset, pooled
  (``policies.data.split_mask(fraction, seed)``); dataset k's proxy trains only on k's other
  episodes. This rewards datasets whose systematic defects are shared by many held-out episodes
  (the held-out labels include crowd and sim-gap actions) and gives each dataset an
  in-distribution share of the held-out, which is why it is not the default.

In both modes every proxy normalises with the held-out datasets' statistics (one normaliser for
all k, so the losses are in the same units; an embodiment of k absent from the held-out takes k's
own statistics) and uses the task vocabulary of held-out + k; held-out tasks that k lacks count
against k (coverage is part of usefulness).

Per-cell losses (issue 28, the proxy variants): with ``cells=True`` the result also holds the
held-out loss of every (task, embodiment) cell of the held-out split (``heldout_cells``:
``"task|embodiment" -> {"loss", "frames"}``, same trained proxy, same normaliser) and the cells
dataset k itself contains (``covers``). ``q`` and ``heldout_loss`` are the paper's either way;
the variants that normalise per cell or keep k's covered cells are aggregated by the harness
(``harness/src/quality.rs``) over all datasets' cells. A cached entry without them is recomputed
when they are asked for.

Training: ``total_steps`` AdamW steps (cosine schedule) on uniform random frames of k (with
replacement, ``numpy.random.default_rng(seed)``), batch ``batch_size``; the model is initialised
from ``seed``. Deterministic given (data, config, seed). Results are cached as JSON under
``cache_dir/<key>.json``, key = SHA-256 of (dataset content hash, held-out content hashes and mode,
proxy config, seed, QUALITY_VERSION).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from envs.collect.lerobot_v3 import DatasetError, content_hash, read_frames
from policies import own_data
from policies.config import TrainConfig
from policies.data import split_mask, task_vocab
from policies.errors import PolicyError
from policies.trainer import Trainer

QUALITY_VERSION = 1

#: The default proxy: a 4-layer Transformer over 2 observations (the paper's proxy is a 4-layer
#: 12M-parameter Transformer trained 50k steps on a GPU; this one is sized for CPU: 0.14M
#: parameters; measured 15 steps/s on one thread of the 2-core VM at load average ~7).
PROXY_DEFAULT: dict[str, Any] = {
    "model": "transformer",
    "model_params": {"d_model": 64, "layers": 4, "heads": 4, "ff": 128},
    "history": 2,
    "loss": "mse",
    "lr": 1e-3,
    "warmup_steps": 50,
    "total_steps": 1000,
    "batch_size": 256,
}


def proxy_config(overrides: dict[str, Any] | None = None) -> TrainConfig:
    cfg = {**PROXY_DEFAULT, **(overrides or {})}
    for key in ("tasks", "stats_paths", "heldout_fraction", "split_seed", "seed"):
        if key in cfg:
            raise PolicyError(f"proxy config: {key!r} is set by the quality procedure")
    return TrainConfig.from_dict(cfg)


def heldout_spec(heldout: list[str] | dict[str, Any]) -> dict[str, Any]:
    """Normalise ``heldout``: a list of paths (mode "separate") or
    ``{"paths": [...], "mode": "separate" | "pooled", "fraction": f, "seed": s}``."""
    spec = {"paths": list(heldout)} if isinstance(heldout, list) else dict(heldout)
    unknown = sorted(set(spec) - {"paths", "mode", "fraction", "seed"})
    if unknown:
        raise PolicyError(f"held-out spec: unknown key(s) {', '.join(unknown)}")
    spec.setdefault("mode", "separate")
    if spec["mode"] not in ("separate", "pooled"):
        raise PolicyError(f"held-out mode {spec['mode']!r}: expected 'separate' or 'pooled'")
    if not spec.get("paths"):
        raise PolicyError("held-out spec: no paths")
    spec["paths"] = [str(p) for p in spec["paths"]]
    if spec["mode"] == "pooled":
        spec["fraction"] = float(spec.get("fraction", 0.1))
        spec["seed"] = int(spec.get("seed", 0))
    return spec


def cache_key(
    dataset: str,
    spec: dict[str, Any],
    cfg: TrainConfig,
    seed: int,
    keys: tuple[str, str] | None = None,
) -> str:
    """``keys`` (a user's own state/action features, ``bench mix``) enter the key only when
    given, so the corpus's entries keep theirs."""
    payload: dict[str, Any] = {
        "version": QUALITY_VERSION,
        "dataset": content_hash(dataset),
        "heldout": {**spec, "paths": [content_hash(p) for p in spec["paths"]]},
        "config": cfg.to_dict(),
        "seed": int(seed),
    }
    if keys is not None:
        payload["features"] = list(keys)
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def _write_json_atomic(path: Path, obj: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with tmp.open("w") as f:
        json.dump(obj, f, indent=1, sort_keys=True)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def cell_labels(raw: Any, keep: np.ndarray | None = None) -> list[str]:
    """``"task|embodiment"`` of every frame of ``raw`` (a ``RawDataset``), in row order; with
    ``keep``, of the kept rows only (the order ``load_frames`` stacks them in)."""
    labels = [f"{raw.tasks[t]}|{e}" for t, e in zip(raw.task_index, raw.embodiment, strict=True)]
    return labels if keep is None else [x for x, k in zip(labels, keep, strict=True) if k]


def _cell_losses(trainer: Trainer, spec: dict[str, Any], held_raws: list[Any]) -> dict[str, Any]:
    """Held-out loss per (task, embodiment) cell: ``{label: {"loss": l, "frames": n}}``."""
    import torch

    split = (spec["fraction"], spec["seed"]) if spec["mode"] == "pooled" else None
    data = trainer.eval_data(spec["paths"], split)
    keeps = [None if split is None else split_mask(r, *split) for r in held_raws]
    pairs = zip(held_raws, keeps, strict=True)
    labels = np.asarray([x for r, k in pairs for x in cell_labels(r, k)])
    if labels.size != data.n_rows:
        raise PolicyError(f"held-out cells: {labels.size} labels for {data.n_rows} rows")
    out: dict[str, Any] = {}
    for cell in sorted(set(labels.tolist())):
        rows = torch.from_numpy(np.flatnonzero(labels == cell))
        out[cell] = {"loss": trainer._mean_loss(rows, data), "frames": int(rows.numel())}
    return out


def quality_score(
    dataset: str,
    heldout: list[str] | dict[str, Any],
    config: dict[str, Any] | None = None,
    seed: int = 0,
    cache_dir: str | None = None,
    cells: bool = False,
    state_key: str | None = None,
    action_key: str | None = None,
) -> dict[str, Any]:
    """Train the proxy on ``dataset`` alone and score it on the held-out split. Returns a dict:
    dataset, name, q, heldout_loss, train_loss (mean of the last 10% of steps), steps, seed,
    key, seconds, cached; with ``cells``, also heldout_cells and covers (module docstring).

    ``state_key`` and ``action_key`` (both or neither): the float features a user's own dataset
    learns from (``policies.own_data``; ``bench mix``), read from every dataset of the call; the
    definition of q does not change."""
    dataset = str(dataset)
    spec = heldout_spec(heldout)
    cfg = proxy_config(config)
    if (state_key is None) != (action_key is None):
        raise PolicyError("quality_score: give both state_key and action_key, or neither")
    keys = None if state_key is None or action_key is None else (state_key, action_key)
    read = read_frames if keys is None else own_data.reader(*keys)
    key = cache_key(dataset, spec, cfg, seed, keys)
    cache_path = Path(cache_dir) / f"{key}.json" if cache_dir else None
    if cache_path is not None and cache_path.exists():
        cached = _verified_entry(cache_path, key, dataset)
        if cached is not None and (not cells or "heldout_cells" in cached):
            return {**cached, "dataset": dataset, "cached": True}

    t0 = time.perf_counter()
    held_raws = [read(p) for p in spec["paths"]]
    own = read(dataset)
    train_cfg = cfg.to_dict() | {
        "seed": int(seed),
        "tasks": task_vocab([*held_raws, own]),
        "stats_paths": spec["paths"],
    }
    if spec["mode"] == "pooled":
        train_cfg |= {"heldout_fraction": spec["fraction"], "split_seed": spec["seed"]}
    trainer = Trainer(train_cfg, [dataset], reader=read)
    rng = np.random.default_rng(seed)
    n = trainer.data.sizes[0]
    losses = [trainer.step([rng.integers(0, n, size=cfg.batch_size)])
              for _ in range(cfg.total_steps)]
    if spec["mode"] == "pooled":
        loss = trainer.heldout_loss(spec["paths"], split=(spec["fraction"], spec["seed"]))
    else:
        loss = trainer.heldout_loss(spec["paths"])
    if not np.isfinite(loss) or loss <= 0:
        raise PolicyError(f"{dataset}: held-out loss {loss} gives no quality score")
    tail = max(1, len(losses) // 10)
    extra: dict[str, Any] = {}
    if cells:
        held = _cell_losses(trainer, spec, held_raws)
        extra = {"heldout_cells": held, "covers": sorted(set(cell_labels(own)) & set(held))}
    result = {
        "dataset": dataset,
        "name": own.name,
        "q": 1.0 / loss,
        "heldout_loss": loss,
        "train_loss": float(np.mean(losses[-tail:])),
        "steps": cfg.total_steps,
        "seed": int(seed),
        "key": key,
        "content_hash": content_hash(dataset),
        "seconds": time.perf_counter() - t0,
        "cached": False,
        **extra,
    }
    if cache_path is not None:
        _write_json_atomic(cache_path, {**result, "checksum": _checksum(result)})
    return result


def _checksum(entry: dict[str, Any]) -> str:
    """SHA-256 of an entry's fields (less ``checksum``, ``dataset`` and ``cached``: where and
    how it is read), canonical JSON."""
    body = {k: v for k, v in entry.items() if k not in ("checksum", "dataset", "cached")}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def _entry_problem(entry: Any, key: str, dataset: str) -> str | None:
    """Why a cache entry is not the score of (``key``, ``dataset``), or None."""
    if not isinstance(entry, dict):
        return "not a JSON object"
    if entry.get("key") != key:
        other = str(entry.get("key"))[:12]
        return f"its key is {other}, not {key[:12]} (copied from another entry?)"
    if entry.get("name") != Path(dataset).name:
        return f"it scores dataset {entry.get('name')!r}, not {Path(dataset).name!r}"
    if entry.get("content_hash") != content_hash(dataset):
        return "it was computed on other content of the dataset"
    if entry.get("checksum") != _checksum(entry):
        return "its content does not match its checksum (edited?)"
    q, loss = entry.get("q"), entry.get("heldout_loss")
    if not all(isinstance(v, float) and math.isfinite(v) and v > 0 for v in (q, loss)):
        return f"q = {q}, held-out loss = {loss} are not positive finite numbers"
    return None


def _verified_entry(path: Path, key: str, dataset: str) -> dict[str, Any] | None:
    """The cache entry at ``path`` when it is the score of (``key``, ``dataset``) and intact;
    else None, the entry moved aside (``<file>.bad-<pid>``) with one line on stderr naming it,
    so the caller recomputes it."""
    try:
        entry = json.loads(path.read_text(), parse_constant=lambda c: float(c))
        why = _entry_problem(entry, key, dataset)
    except (OSError, ValueError) as e:
        why = f"unreadable ({type(e).__name__}: {e})"
    if why is None:
        return dict(entry)
    aside = path.with_name(f"{path.name}.bad-{os.getpid()}")
    try:
        os.replace(path, aside)
        where = f"moved aside to {aside.name}"
    except OSError as e:
        where = f"not moved aside ({e})"
    print(f"warning: quality cache entry {path}: {why}; {where}, recomputing", file=sys.stderr,
          flush=True)
    return None


def main() -> None:
    import argparse

    p = argparse.ArgumentParser(description="proxy quality score of one dataset (paper 4.1)")
    p.add_argument("--dataset", required=True)
    p.add_argument("--heldout", nargs="+", required=True, help="held-out dataset folder(s)")
    p.add_argument("--mode", default="separate", choices=["separate", "pooled"])
    p.add_argument("--fraction", type=float, default=0.1, help="pooled mode: held-out fraction")
    p.add_argument("--split-seed", type=int, default=0, help="pooled mode: split seed")
    p.add_argument("--config", default="{}", help="proxy config overrides as JSON")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--cache-dir", default=None)
    a = p.parse_args()
    spec: dict[str, Any] = {"paths": a.heldout, "mode": a.mode}
    if a.mode == "pooled":
        spec |= {"fraction": a.fraction, "seed": a.split_seed}
    try:
        out = quality_score(a.dataset, spec, json.loads(a.config), a.seed, a.cache_dir)
    except (PolicyError, DatasetError) as e:
        raise SystemExit(f"error: {e}") from None
    print(json.dumps(out, sort_keys=True))


if __name__ == "__main__":
    main()
