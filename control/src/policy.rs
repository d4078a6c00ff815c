//! Inference of an exported RL brake policy: a small MLP in plain Rust, read from the policy
//! file pair `policy.json` (layer sizes, activation, observation normalisation, action
//! scaling, signal names with units) + `policy.safetensors` (the weights, f64), with no
//! training framework. The `policy` FMU and the RL trainer (`learn::rl`, which samples its
//! roll-outs through this very code) both use it, so training and deployment compute the same
//! actions.
//!
//! The policy maps the paper's observation ([`OBSERVATION`]: four wheel speeds, the four
//! wheel pressures of the last step, lateral velocity and acceleration, longitudinal velocity
//! and acceleration, steering-wheel angle, yaw rate, target yaw rate) to four wheel brake
//! pressures ([`ACTION`], bar):
//!
//! ```text
//! o_n = clamp((o - mean) / std, -clip, clip)            per signal (running statistics)
//! a   = W_L f(... f(W_1 o_n + b_1) ...) + b_L           f = tanh or relu on hidden layers
//! p_i = low_i + (high_i - low_i) clamp((a_i + 1) / 2, 0, 1)
//! ```
//!
//! The file format is versioned ([`FORMAT_VERSION`]) and names the vehicle it was trained for.

use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Version of the policy file format written by [`Policy::save`].
pub const FORMAT_VERSION: u32 = 1;
/// The `format` tag of a policy.json.
pub const FORMAT_TAG: &str = "yawguard-policy";
/// Number of observation entries.
pub const OBS_DIM: usize = 15;
/// Number of actions (wheel pressures FL, FR, RL, RR).
pub const ACT_DIM: usize = 4;

/// Name, unit and meaning of one policy signal (CONVENTIONS.md names and units).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SignalInfo {
    /// Signal name, as the plant interface and the driver call it.
    pub name: &'static str,
    /// Unit.
    pub unit: &'static str,
    /// What it is.
    pub description: &'static str,
}

const fn sig(name: &'static str, unit: &'static str, description: &'static str) -> SignalInfo {
    SignalInfo {
        name,
        unit,
        description,
    }
}

/// The observation, in vector order: the paper's list, named as the plant interface and the
/// driver publish it (the pressures of the last step are the plant's pressures at the wheel).
pub const OBSERVATION: [SignalInfo; OBS_DIM] = [
    sig("wheel_speed_fl", "rad/s", "wheel spin, front left"),
    sig("wheel_speed_fr", "rad/s", "wheel spin, front right"),
    sig("wheel_speed_rl", "rad/s", "wheel spin, rear left"),
    sig("wheel_speed_rr", "rad/s", "wheel spin, rear right"),
    sig(
        "brake_pressure_actual_fl",
        "bar",
        "pressure at the wheel, front left (last step)",
    ),
    sig(
        "brake_pressure_actual_fr",
        "bar",
        "pressure at the wheel, front right (last step)",
    ),
    sig(
        "brake_pressure_actual_rl",
        "bar",
        "pressure at the wheel, rear left (last step)",
    ),
    sig(
        "brake_pressure_actual_rr",
        "bar",
        "pressure at the wheel, rear right (last step)",
    ),
    sig("vy", "m/s", "lateral velocity of the CG, body axes"),
    sig("ay", "m/s2", "lateral acceleration of the CG (IMU)"),
    sig("vx", "m/s", "longitudinal velocity of the CG, body axes"),
    sig("ax", "m/s2", "longitudinal acceleration of the CG (IMU)"),
    sig("steering_wheel_angle", "rad", "driver steering-wheel angle"),
    sig("yaw_rate", "rad/s", "measured yaw rate"),
    sig(
        "yaw_rate_target",
        "rad/s",
        "target yaw rate of the driver / control::target",
    ),
];

/// The actions, in vector order: the AI's brake pressure proposals (CONVENTIONS.md).
pub const ACTION: [SignalInfo; ACT_DIM] = [
    sig(
        "brake_pressure_ai_fl",
        "bar",
        "proposed brake pressure, front left",
    ),
    sig(
        "brake_pressure_ai_fr",
        "bar",
        "proposed brake pressure, front right",
    ),
    sig(
        "brake_pressure_ai_rl",
        "bar",
        "proposed brake pressure, rear left",
    ),
    sig(
        "brake_pressure_ai_rr",
        "bar",
        "proposed brake pressure, rear right",
    ),
];

