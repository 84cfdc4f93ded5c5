"""Writes the scipy reference values that the Rust statistics are checked against.

Run from the repository root:
    /work/main/.venv/bin/python tests/reference/gen_stats_reference.py
It writes harness/tests/fixtures/stats_reference.json (read by harness/tests/stats_reference.rs);
tests/test_stats_reference.py regenerates it and asserts it equals the committed file.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from scipy import integrate, optimize, special, stats

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "harness" / "tests" / "fixtures" / "stats_reference.json"

WELCH_CASES: list[tuple[list[float], list[float]]] = [
    ([0.71, 0.74, 0.69, 0.73, 0.70], [0.62, 0.65, 0.60, 0.66, 0.61]),
    ([0.50, 0.55, 0.45], [0.48, 0.40, 0.52, 0.47, 0.44, 0.43]),
    ([0.10, 0.30], [0.20, 0.25]),
    ([0.5, 0.5, 0.5], [0.1, 0.3]),
    ([0.83, 0.81, 0.86, 0.80, 0.85], [0.48, 0.50, 0.47, 0.49, 0.46]),
    ([1.0, 2.0, 3.0, 4.0, 100.0], [2.0, 2.5, 3.0]),
]
T_SF_CASES = [
    (0.0, 3.0),
    (1.0, 1.0),
    (2.0, 4.0),
    (2.5, 7.3),
    (-1.5, 10.0),
    (4.0, 2.5),
    (12.0, 8.0),
    (0.3, 200.0),
    (30.0, 5.0),
    (1.96, 1000.0),
]
T_PPF_CASES = [(0.975, 4.0), (0.8, 8.0), (0.995, 2.0), (0.025, 12.5), (0.9, 1.0), (0.6, 300.0)]
NORM_PPF_CASES = [1e-12, 1e-6, 0.001, 0.02, 0.025, 0.2, 0.5, 0.8, 0.95, 0.975, 0.999999]
NORM_CDF_CASES = [-8.0, -3.0, -1.0, -0.1, 0.0, 0.5, 1.959963984540054, 4.0, 7.5]
BETAINC_CASES = [
    (2.0, 3.0, 0.3),
    (0.5, 0.5, 0.9),
    (5.0, 0.5, 0.2),
    (50.0, 0.5, 0.95),
    (1.5, 40.0, 0.01),
    (200.0, 300.0, 0.41),
    (3.0, 3.0, 0.5),
]
WILSON_CASES = [(0, 10), (1, 10), (5, 10), (10, 10), (37, 100), (412, 500), (3, 7), (0, 1)]
FISHER_CASES = [
    (0, 3, 3, 3),
    (5, 10, 5, 10),
    (12, 40, 24, 40),
    (40, 100, 52, 100),
    (2, 20, 9, 20),
    (18, 20, 10, 20),
    (120, 250, 150, 250),
]
MDE_PROP_CASES = [(0.4, 500), (0.4, 100), (0.1, 2500), (0.7, 50), (0.5, 20)]
MDE_SEED_CASES = [(0.03, 5), (0.05, 3), (0.1, 2), (0.02, 10)]
# (discordant pairs won by A, won by B): McNemar's exact test = two-sided binomial test.
SIGN_CASES = [
    (5, 0),
    (6, 1),
    (12, 3),
    (3, 12),
    (20, 18),
    (30, 10),
    (40, 62),
    (0, 1),
    (7, 7),
    (90, 60),
]
# (baseline successes, baseline trials, new trials, level): bench regress's minimum detectable drop
MDE_DROP_CASES = [
    (10, 10, 10, 0.05),
    (50, 100, 100, 0.025),
    (60, 100, 100, 0.05),
    (45, 200, 200, 0.025),
    (250, 500, 500, 0.025),
    (30, 100, 100, 0.0125),
]
MSPRT_CASES = [
    (0, 0, 1.0),
    (5, 1, 1.0),
    (12, 3, 1.0),
    (3, 12, 1.0),
    (20, 18, 1.0),
    (30, 10, 10.0),
    (2, 2, 0.5),
]


def welch(a: list[float], b: list[float]) -> dict[str, Any]:
    r = stats.ttest_ind(a, b, equal_var=False)
    va, vb = np.var(a, ddof=1) / len(a), np.var(b, ddof=1) / len(b)
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    return {"a": a, "b": b, "t": float(r.statistic), "df": float(df), "p": float(r.pvalue)}


def wilson(k: int, n: int) -> dict[str, Any]:
    z = float(stats.norm.ppf(0.975))
    p = k / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return {"k": k, "n": n, "lo": max(0.0, centre - half), "hi": min(1.0, centre + half)}


def mde_prop(p0: float, n: int) -> dict[str, Any]:
    za, zb = stats.norm.ppf(0.975), stats.norm.ppf(0.8)

    def gap(d: float) -> float:
        p1 = p0 + d
        pb = (p0 + p1) / 2
        return (
            d
            - za * math.sqrt(2 * pb * (1 - pb) / n)
            - zb * math.sqrt((p0 * (1 - p0) + p1 * (1 - p1)) / n)
        )

    d = optimize.brentq(gap, 1e-12, 1 - p0, xtol=1e-14, rtol=1e-14)
    return {"p0": p0, "n": n, "mde": float(d)}


def mde_seed(sd: float, seeds: int) -> dict[str, Any]:
    df = 2 * (seeds - 1)
    k = stats.t.ppf(0.975, df) + stats.t.ppf(0.8, df)
    return {"sd": sd, "seeds": seeds, "mde": float(k * sd * math.sqrt(2 / seeds))}


def msprt(x: int, y: int, a: float) -> dict[str, Any]:
    """ln of the mixture likelihood ratios against theta = 1/2, by numerical integration."""
    n = x + y

    def f(t: float) -> float:
        return math.exp(x * math.log(t) + y * math.log1p(-t) + n * math.log(2)) * float(
            stats.beta.pdf(t, a, a)
        )

    above, _ = integrate.quad(f, 0.5, 1.0, epsabs=0, epsrel=1e-13, limit=200)
    below, _ = integrate.quad(f, 0.0, 0.5, epsabs=0, epsrel=1e-13, limit=200)
    return {
        "x": x,
        "y": y,
        "a": a,
        "ln_lr_plus": math.log(2 * above),
        "ln_lr_minus": math.log(2 * below),
    }


def mde_drop(x0: int, n0: int, n1: int, alpha: float) -> dict[str, Any]:
    """Exact power of the one-sided Fisher gate against fixed baseline counts, solved for p1."""
    c = -1
    for x1 in range(n1 + 1):
        p = stats.fisher_exact([[x1, n1 - x1], [x0, n0 - x0]], alternative="less").pvalue
        if p < alpha:
            c = x1
        else:
            break
    p1 = optimize.brentq(lambda q: stats.binom.cdf(c, n1, q) - 0.8, 1e-12, x0 / n0, xtol=1e-14)
    return {"x0": x0, "n0": n0, "n1": n1, "alpha": alpha, "c": c, "mde": x0 / n0 - p1}


def build() -> dict[str, Any]:
    return {
        "generator": "tests/reference/gen_stats_reference.py",
        "scipy": (
            "scipy.stats (ttest_ind equal_var=False, t, norm, fisher_exact, binomtest), "
            "special.betainc"
        ),
        "welch": [welch(a, b) for a, b in WELCH_CASES],
        "t_sf": [{"t": t, "df": df, "sf": float(stats.t.sf(t, df))} for t, df in T_SF_CASES],
        "t_ppf": [{"p": p, "df": df, "x": float(stats.t.ppf(p, df))} for p, df in T_PPF_CASES],
        "norm_ppf": [{"p": p, "x": float(stats.norm.ppf(p))} for p in NORM_PPF_CASES],
        "norm_cdf": [{"x": x, "p": float(stats.norm.cdf(x))} for x in NORM_CDF_CASES],
        "betainc": [
            {"a": a, "b": b, "x": x, "i": float(special.betainc(a, b, x))}
            for a, b, x in BETAINC_CASES
        ],
        "wilson95": [wilson(k, n) for k, n in WILSON_CASES],
        "fisher_less": [
            {
                "x1": x1,
                "n1": n1,
                "x2": x2,
                "n2": n2,
                "p": float(
                    stats.fisher_exact([[x1, n1 - x1], [x2, n2 - x2]], alternative="less").pvalue
                ),
            }
            for x1, n1, x2, n2 in FISHER_CASES
        ],
        "mde_proportions": [mde_prop(p0, n) for p0, n in MDE_PROP_CASES],
        "mde_seeds": [mde_seed(sd, s) for sd, s in MDE_SEED_CASES],
        "msprt": [msprt(x, y, a) for x, y, a in MSPRT_CASES],
        "mde_drop": [mde_drop(*c) for c in MDE_DROP_CASES],
        "sign_test": [
            {"b": b, "c": c, "p": float(stats.binomtest(b, b + c, 0.5).pvalue)}
            for b, c in SIGN_CASES
        ],
    }


def render() -> str:
    return json.dumps(build(), indent=1) + "\n"


def main() -> None:
    FIXTURE.parent.mkdir(parents=True, exist_ok=True)
    FIXTURE.write_text(render())
    print(f"wrote {FIXTURE}")


if __name__ == "__main__":
    main()
