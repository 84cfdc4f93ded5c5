"""Mixture weights for outside training loops, computed by the ``bench`` binary itself.

Every number comes from ``bench weights ... --json`` (the Rust strategies of
``harness/src/mixture/``); nothing is re-implemented here. Floats go to the command line as
``repr`` (shortest round-trip) and come back through JSON, so they are bit for bit the binary's.

    from policies.mixture import Mixture

    mix = Mixture("pyramidmix", quality=[q1, q2, ...], sizes=[n1, n2, ...])  # one per dataset
    mix.dataset_weights          # sampling weight per dataset (input order), sums to 1
    mix.tier_of                  # tier (1 = best) per dataset
    mix.update([G1, G2, G3])     # Eq. (7) with per-tier gradient alignments G_k = cos(g_k, g)
    mix.dataset_weights          # the updated weights

``weights(method, quality, ...)`` is the one-shot call. Keyword arguments map to the flags of
``bench weights`` (``sizes``, ``diversity``, ``embodiments`` (per dataset, robots joined by
``+``), ``names``, ``level``, ``beta``, ``temperature``, ``min_coverage``, ``coverage``, ``k``,
``eta``, ``split``, ``max_epochs``, ``draws``, ``anchor_factor``);
see ``bench weights --help``. The binary is ``$PYRAMIDBENCH_BENCH``, else
``<project>/target/release/bench``, else ``bench`` on ``PATH``. Torch samplers that draw
several datasets by these weights: ``policies.sampling``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
_FLAGS = ("sizes", "diversity", "embodiments", "names", "level", "beta", "temperature",
          "min_coverage", "coverage", "k", "eta", "split", "max_epochs", "draws", "anchor_factor")


class BenchWeightsError(RuntimeError):
    """``bench weights`` refused the input; the message is its one-line error."""


def bench_binary() -> str:
    env = os.environ.get("PYRAMIDBENCH_BENCH")
    if env:
        return env
    local = ROOT / "target" / "release" / "bench"
    if local.is_file():
        return str(local)
    found = shutil.which("bench")
    if found is None:
        raise BenchWeightsError("no bench binary: build it (scripts/setup) or set "
                                "PYRAMIDBENCH_BENCH")
    return found


def _fmt(v: Any) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, Sequence):
        return ",".join(_fmt(x) for x in v)
    if isinstance(v, float):
        return repr(v)
    return str(v)


def weights_args(method: str, quality: Sequence[float], *,
                 tier_weights: Sequence[float] | None = None,
                 alignment: Sequence[float] | None = None, **flags: Any) -> list[str]:
    """The ``bench weights`` arguments for these inputs (without the binary)."""
    bad = sorted(set(flags) - set(_FLAGS))
    if bad:
        raise TypeError(f"unknown bench weights option(s) {', '.join(bad)}; known: "
                        f"{', '.join(_FLAGS)}")
    args = ["weights", "--method", method, "--quality", _fmt([float(q) for q in quality])]
    for key in _FLAGS:
        v = flags.get(key)
        if v is not None:
            args += [f"--{key.replace('_', '-')}", _fmt(v)]
    if tier_weights is not None:
        args += ["--tier-weights", _fmt([float(w) for w in tier_weights])]
    if alignment is not None:
        # ``--alignment=...``: a list that starts with a negative cosine is not a flag.
        args += [f"--alignment={_fmt([float(g) for g in alignment])}"]
    return [*args, "--json"]


def weights(method: str, quality: Sequence[float], *,
            tier_weights: Sequence[float] | None = None,
            alignment: Sequence[float] | None = None, **flags: Any) -> dict[str, Any]:
    """``bench weights --json`` for these inputs: keys ``weights`` (per dataset), ``tier_of``,
    ``tier_weights``, ``alpha``, ``mu``, ``k``, ``tier_quality``, ``tier_diversity``,
    ``updated``, ... ``tier_weights=`` starts from given tier weights, ``alignment=`` applies one
    online update (Eq. 7)."""
    cmd = [bench_binary(), *weights_args(method, quality, tier_weights=tier_weights,
                                         alignment=alignment, **flags)]
    out = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
        raise BenchWeightsError(lines[-1] if lines else f"bench weights exited {out.returncode}")
    result: dict[str, Any] = json.loads(out.stdout)
    return result


class Mixture:
    """A strategy's weights over datasets, updated in place by :meth:`update`."""

    def __init__(self, method: str, quality: Sequence[float], **flags: Any) -> None:
        self.method = method
        self.quality = [float(q) for q in quality]
        self.flags = flags
        self.state = weights(method, self.quality, **flags)
        self.updates = 0

    @property
    def dataset_weights(self) -> list[float]:
        return list(self.state["weights"])

    @property
    def tier_weights(self) -> list[float]:
        return list(self.state["tier_weights"])

    @property
    def tier_of(self) -> list[int]:
        return list(self.state["tier_of"])

    @property
    def k(self) -> int:
        return int(self.state["k"])

    @property
    def online(self) -> bool:
        """Whether the strategy updates online (else :meth:`update` leaves the weights)."""
        return self.state.get("update_interval_per_500k_steps") is not None

    def update(self, alignment: Sequence[float]) -> list[float]:
        """One online update from per-tier alignments (length K, Tier 1 first); returns the new
        dataset weights."""
        self.state = weights(self.method, self.quality, tier_weights=self.tier_weights,
                             alignment=alignment, **self.flags)
        self.updates += 1
        return self.dataset_weights
