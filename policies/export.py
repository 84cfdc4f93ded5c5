"""Self-contained policy files for evaluation workers.

``save_policy(path, trainer)`` writes one torch file (tensors, lists, strings only: it loads with
``weights_only=True``) holding the model name and parameters, the model's state dict, the
normaliser and the task vocabulary. ``load_policy(path)`` gives a ``Policy``:

* ``reset(task=None, embodiment=None)`` at each episode start: clears the observation history and
  sets the task (a string of the vocabulary; needed when the vocabulary has several) and the
  embodiment (selects the normaliser row; an unknown robot uses the pooled statistics).
* ``act(obs) -> np.ndarray`` float64 [A] in [-1, 1], ``obs`` = ``{"state": float[S], ...}`` (the
  envs observation dict) or the state array. With action chunking, ``execution`` (saved with the
  training config) says what runs: ``"first"``, the first action of the chunk predicted now
  (receding horizon), or ``"temporal_ensemble"``, the weighted mean of the predictions that every
  chunk still overlapping this step made for it, weight ``exp(-decay * i)`` with ``i = 0`` the
  oldest (ACT's temporal ensembling).

``make(checkpoint=PATH)`` is the same policy as an outside policy (``policies/outside.py``), so a
``policy.pt`` that ``bench train`` or ``bench run`` wrote can be evaluated by ``bench eval
--policy policies.export:make --checkpoint PATH`` on any preset's trials or evaluation seed.
"""

from __future__ import annotations

import os
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import torch

from policies import registry
from policies.config import EXECUTIONS
from policies.errors import PolicyError
from policies.files import atomic_torch_save
from policies.models.base import ModelSpec
from policies.normalize import Normalizer

POLICY_FORMAT = "pyramidbench-policy-v1"


class Policy:
    def __init__(
        self,
        model: Any,
        spec: ModelSpec,
        normalizer: Normalizer,
        tasks: list[str],
        task: str | None = None,
        embodiment: str | None = None,
        execution: str = "first",
        ensemble_decay: float = 0.01,
    ) -> None:
        if execution not in EXECUTIONS:
            raise PolicyError(f"execution {execution!r}: expected one of {', '.join(EXECUTIONS)}")
        self.model = model
        self.execution = execution
        self.ensemble_decay = float(ensemble_decay)
        self._chunks: deque[np.ndarray] = deque(maxlen=spec.chunk)  # newest last
        self.spec = spec
        self.normalizer = normalizer
        self.tasks = list(tasks)
        self._task: int | None = 0 if len(self.tasks) == 1 else None
        self._row = normalizer.row("")  # pooled until an embodiment is set
        self._history: deque[np.ndarray] = deque(maxlen=spec.history)
        self._task_t: torch.Tensor | None = None  # the task index as a batch tensor
        self.set_context(task, embodiment)

    def set_context(self, task: str | None = None, embodiment: str | None = None) -> None:
        if task is not None:
            if task not in self.tasks:
                raise PolicyError(f"task {task!r}: not in the policy's task vocabulary")
            self._task = self.tasks.index(task)
        if embodiment is not None:
            self._row = self.normalizer.row(embodiment)
        self._task_t = None if self._task is None else torch.tensor([self._task])

    def reset(self, task: str | None = None, embodiment: str | None = None) -> None:
        self._history.clear()
        self._chunks.clear()
        self.set_context(task, embodiment)

    def act(self, obs: dict[str, np.ndarray] | np.ndarray) -> np.ndarray:
        if self._task is None:
            raise PolicyError("Policy.act: several tasks known, call reset(task=...) first")
        state = obs["state"] if isinstance(obs, dict) else obs
        state = np.asarray(state, np.float64).reshape(1, -1)
        if state.shape[1] != self.spec.obs_dim:
            raise PolicyError(f"Policy.act: state has {state.shape[1]} dims, "
                              f"expected {self.spec.obs_dim}")
        rows = np.array([self._row])
        x = self.normalizer.normalize_obs(state, rows)[0]
        if not self._history:
            self._history.extend([x] * self.spec.history)
        else:
            self._history.append(x)
        hist = np.stack(self._history) if self.spec.history > 1 else x
        batch = {
            "obs": torch.from_numpy(np.ascontiguousarray(hist, np.float32))[None],
            "task": self._task_t,
            "embodiment": torch.from_numpy(rows),
        }
        # Switch to eval mode only when needed: Module.eval() walks every submodule, which cost
        # ~0.17 ms of a ~0.75 ms policy step when done on every call (cProfile, pick_place).
        was = getattr(self.model, "training", False)
        if was:
            self.model.eval()
        try:
            with torch.no_grad():
                a = np.asarray(self.model.act(batch), np.float32)
        finally:
            if was and hasattr(self.model, "train"):
                self.model.train()
        a = self.normalizer.denormalize_action(a, rows)[0]
        if a.ndim == 2:
            a = self._execute(a.astype(np.float64))
        return np.clip(a.astype(np.float64), -1.0, 1.0)

    def _execute(self, chunk: np.ndarray) -> np.ndarray:
        """The action to run now from the chunk [C, A] just predicted (see the module doc)."""
        if self.execution == "first":
            return chunk[0]
        # The deque holds the last C chunks; the one predicted j steps ago covers now at row j.
        self._chunks.append(chunk)
        n = len(self._chunks)
        preds = np.stack([c[n - 1 - i] for i, c in enumerate(self._chunks)])  # oldest first
        w = np.exp(-self.ensemble_decay * np.arange(n))
        return (w[:, None] * preds).sum(axis=0) / w.sum()


