//! The issue-5 scenarios (scenarios/*.toml) on the packaged FMUs: FMVSS 126 open loop vs
//! the baseline ESC with plant7, their metrics, and `yawguard report` on the run.
//! Skipped with a note when dist/ lacks the FMUs (`cargo run --release -p packaging`).

mod common;

use std::path::Path;

use common::{have_dist, root};

use master::sim::{self, RunOptions, Status};
use master::system::{self, LoadOptions};

fn run(name: &str, out: &Path) -> serde_json::Map<String, serde_json::Value> {
    let file = root().join("scenarios").join(format!("{name}.toml"));
    let sys = system::load(&file, out, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let o = sim::run(
        sys,
        &RunOptions {
            out_dir: out.to_path_buf(),
            threads: None,
            bare_names: false,
        },
    );
    assert!(
        o.error.is_none(),
        "{name}: {:?}",
        o.error.map(|e| e.to_string())
    );
    assert_eq!(o.summary.status, Status::Completed);
    o.summary.metrics
}

fn num(m: &serde_json::Map<String, serde_json::Value>, k: &str) -> f64 {
    m.get(k)
        .and_then(|v| v.as_f64())
        .unwrap_or_else(|| panic!("metric {k} missing in {m:?}"))
}

#[test]
fn fmvss126_baseline_beats_open_loop_and_reports() {
    if !have_dist(&["driver", "baseline", "plant7"]) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let open = run("fmvss126_open", &dir.path().join("open"));
    let out = dir.path().join("baseline");
    let base = run("fmvss126_baseline", &out);
    let (ro, rb) = (num(&open, "yaw_rate_rmse"), num(&base, "yaw_rate_rmse"));
    assert!(
        rb < ro,
        "baseline RMSE {rb} deg/s is not below open loop {ro} deg/s"
    );
    // Every metric of the file is there, FMVSS 126 values included.
    for k in [
        "beta_max_abs",
        "slip_ratio_max_abs",
        "ax_mean_abs",
        "fmvss126_ratio_1000",
        "fmvss126_ratio_1750",
        "fmvss126_lateral_displacement",
    ] {
        assert!(num(&base, k).is_finite(), "{k}");
    }
    assert!(base["fmvss126_pass"].is_boolean());
    assert!(num(&base, "beta_max_abs") < num(&open, "beta_max_abs"));

    let files = master::report::report(&out).unwrap();
    for f in ["yaw_rate.png", "steering.png", "pressures.png", "speed.png"] {
        let p = out.join(f);
        assert!(files.contains(&p), "{f} not written");
        let bytes = std::fs::read(&p).unwrap();
        assert!(bytes.len() > 1000, "{f}: {} bytes", bytes.len());
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{f}: not a PNG");
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("yaw_rate_rmse") && md.contains("![yaw_rate.png](yaw_rate.png)"),
        "{md}"
    );
}
