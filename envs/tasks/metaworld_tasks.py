"""MetaWorld suite (Sawyer only): drawer-open-v3, bin-picking-v3, pick-place-v3 with MetaWorld's
own scripted policies (``metaworld.policies``).

Seeding: MetaWorld's ``reset(seed=)`` ignores the seed, and the benchmark wrappers pick the task
variation (object and goal positions, the ``rand_vec``) from a fixed list with their own rng. Here
the env is built goal-observable (as MetaWorld's ``*-goal-observable`` classes do) with
``seeded_rand_vec = True`` and ``_freeze_rand_vec = False``, so every reset draws the variation
from ``env.np_random``; ``reset(seed)`` first calls ``env.seed(seed)`` (and seeds numpy's global
rng), so the variation is a pure function of the seed and continuous, not one of 50 fixed goals.

Observation: ``mw_obs`` (MetaWorld's 39-D vector), ``eef_pos`` = mw_obs[0:3], ``eef_quat`` (the
hand body's orientation, xyzw), ``gripper`` = mw_obs[3] (finger distance, normalised by
MetaWorld), ``object`` = mw_obs[4:18] (object 1 pos+quat, object 2 pos+quat) | goal mw_obs[36:39]
(17 features, zero padded). Action: float[4] (delta xyz, gripper).
Success: MetaWorld's ``info["success"]``. Step limit: 300. Progress: 0.25 near the object,
0.5 grasped (MetaWorld's grasp_success), 0.5 + 0.5 x fraction of the initial object-to-target
distance covered, 1.0 success.
Expert parameters: ``noise`` (action noise std), ``speed`` (scales the xyz action),
``pause_prob``/``pause_len`` (MetaWorld policies have no waypoints: a pause starts at each step
with probability pause_prob / 20, about once per 20-step "waypoint"), ``gripper_delay``; the
geometric ones (grasp_offset, approach_height, detour) do not apply to MetaWorld's policies and
are ignored.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from envs.api import OBJECT_DIM, Obs
from envs.experts import parse_params
from envs.registry import register

MW_TASKS = {
    "drawer-open-v3": "SawyerDrawerOpenV3Policy",
    "bin-picking-v3": "SawyerBinPickingV3Policy",
    "pick-place-v3": "SawyerPickPlaceV3Policy",
}


class MetaWorldExpert:
    def __init__(self, env: MetaWorldTask, params: dict[str, Any] | None) -> None:
        import metaworld.policies as pol

        self.policy = getattr(pol, MW_TASKS[env.task])()
        self.p = parse_params(params)
        self.rng = np.random.default_rng(0)

    def reset(self, obs: Obs, seed: int) -> None:
        self.rng = np.random.default_rng([int(seed), 7])
        self.pause = 0
        self.last_grip = -1.0
        self.grips: deque[float] = deque([-1.0] * self.p["gripper_delay"])
        self.prev_sign = 0.0

    def act(self, obs: Obs) -> np.ndarray:
        a = np.asarray(self.policy.get_action(obs["mw_obs"]), dtype=np.float64).copy()
        if self.p["gripper_delay"]:
            self.grips.append(float(a[3]))
            a[3] = self.grips.popleft()
        if self.p["pause_prob"] > 0 and self.pause == 0 and self.rng.random() < \
                self.p["pause_prob"] / 20:
            self.pause = self.p["pause_len"]
        if self.pause > 0:
            self.pause -= 1
            a[:3] = 0.0
        a[:3] *= self.p["speed"]
        if self.p["noise"] > 0:
            a[:3] += self.rng.normal(0.0, self.p["noise"], 3)
        return np.clip(a, -1.0, 1.0)


class MetaWorldTask:
    suite = "metaworld"
    action_dim = 4
    task = ""

    def __init__(self, robot: str, horizon: int | None = None, **_ignored: Any) -> None:
        from metaworld.env_dict import ALL_V3_ENVIRONMENTS

        self.robot = robot
        self.max_steps = int(horizon) if horizon else 300
        if self.max_steps <= 0:
            raise ValueError(f"horizon must be positive, got {horizon}")
        env = ALL_V3_ENVIRONMENTS[self.task]()
        env._partially_observable = False
        try:
            del env.sawyer_observation_space  # cached property: recompute, goal observable
        except AttributeError:
            pass
        env._set_task_called = True
        env._freeze_rand_vec = False
        env.seeded_rand_vec = True
        env.max_path_length = max(env.max_path_length, self.max_steps + 1)
        self.env = env
        self.t = 0
        self.best = 0.0
        self.d0 = 1.0

    def _obs(self, o: np.ndarray) -> Obs:
        o = np.asarray(o, dtype=np.float64)
        q = self.env.data.body("hand").xquat
        quat = np.array([q[1], q[2], q[3], q[0]], dtype=np.float64)
        obj = np.zeros(OBJECT_DIM)
        obj[:14] = o[4:18]
        obj[14:17] = o[36:39]
        grip = o[3:4].copy()
        return {"state": np.concatenate([o[0:3], quat, grip, obj]), "eef_pos": o[0:3].copy(),
                "eef_quat": quat, "gripper": grip, "object": obj, "mw_obs": o.copy()}

    def reset(self, seed: int) -> Obs:
        seed = int(seed)
        np.random.seed(seed % (2**32))
        self.env.seed(seed)
        o, _ = self.env.reset()
        self.t = 0
        self.best = 0.0
        self.d0 = max(float(np.linalg.norm(o[4:7] - o[36:39])), 1e-6)
        return self._obs(o)

    def step(self, action: np.ndarray) -> tuple[Obs, float, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape[0] != 4:
            raise ValueError(f"action has {a.shape[0]} values, {self.task} takes 4")
        if not np.all(np.isfinite(a)):
            raise ValueError("action contains NaN or infinity")
        self.t += 1
        try:
            o, r, _, _, info = self.env.step(np.clip(a, -1, 1).astype(np.float32))
        except Exception as e:  # noqa: BLE001 - any simulator failure ends the episode
            err = f"simulator exception: {type(e).__name__}: {e}".splitlines()[0]
            return self._obs(np.zeros(39)), 0.0, True, {"success": False,
                                                        "progress": self.best, "error": err}
        if self.env._did_see_sim_exception or not np.all(np.isfinite(o)):
            return self._obs(np.nan_to_num(o)), 0.0, True, {
                "success": False, "progress": self.best, "error": "simulator unstable"}
        success = bool(info.get("success", 0.0) >= 1.0)
        if success:
            prog = 1.0
        elif info.get("grasp_success", False):
            d = float(info.get("obj_to_target", self.d0))
            prog = 0.5 + 0.45 * float(np.clip(1 - d / self.d0, 0, 1))
        else:
            prog = 0.25 if info.get("near_object", 0.0) else 0.0
        self.best = max(self.best, prog)
        done = success or self.t >= self.max_steps
        return self._obs(o), float(r), done, {"success": success, "progress": self.best}

    def expert(self, params: dict[str, Any] | None = None) -> MetaWorldExpert:
        return MetaWorldExpert(self, params)

    def close(self) -> None:
        self.env.close()


for _name in MW_TASKS:
    register("metaworld", _name, robots=("Sawyer",))(
        type(f"MW_{_name.replace('-', '_')}", (MetaWorldTask,), {"task": _name}))
