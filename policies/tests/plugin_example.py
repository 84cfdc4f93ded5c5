"""The plug-in example of policies/README.md: a user's own torch policy, registered by name."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from policies.models.base import ModelSpec
from policies.registry import register


@register("example-linear")
class LinearPolicy(nn.Module):
    """A linear map from the (last) observation and the task one-hot to the action; MSE loss."""

    def __init__(self, spec: ModelSpec, scale: float = 1.0) -> None:
        super().__init__()
        self.spec = spec
        self.scale = scale
        self.linear = nn.Linear(spec.obs_dim + spec.n_tasks, spec.action_dim)

    def forward(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        obs = batch["obs"] if batch["obs"].dim() == 2 else batch["obs"][:, -1]
        task = nn.functional.one_hot(batch["task"], self.spec.n_tasks).to(obs.dtype)
        return self.scale * self.linear(torch.cat([obs, task], dim=1))

    def loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return torch.mean((self(batch) - batch["action"]) ** 2)

    @torch.no_grad()
    def act(self, batch: dict[str, torch.Tensor]) -> np.ndarray:
        return self(batch).numpy()
