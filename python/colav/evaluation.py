"""colav's evaluation episodes, controllers and replay files for Python code."""

import json

from . import _colav
from .overrides import override_texts

#: The episode set the README's held-out results use (``colav eval --seed 2000000``): other
#: episodes than the ``EVAL_SEED`` ones that training's curves and stop decisions look at.
HELD_OUT_SEED = 2_000_000


def evaluate(
    policy,
    setting="iv",
    episodes=None,
    seed=None,
    overrides=None,
    per_episode=False,
    name=None,
    behaviour=None,
    **more,
):
    """Runs ``policy``, any callable from a float64 state of shape (24,) to an action of shape
    (6,), on the evaluation episodes ``colav eval`` runs: episode k is reset from
    ``episode_seed(seed, k)``, ``seed`` defaults to ``EVAL_SEED`` and ``episodes`` to 100.
    Returns ``colav eval --json``'s report as a dict: ``collision_rate``, ``reach_rate``,
    ``clean_reach_rate`` (on target at the end of an episode without a collision),
    ``time_on_target``, ``mean_final_distance``, ``min_clearance`` (min, p05, median, mean,
    max), ``mean_return``, the standard's measures (``moving_contact_rate``, contacts while the
    arm moves; ``rest_contact_rate``; ``max_contact_speed``; ``min_separation_margin`` over
    ISO's S_p; ``braking_share``, the steps the shield braked), and with ``per_episode=True``
    every episode's statistics.
    ``behaviour`` names an obstacle behaviour of ``colav eval --suite`` ("pursue-tip",
    "loiter", ...; ``obstacle.behaviour``). Every agent acts behind the safety layer of the
    ``[safety]`` and ``[shield]`` sections (filter, gate, shield), as in ``colav eval``; a
    ``controller`` acts as published, as in ``colav baseline``, unless ``safety.enabled`` is
    set for it."""
    label = name if name is not None else getattr(policy, "__name__", type(policy).__name__)
    texts = override_texts(overrides, more)
    if behaviour is not None:
        texts.append(f"obstacle.behaviour={behaviour}")
    text = _colav.evaluate(policy, setting, episodes, seed, texts, str(label), per_episode)
    return json.loads(text)


def controller(name, setting="iv", overrides=None, **more):
    """The classic controller ``name`` ("straight" or "apf", as ``colav baseline --controller``
    takes it) as a callable on states: it decodes the arm's pose, the target and the obstacle
    from the state and acts as ``colav baseline`` does (actions agree to about 1e-15)."""
    return _colav.Controller(name, setting, override_texts(overrides, more))


def load_replay(path):
    """A replay file as NumPy arrays, oldest transition first: ``obs``, ``action``,
    ``reward`` (as stored: scaled by ``metadata['reward_scale']``), ``next_obs``,
    ``terminal`` and the file's ``metadata``."""
    return _colav.load_replay(str(path))
