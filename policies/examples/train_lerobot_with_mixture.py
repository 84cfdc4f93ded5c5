"""Train a LeRobot policy (ACT) on LeRobot's own datasets under a ``bench mix`` mixture, with Eq. 7.

    .venv-lerobot/bin/python policies/examples/train_lerobot_with_mixture.py --mix mix.json \
        [--steps 200] [--delta 50] [--batch 32] [--chunk 8] [--seed 0] [--out FOLDER]

Run in the LeRobot venv (``scripts/lerobot-venv``: lerobot 0.6.1, Python 3.12), on the CPU with
one torch thread, without the hub (``HF_HUB_OFFLINE=1`` is set here). What it does:

1. ``policies.mix_file.load_mix``: the datasets of a ``bench mix`` output (LeRobot v3.0 folders,
   e.g. ``bench data export``'s) and its weights, rebuilt as a ``Mixture`` (refused unless it
   gives the file's weights).
2. One ``lerobot.datasets.lerobot_dataset.LeRobotDataset`` per dataset, with
   ``delta_timestamps`` for action chunks of ``--chunk`` steps; batches drawn by
   ``policies.sampling.MixtureBatchSampler`` over their ``ConcatDataset`` (|B_k| = w_k B samples
   of dataset k per batch, the paper's Algorithm 1), ``--delta`` batches per pass.
3. LeRobot's ``ACTPolicy`` (a small config: 1 encoder and 1 decoder layer, d_model 64, no VAE)
   with LeRobot's pre/post-processors (mean/std normalisation with the datasets' own
   ``meta/stats.json``, pooled by ``aggregate_stats``), trained by AdamW on its own loss
   (``policy.forward``: L1 over the chunk).
4. After every pass, Eq. 7: per tier k the gradient g_k of the policy's loss on a batch of tier
   k's frames, G_k = cos(g_k, sum_j w_j g_j) with the current tier weights, then
   ``sampler.update(G)`` (``Mixture.update``: ``bench weights --alignment``); the next pass draws
   by the new weights.

Inputs: ``observation.state`` (the file's state feature) and ``observation.environment_state``
(ACT needs an image or an environment state): the object features ``state[8:40]`` of a 40-wide
PyramidBench state (the convention of ``policies.adapters.lerobot_policy``, so ``--out FOLDER``
can be evaluated by ``bench eval --policy policies.adapters.lerobot_policy:make --checkpoint
FOLDER``), else the whole state. Deterministic given the file and the arguments.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")

import torch  # noqa: E402
from torch.utils.data import ConcatDataset, DataLoader, default_collate  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:  # run as a script from the LeRobot venv
    sys.path.insert(0, str(ROOT))

from policies.mix_file import MixFile, MixFileError, load_mix  # noqa: E402
from policies.sampling import MixtureBatchSampler  # noqa: E402

STATE, ENV, ACTION = "observation.state", "observation.environment_state", "action"
OBJECT = slice(8, 40)  # the object features of PyramidBench's 40-wide state


def env_slice(width: int) -> slice:
    return OBJECT if width == 40 else slice(0, width)


def pooled_stats(
    datasets: Sequence[Any], state_key: str, action_key: str, env: slice
) -> dict[str, dict[str, torch.Tensor]]:
    """Mean/std of state, environment state and action over every dataset (LeRobot's own
    ``aggregate_stats`` of the datasets' ``meta/stats.json``)."""
    from lerobot.datasets.compute_stats import aggregate_stats

    keep = [{STATE: d.meta.stats[state_key], ACTION: d.meta.stats[action_key]} for d in datasets]
    stats = aggregate_stats(keep)
    out = {
        key: {
            s: torch.as_tensor(v, dtype=torch.float32)
            for s, v in stats[key].items()
            if s in ("mean", "std")
        }
        for key in (STATE, ACTION)
    }
    out[ENV] = {s: v[env] for s, v in out[STATE].items()}
    return out


def policy_batch(
    batch: dict[str, Any], state_key: str, action_key: str, env: slice
) -> dict[str, Any]:
    """The keys ACT reads, under LeRobot's names."""
    state = batch[state_key]
    return {
        STATE: state,
        ENV: state[:, env],
        ACTION: batch[action_key],
        "action_is_pad": batch[f"{action_key}_is_pad"],
    }


def flat_grad(policy: torch.nn.Module, loss: torch.Tensor) -> torch.Tensor:
    params = [p for p in policy.parameters() if p.requires_grad]
    grads = torch.autograd.grad(loss, params, allow_unused=True)
    return torch.cat(
        [
            (torch.zeros_like(p) if g is None else g).reshape(-1)
            for p, g in zip(params, grads, strict=True)
        ]
    )


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--mix", required=True, help="a bench mix JSON (--out FILE)")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--delta", type=int, default=50, help="steps between Eq. (7) updates")
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--chunk", type=int, default=8, help="ACT's action chunk")
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="save the policy and processors here")
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    torch.manual_seed(a.seed)
    t0 = time.perf_counter()
    try:
        mf = load_mix(a.mix)
    except MixFileError as e:
        raise SystemExit(f"error: {e}") from None
    print(
        f"{mf.path}: {len(mf.names)} datasets, weights as in the file (largest gap "
        f"{mf.gap:.1e}); tiers {mf.mixture.tier_of}"
    )
    train(mf, a.steps, a.delta, a.batch, a.chunk, a.lr, a.seed, a.out)
    print(f"wall {time.perf_counter() - t0:.1f} s")


