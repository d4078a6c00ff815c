#!/usr/bin/env bash
# Calibration benchmark (BENCHMARKS.md, "Calibration"). Modes:
#   default    the default run: yawguard calibrate --traces runs/traces --out runs/bench_calibrate/default
#   windows    what the window length L and stride s do to time and accuracy (12 epochs each)
#   structure  the model-structure bound: fit on the validation traces themselves
#   ablation   which reference effect is the gap: the full reference against variants with
#              one effect removed (open-loop replay, no fitting; learn example
#              structure_ablation), then the structure bound against the traces of the
#              variants in $ABLATE (default "no_lat_relax rigid_roll")
#   summary    the table of every run above that exists
# Traces: runs/traces (made with `yawguard traces` when missing; needs dist/*.fmu, see README).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
TRACES=${TRACES:-runs/traces}
OUT=${OUT:-runs/bench_calibrate}
mode=${1:-default}
cargo build --release --quiet -p master -p learn
Y=target/release/yawguard
if [ ! -d "$TRACES/train" ]; then
    [ -f dist/reference.fmu ] || cargo run --release --quiet -p packaging
    "$Y" traces --out "$TRACES"
fi
mkdir -p "$OUT"
run() { # name, extra args...
    local name=$1; shift
    echo "== $name"
    "$Y" calibrate --out "$OUT/$name" --seed 1 --no-progress "$@" | tail -n +2 | head -n 12
}
case "$mode" in
default)
    run default --traces "$TRACES"
    ;;
windows)
    for ls in "100 100" "250 250" "500 500" "250 125"; do
        set -- $ls
        printf 'window = %s\nstride = %s\n' "$1" "$2" > "$OUT/L$1_s$2.toml"
        run "L$1_s$2" --traces "$TRACES" --config "$OUT/L$1_s$2.toml" --epochs 12
    done
    ;;
structure)
    s="$OUT/validation_as_training"
    mkdir -p "$s"
    ln -sfn "$(realpath "$TRACES/validation")" "$s/train"
    ln -sfn "$(realpath "$TRACES/validation")" "$s/validation"
    run structure --traces "$s"
    ;;
ablation)
    cargo build --release --quiet -p learn --example structure_ablation
    A=target/release/examples/structure_ablation
    "$A" "$TRACES"
    for v in ${ABLATE:-no_lat_relax rigid_roll}; do
        "$A" "$TRACES" --write "$v" "$OUT/ablation_$v"
        run "structure_$v" --traces "$OUT/ablation_$v"
    done
    ;;
summary) ;;
*) echo "unknown mode '$mode' (default, windows, structure, ablation, summary)" >&2; exit 2 ;;
esac
python3 - "$OUT" <<'PY'
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])
for rep in sorted(out.glob("*/report.json")):
    r = json.loads(rep.read_text())
    c = r["config"]
    yaw = {t: v["yaw_rate_deg_s"] for t, v in r["validation"].items()}
    worst = max(v["after"] if v["after"] is not None else float("inf") for v in yaw.values())
    ratio = min((v["before"] / v["after"]) if v["after"] else 0 for v in yaw.values())
    print(f"{rep.parent.name:10} L={c['window']:4} s={c['stride']:4} epochs={r['epochs']:3} "
          f"wall={r['wall_time_s']:7.1f} s cpu={r.get('cpu_time_s', float('nan')):7.1f} s "
          f"threads={r['threads']} held-out {r['heldout_start']:.4f} -> {min(r['heldout_loss']):.4f} "
          f"worst yaw RMSE {worst:.3f} deg/s, least improvement {ratio:.2f}x")
PY
