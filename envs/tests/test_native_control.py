"""The native control step against robosuite itself.

- Torques: for 1,000 sampled states and actions per robot, the native OSC torques equal those of
  robosuite's own ``set_goal`` + ``run_controller`` on the same state within 1e-9 N*m.
- Trajectories: seeded scripted-expert episodes on every task x robot give the same end-effector
  path on the native and the robosuite path within 1 mm over the first 50 control steps. Where a
  grasp makes the contact dynamics chaotic (pour/IIWA: the Robotiq-140 fingers closing on the cup
  wall), robosuite's own path moves by more than 1 mm when one arm joint starts 1e-9 rad off; there
  the native path must stay within that sensitivity of robosuite's (3x the perturbed gap).
- Blow-ups end the episode with the reason; the library binds the locked MuJoCo only once and
  refuses a version mismatch. (Bitwise determinism of the native path, in a reused env and in a
  fresh process, is ``test_determinism.py``: the native path is the default.)
"""

from __future__ import annotations

import zlib
from pathlib import Path

import mujoco
import numpy as np
import pytest

import embodiments
from envs import native_control, registry

ROBOTS = ["Panda", "Sawyer", "IIWA", "Jaco", "XArm7", "UR5e", "Kinova3"]
TASKS = ["pick_place", "bin_sort", "drawer", "pour", "stack"]
SAMPLES = 1000
TORQUE_TOL = 1e-9  # N*m, absolute
PATH_TOL = 1e-3  # m
PATH_STEPS = 50


def test_every_embodiment_is_covered() -> None:
    assert sorted(ROBOTS) == sorted(embodiments.names())


@pytest.mark.parametrize("robot", ROBOTS)
def test_torques_equal_robosuite_run_controller(robot: str) -> None:
    env = registry.make("robosuite", "pick_place", robot, controller="native")
    try:
        env.reset(5)
        sim = env.sim
        rob = env.env.robots[0]
        osc = rob.part_controllers["right"]
        q0 = sim.data.qpos[env.arm_qidx].copy()
        lo = sim.model.jnt_range[rob.joint_indexes, 0]
        hi = sim.model.jnt_range[rob.joint_indexes, 1]
        limited = sim.model.jnt_limited[rob.joint_indexes].astype(bool)
        rng = np.random.default_rng(zlib.crc32(robot.encode()))
        worst = 0.0
        for _ in range(SAMPLES):
            q = q0 + rng.uniform(-0.5, 0.5, q0.shape)
            q = np.where(limited, np.clip(q, lo, hi), q)
            sim.data.qpos[env.arm_qidx] = q
            sim.data.qvel[env.arm_vidx] = rng.normal(0.0, 0.5, q0.shape)
            sim.forward()
            action = rng.uniform(-1.2, 1.2, 6)  # beyond [-1, 1]: the input clipping is exercised
            rob.composite_controller.update_state()
            osc.new_update = True
            osc.set_goal(action)
            ref = np.array(osc.run_controller())
            got = env._native.torques(action)
            worst = max(worst, float(np.max(np.abs(got - ref))))
        print(f"{robot}: max |native - robosuite| torque {worst:.3e} N*m over {SAMPLES} states")
        assert worst <= TORQUE_TOL, f"{robot}: max |native - robosuite| = {worst:.3e} N*m"
    finally:
        env.close()


def _path(env: registry.TaskEnv, seed: int, steps: int, nudge: float = 0.0) -> np.ndarray:
    obs = env.reset(seed)
    if nudge:
        env.sim.data.qpos[env.arm_qidx[0]] += nudge
        env.sim.forward()
    ex = env.expert()
    ex.reset(obs, seed)
    out = []
    for _ in range(steps):
        obs, _, done, info = env.step(ex.act(obs))
        assert "error" not in info, info
        out.append(obs["eef_pos"].copy())
        if done:
            break
    return np.array(out)


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("robot", ROBOTS)
def test_expert_paths_match_robosuite(task: str, robot: str) -> None:
    env = registry.make("robosuite", task, robot, controller="native")
    try:
        native = _path(env, 21, PATH_STEPS)
        env.use_controller("robosuite")
        reference = _path(env, 21, PATH_STEPS)
        assert native.shape == reference.shape
        gap = float(np.max(np.linalg.norm(native - reference, axis=1)))
        tol, why = PATH_TOL, "1 mm"
        if gap > PATH_TOL:  # is the physics itself that sensitive here?
            nudged = _path(env, 21, PATH_STEPS, nudge=1e-9)
            chaos = float(np.max(np.linalg.norm(nudged[: len(reference)] - reference, axis=1)))
            if chaos > PATH_TOL:
                tol = 3.0 * chaos
                why = f"3x robosuite's own 1e-9 rad sensitivity ({chaos * 1e3:.3f} mm)"
    finally:
        env.close()
    print(f"{task}/{robot}: native vs robosuite end-effector gap {gap * 1e3:.6f} mm")
    assert gap <= tol, f"{task}/{robot}: end-effector paths differ by {gap * 1e3:.3f} mm > {why}"


def test_blow_up_ends_the_episode_with_its_reason() -> None:
    env = registry.make("robosuite", "stack", "Panda", controller="native")
    try:
        env.reset(0)
        env.sim.data.qvel[env.arm_vidx] = np.nan
        _, _, done, info = env.step(np.zeros(7))
    finally:
        env.close()
    assert done
    assert info["success"] is False
    assert info["error"], info


def _mujoco_mappings() -> set[str]:
    maps = Path("/proc/self/maps").read_text().splitlines()
    return {line.split()[-1] for line in maps if "libmujoco.so" in line}


def test_one_mujoco_per_process() -> None:
    native_control.load()
    libs = _mujoco_mappings()
    assert len(libs) == 1, libs
    assert Path(next(iter(libs))).parent == Path(mujoco.__file__).parent


def test_version_mismatch_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(native_control, "_lib", None)
    monkeypatch.setattr(native_control.mujoco, "mj_version", lambda: 999)
    with pytest.raises(native_control.NativeControlError) as err:
        native_control.load()
    msg = str(err.value)
    assert "\n" not in msg and "999" in msg and "rebuild" in msg


def test_unknown_controller_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown controller 'osc'"):
        registry.make("robosuite", "stack", "Panda", controller="osc")


def test_step_costs_measure_the_three_paths_on_recorded_states() -> None:
    from envs import perf_control

    env = registry.make("robosuite", "stack", "Panda", controller="native", horizon=6)
    try:
        states, actions = perf_control.record(env, [3])
        assert len(states) == len(actions) == 6
        out = perf_control.step_costs(env, [3], repeats=1)
        shares = perf_control.physics_breakdown(env, [3])
    finally:
        env.close()
    assert out["control_steps"] == 6 and out["substeps"] == 25
    assert set(out["seconds_per_step"]) == {"raw", "native", "robosuite"}
    assert all(0 < v < 10 for v in out["seconds_per_step"].values())
    assert shares["mjTIMER_STEP"] == pytest.approx(1.0)
    assert 0 < shares["mjTIMER_POS_COLLISION"] < 1
