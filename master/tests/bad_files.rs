//! Every bad-file case gives its own error and writes nothing outside the run
//! directory (and, for a refused archive, nothing at all).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::*;
use master::fmu::{extract, ExtractOptions, Fmu, ImportError};
use master::system::{self, LoadError, LoadOptions};

/// Runs `yawguard run` on a system that uses `fmu`; returns (exit code, stderr,
/// the tree of the parent directory before and after, the run dir).
fn run_with(dir: &Path, fmu: &Path) -> (i32, String, Vec<String>, Vec<String>, PathBuf) {
    let sys = dir.join("system.toml");
    std::fs::write(
        &sys,
        format!(
            "stop = 0.01\n[[instance]]\nname = \"a\"\nfmu = \"{}\"\n",
            fmu.file_name().unwrap().to_string_lossy()
        ),
    )
    .unwrap();
    let out = dir.join("run");
    let before = tree(dir);
    let r = Command::new(yawguard())
        .arg("run")
        .arg(&sys)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let mut after = tree(dir);
    // The run directory itself may exist; nothing else may appear.
    after.retain(|p| !p.starts_with("run"));
    (
        r.status.code().unwrap(),
        String::from_utf8_lossy(&r.stderr).into_owned(),
        before,
        after,
        out,
    )
}

fn bad_fmu(dir: &Path, name: &str, entries: Vec<Entry>) -> PathBuf {
    let p = dir.join(format!("{name}.fmu"));
    write_zip(&p, &entries);
    p
}

#[test]
fn zip_slip_is_refused_and_writes_nothing() {
    let dir = fresh_dir("slip");
    let mut e = good_entries("cfmu");
    e.push(Entry::File("../evil.txt".into(), b"owned".to_vec()));
    e.push(Entry::File(
        "resources/../../evil2.txt".into(),
        b"owned".to_vec(),
    ));
    let fmu = bad_fmu(&dir, "cfmu", e);
    let (code, err, before, after, out) = run_with(&dir, &fmu);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("refused entry '../evil.txt'") && err.contains(".."),
        "{err}"
    );
    assert!(
        err.contains("instance[0].fmu"),
        "the error names the key: {err}"
    );
    assert!(
        err.contains("system.toml"),
        "the error names the file: {err}"
    );
    assert_eq!(before, after);
    assert!(!dir.parent().unwrap().join("evil.txt").exists());
    assert!(!dir.join("evil.txt").exists());
    assert_eq!(
        tree(&out),
        Vec::<String>::new(),
        "nothing extracted into the run dir either"
    );
}

#[test]
fn absolute_path_is_refused() {
    let dir = fresh_dir("abs");
    let target = dir.join("abs-evil.txt");
    let mut e = good_entries("cfmu");
    e.push(Entry::File(target.display().to_string(), b"owned".to_vec()));
    let fmu = bad_fmu(&dir, "cfmu", e);
    let (code, err, before, after, _) = run_with(&dir, &fmu);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("absolute paths are not allowed"), "{err}");
    assert_eq!(before, after);
    assert!(!target.exists());
}

#[test]
fn symlink_is_refused() {
    let dir = fresh_dir("link");
    let mut e = good_entries("cfmu");
    e.push(Entry::Symlink(
        "resources/passwd".into(),
        "/etc/passwd".into(),
    ));
    let fmu = bad_fmu(&dir, "cfmu", e);
    let (code, err, before, after, _) = run_with(&dir, &fmu);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("refused entry 'resources/passwd': symbolic links"),
        "{err}"
    );
    assert_eq!(before, after);
}

#[test]
fn missing_binary_is_named() {
    let dir = fresh_dir("nobin");
    let mut e = good_entries("cfmu");
    let so = std::fs::read(shared_library()).unwrap();
    e[1] = Entry::File("binaries/win64/cfmu.dll".into(), so);
    let fmu = bad_fmu(&dir, "cfmu", e);
    let (code, err, before, after, out) = run_with(&dir, &fmu);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("missing binary binaries/linux64/cfmu.so"),
        "{err}"
    );
    assert!(
        err.contains("binaries/win64/cfmu.dll"),
        "lists what is there: {err}"
    );
    assert_eq!(before, after);
    assert_eq!(
        tree(&out),
        Vec::<String>::new(),
        "the extraction is cleaned up"
    );
}

