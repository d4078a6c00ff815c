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
//! # The horizon and the objective
//!
//! A stage may set its own window length and stride (`[[stage]] window`, `stride`): a
//! schedule can then grow the horizon from short windows, which restart from the measured
//! state and give a smooth objective, to whole traces, which are the validation's roll-out
//! itself and weigh the drift that short windows never see. Such a stage draws its own
//! seeded held-out share of its windows, and the best parameters so far are measured again
//! by it when it starts (and so when a stage changes the objective). `objective = "log"`
//! (for the whole config or one stage) minimises the mean logarithm of the window
//! losses instead of their mean (each window's gradient divided by its loss): every window's
//! relative improvement then counts the same, and a near-limit trace whose errors are ten
//! times larger no longer decides alone.
//!
//! # Early stopping and the result
//!
//! A seeded share (`holdout`) of the training windows is never trained on; after every epoch
//! the loss over them decides: the best parameters by held-out loss are the result, and a
//! stage ends after `patience` epochs without improvement. Without held-out windows (holdout
//! 0, or a share that rounds to none) the loss over all training windows decides. A stop
//! request (Ctrl-C in the command) ends the loop after the current batch and keeps the best
//! parameters too.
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

use crate::config::{Config, Objective};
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
    /// Its window length and stride \[samples\].
    pub window: (usize, usize),
    /// Its training and held-out window counts.
    pub windows: (usize, usize),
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
    /// Held-out loss after each epoch, by its stage's yardstick (its held-out windows, or its
    /// training windows when none are held out; the geometric mean under the log objective),
    /// so it may jump where a stage changes windows or objective.
    pub heldout_loss: Vec<f64>,
    /// Held-out loss of the start guess (the first stage's yardstick).
    pub heldout_start: f64,
    /// Held-out loss of the fitted set (the best one; the last stage's yardstick).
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

/// Training windows and the seeded share held out from them.
struct Split {
    window: (usize, usize),
    train: Vec<Window>,
    heldout: Vec<Window>,
}

impl Split {
    /// Training windows drawn per epoch.
    fn per_epoch(&self, cfg: &Config) -> usize {
        if cfg.windows_per_epoch == 0 {
            self.train.len()
        } else {
            cfg.windows_per_epoch.min(self.train.len())
        }
    }

    /// The loss that picks the result: over the held-out windows, or over the training
    /// windows when none are held out (holdout 0, or a share that rounds to none); with
    /// the log objective its geometric mean.
    fn select_loss(&self, p: &Params<f64>, traces: &[Trace], spec: &LossSpec, o: Objective) -> f64 {
        let ws = if self.heldout.is_empty() {
            &self.train
        } else {
            &self.heldout
        };
        match o {
            Objective::Mean => mean_loss(p, traces, ws, spec),
            Objective::Log => {
                let logs: Vec<f64> = ws
                    .par_iter()
                    .map(|w| {
                        window_loss(p, &traces[w.trace], w, spec)
                            .filter(|l| *l > 0.0)
                            .unwrap_or(DIVERGED_LOSS)
                            .ln()
                    })
                    .collect();
                (logs.iter().sum::<f64>() / logs.len().max(1) as f64).exp()
            }
        }
    }
}

