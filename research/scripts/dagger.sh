#!/usr/bin/env bash
# Setting v by DAgger, with the escape planner as the teacher (research/examples/dagger.rs):
# the student acts, the planner labels every state it visits, the student is trained on all the
# labels so far; each attempt scored on the 100 evaluation episodes of v and of iv after every
# iteration. A run whose evaluations exist is kept, so the script goes on where it stopped.
# Writes research/results/setting-v/dagger/NAME-sSEED.csv (each iteration of a run) and
# research/results/setting-v/dagger.md (the last iteration of each run: what the run ends with; no
# iteration is picked by its scores).
#
# Usage: research/scripts/dagger.sh [--seeds "0"] [--only NAME]
set -euo pipefail
cd "$(dirname "$0")/../.."
seeds="0" only=""
while [ $# -gt 0 ]; do
  case "$1" in
    --seeds) seeds=$2; shift 2 ;;
    --only) only=$2; shift 2 ;;
    *) echo "unknown argument $1 (see the header of $0)" >&2; exit 2 ;;
  esac
done
cargo build --release --quiet -p colav-research --example dagger
runs=runs/dagger out=research/results/setting-v/dagger
mkdir -p "$runs" "$out"

# Plain imitation: the labels learnt through the cloning term alone (reward.scale 1e-9 leaves
# the TD term all but off), with the time left in the state (comau-3t), as the planner's lures
# are timed to the episode's end.
CLONE="--set env.state=comau-3t --set naf.bc_weight=1 --set reward.scale=1e-9"
# The attempts: NAME|what it changes|dagger arguments (after 10 iterations of 25 episodes and
# 20,000 updates each).
attempts=(
  "clone-3t|a plain student (its actions are the joint commands), comau-3t|--iterations 12 $CLONE"
  "clone-3t-fit|as clone-3t, 60,000 updates per iteration, naf.average_rate 1e-3|--updates 60000 --set naf.average_rate=0.001 $CLONE"
  "residual-3t|corrections to the potential field (env.residual apf), comau-3t|--set env.residual=apf $CLONE"
  "residual-3t-long|as residual-3t, 20 iterations (500 episodes)|--iterations 20 --set env.residual=apf $CLONE"
  "residual-3t-long-plans|as residual-3t-long, each plan's label stored 10 times|--iterations 20 --plan-weight 10 --set env.residual=apf $CLONE"
  "residual-3t-plans|as residual-3t, each plan's label stored 10 times, 32 target poses|--plan-weight 10 --poses 32 --set env.residual=apf $CLONE"
  "residual-3t-gate|as residual-3t, the student acting under env.residual_gate 0.05 in its rollouts and scores|--set env.residual=apf --set env.residual_gate=0.05 $CLONE"
  "residual-3t-gate-escape|as residual-3t-gate, the teacher also escaping where the field would be caught (--escape)|--escape --set env.residual=apf --set env.residual_gate=0.05 $CLONE"
  "residual-3t-gate-escape-plans|as residual-3t-gate-escape, each label from a plan or an escape stored 10 times|--escape --plan-weight 10 --set env.residual=apf --set env.residual_gate=0.05 $CLONE"
  "clone-3t-refuge|a plain student (as clone-3t), the teacher holding the refuge (home turned to base angle -2.6 rad) between its plans (--refuge -2.6)|--refuge -2.6 $CLONE"
)

for seed in $seeds; do
  for a in "${attempts[@]}"; do
    IFS='|' read -r name what args <<< "$a"
    [ -n "$only" ] && [ "$only" != "$name" ] && continue
    run=$runs/$name-s$seed
    if [ -f "$run/eval-v.json" ]; then echo "kept $run"; continue; fi
    echo "$name (seed $seed): $what"
    rm -rf "$run"
    # shellcheck disable=SC2086
    ./target/release/examples/dagger --out "$run" --iterations 10 --episodes 25 --updates 20000 \
      --set run.seed="$seed" $args > "$run.log" 2>&1 || { cat "$run.log"; exit 1; }
  done
done

python3 - "$runs" "$out" "${attempts[@]}" <<'PY'
import csv, json, os, shutil, sys
runs, out, attempts = sys.argv[1], sys.argv[2], sys.argv[3:]
rows = []
for a in attempts:
    name, what, _ = a.split("|", 2)
    for d in sorted(os.listdir(runs)):
        if not (d.startswith(name + "-s") and d[len(name) + 2:].isdigit()):
            continue
        run = os.path.join(runs, d)
        if not os.path.exists(os.path.join(run, "eval-v.json")):
            continue
        shutil.copy(os.path.join(run, "dagger.csv"), os.path.join(out, d + ".csv"))
        it = list(csv.DictReader(open(os.path.join(run, "dagger.csv"))))
        v = json.load(open(os.path.join(run, "eval-v.json")))
        iv = json.load(open(os.path.join(run, "eval-iv.json")))
        curve = " ".join(f"{float(r['v_collision']):.2f}/{float(r['v_reach']):.2f}" for r in it)
        rows.append([name, what, d[len(name) + 2:], len(it), it[-1]["transitions"],
                     f"{v['collision_rate']:.2f}", f"{v['reach_rate']:.2f}",
                     f"{v['time_on_target']:.3f}", f"{100 * v['mean_final_distance']:.1f}",
                     f"{iv['collision_rate']:.2f}", f"{iv['reach_rate']:.2f}",
                     it[-1]["seconds"], curve])
head = ["attempt", "what", "seed", "iterations", "transitions", "v collision", "v reach",
        "v time on target", "v final cm", "iv collision", "iv reach", "seconds",
        "v collision / reach after each iteration"]
with open(os.path.join(os.path.dirname(out), "dagger.md"), "w") as f:
    f.write("| " + " | ".join(head) + " |\n|" + "---|" * len(head) + "\n")
    for r in rows:
        f.write("| " + " | ".join(map(str, r)) + " |\n")
print(open(os.path.join(os.path.dirname(out), "dagger.md")).read())
PY
