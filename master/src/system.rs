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
//!                               # final, steps_over, fmvss126, cone_hits (see metrics::MetricKind)
//! signal = "plant.yaw_rate"     # or signals = ["a.x", "a.y", ...]
//! reference = "driver.yaw_rate_target"
//! scale = 57.29577951308232
//! ```

mod stages;

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use thiserror::Error;
use toml::Spanned;

use crate::fmu::{
    causality_name, Causality, ExtractOptions, Fmu, ImportError, VarType, Variability, Variable,
};
use crate::input::{Interpolation, Source};
use crate::metrics::{MetricKind, MetricSpec};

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

/// The `--set` value that leaves a variable at its FMU's start value (drops the system file's
/// setting of it).
pub use stages::START_VALUE;

/// A `--set inst.var=value` override (value as text, parsed by the variable's type;
/// [`START_VALUE`], `@start`, drops the variable's setting so the FMU's start value holds).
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

/// The `--set` overrides that set each parameter a parameter file names (the `dynamics`
/// format, e.g. a calibration's params.toml) on an instance: `--params inst=FILE`, one
/// [`FmuOverride`] (instance, file) each, in order.
pub fn params_overrides(params: &[FmuOverride]) -> Result<Vec<Override>, String> {
    let mut out = Vec::new();
    for p in params {
        let entries = dynamics::ParameterSet::load_entries(&p.path)
            .map_err(|e| format!("--params {}={}: {e}", p.instance, p.path.display()))?;
        out.extend(entries.into_iter().map(|(name, v)| Override {
            target: format!("{}.{name}", p.instance),
            value: format!("{v:?}"),
        }));
    }
    Ok(out)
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
    /// What the master does on its own (unit conversions, explicit gains that win).
    pub notes: Vec<String>,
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
    /// `--map inst=MAP.toml`: rename the variables of an instance's FMU to the file's names
    /// (the last one for an instance wins).
    pub maps: Vec<FmuOverride>,
}

/// Reads, imports and checks a system file. FMUs are extracted into fresh
/// directories inside `work_dir` (the run directory). The stages (module `stages`) run in
/// this order; every check before and after the import reports all its problems at once.
pub fn load(file: &Path, work_dir: &Path, opts: &LoadOptions) -> Result<System, LoadError> {
    let text = stages::read(file)?;
    let spec = stages::parse(file, &text)?;
    let base = file.parent().unwrap_or(Path::new("."));
    let mut ctx = stages::Ctx::new(&text);

    // Before any FMU is touched: the time grid, the `--fmu` names, the instance names.
    let grid = stages::time_grid(&spec, opts.stop, &mut ctx);
    stages::check_fmu_overrides(file, &spec, &opts.fmus)?;
    let maps = stages::load_maps(file, &spec, &opts.maps)?;
    let (names, every) = stages::instance_names(&spec, &mut ctx);

    // The model descriptions (extraction and XML; no binary is loaded), renamed by the
    // maps, replacements seen in the units of the FMUs the file names.
    let paths = stages::fmu_paths(&spec, base, &opts.fmus);
    let mut fmus = stages::import_fmus(file, &paths, work_dir, opts.extract)?;
    stages::apply_maps(file, &maps, &names, &mut fmus, &mut ctx)?;
    let replaced =
        stages::present_replacements(&spec, base, &opts.fmus, &maps, &mut fmus, &mut ctx);

    // Everything that names variables, against those descriptions.
    let scope = stages::Scope {
        names: &names,
        models: fmus.iter().map(|f| &f.model).collect(),
        replaced,
    };
    let mut settings = stages::instance_settings(&spec, &scope, &mut ctx);
    stages::apply_overrides(&opts.overrides, &scope, &mut settings, &mut ctx);
    let mut driven = stages::Driven::new();
    let connections = stages::connections(&spec, &scope, &mut driven, &mut ctx);
    let inputs = stages::external_inputs(&spec, base, &scope, &mut driven, &mut ctx);
    let mut warnings = stages::unconnected_inputs(&scope, &settings, &driven);
    let order = stages::order(spec.order.as_deref(), &names, &mut ctx);
    let (record, record_warnings) = stages::record(spec.record.as_deref(), &scope);
    warnings.extend(record_warnings);
    let record_every = stages::record_every(spec.record_every, &mut ctx);
    let metrics = stages::metrics(&spec, &scope, &mut ctx);
    for (name, fmu) in names.iter().zip(&fmus) {
        if fmu
            .model
            .raw
            .coSimulation
            .as_ref()
            .is_some_and(|c| c.needsExecutionTool)
        {
            ctx.notes.push(format!(
                "instance '{name}': {} says needsExecutionTool=\"true\"; a Python-based export gets the libpython of YAWGUARD_LIBPYTHON or of the python3 on PATH, loaded globally when its binary asks for the Python C API",
                fmu.path.display()
            ));
        }
    }
    let notes = std::mem::take(&mut ctx.notes);
    warnings.append(&mut ctx.warnings);
    ctx.finish(file)?;
    // Start values of converted variables, in the FMU's units.
    for (settings, fmu) in settings.iter_mut().zip(&fmus) {
        for (vi, val) in settings.iter_mut() {
            if let (Value::Real(x), Some(a)) = (&mut *val, fmu.model.variables[*vi].conv) {
                *x = a.inverse().apply(*x);
            }
        }
    }

    // The checked system.
    let instances: Vec<InstanceDef> = names
        .into_iter()
        .zip(fmus)
        .zip(every.into_iter().zip(settings))
        .zip(&spec.instances)
        .map(|(((name, fmu), (every, settings)), is)| InstanceDef {
            name,
            fmu,
            every,
            settings,
            logging: is.logging,
        })
        .collect();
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
        start: grid.start,
        stop: grid.stop,
        step: grid.step,
        n_stop: grid.n_stop,
        scheme: spec.scheme.unwrap_or(Scheme::GaussSeidel),
        instances,
        order,
        connections,
        inputs,
        record,
        record_names,
        record_every,
        csv: spec.csv.unwrap_or(true),
        mcap: spec.mcap.unwrap_or(true),
        metrics,
        warnings,
        notes,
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
