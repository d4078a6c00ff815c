//! The importer defects of issue 18, each with the case that showed it, on FMUs and
//! archives the tests build themselves.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::*;

/// `yawguard ARGS...`: exit code, stdout, stderr.
fn yawguard_cmd(args: &[&std::ffi::OsStr], env: &[(&str, &Path)]) -> (Option<i32>, String, String) {
    let mut cmd = Command::new(yawguard());
    cmd.args(args);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let r = cmd.output().unwrap();
    (
        r.status.code(),
        String::from_utf8_lossy(&r.stdout).into_owned(),
        String::from_utf8_lossy(&r.stderr).into_owned(),
    )
}

/// Writes a system of C test FMU instances `(name, parameters)` (stop 1 s) and runs it.
fn run_instances(
    dir: &Path,
    fmu: &str,
    instances: &[(&str, &str)],
    env: &[(&str, &Path)],
) -> (Option<i32>, String, PathBuf) {
    let mut text = "stop = 1.0\n".to_string();
    for (name, params) in instances {
        text +=
            &format!("[[instance]]\nname = \"{name}\"\nfmu = \"{fmu}\"\nparameters = {params}\n");
    }
    let file = dir.join("system.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("run");
    let (code, _, stderr) = yawguard_cmd(
        &[
            "run".as_ref(),
            file.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ],
        env,
    );
    (code, stderr, out)
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// Defect 1: an FMU that computes its last step, terminates and returns fmi2Discard (the
/// Reference-FMUs' Stair at 9 s) has its outputs at fmi2LastSuccessfulTime recorded as the
/// last row, as FMPy records them.
#[test]
fn discard_after_a_computed_step_records_the_last_successful_time() {
    let dir = fresh_dir("stair");
    build_fmu(&dir, "cfmu");
    let (code, stderr, out) = run_instances(
        &dir,
        "cfmu.fmu",
        &[("stair", "{ discard_after = 0.5 }")],
        &[],
    );
    assert_eq!(code, Some(0), "{stderr}");
    let (h, rows) = read_csv(&out.join("result.csv"));
    let last = rows.last().unwrap();
    assert_eq!(last[0], 0.5, "{stderr}");
    assert_eq!(last[col(&h, "stair.steps")], 500.0);
    assert_eq!(last[col(&h, "stair.time_out")], 0.5);
    assert_eq!(rows.len(), 501, "rows 0, 0.001, ..., 0.5 once each");
    let s = summary(&out);
    assert_eq!(s["status"], "discarded");
    assert_eq!(s["final_time"], 0.5);
    assert!(stderr.contains("last successful time t = 0.5"), "{stderr}");
    // `simulate` the same
    let out = dir.join("sim");
    let fmu = dir.join("cfmu.fmu");
    let (code, _, stderr) = yawguard_cmd(
        &[
            "simulate".as_ref(),
            fmu.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
            "--set".as_ref(),
            "discard_after=0.5".as_ref(),
        ],
        &[],
    );
    assert_eq!(code, Some(0), "{stderr}");
    let (h, rows) = read_csv(&out.join("result.csv"));
    assert_eq!(rows.last().unwrap()[0], 0.5);
    assert_eq!(rows.last().unwrap()[col(&h, "steps")], 500.0);
}

/// Defects 5 and 9: one FMU refuses to leave initialisation; the others are only freed
/// (fmi2Terminate is not allowed before initialisation ended), and a refusal before the
/// first step exits 2 without "partial results".
#[test]
fn a_failed_initialisation_frees_the_others_without_terminate_and_exits_2() {
    let dir = fresh_dir("initfail");
    build_fmu(&dir, "cfmu");
    let bad_calls = dir.join("bad_calls.txt");
    let (code, stderr, out) = run_instances(
        &dir,
        "cfmu.fmu",
        &[
            ("a", "{ init_fail = 1.0 }"),
            ("b", "{ k = 2.0 }"),
            ("c", "{ k = 3.0 }"),
        ],
        &[("CFMU_BAD_CALLS", &bad_calls)],
    );
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("init_fail = 1: refusing to leave initialisation"),
        "{stderr}"
    );
    assert!(stderr.contains("fmi2ExitInitializationMode"), "{stderr}");
    assert!(!stderr.contains("partial results"), "{stderr}");
    assert!(!stderr.contains("not allowed in state"), "{stderr}");
    assert!(
        !bad_calls.exists(),
        "calls the state machine forbids: {}",
        std::fs::read_to_string(&bad_calls).unwrap_or_default()
    );
    assert_eq!(summary(&out)["status"], "failed");
}

/// Defects 5 and 7: a binary that cannot be loaded, and one that refuses to instantiate,
/// exit 2 before anything ran; the loader's reason is shown, the FMU path once.
#[test]
fn load_and_instantiate_refusals_exit_2_with_the_loaders_reason() {
    let dir = fresh_dir("refusals");
    // a binary that is no ELF file
    let mut entries = good_entries("garbage");
    entries[1] = Entry::File(
        "binaries/linux64/garbage.so".into(),
        b"not an ELF file".to_vec(),
    );
    write_zip(&dir.join("garbage.fmu"), &entries);
    let (code, stderr, _) = run_instances(&dir, "garbage.fmu", &[("p", "{}")], &[]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(!stderr.contains("partial results"), "{stderr}");
    assert!(
        stderr.contains("invalid ELF header") || stderr.contains("file too short"),
        "the loader's reason: {stderr}"
    );
    let line = stderr.lines().find(|l| l.starts_with("error:")).unwrap();
    assert_eq!(line.matches("garbage.so").count(), 1, "{line}");
    // a GUID its binary does not know: fmi2Instantiate returns NULL
    let mut entries = good_entries("wrongguid");
    let xml = model_description("wrongguid").replace(GUID, "{another-guid}");
    entries[0] = Entry::File("modelDescription.xml".into(), xml.into_bytes());
    write_zip(&dir.join("wrongguid.fmu"), &entries);
    let (code, stderr, _) = run_instances(&dir, "wrongguid.fmu", &[("p", "{}")], &[]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("fmi2Instantiate returned NULL"), "{stderr}");
    assert!(stderr.contains("wrong GUID"), "{stderr}");
    assert!(!stderr.contains("partial results"), "{stderr}");
}

/// Defect 4: `validate` instantiates, initialises and frees the FMU once, so an FMU whose
/// GUID its binary does not know fails, with the FMU's own message; `--no-load` skips that.
#[test]
fn validate_loads_the_fmu_once_unless_told_not_to() {
    let dir = fresh_dir("validate-load");
    let good = build_fmu(&dir, "cfmu");
    let (code, out, err) = yawguard_cmd(&["validate".as_ref(), good.as_os_str()], &[]);
    assert_eq!(code, Some(0), "{out}{err}");
    let mut entries = good_entries("wrongguid");
    let xml = model_description("wrongguid").replace(GUID, "{another-guid}");
    entries[0] = Entry::File("modelDescription.xml".into(), xml.into_bytes());
    let bad = dir.join("wrongguid.fmu");
    write_zip(&bad, &entries);
    let (code, out, err) = yawguard_cmd(&["validate".as_ref(), bad.as_os_str()], &[]);
    assert_eq!(code, Some(1), "{out}{err}");
    assert!(
        out.contains("loading it once: fmi2Instantiate returned NULL"),
        "{out}"
    );
    assert!(
        out.contains("wrong GUID"),
        "the FMU's message is passed on: {out}"
    );
    let (code, out, err) = yawguard_cmd(
        &["validate".as_ref(), bad.as_os_str(), "--no-load".as_ref()],
        &[],
    );
    assert_eq!(code, Some(0), "{out}{err}");
    let line = out.lines().next().unwrap();
    assert_eq!(
        line.matches("wrongguid.fmu").count(),
        1,
        "the path once: {line}"
    );
}

/// Defect 7: `simulate` writes Integer outputs as integers and Booleans as FMPy does
/// (`97`, `False`), not as floats (`97.0`, `0.0`); `run` writes integers too.
#[test]
fn simulate_writes_integers_and_booleans_like_fmpy() {
    let dir = fresh_dir("intbool");
    let fmu = build_fmu(&dir, "cfmu");
    let out = dir.join("sim");
    let (code, _, err) = yawguard_cmd(
        &[
            "simulate".as_ref(),
            fmu.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
            "--stop".as_ref(),
            "0.01".as_ref(),
        ],
        &[],
    );
    assert_eq!(code, Some(0), "{err}");
    let text = std::fs::read_to_string(out.join("result.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let last: Vec<&str> = text.lines().last().unwrap().split(',').collect();
    let at = |n: &str| last[header.iter().position(|h| *h == n).unwrap()];
    assert_eq!(at("steps"), "10", "{text}");
    assert_eq!(at("n_out"), "0", "{text}");
    assert_eq!(at("flag_out"), "False", "{text}");
    assert_eq!(at("time_out"), "0.01", "{text}");
}

/// The C test FMU linked with a reference to the Python C API (as a pythonfmu export is):
/// `dlopen` alone refuses it with "undefined symbol: Py_IsInitialized".
fn build_python_like(dir: &Path) -> PathBuf {
    let probe = dir.join("probe.c");
    std::fs::write(
        &probe,
        "extern int Py_IsInitialized(void);\nint yawguard_python_probe(void) { return Py_IsInitialized(); }\n",
    )
    .unwrap();
    let so = dir.join("pyfmu.so");
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/c_fmu/model.c");
    let status = Command::new(std::env::var("CC").unwrap_or_else(|_| "cc".into()))
        .args(["-shared", "-fPIC", "-O2", "-std=c99", "-o"])
        .arg(&so)
        .arg(&src)
        .arg(&probe)
        .arg("-lm")
        .status()
        .unwrap();
    assert!(status.success());
    let mut entries = good_entries("pyfmu");
    entries[0] = Entry::File(
        "modelDescription.xml".into(),
        model_description("pyfmu")
            .replace(
                r#"<CoSimulation modelIdentifier="pyfmu""#,
                r#"<CoSimulation modelIdentifier="pyfmu" needsExecutionTool="true""#,
            )
            .into_bytes(),
    );
    entries[1] = Entry::File(
        "binaries/linux64/pyfmu.so".into(),
        std::fs::read(&so).unwrap(),
    );
    let path = dir.join("pyfmu.fmu");
    write_zip(&path, &entries);
    path
}

/// Issue 18, Python-based FMUs: the master sees the undefined Py* symbols, loads the
/// libpython of the `python3` on PATH globally and runs the FMU; when the library cannot
/// be loaded it says exactly what to set, with the loader's reason.
#[test]
fn python_based_fmus_get_libpython_or_say_what_to_set() {
    let dir = fresh_dir("pyfmu");
    build_python_like(&dir);
    let python_there = Command::new("python3")
        .args([
            "-c",
            "import sysconfig; print(sysconfig.get_config_var('INSTSONAME'))",
        ])
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).contains("libpython"));
    if python_there {
        let (code, stderr, _) = run_instances(&dir, "pyfmu.fmu", &[("p", "{ k = 2.0 }")], &[]);
        assert_eq!(code, Some(0), "{stderr}");
        assert!(
            stderr.contains("is a Python-based FMU (it needs the Python C API): loaded"),
            "{stderr}"
        );
        assert!(stderr.contains("RTLD_GLOBAL"), "{stderr}");
    }
    let nowhere = dir.join("no-libpython.so");
    let (code, stderr, _) = run_instances(
        &dir,
        "pyfmu.fmu",
        &[("p", "{}")],
        &[("YAWGUARD_LIBPYTHON", &nowhere)],
    );
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("undefined symbol: Py_IsInitialized"),
        "the loader's reason: {stderr}"
    );
    assert!(stderr.contains("set YAWGUARD_LIBPYTHON="), "{stderr}");
    assert!(
        stderr.contains("no-libpython.so"),
        "what was tried: {stderr}"
    );
}

/// Defect 8: `yawguard report` draws the pressures of a result whose plant columns carry
/// CarSim's names when given the map (`--map plant=scenarios/maps/carsim.toml`).
#[test]
fn report_reads_foreign_columns_through_the_map() {
    let dir = fresh_dir("report-map");
    let mut csv = String::from(
        "time,plant.IMP_PBK_L1,plant.IMP_PBK_R1,plant.IMP_PBK_L2,plant.IMP_PBK_R2,plant.AVz\n",
    );
    for k in 0..50 {
        let t = k as f64 * 0.01;
        csv += &format!("{t},{},{},0,0,{}\n", 10.0 * t, 5.0 * t, 0.1 * t);
    }
    std::fs::write(dir.join("result.csv"), csv).unwrap();
    let (code, out, err) = yawguard_cmd(&["report".as_ref(), dir.as_os_str()], &[]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        !out.contains("pressures.png"),
        "no pressures without the map: {out}"
    );
    let map = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/maps/carsim.toml");
    let arg = format!("--map=plant={}", map.display());
    let (code, out, err) = yawguard_cmd(&["report".as_ref(), dir.as_os_str(), arg.as_ref()], &[]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("pressures.png"), "{out}");
    assert!(dir.join("pressures.png").is_file());
}
