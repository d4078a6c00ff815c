//! The promise of issue 18 for calibration data and the evaluation: a CarSim-style export of
//! the reference plant (dist/reference.fmu behind tests/c_fmu/wrap.c: CarSim's names of
//! scenarios/maps/carsim.toml, values really in deg, km/h, g, rpm, MPa) takes the reference
//! plant's place in `yawguard traces` and `yawguard eval` with nothing but the map, and gives
//! the same traces and metrics as our plant, to the rounding of the unit conversions; a
//! missing or malformed map, or a plant id that is not one, is refused before anything runs.
//! Skipped with a note when dist/ lacks the FMUs (`cargo run --release -p packaging`).

mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::foreign::{carsim_map, carsim_reference};
use common::*;
use serde_json::Value;

fn yawguard(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_yawguard"))
        .current_dir(root())
        .args(args)
        .output()
        .unwrap()
}

fn os(s: &str) -> &std::ffi::OsStr {
    s.as_ref()
}

/// |a - b| within what the conversions into CarSim's units and back (a few roundings of
/// 1e-16 each, carried by 9 s of closed-loop dynamics) leave.
fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()) + 1e-9
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// `yawguard traces --fmu plant=CarSim.fmu --map plant=carsim.toml` writes the traces our
/// reference plant gives: same columns (our names and units), same rows, the same values to
/// the conversions' rounding; the manifest names the FMU that ran and its map, and the
/// system files say how to reproduce the trace with it.
#[test]
fn traces_of_a_carsim_plant_are_those_of_ours() {
    if !have_dist(&["reference", "driver"]) {
        return;
    }
    let dir = fresh_dir("traces-carsim");
    let reference = root().join("dist/reference.fmu");
    let carsim = carsim_reference(&dir, &reference);
    let map = carsim_map(&dir);
    let only = "dlc_iso3888_2_60kmh";
    let ours = dir.join("ours");
    let r = yawguard(&[
        os("traces"),
        os("--out"),
        ours.as_os_str(),
        os("--only"),
        os(only),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let theirs = dir.join("carsim");
    let r = yawguard(&[
        os("traces"),
        os("--out"),
        theirs.as_os_str(),
        os("--only"),
        os(only),
        os(&format!("--fmu=plant={}", carsim.display())),
        os(&format!("--map=plant={}", map.display())),
    ]);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{stderr}");
    assert!(
        stderr.contains("plant.vx (the FMU's 'Vx'): the FMU's km/h is converted"),
        "the conversions are reported once: {stderr}"
    );
    assert_eq!(
        stderr.matches("plant.vx (the FMU's 'Vx')").count(),
        1,
        "{stderr}"
    );
    let file = format!("train/{only}.csv");
    let (ha, ra) = read_csv(&ours.join(&file));
    let (hb, rb) = read_csv(&theirs.join(&file));
    assert_eq!(ha, hb, "the same columns");
    assert!(ha.len() > 40, "{ha:?}");
    assert_eq!(ra.len(), 9000);
    assert_eq!(ra.len(), rb.len());
    let mut worst = (0.0_f64, String::new());
    for (x, y) in ra.iter().zip(&rb) {
        for (j, name) in ha.iter().enumerate() {
            assert!(
                close(x[j], y[j]),
                "{name} at t = {}: ours {} vs CarSim's {}",
                x[0],
                x[j],
                y[j]
            );
            let d = (x[j] - y[j]).abs();
            if d > worst.0 {
                worst = (d, name.clone());
            }
        }
    }
    eprintln!("largest difference: {} in {}", worst.0, worst.1);
    // the dynamics really ran (a lane change: the yaw rate swings both ways)
    let yr = col(&ha, "yaw_rate");
    let (lo, hi) = ra
        .iter()
        .fold((0.0_f64, 0.0_f64), |(l, h), r| (l.min(r[yr]), h.max(r[yr])));
    assert!(lo < -0.1 && hi > 0.1, "yaw rate in [{lo}, {hi}]");
    let ma = read_json(&ours.join("train/manifest.json"));
    let mb = read_json(&theirs.join("train/manifest.json"));
    assert_eq!(ma["columns"], mb["columns"]);
    assert_eq!(mb["plant"]["model_identifier"], "carsim_reference");
    assert_eq!(
        mb["plant"]["map"].as_str().unwrap(),
        std::fs::canonicalize(&map).unwrap().display().to_string()
    );
    assert!(ma["plant"].get("map").is_none());
    let sys = std::fs::read_to_string(theirs.join(format!("train/systems/{only}.toml"))).unwrap();
    assert!(
        sys.contains(&format!(
            "--fmu plant={}",
            std::fs::canonicalize(&carsim).unwrap().display()
        )) && sys.contains("--map plant="),
        "{sys}"
    );
}

/// A plant the export lacks outputs for (no roll or pitch) gives traces without those
/// columns and a warning naming them; a malformed or missing map, and an instance the
/// trace systems do not have, stop `traces` before it runs anything.
#[test]
fn traces_refuse_bad_maps_and_leave_out_what_the_plant_lacks() {
    if !have_dist(&["reference", "driver"]) {
        return;
    }
    let dir = fresh_dir("traces-carsim-bad");
    let reference = root().join("dist/reference.fmu");
    let vars: Vec<_> = common::foreign::carsim_vars()
        .into_iter()
        .filter(|v| !["roll", "pitch", "roll_rate", "pitch_rate"].contains(&v.inner))
        .collect();
    let carsim = common::foreign::build_foreign(
        &dir,
        "carsim_noroll",
        &reference,
        &vars,
        common::foreign::CARSIM_UNITS,
    );
    let map = carsim_map(&dir);
    let run = |out: &str, extra: &[String]| {
        let mut args: Vec<std::ffi::OsString> = vec![
            "traces".into(),
            "--out".into(),
            dir.join(out).into(),
            "--only".into(),
            "free_60kmh".into(),
        ];
        args.extend(extra.iter().map(Into::into));
        let refs: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
        yawguard(&refs)
    };
    let fmu = format!("--fmu=plant={}", carsim.display());
    let r = run(
        "noroll",
        &[fmu.clone(), format!("--map=plant={}", map.display())],
    );
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{stderr}");
    assert!(
        stderr.contains(
            "warning: the plant has no roll, pitch, roll_rate, pitch_rate: left out of the traces"
        ),
        "{stderr}"
    );
    let (h, _) = read_csv(&dir.join("noroll/validation/free_60kmh.csv"));
    assert!(!h.contains(&"roll".to_string()) && h.contains(&"yaw_rate".to_string()));
    let m = read_json(&dir.join("noroll/validation/manifest.json"));
    let names: Vec<&str> = m["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(names.len(), h.len() - 1, "{names:?}");
    assert!(!names.contains(&"pitch"));

    // the shipped map alone names no initial-speed parameter: every trace would start at
    // the FMU's own speed, so traces stops
    let shipped = root().join("scenarios/maps/carsim.toml");
    let r = run(
        "novx0",
        &[fmu.clone(), format!("--map=plant={}", shipped.display())],
    );
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("has no parameter 'vx0', the initial speed of every trace")
            && stderr.contains("vx0 = \"ITS_NAME\""),
        "{stderr}"
    );
    // a malformed map
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[variables]\nvx = { nam = \"Vx\" }\n").unwrap();
    let r = run(
        "bad",
        &[fmu.clone(), format!("--map=plant={}", bad.display())],
    );
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!("error: --map plant: {}:", bad.display())),
        "{stderr}"
    );
    assert!(!dir.join("bad/validation").exists(), "nothing ran");
    // a missing one
    let nowhere = dir.join("nowhere.toml");
    let r = run(
        "none",
        &[fmu.clone(), format!("--map=plant={}", nowhere.display())],
    );
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!("{}: cannot read the map", nowhere.display())),
        "{stderr}"
    );
    // an instance the trace systems lack
    let r = run("plnt", &[format!("--map=plnt={}", map.display())]);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(
            "the trace systems have the instances 'plant' and 'driver' (did you mean 'plant'?)"
        ),
        "{stderr}"
    );
}

