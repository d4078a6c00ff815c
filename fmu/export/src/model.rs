//! The one trait a model implements to become an FMU, and the description derived from it.

use crate::log::Log;
use crate::table::{Table, Variable};
use modeldesc::{
    CoSimulation, DefaultExperiment, LogCategory, ModelDescription, ModelStructure, SimpleType,
    Unit, Unknown, VariableKind,
};
use serde::{de::DeserializeOwned, Serialize};
use std::path::PathBuf;

/// Static facts about a model that are not variables.
#[derive(Debug, Clone)]
pub struct ModelInfo {
    /// `modelName`.
    pub model_name: &'static str,
    /// `modelIdentifier`: also the name of the shared library in binaries/linux64/.
    pub model_identifier: &'static str,
    /// One paragraph on what the model is.
    pub description: &'static str,
    /// Version of the FMU crate (use `env!("CARGO_PKG_VERSION")`).
    pub version: &'static str,
    /// Default experiment (start, stop, step size).
    pub default_experiment: Option<DefaultExperiment>,
    /// Enumeration and other simple types the variables refer to.
    pub type_definitions: Vec<SimpleType>,
}

/// What a step ended with, apart from errors.
#[derive(Debug, Clone, PartialEq)]
pub enum StepOutcome {
    /// The step completed.
    Done,
    /// The model cannot continue (fmi2Discard); `terminate` says it reached its end.
    Discard { reason: String, terminate: bool },
}

/// Where and as what the model is being instantiated.
#[derive(Debug, Clone)]
pub struct Context {
    /// The instance name given by the environment.
    pub instance_name: String,
    /// The FMU's resources directory, decoded from fmuResourceLocation.
    pub resources: Option<PathBuf>,
}

/// A model exported as an FMI 2.0 Co-Simulation FMU by [`crate::export_fmu!`].
///
/// The model is a plain value: the layer clones it for fmi2GetFMUstate and serialises it
/// with serde for fmi2SerializeFMUstate, so every field that matters must be in it.
pub trait FmuModel:
    Clone + std::fmt::Debug + Send + Serialize + DeserializeOwned + 'static
{
    /// The static facts.
    fn info() -> ModelInfo;

    /// The variable table: every variable with its attributes and accessors, in the order
    /// of ModelVariables.
    fn variables() -> Vec<Variable<Self>>;

    /// A fresh model (start values are applied from the table afterwards).
    fn instantiate(ctx: &Context) -> Result<Self, String>;

    /// The model fmi2Reset continues with, made from `self` (the instance's model, in any
    /// state but Fatal). It must be the model [`FmuModel::instantiate`] returns for `ctx`
    /// (the layer then applies the start values, as after fmi2Instantiate) but for what the
    /// adapter keeps from `self`: caches whose every use first checks that what they were
    /// made from is unchanged (a file's bytes, the parameters an equilibrium was solved
    /// for), so that after fmi2Reset every variable has its start value and a run is bit for
    /// bit the run of a fresh instance, whatever was set or rewritten before or after the
    /// reset. On an error the instance keeps its model and state.
    ///
    /// Default: `Self::instantiate(ctx)`, keeping nothing. Override it only where something
    /// costly is kept, e.g. with `let mut m = Self::instantiate(ctx)?;` followed by moving
    /// the caches over (`m.cache = std::mem::take(&mut self.cache);`).
    fn reinstantiate(&mut self, ctx: &Context) -> Result<Self, String> {
        Self::instantiate(ctx)
    }

    /// Computes consistent initial values from parameters and inputs. Called at
    /// fmi2ExitInitializationMode and before reads during initialisation mode; must be
    /// idempotent.
    fn initialize(&mut self, log: &Log, start_time: f64) -> Result<(), String>;

    /// Advances from `t` to `t + h` with the inputs set before the call.
    fn do_step(&mut self, log: &Log, t: f64, h: f64) -> Result<StepOutcome, String>;

    /// Files packaging writes into the FMU's resources/ that are generated rather than kept
    /// in the crate's resources/ folder: (path relative to resources/, contents). For data
    /// whose one source of truth is code or a file elsewhere in the repository (e.g. a
    /// parameter set). Default: none.
    fn generated_resources() -> Vec<(String, String)> {
        Vec::new()
    }
}

/// Log categories every yawguard FMU declares.
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    (
        "logEvents",
        "Events and informational messages of the model",
    ),
    ("logStatusWarning", "Messages with status fmi2Warning"),
    ("logStatusDiscard", "Messages with status fmi2Discard"),
    ("logStatusError", "Messages with status fmi2Error"),
    ("logStatusFatal", "Messages with status fmi2Fatal"),
    ("logAll", "All messages"),
];