/// The observation as named fields (the order of [`OBSERVATION`] is [`Observation::to_array`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Observation {
    /// Wheel spin speeds FL, FR, RL, RR [rad/s].
    pub wheel_speed: [f64; 4],
    /// Pressures at the wheels of the last step FL, FR, RL, RR \[bar\].
    pub brake_pressure: [f64; 4],
    /// Lateral velocity [m/s].
    pub vy: f64,
    /// Lateral acceleration [m/s^2].
    pub ay: f64,
    /// Longitudinal velocity [m/s].
    pub vx: f64,
    /// Longitudinal acceleration [m/s^2].
    pub ax: f64,
    /// Steering-wheel angle \[rad\].
    pub steering_wheel_angle: f64,
    /// Yaw rate [rad/s].
    pub yaw_rate: f64,
    /// Target yaw rate [rad/s].
    pub yaw_rate_target: f64,
}

impl Observation {
    /// The observation vector in [`OBSERVATION`] order.
    pub fn to_array(&self) -> [f64; OBS_DIM] {
        let (w, p) = (self.wheel_speed, self.brake_pressure);
        [
            w[0],
            w[1],
            w[2],
            w[3],
            p[0],
            p[1],
            p[2],
            p[3],
            self.vy,
            self.ay,
            self.vx,
            self.ax,
            self.steering_wheel_angle,
            self.yaw_rate,
            self.yaw_rate_target,
        ]
    }
}

/// Errors reading, checking or writing a policy.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// policy.json is not valid JSON of the expected shape.
    #[error("{path}: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: serde_json::Error,
    },
    /// The weights file is not a valid safetensors file.
    #[error("{path}: {message}")]
    Tensors {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The contents are inconsistent (shapes, names, values).
    #[error("{context}: {message}")]
    Invalid {
        /// File or object concerned.
        context: String,
        /// What is wrong.
        message: String,
    },
}

fn invalid(context: impl Into<String>, message: impl Into<String>) -> PolicyError {
    PolicyError::Invalid {
        context: context.into(),
        message: message.into(),
    }
}

/// Activation of the hidden layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// Hyperbolic tangent (the default: smooth, bounded).
    #[default]
    Tanh,
    /// max(0, x).
    Relu,
}

impl Activation {
    /// The activation applied to one value.
    #[inline]
    pub fn apply(self, x: f64) -> f64 {
        match self {
            Activation::Tanh => x.tanh(),
            Activation::Relu => x.max(0.0),
        }
    }
}

/// One dense layer y = W x + b, W row-major (outputs x inputs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dense {
    /// Number of inputs.
    pub inputs: usize,
    /// Number of outputs.
    pub outputs: usize,
    /// Weights, row-major, `outputs * inputs` values.
    pub weight: Vec<f64>,
    /// Biases, `outputs` values.
    pub bias: Vec<f64>,
}

impl Dense {
    /// y = W x + b.
    #[inline]
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        for ((yo, row), b) in y
            .iter_mut()
            .zip(self.weight.chunks_exact(self.inputs))
            .zip(&self.bias)
        {
            let mut acc = 0.0;
            for (w, xi) in row.iter().zip(x) {
                acc += w * xi;
            }
            *yo = acc + b;
        }
    }
}

/// A multilayer perceptron: hidden layers with an activation, a linear output layer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mlp {
    /// Layers, input first.
    pub layers: Vec<Dense>,
    /// Activation of every layer but the last.
    pub activation: Activation,
}

impl Mlp {
    /// The layer sizes, input first (e.g. [15, 64, 64, 4]).
    pub fn sizes(&self) -> Vec<usize> {
        let mut s: Vec<usize> = self.layers.iter().take(1).map(|l| l.inputs).collect();
        s.extend(self.layers.iter().map(|l| l.outputs));
        s
    }

    /// The widest layer (scratch size for [`Mlp::forward_into`]).
    pub fn width(&self) -> usize {
        self.sizes().into_iter().max().unwrap_or(0)
    }