def train(
    mf: MixFile,
    steps: int,
    delta: int,
    batch_size: int,
    chunk: int,
    lr: float,
    seed: int,
    out: str | None,
) -> None:
    from lerobot.configs.types import FeatureType, NormalizationMode, PolicyFeature
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy
    from lerobot.policies.factory import make_pre_post_processors

    mix = mf.mixture
    # state features only: no video is decoded (pyav named so torchcodec is not probed)
    first = LeRobotDataset(f"local/{mf.names[0]}", root=mf.paths[0], video_backend="pyav")
    dt = {mf.action_key: [i / first.fps for i in range(chunk)]}
    datasets = [
        LeRobotDataset(f"local/{n}", root=p, delta_timestamps=dt, video_backend="pyav")
        for n, p in zip(mf.names, mf.paths, strict=True)
    ]
    sdim = int(first.meta.features[mf.state_key]["shape"][0])
    adim = int(first.meta.features[mf.action_key]["shape"][0])
    env = env_slice(sdim)
    cfg = ACTConfig(
        input_features={
            STATE: PolicyFeature(type=FeatureType.STATE, shape=(sdim,)),
            ENV: PolicyFeature(type=FeatureType.ENV, shape=(len(range(sdim)[env]),)),
        },
        output_features={ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(adim,))},
        normalization_mapping={
            "STATE": NormalizationMode.MEAN_STD,
            "ENV": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.MEAN_STD,
        },
        chunk_size=chunk,
        n_action_steps=chunk,
        dim_model=64,
        n_heads=4,
        dim_feedforward=128,
        n_encoder_layers=1,
        n_decoder_layers=1,
        use_vae=False,
        device="cpu",
    )
    policy = ACTPolicy(cfg)
    pre, post = make_pre_post_processors(
        cfg, dataset_stats=pooled_stats(datasets, mf.state_key, mf.action_key, env)
    )
    n_params = sum(p.numel() for p in policy.parameters())
    print(
        f"ACT: state {sdim}, environment state {len(range(sdim)[env])}, action {adim}, chunk "
        f"{chunk}, {n_params} parameters; {sum(len(d) for d in datasets)} frames"
    )
    print("initial dataset weights", [round(w, 4) for w in mix.dataset_weights])

    sampler = MixtureBatchSampler.from_mixture(
        mix, datasets, batch_size=batch_size, num_batches=delta, seed=seed, names=mf.names
    )
    concat = ConcatDataset(datasets)
    loader = DataLoader(concat, batch_sampler=sampler)
    tier_frames = [
        [
            i
            for o, n, t in zip(sampler.offsets, sampler.sizes, mix.tier_of, strict=True)
            if t == k
            for i in range(o, o + n)
        ]
        for k in range(1, mix.k + 1)
    ]
    opt = torch.optim.AdamW(policy.parameters(), lr=lr, weight_decay=1e-4)

    def loss_of(b: dict[str, Any]) -> torch.Tensor:
        return policy.forward(pre(policy_batch(b, mf.state_key, mf.action_key, env)))[0]

    policy.train()
    losses: list[float] = []
    while len(losses) < steps:
        for b in loader:  # one pass: Δ steps under the current weights
            loss = loss_of(b)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), 10.0)
            opt.step()
            losses.append(float(loss.detach()))
            if len(losses) >= steps:
                break
        # Eq. (7): per-tier gradients on a batch of each tier's frames
        gen = torch.Generator().manual_seed(seed * 1_000_003 + len(losses))
        g_k = []
        for idx in tier_frames:
            pick = torch.randint(len(idx), (batch_size,), generator=gen).tolist()
            tier_batch = default_collate([concat[idx[i]] for i in pick])
            g_k.append(flat_grad(policy, loss_of(tier_batch)))
        w = mix.tier_weights
        g = sum(wk * gk for wk, gk in zip(w, g_k, strict=True))
        align = [
            min(1.0, max(-1.0, float(torch.nn.functional.cosine_similarity(gk, g, dim=0))))
            for gk in g_k
        ]  # float32 cosines may overshoot 1 by an ulp
        sampler.update(align)
        print(
            f"step {len(losses)}: loss {losses[-1]:.4f}  G_k {[round(x, 3) for x in align]}  "
            f"tier weights {[round(x, 4) for x in mix.tier_weights]}"
        )
    head, tail = losses[: min(10, steps)], losses[-min(10, steps) :]
    print(
        f"loss first -> last step: {losses[0]:.4f} -> {losses[-1]:.4f}; mean of the first "
        f"{len(head)} steps {sum(head) / len(head):.4f}, of the last {len(tail)} "
        f"{sum(tail) / len(tail):.4f}"
    )
    if out:
        policy.save_pretrained(out)
        pre.save_pretrained(out)
        post.save_pretrained(out)
        print(f"policy saved to {out}")


if __name__ == "__main__":
    main()
