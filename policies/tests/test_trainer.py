from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from policies.errors import PolicyError
from policies.trainer import Trainer

MLP = {"total_steps": 40, "model_params": {"hidden": [64, 64]}}
TRANSFORMER = {
    "total_steps": 40, "model": "transformer", "history": 3, "chunk": 2, "loss": "gaussian_nll",
    "model_params": {"d_model": 32, "layers": 2, "heads": 2, "ff": 64},
}


def _draws(tr: Trainer, n: int, seed: int, per: int = 32) -> list[list[np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [[rng.integers(0, s, per) for s in tr.data.sizes] for _ in range(n)]


def test_loss_decreases_on_learnable_task(corpus: dict[str, str]) -> None:
    tr = Trainer({"total_steps": 300, "heldout_fraction": 0.25}, [corpus["clean"]])
    before = tr.heldout_loss()
    losses = [tr.step(d) for d in _draws(tr, 300, 0, per=128)]
    after = tr.heldout_loss()
    assert after < 0.3 * before
    assert np.mean(losses[-20:]) < 0.3 * np.mean(losses[:20])


def test_cosine_schedule(corpus: dict[str, str]) -> None:
    cfg = {"total_steps": 20, "warmup_steps": 4, "lr": 0.01, "min_lr_ratio": 0.1}
    tr = Trainer(cfg, [corpus["clean"]])
    lrs = [tr.lr()]
    for d in _draws(tr, 25, 0):
        tr.step(d)
        lrs.append(tr.lr())
    for s, lr in enumerate(lrs):
        if s < 4:
            expect = 0.01 * (s + 1) / 4
        else:
            p = min(1.0, (s - 4) / 16)
            expect = 0.01 * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * p)))
        assert lr == pytest.approx(expect, rel=1e-9)


def _manual_grad(model: torch.nn.Module, tr: Trainer, group: int, idx: np.ndarray) -> torch.Tensor:
    """Gradient by a plain backward() on a copy of the model, rows picked independently."""
    rows = torch.cat([torch.arange(int(tr.data.offsets[k]), int(tr.data.offsets[k + 1]))
                      for k in range(len(tr.paths)) if tr.tiers[k] == sorted(set(tr.tiers))[group]])
    m = copy.deepcopy(model)
    m.zero_grad()
    m.loss(tr.data.batch(rows[torch.from_numpy(idx)], tr.cfg.history, tr.cfg.chunk)).backward()
    return torch.cat([p.grad.reshape(-1) for p in m.parameters()])


@pytest.mark.parametrize("cfg", [MLP, TRANSFORMER], ids=["mlp", "transformer"])
def test_alignment_against_independent_computation(corpus: dict[str, str], cfg: dict) -> None:
    paths = [corpus["clean"], corpus["clean2"], corpus["noisy"]]
    tr = Trainer(cfg, paths, tiers=[1, 1, 3])
    for d in _draws(tr, 5, 0):
        tr.step(d)
    assert tr.group_sizes() == [tr.data.sizes[0] + tr.data.sizes[1], tr.data.sizes[2]]
    rng = np.random.default_rng(1)
    idx = [rng.integers(0, n, 64) for n in tr.group_sizes()]
    before = [p.detach().clone() for p in tr.params]
    opt_before = copy.deepcopy(tr.optimizer.state_dict())
    w = np.array([0.7, 0.3])
    G, losses = tr.alignment(idx, w)
    grads = tr.per_group_gradients(idx)
    manual = [_manual_grad(tr.model, tr, g, idx[g]) for g in range(2)]
    for g in range(2):
        torch.testing.assert_close(torch.from_numpy(grads[g]), manual[g], rtol=1e-5, atol=1e-7)
    full = 0.7 * manual[0].double() + 0.3 * manual[1].double()
    for g in range(2):
        ref = torch.nn.functional.cosine_similarity(manual[g].double(), full, dim=0)
        assert G[g] == pytest.approx(float(ref), abs=1e-6)
    assert losses.shape == (2,) and np.all(losses > 0)
    # Nothing stepped: parameters, step count and optimiser state are unchanged.
    for p, q in zip(tr.params, before, strict=True):
        assert torch.equal(p, q)
    assert tr.optimizer.state_dict()["state"][0]["step"] == opt_before["state"][0]["step"]
    assert tr.step_count == 5


