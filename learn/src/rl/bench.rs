//! Benchmarks of the environment (`yawguard-learn bench-env`): plant steps and env steps
//! (decisions) per second of the vector environment stepped decision by decision (all
//! environments in parallel per decision, as a Python caller would step it), and of
//! whole-episode roll-outs with policy inference and sampling (as training runs them), for
//! each action period k asked for.

use super::config::TrainConfig;
use super::env::{Env, EnvSetup, VecEnv, Vehicle};
use super::ppo::{Learner, PpoSettings};
use std::sync::Arc;
use std::time::Instant;

/// Best and median of a set of rates.
fn best_median(v: &mut [f64]) -> (f64, f64) {
    v.sort_by(|a, b| b.total_cmp(a));
    (v[0], v[v.len() / 2])
}

/// Runs `rounds` rounds of both measurements (of `VecEnv::step` alone if not `rollout`) on
/// `n` environments, once for every action period in `ks` (plant steps per decision; empty:
/// the config's), each round one episode of every environment; a printable report.
pub fn env_throughput(
    cfg: &TrainConfig,
    n: usize,
    rounds: usize,
    threads: usize,
    ks: &[usize],
    rollout: bool,
) -> anyhow::Result<String> {
    anyhow::ensure!(
        n > 0 && rounds > 0,
        "at least one environment and one round"
    );
    anyhow::ensure!(
        ks.iter().all(|&k| k > 0),
        "decision steps must be at least 1"
    );
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let ks = if ks.is_empty() {
        vec![cfg.env.decision_steps]
    } else {
        ks.to_vec()
    };
    let vehicle = Vehicle::load(cfg.env.params.as_deref())?;
    let mut out = format!(
        "plant {:?}, {n} environments, {threads} threads, {:.1} s episodes, {rounds} rounds",
        cfg.env.plant, cfg.env.episode_time
    );
    for k in ks {
        let mut cfg = cfg.clone();
        cfg.env.decision_steps = k;
        let setup = Arc::new(EnvSetup::new(
            cfg.env.clone(),
            cfg.reward.clone(),
            vehicle.clone(),
            cfg.stages[0].scenarios.clone(),
        ));
        let (mut step, mut roll) = pool.install(|| measure(&cfg, &setup, n, rounds, rollout))?;
        let kf = k as f64;
        let line = |what: &str, rates: &mut Vec<f64>| {
            let (b, m) = best_median(rates);
            format!(
                "\nk = {k}: {what}: best {:.3} M plant steps/s, median {:.3} = best {:.3} M env \
                 steps/s, median {:.3}",
                b / 1e6,
                m / 1e6,
                b / kf / 1e6,
                m / kf / 1e6
            )
        };
        out += &line("VecEnv::step (no policy)", &mut step);
        if rollout {
            out += &line("roll-out with policy inference and sampling", &mut roll);
        }
    }
    Ok(out)
}

/// Plant steps per second of `VecEnv::step` and of the roll-out (if `rollout`), one entry
/// per round.
fn measure(
    cfg: &TrainConfig,
    setup: &Arc<EnvSetup>,
    n: usize,
    rounds: usize,
    rollout: bool,
) -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
    let ticks = setup.ticks();
    let decisions = setup.decisions();
    let mut venv = VecEnv::new(setup.clone(), n, cfg.seed);
    let learner = Learner::new(
        PpoSettings::from_config(&cfg.ppo, cfg.env.p_max),
        cfg.ppo.learning_rate,
        cfg.seed,
    )?;
    let mut envs: Vec<_> = (0..n).map(|_| Env::new(setup.clone())).collect();
    // half the cars brake one wheel a little (python/bench/bench_env.py does the same)
    let actions: Vec<[f64; 4]> = (0..n)
        .map(|i| [0.0, 0.0, 0.0, if i % 2 == 0 { 0.0 } else { 10.0 }])
        .collect();
    let (mut step_rates, mut roll_rates) = (Vec::new(), Vec::new());
    for r in 0..rounds {
        venv.reset();
        let t0 = Instant::now();
        for _ in 0..decisions {
            std::hint::black_box(venv.step(&actions));
        }
        step_rates.push((n * ticks) as f64 / t0.elapsed().as_secs_f64());
        if !rollout {
            continue;
        }
        let t0 = Instant::now();
        let b = learner.rollout(&mut envs, r as u64, false)?;
        // every environment plays one whole episode
        let plant_steps = b.rew.len() / decisions * ticks;
        roll_rates.push(plant_steps as f64 / t0.elapsed().as_secs_f64());
    }
    Ok((step_rates, roll_rates))
}
