#!/usr/bin/env bash
# `colav bench transport` with Zenoh across two network namespaces joined by a veth pair (as
# root): the learner side in one, the actor side in the other, each with its own /dev/shm, so
# the transitions and weights cross a real TCP link. Prints iceoryx2 (within the learner's
# namespace) and Zenoh figures side by side.
#
#   scripts/bench-transport-netns.sh [--batches N] [--repeats R] [--echoes E] [--json]
set -euo pipefail
cd "$(dirname "$0")/.."
[ "$(id -u)" = 0 ] || { echo "bench-transport-netns.sh: needs root for ip netns" >&2; exit 2; }
cargo build --release --quiet --bin colav --features colav-cli/remote
bin="$PWD/target/release/colav"
l="colav-bench-$$-l" a="colav-bench-$$-a"
ip netns add "$l" && ip netns add "$a"
trap 'ip netns del "$l" 2>/dev/null; ip netns del "$a" 2>/dev/null' EXIT
ip link add "cvb$$l" netns "$l" type veth peer name "cvb$$a" netns "$a"
ip -n "$l" addr add 10.79.0.1/24 dev "cvb$$l" && ip -n "$a" addr add 10.79.0.2/24 dev "cvb$$a"
ip -n "$l" link set "cvb$$l" up && ip -n "$a" link set "cvb$$a" up
ip -n "$l" link set lo up && ip -n "$a" link set lo up
ip netns exec "$l" unshare -m sh -c 'mount -t tmpfs colav-shm /dev/shm && mkdir -p /tmp/iceoryx2 && mount -t tmpfs colav-iox /tmp/iceoryx2 && exec "$0" "$@"' \
  "$bin" bench transport --zenoh tcp/10.79.0.1:7450 --peer-netns "$a" "$@"
