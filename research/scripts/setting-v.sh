#!/usr/bin/env bash
# Setting v: what makes a policy trained against the adversary keep clear of it. Every attempt
# is a train-sync run on setting v (650 episodes, the paper's budget, unless it says), scored on the 100
# evaluation episodes of v and of iv (the same model, --setting iv), beside the potential field.
# A run whose evaluations exist is kept, so the script goes on where it stopped. Writes
# research/results/setting-v/attempts.csv and table.md.
#
# Usage: research/scripts/setting-v.sh [--seeds "0"] [--only NAME]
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
. scripts/lib.sh
runs=runs/setting-v out=research/results/setting-v
mkdir -p "$runs" "$out"

# The adversary's box widened to the whole workspace, behind the base too: the default box
# (x >= 0.3) leaves a refuge behind the base where the adversary cannot follow.
NO_REFUGE="--set obstacle.adversary_min=[-1.8,-1.8,0.3] --set obstacle.adversary_max=[1.8,1.8,2.2]"
# The one gain setting of the potential field's grid (research/examples/tune_apf.rs) that keeps
# clear and reaches in v.
TUNED="--set controllers.apf_eta=0.002 --set controllers.apf_influence=0.3"

# The attempts: NAME|what it changes|train-sync arguments. FROM_IV is the iv model trained
# first (transfer: a curriculum from iv to v); RUN:NAME is an earlier attempt's model; DEMOS
# is the potential field's demonstrations in v under the attempt's own reward (experience
# transfer), from the run seed's demonstration stream, not the evaluation episodes;
# PLANNER_DEMOS the same from the look-ahead planner (research/examples/escape_planner.rs),
# 200 episodes.
attempts=(
  "paper|the paper's reward (colav defaults)|"
  "contact500|+500 per step in contact (obstacle or floor)|--set reward.contact=500"
  "contact2000|+2000 per step in contact (obstacle or floor)|--set reward.contact=2000"
  "contact500-dref02|+500 in contact, d_ref 0.2 (the obstacle felt from further)|--set reward.contact=500 --set reward.d_ref=0.2"
  "contact500-from-iv|+500 in contact, from the iv model|--set reward.contact=500 --init-model FROM_IV"
  "smooth|obstacle term p 2, d_ref 0.3 (felt 30 cm off)|--set reward.p=2 --set reward.d_ref=0.3"
  "smooth-contact200-from-iv|p 2, d_ref 0.3, +200 in contact, from the iv model|--set reward.p=2 --set reward.d_ref=0.3 --set reward.contact=200 --init-model FROM_IV"
  "end-on-contact|a contact ends the episode, costing 10000|--set env.end_on_collision=true --set reward.contact=10000"
  "contact100|+100 per step in contact|--set reward.contact=100"
  "slow-attacker|+100 in contact, against a 0.1 m/s attacker|--set reward.contact=100 --set obstacle.speed=0.1"
  "slow-then-full|+100 in contact, from slow-attacker's model at 0.25 m/s|--set reward.contact=100 --init-model RUN:slow-attacker"
  "apf-demos|the paper's reward, the buffer seeded with 100 apf episodes of v|--init-replay DEMOS"
  "apf-demos-contact100|+100 in contact, the buffer seeded with 100 apf episodes of v|--set reward.contact=100 --init-replay DEMOS"
  "contact100-long|+100 in contact, three times the budget (1950 episodes)|--set reward.contact=100 --episodes 1950"
  "near-paper|state comau-3 (the obstacle seen from the arm's nearest point), the paper's reward|--set env.state=comau-3"
  "near-contact100|state comau-3, +100 in contact|--set env.state=comau-3 --set reward.contact=100"
  "near-contact500|state comau-3, +500 in contact|--set env.state=comau-3 --set reward.contact=500"
  "near-contact100-scale002|state comau-3, +100 in contact, reward.scale 0.002 (Q near 1)|--set env.state=comau-3 --set reward.contact=100 --set reward.scale=0.002"
  "near-smooth-contact100|state comau-3, p 2, d_ref 0.3, +100 in contact|--set env.state=comau-3 --set reward.contact=100 --set reward.p=2 --set reward.d_ref=0.3"
  "near-refuge-contact100|state comau-3, +100 in contact, from near-contact500's model (which keeps to the refuge)|--set env.state=comau-3 --set reward.contact=100 --init-model RUN:near-contact500"
  "near-refuge-c1-3000|state comau-3, +500 in contact, c1 3000 (the target weighs 3x), from near-contact500's model|--set env.state=comau-3 --set reward.contact=500 --set reward.c1=3000 --init-model RUN:near-contact500"
  "residual-apf|actions are corrections to the potential field's (residual RL), the paper's reward|--set env.residual=apf"
  "residual-apf-contact500|corrections to the potential field's, +500 in contact|--set env.residual=apf --set reward.contact=500"
  "residual-apf-contact50|corrections to the potential field's, +50 in contact|--set env.residual=apf --set reward.contact=50"
  "residual-apf-noise02|corrections to the potential field's, the paper's reward, exploration noise 0.2 (not 1)|--set env.residual=apf --set noise.scale=0.2"
  "residual-apf-noise02-contact100|corrections to the potential field's, +100 in contact, noise 0.2|--set env.residual=apf --set noise.scale=0.2 --set reward.contact=100"
  "residual-apf-scale01|corrections to the potential field's scaled by 0.1 (a nudge), the paper's reward|--set env.residual=apf --set env.residual_scale=0.1"
  "residual-apf-scale01-contact100|corrections scaled by 0.1, +100 in contact|--set env.residual=apf --set env.residual_scale=0.1 --set reward.contact=100"
  "residual-apf-scale02-contact100|corrections scaled by 0.2, +100 in contact|--set env.residual=apf --set env.residual_scale=0.2 --set reward.contact=100"
  "residual-apf-scale01-contact30|corrections scaled by 0.1, +30 in contact|--set env.residual=apf --set env.residual_scale=0.1 --set reward.contact=30"
  "residual-apf-scale005-contact100|corrections scaled by 0.05, +100 in contact|--set env.residual=apf --set env.residual_scale=0.05 --set reward.contact=100"
  "near-residual-apf-scale01-contact100|state comau-3, corrections scaled by 0.1, +100 in contact|--set env.state=comau-3 --set env.residual=apf --set env.residual_scale=0.1 --set reward.contact=100"
  "residual-tuned-apf-scale01-contact100|corrections scaled by 0.1 to the tuned potential field's (eta 0.002, influence 0.3: 0.01 / 0.01 alone), +100 in contact|--set env.residual=apf $TUNED --set env.residual_scale=0.1 --set reward.contact=100"
  "near-contact500-mupen1|state comau-3, +500 in contact, mu's pre-tanh values penalised beyond 2 (weight 1)|--set env.state=comau-3 --set reward.contact=500 --set naf.mu_penalty=1"
  "contact100-mupen1|+100 in contact, mu's pre-tanh values penalised beyond 2 (weight 1)|--set reward.contact=100 --set naf.mu_penalty=1"
  "near-residual-apf-contact500|state comau-3, corrections to the potential field's, +500 in contact|--set env.state=comau-3 --set env.residual=apf --set reward.contact=500"
  "near-contact100-no-refuge|state comau-3, +100 in contact, the adversary's box over the whole workspace (scored there)|--set env.state=comau-3 --set reward.contact=100 $NO_REFUGE"
  "timed-paper|state comau-3t (comau-3 with the time left), the paper's reward|--set env.state=comau-3t"
  "timed-contact500|state comau-3t, +500 in contact|--set env.state=comau-3t --set reward.contact=500"
  "timed-planner-demos|state comau-3t, the paper's reward, the buffer seeded with 200 planner episodes of v|--set env.state=comau-3t --init-replay PLANNER_DEMOS"
  "timed-planner-demos-contact100|state comau-3t, +100 in contact, the buffer seeded with 200 planner episodes of v|--set env.state=comau-3t --set reward.contact=100 --init-replay PLANNER_DEMOS"
  "timed-planner-bc1|state comau-3t, the paper's reward, 200 planner episodes of v in the buffer and cloned (naf.bc_weight 1)|--set env.state=comau-3t --set naf.bc_weight=1 --init-replay PLANNER_DEMOS"
  "timed-planner-bc1-contact100|state comau-3t, +100 in contact, 200 planner episodes of v in the buffer and cloned (naf.bc_weight 1)|--set env.state=comau-3t --set reward.contact=100 --set naf.bc_weight=1 --init-replay PLANNER_DEMOS"
  "timed-planner-bc10-contact100|state comau-3t, +100 in contact, 200 planner episodes of v in the buffer and cloned (naf.bc_weight 10)|--set env.state=comau-3t --set reward.contact=100 --set naf.bc_weight=10 --init-replay PLANNER_DEMOS"
  "timed-planner-bc100|state comau-3t, the paper's reward, 200 planner episodes of v in the buffer and cloned (naf.bc_weight 100)|--set env.state=comau-3t --set naf.bc_weight=100 --init-replay PLANNER_DEMOS"
  "timed-planner-bc100-contact100|state comau-3t, +100 in contact, 200 planner episodes of v in the buffer and cloned (naf.bc_weight 100)|--set env.state=comau-3t --set reward.contact=100 --set naf.bc_weight=100 --init-replay PLANNER_DEMOS"
  "timed-planner-clone-only|state comau-3t, 200 planner episodes of v cloned (naf.bc_weight 1) with the TD term all but off (reward.scale 1e-9)|--set env.state=comau-3t --set reward.scale=1e-9 --set naf.bc_weight=1 --init-replay PLANNER_DEMOS"
  "timed-window2-contact100|state comau-3t, +100 in contact, the tip term only in the last 2 s (reward.target_window)|--set env.state=comau-3t --set reward.contact=100 --set reward.target_window=2"
  "timed-window2-contact500|state comau-3t, +500 in contact, the tip term only in the last 2 s|--set env.state=comau-3t --set reward.contact=500 --set reward.target_window=2"
  "timed-window6-contact100|state comau-3t, +100 in contact, the tip term only in the last 6 s|--set env.state=comau-3t --set reward.contact=100 --set reward.target_window=6"
  "timed-window4-contact500|state comau-3t, +500 in contact, the tip term only in the last 4 s|--set env.state=comau-3t --set reward.contact=500 --set reward.target_window=4"
  "timed-window6-contact500|state comau-3t, +500 in contact, the tip term only in the last 6 s|--set env.state=comau-3t --set reward.contact=500 --set reward.target_window=6"
)

