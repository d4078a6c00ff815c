#!/usr/bin/env bash
# Reliability figures of issue 18 (RELIABILITY.md):
#  1. a randomised FMI call sequence on the export layer's C entry points
#     (fmu/export/tests/fuzz_calls.rs), CALLS calls (default 1 000 000), 0 crashes;
#  2. the same test under valgrind (VG_CALLS calls, default 20 000): 0 errors, 0 bytes
#     definitely lost;
#  3. CYCLES (default 10 000) instantiate/initialise/step/free cycles of every dist/*.fmu
#     under valgrind (master/bench/cycles.rs, the library loaded once), and RELOAD_CYCLES
#     (default 500) with the library loaded and unloaded in each cycle (--reload): 0 bytes
#     definitely lost, 0 invalid reads/writes. One FMU at a time at nice 19 (about 6 min
#     for the first part, 40 min for the second on the 2-vCPU machine).
#     Needs `cargo run --release -p packaging` first.
# Usage: scripts/reliability.sh [CALLS] [VG_CALLS] [CYCLES] [RELOAD_CYCLES]
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_INCREMENTAL=0
CALLS=${1:-1000000}
VG_CALLS=${2:-20000}
CYCLES=${3:-10000}
RELOAD_CYCLES=${4:-500}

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
# prints per FMU: the harness's line, the exit code (99: valgrind found errors), the time, and
# memcheck's summary lines
cycles() {
  local f=$1 n=$2 extra=${3:-} log rc start
  log=$(mktemp)
  start=$(date +%s)
  rc=0
  # shellcheck disable=SC2086
  nice -n 19 valgrind --leak-check=full --errors-for-leak-kinds=definite --error-exitcode=99 \
    target/release/examples/cycles "$f" "$n" $extra >"$log" 2>&1 || rc=$?
  echo "$(grep -h "cycles of" "$log") [exit $rc, $(($(date +%s) - start)) s]"
  grep -E "definitely lost|ERROR SUMMARY|Invalid (read|write)" "$log" | sed 's/^==[0-9]*== */  /'
  rm -f "$log"
}
for f in "${fmus[@]}"; do
  cycles "$f" "$CYCLES"
done
echo "== 3b. $RELOAD_CYCLES cycles of every dist/*.fmu under valgrind, loaded and unloaded in each"
for f in "${fmus[@]}"; do
  cycles "$f" "$RELOAD_CYCLES" --reload
done
