#!/usr/bin/env bash
# The agents users would pick instead: Stable-Baselines3 SAC and TD3, with SB3's defaults and
# with rl-baselines3-zoo's hyperparameters for its arm-reaching task (ReacherBulletEnv-v0), on
# settings i and iv with the paper's budget (650 x 360 = 234,000 steps), 3 seeds each, beside
# colav's NAF (`colav train-sync`, the same budget), all scored by colav's evaluation on the 100
# evaluation episodes and on 100 held-out ones. Two trainings at a time, one per core; a run
# is trained once: its result is kept in the repository (research/results/peers/runs/NAME.json, with the
# commit it was made at), so an interrupted experiment goes on where it stopped, in a fresh
# checkout too; an interrupted training resumes from its last checkpoint (every tenth of the
# budget) in runs/peers, which is not kept: only on the machine that made it. Delete
# research/results/peers/runs/NAME.json to train NAME again (after a change to the task, say). Writes
# research/results/peers/peers.csv and research/results/peers/table.md from every kept result
# (research/scripts/peers_report.py), and research/results/peers/peers.png (`research/examples/peers_plot.rs`): each
# training's reach and collision against its wall clock.
#
# Sets up its own virtual environment (target/peers-venv): PyTorch (CPU wheels from
# download.pytorch.org when that can be reached, about 200 MB; otherwise PyPI's build, about
# 540 MB plus some 2.5 GB of NVIDIA libraries it depends on, which run on the CPU just the
# same), stable-baselines3, and this repository's colav package (pip install ./python).
# This is an experiment, not part of the test suite.
#
# Usage: research/scripts/peers.sh [--algos "sac td3"] [--hparams "defaults zoo"] [--settings "i iv"]
#                         [--seeds "0 1 2"] [--steps 234000] [--threads 1] [--no-naf] [--report-only]
# --threads N gives each SB3 training N torch threads and runs the trainings one at a time: a
# training then ends sooner (SAC with the zoo's values: 2 threads 1.33 times as fast a gradient
# step, research/scripts/sb3_step_cost.py) though the grid takes longer; its CPU cell in the table says
# so, and its seconds are not pooled with one-thread ones.
# (--algos "" trains colav's NAF alone, without the virtual environment.)
set -euo pipefail
cd "$(dirname "$0")/../.."
algos="sac td3" hparams="defaults zoo" settings="i iv" seeds="0 1 2" steps=234000 naf=1 report_only=0 threads=1
while [ $# -gt 0 ]; do
  case "$1" in
    --algos) algos=$2; shift 2 ;;
    --hparams) hparams=$2; shift 2 ;;
    --settings) settings=$2; shift 2 ;;
    --seeds) seeds=$2; shift 2 ;;
    --steps) steps=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    --no-naf) naf=0; shift ;;
    --report-only) report_only=1; shift ;;
    *) echo "unknown argument $1 (see the header of $0)" >&2; exit 2 ;;
  esac
done
out=research/results/peers
runs=runs/peers
kept=$out/runs
mkdir -p "$out" "$runs" "$kept"
# The code every training of this run is built from: the checkout as it is now, before the
# builds (a commit made while the trainings run does not change what they ran).
made_from=$(git rev-parse --short HEAD)
git diff --quiet HEAD -- . ':(exclude)results' ':(exclude)*.md' || made_from="$made_from+changes"
# The SB3 trainings alone do not run colav's binary: they start without waiting for its build
# (some 10 minutes on a fresh clone), which then comes before the chart.
if [ "$naf" = 0 ] && [ "$report_only" = 0 ]; then build_later=1; fi
. scripts/lib.sh
report() {
  python3 research/scripts/peers_report.py "$kept" "$out"
  cargo run --release --quiet -p colav-research --example peers_plot -- "$out/peers.csv" "$out/peers.png"
}
if [ "$report_only" = 1 ]; then report; exit; fi

