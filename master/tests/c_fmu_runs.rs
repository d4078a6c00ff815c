//! The master against an FMU that this project did not export: a small FMI 2.0
//! CS FMU compiled from C (tests/c_fmu/model.c) in the test itself.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::*;
use master::sim::{self, RunOptions, Status};
use master::system::{self, LoadOptions};

fn write(path: &Path, text: &str) {
    std::fs::write(path, text).unwrap();
}

fn run_system(dir: &Path, toml: &str) -> (sim::Outcome, std::path::PathBuf) {
    let file = dir.join("system.toml");
    write(&file, toml);
    let out = dir.join("run");
    std::fs::create_dir_all(&out).unwrap();
    let sys = system::load(&file, &out, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let outcome = sim::run(
        sys,
        &RunOptions {
            out_dir: out.clone(),
            threads: None,
            bare_names: false,
        },
    );
    (outcome, out)
}

#[test]
fn integrator_known_answer_from_linear_csv() {
    let dir = fresh_dir("ramp");
    build_fmu(&dir, "cfmu");
    write(&dir.join("ramp.csv"), "time,u\n0,0\n1,1\n");
    let (o, out) = run_system(
        &dir,
        r#"
stop = 1.0
step = 0.001
[[instance]]
name = "a"
fmu = "cfmu.fmu"
parameters = { k = 3.0, b = 1.0 }
[[input]]
file = "ramp.csv"
columns = { u = "a.u" }
"#,
    );
    assert!(o.error.is_none(), "{:?}", o.error.map(|e| e.to_string()));
    assert_eq!(o.summary.status, Status::Completed);
    assert_eq!(o.summary.steps, 1000);
    assert_eq!(o.summary.final_time, 1.0);
    let (h, rows) = read_csv(&out.join("result.csv"));
    assert_eq!(h[0], "time");
    assert_eq!(rows.len(), 1001);
    let (x, y, tout, steps) = (
        col(&h, "a.x"),
        col(&h, "a.y"),
        col(&h, "a.time_out"),
        col(&h, "a.steps"),
    );
    // u(t) = t held over each step: x(t_N) = h^2 N (N - 1) / 2, y(t_{n+1}) = 3 t_n + 1.
    let last = rows.last().unwrap();
    assert!((last[x] - 0.4995).abs() < 1e-12, "x = {}", last[x]);
    assert_eq!(last[tout], 1.0);
    assert_eq!(last[steps], 1000.0);
    for n in 0..1000 {
        let tn = n as f64 * 0.001;
        assert_eq!(
            rows[n + 1][0],
            (n + 1) as f64 * 0.001,
            "time column from integer ticks"
        );
        assert!((rows[n + 1][y] - (3.0 * tn + 1.0)).abs() < 1e-12);
    }
    assert_eq!(rows[0][y], 1.0, "initial output after initialisation");
}

#[test]
fn hold_interpolation_and_time_events() {
    let dir = fresh_dir("hold");
    build_fmu(&dir, "cfmu");
    // A step from 0 to 1 at t = 0.5 written with a repeated time (a time event).
    write(&dir.join("step.csv"), "time,u\n0,0\n0.5,0\n0.5,1\n1,1\n");
    write(&dir.join("stair.csv"), "time,u\n0,0\n0.5,1\n1,2\n");
    for (csv, interp) in [("step.csv", "linear"), ("stair.csv", "hold")] {
        let (o, out) = run_system(
            &dir,
            &format!(
                r#"
stop = 1.0
[[instance]]
name = "a"
fmu = "cfmu.fmu"
[[input]]
file = "{csv}"
interpolation = "{interp}"
columns = {{ u = "a.u" }}
"#
            ),
        );
        assert!(o.error.is_none());
        let (h, rows) = read_csv(&out.join("result.csv"));
        let (x, y) = (col(&h, "a.x"), col(&h, "a.y"));
        // u = 0 before 0.5 and 1 from 0.5 on (inclusive): x(1) = 0.5.
        assert!(
            (rows[1000][x] - 0.5).abs() < 1e-12,
            "{csv}: x = {}",
            rows[1000][x]
        );
        assert_eq!(rows[500][y], 0.0, "{csv}: u(0.499) = 0");
        assert_eq!(rows[501][y], 1.0, "{csv}: u(0.5) = 1 (after the event)");
    }
}

#[test]
fn connections_gain_offset_integer_boolean_and_multirate() {
    let dir = fresh_dir("conn");
    build_fmu(&dir, "cfmu");
    write(&dir.join("two.csv"), "time,u\n0,2\n1,2\n");
    let (o, out) = run_system(
        &dir,
        r#"
stop = 0.1
record = ["*"]
[[instance]]
name = "a"
fmu = "cfmu.fmu"
parameters = { k = 3.0, b = 1.0 }
start = { n_in = 5, flag = true }
[[instance]]
name = "b"
fmu = "cfmu.fmu"
every = 5
parameters = { k = 2.0 }
[[connection]]
from = "a.y"
to = "b.u"
gain = 0.5
offset = 1.0
[[connection]]
from = "a.n_out"
to = "b.n_in"
[[connection]]
from = "a.flag_out"
to = "b.flag"
[[input]]
file = "two.csv"
columns = { u = "a.u" }
[[metric]]
name = "b_y_final"
kind = "final"
signal = "b.y"
[[metric]]
name = "err_vs_a"
kind = "max_abs_error"
signal = "b.y"
reference = "a.y"
"#,
    );
    assert!(o.error.is_none(), "{:?}", o.error.map(|e| e.to_string()));
    let (h, rows) = read_csv(&out.join("result.csv"));
    let c = |n: &str| col(&h, n);
    for r in &rows {
        assert_eq!(r[c("a.y")], 7.0); // 3 * 2 + 1
        assert_eq!(r[c("b.u")], 4.5); // 0.5 * 7 + 1
        assert_eq!(r[c("b.y")], 9.0); // 2 * 4.5
        assert_eq!(r[c("b.n_out")], 20.0); // 2 * (2 * 5)
        assert_eq!(r[c("b.flag_out")], 1.0);
    }
    // b steps every 5 ticks: at tick 6 its last step (from tick 5) ended at t = 0.010.
    assert_eq!(rows[6][c("b.time_out")], 0.01);
    assert_eq!(rows[4][c("b.time_out")], 0.005);
    let last = rows.last().unwrap();
    assert_eq!(last[c("a.steps")], 100.0);
    assert_eq!(last[c("b.steps")], 20.0);
    assert_eq!(o.summary.metrics["b_y_final"], 9.0);
    assert_eq!(o.summary.metrics["err_vs_a"], 2.0);
    // summary.json: timing statistics, GUIDs, versions.
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "completed");
    assert_eq!(s["instances"][0]["guid"], GUID);
    assert_eq!(s["instances"][0]["version"], "1.2.3");
    assert_eq!(s["instances"][0]["fmi_version"], "2.0");
    assert_eq!(s["instances"][1]["do_step"]["count"], 20);
    for k in ["mean_us", "p50_us", "p99_us", "max_us"] {
        assert!(s["instances"][0]["do_step"][k].as_f64().unwrap() >= 0.0);
    }
}

