"""A ``bench mix`` output (``--out FILE``, JSON) as a ``Mixture`` over its datasets.

``load_mix(path)`` reads the datasets (name, folder, q, episodes, weight), the feature keys, the
method, β and K, and rebuilds the mixture through ``policies.mixture.Mixture`` (the ``bench
weights`` binary) with the file's per-dataset embodiments and the strategy settings ``bench mix``
used (its ``strategy``: η, the coverage floor or its rule, the split, T, the anchor factor), so
that ``Mixture.update`` (Eq. 7) moves it as the bench trainer would. It refuses to go on, in one
line, when the rebuilt weights are not the file's (largest gap above 1e-9). Only
the standard library and ``policies.mixture`` are imported: the training examples use it in the
project's venv and in the LeRobot venv (``scripts/lerobot-venv``) alike.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from policies.mixture import Mixture

GAP = 1e-9  # largest |rebuilt weight - file weight| accepted
# the keys of a bench mix output's "strategy" that are `bench weights` flags
STRATEGY_FLAGS = ("eta", "min_coverage", "coverage", "split", "temperature", "anchor_factor")


class MixFileError(ValueError):
    """A ``bench mix`` output that cannot be used; the message is one line naming the file."""


@dataclass(frozen=True)
class MixFile:
    path: Path
    names: list[str]
    paths: list[Path]
    state_key: str
    action_key: str
    mixture: Mixture
    gap: float  # largest |rebuilt - file| dataset weight


def load_mix(path: str | Path) -> MixFile:
    """The datasets and mixture of a ``bench mix`` output; a ``MixFileError`` names the defect."""
    path = Path(path)
    try:
        out: dict[str, Any] = json.loads(path.read_text())
        rows = out["datasets"]
        feats = out["features"]
        keys = (str(feats["state"]["key"]), str(feats["action"]["key"]))
        method, beta, k = str(out["method"]), float(out["beta"]), int(out["k"])
        q = [float(r["q"]) for r in rows]
        sizes = [int(r["episodes"]) for r in rows]
        want = [float(r["weight"]) for r in rows]
        names = [str(r["name"]) for r in rows]
        paths = [Path(r["path"]) for r in rows]
        robots = ["+".join(str(e) for e in r["embodiments"]) for r in rows]
        strategy = {
            key: v
            for key, v in dict(out.get("strategy") or {}).items()
            if key in STRATEGY_FLAGS and v is not None
        }
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise MixFileError(f"{path}: not a bench mix output ({type(e).__name__}: {e})") from None
    missing = [str(p) for p in paths if not p.is_dir()]
    if missing:
        raise MixFileError(f"{path}: dataset folder {missing[0]} does not exist")
    flags: dict[str, Any] = {"sizes": sizes, "beta": beta, "k": k, **strategy}
    if all(robots):
        flags["embodiments"] = robots
    mix = Mixture(method, q, **flags)
    gap = max(abs(a - b) for a, b in zip(mix.dataset_weights, want, strict=True))
    if gap > GAP:
        raise MixFileError(
            f"{path}: Mixture gives other weights than the file (largest gap {gap:.3g})"
        )
    return MixFile(path, names, paths, keys[0], keys[1], mix, gap)
