#!/usr/bin/env bash
# Graph and metric speed, side by side with the scipy / POT peers, in one run on this machine.
# Needs a Python with the peers' packages (numpy scipy pot) and the project's .venv (bash scripts/test.sh makes it):
#   PEER_PYTHON=/path/to/python [ROUNDS=3] bash bench/graph.sh [REPEATS]
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PEER_PYTHON:-python3}"
OURPY="${OUR_PYTHON:-.venv/bin/python}"
REPEATS="${1:-15}"
DIR=target/peer-inputs
mkdir -p "$DIR"
cargo build --release -q -p robocook-graph --example bench_peer
ROUNDS="${ROUNDS:-3}"
# The rounds alternate peers and ours, so that a slow spell of this shared machine falls on both; each figure is the
# median over the rounds of the per-round medians.
: > "$DIR/rounds.jsonl"
for round in $(seq "$ROUNDS"); do
  echo "# round $round/$ROUNDS: peers (scipy cKDTree, linear_sum_assignment, POT), then ours; load $(cut -d' ' -f1-3 /proc/loadavg)" >&2
  GRAPH=$(DUMP_INPUTS="$DIR" REPEATS="$REPEATS" "$PY" ../shared/bench/peers/graph_scipy.py)
  METRICS=$(DUMP_INPUTS="$DIR" REPEATS="$REPEATS" "$PY" ../shared/bench/peers/metrics.py)
  OURS1=$(RAYON_NUM_THREADS=1 ./target/release/examples/bench_peer "$DIR" "$REPEATS")
  OURS=$(./target/release/examples/bench_peer "$DIR" "$REPEATS")
  OURPY_RES=$("$OURPY" bench/graph_python.py "$DIR" "$REPEATS")
  printf '[%s, %s, %s, %s, %s]\n' "$GRAPH" "$METRICS" "$OURS1" "$OURS" "$OURPY_RES" >> "$DIR/rounds.jsonl"
done
"$PY" - "$DIR/rounds.jsonl" <<'PYEOF'
import json, statistics, sys


def merge(xs):
    """The rounds' results as one: the median of each number, the first of anything else."""
    if isinstance(xs[0], dict):
        return {k: merge([x[k] for x in xs]) for k in xs[0]}
    if isinstance(xs[0], (int, float)) and not isinstance(xs[0], bool):
        return statistics.median(xs)
    return xs[0]


rounds = [json.loads(line) for line in open(sys.argv[1])]
g, m, o1, o, op = (merge([r[i] for r in rounds]) for i in range(5))
rows = []
ball, pairs = g["ball_point"]["per_graph_us"], g["pairs"]["per_graph_us"]
for name, v in (("Rust, 1 thread", o1["radius_graph"]["per_graph_us"]),
                (f"Rust batch, {o['threads']} threads", o["radius_graph"]["batch_parallel_per_graph_us"]),
                ("Python, one call per graph", op["radius_graph"]["per_graph_us"]),
                ("Python radius_graph_batch", op["radius_graph"]["batch_per_graph_us"])):
    rows.append((f"radius graph 300+200 ({name})", f"{ball:.1f} us (ball) / {pairs:.1f} (pairs)", f"{v:.1f} us",
                 f"x{ball / v:.1f} / x{pairs / v:.1f}"))
for n in (300, 2048):
    pm = m[f"n{n}"]
    lsa, pot, cd = pm["emd_lsa"]["median_ms"], pm["emd_pot"]["median_ms"], pm["chamfer_kdtree"]["median_ms"]
    for name, src in (("Rust", o1), ("Python", op)):
        e, c = src[f"n{n}"]["emd_ms"], src[f"n{n}"]["chamfer_ms"]
        rows.append((f"exact EMD n={n} ({name})", f"{lsa:.3f} ms (lsa) / {pot:.3f} (POT)", f"{e:.3f} ms",
                     f"x{lsa / e:.1f} / x{pot / e:.1f}"))
        rows.append((f"Chamfer n={n} ({name})", f"{cd:.4f} ms", f"{c:.4f} ms", f"x{cd / c:.1f}"))
    assert abs(o1[f"n{n}"]["emd_m"] - pm["emd_lsa"]["value_m"]) < 1e-6, "EMD values differ from scipy's"
    assert abs(o1[f"n{n}"]["chamfer_m"] - pm["chamfer_kdtree"]["value_m"]) < 1e-6, "Chamfer values differ"
w = [max(len(r[i]) for r in rows) for i in range(4)]
print(f"\n{'what':<{w[0]}}  {'peer':<{w[1]}}  {'ours':<{w[2]}}  speed-up")
for r in rows:
    print(f"{r[0]:<{w[0]}}  {r[1]:<{w[1]}}  {r[2]:<{w[2]}}  {r[3]}")
print(f"\nmedians over {len(rounds)} rounds; values equal the peers' (EMD and Chamfer to 1e-6 m); edge counts: "
      f"peer {g['ball_point']['mean_dd_edges']} dough / {g['ball_point']['mean_tool_edges']} tool, "
      f"ours {o1['radius_graph']['mean_dd_edges']} dough")
PYEOF