    /// The network's output for `x`, using `scratch` (two buffers of at least
    /// [`Mlp::width`]) and writing the output to `out`.
    pub fn forward_into(&self, x: &[f64], scratch: &mut [Vec<f64>; 2], out: &mut [f64]) {
        let n = self.layers.len();
        let [a, b] = scratch;
        a[..x.len()].copy_from_slice(x);
        for (i, layer) in self.layers.iter().enumerate() {
            let (src, dst) = if i % 2 == 0 {
                (&*a, &mut *b)
            } else {
                (&*b, &mut *a)
            };
            layer.apply(&src[..layer.inputs], &mut dst[..layer.outputs]);
            if i + 1 < n {
                for v in &mut dst[..layer.outputs] {
                    *v = self.activation.apply(*v);
                }
            }
        }
        let last = if n % 2 == 1 { &*b } else { &*a };
        out.copy_from_slice(&last[..out.len()]);
    }

    /// The network's output for `x` (allocates; see [`Mlp::forward_into`]).
    pub fn forward(&self, x: &[f64]) -> Vec<f64> {
        let w = self.width();
        let mut scratch = [vec![0.0; w], vec![0.0; w]];
        let mut out = vec![0.0; self.layers.last().map_or(0, |l| l.outputs)];
        self.forward_into(x, &mut scratch, &mut out);
        out
    }
}

/// One observation entry of policy.json: name, unit and its normalisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObsEntry {
    /// Signal name ([`OBSERVATION`]).
    pub name: String,
    /// Unit.
    pub unit: String,
    /// Running mean the policy subtracts.
    pub mean: f64,
    /// Running standard deviation the policy divides by (> 0).
    pub std: f64,
}

/// One action entry of policy.json: name, unit and its range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActEntry {
    /// Signal name ([`ACTION`]).
    pub name: String,
    /// Unit.
    pub unit: String,
    /// Pressure at a = -1 and below \[bar\].
    pub low: f64,
    /// Pressure at a = +1 and above \[bar\].
    pub high: f64,
}

/// policy.json: everything but the weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyFile {
    /// Always [`FORMAT_TAG`].
    pub format: String,
    /// [`FORMAT_VERSION`].
    pub version: u32,
    /// The vehicle (parameter set) the policy was trained for.
    pub vehicle: String,
    /// The weights file, relative to policy.json.
    pub weights: String,
    /// Layer sizes, input first.
    pub layers: Vec<usize>,
    /// Activation of the hidden layers.
    pub activation: Activation,
    /// Observation signals in vector order with their normalisation.
    pub observation: Vec<ObsEntry>,
    /// Normalised observations are clipped to +-this.
    pub observation_clip: f64,
    /// Actions in vector order with their pressure ranges.
    pub action: Vec<ActEntry>,
    /// The action mapping, in words (what [`Policy::scale`] computes).
    pub action_scaling: String,
    /// How often the policy was trained to act \[s\] (the master's `every` times its step).
    pub decision_period: f64,
    /// Free-form record of how it was trained (config, stages, steps).
    #[serde(default)]
    pub training: serde_json::Value,
}

/// The action mapping written into policy.json.
pub const ACTION_SCALING: &str = "pressure = low + (high - low) * clamp((a + 1) / 2, 0, 1)";

/// An exported policy: network, observation normalisation, action scaling. (Serde derives
/// serve FMU state serialisation; the file format is [`Policy::save`]'s.)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Policy {
    /// The network (observation -> unscaled action a).
    pub mlp: Mlp,
    /// Observation means, [`OBSERVATION`] order.
    pub obs_mean: [f64; OBS_DIM],
    /// Observation standard deviations (> 0).
    pub obs_std: [f64; OBS_DIM],
    /// Clip of the normalised observation.
    pub obs_clip: f64,
    /// Pressure at a <= -1, per wheel \[bar\].
    pub low: [f64; ACT_DIM],
    /// Pressure at a >= +1, per wheel \[bar\].
    pub high: [f64; ACT_DIM],
    /// Vehicle the policy was trained for.
    pub vehicle: String,
    /// Decision period \[s\].
    pub decision_period: f64,
    /// Training record (free form; not part of the serde form).
    #[serde(skip)]
    pub training: serde_json::Value,
}

/// Reusable buffers for allocation-free inference.
#[derive(Debug, Clone)]
pub struct Scratch {
    bufs: [Vec<f64>; 2],
}

