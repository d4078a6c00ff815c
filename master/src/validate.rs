//! `yawguard validate`: the FMI 2.0 rules for one FMU. The modelDescription
//! rules are those of the `fmi-rs` validator (FMPy's rules ported to Rust);
//! this module adds the archive, the binary and its exported functions.

use std::path::Path;

use crate::fmi2::Binary;
use crate::fmu::Fmu;

/// Every function an FMI 2.0 Co-Simulation binary must export.
pub const CS_FUNCTIONS: &[&str] = &[
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

fn is_c_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// What `validate` found: the problems, and what the FMU logged while it was
/// instantiated, initialised and freed.
#[derive(Debug, Default)]
pub struct Report {
    /// The problems (empty when valid).
    pub problems: Vec<String>,
    /// The FMU's log messages during the load check.
    pub messages: Vec<String>,
}

/// Validates an FMU and loads it once; returns the list of problems (empty when valid).
pub fn validate(path: &Path) -> Vec<String> {
    validate_with(path, true).problems
}

/// Validates an FMU: the archive (every entry checked, nothing inflated but the
/// modelDescription), the modelDescription rules, the binary's exports and version
/// strings; with `load`, also fmi2Instantiate, fmi2SetupExperiment, initialisation mode,
/// fmi2Terminate and fmi2FreeInstance once (a GUID its binary does not know fails here),
/// passing the FMU's log messages on.
pub fn validate_with(path: &Path, load: bool) -> Report {
    let mut report = Report::default();
    let model = match crate::fmu::read_model(path) {
        Ok(m) => m,
        Err(e) => {
            report.problems.push(without_path(path, &e.to_string()));
            return report;
        }
    };
    let problems = &mut report.problems;
    problems.extend(model.raw.validate().into_iter().map(|p| p.message));
    if !is_c_identifier(&model.model_identifier) {
        problems.push(format!(
            "modelIdentifier '{}' is not a valid C identifier",
            model.model_identifier
        ));
    }
    if model.guid.trim().is_empty() {
        problems.push("the guid attribute is empty".into());
    }
    // The binary needs the files on disk: extract (after the archive checks above).
    let fmu = match Fmu::open(path) {
        Ok(f) => f,
        Err(e) => {
            problems.push(without_path(path, &e.to_string()));
            return report;
        }
    };
    // The binary: every CS function exported, version and platform strings.
    let mut loadable = false;
    match Binary::open(&fmu.binary) {
        Err(e) => problems.push(e.to_string()),
        Ok(b) => {
            loadable = true;
            // SAFETY: the library is loaded already; only the symbols' presence is checked.
            match unsafe { libloading::Library::new(&fmu.binary) } {
                Err(e) => problems.push(format!("cannot load {}: {e}", fmu.binary.display())),
                Ok(lib) => {
                    for f in CS_FUNCTIONS {
                        let name = format!("{f}\0");
                        // SAFETY: only the symbol's presence is checked.
                        if unsafe { lib.get::<*const u8>(name.as_bytes()) }.is_err() {
                            problems.push(format!("the binary does not export {f}"));
                            loadable = false;
                        }
                    }
                }
            }
            if b.version() != "2.0" {
                problems.push(format!(
                    "fmi2GetVersion returns '{}', expected '2.0'",
                    b.version()
                ));
            }
            if b.types_platform() != "default" {
                problems.push(format!(
                    "fmi2GetTypesPlatform returns '{}', expected 'default'",
                    b.types_platform()
                ));
            }
        }
    }
    if load && loadable {
        load_once(&fmu, &model, &mut report);
    }
    report
}

/// `message` without the FMU path it starts with (the caller prints the path once).
fn without_path(path: &Path, message: &str) -> String {
    let p = format!("{}: ", path.display());
    message.strip_prefix(&p).unwrap_or(message).to_string()
}

/// One FMI call of the load check.
type Call<'a> = dyn Fn(&mut crate::fmi2::Instance) -> i32 + 'a;

/// Instantiates, initialises, terminates and frees `fmu` once (the calls a master makes
/// for a run of zero steps), recording every refusal and the FMU's messages.
fn load_once(fmu: &Fmu, model: &crate::fmu::Model, report: &mut Report) {
    let mut inst = match fmu.instantiate("validate", true) {
        Ok(i) => i,
        Err(crate::fmu::ImportError::Load { source, .. }) => {
            report.problems.push(format!("loading it once: {source}"));
            return;
        }
        Err(e) => {
            report.problems.push(format!("loading it once: {e}"));
            return;
        }
    };
    let (start, stop, _) = model.default_experiment();
    let start = start.unwrap_or(0.0);
    let calls: [(&str, &Call<'_>); 4] = [
        ("fmi2SetupExperiment", &|i| i.setup_experiment(start, stop)),
        ("fmi2EnterInitializationMode", &|i| {
            i.enter_initialization_mode()
        }),
        ("fmi2ExitInitializationMode", &|i| {
            i.exit_initialization_mode()
        }),
        ("fmi2Terminate", &|i| i.terminate()),
    ];
    for (name, call) in calls {
        let status = call(&mut inst);
        if !(crate::fmi2::OK..=crate::fmi2::WARNING).contains(&status) {
            report.problems.push(format!(
                "loading it once: {name} returned {}",
                crate::fmi2::status_name(status)
            ));
            if status == crate::fmi2::FATAL {
                inst.mark_fatal();
            }
            break;
        }
    }
    report.messages = inst.recent_messages();
    // fmi2FreeInstance when `inst` drops
}
