//! `yawguard simulate`: one FMU, like `fmpy simulate` / `fmpy.simulate_fmu`,
//! expressed as a one-instance [`System`] so it runs through the same engine.

use std::path::{Path, PathBuf};

use crate::fmu::{Causality, ExtractOptions, Fmu, VarType, Variability};
use crate::input::{Interpolation, Source, Table};
use crate::system::{
    check_settable, text_value, CheckError, ExternalInput, InstanceDef, LoadError, Override,
    Problem, Scheme, System, VarRef,
};
use crate::util::{glob_match, suggestion};

/// Options of `simulate`.
#[derive(Debug, Clone, Default)]
pub struct SimulateOptions {
    /// The FMU.
    pub fmu: PathBuf,
    /// Input CSV (columns named like the FMU's inputs).
    pub input: Option<PathBuf>,
    /// Start time (default: defaultExperiment or 0).
    pub start: Option<f64>,
    /// Stop time (default: defaultExperiment or start + 1).
    pub stop: Option<f64>,
    /// Step (default: defaultExperiment stepSize or 0.001).
    pub step: Option<f64>,
    /// `--set var=value`.
    pub sets: Vec<Override>,
    /// Patterns of variable names to record (default: the outputs).
    pub record: Option<Vec<String>>,
    /// Write result.mcap too.
    pub mcap: bool,
    /// Write result.csv (default true).
    pub csv: bool,
}

/// Number of steps as FMPy takes them: up to the last grid point not after
/// `stop` (within its isclose tolerance).
pub fn fmpy_steps(start: f64, stop: f64, step: f64) -> u64 {
    let n = (stop - start) / step;
    let r = n.round();
    if (n - r).abs() <= 1e-9 * r.abs().max(1.0) {
        r.max(0.0) as u64
    } else {
        n.floor().max(0.0) as u64
    }
}

/// Builds the one-instance system.
pub fn build(opts: &SimulateOptions, work_dir: &Path) -> Result<System, LoadError> {
    let file = opts.fmu.clone();
    let fmu = Fmu::open_in(&opts.fmu, work_dir, ExtractOptions::default()).map_err(|source| {
        LoadError::Import {
            file: file.clone(),
            key: "FMU".into(),
            source: Box::new(source),
        }
    })?;
    let mut problems = Vec::new();
    let mut warnings = Vec::new();
    let mut push = |key: &str, message: String| {
        problems.push(Problem {
            key: key.to_string(),
            line: None,
            message,
        })
    };
    let (de_start, de_stop, de_step) = fmu.model.default_experiment();
    let start = opts.start.or(de_start).unwrap_or(0.0);
    let stop = opts.stop.or(de_stop).unwrap_or(start + 1.0);
    let step = opts.step.or(de_step).unwrap_or(1e-3);
    if !(step > 0.0 && step.is_finite()) {
        push("--step", format!("the step must be positive, got {step}"));
    }
    if stop.partial_cmp(&start) != Some(std::cmp::Ordering::Greater) {
        push(
            "--stop",
            format!("stop ({stop}) must be after start ({start})"),
        );
    }
    let n_stop = fmpy_steps(start, stop, step);

    let model = &fmu.model;
    let mut settings = Vec::new();
    for o in &opts.sets {
        let key = format!("--set {}", o.target);
        let Some(vi) = model.variables.iter().position(|v| v.name == o.target) else {
            push(
                &key,
                format!(
                    "the FMU has no variable '{}'{}",
                    o.target,
                    suggestion(&o.target, model.names())
                ),
            );
            continue;
        };
        let var = &model.variables[vi];
        let what = if var.causality == Causality::Parameter {
            "parameter"
        } else {
            "start value"
        };
        match text_value(var, &o.value).and_then(|val| check_settable(var, &val, what).map(|_| val))
        {
            Ok(val) => settings.push((vi, val)),
            Err(m) => push(&key, m),
        }
    }

    let mut inputs = Vec::new();
    if let Some(path) = &opts.input {
        match Table::read(path) {
            Err(e) => push("--input", e.to_string()),
            Ok(table) => {
                let mut source = Source::new(table, Interpolation::Linear);
                let mut targets = Vec::new();
                for (ci, name) in source.table.names.clone().iter().enumerate() {
                    match model.variables.iter().position(|v| &v.name == name) {
                        Some(vi) if model.variables[vi].causality == Causality::Input => {
                            let v = &model.variables[vi];
                            if v.ty == VarType::String {
                                push(
                                    "--input",
                                    format!("column '{name}': String inputs cannot come from CSV"),
                                );
                                continue;
                            }
                            // FMPy: Real continuous inputs linear, everything else held.
                            if v.ty != VarType::Real
                                || matches!(
                                    v.variability,
                                    Variability::Discrete | Variability::Tunable
                                )
                            {
                                source.modes[ci] = Interpolation::Hold;
                            }
                            targets.push((ci, VarRef { inst: 0, var: vi }));
                        }
                        Some(_) => warnings.push(format!(
                            "{}: column '{name}' is not an input of the FMU; ignored",
                            path.display()
                        )),
                        None => warnings.push(format!(
                            "{}: column '{name}' matches no variable of the FMU{}; ignored",
                            path.display(),
                            suggestion(name, model.names())
                        )),
                    }
                }
                for v in &model.variables {
                    if v.causality == Causality::Input && !source.table.names.contains(&v.name) {
                        warnings.push(format!(
                            "input '{}' is not in {}; it keeps its start value",
                            v.name,
                            path.display()
                        ));
                    }
                }
                inputs.push(ExternalInput { source, targets });
            }
        }
    }

    let mut record = Vec::new();
    match &opts.record {
        None => {
            for (vi, v) in model.variables.iter().enumerate() {
                if v.causality == Causality::Output && v.ty != VarType::String {
                    record.push(VarRef { inst: 0, var: vi });
                }
            }
        }
        Some(patterns) => {
            for p in patterns {
                let mut hit = false;
                for (vi, v) in model.variables.iter().enumerate() {
                    if v.ty != VarType::String && glob_match(p, &v.name) {
                        hit = true;
                        let r = VarRef { inst: 0, var: vi };
                        if !record.contains(&r) {
                            record.push(r);
                        }
                    }
                }
                if !hit {
                    warnings.push(format!("--record '{p}' matches no variable"));
                }
            }
        }
    }
    if !problems.is_empty() {
        return Err(CheckError { file, problems }.into());
    }
    let record_names = record
        .iter()
        .map(|r| model.variables[r.var].name.clone())
        .collect();
    let name = model.model_identifier.clone();
    Ok(System {
        name: name.clone(),
        file: None,
        start,
        stop,
        step,
        n_stop,
        scheme: Scheme::GaussSeidel,
        instances: vec![InstanceDef {
            name,
            fmu,
            every: 1,
            settings,
            logging: false,
        }],
        order: vec![0],
        connections: Vec::new(),
        inputs,
        record,
        record_names,
        record_every: 1,
        csv: opts.csv,
        mcap: opts.mcap,
        metrics: Vec::new(),
        warnings,
        notes: Vec::new(),
    })
}
