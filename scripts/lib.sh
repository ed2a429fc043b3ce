# Shared by the experiment scripts: sourced (from the repository root), not run. Builds the
# release binary when it is missing or stale, unless the sourcing script set build_later=1 (it
# then calls build_colav before it first runs the binary). COLAV_BIN names a binary to use as it
# is instead (launch.sh takes it too), so that an experiment keeps one build while the sources
# change beside it.
build_colav() { [ -n "${COLAV_BIN:-}" ] || cargo build --release --quiet --bin colav; }
if [ "${build_later:-0}" != 1 ]; then build_colav; fi
mkdir -p runs
colav=${COLAV_BIN:-./target/release/colav}

# train_sync RUN SETTING SEED [TRAIN-SYNC ARGS...]: a fresh train-sync run into RUN, its output
# in RUN.log (printed if it fails). A fixed budget, as the paper trained: every episode of
# --episodes (the paper's 650 unless the arguments say), no stop when solved.
train_sync() {
  local run=$1 setting=$2 seed=$3; shift 3
  local budget=(--episodes 650)
  case " $* " in *" --episodes "*) budget=() ;; esac
  rm -rf "$run"
  "$colav" train-sync --setting "$setting" --seed "$seed" --run "$run" --quiet \
    --set run.until_solved=false "${budget[@]}" "$@" > "$run.log" 2>&1 || { cat "$run.log"; return 1; }
}

# tuning_reach MODEL [EVAL ARGS...]: "collision,reach" of MODEL's policy on the 1,000 tuning
# episodes (seed 777) that research/ chooses its settings on, never the evaluation or held-out
# ones.
tuning_reach() {
  "$colav" eval --model "$@" --seed 777 --episodes 1000 --json 2>/dev/null |
    python3 -c "import json, sys; j = json.load(sys.stdin); print(f\"{j['collision_rate']},{j['reach_rate']}\")"
}

# train_seconds RUN: the run's training wall-clock (train.json), whole seconds.
train_seconds() {
  python3 -c "import json, sys; print(round(json.load(open(sys.argv[1]))['train_seconds']))" "$1/train.json"
}

# at_a_time N FUNCTION ITEM... -- ARGS...: runs `FUNCTION ITEM ARGS...` for every item, N at a
# time; fails if any fails (after the others have run).
at_a_time() {
  local n=$1 f=$2; shift 2
  local items=()
  while [ $# -gt 0 ] && [ "$1" != -- ]; do items+=("$1"); shift; done
  [ $# -gt 0 ] && shift
  local pids=() failed=0
  for i in "${items[@]}"; do
    "$f" "$i" "$@" & pids+=($!)
    if [ ${#pids[@]} -ge "$n" ]; then wait "${pids[0]}" || failed=1; pids=("${pids[@]:1}"); fi
  done
  for p in "${pids[@]}"; do wait "$p" || failed=1; done
  return $failed
}

# two_at_a_time FUNCTION ITEM... -- ARGS...: at_a_time 2, one per core of the 2-core machine
# the figures were measured on.
two_at_a_time() { at_a_time 2 "$@"; }

# cpu_name: this machine's CPU model, family and model numbers, and whether it has AVX-512, for
# the rows of results (the machines these scripts run on differ from one session to the next,
# and so do the seconds). The numbers are there because virtual machines may name two CPU
# generations alike ("AMD EPYC" for family 25 and family 26).
cpu_name() {
  local cpu family model
  cpu="$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -n 1)"
  family="$(sed -n 's/^cpu family[[:space:]]*: //p' /proc/cpuinfo | head -n 1)"
  model="$(sed -n 's/^model[[:space:]]*: //p' /proc/cpuinfo | head -n 1)"
  cpu="$cpu (family $family model $model)"
  if grep -qw avx512f /proc/cpuinfo; then echo "$cpu, AVX-512"; else echo "$cpu, no AVX-512"; fi
}
