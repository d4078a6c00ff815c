//! PPO (Schulman et al. 2017, arXiv:1707.06347) on candle: a Gaussian MLP policy with a
//! state-independent log standard deviation, an MLP value function, GAE (Schulman et al.
//! 2016), the clipped surrogate objective, an entropy bonus, global gradient-norm clipping,
//! Adam with the learning rate adapted to the measured KL divergence (divide by 1.5 above
//! twice the desired KL, multiply by 1.5 below half of it, per minibatch, as rsl_rl does),
//! and running observation normalisation that is frozen during a roll-out and saved with the
//! policy.
//!
//! Roll-outs do not use candle: the current weights are exported to a
//! [`control::policy::Policy`] (the inference code the FMU runs) and every environment plays
//! its whole episode on its own rayon task, so sampling costs a few microseconds per
//! decision and the actions trained on are the deployed network's to the last bit. candle
//! computes values, log-probabilities, losses and gradients in f64 for the update.

use super::env::{mix_seed, normal};
use candle_core::{DType, Device, Tensor, Var};
use control::policy::{Activation, Dense, Mlp, Policy, ACT_DIM, OBS_DIM};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::collections::BTreeMap;

/// Tensors by name: (shape, values), for checkpoints.
pub type NamedTensors = BTreeMap<String, (Vec<usize>, Vec<f64>)>;

/// ln(2 pi).
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// Anything PPO can train on: an episodic task with the policy's observation and action
/// vectors (the vehicle environment, or a toy task in tests).
pub trait Episodic: Send {
    /// Starts an episode drawn with `seed`; the first observation.
    fn reset(&mut self, seed: u64) -> [f64; OBS_DIM];
    /// One decision with pressures `p` \[bar\]: next observation, reward, episode over.
    fn step(&mut self, p: &[f64; ACT_DIM]) -> ([f64; OBS_DIM], f64, bool);
    /// Decisions per episode (fixed: episodes end at a time limit).
    fn horizon(&self) -> usize;
    /// A figure of merit of the finished episode (the vehicle's yaw-rate RMSE), and which
    /// scenario of the mix it was.
    fn score(&self) -> (f64, usize) {
        (0.0, 0)
    }
}

impl Episodic for super::env::Env {
    fn reset(&mut self, seed: u64) -> [f64; OBS_DIM] {
        super::env::Env::reset(self, seed)
    }
    fn step(&mut self, p: &[f64; ACT_DIM]) -> ([f64; OBS_DIM], f64, bool) {
        let r = super::env::Env::step(self, p);
        (r.obs, r.reward, r.done)
    }
    fn horizon(&self) -> usize {
        self.setup().decisions()
    }
    fn score(&self) -> (f64, usize) {
        let s = self.stats();
        (s.rmse_deg_s, s.scenario)
    }
}

/// Running mean and variance of the observations (parallel merge of batch moments).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunningStats {
    /// Mean per entry.
    pub mean: Vec<f64>,
    /// Variance per entry.
    pub var: Vec<f64>,
    /// Number of samples merged (a small prior count to start).
    pub count: f64,
}

impl RunningStats {
    /// Zero mean, unit variance, prior count 1e-4.
    pub fn new(n: usize) -> Self {
        RunningStats {
            mean: vec![0.0; n],
            var: vec![1.0; n],
            count: 1e-4,
        }
    }

    /// Merges a batch of observations (one entry per column).
    pub fn update(&mut self, batch: &[[f64; OBS_DIM]]) {
        for j in 0..self.mean.len() {
            let col: Vec<f64> = batch.iter().map(|o| o[j]).collect();
            self.merge(j, &col);
        }
        self.count += batch.len() as f64;
    }

    /// Merges a batch of scalars (a one-entry statistic).
    pub fn update_values(&mut self, v: &[f64]) {
        self.merge(0, v);
        self.count += v.len() as f64;
    }

