//! `yawguard`: the command line of the co-simulation master.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use master::batch::{self, Sweep};
use master::fmu::{causality_name, variability_name, Model};
use master::sim::{self, RunOptions, Status};
use master::simulate::{self, SimulateOptions};
use master::system::{self, FmuOverride, LoadOptions, Override};

#[derive(Parser)]
#[command(
    name = "yawguard",
    version,
    about = "Co-simulation master for FMI 2.0 Co-Simulation FMUs",
    after_help = "Learning commands, run by yawguard-learn next to this executable:\n  \
                  calibrate  Fit Vehicle7's parameters to a trace set (yawguard calibrate --help)\n  \
                  train      Reinforcement learning"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a system file: connect its FMUs, step, record, compute metrics.
    Run {
        /// The system file (TOML).
        system: PathBuf,
        /// The run directory (result.csv, result.mcap, summary.json).
        #[arg(long)]
        out: PathBuf,
        /// Override a parameter or start value: inst.var=value (repeatable).
        #[arg(long = "set", value_name = "INST.VAR=VALUE")]
        sets: Vec<Override>,
        /// Load another FMU for an instance, e.g. plant=dist/reference.fmu (repeatable).
        #[arg(long = "fmu", value_name = "INST=PATH")]
        fmus: Vec<FmuOverride>,
        /// Rename an instance's FMU variables to the file's names, e.g.
        /// plant=scenarios/maps/carsim.toml (repeatable; units come from the FMUs).
        #[arg(long = "map", value_name = "INST=MAP")]
        maps: Vec<FmuOverride>,
        /// Set every parameter of a parameter file (dynamics format, e.g. a calibration's
        /// params.toml) on an instance: plant=FILE.toml (repeatable; --set wins).
        #[arg(long = "params", value_name = "INST=FILE")]
        params: Vec<FmuOverride>,
        /// Override the stop time (s).
        #[arg(long)]
        stop: Option<f64>,
        /// Threads for the Jacobi scheme: 1 serial, N always N (default: automatic, serial
        /// unless the measured doStep times make threads pay).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Simulate one FMU (like fmpy simulate).
    Simulate {
        /// The FMU.
        fmu: PathBuf,
        /// The run directory.
        #[arg(long)]
        out: PathBuf,
        /// Input CSV: `time` first, then columns named like the FMU's inputs.
        #[arg(long)]
        input: Option<PathBuf>,
        /// Start time (default: the FMU's default experiment or 0).
        #[arg(long)]
        start: Option<f64>,
        /// Stop time (default: the FMU's default experiment or start + 1).
        #[arg(long)]
        stop: Option<f64>,
        /// Step size = output interval (default: default experiment or 0.001).
        #[arg(long)]
        step: Option<f64>,
        /// Set a parameter or start value: var=value (repeatable).
        #[arg(long = "set", value_name = "VAR=VALUE")]
        sets: Vec<Override>,
        /// Record the variables matching this pattern (repeatable; default: outputs).
        #[arg(long)]
        record: Vec<String>,
        /// Also write result.mcap.
        #[arg(long)]
        mcap: bool,
    },
    /// Show an FMU's model description: variables, units, capabilities.
    Info {
        /// The FMU.
        fmu: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Plot a run directory (yaw rate vs target, steering, pressures, speed) into PNGs and
    /// write report.md there.
    Report {
        /// The run directory (result.csv, summary.json).
        dir: PathBuf,
        /// Read the columns of an instance through a variable map (a result recorded with
        /// another tool's names), e.g. plant=scenarios/maps/carsim.toml (repeatable).
        #[arg(long = "map", value_name = "INST=MAP")]
        maps: Vec<FmuOverride>,
    },
    /// Check an FMU against the FMI 2.0 rules, and instantiate, initialise and free it
    /// once; exit code = number of problems.
    Validate {
        /// The FMU.
        fmu: PathBuf,
        /// Only the archive, the modelDescription and the binary's exports: load nothing.
        #[arg(long)]
        no_load: bool,
    },
    /// Write the trace sets of the reference plant: DIR/train/ (12 maneuvers) and
    /// DIR/validation/, each with CSV traces, system files and manifest.json. Another plant
    /// (CarSim) takes the reference plant's place with --fmu plant=CarSim.fmu
    /// --map plant=scenarios/maps/carsim.toml; the traces stay in our names and units.
    Traces {
        /// The output directory.
        #[arg(long)]
        out: PathBuf,
        /// The reference plant FMU: the system files' plant, whose units the traces are in.
        #[arg(long, default_value = "dist/reference.fmu")]
        reference: PathBuf,
        /// The driver FMU.
        #[arg(long, default_value = "dist/driver.fmu")]
        driver: PathBuf,
        /// Seed of the brake pulses, free-driving steering and noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Add seeded measurement noise to the observables.
        #[arg(long)]
        noise: bool,
        /// Only this maneuver (repeatable; default: all).
        #[arg(long)]
        only: Vec<String>,
        /// Load another FMU for an instance of the trace systems (plant or driver), e.g.
        /// plant=CarSim.fmu (its units are converted to the reference plant's).
        #[arg(long = "fmu", value_name = "INST=PATH")]
        fmus: Vec<FmuOverride>,
        /// Rename an instance's FMU variables to our names, e.g.
        /// plant=scenarios/maps/carsim.toml (as for `run`).
        #[arg(long = "map", value_name = "INST=MAP")]
        maps: Vec<FmuOverride>,
    },
    /// The closed-loop evaluation (issue 16): controllers x maneuvers x plants x road
    /// friction and the FMVSS 126 amplitude series, run in parallel; writes OUT/eval.json,
    /// OUT/table.md, OUT/table.csv, OUT/plots/ and the run directories OUT/runs/.
    Eval {
        /// The matrix (eval.toml; default: the committed scenarios/eval.toml, run from the
        /// repository's root).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The output directory.
        #[arg(long)]
        out: PathBuf,
        /// Parallel runs (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// No progress bar.
        #[arg(long)]
        no_progress: bool,
        /// Load another FMU for a plant of the matrix, by its id: e.g. reference=CarSim.fmu
        /// puts CarSim.fmu in the reference plant's place (repeatable; wins over the config's
        /// `fmu`).
        #[arg(long = "fmu", value_name = "PLANT=FMU")]
        fmus: Vec<FmuOverride>,
        /// The variable map of a plant's FMU, by plant id: e.g.
        /// reference=scenarios/maps/carsim.toml (repeatable; wins over the config's `map`).
        #[arg(long = "map", value_name = "PLANT=MAP")]
        maps: Vec<FmuOverride>,
    },
    /// Run many systems and parameter sweeps in parallel.
    Batch {
        /// System files.
        #[arg(required = true)]
        systems: Vec<PathBuf>,
        /// The directory that receives one run directory per run and batch.json.
        #[arg(long)]
        out: PathBuf,
        /// Sweep inst.var over n values from a to b: inst.var=a:b:n (repeatable: cartesian product).
        #[arg(long)]
        sweep: Vec<Sweep>,
        /// Override for every run: inst.var=value (repeatable).
        #[arg(long = "set", value_name = "INST.VAR=VALUE")]
        sets: Vec<Override>,
        /// Load another FMU for an instance in every run, e.g. plant=dist/reference.fmu.
        #[arg(long = "fmu", value_name = "INST=PATH")]
        fmus: Vec<FmuOverride>,
        /// Rename an instance's FMU variables to the files' names in every run (see `run`).
        #[arg(long = "map", value_name = "INST=MAP")]
        maps: Vec<FmuOverride>,
        /// Override the stop time (s).
        #[arg(long)]
        stop: Option<f64>,
        /// Parallel runs (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// No progress bar.
        #[arg(long)]
        no_progress: bool,
    },
}

/// Subcommands run by the `yawguard-learn` executable (DECISIONS.md 2).
const LEARN_COMMANDS: [&str; 2] = ["calibrate", "train"];

/// Runs `yawguard-learn ARGS...` from the directory of this executable (the way git and
/// cargo run their external subcommands).
fn forward_to_learn(args: &[std::ffi::OsString]) -> ExitCode {
    let exe = std::env::current_exe().ok();
    let learn = exe
        .as_deref()
        .and_then(|e| e.parent())
        .map(|d| d.join(format!("yawguard-learn{}", std::env::consts::EXE_SUFFIX)));
    let Some(learn) = learn.filter(|p| p.is_file()) else {
        eprintln!(
            "error: `yawguard {}` is run by yawguard-learn, which is not next to this executable; \
             build it with `cargo build --release -p learn`",
            args[0].to_string_lossy()
        );
        return ExitCode::from(2);
    };
    // Ctrl-C reaches both processes; yawguard-learn handles it (it stops and writes its best
    // result), so this one waits for it instead of exiting first
    let _ = ctrlc::set_handler(|| {});
    match std::process::Command::new(&learn).args(args).status() {
        Ok(s) => ExitCode::from(s.code().map_or(1, |c| c.clamp(0, 255) as u8)),
        Err(e) => {
            eprintln!("error: {}: {e}", learn.display());
            ExitCode::from(2)
        }
    }
}

fn main() -> ExitCode {
    let args: Vec<std::ffi::OsString> = std::env::args_os().skip(1).collect();
    if args
        .first()
        .is_some_and(|a| LEARN_COMMANDS.iter().any(|c| a == c))
    {
        return forward_to_learn(&args);
    }
    let cli = Cli::parse();
    match cli.command {
        Command::Run {
            system,
            out,
            sets,
            fmus,
            maps,
            params,
            stop,
            threads,
        } => {
            if let Err(e) = std::fs::create_dir_all(&out) {
                eprintln!("error: {}: {e}", out.display());
                return ExitCode::from(2);
            }
            let mut overrides = match system::params_overrides(&params) {
                Ok(o) => o,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            overrides.extend(sets);
            let opts = LoadOptions {
                overrides,
                stop,
                fmus,
                maps,
                ..Default::default()
            };
            let sys = match system::load(&system, &out, &opts) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            sim::print_warnings(&sys);
            finish_run(
                sim::run(
                    sys,
                    &RunOptions {
                        out_dir: out.clone(),
                        threads,
                        bare_names: false,
                    },
                ),
                &out,
            )
        }
        Command::Simulate {
            fmu,
            out,
            input,
            start,
            stop,
            step,
            sets,
            record,
            mcap,
        } => {
            if let Err(e) = std::fs::create_dir_all(&out) {
                eprintln!("error: {}: {e}", out.display());
                return ExitCode::from(2);
            }
            let opts = SimulateOptions {
                fmu,
                input,
                start,
                stop,
                step,
                sets,
                record: (!record.is_empty()).then_some(record),
                mcap,
                csv: true,
            };
            let sys = match simulate::build(&opts, &out) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            sim::print_warnings(&sys);
            finish_run(
                sim::run(
                    sys,
                    &RunOptions {
                        out_dir: out.clone(),
                        threads: Some(1),
                        bare_names: true,
                    },
                ),
                &out,
            )
        }
        Command::Info { fmu, json } => match master::fmu::read_model(&fmu) {
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(2)
            }
            Ok(m) => {
                print_info(&fmu, &m, json);
                ExitCode::SUCCESS
            }
        },
        Command::Report { dir, maps } => match maps
            .iter()
            .map(|m| {
                master::map::VarMap::load(&m.path)
                    .map(|v| (m.instance.clone(), v))
                    .map_err(anyhow::Error::msg)
            })
            .collect::<anyhow::Result<Vec<_>>>()
            .and_then(|maps| master::report::report_with(&dir, &maps))
        {
            Ok(files) => {
                for f in files {
                    println!("{}", f.display());
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("yawguard report: {e:#}");
                ExitCode::from(2)
            }
        },
        Command::Validate { fmu, no_load } => {
            let report = master::validate::validate_with(&fmu, !no_load);
            for m in &report.messages {
                println!("{}: the FMU logged: {m}", fmu.display());
            }
            let problems = report.problems;
            if problems.is_empty() {
                println!("{}: no problems found", fmu.display());
            } else {
                for p in &problems {
                    println!("{}: {p}", fmu.display());
                }
                println!("{} problem(s)", problems.len());
            }
            ExitCode::from(problems.len().min(255) as u8)
        }
        Command::Traces {
            out,
            reference,
            driver,
            seed,
            noise,
            only,
            fmus,
            maps,
        } => {
            let opts = master::traces::TracesOptions {
                out: out.clone(),
                reference,
                driver,
                seed,
                noise,
                only,
                fmus,
                maps,
            };
            match master::traces::generate(&opts) {
                Ok(()) => {
                    println!("traces written to {}", out.display());
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(if e.before_any_run { 2 } else { 1 })
                }
            }
        }
        Command::Eval {
            config,
            out,
            jobs,
            no_progress,
            fmus,
            maps,
        } => {
            let cfg = master::eval::Config::load(config.as_deref()).and_then(|mut c| {
                c.replace_plants(&fmus, &maps)?;
                Ok(c)
            });
            let cfg = match cfg {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            let opts = master::eval::EvalOptions {
                out: out.clone(),
                jobs,
                progress: !no_progress,
            };
            match master::eval::eval(&cfg, &opts) {
                Ok(r) => {
                    let failed = r.rows.iter().filter(|r| r.status == Status::Failed).count();
                    println!(
                        "{} runs ({} failed) in {:.0} s; see {}, {} and {}",
                        r.rows.len(),
                        failed,
                        r.wall_time_s,
                        out.join("table.md").display(),
                        out.join("table.csv").display(),
                        out.join("eval.json").display()
                    );
                    if failed > 0 {
                        print_eval_failures(&r.rows);
                        ExitCode::from(1)
                    } else {
                        ExitCode::SUCCESS
                    }
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(2)
                }
            }
        }
        Command::Batch {
            systems,
            out,
            sweep,
            sets,
            fmus,
            maps,
            stop,
            jobs,
            no_progress,
        } => {
            let mut planned = batch::plan(&systems, &sweep, &sets, &fmus, &out);
            for job in &mut planned {
                job.maps.clone_from(&maps);
            }
            let workers =
                jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            let results = batch::run_all(&planned, workers, stop, !no_progress);
            let failed = results
                .iter()
                .filter(|r| r.status == Status::Failed)
                .count();
            let _ = std::fs::create_dir_all(&out);
            if let Ok(text) = serde_json::to_string_pretty(&results) {
                let _ = std::fs::write(out.join("batch.json"), text + "\n");
            }
            println!(
                "{} runs: {} completed, {} stopped by fmi2Discard, {} failed; see {}",
                results.len(),
                results
                    .iter()
                    .filter(|r| r.status == Status::Completed)
                    .count(),
                results
                    .iter()
                    .filter(|r| r.status == Status::Discarded)
                    .count(),
                failed,
                out.join("batch.json").display()
            );
            if failed > 0 {
                ExitCode::from(1)
            } else {
                ExitCode::SUCCESS
            }
        }
    }
}

/// The reasons of an evaluation's failed runs, each once with the number of runs it
/// stopped and the first of them (a map that lacks a variable fails every run of its plant).
fn print_eval_failures(rows: &[master::eval::Row]) {
    let mut reasons: Vec<(String, usize, String)> = Vec::new();
    for r in rows.iter().filter(|r| r.status == Status::Failed) {
        let why = r.message.clone().unwrap_or_else(|| "no message".into());
        match reasons.iter_mut().find(|(w, _, _)| *w == why) {
            Some(x) => x.1 += 1,
            None => reasons.push((
                why,
                1,
                format!(
                    "plant {}, {}, {}, mu = {}",
                    r.plant, r.maneuver, r.controller, r.mu
                ),
            )),
        }
    }
    for (why, n, first) in reasons.iter().take(5) {
        let runs = if *n == 1 { "run" } else { "runs" };
        eprintln!("error: {n} {runs} failed (the first: {first}): {why}");
    }
    if reasons.len() > 5 {
        eprintln!(
            "error: and {} other reasons; see the rows' \"message\" in eval.json",
            reasons.len() - 5
        );
    }
}

fn finish_run(outcome: sim::Outcome, out: &std::path::Path) -> ExitCode {
    let s = &outcome.summary;
    match (&outcome.error, &s.status) {
        (Some(e), _) if s.rows == 0 => {
            // refused before anything ran (dlopen, fmi2Instantiate, initialisation)
            eprintln!("error: {e}");
            eprintln!("nothing ran; summary.json in {} says why", out.display());
            ExitCode::from(2)
        }
        (Some(e), _) => {
            eprintln!("error: {e}");
            eprintln!(
                "the run stopped at t = {} after {} steps; partial results in {}",
                s.final_time,
                s.steps,
                out.display()
            );
            ExitCode::from(1)
        }
        (None, Status::Discarded) => {
            eprintln!("note: {}", s.message.clone().unwrap_or_default());
            println!(
                "stopped early at t = {} after {} steps ({:.3} s wall); results in {}",
                s.final_time,
                s.steps,
                s.wall_time_s,
                out.display()
            );
            ExitCode::SUCCESS
        }
        (None, _) => {
            println!(
                "completed: t = {} after {} steps ({:.3} s wall); results in {}",
                s.final_time,
                s.steps,
                s.wall_time_s,
                out.display()
            );
            for (k, v) in &s.metrics {
                println!("  {k} = {v}");
            }
            ExitCode::SUCCESS
        }
    }
}

fn print_info(path: &std::path::Path, m: &Model, json: bool) {
    let cs = m.raw.coSimulation.as_ref();
    let (ds, dst, dh) = m.default_experiment();
    if json {
        let vars: Vec<_> = m
            .variables
            .iter()
            .map(|v| {
                serde_json::json!({
                    "name": v.name, "valueReference": v.vr, "type": v.ty.name(),
                    "causality": causality_name(v.causality),
                    "variability": variability_name(v.variability),
                    "start": v.start, "unit": v.unit, "description": v.description,
                })
            })
            .collect();
        let j = serde_json::json!({
            "fmu": path.display().to_string(),
            "modelName": m.model_name, "guid": m.guid, "modelIdentifier": m.model_identifier,
            "fmiVersion": "2.0", "generationTool": m.generation_tool(), "version": m.version(),
            "description": m.raw.description, "author": m.raw.author,
            "defaultExperiment": {"startTime": ds, "stopTime": dst, "stepSize": dh},
            "capabilities": cs.map(|c| serde_json::json!({
                "canHandleVariableCommunicationStepSize": c.canHandleVariableCommunicationStepSize,
                "canGetAndSetFMUstate": c.canGetAndSetFMUstate,
                "canSerializeFMUstate": c.canSerializeFMUstate,
                "providesDirectionalDerivative": c.providesDirectionalDerivative,
                "canBeInstantiatedOnlyOncePerProcess": c.canBeInstantiatedOnlyOncePerProcess,
                "needsExecutionTool": c.needsExecutionTool,
                "canInterpolateInputs": c.canInterpolateInputs,
                "maxOutputDerivativeOrder": c.maxOutputDerivativeOrder,
            })),
            "variables": vars,
        });
        println!("{}", serde_json::to_string_pretty(&j).unwrap_or_default());
        return;
    }
    println!("Model name      {}", m.model_name);
    println!("FMI version     2.0 (Co-Simulation)");
    println!("Model identifier {}", m.model_identifier);
    println!("GUID            {}", m.guid);
    if let Some(d) = &m.raw.description {
        println!("Description     {d}");
    }
    println!("Generation tool {}", m.generation_tool().unwrap_or("-"));
    println!("Version         {}", m.version().unwrap_or("-"));
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |x| x.to_string());
    println!(
        "Default experiment  start {}  stop {}  step {}",
        fmt(ds),
        fmt(dst),
        fmt(dh)
    );
    if let Some(c) = cs {
        let flag = |b: bool| if b { "yes" } else { "no" };
        println!("Capabilities");
        println!(
            "  canHandleVariableCommunicationStepSize {}",
            flag(c.canHandleVariableCommunicationStepSize)
        );
        println!(
            "  canGetAndSetFMUstate                   {}",
            flag(c.canGetAndSetFMUstate)
        );
        println!(
            "  canSerializeFMUstate                   {}",
            flag(c.canSerializeFMUstate)
        );
        println!(
            "  providesDirectionalDerivative          {}",
            flag(c.providesDirectionalDerivative)
        );
        println!(
            "  canBeInstantiatedOnlyOncePerProcess    {}",
            flag(c.canBeInstantiatedOnlyOncePerProcess)
        );
        println!(
            "  needsExecutionTool                     {}",
            flag(c.needsExecutionTool)
        );
    }
    println!();
    println!(
        "{:<32} {:>5} {:<8} {:<20} {:<11} {:<14} {:<10} Description",
        "Variable", "VR", "Type", "Causality", "Variability", "Start", "Unit"
    );
    for v in &m.variables {
        println!(
            "{:<32} {:>5} {:<8} {:<20} {:<11} {:<14} {:<10} {}",
            v.name,
            v.vr,
            v.ty.name(),
            causality_name(v.causality),
            variability_name(v.variability),
            v.start.clone().unwrap_or_default(),
            v.unit.clone().unwrap_or_default(),
            v.description.clone().unwrap_or_default()
        );
    }
}
