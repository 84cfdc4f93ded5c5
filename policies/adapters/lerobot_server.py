"""A LeRobot policy folder served over pipes; the LeRobot venv's side of
``policies.adapters.lerobot_policy`` (run as a script by that module, never imported by the
project: it needs lerobot, which the project's venv cannot hold).

``python lerobot_server.py FOLDER``: loads FOLDER as LeRobot itself loads a pretrained policy
(``PreTrainedConfig.from_pretrained``, the policy class of its ``type`` with
``from_pretrained(FOLDER)``, and its saved pre/post-processor pipelines when the folder has
them), on the CPU with one torch thread, then answers one JSON line per request line:

* first, unasked: ``{"ok": true, "info": {...}}`` or ``{"ok": false, "error": "..."}``;
* ``{"op": "reset", "seed": S, "robot": R}`` -> ``{"ok": true}`` (policy and processors reset,
  torch seeded with S so a sampling policy repeats itself);
* ``{"op": "act", "obs": {key: [floats]}, "task": T}`` -> ``{"ok": true, "action": [...]}``,
  computed as LeRobot's own inference loop does (``prepare_observation_for_inference``, the
  preprocessor, ``select_action``, the postprocessor).

The protocol has this process's original stdout to itself: everything else printed (LeRobot
prints while loading) goes to stderr. EOF on stdin ends it.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any, TextIO


def _protocol_stream() -> TextIO:
    out = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    return out


class Served:
    def __init__(self, folder: Path) -> None:
        import torch
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.policies.factory import get_policy_class, make_pre_post_processors

        torch.set_num_threads(1)
        self.torch = torch
        cfg = PreTrainedConfig.from_pretrained(str(folder))
        cfg.device = "cpu"
        self.cfg = cfg
        self.policy = get_policy_class(cfg.type).from_pretrained(str(folder), config=cfg)
        self.policy.eval()
        self.processors = (folder / "policy_preprocessor.json").is_file()
        if self.processors:
            self.pre, self.post = make_pre_post_processors(
                cfg, pretrained_path=str(folder),
                preprocessor_overrides={"device_processor": {"device": "cpu"}})
        self.robot = ""

    def info(self) -> dict[str, Any]:
        import lerobot

        def feats(d: dict[str, Any]) -> dict[str, list[int]]:
            return {k: list(v.shape) for k, v in d.items()}

        return {"type": self.cfg.type, "input_features": feats(self.cfg.input_features),
                "output_features": feats(self.cfg.output_features),
                "processors": self.processors, "lerobot": lerobot.__version__}

    def reset(self, seed: int, robot: str | None) -> None:
        self.torch.manual_seed(int(seed))
        self.robot = robot or ""
        self.policy.reset()
        if self.processors:
            self.pre.reset()
            self.post.reset()

    def act(self, obs: dict[str, list[float]], task: str) -> list[float]:
        import numpy as np
        from lerobot.policies.utils import prepare_observation_for_inference

        torch = self.torch
        arrays = {k: np.asarray(v, dtype=np.float32) for k, v in obs.items()}
        with torch.inference_mode():
            batch = prepare_observation_for_inference(arrays, torch.device("cpu"), task,
                                                      self.robot)
            if self.processors:
                batch = self.pre(batch)
            action = self.policy.select_action(batch)
            if self.processors:
                action = self.post(action)
        return [float(x) for x in action.squeeze(0).reshape(-1).tolist()]


def main() -> None:
    proto = _protocol_stream()

    def say(obj: dict[str, Any]) -> None:
        proto.write(json.dumps(obj) + "\n")
        proto.flush()

    try:
        served = Served(Path(sys.argv[1]))
        say({"ok": True, "info": served.info()})
    except Exception as e:  # noqa: BLE001 - reported to the adapter as one line
        say({"ok": False, "error": f"{type(e).__name__}: {e}".replace("\n", " ")})
        return
    for line in sys.stdin:
        try:
            req = json.loads(line)
            if req["op"] == "reset":
                served.reset(req["seed"], req.get("robot"))
                say({"ok": True})
            elif req["op"] == "act":
                say({"ok": True, "action": served.act(req["obs"], req.get("task") or "")})
            else:
                say({"ok": False, "error": f"unknown op {req['op']!r}"})
        except Exception as e:  # noqa: BLE001 - reported to the adapter as one line
            say({"ok": False, "error": f"{type(e).__name__}: {e}".replace("\n", " ")})


if __name__ == "__main__":
    main()
