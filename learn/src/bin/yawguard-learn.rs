//! `yawguard-learn`: the learning commands of yawguard (the master forwards `yawguard
//! calibrate ...` and `yawguard train ...` here, DECISIONS.md 2).
//!
//! ```text
//! yawguard-learn calibrate --traces DIR --out OUT [--config calib.toml] [--epochs N] [--seed S] [--threads N]
//! yawguard-learn train --config train.toml --out OUT [--resume] [--no-progress]
//! yawguard-learn bench-env [--envs N] [--seconds S] [--rounds R] [--plant vehicle7|reference] [--threads N] [--decision-steps 10,1] [--no-rollout]
//! yawguard-learn flags [--params FILE] [--plant INST] [--driver INST] [--baseline INST --vehicle-file F]
//! yawguard-learn policy-act --policy policy.json --input obs.csv
//! ```

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use learn::calibrate::{calibrate, Options};
use learn::config::Config;
use learn::data::{read_set, REPORT_KEYS, YAW_RATE};
use learn::output::{validate, write_outputs};
use learn::rl::config::{PlantKind, TrainConfig};

#[derive(Parser)]
#[command(
    name = "yawguard-learn",
    version,
    about = "yawguard learning: calibration of Vehicle7 and RL training of the brake policy"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Fit Vehicle7's parameters to a trace set (DIR/train, DIR/validation) and write
    /// OUT/params.toml, report.json, loss.png and validation_<trace>.png.
    Calibrate {
        /// The trace set (as `yawguard traces` writes it, or mapped by the config's [columns]).
        #[arg(long)]
        traces: PathBuf,
        /// The output directory.
        #[arg(long)]
        out: PathBuf,
        /// The config file (TOML; default: the built-in defaults).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Total epochs, distributed over the stages in proportion to the config's.
        #[arg(long)]
        epochs: Option<usize>,
        /// Seed of the held-out split, the shuffling and the sampling.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// No progress bar.
        #[arg(long)]
        no_progress: bool,
    },
    /// Train the brake policy with the three-stage curriculum (PPO).
    Train {
        /// Training configuration (TOML); without it, the built-in defaults.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Output directory (policy.json, policy.safetensors, curves/, checkpoint/, ...).
        #[arg(long)]
        out: PathBuf,
        /// Continue from OUT/checkpoint.
        #[arg(long)]
        resume: bool,
        /// No progress bar.
        #[arg(long)]
        no_progress: bool,
        /// Override the seed of the configuration.
        #[arg(long)]
        seed: Option<u64>,
        /// Override the thread count of the configuration (0: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Print the `yawguard run --set` flags that give a system the training vehicle: every
    /// Vehicle7 parameter for the plant7 instance, the vehicle's linear handling for the
    /// driver's target yaw rate, and its constants for the baseline.
    Flags {
        /// Vehicle7 parameter file; without it, the nominal mapping of the reference vehicle
        /// (the training default).
        #[arg(long)]
        params: Option<PathBuf>,
        /// plant7 instance name ("" to leave out).
        #[arg(long, default_value = "plant")]
        plant: String,
        /// driver instance name ("" to leave out).
        #[arg(long, default_value = "driver")]
        driver: String,
        /// baseline instance name ("" to leave out; needs --vehicle-file).
        #[arg(long, default_value = "")]
        baseline: String,
        /// Where to write the vehicle's parameter file for the baseline's `vehicle_file`.
        #[arg(long)]
        vehicle_file: Option<PathBuf>,
    },
    /// Evaluate an exported policy on observations (CSV with a column per observation
    /// name); prints CSV with the four pressures per row.
    PolicyAct {
        /// policy.json.
        #[arg(long)]
        policy: PathBuf,
        /// Observations.
        #[arg(long)]
        input: PathBuf,
    },
    /// Measure the vector environment's throughput (plant steps per second).
    BenchEnv {
        /// Number of environments.
        #[arg(long, default_value_t = 256)]
        envs: usize,
        /// Simulated seconds per environment per round.
        #[arg(long, default_value_t = 9.0)]
        seconds: f64,
        /// Rounds (the fastest and the median are printed).
        #[arg(long, default_value_t = 5)]
        rounds: usize,
        /// Plant.
        #[arg(long, default_value = "vehicle7")]
        plant: String,
        /// Threads (0: all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Training configuration to take the environment from.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Action periods k to measure, plant steps per decision (default: the config's).
        #[arg(long, value_delimiter = ',')]
        decision_steps: Vec<usize>,
        /// Measure `VecEnv::step` only (no roll-out with the policy).
        #[arg(long)]
        no_rollout: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Calibrate {
            traces,
            out,
            config,
            epochs,
            seed,
            threads,
            no_progress,
        } => match run_calibrate(traces, out, config, epochs, seed, threads, !no_progress) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("yawguard calibrate: {e:#}");
                ExitCode::from(2)
            }
        },
        other => match run_rl(other) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e:#}");
                ExitCode::from(1)
            }
        },
    }
}

