"""N copies of ``colav/Comau-v0`` stepped together in Rust, with Gymnasium's vector API."""

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _colav
from .env import action_space, observation_space
from .overrides import override_texts


class ComauVectorEnv(VectorEnv):
    """``num_envs`` COMAU environments in one Rust object (no Python per environment), stepped
    on ``threads`` threads with the interpreter's lock released. Autoreset is Gymnasium's
    default, next step: the step after an episode ends returns the new episode's first state
    with reward 0 and ignores that environment's action.

    ``reset(seed=s)`` starts environment i on the episode ``ComauEnv.reset(seed=s + i)``
    starts (a list gives each its seed); its later episodes follow ``episode_seed(s + i, k)``.
    ``info`` holds ``d_target``, ``clearance`` and ``collided`` per environment.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs, setting="iv", overrides=None, threads=1, **more):
        self._core = _colav.VecEnv(num_envs, setting, override_texts(overrides, more), threads)
        self.num_envs = num_envs
        self.setting = setting
        self.single_observation_space = observation_space()
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

    def reset(self, *, seed=None, options=None):
        if seed is None:
            seeds = [int(s) for s in self.np_random.integers(0, 2**63, self.num_envs)]
        elif isinstance(seed, (int, np.integer)):
            self._np_random, self._np_random_seed = np.random.default_rng(seed), int(seed)
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = [int(s) for s in seed]
        return self._core.reset(seeds), {}

    def step(self, actions):
        obs, reward, terminated, truncated, d_target, clearance, collided = self._core.step(actions)
        every = np.ones(self.num_envs, dtype=bool)
        info = {
            "d_target": d_target,
            "_d_target": every,
            "clearance": clearance,
            "_clearance": every,
            "collided": collided,
            "_collided": every,
        }
        return obs, reward, terminated, truncated, info
