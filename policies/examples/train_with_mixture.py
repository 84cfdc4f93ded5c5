"""A plain torch training loop under PyramidMix weights from ``bench``, with Eq. (7) updates.

    .venv/bin/python -m policies.examples.train_with_mixture [DATASET_DIR ...] [--steps N]
    .venv/bin/python -m policies.examples.train_with_mixture --mix mix.json [--steps N]

``--mix FILE`` takes the datasets, their q and sizes, β, K and the feature keys from a ``bench mix``
output (your own LeRobot v3.0 datasets, ``docs/own-datasets.md``), rebuilds the same mixture
through ``Mixture`` (``policies.mix_file``: refused unless it gives the file's weights) and trains
on those datasets. ``policies/examples/train_lerobot_with_mixture.py`` does the same with LeRobot's
own datasets and ACT policy, in the LeRobot venv.
Without dataset folders it writes three synthetic LeRobot v3.0 datasets (clean, noisy, very
noisy labels) to a temporary folder. Quality scores would normally come from ``bench quality``
(q = 1 / held-out loss); here they are given. Batches come from
``policies.sampling.MixtureBatchSampler`` (|B_k| = w_k B per dataset, the paper's Algorithm 1);
one pass of the loader is ``--delta`` steps, after which the loop measures the per-tier gradient
alignments G_k = cos(g_k, g) (g_k: the gradient of tier k's mean loss, g = sum_k w_k g_k) and
applies Eq. (7) with ``sampler.update(G)`` (``Mixture.update``: ``bench weights --alignment``);
the next pass draws by the new weights.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import ConcatDataset, DataLoader, TensorDataset

from envs.collect.lerobot_v3 import RawDataset, read_frames
from policies import own_data
from policies.mix_file import MixFileError, load_mix
from policies.mixture import Mixture
from policies.sampling import MixtureBatchSampler


def flat_grad(model: torch.nn.Module, loss: torch.Tensor) -> torch.Tensor:
    grads = torch.autograd.grad(loss, [p for p in model.parameters() if p.requires_grad])
    return torch.cat([g.reshape(-1) for g in grads])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("datasets", nargs="*")
    ap.add_argument("--quality", default="", help="q per dataset (default 3,1.5,0.5)")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--delta", type=int, default=50, help="steps between Eq. (7) updates")
    ap.add_argument("--mix", default=None, help="a bench mix JSON: its datasets and weights")
    a = ap.parse_args(argv)
    torch.manual_seed(0)
    paths = [Path(p) for p in a.datasets]
    if a.mix:
        run_mix(Path(a.mix), a.steps, a.delta)
        return
    if not paths:
        from policies.synthetic import write_synthetic

        tmp = Path(tempfile.mkdtemp(prefix="mixture-example-"))
        paths = [write_synthetic(tmp / f"ds{i}", n_episodes=12, length=30, seed=i,
                                 label_noise=noise)
                 for i, noise in enumerate([0.0, 0.3, 1.0])]
    quality = [float(q) for q in a.quality.split(",")] if a.quality else [3.0, 1.5, 0.5]
    data = [read_frames(p) for p in paths]

    # 1. the mixture, from the Rust strategies (per dataset: q and size in episodes)
    mix = Mixture("pyramidmix", quality, sizes=[d.n_episodes for d in data])
    train(mix, paths, data, a.steps, a.delta)


def run_mix(path: Path, steps: int, delta: int) -> None:
    """The datasets and mixture of a ``bench mix`` output (``policies.mix_file``)."""
    try:
        mf = load_mix(path)
    except MixFileError as e:
        raise SystemExit(f"error: {e}") from None
    print(f"{path}: {len(mf.names)} datasets, weights as in the file (largest gap {mf.gap:.1e})")
    read = own_data.reader(mf.state_key, mf.action_key)
    train(mf.mixture, mf.paths, [read(p) for p in mf.paths], steps, delta)


def train(mix: Mixture, paths: list[Path], data: list[RawDataset], steps: int,
          delta: int) -> None:
    print("tiers", mix.tier_of, "initial weights", np.round(mix.dataset_weights, 4))

    # 2. one torch dataset per dataset (any sized datasets do: LeRobotDataset too); the batch
    #    sampler draws |B_k| = w_k B frames of dataset k per batch, a pass is Δ batches
    frames = [TensorDataset(torch.tensor(d.state), torch.tensor(d.action)) for d in data]
    sampler = MixtureBatchSampler.from_mixture(mix, frames, batch_size=64, num_batches=delta,
                                               seed=0, names=[p.name for p in paths])
    loader = DataLoader(ConcatDataset(frames), batch_sampler=sampler)

    state = torch.cat([f.tensors[0] for f in frames])
    action = torch.cat([f.tensors[1] for f in frames])
    tier_frames = [np.concatenate([np.arange(o, o + n) for o, n, t in
                                   zip(sampler.offsets, sampler.sizes, mix.tier_of, strict=True)
                                   if t == k]) for k in range(1, mix.k + 1)]
    model = torch.nn.Sequential(torch.nn.Linear(state.shape[1], 128), torch.nn.ReLU(),
                                torch.nn.Linear(128, action.shape[1]))
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3)
    step = 0
    while step < steps:
        for s, act in loader:  # Δ steps under the current weights
            loss = torch.nn.functional.mse_loss(model(s), act)
            opt.zero_grad()
            loss.backward()
            opt.step()
            step += 1
        # 3. Eq. (7): per-tier gradients on a batch of each tier's frames
        g_k = []
        for k, idx in enumerate(tier_frames, start=1):
            pick = torch.as_tensor(np.random.default_rng(step + k).choice(idx, 256))
            g_k.append(flat_grad(model, torch.nn.functional.mse_loss(model(state[pick]),
                                                                     action[pick])))
        w = torch.tensor(mix.tier_weights, dtype=g_k[0].dtype)
        g = sum(wk * gk for wk, gk in zip(w, g_k, strict=True))
        align = [min(1.0, max(-1.0, float(torch.nn.functional.cosine_similarity(gk, g, dim=0))))
                 for gk in g_k]  # float32 cosines may overshoot 1 by an ulp
        sampler.update(align)  # Mixture.update (bench weights --alignment); next pass uses it
        print(f"step {step}: loss {loss.item():.4f}  G_k {np.round(align, 3)}  "
              f"tier weights {np.round(mix.tier_weights, 4)}")


if __name__ == "__main__":
    main()