    /// Merges the moments of `col` into entry `j` (the count is advanced by the caller).
    fn merge(&mut self, j: usize, col: &[f64]) {
        if col.is_empty() {
            return;
        }
        let n = col.len() as f64;
        let m = col.iter().sum::<f64>() / n;
        let v = col.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
        let total = self.count + n;
        let d = m - self.mean[j];
        self.mean[j] += d * n / total;
        self.var[j] = (self.var[j] * self.count + v * n + d * d * self.count * n / total) / total;
    }

    /// The standard deviations the policy divides by (at least 1e-3 of the unit).
    pub fn std(&self) -> Vec<f64> {
        self.var.iter().map(|v| v.sqrt().max(1e-3)).collect()
    }
}

/// Settings of the learner (from `PpoConfig` or a test).
#[derive(Debug, Clone, PartialEq)]
pub struct PpoSettings {
    /// Hidden layer sizes.
    pub hidden: Vec<usize>,
    /// Activation of the hidden layers.
    pub activation: Activation,
    /// Discount.
    pub gamma: f64,
    /// GAE lambda.
    pub lambda: f64,
    /// Ratio clip.
    pub clip: f64,
    /// Entropy bonus.
    pub entropy_coef: f64,
    /// Value loss weight.
    pub value_coef: f64,
    /// Epochs per batch.
    pub epochs: usize,
    /// Minibatch size.
    pub minibatch: usize,
    /// Desired KL.
    pub desired_kl: f64,
    /// Learning-rate bounds.
    pub lr_min: f64,
    /// Upper learning-rate bound.
    pub lr_max: f64,
    /// Gradient-norm clip.
    pub max_grad_norm: f64,
    /// Initial log std.
    pub init_log_std: f64,
    /// Initial output bias of the policy.
    pub init_action_bias: f64,
    /// Observation clip.
    pub obs_clip: f64,
    /// Pressure range per wheel \[bar\].
    pub p_max: f64,
}

impl PpoSettings {
    /// From the training configuration.
    pub fn from_config(c: &super::config::PpoConfig, p_max: f64) -> Self {
        PpoSettings {
            hidden: c.hidden.clone(),
            activation: c.activation,
            gamma: c.gamma,
            lambda: c.lambda,
            clip: c.clip,
            entropy_coef: c.entropy_coef,
            value_coef: c.value_coef,
            epochs: c.epochs,
            minibatch: c.minibatch,
            desired_kl: c.desired_kl,
            lr_min: c.lr_min,
            lr_max: c.lr_max,
            max_grad_norm: c.max_grad_norm,
            init_log_std: c.init_log_std,
            init_action_bias: c.init_action_bias,
            obs_clip: c.obs_clip,
            p_max,
        }
    }
}

fn ce(e: candle_core::Error) -> anyhow::Error {
    anyhow::anyhow!("candle: {e}")
}

/// One dense layer's variables.
#[derive(Debug, Clone)]
struct Layer {
    w: Var,
    b: Var,
}

/// An MLP of candle variables (tanh hidden layers, linear output).
#[derive(Debug, Clone)]
struct Net {
    layers: Vec<Layer>,
    activation: Activation,
}

