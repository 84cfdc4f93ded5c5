"""How the trained GMM head uses its modes on its own training frames (issue 27 diagnosis).

    .venv/bin/python policies/experiments/issue27/gmm_modes.py POLICY.pt DATASET...

Per dataset: the mean weight of the most likely mode, the share of frames whose top mode has
weight < 0.9, the modes ever chosen, and, on each episode's first frame (where the choice of
object / side is made), the top weight and the distance between the two most likely modes' first
actions (normalised units).
"""

from __future__ import annotations

import sys

import numpy as np
import torch

from policies.export import load_policy
from policies.models.heads import GMMHead
from policies.trainer import Trainer

pol = load_policy(sys.argv[1])
d = torch.load(sys.argv[1], map_location="cpu", weights_only=True)
spec = pol.spec
for path in sys.argv[2:]:
    cfg = {
        "model": "mlp",
        "loss": "gmm",
        "model_params": dict(d["model_params"]),
        "history": spec.history,
        "chunk": spec.chunk,
        "normalizer": "pooled",
        "tasks": list(d["tasks"]),
        "stats_paths": sys.argv[2:],
    }
    tr = Trainer(cfg, [path])
    assert np.allclose(tr.normalizer.obs_mean[-1], pol.normalizer.obs_mean[-1])
    tr.model.load_state_dict(d["state_dict"])
    tr.model.eval()
    head: GMMHead = tr.model.action_head
    rows = torch.arange(tr.data.n_rows)
    with torch.no_grad():
        out = tr.model(tr._batch(rows))
        logits, mu, _ = head.split(out)
        w = torch.softmax(logits, -1).numpy()
    top = w.max(1)
    first = np.unique(tr.data.ep_start.numpy())
    order = np.argsort(-w, axis=1)
    m = mu.numpy()
    same = tr.data.ep_start.numpy()[1:] == tr.data.ep_start.numpy()[:-1]
    change = order[1:, 0] != order[:-1, 0]
    switch = change[same]
    early = (np.arange(1, len(top)) - tr.data.ep_start.numpy()[1:])[same] < 50
    gap = np.linalg.norm(m[first, order[first, 0], :7] - m[first, order[first, 1], :7], axis=1)
    print(
        f"{path.split('/')[-1]}: frames {len(top)}, mean top weight {top.mean():.3f}, "
        f"top < 0.9 on {np.mean(top < 0.9):.1%}, modes chosen {np.unique(order[:, 0]).tolist()}; "
        f"first frames ({len(first)}): top weight {top[first].mean():.3f}, "
        f"top-2 first-action distance {gap.mean():.2f}; top mode changes between consecutive "
        f"frames {switch.mean():.1%} (first 50 frames of each episode {switch[early].mean():.1%})"
    )
