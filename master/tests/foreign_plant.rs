//! Plant replacement: a foreign FMU (other names, other units, values really in those
//! units: tests/c_fmu/wrap.c around the C test FMU) takes an instance's place with
//! `--fmu` and `--map`, and the run equals the original; units convert at connections,
//! incompatible units are refused, unresolvable ones warned about, explicit gains win, and
//! what the foreign FMU lacks is dropped with a warning each.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::foreign::{build_foreign, outer, Outer};
use common::*;
use master::sim::{self, RunOptions, Status};
use master::system::{self, FmuOverride, LoadOptions};

const DEG: f64 = 180.0 / std::f64::consts::PI;

const DEG_UNITS: &str = r#"    <Unit name="deg/s"><BaseUnit s="-1" rad="1" factor="0.017453292519943295"/></Unit>
    <Unit name="deg"><BaseUnit rad="1" factor="0.017453292519943295"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>"#;

/// The C test FMU with SI units on u [rad/s], y [rad/s], x and x0 [rad].
fn build_si(dir: &Path) -> PathBuf {
    let id = "csi";
    let xml = model_description(id)
        .replace(
            r#"<Unit name="s"><BaseUnit s="1"/></Unit>"#,
            r#"<Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="rad/s"><BaseUnit s="-1" rad="1"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>"#,
        )
        .replace(
            r#"name="u" valueReference="0" causality="input" variability="continuous"><Real start="0"/>"#,
            r#"name="u" valueReference="0" causality="input" variability="continuous"><Real unit="rad/s" start="0"/>"#,
        )
        .replace(
            r#"name="y" valueReference="1" causality="output" variability="continuous" initial="calculated"><Real/>"#,
            r#"name="y" valueReference="1" causality="output" variability="continuous" initial="calculated"><Real unit="rad/s"/>"#,
        )
        .replace(
            r#"name="x" valueReference="2" causality="output" variability="continuous" initial="calculated"><Real/>"#,
            r#"name="x" valueReference="2" causality="output" variability="continuous" initial="calculated"><Real unit="rad"/>"#,
        )
        .replace(
            r#"name="x0" valueReference="5" causality="parameter" variability="fixed" initial="exact"><Real start="0"/>"#,
            r#"name="x0" valueReference="5" causality="parameter" variability="fixed" initial="exact"><Real unit="rad" start="0"/>"#,
        );
    let mut entries = good_entries(id);
    entries[0] = Entry::File("modelDescription.xml".into(), xml.into_bytes());
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join(format!("{id}.fmu"));
    write_zip(&path, &entries);
    path
}

/// The foreign variables: u, y in deg/s, x, x0 in deg, k as K (unit `y_unit` for y).
fn foreign_vars(y_unit: Option<&'static str>, with_x: bool) -> Vec<Outer> {
    let mut v = vec![
        outer("u", "U_DEGPS", Some("deg/s"), DEG),
        outer("y", "Y_DEGPS", y_unit, DEG),
        outer("k", "K", None, 1.0),
        outer("x0", "X0_DEG", Some("deg"), DEG),
    ];
    if with_x {
        v.push(outer("x", "X_DEG", Some("deg"), DEG));
    }
    v
}

const MAP: &str = r#"[variables]
u = "U_DEGPS"
y = "Y_DEGPS"
x = "X_DEG"
k = "K"
x0 = "X0_DEG"
"#;

/// A system of two SI instances (plant drives sink), the plant from a CSV ramp.
fn write_system(dir: &Path) -> PathBuf {
    std::fs::write(dir.join("u.csv"), "time,u\n0,0\n1,1\n").unwrap();
    let file = dir.join("system.toml");
    std::fs::write(
        &file,
        r#"stop = 1.0
step = 0.01
[[instance]]
name = "plant"
fmu = "csi.fmu"
parameters = { k = 2.0, x0 = 0.5 }
[[instance]]
name = "sink"
fmu = "csi.fmu"
[[connection]]
from = "plant.y"
to = "sink.u"
[[input]]
file = "u.csv"
columns = { u = "plant.u" }
[[metric]]
name = "x_final"
kind = "final"
signal = "plant.x"
[[metric]]
name = "sink_x_final"
kind = "final"
signal = "sink.x"
[[metric]]
name = "y_max"
kind = "max"
signal = "plant.y"
"#,
    )
    .unwrap();
    file
}

