#!/usr/bin/env bash
# Scaling where actors pay: the actor-learner system with 1, 2, 4, 8, 16 actors whose every step
# costs a simulated simulator's time (env.step_cost_ms: the actor sleeps, so a 2-core machine
# can hold many), at a V-REP-like 50 ms and a MuJoCo-like 1 ms, each for a fixed wall-clock time.
# Records environment steps/s, learner updates/s, replay ratio, policy lag and the hours the
# paper's 234,000 transitions take at that pace into results/scaling/step-cost.csv (each row with
# the CPU it ran on) and a plot, results/scaling/step-cost.png. As root, one more row runs the
# largest count as remote actors over Zenoh from a second network namespace (a veth pair; each
# side its own /dev/shm).
#
#   scripts/scaling.sh [--actors "1 2 4 8 16"] [--step-cost-ms "50 1"] [--seconds S]
#                      [--ratio R] [--queue Q] [--no-remote] [--out DIR]
#
# R: learner.replay_ratio (default 64, the run's: one update per transition); Q:
# actors.queue_batches (default the run's, 2). naf.warmup is 256 here, so that the slowest
# point (one actor at 50 ms, 20 steps/s) trains within its time. The free-running-learner table
# of the README came from: scripts/scaling.sh --step-cost-ms 0 --actors "1 2" --ratio 0 --queue 64
set -euo pipefail
cd "$(dirname "$0")/.."
actors="1 2 4 8 16" costs="50 1" seconds=40 ratio=64 queue=2 remote=1 out=results/scaling
usage() { sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
  case "$1" in
    --actors) actors="$2"; shift 2 ;;
    --step-cost-ms) costs="$2"; shift 2 ;;
    --seconds) seconds="$2"; shift 2 ;;
    --ratio) ratio="$2"; shift 2 ;;
    --queue) queue="$2"; shift 2 ;;
    --no-remote) remote=0; shift ;;
    --out) out="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "scaling.sh: unknown option '$1'" >&2; usage >&2; exit 2 ;;
  esac
done
. scripts/lib.sh
bin="$PWD/$colav"
cpu=$(cpu_name)
mkdir -p "$out"
csv="$out/step-cost.csv"
echo "transport,step_cost_ms,actors,seconds,env_steps_per_s,updates_per_s,replay_ratio,policy_lag,hours_to_234k,cpu" > "$csv"
sets() { echo --set "env.step_cost_ms=$1" --set "learner.replay_ratio=$ratio" --set "actors.queue_batches=$queue" --set naf.warmup=256; }

# One CSV row from a finished run directory.
row() {
  python3 - "$1" "$2" "$3" "$4" "$cpu" >> "$csv" <<'PY'
import csv, json, sys
run, transport, cost, n, cpu = sys.argv[1:6]
s = json.load(open(f"{run}/learner.json"))
rows = [r for r in csv.DictReader(open(f"{run}/metrics.csv")) if r["kind"] == "learner" and r["policy_lag"]]
lag = sum(float(r["policy_lag"]) for r in rows) / max(len(rows), 1)
t = s["seconds"]
steps = s["inserted"] / t  # every inserted transition is one environment step of some actor
hours = 234000 / steps / 3600 if steps > 0 else float("inf")
print(f"{transport},{cost},{n},{t:.1f},{steps:.1f},{s['updates'] / t:.1f},{s['replay_ratio']:.2f},{lag:.2f},{hours:.3f},\"{cpu}\"")
PY
  tail -n 1 "$csv"
}

for cost in $costs; do
  for n in $actors; do
    run="runs/scaling-$cost-ms-$n"
    rm -rf "$run"
    # shellcheck disable=SC2046
    ./launch.sh --actors "$n" --run "$run" --max-seconds "$seconds" --no-eval --episodes 1000000 \
      --set run.until_solved=false \
      $(sets "$cost") > "$run.log" 2>&1 || { cat "$run.log"; exit 1; }
    row "$run" shm "$cost" "$n"
  done
done

# The largest count again, as remote actors in another network namespace.
if [ "$remote" = 1 ] && [ "$(id -u)" = 0 ]; then
  cost="${costs%% *}" n="${actors##* }"
  tag="$$" l="colav-scale-$$-l" a="colav-scale-$$-a"
  run="runs/scaling-$cost-ms-$n-remote"
  rm -rf "$run"
  ip netns add "$l" && ip netns add "$a"
  trap 'ip netns del "$l" 2>/dev/null; ip netns del "$a" 2>/dev/null' EXIT
  ip link add "cvs${tag}l" netns "$l" type veth peer name "cvs${tag}a" netns "$a"
  ip -n "$l" addr add 10.78.0.1/24 dev "cvs${tag}l" && ip -n "$a" addr add 10.78.0.2/24 dev "cvs${tag}a"
  ip -n "$l" link set "cvs${tag}l" up && ip -n "$a" link set "cvs${tag}a" up
  private='mount -t tmpfs colav-shm /dev/shm && mkdir -p /tmp/iceoryx2 && mount -t tmpfs colav-iox /tmp/iceoryx2 && exec "$0" "$@"'
  id="scale-$$"
  # Plain TCP inside the script's own namespaces, as the figures in docs/results/speed.md were
  # measured (--insecure: nothing else can reach them); launch.sh --listen would add TLS.
  # shellcheck disable=SC2046
  ip netns exec "$l" unshare -m sh -c "$private" "$bin" learner --run-id "$id" --run "$run" --actors "$n" \
    --episodes 1000000 --max-seconds "$seconds" -q --listen tcp/10.78.0.1:7447 --set transport.insecure=true \
    --set run.until_solved=false \
    $(sets "$cost") 2> "$run.log" &
  learner=$!
  pids=()
  for ((i = 0; i < n; i++)); do
    ip netns exec "$a" unshare -m sh -c "$private" "$bin" actor --run-id "$id" --actor-id "$i" \
      --connect tcp/10.78.0.1:7447 > /dev/null 2>> "$run.actors.log" &
    pids+=($!)
  done
  wait "$learner" || { cat "$run.log"; exit 1; }
  wait "${pids[@]}" || true
  row "$run" zenoh "$cost" "$n"
fi
"$bin" plot --scaling "$csv" --out "$out"
echo "wrote $csv and $out/step-cost.png"