impl Policy {
    /// Scratch buffers sized for this policy.
    pub fn scratch(&self) -> Scratch {
        let w = self.mlp.width();
        Scratch {
            bufs: [vec![0.0; w], vec![0.0; w]],
        }
    }

    /// The normalised, clipped observation the network sees.
    pub fn normalise(&self, obs: &[f64; OBS_DIM]) -> [f64; OBS_DIM] {
        std::array::from_fn(|i| {
            ((obs[i] - self.obs_mean[i]) / self.obs_std[i]).clamp(-self.obs_clip, self.obs_clip)
        })
    }

    /// The network's unscaled action a for an already normalised observation.
    pub fn raw_action(&self, obs_norm: &[f64; OBS_DIM], s: &mut Scratch) -> [f64; ACT_DIM] {
        let mut a = [0.0; ACT_DIM];
        self.mlp.forward_into(obs_norm, &mut s.bufs, &mut a);
        a
    }

    /// Pressures \[bar\] for unscaled actions a ([`ACTION_SCALING`]).
    pub fn scale(&self, a: &[f64; ACT_DIM]) -> [f64; ACT_DIM] {
        std::array::from_fn(|i| {
            self.low[i] + (self.high[i] - self.low[i]) * ((a[i] + 1.0) * 0.5).clamp(0.0, 1.0)
        })
    }

    /// The deterministic action: pressures \[bar\] for a raw observation ([`OBSERVATION`] order).
    pub fn act_with(&self, obs: &[f64; OBS_DIM], s: &mut Scratch) -> [f64; ACT_DIM] {
        let a = self.raw_action(&self.normalise(obs), s);
        self.scale(&a)
    }

    /// [`Policy::act_with`] with fresh scratch buffers.
    pub fn act(&self, obs: &[f64; OBS_DIM]) -> [f64; ACT_DIM] {
        self.act_with(obs, &mut self.scratch())
    }

