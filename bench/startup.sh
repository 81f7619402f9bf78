#!/usr/bin/env bash
# Process wall time of commands that should start at once (they link no libtorch): `robocook --help` and
# `robocook perceive` of a real four-camera cloud, median of N runs each (default 5), the release build.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
N="${1:-5}"
cargo build --release -q -p robocook-executive -p robocook-models   # as scripts/run.sh builds them: no rebuild between the two
BIN=./target/release/robocook
CLOUD=assets/robocook-real/dumpling/000/raw_4096_rgb.ply
OUT="$(mktemp -d)"
median() {  # runs "$@" N times, prints the median wall time in seconds
  python3 - "$N" "$@" <<'PY'
import statistics, subprocess, sys, time
n, cmd = int(sys.argv[1]), sys.argv[2:]
times = []
for _ in range(n):
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    times.append(time.perf_counter() - t)
print(f"{statistics.median(times):.3f}")
PY
}
printf '| command | median wall, s (%s runs) |\n|---|---|\n' "$N"
printf '| robocook --help | %s |\n' "$(median "$BIN" --help)"
printf '| robocook perceive dumpling/000 | %s |\n' "$(median "$BIN" perceive "$CLOUD" --out "$OUT/p.npy")"
if [ -x ./target/release/robocook-torch ]; then
  printf '| robocook-torch --help (links libtorch) | %s |\n' "$(median ./target/release/robocook-torch --help)"
fi
rm -rf "$OUT"
