//! The stages of [`super::load`], in the order it runs them. Each check stage records its
//! problems in a [`Ctx`] and goes on, so that one run of `load` reports everything wrong
//! with a file at once; only reading, parsing and importing an FMU stop at the first
//! failure.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use toml::Spanned;

use super::{
    check_settable, target_list, text_value, toml_value, whole_steps, CheckError, Connection,
    ExternalInput, FmuOverride, LoadError, Metric, Override, Problem, SystemFile, Value, VarRef,
};
use crate::fmu::{causality_name, Causality, ExtractOptions, Fmu, Model, VarType, Variability};
use crate::input::{Interpolation, Source, Table};
use crate::map::VarMap;
use crate::metrics::MetricKind;
use crate::units::{self, Affine, Conversion};
use crate::util::{glob_match, suggestion};

/// The problems found so far, with the file text to turn spans into line numbers.
pub(super) struct Ctx<'a> {
    text: &'a str,
    problems: Vec<Problem>,
    /// Warnings (the run goes on): dropped connections and metrics, unresolvable units.
    pub warnings: Vec<String>,
    /// What the master does on its own and says so: unit conversions, explicit gains that
    /// win over them.
    pub notes: Vec<String>,
}

impl<'a> Ctx<'a> {
    /// An empty collection for the file `text`.
    pub(super) fn new(text: &'a str) -> Ctx<'a> {
        Ctx {
            text,
            problems: Vec::new(),
            warnings: Vec::new(),
            notes: Vec::new(),
        }
    }

    /// Records a problem at `key`, with the line of `span` where known.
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

    /// `Ok` when nothing was found, else every problem as one [`CheckError`] for `file`.
    pub(super) fn finish(self, file: &Path) -> Result<(), CheckError> {
        if self.problems.is_empty() {
            Ok(())
        } else {
            Err(CheckError {
                file: file.to_path_buf(),
                problems: self.problems,
            })
        }
    }
}

/// The 1-based line of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())]
        .bytes()
        .filter(|&b| b == b'\n')
        .count()
        + 1
}

/// The instances' names and model descriptions: what the checks after the import resolve
/// `instance.variable` names against.
pub(super) struct Scope<'a> {
    /// Instance names, in file order.
    pub names: &'a [String],
    /// Their model descriptions, in the same order.
    pub models: Vec<&'a Model>,
    /// Per instance, when its FMU replaces the file's (`--fmu`) or is renamed (`--map`):
    /// the FMU loaded, for messages. Variables such an FMU lacks drop what names them (a
    /// warning each) instead of refusing the file.
    pub replaced: Vec<Option<String>>,
}

/// What a lenient lookup found.
enum Lookup {
    /// The variable.
    Found(VarRef),
    /// A replaced instance's FMU lacks the variable: the message says which.
    Dropped(String),
    /// A problem was recorded.
    Bad,
}

impl Scope<'_> {
    /// The variable behind a reference.
    fn var(&self, r: VarRef) -> &crate::fmu::Variable {
        &self.models[r.inst].variables[r.var]
    }

    /// Like [`Scope::resolve`], but a variable that a replaced instance's FMU lacks is
    /// [`Lookup::Dropped`] (no problem recorded).
    fn lookup(&self, ctx: &mut Ctx, key: &str, s: &Spanned<String>) -> Lookup {
        if let Some((inst, var)) = s.get_ref().split_once('.') {
            if let Some(ii) = self.names.iter().position(|n| n == inst) {
                if let Some(fmu) = &self.replaced[ii] {
                    if self.models[ii].variable(var).is_none() {
                        return Lookup::Dropped(format!(
                            "the FMU loaded for '{inst}' ({fmu}) has no variable '{var}'"
                        ));
                    }
                }
            }
        }
        match self.resolve(ctx, key, s) {
            Some(r) => Lookup::Found(r),
            None => Lookup::Bad,
        }
    }

    /// Resolves `instance.variable` (the instance name has no dots; the variable name may),
    /// recording a problem with a did-you-mean when either is unknown.
    fn resolve(&self, ctx: &mut Ctx, key: &str, s: &Spanned<String>) -> Option<VarRef> {
        let text = s.get_ref();
        let Some((inst, var)) = text.split_once('.') else {
            ctx.push(
                key,
                Some(s.span()),
                format!("'{text}' must be written instance.variable"),
            );
            return None;
        };
        let Some(ii) = self.names.iter().position(|n| n == inst) else {
            ctx.push(
                key,
                Some(s.span()),
                format!(
                    "unknown instance '{inst}'{}",
                    suggestion(inst, self.names.iter().map(String::as_str))
                ),
            );
            return None;
        };
        let model = self.models[ii];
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
}

