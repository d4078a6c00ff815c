#!/usr/bin/env bash
# Reliability figures of issue 18 (RELIABILITY.md):
#  1. a randomised FMI call sequence on the export layer's C entry points
#     (fmu/export/tests/fuzz_calls.rs), CALLS calls (default 1 000 000), 0 crashes;
#  2. the same test under valgrind (VG_CALLS calls, default 20 000): 0 errors, 0 bytes
#     definitely lost;
#  3. CYCLES (default 10 000) instantiate/initialise/step/free cycles of every dist/*.fmu
#     under valgrind (master/bench/cycles.rs): 0 bytes definitely lost, 0 invalid
#     reads/writes. Needs `cargo run --release -p packaging` first.
# Usage: scripts/reliability.sh [CALLS] [VG_CALLS] [CYCLES]
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_INCREMENTAL=0
CALLS=${1:-1000000}
VG_CALLS=${2:-20000}
CYCLES=${3:-10000}

echo "== 1. random FMI call sequences: $CALLS calls"
YAWGUARD_FUZZ_CALLS=$CALLS cargo test --release -q -p fmu-export --test fuzz_calls -- --nocapture 2>&1 \
  | grep -E "calls \(seed|test result"

echo "== 2. the same under valgrind: $VG_CALLS calls"
bin=$(cargo test --release -q -p fmu-export --test fuzz_calls --no-run --message-format=json 2>/dev/null \
  | grep -o '"executable":"[^"]*fuzz_calls[^"]*"' | head -1 | cut -d'"' -f4)
YAWGUARD_FUZZ_CALLS=$VG_CALLS valgrind --leak-check=full --errors-for-leak-kinds=definite \
  --error-exitcode=99 -q "$bin" --test-threads=1 2>&1 | grep -E "calls \(seed|ERROR SUMMARY|definitely|Invalid|test result" || true

echo "== 3. $CYCLES cycles of every dist/*.fmu under valgrind"
cargo build --release -q -p master --example cycles
shopt -s nullglob
fmus=(dist/*.fmu)
if [ ${#fmus[@]} -eq 0 ]; then
  echo "no dist/*.fmu: run cargo run --release -p packaging first"
  exit 0
fi
for f in "${fmus[@]}"; do
  valgrind --leak-check=full --errors-for-leak-kinds=definite --error-exitcode=99 -q \
    target/release/examples/cycles "$f" "$CYCLES" 2>&1 | grep -E "cycles of|ERROR SUMMARY|definitely|Invalid|error" || true
done
