import numpy as np

from envs import registry


def test_task_variation_follows_the_seed() -> None:
    env = registry.make("metaworld", "pick-place-v3", "Sawyer")
    try:
        goals = {}
        for s in (0, 1, 2, 0):
            np.random.seed(1234 + s * 7)  # global numpy state must not matter
            o = env.reset(s)
            goals.setdefault(s, []).append(o["mw_obs"][36:39].copy())
            goals[s].append(o["mw_obs"][4:7].copy())
        # same seed, same goal and object position
        assert np.array_equal(goals[0][0], goals[0][2])
        assert np.array_equal(goals[0][1], goals[0][3])
        # different seeds, different goal (task variation is seeded, not fixed)
        assert not np.allclose(goals[0][0], goals[1][0])
        assert not np.allclose(goals[1][0], goals[2][0])
    finally:
        env.close()


def test_metaworld_experts_succeed() -> None:
    for task in registry.tasks("metaworld"):
        env = registry.make("metaworld", task, "Sawyer")
        try:
            obs = env.reset(3)
            ex = env.expert()
            ex.reset(obs, 3)
            info = {}
            for _ in range(env.max_steps):
                obs, _, done, info = env.step(ex.act(obs))
                if done:
                    break
            assert info["success"], task
            assert obs["state"].shape == (40,) and obs["object"].shape == (32,)
        finally:
            env.close()