/// Reads the system file.
pub(super) fn read(file: &Path) -> Result<String, LoadError> {
    std::fs::read_to_string(file).map_err(|source| LoadError::Read {
        file: file.to_path_buf(),
        source,
    })
}

/// Parses the TOML text into the file's schema (unknown keys refused).
pub(super) fn parse(file: &Path, text: &str) -> Result<SystemFile, LoadError> {
    toml::from_str(text).map_err(|e| LoadError::Toml {
        file: file.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })
}

/// The time grid: start, stop (`--stop` wins), step and the number of base steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Grid {
    pub start: f64,
    pub stop: f64,
    pub step: f64,
    pub n_stop: u64,
}

/// Checks the time grid: a positive step, stop after start, a whole number of steps.
pub(super) fn time_grid(spec: &SystemFile, stop: Option<f64>, ctx: &mut Ctx) -> Grid {
    let start = spec.start;
    let stop = stop.unwrap_or(spec.stop);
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
    Grid {
        start,
        stop,
        step,
        n_stop,
    }
}

/// Checks that every `--fmu` replacement names an instance of the file (before any
/// import, so that a typo costs no extraction); the first one that does not is an error.
pub(super) fn check_fmu_overrides(
    file: &Path,
    spec: &SystemFile,
    fmus: &[FmuOverride],
) -> Result<(), LoadError> {
    for o in fmus {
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
    Ok(())
}

/// Reads the `--map inst=FILE` maps (the last one for an instance wins); each must name an
/// instance of the file. Returns the map of each instance, in file order.
pub(super) fn load_maps(
    file: &Path,
    spec: &SystemFile,
    maps: &[FmuOverride],
) -> Result<Vec<Option<VarMap>>, LoadError> {
    let problem = |key: String, message: String| {
        LoadError::Check(CheckError {
            file: file.to_path_buf(),
            problems: vec![Problem {
                key,
                line: None,
                message,
            }],
        })
    };
    let names: Vec<&str> = spec
        .instances
        .iter()
        .map(|is| is.name.get_ref().as_str())
        .collect();
    let mut out: Vec<Option<VarMap>> = vec![None; names.len()];
    for o in maps {
        let key = format!("--map {}", o.instance);
        let Some(i) = names.iter().position(|n| *n == o.instance) else {
            return Err(problem(
                key,
                format!(
                    "the system has no instance '{}'{}",
                    o.instance,
                    suggestion(&o.instance, names.iter().copied())
                ),
            ));
        };
        out[i] = Some(VarMap::load(&o.path).map_err(|m| problem(key, m))?);
    }
    Ok(out)
}

/// Renames the variables of each instance's FMU that its map names (a warning for each
/// entry naming a variable the FMU lacks); the first instance whose map renames a variable
/// onto a name the FMU already has is an error.
pub(super) fn apply_maps(
    file: &Path,
    maps: &[Option<VarMap>],
    names: &[String],
    fmus: &mut [Fmu],
    ctx: &mut Ctx,
) -> Result<(), LoadError> {
    for ((map, fmu), name) in maps.iter().zip(fmus.iter_mut()).zip(names) {
        if let Some(map) = map {
            let warnings = fmu.model.apply_map(map).map_err(|msgs| {
                LoadError::Check(CheckError {
                    file: file.to_path_buf(),
                    problems: msgs
                        .into_iter()
                        .map(|message| Problem {
                            key: format!("--map {name}"),
                            line: None,
                            message,
                        })
                        .collect(),
                })
            })?;
            ctx.warnings
                .extend(warnings.into_iter().map(|w| format!("--map {name}: {w}")));
        }
    }
    Ok(())
}

/// For each instance whose FMU replaces the one the file names (`--fmu`): compares the
/// units of every Real variable with those of the file's FMU (read straight from its
/// archive), so that the rest of the system sees the file's units. A unit of the same
/// dimension is converted at the FMU's boundary (outputs on reading, inputs and start
/// values on writing: [`crate::fmu::Variable::conv`]); a map's explicit gain/offset wins and
/// is reported; other dimensions are refused; unresolvable units are warnings. Returns per
/// instance what it loads when replaced or renamed (for the messages of dropped variables).
pub(super) fn present_replacements(
    spec: &SystemFile,
    base: &Path,
    overrides: &[FmuOverride],
    maps: &[Option<VarMap>],
    fmus: &mut [Fmu],
    ctx: &mut Ctx,
) -> Vec<Option<String>> {
    let mut replaced = Vec::with_capacity(fmus.len());
    for (i, (is, fmu)) in spec.instances.iter().zip(fmus.iter_mut()).enumerate() {
        let name = is.name.get_ref();
        let over = overrides.iter().rev().find(|o| &o.instance == name);
        replaced
            .push((over.is_some() || maps[i].is_some()).then(|| fmu.path.display().to_string()));
        let key = format!("--fmu {name}");
        let Some(over) = over else {
            if maps[i].is_some() {
                explicit_only(name, &mut fmu.model, ctx);
            }
            continue;
        };
        let original_path = base.join(is.fmu.get_ref());
        let original = match crate::fmu::read_model(&original_path) {
            Ok(m) => m,
            Err(e) => {
                ctx.warnings.push(format!(
                    "{key}: the units of {} are compared at its connections only: cannot read the FMU the file names ({e})",
                    over.path.display()
                ));
                explicit_only(name, &mut fmu.model, ctx);
                continue;
            }
        };
        for v in fmu.model.variables.iter_mut() {
            if v.ty != VarType::Real {
                continue;
            }
            let Some(ov) = original.variable(&v.name) else {
                continue;
            };
            let what = if v.fmu_name != v.name {
                format!("{name}.{} (the FMU's '{}')", v.name, v.fmu_name)
            } else {
                format!("{name}.{}", v.name)
            };
            let fu = v.unit.clone().unwrap_or_else(|| "-".into());
            let ou = ov.unit.clone().unwrap_or_else(|| "-".into());
            let conversion = units::compare(
                v.unit.as_deref(),
                v.unit_def.as_ref(),
                ov.unit.as_deref(),
                ov.unit_def.as_ref(),
            );
            if let Some(a) = v.conv {
                let units = match &conversion {
                    Conversion::Convert(u) => {
                        format!(
                            " instead of the units' conversion {fu} -> {ou} (gain {}, offset {})",
                            u.gain, u.offset
                        )
                    }
                    Conversion::Incompatible { from, to } => {
                        format!(" although the units differ in dimension ({from} vs {to})")
                    }
                    _ => String::new(),
                };
                ctx.notes.push(format!(
                    "{what}: the map's gain {} and offset {} are used{units}",
                    a.gain, a.offset
                ));
            } else {
                match conversion {
                    Conversion::Same => {
                        if v.unit.is_none() && ov.unit.is_some() {
                            ctx.warnings.push(format!(
                                "{what}: the FMU declares no unit; taken to be {ou} as in the file's FMU"
                            ));
                        }
                    }
                    Conversion::Convert(a) => {
                        ctx.notes.push(format!(
                            "{what}: the FMU's {fu} is converted to the system's {ou} (x {} + {})",
                            a.gain, a.offset
                        ));
                        v.conv = Some(a);
                    }
                    Conversion::Incompatible { from, to } => {
                        ctx.push(
                            &key,
                            None,
                            format!(
                                "{what}: incompatible units: the FMU declares {from}, the file's FMU {to}; fix the map or give gain/offset in it"
                            ),
                        );
                        continue;
                    }
                    Conversion::Unresolved { names } => {
                        ctx.warnings.push(format!(
                            "{what}: the unit(s) {} have no BaseUnit in the UnitDefinitions; used without conversion",
                            names.iter().map(|n| format!("'{n}'")).collect::<Vec<_>>().join(" and ")
                        ));
                        continue;
                    }
                }
            }
            v.unit = ov.unit.clone();
            v.unit_def = ov.unit_def.clone();
        }
    }
    replaced
}

/// Reports the explicit gains of a map when there is no file FMU to compare units with.
fn explicit_only(name: &str, model: &mut Model, ctx: &mut Ctx) {
    for v in &mut model.variables {
        if let Some(a) = v.conv {
            // converted into the system's unit, which only the map's author knows
            v.unit = None;
            v.unit_def = None;
            ctx.notes.push(format!(
                "{name}.{} (the FMU's '{}'): the map's gain {} and offset {} are used",
                v.name, v.fmu_name, a.gain, a.offset
            ));
        }
    }
}

/// Checks the instance names (not empty, no dots or slashes, unique) and step multiples
/// (at least 1); returns the names and the multiples (0 read as 1 after the problem).
pub(super) fn instance_names(spec: &SystemFile, ctx: &mut Ctx) -> (Vec<String>, Vec<u64>) {
    if spec.instances.is_empty() {
        ctx.push("instance", None, "the system has no [[instance]]");
    }
    let mut names: Vec<String> = Vec::new();
    let mut every = Vec::new();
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
        names.push(name);
        let e = is.every.unwrap_or(1);
        if e == 0 {
            ctx.push(
                format!("instance[{i}].every"),
                None,
                "the step multiple must be at least 1",
            );
        }
        every.push(e.max(1));
    }
    (names, every)
}