    /// A policy from its parts, checked.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        mlp: Mlp,
        obs_mean: [f64; OBS_DIM],
        obs_std: [f64; OBS_DIM],
        obs_clip: f64,
        low: [f64; ACT_DIM],
        high: [f64; ACT_DIM],
        vehicle: String,
        decision_period: f64,
    ) -> Result<Policy, PolicyError> {
        let p = Policy {
            mlp,
            obs_mean,
            obs_std,
            obs_clip,
            low,
            high,
            vehicle,
            decision_period,
            training: serde_json::Value::Null,
        };
        p.check("policy")?;
        Ok(p)
    }

    fn check(&self, ctx: &str) -> Result<(), PolicyError> {
        let sizes = self.mlp.sizes();
        if sizes.len() < 2 || sizes[0] != OBS_DIM || sizes[sizes.len() - 1] != ACT_DIM {
            return Err(invalid(
                ctx,
                format!("layer sizes {sizes:?}: the first must be {OBS_DIM} (observations), the last {ACT_DIM} (actions)"),
            ));
        }
        for (i, l) in self.mlp.layers.iter().enumerate() {
            if i > 0 && l.inputs != self.mlp.layers[i - 1].outputs {
                return Err(invalid(
                    ctx,
                    format!(
                        "layer {i} takes {} inputs but layer {} gives {}",
                        l.inputs,
                        i - 1,
                        self.mlp.layers[i - 1].outputs
                    ),
                ));
            }
            if l.weight.len() != l.inputs * l.outputs || l.bias.len() != l.outputs {
                return Err(invalid(
                    ctx,
                    format!(
                        "layer {i}: weight/bias sizes do not match {}x{}",
                        l.outputs, l.inputs
                    ),
                ));
            }
            if l.weight.iter().chain(&l.bias).any(|v| !v.is_finite()) {
                return Err(invalid(ctx, format!("layer {i} has a non-finite weight")));
            }
        }
        for (i, (m, s)) in self.obs_mean.iter().zip(&self.obs_std).enumerate() {
            if !m.is_finite() || !s.is_finite() || *s <= 0.0 {
                return Err(invalid(
                    ctx,
                    format!(
                        "observation '{}': mean {m}, std {s} (finite, std > 0 needed)",
                        OBSERVATION[i].name
                    ),
                ));
            }
        }
        if self.obs_clip.is_nan() || self.obs_clip <= 0.0 {
            return Err(invalid(
                ctx,
                format!("observation_clip {} must be > 0", self.obs_clip),
            ));
        }
        for (a, (&lo, &hi)) in ACTION.iter().zip(self.low.iter().zip(&self.high)) {
            if !lo.is_finite() || !hi.is_finite() || lo < 0.0 || hi < lo {
                return Err(invalid(
                    ctx,
                    format!(
                        "action '{}': range [{lo}, {hi}] bar (0 <= low <= high needed)",
                        a.name
                    ),
                ));
            }
        }
        if self.decision_period.is_nan() || self.decision_period <= 0.0 {
            return Err(invalid(
                ctx,
                format!("decision_period {} must be > 0", self.decision_period),
            ));
        }
        Ok(())
    }

    /// The policy.json contents (weights file name `weights`).
    pub fn to_file(&self, weights: &str) -> PolicyFile {
        PolicyFile {
            format: FORMAT_TAG.into(),
            version: FORMAT_VERSION,
            vehicle: self.vehicle.clone(),
            weights: weights.into(),
            layers: self.mlp.sizes(),
            activation: self.mlp.activation,
            observation: OBSERVATION
                .iter()
                .enumerate()
                .map(|(i, s)| ObsEntry {
                    name: s.name.into(),
                    unit: s.unit.into(),
                    mean: self.obs_mean[i],
                    std: self.obs_std[i],
                })
                .collect(),
            observation_clip: self.obs_clip,
            action: ACTION
                .iter()
                .enumerate()
                .map(|(i, s)| ActEntry {
                    name: s.name.into(),
                    unit: s.unit.into(),
                    low: self.low[i],
                    high: self.high[i],
                })
                .collect(),
            action_scaling: ACTION_SCALING.into(),
            decision_period: self.decision_period,
            training: self.training.clone(),
        }
    }

    /// Writes `<dir>/<stem>.json` and `<dir>/<stem>.safetensors` (tensors `layers.<i>.weight`
    /// of shape [outputs, inputs] and `layers.<i>.bias`, f64).
    pub fn save(&self, dir: &Path, stem: &str) -> Result<PathBuf, PolicyError> {
        let weights_name = format!("{stem}.safetensors");
        let bytes: Vec<(String, Vec<u8>, Vec<usize>)> = self
            .mlp
            .layers
            .iter()
            .enumerate()
            .flat_map(|(i, l)| {
                [
                    (
                        format!("layers.{i}.weight"),
                        le_bytes(&l.weight),
                        vec![l.outputs, l.inputs],
                    ),
                    (
                        format!("layers.{i}.bias"),
                        le_bytes(&l.bias),
                        vec![l.outputs],
                    ),
                ]
            })
            .collect();
        let views = bytes
            .iter()
            .map(|(n, b, s)| {
                safetensors::tensor::TensorView::new(safetensors::Dtype::F64, s.clone(), b)
                    .map(|v| (n.clone(), v))
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| PolicyError::Tensors {
                path: dir.join(&weights_name),
                message: e.to_string(),
            })?;
        let mut meta = HashMap::new();
        meta.insert("format".to_string(), FORMAT_TAG.to_string());
        meta.insert("vehicle".to_string(), self.vehicle.clone());
        let data = safetensors::serialize(views, Some(meta)).map_err(|e| PolicyError::Tensors {
            path: dir.join(&weights_name),
            message: e.to_string(),
        })?;
        let wpath = dir.join(&weights_name);
        std::fs::write(&wpath, data).map_err(|source| PolicyError::Io {
            path: wpath,
            source,
        })?;
        let jpath = dir.join(format!("{stem}.json"));
        let text =
            serde_json::to_string_pretty(&self.to_file(&weights_name)).map_err(|source| {
                PolicyError::Json {
                    path: jpath.clone(),
                    source,
                }
            })?;
        std::fs::write(&jpath, text + "\n").map_err(|source| PolicyError::Io {
            path: jpath.clone(),
            source,
        })?;
        Ok(jpath)
    }

    /// Reads a policy from its policy.json (the weights file it names is read from the same
    /// directory). Every size, name and value is checked.
    pub fn load(json: impl AsRef<Path>) -> Result<Policy, PolicyError> {
        Self::load_with(json, |p| std::fs::read(p))
    }

    /// [`Policy::load`] with the files read by `read` (as `std::fs::read`): policy.json first,
    /// then the weights file it names. For a caller that keeps what it read (the policy FMU
    /// keeps the policy while both files read the same).
    pub fn load_with(
        json: impl AsRef<Path>,
        mut read: impl FnMut(&Path) -> std::io::Result<Vec<u8>>,
    ) -> Result<Policy, PolicyError> {
        let jpath = json.as_ref();
        let io = |source| PolicyError::Io {
            path: jpath.to_path_buf(),
            source,
        };
        let text = String::from_utf8(read(jpath).map_err(io)?).map_err(|_| {
            io(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                "stream did not contain valid UTF-8",
            ))
        })?;
        let file: PolicyFile = serde_json::from_str(&text).map_err(|source| PolicyError::Json {
            path: jpath.to_path_buf(),
            source,
        })?;
        let ctx = jpath.display().to_string();
        if file.format != FORMAT_TAG || file.version != FORMAT_VERSION {
            return Err(invalid(
                &ctx,
                format!(
                    "format '{}' version {}: this reader knows '{FORMAT_TAG}' version {FORMAT_VERSION}",
                    file.format, file.version
                ),
            ));
        }
        let names: Vec<&str> = file.observation.iter().map(|o| o.name.as_str()).collect();
        let expect: Vec<&str> = OBSERVATION.iter().map(|o| o.name).collect();
        if names != expect {
            return Err(invalid(
                &ctx,
                format!("observation names {names:?}; expected {expect:?}"),
            ));
        }
        let anames: Vec<&str> = file.action.iter().map(|o| o.name.as_str()).collect();
        let aexpect: Vec<&str> = ACTION.iter().map(|o| o.name).collect();
        if anames != aexpect {
            return Err(invalid(
                &ctx,
                format!("action names {anames:?}; expected {aexpect:?}"),
            ));
        }
        let wpath = jpath.parent().unwrap_or(Path::new(".")).join(&file.weights);
        let bytes = read(&wpath).map_err(|source| PolicyError::Io {
            path: wpath.clone(),
            source,
        })?;
        let st =
            safetensors::SafeTensors::deserialize(&bytes).map_err(|e| PolicyError::Tensors {
                path: wpath.clone(),
                message: e.to_string(),
            })?;
        if file.layers.len() < 2 {
            return Err(invalid(
                &ctx,
                format!(
                    "layers {:?}: at least input and output sizes needed",
                    file.layers
                ),
            ));
        }
        let mut layers = Vec::new();
        for i in 0..file.layers.len() - 1 {
            let (inputs, outputs) = (file.layers[i], file.layers[i + 1]);
            let read = |name: String, shape: Vec<usize>| -> Result<Vec<f64>, PolicyError> {
                let t = st.tensor(&name).map_err(|e| PolicyError::Tensors {
                    path: wpath.clone(),
                    message: format!("tensor '{name}': {e}"),
                })?;
                if t.dtype() != safetensors::Dtype::F64 || t.shape() != shape.as_slice() {
                    return Err(PolicyError::Tensors {
                        path: wpath.clone(),
                        message: format!(
                            "tensor '{name}' is {:?} {:?}; expected F64 {shape:?}",
                            t.dtype(),
                            t.shape()
                        ),
                    });
                }
                Ok(t.data()
                    .chunks_exact(8)
                    .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
                    .collect())
            };
            layers.push(Dense {
                inputs,
                outputs,
                weight: read(format!("layers.{i}.weight"), vec![outputs, inputs])?,
                bias: read(format!("layers.{i}.bias"), vec![outputs])?,
            });
        }
        let p = Policy {
            mlp: Mlp {
                layers,
                activation: file.activation,
            },
            obs_mean: std::array::from_fn(|i| file.observation[i].mean),
            obs_std: std::array::from_fn(|i| file.observation[i].std),
            obs_clip: file.observation_clip,
            low: std::array::from_fn(|i| file.action[i].low),
            high: std::array::from_fn(|i| file.action[i].high),
            vehicle: file.vehicle,
            decision_period: file.decision_period,
            training: file.training,
        };
        p.check(&ctx)?;
        Ok(p)
    }
}

