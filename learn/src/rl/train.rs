//! The curriculum trainer behind `yawguard train --config train.toml --out OUT`.
//!
//! Stages run in order, each from the previous stage's networks, optimiser state and
//! observation statistics. A stage ends when its deterministic evaluation (the mean action,
//! no noise, a fixed set of episodes of the stage's mix) reaches a yaw-rate RMSE of at most
//! `promote_rmse_deg_s` after `min_iterations`, or at `max_iterations` (the step budget).
//!
//! Writes into OUT:
//!
//! - `policy.json` + `policy.safetensors`: the final policy (`control::policy` format);
//! - `stages/<stage>/policy.{json,safetensors}`: the policy at the end of each stage;
//! - `curves/<stage>.csv` (and `.png` where plotting is available): one row per iteration;
//! - `checkpoint/learner.safetensors` + `checkpoint/state.json`: everything a resumed run
//!   needs (weights, Adam moments, learning rate, observation statistics, position in the
//!   curriculum, curves); `--resume` continues from it and gives the same result as an
//!   uninterrupted run (roll-out and minibatch seeds derive from the iteration number);
//! - `summary.json`: stages, iterations, promotion, evaluation RMSE per scenario, wall time,
//!   plant steps and throughput;
//! - `config.toml`: the configuration used.
//!
//! Ctrl-C finishes the current iteration, writes the checkpoint and the policy, and returns.

use super::config::{NoiseConfig, TrainConfig};
use super::env::{mix_seed, Env, EnvSetup, Vehicle};
use super::ppo::{Learner, PpoSettings, RunningStats, UpdateStats};
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Set by the Ctrl-C handler; the trainer stops after the current iteration.
pub static STOP: AtomicBool = AtomicBool::new(false);

/// Installs the Ctrl-C handler (once per process; later calls do nothing).
pub fn install_ctrl_c() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| {
            if STOP.swap(true, Ordering::SeqCst) {
                eprintln!("\nsecond Ctrl-C: exiting without saving");
                std::process::exit(130);
            }
            eprintln!("\nCtrl-C: saving after this iteration (again to quit at once)");
        });
    });
}

/// Options of a training run besides the configuration.
#[derive(Debug, Clone, Default)]
pub struct TrainOptions {
    /// Continue from OUT/checkpoint.
    pub resume: bool,
    /// Show a progress bar.
    pub progress: bool,
    /// Stop (as with Ctrl-C) after this many iterations in this invocation (tests).
    pub max_iterations: Option<usize>,
}

/// One row of a learning curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurveRow {
    /// Iteration within the stage.
    pub iteration: usize,
    /// Iteration over the whole run.
    pub global_iteration: usize,
    /// Plant steps so far (whole run).
    pub plant_steps: u64,
    /// Wall time so far \[s\].
    pub wall_s: f64,
    /// Plant steps per second of this iteration (roll-out and update).
    pub steps_per_s: f64,
    /// Mean episode return.
    pub mean_return: f64,
    /// Mean training-episode yaw-rate RMSE [deg/s] (stochastic policy, noise).
    pub train_rmse: f64,
    /// Deterministic evaluation RMSE [deg/s] (None when not evaluated).
    pub eval_rmse: Option<f64>,
    /// Wall time of the roll-out \[s\].
    pub rollout_s: f64,
    /// Wall time of the PPO update \[s\].
    pub update_s: f64,
    /// Update statistics.
    pub update: UpdateStats,
}

/// How a stage went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct StageResult {
    /// Stage name.
    pub name: String,
    /// Iterations run.
    pub iterations: usize,
    /// Promoted by the RMSE criterion (false: the budget ran out).
    pub promoted: bool,
    /// Last evaluation: mean RMSE [deg/s].
    pub eval_rmse: f64,
    /// Last evaluation per scenario kind: mean RMSE [deg/s].
    pub eval_rmse_by_scenario: BTreeMap<String, f64>,
    /// Wall time of the stage \[s\].
    pub wall_s: f64,
}

/// The trainer's position and history (checkpoint/state.json).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TrainState {
    /// Current stage.
    pub stage: usize,
    /// Iterations done in the current stage.
    pub stage_iteration: usize,
    /// Iterations done in the run.
    pub global_iteration: usize,
    /// Plant steps so far.
    pub plant_steps: u64,
    /// Wall time so far \[s\].
    pub wall_s: f64,
    /// Learning rate.
    pub lr: f64,
    /// Adam steps.
    pub adam_steps: u64,
    /// Observation statistics.
    pub obs_stats: Option<RunningStats>,
    /// Return statistics (value normalisation).
    pub ret_stats: Option<RunningStats>,
    /// Curves per stage.
    pub curves: Vec<Vec<CurveRow>>,
    /// Finished stages.
    pub stages: Vec<StageResult>,
    /// Last evaluation of the current stage (mean RMSE, per scenario).
    pub last_eval: Option<(f64, BTreeMap<String, f64>)>,
    /// Wall time of the current stage so far \[s\].
    pub stage_wall_s: f64,
    /// The run is complete.
    pub finished: bool,
}

