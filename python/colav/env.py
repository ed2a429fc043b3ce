"""``colav/Comau-v0``: one COMAU SMART3-S2 arm, a target and a moving obstacle."""

import gymnasium
import numpy as np
from gymnasium import spaces

from . import _colav
from .overrides import override_texts


def observation_space():
    """The 24-value state (docs/design.md section 3): q/pi, qdot/bound, tip, (target - tip)/0.25,
    obstacle centre, obstacle velocity/0.5; float64, as the simulator computes it."""
    return spaces.Box(-np.inf, np.inf, (_colav.OBS_DIM,), np.float64)


def action_space():
    """One normalised target velocity per joint; beyond [-1, 1] the arm clips."""
    return spaces.Box(-1.0, 1.0, (_colav.ACT_DIM,), np.float32)


class ComauEnv(gymnasium.Env):
    """The COMAU reaching task with a moving obstacle, stepped by colav's Rust simulator.

    ``setting`` is i..v (``colav train-sync --setting``); ``overrides`` (a mapping or a list of
    ``"section.key=value"``) and keyword arguments named ``section.key`` change the
    configuration exactly as ``--set`` does, validated with the same messages.

    ``reset(seed=s)`` starts episode ``s``: episode k of ``colav eval`` is
    ``reset(seed=colav.episode_seed(colav.EVAL_SEED, k))``. Without a seed, the episode seed is
    drawn from the environment's generator. The reward is the task's, unscaled (colav's learner
    multiplies it by ``reward_scale``). ``info`` has the tip-target distance ``d_target``, the
    arm's ``clearance`` from the obstacle, ``d_floor``, ``collided``, the three reward terms
    ``r_target``, ``r_action``, ``r_obstacle``, the ``episode_seed``, the normalised ``command``
    the arm took and which stage of the safety layer changed it (``intervention``: ``none``,
    ``filter``, ``gate``, ``limits``, ``evade`` or ``brake``).
    """

    metadata = {"render_modes": []}

    def __init__(self, setting="iv", overrides=None, **more):
        self._core = _colav.Env(setting, override_texts(overrides, more))
        self.setting = setting
        self.observation_space = observation_space()
        self.action_space = action_space()

    @property
    def episode_steps(self):
        """Steps per episode (the episode is truncated after them)."""
        return self._core.episode_steps

    @property
    def dt(self):
        """Control period, seconds."""
        return self._core.dt

    @property
    def reward_scale(self):
        """``reward.scale``: what colav's learner multiplies rewards by."""
        return self._core.reward_scale

    @property
    def config_toml(self):
        """The full configuration this environment runs, as TOML."""
        return self._core.config_toml

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        episode = seed if seed is not None else int(self.np_random.integers(0, 2**63))
        return self._core.reset(episode)

    def step(self, action):
        return self._core.step(action)

    def state(self):
        """The simulator's state in physical units (joints, tip, target, obstacle)."""
        return self._core.state()
