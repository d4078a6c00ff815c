//! The calibration loop: seeded windows and mini-batches, exact window gradients in
//! parallel, Adam inside the physical bounds, a cosine learning-rate schedule per stage, early
//! stopping on held-out training windows, the staged schedule of the config.
//!
//! # Optimiser
//!
//! Adam works on normalised coordinates z_i = p_i / s_i with s_i = max(|p_i,start|, 5 % of
//! the bound range), so one step size suits parameters of any unit; after each step the
//! parameters are projected onto their `PARAM_INFO` bounds (and Adam's moments of a clipped
//! coordinate are kept: the projection is the standard projected-Adam step). Each stage
//! restarts Adam on its own free set, from the best parameters so far, with its step
//! decaying from `lr` to `lr * lr_final` (cosine) over the stage's batches.
//!
//! # Early stopping and the result
//!
//! A seeded share (`holdout`) of the training windows is never trained on; after every epoch
//! the loss over them decides: the best parameters by held-out loss are the result, and a
//! stage ends after `patience` epochs without improvement. A stop request (Ctrl-C in the
//! command) ends the loop after the current batch and keeps the best parameters too.
//!
//! # Determinism
//!
//! Every random choice comes from ChaCha8 seeded with the run's seed. Window gradients run
//! in parallel (rayon) but are collected in window order and summed sequentially, so the
//! result does not depend on the thread count or scheduling: the same seed gives the same
//! parameter file, bit for bit, with any number of threads.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use dynamics::{ParameterSet, Params, N_PARAMS, PARAM_INFO};
use indicatif::{ProgressBar, ProgressStyle};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rayon::prelude::*;

use crate::config::Config;
use crate::data::{spreads, Trace};
use crate::rollout::{window_gradient, window_loss, windows, LossSpec, Window};

/// Run options that are not part of the config file.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// Seed of the held-out split, the shuffling and the window sampling.
    pub seed: u64,
    /// Worker threads (default: all cores).
    pub threads: Option<usize>,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// Set to true to stop after the current batch (keeping the best parameters).
    pub stop: Option<Arc<AtomicBool>>,
}

/// What one stage did.
#[derive(Clone, Debug, serde::Serialize)]
pub struct StageRecord {
    /// Stage name.
    pub name: String,
    /// Names of its free parameters.
    pub free: Vec<String>,
    /// Epochs run (fewer than planned after early stopping or a stop request).
    pub epochs: usize,
    /// Whether early stopping ended it.
    pub early_stopped: bool,
}

/// The result of [`calibrate`].
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The start guess.
    pub start: ParameterSet,
    /// The fitted set (the best by held-out loss; its freeze mask: free = fitted in some stage).
    pub fitted: ParameterSet,
    /// Mean training loss of each epoch (over its batches).
    pub train_loss: Vec<f64>,
    /// Held-out loss after each epoch.
    pub heldout_loss: Vec<f64>,
    /// Held-out loss of the start guess.
    pub heldout_start: f64,
    /// Held-out loss of the fitted set (the best one).
    pub heldout_fitted: f64,
    /// Mean loss over every training window (the full-batch objective) at the start guess
    /// and at the fitted set.
    pub train_objective: (f64, f64),
    /// Epochs run in all.
    pub epochs: usize,
    /// The stages.
    pub stages: Vec<StageRecord>,
    /// Whether a stop request ended the run.
    pub interrupted: bool,
    /// Training and held-out window counts.
    pub windows: (usize, usize),
    /// Window roll-outs that diverged (left out of their batch).
    pub diverged: usize,
    /// Loss normalisation (standard deviation of each observable in the training set).
    pub spread: [f64; crate::data::NOBS],
    /// Wall time of the loop \[s\].
    pub wall_time_s: f64,
}

/// Adam in normalised coordinates with projection onto the bounds.
struct Adam {
    idx: Vec<usize>,
    scale: Vec<f64>,
    m: Vec<f64>,
    v: Vec<f64>,
    t: i32,
}

impl Adam {
    const B1: f64 = 0.9;
    const B2: f64 = 0.999;
    const EPS: f64 = 1e-8;

