#!/usr/bin/env bash
# How long a four-camera frame takes to reach the executive over the iceoryx2 IPC contract (docs/ipc.md), at the
# simulated cell's default camera size and at the real D415s' 1280x720. Medians over FRAMES frames.
#   bash bench/ipc.sh [FRAMES]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p robocook-cell --example bench_ipc
echo "# load $(cut -d' ' -f1-3 /proc/loadavg)" >&2
./target/release/examples/bench_ipc "${1:-30}"
