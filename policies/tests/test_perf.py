from __future__ import annotations

import math

import torch

from policies.perf import bare_loop, trainer_loop


def test_loops_run_single_threaded(corpus: dict[str, str]) -> None:
    cfg = {"model_params": {"hidden": [32]}, "batch_size": 16, "total_steps": 20}
    paths = [corpus["clean"], corpus["noisy"]]
    for fn in (bare_loop, trainer_loop):
        rate = fn(cfg, paths, 5)
        assert math.isfinite(rate) and rate > 0
    assert torch.get_num_threads() == 1
