"""Evaluations, models, controllers and replay files from Python give what the colav binary
gives for them."""

import json

import numpy as np
import pytest
from conftest import read_trace

import colav

METRICS = ["collision_rate", "obstacle_collision_rate", "floor_collision_rate", "reach_rate",
           "clean_reach_rate"]
MEASURES = ["time_on_target", "mean_final_distance", "mean_return", "moving_contact_rate",
            "rest_contact_rate", "max_contact_speed", "braking_share"]


@pytest.mark.parametrize("setting", ["iv", "v"])
def test_evaluating_the_python_apf_gives_colav_baselines_metrics(cli, setting):
    cli = json.loads(cli("baseline", "--controller", "apf", "--setting", setting, "--json"))
    py = colav.evaluate(colav.controller("apf", setting=setting), setting=setting)
    assert (py["episodes"], py["seed"]) == (100, colav.EVAL_SEED)
    for key in METRICS:
        assert py[key] == cli[key], key
    # The controller sees the state vector, not the simulator: equal to ~1e-15 per action.
    for key in MEASURES:
        assert py[key] == pytest.approx(cli[key], rel=1e-9, abs=1e-12), key
    for key in ["min", "p05", "median", "mean", "max"]:
        assert py["min_clearance"][key] == pytest.approx(cli["min_clearance"][key], abs=1e-9)
    if setting == "v":
        assert py["collision_rate"] > 0, "the adversary catches the potential field sometimes"


def test_the_python_apf_acts_with_the_configured_gains(cli):
    tuned = {"controllers.apf_eta": 0.002, "controllers.apf_influence": 0.3}
    sets = [w for k, v in tuned.items() for w in ("--set", f"{k}={v}")]
    want = json.loads(cli("baseline", "--controller", "apf", "--setting", "v", "--episodes", 10, *sets, "--json"))
    default = colav.evaluate(colav.controller("apf", setting="v"), setting="v", episodes=10)
    py = colav.evaluate(colav.controller("apf", setting="v", overrides=tuned), setting="v", episodes=10)
    assert py["mean_final_distance"] == pytest.approx(want["mean_final_distance"], rel=1e-9)
    assert py["mean_final_distance"] != pytest.approx(default["mean_final_distance"], rel=1e-6)
    with pytest.raises(ValueError, match="controllers.apf_min_clearance"):
        colav.controller("apf", overrides={"controllers.apf_min_clearance": 0.5})


def test_a_controller_is_refused_as_the_policy_of_a_residual_task():
    residual = {"env.residual": "apf"}
    with pytest.raises(ValueError, match="acts alone, but env.residual = apf"):
        colav.evaluate(colav.controller("apf"), episodes=1, overrides=residual)
    # A policy of the residual task's own (here: no correction) is evaluated as before; it acts
    # behind the safety filter unless that is off, and the controller alone acts without it.
    unfiltered = {**residual, "safety.enabled": False}
    zero = colav.evaluate(lambda obs: np.zeros(6), episodes=3, overrides=unfiltered)
    alone = colav.evaluate(colav.controller("apf"), episodes=3)
    assert zero["collision_rate"] == alone["collision_rate"]
    assert zero["mean_final_distance"] == pytest.approx(alone["mean_final_distance"], abs=1e-9)


def test_a_behaviour_is_evaluated_as_colav_eval_suite_evaluates_it(cli):
    want = json.loads(cli("baseline", "--controller", "apf", "--set", "obstacle.behaviour=pursue-tip", "--episodes", 5, "--json"))
    got = colav.evaluate(colav.controller("apf"), episodes=5, behaviour="pursue-tip")
    assert got["collision_rate"] == want["collision_rate"] and got["min_clearance"] == want["min_clearance"]
    setting = colav.evaluate(colav.controller("apf"), episodes=5)
    assert setting["min_clearance"] != got["min_clearance"], "the behaviour moved the obstacle"
    with pytest.raises(ValueError, match="pursue-nearest"):
        colav.evaluate(colav.controller("apf"), episodes=1, behaviour="chase")


def test_a_lambda_around_the_controller_is_the_same_policy():
    apf = colav.controller("apf")
    a = colav.evaluate(apf, episodes=5, seed=7, per_episode=True)
    # A controller acts without the safety filter, as in colav baseline; any other callable
    # acts behind it unless it is turned off.
    b = colav.evaluate(lambda obs: apf(obs), episodes=5, seed=7, per_episode=True, **{"safety.enabled": False})
    assert a["per_episode"] == b["per_episode"]
    assert [e["seed"] for e in a["per_episode"]] == [colav.episode_seed(7, k) for k in range(5)]


