#!/usr/bin/env bash
# Calibrates the dough material on the real-data check (docs/real-check.md): runs
# `robocook real-check` for each material of a grid around the shipped dough (Young's modulus, yield stress, the
# friction of the tools and the table) and prints one table row per material, best mean first.
# Usage: bench/calibrate_real.sh [DX] (default 0.004). Each material takes ~20-60 s on 2 cores. CELL_CONFIG=FILE
# passes a cell config (`--cell-config`) to every check.
set -euo pipefail
cd "$(dirname "$0")/.."
DX="${1:-0.004}"
cargo build --release -q -p robocook-executive -p robocook-models   # as scripts/run.sh builds them: no rebuild between the two
OUT=$(mktemp -d)
BASE=crates/sim/materials/dough.toml
ROWS="$OUT/rows.txt"
: > "$ROWS"
for E in ${E_LIST:-10000 20000 40000}; do
  for Y in ${Y_LIST:-750 1500 3000}; do
    for TF in ${TOOL_FRICTION_LIST:-0.9}; do
      for GF in ${TABLE_FRICTION_LIST:-1.5}; do
        M="$OUT/dough_E${E}_Y${Y}_tf${TF}_gf${GF}.toml"
        sed -e "s/^name = .*/name = \"dough E=$E Y=$Y tool_friction=$TF table_friction=$GF\"/" \
            -e "s/^youngs_modulus = .*/youngs_modulus = $E.0/" -e "s/^yield_stress = .*/yield_stress = $Y.0/" \
            -e "s/^tool_friction = .*/tool_friction = $TF/" -e "s/^table_friction = .*/table_friction = $GF/" "$BASE" > "$M"
        ./target/release/robocook real-check --material "$M" --dx "$DX" ${CELL_CONFIG:+--cell-config "$CELL_CONFIG"} --json \
          > "$OUT/r.json"
        python3 - "$OUT/r.json" "$E" "$Y" "$TF" "$GF" >> "$ROWS" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
per = " | ".join(f"{x['predictor_m'] * 1e3:.2f}" for x in r["rows"])
print(f"{r['mean']['predictor_m'] * 1e3:.3f} | {sys.argv[2]} | {sys.argv[3]} | {sys.argv[4]} | {sys.argv[5]} | {per} | {r['mean']['no_change_m'] * 1e3:.2f}")
PY
        tail -n 1 "$ROWS" >&2
      done
    done
  done
done
echo "real-data check at dx = $DX m: mean distance from the real dough points to the predicted particles, mm"
NAMES=$(python3 -c 'import json, sys; print(" | ".join(r["transition"] for r in json.load(open(sys.argv[1]))["rows"]))' "$OUT/r.json")
echo "| mean | E (Pa) | yield (Pa) | tool friction | table friction | $NAMES | no-change mean |"
echo "|---|---|---|---|---|$(echo "$NAMES" | sed 's/[^|]*/---/g')|---|"
sort -n "$ROWS" | sed 's/^/| /; s/$/ |/'
