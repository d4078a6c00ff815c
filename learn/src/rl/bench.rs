//! Benchmarks of the environment (`yawguard-learn bench-env`): plant steps per second of the
//! vector environment stepped decision by decision (all environments in parallel per
//! decision, as a Python caller would step it), and of whole-episode roll-outs with policy
//! inference and sampling (as training runs them).

use super::config::TrainConfig;
use super::env::{EnvSetup, VecEnv, Vehicle};
use super::ppo::{Learner, PpoSettings};
use std::sync::Arc;
use std::time::Instant;

/// Runs `rounds` rounds of both measurements on `n` environments; a printable report.
pub fn env_throughput(
    cfg: &TrainConfig,
    n: usize,
    rounds: usize,
    threads: usize,
) -> anyhow::Result<String> {
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    pool.install(|| {
        let vehicle = Vehicle::load(cfg.env.params.as_deref())?;
        let setup = Arc::new(EnvSetup::new(
            cfg.env.clone(),
            cfg.reward.clone(),
            vehicle,
            cfg.stages[0].scenarios.clone(),
        ));
        let decisions = setup.decisions();
        let k = cfg.env.decision_steps;
        let mut venv = VecEnv::new(setup.clone(), n, cfg.seed);
        let mut step_rates = Vec::new();
        let mut roll_rates = Vec::new();
        let learner = Learner::new(
            PpoSettings::from_config(&cfg.ppo, cfg.env.p_max),
            cfg.ppo.learning_rate,
            cfg.seed,
        )?;
        let mut envs: Vec<_> = (0..n).map(|_| super::env::Env::new(setup.clone())).collect();
        for r in 0..rounds {
            venv.reset();
            let actions: Vec<[f64; 4]> = (0..n)
                .map(|i| [0.0, 0.0, 0.0, if i % 2 == 0 { 0.0 } else { 10.0 }])
                .collect();
            let t0 = Instant::now();
            for _ in 0..decisions {
                std::hint::black_box(venv.step(&actions));
            }
            step_rates.push((n * decisions * k) as f64 / t0.elapsed().as_secs_f64());
            let t0 = Instant::now();
            let b = learner.rollout(&mut envs, r as u64, false)?;
            roll_rates.push((b.rew.len() * k) as f64 / t0.elapsed().as_secs_f64());
        }
        let stat = |v: &mut Vec<f64>| {
            v.sort_by(|a, b| b.total_cmp(a));
            (v[0], v[v.len() / 2])
        };
        let (sb, sm) = stat(&mut step_rates);
        let (rb, rm) = stat(&mut roll_rates);
        Ok(format!(
            "plant {:?}, {n} environments, {threads} threads, {:.1} s episodes, decision every {k} steps\n\
             VecEnv::step (no policy): best {:.2} M plant steps/s, median {:.2}\n\
             roll-out with policy inference and sampling: best {:.2} M plant steps/s, median {:.2}",
            cfg.env.plant,
            cfg.env.episode_time,
            sb / 1e6,
            sm / 1e6,
            rb / 1e6,
            rm / 1e6
        ))
    })
}
