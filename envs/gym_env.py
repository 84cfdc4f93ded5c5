"""Gymnasium environments for every PyramidBench task (robot, controller and horizon as kwargs).

    import gymnasium as gym
    import envs.gym_env  # noqa: F401  (registers the ids; also done by gym.make("envs.gym_env:ID"))

    env = gym.make("PyramidBench/Stack-v0", robot="UR5e", horizon=200)
    obs, info = env.reset(seed=7)          # the same episode as bench's task env reset(7)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    info["success"], info["progress"]

Ids: ``PyramidBench/<Task>-v0`` for the robosuite tasks (``PickPlace``, ``BinSort``, ``Drawer``,
``Pour``, ``Stack``; kwarg ``robot``, default ``Panda``, any robot of ``envs.registry.robots``)
and ``PyramidBench/MetaWorld-<Task>-v0`` for the MetaWorld suite (``DrawerOpenV3``,
``BinPickingV3``, ``PickPlaceV3``; Sawyer only). :func:`env_ids` lists them, :func:`env_id` maps
(suite, task) to an id.

Every id wraps ``envs.registry.make(suite, task, robot, **options)``, the very object ``bench``
runs, and adds nothing to its physics:

* ``reset(seed=s)`` calls the task env's ``reset(s)``, so a gymnasium episode with seed ``s`` and
  the actions of a ``bench`` trial whose ``trial_seed`` is ``s`` (``trials.jsonl``) is that trial,
  bitwise. ``reset()`` without a seed draws the next task seed from ``self.np_random`` (seeded
  by the first ``reset(seed=...)``), so a seeded sequence of resets is reproducible too; the task
  seed used is ``info["seed"]``.
* ``info`` carries ``success`` (bool), ``progress`` (best stage so far, monotone in [0, 1]) and,
  when the simulator broke, ``error`` (one line).
* ``terminated`` = success or a simulator error (the episode then ends as failed, as in
  ``bench``); ``truncated`` = the task's step limit reached without either (the limit is the
  task's own, scaled by the robot's horizon scale, or ``horizon=``). ``bench``'s loop stops at
  the same step.
* ``controller=`` is passed to ``envs.registry.make`` unchanged when given (robosuite tasks:
  ``"native"`` or ``"robosuite"``); other keyword arguments (``physics``, ``proprio``) too.

Observation space (``obs_mode``):

* ``"dict"`` (default): a ``Dict`` of float64 ``Box`` es with the keys of ``envs/api.py``:
  ``state`` (40 = eef_pos 3 | eef_quat 4 xyzw | gripper 1 | object 32), ``eef_pos`` (3),
  ``eef_quat`` (4), ``gripper`` (1), ``object`` (32), ``proprio`` (arm joint positions and
  velocities, size per robot; robosuite only) and ``mw_obs`` (MetaWorld's own 39-D vector;
  MetaWorld only). Bounds are infinite except the quaternion ([-1, 1]).
* ``"state"``: the flat ``state`` vector alone, a float64 ``Box(40)``.

Action space: float64 ``Box(-1, 1)`` of size 7 (robosuite: end-effector delta position 3, delta
rotation 3 axis-angle, gripper 1 with -1 open .. +1 close, OSC_POSE) or 4 (MetaWorld: delta
position 3, gripper 1). float64 so that bench's own float64 actions pass through uncast.

``render()`` (``render_mode="rgb_array"``) returns an H x W x 3 uint8 image (top row first) from
the scene's camera (``agentview`` for robosuite, ``corner`` for MetaWorld; ``camera=`` picks
another, ``render_size=`` the size), drawn with MuJoCo's own renderer on the live model; it reads
the simulation and never changes it. It needs an OpenGL backend: ``MUJOCO_GL=egl`` (default set
here when unset) or ``osmesa``.
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from envs import registry
from envs.api import OBJECT_DIM, STATE_DIM

NAMESPACE = "PyramidBench"
VERSION = 0
OBS_MODES = ("dict", "state")
_DEFAULT_CAMERA = {"robosuite": "agentview", "metaworld": "corner"}
_SEED_BOUND = 2**63  # bench's trial seeds are 63-bit


def _camel(task: str) -> str:
    return "".join(p[:1].upper() + p[1:] for p in task.replace("-", "_").split("_") if p)


def env_id(suite: str, task: str) -> str:
    """The gymnasium id of (suite, task), e.g. ``PyramidBench/Stack-v0``,
    ``PyramidBench/MetaWorld-DrawerOpenV3-v0``."""
    prefix = "" if suite == "robosuite" else f"{_camel(suite).replace('Metaworld', 'MetaWorld')}-"
    return f"{NAMESPACE}/{prefix}{_camel(task)}-v{VERSION}"


def env_ids() -> dict[str, tuple[str, str]]:
    """Every registered id -> (suite, task)."""
    return {env_id(s, t): (s, t) for s in registry.suites() for t in registry.tasks(s)}


class PyramidBenchEnv(gym.Env[Any, np.ndarray]):
    """One (suite, task, robot) task env as a gymnasium ``Env`` (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, suite: str, task: str, robot: str | None = None,
                 controller: str | None = None, horizon: int | None = None,
                 obs_mode: str = "dict", render_mode: str | None = None,
                 camera: str | None = None, render_size: int = 256, **options: Any) -> None:
        if obs_mode not in OBS_MODES:
            raise ValueError(f"unknown obs_mode {obs_mode!r}; known: {', '.join(OBS_MODES)}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; known: rgb_array")
        if robot is None:
            robot = "Panda" if suite == "robosuite" else registry.robots(suite, task)[0]
        if controller is not None:
            options["controller"] = controller
        if horizon is not None:
            options["horizon"] = int(horizon)
        self.suite, self.task, self.robot = suite, task, robot
        self.obs_mode = obs_mode
        self.render_mode = render_mode
        self.camera = camera or _DEFAULT_CAMERA.get(suite, "")
        self.render_size = int(render_size)
        if render_mode is not None:
            os.environ.setdefault("MUJOCO_GL", "egl")
        self.task_env = registry.make(suite, task, robot, **options)
        self.max_steps = int(self.task_env.max_steps)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(int(self.task_env.action_dim),),
                                       dtype=np.float64)
        probe = self.task_env.reset(0)  # shapes of the per-robot keys; every reset re-seeds
        self.observation_space = self._space(probe)
        self._renderer: Any = None
        self._t = 0
        self._over = True

    # ---- spaces ---------------------------------------------------------------------------
    def _space(self, obs: dict[str, np.ndarray]) -> spaces.Space[Any]:
        def box(n: int, bound: float = np.inf) -> spaces.Box:
            return spaces.Box(-bound, bound, shape=(n,), dtype=np.float64)

        if self.obs_mode == "state":
            return box(STATE_DIM)
        fixed = {"state": box(STATE_DIM), "eef_pos": box(3), "eef_quat": box(4, 1.0),
                 "gripper": box(1), "object": box(OBJECT_DIM)}
        for key in ("proprio", "mw_obs"):
            if key in obs:
                fixed[key] = box(int(np.asarray(obs[key]).shape[0]))
        return spaces.Dict(fixed)

    def _convert(self, obs: dict[str, np.ndarray]) -> Any:
        if self.obs_mode == "state":
            return np.asarray(obs["state"], dtype=np.float64).copy()
        keys = self.observation_space.spaces  # type: ignore[attr-defined]
        return {k: np.asarray(obs[k], dtype=np.float64).copy() for k in keys}

    # ---- gymnasium API --------------------------------------------------------------------
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        task_seed = int(seed) if seed is not None else int(
            self.np_random.integers(0, _SEED_BOUND, dtype=np.int64))
        if task_seed < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        obs = self.task_env.reset(task_seed)
        self._t = 0
        self._over = False
        return self._convert(obs), {"success": False, "progress": 0.0, "seed": task_seed}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self._over:
            raise RuntimeError("step() after the episode ended: call reset() first")
        obs, reward, _done, info = self.task_env.step(np.asarray(action, dtype=np.float64))
        self._t += 1
        info = dict(info)
        terminated = bool(info.get("success", False)) or info.get("error") is not None
        truncated = not terminated and self._t >= self.max_steps
        self._over = terminated or truncated
        return self._convert(obs), float(reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        if self.render_mode is None:
            gym.logger.warn("render() without render_mode: pass render_mode='rgb_array' to make")
            return None
        import mujoco

        from envs.recording import task_handles

        model, data = task_handles(self.task_env)
        if self._renderer is None:
            size = min(self.render_size, int(model.vis.global_.offwidth),
                       int(model.vis.global_.offheight))
            self._renderer = mujoco.Renderer(model, size, size)
        cam = self.camera if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA,
                                               self.camera) >= 0 else -1
        self._renderer.update_scene(data, camera=cam)
        return np.asarray(self._renderer.render(), dtype=np.uint8).copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.task_env.close()

    def expert(self, params: dict[str, Any] | None = None) -> Any:
        """The task's scripted expert on this env (``reset(obs, seed)`` / ``act(obs)`` on the raw
        observation dict: use ``self.task_env`` observations, or the ``dict`` obs_mode)."""
        return self.task_env.expert(params)


def register_envs() -> list[str]:
    """Registers every (suite, task) id with gymnasium (idempotent); returns the ids."""
    ids = env_ids()
    for gid, (suite, task) in ids.items():
        if gid in gym.registry:
            continue
        gym.register(id=gid, entry_point="envs.gym_env:PyramidBenchEnv",
                     kwargs={"suite": suite, "task": task})
    return list(ids)


register_envs()
