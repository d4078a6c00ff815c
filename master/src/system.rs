//! The system file (TOML): which FMUs, how they are connected, what drives
//! them, how long, what is recorded and measured. [`load`] reads the file,
//! imports (extracts and reads) every FMU and checks everything before any FMU
//! binary is loaded; the result is a [`System`] ready for [`crate::sim`].
//!
//! ```toml
//! name = "target_from_csv"
//! start = 0.0
//! stop = 10.0
//! step = 0.001                  # base step h (s)
//! scheme = "gauss-seidel"       # or "jacobi" (instances stepped in parallel)
//! order = ["driver", "plant"]   # Gauss-Seidel order (default: as listed)
//! record = ["plant.*", "driver.yaw_rate_target"]   # default: every output
//! record_every = 1              # in base steps
//!
//! [[instance]]
//! name = "plant"
//! fmu = "../dist/plant7.fmu"    # relative to this file
//! every = 1                     # step multiple: doStep every `every` base steps
//! parameters = { mass = 1500.0 }
//! start = { vx = 22.2 }
//!
//! [[connection]]
//! from = "driver.steering_wheel_angle"
//! to = "plant.steering_wheel_angle"
//! gain = 1.0                    # to = gain * from + offset
//! offset = 0.0
//!
//! [[input]]
//! file = "steer.csv"            # time first, header row
//! interpolation = "linear"      # or "hold"
//! columns = { steering_wheel_angle = "driver.steering_wheel_angle", vx = ["a.vx", "b.vx"] }
//!
//! [[metric]]
//! name = "yaw_rate_rmse_degps"
//! kind = "rmse"                 # rmse, max_abs_error, mean, mean_abs, min, max, max_abs,
//!                               # final, fmvss126, cone_hits (see metrics::MetricKind)
//! signal = "plant.yaw_rate"     # or signals = ["a.x", "a.y", ...]
//! reference = "driver.yaw_rate_target"
//! scale = 57.29577951308232
//! ```

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use thiserror::Error;
use toml::Spanned;

use crate::fmu::{
    causality_name, Causality, ExtractOptions, Fmu, ImportError, VarType, Variability, Variable,
};
use crate::input::{Interpolation, Source, Table};
use crate::metrics::{MetricKind, MetricSpec};
use crate::util::{glob_match, suggestion};

/// The stepping scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scheme {
    /// Instances stepped one after the other in `order`; each sees the outputs
    /// its predecessors produced in the same step.
    GaussSeidel,
    /// All instances read the outputs of the previous communication point and
    /// are stepped in parallel.
    Jacobi,
}

/// The file as written (serde model).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemFile {
    /// A name for reports.
    pub name: Option<String>,
    /// Start time in s (default 0).
    #[serde(default)]
    pub start: f64,
    /// Stop time in s.
    pub stop: f64,
    /// Base step in s (default 0.001).
    pub step: Option<f64>,
    /// Stepping scheme (default Gauss-Seidel).
    pub scheme: Option<Scheme>,
    /// Gauss-Seidel order of instance names.
    pub order: Option<Vec<Spanned<String>>>,
    /// Patterns of `instance.variable` names to record.
    pub record: Option<Vec<String>>,
    /// Record every n base steps (default 1).
    pub record_every: Option<u64>,
    /// Write result.csv (default true).
    pub csv: Option<bool>,
    /// Write result.mcap (default true).
    pub mcap: Option<bool>,
    /// The FMU instances.
    #[serde(rename = "instance", default)]
    pub instances: Vec<InstanceSpec>,
    /// The connections.
    #[serde(rename = "connection", default)]
    pub connections: Vec<ConnectionSpec>,
    /// External CSV inputs.
    #[serde(rename = "input", default)]
    pub inputs: Vec<InputSpec>,
    /// Metrics.
    #[serde(rename = "metric", default)]
    pub metrics: Vec<MetricSpec>,
}

/// One `[[instance]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InstanceSpec {
    /// Instance name (no dots).
    pub name: Spanned<String>,
    /// Path of the .fmu, relative to the system file.
    pub fmu: Spanned<String>,
    /// Step multiple (default 1).
    pub every: Option<u64>,
    /// Parameter values by variable name.
    #[serde(default)]
    pub parameters: toml::Table,
    /// Start values by variable name.
    #[serde(default)]
    pub start: toml::Table,
    /// Enable the FMU's debug logging.
    #[serde(default)]
    pub logging: bool,
}

/// One `[[connection]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConnectionSpec {
    /// `instance.output`.
    pub from: Spanned<String>,
    /// `instance.input`.
    pub to: Spanned<String>,
    /// Gain (default 1).
    pub gain: Option<f64>,
    /// Offset (default 0).
    pub offset: Option<f64>,
}

