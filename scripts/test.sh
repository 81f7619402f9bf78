#!/usr/bin/env bash
# Sets everything up on a fresh machine (Rust, Python 3.11, pip) and runs every test: cargo, then pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
VENV="${ROBOCOOK_VENV:-$ROOT/.venv}"
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install -q --disable-pip-version-check --upgrade pip >/dev/null
"$VENV/bin/python" -m pip install -q --disable-pip-version-check "maturin>=1.7,<2" "numpy>=1.24" "scipy>=1.10" "pytest>=7"

echo "== cargo fmt --check, clippy -D warnings =="
cargo fmt --all --check
cargo clippy --workspace --exclude robocook-pybridge --all-targets -q -- -D warnings

echo "== cargo test (workspace) =="
cargo test --workspace --exclude robocook-pybridge 2>&1

echo "== build the Python module (maturin, release) =="
(cd py && VIRTUAL_ENV="$VENV" PATH="$VENV/bin:$PATH" maturin develop --release -q)

echo "== pytest =="
"$VENV/bin/python" -m pytest py/tests -q -p no:cacheprovider
