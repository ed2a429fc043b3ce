#!/usr/bin/env bash
# The README's COMAU table: trains settings i-iv with `colav train-sync` (650 episodes of 360
# steps, the paper's budget, defaults unless --config/--set are given), evaluates each final
# policy on the 100 evaluation episodes, runs both baselines on the same episodes, and writes
# research/results/comau/results.csv (one row per setting and controller, with each training's
# wall-clock). Runs two trainings at a time (one per core).
# Usage: research/scripts/comau.sh [--seed S] [--out DIR] [--settings "i ii iii iv"] [-- TRAIN-SYNC ARGS...]
set -euo pipefail
cd "$(dirname "$0")/../.."
seed=0 out=research/results/comau settings="i ii iii iv"
while [ $# -gt 0 ]; do
  case "$1" in
    --seed) seed=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --settings) settings=$2; shift 2 ;;
    --) shift; break ;;
    *) echo "unknown argument $1 (see the header of $0)" >&2; exit 2 ;;
  esac
done
. scripts/lib.sh
mkdir -p "$out"
train() {
  local s=$1; shift
  train_sync "runs/comau-$s-seed$seed" "$s" "$seed" "$@"
  echo "trained setting $s: $(grep -E '^(collision|reach) rate' "runs/comau-$s-seed$seed.log" | awk '{print $1, $3}' | paste -sd' ')"
}
two_at_a_time train $settings -- "$@"
for s in $settings; do
  for c in straight apf; do
    "$colav" baseline --controller "$c" --setting "$s" --json > "$out/baseline-$c-$s.json"
  done
done
python3 - "$out" "$seed" $settings <<'PY'
import json, sys
out, seed, settings = sys.argv[1], sys.argv[2], sys.argv[3:]
rows = ["setting,controller,collision_rate,reach_rate,time_on_target,mean_final_distance,min_clearance_min,min_clearance_p05,min_clearance_median,train_seconds"]
def row(s, name, e, secs):
    c = e["min_clearance"]
    rows.append(f"{s},{name},{e['collision_rate']:.2f},{e['reach_rate']:.2f},{e['time_on_target']:.3f},"
                f"{e['mean_final_distance']:.4f},{c['min']:.4f},{c['p05']:.4f},{c['median']:.4f},{secs}")
for s in settings:
    run = f"runs/comau-{s}-seed{seed}"
    row(s, "naf", json.load(open(f"{run}/eval.json")), f"{json.load(open(f'{run}/train.json'))['train_seconds']:.0f}")
    for c in ("straight", "apf"):
        row(s, c, json.load(open(f"{out}/baseline-{c}-{s}.json")), "")
open(f"{out}/results.csv", "w").write("\n".join(rows) + "\n")
print("\n".join(rows))
PY