    fn new(idx: Vec<usize>, start: &Params<f64>) -> Adam {
        let scale = idx
            .iter()
            .map(|&i| {
                let info = &PARAM_INFO[i];
                start.v[i].abs().max(0.05 * (info.max - info.min))
            })
            .collect();
        let n = idx.len();
        Adam {
            idx,
            scale,
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
        }
    }

    /// One step of size `lr` along gradient `g` (d loss / d p, free order).
    fn step(&mut self, p: &mut Params<f64>, g: &[f64], lr: f64) {
        self.t += 1;
        let c1 = 1.0 - Self::B1.powi(self.t);
        let c2 = 1.0 - Self::B2.powi(self.t);
        for (k, &i) in self.idx.iter().enumerate() {
            let gz = g[k] * self.scale[k];
            self.m[k] = Self::B1 * self.m[k] + (1.0 - Self::B1) * gz;
            self.v[k] = Self::B2 * self.v[k] + (1.0 - Self::B2) * gz * gz;
            let dz = lr * (self.m[k] / c1) / ((self.v[k] / c2).sqrt() + Self::EPS);
            let info = &PARAM_INFO[i];
            p.v[i] = (p.v[i] - dz * self.scale[k]).clamp(info.min, info.max);
        }
    }
}

/// Mean loss over `ws` at `p` (f64 roll-outs in parallel, summed in order); diverged windows
/// count with the given penalty.
fn mean_loss(p: &Params<f64>, traces: &[Trace], ws: &[Window], spec: &LossSpec) -> f64 {
    if ws.is_empty() {
        return f64::NAN;
    }
    let losses: Vec<f64> = ws
        .par_iter()
        .map(|w| window_loss(p, &traces[w.trace], w, spec).unwrap_or(DIVERGED_LOSS))
        .collect();
    losses.iter().sum::<f64>() / ws.len() as f64
}

/// Loss a diverged held-out window counts with (far above any finite fit).
const DIVERGED_LOSS: f64 = 1e3;

/// Fits the parameters to the training traces `train` as `cfg` says (see the module doc).
pub fn calibrate(train: &[Trace], cfg: &Config, opts: &Options) -> Result<Outcome> {
    cfg.check()?;
    let start = cfg.start_set()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .context("starting the worker threads")?;
    pool.install(|| run(train, cfg, opts, start))
}

