"""Bad input from Python raises a Python exception that says what is wrong; nothing crashes."""

import numpy as np
import pytest

import colav


@pytest.fixture
def env():
    e = colav.ComauEnv(setting="iv")
    e.reset(seed=0)
    return e


@pytest.mark.parametrize(
    "action, error, text",
    [
        (np.zeros(5), ValueError, r"shape \[6\], got \[5\]"),
        (np.zeros((2, 6)), ValueError, r"shape \[6\], got \[2, 6\]"),
        (np.zeros(6, dtype=np.int64), TypeError, "float32 or float64 array, got dtype int64"),
        (np.zeros(6, dtype=bool), TypeError, "got dtype bool"),
        (np.array([0, 0, np.nan, 0, 0, 0]), ValueError, "entry 2 is NaN"),
        (np.array([0, 0, 0, 0, 0, np.inf], dtype=np.float32), ValueError, "entry 5 is inf"),
        ("fast", TypeError, "got str"),
        (None, TypeError, "got NoneType"),
        ([0.0] * 7, ValueError, r"got \[7\]"),
    ],
)
def test_bad_actions_raise(env, action, error, text):
    with pytest.raises(error, match=text):
        env.step(action)
    env.step([0.0] * 6)  # the environment is still usable


@pytest.mark.parametrize(
    "kwargs, text",
    [
        ({"overrides": {"reward.c9": 1}}, r"unknown key `c9` in \[reward\]"),
        ({"overrides": {"rewards.c2": 1}}, "unknown section `rewards`"),
        ({"overrides": {"reward.c2": -1}}, r"`reward.c2` = -1.0 is invalid: must be >= 0"),
        ({"overrides": {"env.dt": 0}}, "`env.dt`"),
        ({"overrides": {"env.episode_steps": "many"}}, "env.episode_steps"),
        ({"overrides": ["reward.c2"]}, "expected section.key=value"),
        ({"setting": "vi"}, "unknown setting `vi`"),
        ({"overrides": {"env.kind": "pendulum"}}, "COMAU task only"),
    ],
)
def test_bad_configuration_raises_value_error(kwargs, text):
    with pytest.raises(ValueError, match=text):
        colav.ComauEnv(**kwargs)


def test_override_names_without_a_section_are_refused():
    with pytest.raises(TypeError, match="section.key"):
        colav.ComauEnv(setting="iv", episode_steps=10)


def test_several_invalid_fields_are_all_named():
    with pytest.raises(ValueError) as e:
        colav.ComauEnv(overrides={"reward.c2": -1, "reward.c3": -2})
    assert "reward.c2" in str(e.value) and "reward.c3" in str(e.value)


def test_model_and_replay_files_that_are_missing_or_not_colav_files(tmp_path):
    missing = tmp_path / "none.safetensors"
    with pytest.raises(OSError, match="none.safetensors"):
        colav.Policy.load(missing)
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"not a safetensors file")
    with pytest.raises(ValueError, match="junk.safetensors"):
        colav.Policy.load(junk)
    with pytest.raises(ValueError, match="junk.safetensors"):
        colav.load_replay(junk)
    with pytest.raises(OSError, match="none.safetensors"):
        colav.load_replay(missing)


def test_policies_that_misbehave_in_an_evaluation():
    with pytest.raises(TypeError, match="callable"):
        colav.evaluate(42, episodes=1)
    with pytest.raises(ValueError, match=r"the policy's action must have shape \[6\]"):
        colav.evaluate(lambda obs: np.zeros(3), episodes=1)
    with pytest.raises(ValueError, match="entry 0 is NaN"):
        colav.evaluate(lambda obs: np.full(6, np.nan), episodes=1)

    def raises(obs):
        raise KeyError("the policy's own error")

    with pytest.raises(KeyError, match="the policy's own error"):
        colav.evaluate(raises, episodes=1)
    with pytest.raises(ValueError, match="episodes must be >= 1"):
        colav.evaluate(colav.controller("apf"), episodes=0)


def test_controllers_and_policies_check_state_shapes(tmp_path):
    apf = colav.controller("apf")
    with pytest.raises(ValueError, match=r"shape \(24,\) or \(N, 24\)"):
        apf(np.zeros(23))
    with pytest.raises(ValueError, match="unknown controller `pid`"):
        colav.controller("pid")
