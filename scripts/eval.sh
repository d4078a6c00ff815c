#!/usr/bin/env bash
# Issue 16, RESULTS.md section 5: the whole evaluation matrix (scenarios/eval.toml: controllers x maneuvers x
# plants x road friction, and the FMVSS 126 amplitude series) through the master, on all cores, into runs/eval
# (or the directory given): table.md, table.csv, eval.json, plots/. Extra arguments go to `yawguard eval`
# (e.g. --config FILE, --jobs N).
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
out="${1:-runs/eval}"
shift || true
cargo run --release --quiet -p packaging
cargo build --release --quiet -p master
rm -rf "$out"
"${CARGO_TARGET_DIR:-target}/release/yawguard" eval --out "$out" "$@"
