from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from policies import registry
from policies.errors import PolicyError
from policies.export import load_policy
from policies.tests.plugin_example import LinearPolicy
from policies.trainer import Trainer


def _train(tr: Trainer, steps: int) -> list[float]:
    rng = np.random.default_rng(0)
    return [tr.step([rng.integers(0, n, 64) for n in tr.data.sizes]) for _ in range(steps)]


@pytest.mark.parametrize("name", ["example-linear", "policies.tests.plugin_example:LinearPolicy"])
def test_plugin_trains_and_exports(corpus: dict[str, str], name: str, tmp_path: Path) -> None:
    tr = Trainer({"model": name, "model_params": {"scale": 1.0}, "total_steps": 150, "lr": 0.01},
                 [corpus["clean"]])
    assert isinstance(tr.model, LinearPolicy)
    losses = _train(tr, 150)
    assert np.mean(losses[-10:]) < 0.7 * np.mean(losses[:10])
    tr.export_policy(tmp_path / "p.pt")
    pol = load_policy(tmp_path / "p.pt", task="lift", embodiment="Panda")
    assert isinstance(pol.model, LinearPolicy)
    s = np.linspace(-1, 1, 40)
    np.testing.assert_allclose(pol.act({"state": s}), tr.act({"state": s}, "lift", "Panda"),
                               atol=1e-6)


def test_registry_errors() -> None:
    assert {"mlp", "transformer", "example-linear"} <= set(registry.names())
    with pytest.raises(PolicyError, match="already registered"):
        @registry.register("mlp")
        class Other(torch.nn.Module):
            pass
    with pytest.raises(PolicyError, match="cannot import"):
        registry.resolve("no_such_module_xyz:Thing")
    with pytest.raises(PolicyError, match="no class"):
        registry.resolve("policies.tests.plugin_example:Missing")


def test_incomplete_plugin_is_refused(corpus: dict[str, str]) -> None:
    @registry.register("test-incomplete")
    class NoAct(torch.nn.Module):
        def __init__(self, spec: object) -> None:
            super().__init__()
            self.w = torch.nn.Parameter(torch.zeros(1))

        def loss(self, batch: dict) -> torch.Tensor:
            return self.w.sum()

    with pytest.raises(PolicyError, match="no act"):
        Trainer({"model": "test-incomplete"}, [corpus["clean"]])
    with pytest.raises(PolicyError, match="bad model_params"):
        Trainer({"model": "mlp", "model_params": {"width": 3}}, [corpus["clean"]])