#[test]
fn jacobi_parallel_equals_jacobi_serial_and_differs_from_gauss_seidel() {
    let dir = fresh_dir("jacobi");
    build_fmu(&dir, "cfmu");
    write(&dir.join("ramp.csv"), "time,u\n0,0\n1,1\n");
    let body = |scheme: &str| {
        format!(
            r#"
stop = 0.2
scheme = "{scheme}"
record = ["*.x", "*.y"]
[[instance]]
name = "a"
fmu = "cfmu.fmu"
[[instance]]
name = "b"
fmu = "cfmu.fmu"
[[instance]]
name = "c"
fmu = "cfmu.fmu"
every = 2
[[connection]]
from = "a.y"
to = "b.u"
[[connection]]
from = "b.y"
to = "c.u"
[[input]]
file = "ramp.csv"
columns = {{ u = "a.u" }}
"#
        )
    };
    let run = |scheme: &str, threads: usize| {
        let file = dir.join(format!("{scheme}-{threads}.toml"));
        write(&file, &body(scheme));
        let out = dir.join(format!("run-{scheme}-{threads}"));
        let sys = system::load(&file, &out, &LoadOptions::default()).unwrap();
        let o = sim::run(
            sys,
            &RunOptions {
                out_dir: out.clone(),
                threads: Some(threads),
                bare_names: false,
            },
        );
        assert!(o.error.is_none(), "{:?}", o.error.map(|e| e.to_string()));
        let on_threads = o.summary.parallel_steps;
        (
            std::fs::read_to_string(out.join("result.csv")).unwrap(),
            on_threads,
        )
    };
    let (serial, serial_on_threads) = run("jacobi", 1);
    let (parallel, parallel_on_threads) = run("jacobi", 3);
    let (gs, _) = run("gauss-seidel", 1);
    assert_eq!(serial_on_threads, 0);
    assert_eq!(
        parallel_on_threads, 200,
        "--threads 3: every step on threads"
    );
    assert_eq!(serial, parallel);
    assert_ne!(serial, gs);
    // Jacobi: b sees a's output of the previous communication point.
    let mut lines = serial.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let (ay, by) = (col(&header, "a.y"), col(&header, "b.y"));
    // a.y(t_{n+1}) = u(t_n) = t_n ; b.y(t_{n+1}) = b.u(t_n) = a.y(t_n) = t_{n-1}
    for n in 2..100 {
        assert!((rows[n + 1][ay] - n as f64 * 0.001).abs() < 1e-12);
        assert!((rows[n + 1][by] - (n - 1) as f64 * 0.001).abs() < 1e-12);
    }
}