/// One `[[input]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputSpec {
    /// CSV file relative to the system file.
    pub file: Spanned<String>,
    /// Interpolation (default linear; Integer/Boolean targets always hold).
    pub interpolation: Option<Interpolation>,
    /// Column name -> `instance.input`, or a list of them.
    pub columns: HashMap<String, Targets>,
}

/// One (`"inst.var"`) or several (`["a.x", "b.x"]`) targets of a CSV column.
pub type Targets = Spanned<toml::Value>;

/// The targets written in a `columns` entry, each with the span of the entry.
fn target_list(t: &Targets) -> Result<Vec<Spanned<String>>, String> {
    let span = t.span();
    match t.get_ref() {
        toml::Value::String(s) => Ok(vec![Spanned::new(span, s.clone())]),
        toml::Value::Array(a) => a
            .iter()
            .map(|v| match v {
                toml::Value::String(s) => Ok(Spanned::new(span.clone(), s.clone())),
                _ => Err("targets must be strings \"instance.input\"".to_string()),
            })
            .collect(),
        _ => Err("expected \"instance.input\" or a list of them".to_string()),
    }
}

/// A value to set before initialisation.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// Real.
    Real(f64),
    /// Integer or Enumeration.
    Int(i32),
    /// Boolean.
    Bool(bool),
    /// String.
    Str(String),
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Real(v) => write!(f, "{v}"),
            Value::Int(v) => write!(f, "{v}"),
            Value::Bool(v) => write!(f, "{v}"),
            Value::Str(v) => write!(f, "{v:?}"),
        }
    }
}

/// A `--set inst.var=value` override (value as text, parsed by the variable's type).
#[derive(Debug, Clone)]
pub struct Override {
    /// `instance.variable` (or just `variable` for `simulate`).
    pub target: String,
    /// The value text.
    pub value: String,
}

impl std::str::FromStr for Override {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (t, v) = s
            .split_once('=')
            .ok_or_else(|| format!("expected NAME=VALUE, got '{s}'"))?;
        Ok(Override {
            target: t.trim().to_string(),
            value: v.trim().to_string(),
        })
    }
}

/// A `--fmu inst=path` replacement: instance `inst` loads the FMU at `path` (relative to the
/// working directory) instead of the one its system file names, e.g. the reference plant or
/// a CarSim or Simulink export where plant7 sits. Connections, parameters and metrics stay
/// as written, so the replacement must have the variables they name.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FmuOverride {
    /// The instance name.
    pub instance: String,
    /// The FMU to load for it.
    pub path: PathBuf,
}

impl std::str::FromStr for FmuOverride {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.split_once('=') {
            Some((i, p)) if !i.trim().is_empty() && !p.trim().is_empty() => Ok(FmuOverride {
                instance: i.trim().to_string(),
                path: PathBuf::from(p.trim()),
            }),
            _ => Err(format!("expected INSTANCE=PATH, got '{s}'")),
        }
    }
}

/// One problem found in a system file.
#[derive(Debug, Clone)]
pub struct Problem {
    /// The key path, e.g. `connection[2].to`.
    pub key: String,
    /// 1-based line, where known.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

/// Everything wrong with a system file.
#[derive(Debug, Error)]
pub struct CheckError {
    /// The file.
    pub file: PathBuf,
    /// The problems.
    pub problems: Vec<Problem>,
}

impl fmt::Display for CheckError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, p) in self.problems.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            match p.line {
                Some(l) => write!(f, "{}:{}: {}: {}", self.file.display(), l, p.key, p.message)?,
                None => write!(f, "{}: {}: {}", self.file.display(), p.key, p.message)?,
            }
        }
        Ok(())
    }
}

/// A loading failure: the file cannot be read, parsed or passes no check.
#[derive(Debug, Error)]
pub enum LoadError {
    /// I/O.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// The file.
        file: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// TOML syntax or schema.
    #[error("{file}: {message}")]
    Toml {
        /// The file.
        file: PathBuf,
        /// The parser's message (with line and column).
        message: String,
    },
    /// The checks failed.
    #[error("{0}")]
    Check(#[from] CheckError),
    /// An FMU could not be imported.
    #[error("{file}: {key}: {source}")]
    Import {
        /// The system file.
        file: PathBuf,
        /// The key naming the FMU.
        key: String,
        /// The import error.
        source: Box<ImportError>,
    },
}

/// A variable of an instance: (instance index, variable index in its model).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct VarRef {
    /// Instance index.
    pub inst: usize,
    /// Variable index in the instance's model.
    pub var: usize,
}

