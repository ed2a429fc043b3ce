#!/usr/bin/env python3
"""ONNX Runtime against colav on one model: exports MODEL with `colav export`, records N states
of setting iv's evaluation episodes with colav's own policy acting, and prints the largest
difference between ONNX Runtime's actions and colav's (docs/results/deploy.md).

    target/py-venv/bin/python scripts/onnx_check.py runs/x/model.safetensors [--states 10000]

Needs the package and onnxruntime as scripts/python-tests.sh installs them, and target/release/colav.
"""

import argparse
import json
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import onnxruntime as ort

import colav


def evaluation_states(policy, n, setting="iv"):
    """`n` states of `setting`'s evaluation episodes with `policy` acting, and its actions."""
    env = colav.ComauEnv(setting=setting)
    states, actions, k = [], [], 0
    while len(states) < n:
        obs, _ = env.reset(seed=colav.episode_seed(colav.EVAL_SEED, k))
        done = False
        while not done and len(states) < n:
            a = policy(obs)
            states.append(obs.astype(np.float32))
            actions.append(a)
            obs, _, terminated, truncated, _ = env.step(a)
            done = terminated or truncated
        k += 1
    return np.stack(states), np.stack(actions).astype(np.float64), k


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model")
    ap.add_argument("--states", type=int, default=10_000)
    ap.add_argument("--colav", default="target/release/colav")
    args = ap.parse_args()
    out = Path(tempfile.mkdtemp(prefix="colav-onnx-"))
    subprocess.run([args.colav, "export", "--model", args.model, "--out", out], check=True)
    contract = json.loads((out / "contract.json").read_text())
    states, actions, episodes = evaluation_states(colav.Policy.load(args.model), args.states)
    io = contract["onnx"]
    session = ort.InferenceSession(str(out / "policy.onnx"), providers=["CPUExecutionProvider"])
    action, velocity = session.run([io["action_output"], io["joint_velocity_output"]], {io["input"]: states})
    bound = np.array(contract["action"]["velocity_bound"])
    print(f"{len(states)} states of {episodes} episodes, onnxruntime {ort.__version__}: "
          f"largest difference {np.abs(action - actions).max():.2e} (action), "
          f"{np.abs(velocity - actions * bound).max():.2e} rad/s (joint_velocity); "
          f"largest |action| {np.abs(actions).max():.2f}")


if __name__ == "__main__":
    main()
