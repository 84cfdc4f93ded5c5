"""The tasks' scripted experts as an outside policy: ``bench eval --policy
policies.examples.scripted_expert:make``.

An outside policy sees only observations, while a scripted expert reads privileged simulator
state. So this policy keeps its own copy of the task env (a "shadow"), resets it with the trial
seed and steps it with the actions it returns: the simulators are deterministic, so the shadow
follows the evaluated env exactly, and ``act`` checks that at every step (the observed ``state``
must equal the shadow's, bitwise; otherwise it raises and the trial fails with that reason).
It then scores what ``bench envs check`` scores on the same seeds.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from envs import registry


class ScriptedExpert:
    def __init__(self, params: dict[str, Any] | None = None,
                 options: dict[str, Any] | None = None) -> None:
        self.params = params
        self.options = dict(options or {})
        self.envs: dict[tuple[str, str, str, str | None], Any] = {}
        self.env: Any = None
        self.expert: Any = None
        self.obs: dict[str, np.ndarray] = {}

    def reset(self, seed: int, suite: str, task: str, robot: str,
              controller: str | None = None) -> None:
        key = (suite, task, robot, controller)
        if key not in self.envs:
            opts = dict(self.options)
            if controller is not None:
                opts["controller"] = controller
            self.envs[key] = registry.make(suite, task, robot, **opts)
        self.env = self.envs[key]
        self.obs = self.env.reset(seed)
        self.expert = self.env.expert(self.params)
        self.expert.reset(self.obs, seed)
        self.t = 0

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        if not np.array_equal(obs["state"], self.obs["state"]):
            raise RuntimeError(f"shadow env diverged from the evaluated env at step {self.t}")
        a = np.asarray(self.expert.act(self.obs), dtype=np.float64)
        self.obs, _, _, _ = self.env.step(a)
        self.t += 1
        return a


def make(checkpoint: str | None = None) -> ScriptedExpert:
    """The clean expert; ``--checkpoint FILE.json`` gives expert parameters (envs/experts.py)."""
    if checkpoint is None:
        return ScriptedExpert()
    import json
    from pathlib import Path

    return ScriptedExpert(params=json.loads(Path(checkpoint).read_text()))