fn run(train: &[Trace], cfg: &Config, opts: &Options, start: ParameterSet) -> Result<Outcome> {
    let t0 = Instant::now();
    let spec = LossSpec {
        weights: cfg.weights()?,
        spread: spreads(train),
    };
    let mut all = windows(train, cfg.window, cfg.stride);
    if cfg.long_window > 0 {
        let stride = if cfg.long_stride == 0 {
            cfg.long_window
        } else {
            cfg.long_stride
        };
        all.extend(windows(train, cfg.long_window, stride));
    }
    if all.len() < 2 {
        bail!(
            "{} window(s) of {} samples in the training traces: need at least 2 (shorter windows or longer traces)",
            all.len(),
            cfg.window
        );
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(opts.seed);
    all.shuffle(&mut rng);
    let n_hold = ((all.len() as f64 * cfg.holdout).round() as usize).min(all.len() - 1);
    let mut heldout: Vec<Window> = all[..n_hold].to_vec();
    let mut train_ws: Vec<Window> = all[n_hold..].to_vec();
    heldout.sort();
    train_ws.sort();
    let per_epoch = if cfg.windows_per_epoch == 0 {
        train_ws.len()
    } else {
        cfg.windows_per_epoch.min(train_ws.len())
    };
    let batches_per_epoch = per_epoch.div_ceil(cfg.batch);
    let total_batches: usize =
        cfg.stages.iter().map(|s| s.epochs).sum::<usize>() * batches_per_epoch;

    let bar = if opts.progress {
        let b = ProgressBar::new(total_batches as u64);
        b.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} batches, ETA {eta} {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        b
    } else {
        ProgressBar::hidden()
    };

    let mut p = *start.params();
    let heldout_start = mean_loss(&p, train, &heldout, &spec);
    let mut best = (heldout_start, p);
    let mut train_loss = Vec::new();
    let mut heldout_loss = Vec::new();
    let mut stages = Vec::new();
    let mut diverged = 0usize;
    let mut interrupted = false;
    let stop = || opts.stop.as_ref().is_some_and(|s| s.load(Ordering::SeqCst));

    'stages: for (si, stage) in cfg.stages.iter().enumerate() {
        let free = cfg.free_in(stage);
        let mut record = StageRecord {
            name: stage.name.clone(),
            free: free
                .iter()
                .map(|&i| PARAM_INFO[i].name.to_string())
                .collect(),
            epochs: 0,
            early_stopped: false,
        };
        p = best.1;
        let mut adam = Adam::new(free.clone(), &p);
        let lr0 = stage.lr.unwrap_or(cfg.lr);
        let steps = (stage.epochs * batches_per_epoch).max(1);
        let mut step_no = 0usize;
        let mut since_best = 0usize;
        for epoch in 0..stage.epochs {
            let mut order = train_ws.clone();
            order.shuffle(&mut rng);
            order.truncate(per_epoch);
            let (mut sum, mut count) = (0.0, 0usize);
            for batch in order.chunks(cfg.batch) {
                let results: Vec<Option<(f64, Vec<f64>)>> = batch
                    .par_iter()
                    .map(|w| window_gradient(&p, &free, &train[w.trace], w, &spec))
                    .collect();
                let mut g = vec![0.0; free.len()];
                let (mut bl, mut bn) = (0.0, 0usize);
                for r in results {
                    match r {
                        Some((l, gi)) if gi.iter().all(|v| v.is_finite()) => {
                            bl += l;
                            bn += 1;
                            for (a, b) in g.iter_mut().zip(&gi) {
                                *a += b;
                            }
                        }
                        _ => diverged += 1,
                    }
                }
                let frac = step_no as f64 / steps as f64;
                let lr = lr0
                    * (cfg.lr_final
                        + (1.0 - cfg.lr_final) * 0.5 * (1.0 + (std::f64::consts::PI * frac).cos()));
                step_no += 1;
                if bn > 0 {
                    for v in &mut g {
                        *v /= bn as f64;
                    }
                    adam.step(&mut p, &g, lr);
                    sum += bl / bn as f64;
                    count += 1;
                }
                bar.inc(1);
                if stop() {
                    interrupted = true;
                    break;
                }
            }
            let tl = if count > 0 {
                sum / count as f64
            } else {
                f64::NAN
            };
            let hl = mean_loss(&p, train, &heldout, &spec);
            train_loss.push(tl);
            heldout_loss.push(hl);
            record.epochs = epoch + 1;
            if hl < best.0 {
                best = (hl, p);
                since_best = 0;
            } else {
                since_best += 1;
            }
            bar.set_message(format!(
                "stage {}/{} '{}' epoch {}: loss {tl:.4}, held-out {hl:.4} (best {:.4})",
                si + 1,
                cfg.stages.len(),
                stage.name,
                epoch + 1,
                best.0
            ));
            if interrupted {
                stages.push(record);
                break 'stages;
            }
            if since_best >= cfg.patience {
                record.early_stopped = true;
                // the rest of this stage's batches will not run
                bar.inc(((stage.epochs - epoch - 1) * batches_per_epoch) as u64);
                break;
            }
        }
        stages.push(record);
    }
    bar.finish_and_clear();
    let train_objective = (
        mean_loss(start.params(), train, &train_ws, &spec),
        mean_loss(&best.1, train, &train_ws, &spec),
    );

    let ever = cfg.ever_free();
    let mut fitted = start.clone();
    fitted.vehicle = format!("{} (calibrated by yawguard-learn)", start.vehicle);
    for i in 0..N_PARAMS {
        fitted
            .set(i, best.1.v[i])
            .with_context(|| format!("fitted {}", PARAM_INFO[i].name))?;
        fitted.set_frozen(PARAM_INFO[i].name, !ever[i])?;
    }
    Ok(Outcome {
        start,
        fitted,
        epochs: train_loss.len(),
        train_loss,
        heldout_loss,
        heldout_start,
        heldout_fitted: best.0,
        train_objective,
        stages,
        interrupted,
        windows: (train_ws.len(), heldout.len()),
        diverged,
        spread: spec.spread,
        wall_time_s: t0.elapsed().as_secs_f64(),
    })
}