fn load_and_run(file: &Path, out: &Path, opts: &LoadOptions) -> sim::Outcome {
    std::fs::create_dir_all(out).unwrap();
    let sys = system::load(file, out, opts).unwrap_or_else(|e| panic!("{e}"));
    sim::run(
        sys,
        &RunOptions {
            out_dir: out.to_path_buf(),
            threads: Some(1),
            bare_names: false,
        },
    )
}

fn replaced(fmu: &Path, map: &Path) -> LoadOptions {
    LoadOptions {
        fmus: vec![FmuOverride {
            instance: "plant".into(),
            path: fmu.to_path_buf(),
        }],
        maps: vec![FmuOverride {
            instance: "plant".into(),
            path: map.to_path_buf(),
        }],
        ..Default::default()
    }
}

fn metric(o: &sim::Outcome, name: &str) -> f64 {
    o.summary.metrics[name].as_f64().unwrap()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn a_foreign_plant_with_a_map_gives_the_original_run() {
    let dir = fresh_dir("foreign-equal");
    build_si(&dir);
    let file = write_system(&dir);
    let foreign = build_foreign(
        &dir,
        "carsimish",
        &dir.join("csi.fmu"),
        &foreign_vars(Some("deg/s"), true),
        DEG_UNITS,
    );
    let map = dir.join("map.toml");
    std::fs::write(&map, MAP).unwrap();

    let a = load_and_run(&file, &dir.join("a"), &LoadOptions::default());
    assert_eq!(a.summary.status, Status::Completed, "{:?}", a.error);
    let b = load_and_run(&file, &dir.join("b"), &replaced(&foreign, &map));
    assert_eq!(b.summary.status, Status::Completed, "{:?}", b.error);
    for m in ["x_final", "sink_x_final", "y_max"] {
        assert!(
            close(metric(&a, m), metric(&b, m)),
            "{m}: {} vs {}",
            metric(&a, m),
            metric(&b, m)
        );
    }
    // x(1) = x0 + integral of the ramp = 0.5 + 0.5 * sum of held steps
    assert!((metric(&a, "x_final") - (0.5 + 0.495)).abs() < 1e-12);
    let (ha, ra) = read_csv(&dir.join("a/result.csv"));
    let (hb, rb) = read_csv(&dir.join("b/result.csv"));
    assert_eq!(ra.len(), rb.len());
    for name in ["plant.y", "plant.x", "sink.y", "sink.x"] {
        let (ca, cb) = (col(&ha, name), col(&hb, name));
        for (x, y) in ra.iter().zip(&rb) {
            assert!(close(x[ca], y[cb]), "{name}: {} vs {}", x[ca], y[cb]);
        }
    }
    // what the master converted, said once per variable
    let notes = b.summary.notes.join("\n");
    for v in [
        "plant.u (the FMU's 'U_DEGPS')",
        "plant.y (the FMU's 'Y_DEGPS')",
        "plant.x0",
    ] {
        assert!(
            notes.contains(v) && notes.contains("converted to the system's"),
            "{v}: {notes}"
        );
    }
    // the same through the command line
    let out = dir.join("cli");
    let r = Command::new(yawguard())
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .arg(format!("--fmu=plant={}", foreign.display()))
        .arg(format!("--map=plant={}", map.display()))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{stderr}");
    assert!(stderr.contains("note: plant.y (the FMU's 'Y_DEGPS'): the FMU's deg/s is converted to the system's rad/s"), "{stderr}");
}

#[test]
fn what_a_foreign_plant_lacks_is_dropped_with_a_warning_each() {
    let dir = fresh_dir("foreign-missing");
    build_si(&dir);
    let file = write_system(&dir);
    let foreign = build_foreign(
        &dir,
        "nox",
        &dir.join("csi.fmu"),
        &foreign_vars(Some("deg/s"), false),
        DEG_UNITS,
    );
    let map = dir.join("map.toml");
    std::fs::write(&map, MAP).unwrap();
    let a = load_and_run(&file, &dir.join("a"), &LoadOptions::default());
    let b = load_and_run(&file, &dir.join("b"), &replaced(&foreign, &map));
    assert_eq!(b.summary.status, Status::Completed, "{:?}", b.error);
    let w = b.summary.warnings.join("\n");
    assert!(
        w.contains("variables.x: the FMU has no variable 'X_DEG'"),
        "{w}"
    );
    assert!(
        w.contains("metric[0] 'x_final' dropped: the FMU loaded for 'plant'")
            && w.contains("has no variable 'x'"),
        "{w}"
    );
    assert!(b.summary.metrics.get("x_final").is_none());
    assert!(close(
        metric(&a, "sink_x_final"),
        metric(&b, "sink_x_final")
    ));
}

#[test]
fn incompatible_units_are_refused_and_unresolvable_ones_warned_about() {
    let dir = fresh_dir("foreign-units");
    build_si(&dir);
    let file = write_system(&dir);
    let map = dir.join("map.toml");
    std::fs::write(&map, MAP).unwrap();
    // y declared in m: refused before anything runs
    let bad = build_foreign(
        &dir,
        "ym",
        &dir.join("csi.fmu"),
        &foreign_vars(Some("m"), true),
        DEG_UNITS,
    );
    let out = dir.join("bad");
    std::fs::create_dir_all(&out).unwrap();
    let e = system::load(&file, &out, &replaced(&bad, &map))
        .err()
        .expect("refused")
        .to_string();
    assert!(
        e.contains("--fmu plant: plant.y (the FMU's 'Y_DEGPS'): incompatible units: the FMU declares m (m), the file's FMU rad/s (s-1.rad)"),
        "{e}"
    );
    // y in a unit without a definition: a warning naming it, no conversion
    let odd = build_foreign(
        &dir,
        "yodd",
        &dir.join("csi.fmu"),
        &foreign_vars(Some("furlong/fortnight"), true),
        DEG_UNITS,
    );
    std::fs::create_dir_all(dir.join("odd")).unwrap();
    let sys = system::load(&file, &dir.join("odd"), &replaced(&odd, &map)).unwrap();
    let w = sys.warnings.join("\n");
    assert!(
        w.contains(
            "plant.y (the FMU's 'Y_DEGPS'): the unit(s) 'furlong/fortnight' have no BaseUnit"
        ),
        "{w}"
    );
}

#[test]
fn an_explicit_gain_in_the_map_wins_and_is_reported() {
    let dir = fresh_dir("foreign-explicit");
    build_si(&dir);
    let file = write_system(&dir);
    // y declared without a unit: only the map knows it is deg/s
    let foreign = build_foreign(
        &dir,
        "ynone",
        &dir.join("csi.fmu"),
        &foreign_vars(None, true),
        DEG_UNITS,
    );
    let map = dir.join("map.toml");
    std::fs::write(
        &map,
        MAP.replace(
            "y = \"Y_DEGPS\"",
            "y = { name = \"Y_DEGPS\", gain = 0.017453292519943295 }",
        ),
    )
    .unwrap();
    let a = load_and_run(&file, &dir.join("a"), &LoadOptions::default());
    let b = load_and_run(&file, &dir.join("b"), &replaced(&foreign, &map));
    assert_eq!(b.summary.status, Status::Completed, "{:?}", b.error);
    assert!(close(metric(&a, "y_max"), metric(&b, "y_max")));
    assert!(close(
        metric(&a, "sink_x_final"),
        metric(&b, "sink_x_final")
    ));
    let notes = b.summary.notes.join("\n");
    assert!(notes.contains("plant.y (the FMU's 'Y_DEGPS'): the map's gain 0.017453292519943295 and offset 0 are used"), "{notes}");
    // with a declared unit too, the note says what the units would have given
    let both = build_foreign(
        &dir,
        "yboth",
        &dir.join("csi.fmu"),
        &foreign_vars(Some("deg/s"), true),
        DEG_UNITS,
    );
    std::fs::create_dir_all(dir.join("c")).unwrap();
    let sys = system::load(&file, &dir.join("c"), &replaced(&both, &map)).unwrap();
    let notes = sys.notes.join("\n");
    assert!(
        notes.contains("are used instead of the units' conversion deg/s -> rad/s"),
        "{notes}"
    );
}

#[test]
fn connections_convert_between_declared_units() {
    let dir = fresh_dir("foreign-connection");
    build_si(&dir);
    build_foreign(
        &dir,
        "degsink",
        &dir.join("csi.fmu"),
        &foreign_vars(Some("deg/s"), true),
        DEG_UNITS,
    );
    build_foreign(
        &dir,
        "msink",
        &dir.join("csi.fmu"),
        &[outer("u", "U_M", Some("m"), 1.0)],
        DEG_UNITS,
    );
    std::fs::write(dir.join("u.csv"), "time,u\n0,1\n1,1\n").unwrap();
    let system = |sink: &str, gain: &str| {
        format!(
            r#"stop = 1.0
step = 0.01
[[instance]]
name = "plant"
fmu = "csi.fmu"
[[instance]]
name = "sink"
fmu = "{sink}.fmu"
[[connection]]
from = "plant.y"
to = "sink.{}"
{gain}
[[input]]
file = "u.csv"
columns = {{ u = "plant.u" }}
"#,
            if sink == "msink" { "U_M" } else { "U_DEGPS" }
        )
    };
    // rad/s into deg/s: converted; sink integrates 1 rad/s = 57.3 deg/s for 1 s
    let file = dir.join("deg.toml");
    std::fs::write(&file, system("degsink", "")).unwrap();
    let o = load_and_run(&file, &dir.join("deg"), &LoadOptions::default());
    assert_eq!(o.summary.status, Status::Completed, "{:?}", o.error);
    let (h, rows) = read_csv(&dir.join("deg/result.csv"));
    let last = rows.last().unwrap()[col(&h, "sink.X_DEG")];
    assert!((last - DEG).abs() < 1e-9, "{last}");
    assert!(
        o.summary.notes.join("\n").contains("connection[0] (plant.y [rad/s] -> sink.U_DEGPS [deg/s]): converted, to = 57.29577951308232 * from + 0"),
        "{:?}",
        o.summary.notes
    );
    // an explicit gain in the system file wins, and is reported
    std::fs::write(&file, system("degsink", "gain = 1.0")).unwrap();
    let o = load_and_run(&file, &dir.join("deg1"), &LoadOptions::default());
    let (h, rows) = read_csv(&dir.join("deg1/result.csv"));
    let last = rows.last().unwrap()[col(&h, "sink.X_DEG")];
    assert!((last - 1.0).abs() < 1e-9, "{last}");
    assert!(o
        .summary
        .notes
        .join("\n")
        .contains("the file's gain 1 and offset 0 are used instead of the units' conversion"));
    // rad/s into m: refused before anything runs
    let file = dir.join("m.toml");
    std::fs::write(&file, system("msink", "")).unwrap();
    std::fs::create_dir_all(dir.join("m")).unwrap();
    let e = system::load(&file, &dir.join("m"), &LoadOptions::default())
        .err()
        .expect("refused")
        .to_string();
    assert!(
        e.contains("connection[0].to: incompatible units: 'plant.y' is in rad/s (s-1.rad) but 'sink.U_M' in m (m)"),
        "{e}"
    );
}

#[test]
fn the_carsim_example_map_names_the_plant_interface() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/maps/carsim.toml");
    let m = master::map::VarMap::load(&path).unwrap();
    let names: Vec<&str> = m.entries.iter().map(|e| e.system.as_str()).collect();
    let mut expected = vec![
        "steering_wheel_angle",
        "vx",
        "vy",
        "ax",
        "ay",
        "yaw_rate",
        "yaw",
        "x",
        "y",
        "beta",
        "roll",
        "pitch",
        "roll_rate",
        "pitch_rate",
    ];
    let wheels = ["fl", "fr", "rl", "rr"];
    let per_wheel = [
        "brake_pressure",
        "drive_torque",
        "wheel_speed",
        "slip_ratio",
        "slip_angle",
        "fz",
        "brake_pressure_actual",
    ];
    let owned: Vec<String> = per_wheel
        .iter()
        .flat_map(|p| wheels.iter().map(move |w| format!("{p}_{w}")))
        .chain([
            "road_wheel_angle_fl".to_string(),
            "road_wheel_angle_fr".to_string(),
        ])
        .collect();
    expected.extend(owned.iter().map(String::as_str));
    for e in &expected {
        assert!(names.contains(e), "carsim.toml lacks {e}");
    }
    assert_eq!(names.len(), expected.len());
}
