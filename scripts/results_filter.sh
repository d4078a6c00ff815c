#!/usr/bin/env bash
# Section 3 of RESULTS.md: the safety filter on FMVSS 126 and the J-turn, with a faulty AI
# (the baseline with its diagonals swapped by fmu/fault) and with the baseline as the AI,
# without and with the filter (gradient mode and QP mode), on plant7 and on the reference
# plant (`--fmu plant=dist/reference.fmu`, driver and baseline with the reference vehicle's
# nominal data as in section 2). Runs go to runs/results_filter/<plant>/<mode>/<system>/;
# prints the Markdown rows. Called by scripts/results.sh; runs alone after packaging.
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
if [ "${1:-}" != "--no-build" ]; then
    cargo run --release --quiet -p packaging
    cargo build --release --quiet -p master
fi
yawguard="${CARGO_TARGET_DIR:-target}/release/yawguard"
out=runs/results_filter
rm -rf "$out"
mkdir -p "$out"
drv=$(cargo run -q --release -p dynamics --example nominal_handling -- driver)
base=$(cargo run -q --release -p dynamics --example nominal_handling -- baseline \
    "$out/reference_nominal_vehicle7.toml")
for plant in plant7 reference; do
    fmu=()
    extra=""
    # the filter predicts the plant's brake line (plant_params_file): on plant7 with its
    # defaults none; the reference plant's is that of the set fitted to it, the calibrated one
    sf=
    if [ "$plant" = reference ]; then
        sf="--set safety_filter.plant_params_file=$(realpath scenarios/calibrated/params.toml)"
        fmu=(--fmu plant=dist/reference.fmu)
        extra="$drv $base"
    fi
    # shellcheck disable=SC2086 # the flags are meant to split into words
    "$yawguard" batch scenarios/{fmvss126,jturn}_{faulty,baseline}.toml \
        --out "$out/$plant/none" "${fmu[@]}" $extra --no-progress
    for mode in 0 1; do
        # shellcheck disable=SC2086
        "$yawguard" batch scenarios/{fmvss126,jturn}_{faulty,baseline}_sf.toml \
            --out "$out/$plant/mode$mode" "${fmu[@]}" $extra $sf \
            --set safety_filter.mode=$mode --jobs 1 --no-progress
    done
done
python - <<'PY'
import csv, json
out = "runs/results_filter"
limits = [0.12, 0.12, 0.10, 0.10]  # the filter's default per-axle slip limits (FL, FR, RL, RR)
wheels = ["fl", "fr", "rl", "rr"]

def slip_violation_time(run):
    """Seconds during which some wheel's |slip ratio| exceeds its axle's limit."""
    with open(f"{run}/result.csv") as f:
        r = csv.reader(f)
        head = next(r)
        idx = [head.index(f"plant.slip_ratio_{w}") for w in wheels]
        t = head.index("time")
        rows = [[float(x) for x in row] for row in r]
    h = rows[1][t] - rows[0][t]
    return sum(h for row in rows if any(abs(row[i]) > lim for i, lim in zip(idx, limits)))

labels = {"fmvss126": "FMVSS 126 SwD 100 deg, 80 km/h", "jturn": "J-turn 180 deg @ 1000 deg/s, 80 km/h"}
ais = {"faulty": "faulty AI", "baseline": "baseline"}
for plant in ["plant7", "reference"]:
    print(f"\n{plant}:\n")
    for man in ["fmvss126", "jturn"]:
        for ai in ["faulty", "baseline"]:
            for mode, name in [("none", "none"), ("mode0", "gradient"), ("mode1", "QP")]:
                sysname = f"{man}_{ai}" + ("" if mode == "none" else "_sf")
                run = f"{out}/{plant}/{mode}/{sysname}"
                s = json.load(open(f"{run}/summary.json"))
                m = s["metrics"]
                fm = "–"
                if "fmvss126_pass" in m:
                    fm = (f"{m['fmvss126_ratio_1000']:.2f} / {m['fmvss126_ratio_1750']:.2f}, "
                          f"{m['fmvss126_lateral_displacement']:.2f}, "
                          f"{'pass' if m['fmvss126_pass'] else 'fail'}")
                iv = "–"
                step = "–"
                if mode != "none":
                    iv = f"{m['intervention_mean']:.1f} / {m['intervention_max']:.0f}"
                    d = [i for i in s["instances"] if i["name"] == "safety_filter"][0]["do_step"]
                    step = f"{d['p50_us']:.0f} / {d['p99_us']:.0f}"
                print(f"| {labels[man]} | {ais[ai]} | {name} | {m['yaw_rate_rmse']:.2f} | "
                      f"{m['beta_max_abs']:.1f} | {m['slip_ratio_max_abs']:.3f} | {fm} | "
                      f"{slip_violation_time(run):.3f} | {iv} | {step} |")
PY