#[test]
fn malformed_xml_is_reported() {
    let dir = fresh_dir("xml");
    let mut e = good_entries("cfmu");
    e[0] = Entry::File(
        "modelDescription.xml".into(),
        b"<?xml version=\"1.0\"?><fmiModelDescription fmiVersion=\"2.0\" modelName=\"m\"><ModelVariables>".to_vec(),
    );
    let fmu = bad_fmu(&dir, "cfmu", e);
    let (code, err, before, after, _) = run_with(&dir, &fmu);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("modelDescription.xml is malformed"), "{err}");
    assert_eq!(before, after);
    // with its line and column, from `info` and `validate` as well
    let mut e = good_entries("cfmu");
    e[0] = Entry::File(
        "modelDescription.xml".into(),
        b"<?xml version=\"1.0\"?>\n<fmiModelDescription fmiVersion=\"2.0\">\n  <ModelVariables>\n  </ModelVariable>\n</fmiModelDescription>\n".to_vec(),
    );
    let fmu = bad_fmu(&dir, "cfmu2", e);
    let (code, err, ..) = run_with(&dir, &fmu);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("modelDescription.xml is malformed: line 4, column"),
        "{err}"
    );
    for cmd in ["info", "validate"] {
        let r = Command::new(yawguard())
            .arg(cmd)
            .arg(&fmu)
            .output()
            .unwrap();
        let text =
            String::from_utf8_lossy(&r.stdout).into_owned() + &String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{cmd}: {text}");
        assert!(text.contains("line 4, column"), "{cmd}: {text}");
    }
}

#[test]
fn fmi3_is_named_not_malformed() {
    let dir = fresh_dir("fmi3");
    let mut e = good_entries("cfmu");
    let xml = model_description("cfmu").replace("fmiVersion=\"2.0\"", "fmiVersion=\"3.0\"");
    e[0] = Entry::File("modelDescription.xml".into(), xml.into_bytes());
    let fmu = bad_fmu(&dir, "cfmu", e);
    let (code, err, ..) = run_with(&dir, &fmu);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("FMI 3.0 is not supported by this master (FMI 2.0)"),
        "{err}"
    );
    assert!(!err.contains("malformed"), "{err}");
    let r = Command::new(yawguard())
        .arg("info")
        .arg(&fmu)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("FMI 3.0 is not supported by this master (FMI 2.0)"),
        "{err}"
    );
}

/// 200 MiB of zeros deflate to about 200 KB: refused by its compression ratio before
/// anything is written, by `run`, `info` and `validate` alike (`info` and `validate` read
/// modelDescription.xml straight from the archive and inflate nothing else).
#[test]
fn compression_bombs_are_refused_before_anything_is_written() {
    let dir = fresh_dir("bomb");
    let mut e = good_entries("cfmu");
    e.push(Entry::File(
        "resources/zeros.bin".into(),
        vec![0u8; 200 << 20],
    ));
    let fmu = bad_fmu(&dir, "cfmu", e);
    assert!(std::fs::metadata(&fmu).unwrap().len() < 1 << 20);
    let (code, err, before, after, _) = run_with(&dir, &fmu);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("refused entry 'resources/zeros.bin': 209715200 bytes from")
            && err.contains("compression bomb"),
        "{err}"
    );
    assert_eq!(before, after);
    let into = dir.join("x");
    std::fs::create_dir_all(&into).unwrap();
    assert!(matches!(
        extract(&fmu, &into, ExtractOptions::default()),
        Err(ImportError::CompressionRatio { .. })
    ));
    assert_eq!(tree(&into), Vec::<String>::new());
    for cmd in ["info", "validate"] {
        let t0 = std::time::Instant::now();
        let r = Command::new(yawguard())
            .arg(cmd)
            .arg(&fmu)
            .output()
            .unwrap();
        let text =
            String::from_utf8_lossy(&r.stdout).into_owned() + &String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{cmd}: {text}");
        assert!(text.contains("compression bomb"), "{cmd}: {text}");
        assert!(t0.elapsed().as_secs_f64() < 5.0, "{cmd} inflated the bomb?");
    }
    // A lying header (declared small, inflates large) is caught while inflating: covered
    // by the same ratio check on the bytes actually written (extract's second pass).
}

#[test]
fn info_reads_the_model_description_without_extracting() {
    let dir = fresh_dir("info");
    let fmu = build_fmu(&dir, "cfmu");
    let r = Command::new(yawguard())
        .arg("info")
        .arg(&fmu)
        .output()
        .unwrap();
    assert!(r.status.success());
    let out = String::from_utf8_lossy(&r.stdout);
    assert!(out.contains("Model identifier cfmu"), "{out}");
}

