"""colav from Python: the COMAU SMART3-S2 whole-arm collision-avoidance task as a Gymnasium
environment (``gymnasium.make("colav/Comau-v0", setting="iv")``), N copies stepped in Rust
(``gymnasium.make_vec("colav/Comau-v0", num_envs=N, vectorization_mode="vector_entry_point")``),
colav's evaluation episodes for any policy (``colav.evaluate``), trained models
(``colav.Policy.load``), the classic controllers (``colav.controller``), replay files
(``colav.load_replay``), and colav's safety layer for any controller (``colav.SafetyLayer``).

The simulator, the evaluation and the models are colav's own Rust code, so an episode here is
the episode ``colav eval`` and ``colav baseline`` run, bit for bit.
"""

import gymnasium

from ._colav import (
    ACT_DIM,
    EVAL_EPISODES,
    EVAL_SEED,
    OBS_DIM,
    STATE_LAYOUT,
    Policy,
    episode_seed,
)
from .env import ComauEnv
from .evaluation import HELD_OUT_SEED, controller, evaluate, load_replay
from .safety import SafetyLayer
from .vector import ComauVectorEnv

__all__ = [
    "ACT_DIM",
    "EVAL_EPISODES",
    "EVAL_SEED",
    "HELD_OUT_SEED",
    "OBS_DIM",
    "STATE_LAYOUT",
    "ComauEnv",
    "ComauVectorEnv",
    "Policy",
    "SafetyLayer",
    "controller",
    "episode_seed",
    "evaluate",
    "load_replay",
]

ENV_ID = "colav/Comau-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="colav.env:ComauEnv",
        vector_entry_point="colav.vector:ComauVectorEnv",
    )
