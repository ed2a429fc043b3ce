#!/usr/bin/env bash
# How much the seed matters: trains one setting with `colav train-sync` at several seeds (650
# episodes, defaults unless TRAIN-SYNC ARGS are given; two trainings at a time, one per core),
# then evaluates each model with its averaged weights (what colav eval uses) and with its last
# online weights, on the 100 evaluation episodes and on 100 held-out ones (eval seed 2000000),
# and writes research/results/seeds/<setting>.csv (one row per seed, weights and episode set).
# Usage: research/scripts/seeds.sh [--setting iv] [--seeds "0 1 2 3"] [--out DIR] [-- TRAIN-SYNC ARGS...]
set -euo pipefail
cd "$(dirname "$0")/../.."
setting=iv seeds="0 1 2 3" out=research/results/seeds
while [ $# -gt 0 ]; do
  case "$1" in
    --setting) setting=$2; shift 2 ;;
    --seeds) seeds=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --) shift; break ;;
    *) echo "unknown argument $1 (see the header of $0)" >&2; exit 2 ;;
  esac
done
. scripts/lib.sh
mkdir -p "$out"
train() {
  local s=$1; shift
  train_sync "runs/seeds-$setting-seed$s" "$setting" "$s" "$@"
  echo "trained seed $s in $(train_seconds "runs/seeds-$setting-seed$s") s"
}
two_at_a_time train $seeds -- "$@"
csv="$out/$setting.csv"
echo "setting,seed,weights,eval_seed,collision_rate,reach_rate,time_on_target,mean_final_distance,train_seconds,cpu" > "$csv"
cpu=$(cpu_name)
for s in $seeds; do
  run="runs/seeds-$setting-seed$s"
  secs=$(train_seconds "$run")
  for w in average online; do
    for e in 1000000 2000000; do
      "$colav" eval --model "$run/model.safetensors" --weights "$w" --seed "$e" --json \
        | python3 -c "import json, sys; j = json.load(sys.stdin); print(f\"$setting,$s,$w,$e,{j['collision_rate']:.2f},{j['reach_rate']:.2f},{j['time_on_target']:.3f},{j['mean_final_distance']:.4f},$secs,\\\"$cpu\\\"\")" \
        >> "$csv"
    done
  done
done
cat "$csv"