/// What [`train`] returns (and writes to summary.json).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainSummary {
    /// Per stage.
    pub stages: Vec<StageResult>,
    /// Iterations over the run.
    pub iterations: usize,
    /// Plant steps over the run.
    pub plant_steps: u64,
    /// Wall time \[s\] (over all invocations of a resumed run).
    pub wall_s: f64,
    /// Plant steps per second of wall time.
    pub plant_steps_per_s: f64,
    /// All stages done (false: stopped by Ctrl-C or the iteration limit).
    pub finished: bool,
    /// The exported policy.
    pub policy: PathBuf,
}

fn write_atomic(path: &Path, data: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, data).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

fn save_checkpoint(dir: &Path, learner: &Learner, state: &TrainState) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let tensors = learner.tensors()?;
    let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = tensors
        .into_iter()
        .map(|(k, (s, d))| (k, s, d.iter().flat_map(|x| x.to_le_bytes()).collect()))
        .collect();
    let views = bytes
        .iter()
        .map(|(k, s, b)| {
            safetensors::tensor::TensorView::new(safetensors::Dtype::F64, s.clone(), b)
                .map(|v| (k.clone(), v))
        })
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|e| anyhow::anyhow!("checkpoint tensors: {e}"))?;
    let data =
        safetensors::serialize(views, None).map_err(|e| anyhow::anyhow!("checkpoint: {e}"))?;
    write_atomic(&dir.join("learner.safetensors"), &data)?;
    write_atomic(
        &dir.join("state.json"),
        serde_json::to_string_pretty(state)?.as_bytes(),
    )
}

fn load_checkpoint(dir: &Path, learner: &mut Learner) -> Result<TrainState> {
    let sp = dir.join("state.json");
    let state: TrainState = serde_json::from_str(
        &std::fs::read_to_string(&sp).with_context(|| format!("reading {}", sp.display()))?,
    )
    .with_context(|| format!("parsing {}", sp.display()))?;
    let tp = dir.join("learner.safetensors");
    let bytes = std::fs::read(&tp).with_context(|| format!("reading {}", tp.display()))?;
    let st = safetensors::SafeTensors::deserialize(&bytes)
        .map_err(|e| anyhow::anyhow!("{}: {e}", tp.display()))?;
    let mut map = BTreeMap::new();
    for (name, view) in st.tensors() {
        if view.dtype() != safetensors::Dtype::F64 {
            anyhow::bail!("{}: tensor '{name}' is not F64", tp.display());
        }
        let data: Vec<f64> = view
            .data()
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect();
        map.insert(name, (view.shape().to_vec(), data));
    }
    learner
        .load_tensors(&map)
        .with_context(|| format!("restoring {}", tp.display()))?;
    learner.lr = state.lr;
    learner.adam_steps = state.adam_steps;
    if let Some(s) = &state.obs_stats {
        learner.obs_stats = s.clone();
    }
    if let Some(s) = &state.ret_stats {
        learner.ret_stats = s.clone();
    }
    Ok(state)
}

fn write_curve(dir: &Path, name: &str, rows: &[CurveRow]) -> Result<()> {
    std::fs::create_dir_all(dir)?;
    let mut text = String::from(
        "iteration,global_iteration,plant_steps,wall_s,steps_per_s,mean_return,\
         train_rmse_deg_s,eval_rmse_deg_s,learning_rate,kl,entropy,policy_loss,value_loss,\
         clip_fraction,rollout_s,update_s\n",
    );
    let f = |v: f64| {
        if v.is_finite() {
            format!("{v}")
        } else {
            String::new()
        }
    };
    for r in rows {
        let u = &r.update;
        text += &format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.iteration,
            r.global_iteration,
            r.plant_steps,
            f(r.wall_s),
            f(r.steps_per_s),
            f(r.mean_return),
            f(r.train_rmse),
            r.eval_rmse.map_or(String::new(), f),
            f(u.lr),
            f(u.kl),
            f(u.entropy),
            f(u.policy_loss),
            f(u.value_loss),
            f(u.clip_frac),
            f(r.rollout_s),
            f(r.update_s)
        );
    }
    let path = dir.join(format!("{name}.csv"));
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    super::plot::learning_curve(&dir.join(format!("{name}.png")), name, rows)?;
    Ok(())
}

