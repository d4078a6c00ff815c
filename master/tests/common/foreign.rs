//! "Foreign" test FMUs: another FMU's binary wrapped by tests/c_fmu/wrap.c so that its Real
//! variables carry other names, other value references and other units, with values that
//! really are in those units (a CarSim-style export of the same model).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use super::c_fmu::{compile_shared, write_zip, Entry};
use master::fmu::{causality_name, variability_name, Initial, VarType};

/// One Real variable of the wrapped FMU as the foreign FMU shows it.
pub struct Outer {
    /// The inner FMU's name.
    pub inner: &'static str,
    /// The foreign name.
    pub name: &'static str,
    /// The foreign unit (None: no unit attribute).
    pub unit: Option<&'static str>,
    /// foreign = factor * inner + offset.
    pub factor: f64,
    /// See `factor`.
    pub offset: f64,
}

/// Shorthand for an [`Outer`].
pub fn outer(
    inner: &'static str,
    name: &'static str,
    unit: Option<&'static str>,
    factor: f64,
) -> Outer {
    Outer {
        inner,
        name,
        unit,
        factor,
        offset: 0.0,
    }
}

/// Compiles tests/c_fmu/wrap.c once per test process.
pub fn wrap_library() -> &'static Path {
    static SO: OnceLock<PathBuf> = OnceLock::new();
    SO.get_or_init(|| compile_shared("wrap.c", "wrap.so", &["-ldl"]))
}

fn fmt_start(v: f64) -> String {
    format!("{v:?}")
}

/// Builds `dir/<id>.fmu`: the FMU `inner` behind the wrapper. Its Real variables listed in
/// `reals` appear under their new names and units (value references 0..); Real variables
/// not listed are left out (a foreign plant lacking them); Integer and Boolean variables
/// keep their names and value references. `unit_defs` is the `<Unit>` list of the new
/// modelDescription.
pub fn build_foreign(
    dir: &Path,
    id: &str,
    inner: &Path,
    reals: &[Outer],
    unit_defs: &str,
) -> PathBuf {
    let model = master::fmu::read_model(inner).unwrap();
    let mut vars = String::new();
    let mut outputs = Vec::new();
    let mut wrap = format!("inner inner.so\nguid {}\n", model.guid);
    let mut index = 0;
    for v in &model.variables {
        let head = |name: &str, vr: u32| {
            let initial = match v.initial {
                Some(Initial::Exact) => " initial=\"exact\"",
                Some(Initial::Approx) => " initial=\"approx\"",
                Some(Initial::Calculated) => " initial=\"calculated\"",
                None => "",
            };
            format!(
                "    <ScalarVariable name=\"{name}\" valueReference=\"{vr}\" causality=\"{}\" variability=\"{}\"{initial}>",
                causality_name(v.causality),
                variability_name(v.variability)
            )
        };
        let line = match v.ty {
            VarType::Real => {
                let Some(o) = reals.iter().find(|o| o.inner == v.name) else {
                    continue;
                };
                let vr = index as u32;
                wrap += &format!("real {vr} {} {:?} {:?}\n", v.vr, o.factor, o.offset);
                let unit = o.unit.map(|u| format!(" unit=\"{u}\"")).unwrap_or_default();
                let start = v
                    .start
                    .as_deref()
                    .map(|s| {
                        let x: f64 = s.trim().parse().unwrap();
                        format!(" start=\"{}\"", fmt_start(o.factor * x + o.offset))
                    })
                    .unwrap_or_default();
                format!(
                    "{}<Real{unit}{start}/></ScalarVariable>\n",
                    head(o.name, vr)
                )
            }
            ty => {
                let start = v
                    .start
                    .as_deref()
                    .map(|s| format!(" start=\"{s}\""))
                    .unwrap_or_default();
                format!(
                    "{}<{}{start}/></ScalarVariable>\n",
                    head(&v.name, v.vr),
                    ty.name()
                )
            }
        };
        index += 1;
        if v.causality == master::fmu::Causality::Output {
            outputs.push(index);
        }
        vars += &line;
    }
    let unknowns: String = outputs
        .iter()
        .map(|i| format!("      <Unknown index=\"{i}\"/>\n"))
        .collect();
    let xml = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{id}" guid="{{foreign-{id}}}"
  generationTool="a foreign tool (yawguard tests, tests/c_fmu/wrap.c)" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="{id}" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
{unit_defs}
  </UnitDefinitions>
  <ModelVariables>
{vars}  </ModelVariables>
  <ModelStructure>
    <Outputs>
{unknowns}    </Outputs>
  </ModelStructure>
</fmiModelDescription>
"#
    );
    // The inner archive's binary and resources go into the new archive's resources/.
    let mut entries = vec![
        Entry::File("modelDescription.xml".into(), xml.into_bytes()),
        Entry::File(
            format!("binaries/linux64/{id}.so"),
            std::fs::read(wrap_library()).unwrap(),
        ),
        Entry::File("resources/wrap.txt".into(), wrap.into_bytes()),
    ];
    let mut z = zip::ZipArchive::new(std::fs::File::open(inner).unwrap()).unwrap();
    let binary = format!("binaries/linux64/{}.so", model.model_identifier);
    for i in 0..z.len() {
        let mut e = z.by_index(i).unwrap();
        if e.is_dir() {
            continue;
        }
        let name = e.name().unwrap().into_owned();
        let mut data = Vec::new();
        e.read_to_end(&mut data).unwrap();
        if name == binary {
            entries.push(Entry::File("resources/inner.so".into(), data));
        } else if name.starts_with("resources/") {
            entries.push(Entry::File(name, data));
        }
    }
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join(format!("{id}.fmu"));
    write_zip(&path, &entries);
    path
}