#[test]
fn jacobi_by_default_equals_serial_on_slow_instances() {
    // Two instances that spin 300 us of CPU per doStep, connected both ways: the default
    // (automatic) choice may take threads after its first review at tick 64, switch back,
    // or stay serial, as the measured times say; the results are those of one thread.
    let dir = fresh_dir("auto");
    build_fmu(&dir, "cfmu");
    let file = dir.join("slow.toml");
    write(
        &file,
        r#"
stop = 0.3
scheme = "jacobi"
record = ["*.x", "*.y", "*.steps"]
[[instance]]
name = "a"
fmu = "cfmu.fmu"
parameters = { busy_us = 300.0, b = 1.0 }
[[instance]]
name = "b"
fmu = "cfmu.fmu"
parameters = { busy_us = 300.0, k = 0.5 }
[[connection]]
from = "a.y"
to = "b.u"
[[connection]]
from = "b.y"
to = "a.u"
"#,
    );
    let run = |threads: Option<usize>| {
        let out = dir.join(format!("run-{threads:?}"));
        let sys = system::load(&file, &out, &LoadOptions::default()).unwrap();
        let o = sim::run(
            sys,
            &RunOptions {
                out_dir: out.clone(),
                threads,
                bare_names: false,
            },
        );
        assert!(o.error.is_none(), "{:?}", o.error.map(|e| e.to_string()));
        assert_eq!(o.summary.steps, 300);
        (
            std::fs::read_to_string(out.join("result.csv")).unwrap(),
            o.summary.parallel_steps,
        )
    };
    let (serial, _) = run(Some(1));
    let (auto, auto_on_threads) = run(None);
    let (two, two_on_threads) = run(Some(2));
    assert_eq!(auto, serial);
    assert_eq!(two, serial);
    assert_eq!(two_on_threads, 300);
    assert!(auto_on_threads <= 300 - 64, "{auto_on_threads}");
    // a.y = a.u + 1 and b.y = 0.5 b.u, each fed from the other's last output: the loop
    // halves its error every two steps towards a.y = 1 + 0.5 a.y = 2, b.y = 1.
    let (h, rows) = read_csv(&dir.join("run-Some(1)/result.csv"));
    let last = rows.last().unwrap();
    assert_eq!(last[col(&h, "a.steps")], 300.0);
    assert!((last[col(&h, "a.y")] - 2.0).abs() < 1e-12);
    assert!((last[col(&h, "b.y")] - 1.0).abs() < 1e-12);
    // Initialisation gives a.y = 1, b.y = 0.5 a.y = 0.5; then a.y(t_1) = 1 + b.y(t_0) = 1.5,
    // b.y(t_1) = 0.5 a.y(t_0) = 0.5, a.y(t_2) = 1 + b.y(t_1) = 1.5, b.y(t_2) = 0.75.
    let (ay, by) = (col(&h, "a.y"), col(&h, "b.y"));
    assert_eq!([rows[0][ay], rows[0][by]], [1.0, 0.5]);
    assert_eq!([rows[1][ay], rows[1][by]], [1.5, 0.5]);
    assert_eq!([rows[2][ay], rows[2][by]], [1.5, 0.75]);
}

