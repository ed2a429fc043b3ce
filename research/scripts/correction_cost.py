"""How much of colav's reward the Python environments left out before they stepped as
``Task::step`` (commit 4792a25): the safety filter's correction cost, ``safety.penalty`` times
the squared correction. It is measured as the reward of ``colav.ComauEnv`` minus that of a twin
with ``safety.penalty = 0`` on the same actions (the penalty changes the reward only), over 20
episodes each of uniform random actions and of the potential field, settings i and iv.

    target/py-venv/bin/python research/scripts/correction_cost.py

(target/py-venv is the virtual environment scripts/python-tests.sh sets up.)
"""

import numpy as np

import colav

EPISODES, SEED = 20, 12345

for setting in ["i", "iv"]:
    for who in ["uniform random actions", "potential field"]:
        env = colav.ComauEnv(setting=setting)
        free = colav.ComauEnv(setting=setting, **{"safety.penalty": 0.0})
        apf = colav.controller("apf", setting=setting)
        rng = np.random.default_rng(0)
        steps = charged = 0
        left_out = total = 0.0
        for k in range(EPISODES):
            seed = colav.episode_seed(SEED, k)
            obs, _ = env.reset(seed=seed)
            free.reset(seed=seed)
            done = False
            while not done:
                action = rng.uniform(-1, 1, 6) if who.startswith("uniform") else apf(obs)
                obs, reward, terminated, truncated, _ = env.step(action)
                _, reward_free, *_ = free.step(action)
                steps += 1
                charged += reward != reward_free
                left_out += reward_free - reward
                total += abs(reward_free)
                done = terminated or truncated
        print(f"setting {setting}, {who}: steps charged {charged / steps:.3f}, "
              f"the cost {left_out / total:.3f} of the summed |reward|")
