"""policies.outside: specs resolve (module or file), reset gets the context it names, actions
come back as flat float64 arrays, bad specs are one-line errors."""

from pathlib import Path

import numpy as np
import pytest

from policies import outside

POLICY = '''
import numpy as np
class Named:
    def __init__(self, checkpoint=None):
        self.checkpoint, self.seen = checkpoint, []
    def reset(self, seed, task):
        self.seen.append((seed, task))
    def act(self, obs):
        return [float(obs["state"][0]), 0, 0, 0, 0, 0, 1]          # a list is fine
class Everything:
    def reset(self, **kw):
        self.kw = kw
    def act(self, obs):
        return np.zeros((1, 7), dtype=np.float32)                  # any shape that flattens
class Bare:
    def reset(self):
        self.n = getattr(self, "n", 0) + 1
    def act(self, obs):
        return np.ones(7)
class NoAct:
    def reset(self):
        pass
'''


@pytest.fixture()
def spec_file(tmp_path: Path) -> Path:
    p = tmp_path / "my_policy.py"
    p.write_text(POLICY)
    return p


def test_context_and_actions(spec_file: Path) -> None:
    obs = {"state": np.arange(40, dtype=np.float64)}
    a = outside.OutsideAdapter(f"{spec_file}:Named", checkpoint="/ck.pt")
    assert a.policy.checkpoint == "/ck.pt"
    ep = a.episode("robosuite", "stack", "Panda", "stack the cubes")
    ep.reset(obs, 7)
    assert a.policy.seen == [(7, "stack")]
    act = ep.act(obs)
    assert act.dtype == np.float64 and act.shape == (7,) and act[0] == 0.0 and act[6] == 1.0
    b = outside.OutsideAdapter(f"{spec_file}:Everything")
    ep = b.episode("metaworld", "drawer-open-v3", "Sawyer", None)
    ep.reset(obs, 3)
    assert b.policy.kw == {"seed": 3, "suite": "metaworld", "task": "drawer-open-v3",
                           "robot": "Sawyer", "task_text": "drawer-open-v3",
                           "controller": None}
    assert ep.act(obs).shape == (7,) and ep.act(obs).dtype == np.float64
    c = outside.OutsideAdapter(f"{spec_file}:Bare")
    c.episode("robosuite", "stack", "Panda", None).reset(obs, 1)
    assert c.policy.n == 1


def test_module_spec_and_bad_specs(spec_file: Path) -> None:
    f = outside.resolve_factory("my_policy:Bare", search_path=[str(spec_file.parent)])
    assert f.__name__ == "Bare"
    assert outside.check_spec("policies.examples.scripted_expert:make") == "make"
    for spec, culprit in [("nocolon", "module:factory"), ("no_such_mod_q:make", "no_such_mod_q"),
                          (f"{spec_file}:Missing", "Missing"), ("/no/file.py:f", "no file")]:
        with pytest.raises(outside.OutsidePolicyError, match=culprit):
            outside.resolve_factory(spec)
    with pytest.raises(outside.OutsidePolicyError, match="act"):
        outside.OutsideAdapter(f"{spec_file}:NoAct")
