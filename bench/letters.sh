#!/usr/bin/env bash
# The five letters in the simulated cell with planners through the GNNs, from each letter's real initial dough to its
# target: per planner a table of Chamfer distance, EMD and CD of normals before -> after, the tools used, the actions
# and the planning time (all decisions together; the issue's budget is 1 s per letter on 2 cores), then the planning
# times side by side. Run it on an otherwise idle machine: the times are wall-clock.
#   [PLANNERS="learned cem"] [TOOLS=classifier] [LETTERS="R O B C K"] [EXTRA="--cem-fallback"] bash bench/letters.sh
# (PLANNER=... is read as a one-planner PLANNERS.) The runs' JSON reports land in target/bench-letters/.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
cargo build --release -q -p robocook-executive -p robocook-models
DIR=target/bench-letters
mkdir -p "$DIR"
PLANNERS="${PLANNERS:-${PLANNER:-learned}}"
TOOLS="${TOOLS:-classifier}"
for P in $PLANNERS; do
  for L in ${LETTERS:-R O B C K}; do
    # shellcheck disable=SC2086
    ./target/release/robocook run letter "$L" --planner "$P" --tools "$TOOLS" ${EXTRA:-} --json \
      > "$DIR/${L}_${P}_${TOOLS}.json" 2> "$DIR/${L}_${P}_${TOOLS}.log" || echo "letter $L, $P: failed (see $DIR)"
  done
done
python - "$DIR" "$TOOLS" "$PLANNERS" ${LETTERS:-R O B C K} <<'PY'
import json, os, sys
d, tools, planners, letters = sys.argv[1], sys.argv[2], sys.argv[3].split(), sys.argv[4:]
times = {}
for planner in planners:
    print(f"planner {planner}, tools {tools}; distances m, before -> after")
    print(f"{'letter':6s} {'Chamfer':>17s} {'EMD':>17s} {'CD normals':>15s} {'actions':>7s} {'planning s':>10s}  tools")
    cds = []
    for L in letters:
        path = os.path.join(d, f"{L}_{planner}_{tools}.json")
        try:
            v = json.load(open(path))
        except (OSError, json.JSONDecodeError):
            print(f"{L:6s} (no report)")
            continue
        a, b = v["initial_to_target"], v["final_to_target"]
        used = sorted({x["tool"] for x in v["decisions"] if x["params"]})
        cds.append(b["chamfer_m"])
        times[(planner, L)] = v["planning_s"]
        print(f"{L:6s} {a['chamfer_m']:.4f} -> {b['chamfer_m']:.4f} {a['emd_m']:.4f} -> {b['emd_m']:.4f} "
              f"{a['normal_chamfer']:.3f} -> {b['normal_chamfer']:.3f} {v['actions']:7d} {v['planning_s']:10.2f}  "
              f"{', '.join(used)}")
    if cds:
        print(f"mean final Chamfer over {len(cds)}: {sum(cds) / len(cds):.4f} m (the paper's learned planner: 0.0062)")
    print()
if len(planners) > 1:
    print("planning time per letter, s (all decisions together; the issue's budget for the learned planner: 1 s)")
    print(f"{'letter':6s} " + " ".join(f"{p:>10s}" for p in planners))
    for L in letters:
        print(f"{L:6s} " + " ".join(f"{times[(p, L)]:10.2f}" if (p, L) in times else f"{'-':>10s}" for p in planners))
PY