def test_gradient_gram_against_manual_gradients(corpus: dict[str, str]) -> None:
    paths = [corpus["clean"], corpus["clean2"], corpus["noisy"]]
    tr = Trainer(MLP, paths, tiers=[1, 2, 3])
    for d in _draws(tr, 3, 0):
        tr.step(d)
    rng = np.random.default_rng(2)
    idx = [rng.integers(0, n, 48) for n in tr.group_sizes()]
    manual = [_manual_grad(tr.model, tr, g, idx[g]).double() for g in range(3)]
    m, losses = tr.gradient_gram(idx)
    ref = torch.stack(manual) @ torch.stack(manual).T
    np.testing.assert_allclose(m.reshape(3, 3), ref.numpy(), rtol=1e-5)
    assert losses.shape == (3,)
    # With a held-out split: one more row, the gradient of the mean loss on those frames.
    held = [corpus["clean"]]
    n = tr.frame_count(held)
    hidx = rng.integers(0, n, 40)
    m4, _ = tr.gradient_gram(idx, (held, hidx))
    data = tr.eval_data(held)
    mm = copy.deepcopy(tr.model)
    mm.zero_grad()
    mm.loss(data.batch(torch.from_numpy(hidx), tr.cfg.history, tr.cfg.chunk)).backward()
    gv = torch.cat([p.grad.reshape(-1) for p in mm.parameters()]).double()
    full = torch.stack([*manual, gv])
    np.testing.assert_allclose(m4.reshape(4, 4), (full @ full.T).numpy(), rtol=1e-5)
    # The Eq. (7) cosines from the Gram matrix are the ones alignment() returns.
    w = np.array([0.5, 0.3, 0.2])
    g_eq7, _ = tr.alignment(idx, w)
    mat = m.reshape(3, 3)
    cos = (mat @ w) / np.sqrt(np.diag(mat) * (w @ mat @ w))
    np.testing.assert_allclose(cos, g_eq7, atol=1e-9)
    with pytest.raises(PolicyError, match="held-out indices"):
        tr.gradient_gram(idx, (held, np.array([n])))


def test_identical_groups_align_perfectly(corpus: dict[str, str]) -> None:
    tr = Trainer(MLP, [corpus["clean"], corpus["clean"]], tiers=[2, 1])
    idx = np.arange(0, 100, 3)
    G, losses = tr.alignment([idx, idx], [0.5, 0.5])
    np.testing.assert_allclose(G, [1.0, 1.0], atol=1e-9)
    assert losses[0] == losses[1]
    # Without tiers the groups are the datasets; an opposite weight flips the sign.
    tr2 = Trainer(MLP, [corpus["clean"], corpus["clean"]])
    G2, _ = tr2.alignment([idx, idx], [-1.0, 0.0])
    np.testing.assert_allclose(G2, [-1.0, -1.0], atol=1e-9)


@pytest.mark.parametrize("cfg", [MLP, TRANSFORMER, {**MLP, "obs_noise": 0.2}],
                         ids=["mlp", "transformer", "mlp-obs-noise"])
def test_resume_is_bitwise_exact(corpus: dict[str, str], cfg: dict, tmp_path: Path) -> None:
    paths = [corpus["clean"], corpus["noisy"]]
    straight = Trainer(cfg, paths)
    draws = _draws(straight, 20, 5)
    losses_a = [straight.step(d) for d in draws]
    first = Trainer(cfg, paths)
    losses_b = [first.step(d) for d in draws[:10]]
    first.save_checkpoint(tmp_path / "ck.pt")
    first.step(draws[10])  # work after the checkpoint is lost when the process dies
    del first
    resumed = Trainer(cfg, paths)
    resumed.load_checkpoint(tmp_path / "ck.pt")
    assert resumed.step_count == 10
    losses_b += [resumed.step(d) for d in draws[10:]]
    assert losses_a == losses_b
    for (n, p), q in zip(straight.model.state_dict().items(),
                         resumed.model.state_dict().values(), strict=True):
        assert torch.equal(p, q), n
    assert straight.lr() == resumed.lr()
    assert straight.rng.bit_generator.state == resumed.rng.bit_generator.state
    assert not list(tmp_path.glob(".*tmp*"))


