#!/usr/bin/env bash
# Where the adversary catches a policy: for each model, `colav eval --trace` of 100 tuning
# episodes (seed 777; never the evaluation or held-out ones) under setting v's adversary, then
# for each episode that collides, which joints were within 0.05 rad of a limit at the first
# contact, and the tool tip's height there (the floor barrier keeps capsules 0.2 m up).
#
#   research/scripts/cornered.sh MODEL ...
#       one line per model to stdout and to research/results/cornered/cornered.csv
set -euo pipefail
cd "$(dirname "$0")/../.."
[ $# -gt 0 ] || { sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
. scripts/lib.sh
out=research/results/cornered
mkdir -p "$out"
[ -f "$out/cornered.csv" ] || echo "model,episodes,collided,two_or_more_joints_at_a_limit,contacts_per_joint_at_a_limit,median_tip_z_at_contact,cpu,commit" > "$out/cornered.csv"
cpu="$(cpu_name)" commit="$(git rev-parse --short HEAD)"
for m in "$@"; do
  trace="$(mktemp)"
  "$colav" eval --model "$m" --seed 777 --episodes 100 --set obstacle.behaviour=adversary --trace "$trace" > /dev/null 2>&1
  line=$(python3 - "$trace" <<'PY'
import csv, math, statistics, sys
lo = [math.radians(x) for x in (-152.5, -15, -155, -180, -125, -180)]
hi = [math.radians(x) for x in (152.5, 195, 125, 180, 125, 180)]
first = {}
episodes = set()
for r in csv.DictReader(open(sys.argv[1])):
    episodes.add(r["episode"])
    if r["collided"] == "1" and r["episode"] not in first:
        first[r["episode"]] = r
per_joint, cornered, tip_z = {}, 0, []
for r in first.values():
    q = [float(r[f"q{i}"]) for i in range(1, 7)]
    at = [i + 1 for i in range(6) if q[i] - lo[i] < 0.05 or hi[i] - q[i] < 0.05]
    cornered += len(at) >= 2
    for j in at:
        per_joint[j] = per_joint.get(j, 0) + 1
    tip_z.append(float(r["tip_z"]))
joints = " ".join(f"j{j}:{n}" for j, n in sorted(per_joint.items()))
z = f"{statistics.median(tip_z):.2f}" if tip_z else ""
print(f'{len(episodes)},{len(first)},{cornered},"{joints}",{z}')
PY
)
  rm -f "$trace"
  echo "$m,$line,\"$cpu\",$commit" | tee -a "$out/cornered.csv"
done
