#!/usr/bin/env bash
# The reachability shield at the paper's and at a person's speed (docs/results/shield.md): for a
# trained model, and the potential field behind the safety layer, the obstacle-behaviour suite
# (`colav eval --suite`, 100 evaluation episodes per behaviour) at obstacle speeds 0.25, 1.6 and
# 2.0 m/s, each behind the shield, behind the shield without its evasions (`shield.evade=false`:
# it only brakes), without it (`shield.enabled=false`) and behind plain speed and separation
# monitoring (`shield.mode=separation`); then `colav bench shield`.
# Writes results/shield/<model tag>/<speed>-<variant>/suite.json and results/shield/rows.csv
# (one row per behaviour and variant).
# Usage: scripts/shield.sh --model RUN/model.safetensors --tag NAME [--speeds "0.25 1.6 2.0"]
#        [--variants "shield brake off ssm"] [--field]
set -euo pipefail
cd "$(dirname "$0")/.."
model="" tag="" speeds="0.25 1.6 2.0" variants="shield brake off ssm" field=0
while [ $# -gt 0 ]; do
  case "$1" in
    --model) model=$2; shift 2 ;;
    --tag) tag=$2; shift 2 ;;
    --speeds) speeds=$2; shift 2 ;;
    --variants) variants=$2; shift 2 ;;
    --field) field=1; shift ;;
    *) echo "unknown argument $1 (see the header of $0)" >&2; exit 2 ;;
  esac
done
[ -n "$tag" ] || { echo "--tag NAME is required" >&2; exit 2; }
[ -n "$model" ] || [ "$field" = 1 ] || { echo "--model FILE or --field is required" >&2; exit 2; }
. scripts/lib.sh
out=results/shield
mkdir -p "$out"
csv=$out/rows.csv
[ -f "$csv" ] || echo "tag,policy,speed,variant,behaviour,collision,moving_contact,clean_reach,reach,time_on_target,braking_share,suite_s,cpu,commit" > "$csv"
cpu="$(cpu_name)" commit="$(git rev-parse --short HEAD)"

variant_sets() {
  case "$1" in
    shield) echo "" ;;
    brake) echo "--set shield.evade=false" ;;
    off) echo "--set shield.enabled=false" ;;
    ssm) echo "--set shield.mode=separation" ;;
    *) echo "unknown variant $1" >&2; exit 2 ;;
  esac
}

suite() { # POLICY-NAME SPEED VARIANT COMMAND...
  local name=$1 speed=$2 variant=$3; shift 3
  local dir=$out/$tag/$name-$speed-$variant
  mkdir -p "$dir"
  local t0; t0=$(date +%s.%N)
  # shellcheck disable=SC2046
  "$@" --suite "$dir" --set obstacle.speed="$speed" $(variant_sets "$variant") > "$dir/suite.txt"
  local secs; secs=$(python3 -c "import time; print(f'{time.time() - $t0:.1f}')")
  python3 - "$dir/suite.json" "$tag" "$name" "$speed" "$variant" "$secs" "$cpu" "$commit" >> "$csv" <<'PY'
import csv, json, sys
suite = json.load(open(sys.argv[1]))
tag, name, speed, variant, secs, cpu, commit = sys.argv[2:]
out = csv.writer(sys.stdout, lineterminator="\n")
for r in suite["rows"]:
    out.writerow([tag, name, speed, variant, r["behaviour"], f"{r['collision_rate']:.2f}",
                  f"{r['moving_contact_rate']:.2f}", f"{r['clean_reach_rate']:.2f}",
                  f"{r['reach_rate']:.2f}", f"{r['time_on_target']:.3f}",
                  f"{r['braking_share']:.3f}", secs, cpu, commit])
PY
  echo "== $tag $name $speed m/s $variant (${secs} s)"; cat "$dir/suite.txt"
}

for speed in $speeds; do
  for v in $variants; do
    [ -z "$model" ] || suite naf "$speed" "$v" "$colav" eval --model "$model"
    [ "$field" = 0 ] || suite apf "$speed" "$v" "$colav" baseline --controller apf --safety-filter
  done
done
"$colav" bench shield --speed 2.0 | tee "$out/$tag/bench-shield.txt"
