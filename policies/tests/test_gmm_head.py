"""The GMM action head (``loss = "gmm"``, ``policies/models/heads.py``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from policies.config import check_config
from policies.errors import PolicyError
from policies.export import load_policy
from policies.models.base import ModelSpec
from policies.models.heads import GMMHead
from policies.registry import build
from policies.trainer import Trainer

SMALL = {
    "mlp": {"hidden": [32, 32]},
    "transformer": {"d_model": 16, "layers": 2, "heads": 2, "ff": 32},
}


def _batch(spec: ModelSpec, b: int, gen: torch.Generator) -> dict[str, torch.Tensor]:
    obs_shape = (b, spec.history, spec.obs_dim) if spec.history > 1 else (b, spec.obs_dim)
    act_shape = (b, spec.chunk, spec.action_dim) if spec.chunk > 1 else (b, spec.action_dim)
    return {
        "obs": torch.randn(*obs_shape, generator=gen),
        "action": torch.randn(*act_shape, generator=gen),
        "task": torch.randint(0, spec.n_tasks, (b,), generator=gen),
        "embodiment": torch.zeros(b, dtype=torch.int64),
    }


def test_nll_matches_torch_distributions() -> None:
    """The loss is -log p(chunk) / (C A) of torch's MixtureSameFamily (an independent truth)."""
    spec = ModelSpec(obs_dim=4, action_dim=3, n_tasks=1, n_embodiments=2, chunk=2, loss="gmm")
    head = GMMHead(spec, 4)
    g = torch.Generator().manual_seed(0)
    out = torch.randn(6, head.width, generator=g)
    target = torch.randn(6, 2, 3, generator=g)
    logits, mu, log_std = head.split(out)
    d = torch.distributions
    mix = d.MixtureSameFamily(
        d.Categorical(logits=logits), d.Independent(d.Normal(mu, torch.exp(log_std)), 1)
    )
    ref = -mix.log_prob(target.reshape(6, 6)).mean() / 6
    assert float(head.loss(out, target)) == pytest.approx(float(ref), rel=1e-5)
    # the action is the mean of the largest-logit mode
    best = logits.argmax(1)
    np.testing.assert_array_equal(head.action(out), mu[torch.arange(6), best].reshape(6, 2, 3))


@pytest.mark.parametrize("name", ["mlp", "transformer"])
@pytest.mark.parametrize("history,chunk,modes", [(1, 1, 1), (3, 4, 5)])
def test_shapes(name: str, history: int, chunk: int, modes: int) -> None:
    spec = ModelSpec(
        obs_dim=40,
        action_dim=7,
        n_tasks=3,
        n_embodiments=2,
        history=history,
        chunk=chunk,
        loss="gmm",
    )
    model = build(name, spec, {**SMALL[name], "modes": modes})
    batch = _batch(spec, 6, torch.Generator().manual_seed(0))
    out = model(batch)
    assert out.shape == (6, modes * (1 + 2 * chunk * 7))
    assert model.loss(batch).shape == ()
    want = (6, 7) if chunk == 1 else (6, chunk, 7)
    model.train()
    a_train = model.act(batch)
    model.eval()
    a_eval = model.act(batch)
    assert a_train.shape == want and a_eval.dtype == np.float32 and a_eval.shape == want
    # the MLP's numpy evaluation path picks the same mode and means as torch
    np.testing.assert_allclose(a_eval, a_train, rtol=1e-5, atol=1e-5)


