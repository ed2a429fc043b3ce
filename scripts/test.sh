#!/usr/bin/env bash
# Every test: the Rust workspace's, then the Python package's (scripts/python-tests.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --locked
scripts/python-tests.sh
