#!/usr/bin/env bash
# The tables of RESULTS.md: the eight scenarios (four maneuvers, open loop and baseline ESC)
# on plant7 (section 1) and on the reference plant (section 2), which drops in with
# `--fmu plant=dist/reference.fmu`; for it the driver's target yaw rate and the baseline get
# the reference vehicle's nominal data (the dynamics example nominal_handling prints the
# driver's flags and writes the baseline's vehicle_file).
# Runs go to runs/results/<plant>/<open|baseline>/<scenario>/; prints the Markdown rows.
# Section 3 (the safety filter): scripts/results_filter.sh, run at the end.
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cargo run --release --quiet -p packaging
cargo build --release --quiet -p master
yawguard="${CARGO_TARGET_DIR:-target}/release/yawguard"
drv=$(cargo run -q --release -p dynamics --example nominal_handling -- driver)
rm -rf runs/results
mkdir -p runs/results
base=$(cargo run -q --release -p dynamics --example nominal_handling -- baseline \
    runs/results/reference_nominal_vehicle7.toml)
for ctl in open baseline; do
    "$yawguard" batch scenarios/{fmvss126,jturn,dlc,free}_$ctl.toml \
        --out runs/results/plant7/$ctl --no-progress
done
# shellcheck disable=SC2086 # the flags are meant to split into words
"$yawguard" batch scenarios/{fmvss126,jturn,dlc,free}_open.toml \
    --out runs/results/reference/open --fmu plant=dist/reference.fmu $drv --no-progress
# shellcheck disable=SC2086
"$yawguard" batch scenarios/{fmvss126,jturn,dlc,free}_baseline.toml \
    --out runs/results/reference/baseline --fmu plant=dist/reference.fmu $drv $base --no-progress
python - <<'PY'
import json
rows = [("fmvss126", "FMVSS 126 SwD 100 deg, 80 km/h"),
        ("jturn", "J-turn 180 deg @ 1000 deg/s, 80 km/h"),
        ("dlc", "ISO 3888-2 DLC, 55 km/h"), ("free", "free driving (seed 7), 80 km/h")]
f = lambda v, d=2: f"{v:.{d}f}" if isinstance(v, float) else "–"
for plant in ["plant7", "reference"]:
    print(f"\n{plant}:\n")
    for key, label in rows:
        for ctl, name in [("open", "open loop"), ("baseline", "baseline FF+PID")]:
            m = json.load(open(f"runs/results/{plant}/{ctl}/{key}_{ctl}/summary.json"))["metrics"]
            fm = "–"
            if "fmvss126_pass" in m:
                fm = (f"{m['fmvss126_ratio_1000']:.2f} / {m['fmvss126_ratio_1750']:.2f}, "
                      f"{m['fmvss126_lateral_displacement']:.2f}, "
                      f"{'pass' if m['fmvss126_pass'] else 'fail'}")
            cones = "–"
            if "cone_hits" in m:
                cones = f"{m['cone_hits']:.0f} ({m['cone_hits_min_clearance']:.2f})"
            print(f"| {label} | {name} | {f(m['yaw_rate_rmse'])} | {f(m['beta_max_abs'], 1)} | "
                  f"{f(m['slip_ratio_max_abs'], 3)} | {f(m['ax_mean_abs'])} | "
                  f"{f(m['lateral_displacement_max_abs'], 1)} | {fm} | {cones} | "
                  f"{f(m['speed_final'], 1)} |")
PY
# section 3: the safety filter (its own script; FMUs and master are built above)
bash "$(dirname "${BASH_SOURCE[0]}")/results_filter.sh" --no-build
