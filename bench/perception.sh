#!/usr/bin/env bash
# Perception speed and quality, side by side with the Open3D peer, in one run on this machine.
# Needs a Python with the peer's packages (numpy scipy open3d pymeshfix; see shared/bench/peers/README.md):
#   PEER_PYTHON=/path/to/python bash bench/perception.sh [REPEATS]
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PEER_PYTHON:-python3}"
REPEATS="${1:-7}"
DIR=target/peer-inputs
mkdir -p "$DIR"
cargo build --release -q -p robocook-perception --example bench_peer
echo "# peer (Open3D), load $(cut -d' ' -f1-3 /proc/loadavg)" >&2
PEER=$(DUMP_INPUTS="$DIR" REPEATS="$REPEATS" "$PY" ../shared/bench/peers/perception_open3d.py)
echo "# robocook-rs, load $(cut -d' ' -f1-3 /proc/loadavg)" >&2
OURS=$(./target/release/examples/bench_peer "$DIR" "$REPEATS")
echo "$PEER"
echo "$OURS"
"$PY" - "$PEER" "$OURS" <<'PYEOF'
import json, sys
peer, ours = json.loads(sys.argv[1]), json.loads(sys.argv[2])
p, o = peer["median_s"], ours["median_s"]
print(f"{'stage':<18}{'ours (ms)':>12}")
for k, v in o.items():
    print(f"{k:<18}{1e3 * v:>12.2f}")
tp = p["total_original_path"]
to = ours["total_wall_median_s"]
print(f"\npeer total_original_path: {1e3 * tp:.1f} ms   ours (four views to 300 particles): {1e3 * to:.1f} ms   speed-up x{tp / to:.1f}")
print(f"Chamfer to the true surface: peer {peer['chamfer_to_true_surface_m']:.5f} m, ours {ours['chamfer_to_true_surface_m']:.5f} m")
PYEOF
