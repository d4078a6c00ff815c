//! The master on the project's packaged FMUs (dist/*.fmu, built by
//! `cargo run --release -p packaging`). Skipped with a note when they are absent
//! (the test script packages after `cargo test`; tests/master_fmpy_test.py runs
//! the same checks through the CLI after packaging).

mod common;

use std::path::PathBuf;
use std::process::Command;

use common::*;
use master::sim::{self, RunOptions, Status};
use master::system::{self, LoadOptions};

const G: f64 = 9.80665;

fn dist(name: &str) -> Option<PathBuf> {
    let p = root().join("dist").join(format!("{name}.fmu"));
    if p.is_file() {
        Some(p)
    } else {
        eprintln!(
            "skipped: {} is missing (run `cargo run --release -p packaging`)",
            p.display()
        );
        None
    }
}

fn target(swa: f64, vx: f64, sr: f64, l: f64, k: f64, mu: f64, kmu: f64) -> f64 {
    let r = vx * (swa / sr) / (l + k * vx * vx);
    let lim = kmu * mu * G / vx.abs().max(0.1);
    r.clamp(-lim, lim)
}

fn run_scenario(name: &str) -> (sim::Outcome, Vec<String>, Vec<Vec<f64>>) {
    let file = root().join("scenarios/master").join(name);
    let out = fresh_dir("scenario");
    let sys = system::load(&file, &out, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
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
        "{:?}",
        o.error.as_ref().map(|e| e.to_string())
    );
    let (h, rows) = read_csv(&out.join("result.csv"));
    (o, h, rows)
}

#[test]
fn target_yaw_rate_from_csv_reproduces_the_analytic_answer() {
    if dist("target_yaw_rate").is_none() {
        return;
    }
    let (o, h, rows) = run_scenario("target_from_csv.toml");
    assert_eq!(o.summary.status, Status::Completed);
    assert_eq!(rows.len(), 8001);
    let (swa, vx, r) = (
        col(&h, "target.steering_wheel_angle"),
        col(&h, "target.vx"),
        col(&h, "target.yaw_rate_target"),
    );
    // The inputs the FMU saw for the step ending at t_{n+1} are the CSV's at t_n.
    let csv_swa = |t: f64| {
        if t <= 2.0 {
            t / 2.0
        } else if t <= 6.0 {
            1.0 + (t - 2.0) / 2.0
        } else {
            3.0 - 6.0 * (t - 6.0) / 2.0
        }
    };
    let csv_vx = |t: f64| {
        if t < 2.0 {
            10.0
        } else if t <= 6.0 {
            30.0
        } else {
            30.0 - 5.0 * (t - 6.0) / 2.0
        }
    };
    let mut limited = 0;
    for n in 0..8000 {
        let tn = n as f64 * 0.001;
        let row = &rows[n + 1];
        assert!((row[swa] - csv_swa(tn)).abs() < 1e-12, "swa at t = {tn}");
        assert!(
            (row[vx] - csv_vx(tn)).abs() < 1e-12,
            "vx at t = {tn}: {}",
            row[vx]
        );
        let expect = target(row[swa], row[vx], 15.0, 2.579, 0.0024, 1.0, 0.85);
        assert!(
            (row[r] - expect).abs() < 1e-12,
            "t = {}: {} vs {expect}",
            row[0],
            row[r]
        );
        let lim = 0.85 * G / row[vx];
        assert!(
            row[r].abs() <= lim + 1e-15,
            "friction limit at t = {}",
            row[0]
        );
        if (row[r].abs() - lim).abs() < 1e-15 {
            limited += 1;
        }
    }
    assert!(
        limited > 1000,
        "the friction limit must be active in part of the run ({limited})"
    );
    // Hand-computed samples: t = 1 s (swa 0.5, vx 10) and t = 3 s (limited at 30 m/s).
    let r1 = 10.0 * (0.5 / 15.0) / (2.579 + 0.0024 * 100.0);
    assert!((rows[1001][r] - r1).abs() < 1e-12);
    assert!((rows[3001][r] - 0.85 * G / 30.0).abs() < 1e-12);
}

#[test]
fn closed_loop_plant7_and_target_yaw_rate() {
    if dist("plant7").is_none() || dist("target_yaw_rate").is_none() {
        return;
    }
    let (o, h, rows) = run_scenario("plant7_target_loop.toml");
    assert_eq!(o.summary.status, Status::Completed);
    assert_eq!(o.summary.instances.len(), 2);
    let c = |n: &str| col(&h, n);
    let (sr, l, k, mu, kmu) = {
        let r = &rows[0];
        (
            r[c("target.steering_ratio")],
            r[c("target.wheelbase")],
            r[c("target.understeer_gradient")],
            r[c("target.mu")],
            r[c("target.friction_factor")],
        )
    };
    for n in [0usize, 1, 500, 1200, 1500, 2000, 3200, 4999] {
        let row = &rows[n + 1];
        // The connection plant.vx -> target.vx carries the plant's speed of the same
        // communication point (Gauss-Seidel, plant first).
        assert_eq!(row[c("target.vx")], row[c("plant.vx")], "t = {}", row[0]);
        let expect = target(
            row[c("target.steering_wheel_angle")],
            row[c("plant.vx")],
            sr,
            l,
            k,
            mu,
            kmu,
        );
        assert!(
            (row[c("target.yaw_rate_target")] - expect).abs() < 1e-12,
            "t = {}",
            row[0]
        );
    }
    // The steering step makes the plant yaw left, and the speed decays only slowly.
    let r2 = rows[2500][c("plant.yaw_rate")];
    assert!(r2 > 0.05, "yaw rate {r2}");
    let m = &o.summary.metrics;
    assert!(m["yaw_rate_rmse_degps"].as_f64().unwrap().is_finite());
    assert!(m["final_speed"].as_f64().unwrap() > 15.0);
}

#[test]
fn simulate_target_yaw_rate_with_an_input_file() {
    let Some(fmu) = dist("target_yaw_rate") else {
        return;
    };
    let out = fresh_dir("sim-tyr");
    let csv = root().join("scenarios/master/target_inputs.csv");
    let r = Command::new(yawguard())
        .arg("simulate")
        .arg(&fmu)
        .arg("--out")
        .arg(&out)
        .arg("--input")
        .arg(&csv)
        .args([
            "--stop",
            "4",
            "--step",
            "0.001",
            "--set",
            "lag_time_constant=0",
        ])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let (h, rows) = read_csv(&out.join("result.csv"));
    assert_eq!(h, ["time", "yaw_rate_target"]);
    assert_eq!(rows.len(), 4001);
    assert_eq!(rows[4000][0], 4.0);
}