/// Mean deterministic-evaluation RMSE of `learner` on `n` fixed episodes of `setup`, overall
/// and per scenario kind.
pub fn evaluate(
    learner: &Learner,
    setup: &Arc<EnvSetup>,
    n: usize,
    seed: u64,
) -> Result<(f64, BTreeMap<String, f64>)> {
    let mut envs: Vec<Env> = (0..n)
        .map(|_| {
            let mut e = Env::new(setup.clone());
            e.set_noise(NoiseConfig::none());
            e
        })
        .collect();
    let b = learner.rollout(&mut envs, seed, true)?;
    let mean = b.episodes.iter().map(|e| e.1).sum::<f64>() / b.episodes.len().max(1) as f64;
    let mut by: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    for e in &b.episodes {
        let k = by
            .entry(setup.scenarios[e.2].name().to_string())
            .or_default();
        k.0 += e.1;
        k.1 += 1;
    }
    Ok((
        mean,
        by.into_iter()
            .map(|(k, (s, c))| (k, s / c as f64))
            .collect(),
    ))
}

/// Runs (or resumes) the curriculum of `cfg` into `out`.
pub fn train(cfg: &TrainConfig, out: &Path, opts: &TrainOptions) -> Result<TrainSummary> {
    cfg.check()?;
    let threads = if cfg.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        cfg.threads
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("building the thread pool")?;
    pool.install(|| train_in_pool(cfg, out, opts))
}

