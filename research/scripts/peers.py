"""One Stable-Baselines3 training on the colav COMAU task, evaluated with colav.evaluate.

Trains ``--algo`` (sac or td3) with ``--hparams`` (defaults: SB3's own; zoo: rl-baselines3-zoo's
tuned values for ReacherBulletEnv-v0, the arm-reaching task of its benchmark) on
``colav/Comau-v0`` for ``--steps`` environment steps (the paper's budget: 650 x 360 =
234,000), then scores the deterministic policy on the 100 evaluation episodes ``colav eval``
uses and on 100 held-out ones. Rewards are scaled by ``reward.scale`` as colav's learner scales
them; the observation and episodes are the task's own. Writes ``result.json`` and the model into
``--out``, with a checkpoint every tenth of the budget from which a rerun with the same
``--out`` resumes. Run by research/scripts/peers.sh, which sets up the virtual environment this needs.
"""

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import gymnasium
import numpy as np
import torch
from stable_baselines3 import SAC, TD3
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

ALGOS = {"sac": SAC, "td3": TD3}


def make_env(setting):
    env = colav.ComauEnv(setting=setting)
    scale = env.reward_scale
    return gymnasium.wrappers.TransformReward(env, lambda r: r * scale)


def build(algo, hparams, env, seed):
    kwargs = dict(ZOO[algo]) if hparams == "zoo" else {}
    if algo == "td3":
        noise = 0.1  # the zoo's normal noise; SB3's TD3 default has none
        kwargs["action_noise"] = NormalActionNoise(np.zeros(6), noise * np.ones(6))
    return ALGOS[algo]("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **kwargs)


def load_checkpoint(algo, checkpoint, env):
    """The model and replay buffer a checkpoint directory holds (save_checkpoint's)."""
    model = ALGOS[algo].load(checkpoint / "model.zip", env=env, device="cpu")
    model.load_replay_buffer(checkpoint / "replay.pkl")
    return model


def run_key(args):
    """What a checkpoint must match to be resumed: the same training, asked for again."""
    return {k: getattr(args, k) for k in ("algo", "hparams", "setting", "seed", "steps", "threads")}


def save_checkpoint(model, args, seconds, cpu):
    """The model, its replay buffer and the time spent, in out/checkpoint, which is replaced whole
    (an interrupted save leaves the previous checkpoint, in checkpoint or checkpoint.old)."""
    out = args.out
    new, cur, old = out / "checkpoint.new", out / "checkpoint", out / "checkpoint.old"
    shutil.rmtree(new, ignore_errors=True)
    new.mkdir()
    model.save(new / "model.zip")
    model.save_replay_buffer(new / "replay.pkl")
    progress = {"run": run_key(args), "seconds": seconds, "cpu_seconds": cpu}
    (new / "progress.json").write_text(json.dumps(progress))
    if cur.exists():
        shutil.rmtree(old, ignore_errors=True)
        cur.rename(old)
    new.rename(cur)
    shutil.rmtree(old, ignore_errors=True)


def resume(args, env):
    """The model, replay buffer and time of the last checkpoint in ``args.out``, or None; exits
    with a message if that checkpoint is of another training. The resumed run is reseeded from
    the seed and the step count (the generators' states are not saved), so it is a run of the
    same budget and schedule, not the bit-identical continuation."""
    out = args.out
    found = [d for d in (out / "checkpoint", out / "checkpoint.old") if (d / "progress.json").exists()]
    if not found:
        return None
    done = json.loads((found[0] / "progress.json").read_text())
    # Checkpoints of the first resumable runs (17 Dec) do not name their training; those made
    # before --threads (21 Dec) do not name their thread count, which was always one.
    if {"threads": 1, **done.get("run", run_key(args))} != run_key(args):
        sys.exit(f"{found[0]} is a checkpoint of {done.get('run')}, not of {run_key(args)}: "
                 "resume it with those arguments, or give another --out")
    model = load_checkpoint(args.algo, found[0], env)
    model.set_random_seed(args.seed + model.num_timesteps)
    return model, done


def train(args, env):
    """Trains to ``args.steps`` in tenths, a checkpoint after each, resuming from the last one;
    returns the model and the wall-clock and CPU seconds of training."""
    resumed = resume(args, env)
    if resumed:
        model, done = resumed
        print(f"resuming at {model.num_timesteps} steps ({done['seconds']:.0f} s)", flush=True)
    else:
        model, done = build(args.algo, args.hparams, env, args.seed), {"seconds": 0.0, "cpu_seconds": 0.0}
    seconds, cpu = done["seconds"], done["cpu_seconds"]
    every = max(args.steps // 10, 1)
    while model.num_timesteps < args.steps:
        target = min((model.num_timesteps // every + 1) * every, args.steps)
        start, cpu_start = time.perf_counter(), time.process_time()
        # A training whose train_freq does not divide a tenth collects past it: the next tenth
        # is shorter, so the schedule is the one of a single learn() call.
        model.learn(total_timesteps=target - model.num_timesteps, reset_num_timesteps=False)
        seconds += time.perf_counter() - start
        cpu += time.process_time() - cpu_start
        save_checkpoint(model, args, seconds, cpu)
        print(f"{model.num_timesteps} steps, {seconds:.0f} s", flush=True)
    return model, seconds, cpu


def evaluate(model, setting, seed):
    def policy(obs):
        return model.predict(obs, deterministic=True)[0]

    return summary(colav.evaluate(policy, setting=setting, seed=seed, name=f"sb3-{model.__class__.__name__}"))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algo", choices=sorted(ALGOS), required=True)
    p.add_argument("--hparams", choices=["defaults", "zoo"], default="defaults")
    p.add_argument("--setting", default="iv")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=650 * 360)
    p.add_argument("--threads", type=int, default=1, help="torch threads (1: one training per core)")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    if args.threads < 1:
        sys.exit(f"--threads must be at least 1, not {args.threads}")
    torch.set_num_threads(args.threads)
    args.out.mkdir(parents=True, exist_ok=True)
    model, seconds, cpu = train(args, make_env(args.setting))
    model.save(args.out / "model")
    result = {
        "agent": f"SB3 {args.algo.upper()} ({args.hparams})",
        "algo": args.algo, "hparams": args.hparams, "setting": args.setting, "seed": args.seed,
        "steps": args.steps, "torch_threads": args.threads,
        "train_seconds": round(seconds, 1), "train_cpu_seconds": round(cpu, 1),
        "eval": evaluate(model, args.setting, colav.EVAL_SEED),
        "held_out": evaluate(model, args.setting, colav.HELD_OUT_SEED),
        "versions": {"stable_baselines3": __import__("stable_baselines3").__version__,
                     "torch": torch.__version__},
    }
    (args.out / "result.json").write_text(json.dumps(result, indent=2))
    shutil.rmtree(args.out / "checkpoint")  # the model is saved; its 400 MB replay is not kept
    e = result["eval"]
    print(f"{result['agent']} {args.setting} seed {args.seed}: {seconds:.0f} s, "
          f"collision {e['collision_rate']:.2f}, reach {e['reach_rate']:.2f}")


if __name__ == "__main__":
    main()
