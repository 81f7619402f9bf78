#!/usr/bin/env bash
# Sets everything up on a fresh machine (Rust, Python 3.11, pip) and runs every test: cargo, then pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh

echo "== cargo fmt --check, clippy -D warnings =="
cargo fmt --all --check
cargo clippy --workspace --exclude robocook-pybridge --all-targets -q -- -D warnings

echo "== cargo test (workspace) =="
cargo test --workspace --exclude robocook-pybridge 2>&1

echo "== build the Python module (maturin, release) =="
(cd py && maturin develop --release -q)

echo "== pytest =="
# the package's ray extra, for the tests of the long jobs on a local Ray cluster (py/tests/test_cluster.py)
"$VENV/bin/python" -m pip install -q --disable-pip-version-check "ray==2.61.0"
"$VENV/bin/python" -m pytest py/tests -q -p no:cacheprovider