/// User + system CPU time of this process \[s\] from /proc/self/stat (Linux; `None` elsewhere).
fn process_cpu_time() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    // fields after the parenthesised command name; utime and stime are fields 14 and 15
    let rest = s.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn run_calibrate(
    traces: PathBuf,
    out: PathBuf,
    config: Option<PathBuf>,
    epochs: Option<usize>,
    seed: u64,
    threads: Option<usize>,
    progress: bool,
) -> Result<()> {
    let t0 = Instant::now();
    let mut cfg = match &config {
        Some(p) => Config::load(p)?,
        None => Config::default(),
    };
    if let Some(n) = epochs {
        if n == 0 {
            anyhow::bail!("--epochs must be at least 1");
        }
        cfg.scale_epochs(n);
    }
    if threads == Some(0) {
        anyhow::bail!("--threads must be at least 1");
    }
    let fitted = cfg.fitted_defaults();
    if !fitted.is_empty() {
        eprintln!(
            "warning: the config's `frozen` list replaces the default one, so these are fitted: \
             {} (name them in `frozen` to keep them fixed)",
            fitted.join(", ")
        );
    }
    let set = read_set(&traces, &cfg.columns)?;
    let overlap = set.overlap();
    if !overlap.is_empty() {
        eprintln!(
            "warning: validation traces also in the training set (not unseen): {}",
            overlap.join(", ")
        );
    }
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || {
            if stop.swap(true, Ordering::SeqCst) {
                eprintln!("\nsecond interrupt: exiting without writing results");
                std::process::exit(130);
            }
            eprintln!("\ninterrupt: finishing the batch, then writing the best parameters so far (Ctrl-C again to abort)");
        })
        .context("installing the Ctrl-C handler")?;
    }
    let n_threads =
        threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let opts = Options {
        seed,
        threads: Some(n_threads),
        progress,
        stop: Some(stop),
    };
    eprintln!(
        "calibrating on {} training traces ({} validation), {} threads, seed {seed}",
        set.train.len(),
        set.validation.len(),
        n_threads
    );
    let outcome = calibrate(&set.train, &cfg, &opts)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(n_threads)
        .build()?;
    let validation = pool.install(|| {
        validate(
            &set.validation,
            outcome.start.params(),
            outcome.fitted.params(),
        )
    });
    let wall = t0.elapsed().as_secs_f64();
    let mut files = write_outputs(
        &out,
        &outcome,
        &validation,
        &set.validation,
        &cfg,
        seed,
        n_threads,
        wall,
    )?;
    if let Some(cpu) = process_cpu_time() {
        // the machine may be shared: CPU time beside wall time (report.json "cpu_time_s")
        let report = out.join("report.json");
        let mut doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report)?)?;
        doc["cpu_time_s"] = serde_json::json!(cpu);
        std::fs::write(&report, serde_json::to_string_pretty(&doc)? + "\n")?;
        files.dedup();
    }
    let (key, f) = REPORT_KEYS[YAW_RATE];
    println!(
        "{} epochs in {wall:.1} s{}; held-out loss {:.4} -> {:.4}",
        outcome.epochs,
        if outcome.interrupted {
            " (interrupted)"
        } else {
            ""
        },
        outcome.heldout_start,
        outcome
            .heldout_loss
            .iter()
            .copied()
            .fold(outcome.heldout_start, f64::min)
    );
    println!("validation {key}: start -> fitted");
    for v in &validation {
        println!(
            "  {:32} {:8.3} -> {:8.3}",
            v.name,
            v.before[YAW_RATE] * f,
            v.after[YAW_RATE] * f
        );
    }
    for f in files {
        println!("{}", f.display());
    }
    Ok(())
}