def _class_path(model: Any) -> str:
    cls = type(model)
    return f"{cls.__module__}:{cls.__qualname__}"


def save_policy(path: str | os.PathLike[str], trainer: Any) -> None:
    """Write ``trainer``'s current policy as a self-contained file (atomic)."""
    atomic_torch_save(
        {
            "format": POLICY_FORMAT,
            "model": trainer.cfg.model,
            "class_path": _class_path(trainer.model),
            "model_params": trainer.cfg.model_params,
            "spec": trainer.spec.to_dict(),
            "state_dict": trainer.model.state_dict(),
            "normalizer": trainer.normalizer.to_dict(),
            "tasks": list(trainer.tasks),
            "step": trainer.step_count,
            "execution": trainer.cfg.execution,
            "ensemble_decay": trainer.cfg.ensemble_decay,
        },
        path,
    )


def load_policy(
    path: str | os.PathLike[str], task: str | None = None, embodiment: str | None = None
) -> Policy:
    # One torch thread per process, as in training: an evaluation worker that never imported the
    # trainer would otherwise run torch on every core (measured by `bench perf eval`: ~2.5x slower
    # episodes on the loaded 2-core machine, and no gain from a second worker).
    torch.set_num_threads(1)
    path = Path(path)
    try:
        d = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise PolicyError(f"{path}: policy file not found") from None
    except Exception as e:  # noqa: BLE001 - any unpickling failure is a bad file
        raise PolicyError(f"{path}: not a readable policy file ({e})") from None
    if not isinstance(d, dict) or d.get("format") != POLICY_FORMAT:
        raise PolicyError(f"{path}: not a {POLICY_FORMAT} file")
    spec = ModelSpec(**d["spec"])
    try:
        name = d["model"]
        registry.resolve(name)
    except PolicyError:
        name = d["class_path"]  # a plug-in registered in a module this process has not imported
    model = registry.build(name, spec, dict(d["model_params"]))
    model.load_state_dict(d["state_dict"])
    if hasattr(model, "eval"):
        model.eval()
    # Files written before execution modes existed ran the first action of each chunk.
    return Policy(model, spec, Normalizer.from_dict(d["normalizer"]), d["tasks"], task, embodiment,
                  execution=str(d.get("execution", "first")),
                  ensemble_decay=float(d.get("ensemble_decay", 0.01)))


class _BenchPolicy:
    """A ``Policy`` behind the outside-policy protocol: ``reset`` takes the trial's task string
    (the policy's vocabulary is the datasets' task strings) and robot (it selects the normaliser
    row), as a ``bench run`` trial sets them."""

    def __init__(self, policy: Policy) -> None:
        self.policy = policy

    def reset(self, task_text: str, robot: str) -> None:
        self.policy.reset(task=task_text, embodiment=robot)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return self.policy.act(obs)


def make(checkpoint: str | None = None) -> _BenchPolicy:
    """``bench eval --policy policies.export:make --checkpoint POLICY.pt``."""
    if checkpoint is None:
        raise PolicyError("policies.export:make needs --checkpoint (a policy.pt)")
    return _BenchPolicy(load_policy(checkpoint))