/// Where each instance's FMU is: its `--fmu` replacement (the last one for it wins,
/// relative to the working directory) or the file's `fmu` (relative to the system file's
/// folder `base`); with the key that names it in errors.
pub(super) fn fmu_paths(
    spec: &SystemFile,
    base: &Path,
    fmus: &[FmuOverride],
) -> Vec<(PathBuf, String)> {
    spec.instances
        .iter()
        .enumerate()
        .map(|(i, is)| {
            let name = is.name.get_ref();
            match fmus.iter().rev().find(|o| &o.instance == name) {
                Some(o) => (o.path.clone(), format!("--fmu {name}")),
                None => (base.join(is.fmu.get_ref()), format!("instance[{i}].fmu")),
            }
        })
        .collect()
}

/// Imports every FMU (extraction into a fresh directory inside `work_dir` and the model
/// description; no binary is loaded); the first failure is an error naming its key.
pub(super) fn import_fmus(
    file: &Path,
    paths: &[(PathBuf, String)],
    work_dir: &Path,
    extract: ExtractOptions,
) -> Result<Vec<Fmu>, LoadError> {
    paths
        .iter()
        .map(|(path, key)| {
            Fmu::open_in(path, work_dir, extract).map_err(|source| LoadError::Import {
                file: file.to_path_buf(),
                key: key.clone(),
                source: Box::new(source),
            })
        })
        .collect()
}

