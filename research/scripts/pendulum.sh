#!/usr/bin/env bash
# Validates NAF on Pendulum-v1: trains seeds 0..4 for 50,000 steps each (250 episodes of 200)
# with `colav train-sync --env pendulum`, then writes every seed's learning curve (greedy
# evaluation every 5,000 steps on 10 fixed episodes) and final 20-episode evaluation into
# research/results/pendulum/, each final row with the CPU it ran on. Usage: research/scripts/pendulum.sh [SEEDS...]
set -euo pipefail
cd "$(dirname "$0")/../.."
. scripts/lib.sh
seeds=("${@:-0 1 2 3 4}")
read -r -a seeds <<< "${seeds[*]}"
out=research/results/pendulum
mkdir -p "$out"
cpu=$(cpu_name)
echo "seed,episode,steps,updates,train_seconds,mean_return" > "$out/curves.csv"
echo "seed,final_mean_return,train_seconds,solved,cpu" > "$out/final.csv"
for s in "${seeds[@]}"; do
  run="runs/pendulum-seed$s"
  rm -rf "$run"
  "$colav" train-sync --env pendulum --seed "$s" --run "$run" --quiet > "$run.log" 2>&1 || { cat "$run.log"; exit 1; }
  tail -n +2 "$run/eval_curve.csv" | cut -d, -f1-5 | sed "s/^/$s,/" >> "$out/curves.csv"
  python3 - "$run" "$s" "$cpu" >> "$out/final.csv" <<'PY'
import json, sys
run, seed, cpu = sys.argv[1:4]
ev = json.load(open(f"{run}/eval.json")); tr = json.load(open(f"{run}/train.json"))
print(f"{seed},{ev['mean_return']:.1f},{tr['train_seconds']:.1f},{int(ev['mean_return'] >= -200)},\"{cpu}\"")
PY
  tail -n 1 "$out/final.csv"
done
awk -F, 'NR > 1 { n++; solved += $4 } END { printf "solved (mean eval return >= -200 after 50k steps): %d of %d seeds\n", solved, n }' "$out/final.csv"