impl Net {
    fn new(
        sizes: &[usize],
        activation: Activation,
        out_gain: f64,
        out_bias: f64,
        rng: &mut ChaCha8Rng,
    ) -> anyhow::Result<Net> {
        let dev = Device::Cpu;
        let mut layers = Vec::new();
        for i in 0..sizes.len() - 1 {
            let (n_in, n_out) = (sizes[i], sizes[i + 1]);
            let last = i + 2 == sizes.len();
            // uniform with variance gain^2 / n_in: He scaling (sqrt 2) for hidden layers,
            // out_gain for the output (small for the policy: actions start near the bias)
            let gain = if last { out_gain } else { 2f64.sqrt() };
            let a = gain * (3.0 / n_in as f64).sqrt();
            let w: Vec<f64> = (0..n_in * n_out)
                .map(|_| a * (2.0 * rng.random::<f64>() - 1.0))
                .collect();
            let b = vec![if last { out_bias } else { 0.0 }; n_out];
            layers.push(Layer {
                w: Var::from_vec(w, (n_out, n_in), &dev).map_err(ce)?,
                b: Var::from_vec(b, n_out, &dev).map_err(ce)?,
            });
        }
        Ok(Net { layers, activation })
    }

    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let mut h = x.clone();
        let n = self.layers.len();
        for (i, l) in self.layers.iter().enumerate() {
            h = h
                .matmul(&l.w.as_tensor().t()?)?
                .broadcast_add(l.b.as_tensor())?;
            if i + 1 < n {
                h = match self.activation {
                    Activation::Tanh => h.tanh()?,
                    Activation::Relu => h.relu()?,
                };
            }
        }
        Ok(h)
    }

    fn vars(&self) -> Vec<Var> {
        self.layers
            .iter()
            .flat_map(|l| [l.w.clone(), l.b.clone()])
            .collect()
    }

    fn to_mlp(&self) -> anyhow::Result<Mlp> {
        let mut layers = Vec::new();
        for l in &self.layers {
            let (n_out, n_in) = l.w.as_tensor().dims2().map_err(ce)?;
            layers.push(Dense {
                inputs: n_in,
                outputs: n_out,
                weight: l
                    .w
                    .as_tensor()
                    .flatten_all()
                    .and_then(|t| t.to_vec1())
                    .map_err(ce)?,
                bias: l.b.as_tensor().to_vec1().map_err(ce)?,
            });
        }
        Ok(Mlp {
            layers,
            activation: self.activation,
        })
    }
}

/// Adam's moments for one variable.
#[derive(Debug, Clone)]
struct Moments {
    m: Tensor,
    v: Tensor,
}

/// The learner: networks, optimiser state, observation statistics, learning rate.
#[derive(Debug, Clone)]
pub struct Learner {
    /// Settings.
    pub settings: PpoSettings,
    policy: Net,
    log_std: Var,
    value: Net,
    moments: Vec<Moments>,
    /// Adam steps taken.
    pub adam_steps: u64,
    /// Current learning rate.
    pub lr: f64,
    /// Observation statistics.
    pub obs_stats: RunningStats,
    /// Statistics of the returns: the value network predicts normalised returns
    /// ((G - mean) / std, "value normalisation"), so the value loss and its gradient do not
    /// scale with the reward and do not crowd the policy's out of the global norm clip.
    pub ret_stats: RunningStats,
}

/// One roll-out: N environments, one whole episode each, flattened env-major.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    /// Environments.
    pub n_envs: usize,
    /// Decisions per episode.
    pub horizon: usize,
    /// Normalised observations (n_envs * horizon * OBS_DIM).
    pub obs: Vec<f64>,
    /// Raw observations (for the statistics).
    pub raw_obs: Vec<[f64; OBS_DIM]>,
    /// Sampled unscaled actions (n * ACT_DIM).
    pub act: Vec<f64>,
    /// Policy means at sampling (n * ACT_DIM).
    pub mean: Vec<f64>,
    /// Log-probabilities at sampling.
    pub logp: Vec<f64>,
    /// Rewards.
    pub rew: Vec<f64>,
    /// Normalised observation after the last step, per environment.
    pub final_obs: Vec<f64>,
    /// Per-episode (return, score, scenario).
    pub episodes: Vec<(f64, f64, usize)>,
}

/// Statistics of one update.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct UpdateStats {
    /// Mean policy loss.
    pub policy_loss: f64,
    /// Mean value loss.
    pub value_loss: f64,
    /// Policy entropy.
    pub entropy: f64,
    /// Mean KL of the minibatches.
    pub kl: f64,
    /// Share of clipped ratios.
    pub clip_frac: f64,
    /// Learning rate after the update.
    pub lr: f64,
}