fn train_in_pool(cfg: &TrainConfig, out: &Path, opts: &TrainOptions) -> Result<TrainSummary> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let vehicle = Vehicle::load(cfg.env.params.as_deref())?;
    let vehicle_name = vehicle.name(cfg.env.plant);
    let decision_period = cfg.env.step * cfg.env.decision_steps as f64;
    let settings = PpoSettings::from_config(&cfg.ppo, cfg.env.p_max);
    let mut learner = Learner::new(settings, cfg.ppo.learning_rate, cfg.seed)?;
    let ckpt = out.join("checkpoint");
    let mut state = if opts.resume {
        if !ckpt.join("state.json").exists() {
            anyhow::bail!(
                "--resume: no checkpoint in {} (start without --resume)",
                ckpt.display()
            );
        }
        load_checkpoint(&ckpt, &mut learner)?
    } else {
        TrainState {
            lr: cfg.ppo.learning_rate,
            ..TrainState::default()
        }
    };
    std::fs::write(out.join("config.toml"), toml::to_string(cfg)?)?;
    let total_its: usize = cfg.stages.iter().map(|s| s.max_iterations).sum();
    let bar = if opts.progress {
        let b = indicatif::ProgressBar::new(total_its as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} it {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let done_before: usize = cfg
        .stages
        .iter()
        .take(state.stage)
        .map(|s| s.max_iterations)
        .sum();
    bar.set_position((done_before + state.stage_iteration) as u64);
    let run_start = Instant::now();
    let wall0 = state.wall_s;
    let mut its_this_call = 0usize;
    let mut stopped = false;
    while state.stage < cfg.stages.len() && !state.finished {
        let stage = &cfg.stages[state.stage];
        let stage_start = Instant::now();
        let stage_wall0 = state.stage_wall_s;
        let setup = Arc::new(EnvSetup::new(
            cfg.env.clone(),
            cfg.reward.clone(),
            vehicle.clone(),
            stage.scenarios.clone(),
        ));
        let mut envs: Vec<Env> = (0..cfg.ppo.num_envs)
            .map(|_| Env::new(setup.clone()))
            .collect();
        let eval_seed = mix_seed(cfg.seed, state.stage as u64, 0xe7a1);
        if state.curves.len() <= state.stage {
            state.curves.resize(state.stage + 1, Vec::new());
        }
        // first iteration of the run: observation statistics from a roll-out of the initial
        // policy, so the first update does not see raw speeds
        if state.global_iteration == 0 && state.obs_stats.is_none() {
            let b = learner.rollout(&mut envs, mix_seed(cfg.seed, u64::MAX, 0x57a7), false)?;
            learner.obs_stats = RunningStats::new(control::policy::OBS_DIM);
            learner.update_stats(&b);
            state.obs_stats = Some(learner.obs_stats.clone());
        }
        let mut promoted = false;
        while state.stage_iteration < stage.max_iterations {
            if STOP.load(Ordering::SeqCst)
                || opts.max_iterations.is_some_and(|m| its_this_call >= m)
            {
                stopped = true;
                break;
            }
            let t0 = Instant::now();
            let seed = mix_seed(cfg.seed, state.global_iteration as u64, 0x7011);
            let batch = learner.rollout(&mut envs, seed, false)?;
            let rollout_s = t0.elapsed().as_secs_f64();
            let upd = learner.update(&batch, seed)?;
            let update_s = t0.elapsed().as_secs_f64() - rollout_s;
            learner.update_stats(&batch);
            state.stage_iteration += 1;
            state.global_iteration += 1;
            its_this_call += 1;
            let steps = (batch.rew.len() * cfg.env.decision_steps) as u64;
            state.plant_steps += steps;
            let n_ep = batch.episodes.len().max(1) as f64;
            let mean_return = batch.episodes.iter().map(|e| e.0).sum::<f64>() / n_ep;
            let train_rmse = batch.episodes.iter().map(|e| e.1).sum::<f64>() / n_ep;
            let mut eval_rmse = None;
            let last = state.stage_iteration == stage.max_iterations;
            if state.stage_iteration % cfg.ppo.eval_every == 0 || last {
                let ev = evaluate(&learner, &setup, cfg.ppo.eval_episodes, eval_seed)?;
                eval_rmse = Some(ev.0);
                let rmse = ev.0;
                state.last_eval = Some(ev);
                if state.stage_iteration >= stage.min_iterations && rmse <= stage.promote_rmse_deg_s
                {
                    promoted = true;
                }
            }
            let dt = t0.elapsed().as_secs_f64();
            state.wall_s = wall0 + run_start.elapsed().as_secs_f64();
            state.stage_wall_s = stage_wall0 + stage_start.elapsed().as_secs_f64();
            state.lr = learner.lr;
            state.adam_steps = learner.adam_steps;
            state.obs_stats = Some(learner.obs_stats.clone());
            state.ret_stats = Some(learner.ret_stats.clone());
            state.curves[state.stage].push(CurveRow {
                iteration: state.stage_iteration,
                global_iteration: state.global_iteration,
                plant_steps: state.plant_steps,
                wall_s: state.wall_s,
                steps_per_s: steps as f64 / dt,
                mean_return,
                train_rmse,
                eval_rmse,
                rollout_s,
                update_s,
                update: upd,
            });
            bar.inc(1);
            let ev = state.last_eval.as_ref().map_or(f64::NAN, |e| e.0);
            bar.set_message(format!(
                "{} | {:.2} M steps/s | return {:.1} | RMSE {:.2} (eval {:.2}) deg/s | lr {:.1e}",
                stage.name,
                steps as f64 / dt / 1e6,
                mean_return,
                train_rmse,
                ev,
                learner.lr
            ));
            if promoted {
                break;
            }
            if state.stage_iteration % cfg.ppo.checkpoint_every == 0 {
                write_curve(&out.join("curves"), &stage.name, &state.curves[state.stage])?;
                save_checkpoint(&ckpt, &learner, &state)?;
            }
        }
        write_curve(&out.join("curves"), &stage.name, &state.curves[state.stage])?;
        if stopped {
            break;
        }
        // stage done
        let (ev, by) = state.last_eval.clone().unwrap_or_default();
        state.stages.push(StageResult {
            name: stage.name.clone(),
            iterations: state.stage_iteration,
            promoted,
            eval_rmse: ev,
            eval_rmse_by_scenario: by,
            wall_s: state.stage_wall_s,
        });
        let sdir = out.join("stages").join(&stage.name);
        std::fs::create_dir_all(&sdir)?;
        let mut pol = learner.policy(&vehicle_name, decision_period)?;
        pol.training =
            serde_json::json!({ "stage": stage.name, "iterations": state.stage_iteration });
        pol.save(&sdir, "policy")
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        bar.println(format!(
            "stage {} done after {} iterations ({}), eval RMSE {:.2} deg/s",
            stage.name,
            state.stage_iteration,
            if promoted { "promoted" } else { "budget" },
            ev
        ));
        state.stage += 1;
        state.stage_iteration = 0;
        state.stage_wall_s = 0.0;
        state.last_eval = None;
        if state.stage == cfg.stages.len() {
            state.finished = true;
        }
    }
    state.wall_s = wall0 + run_start.elapsed().as_secs_f64();
    save_checkpoint(&ckpt, &learner, &state)?;
    bar.finish_and_clear();
    let mut pol = learner.policy(&vehicle_name, decision_period)?;
    pol.training = serde_json::json!({
        "seed": cfg.seed,
        "plant": cfg.env.plant,
        "iterations": state.global_iteration,
        "plant_steps": state.plant_steps,
        "stages": state.stages,
        "finished": state.finished,
        "reward": cfg.reward,
    });
    let policy = pol
        .save(out, "policy")
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let summary = TrainSummary {
        stages: state.stages.clone(),
        iterations: state.global_iteration,
        plant_steps: state.plant_steps,
        wall_s: state.wall_s,
        plant_steps_per_s: state.plant_steps as f64 / state.wall_s.max(1e-9),
        finished: state.finished,
        policy,
    };
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    Ok(summary)
}
