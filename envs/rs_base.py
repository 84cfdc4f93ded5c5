"""Shared machinery of the robosuite tasks: a table scene environment and the TaskEnv wrapper.

``TableScene`` is a robosuite ``ManipulationEnv``: a 0.8 x 1.0 m table (top at z = 0.8), one robot
at robosuite's table offset, and whatever objects a task adds; the task places them itself at
every reset from the episode rng (``Task.place``).

``RobosuiteTask`` implements ``envs.api.TaskEnv``. Reset discipline: SOFT resets only
(``hard_reset=False``; the model is compiled once, each reset restores the initial data and
re-places objects), because hard and soft resets give different trajectories for one seed.
Seeding: before every reset the env rng, the robot's initialisation-noise rng (robosuite draws it
from ``env.rng``) and numpy's global rng are set from the episode seed, so the same
(task, robot, seed) gives bitwise-identical observations, whatever ran before in the process.

Physics overrides (``physics=`` option of ``make``), all applied to the task's objects once at
construction: ``mass_scale`` (body mass and inertia), ``friction_scale`` (sliding friction),
``size_scale`` (primitive geom sizes; mesh geoms are unaffected), ``action_latency`` (int steps: the
action executed at step t is the one given at step t - latency; zeros with an open gripper
before), ``control_noise`` (std of Gaussian noise added to every executed action, seeded per
episode).

Control (``controller=`` option of ``make``): ``"native"`` (default) runs robosuite's BASIC
controller and the substeps of a control step in Rust (``envs.native_control``); ``"robosuite"``
runs robosuite's own ``env.step`` (the Python reference path). Both drive the same robosuite env.
"""

from __future__ import annotations

import os
from collections import deque
from typing import Any

import mujoco
import numpy as np
from robosuite.controllers import load_composite_controller_config
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.arenas import TableArena
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.mjcf_utils import new_element

import embodiments
from envs.api import OBJECT_DIM, Obs
from envs.native_control import CONTROLLERS, NativeController
from envs.rotations import mat_to_quat_xyzw

TABLE_Z = 0.8
PHYSICS_KEYS = ("mass_scale", "friction_scale", "size_scale", "action_latency", "control_noise")


class TableScene(ManipulationEnv):
    """A table, one robot, and the objects of ``task`` (an object with ``build_objects()`` and
    ``place(env, rng)``)."""

    def __init__(self, task: Any, exclude_pairs: list[list[str]], **kwargs: Any) -> None:
        self.task_spec = task
        task.env = self  # tasks place objects during robosuite's construction-time reset
        self.exclude_pairs = exclude_pairs
        self.table_full_size = (0.8, 1.0, 0.05)
        self.table_offset = np.array((0.0, 0.0, TABLE_Z))
        super().__init__(**kwargs)

    def _load_model(self) -> None:
        super()._load_model()
        xpos = self.robots[0].robot_model.base_xpos_offset["table"](self.table_full_size[0])
        self.robots[0].robot_model.set_base_xpos(xpos)
        arena = TableArena(table_full_size=self.table_full_size, table_friction=(1.0, 5e-3, 1e-4),
                           table_offset=self.table_offset)
        arena.set_origin([0, 0, 0])
        self.scene_objects = self.task_spec.build_objects()
        self.model = ManipulationTask(mujoco_arena=arena,
                                      mujoco_robots=[r.robot_model for r in self.robots],
                                      mujoco_objects=self.scene_objects)
        for b1, b2 in [*self.exclude_pairs, *self.task_spec.contact_excludes()]:
            self.model.contact.append(new_element("exclude", name=None, body1=b1, body2=b2))

    def _reset_internal(self) -> None:
        super()._reset_internal()
        self.task_spec.place(self, self.rng)

    def reward(self, action: Any = None) -> float:
        return 0.0

    def _check_success(self) -> bool:
        return False


def top_down(R: np.ndarray) -> np.ndarray:
    """The rotation with the grip site's z axis straight down and the current yaw of its x axis."""
    x = R[:, 0].copy()
    x[2] = 0.0
    n = np.linalg.norm(x)
    x = np.array([1.0, 0.0, 0.0]) if n < 1e-6 else x / n
    z = np.array([0.0, 0.0, -1.0])
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


