"""Steps per second of the COMAU environment from Python: one ``colav/Comau-v0`` stepped in a
Python loop, and ``ComauVectorEnv`` with N copies stepped in Rust on 1 and 2 threads.
Random actions, drawn before timing; medians of ``--repeats`` rounds, alternating the
configurations within each round. Each case runs with the environments' defaults (the safety
filter, no backup gate, as colav's own training steps) and with the backup's gate
(``safety.backup_steps=40``, as ``colav eval`` runs).

    target/py-venv/bin/python scripts/python_bench.py [--steps 20000] [--repeats 5]
"""

import argparse
import json
import statistics
import time

import numpy as np

import colav


GATE = ["safety.backup_steps=40"]


def single(steps, actions, overrides=None):
    env = colav.ComauEnv(setting="iv", overrides=overrides)
    env.reset(seed=0)
    start = time.perf_counter()
    for t in range(steps):
        _, _, terminated, truncated, _ = env.step(actions[t % len(actions)])
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def vector(n, threads, steps, actions, overrides=None):
    env = colav.ComauVectorEnv(n, setting="iv", overrides=overrides, threads=threads)
    env.reset(seed=0)
    batches = max(1, steps // n)
    start = time.perf_counter()
    for t in range(batches):
        env.step(actions[t % len(actions)])
    return batches * n / (time.perf_counter() - start)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=200_000, help="environment steps per measurement")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    rng = np.random.default_rng(0)
    one = list(rng.uniform(-1, 1, (1000, 6)).astype(np.float32))
    many = [rng.uniform(-1, 1, (1024, 6)).astype(np.float32) for _ in range(8)]
    cases = {
        "1 env, Python loop": lambda: single(args.steps // 10, one),
        "1024 envs, 1 thread": lambda: vector(1024, 1, args.steps, many),
        "1024 envs, 2 threads": lambda: vector(1024, 2, args.steps, many),
        "1 env, Python loop, gate": lambda: single(args.steps // 10, one, GATE),
        "1024 envs, 1 thread, gate": lambda: vector(1024, 1, args.steps, many, GATE),
        "1024 envs, 2 threads, gate": lambda: vector(1024, 2, args.steps, many, GATE),
    }
    results = {name: [] for name in cases}
    for _ in range(args.repeats):
        for name, run in cases.items():
            results[name].append(run())
    rows = {name: {"median": statistics.median(v), "min": min(v), "max": max(v)} for name, v in results.items()}
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    for name, r in rows.items():
        print(f"{name:32s} {r['median']:>12,.0f} steps/s (min {r['min']:,.0f}, max {r['max']:,.0f})")


if __name__ == "__main__":
    main()
