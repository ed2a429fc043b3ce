#!/usr/bin/env bash
# Trains NAF with one learner and N actor processes over iceoryx2 shared memory, then evaluates
# the final policy on the fixed evaluation episodes.
#
#   ./launch.sh --actors N [--setting i..v] [--episodes N] [--seed S] [--config FILE]
#               [--set section.key=value ...] [--run DIR] [--max-seconds S] [--no-eval]
#               [--init-model FILE [--keep-optimizer]] [--init-replay FILE ...] [--until-solved]
#               [--listen tcp/ADDR:PORT [--remote-actors M] [--learner-name NAME ...] [--insecure]]
#   ./launch.sh --resume DIR [--actors N] [--remote-actors M] [--episodes N] [--max-seconds S] [--no-eval]
#
# --episodes counts the episodes of all actors together, the most the run trains (default
# run.episodes = 975, 1.5 times the paper's 650). The run lives in runs/<UTC time>-<pid> unless
# --run names a directory. --init-model starts from another run's weights, --init-replay
# (repeatable) fills the replay buffer from replay files first. --resume goes on with an
# interrupted run from its last checkpoint; of a run that listens, it starts the local actors
# only (the run's credentials folders count the remote ones; --remote-actors says how many
# where it has none) and listens for the remote ones again.
# The run stops once the task is solved on the stop check's own episodes (run.until_solved, on by
# default; run.stop_episodes, checked every run.eval_every episodes; never the evaluation
# episodes, which then judge it); --set run.until_solved=false trains every episode, and
# --until-solved, the default now, is kept for the command lines that say it. Ctrl-C
# or SIGTERM asks the learner to stop: it tells the actors, they send their last batches and say
# goodbye, the model and checkpoint are saved, and the run exits 130, marked interrupted and not
# evaluated. An actor that dies is restarted; the learner dying ends the run with its status.
# --listen also takes actors from other hosts over Zenoh; --remote-actors M of them (ids N to
# N+M-1, at least 1) count toward the run's goodbyes: start them there with
# scripts/remote-actors.sh, whose command line this prints. The run gets its own TLS certificates
# and one credential per remote actor (scripts/remote-credentials.sh: RUN/remote/learner and
# RUN/remote/actor-K) and listens on TLS: actor K connects only with RUN/remote/actor-K, and may
# send only as actor K; copy each folder to the host that runs that actor. Actors
# check that the learner's certificate names the address they connect to: ADDR, or for a
# wildcard (0.0.0.0, [::]) this host's names and addresses; --learner-name adds one (a name or
# address the actors reach this host by through a relay, NAT or DNS).
# --insecure listens without them, which beyond loopback lets anyone who reaches the port in.
# A run that listens needs Zenoh, which the default build leaves out: launch.sh builds it in.
set -euo pipefail
cd "$(dirname "$0")"

actors="" run="" resume="" evaluate=1 listen="" remote="" insecure=0
cfg_args=() learner_args=() init_args=() episodes=() names=()
# The comment block at the top, whole, whatever its length.
usage() { sed -n '2,/^[^#]/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
  case "$1" in
    --actors|--setting|--episodes|--seed|--config|--set|--run|--max-seconds|--init-model|\
    --init-replay|--resume|--listen|--remote-actors|--learner-name)
      if [ $# -lt 2 ]; then echo "launch.sh: $1 needs a value" >&2; usage >&2; exit 2; fi ;;&
    --actors) actors="$2"; shift 2 ;;
    --setting) cfg_args+=(--setting "$2"); shift 2 ;;
    --episodes) episodes=(--set "run.episodes=$2"); shift 2 ;;
    --seed) cfg_args+=(--set "run.seed=$2"); shift 2 ;;
    --config) cfg_args+=(--config "$2"); shift 2 ;;
    --set) cfg_args+=(--set "$2"); shift 2 ;;
    --run) run="$2"; shift 2 ;;
    --max-seconds) learner_args+=(--max-seconds "$2"); shift 2 ;;
    --init-model) init_args+=(--init-model "$2"); shift 2 ;;
    --keep-optimizer) init_args+=(--keep-optimizer); shift ;;
    --init-replay) init_args+=(--init-replay "$2"); shift 2 ;;
    --resume) resume="$2"; shift 2 ;;
    --no-eval) evaluate=0; shift ;;
    --until-solved) cfg_args+=(--set run.until_solved=true); shift ;;
    --listen) listen="$2"; cfg_args+=(--set "transport.listen=$2"); shift 2 ;;
    --remote-actors) remote="$2"; shift 2 ;;
    --learner-name) names+=("$2"); shift 2 ;;
    --insecure) insecure=1; cfg_args+=(--set transport.insecure=true); shift ;;
    -h|--help) usage; exit 0 ;;
    *) echo "launch.sh: unknown option '$1'" >&2; usage >&2; exit 2 ;;
  esac
