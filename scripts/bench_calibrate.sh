#!/usr/bin/env bash
# Calibration benchmark (BENCHMARKS.md, "Calibration"). Modes:
#   default    the default run: yawguard calibrate --traces runs/traces --out runs/bench_calibrate/default
#   windows    what the window length L and stride s do to time and accuracy (12 epochs each,
#              the default's three windowed stages: scripts/calib/stages123.toml)
#   structure  the model-structure bound: the committed set fitted further on the validation
#              traces themselves, by the validation metric (whole traces, log objective,
#              scripts/calib/structure.toml)
#   structure-yaw  the same bound by the yaw rate alone: the structure run with the other
#              observables' loss weights at 1/50 (wheel speeds 1/100), then 60 more epochs
#              from its result (the targets are yaw-rate RMSEs; this is the lowest the
#              structure allows on all nine traces at once)
#   single     the same bound for each trace in $SINGLE alone (default: the three near-limit
#              validation traces), 150 epochs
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
        { printf 'window = %s\nstride = %s\n' "$1" "$2"; cat scripts/calib/stages123.toml; } \
            > "$OUT/L$1_s$2.toml"
        run "L$1_s$2" --traces "$TRACES" --config "$OUT/L$1_s$2.toml" --epochs 12
    done
    ;;
structure)
    s="$OUT/validation_as_training"
    mkdir -p "$s"
    ln -sfn "$(realpath "$TRACES/validation")" "$s/train"
    ln -sfn "$(realpath "$TRACES/validation")" "$s/validation"
    run structure --traces "$s" --config scripts/calib/structure.toml
    ;;
structure-yaw)
    s="$OUT/validation_as_training"
    mkdir -p "$s"
    ln -sfn "$(realpath "$TRACES/validation")" "$s/train"
    ln -sfn "$(realpath "$TRACES/validation")" "$s/validation"
    w='[weights]\nyaw_rate = 1.0\nvx = 0.02\nvy = 0.02\nax = 0.02\nay = 0.02\nwheel_speed = 0.01\n'
    { cat scripts/calib/structure.toml; printf "$w"; } > "$OUT/structure_yaw.toml"
    run structure_yaw --traces "$s" --config "$OUT/structure_yaw.toml"
    sed -e "s|^start = .*|start = \"$OUT/structure_yaw/params.toml\"|" -e 's/^epochs = 40/epochs = 60/' \
        -e 's/^patience = 40/patience = 60/' "$OUT/structure_yaw.toml" > "$OUT/structure_yaw_more.toml"
    run structure_yaw_more --traces "$s" --config "$OUT/structure_yaw_more.toml"
    ;;
single)
    sed -e 's/^epochs = 40/epochs = 150/' -e 's/^patience = 40/patience = 150/' \
        -e 's/^lr = 0.002/lr = 0.004/' scripts/calib/structure.toml > "$OUT/single.toml"
    for t in ${SINGLE:-jturn_150deg_right fmvss126_150deg_right_90kmh fmvss126_110deg_right}; do
        s="$OUT/traces_single_$t"
        mkdir -p "$s/train"
        cp "$TRACES/validation/$t.csv" "$s/train/"
        python3 - "$TRACES/validation/manifest.json" "$s/train/manifest.json" "$t" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
m["maneuvers"] = [x for x in m["maneuvers"] if x["name"] == sys.argv[3]]
json.dump(m, open(sys.argv[2], "w"), indent=1)
PY
        ln -sfn "$(realpath "$s/train")" "$s/validation"
        run "single_$t" --traces "$s" --config "$OUT/single.toml"
    done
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
*) echo "unknown mode '$mode' (default, windows, structure, structure-yaw, single, ablation, summary)" >&2; exit 2 ;;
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
