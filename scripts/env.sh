# Sourced by test.sh and run.sh: the project's Python environment (created on first use) and the variables the Rust
# build needs to find libtorch. `tch` links the libtorch of the PyPI torch wheel it was made for (torch 2.13.0);
# torch-sys finds it through the venv's python (LIBTORCH_USE_PYTORCH=1) and the binaries get its folder as their
# rpath (crates/models/build.rs), so they run without LD_LIBRARY_PATH afterwards.
# The first set-up downloads torch with its CUDA wheels (unused here): about 4.7 GB and a minute or two.
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${ROBOCOOK_VENV:-$ROOT/.venv}"
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install -q --disable-pip-version-check --upgrade pip >/dev/null
"$VENV/bin/python" -m pip install -q --disable-pip-version-check "maturin>=1.7,<2" "numpy>=1.24" "scipy>=1.10" \
  "pytest>=7" "torch==2.13.0"
export VIRTUAL_ENV="$VENV"
export PATH="$VENV/bin:$PATH"
export LIBTORCH_USE_PYTORCH=1
