//! The stepping engine: instantiation, initialisation, the fixed-step loop on
//! integer ticks (multi-rate, Gauss-Seidel or parallel Jacobi), recording,
//! metrics, failure handling and summary.json.
//!
//! Time: communication point n is `t_n = start + n * h`, computed from the
//! integer n, and the step from t_n to t_m is `doStep(t_n, t_m - t_n)` (as FMPy
//! does). Nothing is accumulated, so 10 million steps end exactly on the grid.
//!
//! The loop is allocation-free: every value reference, buffer and store slot is
//! resolved before the first step; an FMU's Real outputs are read by one
//! `fmi2GetReal` straight into its range of the value store.

mod instance;
mod plan;
mod sample;
mod stepping;

use std::ffi::c_int;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;
use thiserror::Error;

use crate::fmi2;
use crate::fmu::ImportError;
use crate::record::RecordError;
use crate::system::{Scheme, System, Value};
use crate::util::TickClock;

use instance::Rt;
use plan::{External, Layout};
use sample::Sampler;
use stepping::{State, Threads};

/// A failure that ends a run with an error.
#[derive(Debug, Error)]
pub enum RunError {
    /// An FMU call returned fmi2Error or fmi2Fatal (or an invalid status).
    #[error("instance '{instance}': {call} returned {} at t = {time}{}", fmi2::status_name(*.status), fmt_log(.messages))]
    Fmi {
        /// The instance.
        instance: String,
        /// The FMI call (with the variable, where one is concerned).
        call: String,
        /// The status.
        status: c_int,
        /// Simulation time of the call.
        time: f64,
        /// The last messages the FMU logged.
        messages: Vec<String>,
    },
    /// An output was NaN or infinite.
    #[error("instance '{instance}': output '{variable}' is {value} after fmi2DoStep at t = {time} (step to t = {}); stopped", .time_end)]
    NotFinite {
        /// The instance.
        instance: String,
        /// The variable.
        variable: String,
        /// The value.
        value: f64,
        /// Start of the step.
        time: f64,
        /// End of the step.
        time_end: f64,
    },
    /// Loading or instantiating a binary failed.
    #[error(transparent)]
    Import(#[from] ImportError),
    /// A recorder failed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The run directory could not be used.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

fn fmt_log(m: &[String]) -> String {
    if m.is_empty() {
        String::new()
    } else {
        format!("; the FMU logged:\n  {}", m.join("\n  "))
    }
}

/// How a run ended.
#[derive(Debug, Clone, Serialize, PartialEq)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Reached the stop time.
    Completed,
    /// An FMU returned fmi2Discard; stopped cleanly, results kept.
    Discarded,
    /// Stopped by an error.
    Failed,
}

/// Options of one run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The run directory (created if needed).
    pub out_dir: PathBuf,
    /// Threads for the Jacobi scheme: `Some(1)` serial, `Some(n)` always n (at most one
    /// per instance), `None` automatic: serial unless the measured doStep times make
    /// threads pay, up to the available cores (see `stepping::Auto`).
    pub threads: Option<usize>,
    /// Use bare variable names (no `instance.` prefix) in the CSV header.
    pub bare_names: bool,
}

/// doStep time statistics of one instance (microseconds).
#[derive(Debug, Clone, Serialize)]
pub struct StepStats {
    /// Number of doStep calls.
    pub count: u64,
    /// Mean.
    pub mean_us: f64,
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// Maximum.
    pub max_us: f64,
}

/// Per-instance facts for summary.json.
#[derive(Debug, Clone, Serialize)]
pub struct InstanceSummary {
    /// Instance name.
    pub name: String,
    /// The .fmu file.
    pub fmu: String,
    /// modelName.
    pub model_name: String,
    /// Model identifier.
    pub model_identifier: String,
    /// GUID.
    pub guid: String,
    /// The FMU's version attribute.
    pub version: Option<String>,
    /// generationTool.
    pub generation_tool: Option<String>,
    /// fmi2GetVersion.
    pub fmi_version: String,
    /// Step multiple.
    pub every: u64,
    /// doStep statistics.
    pub do_step: StepStats,
}

/// The content of summary.json.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// System name.
    pub system: String,
    /// The system file, if any.
    pub system_file: Option<String>,
    /// How the run ended.
    pub status: Status,
    /// Why it ended early, if it did.
    pub message: Option<String>,
    /// Start time.
    pub start: f64,
    /// Requested stop time.
    pub stop: f64,
    /// Base step.
    pub step: f64,
    /// Scheme.
    pub scheme: Scheme,
    /// Base steps completed.
    pub steps: u64,
    /// Time reached.
    pub final_time: f64,
    /// Wall time of the stepping loop (s).
    pub wall_time_s: f64,
    /// Wall time per simulated second.
    pub wall_per_sim_s: f64,
    /// Metrics by name (null without samples).
    pub metrics: serde_json::Map<String, serde_json::Value>,
    /// Instances.
    pub instances: Vec<InstanceSummary>,
    /// Check warnings.
    pub warnings: Vec<String>,
    /// What the master did on its own: unit conversions, explicit gains that won.
    pub notes: Vec<String>,
    /// This master's version.
    pub master_version: String,
    /// Rows written to the recorders.
    pub rows: u64,
    /// Base steps the Jacobi scheme took on threads (0: all serial).
    pub parallel_steps: u64,
}

