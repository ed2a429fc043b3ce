"""The Gymnasium environment: its contract, its determinism, and that its episodes are the ones
the colav binary runs, to the last bit."""

import gymnasium
import numpy as np
import pytest
from conftest import read_trace
from gymnasium.utils.env_checker import check_env

import colav


@pytest.mark.parametrize("setting", ["i", "iv", "v"])
def test_check_env_passes(setting):
    env = gymnasium.make("colav/Comau-v0", setting=setting)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert obs.shape == (24,) and obs.dtype == np.float64
    assert set(info) >= {"d_target", "clearance", "collided", "r_target", "r_action", "r_obstacle"}


def episode(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    states, rewards = [obs], []
    for a in actions:
        obs, r, terminated, truncated, _ = env.step(a)
        states.append(obs)
        rewards.append(r)
        if terminated or truncated:
            break
    return np.array(states), np.array(rewards)


def test_same_seed_same_episode_and_other_seeds_differ():
    env = colav.ComauEnv(setting="iv")
    actions = np.random.default_rng(0).uniform(-1, 1, (200, 6)).astype(np.float32)
    s1, r1 = episode(env, 5, actions)
    s2, r2 = episode(env, 5, actions)
    assert np.array_equal(s1, s2) and np.array_equal(r1, r2)
    s3, _ = episode(env, 6, actions)
    assert not np.array_equal(s1[0], s3[0]), "another seed draws another target and obstacle"
    # An unseeded reset draws its episode from the generator the last seed set.
    env.reset(seed=11)
    a, _ = env.reset()
    env.reset(seed=11)
    b, _ = env.reset()
    assert np.array_equal(a, b)


def test_an_episode_runs_to_its_time_limit_and_then_refuses_steps():
    env = colav.ComauEnv(setting="iv", **{"env.episode_steps": 7})
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(6))
    env.reset(seed=1)
    flags = [env.step(np.zeros(6))[3] for _ in range(7)]
    assert flags == [False] * 6 + [True]
    with pytest.raises(RuntimeError, match="episode is over"):
        env.step(np.zeros(6))


def test_the_backup_gate_is_off_unless_asked_for():
    """The environments step as colav's training does, behind the filter without the backup's
    gate; `safety.backup_steps` turns it on, and then it overrules an arm driven into the corner
    of its joint limits while setting v's adversary chases it."""
    corner = np.array([1.0, 1.0, -1.0, 0.0, 0.0, 0.0])

    def trajectory(**overrides):
        env = colav.ComauEnv(setting="v", **overrides)
        qs = []
        for seed in range(4):
            env.reset(seed=100 + seed)
            for _ in range(120):
                env.step(corner)
                qs.append(env.state()["q"])
        return qs

    default = trajectory()
    assert default == trajectory(**{"safety.backup_steps": 0})
    assert default != trajectory(**{"safety.backup_steps": 40})


def test_the_shield_is_off_unless_asked_for_and_then_brakes_for_a_person():
    """At a person's speed the shield, when asked for, brakes an arm that the obstacle
    pursues: the trajectory changes, and no step ends in contact with the arm moving."""
    sweep = np.array([0.8, -0.6, 0.7, 1.0, -1.0, 1.0])

    def run(**overrides):
        person = {"obstacle.speed": 2.0, "obstacle.behaviour": "pursue-nearest"}
        env = colav.ComauEnv(setting="iv", **{**person, **overrides})
        qs, moving_contacts = [], 0
        for seed in range(3):
            env.reset(seed=seed)
            for k in range(120):
                _, _, terminated, truncated, info = env.step(sweep * np.sin(0.1 * k))
                s = env.state()
                qs.append(s["q"])
                moving = max(abs(v) for v in s["qd"]) > 0
                moving_contacts += moving and info["clearance"] <= 1e-9
                if terminated or truncated:
                    break
        return qs, moving_contacts

    default, _ = run()
    assert default == run(**{"shield.enabled": False})[0]
    shielded, moving_contacts = run(**{"shield.enabled": True})
    assert shielded != default
    assert moving_contacts == 0


