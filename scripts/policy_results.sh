#!/usr/bin/env bash
# RESULTS.md section 4 and the policy rows of BENCHMARKS.md: the trained RL policy (the one
# packaged into dist/policy.fmu, or POLICY=path/to/policy.json) alone, and with the safety
# filter (scenarios/<m>_policy_sf.toml, with dist/safety_filter.fmu) against the
# baseline, on the four maneuvers; on plant7 with the policy's training vehicle (every
# Vehicle7 parameter, the driver's target and the baseline's constants from
# `yawguard-learn flags`) and on the reference plant (`--fmu plant=dist/reference.fmu`).
# Runs go to runs/policy_results/<plant>/<system>/; prints the Markdown rows.
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cargo run --release --quiet -p packaging
cargo build --release --quiet -p master -p learn
bin="${CARGO_TARGET_DIR:-target}/release"
params=()
if [ -n "${PARAMS:-}" ]; then params=(--params "$PARAMS"); fi
plant=$("$bin/yawguard-learn" flags "${params[@]}" --driver "")
drv=$("$bin/yawguard-learn" flags "${params[@]}" --plant "")
out=runs/policy_results
rm -rf "$out"
mkdir -p "$out"
base=$("$bin/yawguard-learn" flags "${params[@]}" --plant "" --driver "" --baseline baseline \
    --vehicle-file "$out/vehicle.toml")
# the filter predicts the plant's brake line (plant_params_file): on plant7 the training vehicle's, the
# file the flags come from; on the reference plant that of the set fitted to it, the calibrated one
# (SF_REFERENCE)
SF_REFERENCE=${SF_REFERENCE---set safety_filter.plant_params_file=$(realpath scenarios/calibrated/params.toml)}
pol=()
if [ -n "${POLICY:-}" ]; then pol=(--set "policy.policy_file=$(realpath "$POLICY")"); fi
for m in fmvss126 jturn dlc free; do
    for p in plant7 reference; do
        fmu=()
        pl=$plant
        if [ "$p" = reference ]; then fmu=(--fmu plant=dist/reference.fmu); pl=""; fi
        # shellcheck disable=SC2086 # the flags are meant to split into words
        "$bin/yawguard" run "scenarios/${m}_baseline.toml" --out "$out/$p/${m}_baseline" \
            "${fmu[@]}" $pl $drv $base > /dev/null
        # shellcheck disable=SC2086
        "$bin/yawguard" run "scenarios/${m}_policy.toml" --out "$out/$p/${m}_policy" \
            "${fmu[@]}" $pl $drv "${pol[@]}" > /dev/null
        sys="scenarios/${m}_policy_sf.toml"
        sf=()
        if [ "$p" = reference ]; then read -r -a sf <<< "${SF_REFERENCE:-}"; fi
        if [ "$p" = plant7 ]; then sf=(--set "safety_filter.plant_params_file=$(realpath "$out/vehicle.toml")"); fi
        # shellcheck disable=SC2086
        "$bin/yawguard" run "$sys" \
            --out "$out/$p/${m}_policy_filter" "${fmu[@]}" $pl $drv "${pol[@]}" "${sf[@]}" > /dev/null
    done
done
python - <<'PY'
import json, os
rows = [("fmvss126", "FMVSS 126 SwD 100 deg, 80 km/h"),
        ("jturn", "J-turn 180 deg @ 1000 deg/s, 80 km/h"),
        ("dlc", "ISO 3888-2 DLC, 55 km/h"), ("free", "free driving (seed 7), 80 km/h")]
ctls = [("baseline", "baseline FF+PID"), ("policy", "RL policy"),
        ("policy_filter", "RL policy + safety filter")]
f = lambda v, d=2: f"{v:.{d}f}" if isinstance(v, float) else "–"
for plant in ["plant7", "reference"]:
    print(f"\n{plant}:\n")
    for key, label in rows:
        base = None
        for ctl, name in ctls:
            path = f"runs/policy_results/{plant}/{key}_{ctl}/summary.json"
            if not os.path.exists(path):
                continue
            s = json.load(open(path))
            m = s["metrics"]
            if ctl == "baseline":
                base = m["yaw_rate_rmse"]
            fm = "–"
            if "fmvss126_pass" in m:
                fm = (f"{m['fmvss126_ratio_1000']:.2f} / {m['fmvss126_ratio_1750']:.2f}, "
                      f"{m['fmvss126_lateral_displacement']:.2f}, "
                      f"{'pass' if m['fmvss126_pass'] else 'fail'}")
            rel = f"{100 * (m['yaw_rate_rmse'] / base - 1):+.0f} %" if base else "–"
            steps = {i["name"]: i["do_step"] for i in s.get("instances", [])}
            us = f"{steps['policy']['p50_us']:.2f} / {steps['policy']['p99_us']:.2f}" if "policy" in steps else "–"
            print(f"| {label} | {name} | {f(m['yaw_rate_rmse'])} | {rel} | {f(m['beta_max_abs'], 1)} | "
                  f"{f(m['slip_ratio_max_abs'], 3)} | {f(m['ax_mean_abs'])} | {fm} | "
                  f"{f(m['speed_final'], 1)} | {us} |")
PY