/// Builds the modelDescription of a model from its info and variable table, with the GUID
/// derived from the content (what fmi2Instantiate compares). Fails only when a unit is not
/// in the registry; the FMI rules are checked by [`validate`], not here.
pub fn build_description<M>(
    info: &ModelInfo,
    table: &Table<M>,
) -> Result<ModelDescription, String> {
    let vars: Vec<_> = table.vars().iter().map(|v| v.desc.clone()).collect();
    let mut units: Vec<Unit> = Vec::new();
    for v in &vars {
        if let VariableKind::Real(a) = &v.kind {
            if let Some(u) = &a.unit {
                if !units.iter().any(|x| &x.name == u) {
                    let def = modeldesc::units::lookup(u).ok_or_else(|| {
                        format!(
                            "variable '{}': unit '{}' is not in modeldesc::units (known: {})",
                            v.name,
                            u,
                            modeldesc::units::known_names().join(", ")
                        )
                    })?;
                    units.push(def);
                }
            }
        }
    }
    let mut outputs = Vec::new();
    let mut initial_unknowns = Vec::new();
    for (i, v) in vars.iter().enumerate() {
        let index = (i + 1) as u32;
        if v.causality == modeldesc::Causality::Output {
            outputs.push(Unknown::new(index));
        }
        let calculated = matches!(
            v.effective_initial(),
            Some(modeldesc::Initial::Approx | modeldesc::Initial::Calculated)
        );
        if (v.causality == modeldesc::Causality::Output && calculated)
            || v.causality == modeldesc::Causality::CalculatedParameter
        {
            initial_unknowns.push(Unknown::new(index));
        }
    }
    let mut md = ModelDescription {
        fmi_version: "2.0".into(),
        model_name: info.model_name.into(),
        guid: String::new(),
        description: Some(info.description.into()),
        author: Some("yawguard developers".into()),
        version: Some(info.version.into()),
        copyright: None,
        license: Some("MIT OR Apache-2.0".into()),
        generation_tool: Some(format!("yawguard fmu-export {}", env!("CARGO_PKG_VERSION"))),
        number_of_event_indicators: Some(0),
        co_simulation: CoSimulation {
            model_identifier: info.model_identifier.into(),
            needs_execution_tool: false,
            can_handle_variable_communication_step_size: true,
            can_interpolate_inputs: false,
            max_output_derivative_order: 0,
            can_run_asynchronuously: false,
            can_be_instantiated_only_once_per_process: false,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
            provides_directional_derivative: false,
        },
        unit_definitions: units,
        type_definitions: info.type_definitions.clone(),
        log_categories: LOG_CATEGORIES
            .iter()
            .map(|(n, d)| LogCategory {
                name: (*n).into(),
                description: Some((*d).into()),
            })
            .collect(),
        default_experiment: info.default_experiment.clone(),
        model_variables: vars,
        model_structure: ModelStructure {
            outputs,
            initial_unknowns,
        },
    };
    md.guid = modeldesc::derive_guid(&md);
    Ok(md)
}

/// The full check of a model, run when packaging (through `yawguard_model_description_xml`)
/// and by the test that `export_fmu!` adds to every FMU crate, never at instantiation: the
/// table's own rules ([`Table::validate`]: one variable per type and value reference, setters
/// where needed) and every FMI 2.0 rule of `modeldesc::check`. Returns the description.
pub fn validate<M: FmuModel>() -> Result<ModelDescription, String> {
    let info = M::info();
    let table = Table::new(M::variables());
    table
        .validate()
        .map_err(|e| format!("variable table of '{}': {e}", info.model_identifier))?;
    let md = build_description(&info, &table)?;
    modeldesc::check(&md).map_err(|problems| {
        let lines: Vec<String> = problems.iter().map(|p| p.to_string()).collect();
        format!(
            "modelDescription of '{}' is invalid:\n{}",
            info.model_identifier,
            lines.join("\n")
        )
    })?;
    Ok(md)
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// documentation/index.html: the model's description and a table of its variables with
/// causality, unit, start, range and meaning, generated from the same description.
pub fn documentation_html(md: &ModelDescription) -> String {
    let mut rows = String::new();
    for v in &md.model_variables {
        let (ty, unit, start, range) = match &v.kind {
            VariableKind::Real(a) => (
                "Real",
                a.unit.clone().unwrap_or_default(),
                a.start.map(|x| x.to_string()).unwrap_or_default(),
                match (a.min, a.max) {
                    (None, None) => String::new(),
                    (lo, hi) => format!(
                        "[{}, {}]",
                        lo.map(|x| x.to_string()).unwrap_or("-inf".into()),
                        hi.map(|x| x.to_string()).unwrap_or("inf".into())
                    ),
                },
            ),
            VariableKind::Integer(a) => (
                "Integer",
                String::new(),
                a.start.map(|x| x.to_string()).unwrap_or_default(),
                String::new(),
            ),
            VariableKind::Enumeration(a) => (
                "Enumeration",
                a.declared_type.clone(),
                a.start.map(|x| x.to_string()).unwrap_or_default(),
                String::new(),
            ),
            VariableKind::Boolean { start } => (
                "Boolean",
                String::new(),
                start.map(|x| x.to_string()).unwrap_or_default(),
                String::new(),
            ),
            VariableKind::String { start } => (
                "String",
                String::new(),
                start.clone().unwrap_or_default(),
                String::new(),
            ),
        };
        rows.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            esc(&v.name),
            v.value_reference,
            ty,
            v.causality.as_str(),
            v.variability.as_str(),
            esc(&unit),
            esc(&start),
            esc(&range),
            esc(v.description.as_deref().unwrap_or("")),
        ));
    }
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head><meta charset=\"utf-8\"><title>{name}</title>\n\
<style>body{{font-family:sans-serif;max-width:70em;margin:2em auto}}table{{border-collapse:collapse}}\
td,th{{border:1px solid #ccc;padding:0.2em 0.5em;text-align:left}}</style></head>\n<body>\n\
<h1>{name}</h1>\n<p>{desc}</p>\n<p>Model identifier <code>{id}</code>, version {version}, \
FMI 2.0 Co-Simulation, GUID <code>{guid}</code>.</p>\n<table>\n<tr><th>name</th><th>value reference</th>\
<th>type</th><th>causality</th><th>variability</th><th>unit</th><th>start</th><th>range</th><th>meaning</th></tr>\n\
{rows}</table>\n</body>\n</html>\n",
        name = esc(&md.model_name),
        desc = esc(md.description.as_deref().unwrap_or("")),
        id = esc(&md.co_simulation.model_identifier),
        version = esc(md.version.as_deref().unwrap_or("")),
        guid = esc(&md.guid),
        rows = rows
    )
}
