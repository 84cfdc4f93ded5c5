"""A plain torch training loop that samples datasets with PyramidMix weights from ``bench``.

    .venv/bin/python -m policies.examples.train_with_mixture [DATASET_DIR ...] [--steps N]

Without dataset folders it writes three synthetic LeRobot v3.0 datasets (clean, noisy, very
noisy labels) to a temporary folder. Quality scores would normally come from ``bench quality``
(q = 1 / held-out loss); here they are given. Every ``--delta`` steps the loop measures the
per-tier gradient alignments G_k = cos(g_k, g) (g_k: the gradient of tier k's mean loss,
g = sum_k w_k g_k) and applies Eq. (7) through ``bench weights --alignment`` (policies.mixture).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, TensorDataset, WeightedRandomSampler

from envs.collect.lerobot_v3 import read_frames
from policies.mixture import Mixture


def flat_grad(model: torch.nn.Module, loss: torch.Tensor) -> torch.Tensor:
    grads = torch.autograd.grad(loss, [p for p in model.parameters() if p.requires_grad])
    return torch.cat([g.reshape(-1) for g in grads])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("datasets", nargs="*")
    ap.add_argument("--quality", default="", help="q per dataset (default 3,1.5,0.5)")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--delta", type=int, default=50, help="steps between Eq. (7) updates")
    a = ap.parse_args(argv)
    torch.manual_seed(0)
    paths = [Path(p) for p in a.datasets]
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
    print("tiers", mix.tier_of, "initial weights", np.round(mix.dataset_weights, 4))

    # 2. one torch dataset over all frames; a frame of dataset i is drawn with w_i / N_i
    state = torch.from_numpy(np.concatenate([d.state for d in data]))
    action = torch.from_numpy(np.concatenate([d.action for d in data]))
    owner = np.concatenate([np.full(d.n_frames, i) for i, d in enumerate(data)])
    sizes = np.array([d.n_frames for d in data], dtype=np.float64)
    frames = TensorDataset(state, action)

    def loader() -> DataLoader:
        w = np.asarray(mix.dataset_weights)[owner] / sizes[owner]
        sampler = WeightedRandomSampler(torch.as_tensor(w, dtype=torch.double),
                                        num_samples=a.delta * 64, replacement=True,
                                        generator=torch.Generator().manual_seed(mix.updates))
        return DataLoader(frames, batch_size=64, sampler=sampler)

    model = torch.nn.Sequential(torch.nn.Linear(state.shape[1], 128), torch.nn.ReLU(),
                                torch.nn.Linear(128, action.shape[1]))
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3)
    tier_of = np.array(mix.tier_of)
    step = 0
    while step < a.steps:
        for s, act in loader():
            loss = torch.nn.functional.mse_loss(model(s), act)
            opt.zero_grad()
            loss.backward()
            opt.step()
            step += 1
        # 3. Eq. (7): per-tier gradients on a batch of each tier's frames
        g_k = []
        for k in range(1, mix.k + 1):
            idx = np.flatnonzero(tier_of[owner] == k)
            pick = torch.as_tensor(np.random.default_rng(step + k).choice(idx, 256))
            g_k.append(flat_grad(model, torch.nn.functional.mse_loss(model(state[pick]),
                                                                     action[pick])))
        w = torch.tensor(mix.tier_weights, dtype=g_k[0].dtype)
        g = sum(wk * gk for wk, gk in zip(w, g_k, strict=True))
        align = [min(1.0, max(-1.0, float(torch.nn.functional.cosine_similarity(gk, g, dim=0))))
                 for gk in g_k]  # float32 cosines may overshoot 1 by an ulp
        mix.update(align)
        print(f"step {step}: loss {loss.item():.4f}  G_k {np.round(align, 3)}  "
              f"tier weights {np.round(mix.tier_weights, 4)}")


if __name__ == "__main__":
    main()