/// The outcome of a run: the summary (also written to summary.json) and the
/// error, if the run failed.
pub struct Outcome {
    /// The summary.
    pub summary: Summary,
    /// The error that stopped the run.
    pub error: Option<RunError>,
}

/// Communication point n.
#[inline]
pub fn time_of(start: f64, h: f64, n: u64) -> f64 {
    start + (n as f64) * h
}

/// Runs a checked system into `opts.out_dir`: result.csv, result.mcap,
/// summary.json. Always writes summary.json (also after a failure).
pub fn run(sys: System, opts: &RunOptions) -> Outcome {
    let out = &opts.out_dir;
    let started = Instant::now();
    let mut summary = Summary {
        system: sys.name.clone(),
        system_file: sys.file.as_ref().map(|f| f.display().to_string()),
        status: Status::Failed,
        message: None,
        start: sys.start,
        stop: sys.stop,
        step: sys.step,
        scheme: sys.scheme,
        steps: 0,
        final_time: sys.start,
        wall_time_s: 0.0,
        wall_per_sim_s: 0.0,
        metrics: serde_json::Map::new(),
        instances: Vec::new(),
        warnings: sys.warnings.clone(),
        notes: sys.notes.clone(),
        master_version: env!("CARGO_PKG_VERSION").to_string(),
        rows: 0,
        parallel_steps: 0,
    };
    let result = execute(&sys, opts, &mut summary);
    summary.wall_time_s = started.elapsed().as_secs_f64();
    let error = match result {
        Ok(()) => None,
        Err(e) => {
            summary.status = Status::Failed;
            summary.message = Some(e.to_string());
            Some(e)
        }
    };
    let sim = summary.final_time - summary.start;
    if sim > 0.0 {
        summary.wall_per_sim_s = summary.wall_time_s / sim;
    }
    let path = out.join("summary.json");
    if let Ok(text) = serde_json::to_string_pretty(&summary) {
        let _ = std::fs::write(&path, text + "\n");
    }
    Outcome { summary, error }
}

/// The stages of a run: lay out the value store, instantiate, open the recorders,
/// initialise, step, then close the recorders, terminate and fill in the summary (these
/// last also after a failure, so that the partial result stays readable).
fn execute(sys: &System, opts: &RunOptions, summary: &mut Summary) -> Result<(), RunError> {
    let out = &opts.out_dir;
    std::fs::create_dir_all(out).map_err(|source| RunError::Io {
        path: out.clone(),
        source,
    })?;
    let clock = TickClock::start();
    let layout = Layout::new(sys);
    let mut st = State {
        tick: 0,
        store: vec![0.0; layout.len],
        ext: External::new(sys),
        parallel_steps: 0,
        final_time: None,
    };
    let mut rts = plan::instantiate(sys, &layout, &st.ext)?;
    summary.instances = instance_summaries(sys, &rts);
    let mut sampler = Sampler::create(sys, opts, &layout)?;

    let result = initialize(sys, &mut rts, &mut st)
        .and_then(|()| sampler.sample(0, &st.store))
        .and_then(|()| match sys.scheme {
            Scheme::GaussSeidel => stepping::gauss_seidel(sys, &mut rts, &mut st, &mut sampler),
            Scheme::Jacobi => {
                let threads = jacobi_threads(opts.threads, rts.len());
                stepping::jacobi(sys, &mut rts, &mut st, &mut sampler, threads, &clock)
            }
        });

    let closed = sampler.close();
    // fmi2Terminate only where the state machine allows it (after initialisation, no
    // error); every instance is freed when `rts` drops.
    for rt in rts.iter_mut().filter(|rt| !rt.failed && rt.initialized) {
        rt.inst.terminate();
    }
    fill_summary(summary, sys, &rts, &st, &sampler, &clock);
    let discarded = result?;
    closed?;
    match discarded {
        Some(m) => {
            summary.status = Status::Discarded;
            summary.message = Some(m);
        }
        None => summary.status = Status::Completed,
    }
    Ok(())
}

/// The Jacobi scheme's threads for a `--threads` option and `n` instances.
fn jacobi_threads(threads: Option<usize>, n: usize) -> Threads {
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    match threads {
        Some(t) if t.min(n) > 1 => Threads::Fixed(t.min(n)),
        Some(_) => Threads::Serial,
        None if cores.min(n) > 1 => Threads::Auto(cores.min(n)),
        None => Threads::Serial,
    }
}