/// `yawguard run` on a one-instance system (stop 1 s) of the C test FMU: instance `name`
/// with `parameters` (a TOML inline table) and extra environment `env`. Returns the exit
/// code, stderr and the run directory.
fn run_one(
    label: &str,
    name: &str,
    parameters: &str,
    env: &[(&str, &Path)],
) -> (Option<i32>, String, PathBuf) {
    let dir = fresh_dir(label);
    build_fmu(&dir, "cfmu");
    let file = dir.join("system.toml");
    write(
        &file,
        &format!(
            "stop = 1.0\n[[instance]]\nname = \"{name}\"\nfmu = \"cfmu.fmu\"\nparameters = {parameters}\n"
        ),
    );
    let out = dir.join("run");
    let mut cmd = Command::new(yawguard());
    cmd.arg("run").arg(&file).arg("--out").arg(&out);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let r = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr).into_owned();
    (r.status.code(), stderr, out)
}

/// The run's summary.json.
fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn discard_stops_cleanly_and_keeps_the_record() {
    let (code, stderr, out) = run_one("discard", "stair", "{ discard_at = 0.5 }", &[]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stderr.contains("fmi2Discard"), "{stderr}");
    assert!(stderr.contains("'stair'"), "{stderr}");
    let (h, rows) = read_csv(&out.join("result.csv"));
    assert_eq!(rows.last().unwrap()[0], 0.5);
    assert_eq!(rows.last().unwrap()[col(&h, "stair.steps")], 500.0);
    let s = summary(&out);
    assert_eq!(s["status"], "discarded");
    assert_eq!(s["final_time"], 0.5);
    assert!(s["message"].as_str().unwrap().contains("fmi2Discard"));
}

#[test]
fn fmi2_error_stops_the_run_naming_instance_time_and_call() {
    let (code, stderr, out) = run_one("error", "plant", "{ error_at = 0.25 }", &[]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("instance 'plant'"), "{stderr}");
    assert!(
        stderr.contains("fmi2DoStep returned fmi2Error at t = 0.25"),
        "{stderr}"
    );
    // The FMU's printf-style message arrives formatted.
    assert!(stderr.contains("error_at reached at t = 0.25"), "{stderr}");
    // The partial result stays readable.
    let (_, rows) = read_csv(&out.join("result.csv"));
    assert_eq!(rows.last().unwrap()[0], 0.25);
    let s = summary(&out);
    assert_eq!(s["status"], "failed");
    let mcap = std::fs::read(out.join("result.mcap")).unwrap();
    let n = mcap::MessageStream::new(&mcap).unwrap().count();
    assert_eq!(n, 251);
}

#[test]
fn nan_output_stops_the_run() {
    let dir = fresh_dir("nan");
    build_fmu(&dir, "cfmu");
    let file = dir.join("system.toml");
    write(
        &file,
        r#"
stop = 1.0
[[instance]]
name = "a"
fmu = "cfmu.fmu"
parameters = { nan_at = 0.1 }
"#,
    );
    let out = dir.join("run");
    let sys = system::load(&file, &out, &LoadOptions::default()).unwrap();
    let o = sim::run(
        sys,
        &RunOptions {
            out_dir: out.clone(),
            threads: None,
            bare_names: false,
        },
    );
    let msg = o.error.expect("NaN must stop the run").to_string();
    assert!(
        msg.contains("instance 'a'") && msg.contains("'y'") && msg.contains("NaN"),
        "{msg}"
    );
    assert_eq!(o.summary.status, Status::Failed);
}

