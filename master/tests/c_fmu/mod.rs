//! The C test FMU (tests/c_fmu/model.c): compiled with `cc` once per process, zipped with a
//! modelDescription.xml written here. Shared by the integration tests (tests/common) and the
//! master benchmark (bench/bench_master.rs), which include this file by path.
#![allow(dead_code)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The GUID the C FMU checks.
pub const GUID: &str = "{yawguard-test-c-fmu}";

/// A directory that lives for the whole test process.
pub fn scratch() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        tempfile::Builder::new()
            .prefix("yawguard-test-")
            .tempdir()
            .unwrap()
    })
    .path()
}

/// Compiles `tests/c_fmu/<source>` into `<scratch>/<output>` as a shared library, linked
/// with `libs`; panics with the file's name when the compiler fails.
pub fn compile_shared(source: &str, output: &str, libs: &[&str]) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/c_fmu")
        .join(source);
    let out = scratch().join(output);
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let status = Command::new(cc)
        .args([
            "-shared", "-fPIC", "-O2", "-Wall", "-Wextra", "-std=c99", "-o",
        ])
        .arg(&out)
        .arg(&src)
        .args(libs)
        .status()
        .expect("run the C compiler");
    assert!(status.success(), "compiling {} failed", src.display());
    out
}

/// Compiles tests/c_fmu/model.c once per test process and returns the .so.
pub fn shared_library() -> &'static Path {
    static SO: OnceLock<PathBuf> = OnceLock::new();
    SO.get_or_init(|| compile_shared("model.c", "c_fmu.so", &["-lm"]))
}

/// The modelDescription.xml of the C FMU.
pub fn model_description(model_identifier: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{mi}" guid="{GUID}"
  description="test FMU compiled from C in the master's tests" generationTool="yawguard tests"
  version="1.2.3" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{mi}" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError"/>
    <Category name="logStatusDiscard"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>
  <VendorAnnotations>
    <Tool name="some other tool"><anything at="all"/></Tool>
  </VendorAnnotations>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="x" valueReference="2" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="k" valueReference="3" causality="parameter" variability="fixed" initial="exact"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="b" valueReference="4" causality="parameter" variability="fixed" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="x0" valueReference="5" causality="parameter" variability="fixed" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="discard_at" valueReference="6" causality="parameter" variability="fixed" initial="exact"><Real start="-1" unit="s"/></ScalarVariable>
    <ScalarVariable name="error_at" valueReference="7" causality="parameter" variability="fixed" initial="exact"><Real start="-1" unit="s"/></ScalarVariable>
    <ScalarVariable name="nan_at" valueReference="8" causality="parameter" variability="fixed" initial="exact"><Real start="-1" unit="s"/></ScalarVariable>
    <ScalarVariable name="time_out" valueReference="9" causality="output" variability="continuous" initial="calculated"><Real unit="s"/></ScalarVariable>
    <ScalarVariable name="steps" valueReference="0" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="n_in" valueReference="1" causality="input" variability="discrete"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="n_out" valueReference="2" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="flag" valueReference="0" causality="input" variability="discrete"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="flag_out" valueReference="1" causality="output" variability="discrete" initial="calculated"><Boolean/></ScalarVariable>
    <ScalarVariable name="fatal_at" valueReference="10" causality="parameter" variability="fixed" initial="exact"><Real start="-1" unit="s"/></ScalarVariable>
    <ScalarVariable name="busy_us" valueReference="11" causality="parameter" variability="fixed" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="discard_after" valueReference="12" causality="parameter" variability="fixed" initial="exact"><Real start="-1" unit="s"/></ScalarVariable>
    <ScalarVariable name="init_fail" valueReference="13" causality="parameter" variability="fixed" initial="exact"><Real start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2"/>
      <Unknown index="3"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="13"/>
      <Unknown index="15"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2"/>
      <Unknown index="3"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="13"/>
      <Unknown index="15"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"#,
        mi = model_identifier
    )
}

/// One archive entry.
pub enum Entry {
    /// A file with contents.
    File(String, Vec<u8>),
    /// A symbolic link to a target.
    Symlink(String, String),
}

/// Writes a zip archive with the given entries.
pub fn write_zip(path: &Path, entries: &[Entry]) {
    let f = std::fs::File::create(path).unwrap();
    let mut z = zip::ZipWriter::new(f);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    for e in entries {
        match e {
            Entry::File(name, data) => {
                z.start_file(name.as_str(), opts).unwrap();
                z.write_all(data).unwrap();
            }
            Entry::Symlink(name, target) => {
                z.add_symlink(name.as_str(), target.as_str(), opts).unwrap();
            }
        }
    }
    z.finish().unwrap();
}

/// The entries of a correct FMU with this model identifier.
pub fn good_entries(model_identifier: &str) -> Vec<Entry> {
    vec![
        Entry::File(
            "modelDescription.xml".into(),
            model_description(model_identifier).into_bytes(),
        ),
        Entry::File(
            format!("binaries/linux64/{model_identifier}.so"),
            std::fs::read(shared_library()).unwrap(),
        ),
        Entry::File(
            "documentation/index.html".into(),
            b"<html><body>test FMU</body></html>".to_vec(),
        ),
    ]
}

/// Builds a correct test FMU at `dir/<name>.fmu` (model identifier `name`).
pub fn build_fmu(dir: &Path, name: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join(format!("{name}.fmu"));
    write_zip(&path, &good_entries(name));
    path
}
