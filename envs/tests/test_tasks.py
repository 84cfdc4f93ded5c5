import numpy as np
import pytest

from envs import registry
from envs.api import OBJECT_DIM, STATE_DIM


def run_expert(env, seed: int) -> tuple[dict, list[float]]:  # noqa: ANN001
    obs = env.reset(seed)
    ex = env.expert()
    ex.reset(obs, seed)
    info: dict = {}
    progress = []
    for _ in range(env.max_steps):
        obs, _, done, info = env.step(ex.act(obs))
        progress.append(info["progress"])
        assert obs["state"].shape == (STATE_DIM,) and obs["object"].shape == (OBJECT_DIM,)
        assert obs["state"].dtype == np.float64
        assert 0.0 <= obs["gripper"][0] <= 1.0
        if done:
            break
    return info, progress


@pytest.mark.parametrize("task", ["pick_place", "bin_sort", "drawer", "pour", "stack"])
def test_panda_expert_solves(task: str) -> None:
    env = registry.make("robosuite", task, "Panda")
    try:
        info, progress = run_expert(env, 0)
    finally:
        env.close()
    assert info["success"] and "error" not in info
    assert progress[-1] == 1.0 and all(0 <= p <= 1 for p in progress)
    assert all(b >= a for a, b in zip(progress, progress[1:], strict=False))  # monotone


def test_action_latency_delays_actions() -> None:
    rng = np.random.default_rng(0)
    acts = rng.uniform(-0.5, 0.5, size=(12, 7))
    plain = registry.make("robosuite", "stack", "Panda")
    late = registry.make("robosuite", "stack", "Panda", physics={"action_latency": 2})
    try:
        idle = np.zeros(7)
        idle[6] = -1
        plain.reset(4)
        late.reset(4)
        delayed = [idle, idle, *acts[:-2]]
        for a, d in zip(acts, delayed, strict=True):
            o1, *_ = late.step(a)
            o2, *_ = plain.step(d)
            assert np.array_equal(o1["state"], o2["state"])
    finally:
        plain.close()
        late.close()


def test_physics_overrides_scale_the_objects() -> None:
    base = registry.make("robosuite", "pick_place", "Panda")
    heavy = registry.make("robosuite", "pick_place", "Panda",
                          physics={"mass_scale": 2.0, "friction_scale": 0.5, "size_scale": 1.1})
    try:
        m0, m1 = base.sim.model, heavy.sim.model
        b = m0.body_name2id(base.cube.root_body)
        assert m1.body_mass[b] == pytest.approx(2.0 * m0.body_mass[b])
        g = [i for i in range(m0.ngeom) if m0.geom_bodyid[i] == b]
        assert np.allclose(m1.geom_size[g], 1.1 * m0.geom_size[g])
        assert np.allclose(m1.geom_friction[g, 0], 0.5 * m0.geom_friction[g, 0])
        robot_body = m0.body_name2id("robot0_link1")
        assert m1.body_mass[robot_body] == m0.body_mass[robot_body]
    finally:
        base.close()
        heavy.close()
    with pytest.raises(ValueError, match="gravity"):
        registry.make("robosuite", "stack", "Panda", physics={"gravity": 2})


def test_simulator_error_ends_episode_as_failed() -> None:
    env = registry.make("robosuite", "stack", "Panda")
    try:
        env.reset(0)
        env.sim.data.qvel[:] = np.nan
        _, _, done, info = env.step(np.zeros(7))
        assert done and not info["success"] and "error" in info
        env.reset(1)  # the env is usable again
        _, _, done, info = env.step(np.zeros(7))
        assert "error" not in info
    finally:
        env.close()
