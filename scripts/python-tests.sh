#!/usr/bin/env bash
# The Python package's tests: a virtual environment of their own (target/py-venv) with pinned
# gymnasium, numpy, pytest, maturin, eclipse-zenoh (the official Zenoh client, which
# test_remote_access.py attacks a listening learner with) and onnxruntime (which runs
# `colav export`'s policy.onnx in test_export.py) from PyPI, the package built and installed from
# ./python as a user would (`pip install ./python`, but in the dev profile), and pytest
# against the colav binary.
set -euo pipefail
cd "$(dirname "$0")/.."

venv=target/py-venv
if [[ ! -x $venv/bin/pip ]]; then
  if ! python3 -m venv "$venv" 2>/dev/null; then
    # Debian's python3 keeps venv in a package of its own.
    command -v apt-get >/dev/null && apt-get install -y -qq python3-venv python3-pip >/dev/null
    python3 -m venv "$venv"
  fi
fi
"$venv/bin/pip" install -q --disable-pip-version-check \
  gymnasium==1.4.0 numpy==2.4.6 pytest==9.2.0 maturin==1.16.0 eclipse-zenoh==1.10.0 onnxruntime==1.32.0

# With remote actors: test_remote_access.py attacks a listening learner.
cargo build --locked --bin colav --features colav-cli/remote
start=$(date +%s)
# The venv's pinned maturin builds it (no download of a build environment per run), in the
# dev profile that `cargo test` built: python/Cargo.toml aligns the shared crates' features,
# so only pyo3, numpy and the package itself compile here (a user's `pip install ./python`
# builds the release profile).
MATURIN_PEP517_ARGS="--profile dev" PATH="$PWD/$venv/bin:$PATH" "$venv/bin/pip" install -q --disable-pip-version-check --no-build-isolation --force-reinstall --no-deps ./python
echo "python package built and installed in $(( $(date +%s) - start )) s"
COLAV_BIN=target/debug/colav "$venv/bin/pytest" -q -p no:cacheprovider python/tests research/tests
