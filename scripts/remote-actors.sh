#!/usr/bin/env bash
# Runs actors on this host for a learner on another (./launch.sh --listen there), over Zenoh.
#
#   scripts/remote-actors.sh --connect tls/HOST:PORT --run-id ID [--actors M] [--first-id K]
#                            [--credentials DIR] [--set section.key=value ...] [--logs DIR]
#
# Actor ids K..K+M-1 (launch.sh prints the command with the ids it expects); each takes the
# learner's configuration, with --set on top. An actor that fails is restarted as a new
# generation; one that the learner stopped, or that found it gone (status 3), stays stopped.
# Ctrl-C stops them all, each saying goodbye first. Their logs go to DIR (runs/remote-ID).
# --credentials names a folder holding actor-K/ for each id K run here: the folders that
# launch.sh --listen made in RUN/remote (it prints where), each of which admits its one actor.
set -euo pipefail
cd "$(dirname "$0")/.."
connect="" run_id="" actors=1 first=0 sets=() logs="" creds=""
# The comment block at the top, whole, whatever its length.
usage() { sed -n '2,/^[^#]/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
  case "$1" in
    --connect) connect="$2"; shift 2 ;;
    --run-id) run_id="$2"; shift 2 ;;
    --actors) actors="$2"; shift 2 ;;
    --first-id) first="$2"; shift 2 ;;
    --set) sets+=(--set "$2"); shift 2 ;;
    --logs) logs="$2"; shift 2 ;;
    --credentials) creds="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "remote-actors.sh: unknown option '$1'" >&2; usage >&2; exit 2 ;;
  esac
done
[ -n "$connect" ] && [ -n "$run_id" ] || { echo "remote-actors.sh: --connect and --run-id are needed" >&2; usage >&2; exit 2; }
for v in "$actors" "$first"; do
  case "$v" in ''|*[!0-9]*) echo "remote-actors.sh: --actors and --first-id must be numbers" >&2; exit 2 ;; esac
done
last=$((first + actors - 1))
if [ -n "$creds" ]; then
  for ((i = first; i <= last; i++)); do
    [ -f "$creds/actor-$i/credentials" ] || { echo "remote-actors.sh: $creds/actor-$i/credentials is missing: copy RUN/remote/actor-$i from the learner's host" >&2; exit 2; }
  done
fi
if [ -n "${COLAV_BIN:-}" ]; then
  bin="$COLAV_BIN"
else
  echo "building colav with remote actors (Zenoh, which single-host runs leave out)"
  cargo build --release --quiet --bin colav --features colav-cli/remote
  bin="$PWD/target/release/colav"
fi
logs="${logs:-runs/remote-$run_id}"
mkdir -p "$logs"
declare -a pids gens done_
start_actor() {
  local i=$1 own=()
  [ -n "$creds" ] && own=(--credentials "$creds/actor-$i/credentials")
  "$bin" actor --run-id "$run_id" --actor-id "$i" --generation "${gens[$i]}" --connect "$connect" "${own[@]}" "${sets[@]}" \
    >> "$logs/actor-$i.log" 2>&1 &
  pids[$i]=$!
}
trap 'for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done; wait; exit 130' INT TERM
for ((i = first; i <= last; i++)); do gens[$i]=0; start_actor "$i"; done
echo "$actors actors ($first..$last) for run $run_id at $connect; logs in $logs"
running=$actors
while [ "$running" -gt 0 ]; do
  running=0
  for ((i = first; i <= last; i++)); do
    [ -n "${done_[$i]:-}" ] && continue
    if kill -0 "${pids[$i]}" 2>/dev/null; then running=$((running + 1)); continue; fi
    status=0; wait "${pids[$i]}" || status=$?
    case "$status" in
      0|3|130) done_[$i]=1; echo "actor $i stopped (status $status)" ;;
      *) gens[$i]=$((gens[$i] + 1)); echo "actor $i failed (status $status); restarting it (generation ${gens[$i]})"
         start_actor "$i"; running=$((running + 1)) ;;
    esac
  done
  sleep 0.2
done
