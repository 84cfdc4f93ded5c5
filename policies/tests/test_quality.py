from __future__ import annotations

from pathlib import Path

import pytest

from policies.errors import PolicyError
from policies.quality import quality_score

FAST_MLP = {"model": "mlp", "model_params": {"hidden": [64, 64]}, "history": 1,
            "total_steps": 250, "warmup_steps": 10, "batch_size": 64}
FAST_TRANSFORMER = {"model_params": {"d_model": 16, "layers": 4, "heads": 2, "ff": 32},
                    "history": 2, "total_steps": 20, "warmup_steps": 2, "batch_size": 32}


def test_noisy_labels_score_lower(corpus: dict[str, str]) -> None:
    clean = quality_score(corpus["clean"], [corpus["heldout"]], FAST_MLP, seed=0)
    noisy = quality_score(corpus["noisy"], [corpus["heldout"]], FAST_MLP, seed=0)
    assert clean["q"] > 1.5 * noisy["q"]
    assert clean["q"] == pytest.approx(1 / clean["heldout_loss"])
    # The noisy dataset is not simply harder to fit: its training loss is higher too, but the
    # score is measured on clean held-out labels.
    assert noisy["train_loss"] > clean["train_loss"]


def test_deterministic_and_cached(corpus: dict[str, str], tmp_path: Path) -> None:
    a = quality_score(corpus["clean2"], [corpus["heldout"]], FAST_TRANSFORMER, seed=3)
    cache = tmp_path / "cache"
    b = quality_score(corpus["clean2"], [corpus["heldout"]], FAST_TRANSFORMER, seed=3,
                      cache_dir=str(cache))
    assert a["q"] == b["q"] and not b["cached"]
    c = quality_score(corpus["clean2"], [corpus["heldout"]], FAST_TRANSFORMER, seed=3,
                      cache_dir=str(cache))
    assert c["cached"] and c["q"] == a["q"] and c["key"] == a["key"]
    assert len(list(cache.glob("*.json"))) == 1
    d = quality_score(corpus["clean2"], [corpus["heldout"]], FAST_TRANSFORMER, seed=4,
                      cache_dir=str(cache))
    assert d["key"] != a["key"] and not d["cached"] and d["q"] != a["q"]


def test_pooled_mode(corpus: dict[str, str]) -> None:
    pooled = {"paths": [corpus["clean"], corpus["noisy"]], "mode": "pooled", "fraction": 0.25}
    cfg = {**FAST_MLP, "total_steps": 120}
    clean = quality_score(corpus["clean"], pooled, cfg, seed=0)
    noisy = quality_score(corpus["noisy"], pooled, cfg, seed=0)
    assert clean["q"] > noisy["q"] > 0


def test_bad_quality_input(corpus: dict[str, str]) -> None:
    with pytest.raises(PolicyError, match="set by the quality procedure"):
        quality_score(corpus["clean"], [corpus["heldout"]], {"seed": 3})
    with pytest.raises(PolicyError, match="mode"):
        quality_score(corpus["clean"], {"paths": [corpus["heldout"]], "mode": "x"})


@pytest.mark.parametrize("pooled", [False, True])
def test_cell_losses_average_back_to_the_heldout_loss(
    corpus: dict[str, str], tmp_path: Path, pooled: bool
) -> None:
    # the frame-weighted mean of the per-cell losses is the paper's held-out loss (same proxy)
    held: list[str] | dict[str, object] = [corpus["heldout"]]
    if pooled:
        held = {"paths": [corpus["clean"], corpus["noisy"]], "mode": "pooled", "fraction": 0.25}
    cfg = {**FAST_MLP, "total_steps": 40}
    cache = str(tmp_path / "c")
    plain = quality_score(corpus["clean"], held, cfg, seed=1, cache_dir=cache)
    assert "heldout_cells" not in plain
    r = quality_score(corpus["clean"], held, cfg, seed=1, cache_dir=cache, cells=True)
    assert not r["cached"], "an entry without cells is recomputed when cells are asked for"
    cells = r["heldout_cells"]
    n = sum(c["frames"] for c in cells.values())
    mean = sum(c["loss"] * c["frames"] for c in cells.values()) / n
    assert mean == pytest.approx(r["heldout_loss"], rel=1e-5)
    assert r["q"] == plain["q"]
    assert set(r["covers"]) <= set(cells) and r["covers"]
    again = quality_score(corpus["clean"], held, cfg, seed=1, cache_dir=cache, cells=True)
    assert again["cached"] and again["heldout_cells"] == cells