def test_checkpoint_mismatch_is_refused(corpus: dict[str, str], tmp_path: Path) -> None:
    tr = Trainer(MLP, [corpus["clean"]])
    tr.save_checkpoint(tmp_path / "ck.pt")
    with pytest.raises(PolicyError, match="lr"):
        Trainer({**MLP, "lr": 0.5}, [corpus["clean"]]).load_checkpoint(tmp_path / "ck.pt")
    with pytest.raises(PolicyError, match="other datasets"):
        Trainer(MLP, [corpus["noisy"], corpus["clean"]]).load_checkpoint(tmp_path / "ck.pt")
    with pytest.raises(PolicyError, match="not found"):
        tr.load_checkpoint(tmp_path / "missing.pt")


def test_sizes_losses_and_bad_input(corpus: dict[str, str]) -> None:
    tr = Trainer({**MLP, "heldout_fraction": 0.25}, [corpus["clean"], corpus["clean2"]])
    sizes = tr.dataset_sizes()
    assert [s["episodes"] for s in sizes] == [9, 6]  # 12 and 8 episodes, a quarter held out
    assert [s["frames"] for s in sizes] == [9 * 30, 6 * 25]
    idx = [np.arange(10), np.arange(5)]
    per = tr.per_dataset_loss(idx)
    rows = torch.from_numpy(np.r_[np.arange(10)])
    with torch.no_grad():
        ref = float(tr.model.loss(tr.data.batch(rows)))
    assert per[0] == pytest.approx(ref, rel=1e-6)
    assert np.isnan(tr.per_dataset_loss([np.arange(3), np.array([], np.int64)])[1])
    with pytest.raises(PolicyError, match="2 datasets"):
        tr.step([np.arange(3)])
    with pytest.raises(PolicyError, match="out of range"):
        tr.step([np.array([270]), np.arange(2)])
    with pytest.raises(PolicyError, match="unknown key"):
        Trainer({"lr": 1e-3, "learning_rate": 1}, [corpus["clean"]])
    with pytest.raises(PolicyError, match="not registered"):
        Trainer({"model": "nope"}, [corpus["clean"]])


def test_episode_subset_keeps_split_and_normaliser(corpus: dict[str, str]) -> None:
    paths = [corpus["clean"], corpus["clean2"]]
    full = Trainer({**MLP, "heldout_fraction": 0.25}, paths)
    sub = Trainer({**MLP, "heldout_fraction": 0.25, "max_episodes_per_dataset": [4, 2]}, paths)
    assert [s["episodes"] for s in sub.dataset_sizes()] == [4, 2]  # of 9 and 6 training eps
    assert [s["frames"] for s in sub.dataset_sizes()] == [4 * 30, 2 * 25]
    one = Trainer({**MLP, "max_episodes_per_dataset": 100}, paths)  # cap above the size: all
    assert [s["episodes"] for s in one.dataset_sizes()] == [12, 8]
    # Held-out episodes are never trained on, and the held-out split is unchanged.
    assert torch.equal(sub.split_data.obs, full.split_data.obs)
    held = set(full.split_data.episode.tolist())
    train_obs = {tuple(r) for r in sub.data.obs.numpy().round(6).tolist()}
    held_obs = {tuple(r) for r in full.split_data.obs.numpy().round(6).tolist()}
    assert held and not train_obs & held_obs
    # Same normaliser as the full data: losses at different sizes are in the same units.
    assert np.array_equal(sub.normalizer.obs_mean, full.normalizer.obs_mean)
    with pytest.raises(PolicyError, match="3 entries for 2 datasets"):
        Trainer({**MLP, "max_episodes_per_dataset": [1, 1, 1]}, paths)
    with pytest.raises(PolicyError, match="max_episodes_per_dataset"):
        Trainer({**MLP, "max_episodes_per_dataset": 0}, paths)


def test_obs_noise_perturbs_training_batches_only(corpus: dict[str, str]) -> None:
    """obs_noise > 0 changes the training losses (noisy inputs), deterministically per seed, and
    leaves loss measurement (per_dataset_loss) noise-free."""
    paths = [corpus["clean"]]
    plain, noisy, again = (Trainer({**MLP, "obs_noise": n}, paths) for n in (0.0, 0.5, 0.5))
    draws = _draws(plain, 5, 1)
    lp = [plain.step(d) for d in draws]
    ln = [noisy.step(d) for d in draws]
    assert ln == [again.step(d) for d in draws]
    assert lp[0] != ln[0]
    idx = [np.arange(min(50, noisy.data.sizes[0]))]
    assert np.array_equal(noisy.per_dataset_loss(idx), noisy.per_dataset_loss(idx))
