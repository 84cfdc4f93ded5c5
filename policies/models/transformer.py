"""A small Transformer policy over an observation history (4 layers, as the paper's proxy)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from policies.models.base import ModelSpec
from policies.models.heads import make_head
from policies.registry import register


@register("transformer")
class TransformerPolicy(nn.Module):
    """Tokens: one per history step, ``Linear(obs) + position + task embedding``; a pre-norm
    Transformer encoder (``layers`` x ``heads``, width ``d_model``); the last token's output is
    mapped to the action (chunk) by the head (``spec.loss``; ``modes`` with ``gmm``:
    ``policies.models.heads``)."""

    def __init__(
        self,
        spec: ModelSpec,
        d_model: int = 128,
        layers: int = 4,
        heads: int = 4,
        ff: int = 256,
        dropout: float = 0.0,
        modes: int | None = None,
        **unused: Any,
    ) -> None:
        super().__init__()
        if unused:
            raise TypeError(f"transformer: unknown parameter(s) {sorted(unused)}")
        self.spec = spec
        self.action_head = make_head(spec, modes)
        self.embed = nn.Linear(spec.obs_dim, d_model)
        self.pos = nn.Parameter(torch.zeros(spec.history, d_model))
        nn.init.normal_(self.pos, std=0.02)
        self.task = nn.Embedding(spec.n_tasks, d_model)
        layer = nn.TransformerEncoderLayer(
            d_model, heads, ff, dropout=dropout, batch_first=True, norm_first=True
        )
        self.encoder = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(d_model)
        self.head = nn.Linear(d_model, self.action_head.width)

    def forward(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        obs = batch["obs"]
        if obs.dim() == 2:
            obs = obs[:, None, :]
        x = self.embed(obs) + self.pos[None, -obs.shape[1]:] + self.task(batch["task"])[:, None]
        x = self.encoder(x)
        return self.head(self.norm(x[:, -1]))

    def loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.action_head.loss(self(batch), batch["action"])

    @torch.no_grad()
    def act(self, batch: dict[str, torch.Tensor]) -> np.ndarray:
        return self.action_head.action(self(batch))