class RobosuiteTask:
    """Base of every robosuite task. Subclasses set ``task``, ``base_steps`` and implement
    ``build_objects``, ``place``, ``features``, ``stage`` (progress in [0, 1], 1 = success) and
    ``make_expert``."""

    suite = "robosuite"
    task = ""
    base_steps = 300
    action_dim = 7

    def __init__(self, robot: str, render: bool = False, camera_size: int = 64,
                 physics: dict[str, Any] | None = None, horizon: int | None = None,
                 proprio: bool = True, camera: str = "agentview",
                 controller: str = "native") -> None:
        if controller not in CONTROLLERS:
            raise ValueError(f"unknown controller {controller!r}; known: {', '.join(CONTROLLERS)}")
        self.controller = controller
        self.emb = embodiments.load(robot)
        self.robot = self.emb.name
        physics = dict(physics or {})
        bad = sorted(set(physics) - set(PHYSICS_KEYS))
        if bad:
            raise ValueError(f"unknown physics override(s) {', '.join(bad)}; known: "
                             f"{', '.join(PHYSICS_KEYS)}")
        self.physics = physics
        self.latency = int(physics.get("action_latency", 0))
        if self.latency < 0:
            raise ValueError("physics.action_latency must be >= 0")
        self.control_noise = float(physics.get("control_noise", 0.0))
        self.max_steps = (int(horizon) if horizon
                          else int(round(self.base_steps * self.emb.horizon_scale)))
        if self.max_steps <= 0:
            raise ValueError(f"horizon must be positive, got {horizon}")
        self.render = bool(render)
        self.camera = camera
        self.proprio = proprio
        if self.render:
            os.environ.setdefault("MUJOCO_GL", "egl")
        excl = [list(p) for p in self.emb.quirks.get("disable_contact_pairs", [])]
        self.env = TableScene(
            self, excl,
            robots=self.emb.robosuite_id,
            controller_configs=load_composite_controller_config(controller="BASIC"),
            has_renderer=False, has_offscreen_renderer=self.render,
            use_camera_obs=self.render, camera_names=camera,
            camera_heights=camera_size, camera_widths=camera_size,
            horizon=self.max_steps + 1000, ignore_done=True, hard_reset=False,
            control_freq=20, seed=0,
        )
        rob = self.env.robots[0]
        self.gripper = rob.gripper["right"]
        speed = self.emb.quirks.get("gripper_speed")
        if speed is not None:
            cls = type(self.gripper)
            self.gripper.__class__ = type(cls.__name__ + "Fast", (cls,),
                                          {"speed": property(lambda _s, v=float(speed): v)})
        m = self.sim.model
        self.eef_site = rob.eef_site_id["right"]
        self.grip_qidx = np.array([m.get_joint_qpos_addr(j) for j in self.gripper.joints])
        self.q_open = np.array(self.emb.gripper_open_qpos)
        self.q_closed = np.array(self.emb.gripper_closed_qpos)
        self.arm_qidx = np.array(rob._ref_joint_pos_indexes)
        self.arm_vidx = np.array(rob._ref_joint_vel_indexes)
        self.gripper_geoms = [g for g in self.gripper.contact_geoms]
        self._apply_physics()
        self._native = NativeController(self.env) if controller == "native" else None
        self.t = 0
        self.best = 0.0
        self._queue: deque[np.ndarray] = deque()
        self._noise_rng = np.random.default_rng(0)
        self.seed = 0

    # ---- task hooks -------------------------------------------------------------------------
    def build_objects(self) -> list[Any]:
        raise NotImplementedError

    def place(self, env: TableScene, rng: np.random.Generator) -> None:
        raise NotImplementedError

    def features(self) -> np.ndarray:
        raise NotImplementedError

    def stage(self) -> float:
        raise NotImplementedError

    def make_expert(self, params: dict[str, Any] | None) -> Any:
        raise NotImplementedError

    def contact_excludes(self) -> list[tuple[str, str]]:
        """Body pairs whose contacts the task disables (e.g. a welded cabinet and its drawer)."""
        return []

    def object_names(self) -> list[Any]:
        """The MujocoObjects physics overrides apply to (default: all scene objects)."""
        return list(self.env.scene_objects)

    # ---- helpers for tasks ----------------------------------------------------------------
    @property
    def sim(self) -> Any:
        return self.env.sim

    def body_pos(self, body: str) -> np.ndarray:
        return self.sim.data.body_xpos[self.sim.model.body_name2id(body)].copy()

    def body_quat_xyzw(self, body: str) -> np.ndarray:
        q = self.sim.data.body_xquat[self.sim.model.body_name2id(body)]
        return np.array([q[1], q[2], q[3], q[0]])

    def body_rot(self, body: str) -> np.ndarray:
        return self.sim.data.body_xmat[self.sim.model.body_name2id(body)].reshape(3, 3).copy()

    def set_free(self, obj: Any, pos: np.ndarray, yaw: float = 0.0) -> None:
        q = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
        self.sim.data.set_joint_qpos(obj.joints[0], np.concatenate([pos, q]))

    def set_fixed(self, obj: Any, pos: np.ndarray, yaw: float = 0.0) -> None:
        bid = self.sim.model.body_name2id(obj.root_body)
        self.sim.model.body_pos[bid] = pos
        self.sim.model.body_quat[bid] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]

    def touching_gripper(self, obj: Any) -> bool:
        return bool(self.env.check_contact(self.gripper_geoms, obj))

    def eef_pos(self) -> np.ndarray:
        return self.sim.data.site_xpos[self.eef_site].copy()

    def eef_rot(self) -> np.ndarray:
        return self.sim.data.site_xmat[self.eef_site].reshape(3, 3).copy()

    def closing_axis(self) -> np.ndarray:
        """The finger-closing axis of the grip site in the world frame."""
        return self.eef_rot()[:, 0 if self.emb.closing_axis == "x" else 1]

    def gripper_opening(self) -> float:
        q = self.sim.data.qpos[self.grip_qidx]
        frac = (q - self.q_closed) / (self.q_open - self.q_closed)
        return float(np.clip(np.mean(frac), 0.0, 1.0))

    # ---- physics overrides ----------------------------------------------------------------
    def _apply_physics(self) -> None:
        m = self.sim.model
        ms = float(self.physics.get("mass_scale", 1.0))
        fs = float(self.physics.get("friction_scale", 1.0))
        ss = float(self.physics.get("size_scale", 1.0))
        if min(ms, fs, ss) <= 0:
            raise ValueError("physics scales must be positive")
        if ms == fs == ss == 1.0:
            return
        for obj in self.object_names():
            root = m.body_name2id(obj.root_body)
            bodies = [b for b in range(m.nbody) if self._descends(b, root)]
            for b in bodies:
                m.body_mass[b] *= ms
                m.body_inertia[b] *= ms
            for g in range(m.ngeom):
                if m.geom_bodyid[g] in bodies:
                    m.geom_friction[g, 0] *= fs
                    if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
                        m.geom_size[g] *= ss
                        m.geom_pos[g] *= ss
                        m.geom_rbound[g] *= ss

    def _descends(self, b: int, root: int) -> bool:
        m = self.sim.model
        while True:
            if b == root:
                return True
            if b == 0:
                return False
            b = int(m.body_parentid[b])

    # ---- TaskEnv ----------------------------------------------------------------------------
    def reset(self, seed: int) -> Obs:
        seed = int(seed)
        self.seed = seed
        rng = np.random.default_rng(seed)
        self.env.rng = rng
        np.random.seed(seed % (2**32))
        raw = self.env.reset()
        if self._native is not None:
            self._native.bind()
        self.t = 0
        self.best = 0.0
        self._noise_rng = np.random.default_rng([seed, 1])
        idle = np.zeros(self.action_dim)
        idle[-1] = -1.0
        self._queue = deque([idle.copy() for _ in range(self.latency)])
        return self._obs(raw)

    def step(self, action: np.ndarray) -> tuple[Obs, float, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape[0] != self.action_dim:
            raise ValueError(f"action has {a.shape[0]} values, {self.task}/{self.robot} takes "
                             f"{self.action_dim}")
        if not np.all(np.isfinite(a)):
            raise ValueError("action contains NaN or infinity")
        a = np.clip(a, -1.0, 1.0)
        if self.latency:
            self._queue.append(a)
            a = self._queue.popleft()
        if self.control_noise > 0:
            a = np.clip(a + self._noise_rng.normal(0.0, self.control_noise, a.shape), -1.0, 1.0)
        self.t += 1
        error = None
        raw: dict[str, Any] = {}
        try:
            if self._native is not None:
                self._native.step(a)
                if self.render:
                    raw = self.env._get_observations(force_update=True)
            else:
                raw, _, _, _ = self.env.step(a)
        except Exception as e:  # noqa: BLE001 - any simulator failure ends the episode
            error = f"simulator exception: {type(e).__name__}: {e}".splitlines()[0]
        if error is None:
            error = self._instability()
        if error is not None:
            obs = self._obs_fallback()
            return obs, 0.0, True, {"success": False, "progress": self.best, "error": error}
        prog = float(self.stage())
        success = prog >= 1.0
        self.best = max(self.best, prog)
        done = success or self.t >= self.max_steps
        return self._obs(raw), float(success), done, {"success": success, "progress": self.best}

    def expert(self, params: dict[str, Any] | None = None) -> Any:
        return self.make_expert(params)

    def use_controller(self, controller: str) -> None:
        """Switches between the native and robosuite control paths (same env, same state)."""
        if controller not in CONTROLLERS:
            raise ValueError(f"unknown controller {controller!r}; known: {', '.join(CONTROLLERS)}")
        if controller == "native" and self._native is None:
            self._native = NativeController(self.env)
        elif controller == "robosuite" and self._native is not None:
            self._native.close()
            self._native = None
        self.controller = controller

    def close(self) -> None:
        if self._native is not None:
            self._native.close()
        self.env.close()

    # ---- observations ---------------------------------------------------------------------
    def _instability(self) -> str | None:
        d = self.sim.data
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            return "NaN in simulator state"
        w = d._data.warning if hasattr(d, "_data") else d.warning
        for kind in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                     mujoco.mjtWarning.mjWARN_BADQVEL):
            if w[kind].number > 0:
                return f"simulator unstable ({kind.name})"
        if np.max(np.abs(d.qvel)) > 1e3:
            return "simulator unstable (joint velocity above 1e3)"
        return None

    def _obs(self, raw: dict[str, Any]) -> Obs:
        pos = self.eef_pos()
        quat = mat_to_quat_xyzw(self.eef_rot())  # x, y, z, w in the top-down hemisphere
        grip = np.array([self.gripper_opening()])
        feat = np.asarray(self.features(), dtype=np.float64)
        if feat.shape[0] > OBJECT_DIM:
            raise RuntimeError(f"{self.task}: {feat.shape[0]} object features > {OBJECT_DIM}")
        obj = np.zeros(OBJECT_DIM)
        obj[: feat.shape[0]] = feat
        obs: Obs = {
            "state": np.concatenate([pos, quat, grip, obj]),
            "eef_pos": pos, "eef_quat": quat, "gripper": grip, "object": obj,
        }
        if self.proprio:
            d = self.sim.data
            obs["proprio"] = np.concatenate([d.qpos[self.arm_qidx], d.qvel[self.arm_vidx]]).astype(
                np.float64)
        if self.render:
            img = raw.get(f"{self.camera}_image")
            if img is not None:
                obs["image"] = (np.asarray(img, dtype=np.float64) / 255.0).reshape(-1)
        return obs

    def _obs_fallback(self) -> Obs:
        z = np.zeros(3 + 4 + 1 + OBJECT_DIM)
        return {"state": z, "eef_pos": z[:3].copy(), "eef_quat": z[3:7].copy(),
                "gripper": z[7:8].copy(), "object": z[8:].copy()}
