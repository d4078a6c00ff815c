#!/usr/bin/env bash
# The main job: package the FMUs into dist/, build the yawguard master, and run the RL policy + predictive
# safety filter (gradient and QP mode) against the baseline ESC (and the policy alone) on the FMVSS 126 sine with
# dwell (100 deg, 80 km/h, 9 s at 1 ms) on the reference plant, the stand-in for the real car, through the master
# (`yawguard eval --config scenarios/eval_demo.toml`, a one-point slice of the evaluation matrix); writes
# runs/demo/ (table.md, eval.json, plots/, one run directory per controller) and prints the key metrics.
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cargo run --release --quiet -p packaging
cargo build --release --quiet -p master
rm -rf runs/demo
mkdir -p runs
# the master's check warnings (unconnected drive-torque inputs) go to runs/demo.log
"${CARGO_TARGET_DIR:-target}/release/yawguard" eval --config scenarios/eval_demo.toml --out runs/demo \
    --no-progress 2> runs/demo.log || { cat runs/demo.log; exit 1; }
python - <<'PY'
import json
rows = json.load(open("runs/demo/eval.json"))["rows"]
names = {"baseline": "baseline FF+PID", "rl": "RL w/o filter", "rl_sf_gd": "RL + filter (gradient)",
         "rl_sf_qp": "RL + filter (QP)"}
f = lambda v, d=2: "-" if v is None else f"{v:.{d}f}"
print("FMVSS 126 sine with dwell 100 deg, 80 km/h, reference plant (runs/demo/table.md, plots in runs/demo/plots/):")
print(f"  {'controller':24s} {'RMSE deg/s':>10s} {'vs base':>8s} {'beta deg':>8s} {'slip':>6s} "
      f"{'slip>lim ms':>11s} {'ratio 1.0/1.75 s':>16s} {'disp m':>6s} {'pass':>5s} {'step us':>8s}")
for r in rows:
    pct = r["yaw_rate_rmse_change_pct"]
    pct = "-" if pct is None or r["controller"] == "baseline" else f"{pct:+.0f} %"
    print(f"  {names.get(r['controller'], r['controller']):24s} {f(r['yaw_rate_rmse']):>10s} {pct:>8s} "
          f"{f(r['beta_max_abs'], 1):>8s} {f(r['slip_ratio_max_abs'], 3):>6s} "
          f"{f(r['slip_violation_steps'], 0):>11s} "
          f"{f(r['fmvss126_ratio_1000'])} / {f(r['fmvss126_ratio_1750']):>5s} "
          f"{f(r['fmvss126_lateral_displacement']):>6s} {str(r['fmvss126_pass']):>5s} "
          f"{f(r['step_time_mean_us'], 1):>8s}")
PY
