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
