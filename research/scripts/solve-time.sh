#!/usr/bin/env bash
# Seconds to solve setting iv: trains with --until-solved at each seed, one training at a time
# (the timings need the machine to themselves), with `colav train-sync` and/or
# `./launch.sh --actors 2`, then judges each model on the 100 evaluation episodes: solved when
# collision 0 and reach >= 0.95 there. The stop decision itself used the stop check's own
# episodes (run.stop_episodes), never these. Appends one row per run to research/results/solve/solve.csv
# (with the CPU it ran on; rows made before that column existed say "unrecorded").
# Usage: research/scripts/solve-time.sh --label NAME [--seeds "0 1 2"] [--system sync|launch|both]
#                              [-- --set section.key=value ...]
set -euo pipefail
cd "$(dirname "$0")/../.."
label="" seeds="0 1 2" system=both
while [ $# -gt 0 ]; do
  case "$1" in
    --label) label=$2; shift 2 ;;
    --seeds) seeds=$2; shift 2 ;;
    --system) system=$2; shift 2 ;;
    --) shift; break ;;
    *) echo "unknown argument $1 (see the header of $0)" >&2; exit 2 ;;
  esac
done
[ -n "$label" ] || { echo "--label NAME is required (it names the rows)" >&2; exit 2; }
case "$system" in sync|launch|both) ;; *) echo "--system is sync, launch or both" >&2; exit 2 ;; esac
. scripts/lib.sh
out=research/results/solve
mkdir -p "$out"
csv="$out/solve.csv"
cpu=$(cpu_name)
[ -f "$csv" ] || echo "label,system,seed,stop_episode,stop_seconds,stop_check_seconds,episodes,collision_rate,reach_rate,solved,args,cpu" > "$csv"

# row SYSTEM SEED RUN SUMMARY.json: the stop and the evaluation's verdict, as one CSV row.
row() {
  local sys=$1 seed=$2 run=$3 summary=$4; shift 4
  "$colav" eval --model "$run/model.safetensors" --json > "$run/eval.json"
  python3 - "$label" "$sys" "$seed" "$summary" "$run/eval.json" "$*" "$cpu" >> "$csv" <<'PY'
import json, sys
label, sys_, seed, summary, ev, args, cpu = sys.argv[1:]
s, e = json.load(open(summary)), json.load(open(ev))
ep = s.get("solved_at_episode")
secs = s.get("solved_at_seconds")
if secs is None:
    secs = s.get("train_seconds", s.get("seconds"))
checks = s.get("stop_check_seconds", s.get("eval_seconds", 0.0))
ok = e["collision_rate"] == 0 and e["reach_rate"] >= 0.95
print(f"{label},{sys_},{seed},{ep if ep is not None else ''},{secs:.1f},{checks:.1f},{s['episodes']},"
      f"{e['collision_rate']:.2f},{e['reach_rate']:.2f},{'yes' if ok else 'no'},\"{args}\",\"{cpu}\"")
PY
  tail -n 1 "$csv"
}

for s in $seeds; do
  if [ "$system" != launch ]; then
    run="runs/solve-$label-sync-seed$s"
    train_sync "$run" iv "$s" --until-solved --no-eval "$@"
    row sync "$s" "$run" "$run/train.json" "$@"
  fi
  if [ "$system" != sync ]; then
    run="runs/solve-$label-launch-seed$s"
    rm -rf "$run"
    ./launch.sh --actors 2 --seed "$s" --run "$run" --until-solved --no-eval "$@" > "$run.log" 2>&1 \
      || { cat "$run.log"; exit 1; }
    row launch "$s" "$run" "$run/learner.json" "$@"
  fi
done
