from __future__ import annotations

import math

import pytest
import torch

from policies.errors import PolicyError
from policies.perf import bare_loop, trainer_loop


def test_loops_run_single_threaded(corpus: dict[str, str]) -> None:
    cfg = {"model_params": {"hidden": [32]}, "batch_size": 16, "total_steps": 20}
    paths = [corpus["clean"], corpus["noisy"]]
    for fn in (bare_loop, trainer_loop):
        rate = fn(cfg, paths, 5)
        assert math.isfinite(rate) and rate > 0
    assert torch.get_num_threads() == 1


def test_bare_loop_with_counts_draws_each_datasets_rows(corpus: dict[str, str]) -> None:
    cfg = {"model_params": {"hidden": [16]}, "batch_size": 8, "total_steps": 5}
    paths = [corpus["clean"], corpus["noisy"]]
    assert bare_loop(cfg, paths, 3, warmup=0, counts=[5, 3]) > 0
    with pytest.raises(PolicyError, match="1 counts for 2 datasets"):
        bare_loop(cfg, paths, 3, counts=[8])


def test_act_ms_times_the_evaluation_policy_of_each_head(corpus: dict[str, str]) -> None:
    from policies.perf import act_ms

    for extra, clock in (({}, "wall"), ({"loss": "gmm", "model_params": {"modes": 3}}, "cpu")):
        cfg = {"history": 2, "chunk": 4, "execution": "temporal_ensemble", **extra}
        ms = act_ms(cfg, [corpus["clean"]], calls=20, warmup=2, clock=clock)
        assert 0.0 < ms < 1e3