/// The windows of length `window` and stride `stride` (and the config's long windows) of
/// `train`, shuffled by `rng` and split into training and held-out windows.
fn split(
    train: &[Trace],
    cfg: &Config,
    (window, stride, holdout): (usize, usize, f64),
    rng: &mut rand_chacha::ChaCha8Rng,
) -> Result<Split> {
    let mut all = windows(train, window, stride);
    if cfg.long_window > 0 {
        let stride = if cfg.long_stride == 0 {
            cfg.long_window
        } else {
            cfg.long_stride
        };
        all.extend(windows(train, cfg.long_window, stride));
    }
    if all.is_empty() {
        bail!(
            "no window of {window} samples fits in the training traces (shorter windows or longer traces)"
        );
    }
    all.shuffle(rng);
    let n_hold = ((all.len() as f64 * holdout).round() as usize).min(all.len() - 1);
    let mut heldout = all[..n_hold].to_vec();
    let mut train_ws = all[n_hold..].to_vec();
    heldout.sort();
    train_ws.sort();
    Ok(Split {
        window: (window, stride),
        train: train_ws,
        heldout,
    })
}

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
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(opts.seed);
    let global = split(train, cfg, (cfg.window, cfg.stride, cfg.holdout), &mut rng)?;
    // a stage with windows of its own splits them with a generator of its own, so the
    // stages that use the config's windows see the same random sequence either way
    let splits: Vec<Option<Split>> = cfg
        .stages
        .iter()
        .enumerate()
        .map(|(si, st)| {
            if !st.own_windows() {
                return Ok(None);
            }
            // a stage's windows longer than the traces are their whole lengths
            let longest = train.iter().map(|t| t.len()).max().unwrap_or(0);
            let window = st
                .window
                .unwrap_or(cfg.window)
                .min(longest.saturating_sub(1).max(1));
            // a stage's own window strides by itself; a stage with only its own held-out
            // share keeps the config's stride
            let stride = st.stride.unwrap_or(if st.window.is_some() {
                window
            } else {
                cfg.stride
            });
            let mut r =
                rand_chacha::ChaCha8Rng::seed_from_u64(opts.seed ^ (0x9e37_79b9 * (si as u64 + 1)));
            split(
                train,
                cfg,
                (window, stride, st.holdout.unwrap_or(cfg.holdout)),
                &mut r,
            )
            .with_context(|| format!("stage {} ({})", si + 1, st.name))
            .map(Some)
        })
        .collect::<Result<_>>()?;
    let split_of = |si: usize| splits[si].as_ref().unwrap_or(&global);
    let batch_of = |si: usize| cfg.stages[si].batch.unwrap_or(cfg.batch);
    let batches_of = |si: usize| split_of(si).per_epoch(cfg).div_ceil(batch_of(si));
    let total_batches: usize = cfg
        .stages
        .iter()
        .enumerate()
        .map(|(si, st)| st.epochs * batches_of(si))
        .sum();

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

    let objective_of = |si: usize| cfg.stages[si].objective.unwrap_or(cfg.objective);
    let select =
        |p: &Params<f64>, si: usize| split_of(si).select_loss(p, train, &spec, objective_of(si));
    let mut p = *start.params();
    let heldout_start = select(&p, 0);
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
            window: (0, 0),
            windows: (0, 0),
        };
        let sp = split_of(si);
        let objective = objective_of(si);
        if si > 0 && (!std::ptr::eq(sp, split_of(si - 1)) || objective != objective_of(si - 1)) {
            // other windows or objective, another yardstick: the best so far is measured by it
            best.0 = select(&best.1, si);
        }
        record.window = sp.window;
        record.windows = (sp.train.len(), sp.heldout.len());
        let batches_per_epoch = batches_of(si);
        let per_epoch = sp.per_epoch(cfg);
        p = best.1;
        let mut adam = Adam::new(free.clone(), &p);
        let lr0 = stage.lr.unwrap_or(cfg.lr);
        let steps = (stage.epochs * batches_per_epoch).max(1);
        let mut step_no = 0usize;
        let mut since_best = 0usize;
        for epoch in 0..stage.epochs {
            let mut order = sp.train.clone();
            order.shuffle(&mut rng);
            order.truncate(per_epoch);
            let (mut sum, mut count) = (0.0, 0usize);
            for batch in order.chunks(batch_of(si)) {
                let results: Vec<Option<(f64, Vec<f64>)>> = batch
                    .par_iter()
                    .map(|w| window_gradient(&p, &free, &train[w.trace], w, &spec))
                    .collect();
                let mut g = vec![0.0; free.len()];
                let (mut bl, mut bn) = (0.0, 0usize);
                for r in results {
                    match r {
                        Some((l, gi)) if l > 0.0 && gi.iter().all(|v| v.is_finite()) => {
                            bl += l;
                            bn += 1;
                            // d ln l = dl / l
                            let w = match objective {
                                Objective::Mean => 1.0,
                                Objective::Log => 1.0 / l,
                            };
                            for (a, b) in g.iter_mut().zip(&gi) {
                                *a += w * b;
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
            let hl = select(&p, si);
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
        mean_loss(start.params(), train, &global.train, &spec),
        mean_loss(&best.1, train, &global.train, &spec),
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
        windows: (global.train.len(), global.heldout.len()),
        diverged,
        spread: spec.spread,
        wall_time_s: t0.elapsed().as_secs_f64(),
    })
}
