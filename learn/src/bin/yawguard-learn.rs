//! `yawguard-learn`: the learning commands of yawguard (`yawguard calibrate ...` forwards
//! here). `calibrate` fits Vehicle7 to a trace set; see the learn crate's documentation.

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

#[derive(Parser)]
#[command(
    name = "yawguard-learn",
    version,
    about = "Calibration (and learning) for yawguard"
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
