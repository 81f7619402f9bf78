#!/usr/bin/env bash
# Renders the dough before (grey) and after (orange) each kind of action the simulated cell does, top and side views,
# into docs/images/ (or the folder given): a press, a roll, a pinch, a knife cut, a punch, a push, a spatula's carry (and
# the cameras' view of the dough lifted on it), the hook's close of the mold, and the three
# perturbations. Each picture is one `robocook sim act ... --png` or `robocook sim perturb ... --png`.
set -euo pipefail
cd "$(dirname "$0")/.."
DIR="${1:-docs/images}"
mkdir -p "$DIR"
cargo build --release -q -p robocook-executive -p robocook-models   # as scripts/run.sh builds them: no rebuild between the two
R=./target/release/robocook
$R sim act press_square --params 0,0,0.012 --png "$DIR/action_press.png"
$R sim act roller_large --params 0,0,0.015,0 --png "$DIR/action_roll.png"
$R sim act gripper_sym_rod --params 0,0.785,0.01 --png "$DIR/action_pinch.png"
$R sim act cutter_planar --params 0.01,0 --png "$DIR/action_cut.png"
$R sim act punch_circle --params 0,0,0.008 --png "$DIR/action_punch.png"
$R sim act pusher --params 0.03,0 --png "$DIR/action_push.png"
# a spatula: before/after, and the cameras' view of the dough lifted on the blade
FRAMES="$(mktemp -d)"
$R sim act spatula_large --params 0,-0.04 --png "$DIR/action_spatula.png" --frames "$FRAMES"
cp "$FRAMES/during/cameras.png" "$DIR/action_spatula_lifted.png"
# the hook closing the mold over a skin laid on it, and the cameras' view of the closed mold
$R sim act hook --png "$DIR/action_hook.png" --frames "$FRAMES/hook"
cp "$FRAMES/hook/during/cameras.png" "$DIR/action_hook_closed.png"
rm -rf "$FRAMES"
for KIND in fold add_piece blob; do
  $R sim perturb "$KIND" --seed 1 --png "$DIR/perturb_$KIND.png"
done