/// The RL commands (train, flags, policy-act, bench-env).
fn run_rl(cmd: Command) -> Result<()> {
    match cmd {
        Command::Train {
            config,
            out,
            resume,
            no_progress,
            seed,
            threads,
        } => {
            let mut cfg = match &config {
                Some(p) => TrainConfig::load(p)?,
                None => TrainConfig::default(),
            };
            if let Some(s) = seed {
                cfg.seed = s;
            }
            if let Some(t) = threads {
                cfg.threads = t;
            }
            learn::rl::train::install_ctrl_c();
            let opts = learn::rl::train::TrainOptions {
                resume,
                progress: !no_progress,
                max_iterations: None,
            };
            let s = learn::rl::train::train(&cfg, &out, &opts)?;
            for st in &s.stages {
                println!(
                    "{}: {} iterations, {}, eval RMSE {:.2} deg/s {:?}",
                    st.name,
                    st.iterations,
                    if st.promoted {
                        "promoted"
                    } else {
                        "budget reached"
                    },
                    st.eval_rmse,
                    st.eval_rmse_by_scenario
                );
            }
            println!(
                "{} iterations, {:.1} M plant steps, {:.0} s wall, {:.2} M plant steps/s; policy: {}{}",
                s.iterations,
                s.plant_steps as f64 / 1e6,
                s.wall_s,
                s.plant_steps_per_s / 1e6,
                s.policy.display(),
                if s.finished { "" } else { " (stopped early; --resume continues)" }
            );
            Ok(())
        }
        Command::Flags {
            params,
            plant,
            driver,
            baseline,
            vehicle_file,
        } => {
            let v = learn::rl::env::Vehicle::load(params.as_deref())?;
            let file = match (&vehicle_file, baseline.is_empty()) {
                (Some(f), _) => {
                    v.set.save(f).map_err(|e| anyhow::anyhow!("{e}"))?;
                    std::path::absolute(f)?
                }
                (None, true) => PathBuf::new(),
                (None, false) => anyhow::bail!("--baseline needs --vehicle-file FILE"),
            };
            println!(
                "{}",
                learn::rl::flags(&v, &plant, &driver, &baseline, &file).join(" ")
            );
            Ok(())
        }
        Command::PolicyAct { policy, input } => {
            let p = control::policy::Policy::load(&policy)?;
            let text = std::fs::read_to_string(&input)
                .map_err(|e| anyhow::anyhow!("{}: {e}", input.display()))?;
            print!(
                "{}",
                learn::rl::act_csv(&p, &text)
                    .map_err(|e| anyhow::anyhow!("{}: {e}", input.display()))?
            );
            Ok(())
        }
        Command::BenchEnv {
            envs,
            seconds,
            rounds,
            plant,
            threads,
            config,
            decision_steps,
            no_rollout,
        } => {
            let mut cfg = match &config {
                Some(p) => TrainConfig::load(p)?,
                None => TrainConfig::default(),
            };
            cfg.env.plant = match plant.as_str() {
                "vehicle7" => PlantKind::Vehicle7,
                "reference" => PlantKind::Reference,
                p => anyhow::bail!("--plant {p}: expected vehicle7 or reference"),
            };
            cfg.env.episode_time = seconds;
            let r = learn::rl::bench::env_throughput(
                &cfg,
                envs,
                rounds,
                threads,
                &decision_steps,
                !no_rollout,
            )?;
            println!("{r}");
            Ok(())
        }
        Command::Calibrate { .. } => unreachable!("main runs calibrate"),
    }
}