/// A resolved instance.
pub struct InstanceDef {
    /// Name.
    pub name: String,
    /// The imported FMU.
    pub fmu: Fmu,
    /// Step multiple.
    pub every: u64,
    /// Values to set before initialisation (variable index, value).
    pub settings: Vec<(usize, Value)>,
    /// Debug logging.
    pub logging: bool,
}

/// A resolved connection.
#[derive(Debug, Clone)]
pub struct Connection {
    /// Source (an output).
    pub from: VarRef,
    /// Destination (an input).
    pub to: VarRef,
    /// to = gain * from + offset.
    pub gain: f64,
    /// Offset.
    pub offset: f64,
}

/// A resolved external input.
pub struct ExternalInput {
    /// The data.
    pub source: Source,
    /// (column index, destination input).
    pub targets: Vec<(usize, VarRef)>,
}

/// A metric with resolved signals.
#[derive(Debug, Clone)]
pub struct Metric {
    /// Name in summary.json.
    pub name: String,
    /// Kind.
    pub kind: MetricKind,
    /// The signal (the first of `signals`).
    pub signal: VarRef,
    /// Every channel, `signal` first.
    pub signals: Vec<VarRef>,
    /// The reference, for error metrics.
    pub reference: Option<VarRef>,
    /// The parsed options.
    pub options: crate::metrics::MetricOptions,
    /// Scale applied to signal and reference.
    pub scale: f64,
    /// Window start (s).
    pub from: f64,
    /// Window end (s).
    pub to: f64,
}

/// A checked system, ready to run.
pub struct System {
    /// Name for reports.
    pub name: String,
    /// The system file (None when built for `simulate`).
    pub file: Option<PathBuf>,
    /// Start time.
    pub start: f64,
    /// Nominal stop time.
    pub stop: f64,
    /// Base step.
    pub step: f64,
    /// Number of base steps: the run ends at tick `n_stop`.
    pub n_stop: u64,
    /// Scheme.
    pub scheme: Scheme,
    /// Instances.
    pub instances: Vec<InstanceDef>,
    /// Stepping order (indices into `instances`).
    pub order: Vec<usize>,
    /// Connections.
    pub connections: Vec<Connection>,
    /// External inputs.
    pub inputs: Vec<ExternalInput>,
    /// Recorded variables.
    pub record: Vec<VarRef>,
    /// Column names of the recorded variables.
    pub record_names: Vec<String>,
    /// Record every n base steps.
    pub record_every: u64,
    /// Write CSV.
    pub csv: bool,
    /// Write MCAP.
    pub mcap: bool,
    /// Metrics.
    pub metrics: Vec<Metric>,
    /// Warnings found while checking.
    pub warnings: Vec<String>,
}

impl System {
    /// The variable behind a reference.
    pub fn var(&self, r: VarRef) -> &Variable {
        &self.instances[r.inst].fmu.model.variables[r.var]
    }

    /// `instance.variable` for a reference.
    pub fn full_name(&self, r: VarRef) -> String {
        format!("{}.{}", self.instances[r.inst].name, self.var(r).name)
    }
}

/// Computes the number of base steps between start and stop; `None` when
/// (stop - start) is not a whole number of steps (relative tolerance 1e-9).
pub fn whole_steps(start: f64, stop: f64, step: f64) -> Option<u64> {
    let n = (stop - start) / step;
    let r = n.round();
    if r < 0.0 || !r.is_finite() || (n - r).abs() > 1e-9 * r.max(1.0) {
        None
    } else {
        Some(r as u64)
    }
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())]
        .bytes()
        .filter(|&b| b == b'\n')
        .count()
        + 1
}

/// Parses a TOML value for a variable, checking the type.
pub fn toml_value(v: &Variable, value: &toml::Value) -> Result<Value, String> {
    let bad = || {
        format!(
            "'{}' is {} but {} was given",
            v.name,
            v.ty.name(),
            match value {
                toml::Value::String(_) => "a string",
                toml::Value::Integer(_) => "an integer",
                toml::Value::Float(_) => "a float",
                toml::Value::Boolean(_) => "a boolean",
                _ => "a table or array",
            }
        )
    };
    Ok(match (v.ty, value) {
        (VarType::Real, toml::Value::Float(f)) => Value::Real(*f),
        (VarType::Real, toml::Value::Integer(i)) => Value::Real(*i as f64),
        (VarType::Integer | VarType::Enumeration, toml::Value::Integer(i)) => Value::Int(
            i32::try_from(*i).map_err(|_| format!("{i} is out of the range of fmi2Integer"))?,
        ),
        (VarType::Boolean, toml::Value::Boolean(b)) => Value::Bool(*b),
        (VarType::String, toml::Value::String(s)) => Value::Str(s.clone()),
        _ => return Err(bad()),
    })
}

