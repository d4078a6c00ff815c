//! `yawguard-learn`: the learning commands of yawguard (the master forwards `yawguard train`
//! here, DECISIONS.md 2).
//!
//! ```text
//! yawguard-learn train --config train.toml --out OUT [--resume] [--no-progress]
//! yawguard-learn bench-env [--envs N] [--seconds S] [--plant vehicle7|reference] [--threads N]
//! yawguard-learn flags [--params FILE] [--plant INST] [--driver INST] [--baseline INST --vehicle-file F]
//! yawguard-learn policy-act --policy policy.json --input obs.csv
//! ```

use anyhow::Result;
use clap::{Parser, Subcommand};
use learn::rl::config::{PlantKind, TrainConfig};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "yawguard-learn",
    version,
    about = "yawguard learning: RL training of the brake policy"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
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
    },
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> Result<()> {
    match Cli::parse().cmd {
        Cmd::Train {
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
        Cmd::Flags {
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
        Cmd::PolicyAct { policy, input } => {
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
        Cmd::BenchEnv {
            envs,
            seconds,
            rounds,
            plant,
            threads,
            config,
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
            let r = learn::rl::bench::env_throughput(&cfg, envs, rounds, threads)?;
            println!("{r}");
            Ok(())
        }
    }
}
