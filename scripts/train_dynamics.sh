#!/usr/bin/env bash
# Reproduces the shipped dynamics models: for each tool, collect its interaction data in the simulated cell, build
# the dataset through perception, train, evaluate and export to models/dynamics/<tool>.{pt,json}. Every step resumes
# where an interrupted run stopped (complete episodes, built episodes, the training checkpoint are kept).
#   bash scripts/train_dynamics.sh [TOOL ...]          (default: the nine tools with a model)
# A TOOL written SHARED=SOURCE runs SOURCE's trained weights (the two shapes of press and of punch share a model, as
# the reference allows; SOURCE must come first): only SHARED's held-out episodes are collected (TEST_EPISODES, 9),
# all of them a test split, and the shared model is evaluated on them.
# Environment: WORK (default data/, ~6 GB of MCAP per tool unless PRUNE=1 deletes a tool's episodes once its dataset
# is built), WIDTH (64), MINUTES (45, the training budget per tool), WHOLE_MINUTES (15, the budget of the whole-action
# training that follows for the large roller; the small roller's only training takes MINUTES), JOBS (1, parallel
# episodes of the collection).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
TOOLS=("$@")
if [ ${#TOOLS[@]} -eq 0 ]; then
  TOOLS=(gripper_sym_rod punch_circle gripper_sym_plane gripper_asym press_square roller_large roller_small \
         punch_square=punch_circle press_circle=press_square)
fi
export WORK="${WORK:-data}"   # the data root: model cards record paths under it as $WORK/...
# Tools trained on whole actions after the 2-step windows (robocook.train.dynamics explains why: the rollers), and
# tools whose only training is that, started from another tool's (the small roller from the large one's)
WHOLE_ACTIONS=(roller_large roller_small)
declare -A START_FROM=([roller_small]=roller_large)
cargo build --release -q -p robocook-executive -p robocook-models   # as scripts/run.sh builds them: no rebuild between the two
(cd py && maturin develop --release -q)
for spec in "${TOOLS[@]}"; do
  tool="${spec%%=*}"
  source=""
  [ "$spec" != "$tool" ] && source="${spec#*=}"
  # a finished dataset (dataset.json is written last) is kept as it is: its episodes may have been pruned
  if [ ! -f "$WORK/dataset/$tool/dataset.json" ]; then
    echo "== $tool: collect =="
    if [ -n "$source" ]; then
      ./target/release/robocook collect --tool "$tool" --out "$WORK/collect/$tool" --episodes "${TEST_EPISODES:-9}" \
        --jobs "${JOBS:-1}"
      SPLIT="(0.0, 0.0, 1.0)"
    else
      ./target/release/robocook collect --tool "$tool" --out "$WORK/collect/$tool" --jobs "${JOBS:-1}"
      SPLIT="(0.8, 0.1, 0.1)"
    fi
    echo "== $tool: dataset =="
    python -c "import sys; from robocook import data
print(data.build_dataset(sys.argv[1], sys.argv[2], split=$SPLIT)['samples'])" "$WORK/collect/$tool" "$WORK/dataset/$tool"
    if [ "${PRUNE:-0}" = 1 ]; then  # the test episodes stay: the simulator baseline replays them
      python -c "import json, os, sys; d = json.load(open(sys.argv[1])); [os.remove(os.path.join(sys.argv[2], e))
for p in ('train', 'valid') for e in d['episodes'][p] if os.path.exists(os.path.join(sys.argv[2], e))]" \
        "$WORK/dataset/$tool/dataset.json" "$WORK/collect/$tool"
    fi
  fi
  if [ -n "$source" ]; then
    echo "== $tool: share $source's model =="
    python -m robocook.models.share "$source" "$tool"
  else
    train=(python -m robocook.train.dynamics --data "$WORK/dataset/$tool" --tool "$tool" --out models/dynamics
           --width "${WIDTH:-64}")
    init="$WORK/checkpoints/$tool.ckpt"
    if [ -n "${START_FROM[$tool]:-}" ]; then
      init="$WORK/checkpoints/${START_FROM[$tool]}.whole.ckpt"
      [ -f "$init" ] || { echo "$tool starts from ${START_FROM[$tool]}'s whole-action training: run that first" >&2
                          exit 1; }
    else
      echo "== $tool: train =="
      "${train[@]}" --checkpoint "$init" --minutes "${MINUTES:-45}"
    fi
    if [[ " ${WHOLE_ACTIONS[*]} " == *" $tool "* ]]; then
      echo "== $tool: train on whole actions, from $init =="
      minutes="${WHOLE_MINUTES:-15}"
      [ -n "${START_FROM[$tool]:-}" ] && minutes="${MINUTES:-45}"
      "${train[@]}" --checkpoint "$WORK/checkpoints/$tool.whole.ckpt" --init "$init" --steps 15 --windows 1 \
        --lr 3e-4 --minutes "$minutes"
    fi
  fi
  echo "== $tool: the simulator with a mis-identified material on the test episodes, and the accuracy table =="
  mapfile -t TEST < <(python -c "import json, sys; print('\n'.join(sys.argv[2] + '/' + e for e in
json.load(open(sys.argv[1]))['episodes']['test']))" "$WORK/dataset/$tool/dataset.json" "$WORK/collect/$tool")
  for scale in 2 0.5; do  # the episodes not predicted yet
    todo=()
    for e in "${TEST[@]}"; do
      [ -f "$WORK/mpm/$tool/x$scale/$(basename "$e" .mcap).npy" ] || todo+=("$e")
    done
    if [ ${#todo[@]} -gt 0 ]; then
      ./target/release/robocook mpm-predict "${todo[@]}" --out "$WORK/mpm/$tool/x$scale" --youngs-scale "$scale" \
        --yield-scale "$scale"
    fi
  done
  python -m robocook.train.evaluate --data "$WORK/dataset/$tool" --tool "$tool" \
    --mpm "misidentified_x2=$WORK/mpm/$tool/x2" --mpm "misidentified_x0.5=$WORK/mpm/$tool/x0.5" --write
done
