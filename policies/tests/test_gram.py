"""The two-batch cross Gram is unbiased for the true gradients' Gram; one batch's Gram is biased
up on its diagonal by tr(Cov)/n (issue 29). Also the trainer's two-batch ``gradient_gram``, its
episode bounds and its chunked gradient."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from policies.gram import cross_gram, gram
from policies.trainer import Trainer

# True mean gradients of three tiers in P = 10 dimensions (hand-chosen).
P, N, SIGMA = 10, 8, 1.0
MU = np.zeros((3, P))
MU[0, :3] = [1.0, 0.5, 0.0]
MU[1, :3] = [0.5, -1.0, 0.2]
MU[2, 2:4] = [0.3, -0.4]


def _batches(rng: np.random.Generator, reps: int) -> np.ndarray:
    """[reps, 3, P]: each tier's gradient as the mean of N per-sample gradients μ_k + ε,
    ε ~ N(0, σ² I)."""
    eps = rng.normal(0.0, SIGMA, size=(reps, 3, N, P))
    return MU[None] + eps.mean(axis=2)


def test_cross_gram_is_unbiased_and_one_batch_diagonal_is_not() -> None:
    rng = np.random.default_rng(29)
    reps = 5000
    a, b = _batches(rng, reps), _batches(rng, reps)
    two = np.stack(
        [
            cross_gram(torch.from_numpy(x), torch.from_numpy(y)).numpy()
            for x, y in zip(a, b, strict=True)
        ]
    )
    one = np.stack([gram(torch.from_numpy(x)).numpy() for x in a])
    truth = MU @ MU.T
    bias = P * SIGMA**2 / N  # E|mean of N noises|² = P σ² / N (hand-derived): 1.25
    se2 = two.std(axis=0, ddof=1) / np.sqrt(reps)
    se1 = one.std(axis=0, ddof=1) / np.sqrt(reps)
    # Two batches: every entry, the diagonal too, is the true inner product within 4 SE.
    assert np.all(np.abs(two.mean(axis=0) - truth) < 4 * se2), (two.mean(axis=0), truth)
    # One batch: the diagonal is |μ_k|² + P σ²/N within 4 SE, and the bias is far outside its SE.
    for k in range(3):
        assert abs(one[:, k, k].mean() - (truth[k, k] + bias)) < 4 * se1[k, k]
        assert abs(one[:, k, k].mean() - truth[k, k]) > 20 * se1[k, k]
    # Off the diagonal (independent tiers) one batch is unbiased too.
    off = ~np.eye(3, dtype=bool)
    assert np.all(np.abs(one.mean(axis=0)[off] - truth[off]) < 4 * se1[off])
    # A cross Gram need not be PSD: with a pure-noise tier some draws have a negative diagonal.
    assert (two[:, 2, 2] < 0).any() or (two[:, 0, 0] < 0).any() or (two[:, 1, 1] < 0).any()


def test_cross_gram_by_hand() -> None:
    a = torch.tensor([[1.0, 0.0], [0.0, 2.0]])
    b = torch.tensor([[0.0, 1.0], [3.0, 0.0]])
    # A Bᵀ = [[0, 3], [2, 0]]; symmetrised: [[0, 2.5], [2.5, 0]].
    np.testing.assert_array_equal(cross_gram(a, b).numpy(), [[0.0, 2.5], [2.5, 0.0]])
    with pytest.raises(ValueError, match="shapes"):
        cross_gram(a, b[:1])


MLP = {"total_steps": 40, "model_params": {"hidden": [64, 64]}}


def test_two_batch_gradient_gram_is_the_cross_gram(corpus: dict[str, str]) -> None:
    tr = Trainer(MLP, [corpus["clean"], corpus["clean2"], corpus["noisy"]], tiers=[1, 2, 3])
    rng = np.random.default_rng(4)
    ia = [rng.integers(0, n, 32) for n in tr.group_sizes()]
    ib = [rng.integers(0, n, 32) for n in tr.group_sizes()]
    ga = torch.from_numpy(tr.per_group_gradients(ia)).double()
    gb = torch.from_numpy(tr.per_group_gradients(ib)).double()
    m, losses = tr.gradient_gram(ia, None, ib)
    want = 0.5 * (ga @ gb.T + gb @ ga.T)
    np.testing.assert_allclose(m.reshape(3, 3), want.numpy(), rtol=1e-6, atol=1e-12)
    assert losses.shape == (3,)
    one, _ = tr.gradient_gram(ia)
    assert not np.allclose(one, m)
    with pytest.raises(Exception, match="held-out"):
        tr.gradient_gram(ia, ([corpus["clean"]], np.array([0])), ib)


def test_episode_bounds_tile_each_dataset(corpus: dict[str, str]) -> None:
    cfg = {**MLP, "heldout_fraction": 0.25}
    tr = Trainer(cfg, [corpus["clean"], corpus["clean2"]])
    bounds = tr.episode_bounds()
    for k, eps in enumerate(bounds):
        assert len(eps) == tr.data.episodes_per_dataset[k]
        assert sum(n for _, n in eps) == tr.data.sizes[k]
        nxt = 0
        for start, n in eps:
            assert start == nxt and n > 0
            rows = tr.data.rows(k, np.arange(start, start + n))
            # One episode: one episode id, first row its start, last row its end.
            assert torch.unique(tr.data.episode[rows]).numel() == 1
            assert int(tr.data.ep_start[rows[0]]) == rows[0]
            assert int(tr.data.ep_end[rows[-1]]) == rows[-1]
            nxt += n


@pytest.mark.parametrize(
    "cfg",
    [
        MLP,
        {
            "total_steps": 40,
            "model": "transformer",
            "history": 3,
            "chunk": 2,
            "loss": "gaussian_nll",
            "model_params": {"d_model": 32, "layers": 2, "heads": 2, "ff": 64},
        },
    ],
    ids=["mlp", "transformer"],
)
def test_chunked_gradient_equals_the_whole_batch_gradient(
    corpus: dict[str, str], cfg: dict
) -> None:
    tr = Trainer(cfg, [corpus["clean"], corpus["noisy"]])
    rows = torch.arange(tr.data.n_rows)  # every frame, whole episodes
    whole, loss = tr._flat_grad(rows)
    chunked = copy.copy(tr)
    chunked.grad_chunk = 37  # not a divisor of the row count: a short last chunk
    assert tr.data.n_rows % 37 != 0
    part, loss_c = chunked._flat_grad(rows)
    torch.testing.assert_close(part, whole, rtol=1e-4, atol=1e-6)
    assert loss_c == pytest.approx(loss, rel=1e-5)
