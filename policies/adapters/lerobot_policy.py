"""A LeRobot policy folder under ``bench eval``::

    bench eval --policy policies.adapters.lerobot_policy:make --checkpoint FOLDER [--preset ...]

FOLDER is what LeRobot saves for a pretrained policy (``policy.save_pretrained(FOLDER)``, the
``pretrained_model/`` folder of ``lerobot-train``): ``config.json`` (its ``type``,
``input_features``, ``output_features``), ``model.safetensors``, and the processor pipelines
``policy_preprocessor.json`` / ``policy_postprocessor.json`` with their state files (the
normalisation statistics) when it has them. Nothing is downloaded: the folder is read as it is.

LeRobot 0.6.1 needs Python >= 3.12, numpy >= 2, torch < 2.12 and pyarrow >= 21; the project's
venv is Python 3.11 locked at numpy 1.26.4, torch 2.15.0 and pyarrow 19.0.1 (``pyproject.toml``),
and has no safetensors. So the
policy runs in the LeRobot venv (``scripts/lerobot-venv``; ``$PYRAMIDBENCH_LEROBOT_PYTHON``
names another interpreter) as a child process, ``lerobot_server.py``, one per bench worker,
started with ``HF_HUB_OFFLINE=1``; this adapter sends it each observation as one JSON line and
reads the action back (float64 JSON numbers, exact).

What the policy sees (the datasets' conventions, so a policy trained with LeRobot on a
``bench data export`` folder reads the same quantities at evaluation)::

    observation.state             obs["state"]   float32[40] (the datasets' observation.state)
    observation.environment_state obs["object"]  float32[32] (its object features, state[8:40])
    task                          the trial's task string (the datasets' meta/tasks.parquet)

A folder whose ``config.json`` asks for any other input (a camera image) or another shape is
refused when loaded, in one line naming the feature. The action is the policy's ``action``
output after its postprocessor: float[7] on robosuite tasks (the datasets' action), float[4] on
MetaWorld. ``reset`` resets the policy and its processors and seeds torch with the trial seed.
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
from pathlib import Path
from typing import IO, Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SERVER = Path(__file__).with_name("lerobot_server.py")
PYTHON_ENV = "PYRAMIDBENCH_LEROBOT_PYTHON"
# LeRobot input feature -> (observation key, size)
PROVIDED = {"observation.state": ("state", 40), "observation.environment_state": ("object", 32)}
CONFIG = "config.json"
WEIGHTS = "model.safetensors"


class LeRobotFolderError(ValueError):
    """A folder that is no usable LeRobot policy; the message is one line naming the culprit."""


def lerobot_python() -> Path:
    """The LeRobot venv's interpreter: ``$PYRAMIDBENCH_LEROBOT_PYTHON``, else
    ``<project>/.venv-lerobot/bin/python``."""
    p = Path(os.environ.get(PYTHON_ENV) or ROOT / ".venv-lerobot" / "bin" / "python")
    if not p.is_file():
        raise LeRobotFolderError(
            f"no LeRobot interpreter at {p}: make the LeRobot venv with scripts/lerobot-venv "
            f"(or set {PYTHON_ENV}); lerobot needs Python >= 3.12 and numpy >= 2, so it cannot "
            "run in the project's venv")
    return p


def check_folder(folder: Path | str) -> dict[str, Any]:
    """Reads FOLDER's ``config.json`` and checks it is a policy this adapter can feed; returns
    {type, inputs: {feature: obs key}, action_dim}."""
    folder = Path(folder)
    if not folder.is_dir():
        raise LeRobotFolderError(f"{folder}: not a folder (a LeRobot policy folder is one)")
    for name in (CONFIG, WEIGHTS):
        if not (folder / name).is_file():
            raise LeRobotFolderError(f"{folder}: no {name} (LeRobot saves config.json and "
                                     "model.safetensors with save_pretrained)")
    try:
        cfg = json.loads((folder / CONFIG).read_text())
    except json.JSONDecodeError as e:
        raise LeRobotFolderError(f"{folder / CONFIG}: invalid JSON ({e})") from None
    if not isinstance(cfg, dict) or not isinstance(cfg.get("type"), str):
        raise LeRobotFolderError(f"{folder / CONFIG}: no policy 'type'")
    inputs: dict[str, str] = {}
    for key, ft in (cfg.get("input_features") or {}).items():
        shape = list((ft or {}).get("shape") or [])
        if key not in PROVIDED:
            known = ", ".join(f"{k} [{n}]" for k, (_, n) in PROVIDED.items())
            raise LeRobotFolderError(
                f"{folder / CONFIG}: input feature '{key}' {shape} is not one PyramidBench "
                f"provides (state-based tasks: {known})")
        obs_key, size = PROVIDED[key]
        if shape != [size]:
            raise LeRobotFolderError(
                f"{folder / CONFIG}: input feature '{key}' has shape {shape}, PyramidBench's "
                f"is [{size}]")
        inputs[key] = obs_key
    if not inputs:
        raise LeRobotFolderError(f"{folder / CONFIG}: no input_features")
    action = (cfg.get("output_features") or {}).get("action")
    shape = list((action or {}).get("shape") or [])
    if len(shape) != 1:
        raise LeRobotFolderError(f"{folder / CONFIG}: output feature 'action' must be 1-D, "
                                 f"got {shape or 'none'}")
    return {"type": cfg["type"], "inputs": inputs, "action_dim": int(shape[0])}


class LeRobotPolicy:
    """The ``bench eval`` policy protocol (``policies/outside.py``) over a LeRobot server."""

    def __init__(self, folder: Path | str, python: Path | None = None) -> None:
        self.folder = Path(folder).resolve()
        self.config = check_folder(self.folder)
        py = python or lerobot_python()
        env = {k: v for k, v in os.environ.items()
               if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
        env.update(HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1", TOKENIZERS_PARALLELISM="false")
        self._log: IO[bytes] = tempfile.TemporaryFile()
        self.proc = subprocess.Popen(
            [str(py), str(SERVER), str(self.folder)], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=self._log, env=env, text=True, bufsize=1)
        hello = self._reply("loading")
        self.info: dict[str, Any] = hello["info"]
        self.task = ""

    def _reply(self, what: str) -> dict[str, Any]:
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()
        if not line:
            code = self.proc.wait(timeout=30)
            raise RuntimeError(f"LeRobot policy server for {self.folder} exited ({code}) while "
                               f"{what}: {self._log_tail()}")
        msg = json.loads(line)
        if not msg.get("ok"):
            raise RuntimeError(f"LeRobot policy {self.folder} ({what}): {msg.get('error')}")
        return msg

    def _log_tail(self) -> str:
        self._log.seek(0)
        lines = self._log.read().decode(errors="replace").strip().splitlines()
        return lines[-1] if lines else "no output"

    def _ask(self, req: dict[str, Any], what: str) -> dict[str, Any]:
        assert self.proc.stdin is not None
        try:
            self.proc.stdin.write(json.dumps(req) + "\n")
            self.proc.stdin.flush()
        except BrokenPipeError:
            pass  # the reply read below names the exit
        return self._reply(what)

    def reset(self, seed: int, robot: str | None = None, task_text: str | None = None) -> None:
        self.task = task_text or ""
        self._ask({"op": "reset", "seed": int(seed), "robot": robot}, "resetting")

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        feed = {k: np.asarray(obs[o], dtype=np.float64).reshape(-1).tolist()
                for k, o in self.config["inputs"].items()}
        msg = self._ask({"op": "act", "obs": feed, "task": self.task}, "acting")
        return np.asarray(msg["action"], dtype=np.float64)

    def close(self) -> None:
        if self.proc.poll() is None:
            if self.proc.stdin is not None:
                self.proc.stdin.close()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001, S110 - interpreter shutdown
            pass


def make(checkpoint: str | None = None) -> LeRobotPolicy:
    """``bench eval --policy policies.adapters.lerobot_policy:make --checkpoint FOLDER``."""
    if checkpoint is None:
        raise LeRobotFolderError("policies.adapters.lerobot_policy needs --checkpoint FOLDER "
                                 "(a LeRobot policy folder: config.json + model.safetensors)")
    return LeRobotPolicy(checkpoint)