/// Parses a text value (from `--set`) for a variable.
pub fn text_value(v: &Variable, text: &str) -> Result<Value, String> {
    let bad = || {
        format!(
            "'{}' is {}; cannot use the value '{text}'",
            v.name,
            v.ty.name()
        )
    };
    Ok(match v.ty {
        VarType::Real => Value::Real(text.parse().map_err(|_| bad())?),
        VarType::Integer | VarType::Enumeration => Value::Int(text.parse().map_err(|_| bad())?),
        VarType::Boolean => match text.to_ascii_lowercase().as_str() {
            "true" | "1" => Value::Bool(true),
            "false" | "0" => Value::Bool(false),
            _ => return Err(bad()),
        },
        VarType::String => Value::Str(text.to_string()),
    })
}

/// Checks that a value may be set on `v` before initialisation; `what` is
/// "parameter" or "start value".
pub fn check_settable(v: &Variable, value: &Value, what: &str) -> Result<(), String> {
    if v.variability == Variability::Constant {
        return Err(format!("'{}' is a constant and cannot be set", v.name));
    }
    if what == "parameter" && v.causality != Causality::Parameter {
        return Err(format!(
            "'{}' is not a parameter (its causality is {}); use `start` for start values",
            v.name,
            causality_name(v.causality)
        ));
    }
    if !v.settable_before_init() {
        return Err(format!(
            "'{}' ({}) cannot be set: it has no exact or approximate start value",
            v.name,
            causality_name(v.causality)
        ));
    }
    if let Value::Real(f) = value {
        if !f.is_finite() {
            return Err(format!("'{}': the value {f} is not finite", v.name));
        }
    }
    Ok(())
}

fn resolve_ref(
    ctx: &mut Ctx,
    key: &str,
    s: &Spanned<String>,
    names: &[String],
    instances: &[InstanceDef],
) -> Option<VarRef> {
    let text = s.get_ref();
    let Some((inst, var)) = text.split_once('.') else {
        ctx.push(
            key,
            Some(s.span()),
            format!("'{text}' must be written instance.variable"),
        );
        return None;
    };
    let Some(ii) = names.iter().position(|n| n == inst) else {
        ctx.push(
            key,
            Some(s.span()),
            format!(
                "unknown instance '{inst}'{}",
                suggestion(inst, names.iter().map(String::as_str))
            ),
        );
        return None;
    };
    let model = &instances[ii].fmu.model;
    match model.variables.iter().position(|v| v.name == var) {
        Some(vi) => Some(VarRef { inst: ii, var: vi }),
        None => {
            ctx.push(
                key,
                Some(s.span()),
                format!(
                    "instance '{inst}' has no variable '{var}'{}",
                    suggestion(var, model.names())
                ),
            );
            None
        }
    }
}

struct Ctx<'a> {
    text: &'a str,
    problems: Vec<Problem>,
}

impl Ctx<'_> {
    fn push(
        &mut self,
        key: impl Into<String>,
        span: Option<std::ops::Range<usize>>,
        message: impl Into<String>,
    ) {
        let line = span.map(|s| line_of(self.text, s.start));
        self.problems.push(Problem {
            key: key.into(),
            line,
            message: message.into(),
        });
    }
}

/// Options for [`load`].
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// `--set` overrides.
    pub overrides: Vec<Override>,
    /// `--stop` override.
    pub stop: Option<f64>,
    /// `--fmu` replacements (the last one for an instance wins).
    pub fmus: Vec<FmuOverride>,
    /// Extraction options.
    pub extract: ExtractOptions,
}

