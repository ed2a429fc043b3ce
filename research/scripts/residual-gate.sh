#!/usr/bin/env bash
# Setting v: the residual DAgger students (research/scripts/dagger.sh, runs/dagger/residual-*) acting
# under env.residual_gate, which drops every correction whose entries are all small, so the
# potential field acts alone there. Each student is scored on the 100 evaluation episodes of v
# and on 100 held-out ones (seed 2000000, for choosing a gate without the evaluation episodes),
# and for the gates of --fresh-gates on 1,000 more (seed 3000000: a collision rate of 0.07 on
# 100 episodes is 7 +- 2.6 of them), beside the potential field alone. No training: a few
# seconds a student (1,000 episodes of v take about 1.4 s on one core). Writes
# research/results/setting-v/residual-gate.csv, and research/results/setting-v/dagger-reaches.csv: for every DAgger student (each as it acts in its own
# configuration) and the potential field, the evaluation episodes of v it ends on the target and
# those it collides in.
#
# Usage: research/scripts/residual-gate.sh [--gates "0 0.02 0.05 0.1 0.2 0.3"] [--fresh-gates "0 0.05"]
set -euo pipefail
cd "$(dirname "$0")/../.."
gates="0 0.02 0.05 0.1 0.2 0.3" fresh_gates="0 0.05"
while [ $# -gt 0 ]; do
  case "$1" in
    --gates) gates=$2; shift 2 ;;
    --fresh-gates) fresh_gates=$2; shift 2 ;;
    *) echo "unknown argument $1 (see the header of $0)" >&2; exit 2 ;;
  esac
done
. scripts/lib.sh
out=research/results/setting-v/residual-gate.csv
# score [DECIMALS]: collision, reach and clean reach (on target without a collision) rates of an
# evaluation's JSON on stdin.
score() { python3 -c "import json, sys; r = json.load(sys.stdin); d = int(sys.argv[1]); print(','.join(f'{r[k]:.{d}f}' for k in ('collision_rate', 'reach_rate', 'clean_reach_rate')))" "${1:-2}"; }
fresh=(--seed 3000000 --episodes 1000)
apf=("$colav" baseline --controller apf --setting v --json)
{
  echo "student,gate,v collision,v reach,v clean reach,held-out collision,held-out reach,held-out clean reach,1000 fresh collision,1000 fresh reach,1000 fresh clean reach"
  echo "apf (no student),-,$("${apf[@]}" | score),$("${apf[@]}" --seed 2000000 | score),$("${apf[@]}" "${fresh[@]}" | score 3)"
  for m in runs/dagger/residual-*/model.safetensors; do
    name=$(basename "$(dirname "$m")")
    for g in $(printf '%s\n' $gates $fresh_gates | sort -gu); do
      ev=("$colav" eval --model "$m" --setting v --set env.residual_gate="$g" --json)
      more=",,"
      [[ " $fresh_gates " == *" $g "* ]] && more=$("${ev[@]}" "${fresh[@]}" | score 3)
      echo "$name,$g,$("${ev[@]}" | score),$("${ev[@]}" --seed 2000000 | score),$more"
    done
  done
} > "$out.$$"
mv "$out.$$" "$out"
cat "$out"
# reaches: the evaluation episodes a --per-episode JSON on stdin reaches, collides in, and
# reaches without a collision (space-separated indices).
reaches() {
  python3 -c '
import json, sys
r = json.load(sys.stdin)
hit = {e["index"] for e in r["per_episode"] if e["hit_obstacle"] or e["hit_floor"]}
on = {e["index"] for e in r["per_episode"] if e["final_distance"] <= r["reach_radius"]}
print(",".join(" ".join(map(str, sorted(x))) for x in (on, hit, on - hit)))'
}
out=research/results/setting-v/dagger-reaches.csv
{
  echo "student,reached,collided,reached without a collision"
  echo "apf (no student),$("${apf[@]}" --per-episode | reaches)"
  for m in runs/dagger/*/model.safetensors; do
    echo "$(basename "$(dirname "$m")"),$("$colav" eval --model "$m" --setting v --json --per-episode | reaches)"
  done
} > "$out.$$"
mv "$out.$$" "$out"
cat "$out"
