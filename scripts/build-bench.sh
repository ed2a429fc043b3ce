#!/usr/bin/env bash
# Clean release builds of commits, alternated (docs/results/build.md): each a fresh clone of this
# repository with an empty target/, the crates already downloaded, `cargo build --release
# --locked --bin colav`, timed. Nothing else should run beside it.
# Usage: scripts/build-bench.sh [--rounds N] COMMIT ...
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=2
if [ "${1:-}" = --rounds ]; then rounds=$2; shift 2; fi
[ $# -ge 1 ] || { echo "usage: $0 [--rounds N] COMMIT ..." >&2; exit 2; }
for ((r = 1; r <= rounds; r++)); do
  for c in "$@"; do
    d=$(mktemp -d)
    git clone -q . "$d" && git -C "$d" checkout -q "$c"
    start=$(date +%s.%N)
    (cd "$d" && cargo build --release --locked --bin colav >/dev/null 2>&1) && rc=0 || rc=$?
    end=$(date +%s.%N)
    printf '%s round %d: %.0f s (exit %d)\n' "$c" "$r" "$(echo "$end - $start" | bc)" "$rc"
    rm -rf "$d"
  done
done