#[test]
fn ten_million_steps_end_exactly_at_the_stop_time() {
    let dir = fresh_dir("long");
    build_fmu(&dir, "cfmu");
    let (o, out) = run_system(
        &dir,
        r#"
stop = 10000.0
step = 0.001
record = ["a.steps", "a.time_out"]
record_every = 1000000
mcap = false
[[instance]]
name = "a"
fmu = "cfmu.fmu"
"#,
    );
    assert!(o.error.is_none());
    assert_eq!(o.summary.steps, 10_000_000);
    assert_eq!(o.summary.final_time, 10000.0);
    let (h, rows) = read_csv(&out.join("result.csv"));
    let last = rows.last().unwrap();
    assert_eq!(last[0], 10000.0);
    assert_eq!(last[col(&h, "a.steps")], 10_000_000.0);
    assert_eq!(last[col(&h, "a.time_out")], 10000.0);
    assert_eq!(rows.len(), 11);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[0], 1000.0 * k as f64);
    }
}

#[test]
fn mcap_has_one_channel_per_instance_with_a_schema() {
    let dir = fresh_dir("mcap");
    build_fmu(&dir, "cfmu");
    let (o, out) = run_system(
        &dir,
        r#"
stop = 0.01
[[instance]]
name = "a"
fmu = "cfmu.fmu"
parameters = { b = 2.5 }
[[instance]]
name = "b"
fmu = "cfmu.fmu"
"#,
    );
    assert!(o.error.is_none());
    let bytes = std::fs::read(out.join("result.mcap")).unwrap();
    let mut per_topic = std::collections::BTreeMap::<String, usize>::new();
    let mut first_a = None;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().expect("schema");
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(m.channel.message_encoding, "json");
        *per_topic.entry(m.channel.topic.clone()).or_default() += 1;
        if m.channel.topic == "/a" && first_a.is_none() {
            first_a = Some(serde_json::from_slice::<serde_json::Value>(&m.data).unwrap());
        }
    }
    assert_eq!(per_topic.len(), 2);
    assert_eq!(per_topic["/a"], 11);
    assert_eq!(per_topic["/b"], 11);
    let a = first_a.unwrap();
    assert_eq!(a["time"], 0.0);
    assert_eq!(a["y"], 2.5);
}

#[test]
fn simulate_command_like_fmpy() {
    let dir = fresh_dir("simulate");
    let fmu = build_fmu(&dir, "cfmu");
    write(
        &dir.join("in.csv"),
        "time,u,n_in,unused\n0,1,3,0\n1,3,4,0\n",
    );
    let out = dir.join("run");
    let r = Command::new(yawguard())
        .args(["simulate"])
        .arg(&fmu)
        .arg("--out")
        .arg(&out)
        .arg("--input")
        .arg(dir.join("in.csv"))
        .args([
            "--stop", "0.5", "--step", "0.01", "--set", "k=2", "--set", "b=0.5",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(0), "{stderr}");
    assert!(
        stderr.contains("'unused'"),
        "unknown CSV columns are reported: {stderr}"
    );
    let (h, rows) = read_csv(&out.join("result.csv"));
    assert_eq!(
        h,
        ["time", "y", "x", "time_out", "steps", "n_out", "flag_out"]
    );
    assert_eq!(rows.len(), 51);
    // y(t_{n+1}) = 2 u(t_n) + 0.5 with u(t) = 1 + 2 t; n_in held at 3.
    for n in 0..50 {
        let tn = n as f64 * 0.01;
        let u = {
            let w0 = (1.0 - tn) / 1.0;
            w0 * 1.0 + (1.0 - w0) * 3.0
        };
        assert_eq!(rows[n + 1][1], 2.0 * u + 0.5);
        assert_eq!(rows[n + 1][5], 6.0);
    }
}

#[test]
fn info_and_validate_commands() {
    let dir = fresh_dir("info");
    let fmu = build_fmu(&dir, "cfmu");
    let r = Command::new(yawguard())
        .arg("info")
        .arg(&fmu)
        .output()
        .unwrap();
    assert!(r.status.success());
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(
        text.contains(GUID) && text.contains("discard_at") && text.contains("parameter"),
        "{text}"
    );
    let r = Command::new(yawguard())
        .arg("validate")
        .arg(&fmu)
        .output()
        .unwrap();
    assert_eq!(
        r.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&r.stdout)
    );
    // An FMU whose XML breaks two rules: two problems, exit code 2.
    let bad = dir.join("bad.fmu");
    let xml = model_description("cfmu")
        .replace(
            r#"name="b" valueReference="4""#,
            r#"name="k" valueReference="4""#,
        )
        .replace(
            r#"<Real start="0"/></ScalarVariable>
    <ScalarVariable name="y""#,
            r#"<Real/></ScalarVariable>
    <ScalarVariable name="y""#,
        );
    let mut entries = good_entries("cfmu");
    entries[0] = Entry::File("modelDescription.xml".into(), xml.into_bytes());
    write_zip(&bad, &entries);
    let r = Command::new(yawguard())
        .arg("validate")
        .arg(&bad)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&r.stdout);
    let code = r.status.code().unwrap();
    assert!(code >= 2, "{text}");
    assert!(text.contains(&format!("{code} problem(s)")), "{text}");
}