impl Learner {
    /// A fresh learner with weights drawn from `seed`.
    pub fn new(settings: PpoSettings, lr: f64, seed: u64) -> anyhow::Result<Learner> {
        let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, 0x5eed, 0));
        let mut sizes = vec![OBS_DIM];
        sizes.extend(&settings.hidden);
        let mut psizes = sizes.clone();
        psizes.push(ACT_DIM);
        let mut vsizes = sizes;
        vsizes.push(1);
        let act = settings.activation;
        let policy = Net::new(&psizes, act, 0.01, settings.init_action_bias, &mut rng)?;
        let value = Net::new(&vsizes, act, 1.0, 0.0, &mut rng)?;
        let log_std = Var::from_vec(vec![settings.init_log_std; ACT_DIM], ACT_DIM, &Device::Cpu)
            .map_err(ce)?;
        let mut l = Learner {
            settings,
            policy,
            log_std,
            value,
            moments: Vec::new(),
            adam_steps: 0,
            lr,
            obs_stats: RunningStats::new(OBS_DIM),
            ret_stats: RunningStats::new(1),
        };
        l.moments = l
            .vars()
            .iter()
            .map(|v| {
                let z = v.as_tensor().zeros_like()?;
                Ok(Moments { m: z.clone(), v: z })
            })
            .collect::<candle_core::Result<_>>()
            .map_err(ce)?;
        Ok(l)
    }

    fn vars(&self) -> Vec<Var> {
        let mut v = self.policy.vars();
        v.push(self.log_std.clone());
        v.extend(self.value.vars());
        v
    }

    /// The current log standard deviations.
    pub fn log_std(&self) -> anyhow::Result<[f64; ACT_DIM]> {
        let v: Vec<f64> = self.log_std.as_tensor().to_vec1().map_err(ce)?;
        Ok(std::array::from_fn(|i| v[i]))
    }

    /// The deterministic policy as an exportable [`Policy`] (current weights and statistics).
    pub fn policy(&self, vehicle: &str, decision_period: f64) -> anyhow::Result<Policy> {
        let std = self.obs_stats.std();
        Policy::new(
            self.policy.to_mlp()?,
            std::array::from_fn(|i| self.obs_stats.mean[i]),
            std::array::from_fn(|i| std[i]),
            self.settings.obs_clip,
            [0.0; ACT_DIM],
            [self.settings.p_max; ACT_DIM],
            vehicle.to_string(),
            decision_period,
        )
        .map_err(|e| anyhow::anyhow!("{e}"))
    }

    /// Values (in return units) of normalised observations (rows of OBS_DIM).
    pub fn values(&self, obs: &[f64]) -> anyhow::Result<Vec<f64>> {
        let (m, sd) = (self.ret_stats.mean[0], self.ret_stats.std()[0]);
        Ok(self
            .raw_values(obs)?
            .into_iter()
            .map(|v| v * sd + m)
            .collect())
    }

    /// The value network's normalised outputs.
    fn raw_values(&self, obs: &[f64]) -> anyhow::Result<Vec<f64>> {
        let n = obs.len() / OBS_DIM;
        let mut out = Vec::with_capacity(n);
        for chunk in obs.chunks(OBS_DIM * 16384) {
            let m = chunk.len() / OBS_DIM;
            let x = Tensor::from_slice(chunk, (m, OBS_DIM), &Device::Cpu).map_err(ce)?;
            let v = self
                .value
                .forward(&x)
                .and_then(|t| t.flatten_all()?.to_vec1::<f64>())
                .map_err(ce)?;
            out.extend(v);
        }
        Ok(out)
    }

    /// Plays one episode in each task with the current policy, in parallel; environment i
    /// is reset with `mix_seed(seed, i, 0)` and samples with its own stream. With
    /// `deterministic`, the mean action is taken (evaluation).
    pub fn rollout<E: Episodic>(
        &self,
        tasks: &mut [E],
        seed: u64,
        deterministic: bool,
    ) -> anyhow::Result<Batch> {
        let policy = self.policy("rollout", 1.0)?;
        let log_std = self.log_std()?;
        let std = log_std.map(f64::exp);
        let lp_const: f64 = log_std.iter().sum::<f64>() + 0.5 * ACT_DIM as f64 * LN_2PI;
        struct One {
            obs: Vec<f64>,
            raw: Vec<[f64; OBS_DIM]>,
            act: Vec<f64>,
            mean: Vec<f64>,
            logp: Vec<f64>,
            rew: Vec<f64>,
            fin: [f64; OBS_DIM],
            ret: f64,
            score: (f64, usize),
        }
        let parts: Vec<One> = tasks
            .par_iter_mut()
            .enumerate()
            .map(|(i, task)| {
                let horizon = task.horizon();
                let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, i as u64, 1));
                let mut s = policy.scratch();
                let mut one = One {
                    obs: Vec::with_capacity(horizon * OBS_DIM),
                    raw: Vec::with_capacity(horizon),
                    act: Vec::with_capacity(horizon * ACT_DIM),
                    mean: Vec::with_capacity(horizon * ACT_DIM),
                    logp: Vec::with_capacity(horizon),
                    rew: Vec::with_capacity(horizon),
                    fin: [0.0; OBS_DIM],
                    ret: 0.0,
                    score: (0.0, 0),
                };
                let mut o = task.reset(mix_seed(seed, i as u64, 0));
                for _ in 0..horizon {
                    let on = policy.normalise(&o);
                    let mu = policy.raw_action(&on, &mut s);
                    let mut a = mu;
                    let mut lp = -lp_const;
                    if !deterministic {
                        for j in 0..ACT_DIM {
                            let z = normal(&mut rng);
                            a[j] = mu[j] + std[j] * z;
                            lp -= 0.5 * z * z;
                        }
                    }
                    let p = policy.scale(&a);
                    let (o2, r, done) = task.step(&p);
                    one.obs.extend_from_slice(&on);
                    one.raw.push(o);
                    one.act.extend_from_slice(&a);
                    one.mean.extend_from_slice(&mu);
                    one.logp.push(lp);
                    one.rew.push(r);
                    one.ret += r;
                    o = o2;
                    if done {
                        break;
                    }
                }
                one.fin = policy.normalise(&o);
                one.score = task.score();
                one
            })
            .collect();
        let horizon = parts.iter().map(|p| p.rew.len()).max().unwrap_or(0);
        if parts.iter().any(|p| p.rew.len() != horizon) {
            anyhow::bail!("every episode of a roll-out must have the same length");
        }
        let mut b = Batch {
            n_envs: parts.len(),
            horizon,
            ..Batch::default()
        };
        for p in parts {
            b.obs.extend(p.obs);
            b.raw_obs.extend(p.raw);
            b.act.extend(p.act);
            b.mean.extend(p.mean);
            b.logp.extend(p.logp);
            b.rew.extend(p.rew);
            b.final_obs.extend_from_slice(&p.fin);
            b.episodes.push((p.ret, p.score.0, p.score.1));
        }
        Ok(b)
    }

    /// GAE advantages and returns of a batch (the episode ends at a time limit: the last
    /// step bootstraps with the value of the final observation).
    pub fn advantages(&self, b: &Batch) -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
        let v = self.values(&b.obs)?;
        let vf = self.values(&b.final_obs)?;
        let (g, l) = (self.settings.gamma, self.settings.lambda);
        let t_len = b.horizon;
        let mut adv = vec![0.0; v.len()];
        for (e, v_final) in vf.iter().enumerate().take(b.n_envs) {
            let mut last = 0.0;
            for t in (0..t_len).rev() {
                let k = e * t_len + t;
                let next_v = if t + 1 < t_len { v[k + 1] } else { *v_final };
                let delta = b.rew[k] + g * next_v - v[k];
                last = delta + g * l * last;
                adv[k] = last;
            }
        }
        let ret = adv.iter().zip(&v).map(|(a, v)| a + v).collect();
        Ok((adv, ret))
    }

    /// Merges a batch's raw observations into the running statistics (after the update
    /// that used the frozen ones).
    pub fn update_stats(&mut self, b: &Batch) {
        self.obs_stats.update(&b.raw_obs);
    }

    /// The PPO update on a batch: `epochs` passes of shuffled minibatches (order drawn from
    /// `seed`), KL-adapted learning rate.
    pub fn update(&mut self, b: &Batch, seed: u64) -> anyhow::Result<UpdateStats> {
        let (adv, ret) = self.advantages(b)?;
        self.ret_stats.update_values(&ret);
        let (rm, rsd) = (self.ret_stats.mean[0], self.ret_stats.std()[0]);
        let ret: Vec<f64> = ret.iter().map(|g| (g - rm) / rsd).collect();
        let n = adv.len();
        let dev = Device::Cpu;
        let s = self.settings.clone();
        let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, 0xadd, 0));
        let mut idx: Vec<u32> = (0..n as u32).collect();
        let mut acc = UpdateStats::default();
        let mut count = 0.0;
        let mb = s.minibatch.min(n).max(1);
        for _ in 0..s.epochs {
            // Fisher-Yates
            for i in (1..n).rev() {
                let j = (rng.random::<u64>() % (i as u64 + 1)) as usize;
                idx.swap(i, j);
            }
            for chunk in idx.chunks(mb) {
                let m = chunk.len();
                let gather = |src: &[f64], w: usize| -> Vec<f64> {
                    let mut out = Vec::with_capacity(m * w);
                    for &k in chunk {
                        out.extend_from_slice(&src[k as usize * w..(k as usize + 1) * w]);
                    }
                    out
                };
                let mut a_mb: Vec<f64> = chunk.iter().map(|&k| adv[k as usize]).collect();
                let mean = a_mb.iter().sum::<f64>() / m as f64;
                let sd =
                    (a_mb.iter().map(|a| (a - mean) * (a - mean)).sum::<f64>() / m as f64).sqrt();
                for a in &mut a_mb {
                    *a = (*a - mean) / (sd + 1e-8);
                }
                let t = |v: Vec<f64>, w: usize| -> anyhow::Result<Tensor> {
                    if w == 1 {
                        Tensor::from_vec(v, m, &dev).map_err(ce)
                    } else {
                        Tensor::from_vec(v, (m, w), &dev).map_err(ce)
                    }
                };
                let obs = t(gather(&b.obs, OBS_DIM), OBS_DIM)?;
                let act = t(gather(&b.act, ACT_DIM), ACT_DIM)?;
                let old_mean = t(gather(&b.mean, ACT_DIM), ACT_DIM)?;
                let old_logp = t(chunk.iter().map(|&k| b.logp[k as usize]).collect(), 1)?;
                let ret_t = t(chunk.iter().map(|&k| ret[k as usize]).collect(), 1)?;
                let adv_t = t(a_mb, 1)?;
                let old_log_std = self.log_std()?;
                let (loss, pl, vl, ent, kl, cf) = (|| -> candle_core::Result<_> {
                    let mu = self.policy.forward(&obs)?;
                    let ls = self.log_std.as_tensor();
                    let inv_std = ls.neg()?.exp()?;
                    let z = act.broadcast_sub(&mu)?.broadcast_mul(&inv_std)?;
                    let logp = z
                        .sqr()?
                        .sum(1)?
                        .affine(-0.5, 0.0)?
                        .broadcast_sub(&ls.sum_all()?)?
                        .affine(1.0, -0.5 * ACT_DIM as f64 * LN_2PI)?;
                    let ratio = logp.sub(&old_logp)?.exp()?;
                    let s1 = ratio.mul(&adv_t)?;
                    let s2 = ratio.clamp(1.0 - s.clip, 1.0 + s.clip)?.mul(&adv_t)?;
                    let pol = s1.minimum(&s2)?.mean_all()?.neg()?;
                    let v = self.value.forward(&obs)?.flatten_all()?;
                    let vloss = v.sub(&ret_t)?.sqr()?.mean_all()?;
                    let ent = ls
                        .sum_all()?
                        .affine(1.0, 0.5 * ACT_DIM as f64 * (LN_2PI + 1.0))?;
                    let loss = pol
                        .add(&vloss.affine(s.value_coef, 0.0)?)?
                        .sub(&ent.affine(s.entropy_coef, 0.0)?)?;
                    // KL(old || new) of the diagonal Gaussians, batch mean
                    let old_std2: Vec<f64> = old_log_std.iter().map(|l| (2.0 * l).exp()).collect();
                    let old_std2 = Tensor::from_vec(old_std2, ACT_DIM, &Device::Cpu)?;
                    let inv_var = ls.affine(-2.0, 0.0)?.exp()?;
                    let olds = Tensor::from_vec(old_log_std.to_vec(), ACT_DIM, &Device::Cpu)?;
                    let kl = mu
                        .sub(&old_mean)?
                        .sqr()?
                        .broadcast_add(&old_std2)?
                        .broadcast_mul(&inv_var)?
                        .affine(0.5, -0.5)?
                        .broadcast_add(&ls.sub(&olds)?)?
                        .sum(1)?
                        .mean_all()?;
                    let clipped = ratio
                        .affine(1.0, -1.0)?
                        .abs()?
                        .gt(s.clip)?
                        .to_dtype(DType::F64)?
                        .mean_all()?;
                    Ok((loss, pol, vloss, ent, kl, clipped))
                })()
                .map_err(ce)?;
                let kl_v: f64 = kl.to_scalar().map_err(ce)?;
                // the learning rate follows the KL of the policy so far
                if kl_v > 2.0 * s.desired_kl {
                    self.lr = (self.lr / 1.5).max(s.lr_min);
                } else if kl_v < 0.5 * s.desired_kl && kl_v > 0.0 {
                    self.lr = (self.lr * 1.5).min(s.lr_max);
                }
                self.adam_step(&loss)?;
                acc.policy_loss += pl.to_scalar::<f64>().map_err(ce)?;
                acc.value_loss += vl.to_scalar::<f64>().map_err(ce)?;
                acc.entropy += ent.to_scalar::<f64>().map_err(ce)?;
                acc.kl += kl_v;
                acc.clip_frac += cf.to_scalar::<f64>().map_err(ce)?;
                count += 1.0;
            }
        }
        if count > 0.0 {
            acc.policy_loss /= count;
            acc.value_loss /= count;
            acc.entropy /= count;
            acc.kl /= count;
            acc.clip_frac /= count;
        }
        acc.lr = self.lr;
        Ok(acc)
    }

    /// One Adam step (beta 0.9, 0.999, eps 1e-8) on `loss` after global norm clipping.
    fn adam_step(&mut self, loss: &Tensor) -> anyhow::Result<()> {
        let grads = loss.backward().map_err(ce)?;
        let vars = self.vars();
        let mut gs = Vec::with_capacity(vars.len());
        let mut norm2 = 0.0;
        for v in &vars {
            let g = match grads.get(v.as_tensor()) {
                Some(g) => g.clone(),
                None => v.as_tensor().zeros_like().map_err(ce)?,
            };
            norm2 += g
                .sqr()
                .and_then(|t| t.sum_all()?.to_scalar::<f64>())
                .map_err(ce)?;
            gs.push(g);
        }
        let norm = norm2.sqrt();
        if !norm.is_finite() {
            anyhow::bail!("PPO update: the gradient is not finite (norm {norm})");
        }
        let scale = if norm > self.settings.max_grad_norm {
            self.settings.max_grad_norm / (norm + 1e-12)
        } else {
            1.0
        };
        self.adam_steps += 1;
        let t = self.adam_steps as f64;
        let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-8);
        let c1 = 1.0 - b1.powf(t);
        let c2 = 1.0 - b2.powf(t);
        let lr = self.lr;
        for ((v, g), mo) in vars.iter().zip(gs).zip(self.moments.iter_mut()) {
            (|| -> candle_core::Result<()> {
                let g = g.affine(scale, 0.0)?;
                mo.m = mo.m.affine(b1, 0.0)?.add(&g.affine(1.0 - b1, 0.0)?)?;
                mo.v =
                    mo.v.affine(b2, 0.0)?
                        .add(&g.sqr()?.affine(1.0 - b2, 0.0)?)?;
                let step =
                    mo.m.affine(1.0 / c1, 0.0)?
                        .div(&mo.v.affine(1.0 / c2, 0.0)?.sqrt()?.affine(1.0, eps)?)?;
                v.set(&v.as_tensor().sub(&step.affine(lr, 0.0)?)?)
            })()
            .map_err(ce)?;
        }
        Ok(())
    }

    /// Every tensor of the learner (weights, log std, Adam moments) by name, for checkpoints.
    pub fn tensors(&self) -> anyhow::Result<NamedTensors> {
        let mut out = BTreeMap::new();
        let names = self.var_names();
        for ((name, v), mo) in names.iter().zip(self.vars()).zip(&self.moments) {
            for (suffix, t) in [("", v.as_tensor()), (".adam_m", &mo.m), (".adam_v", &mo.v)] {
                let data: Vec<f64> = t.flatten_all().and_then(|t| t.to_vec1()).map_err(ce)?;
                out.insert(format!("{name}{suffix}"), (t.dims().to_vec(), data));
            }
        }
        Ok(out)
    }

    /// Restores the tensors written by [`Learner::tensors`] (names and shapes must match).
    pub fn load_tensors(&mut self, t: &NamedTensors) -> anyhow::Result<()> {
        let names = self.var_names();
        let vars = self.vars();
        for (i, (name, v)) in names.iter().zip(vars).enumerate() {
            let get = |key: String| -> anyhow::Result<Tensor> {
                let (shape, data) = t
                    .get(&key)
                    .ok_or_else(|| anyhow::anyhow!("checkpoint has no tensor '{key}'"))?;
                if shape.as_slice() != v.as_tensor().dims() {
                    anyhow::bail!(
                        "checkpoint tensor '{key}' has shape {shape:?}, the network {:?} (other ppo.hidden?)",
                        v.as_tensor().dims()
                    );
                }
                Tensor::from_vec(data.clone(), shape.as_slice(), &Device::Cpu).map_err(ce)
            };
            v.set(&get(name.clone())?).map_err(ce)?;
            self.moments[i].m = get(format!("{name}.adam_m"))?;
            self.moments[i].v = get(format!("{name}.adam_v"))?;
        }
        Ok(())
    }

    fn var_names(&self) -> Vec<String> {
        let mut n = Vec::new();
        for i in 0..self.policy.layers.len() {
            n.push(format!("policy.{i}.weight"));
            n.push(format!("policy.{i}.bias"));
        }
        n.push("policy.log_std".into());
        for i in 0..self.value.layers.len() {
            n.push(format!("value.{i}.weight"));
            n.push(format!("value.{i}.bias"));
        }
        n
    }

    /// Log-probabilities and means of a batch under the current networks, through candle
    /// (tests compare them with the roll-out's).
    pub fn candle_means(&self, obs: &[f64]) -> anyhow::Result<Vec<f64>> {
        let n = obs.len() / OBS_DIM;
        let x = Tensor::from_slice(obs, (n, OBS_DIM), &Device::Cpu).map_err(ce)?;
        self.policy
            .forward(&x)
            .and_then(|t| t.flatten_all()?.to_vec1())
            .map_err(ce)
    }
}
