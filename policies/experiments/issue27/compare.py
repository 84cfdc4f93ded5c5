"""Paired comparison of two `bench run` trial logs on their common episodes (issue 27).

    .venv/bin/python policies/experiments/issue27/compare.py BASE/trials.jsonl NEW/trials.jsonl

Per cell (task, robot): successes of each on the trials whose trial_seed both logs hold, the
discordant pairs (base only / new only) and the exact two-sided sign test on them (McNemar's
exact test: scipy.stats.binomtest(b, b + c, 0.5)), and the failed trials by the best stage they
reached (`progress`, envs/README.md).
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from pathlib import Path

from scipy.stats import binomtest


def load(path: str) -> dict[tuple[str, str, int], dict]:
    rows = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    # a trial with an infrastructure fault is not counted (bench redoes it on a rerun)
    return {
        (r["task"], r["embodiment"], r["trial_seed"]): r
        for r in rows
        if not r.get("fault") and not r.get("error")
    }


def stages(rows: list[dict]) -> str:
    c = Counter(round(r["progress"], 3) for r in rows if not r["success"])
    return ", ".join(f"{p:g}: {n}" for p, n in sorted(c.items())) or "-"


def main() -> None:
    base, new = load(sys.argv[1]), load(sys.argv[2])
    common = sorted(set(base) & set(new))
    cells = sorted({(t, e) for t, e, _ in common})
    print(
        "| cell | base | new | discordant base:new | exact p | base failures by stage "
        "| new failures by stage |"
    )
    print("|---|---|---|---|---|---|---|")
    for t, e in cells:
        keys = [k for k in common if k[:2] == (t, e)]
        b = sum(base[k]["success"] and not new[k]["success"] for k in keys)
        c = sum(new[k]["success"] and not base[k]["success"] for k in keys)
        p = binomtest(b, b + c, 0.5).pvalue if b + c else 1.0
        sb = sum(base[k]["success"] for k in keys)
        sn = sum(new[k]["success"] for k in keys)
        n = len(keys)
        print(
            f"| {t} {e} | {sb}/{n} | {sn}/{n} | {b}:{c} | {p:.3g} "
            f"| {stages([base[k] for k in keys])} | {stages([new[k] for k in keys])} |"
        )


if __name__ == "__main__":
    main()