venv=target/peers-venv
# setup_venv: PyTorch, SB3 and this checkout's colav package in $venv (for the SB3 trainings).
setup_venv() {
  if [ ! -x "$venv/bin/python" ]; then python3 -m venv "$venv"; fi
  pip() { "$venv/bin/pip" install -q --disable-pip-version-check "$@"; }
  if ! "$venv/bin/python" -c "import torch" 2>/dev/null; then
    echo "installing PyTorch 2.15.0 (CPU wheels if download.pytorch.org answers)"
    pip --index-url https://download.pytorch.org/whl/cpu --timeout 15 --retries 0 torch==2.15.0 2>/dev/null \
      || { echo "no CPU index here: PyPI's torch, ~3 GB with its NVIDIA libraries"; pip torch==2.15.0; }
  fi
  pip stable-baselines3==2.9.2 gymnasium==1.4.0 numpy==2.4.6 maturin==1.16.0
  PATH="$PWD/$venv/bin:$PATH" pip --no-build-isolation --force-reinstall --no-deps ./python
}
if [ -n "${algos// }" ]; then setup_venv; fi

# done_already DIR: a result of this budget is kept for DIR's run (not trained again). A result
# finished in DIR but not kept yet (by an older peers.sh) is kept first.
done_already() {
  local f="$kept/$(basename "$1").json"
  if [ ! -f "$f" ] && [ -f "$1/result.json" ]; then keep "$1"; fi
  [ -f "$f" ] && python3 -c "import json, sys; sys.exit(json.load(open(sys.argv[1]))['steps'] != $steps)" "$f" \
    && echo "kept $f"
}

# keep DIR: DIR/result.json into the repository's results, with the commit its code was built
# from ("+changes" when the checkout differed from it; results and docs do not count), the date
# and the CPU.
keep() {
  python3 - "$1/result.json" "$kept/$(basename "$1").json" "$made_from" "$(cpu_name)" <<'PY'
import datetime, json, sys
r = json.load(open(sys.argv[1]))
r["made_at"] = {"commit": sys.argv[3], "date": datetime.date.today().isoformat(), "cpu": sys.argv[4]}
open(sys.argv[2], "w").write(json.dumps(r, indent=2) + "\n")
PY
}

# peer "ALGO HPARAMS SETTING SEED": one SB3 training, unless its result exists.
peer() {
  read -r algo hp setting seed <<< "$1"
  local dir="$runs/$algo-$hp-$setting-s$seed"
  done_already "$dir" && return
  mkdir -p "$dir"
  "$venv/bin/python" research/scripts/peers.py --algo "$algo" --hparams "$hp" --setting "$setting" \
    --seed "$seed" --steps "$steps" --threads "$threads" --out "$dir" >> "$dir/log.txt" 2>&1 || { cat "$dir/log.txt"; return 1; }
  keep "$dir"
  tail -1 "$dir/log.txt"
}

# naf "SETTING SEED": colav's NAF with the same budget, its result in the peers' format.
naf() {
  read -r setting seed <<< "$1"
  local dir="$runs/naf-$setting-s$seed"
  done_already "$dir" && return
  train_sync "$dir" "$setting" "$seed" --episodes $(( steps / 360 ))
  "$colav" eval --model "$dir/model.safetensors" --json > "$dir/eval.json"
  "$colav" eval --model "$dir/model.safetensors" --seed 2000000 --json > "$dir/eval-heldout.json"
  python3 - "$dir" "$setting" "$seed" "$steps" <<'PY'
import json, sys
sys.path.insert(0, "scripts")
from peers_report import summary
d, setting, seed, steps = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
def pick(f):
    return summary(json.load(open(f"{d}/{f}")))
train = json.load(open(f"{d}/train.json"))
json.dump({"agent": "colav NAF", "algo": "naf", "hparams": "colav defaults", "setting": setting,
           "seed": seed, "steps": steps, "train_seconds": round(train["train_seconds"], 1),
           "eval": pick("eval.json"), "held_out": pick("eval-heldout.json")},
          open(f"{d}/result.json", "w"), indent=2)
PY
  keep "$dir"
  echo "colav NAF $setting seed $seed: $(train_seconds "$dir") s"
}

jobs=()
for setting in $settings; do
  for seed in $seeds; do
    [ "$naf" = 1 ] && jobs+=("naf:$setting $seed")
    for algo in $algos; do for hp in $hparams; do jobs+=("peer:$algo $hp $setting $seed"); done; done
  done
done
run_job() { "${1%%:*}" "${1#*:}"; }
# One training per core; with more threads each, one at a time.
if [ "$threads" = 1 ]; then at_once=2; else at_once=1; fi
at_a_time "$at_once" run_job "${jobs[@]}" --
report
