"""The default behavioural-cloning policy: an MLP on (observation history flattened, task
one-hot)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from policies.models.base import ModelSpec, bc_loss, mean_action
from policies.registry import register


@register("mlp")
class MLPPolicy(nn.Module):
    """``obs_dim * history + n_tasks -> hidden... -> out_dim`` with ReLU (default 256, 256)."""

    def __init__(self, spec: ModelSpec, hidden: list[int] | None = None, **unused: Any) -> None:
        super().__init__()
        if unused:
            raise TypeError(f"mlp: unknown parameter(s) {sorted(unused)}")
        self.spec = spec
        widths = [spec.obs_dim * spec.history + spec.n_tasks, *(hidden or [256, 256])]
        layers: list[nn.Module] = []
        for a, b in zip(widths[:-1], widths[1:], strict=True):
            layers += [nn.Linear(a, b), nn.ReLU()]
        layers.append(nn.Linear(widths[-1], spec.out_dim))
        self.net = nn.Sequential(*layers)

    def forward(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        obs = batch["obs"].reshape(batch["obs"].shape[0], -1)
        task = nn.functional.one_hot(batch["task"], self.spec.n_tasks).to(obs.dtype)
        return self.net(torch.cat([obs, task], dim=1))

    def loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return bc_loss(self(batch), batch["action"], self.spec)

    @torch.no_grad()
    def act(self, batch: dict[str, torch.Tensor]) -> np.ndarray:
        return mean_action(self(batch), self.spec)
