#!/usr/bin/env bash
# Builds the fuzz targets (fuzz/, cargo fuzz: nightly) and runs each for SECONDS (default 30) from its committed
# corpus; a crash fails the run and names the input that made it (fuzz/artifacts/TARGET/). Without a nightly
# toolchain it says so and skips. New inputs the fuzzer keeps go to target/fuzz-corpus/, not into the committed seeds;
# each run's output to target/fuzz-logs/TARGET.log.
#   bash scripts/fuzz.sh [SECONDS] [TARGET ...]        (targets: ply npy frame_dir mcap toml ipc)
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_EACH="${1:-30}"
shift || true
TARGETS=("$@")
[ ${#TARGETS[@]} -eq 0 ] && TARGETS=(ply npy frame_dir mcap toml ipc)
if ! rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
  echo "== fuzz: skipped (no nightly toolchain; cargo fuzz needs one: rustup toolchain install nightly) =="
  exit 0
fi
if ! cargo fuzz --version >/dev/null 2>&1; then
  echo "== fuzz: installing cargo-fuzz =="
  cargo install cargo-fuzz --locked -q
fi
echo "== fuzz: build (nightly, address sanitizer, overflow checks) =="
(cd fuzz && cargo +nightly fuzz build -O -a)
mkdir -p target/fuzz-logs
for t in "${TARGETS[@]}"; do
  echo "== fuzz: $t, ${SECONDS_EACH} s =="
  mkdir -p "target/fuzz-corpus/$t"
  log="target/fuzz-logs/$t.log"
  if (cd fuzz && cargo +nightly fuzz run -O -a "$t" "../target/fuzz-corpus/$t" "corpus/$t" -- \
      -max_total_time="$SECONDS_EACH" -rss_limit_mb=2048 -print_final_stats=1 > "../$log" 2>&1); then
    grep -E "DONE|^Done|stat::(number_of_executed_units|average_exec_per_sec|new_units_added|peak_rss_mb)" "$log" || true
  else
    echo "== fuzz: $t FAILED (its whole output: $log) =="
    grep -E "ERROR|SUMMARY|Test unit written|Base64|panicked" "$log" | head -20 || true
    tail -40 "$log"
    exit 1
  fi
done