fn le_bytes(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small policy with weights from a fixed formula.
    pub(crate) fn sample(hidden: usize) -> Policy {
        let sizes = [OBS_DIM, hidden, hidden, ACT_DIM];
        let layers = (0..3)
            .map(|i| {
                let (inputs, outputs) = (sizes[i], sizes[i + 1]);
                Dense {
                    inputs,
                    outputs,
                    weight: (0..inputs * outputs)
                        .map(|k| ((k * 7 + i * 3) % 11) as f64 / 11.0 - 0.45)
                        .collect(),
                    bias: (0..outputs).map(|k| 0.01 * k as f64 - 0.02).collect(),
                }
            })
            .collect();
        let mut mean = [0.0; OBS_DIM];
        let mut std = [1.0; OBS_DIM];
        for i in 0..OBS_DIM {
            mean[i] = 0.1 * i as f64;
            std[i] = 1.0 + 0.5 * i as f64;
        }
        Policy::new(
            Mlp {
                layers,
                activation: Activation::Tanh,
            },
            mean,
            std,
            5.0,
            [0.0; 4],
            [200.0, 200.0, 150.0, 150.0],
            "test vehicle".into(),
            0.01,
        )
        .unwrap()
    }

    #[test]
    fn forward_matches_a_hand_computed_network() {
        // 1 input -> 2 hidden (tanh) -> 1 output
        let mlp = Mlp {
            layers: vec![
                Dense {
                    inputs: 1,
                    outputs: 2,
                    weight: vec![0.5, -1.0],
                    bias: vec![0.1, 0.2],
                },
                Dense {
                    inputs: 2,
                    outputs: 1,
                    weight: vec![2.0, 3.0],
                    bias: vec![-0.5],
                },
            ],
            activation: Activation::Tanh,
        };
        let x = 0.7;
        let h = [(0.5 * x + 0.1f64).tanh(), (-x + 0.2f64).tanh()];
        let y = 2.0 * h[0] + 3.0 * h[1] - 0.5;
        assert!((mlp.forward(&[x])[0] - y).abs() < 1e-15);
        let relu = Mlp {
            activation: Activation::Relu,
            ..mlp
        };
        let y = 2.0 * (0.5 * x + 0.1) + 3.0 * 0.0 - 0.5;
        assert!((relu.forward(&[x])[0] - y).abs() < 1e-15);
    }

    #[test]
    fn scaling_clips_to_the_pressure_range() {
        let p = sample(8);
        assert_eq!(p.scale(&[-3.0, -1.0, 0.0, 5.0]), [0.0, 0.0, 75.0, 150.0]);
        let o = [100.0; OBS_DIM];
        let n = p.normalise(&o);
        assert!(n.iter().all(|v| v.abs() <= 5.0));
        assert_eq!(n[0], 5.0); // (100 - 0) / 1 clipped
    }

    #[test]
    fn save_and_load_give_the_same_actions() {
        let dir = std::env::temp_dir().join(format!("yawguard-policy-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = sample(16);
        let json = p.save(&dir, "policy").unwrap();
        let q = Policy::load(&json).unwrap();
        assert_eq!(p, q);
        let obs: [f64; OBS_DIM] = std::array::from_fn(|i| (i as f64 * 0.37).sin() * 3.0);
        assert_eq!(p.act(&obs), q.act(&obs));
        // a broken file is refused with its name in the message
        std::fs::write(dir.join("policy.safetensors"), b"nonsense").unwrap();
        let e = Policy::load(&json).unwrap_err().to_string();
        assert!(e.contains("policy.safetensors"), "{e}");
        let e = Policy::load(dir.join("missing.json"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing.json"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn inconsistent_policies_are_refused() {
        let mut p = sample(4);
        p.obs_std[3] = 0.0;
        assert!(p
            .check("x")
            .unwrap_err()
            .to_string()
            .contains("wheel_speed_rr"));
        let mut p = sample(4);
        p.mlp.layers[1].weight.pop();
        assert!(p.check("x").is_err());
        let mut p = sample(4);
        p.high[2] = -1.0;
        assert!(p
            .check("x")
            .unwrap_err()
            .to_string()
            .contains("brake_pressure_ai_rl"));
    }
}