done
# COLAV_BIN names a colav binary to use as it is (the end-to-end tests pass their own build).
# Actors on other hosts need Zenoh, which the default build leaves out (a quarter of a clean
# build): --listen, or resuming a run that listens, builds with it.
bin="${COLAV_BIN:-}"
build() {
  [ -n "${COLAV_BIN:-}" ] && return
  if [ "$1" = remote ]; then
    echo "building colav with remote actors (Zenoh, which single-host runs leave out)"
    cargo build --release --quiet --bin colav --features colav-cli/remote
  else
    cargo build --release --quiet --bin colav
  fi
  bin="$PWD/target/release/colav"
}
if [ -n "$resume" ]; then
  if [ ${#cfg_args[@]} -gt 0 ] || [ ${#init_args[@]} -gt 0 ] || [ -n "$run" ]; then
    echo "launch.sh: --resume goes on with the run's own configuration; only --actors, --remote-actors, --episodes, --max-seconds and --no-eval go with it" >&2
    exit 2
  fi
  if [ ! -f "$resume/checkpoint.safetensors" ]; then
    echo "launch.sh: $resume holds no checkpoint.safetensors: nothing to resume" >&2
    exit 2
  fi
  run="$resume"
  cfg_args=(--config "$run/config.toml")
  learner_args+=(--resume)
  build local
  if [ -n "$("$bin" config --config "$run/config.toml" --get transport.listen)" ]; then
    build remote
    # actors.count holds the remote actors' ids too: the last ones, one credentials folder
    # each; they are not started here.
    if [ -z "$remote" ]; then
      remote="$(find "$run/remote" -mindepth 1 -maxdepth 1 -type d -name 'actor-*' 2>/dev/null | wc -l)"
      if [ "$remote" = 0 ]; then
        echo "launch.sh: $run listens for remote actors but holds no credentials to count them by: say how many with --remote-actors M" >&2
        exit 2
      fi
    fi
  fi
  count="$("$bin" config --config "$run/config.toml" --get actors.count)"
  if [ -z "$actors" ] && [ "$count" -le "${remote:-0}" ]; then
    echo "launch.sh: $run has $count actor ids, all remote: say how many to start here with --actors N" >&2
    exit 2
  fi
  actors="${actors:-$((count - ${remote:-0}))}"
fi
actors="${actors:-2}" remote="${remote:-0}"
case "$actors" in ''|*[!0-9]*|0) echo "launch.sh: --actors must be a positive number" >&2; exit 2 ;; esac
case "$remote" in ''|*[!0-9]*) echo "launch.sh: --remote-actors must be a number" >&2; exit 2 ;; esac
if [ ${#names[@]} -gt 0 ] && [ -z "$listen" ]; then
  echo "launch.sh: --learner-name names this host in the certificate of a run that listens (--listen)" >&2; exit 2
fi
if [ "$remote" = 0 ] && [ -n "$listen" ] && [ -z "$resume" ]; then
  echo "launch.sh: --listen takes remote actors: say how many with --remote-actors M (each gets its own credentials)" >&2; exit 2
fi
if [ "$remote" -gt 0 ] && [ -z "$listen" ] && [ -z "$resume" ]; then
  echo "launch.sh: --remote-actors needs --listen tcp/ADDR:PORT for them to connect to" >&2; exit 2
fi
for ((k = 0; k < ${#learner_args[@]}; k += 2)); do
  if [ "${learner_args[$k]}" = --max-seconds ] &&
    ! [[ "${learner_args[$((k + 1))]}" =~ ^[0-9]*\.?[0-9]+$ && "${learner_args[$((k + 1))]}" =~ [1-9] ]]; then
    echo "launch.sh: --max-seconds must be a number > 0, not '${learner_args[$((k + 1))]}'" >&2; exit 2
  fi
done

if [ -z "$bin" ]; then
  if [ -n "$listen" ]; then build remote; else build local; fi
fi
run_id="$(date -u +%Y%m%d-%H%M%S)-$$"
run="${run:-runs/$run_id}"
# A listening run gets credentials and TLS certificates of its own (made aside until the run
# directory exists), and its endpoint becomes TLS.
creds_args=() creds="" host=THIS_HOST
if [ -n "$listen" ]; then
  addr="${listen#*/}" && addr="${addr%:*}" && addr="${addr#[}" && addr="${addr%]}"
  case "$addr" in
    0.0.0.0|::|"") read -ra here <<< "$(hostname -I 2>/dev/null || true)"
                   names+=(localhost 127.0.0.1 ::1 "$(hostname)" "${here[@]}") ;;
    *) names+=("$addr") host="${listen#*/}" && host="${host%:*}" ;;
  esac
fi
if [ -n "$listen" ] && [ "$insecure" = 0 ] && [ -z "$resume" ]; then
  creds="$(mktemp -d)"
  trap 'rm -rf "$creds"' EXIT
  scripts/remote-credentials.sh "$creds/remote" --first-id "$actors" --actors "$remote" "${names[@]}"
  listen="tls/${listen#*/}"
  creds_args=(--set "transport.listen=$listen" --set "transport.credentials=$creds/remote/learner/credentials")
fi
# What the run starts from (the run directory, the checkpoint to resume, the transfer files,
# the credentials) is checked by the learner's own checks before anything is created or touched.
"$bin" learner --check --run-id "$run_id" --run "$run" "${cfg_args[@]}" "${episodes[@]}" \
  --set "actors.count=$((actors + remote))" "${creds_args[@]}" "${learner_args[@]}" "${init_args[@]}" || exit 2
actor_args=()
if [ -n "$resume" ]; then
  actor_args=(--resume-from "$run/checkpoint.safetensors")
  echo "resuming run $run ($actors actors)"
else
  mkdir -p "$run"
  if [ -n "$creds" ]; then
    mv "$creds/remote" "$run/remote"
    at="$PWD/$run/remote"
    case "$run" in /*) at="$run/remote" ;; esac
    creds_args=(--set "transport.listen=$listen" --set "transport.credentials=$at/learner/credentials")
  fi
fi
# One resolved configuration for every process of the run, in its config.toml.
"$bin" config --run "$run" "${cfg_args[@]}" "${episodes[@]}" --set "actors.count=$((actors + remote))" "${creds_args[@]}"
echo "run $run_id in $run ($actors actors)"
if [ -n "$listen" ]; then
  secret="$("$bin" config --config "$run/config.toml" --get transport.credentials)"
  if [ -n "$secret" ]; then
    access="$(dirname "$(dirname "$secret")")"
    echo "remote actors (ids $actors to $((actors + remote - 1))): copy $access/actor-K of each id K to the host that runs actor K, at the same path (each folder admits its one actor and no other), then there: scripts/remote-actors.sh --connect ${listen%%/*}/$host:${listen##*:} --run-id $run_id --first-id $actors --actors $remote --credentials $access"
  else
    echo "remote actors (no credentials: anyone who reaches the port is let in): on each other host, scripts/remote-actors.sh --connect tcp/$host:${listen##*:} --run-id $run_id --first-id $actors --actors $remote"
  fi
fi

cleanup_domain() { "$bin" cleanup --run-id "$run_id" 2>/dev/null || true; }

declare -a pids gens
start_actor() {
  local i=$1
  "$bin" actor --die-with-parent $$ --run-id "$run_id" --actor-id "$i" --generation "${gens[$i]}" --config "$run/config.toml" "${actor_args[@]}" \
    >> "$run/actor-$i.log" 2>&1 &
  pids[$i]=$!
}

# Waits up to $2 tenths of a second for process $1 to end.
wait_gone() { for _ in $(seq 1 "$2"); do kill -0 "$1" 2>/dev/null || return 0; sleep 0.1; done; return 1; }

# The learner tells the actors; they say goodbye and leave. Whatever is still up after that
# is ended with SIGKILL: nothing here may fail before it (set -e), whatever was not stopped.
stop_all() {
  if [ -n "${learner:-}" ]; then
    kill -TERM "$learner" 2>/dev/null || true
    wait_gone "$learner" 100 || true
  fi
  for p in "${pids[@]:-}"; do
    if [ -n "$p" ]; then wait_gone "$p" 20 || kill -KILL "$p" 2>/dev/null || true; fi
  done
  if [ -n "${learner:-}" ]; then kill -KILL "$learner" 2>/dev/null || true; fi
  wait 2>/dev/null || true
  cleanup_domain
}
trap 'echo "interrupted: stopping the run (the model is saved; $run/learner.json says interrupted)"; stop_all; exit 130' INT TERM

"$bin" learner --die-with-parent $$ --run-id "$run_id" --run "$run" --config "$run/config.toml" "${learner_args[@]}" "${init_args[@]}" &
learner=$!
for ((i = 0; i < actors; i++)); do gens[$i]=0; start_actor "$i"; done

# Watch: restart actors that die while the learner lives. An actor that exits with status 0
# was told to stop (or outlived the learner) and stays stopped.
declare -a done_
while kill -0 "$learner" 2>/dev/null; do
  for ((i = 0; i < actors; i++)); do
    if [ -z "${done_[$i]:-}" ] && ! kill -0 "${pids[$i]}" 2>/dev/null; then
      status=0; wait "${pids[$i]}" || status=$?
      if [ "$status" -eq 0 ]; then
        done_[$i]=1
      elif kill -0 "$learner" 2>/dev/null; then
        gens[$i]=$((gens[$i] + 1))
        echo "actor $i died (status $status); restarting it (generation ${gens[$i]})"
        start_actor "$i"
      fi
    fi
  done
  sleep 0.2
done
status=0; wait "$learner" || status=$?
# Actors stop on the learner's stop flag or within 2 s of its heartbeat ending.
for ((i = 0; i < actors; i++)); do
  for _ in $(seq 1 30); do kill -0 "${pids[$i]}" 2>/dev/null || break; sleep 0.1; done
  kill "${pids[$i]}" 2>/dev/null || true
done
wait 2>/dev/null || true
cleanup_domain
trap - INT TERM
if [ "$status" -ne 0 ]; then
  echo "the learner failed (status $status); see the output above and $run" >&2
  exit "$status"
fi
# The final policy on the evaluation episodes (eval.json) and the plots.
finish_args=()
[ "$evaluate" = 1 ] || finish_args=(--no-eval)
"$bin" finish "$run" "${finish_args[@]}"