/// The per-instance facts of summary.json known before the run.
fn instance_summaries(sys: &System, rts: &[Rt]) -> Vec<InstanceSummary> {
    sys.instances
        .iter()
        .zip(rts)
        .map(|(def, rt)| InstanceSummary {
            name: def.name.clone(),
            fmu: def.fmu.path.display().to_string(),
            model_name: def.fmu.model.model_name.clone(),
            model_identifier: def.fmu.model.model_identifier.clone(),
            guid: def.fmu.model.guid.clone(),
            version: def.fmu.model.version().map(str::to_string),
            generation_tool: def.fmu.model.generation_tool().map(str::to_string),
            fmi_version: String::new(),
            every: rt.every,
            do_step: StepStats {
                count: 0,
                mean_us: 0.0,
                p50_us: 0.0,
                p99_us: 0.0,
                max_us: 0.0,
            },
        })
        .collect()
}

/// Initialisation: fmi2SetupExperiment, parameters and start values, initialisation
/// mode; read all outputs, then in `order` set each instance's inputs and read its
/// outputs again; exit initialisation mode and read the outputs of t0.
fn initialize(sys: &System, rts: &mut [Rt], st: &mut State) -> Result<(), RunError> {
    let start = sys.start;
    let stop = time_of(start, sys.step, sys.n_stop);
    for (rt, def) in rts.iter_mut().zip(&sys.instances) {
        let status = rt.inst.setup_experiment(start, Some(stop));
        rt.check(status, "fmi2SetupExperiment", start)?;
        for (v, val) in &def.settings {
            let var = &def.fmu.model.variables[*v];
            let (call, status) = match val {
                Value::Real(x) => ("fmi2SetReal", rt.inst.set_real(&[var.vr], &[*x])),
                Value::Int(x) => ("fmi2SetInteger", rt.inst.set_integer(&[var.vr], &[*x])),
                Value::Bool(x) => (
                    "fmi2SetBoolean",
                    rt.inst.set_boolean(&[var.vr], &[i32::from(*x)]),
                ),
                Value::Str(s) => (
                    "fmi2SetString",
                    rt.inst.set_string(var.vr, s).unwrap_or(fmi2::ERROR),
                ),
            };
            rt.check(status, &format!("{call}({} = {val})", var.name), start)?;
        }
        let status = rt.inst.enter_initialization_mode();
        rt.check(status, "fmi2EnterInitializationMode", start)?;
    }
    st.ext.advance(start);
    for rt in rts.iter_mut() {
        rt.read_outputs(&mut st.store)
            .map_err(|f| rt.make_error(f, start, start))?;
    }
    for &i in &sys.order {
        let rt = &mut rts[i];
        rt.set_inputs(&st.store, &st.ext.values)
            .map_err(|f| rt.make_error(f, start, start))?;
        rt.read_outputs(&mut st.store)
            .map_err(|f| rt.make_error(f, start, start))?;
    }
    for rt in rts.iter_mut() {
        let status = rt.inst.exit_initialization_mode();
        rt.check(status, "fmi2ExitInitializationMode", start)?;
        rt.initialized = true;
    }
    for rt in rts.iter_mut() {
        rt.read_outputs(&mut st.store)
            .map_err(|f| rt.make_error(f, start, start))?;
    }
    Ok(())
}

/// What the run measured: doStep statistics, versions, steps, rows, metrics.
fn fill_summary(
    summary: &mut Summary,
    sys: &System,
    rts: &[Rt],
    st: &State,
    sampler: &Sampler,
    clock: &TickClock,
) {
    let us = clock.ns_per_tick() / 1e3;
    for ((s, rt), def) in summary.instances.iter_mut().zip(rts).zip(&sys.instances) {
        s.do_step = StepStats {
            count: rt.hist.count(),
            mean_us: rt.hist.mean() * us,
            p50_us: rt.hist.quantile(0.5) * us,
            p99_us: rt.hist.quantile(0.99) * us,
            max_us: rt.hist.max() as f64 * us,
        };
        s.fmi_version = crate::fmi2::Binary::open(&def.fmu.binary)
            .map(|b| b.version())
            .unwrap_or_default();
    }
    summary.steps = st.tick;
    summary.final_time = st
        .final_time
        .unwrap_or_else(|| time_of(sys.start, sys.step, st.tick));
    summary.rows = sampler.rows;
    summary.parallel_steps = st.parallel_steps;
    for (key, v) in sampler.metric_values() {
        summary.metrics.insert(key, v);
    }
}

/// Writes a line to stderr for each warning of a system.
pub fn print_warnings(sys: &System) {
    for w in &sys.warnings {
        eprintln!("warning: {w}");
    }
    for n in &sys.notes {
        eprintln!("note: {n}");
    }
}

/// The path of summary.json in a run directory.
pub fn summary_path(out: &Path) -> PathBuf {
    out.join("summary.json")
}
