"""The default behavioural-cloning policy: an MLP on (observation history flattened, task
one-hot)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from policies.models.base import ModelSpec
from policies.models.heads import make_head
from policies.registry import register


@register("mlp")
class MLPPolicy(nn.Module):
    """``obs_dim * history + n_tasks -> hidden... -> head width`` with ReLU (default 256, 256);
    the head (``spec.loss``; ``modes`` with ``gmm``) is ``policies.models.heads``."""

    def __init__(
        self, spec: ModelSpec, hidden: list[int] | None = None, modes: int | None = None,
        **unused: Any,
    ) -> None:
        super().__init__()
        if unused:
            raise TypeError(f"mlp: unknown parameter(s) {sorted(unused)}")
        self.spec = spec
        self.action_head = make_head(spec, modes)
        widths = [spec.obs_dim * spec.history + spec.n_tasks, *(hidden or [256, 256])]
        layers: list[nn.Module] = []
        for a, b in zip(widths[:-1], widths[1:], strict=True):
            layers += [nn.Linear(a, b), nn.ReLU()]
        layers.append(nn.Linear(widths[-1], self.action_head.width))
        self.net = nn.Sequential(*layers)

    def forward(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        obs = batch["obs"].reshape(batch["obs"].shape[0], -1)
        task = nn.functional.one_hot(batch["task"], self.spec.n_tasks).to(obs.dtype)
        return self.net(torch.cat([obs, task], dim=1))

    def loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.action_head.loss(self(batch), batch["action"])

    @torch.no_grad()
    def act(self, batch: dict[str, torch.Tensor]) -> np.ndarray:
        if self.training:
            return self.action_head.action(self(batch))
        # Evaluation (one observation per call): the same layers in numpy. torch's per-call
        # overhead made the forward ~0.6 ms against ~0.2 ms here (one thread, 512x3 MLP).
        obs = batch["obs"].numpy().reshape(batch["obs"].shape[0], -1)
        layers, eye = self._numpy_layers()
        x = np.concatenate([obs, eye[batch["task"].numpy()]], axis=1)
        for i, (w, b) in enumerate(layers):
            x = x @ w + b
            if i < len(layers) - 1:
                np.maximum(x, 0.0, out=x)
        return self.action_head.action_np(x)

    def _numpy_layers(self) -> tuple[list[tuple[np.ndarray, np.ndarray]], np.ndarray]:
        """float32 copies (weight transposed, bias) of the linear layers and the task one-hot
        rows, remade whenever a parameter changed since (load_state_dict and optimiser steps
        bump the tensors' versions)."""
        params = [p for m in self.net if isinstance(m, nn.Linear) for p in (m.weight, m.bias)]
        key = [(id(p), p._version) for p in params]
        if getattr(self, "_np_key", None) != key:
            self._np_layers = [
                (m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy())
                for m in self.net
                if isinstance(m, nn.Linear)
            ]
            self._np_eye = np.eye(self.spec.n_tasks, dtype=np.float32)
            self._np_key = key
        return self._np_layers, self._np_eye