def test_the_trajectory_equals_the_trace_of_colav_baseline(cli, tmp_path):
    """Episodes 0 and 1 of `colav baseline --controller apf`, replayed from Python with the
    trace's own actions, give every traced quantity bit for bit; the Python controller chooses
    those actions to 1e-9."""
    trace = tmp_path / "apf.csv"
    cli("baseline", "--controller", "apf", "--setting", "v", "--episodes", 2, "--trace", trace)
    rows = read_trace(trace)
    # colav baseline's controller acts as published, without the safety filter.
    env = colav.ComauEnv(setting="v", **{"safety.enabled": False})
    apf = colav.controller("apf", setting="v")
    worst = 0.0
    for k in (0, 1):
        obs, _ = env.reset(seed=colav.episode_seed(colav.EVAL_SEED, k))
        steps = [r for r in rows if r["episode"] == k]
        assert len(steps) == env.episode_steps
        for row in steps:
            action = np.array([row[f"a{j}"] for j in range(1, 7)])
            worst = max(worst, np.abs(apf(obs) - action).max())
            obs, reward, _, _, info = env.step(action)
            s = env.state()
            assert s["q"] == [row[f"q{j}"] for j in range(1, 7)]
            assert s["qd"] == [row[f"qd{j}"] for j in range(1, 7)]
            for key, col in [("tip", "tip"), ("target", "target"), ("obstacle", "obst")]:
                assert s[key] == [row[f"{col}_{x}"] for x in "xyz"], key
            assert reward == row["reward"]
            assert info["d_target"] == row["d_target"]
            assert info["clearance"] == row["d_obstacle"]
            assert (info["r_target"], info["r_action"], info["r_obstacle"]) == (
                row["r_target"],
                row["r_action"],
                row["r_obstacle"],
            )
            assert info["collided"] == bool(row["collided"])
    assert worst < 1e-9, worst


def test_every_reward_equals_colav_own_behind_the_whole_safety_layer(cli, tmp_path):
    """The potential field behind the filter, the gate and the shield on setting v, replayed
    from Python with the trace's own actions: every reward is colav's own, the filter's
    correction cost included (Task::step charges safety.penalty times the squared
    correction; an environment that skipped it would train another task)."""
    trace = tmp_path / "apf-layer.csv"
    cli("baseline", "--controller", "apf", "--safety-filter", "--setting", "v",
        "--episodes", 2, "--trace", trace)
    rows = read_trace(trace)
    env = colav.ComauEnv(setting="v", **{"safety.backup_steps": 40, "shield.enabled": True})
    corrected = 0
    for k in (0, 1):
        env.reset(seed=colav.episode_seed(colav.EVAL_SEED, k))
        for row in [r for r in rows if r["episode"] == k]:
            action = np.array([row[f"a{j}"] for j in range(1, 7)])
            _, reward, _, _, info = env.step(action)
            assert env.state()["q"] == [row[f"q{j}"] for j in range(1, 7)]
            assert reward == row["reward"], (k, row["step"], reward, row["reward"])
            assert info["r_obstacle"] == row["r_obstacle"]
            corrected += row["changed_by"] == 1
    assert corrected > 0, "no step the filter corrected: the cost was never charged"


def test_a_residual_task_without_corrections_moves_as_the_potential_field(cli, tmp_path):
    """With env.residual = apf an action is a correction to the potential field's: zero
    corrections give `colav baseline --controller apf`'s episode, bit for bit, in the single
    and the vector environment."""
    trace = tmp_path / "apf.csv"
    cli("baseline", "--controller", "apf", "--setting", "v", "--episodes", 1, "--trace", trace)
    steps = [r for r in read_trace(trace) if r["episode"] == 0]
    unfiltered = {"env.residual": "apf", "safety.enabled": False}
    env = colav.ComauEnv(setting="v", overrides=unfiltered)
    env.reset(seed=colav.episode_seed(colav.EVAL_SEED, 0))
    vec = colav.ComauVectorEnv(1, setting="v", overrides=unfiltered)
    vec.reset(seed=[colav.episode_seed(colav.EVAL_SEED, 0)])
    for row in steps:
        obs, *_ = env.step(np.zeros(6))
        batch, *_ = vec.step(np.zeros((1, 6), dtype=vec.action_space.dtype))
        assert env.state()["q"] == [row[f"q{j}"] for j in range(1, 7)]
        assert np.array_equal(batch[0], obs.astype(batch.dtype))
    plain = colav.ComauEnv(setting="v", **{"safety.enabled": False})
    plain.reset(seed=colav.episode_seed(colav.EVAL_SEED, 0))
    plain.step(np.zeros(6))
    assert plain.state()["q"] != [steps[0][f"q{j}"] for j in range(1, 7)]


def test_overrides_change_the_task_by_the_names_set_takes():
    env = colav.ComauEnv(setting="iv", overrides={"env.episode_steps": 50, "reward.c2": 0.0})
    assert env.episode_steps == 50
    assert "episode_steps = 50" in env.config_toml
    env.reset(seed=2)
    _, _, _, _, info = env.step(np.ones(6))
    assert info["r_action"] == 0.0
    listed = colav.ComauEnv(setting="iv", overrides=["env.episode_steps=50"])
    assert listed.episode_steps == 50
    assert colav.ComauEnv(setting="iv", **{"obstacle.enabled": False}).state()["obstacle"] != [0, 0, 0]
