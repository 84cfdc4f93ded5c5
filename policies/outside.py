"""Outside policies for ``bench eval --policy SPEC [--checkpoint PATH]``.

SPEC is ``module:factory`` (imported from the current directory, ``PYTHONPATH`` or the project)
or ``path/to/file.py:factory``. ``factory()`` (``factory(checkpoint=PATH)`` with
``--checkpoint``) is called once per worker process and returns the policy, an object with:

``reset(...)``
    before every trial. It may take any of these keyword arguments, and gets those it names
    (or all with ``**kwargs``): ``seed`` (the trial seed: seed your own sampling with it so a
    rerun gives the same numbers), ``suite``, ``task`` (``stack``, ``drawer-open-v3``, ...),
    ``robot`` (``Panda``, ``UR5e``, ...), ``task_text`` (the task's language string, as in the
    datasets' ``meta/tasks.parquet``), ``controller`` (the robosuite control path, ``native`` or
    ``robosuite``; None for MetaWorld).
``act(obs) -> action``
    every control step. ``obs`` is the task env's observation dict (``envs/api.py``): 1-D
    float64 numpy arrays ``state`` (40 = eef_pos 3 | eef_quat 4 xyzw | gripper 1, 0 closed..1
    open | object 32, task features zero padded), ``eef_pos``, ``eef_quat``, ``gripper``,
    ``object``, ``proprio`` (arm joint positions and velocities, robosuite) and ``mw_obs``
    (MetaWorld's 39-D vector). The action is anything ``numpy.asarray`` turns into a flat float
    vector of the env's action size: robosuite 7 = end-effector delta position (3), delta
    rotation (3, axis-angle), gripper (1: -1 open .. +1 close), OSC_POSE, the same meaning on
    every robot; MetaWorld 4 = delta position (3), gripper (1). Values are clipped to [-1, 1] by
    the env; a wrong size or a non-finite value ends the trial as failed with the reason in
    ``trials.jsonl``.

The trial ends at success, at a simulator error or at the step limit, exactly as a ``bench run``
trial does (the same Rust loop runs it).
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import sys
from pathlib import Path
from typing import Any

import numpy as np

CONTEXT_KEYS = ("seed", "suite", "task", "robot", "task_text", "controller")


class OutsidePolicyError(ValueError):
    """A policy spec that does not resolve, or a policy without reset/act."""


def resolve_factory(spec: str, search_path: list[str] | None = None) -> Any:
    """The factory callable of ``module:factory`` or ``file.py:factory``."""
    mod_name, sep, attr = spec.rpartition(":")
    if not sep or not mod_name or not attr:
        raise OutsidePolicyError(f"policy {spec!r}: expected module:factory or file.py:factory")
    for p in search_path or []:
        if p not in sys.path:
            sys.path.insert(1, p)
    if mod_name.endswith(".py"):
        path = Path(mod_name)
        if not path.is_file():
            raise OutsidePolicyError(f"policy {spec!r}: no file {path}")
        name = f"_outside_{path.stem}"
        loader = importlib.util.spec_from_file_location(name, path)
        if loader is None or loader.loader is None:
            raise OutsidePolicyError(f"policy {spec!r}: cannot import {path}")
        module = importlib.util.module_from_spec(loader)
        sys.modules[name] = module
        loader.loader.exec_module(module)
    else:
        try:
            module = importlib.import_module(mod_name)
        except ImportError as e:
            raise OutsidePolicyError(f"policy {spec!r}: cannot import {mod_name}: {e}") from e
    factory = getattr(module, attr, None)
    if not callable(factory):
        raise OutsidePolicyError(f"policy {spec!r}: {mod_name} has no callable {attr!r}")
    return factory


def check_spec(spec: str, search_path: list[str] | None = None) -> str:
    """Resolves the spec without calling the factory (bench checks it before starting workers);
    returns the factory's qualified name."""
    f = resolve_factory(spec, search_path)
    return str(getattr(f, "__qualname__", spec))


class OutsideAdapter:
    """What a bench worker holds: the outside policy, loaded once, and a per-trial controller
    with the ``reset(obs, seed)`` / ``act(obs)`` protocol of the Rust episode loop."""

    def __init__(self, spec: str, checkpoint: str | None = None,
                 search_path: list[str] | None = None) -> None:
        factory = resolve_factory(spec, search_path)
        self.policy = factory(checkpoint=checkpoint) if checkpoint is not None else factory()
        for m in ("reset", "act"):
            if not callable(getattr(self.policy, m, None)):
                raise OutsidePolicyError(f"policy {spec!r}: the factory's object has no {m}()")
        self._accepts = _accepted(self.policy.reset)

    def episode(self, suite: str, task: str, robot: str, task_text: str | None,
                controller: str | None = None) -> _Episode:
        return _Episode(self, {"suite": suite, "task": task, "robot": robot,
                               "task_text": task_text or task, "controller": controller})


class _Episode:
    def __init__(self, adapter: OutsideAdapter, context: dict[str, Any]) -> None:
        self.adapter = adapter
        self.context = context

    def reset(self, obs: dict[str, np.ndarray], seed: int) -> None:
        ctx = {**self.context, "seed": int(seed)}
        acc = self.adapter._accepts
        self.adapter.policy.reset(**(ctx if acc is None else {k: ctx[k] for k in acc}))

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        a = self.adapter.policy.act(dict(obs))
        return np.asarray(a, dtype=np.float64).reshape(-1)


def _accepted(fn: Any) -> tuple[str, ...] | None:
    """The context keys ``fn`` takes (None: all, it has ``**kwargs``)."""
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return ()
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
        return None
    names = {p.name for p in params
             if p.kind in (inspect.Parameter.KEYWORD_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)}
    return tuple(k for k in CONTEXT_KEYS if k in names)
