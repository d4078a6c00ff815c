//! Issue 16 on the packaged FMUs (dist/*.fmu, `cargo run --release -p packaging`): the RL +
//! safety filter systems run in both filter modes with the filter in charge. Skipped with a
//! note when dist/ lacks the FMUs.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use master::metrics::MetricOptions;
use master::sim::{self, RunOptions, Status};
use master::system::{self, LoadOptions, Override};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn have_dist() -> bool {
    let missing: Vec<_> = ["driver", "baseline", "plant7", "policy", "safety_filter"]
        .iter()
        .map(|n| root().join("dist").join(format!("{n}.fmu")))
        .filter(|p| !p.is_file())
        .collect();
    if !missing.is_empty() {
        eprintln!("skipped: {missing:?} missing (run `cargo run --release -p packaging`)");
    }
    missing.is_empty()
}

fn set(t: &str, v: &str) -> Override {
    Override {
        target: t.into(),
        value: v.into(),
    }
}

/// Every `{maneuver}_policy_sf.toml` runs in gradient and QP mode; the plant brakes with the
/// filter's output (recorded sample by sample), the filter's optimisation is in charge for
/// nearly every step (status 0, not passive or fallback), and on FMVSS 126 and the J-turn it
/// changes the policy's proposal. Its slip-violation metric uses the filter FMU's own default
/// slip limits.
#[test]
fn rl_safety_filter_systems_run_with_the_filter_in_charge() {
    if !have_dist() {
        return;
    }
    for m in ["fmvss126", "jturn", "dlc", "free"] {
        let file = root().join(format!("scenarios/{m}_policy_sf.toml"));
        for mode in ["0", "1"] {
            let out = fresh_dir(&format!("policy_sf_{m}_{mode}"));
            let opts = LoadOptions {
                overrides: vec![set("safety_filter.mode", mode)],
                stop: Some(4.0),
                ..Default::default()
            };
            let sys = system::load(&file, &out, &opts).unwrap_or_else(|e| panic!("{e}"));
            if mode == "0" {
                // the metric's limits are the filter FMU's defaults (one fact, checked here)
                let sf = sys
                    .instances
                    .iter()
                    .find(|i| i.name == "safety_filter")
                    .unwrap();
                let start = |n: &str| -> f64 {
                    let v = sf.fmu.model.variables.iter().find(|v| v.name == n).unwrap();
                    v.start.as_deref().unwrap().parse().unwrap()
                };
                let (front, rear) = (start("slip_limit_front"), start("slip_limit_rear"));
                let metric = sys
                    .metrics
                    .iter()
                    .find(|x| x.name == "slip_violation_steps")
                    .unwrap();
                let MetricOptions::Limits(l) = &metric.options else {
                    panic!("slip_violation_steps is not steps_over")
                };
                assert_eq!(l, &[front, front, rear, rear], "{m}");
            }
            let o = sim::run(
                sys,
                &RunOptions {
                    out_dir: out.clone(),
                    threads: None,
                    bare_names: false,
                },
            );
            assert!(
                o.error.is_none(),
                "{m} mode {mode}: {:?}",
                o.error.map(|e| e.to_string())
            );
            assert_eq!(o.summary.status, Status::Completed);
            let met = &o.summary.metrics;
            let get = |k: &str| met[k].as_f64().unwrap_or_else(|| panic!("{k}: {met:?}"));
            let steps = o.summary.steps as f64;
            assert!(
                get("filter_not_ok_steps") < 0.01 * steps,
                "{m} mode {mode}: the filter was not in charge for {} of {steps} steps",
                get("filter_not_ok_steps")
            );
            if m == "fmvss126" || m == "jturn" {
                assert!(
                    get("intervention_max") > 0.0,
                    "{m} mode {mode}: no correction"
                );
            }
            for k in [
                "yaw_rate_rmse",
                "slip_violation_steps",
                "speed_initial",
                "speed_final",
            ] {
                assert!(get(k).is_finite(), "{k}");
            }
            let (h, rows) = read_csv(&out.join("result.csv"));
            for w in ["fl", "fr", "rl", "rr"] {
                let (a, b) = (
                    col(&h, &format!("plant.brake_pressure_actual_{w}")),
                    col(&h, &format!("safety_filter.brake_pressure_{w}")),
                );
                for r in &rows {
                    assert_eq!(
                        r[a], r[b],
                        "{m} mode {mode}: the plant brakes with the filter's {w}"
                    );
                }
            }
        }
    }
}
