#!/usr/bin/env bash
# The safety filter's settings on the tuning episodes (seed 777; never the evaluation or
# held-out ones), as docs/results/main-command.md's evening sections chose them.
#
#   research/scripts/filter-tuning.sh probe [--set k=v ...] MODEL ...
#       each model behind the filter changed by the --set overrides: setting iv's collision
#       and reach rate on 1,000 tuning episodes, and the suite's collision rate and clean
#       reach rate per behaviour on 100 of them; one line per model, appended to
#       research/results/filter-tuning/probes.csv
#   research/scripts/filter-tuning.sh timing [--seeds "10 11 12"] [--set k=v ...]
#       training seconds side by side: for each seed `./launch.sh --actors 2 --no-eval` with
#       the defaults and with the --set overrides, in ABBA order (the first seed defaults
#       first, the next overrides first, ...) so that a machine drifting steadily favours
#       neither; each model's tuning reach.
#       Rows in research/results/filter-tuning/timing.csv (runs in runs/filter-tuning/)
#   research/scripts/filter-tuning.sh train --tag NAME [--seeds "20 21"] [--set k=v ...]
#       for each seed `./launch.sh --actors 2 --no-eval` with the --set overrides (none: the
#       defaults) into runs/filter-tuning/NAME-s<seed>, then `probe` of its model (a row in
#       probes.csv): a change to training, not to the filter at evaluation, on the tuning
#       episodes
set -euo pipefail
cd "$(dirname "$0")/../.."
mode=${1:-}; shift || true
seeds="10 11 12" sets=() models=() tag=
while [ $# -gt 0 ]; do
  case "$1" in
    --set) sets+=(--set "$2"); shift 2 ;;
    --seeds) seeds=$2; shift 2 ;;
    --tag) tag=$2; shift 2 ;;
    *) models+=("$1"); shift ;;
  esac
done
. scripts/lib.sh
out=research/results/filter-tuning
mkdir -p "$out"
cpu="$(cpu_name)" commit="$(git rev-parse --short HEAD)"

# suite_cells FIELD SUITE.JSON: "behaviour:value ..." of one field of every row.
suite_cells() {
  python3 -c "import json, sys; print(' '.join(f\"{r['behaviour']}:{r[sys.argv[1]]:.2f}\" for r in json.load(open(sys.argv[2]))['rows']))" "$1" "$2"
}

case "$mode" in
  probe)
    [ -f "$out/probes.csv" ] || echo "model,overrides,collision,reach,suite_collisions,cpu,commit,suite_clean_reach" > "$out/probes.csv"
    for m in "${models[@]}"; do
      dir="$(mktemp -d)"
      "$colav" eval --model "$m" --seed 777 --suite "$dir" "${sets[@]}" > /dev/null 2>&1
      suite=$(suite_cells collision_rate "$dir/suite.json")
      clean=$(suite_cells clean_reach_rate "$dir/suite.json")
      rm -rf "$dir"
      line="$m,\"${sets[*]}\",$(tuning_reach "$m" "${sets[@]}"),\"$suite\",\"$cpu\",$commit,\"$clean\""
      echo "$line" >> "$out/probes.csv"
      echo "$line"
    done ;;
  timing)
    [ -f "$out/timing.csv" ] || echo "seed,filter,train_s,updates_per_s,collision,reach,cpu,commit" > "$out/timing.csv"
    order="defaults overrides"
    for s in $seeds; do
      for f in $order; do
        run=runs/filter-tuning/$f-s$s
        rm -rf "$run"
        extra=()
        [ "$f" = overrides ] && extra=("${sets[@]}")
        ./launch.sh --actors 2 --seed "$s" --run "$run" --no-eval "${extra[@]}" > "$run.log" 2>&1
        t=$(python3 -c "import json, sys; j = json.load(open(sys.argv[1])); print(f\"{j['seconds']:.1f},{j['updates'] / j['seconds']:.0f}\")" "$run/learner.json")
        line="$s,$f ${extra[*]},$t,$(tuning_reach "$run/model.safetensors"),\"$cpu\",$commit"
        echo "$line" >> "$out/timing.csv"
        echo "$line"
      done
      order="$(echo "$order" | awk '{print $2, $1}')"
    done ;;
  train)
    [ -n "$tag" ] || { echo "train needs --tag NAME" >&2; exit 2; }
    mkdir -p runs/filter-tuning
    for s in $seeds; do
      run=runs/filter-tuning/$tag-s$s
      rm -rf "$run"
      ./launch.sh --actors 2 --seed "$s" --run "$run" --no-eval "${sets[@]}" > "$run.log" 2>&1
      "$0" probe "$run/model.safetensors"
    done ;;
  *) sed -n '2,19p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2 ;;
esac