/// `yawguard eval` on a small matrix with three plants: ours, the CarSim export with its
/// map given in eval.toml (`fmu`, `map`), and one whose FMU and map come from the command
/// line (`--fmu ID=FMU --map ID=MAP`). Every metric of the CarSim rows equals ours to the
/// conversions' rounding; the config as run names the maps.
#[test]
fn eval_of_a_carsim_plant_gives_our_metrics() {
    if !have_dist(&["reference", "driver", "baseline"]) {
        return;
    }
    let dir = fresh_dir("eval-carsim");
    let reference = root().join("dist/reference.fmu");
    let carsim = carsim_reference(&dir, &reference);
    let map = carsim_map(&dir);
    let cfg = dir.join("eval.toml");
    std::fs::write(
        &cfg,
        format!(
            "systems = \"{}\"\ncontrollers = [\"open\", \"baseline\"]\nmaneuvers = [\"fmvss126\"]\n\
             mu = [0.8]\nstop = 3.0\n\
             [[plant]]\nid = \"reference\"\nfmu = \"{}\"\n\
             [[plant]]\nid = \"carsim_file\"\nfmu = \"{}\"\nmap = \"{}\"\n\
             [[plant]]\nid = \"carsim_cli\"\nfmu = \"{}\"\n\
             [plots]\nplant = \"\"\n",
            root().join("scenarios").display(),
            reference.display(),
            carsim.display(),
            map.display(),
            reference.display(),
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let r = yawguard(&[
        os("eval"),
        os("--config"),
        cfg.as_os_str(),
        os("--out"),
        out.as_os_str(),
        os("--no-progress"),
        os("--jobs"),
        os("2"),
        os(&format!("--fmu=carsim_cli={}", carsim.display())),
        os(&format!("--map=carsim_cli={}", map.display())),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let j = read_json(&out.join("eval.json"));
    let rows = j["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 6);
    let row = |p: &str, c: &str| -> &Value {
        rows.iter()
            .find(|r| r["plant"] == p && r["controller"] == c)
            .unwrap_or_else(|| panic!("no row {p} {c}"))
    };
    for c in ["open", "baseline"] {
        let ours = row("reference", c);
        assert_eq!(ours["status"], "completed", "{ours}");
        let m = ours["metrics"].as_object().unwrap();
        assert!(m.len() > 5, "{m:?}");
        for p in ["carsim_file", "carsim_cli"] {
            let theirs = row(p, c);
            assert_eq!(theirs["status"], "completed", "{theirs}");
            let t = theirs["metrics"].as_object().unwrap();
            assert_eq!(
                m.keys().collect::<Vec<_>>(),
                t.keys().collect::<Vec<_>>(),
                "{p} {c}"
            );
            for (k, v) in m {
                match (v.as_f64(), t[k].as_f64()) {
                    (Some(a), Some(b)) => assert!(close(a, b), "{p} {c} {k}: {a} vs {b}"),
                    _ => assert_eq!(v, &t[k], "{p} {c} {k}"),
                }
            }
        }
    }
    let plants = j["config"]["plants"].as_array().unwrap();
    let named = |id: &str| plants.iter().find(|p| p["id"] == id).unwrap().clone();
    assert!(named("carsim_file")["map"]
        .as_str()
        .unwrap()
        .ends_with("carsim.toml"));
    assert!(named("carsim_cli")["fmu"]
        .as_str()
        .unwrap()
        .ends_with("carsim_reference.fmu"));
    assert!(named("reference")["map"].is_null());
    let md = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(
        md.contains(&format!(
            "Plant: `{}`, its variables through the map `{}`.",
            carsim.display(),
            map.display()
        )),
        "{md}"
    );

    // the shipped map alone lacks the friction parameter: every run of that plant fails,
    // and eval says why once per reason, not only "N runs failed"
    let cfg2 = dir.join("eval_nomu.toml");
    std::fs::write(
        &cfg2,
        format!(
            "systems = \"{}\"\ncontrollers = [\"open\"]\nmaneuvers = [\"fmvss126\"]\n\
             mu = [1.0, 0.5]\nstop = 1.0\n[[plant]]\nid = \"carsim\"\nfmu = \"{}\"\nmap = \"{}\"\n",
            root().join("scenarios").display(),
            carsim.display(),
            root().join("scenarios/maps/carsim.toml").display(),
        ),
    )
    .unwrap();
    let r = yawguard(&[
        os("eval"),
        os("--config"),
        cfg2.as_os_str(),
        os("--out"),
        dir.join("out_nomu").as_os_str(),
        os("--no-progress"),
    ]);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("error: 2 runs failed (the first: plant carsim, fmvss126, open, mu = 1): ")
            && stderr.contains("--set plant.mu: the FMU loaded for 'plant' (")
            && stderr.contains("has no variable 'mu'; if it has one under another name, add mu = \"ITS_NAME\" to the [variables] of the map of 'plant'"),
        "{stderr}"
    );
}

/// What a user of `eval` with a foreign plant can get wrong is refused before any run, with
/// exit code 2 and the key: a malformed map, a missing one, `--fmu plant=...` (the instance
/// name `run` takes, not a plant id), a mistyped plant id.
#[test]
fn eval_refuses_bad_maps_and_plant_ids_before_running() {
    let dir = fresh_dir("eval-carsim-bad");
    let cfg = dir.join("eval.toml");
    let write = |extra: &str| {
        std::fs::write(
            &cfg,
            format!(
                "systems = \"{}\"\ncontrollers = [\"open\"]\nmaneuvers = [\"fmvss126\"]\n\
                 mu = [1.0]\nstop = 1.0\n[[plant]]\nid = \"carsim\"\n{extra}",
                root().join("scenarios").display(),
            ),
        )
        .unwrap();
    };
    let eval = |extra: &[String]| {
        let mut args: Vec<std::ffi::OsString> = vec![
            "eval".into(),
            "--config".into(),
            cfg.clone().into(),
            "--out".into(),
            dir.join("out").into(),
            "--no-progress".into(),
        ];
        args.extend(extra.iter().map(Into::into));
        let refs: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
        let r = yawguard(&refs);
        (
            r.status.code(),
            String::from_utf8_lossy(&r.stderr).to_string(),
        )
    };
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[variables]\nvx = 3\n").unwrap();
    write(&format!("map = \"{}\"\n", bad.display()));
    let (code, err) = eval(&[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains(&format!("error: plant carsim: map: {}:", bad.display())),
        "{err}"
    );
    assert!(!dir.join("out/runs").exists(), "nothing ran: {err}");
    // a map that is missing is listed with the other missing files
    write(&format!(
        "map = \"{}\"\n",
        dir.join("nowhere.toml").display()
    ));
    let (code, err) = eval(&[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("missing: ") && err.contains("nowhere.toml"),
        "{err}"
    );
    // the same through the command line
    write("");
    let (code, err) = eval(&[format!("--map=carsim={}", bad.display())]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("plant carsim: map: "), "{err}");
    // `--fmu plant=...`: eval takes plant ids
    let (code, err) = eval(&["--fmu=plant=x.fmu".into()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--fmu plant=x.fmu: 'plant' is no plant id of the matrix (known: carsim)")
            && err.contains("e.g. --fmu carsim=CarSim.fmu --map carsim=scenarios/maps/carsim.toml"),
        "{err}"
    );
    let (code, err) = eval(&["--map=carsm=m.toml".into()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--map carsm=m.toml: unknown plant 'carsm' (did you mean 'carsim'?)"),
        "{err}"
    );
    // a map for another FMU (here: CarSim's names on our reference plant, the --fmu
    // forgotten) would rename nothing and run our plant: refused
    if have_dist(&["reference"]) {
        let shipped = root().join("scenarios/maps/carsim.toml");
        write(&format!(
            "fmu = \"{}\"\n",
            root().join("dist/reference.fmu").display()
        ));
        let (code, err) = eval(&[format!("--map=carsim={}", shipped.display())]);
        assert_eq!(code, Some(2), "{err}");
        assert!(
            err.contains(
                "reference.fmu has none of the variables it names (is this the FMU the map is for?"
            ),
            "{err}"
        );
    }
}