#[test]
fn missing_model_description_and_not_a_zip() {
    let dir = fresh_dir("nomd");
    let mut e = good_entries("cfmu");
    e.remove(0);
    let fmu = bad_fmu(&dir, "nomd", e);
    assert!(matches!(
        Fmu::open(&fmu),
        Err(ImportError::NoModelDescription { .. })
    ));
    let notzip = dir.join("text.fmu");
    std::fs::write(&notzip, "this is not a zip archive").unwrap();
    assert!(matches!(
        Fmu::open(&notzip),
        Err(ImportError::NotZip { .. })
    ));
    assert!(matches!(
        Fmu::open(&dir.join("absent.fmu")),
        Err(ImportError::Open { .. })
    ));
}

#[test]
fn size_cap_is_enforced() {
    let dir = fresh_dir("cap");
    let mut e = good_entries("cfmu");
    // incompressible (the ratio limit is for zeros): xorshift bytes
    let mut x: u64 = 0x9E3779B97F4A7C15;
    let noise: Vec<u8> = (0..4 << 20)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x as u8
        })
        .collect();
    e.push(Entry::File("resources/big.bin".into(), noise));
    let fmu = bad_fmu(&dir, "cfmu", e);
    let into = dir.join("x");
    std::fs::create_dir_all(&into).unwrap();
    let r = extract(
        &fmu,
        &into,
        ExtractOptions {
            max_uncompressed: 1 << 20,
            ..ExtractOptions::default()
        },
    );
    match r {
        Err(ImportError::TooLarge { cap, .. }) => assert_eq!(cap, 1 << 20),
        other => panic!("expected TooLarge, got {other:?}"),
    }
    assert_eq!(tree(&into), Vec::<String>::new());
    // Within the cap it extracts.
    extract(
        &fmu,
        &into,
        ExtractOptions {
            max_uncompressed: 64 << 20,
            ..ExtractOptions::default()
        },
    )
    .unwrap();
    assert!(into.join("resources/big.bin").is_file());
}

fn check_errors(toml_body: &str) -> String {
    let dir = fresh_dir("check");
    build_fmu(&dir, "cfmu");
    let file = dir.join("sys.toml");
    std::fs::write(&file, toml_body).unwrap();
    let out = dir.join("run");
    match system::load(&file, &out, &LoadOptions::default()) {
        Ok(_) => panic!("expected the check to fail for:\n{toml_body}"),
        Err(e) => {
            // Nothing of the FMU import is left in the run dir after a failed check.
            assert_eq!(tree(&out), Vec::<String>::new());
            e.to_string()
        }
    }
}

const TWO: &str = r#"
stop = 0.1
[[instance]]
name = "plant"
fmu = "cfmu.fmu"
[[instance]]
name = "policy"
fmu = "cfmu.fmu"
"#;

#[test]
fn unknown_variable_with_did_you_mean_and_line() {
    let e = check_errors(&format!(
        "{TWO}[[connection]]\nfrom = \"plant.yy\"\nto = \"policy.u\"\n"
    ));
    assert!(e.contains("sys.toml:10: connection[0].from: instance 'plant' has no variable 'yy' (did you mean 'y'?)"), "{e}");
    let e = check_errors(&format!(
        "{TWO}[[connection]]\nfrom = \"plnt.y\"\nto = \"policy.u\"\n"
    ));
    assert!(
        e.contains("unknown instance 'plnt' (did you mean 'plant'?)"),
        "{e}"
    );
    let e = check_errors(&format!("{TWO}[instance.parameters]\nkk = 2.0\n"));
    assert!(
        e.contains("instance[1].parameters.kk") && e.contains("did you mean 'k'?"),
        "{e}"
    );
}

