"""What one Stable-Baselines3 gradient step costs on this CPU, and whether a training's state
changes it: the time of ``model.train`` (the gradient steps of a training's own code path) for a
fresh model, with one torch thread and with two, and with subnormal floats flushed to zero;
with ``--checkpoint`` (a checkpoint research/scripts/peers.py keeps in runs/peers/NAME/checkpoint while it
trains) the same for that trained model on its own replay buffer. The cases alternate, round by
round, and each prints its median over the rounds, with how many of the model's stored floats
(weights, gradients, Adam's moments) are subnormal.

    target/peers-venv/bin/python research/scripts/sb3_step_cost.py --algo sac --hparams zoo \
        [--checkpoint runs/peers/sac-zoo-i-s0/checkpoint]

(target/peers-venv is the virtual environment research/scripts/peers.sh sets up.)
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch
from stable_baselines3.common.logger import configure

sys.path.insert(0, str(Path(__file__).parent))
import peers  # noqa: E402  (the trainings' own environment and hyperparameters)

# Transitions a fresh model's replay buffer is filled with (random actions, SB3's own warm-up).
FRESH_REPLAY = 20_000


def fresh_model(args, env):
    model = peers.build(args.algo, args.hparams, env, args.seed)
    starts = model.learning_starts
    model.learning_starts = FRESH_REPLAY + 1  # collection only: no gradient step yet
    model.learn(total_timesteps=FRESH_REPLAY)
    model.learning_starts = starts
    return model


def trained_model(args, env):
    model = peers.load_checkpoint(args.algo, args.checkpoint, env)
    model.set_logger(configure(None, []))  # model.train logs; a loaded model has no logger yet
    return model


def subnormals(model):
    """Stored floats of MODEL that are subnormal, and all of them."""
    tensors = [p.data for p in model.policy.parameters()]
    tensors += [p.grad for p in model.policy.parameters() if p.grad is not None]
    for opt in (model.actor.optimizer, model.critic.optimizer):
        for state in opt.state.values():
            tensors += [v for v in state.values() if torch.is_tensor(v) and v.numel() > 1]
    tiny = torch.finfo(torch.float32).tiny
    return sum(int(((t != 0) & (t.abs() < tiny)).sum()) for t in tensors), sum(t.numel() for t in tensors)


def step_ms(model, steps, threads, flush):
    """Milliseconds per gradient step of MODEL over STEPS of them."""
    torch.set_num_threads(threads)
    torch.set_flush_denormal(flush)
    start = time.perf_counter()
    model.train(gradient_steps=steps, batch_size=model.batch_size)
    ms = (time.perf_counter() - start) / steps * 1e3
    torch.set_flush_denormal(False)
    return ms


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algo", choices=sorted(peers.ALGOS), default="sac")
    p.add_argument("--hparams", choices=["defaults", "zoo"], default="zoo")
    p.add_argument("--setting", default="i")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--checkpoint", type=Path, help="a peers.py checkpoint of the same algo and hparams")
    p.add_argument("--steps", type=int, default=150, help="gradient steps a case is timed over")
    p.add_argument("--rounds", type=int, default=5)
    args = p.parse_args()
    if args.checkpoint and not (args.checkpoint / "model.zip").exists():
        sys.exit(f"{args.checkpoint} holds no model.zip: give a checkpoint directory of research/scripts/peers.py")
    env = peers.make_env(args.setting)
    models = {"fresh": fresh_model(args, env)}
    if args.checkpoint:
        models[f"trained ({args.checkpoint.parent.name})"] = trained_model(args, env)
    cases = [(name, threads, flush) for name in models for threads, flush in ((1, False), (1, True), (2, False))]
    times = {case: [] for case in cases}
    for r in range(args.rounds):
        for case in cases:
            name, threads, flush = case
            times[case].append(step_ms(models[name], args.steps, threads, flush))
        print(f"round {r + 1} of {args.rounds}", file=sys.stderr, flush=True)
    print(f"{args.algo.upper()} ({args.hparams}), batch {models['fresh'].batch_size}, "
          f"ms per gradient step, median of {args.rounds} rounds of {args.steps}:")
    for (name, threads, flush), ms in times.items():
        what = f"{threads} thread{'s' if threads > 1 else ''}{', subnormals flushed' if flush else ''}"
        print(f"  {name:32s} {what:34s} {statistics.median(ms):6.2f}  ({', '.join(f'{x:.1f}' for x in ms)})")
    for name, model in models.items():
        sub, total = subnormals(model)
        print(f"  {name}: {sub:,} of {total:,} stored floats subnormal")


if __name__ == "__main__":
    main()
