#!/usr/bin/env bash
# MPM speed, side by side with the Taichi CPU peer on its own scene and particles, in one run on this machine, the
# same number of threads for both (THREADS, default all cores). Needs a Python with taichi (shared/bench/peers/README.md):
#   PEER_PYTHON=/path/to/python [THREADS=2] [ROUNDS=2] bash bench/mpm.sh [REPEATS]
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PEER_PYTHON:-python3}"
REPEATS="${1:-7}"
THREADS="${THREADS:-$(nproc)}"
ROUNDS="${ROUNDS:-2}"
DIR=target/peer-inputs
mkdir -p "$DIR"
cargo build --release -q -p robocook-sim --example bench_peer
: > "$DIR/mpm_rounds.jsonl"
for round in $(seq "$ROUNDS"); do
  echo "# round $round/$ROUNDS: Taichi then ours, $THREADS threads, load $(cut -d' ' -f1-3 /proc/loadavg)" >&2
  PEER=$(DUMP_INPUTS="$DIR" REPEATS="$REPEATS" TI_THREADS="$THREADS" "$PY" ../shared/bench/peers/mpm_taichi.py 2>/dev/null | tail -1)
  OURS=$(RAYON_NUM_THREADS="$THREADS" ./target/release/examples/bench_peer "$DIR" "$REPEATS")
  printf '[%s, %s]\n' "$PEER" "$OURS" >> "$DIR/mpm_rounds.jsonl"
done
"$PY" - "$DIR/mpm_rounds.jsonl" <<'PYEOF'
import json, statistics, sys
rounds = [json.loads(line) for line in open(sys.argv[1])]
peer = statistics.median(r[0]["per_substep_ms"] for r in rounds)
ours = statistics.median(r[1]["per_substep_ms"] for r in rounds)
p, o = rounds[-1][0]["sanity"], rounds[-1][1]["sanity"]
print(f"\nper substep ({rounds[0][1]['threads']} threads, median over {len(rounds)} rounds): Taichi {peer:.2f} ms, ours {ours:.2f} ms, speed-up x{peer / ours:.2f}")
print(f"Taichi kernels (ms): {rounds[-1][0]['kernel_breakdown_ms']}")
print(f"\n{'sanity (last round)':<34}{'Taichi':>14}{'ours':>14}")
for k in ("min_z_over_floor", "tool_bottom_z", "max_penetration_into_tool_dx", "top_z_under_tool_centre_initial",
          "top_z_under_tool_centre_final", "xy_extent_initial", "xy_extent_final"):
    print(f"{k:<34}{p[k]:>14}{o[k]:>14}")
print(f"{'J min / mean / max':<34}{str([p['J_min_p1_mean_p99_max'][i] for i in (0, 2, 4)]):>14}  {o['J_min_mean_max']}")
PYEOF
