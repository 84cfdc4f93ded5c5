"""Gram matrices of per-group gradients, the inputs of every Eq. (7) alignment target.

``gram(a)`` is one batch's ``A Aᵀ``. ``cross_gram(a, b)`` is the symmetrised cross Gram
``(A Bᵀ + B Aᵀ) / 2`` of two independent batches (issue 29's two-batch G_k): with row k of ``a``
and ``b`` two independent unbiased estimates of the true gradient μ_k, ``E[cross_gram] = μ μᵀ``
entry by entry, the diagonal included, while ``E[gram(a)]_kk = |μ_k|² + tr Cov(a_k)`` (for the
mean of n per-sample gradients with covariance Σ: ``tr Σ / n``). A cross Gram need not be
positive semi-definite (a diagonal entry can be ≤ 0 where noise dominates).
"""

from __future__ import annotations

import torch


def gram(a: torch.Tensor) -> torch.Tensor:
    """[G, G] float64 ``A Aᵀ`` of the [G, P] rows ``a``."""
    a64 = a.to(torch.float64)
    return a64 @ a64.T


def cross_gram(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """[G, G] float64 ``(A Bᵀ + B Aᵀ) / 2`` of two [G, P] batches of the same groups."""
    if a.shape != b.shape or a.dim() != 2:
        raise ValueError(f"cross_gram: batches of shapes {tuple(a.shape)} and {tuple(b.shape)}")
    a64, b64 = a.to(torch.float64), b.to(torch.float64)
    ab = a64 @ b64.T
    return 0.5 * (ab + ab.T)