/// The `<Unit>`s of a CarSim-style export (user units: deg, deg/s, km/h, g, rpm, MPa).
pub const CARSIM_UNITS: &str = r#"    <Unit name="deg"><BaseUnit rad="1" factor="0.017453292519943295"/></Unit>
    <Unit name="deg/s"><BaseUnit s="-1" rad="1" factor="0.017453292519943295"/></Unit>
    <Unit name="km/h"><BaseUnit m="1" s="-1" factor="0.2777777777777778"/></Unit>
    <Unit name="g"><BaseUnit m="1" s="-2" factor="9.80665"/></Unit>
    <Unit name="rpm"><BaseUnit s="-1" rad="1" factor="0.10471975511965977"/></Unit>
    <Unit name="MPa"><BaseUnit kg="1" m="-1" s="-2" factor="1000000"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N-m"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="-"><BaseUnit/></Unit>"#;

/// The variables of our plant interface (and roll, pitch, their rates, vx0 and mu) under
/// the names of scenarios/maps/carsim.toml, in CarSim's user units: what a CarSim export
/// of our reference plant looks like. vx0 and mu, which CarSim names per dataset, are
/// `VX_INIT` [km/h] and `MU_ROAD` here (see [`CARSIM_TEST_MAP_EXTRA`]).
pub fn carsim_vars() -> Vec<Outer> {
    const DEG: f64 = 180.0 / std::f64::consts::PI;
    const RPM: f64 = 60.0 / (2.0 * std::f64::consts::PI);
    let mut v = vec![
        outer("steering_wheel_angle", "IMP_STEER_SW", Some("deg"), DEG),
        outer("vx0", "VX_INIT", Some("km/h"), 3.6),
        outer("mu", "MU_ROAD", Some("-"), 1.0),
        outer("vx", "Vx", Some("km/h"), 3.6),
        outer("vy", "Vy", Some("km/h"), 3.6),
        outer("ax", "Ax", Some("g"), 1.0 / 9.80665),
        outer("ay", "Ay", Some("g"), 1.0 / 9.80665),
        outer("yaw_rate", "AVz", Some("deg/s"), DEG),
        outer("yaw", "Yaw", Some("deg"), DEG),
        outer("x", "Xo", Some("m"), 1.0),
        outer("y", "Yo", Some("m"), 1.0),
        outer("beta", "Beta", Some("deg"), DEG),
        outer("roll", "Roll", Some("deg"), DEG),
        outer("pitch", "Pitch", Some("deg"), DEG),
        outer("roll_rate", "AVx", Some("deg/s"), DEG),
        outer("pitch_rate", "AVy", Some("deg/s"), DEG),
        outer("road_wheel_angle_fl", "Steer_L1", Some("deg"), DEG),
        outer("road_wheel_angle_fr", "Steer_R1", Some("deg"), DEG),
    ];
    let drive = ["D1_L", "D1_R", "D2_L", "D2_R"];
    for (k, (w, c)) in ["fl", "fr", "rl", "rr"]
        .into_iter()
        .zip(["L1", "R1", "L2", "R2"])
        .enumerate()
    {
        let name = |s: String| -> &'static str { Box::leak(s.into_boxed_str()) };
        let ours = |p: &str| name(format!("{p}_{w}"));
        v.push(outer(
            ours("brake_pressure"),
            name(format!("IMP_PBK_{c}")),
            Some("MPa"),
            0.1,
        ));
        v.push(outer(
            ours("drive_torque"),
            name(format!("IMP_MY_OUT_{}", drive[k])),
            Some("N-m"),
            1.0,
        ));
        v.push(outer(
            ours("wheel_speed"),
            name(format!("AVy_{c}")),
            Some("rpm"),
            RPM,
        ));
        v.push(outer(
            ours("slip_ratio"),
            name(format!("Kappa_{c}")),
            Some("-"),
            1.0,
        ));
        v.push(outer(
            ours("slip_angle"),
            name(format!("Alpha_{c}")),
            Some("deg"),
            DEG,
        ));
        v.push(outer(ours("fz"), name(format!("Fz_{c}")), Some("N"), 1.0));
        v.push(outer(
            ours("brake_pressure_actual"),
            name(format!("PbkCh_{c}")),
            Some("MPa"),
            0.1,
        ));
    }
    v
}

/// The entries a CarSim user adds to scenarios/maps/carsim.toml for the parameters their
/// dataset names (the test export's [`carsim_vars`]).
pub const CARSIM_TEST_MAP_EXTRA: &str = "vx0 = \"VX_INIT\"\nmu = \"MU_ROAD\"\n";

/// Writes `dir/carsim.toml`: the shipped CarSim map plus [`CARSIM_TEST_MAP_EXTRA`].
pub fn carsim_map(dir: &Path) -> PathBuf {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/maps/carsim.toml");
    let text = std::fs::read_to_string(shipped).unwrap();
    // [variables] is the file's last table: the entries append to it
    let path = dir.join("carsim.toml");
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(&path, format!("{text}\n{CARSIM_TEST_MAP_EXTRA}")).unwrap();
    path
}

/// `dir/carsim_reference.fmu`: the reference plant FMU `inner` as a CarSim-style export.
pub fn carsim_reference(dir: &Path, inner: &Path) -> PathBuf {
    build_foreign(dir, "carsim_reference", inner, &carsim_vars(), CARSIM_UNITS)
}
