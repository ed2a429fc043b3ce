#!/usr/bin/env bash
# Scaling on CPU count: runs the actor-learner system with 1, 2, ... N actors (default: up to
# the number of cores) for a fixed wall-clock time each and records env steps/s, learner
# updates/s, inserts/s, replay ratio and policy lag into results/scaling/scaling.csv and a plot,
# results/scaling/scaling.svg.
#   scripts/scaling.sh [--max-actors N] [--seconds S] [--ratio R] [--queue Q]
# R = 0: the learner runs free; Q: actors.queue_batches, 64 by default here (the run's default,
# 2, keeps training data fresh but holds free-running actors back; at 8 an actor still spent
# 45 % of its time blocked on the full queue while the learner did 16 updates between drains).
set -euo pipefail
cd "$(dirname "$0")/.."
max=$(nproc) seconds=30 ratio=0 queue=64
while [ $# -gt 0 ]; do
  case "$1" in
    --max-actors) max="$2"; shift 2 ;;
    --seconds) seconds="$2"; shift 2 ;;
    --ratio) ratio="$2"; shift 2 ;;
    --queue) queue="$2"; shift 2 ;;
    *) echo "usage: $0 [--max-actors N] [--seconds S] [--ratio R] [--queue Q]" >&2; exit 2 ;;
  esac
done
out=results/scaling
mkdir -p "$out"
echo "actors,seconds,env_steps_per_s,updates_per_s,inserts_per_s,replay_ratio,policy_lag" > "$out/scaling.csv"
for ((n = 1; n <= max; n++)); do
  run="runs/scaling-$n"
  rm -rf "$run"
  ./launch.sh --actors "$n" --run "$run" --max-seconds "$seconds" --no-eval --episodes 1000000 \
    --set "learner.replay_ratio=$ratio" --set "actors.queue_batches=$queue" > "$run.log" 2>&1 || { cat "$run.log"; exit 1; }
  python3 - "$run" "$n" >> "$out/scaling.csv" <<'PY'
import csv, json, sys
run, n = sys.argv[1], sys.argv[2]
s = json.load(open(f"{run}/learner.json"))
rows = [r for r in csv.DictReader(open(f"{run}/metrics.csv")) if r["kind"] == "learner" and r["policy_lag"]]
lag = sum(float(r["policy_lag"]) for r in rows) / max(len(rows), 1)
t = s["seconds"]
# Every inserted transition is one environment step of some actor.
print(f"{n},{t:.1f},{s['inserted'] / t:.0f},{s['updates'] / t:.0f},{s['inserted'] / t:.0f},{s['replay_ratio']:.2f},{lag:.2f}")
PY
  tail -n 1 "$out/scaling.csv"
done
python3 - "$out" <<'PY'
import csv, sys
out = sys.argv[1]
rows = list(csv.DictReader(open(f"{out}/scaling.csv")))
w, h, m = 660, 400, 75
xs = [int(r["actors"]) for r in rows]
series = [("env_steps_per_s", "#1f77b4", "env steps/s"), ("updates_per_s", "#d62728", "updates/s")]
# A log scale: steps/s and updates/s differ by two orders of magnitude.
import math
vals = [float(r[k]) for r in rows for k, _, _ in series if float(r[k]) > 0]
lo = 10 ** math.floor(math.log10(min(vals))) if vals else 1
hi = 10 ** math.ceil(math.log10(max(vals))) if vals else 10
def px(x): return m + (x - 1) / max(max(xs) - 1, 1) * (w - 2 * m)
def py(y): return h - m - (math.log10(max(y, lo)) - math.log10(lo)) / (math.log10(hi) - math.log10(lo)) * (h - 2 * m)
svg = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">',
       f'<rect width="{w}" height="{h}" fill="white"/>',
       f'<line x1="{m}" y1="{h-m}" x2="{w-m}" y2="{h-m}" stroke="black"/><line x1="{m}" y1="{m}" x2="{m}" y2="{h-m}" stroke="black"/>',
       f'<text x="{w/2}" y="{h-15}" text-anchor="middle">actors</text>',
       f'<text x="{w/2}" y="25" text-anchor="middle">colav scaling ({rows[0]["seconds"]} s per point; log scale)</text>']
for x in xs:
    svg.append(f'<text x="{px(x)}" y="{h-m+18}" text-anchor="middle">{x}</text>')
y = lo
while y <= hi:
    svg.append(f'<line x1="{m}" y1="{py(y)}" x2="{w-m}" y2="{py(y)}" stroke="#ddd"/>')
    svg.append(f'<text x="{m-6}" y="{py(y)+4}" text-anchor="end">{y:,.0f}</text>')
    y *= 10
for i, (key, color, label) in enumerate(series):
    pts = " ".join(f"{px(int(r['actors']))},{py(float(r[key]))}" for r in rows)
    svg.append(f'<polyline points="{pts}" fill="none" stroke="{color}" stroke-width="2"/>')
    for r in rows:
        x, y = px(int(r["actors"])), py(float(r[key]))
        svg.append(f'<circle cx="{x}" cy="{y}" r="3" fill="{color}"/>')
        svg.append(f'<text x="{x+6}" y="{y-6}" fill="{color}">{float(r[key]):,.0f}</text>')
    svg.append(f'<text x="{w-m-120}" y="{m+16*i}" fill="{color}">{label}</text>')
svg.append("</svg>")
open(f"{out}/scaling.svg", "w").write("\n".join(svg))
PY
echo "wrote $out/scaling.csv and $out/scaling.svg"