#[test]
fn batch_sweeps_in_parallel() {
    let dir = fresh_dir("batch");
    build_fmu(&dir, "cfmu");
    let file = dir.join("sweep.toml");
    write(
        &file,
        r#"
stop = 0.05
[[instance]]
name = "a"
fmu = "cfmu.fmu"
start = { u = 1.0 }
[[metric]]
name = "y_final"
kind = "final"
signal = "a.y"
"#,
    );
    let out = dir.join("batch");
    let r = Command::new(yawguard())
        .arg("batch")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args([
            "--sweep",
            "a.k=1:3:3",
            "--sweep",
            "a.b=0:1:2",
            "--no-progress",
        ])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("batch.json")).unwrap()).unwrap();
    let runs = j.as_array().unwrap();
    assert_eq!(runs.len(), 6);
    for run in runs {
        let k: f64 = run["overrides"]["a.k"].as_str().unwrap().parse().unwrap();
        let b: f64 = run["overrides"]["a.b"].as_str().unwrap().parse().unwrap();
        assert_eq!(run["status"], "completed");
        assert_eq!(run["metrics"]["y_final"].as_f64().unwrap(), k + b);
        assert!(Path::new(run["out"].as_str().unwrap())
            .join("summary.json")
            .is_file());
    }
}

#[test]
fn multirate_last_step_is_cut_at_the_stop_time_and_discard_in_parallel_jacobi() {
    let dir = fresh_dir("cut");
    build_fmu(&dir, "cfmu");
    let (o, out) = run_system(
        &dir,
        r#"
stop = 0.01
scheme = "jacobi"
[[instance]]
name = "a"
fmu = "cfmu.fmu"
[[instance]]
name = "b"
fmu = "cfmu.fmu"
every = 3
"#,
    );
    assert!(o.error.is_none());
    let (h, rows) = read_csv(&out.join("result.csv"));
    let last = rows.last().unwrap();
    assert_eq!(last[col(&h, "b.steps")], 4.0); // ticks 0, 3, 6, 9
    assert_eq!(last[col(&h, "b.time_out")], 0.01);
    assert_eq!(last[col(&h, "a.steps")], 10.0);

    let file = dir.join("discard.toml");
    std::fs::write(
        &file,
        r#"
stop = 1.0
scheme = "jacobi"
[[instance]]
name = "a"
fmu = "cfmu.fmu"
[[instance]]
name = "b"
fmu = "cfmu.fmu"
parameters = { discard_at = 0.3 }
"#,
    )
    .unwrap();
    let out = dir.join("run-discard");
    let sys = system::load(&file, &out, &LoadOptions::default()).unwrap();
    let o = sim::run(
        sys,
        &RunOptions {
            out_dir: out.clone(),
            threads: Some(2),
            bare_names: false,
        },
    );
    assert!(o.error.is_none());
    assert_eq!(o.summary.status, Status::Discarded);
    assert!((o.summary.final_time - 0.3).abs() < 1e-12);
    let (_, rows) = read_csv(&out.join("result.csv"));
    assert_eq!(rows.len(), 301);
}

