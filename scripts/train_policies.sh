#!/usr/bin/env bash
# Reproduces the shipped policies: for each tool, synthesise its data with the shipped dynamics models, train its
# policy, export it to models/policy/<tool>.{pt,json}, and hold it against CEM+GNN on held-out pairs (the figures go
# into the card as metrics.policy_check). Every step resumes where an interrupted run stopped (complete shards, the
# training checkpoint).
#   bash scripts/train_policies.sh [TOOL ...]          (default: the nine tools with a dynamics model)
# Environment: WORK (default data/), SEQUENCES (6400 per tool), PREFIX (1: up to one action of another tool before
# the tool's), MINUTES (30, the training budget per tool), PAIRS (20, held-out pairs of the check), INIT (1: a tool
# whose training has no checkpoint yet starts from its shipped card's weights, a longer training of the same data;
# the card's training.initialised_from keeps the earlier one's history), INIT_FROM (a card to start from instead:
# another tool's of the same action parameters and network, e.g. models/policy/press_square.json for press_circle),
# EPOCHS (50, the most epochs a training runs, counted over its resumptions, as MINUTES is), PATIENCE (5, epochs
# without a validation gain before it stops).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
TOOLS=("$@")
if [ ${#TOOLS[@]} -eq 0 ]; then
  TOOLS=(gripper_sym_rod punch_circle gripper_sym_plane gripper_asym press_square roller_large roller_small \
         punch_square press_circle)
fi
export WORK="${WORK:-data}"
cargo build --release -q -p robocook-executive -p robocook-models
(cd py && maturin develop --release -q)
for tool in "${TOOLS[@]}"; do
  echo "== $tool: synth =="
  ./target/release/robocook synth --tool "$tool" --out "$WORK/synth/$tool" --sequences "${SEQUENCES:-6400}" \
    --shard 128 --prefix-max "${PREFIX:-1}"
  echo "== $tool: train =="
  init=()
  if [ ! -f "$WORK/checkpoints/policy_$tool.ckpt" ]; then
    if [ -n "${INIT_FROM:-}" ]; then
      init=(--init "$INIT_FROM")
    elif [ "${INIT:-0}" = 1 ] && [ -f "models/policy/$tool.json" ]; then
      init=(--init "models/policy/$tool.json")
    fi
  fi
  python -m robocook.train.policy --data "$WORK/synth/$tool" --tool "$tool" --out models/policy \
    --checkpoint "$WORK/checkpoints/policy_$tool.ckpt" --minutes "${MINUTES:-30}" \
    --epochs "${EPOCHS:-50}" --patience "${PATIENCE:-5}" "${init[@]}"
  echo "== $tool: check against CEM+GNN =="
  ./target/release/robocook policy-check --tool "$tool" --data "$WORK/synth/$tool" --pairs "${PAIRS:-20}" --json \
    > "$WORK/synth/$tool/policy_check.json"
  python - "$tool" "$WORK/synth/$tool/policy_check.json" <<'PY'
import json, sys
tool, check = sys.argv[1], json.load(open(sys.argv[2]))
path = f"models/policy/{tool}.json"
card = json.load(open(path))
card.setdefault("metrics", {})["policy_check"] = {k: v for k, v in check.items() if k != "rows"}
card["metrics"]["policy_check"]["command"] = f"robocook policy-check --tool {tool} --data $WORK/synth/{tool} --pairs {check['pairs']}"
open(path, "w").write(json.dumps(card, indent=1) + "\n")
print(json.dumps(card["metrics"]["policy_check"], indent=1))
PY
done
