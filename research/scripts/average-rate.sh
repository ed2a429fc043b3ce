#!/usr/bin/env bash
# naf.average_rate, the rate of the running average that evaluation acts with, on the tuning
# episodes (seed 777; never the evaluation or held-out ones). train-sync is bit-reproducible
# and the average never acts in training, so each seed's runs share one online trajectory and
# differ only in the average: a clean paired test of the rate alone.
#   research/scripts/average-rate.sh [--seeds "20 21 22 23"] [--rates "1e-4 3e-5 1e-5"]
# Runs in runs/average-rate/ (two at a time), one row per run appended to
# research/results/average-rate/probes.csv: setting iv's collision and reach rate on 1,000
# tuning episodes, and the training seconds.
set -euo pipefail
cd "$(dirname "$0")/../.."
seeds="20 21 22 23" rates="1e-4 3e-5 1e-5"
while [ $# -gt 0 ]; do
  case "$1" in
    --seeds) seeds=$2; shift 2 ;;
    --rates) rates=$2; shift 2 ;;
    *) sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2 ;;
  esac
done
. scripts/lib.sh
build_colav
out=research/results/average-rate
mkdir -p "$out" runs/average-rate
[ -f "$out/probes.csv" ] || echo "seed,average_rate,collision,reach,train_s,cpu,commit" > "$out/probes.csv"
export colav cpu="$(cpu_name)" commit="$(git rev-parse --short HEAD)"
# One training of the paper's fixed 650 episodes (lib.sh's train_sync) and its row.
one() {
  local s=$1 rate=$2 run=runs/average-rate/r$2-s$1
  train_sync "$run" iv "$s" --no-eval --set "naf.average_rate=$rate"
  local t
  t=$(python3 -c "import json, sys; print(round(json.load(open(sys.argv[1]))['train_seconds'], 1))" "$run/train.json")
  echo "$s,$rate,$(tuning_reach "$run/model.safetensors"),$t,\"$cpu\",$commit"
}
export -f one train_sync tuning_reach
for s in $seeds; do for r in $rates; do echo "$s $r"; done; done |
  xargs -P2 -n2 bash -c 'one "$0" "$1"' | tee -a "$out/probes.csv"
