"""What every policy model gets and must provide.

A model class is constructed as ``cls(spec, **params)`` and provides

* ``loss(batch) -> torch.Tensor``: the scalar mean behavioural-cloning loss of a batch,
* ``act(batch) -> np.ndarray``: the (normalised) action [B, A], or chunk [B, C, A], for a batch
  without ``"action"``,
* ``state_dict()`` / ``load_state_dict(d)`` and ``parameters()`` (what ``torch.nn.Module`` has),
  ``train()`` / ``eval()``.

A batch is a dict of tensors: ``obs`` float32 [B, S] (or [B, H, S] with an observation history),
``action`` float32 [B, A] (or [B, C, A] with action chunking), ``task`` int64 [B] (index into the
task vocabulary), ``embodiment`` int64 [B] (normaliser row; ``n_embodiments - 1`` = unseen robot).
Observations and actions are normalised (``policies.normalize``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch

from policies.config import LOSSES
from policies.errors import PolicyError

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


@dataclass(frozen=True)
class ModelSpec:
    obs_dim: int
    action_dim: int
    n_tasks: int
    n_embodiments: int
    history: int = 1
    chunk: int = 1
    loss: str = "mse"

    def __post_init__(self) -> None:
        if self.loss not in LOSSES:
            raise PolicyError(f"loss {self.loss!r}: expected one of {', '.join(LOSSES)}")
        if self.history < 1 or self.chunk < 1:
            raise PolicyError(f"history {self.history} / chunk {self.chunk}: must be >= 1")

    @property
    def out_dim(self) -> int:
        """Network output width: C*A means, plus C*A log-stds for the Gaussian NLL (``gmm``: the
        head's ``width``, which depends on the number of modes, ``policies.models.heads``)."""
        if self.loss == "gmm":
            raise PolicyError("ModelSpec.out_dim: a gmm head's width depends on its modes "
                              "(policies.models.heads.make_head)")
        n = self.chunk * self.action_dim
        return 2 * n if self.loss == "gaussian_nll" else n

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@runtime_checkable
class PolicyModel(Protocol):
    def loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor: ...

    def act(self, batch: dict[str, torch.Tensor]) -> np.ndarray: ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state_dict: dict[str, Any]) -> Any: ...


def bc_loss(out: torch.Tensor, target: torch.Tensor, spec: ModelSpec) -> torch.Tensor:
    """Mean BC loss of network output ``out`` [B, out_dim] against ``target`` [B, (C,) A]."""
    t = target.reshape(target.shape[0], -1)
    n = t.shape[1]
    if spec.loss == "mse":
        return torch.mean((out - t) ** 2)
    mu, log_std = out[:, :n], out[:, n:].clamp(LOG_STD_MIN, LOG_STD_MAX)
    z = (t - mu) * torch.exp(-log_std)
    return torch.mean(0.5 * z**2 + log_std) + 0.5 * math.log(2 * math.pi)


def mean_action(out: torch.Tensor, spec: ModelSpec) -> np.ndarray:
    """The predicted (mean) action: [B, A], or [B, C, A] when chunking."""
    mu = out[:, : spec.chunk * spec.action_dim]
    if spec.chunk > 1:
        mu = mu.reshape(-1, spec.chunk, spec.action_dim)
    return mu.detach().cpu().numpy().astype(np.float32)
