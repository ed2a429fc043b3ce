#!/usr/bin/env bash
# The main command's policy behind the shield at the paper's 0.25 m/s, over fresh seeds
# (docs/results/shield.md): for each seed `./launch.sh --actors 2 --seed S` with the built-in
# defaults, then its greedy policy on the 100 evaluation episodes, the 100 held-out ones (seed
# 2000000) and the obstacle-behaviour suite, all behind the whole safety layer; beside them the
# potential field's suite as published and behind the layer. Rows in results/shield/seeds.csv,
# suites in results/shield/seeds/.
# Usage: scripts/shield-seeds.sh --seeds "80 81 82 83"
set -euo pipefail
cd "$(dirname "$0")/.."
seeds=""
while [ $# -gt 0 ]; do
  case "$1" in
    --seeds) seeds=$2; shift 2 ;;
    *) echo "unknown argument $1 (see the header of $0)" >&2; exit 2 ;;
  esac
done
[ -n "$seeds" ] || { echo "--seeds \"S ...\" is required" >&2; exit 2; }
. scripts/lib.sh
out=results/shield/seeds root=runs/shield-seeds
mkdir -p "$out" "$root"
csv=results/shield/seeds.csv
[ -f "$csv" ] || echo "seed,train_s,collision,reach,moving_contact,braking_share,held_out_collision,held_out_reach,cpu,commit" > "$csv"
cpu="$(cpu_name)" commit="$(git rev-parse --short HEAD)"
field() { python3 -c "import json, sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])" "$1" "$2"; }
[ -f "$out/apf/suite.json" ] || "$colav" baseline --controller apf --suite "$out/apf" > /dev/null
[ -f "$out/apf-layer/suite.json" ] || "$colav" baseline --controller apf --safety-filter --suite "$out/apf-layer" > /dev/null
for s in $seeds; do
  run=$root/s$s
  rm -rf "$run"
  echo "== seed $s"
  ./launch.sh --actors 2 --seed "$s" --run "$run" --no-eval > "$run.log" 2>&1 || { tail -20 "$run.log"; exit 1; }
  train_s=$(python3 -c "import json, sys; print(round(json.load(open(sys.argv[1]))['seconds']))" "$run/learner.json")
  "$colav" eval --model "$run/model.safetensors" --json > "$run/eval.json"
  "$colav" eval --model "$run/model.safetensors" --seed 2000000 --json > "$run/held-out.json"
  "$colav" eval --model "$run/model.safetensors" --suite "$out/s$s" > "$run/suite.txt"
  e=$run/eval.json h=$run/held-out.json
  echo "$s,$train_s,$(field "$e" collision_rate),$(field "$e" reach_rate),$(field "$e" moving_contact_rate),$(field "$e" braking_share),$(field "$h" collision_rate),$(field "$h" reach_rate),\"$cpu\",$commit" >> "$csv"
  tail -1 "$csv"
done
