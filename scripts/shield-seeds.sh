#!/usr/bin/env bash
# The main command's policy behind the shield at the paper's 0.25 m/s, over fresh seeds
# (docs/results/shield.md): for each seed `./launch.sh --actors 2 --seed S` with the built-in
# defaults, then its greedy policy on the 100 evaluation episodes, the 100 held-out ones (seed
# 2000000) and the obstacle-behaviour suite, all behind the whole safety layer; beside them the
# potential field's suite as published and behind the layer. Rows in results/shield/seeds.csv,
# suites in results/shield/seeds/, the table in results/shield/seeds/table.md
# (scripts/shield_seeds_report.py). With --eval-only the runs already in runs/shield-seeds/ are
# evaluated again without training (training runs without the gate and the shield, so a change
# to either needs no new training), and the field behind the layer is evaluated again too.
# Usage: scripts/shield-seeds.sh --seeds "80 81 82 83" [--eval-only]
set -euo pipefail
cd "$(dirname "$0")/.."
seeds="" eval_only=0
while [ $# -gt 0 ]; do
  case "$1" in
    --seeds) seeds=$2; shift 2 ;;
    --eval-only) eval_only=1; shift ;;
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
[ "$eval_only" = 0 ] || rm -rf "$out/apf-layer"
[ -f "$out/apf-layer/suite.json" ] || "$colav" baseline --controller apf --safety-filter --suite "$out/apf-layer" > /dev/null
for s in $seeds; do
  run=$root/s$s
  echo "== seed $s"
  if [ "$eval_only" = 1 ]; then
    [ -f "$run/model.safetensors" ] || { echo "$run has no model to evaluate; train it first" >&2; exit 1; }
  else
    rm -rf "$run"
    ./launch.sh --actors 2 --seed "$s" --run "$run" --no-eval > "$run.log" 2>&1 || { tail -20 "$run.log"; exit 1; }
  fi
  train_s=$(python3 -c "import json, sys; print(round(json.load(open(sys.argv[1]))['seconds']))" "$run/learner.json")
  "$colav" eval --model "$run/model.safetensors" --json > "$run/eval.json"
  "$colav" eval --model "$run/model.safetensors" --seed 2000000 --json > "$run/held-out.json"
  "$colav" eval --model "$run/model.safetensors" --suite "$out/s$s" > "$run/suite.txt"
  e=$run/eval.json h=$run/held-out.json
  echo "$s,$train_s,$(field "$e" collision_rate),$(field "$e" reach_rate),$(field "$e" moving_contact_rate),$(field "$e" braking_share),$(field "$h" collision_rate),$(field "$h" reach_rate),\"$cpu\",$commit" >> "$csv"
  tail -1 "$csv"
done
python3 scripts/shield_seeds_report.py $seeds > "$out/table.md"
