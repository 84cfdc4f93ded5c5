"""Throughput of the training step: a bare torch loop and the Trainer, same model and batch.

``bare_loop`` is the reference for ``bench perf train`` (which times both loops from a fresh
Trainer's first step, ``warmup=0``): the Trainer's model, data tensors,
optimiser and schedule, but a plain Python loop with uniform random rows (``torch.randint``), no
per-dataset index arrays, no scheduler. ``trainer_loop`` drives ``Trainer.step`` the way the Rust
scheduler does (one index array per dataset, equal shares of the batch), from Python.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch

from policies.errors import PolicyError
from policies.trainer import Trainer

WARMUP_STEPS = 10
# "wall" (time.perf_counter, what `bench perf` reports) or "cpu" (time.process_time: this
# process's CPU seconds, torch at one thread, less sensitive to other processes on a loaded
# machine)
CLOCKS = {"wall": time.perf_counter, "cpu": time.process_time}


def bare_loop(
    config: dict[str, Any],
    paths: list[str],
    steps: int,
    warmup: int = WARMUP_STEPS,
    counts: list[int] | None = None,
    clock: str = "wall",
) -> float:
    """Steps per second of a bare torch training loop (after ``warmup`` untimed steps). Rows are
    uniform over all frames, or with ``counts`` (one per dataset) ``counts[k]`` uniform rows of
    dataset k: the batch composition of a mixture, still drawn with plain ``torch.randint``."""
    tr = Trainer(config, paths)
    model, opt, sched, data = tr.model, tr.optimizer, tr.scheduler, tr.data
    batch_size, history, chunk = tr.cfg.batch_size, tr.cfg.history, tr.cfg.chunk
    gen = torch.Generator().manual_seed(tr.cfg.seed)
    if counts is not None and len(counts) != len(paths):
        raise PolicyError(f"bare_loop: {len(counts)} counts for {len(paths)} datasets")
    spans = [(int(data.offsets[k]), int(data.offsets[k + 1]), int(c))
             for k, c in enumerate(counts or []) if c > 0]

    def draw() -> torch.Tensor:
        if not spans:
            return torch.randint(0, data.n_rows, (batch_size,), generator=gen)
        return torch.cat([torch.randint(lo, hi, (c,), generator=gen) for lo, hi, c in spans])

    def one() -> None:
        rows = draw()
        opt.zero_grad(set_to_none=True)
        model.loss(data.batch(rows, history, chunk)).backward()
        opt.step()
        sched.step()

    for _ in range(warmup):
        one()
    now = CLOCKS[clock]
    t0 = now()
    for _ in range(steps):
        one()
    return steps / (now() - t0)


def trainer_loop(
    config: dict[str, Any], paths: list[str], steps: int, warmup: int = WARMUP_STEPS,
    clock: str = "wall",
) -> float:
    """Steps per second of ``Trainer.step`` with per-dataset numpy index arrays (after ``warmup``
    untimed steps)."""
    tr = Trainer(config, paths)
    k = len(paths)
    counts = [tr.cfg.batch_size // k + (1 if i < tr.cfg.batch_size % k else 0) for i in range(k)]
    rng = np.random.default_rng(tr.cfg.seed)
    sizes = tr.data.sizes

    def draw() -> list[np.ndarray]:
        return [rng.integers(0, n, size=c) for n, c in zip(sizes, counts, strict=True)]

    for _ in range(warmup):
        tr.step(draw())
    now = CLOCKS[clock]
    t0 = now()
    for _ in range(steps):
        tr.step(draw())
    return steps / (now() - t0)


def act_ms(
    config: dict[str, Any], paths: list[str], calls: int, warmup: int = 50, clock: str = "wall"
) -> float:
    """Milliseconds per control step of the evaluation policy (``Trainer.policy().act``: the
    normaliser, the history, the model's evaluation forward and the chunk execution), on the
    datasets' own observations in order, one episode's reset first; the weights are the fresh
    trainer's (the cost does not depend on them)."""
    tr = Trainer(config, paths)
    pol = tr.policy()
    pol.reset(task=tr.tasks[0], embodiment="Panda")
    obs = tr.data.obs.numpy()
    rows = np.arange(warmup + calls) % obs.shape[0]
    # observations are stored normalised; act takes raw states (the pooled row's units)
    row = np.full(rows.size, tr.normalizer.row(""), np.int64)
    states = tr.normalizer.denormalize_obs(obs[rows].astype(np.float64), row)
    for i in range(warmup):
        pol.act(states[i])
    now = CLOCKS[clock]
    t0 = now()
    for i in range(warmup, warmup + calls):
        pol.act(states[i])
    return 1e3 * (now() - t0) / calls


class PolicyController:
    """A ``policies.export.Policy`` behind the envs controller interface (``reset(obs, seed)``,
    ``act(obs)``), as the Rust ``PolicyController`` drives it: the bare-loop side of
    ``bench perf eval`` (``envs.loop.run_episode``)."""

    def __init__(self, policy: Any, task: str, embodiment: str) -> None:
        self.policy, self.task, self.embodiment = policy, task, embodiment

    def reset(self, obs: Any, seed: int) -> None:
        self.policy.reset(task=self.task, embodiment=self.embodiment)

    def act(self, obs: Any) -> np.ndarray:
        return self.policy.act(obs)


def main() -> None:
    import argparse
    import json

    p = argparse.ArgumentParser(description="training steps/s: bare loop vs Trainer.step; "
                                "with --act-calls also ms per control step")
    p.add_argument("paths", nargs="+")
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--config", action="append",
                   help="training config as JSON (repeat to compare configs side by side, "
                        "interleaved; default {})")
    p.add_argument("--act-calls", type=int, default=0,
                   help="> 0: also time this many evaluation policy steps (act_ms)")
    p.add_argument("--clock", choices=sorted(CLOCKS), default="wall")
    a = p.parse_args()
    cfgs = [json.loads(c) for c in a.config or ["{}"]]
    res: list[dict[str, list[float]]] = [{"bare": [], "trainer": [], "act_ms": []} for _ in cfgs]
    for _ in range(a.repeats):  # interleaved, so load changes hit every config alike
        for cfg, r in zip(cfgs, res, strict=True):
            r["bare"].append(bare_loop(cfg, a.paths, a.steps, clock=a.clock))
            r["trainer"].append(trainer_loop(cfg, a.paths, a.steps, clock=a.clock))
            if a.act_calls > 0:
                r["act_ms"].append(act_ms(cfg, a.paths, a.act_calls, clock=a.clock))
    for cfg, r in zip(cfgs, res, strict=True):
        out: dict[str, Any] = {"config": cfg, "clock": a.clock,
                               "bare_steps_per_s": float(np.median(r["bare"])),
                               "trainer_steps_per_s": float(np.median(r["trainer"])),
                               "bare_all": r["bare"], "trainer_all": r["trainer"]}
        if r["act_ms"]:
            out |= {"act_ms": float(np.median(r["act_ms"])), "act_ms_all": r["act_ms"]}
        print(json.dumps(out))


if __name__ == "__main__":
    main()