/// Reads, imports and checks a system file. FMUs are extracted into fresh
/// directories inside `work_dir` (the run directory).
pub fn load(file: &Path, work_dir: &Path, opts: &LoadOptions) -> Result<System, LoadError> {
    let text = std::fs::read_to_string(file).map_err(|source| LoadError::Read {
        file: file.to_path_buf(),
        source,
    })?;
    let spec: SystemFile = toml::from_str(&text).map_err(|e| LoadError::Toml {
        file: file.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })?;
    let base = file.parent().unwrap_or(Path::new(".")).to_path_buf();
    let mut ctx = Ctx {
        text: &text,
        problems: Vec::new(),
    };
    let mut warnings = Vec::new();

    // Time grid.
    let start = spec.start;
    let stop = opts.stop.unwrap_or(spec.stop);
    let step = spec.step.unwrap_or(1e-3);
    let mut n_stop = 0;
    if !(step > 0.0 && step.is_finite()) {
        ctx.push(
            "step",
            None,
            format!("the step must be positive, got {step}"),
        );
    } else if stop.partial_cmp(&start) != Some(std::cmp::Ordering::Greater) {
        ctx.push(
            "stop",
            None,
            format!("stop ({stop}) must be after start ({start})"),
        );
    } else {
        match whole_steps(start, stop, step) {
            Some(n) => n_stop = n,
            None => ctx.push(
                "stop",
                None,
                format!(
                    "stop - start = {} is not a whole number of steps of {step}",
                    stop - start
                ),
            ),
        }
    }
    if spec.instances.is_empty() {
        ctx.push("instance", None, "the system has no [[instance]]");
    }

    // `--fmu` replacements must name instances of the file (checked before any import).
    for o in &opts.fmus {
        let spec_names = spec.instances.iter().map(|is| is.name.get_ref().as_str());
        if !spec_names.clone().any(|n| n == o.instance) {
            return Err(LoadError::Check(CheckError {
                file: file.to_path_buf(),
                problems: vec![Problem {
                    key: format!("--fmu {}", o.instance),
                    line: None,
                    message: format!(
                        "the system has no instance '{}'{}",
                        o.instance,
                        suggestion(&o.instance, spec_names)
                    ),
                }],
            }));
        }
    }

    // Instances: names first, then import every FMU (extraction + XML only).
    let mut names: Vec<String> = Vec::new();
    let mut instances: Vec<InstanceDef> = Vec::new();
    for (i, is) in spec.instances.iter().enumerate() {
        let key = format!("instance[{i}].name");
        let name = is.name.get_ref().clone();
        if name.is_empty() || name.contains('.') || name.contains('/') {
            ctx.push(
                &key,
                Some(is.name.span()),
                format!("'{name}' is not a valid instance name (no dots, slashes or empty names)"),
            );
        }
        if names.contains(&name) {
            ctx.push(
                &key,
                Some(is.name.span()),
                format!("duplicate instance name '{name}'"),
            );
        }
        names.push(name.clone());
        let every = is.every.unwrap_or(1);
        if every == 0 {
            ctx.push(
                format!("instance[{i}].every"),
                None,
                "the step multiple must be at least 1",
            );
        }
        let (path, key) = match opts.fmus.iter().rev().find(|o| o.instance == name) {
            Some(o) => (o.path.clone(), format!("--fmu {name}")),
            None => (base.join(is.fmu.get_ref()), format!("instance[{i}].fmu")),
        };
        let fmu =
            Fmu::open_in(&path, work_dir, opts.extract).map_err(|source| LoadError::Import {
                file: file.to_path_buf(),
                key,
                source: Box::new(source),
            })?;
        instances.push(InstanceDef {
            name,
            fmu,
            every: every.max(1),
            settings: Vec::new(),
            logging: is.logging,
        });
    }
    let name_refs: Vec<&str> = names.iter().map(String::as_str).collect();

    // Parameters and start values.
    for (i, is) in spec.instances.iter().enumerate() {
        for (what, table, section) in [
            ("parameter", &is.parameters, "parameters"),
            ("start value", &is.start, "start"),
        ] {
            for (k, v) in table {
                let key = format!("instance[{i}].{section}.{k}");
                let model = &instances[i].fmu.model;
                let Some(var) = model.variable(k) else {
                    ctx.push(
                        &key,
                        None,
                        format!(
                            "'{}' has no variable '{k}'{}",
                            names[i],
                            suggestion(k, model.names())
                        ),
                    );
                    continue;
                };
                let vi = model
                    .variables
                    .iter()
                    .position(|x| x.name == var.name)
                    .unwrap_or(0);
                match toml_value(var, v)
                    .and_then(|val| check_settable(var, &val, what).map(|_| val))
                {
                    Ok(val) => instances[i].settings.push((vi, val)),
                    Err(m) => ctx.push(&key, None, m),
                }
            }
        }
    }

    let resolve = |ctx: &mut Ctx, key: &str, s: &Spanned<String>, instances: &[InstanceDef]| {
        resolve_ref(ctx, key, s, &names, instances)
    };

    // --set overrides: parameters or start values by causality.
    for o in &opts.overrides {
        let s = Spanned::new(0..0, o.target.clone());
        let key = format!("--set {}", o.target);
        if let Some(r) = resolve(&mut ctx, &key, &s, &instances) {
            let var = &instances[r.inst].fmu.model.variables[r.var];
            let what = if var.causality == Causality::Parameter {
                "parameter"
            } else {
                "start value"
            };
            match text_value(var, &o.value)
                .and_then(|val| check_settable(var, &val, what).map(|_| val))
            {
                Ok(val) => {
                    let settings = &mut instances[r.inst].settings;
                    settings.retain(|(vi, _)| *vi != r.var);
                    settings.push((r.var, val));
                }
                Err(m) => ctx.push(&key, None, m),
            }
        }
    }
    // Line numbers for overrides make no sense: strip them.
    for p in &mut ctx.problems {
        if p.key.starts_with("--set") {
            p.line = None;
        }
    }

    // Connections.
    let mut driven: HashMap<VarRef, String> = HashMap::new();
    let mut connections = Vec::new();
    for (ci, c) in spec.connections.iter().enumerate() {
        let kf = format!("connection[{ci}].from");
        let kt = format!("connection[{ci}].to");
        let from = resolve(&mut ctx, &kf, &c.from, &instances);
        let to = resolve(&mut ctx, &kt, &c.to, &instances);
        let (Some(from), Some(to)) = (from, to) else {
            continue;
        };
        let vf = &instances[from.inst].fmu.model.variables[from.var];
        let vt = &instances[to.inst].fmu.model.variables[to.var];
        let mut ok = true;
        match (vf.causality, vt.causality) {
            (Causality::Output, Causality::Input) => {}
            (Causality::Input, Causality::Input) => {
                ctx.push(
                    &kf,
                    Some(c.from.span()),
                    format!(
                        "input-to-input connection: '{}' is an input; `from` must be an output",
                        c.from.get_ref()
                    ),
                );
                ok = false;
            }
            (Causality::Output, Causality::Output) => {
                ctx.push(
                    &kt,
                    Some(c.to.span()),
                    format!(
                        "output-to-output connection: '{}' is an output; `to` must be an input",
                        c.to.get_ref()
                    ),
                );
                ok = false;
            }
            (cf, ct) => {
                if cf != Causality::Output {
                    ctx.push(
                        &kf,
                        Some(c.from.span()),
                        format!(
                            "'{}' is a {} variable; `from` must be an output",
                            c.from.get_ref(),
                            causality_name(cf)
                        ),
                    );
                }
                if ct != Causality::Input {
                    ctx.push(
                        &kt,
                        Some(c.to.span()),
                        format!(
                            "'{}' is a {} variable; `to` must be an input",
                            c.to.get_ref(),
                            causality_name(ct)
                        ),
                    );
                }
                ok = false;
            }
        }
        let compatible = vf.ty == vt.ty
            || matches!(
                (vf.ty, vt.ty),
                (VarType::Integer, VarType::Enumeration) | (VarType::Enumeration, VarType::Integer)
            );
        if !compatible {
            ctx.push(
                &kt,
                Some(c.to.span()),
                format!(
                    "type mismatch: '{}' is {} but '{}' is {}",
                    c.from.get_ref(),
                    vf.ty.name(),
                    c.to.get_ref(),
                    vt.ty.name()
                ),
            );
            ok = false;
        }
        if vf.ty == VarType::String || vt.ty == VarType::String {
            ctx.push(
                &kt,
                Some(c.to.span()),
                "String connections are not supported",
            );
            ok = false;
        }
        if (c.gain.is_some() || c.offset.is_some()) && vt.ty != VarType::Real {
            ctx.push(
                &kt,
                Some(c.to.span()),
                format!(
                    "gain and offset apply to Real connections only; '{}' is {}",
                    c.to.get_ref(),
                    vt.ty.name()
                ),
            );
            ok = false;
        }
        if let Some(prev) = driven.get(&to) {
            ctx.push(
                &kt,
                Some(c.to.span()),
                format!(
                    "input '{}' is connected twice (also by {prev})",
                    c.to.get_ref()
                ),
            );
            ok = false;
        }
        driven.insert(to, kt.clone());
        if ok {
            connections.push(Connection {
                from,
                to,
                gain: c.gain.unwrap_or(1.0),
                offset: c.offset.unwrap_or(0.0),
            });
        }
    }

    // External inputs.
    let mut inputs = Vec::new();
    for (ii, inp) in spec.inputs.iter().enumerate() {
        let kfile = format!("input[{ii}].file");
        let path = base.join(inp.file.get_ref());
        let table = match Table::read(&path) {
            Ok(t) => t,
            Err(e) => {
                ctx.push(&kfile, Some(inp.file.span()), e.to_string());
                continue;
            }
        };
        let mode = inp.interpolation.unwrap_or(Interpolation::Linear);
        let mut source = Source::new(table, mode);
        let mut targets = Vec::new();
        let mut cols: Vec<_> = inp.columns.iter().collect();
        cols.sort_by_key(|(_, t)| t.span().start);
        for (col, tspec) in cols {
            let key = format!("input[{ii}].columns.{col}");
            let tlist = match target_list(tspec) {
                Ok(l) => l,
                Err(m) => {
                    ctx.push(&key, Some(tspec.span()), m);
                    continue;
                }
            };
            let Some(ci) = source.table.column(col) else {
                let span = Some(tspec.span());
                ctx.push(
                    &key,
                    span,
                    format!(
                        "{} has no column '{col}'{}",
                        path.display(),
                        suggestion(col, source.table.names.iter().map(String::as_str))
                    ),
                );
                continue;
            };
            for target in &tlist {
                let Some(r) = resolve(&mut ctx, &key, target, &instances) else {
                    continue;
                };
                let v = &instances[r.inst].fmu.model.variables[r.var];
                if v.causality != Causality::Input {
                    ctx.push(
                        &key,
                        Some(target.span()),
                        format!(
                            "'{}' is a {} variable; an external input must drive an input",
                            target.get_ref(),
                            causality_name(v.causality)
                        ),
                    );
                    continue;
                }
                if v.ty == VarType::String {
                    ctx.push(
                        &key,
                        Some(target.span()),
                        "String inputs cannot be driven from CSV",
                    );
                    continue;
                }
                if v.ty != VarType::Real || v.variability == Variability::Discrete {
                    source.modes[ci] = Interpolation::Hold;
                }
                if let Some(prev) = driven.get(&r) {
                    ctx.push(
                        &key,
                        Some(target.span()),
                        format!(
                            "input '{}' is connected twice (also by {prev})",
                            target.get_ref()
                        ),
                    );
                    continue;
                }
                driven.insert(r, key.clone());
                targets.push((ci, r));
            }
        }
        inputs.push(ExternalInput { source, targets });
    }

    // Unconnected inputs: a warning each.
    for (ii, inst) in instances.iter().enumerate() {
        for (vi, v) in inst.fmu.model.variables.iter().enumerate() {
            if v.causality == Causality::Input
                && !driven.contains_key(&VarRef { inst: ii, var: vi })
            {
                let fixed = inst.settings.iter().any(|(x, _)| *x == vi);
                warnings.push(format!(
                    "input '{}.{}' is not connected; it keeps its {} value",
                    inst.name,
                    v.name,
                    if fixed { "set start" } else { "start" }
                ));
            }
        }
    }

    // Order.
    let order: Vec<usize> = match &spec.order {
        None => (0..instances.len()).collect(),
        Some(list) => {
            let mut out = Vec::new();
            for (k, n) in list.iter().enumerate() {
                let key = format!("order[{k}]");
                match names.iter().position(|x| x == n.get_ref()) {
                    Some(i) if out.contains(&i) => ctx.push(
                        &key,
                        Some(n.span()),
                        format!("'{}' appears twice in the order", n.get_ref()),
                    ),
                    Some(i) => out.push(i),
                    None => ctx.push(
                        &key,
                        Some(n.span()),
                        format!(
                            "unknown instance '{}'{}",
                            n.get_ref(),
                            suggestion(n.get_ref(), name_refs.iter().copied())
                        ),
                    ),
                }
            }
            for (i, n) in names.iter().enumerate() {
                if !out.contains(&i) && !list.is_empty() {
                    ctx.push(
                        "order",
                        None,
                        format!("instance '{n}' is missing from the order"),
                    );
                }
            }
            out
        }
    };

    // Recording.
    let mut record = Vec::new();
    match &spec.record {
        None => {
            for (ii, inst) in instances.iter().enumerate() {
                for (vi, v) in inst.fmu.model.variables.iter().enumerate() {
                    if v.causality == Causality::Output && v.ty != VarType::String {
                        record.push(VarRef { inst: ii, var: vi });
                    }
                }
            }
        }
        Some(patterns) => {
            for (k, p) in patterns.iter().enumerate() {
                let mut hit = false;
                for (ii, inst) in instances.iter().enumerate() {
                    for (vi, v) in inst.fmu.model.variables.iter().enumerate() {
                        if v.ty == VarType::String {
                            continue;
                        }
                        let full = format!("{}.{}", inst.name, v.name);
                        if glob_match(p, &full) {
                            hit = true;
                            let r = VarRef { inst: ii, var: vi };
                            if !record.contains(&r) {
                                record.push(r);
                            }
                        }
                    }
                }
                if !hit {
                    warnings.push(format!(
                        "record[{k}]: the pattern '{p}' matches no variable"
                    ));
                }
            }
        }
    }
    let record_every = spec.record_every.unwrap_or(1);
    if record_every == 0 {
        ctx.push("record_every", None, "must be at least 1");
    }

    // Metrics.
    let mut metrics = Vec::new();
    for (mi, m) in spec.metrics.iter().enumerate() {
        let ks = format!("metric[{mi}].signal");
        let texts: Vec<&Spanned<String>> = match (&m.signal, &m.signals) {
            (Some(s), None) => vec![s],
            (None, Some(v)) if !v.is_empty() => v.iter().collect(),
            (Some(_), Some(_)) => {
                ctx.push(&ks, None, "give either signal or signals, not both");
                continue;
            }
            _ => {
                ctx.push(
                    &ks,
                    None,
                    "a metric needs a signal (or a non-empty signals list)",
                );
                continue;
            }
        };
        let signals: Vec<Option<VarRef>> = texts
            .iter()
            .enumerate()
            .map(|(k, t)| {
                let key = if m.signal.is_some() {
                    ks.clone()
                } else {
                    format!("metric[{mi}].signals[{k}]")
                };
                resolve(&mut ctx, &key, t, &instances)
            })
            .collect();
        let reference = m
            .reference
            .as_ref()
            .and_then(|r| resolve(&mut ctx, &format!("metric[{mi}].reference"), r, &instances));
        if m.kind == MetricKind::MaxAbsError && m.reference.is_none() {
            ctx.push(
                format!("metric[{mi}].reference"),
                None,
                "max_abs_error needs a reference",
            );
        }
        if let Some(ch) = m.kind.channels() {
            if texts.len() != ch.len() {
                ctx.push(
                    &ks,
                    None,
                    format!(
                        "{:?} needs signals = [{}] ({} given)",
                        m.kind,
                        ch.join(", "),
                        texts.len()
                    ),
                );
            }
            if m.scale.is_some() || m.reference.is_some() {
                ctx.push(&ks, None, "record kinds take no scale and no reference");
            }
        }
        let options = match crate::metrics::parse_options(m.kind, m.options.as_ref()) {
            Ok(o) => Some(o),
            Err(e) => {
                ctx.push(format!("metric[{mi}].options"), None, e);
                None
            }
        };
        for r in signals.iter().copied().chain([reference]).flatten() {
            if instances[r.inst].fmu.model.variables[r.var].ty == VarType::String {
                ctx.push(&ks, None, "metrics need numeric signals");
            }
        }
        if let (Some(signals), Some(options)) =
            (signals.into_iter().collect::<Option<Vec<_>>>(), options)
        {
            metrics.push(Metric {
                name: m.name.clone(),
                kind: m.kind,
                signal: signals[0],
                signals,
                reference,
                options,
                scale: m.scale.unwrap_or(1.0),
                from: m.from.unwrap_or(f64::NEG_INFINITY),
                to: m.to.unwrap_or(f64::INFINITY),
            });
        }
    }

    if !ctx.problems.is_empty() {
        return Err(CheckError {
            file: file.to_path_buf(),
            problems: ctx.problems,
        }
        .into());
    }
    let record_names = record
        .iter()
        .map(|r| {
            format!(
                "{}.{}",
                instances[r.inst].name, instances[r.inst].fmu.model.variables[r.var].name
            )
        })
        .collect();
    Ok(System {
        name: spec.name.clone().unwrap_or_else(|| {
            file.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        }),
        file: Some(file.to_path_buf()),
        start,
        stop,
        step,
        n_stop,
        scheme: spec.scheme.unwrap_or(Scheme::GaussSeidel),
        instances,
        order,
        connections,
        inputs,
        record,
        record_names,
        record_every: record_every.max(1),
        csv: spec.csv.unwrap_or(true),
        mcap: spec.mcap.unwrap_or(true),
        metrics,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_step_counts() {
        assert_eq!(whole_steps(0.0, 10.0, 1e-3), Some(10_000));
        assert_eq!(whole_steps(0.0, 10_000.0, 1e-3), Some(10_000_000));
        assert_eq!(whole_steps(0.0, 0.0105, 1e-3), None);
        assert_eq!(whole_steps(1.0, 1.3, 0.1), Some(3));
    }

    #[test]
    fn overrides_parse() {
        let o: Override = "plant.mass = 1500".parse().unwrap();
        assert_eq!(o.target, "plant.mass");
        assert_eq!(o.value, "1500");
        assert!("nonsense".parse::<Override>().is_err());
    }
}
