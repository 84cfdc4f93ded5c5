"""Issue 33, case 4: a quality cache entry is used only when it is its own (key, dataset name,
content hash) and its content matches its checksum; a copied-over, truncated or NaN entry is
named in one line, moved aside and rebuilt."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

from policies.quality import quality_score

FAST = {"model": "mlp", "model_params": {"hidden": [32]}, "history": 1,
        "total_steps": 30, "warmup_steps": 2, "batch_size": 32}


def _entries(cache: Path) -> dict[str, Path]:
    return {p.stem: p for p in cache.glob("*.json")}


def test_a_foreign_truncated_or_nan_entry_is_moved_aside_and_rebuilt(
    corpus: dict[str, str], tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    cache = tmp_path / "q"
    held = [corpus["heldout"]]
    a = quality_score(corpus["clean"], held, FAST, seed=0, cache_dir=str(cache))
    b = quality_score(corpus["noisy"], held, FAST, seed=0, cache_dir=str(cache))
    assert a["q"] != b["q"]
    path_b = _entries(cache)[b["key"]]
    good_b = path_b.read_text()

    # A's entry copied over B's: its key and name are not B's.
    shutil.copy(_entries(cache)[a["key"]], path_b)
    capfd.readouterr()
    again = quality_score(corpus["noisy"], held, FAST, seed=0, cache_dir=str(cache))
    assert not again["cached"] and again["q"] == b["q"], "recomputed, not A's score"
    err = capfd.readouterr().err
    assert str(path_b) in err and "moved aside" in err, err
    assert len([line for line in err.splitlines() if str(path_b) in line]) == 1
    assert list(cache.glob(f"{b['key']}.json.bad*")), "the bad entry is kept aside"
    assert json.loads(path_b.read_text())["q"] == b["q"], "rebuilt in place"

    # Flipped score (valid JSON, right key): the checksum no longer matches.
    doc = json.loads(good_b)
    doc["q"] = doc["q"] * 10
    path_b.write_text(json.dumps(doc))
    assert quality_score(corpus["noisy"], held, FAST, seed=0, cache_dir=str(cache))["q"] == b["q"]

    # Truncated, and NaN: no Python error, the file named, the score recomputed.
    for broken in (good_b[: len(good_b) // 2], good_b.replace(repr(b["q"]), "NaN")):
        path_b.write_text(broken)
        capfd.readouterr()
        r = quality_score(corpus["noisy"], held, FAST, seed=0, cache_dir=str(cache))
        assert not r["cached"] and math.isfinite(r["q"]) and r["q"] == b["q"]
        assert str(path_b) in capfd.readouterr().err

    # A good entry is still used.
    c = quality_score(corpus["noisy"], held, FAST, seed=0, cache_dir=str(cache))
    assert c["cached"] and c["q"] == b["q"]
