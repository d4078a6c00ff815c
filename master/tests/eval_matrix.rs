//! Issue 16 on the packaged FMUs (dist/*.fmu, `cargo run --release -p packaging`): the RL +
//! safety filter systems run in both filter modes with the filter in charge, and
//! `yawguard eval` on a small matrix writes eval.json in the schema, with rows equal
//! to direct `yawguard run`s of the same system files. Skipped with a note when dist/ lacks
//! the FMUs.

mod common;

use std::path::Path;
use std::process::Command;

use common::*;
use master::metrics::MetricOptions;
use master::sim::{self, RunOptions, Status};
use master::system::{self, LoadOptions, Override};
use serde_json::Value;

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
    if !have_dist(&["driver", "baseline", "plant7", "policy", "safety_filter"]) {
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

/// The `*_sf.toml` files say nothing about the filter's brake line or horizon: it predicts the
/// plant's. Run on plant7 with its defaults the filter resolves no brake line and the horizon
/// 6 (its calculated parameters, recorded); given the calibrated file as the plant's
/// (`plant_params_file`, as `yawguard eval` does on a plant with it), that file's line and the
/// horizon 16. `--set inst.var=@start` still drops a file's setting (the driver's maneuver),
/// so the FMU's start value holds.
#[test]
fn sf_systems_predict_the_plants_brake_line() {
    if !have_dist(&[
        "driver",
        "baseline",
        "fault",
        "plant7",
        "policy",
        "safety_filter",
    ]) {
        return;
    }
    let names = [
        "brake_lag",
        "brake_dead_time",
        "horizon",
        "plant_params_file",
    ];
    let mut files: Vec<_> = std::fs::read_dir(root().join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with("_sf.toml"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 8, "{files:?}");
    let settings = |file: &Path, inst: &str, overrides: Vec<Override>| {
        let out = fresh_dir("sf_settings");
        let opts = LoadOptions {
            overrides,
            ..Default::default()
        };
        let sys = system::load(file, &out, &opts).unwrap_or_else(|e| panic!("{e}"));
        assert!(sys
            .instances
            .iter()
            .any(|i| i.name == "plant" && i.fmu.model.model_name == "plant7"));
        let i = sys.instances.iter().find(|i| i.name == inst).unwrap();
        i.settings
            .iter()
            .map(|(v, _)| i.fmu.model.variables[*v].name.clone())
            .collect::<Vec<_>>()
    };
    for f in &files {
        let s = settings(f, "safety_filter", Vec::new());
        assert!(
            s.iter().all(|n| !names.contains(&n.as_str())),
            "{}: {s:?}",
            f.display()
        );
        let d = settings(f, "driver", Vec::new());
        assert!(d.contains(&"maneuver".to_string()), "{d:?}");
        let back = vec![set("driver.maneuver", system::START_VALUE)];
        let d = settings(f, "driver", back);
        assert!(!d.contains(&"maneuver".to_string()), "{d:?}");
    }

    // what the filter resolves, recorded from its calculated parameters
    let dir = fresh_dir("sf_brake_line");
    let text = std::fs::read_to_string(root().join("scenarios/fmvss126_baseline_sf.toml"))
        .unwrap()
        .replace(
            "fmu = \"../dist/",
            &format!("fmu = \"{}/dist/", root().display()),
        )
        .replace("record = [", "record = [\"safety_filter.prediction_*\", ");
    let file = dir.join("sys.toml");
    std::fs::write(&file, text).unwrap();
    let calibrated = root().join("scenarios/calibrated/params.toml");
    let cal = dynamics::ParameterSet::load(&calibrated).unwrap();
    let resolved = |label: &str, extra: &[String]| -> [f64; 3] {
        let out = dir.join(label);
        let o = yawguard()
            .arg("run")
            .arg(&file)
            .arg("--out")
            .arg(&out)
            .args(["--stop", "0.02"])
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let (head, rows) = read_csv(&out.join("result.csv"));
        let col = |n: &str| {
            let k = head
                .iter()
                .position(|h| h == n)
                .unwrap_or_else(|| panic!("{n}: {head:?}"));
            rows.last().unwrap()[k]
        };
        [
            col("safety_filter.prediction_brake_lag"),
            col("safety_filter.prediction_brake_dead_time"),
            col("safety_filter.prediction_horizon"),
        ]
    };
    assert_eq!(resolved("plant7", &[]), [0.0, 0.0, 6.0]);
    let on_calibrated = [
        "--set".to_string(),
        format!("safety_filter.plant_params_file={}", calibrated.display()),
    ];
    assert_eq!(
        resolved("calibrated", &on_calibrated),
        [
            cal.params().brake_lag(),
            cal.params().brake_dead_time(),
            16.0
        ]
    );
}

fn yawguard() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_yawguard"));
    c.current_dir(root());
    c
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// A small matrix through `yawguard eval`: eval.json has the schema and ids, the
/// open-loop and baseline rows are exactly what `yawguard run` gives for the same system
/// file and flags, the change in % is against the baseline, the low-friction road reaches
/// the plant, the series' run at 100 deg to the left is the fmvss126 row, A comes from the
/// slowly increasing steer, and table.md, table.csv and the plots are written.
#[test]
fn eval_small_matrix_schema_and_known_relations() {
    if !have_dist(&["driver", "baseline", "plant7", "policy", "safety_filter"]) {
        return;
    }
    let dir = fresh_dir("eval");
    let vehicle = root().join("scenarios/calibrated/params.toml");
    let cfg = dir.join("eval.toml");
    std::fs::write(
        &cfg,
        format!(
            "systems = \"{}\"\nvehicle = \"{}\"\ncontrollers = [\"open\", \"baseline\", \"rl_sf_gd\"]\n\
             maneuvers = [\"fmvss126\"]\nmu = [1.0, 0.5]\nstop = 6.0\n\
             [[plant]]\nid = \"plant7\"\n\
             [series]\nplants = [\"plant7\"]\ncontrollers = [\"open\", \"baseline\"]\n\
             amplitudes_deg = [100.0, 250.0]\n\
             [plots]\nplant = \"plant7\"\n",
            root().join("scenarios").display(),
            vehicle.display()
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let o = yawguard()
        .args(["eval", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .args(["--no-progress", "--jobs", "2"])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "yawguard eval failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j = read_json(&out.join("eval.json"));
    let rows = j["rows"].as_array().unwrap();
    // 3 controllers x 2 friction values + 2 amplitudes x 2 directions x 2 controllers
    assert_eq!(rows.len(), 6 + 8);
    // without the bar, a line per finished run on stderr: the slowly increasing steer's two
    // runs, then every row's
    let err = String::from_utf8_lossy(&o.stderr);
    let done: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("] completed in "))
        .collect();
    assert!(
        done.iter()
            .any(|l| l.starts_with("[2/2 ") && l.contains("sis_")),
        "{err}"
    );
    for r in rows {
        let d = r["run_dir"].as_str().unwrap();
        assert!(
            done.iter().any(|l| l.ends_with(d)),
            "no line for {d}: {err}"
        );
    }
    let keys = [
        "plant",
        "maneuver",
        "controller",
        "mu",
        "yaw_rate_rmse",
        "beta_max_abs",
        "slip_ratio_max_abs",
        "slip_violation_steps",
        "fmvss126_pass",
        "step_time_mean_us",
        "step_time_p99_us",
    ];
    for r in rows {
        for k in keys {
            assert!(r.get(k).is_some(), "row without {k}: {r}");
        }
        assert_eq!(r["plant"], "plant7");
        let m = r["maneuver"].as_str().unwrap();
        assert!(m == "fmvss126" || m.starts_with("fmvss126_series_"), "{m}");
        assert!(["open", "baseline", "rl_sf_gd"].contains(&r["controller"].as_str().unwrap()));
        assert!(r["mu"].is_f64());
        for k in [
            "yaw_rate_rmse",
            "beta_max_abs",
            "slip_ratio_max_abs",
            "slip_violation_steps",
        ] {
            assert!(r[k].as_f64().unwrap().is_finite(), "{k}: {r}");
        }
        assert!(r["fmvss126_pass"].is_boolean(), "{r}");
        if r["controller"] == "open" {
            assert!(r["step_time_mean_us"].is_null());
        } else {
            // (the mean can exceed the p99 on a loaded machine: a few preempted steps)
            let (a, b) = (
                r["step_time_mean_us"].as_f64().unwrap(),
                r["step_time_p99_us"].as_f64().unwrap(),
            );
            assert!(a > 0.0 && b > 0.0 && a.is_finite() && b.is_finite(), "{r}");
        }
    }
    let find = |m: &str, c: &str, mu: f64, d: Option<&str>| -> &Value {
        rows.iter()
            .find(|r| {
                r["maneuver"] == m
                    && r["controller"] == c
                    && r["mu"].as_f64() == Some(mu)
                    && r["direction"].as_str() == d
            })
            .unwrap_or_else(|| panic!("no row {m} {c} {mu} {d:?}"))
    };
    // the rows equal direct runs with the flags a user would give
    let set = dynamics::ParameterSet::load(&vehicle).unwrap();
    let lin = dynamics::linear_handling(set.params());
    for (c, file) in [("open", "fmvss126_open"), ("baseline", "fmvss126_baseline")] {
        let direct = dir.join(format!("direct_{c}"));
        let mut cmd = yawguard();
        cmd.args(["run", &format!("scenarios/{file}.toml"), "--out"])
            .arg(&direct)
            .args([
                "--stop",
                "6",
                "--set",
                "plant.mu=1.0",
                "--set",
                "driver.mu=1.0",
            ])
            .arg(format!(
                "--set=driver.steering_ratio={:?}",
                lin.steering_ratio
            ))
            .arg(format!("--set=driver.wheelbase={:?}", lin.wheelbase))
            .arg(format!(
                "--set=driver.understeer_gradient={:?}",
                lin.understeer_gradient.max(0.0)
            ));
        if c == "baseline" {
            cmd.arg(format!("--set=baseline.vehicle_file={}", vehicle.display()));
        }
        assert!(cmd.output().unwrap().status.success());
        let s = read_json(&direct.join("summary.json"));
        let row = find("fmvss126", c, 1.0, None);
        assert_eq!(
            row["metrics"], s["metrics"],
            "{c}: eval row vs yawguard run"
        );
        assert_eq!(row["yaw_rate_rmse"], s["metrics"]["yaw_rate_rmse"]);
        assert_eq!(row["fmvss126_pass"], s["metrics"]["fmvss126_pass"]);
    }
    // the change against the baseline
    let open = find("fmvss126", "open", 1.0, None);
    let base = find("fmvss126", "baseline", 1.0, None);
    let rmse = |r: &Value| r["yaw_rate_rmse"].as_f64().unwrap();
    assert_eq!(base["yaw_rate_rmse_change_pct"].as_f64(), Some(0.0));
    let pct = open["yaw_rate_rmse_change_pct"].as_f64().unwrap();
    assert!((pct - 100.0 * (rmse(open) / rmse(base) - 1.0)).abs() < 1e-9);
    // the filter's step time is the policy's plus the filter's
    let sf = find("fmvss126", "rl_sf_gd", 1.0, None);
    let t = &sf["step_times"];
    let sum =
        t["policy"]["mean_us"].as_f64().unwrap() + t["safety_filter"]["mean_us"].as_f64().unwrap();
    assert!((sf["step_time_mean_us"].as_f64().unwrap() - sum).abs() < 1e-9);
    // the low-friction road reached the plant
    let low = find("fmvss126", "open", 0.5, None);
    assert_ne!(low["yaw_rate_rmse"], open["yaw_rate_rmse"]);
    // A from the slowly increasing steer; the series' 100 deg left run is the fmvss126 row
    let u = &j["amplitude_unit"][0];
    let a = u["a_deg"].as_f64().unwrap();
    assert!(a > 5.0 && a < 90.0, "A = {a} deg");
    let (l, r) = (
        u["runs_deg"][0].as_f64().unwrap(),
        u["runs_deg"][1].as_f64().unwrap(),
    );
    assert!(l > 0.0 && r < 0.0 && ((l.abs() + r.abs()) / 2.0 - a).abs() <= 0.05 + 1e-9);
    for c in ["open", "baseline"] {
        let s = find("fmvss126_series_100", c, 1.0, Some("left"));
        assert_eq!(
            s["metrics"],
            find("fmvss126", c, 1.0, None)["metrics"],
            "{c}"
        );
        assert!((s["amplitude_in_a"].as_f64().unwrap() - 100.0 / a).abs() < 1e-9);
        let s250 = find("fmvss126_series_250", c, 1.0, Some("right"));
        // the displacement criterion applies from 5A only
        assert_eq!(
            s250["fmvss126_pass_displacement"].is_null(),
            250.0 / a < 5.0,
            "{s250}"
        );
    }
    let verdicts = j["series"].as_array().unwrap();
    assert_eq!(verdicts.len(), 2);
    for v in verdicts {
        assert_eq!(v["runs"], 4);
    }
    let md = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(md.contains("## plant7, mu = 1"), "{md}");
    assert!(md.contains("FMVSS 126 amplitude series"));
    let csv = std::fs::read_to_string(out.join("table.csv")).unwrap();
    assert_eq!(csv.lines().count(), rows.len() + 1);
    assert!(csv.starts_with("plant,maneuver,controller,mu,"));
    for p in ["fmvss126_yaw_rate.png", "fmvss126_pressures.png"] {
        let b = std::fs::read(out.join("plots").join(p)).unwrap();
        assert_eq!(&b[1..4], b"PNG", "{p}");
    }
}

/// A plant's `set` entries reach the runs whose system has the instance and only those: an
/// unknown safety-filter variable set on plant7 makes the RL + filter run fail with its name,
/// while the open-loop run (no filter instance) runs as before.
#[test]
fn eval_plant_sets_reach_only_runs_with_the_instance() {
    if !have_dist(&["driver", "baseline", "plant7", "policy", "safety_filter"]) {
        return;
    }
    let dir = fresh_dir("eval_plant_set");
    let cfg = dir.join("eval.toml");
    std::fs::write(
        &cfg,
        format!(
            "systems = \"{}\"\ncontrollers = [\"open\", \"rl_sf_gd\"]\nmaneuvers = [\"fmvss126\"]\n\
             mu = [1.0]\nstop = 2.0\n\
             [[plant]]\nid = \"plant7\"\nset = [\"safety_filter.no_such_variable=1\"]\n",
            root().join("scenarios").display(),
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let o = yawguard()
        .args(["eval", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .args(["--no-progress", "--jobs", "1"])
        .output()
        .unwrap();
    let _ = o;
    let j = read_json(&out.join("eval.json"));
    let rows = j["rows"].as_array().unwrap();
    let row = |c: &str| rows.iter().find(|r| r["controller"] == c).unwrap();
    assert_eq!(row("open")["status"], "completed", "{:?}", row("open"));
    let sf = row("rl_sf_gd");
    assert_eq!(sf["status"], "failed", "{sf:?}");
    let msg = sf["message"].as_str().unwrap_or("");
    assert!(msg.contains("no_such_variable"), "{msg}");
}
