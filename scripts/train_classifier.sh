#!/usr/bin/env bash
# Reproduces the shipped tool classifier: synthetic sequences of each learned tool (robocook synth, the policies'
# settings, so that this data and theirs are one), RUNS scripted dumpling runs for the precoded tools
# (robocook subgoals dumpling), then the training; the card and the confusion matrix's picture land in
# models/classifier/. Every step resumes where an interrupted run stopped (complete shards; the subgoal runs are
# recorded unless RUNS of them are there; the training checkpoint).
#   bash scripts/train_classifier.sh
# Environment: WORK (default data/), SEQUENCES (640 per tool; more if the policies' synthesis made more), RUNS (5:
# seeds 0 to 4, the odd ones held out), MINUTES (40, the training budget), LR (3e-4).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
export WORK="${WORK:-data}"
cargo build --release -q -p robocook-executive -p robocook-models
(cd py && maturin develop --release -q)
for tool in gripper_asym gripper_sym_rod gripper_sym_plane press_square press_circle punch_square punch_circle \
            roller_large roller_small; do
  echo "== $tool: synth =="
  have=$(python -c "import json,sys; print(json.load(open(sys.argv[1])).get('sequences', 0))" \
    "$WORK/synth/$tool/synth.json" 2>/dev/null || echo 0)
  ./target/release/robocook synth --tool "$tool" --out "$WORK/synth/$tool" \
    --sequences "$(( have > ${SEQUENCES:-640} ? have : ${SEQUENCES:-640} ))" --shard 128 --prefix-max 1
done
if [ ! -d "$WORK/subgoals/dumpling/run_$(printf %03d $(( ${RUNS:-5} - 1 )))" ]; then
  echo "== subgoals: ${RUNS:-5} scripted dumpling runs =="
  ./target/release/robocook subgoals dumpling --runs "${RUNS:-5}" --out "$WORK/subgoals/dumpling"
fi
echo "== train =="
python -m robocook.train.classifier --synth "$WORK/synth" --subgoals "$WORK/subgoals" --out models/classifier \
  --checkpoint "$WORK/checkpoints/tool_classifier.ckpt" --minutes "${MINUTES:-40}" --lr "${LR:-3e-4}"
