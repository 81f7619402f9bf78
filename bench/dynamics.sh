#!/usr/bin/env bash
# Dynamics GNN rollouts: tch from Rust (criterion) next to the same networks in PyTorch eager, in one run.
# Needs the project's .venv with torch (bash scripts/test.sh makes it):
#   [WIDTH=64] [REPEATS=30] bash bench/dynamics.sh
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
python -c "import robocook._native" 2>/dev/null || (cd py && maturin develop --release -q)
WIDTH="${WIDTH:-64}"
DIR=target/bench-dynamics
rm -rf "$DIR" && mkdir -p "$DIR"
PYRES=$(python bench/dynamics_python.py "$DIR" "$WIDTH" "${REPEATS:-30}")
ROBOCOOK_BENCH_DYNAMICS="$(pwd)/$DIR" cargo bench -q -p robocook-models --bench dynamics 2>&1 | tee "$DIR/criterion.log" \
  | grep -E "graphs \+ normals|time:" || true
python - "$PYRES" <<'PYEOF'
import json, sys
py = json.loads(sys.argv[1])
def crit(name):
    with open(f"target/criterion/dynamics/{name}/new/estimates.json") as f:
        return json.load(f)["median"]["point_estimate"] / 1e6
rows = [("gripper action, 5 steps (t=3)", "t3_rigid", "gripper_action_5_steps"),
        ("roller schedule, 15 steps (t=1)", "t1", "roller_schedule_15_steps")]
print(f"\nwidth {py['width']}, torch {py['torch']}, {py['threads']} threads; ms per rollout (median)")
print(f"{'rollout':34s} {'tch (Rust)':>11s} {'PyTorch eager':>14s} {'TorchScript (Py)':>17s}")
for label, case, name in rows:
    print(f"{label:34s} {crit(name):11.2f} {py[case]['eager_ms']:14.2f} {py[case]['torchscript_python_ms']:17.2f}")
b, s = crit("gripper_3_candidates_batched"), crit("gripper_3_candidates_one_by_one")
print(f"3 gripper candidates: one batch {b:.2f} ms, one by one {s:.2f} ms (x{s / b:.2f}); "
      f"PyTorch eager batch of 3 {py['t3_rigid']['eager_batch3_ms']:.2f} ms")
PYEOF
