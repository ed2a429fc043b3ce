"""colav.SafetyLayer decides as colav's own step does, for any controller."""

import tomllib

import numpy as np
import pytest

import colav

# Setting v at person speed, the gate and the shield on, the shield's latency 0: the sensed
# centre is then the obstacle's centre now, which is what the layer is told here.
SCENE = {"safety.backup_steps": 40, "shield.enabled": True, "shield.latency": 0.0,
         "obstacle.speed": 2.0}


@pytest.mark.parametrize("behaviour", ["pursue-nearest", "adversary"])
def test_the_layer_sends_what_the_environment_sends_bit_for_bit(behaviour):
    scene = {**SCENE, "obstacle.behaviour": behaviour}
    env = colav.ComauEnv(setting="v", overrides=scene)
    layer = colav.SafetyLayer(setting="v", overrides=scene)
    apf = colav.controller("apf", setting="v", overrides=scene)
    bound = np.array(tomllib.loads(layer.config_toml)["env"]["velocity_bound"])
    rng = np.random.default_rng(3)
    seen = set()
    for episode in range(2):
        obs, _ = env.reset(seed=episode)
        for step in range(150):
            a = apf(obs) if step % 3 else rng.uniform(-1.5, 1.5, 6)
            s = env.state()
            safe = layer.decide(s["q"], s["qd"], a, obstacle=s["obstacle"],
                                obstacle_velocity=s["obstacle_velocity"], age=0.0)
            obs, _, terminated, truncated, info = env.step(a)
            assert list(safe["command"]) == info["command"], (episode, step)
            assert safe["intervention"] == info["intervention"], (episode, step)
            assert np.array_equal(safe["joint_velocity"], safe["command"] * bound)
            seen.add(info["intervention"])
            if terminated or truncated:
                break
    assert {"filter", "brake"} <= seen, seen


def test_a_lost_track_brakes_and_bad_input_is_refused():
    layer = colav.SafetyLayer()
    home = [0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.0]
    lost = layer.decide(home, [0.3] * 6, [0.5] * 6)
    assert lost["intervention"] == "brake" and not lost["command"].any()
    far = layer.decide(home, [0.0] * 6, [0.5, 0, 0, 0, 0, 3.0], obstacle=[2.0, 1.0, 1.0], age=0.05)
    assert list(far["command"]) == [0.5, 0, 0, 0, 0, 1.0]
    with pytest.raises(ValueError, match="outside joint 3's limits"):
        layer.decide([0.0, 1.5, 4.0, 0, 0, 0], [0.0] * 6, [0.0] * 6, obstacle=[2.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="age"):
        layer.decide(home, [0.0] * 6, [0.0] * 6, obstacle=[2.0, 1.0, 1.0], age=-1.0)
    with pytest.raises(ValueError, match="obstacle must have shape"):
        layer.decide(home, [0.0] * 6, [0.0] * 6, obstacle=[2.0, 1.0])
    with pytest.raises(ValueError, match="shield.latency"):
        colav.SafetyLayer(overrides={"shield.latency": -1.0})
