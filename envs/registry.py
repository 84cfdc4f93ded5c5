"""Task registry: ``make(suite, task, robot, **options)`` and the (suite, task, robot) pairs.

Tasks register themselves with ``@register(suite, name, robots=...)`` in one module each under
``envs/tasks/`` (every module there is imported on first use, so adding a task touches one file).

Options of ``make`` (robosuite suite; MetaWorld takes ``horizon`` and ignores the rest):
  render: bool = False      also return ``image`` (flattened H*W*3 floats in [0, 1], OpenGL
                            row order) from the ``agentview`` camera; needs MUJOCO_GL=egl/osmesa
  camera_size: int = 64     image height = width
  physics: dict             overrides for a sim-gap profile: mass_scale, friction_scale,
                            size_scale, action_latency (steps), control_noise (see envs.rs_base)
  horizon: int              step limit (default: the task's, scaled by the robot's horizon_scale)
  proprio: bool = True      also return ``proprio`` (arm joint positions and velocities)
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from typing import Any

import embodiments
from envs.api import TaskEnv

_TASKS: dict[str, dict[str, tuple[Callable[..., TaskEnv], tuple[str, ...] | None]]] = {}
_loaded = False


def register(suite: str, name: str, robots: tuple[str, ...] | None = None) -> Callable[[Any], Any]:
    """Class decorator: registers ``cls(robot, **options)`` as (suite, name). ``robots`` limits
    the robots the task supports (None: every robot in embodiments/)."""

    def deco(cls: Any) -> Any:
        _TASKS.setdefault(suite, {})[name] = (cls, robots)
        return cls

    return deco


def _load() -> None:
    global _loaded
    if _loaded:
        return
    import envs.tasks as pkg

    for mod in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda m: m.name):
        if not mod.name.startswith("_"):
            importlib.import_module(f"envs.tasks.{mod.name}")
    _loaded = True


def suites() -> list[str]:
    _load()
    return sorted(_TASKS)


def tasks(suite: str) -> list[str]:
    _load()
    if suite not in _TASKS:
        raise ValueError(f"unknown suite {suite!r}; known: {', '.join(sorted(_TASKS))}")
    return list(_TASKS[suite])


def robots(suite: str | None = None, task: str | None = None) -> list[str]:
    """Robots of a suite/task (all defined embodiments when both are None)."""
    if suite is None:
        return embodiments.names()
    names = tasks(suite)
    chosen = [task] if task is not None else names
    out: list[str] = []
    for t in chosen:
        if t not in _TASKS[suite]:
            raise ValueError(f"unknown task {t!r} in suite {suite!r}; known: {', '.join(names)}")
        allowed = _TASKS[suite][t][1]
        for r in allowed if allowed is not None else embodiments.names():
            if r not in out:
                out.append(r)
    return out


def pairs(split: str | None = None) -> list[dict[str, str]]:
    """Every (suite, task, robot) with its split ('seen'/'unseen' from embodiments/split.toml);
    ``split`` keeps only that side."""
    if split not in (None, "seen", "unseen"):
        raise ValueError(f"unknown split {split!r}; known: seen, unseen")
    sp = embodiments.load_split()
    out = []
    for s in suites():
        for t in tasks(s):
            for r in robots(s, t):
                side = sp.of(r)
                if split is None or side == split:
                    out.append({"suite": s, "task": t, "robot": r, "split": side})
    return out


def make(suite: str, task: str, robot: str, **options: Any) -> TaskEnv:
    known = tasks(suite)
    if task not in known:
        raise ValueError(f"unknown task {task!r} in suite {suite!r}; known: {', '.join(known)}")
    allowed = robots(suite, task)
    if robot not in allowed:
        raise ValueError(f"robot {robot!r} not available for {suite}/{task}; known: "
                         f"{', '.join(allowed)}")
    cls = _TASKS[suite][task][0]
    return cls(robot, **options)
