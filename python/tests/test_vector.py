"""The vector environment: N copies stepped in Rust are the N single environments."""

import gymnasium
import numpy as np
import pytest

import colav


def singles(n, seed, **kw):
    envs = [colav.ComauEnv(setting="iv", **kw) for _ in range(n)]
    return envs, np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(envs)])


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_vector_steps_equal_single_environments_and_autoreset_next_step(threads):
    n, steps = 5, 6
    vec = colav.ComauVectorEnv(n, setting="iv", threads=threads, **{"env.episode_steps": steps})
    envs, first = singles(n, 40, **{"env.episode_steps": steps})
    obs, _ = vec.reset(seed=40)
    assert np.array_equal(obs, first)
    rng = np.random.default_rng(3)
    for t in range(steps):
        actions = rng.uniform(-1, 1, (n, 6)).astype(np.float32)
        obs, reward, terminated, truncated, info = vec.step(actions)
        for i, e in enumerate(envs):
            o, r, te, tr, inf = e.step(actions[i])
            assert np.array_equal(obs[i], o) and reward[i] == r
            assert (terminated[i], truncated[i]) == (te, tr)
            assert info["d_target"][i] == inf["d_target"] and info["clearance"][i] == inf["clearance"]
    assert truncated.all()
    # Next-step autoreset: the action is ignored, the new episode's first state comes back.
    obs, reward, terminated, truncated, _ = vec.step(np.ones((n, 6), dtype=np.float32))
    assert not (terminated.any() or truncated.any()) and (reward == 0).all()
    again = colav.ComauVectorEnv(n, setting="iv", **{"env.episode_steps": steps})
    again.reset(seed=40)
    assert not np.array_equal(obs, first), "the next episode is another one"
    for _ in range(steps + 1):
        o2, *_ = again.step(np.zeros((n, 6), dtype=np.float32))
    assert np.array_equal(obs, o2), "autoreset episodes depend on the seed alone"


def test_make_vec_and_the_vector_spaces():
    vec = gymnasium.make_vec("colav/Comau-v0", num_envs=4, vectorization_mode="vector_entry_point")
    assert vec.observation_space.shape == (4, 24) and vec.action_space.shape == (4, 6)
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (4, 24)
    obs, reward, *_ = vec.step(vec.action_space.sample())
    assert obs.shape == (4, 24) and reward.shape == (4,)
    with pytest.raises(ValueError, match=r"shape \[4, 6\]"):
        vec.step(np.zeros((3, 6)))
    with pytest.raises(ValueError, match="num_envs and threads"):
        colav.ComauVectorEnv(0)