def test_a_trained_model_acts_in_python_as_in_colav_eval(cli, tmp_path, trained):
    model, overrides = trained
    trace = tmp_path / "eval.csv"
    cli("eval", "--model", model, "--episodes", 2, "--trace", trace)
    rows = read_trace(trace)
    policy = colav.Policy.load(model)
    assert (policy.obs_dim, policy.act_dim, policy.weights) == (24, 6, "average")
    assert policy.metadata["state"] == colav.STATE_LAYOUT
    # colav eval runs the backup's gate and the shield, which the Python environments leave off
    # unless asked.
    asked = {"safety.backup_steps": 40, "shield.enabled": True}
    env = colav.ComauEnv(setting="iv", overrides={**overrides, **asked})
    moved = 0
    for k in (0, 1):
        obs, _ = env.reset(seed=colav.episode_seed(colav.EVAL_SEED, k))
        for row in [r for r in rows if r["episode"] == k]:
            action = policy(obs)
            assert action.dtype == np.float32
            assert list(action.astype(np.float64)) == [row[f"a{j}"] for j in range(1, 7)]
            moved += np.abs(action).max() > 1e-3
            obs, *_ = env.step(action)
            assert env.state()["q"] == [row[f"q{j}"] for j in range(1, 7)]
    assert moved > 0, "the policy acts (a zero policy would match any zero trace)"


def test_evaluating_a_model_from_python_equals_colav_eval(cli, trained):
    model, overrides = trained
    cli = json.loads(cli("eval", "--model", model, "--episodes", 20, "--json"))
    py = colav.evaluate(colav.Policy.load(model), episodes=20, overrides=overrides)
    for key in METRICS + MEASURES:
        assert py[key] == cli[key], key
    assert py["min_clearance"] == cli["min_clearance"]
    assert py["min_separation_margin"] == cli["min_separation_margin"]


def test_policies_act_on_batches_and_each_weight_set_is_its_own(trained):
    model, _ = trained
    states = np.random.default_rng(1).normal(size=(9, 24))
    policy = colav.Policy.load(model)
    batch = policy(states)
    assert batch.shape == (9, 6)
    assert np.array_equal(batch, np.stack([policy(s) for s in states]))
    online = colav.Policy.load(model, weights="online")
    assert not np.array_equal(online(states), batch), "averaged and online weights differ"
    with pytest.raises(ValueError, match="unknown weights"):
        colav.Policy.load(model, weights="best")


def test_a_replay_file_loads_as_the_transitions_it_holds(cli, tmp_path):
    path = tmp_path / "demos.safetensors"
    trace = tmp_path / "demos.csv"
    cli(
        "baseline", "--controller", "apf", "--setting", "iv", "--episodes", 2,
        "--export-replay", path, "--trace", trace, "--set", "env.episode_steps=20", "--seed", 77,
    )
    replay = colav.load_replay(path)
    assert replay["obs"].shape == (40, 24) and replay["obs"].dtype == np.float32
    assert replay["action"].shape == (40, 6) and replay["next_obs"].shape == (40, 24)
    assert replay["reward"].shape == (40,) and replay["terminal"].dtype == bool
    assert not replay["terminal"].any()
    assert replay["demo"].dtype == bool and replay["demo"].all(), "a controller's are demonstrations"
    rows = read_trace(trace)
    scale = colav.ComauEnv().reward_scale
    expected = np.array([r["reward"] for r in rows], dtype=np.float32) * np.float32(scale)
    assert np.allclose(replay["reward"], expected, rtol=1e-6)
    # Each transition's next state is the state of the next transition within an episode.
    assert np.array_equal(replay["next_obs"][:19], replay["obs"][1:20])
    # The demonstrations are episodes 0 and 1 of the set seeded by --seed.
    env = colav.ComauEnv(setting="iv", **{"env.episode_steps": 20})
    for k in (0, 1):
        first, _ = env.reset(seed=colav.episode_seed(77, k))
        assert np.array_equal(replay["obs"][20 * k], first.astype(np.float32)), k


def _edit_safetensors(src, dst, tensor=None, metadata=None):
    """Copies a safetensors file, a NaN written into `tensor`'s first value, or `metadata`
    entries replaced (the same-length header rewritten in place)."""
    import struct

    data = bytearray(open(src, "rb").read())
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + n])
    if tensor is not None:
        start = 8 + n + header[tensor]["data_offsets"][0]
        data[start : start + 4] = struct.pack("<f", float("nan"))
    if metadata is not None:
        header["__metadata__"].update(metadata)
        text = json.dumps(header).encode()
        data = bytearray(struct.pack("<Q", len(text))) + text + data[8 + n :]
    open(dst, "wb").write(bytes(data))


def test_a_model_with_a_nan_weight_or_a_broken_configuration_is_refused_as_the_cli_does(colav_bin, tmp_path, trained):
    import subprocess

    def cli(*args):
        return subprocess.run([colav_bin, *map(str, args)], capture_output=True, text=True)

    model, _ = trained
    nan = tmp_path / "nan.safetensors"
    _edit_safetensors(model, nan, tensor="average.l2.weight")
    with pytest.raises(ValueError, match="average.l2.weight"):
        colav.Policy.load(nan)
    p = cli("eval", "--model", nan, "--episodes", 1)
    assert p.returncode != 0 and "average.l2.weight" in p.stderr, p.stderr
    broken = tmp_path / "broken.safetensors"
    _edit_safetensors(model, broken, metadata={"config": "[naf]\nhidden = 'many'\n"})
    with pytest.raises(ValueError, match="configuration|metadata"):
        colav.Policy.load(broken)
    p = cli("eval", "--model", broken, "--episodes", 1)
    assert p.returncode != 0, p.stdout