#[test]
fn causality_type_and_double_connection_errors() {
    let e = check_errors(&format!(
        "{TWO}[[connection]]\nfrom = \"plant.u\"\nto = \"policy.u\"\n"
    ));
    assert!(e.contains("input-to-input"), "{e}");
    let e = check_errors(&format!(
        "{TWO}[[connection]]\nfrom = \"plant.y\"\nto = \"policy.x\"\n"
    ));
    assert!(e.contains("output-to-output"), "{e}");
    let e = check_errors(&format!(
        "{TWO}[[connection]]\nfrom = \"plant.y\"\nto = \"policy.n_in\"\n"
    ));
    assert!(
        e.contains("type mismatch: 'plant.y' is Real but 'policy.n_in' is Integer"),
        "{e}"
    );
    let e = check_errors(&format!(
        "{TWO}[[connection]]\nfrom = \"plant.y\"\nto = \"policy.u\"\n[[connection]]\nfrom = \"plant.x\"\nto = \"policy.u\"\n"
    ));
    assert!(
        e.contains(
            "connection[1].to: input 'policy.u' is connected twice (also by connection[0].to)"
        ),
        "{e}"
    );
    let e = check_errors(&format!(
        "{TWO}[[connection]]\nfrom = \"plant.n_out\"\nto = \"policy.n_in\"\ngain = 2.0\n"
    ));
    assert!(
        e.contains("gain and offset apply to Real connections only"),
        "{e}"
    );
    let e = check_errors(&format!("{TWO}[instance.parameters]\ny = 2.0\n"));
    assert!(e.contains("'y' is not a parameter"), "{e}");
    let e = check_errors(&format!("{TWO}[instance.parameters]\nk = true\n"));
    assert!(e.contains("'k' is Real but a boolean was given"), "{e}");
    let e = check_errors(&TWO.replace("stop = 0.1", "stop = 0.1\nstpe = 0.001"));
    assert!(e.contains("sys.toml") && e.contains("stpe"), "{e}");
    let e = check_errors(&TWO.replace("stop = 0.1", "stop = 0.1005"));
    assert!(
        e.contains("stop: ") && e.contains("whole number of steps"),
        "{e}"
    );
}

#[test]
fn unconnected_inputs_are_warnings() {
    let dir = fresh_dir("warn");
    build_fmu(&dir, "cfmu");
    let file = dir.join("sys.toml");
    std::fs::write(
        &file,
        format!("{TWO}[[connection]]\nfrom = \"plant.y\"\nto = \"policy.u\"\n"),
    )
    .unwrap();
    let sys = system::load(&file, &dir.join("run"), &LoadOptions::default()).unwrap();
    let w = sys.warnings.join("\n");
    assert!(w.contains("input 'plant.u' is not connected"), "{w}");
    assert!(!w.contains("'policy.u'"), "{w}");
    assert!(w.contains("'policy.flag'"), "{w}");
}

#[test]
fn import_error_names_file_and_key() {
    let dir = fresh_dir("missing");
    let file = dir.join("sys.toml");
    std::fs::write(
        &file,
        "stop = 1\n[[instance]]\nname = \"a\"\nfmu = \"nope.fmu\"\n",
    )
    .unwrap();
    match system::load(&file, &dir.join("run"), &LoadOptions::default()) {
        Err(e @ LoadError::Import { .. }) => {
            let s = e.to_string();
            assert!(
                s.contains("sys.toml: instance[0].fmu:") && s.contains("nope.fmu"),
                "{s}"
            );
        }
        Err(e) => panic!("unexpected {e}"),
        Ok(_) => panic!("expected an error"),
    }
}

#[test]
fn fmu_replacement_is_loaded_and_checked() {
    let dir = fresh_dir("replace");
    build_fmu(&dir, "cfmu");
    let file = dir.join("sys.toml");
    // the file names an FMU that does not exist; --fmu supplies the real one
    std::fs::write(&file, TWO.replacen("cfmu.fmu", "not_here.fmu", 1)).unwrap();
    let with = |fmus: &[&str]| LoadOptions {
        fmus: fmus.iter().map(|s| s.parse().unwrap()).collect(),
        ..Default::default()
    };
    let good = format!("plant={}", dir.join("cfmu.fmu").display());
    let sys = system::load(&file, &dir.join("run"), &with(&[&good])).unwrap();
    let err = |run: &str, fmus: &[&str]| match system::load(&file, &dir.join(run), &with(fmus)) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("expected an error for {fmus:?}"),
    };
    assert_eq!(sys.instances.len(), 2);
    // without the replacement the named file is missing
    let e = err("run2", &[]);
    assert!(e.contains("instance[0].fmu"), "{e}");
    // an unknown instance is refused before any import, with a suggestion
    let s = err("run3", &["plnt=x.fmu"]);
    assert!(
        s.contains("--fmu plnt") && s.contains("no instance 'plnt'") && s.contains("plant"),
        "{s}"
    );
    assert_eq!(tree(&dir.join("run3")), Vec::<String>::new());
    // a replacement that cannot be read names the option
    let e = err("run4", &["plant=nope.fmu"]);
    assert!(e.contains("--fmu plant:"), "{e}");
}