/// Checks each instance's `parameters` and `start` tables (the variable exists, the value
/// has its type, it may be set); returns per instance the values to set (variable index,
/// value) in file order.
pub(super) fn instance_settings(
    spec: &SystemFile,
    scope: &Scope,
    ctx: &mut Ctx,
) -> Vec<Vec<(usize, Value)>> {
    let mut all = Vec::with_capacity(spec.instances.len());
    for (i, is) in spec.instances.iter().enumerate() {
        let mut settings = Vec::new();
        for (what, table, section) in [
            ("parameter", &is.parameters, "parameters"),
            ("start value", &is.start, "start"),
        ] {
            for (k, v) in table {
                let key = format!("instance[{i}].{section}.{k}");
                let model = scope.models[i];
                let Some(var) = model.variable(k) else {
                    if let Some(fmu) = &scope.replaced[i] {
                        ctx.warnings.push(format!(
                            "{key}: not set: the FMU loaded for '{}' ({fmu}) has no variable '{k}'",
                            scope.names[i]
                        ));
                        continue;
                    }
                    ctx.push(
                        &key,
                        None,
                        format!(
                            "'{}' has no variable '{k}'{}",
                            scope.names[i],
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
                    Ok(val) => settings.push((vi, val)),
                    Err(m) => ctx.push(&key, None, m),
                }
            }
        }
        all.push(settings);
    }
    all
}

/// The `--set` value that leaves a variable at its FMU's start value: the system file's
/// setting of it (and the overrides before) are dropped, e.g. a plant7 scenario's
/// plant-specific setting of another instance when `--fmu` puts another plant in.
pub const START_VALUE: &str = "@start";

/// Applies the `--set` overrides (a parameter or a start value by the variable's
/// causality) on top of the file's settings; their problems carry no line number. A value
/// of [`START_VALUE`] removes the variable's setting instead.
pub(super) fn apply_overrides(
    overrides: &[Override],
    scope: &Scope,
    settings: &mut [Vec<(usize, Value)>],
    ctx: &mut Ctx,
) {
    let first = ctx.problems.len();
    for o in overrides {
        let s = Spanned::new(0..0, o.target.clone());
        let key = format!("--set {}", o.target);
        if let Some((inst, var)) = o.target.split_once('.') {
            let ii = scope.names.iter().position(|n| n == inst);
            let replaced = ii.and_then(|ii| scope.replaced[ii].as_ref().map(|f| (ii, f)));
            if let Some((ii, fmu)) = replaced {
                let model = scope.models[ii];
                if model.variable(var).is_none() {
                    // a foreign FMU (--fmu/--map): where the name comes from matters more
                    // than a did-you-mean among its names
                    ctx.push(
                        &key,
                        None,
                        format!(
                            "the FMU loaded for '{inst}' ({fmu}) has no variable '{var}'{}; if \
                             it has one under another name, add {var} = \"ITS_NAME\" to the \
                             [variables] of the map of '{inst}'",
                            suggestion(var, model.names())
                        ),
                    );
                    continue;
                }
            }
        }
        if let Some(r) = scope.resolve(ctx, &key, &s) {
            if o.value == START_VALUE {
                // the FMU's own start value: the file's setting (and earlier overrides) go
                settings[r.inst].retain(|(vi, _)| *vi != r.var);
                continue;
            }
            let var = scope.var(r);
            let what = if var.causality == Causality::Parameter {
                "parameter"
            } else {
                "start value"
            };
            match text_value(var, &o.value)
                .and_then(|val| check_settable(var, &val, what).map(|_| val))
            {
                Ok(val) => {
                    let settings = &mut settings[r.inst];
                    settings.retain(|(vi, _)| *vi != r.var);
                    settings.push((r.var, val));
                }
                Err(m) => ctx.push(&key, None, m),
            }
        }
    }
    // Line numbers for overrides make no sense: strip them.
    for p in &mut ctx.problems[first..] {
        p.line = None;
    }
}

/// The inputs driven so far (by a connection or a CSV column), with the key that drives
/// each: an input may be driven once.
pub(super) type Driven = HashMap<VarRef, String>;

/// Checks the connections (output to input, compatible types, no String, gain and offset
/// on Real only, each input driven once) and resolves the good ones.
pub(super) fn connections(
    spec: &SystemFile,
    scope: &Scope,
    driven: &mut Driven,
    ctx: &mut Ctx,
) -> Vec<Connection> {
    let mut out = Vec::new();
    for (ci, c) in spec.connections.iter().enumerate() {
        let kf = format!("connection[{ci}].from");
        let kt = format!("connection[{ci}].to");
        let from = scope.lookup(ctx, &kf, &c.from);
        let to = scope.lookup(ctx, &kt, &c.to);
        let (from, to) = match (from, to) {
            (Lookup::Found(f), Lookup::Found(t)) => (f, t),
            (Lookup::Dropped(m), _) | (_, Lookup::Dropped(m)) => {
                ctx.warnings.push(format!(
                    "connection[{ci}] ({} -> {}) dropped: {m}",
                    c.from.get_ref(),
                    c.to.get_ref()
                ));
                continue;
            }
            _ => continue,
        };
        let vf = scope.var(from);
        let vt = scope.var(to);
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
        let mut map = Affine {
            gain: c.gain.unwrap_or(1.0),
            offset: c.offset.unwrap_or(0.0),
        };
        if ok && vt.ty == VarType::Real {
            let explicit = c.gain.is_some() || c.offset.is_some();
            let what = format!(
                "connection[{ci}] ({} [{}] -> {} [{}])",
                c.from.get_ref(),
                vf.unit.as_deref().unwrap_or("-"),
                c.to.get_ref(),
                vt.unit.as_deref().unwrap_or("-")
            );
            match units::compare(
                vf.unit.as_deref(),
                vf.unit_def.as_ref(),
                vt.unit.as_deref(),
                vt.unit_def.as_ref(),
            ) {
                Conversion::Same => {}
                Conversion::Convert(a) if explicit => ctx.notes.push(format!(
                    "{what}: the file's gain {} and offset {} are used instead of the units' conversion (gain {}, offset {})",
                    map.gain, map.offset, a.gain, a.offset
                )),
                Conversion::Convert(a) => {
                    map = a;
                    ctx.notes.push(format!(
                        "{what}: converted, to = {} * from + {}",
                        a.gain, a.offset
                    ));
                }
                Conversion::Incompatible { from: uf, to: ut } if explicit => ctx.notes.push(
                    format!(
                        "{what}: the units {uf} and {ut} differ in dimension; the file's gain {} and offset {} are used as written",
                        map.gain, map.offset
                    ),
                ),
                Conversion::Incompatible { from: uf, to: ut } => {
                    ctx.push(
                        &kt,
                        Some(c.to.span()),
                        format!(
                            "incompatible units: '{}' is in {uf} but '{}' in {ut}; give gain and offset to connect them anyway",
                            c.from.get_ref(),
                            c.to.get_ref()
                        ),
                    );
                    ok = false;
                }
                Conversion::Unresolved { names } if !explicit => ctx.warnings.push(format!(
                    "{what}: the unit(s) {} have no BaseUnit in their FMU's UnitDefinitions; connected without conversion",
                    names.iter().map(|n| format!("'{n}'")).collect::<Vec<_>>().join(" and ")
                )),
                Conversion::Unresolved { .. } => {}
            }
        }
        if ok {
            out.push(Connection {
                from,
                to,
                gain: map.gain,
                offset: map.offset,
            });
        }
    }
    out
}

/// Reads and checks the CSV inputs (file, columns, targets that are inputs driven once;
/// Integer, Boolean and discrete targets held) and resolves them; CSV paths are relative
/// to the system file's folder `base`.
pub(super) fn external_inputs(
    spec: &SystemFile,
    base: &Path,
    scope: &Scope,
    driven: &mut Driven,
    ctx: &mut Ctx,
) -> Vec<ExternalInput> {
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
                let r = match scope.lookup(ctx, &key, target) {
                    Lookup::Found(r) => r,
                    Lookup::Dropped(m) => {
                        ctx.warnings.push(format!(
                            "{key}: the column no longer drives '{}': {m}",
                            target.get_ref()
                        ));
                        continue;
                    }
                    Lookup::Bad => continue,
                };
                let v = scope.var(r);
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
    inputs
}

/// A warning for each input that nothing drives (it keeps its start value, or the one
/// the file or `--set` gives it).
pub(super) fn unconnected_inputs(
    scope: &Scope,
    settings: &[Vec<(usize, Value)>],
    driven: &Driven,
) -> Vec<String> {
    let mut warnings = Vec::new();
    for (ii, model) in scope.models.iter().enumerate() {
        for (vi, v) in model.variables.iter().enumerate() {
            if v.causality == Causality::Input
                && !driven.contains_key(&VarRef { inst: ii, var: vi })
            {
                let fixed = settings[ii].iter().any(|(x, _)| *x == vi);
                warnings.push(format!(
                    "input '{}.{}' is not connected; it keeps its {} value",
                    scope.names[ii],
                    v.name,
                    if fixed { "set start" } else { "start" }
                ));
            }
        }
    }
    warnings
}

/// The Gauss-Seidel order as instance indices: as listed when the file gives none, else
/// the file's list, which must name every instance once.
pub(super) fn order(
    order: Option<&[Spanned<String>]>,
    names: &[String],
    ctx: &mut Ctx,
) -> Vec<usize> {
    let Some(list) = order else {
        return (0..names.len()).collect();
    };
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
                    suggestion(n.get_ref(), names.iter().map(String::as_str))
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

/// The recorded variables: every non-String output when the file gives no patterns, else
/// every non-String variable matching one of them, each once, in pattern order; a warning
/// for each pattern that matches nothing.
pub(super) fn record(patterns: Option<&[String]>, scope: &Scope) -> (Vec<VarRef>, Vec<String>) {
    let mut record = Vec::new();
    let mut warnings = Vec::new();
    match patterns {
        None => {
            for (ii, model) in scope.models.iter().enumerate() {
                for (vi, v) in model.variables.iter().enumerate() {
                    if v.causality == Causality::Output && v.ty != VarType::String {
                        record.push(VarRef { inst: ii, var: vi });
                    }
                }
            }
        }
        Some(patterns) => {
            for (k, p) in patterns.iter().enumerate() {
                let mut hit = false;
                for (ii, model) in scope.models.iter().enumerate() {
                    for (vi, v) in model.variables.iter().enumerate() {
                        if v.ty == VarType::String {
                            continue;
                        }
                        let full = format!("{}.{}", scope.names[ii], v.name);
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
    (record, warnings)
}

/// The recording interval in base steps (default 1, at least 1).
pub(super) fn record_every(every: Option<u64>, ctx: &mut Ctx) -> u64 {
    let e = every.unwrap_or(1);
    if e == 0 {
        ctx.push("record_every", None, "must be at least 1");
    }
    e.max(1)
}

/// Checks the metrics (signals that exist and are numeric, a reference where the kind
/// needs one, the channels and options of record kinds) and resolves the good ones.
pub(super) fn metrics(spec: &SystemFile, scope: &Scope, ctx: &mut Ctx) -> Vec<Metric> {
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
        let mut dropped = None;
        let mut found =
            |ctx: &mut Ctx, key: &str, t: &Spanned<String>| match scope.lookup(ctx, key, t) {
                Lookup::Found(r) => Some(r),
                Lookup::Dropped(msg) => {
                    dropped.get_or_insert(msg);
                    None
                }
                Lookup::Bad => None,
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
                found(ctx, &key, t)
            })
            .collect();
        let reference = m
            .reference
            .as_ref()
            .and_then(|r| found(ctx, &format!("metric[{mi}].reference"), r));
        if let Some(msg) = dropped {
            ctx.warnings
                .push(format!("metric[{mi}] '{}' dropped: {msg}", m.name));
            continue;
        }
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
            Ok(crate::metrics::MetricOptions::Limits(l))
                if l.len() != 1 && l.len() != texts.len() =>
            {
                ctx.push(
                    format!("metric[{mi}].options"),
                    None,
                    format!(
                        "{} limits for {} signals: give one limit, or one per signal",
                        l.len(),
                        texts.len()
                    ),
                );
                None
            }
            Ok(o) => Some(o),
            Err(e) => {
                ctx.push(format!("metric[{mi}].options"), None, e);
                None
            }
        };
        for r in signals.iter().copied().chain([reference]).flatten() {
            if scope.var(r).ty == VarType::String {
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
    metrics
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A model with an input `u` (Real), an output `y` (Real), an output `n` (Integer), a
    /// parameter `k` (Real) and an output `s` (String).
    fn model() -> Model {
        Model::parse(
            r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{g}">
  <CoSimulation modelIdentifier="m"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="n" valueReference="0" causality="output" variability="discrete"><Integer/></ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="fixed" initial="exact"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="s" valueReference="0" causality="output" variability="discrete"><String/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="2"/><Unknown index="3"/><Unknown index="5"/></Outputs></ModelStructure>
</fmiModelDescription>"#,
        )
        .unwrap()
    }

    fn spec(toml: &str) -> SystemFile {
        parse(Path::new("s.toml"), toml).unwrap_or_else(|e| panic!("{e}"))
    }

    fn messages(ctx: &Ctx) -> Vec<String> {
        ctx.problems
            .iter()
            .map(|p| format!("{}:{:?}: {}", p.key, p.line, p.message))
            .collect()
    }

    #[test]
    fn time_grid_checks_step_stop_and_whole_steps() {
        let mut ctx = Ctx::new("");
        let g = time_grid(&spec("stop = 2.0\nstep = 0.01"), None, &mut ctx);
        assert_eq!(g.n_stop, 200);
        assert_eq!(
            time_grid(&spec("stop = 2.0"), Some(3.0), &mut ctx).n_stop,
            3000
        );
        time_grid(&spec("stop = 2.0\nstep = -1.0"), None, &mut ctx);
        time_grid(&spec("start = 1.0\nstop = 1.0"), None, &mut ctx);
        time_grid(&spec("stop = 0.0105"), None, &mut ctx);
        assert_eq!(
            messages(&ctx),
            [
                "step:None: the step must be positive, got -1",
                "stop:None: stop (1) must be after start (1)",
                "stop:None: stop - start = 0.0105 is not a whole number of steps of 0.001"
            ]
        );
    }

    #[test]
    fn instance_names_and_paths() {
        let text = "stop = 1.0\n[[instance]]\nname = \"a.b\"\nfmu = \"x.fmu\"\nevery = 0\n[[instance]]\nname = \"c\"\nfmu = \"sub/y.fmu\"\n[[instance]]\nname = \"c\"\nfmu = \"z.fmu\"\n";
        let s = spec(text);
        let mut ctx = Ctx::new(text);
        let (names, every) = instance_names(&s, &mut ctx);
        assert_eq!(names, ["a.b", "c", "c"]);
        assert_eq!(every, [1, 1, 1]);
        assert_eq!(
            messages(&ctx),
            [
                "instance[0].name:Some(3): 'a.b' is not a valid instance name (no dots, slashes or empty names)",
                "instance[0].every:None: the step multiple must be at least 1",
                "instance[2].name:Some(10): duplicate instance name 'c'",
            ]
        );
        let over = [FmuOverride {
            instance: "c".into(),
            path: PathBuf::from("other.fmu"),
        }];
        let paths = fmu_paths(&s, Path::new("base"), &over);
        assert_eq!(
            paths,
            [
                (PathBuf::from("base/x.fmu"), "instance[0].fmu".to_string()),
                (PathBuf::from("other.fmu"), "--fmu c".to_string()),
                (PathBuf::from("other.fmu"), "--fmu c".to_string()),
            ]
        );
        let err = check_fmu_overrides(
            Path::new("s.toml"),
            &s,
            &[FmuOverride {
                instance: "cc".into(),
                path: PathBuf::from("o.fmu"),
            }],
        )
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "s.toml: --fmu cc: the system has no instance 'cc' (did you mean 'c'?)"
        );
    }

    #[test]
    fn connections_resolve_and_refuse_wrong_directions_and_types() {
        let text = r#"stop = 1.0
[[connection]]
from = "a.y"
to = "b.u"
gain = 2.0
[[connection]]
from = "a.u"
to = "b.u"
[[connection]]
from = "a.n"
to = "b.k"
[[connection]]
from = "b.s"
to = "a.u"
[[connection]]
from = "a.yy"
to = "xyz.u"
"#;
        let (m1, m2) = (model(), model());
        let names = ["a".to_string(), "b".to_string()];
        let scope = Scope {
            names: &names,
            models: vec![&m1, &m2],
            replaced: vec![None, None],
        };
        let mut ctx = Ctx::new(text);
        let mut driven = Driven::new();
        let c = connections(&spec(text), &scope, &mut driven, &mut ctx);
        assert_eq!(c.len(), 1);
        assert_eq!(c[0].from, VarRef { inst: 0, var: 1 });
        assert_eq!(c[0].to, VarRef { inst: 1, var: 0 });
        assert_eq!(c[0].gain, 2.0);
        assert_eq!(c[0].offset, 0.0);
        assert_eq!(
            messages(&ctx),
            [
                "connection[1].from:Some(7): input-to-input connection: 'a.u' is an input; `from` must be an output",
                "connection[1].to:Some(8): input 'b.u' is connected twice (also by connection[0].to)",
                "connection[2].to:Some(11): 'b.k' is a parameter variable; `to` must be an input",
                "connection[2].to:Some(11): type mismatch: 'a.n' is Integer but 'b.k' is Real",
                "connection[3].to:Some(14): type mismatch: 'b.s' is String but 'a.u' is Real",
                "connection[3].to:Some(14): String connections are not supported",
                "connection[4].from:Some(16): instance 'a' has no variable 'yy' (did you mean 'y'?)",
                "connection[4].to:Some(17): unknown instance 'xyz'",
            ]
        );
    }

    #[test]
    fn order_and_record_patterns() {
        let names = ["plant".to_string(), "driver".to_string()];
        let text = "order = [\"driver\", \"plant\", \"driver\", \"plnt\"]";
        let list = [
            Spanned::new(10..16, "driver".to_string()),
            Spanned::new(20..25, "plant".to_string()),
            Spanned::new(29..35, "driver".to_string()),
            Spanned::new(39..43, "plnt".to_string()),
        ];
        let mut ctx = Ctx::new(text);
        assert_eq!(order(None, &names, &mut ctx), [0, 1]);
        assert_eq!(order(Some(&list), &names, &mut ctx), [1, 0]);
        assert_eq!(
            messages(&ctx),
            [
                "order[2]:Some(1): 'driver' appears twice in the order",
                "order[3]:Some(1): unknown instance 'plnt' (did you mean 'plant'?)",
            ]
        );
        let mut ctx = Ctx::new("");
        order(Some(&list[..1]), &names, &mut ctx);
        assert_eq!(
            messages(&ctx),
            ["order:None: instance 'plant' is missing from the order"]
        );

        let (m1, m2) = (model(), model());
        let scope = Scope {
            names: &names,
            models: vec![&m1, &m2],
            replaced: vec![None, None],
        };
        // Default: every non-String output (y, n) of every instance.
        let (r, w) = record(None, &scope);
        assert_eq!(
            r,
            [(0, 1), (0, 2), (1, 1), (1, 2)].map(|(inst, var)| VarRef { inst, var })
        );
        assert!(w.is_empty());
        // Patterns: in pattern order, each variable once, Strings never; a warning for a
        // pattern that matches nothing.
        let pats = [
            "driver.?".to_string(),
            "*.y".to_string(),
            "nothing.*".to_string(),
        ];
        let (r, w) = record(Some(&pats), &scope);
        assert_eq!(
            r,
            [(1, 0), (1, 1), (1, 2), (1, 3), (0, 1)].map(|(inst, var)| VarRef { inst, var })
        );
        assert_eq!(
            w,
            ["record[2]: the pattern 'nothing.*' matches no variable"]
        );
    }
}
