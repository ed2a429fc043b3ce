#!/usr/bin/env bash
# Issue 37's third part: does train-sync meet setting iv at more seeds than the actor-learner
# with the same budget? `colav train-sync` with the built-in defaults (650 episodes, the
# safety filter on) at each seed, two at a time (one per core), each final policy on the 100
# evaluation episodes and 100 held-out ones (seed 2000000); compare with
# results/main-command/seeds.csv, the main command's rows of the same defaults.
# Writes research/results/sync-seeds/seeds.csv. Usage: research/scripts/sync-seeds.sh [--seeds "0 1 ..."]
set -euo pipefail
cd "$(dirname "$0")/../.."
seeds="0 1 2 3 4 5 6 7"
while [ $# -gt 0 ]; do
  case "$1" in
    --seeds) seeds=$2; shift 2 ;;
    *) echo "unknown argument $1 (see the header of $0)" >&2; exit 2 ;;
  esac
done
. scripts/lib.sh
out=research/results/sync-seeds root=runs/sync-seeds
mkdir -p "$out" "$root"
csv=$out/seeds.csv
[ -f "$csv" ] || echo "seed,train_s,collision,reach,held_out_collision,held_out_reach,cpu,commit" > "$csv"
cpu="$(cpu_name)" commit="$(git rev-parse --short HEAD)"
rates() { python3 -c "import json, sys; d = json.load(sys.stdin); print(f\"{d['collision_rate']},{d['reach_rate']}\")"; }

one() {
  local s=$1 run=$root/s$1
  train_sync "$run" iv "$s" --no-eval
  local e h
  e=$("$colav" eval --model "$run/model.safetensors" --json | rates)
  h=$("$colav" eval --model "$run/model.safetensors" --seed 2000000 --json | rates)
  echo "$s,$(train_seconds "$run"),$e,$h,\"$cpu\",$commit" >> "$csv"
}
# shellcheck disable=SC2086
two_at_a_time one $seeds
sort -t, -k1,1n "$csv" | column -s, -t
