from __future__ import annotations

import numpy as np
import pytest
import torch

from policies.models.base import ModelSpec, bc_loss, mean_action
from policies.registry import build


def test_gaussian_nll_matches_torch() -> None:
    spec = ModelSpec(obs_dim=4, action_dim=3, n_tasks=1, n_embodiments=2, chunk=2,
                     loss="gaussian_nll")
    g = torch.Generator().manual_seed(0)
    out = torch.randn(5, spec.out_dim, generator=g)
    target = torch.randn(5, 2, 3, generator=g)
    mu, log_std = out[:, :6], out[:, 6:]
    ref = torch.nn.GaussianNLLLoss(full=True)(mu, target.reshape(5, 6), torch.exp(2 * log_std))
    assert float(bc_loss(out, target, spec)) == pytest.approx(float(ref), rel=1e-6)
    mse = ModelSpec(obs_dim=4, action_dim=3, n_tasks=1, n_embodiments=2, chunk=2)
    assert float(bc_loss(out[:, :6], target, mse)) == pytest.approx(
        float(torch.nn.functional.mse_loss(out[:, :6], target.reshape(5, 6))), rel=1e-6)


@pytest.mark.parametrize("name", ["mlp", "transformer"])
@pytest.mark.parametrize("history,chunk,loss", [(1, 1, "mse"), (3, 4, "gaussian_nll")])
def test_shapes(name: str, history: int, chunk: int, loss: str) -> None:
    spec = ModelSpec(obs_dim=40, action_dim=7, n_tasks=3, n_embodiments=2, history=history,
                     chunk=chunk, loss=loss)
    params = {"d_model": 16, "layers": 4, "heads": 2, "ff": 32} if name == "transformer" else {}
    model = build(name, spec, params)
    obs = torch.zeros(6, 40) if history == 1 else torch.zeros(6, history, 40)
    act = torch.zeros(6, 7) if chunk == 1 else torch.zeros(6, chunk, 7)
    batch = {"obs": obs, "action": act, "task": torch.tensor([0, 1, 2, 0, 1, 2]),
             "embodiment": torch.zeros(6, dtype=torch.int64)}
    assert model.loss(batch).shape == ()
    a = model.act(batch)
    assert isinstance(a, np.ndarray) and a.shape == ((6, 7) if chunk == 1 else (6, chunk, 7))
    if name == "transformer":
        assert len(model.encoder.layers) == 4


@pytest.mark.parametrize(
    "history,chunk,loss", [(1, 1, "mse"), (8, 8, "mse"), (3, 4, "gaussian_nll")]
)
def test_mlp_evaluation_forward_equals_torch_and_follows_weight_changes(
    history: int, chunk: int, loss: str
) -> None:
    spec = ModelSpec(obs_dim=40, action_dim=7, n_tasks=3, n_embodiments=2, history=history,
                     chunk=chunk, loss=loss)
    torch.manual_seed(0)
    model = build("mlp", spec, {"hidden": [64, 64, 64]})
    g = torch.Generator().manual_seed(1)
    shape = (5, history, 40) if history > 1 else (5, 40)
    obs = torch.randn(*shape, generator=g)
    batch = {"obs": obs, "task": torch.tensor([0, 1, 2, 1, 0]),
             "embodiment": torch.zeros(5, dtype=torch.int64)}
    def reference() -> np.ndarray:
        with torch.no_grad():
            return mean_action(model(batch), spec)

    model.eval()
    got = model.act(batch)
    assert got.dtype == np.float32 and got.shape == reference().shape
    np.testing.assert_allclose(got, reference(), rtol=1e-5, atol=1e-5)
    # An optimiser step (in training mode) and a loaded state dict both reach the eval path.
    model.train()
    opt = torch.optim.SGD(model.parameters(), lr=0.5)
    target = torch.randn(5, *((chunk, 7) if chunk > 1 else (7,)), generator=g)
    model.loss({**batch, "action": target}).backward()
    opt.step()
    model.eval()
    np.testing.assert_allclose(model.act(batch), reference(), rtol=1e-5, atol=1e-5)
    other = build("mlp", spec, {"hidden": [64, 64, 64]})
    model.load_state_dict(other.state_dict())
    np.testing.assert_allclose(model.act(batch), reference(), rtol=1e-5, atol=1e-5)
    assert not np.allclose(model.act(batch), got, atol=1e-3)
