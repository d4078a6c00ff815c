//! `yawguard traces` (issue 6) on the packaged reference and driver FMUs: the same seed
//! gives byte-identical traces and manifests in this process and through the CLI in
//! another, another seed other brake pulses and noise;
//! the files have the documented layout (9000 rows at 1 ms, inputs then observables).
//! Skipped with a note when dist/reference.fmu or dist/driver.fmu is absent.

use std::path::{Path, PathBuf};

use master::traces::{generate, TracesOptions};

fn dist(name: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .join("dist")
        .join(format!("{name}.fmu"));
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

/// Every file under `dir` (relative path, bytes), sorted.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().to_string();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn same_seed_same_traces_byte_for_byte() {
    let (Some(reference), Some(driver)) = (dist("reference"), dist("driver")) else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let opts = |out: &str, seed: u64| TracesOptions {
        out: tmp.path().join(out),
        reference: reference.clone(),
        driver: driver.clone(),
        seed,
        noise: true,
        // one lane change of the training set, free driving of the validation set
        only: vec!["dlc_iso3888_2_60kmh".into(), "free_60kmh".into()],
        fmus: Vec::new(),
        maps: Vec::new(),
    };
    generate(&opts("a", 7)).unwrap();
    // The same seed in another process (the CLI): nothing of the process (hash seeds,
    // addresses, thread timing, what ran before) may reach the files.
    let b = opts("b", 7);
    let r = std::process::Command::new(env!("CARGO_BIN_EXE_yawguard"))
        .arg("traces")
        .arg("--out")
        .arg(&b.out)
        .arg("--reference")
        .arg(&b.reference)
        .arg("--driver")
        .arg(&b.driver)
        .args(["--seed", "7", "--noise"])
        .args(b.only.iter().flat_map(|m| ["--only", m.as_str()]))
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    generate(&opts("c", 8)).unwrap();
    let (a, b, c) = (
        files(&tmp.path().join("a")),
        files(&tmp.path().join("b")),
        files(&tmp.path().join("c")),
    );
    let names: Vec<&str> = a.iter().map(|(n, _)| n.as_str()).collect();
    for expected in [
        "train/dlc_iso3888_2_60kmh.csv",
        "train/manifest.json",
        "train/systems/dlc_iso3888_2_60kmh.toml",
        "train/systems/dlc_iso3888_2_60kmh_brakes.csv",
        "validation/free_60kmh.csv",
        "validation/manifest.json",
    ] {
        assert!(names.contains(&expected), "{expected} missing: {names:?}");
    }
    assert_eq!(a.len(), b.len());
    for ((na, fa), (nb, fb)) in a.iter().zip(&b) {
        assert_eq!(na, nb);
        assert!(fa == fb, "same seed, another process: {na} differs");
    }
    let trace = |set: &[(String, Vec<u8>)], n: &str| {
        set.iter()
            .find(|(name, _)| name == n)
            .map(|(_, b)| b.clone())
            .unwrap()
    };
    assert_ne!(
        trace(&a, "train/dlc_iso3888_2_60kmh.csv"),
        trace(&c, "train/dlc_iso3888_2_60kmh.csv"),
        "another seed gives other brakes and noise"
    );

    // layout: header, 9000 rows on the 1 ms grid, the documented columns
    let text = String::from_utf8(trace(&a, "train/dlc_iso3888_2_60kmh.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        &header[..6],
        &[
            "time",
            "steering_wheel_angle",
            "brake_pressure_fl",
            "brake_pressure_fr",
            "brake_pressure_rl",
            "brake_pressure_rr"
        ]
    );
    for name in [
        "vx",
        "vy",
        "ax",
        "ay",
        "yaw_rate",
        "beta",
        "wheel_speed_rr",
        "slip_ratio_fl",
        "slip_angle_rl",
        "fz_fr",
        "road_wheel_angle_fl",
        "brake_pressure_actual_rl",
        "roll",
        "pitch",
        "roll_rate",
        "pitch_rate",
    ] {
        assert!(header.contains(&name), "{name}");
    }
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|f| f.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 9000);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), header.len());
        assert!((r[0] - k as f64 * 1e-3).abs() < 1e-9);
        assert!(r.iter().all(|v| v.is_finite()));
    }
    // the brakes were applied: some wheel pressure after the hydraulics reached 10 bar
    let cols: Vec<usize> = (0..header.len())
        .filter(|&i| header[i].starts_with("brake_pressure_actual_"))
        .collect();
    let peak = rows
        .iter()
        .flat_map(|r| cols.iter().map(move |&c| r[c]))
        .fold(0.0f64, f64::max);
    assert!(peak > 10.0, "{peak}");
    let manifest: serde_json::Value =
        serde_json::from_slice(&trace(&a, "train/manifest.json")).unwrap();
    assert_eq!(manifest["seed"], 7);
    assert_eq!(manifest["maneuvers"][0]["samples"], 9000);
    assert!(manifest["vehicle"]
        .as_str()
        .unwrap()
        .contains("Ford Escort"));

    // unknown maneuver names are refused
    let mut bad = opts("d", 1);
    bad.only = vec!["nope".into()];
    let e = generate(&bad).unwrap_err();
    assert!(e.message.contains("no such maneuver"), "{e}");
    assert!(e.before_any_run, "refused before any run");
}