def test_bimodal_toy_gmm_picks_a_mode_mse_averages() -> None:
    """Targets +1 and -1 (every dimension) for the same inputs: the MSE head learns ~0, the GMM
    head's NLL falls and its chosen mode's mean is near +1 or -1."""
    spec_kw = {"obs_dim": 4, "action_dim": 2, "n_tasks": 1, "n_embodiments": 2, "chunk": 2}
    g = torch.Generator().manual_seed(0)
    obs = torch.randn(64, 4, generator=g).repeat(2, 1)  # every input twice: once +1, once -1
    sign = torch.cat([torch.ones(64), -torch.ones(64)])
    batch = {
        "obs": obs,
        "action": sign[:, None, None] * torch.ones(128, 2, 2),
        "task": torch.zeros(128, dtype=torch.int64),
        "embodiment": torch.zeros(128, dtype=torch.int64),
    }
    results = {}
    for loss in ("mse", "gmm"):
        torch.manual_seed(1)
        spec = ModelSpec(**spec_kw, loss=loss)
        model = build("mlp", spec, {"hidden": [64, 64], **({"modes": 5} if loss == "gmm" else {})})
        opt = torch.optim.Adam(model.parameters(), lr=3e-3)
        first = float(model.loss(batch).detach())
        for _ in range(400):
            opt.zero_grad()
            model.loss(batch).backward()
            opt.step()
        model.eval()
        results[loss] = (first, float(model.loss(batch).detach()), model.act(batch))
    _, _, a_mse = results["mse"]
    assert np.abs(a_mse).max() < 0.3  # the MSE head averages the two modes
    first, last, a_gmm = results["gmm"]
    assert last < first - 1.0
    # a bimodal target with ~zero-width modes: NLL far below the best single Gaussian's (std 1)
    assert last < 0.5 * math.log(2 * math.pi) + 0.5 - 1.0
    assert np.abs(np.abs(a_gmm) - 1.0).max() < 0.1  # every chosen mode sits at +1 or -1


def _train_small(corpus: dict[str, str], name: str, modes: int = 3) -> Trainer:
    cfg = {
        "model": name,
        "model_params": {**SMALL[name], "modes": modes},
        "loss": "gmm",
        "history": 3,
        "chunk": 4,
        "execution": "temporal_ensemble",
        "seed": 7,
    }
    tr = Trainer(cfg, [corpus["clean"]])
    for _ in range(20):
        tr.step(tr.sample_indices([64]))
    return tr


def _rollout(act: object, obs_dim: int) -> np.ndarray:
    return np.stack([act(np.full(obs_dim, 0.05 * i)) for i in range(12)])  # type: ignore[operator]


@pytest.mark.parametrize("name", ["mlp", "transformer"])
def test_save_load_round_trip_and_deterministic(
    corpus: dict[str, str], tmp_path: Path, name: str
) -> None:
    tr = _train_small(corpus, name)
    task = tr.tasks[0]
    tr.reset_policy(task=task, embodiment="Panda")
    want = _rollout(tr.act, tr.spec.obs_dim)
    tr.reset_policy(task=task, embodiment="Panda")
    np.testing.assert_array_equal(_rollout(tr.act, tr.spec.obs_dim), want)  # deterministic
    tr.export_policy(tmp_path / "policy.pt")
    pol = load_policy(tmp_path / "policy.pt", task=task, embodiment="Panda")
    got = _rollout(pol.act, tr.spec.obs_dim)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6)
    pol.reset(task=task, embodiment="Panda")
    np.testing.assert_array_equal(_rollout(pol.act, tr.spec.obs_dim), got)
    # a second trainer with the same config and seed trains the same weights
    again = _train_small(corpus, name)
    for (k, v), w in zip(
        tr.model.state_dict().items(), again.model.state_dict().values(), strict=True
    ):
        assert torch.equal(v, w), k


@pytest.mark.parametrize(
    "config,culprit",
    [
        ({"loss": "gmm", "model_params": {"modes": 0}}, "modes = 0"),
        ({"loss": "gmm", "model_params": {"modes": 2.5}}, "modes = 2.5"),
        ({"loss": "gmm", "model_params": {"modes": True}}, "modes = True"),
        ({"loss": "gmm", "model_params": {"modes": 65}}, "modes = 65"),
        ({"model_params": {"modes": 3}}, 'only with loss = "gmm"'),
        (
            {"loss": "gaussian_nll", "model": "transformer", "model_params": {"modes": 3}},
            'only with loss = "gmm"',
        ),
        ({"loss": "gmn"}, "loss = 'gmn'"),
    ],
)
def test_config_refuses_bad_values_in_one_line(config: dict, culprit: str) -> None:
    with pytest.raises(PolicyError) as e:
        check_config(config)
    msg = str(e.value)
    assert culprit in msg and "\n" not in msg


def test_config_accepts_gmm() -> None:
    assert check_config({"loss": "gmm"})
    assert check_config({"loss": "gmm", "model_params": {"hidden": [512] * 3, "modes": 5}})
