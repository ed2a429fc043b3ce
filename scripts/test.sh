#!/usr/bin/env bash
# Every test: the Rust workspace's, then the Python package's (scripts/python-tests.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
# The viewer's browser test drives Debian's chromium: installed here where that can be done
# (as root with apt-get, as CI runs); elsewhere install it, or set COLAV_SKIP_BROWSER=1.
if ! command -v chromium >/dev/null && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "installing Debian's chromium for the viewer's browser test"
  export DEBIAN_FRONTEND=noninteractive
  apt-get install -y -q chromium >/dev/null 2>&1 \
    || { apt-get update -q >/dev/null && apt-get install -y -q chromium >/dev/null; }
fi
# The remote-actor tests make network namespaces with `ip` (iproute2) and `unshare`, as root.
if ! command -v ip >/dev/null && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "installing Debian's iproute2 for the remote-actor tests"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q iproute2 >/dev/null 2>&1 \
    || { apt-get update -q >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -q iproute2 >/dev/null; }
fi
# The remote-actor tests make each run's TLS certificates with openssl, as launch.sh --listen does.
if ! command -v openssl >/dev/null && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "installing Debian's openssl for the remote-actor tests' certificates"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q openssl >/dev/null 2>&1 \
    || { apt-get update -q >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -q openssl >/dev/null; }
fi
cargo test --workspace --locked
scripts/python-tests.sh
