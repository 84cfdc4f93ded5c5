"""Action heads: what the network's output means, its loss and the action it gives.

``loss`` of the training config selects the head:

* ``"mse"`` (default) and ``"gaussian_nll"``: ``policies.models.base.bc_loss`` / ``mean_action``
  (one Gaussian, fixed or learned diagonal std).
* ``"gmm"``: a mixture of K Gaussians **over the whole action chunk** (robomimic's GMM head,
  BC-RNN-GMM, with one mixture per predicted chunk instead of one per time step): each mode k is a
  full chunk of C x A means with diagonal log-stds (clamped to [LOG_STD_MIN, LOG_STD_MAX]) and one
  logit. Loss: the negative log-likelihood of the target chunk, divided by C x A (per action
  dimension, the units of ``gaussian_nll``). Action: the means of the most likely mode (largest
  logit), deterministic. robomimic's "low-noise" evaluation shrinks the stds but still *samples*
  the mode from the mixture weights; here the mode is the argmax, so one observation always gives
  one chunk and temporal ensembling averages chunks of one policy. K = ``model_params.modes``
  (default 5, robomimic's default); with ``modes = 1`` it is ``gaussian_nll`` with the output
  columns permuted.

Output layout of the GMM head, width K (1 + 2 C A): ``[logits K | means K x C A | log-stds K x C
A]``, mode-major. A head is a plain object (no parameters), so a model's state dict keys do not
depend on it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

from policies.config import MAX_MODES
from policies.errors import PolicyError
from policies.models.base import LOG_STD_MAX, LOG_STD_MIN, ModelSpec, bc_loss, mean_action

DEFAULT_MODES = 5


def check_modes(modes: Any) -> int:
    """``modes`` as an int, or a ``PolicyError`` naming it."""
    if isinstance(modes, bool) or not isinstance(modes, int) or not 1 <= modes <= MAX_MODES:
        raise PolicyError(f"model_params.modes = {modes!r}: expected an integer 1..{MAX_MODES}")
    return modes


class Head:
    """The single-Gaussian heads (``mse``, ``gaussian_nll``): exactly ``bc_loss`` and
    ``mean_action``, the output width ``spec.out_dim``."""

    def __init__(self, spec: ModelSpec) -> None:
        self.spec = spec
        self.width = spec.out_dim

    def loss(self, out: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        return bc_loss(out, target, self.spec)

    def action(self, out: torch.Tensor) -> np.ndarray:
        return mean_action(out, self.spec)

    def action_np(self, out: np.ndarray) -> np.ndarray:
        """The same action from a float32 numpy output [B, width] (the MLP's evaluation path)."""
        s = self.spec
        mu = out[:, : s.chunk * s.action_dim]
        return (mu.reshape(-1, s.chunk, s.action_dim) if s.chunk > 1 else mu).astype(np.float32)


class GMMHead(Head):
    def __init__(self, spec: ModelSpec, modes: int) -> None:
        self.spec = spec
        self.modes = check_modes(modes)
        self.n = spec.chunk * spec.action_dim
        self.width = self.modes * (1 + 2 * self.n)

    def split(self, out: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(logits [B, K], means [B, K, n], clamped log-stds [B, K, n])."""
        k, n = self.modes, self.n
        logits = out[:, :k]
        mu = out[:, k : k + k * n].reshape(-1, k, n)
        log_std = out[:, k + k * n :].reshape(-1, k, n).clamp(LOG_STD_MIN, LOG_STD_MAX)
        return logits, mu, log_std

    def loss(self, out: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        logits, mu, log_std = self.split(out)
        t = target.reshape(target.shape[0], 1, -1)
        z = (t - mu) * torch.exp(-log_std)
        # log N(t; mu_k, diag(std_k^2)), summed over the chunk's dimensions: [B, K]
        comp = -(0.5 * z**2 + log_std).sum(-1) - 0.5 * self.n * math.log(2 * math.pi)
        ll = torch.logsumexp(torch.log_softmax(logits, dim=-1) + comp, dim=-1)
        return -ll.mean() / self.n

    def _pick(self, logits: np.ndarray, mu: np.ndarray) -> np.ndarray:
        best = np.argmax(logits, axis=1)  # first of equal logits: deterministic
        a = mu[np.arange(mu.shape[0]), best].astype(np.float32)
        s = self.spec
        return a.reshape(-1, s.chunk, s.action_dim) if s.chunk > 1 else a

    def action(self, out: torch.Tensor) -> np.ndarray:
        logits, mu, _ = self.split(out.detach())
        return self._pick(logits.cpu().numpy(), mu.cpu().numpy())

    def action_np(self, out: np.ndarray) -> np.ndarray:
        k, n = self.modes, self.n
        return self._pick(out[:, :k], out[:, k : k + k * n].reshape(-1, k, n))


def make_head(spec: ModelSpec, modes: int | None) -> Head:
    """The head that ``spec.loss`` names; ``modes`` (``model_params.modes``) only with ``gmm``."""
    if spec.loss == "gmm":
        return GMMHead(spec, DEFAULT_MODES if modes is None else modes)
    if modes is not None:
        raise PolicyError(
            f'model_params.modes = {modes!r}: only with loss = "gmm" (loss is {spec.loss!r})'
        )
    return Head(spec)