# evaluate RUN: its model on v and on iv, as eval-v.json and eval-iv.json, always against the
# obstacle at its default speed (an attempt may have trained against a slower one).
evaluate() {
  local speed=(--set obstacle.speed=0.25)
  "$colav" eval --model "$1/model.safetensors" --setting v "${speed[@]}" --json > "$1/eval-v.json"
  "$colav" eval --model "$1/model.safetensors" --setting iv "${speed[@]}" --json > "$1/eval-iv.json"
}

for seed in $seeds; do
  base="$runs/iv-base-s$seed"
  for a in "${attempts[@]}"; do
    IFS='|' read -r name what args <<< "$a"
    [ -n "$only" ] && [ "$name" != "$only" ] && continue
    dir="$runs/$name-s$seed"
    if [ -f "$dir/eval-iv.json" ]; then echo "kept $dir"; continue; fi
    if [[ $args == *FROM_IV* ]] && [ ! -f "$base/model.safetensors" ]; then
      echo "training the iv model the from-iv attempts start from (seed $seed)"
      train_sync "$base" iv "$seed"
    fi
    # shellcheck disable=SC2086 # the attempt's arguments are words
    args=${args//FROM_IV/$base/model.safetensors}
    if [[ $args =~ RUN:([a-z0-9-]+) ]]; then
      args=${args//RUN:${BASH_REMATCH[1]}/$runs/${BASH_REMATCH[1]}-s$seed/model.safetensors}
    fi
    if [[ $args == *PLANNER_DEMOS* ]]; then
      demos="$runs/$name-s$seed-demos.safetensors"
      cargo build --release --quiet -p colav-research --example escape_planner
      # shellcheck disable=SC2086 # the reward's --set words, without --init-replay PLANNER_DEMOS
      ./target/release/examples/escape_planner 5 200 --set run.seed="$seed" \
        ${args//--init-replay PLANNER_DEMOS/} --demos "$demos" > "$runs/$name-s$seed-demos.txt"
      args=${args//PLANNER_DEMOS/$demos}
    elif [[ $args == *DEMOS* ]]; then
      demos="$runs/$name-s$seed-demos.safetensors"
      # shellcheck disable=SC2086 # the reward's --set words, without --init-replay DEMOS
      "$colav" baseline --controller apf --setting v --set run.seed="$seed" --export-replay "$demos" \
        ${args//--init-replay DEMOS/} --json > /dev/null
      args=${args//DEMOS/$demos}
    fi
    train_sync "$dir" v "$seed" --no-eval $args
    evaluate "$dir"
    echo "$name seed $seed ($what): $(train_seconds "$dir") s"
  done
done
# Written beside and renamed, so that a second copy of this script reading them meanwhile
# never sees half a file.
"$colav" baseline --controller apf --setting v --json > "$out/apf-v.json.$$"
"$colav" baseline --controller apf --setting iv --json > "$out/apf-iv.json.$$"
# shellcheck disable=SC2086 # the box's --set words
"$colav" baseline --controller apf --setting v $NO_REFUGE --json > "$out/apf-v-no-refuge.json.$$"
# shellcheck disable=SC2086 # the gains' --set words
"$colav" baseline --controller apf --setting v $TUNED --json > "$out/apf-tuned-v.json.$$"
# shellcheck disable=SC2086
"$colav" baseline --controller apf --setting iv $TUNED --json > "$out/apf-tuned-iv.json.$$"
for f in apf-v apf-iv apf-v-no-refuge apf-tuned-v apf-tuned-iv; do mv "$out/$f.json.$$" "$out/$f.json"; done
python3 - "$runs" "$out" "${attempts[@]}" <<'PY'
import json, os, sys
runs, out, attempts = sys.argv[1], sys.argv[2], sys.argv[3:]
rows = []
def row(name, what, seed, v, iv, secs):
    return [name, what, seed, f"{v['collision_rate']:.2f}", f"{v['reach_rate']:.2f}",
            f"{v['time_on_target']:.2f}", f"{100 * v['mean_final_distance']:.1f}",
            f"{100 * v['min_clearance']['median']:.1f}", f"{iv['collision_rate']:.2f}",
            f"{iv['reach_rate']:.2f}", secs]
load = lambda p: json.load(open(p))
rows.append(row("apf", "potential field", "-", load(f"{out}/apf-v.json"), load(f"{out}/apf-iv.json"), "-"))
rows.append(row("apf-no-refuge", "potential field, the adversary's box over the whole workspace", "-",
                load(f"{out}/apf-v-no-refuge.json"), load(f"{out}/apf-iv.json"), "-"))
rows.append(row("apf-tuned", "potential field, the one gain setting of the grid that reaches in v (eta 0.002, influence 0.3)",
                "-", load(f"{out}/apf-tuned-v.json"), load(f"{out}/apf-tuned-iv.json"), "-"))
# Rows of runs no longer on this machine (runs/ is not kept in the repository) stay as the
# table had them; a run that is here replaces its row.
kept = {}
if os.path.exists(f"{out}/attempts.csv"):
    for line in open(f"{out}/attempts.csv").read().splitlines()[1:]:
        r = [x.replace(";", ",") for x in line.split(",")]
        kept[(r[0], r[2])] = r
for a in attempts:
    name, what, _ = a.split("|", 2)
    here = {}
    for d in sorted(os.listdir(runs)):
        if not d.startswith(name + "-s") or not os.path.exists(f"{runs}/{d}/eval-iv.json"):
            continue
        seed = d[len(name) + 2:]
        if not seed.isdigit():
            continue
        secs = round(load(f"{runs}/{d}/train.json")["train_seconds"])
        here[seed] = row(name, what, seed, load(f"{runs}/{d}/eval-v.json"), load(f"{runs}/{d}/eval-iv.json"), secs)
    for (n, seed), r in kept.items():
        if n == name and seed not in here:
            here[seed] = r
    rows.extend(here[k] for k in sorted(here, key=int))
head = ["attempt", "what", "seed", "v collision", "v reach", "v time on target", "v final cm",
        "v median min clearance cm", "iv collision", "iv reach", "train s"]
with open(f"{out}/attempts.csv", "w") as f:
    f.write(",".join(head) + "\n")
    for r in rows:
        f.write(",".join(str(x).replace(",", ";") for x in r) + "\n")
with open(f"{out}/table.md", "w") as f:
    f.write("| " + " | ".join(head) + " |\n|" + "---|" * len(head) + "\n")
    for r in rows:
        f.write("| " + " | ".join(str(x) for x in r) + " |\n")
print(open(f"{out}/table.md").read())
PY
