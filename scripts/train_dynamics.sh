#!/usr/bin/env bash
# Reproduces the shipped dynamics models: for each tool, collect its interaction data in the simulated cell, build
# the dataset through perception, train, evaluate and export to models/dynamics/<tool>.{pt,json}. Every step resumes
# where an interrupted run stopped (complete episodes, built episodes, the training checkpoint are kept).
#   bash scripts/train_dynamics.sh [TOOL ...]          (default: the nine tools with a model)
# Environment: WORK (default data/, ~6 GB of MCAP per tool unless PRUNE=1 deletes a tool's episodes once its dataset
# is built), WIDTH (64), MINUTES (45, the training budget per tool), JOBS (1, parallel episodes of the collection).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
TOOLS=("$@")
if [ ${#TOOLS[@]} -eq 0 ]; then
  TOOLS=(gripper_sym_rod punch_circle gripper_sym_plane gripper_asym press_circle press_square punch_square \
         roller_large roller_small)
fi
WORK="${WORK:-data}"
cargo build --release -q -p robocook-executive
(cd py && maturin develop --release -q)
for tool in "${TOOLS[@]}"; do
  echo "== $tool: collect =="
  if [ ! -f "$WORK/dataset/$tool/dataset.json" ]; then
    ./target/release/robocook collect --tool "$tool" --out "$WORK/collect/$tool" --jobs "${JOBS:-1}"
  fi
  echo "== $tool: dataset =="
  python -c "import sys; from robocook import data; print(data.build_dataset(sys.argv[1], sys.argv[2])['samples'])" \
    "$WORK/collect/$tool" "$WORK/dataset/$tool"
  if [ "${PRUNE:-0}" = 1 ]; then rm -f "$WORK/collect/$tool"/episode_*.mcap; fi
  echo "== $tool: train =="
  python -m robocook.train.dynamics --data "$WORK/dataset/$tool" --tool "$tool" --out models/dynamics \
    --checkpoint "$WORK/checkpoints/$tool.ckpt" --width "${WIDTH:-64}" --minutes "${MINUTES:-45}"
done
