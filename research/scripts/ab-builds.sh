#!/usr/bin/env bash
# Two colav builds side by side on the same runs: for each seed `./launch.sh --actors 2
# --no-eval` with build A and with build B (and the same --set overrides), in ABBA order (the
# first seed A first, the next B first, ...) so that a machine drifting steadily favours
# neither. Each row: the learner's seconds, episodes, why it stopped, the stop checks'
# seconds, and the model's collision and reach on the 1,000 tuning episodes (seed 777).
#
#   research/scripts/ab-builds.sh --a BIN --b BIN [--seeds "30 31"] [--tag NAME] [--set k=v ...]
#       rows in research/results/ab-builds/timing.csv (runs in runs/ab-builds/)
# Build B, the newer, evaluates every model (an older build may not read a newer model's
# configuration). A build is a frozen binary (cp target/release/colav /tmp/colav-<commit>), so that the
# sources may change while it runs. Nothing else heavy may run beside it.
set -euo pipefail
cd "$(dirname "$0")/../.."
seeds="30 31" sets=() a= b= tag=ab
while [ $# -gt 0 ]; do
  case "$1" in
    --a) a=$2; shift 2 ;;
    --b) b=$2; shift 2 ;;
    --set) sets+=(--set "$2"); shift 2 ;;
    --seeds) seeds=$2; shift 2 ;;
    --tag) tag=$2; shift 2 ;;
    *) sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2 ;;
  esac
done
[ -x "$a" ] && [ -x "$b" ] || { echo "--a and --b name colav binaries" >&2; exit 2; }
COLAV_BIN=$a build_later=1 . scripts/lib.sh
out=research/results/ab-builds
mkdir -p "$out" runs/ab-builds
[ -f "$out/timing.csv" ] || echo "tag,seed,build,seconds,episodes,stop,stop_check_s,collision,reach,overrides,cpu" > "$out/timing.csv"
cpu="$(cpu_name)"
order="a b"
for s in $seeds; do
  for which in $order; do
    bin=$a; [ "$which" = b ] && bin=$b
    run=runs/ab-builds/$tag-$which-s$s
    rm -rf "$run"
    COLAV_BIN=$bin ./launch.sh --actors 2 --seed "$s" --run "$run" --no-eval "${sets[@]}" > "$run.log" 2>&1
    t=$(python3 -c "import json, sys; j = json.load(open(sys.argv[1])); print(f\"{j['seconds']:.1f},{j['episodes']},{j['stop']},{j['stop_check_seconds']:.1f}\")" "$run/learner.json")
    line="$tag,$s,$which $(basename "$bin"),$t,$(colav=$b tuning_reach "$run/model.safetensors"),\"${sets[*]}\",\"$cpu\""
    echo "$line" >> "$out/timing.csv"
    echo "$line"
  done
  order="$(echo "$order" | awk '{print $2, $1}')"
done
