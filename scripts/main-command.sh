#!/usr/bin/env bash
# The policy the main command trains, over seeds and obstacle behaviours: for each seed,
# `./launch.sh --actors 2 --seed S` with the built-in defaults, then its greedy policy on the
# 100 evaluation episodes, on 100 held-out ones (seed 2000000), and on the obstacle-behaviour
# suite (`colav eval --suite`, the evaluation episodes once per behaviour); beside it the
# potential field on the same suite, as published (no filter) and behind the safety filter.
# Writes runs to runs/main-command/, one row per seed to results/main-command/seeds.csv, each
# suite to results/main-command/<name>/suite.json and .png, and the table of
# docs/results/main-command.md to results/main-command/table.md.
# Usage: scripts/main-command.sh [--seeds "0 1 2 3 4 5 6 7"] [--tag NAME] [--set k=v ...]
#        scripts/main-command.sh --report-only [--tag NAME]
# --tag names a variant (default "main"): its runs and rows are kept apart; --set passes a
# configuration override to every training (and so to its model and evaluations).
set -euo pipefail
cd "$(dirname "$0")/.."
seeds="0 1 2 3 4 5 6 7" tag=main report_only=0 sets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seeds) seeds=$2; shift 2 ;;
    --tag) tag=$2; shift 2 ;;
    --set) sets+=(--set "$2"); shift 2 ;;
    --report-only) report_only=1; shift ;;
    *) echo "unknown argument $1 (see the header of $0)" >&2; exit 2 ;;
  esac
done
. scripts/lib.sh
out=results/main-command root=runs/main-command/$tag
mkdir -p "$out" "$root"
csv=$out/seeds.csv
[ -f "$csv" ] || echo "tag,seed,train_s,collision,reach,clean_reach,held_out_collision,held_out_reach,cpu,commit" > "$csv"
cpu="$(cpu_name)" commit="$(git rev-parse --short HEAD)"

field() { python3 -c "import json, sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])" "$1" "$2"; }

if [ "$report_only" = 0 ]; then
  for s in $seeds; do
    run=$root/s$s
    rm -rf "$run"
    echo "== $tag seed $s"
    ./launch.sh --actors 2 --seed "$s" --run "$run" --no-eval "${sets[@]}" > "$run.log" 2>&1 \
      || { tail -20 "$run.log"; exit 1; }
    train_s=$(python3 -c "import json, sys; print(round(json.load(open(sys.argv[1]))['seconds']))" "$run/learner.json")
    "$colav" eval --model "$run/model.safetensors" --json > "$run/eval.json"
    "$colav" eval --model "$run/model.safetensors" --seed 2000000 --json > "$run/held-out.json"
    "$colav" eval --model "$run/model.safetensors" --suite "$out/$tag-s$s" > "$run/suite.txt"
    echo "$tag,$s,$train_s,$(field "$run/eval.json" collision_rate),$(field "$run/eval.json" reach_rate),$(field "$run/eval.json" clean_reach_rate),$(field "$run/held-out.json" collision_rate),$(field "$run/held-out.json" reach_rate),\"$cpu\",$commit" >> "$csv"
    tail -1 "$csv"
  done
  "$colav" baseline --controller apf --suite "$out/apf" > /dev/null
  "$colav" baseline --controller apf --safety-filter --suite "$out/apf-filtered" > /dev/null
fi

# The table: per seed, setting iv, then per behaviour the policy against the potential field.
python3 - "$out" "$tag" <<'PY'
import csv, json, os, sys
out, tag = sys.argv[1], sys.argv[2]
rows = [r for r in csv.DictReader(open(f"{out}/seeds.csv")) if r["tag"] == tag]
# The last row of each seed is the one kept (a rerun appends).
by_seed = {r["seed"]: r for r in rows}
lines = ["| seed | training s | collision | reach | held-out collision | held-out reach | iv solved |", "|---|---|---|---|---|---|---|"]
for s, r in sorted(by_seed.items(), key=lambda kv: int(kv[0])):
    ok = all(float(r[k]) == 0 for k in ("collision", "held_out_collision")) and min(float(r["reach"]), float(r["held_out_reach"])) >= 0.95
    lines.append(f"| {s} | {r['train_s']} | {float(r['collision']):.2f} | {float(r['reach']):.2f} | {float(r['held_out_collision']):.2f} | {float(r['held_out_reach']):.2f} | {'yes' if ok else 'no'} |")
suites = {s: json.load(open(f"{out}/{tag}-s{s}/suite.json")) for s in by_seed if os.path.exists(f"{out}/{tag}-s{s}/suite.json")}
apf = {r["behaviour"]: r for r in json.load(open(f"{out}/apf/suite.json"))["rows"]}
apf_f = {r["behaviour"]: r for r in json.load(open(f"{out}/apf-filtered/suite.json"))["rows"]}
lines += ["", "Collision rate / clean reach rate per behaviour (100 evaluation episodes each):", ""]
head = "| behaviour | potential field | field, filtered | " + " | ".join(f"seed {s}" for s in sorted(suites, key=int)) + " | seeds no worse than the field |"
lines += [head, "|" + "---|" * (head.count("|") - 1)]
for b in apf:
    cells, ok = [], 0
    for s in sorted(suites, key=int):
        r = next(x for x in suites[s]["rows"] if x["behaviour"] == b)
        cells.append(f"{r['collision_rate']:.2f} / {r['clean_reach_rate']:.2f}")
        bound = apf[b]["collision_rate"] if apf[b]["collision_rate"] > 0 else 0.05
        ok += r["collision_rate"] <= bound
    f, g = apf[b], apf_f[b]
    lines.append(f"| {b} | {f['collision_rate']:.2f} / {f['clean_reach_rate']:.2f} | {g['collision_rate']:.2f} / {g['clean_reach_rate']:.2f} | " + " | ".join(cells) + f" | {ok} of {len(suites)} |")
open(f"{out}/table-{tag}.md", "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PY
