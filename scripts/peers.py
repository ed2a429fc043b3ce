"""One Stable-Baselines3 training on the colav COMAU task, evaluated with colav.evaluate.

Trains ``--algo`` (sac or td3) with ``--hparams`` (defaults: SB3's own; zoo: rl-baselines3-zoo's
tuned values for ReacherBulletEnv-v0, the arm-reaching task of its benchmark) on
``colav/Comau-v0`` for ``--steps`` environment steps (the paper's budget: 650 x 360 =
234,000), then scores the deterministic policy on the 100 evaluation episodes ``colav eval``
uses and on 100 held-out ones. Rewards are scaled by ``reward.scale`` as colav's learner scales
them; the observation and episodes are the task's own. Writes ``result.json`` and the model into
``--out``. Run by scripts/peers.sh, which sets up the virtual environment this needs.
"""

import argparse
import json
import time
from pathlib import Path

import gymnasium
import numpy as np
import torch
from stable_baselines3 import SAC, TD3
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import NormalActionNoise

import colav
from peers_report import summary

# rl-baselines3-zoo, hyperparams/sac.yml (ReacherBulletEnv-v0 = the pybullet defaults) and
# hyperparams/td3.yml (ReacherBulletEnv-v0; its TimeFeatureWrapper is left out: the state
# carries no time, as NAF's does not).
ZOO = {
    "sac": dict(
        learning_rate=7.3e-4, buffer_size=300_000, batch_size=256, ent_coef="auto", gamma=0.98,
        tau=0.02, train_freq=8, gradient_steps=8, learning_starts=10_000, use_sde=True,
        policy_kwargs=dict(log_std_init=-3, net_arch=[400, 300]),
    ),
    "td3": dict(
        gamma=0.99, buffer_size=1_000_000, learning_starts=10_000, batch_size=100,
        learning_rate=1e-3, train_freq=1000, gradient_steps=1000,
        policy_kwargs=dict(net_arch=[400, 300]),
    ),
}


def make_env(setting):
    env = colav.ComauEnv(setting=setting)
    scale = env.reward_scale
    return gymnasium.wrappers.TransformReward(env, lambda r: r * scale)


def build(algo, hparams, env, seed):
    kwargs = dict(ZOO[algo]) if hparams == "zoo" else {}
    if algo == "td3":
        noise = 0.1  # the zoo's normal noise; SB3's TD3 default has none
        kwargs["action_noise"] = NormalActionNoise(np.zeros(6), noise * np.ones(6))
    cls = {"sac": SAC, "td3": TD3}[algo]
    return cls("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **kwargs)


class Progress(BaseCallback):
    """A line every tenth of the budget (an SB3 training takes an hour here), flushed."""

    def __init__(self, steps):
        super().__init__()
        self.every, self.start = max(steps // 10, 1), time.perf_counter()

    def _on_step(self):
        if self.num_timesteps % self.every == 0:
            print(f"{self.num_timesteps} steps, {time.perf_counter() - self.start:.0f} s", flush=True)
        return True


def evaluate(model, setting, seed):
    def policy(obs):
        return model.predict(obs, deterministic=True)[0]

    return summary(colav.evaluate(policy, setting=setting, seed=seed, name=f"sb3-{model.__class__.__name__}"))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algo", choices=["sac", "td3"], required=True)
    p.add_argument("--hparams", choices=["defaults", "zoo"], default="defaults")
    p.add_argument("--setting", default="iv")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=650 * 360)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    torch.set_num_threads(1)  # one training per core, as colav's are measured
    args.out.mkdir(parents=True, exist_ok=True)
    model = build(args.algo, args.hparams, make_env(args.setting), args.seed)
    start, cpu = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=args.steps, progress_bar=False, callback=Progress(args.steps))
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
    model.save(args.out / "model")
    result = {
        "agent": f"SB3 {args.algo.upper()} ({args.hparams})",
        "algo": args.algo, "hparams": args.hparams, "setting": args.setting, "seed": args.seed,
        "steps": args.steps, "train_seconds": round(seconds, 1), "train_cpu_seconds": round(cpu, 1),
        "eval": evaluate(model, args.setting, colav.EVAL_SEED),
        "held_out": evaluate(model, args.setting, colav.HELD_OUT_SEED),
        "versions": {"stable_baselines3": __import__("stable_baselines3").__version__,
                     "torch": torch.__version__},
    }
    (args.out / "result.json").write_text(json.dumps(result, indent=2))
    e = result["eval"]
    print(f"{result['agent']} {args.setting} seed {args.seed}: {seconds:.0f} s, "
          f"collision {e['collision_rate']:.2f}, reach {e['reach_rate']:.2f}")


if __name__ == "__main__":
    main()