#[test]
fn structured_variable_names_from_another_exporter() {
    // The same binary described with the structured naming convention and dotted,
    // indexed names, as other exporters (Dymola, OpenModelica) write them.
    let dir = fresh_dir("structured");
    let xml = model_description("cfmu")
        .replace(
            r#"variableNamingConvention="flat""#,
            r#"variableNamingConvention="structured""#,
        )
        .replace(
            r#"name="u" valueReference="0""#,
            r#"name="inputs.u[1]" valueReference="0""#,
        )
        .replace(
            r#"name="y" valueReference="1""#,
            r#"name="body.y" valueReference="1""#,
        );
    let mut entries = good_entries("cfmu");
    entries[0] = Entry::File("modelDescription.xml".into(), xml.into_bytes());
    write_zip(&dir.join("cfmu.fmu"), &entries);
    let (o, out) = run_system(
        &dir,
        r#"
stop = 0.01
record = ["b.body.y", "a.body.y"]
[[instance]]
name = "a"
fmu = "cfmu.fmu"
parameters = { b = 4.0 }
[[instance]]
name = "b"
fmu = "cfmu.fmu"
parameters = { k = 0.5 }
[[connection]]
from = "a.body.y"
to = "b.inputs.u[1]"
"#,
    );
    assert!(o.error.is_none(), "{:?}", o.error.map(|e| e.to_string()));
    let (h, rows) = read_csv(&out.join("result.csv"));
    assert_eq!(h, ["time", "b.body.y", "a.body.y"]);
    assert_eq!(rows.last().unwrap(), &vec![0.01, 2.0, 4.0]);
    let r = Command::new(yawguard())
        .arg("validate")
        .arg(dir.join("cfmu.fmu"))
        .output()
        .unwrap();
    assert_eq!(
        r.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&r.stdout)
    );
}

#[test]
fn jacobi_with_more_threads_than_groups() {
    // 5 instances on 4 threads make 3 groups of at most 2: the barrier must match.
    let dir = fresh_dir("groups");
    build_fmu(&dir, "cfmu");
    let mut toml = String::from("stop = 0.05\nscheme = \"jacobi\"\nrecord = [\"*.steps\"]\n");
    for i in 0..5 {
        toml.push_str(&format!(
            "[[instance]]\nname = \"i{i}\"\nfmu = \"cfmu.fmu\"\n"
        ));
    }
    let file = dir.join("five.toml");
    std::fs::write(&file, toml).unwrap();
    let out = dir.join("run");
    let sys = system::load(&file, &out, &LoadOptions::default()).unwrap();
    let o = sim::run(
        sys,
        &RunOptions {
            out_dir: out.clone(),
            threads: Some(4),
            bare_names: false,
        },
    );
    assert!(o.error.is_none());
    let (_, rows) = read_csv(&out.join("result.csv"));
    assert_eq!(
        rows.last().unwrap(),
        &vec![0.05, 50.0, 50.0, 50.0, 50.0, 50.0]
    );
}

#[test]
fn fmi2_fatal_stops_the_run_and_no_call_follows() {
    let calls = fresh_dir("fatal_calls").join("calls_after_fatal.txt");
    let (code, stderr, out) = run_one(
        "fatal",
        "plant",
        "{ fatal_at = 0.25 }",
        &[("CFMU_CALLS_AFTER_FATAL", &calls)],
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("fmi2DoStep returned fmi2Fatal at t = 0.25"),
        "{stderr}"
    );
    assert!(stderr.contains("fatal_at reached at t = 0.25"), "{stderr}");
    // FMI 2.0: after fmi2Fatal no function of the instance may be called, not even
    // fmi2Terminate or fmi2FreeInstance.
    let after = std::fs::read_to_string(&calls).unwrap_or_default();
    assert_eq!(after, "", "calls after fmi2Fatal:\n{after}");
    // The partial result stays readable and says what happened.
    let (_, rows) = read_csv(&out.join("result.csv"));
    assert_eq!(rows.last().unwrap()[0], 0.25);
    let s = summary(&out);
    assert_eq!(s["status"], "failed");
    assert!(s["message"].as_str().unwrap().contains("fmi2Fatal"), "{s}");
}
