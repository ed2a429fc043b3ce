#!/usr/bin/env bash
# The paper's experiments (section IV.A) at this project's speed, with `colav train-sync`, two
# trainings at a time (one per core), 650 episodes each (the paper's budget):
#   Fig. 3  training on settings i-iv from scratch, with their curves;
#   Fig. 4  what setting iii (random target, deterministic obstacle) learnt, transferred to
#           training on setting iv (random target, random obstacle): by model only, experience
#           only, both, and potential-field demonstrations on iv, against training from scratch,
#           at several seeds;
#   Fig. 5  clearance and tip distance over an episode of setting iv after experience transfer.
# Writes the runs to runs/paper/, the table to results/paper/fig4.csv, the figures to docs/img/
# and docs/results/paper.md (figures, table, what they show, the script's wall-clock time).
# --report-only redoes the evaluations, figures and docs/results/paper.md from the runs already in
# runs/paper/ (the training phase's time is kept from when it ran).
# Usage: scripts/paper.sh [--seeds "0 1 2"] [--episodes 650] [--demos 200] [--report-only]
set -euo pipefail
cd "$(dirname "$0")/.."
seeds="0 1 2" episodes=650 demos=200 report_only=0
while [ $# -gt 0 ]; do
  case "$1" in
    --seeds) seeds=$2; shift 2 ;;
    --episodes) episodes=$2; shift 2 ;;
    --demos) demos=$2; shift 2 ;;
    --report-only) report_only=1; shift ;;
    *) echo "unknown argument $1 (see the header of $0)" >&2; exit 2 ;;
  esac
done
start=$(date +%s)
. scripts/lib.sh
root=runs/paper
mkdir -p "$root/fig3" "$root/fig4" results/paper docs/img
# Learning-curve points every 25 episodes (20 evaluation episodes each) for a finer "episodes
# until solved".
curve=(--set run.eval_every=25)

src="$root/fig3/iii"
runs=()
for s in $seeds; do for c in scratch model experience both apf-demos; do runs+=("$c-s$s"); done; done

fig3() {
  train_sync "$root/fig3/$1" "$1" 0 --episodes "$episodes" "${curve[@]}"
  echo "fig3: setting $1 trained in $(train_seconds "$root/fig3/$1") s"
}
# fig4 CONDITION-sSEED: one training on setting iv.
fig4() {
  local name=$1 cond=${1%-s*} seed=${1##*-s} init=()
  case "$cond" in
    scratch) ;;
    model) init=(--init-model "$src/model.safetensors") ;;
    experience) init=(--init-replay "$src/replay.safetensors") ;;
    both) init=(--init-model "$src/model.safetensors" --init-replay "$src/replay.safetensors") ;;
    apf-demos) init=(--init-replay "$root/apf-demos-iv.safetensors") ;;
  esac
  train_sync "$root/fig4/$name" iv "$seed" --episodes "$episodes" "${curve[@]}" "${init[@]}"
  echo "fig4: $name trained in $(train_seconds "$root/fig4/$name") s"
}
# Everything that trains: Fig. 3's four settings, the demonstrations, Fig. 4's runs.
train_all() {
  two_at_a_time fig3 i ii iii iv
  "$colav" baseline --controller apf --setting iv --episodes "$demos" \
    --export-replay "$root/apf-demos-iv.safetensors" > "$root/apf-demos-iv.txt"
  echo "demonstrations: $demos potential-field episodes on setting iv"
  two_at_a_time fig4 "${runs[@]}"
}
if [ "$report_only" = 0 ]; then
  train_all
  echo $(( $(date +%s) - start )) > "$root/train-seconds"
fi
report_start=$(date +%s)

# What the source model does on setting iv before any training there (zero-shot).
"$colav" eval --model "$src/model.safetensors" --setting iv --json > "$root/zero-shot-iv.json"
# The demonstrator itself on the evaluation episodes, for comparison.
"$colav" baseline --controller apf --setting iv --json > "$root/apf-eval-iv.json"

# Held-out evaluation episodes (another episode set than the 100 the runs were judged on).
for r in "$root"/fig3/* "$root"/fig4/*; do
  [ -d "$r" ] || continue
  "$colav" eval --model "$r/model.safetensors" --seed 2000000 --json > "$r/eval-heldout.json"
done

# Fig. 5: the experience-transfer model of seed 0 on the evaluation episodes, traced; the
# episode that came closest to the obstacle is drawn.
exp0="$root/fig4/experience-s${seeds%% *}"
"$colav" eval --model "$exp0/model.safetensors" --json --per-episode --trace "$root/fig5-trace.csv" \
  > "$root/fig5-eval.json"
closest=$(python3 -c "import json,sys; e=json.load(open(sys.argv[1]))['per_episode']; print(min(e, key=lambda r: r['min_clearance'])['index'])" "$root/fig5-eval.json")

"$colav" plot "$root"/fig3/i "$root"/fig3/ii "$root"/fig3/iii "$root"/fig3/iv --out "$root/fig3" > /dev/null
for s in i ii iii iv; do "$colav" plot "$root/fig3/$s" --out "docs/img/fig3-$s" > /dev/null; done
"$colav" plot "${runs[@]/#/$root/fig4/}" --out "$root/fig4" > /dev/null
"$colav" plot --trace "$root/fig5-trace.csv" --episode "$closest" --out "$root" > /dev/null
cp "$root/fig3/compare.png" docs/img/fig3-curves.png
cp "$root/fig4/compare.png" docs/img/fig4-transfer.png
cp "$root/trace.png" docs/img/fig5-episode.png

seconds=$(( $(cat "$root/train-seconds") + $(date +%s) - report_start ))
python3 scripts/paper_report.py --root "$root" --seconds "$seconds" --episodes "$episodes" \
  --demos "$demos" --fig5-episode "$closest" --csv results/paper/fig4.csv --out docs/results/paper.md
echo "wrote docs/results/paper.md; the script's time: ${seconds} s"
