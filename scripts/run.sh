#!/usr/bin/env bash
# The main job of the project as it stands: build `robocook` and perceive a real RoboCook capture (four cameras,
# merged) into 300 dough particles, printing per-stage timings and the distance to the original system's output,
# and drawing ours (orange) over the original's (grey) in out/particles.png; then press the simulated dough (the real
# initial block) to half its height, drawing before and after in out/press.png; then drive the simulated cell: the
# Panda fetches the square press from the rack, presses the dough through its inverse kinematics, puts the press
# back, and the four cameras' frames land in out/act (before, during, after, each with cameras.png), and perception
# reads the last of them into out/act_particles.npy; last, the closed loop on a task: `robocook run letter R` replays
# the real robot's actions for the letter R from the real initial dough (perceive, plan, fetch, act, lift, return the
# tools), and prints the perceived dough's Chamfer distance and EMD to the letter's target before and after.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA="${ROBOCOOK_REAL_DATA:-../shared/data/robocook-real}"
STAGE="${1:-dumpling/000}"
cargo build --release -q -p robocook-executive
mkdir -p out
./target/release/robocook perceive "$DATA/$STAGE/raw_4096_rgb.ply" \
  --reference "$DATA/$STAGE/surface_300.npy" --out out/particles.npy --png out/particles.png
./target/release/robocook sim press --png out/press.png
./target/release/robocook sim act press_square --params 0,0,0.012 --frames out/act
./target/release/robocook perceive out/act/after --out out/act_particles.npy
./target/release/robocook run letter R --dx 0.006 --camera-size 320x180
