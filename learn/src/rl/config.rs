//! The training configuration (`train.toml`): environment, reward, noise, PPO and the
//! curriculum. Every field has a default (the default run); unknown keys are refused so a
//! typo is an error, not a silently ignored setting.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Which plant the environment steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum PlantKind {
    /// Vehicle7 (`dynamics::vehicle`) with the configured parameter set.
    #[default]
    Vehicle7,
    /// The reference plant (`dynamics::reference`, the stand-in for the real car).
    Reference,
}

/// Environment settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// The plant to train on.
    pub plant: PlantKind,
    /// Vehicle7 parameter file (dynamics::param_file format), relative to the config file.
    /// Absent: the nominal Vehicle7 mapping of the reference vehicle
    /// (`dynamics::reference::model::nominal_vehicle7`). The set is the whole plant: its
    /// `brake_lag` and `brake_dead_time` are the brake line (`dynamics::brake`) in front of
    /// Vehicle7 (the nominal mapping's: the reference car's hydraulics; 0 and 0: none).
    pub params: Option<PathBuf>,
    /// Plant step \[s\] (1 ms, the project grid).
    pub step: f64,
    /// Episode length \[s\] (9 s, as the paper).
    pub episode_time: f64,
    /// The policy acts every this many plant steps (10: 100 Hz, see the module doc of
    /// `learn::rl`).
    pub decision_steps: usize,
    /// Largest pressure the policy may command \[bar\] (CONVENTIONS.md range).
    pub p_max: f64,
    /// Share k_mu of the friction limit the target yaw rate may use.
    pub target_friction_factor: f64,
    /// Time constant of the target's first-order lag \[s\].
    pub target_lag: f64,
    /// The target's friction limit uses the episode's road friction (else mu = 1).
    pub target_knows_mu: bool,
    /// The target's linear handling (steering ratio, wheelbase, understeer gradient) from the
    /// nominal Vehicle7 mapping of the reference car, what the driver FMU is given on the
    /// reference plant (RESULTS.md sections 2-4), instead of from `params`.
    pub target_nominal: bool,
    /// Domain randomisation: per plant parameter (a name of `dynamics::PARAM_INFO` for
    /// Vehicle7, of `dynamics::reference::REF_PARAM_INFO` for the reference plant), a range of
    /// factors drawn uniformly per episode and multiplied onto its value (kept within the
    /// parameter's bounds). Empty: none.
    pub randomize: BTreeMap<String, Range>,
    /// Noise on observations and inputs.
    pub noise: NoiseConfig,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            plant: PlantKind::Vehicle7,
            params: None,
            step: dynamics::DEFAULT_STEP,
            episode_time: 9.0,
            decision_steps: 10,
            p_max: 200.0,
            target_friction_factor: 0.85,
            target_lag: 0.05,
            target_knows_mu: true,
            target_nominal: false,
            randomize: BTreeMap::new(),
            noise: NoiseConfig::default(),
        }
    }
}

/// Gaussian noise: sensor noise on each observation (standard deviations in the signal's
/// unit) and actuator/driver noise on the plant inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    /// Wheel speeds [rad/s].
    pub wheel_speed: f64,
    /// Pressures at the wheels \[bar\].
    pub pressure: f64,
    /// Lateral velocity [m/s].
    pub vy: f64,
    /// Accelerations ax, ay [m/s^2].
    pub accel: f64,
    /// Longitudinal velocity [m/s].
    pub vx: f64,
    /// Steering-wheel angle \[rad\].
    pub steering: f64,
    /// Yaw rate [rad/s].
    pub yaw_rate: f64,
    /// Relative noise on each commanded pressure (per decision), \[1\].
    pub pressure_input_rel: f64,
    /// Additive steering-wheel angle noise at the plant input (per decision) \[rad\].
    pub steering_input: f64,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        let deg = std::f64::consts::PI / 180.0;
        NoiseConfig {
            wheel_speed: 0.05,
            pressure: 0.5,
            vy: 0.02,
            accel: 0.05,
            vx: 0.05,
            steering: 0.2 * deg,
            yaw_rate: 0.1 * deg,
            pressure_input_rel: 0.02,
            steering_input: 0.3 * deg,
        }
    }
}

impl NoiseConfig {
    /// No noise at all (evaluation, determinism tests).
    pub fn none() -> Self {
        NoiseConfig {
            wheel_speed: 0.0,
            pressure: 0.0,
            vy: 0.0,
            accel: 0.0,
            vx: 0.0,
            steering: 0.0,
            yaw_rate: 0.0,
            pressure_input_rel: 0.0,
            steering_input: 0.0,
        }
    }
}

/// The reward's weights and limits (the form is in `learn::rl::reward`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Weight of the yaw-rate tracking term.
    pub tracking: f64,
    /// Error scale of the tracking term [rad/s]: quadratic below, linear above.
    pub tracking_scale: f64,
    /// Weight of the paper's wrong-side braking penalty (per p_max of pressure).
    pub direction: f64,
    /// Weight of the paper's slip-ratio penalty (per unit of slip beyond the limit).
    pub slip: f64,
    /// Slip-ratio limit of the outer front wheel (paper: 0.8).
    pub slip_outer_front: f64,
    /// Slip-ratio limit of the inner front wheel (paper: 0.2).
    pub slip_inner_front: f64,
    /// Slip-ratio limit of the rear wheels (paper: 0.05).
    pub slip_rear: f64,
    /// Weight of the braking effort (mean pressure over p_max).
    pub effort: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            tracking: 1.0,
            tracking_scale: 0.1,
            direction: 0.5,
            slip: 2.0,
            slip_outer_front: 0.8,
            slip_inner_front: 0.2,
            slip_rear: 0.05,
            effort: 0.05,
        }
    }
}

/// A range [lo, hi] sampled uniformly (lo = hi: fixed).
pub type Range = [f64; 2];

/// One kind of episode and the ranges of its random initial conditions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ScenarioSpec {
    /// FMVSS 126 sine with dwell, random amplitude and direction.
    SineWithDwell {
        /// Relative frequency of this scenario in its stage.
        #[serde(default = "one")]
        weight: f64,
        /// Steering amplitude [deg].
        amplitude_deg: Range,
        /// Entry speed [km/h].
        speed_kmh: Range,
        /// Road friction \[1\].
        mu: Range,
        /// Start of the steering \[s\].
        #[serde(default = "start_default")]
        start_time: Range,
    },
    /// J-turn: a fast ramp to an amplitude, held, random direction.
    JTurn {
        /// Relative frequency.
        #[serde(default = "one")]
        weight: f64,
        /// Final steering angle [deg].
        amplitude_deg: Range,
        /// Ramp rate [deg/s].
        rate_deg_s: Range,
        /// Entry speed [km/h].
        speed_kmh: Range,
        /// Road friction \[1\].
        mu: Range,
        /// Start of the ramp \[s\].
        #[serde(default = "start_default")]
        start_time: Range,
    },
    /// ISO 3888 double lane change with the preview path follower, random side (mirrored).
    LaneChange {
        /// Relative frequency.
        #[serde(default = "one")]
        weight: f64,
        /// "iso3888_1" or "iso3888_2".
        #[serde(default = "iso2")]
        standard: String,
        /// Entry speed [km/h].
        speed_kmh: Range,
        /// Road friction \[1\].
        mu: Range,
        /// Where the course begins \[m\] (the car starts at x = 0).
        #[serde(default = "dlc_start")]
        start_x: f64,
        /// Vehicle width for the cone lanes \[m\].
        #[serde(default = "width")]
        vehicle_width: f64,
    },
    /// Human-like random steering (seeded per episode).
    FreeDriving {
        /// Relative frequency.
        #[serde(default = "one")]
        weight: f64,
        /// Entry speed [km/h].
        speed_kmh: Range,
        /// Road friction \[1\].
        mu: Range,
        /// Standard deviation of the correction targets [deg].
        #[serde(default = "free_rms")]
        rms_amplitude_deg: Range,
        /// Start of the steering \[s\].
        #[serde(default = "start_default")]
        start_time: Range,
    },
}

fn one() -> f64 {
    1.0
}
fn start_default() -> Range {
    [0.5, 1.5]
}
fn iso2() -> String {
    "iso3888_2".into()
}
fn dlc_start() -> f64 {
    30.0
}
fn width() -> f64 {
    1.61
}
fn free_rms() -> Range {
    [15.0, 45.0]
}

impl ScenarioSpec {
    /// Relative frequency in the stage.
    pub fn weight(&self) -> f64 {
        match self {
            ScenarioSpec::SineWithDwell { weight, .. }
            | ScenarioSpec::JTurn { weight, .. }
            | ScenarioSpec::LaneChange { weight, .. }
            | ScenarioSpec::FreeDriving { weight, .. } => *weight,
        }
    }

    /// A short name (CSV, progress bar).
    pub fn name(&self) -> &'static str {
        match self {
            ScenarioSpec::SineWithDwell { .. } => "fmvss126",
            ScenarioSpec::JTurn { .. } => "jturn",
            ScenarioSpec::LaneChange { .. } => "dlc",
            ScenarioSpec::FreeDriving { .. } => "free",
        }
    }
}

/// One curriculum stage: what it trains on and when it ends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageConfig {
    /// Name (files: `OUT/curves/<name>.csv`, `OUT/stages/<name>/policy.json`).
    pub name: String,
    /// The episode mix.
    pub scenarios: Vec<ScenarioSpec>,
    /// Fewest PPO iterations before promotion.
    #[serde(default = "min_it")]
    pub min_iterations: usize,
    /// Most PPO iterations (the step budget): the stage ends here in any case.
    pub max_iterations: usize,
    /// Promotion: the deterministic evaluation's mean yaw-rate RMSE [deg/s] at most this.
    pub promote_rmse_deg_s: f64,
}

fn min_it() -> usize {
    10
}

/// PPO settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Environments per iteration (each runs one whole episode per iteration).
    pub num_envs: usize,
    /// Hidden layer sizes of the policy and the value network.
    pub hidden: Vec<usize>,
    /// Activation of the hidden layers ("relu" or "tanh"). ReLU by default: glibc's tanh
    /// was a quarter of the training time (roll-out inference and update alike), and the
    /// piecewise-linear policy it gives is no handicap for a brake controller.
    pub activation: control::policy::Activation,
    /// Discount (paper: 0.99).
    pub gamma: f64,
    /// GAE lambda.
    pub lambda: f64,
    /// Clip range of the probability ratio.
    pub clip: f64,
    /// Entropy bonus coefficient.
    pub entropy_coef: f64,
    /// Value loss coefficient.
    pub value_coef: f64,
    /// Passes over each batch.
    pub epochs: usize,
    /// Minibatch size (samples).
    pub minibatch: usize,
    /// Initial learning rate (Adam).
    pub learning_rate: f64,
    /// Target KL divergence of an update: the learning rate is divided by 1.5 above twice
    /// it and multiplied by 1.5 below half of it.
    pub desired_kl: f64,
    /// Bounds of the adapted learning rate.
    pub lr_min: f64,
    /// Upper bound of the adapted learning rate.
    pub lr_max: f64,
    /// Global gradient-norm clip.
    pub max_grad_norm: f64,
    /// Initial log standard deviation of the Gaussian policy (unscaled action units).
    pub init_log_std: f64,
    /// Initial bias of the policy's output layer (a = -1 is zero pressure).
    pub init_action_bias: f64,
    /// Clip of normalised observations.
    pub obs_clip: f64,
    /// Evaluation episodes (deterministic policy, no noise) per evaluation.
    pub eval_episodes: usize,
    /// Evaluate every this many iterations.
    pub eval_every: usize,
    /// Write a checkpoint every this many iterations.
    pub checkpoint_every: usize,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            num_envs: 32,
            hidden: vec![64, 64],
            activation: control::policy::Activation::Relu,
            gamma: 0.99,
            lambda: 0.95,
            clip: 0.2,
            entropy_coef: 0.0,
            value_coef: 0.5,
            epochs: 4,
            minibatch: 4096,
            learning_rate: 3e-4,
            desired_kl: 0.01,
            lr_min: 1e-5,
            lr_max: 3e-3,
            max_grad_norm: 1.0,
            init_log_std: -0.7,
            init_action_bias: -1.0,
            obs_clip: 10.0,
            eval_episodes: 16,
            eval_every: 5,
            checkpoint_every: 10,
        }
    }
}

/// The whole `train.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Master seed: environments, sampling, minibatches, initial weights.
    pub seed: u64,
    /// Rayon threads (0: all cores).
    pub threads: usize,
    /// Environment.
    pub env: EnvConfig,
    /// Reward.
    pub reward: RewardConfig,
    /// PPO.
    pub ppo: PpoConfig,
    /// The curriculum, in order.
    pub stages: Vec<StageConfig>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            seed: 1,
            threads: 0,
            env: EnvConfig::default(),
            reward: RewardConfig::default(),
            ppo: PpoConfig::default(),
            stages: default_stages(),
        }
    }
}

/// The paper's three stages: FMVSS 126, then the J-turn, then the double lane change with
/// free driving and the earlier maneuvers mixed in (so the last stage does not forget them).
pub fn default_stages() -> Vec<StageConfig> {
    let swd = |w| ScenarioSpec::SineWithDwell {
        weight: w,
        amplitude_deg: [60.0, 270.0],
        speed_kmh: [75.0, 85.0],
        mu: [0.8, 1.0],
        start_time: start_default(),
    };
    let jturn = |w| ScenarioSpec::JTurn {
        weight: w,
        amplitude_deg: [90.0, 270.0],
        rate_deg_s: [500.0, 1000.0],
        speed_kmh: [75.0, 90.0],
        mu: [0.8, 1.0],
        start_time: start_default(),
    };
    vec![
        StageConfig {
            name: "1_fmvss126".into(),
            scenarios: vec![swd(1.0)],
            min_iterations: 30,
            max_iterations: 70,
            promote_rmse_deg_s: 1.5,
        },
        StageConfig {
            name: "2_jturn".into(),
            scenarios: vec![jturn(0.7), swd(0.3)],
            min_iterations: 10,
            max_iterations: 40,
            promote_rmse_deg_s: 1.5,
        },
        StageConfig {
            name: "3_dlc".into(),
            scenarios: vec![
                ScenarioSpec::LaneChange {
                    weight: 0.5,
                    standard: iso2(),
                    speed_kmh: [50.0, 60.0],
                    mu: [0.8, 1.0],
                    start_x: dlc_start(),
                    vehicle_width: width(),
                },
                ScenarioSpec::FreeDriving {
                    weight: 0.2,
                    speed_kmh: [60.0, 90.0],
                    mu: [0.8, 1.0],
                    rms_amplitude_deg: free_rms(),
                    start_time: start_default(),
                },
                swd(0.15),
                jturn(0.15),
            ],
            min_iterations: 10,
            max_iterations: 40,
            promote_rmse_deg_s: 1.0,
        },
    ]
}

/// The keys `env.brake_lag` and `env.brake_dead_time`, which set the plant's brake line
/// beside its parameter set, refused with what to write instead: the set is the one source.
fn refuse_brake_line_keys(text: &str) -> anyhow::Result<()> {
    // a file that is not TOML gets its error from the full parse
    let Ok(table) = toml::from_str::<toml::Table>(text) else {
        return Ok(());
    };
    let Some(env) = table.get("env").and_then(|e| e.as_table()) else {
        return Ok(());
    };
    for key in ["brake_lag", "brake_dead_time"] {
        if let Some(v) = env.get(key) {
            let nominal = super::env::Vehicle::load(None)?;
            let p = nominal.set.params();
            anyhow::bail!(
                "env.{key} = {v}: the plant's brake line is its parameter set's (env.params, or \
                 without it the nominal Vehicle7 mapping of the reference car: brake_lag = {} s, \
                 brake_dead_time = {} s); write {key} = {v} in the [wheel_brake] table of the \
                 parameter file env.params names (`yawguard-learn flags [--params FILE] \
                 --vehicle-file OUT.toml` writes the set to start from) and remove it here",
                p.brake_lag(),
                p.brake_dead_time()
            );
        }
    }
    Ok(())
}

impl TrainConfig {
    /// Reads `path`; relative paths inside are taken relative to its directory.
    pub fn load(path: &Path) -> anyhow::Result<TrainConfig> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        refuse_brake_line_keys(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let mut cfg: TrainConfig =
            toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        if let Some(p) = &cfg.env.params {
            if p.is_relative() {
                let base = path.parent().unwrap_or(Path::new("."));
                cfg.env.params = Some(base.join(p));
            }
        }
        cfg.check()
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        Ok(cfg)
    }

    /// Checks ranges and sizes; the message names the key.
    pub fn check(&self) -> anyhow::Result<()> {
        use anyhow::bail;
        let e = &self.env;
        if !positive(e.step)
            || e.episode_time
                .partial_cmp(&e.step)
                .is_none_or(|o| o.is_lt())
        {
            bail!("env.step must be > 0 and env.episode_time >= env.step");
        }
        if e.decision_steps == 0 {
            bail!("env.decision_steps must be at least 1");
        }
        if !(positive(e.p_max) && e.p_max <= 400.0) {
            bail!("env.p_max = {} bar: expected 0 < p_max <= 400", e.p_max);
        }
        for (name, r) in &e.randomize {
            let known = match e.plant {
                PlantKind::Vehicle7 => dynamics::index_of(name).is_some(),
                PlantKind::Reference => dynamics::reference::RefParams::index_of(name).is_some(),
            };
            if !known {
                bail!(
                    "env.randomize.{name}: no such parameter of the {:?} plant",
                    e.plant
                );
            }
            if !(r[0] > 0.0 && r[0] <= r[1] && r[1] < 10.0) {
                bail!("env.randomize.{name} = {r:?}: expected factors 0 < lo <= hi < 10");
            }
        }
        let p = &self.ppo;
        if p.num_envs == 0 || p.epochs == 0 || p.minibatch == 0 {
            bail!("ppo.num_envs, ppo.epochs and ppo.minibatch must be at least 1");
        }
        if p.hidden.is_empty() || p.hidden.contains(&0) {
            bail!("ppo.hidden must list at least one non-zero layer size");
        }
        if !(0.0..=1.0).contains(&p.gamma) || !(0.0..=1.0).contains(&p.lambda) {
            bail!("ppo.gamma and ppo.lambda must lie in [0, 1]");
        }
        if !positive(p.learning_rate) || !positive(p.lr_min) || p.lr_max < p.lr_min {
            bail!("ppo.learning_rate, ppo.lr_min > 0 and ppo.lr_max >= ppo.lr_min needed");
        }
        if p.eval_every == 0 || p.checkpoint_every == 0 || p.eval_episodes == 0 {
            bail!("ppo.eval_every, ppo.checkpoint_every and ppo.eval_episodes must be at least 1");
        }
        if self.stages.is_empty() {
            bail!("stages: at least one stage needed");
        }
        for (i, s) in self.stages.iter().enumerate() {
            if s.scenarios.is_empty() {
                bail!("stages[{i}] ('{}'): no scenarios", s.name);
            }
            if s.max_iterations == 0 || s.min_iterations > s.max_iterations {
                bail!(
                    "stages[{i}] ('{}'): need 0 < min_iterations <= max_iterations",
                    s.name
                );
            }
            for sc in &s.scenarios {
                if !positive(sc.weight()) {
                    bail!("stages[{i}] ('{}'): scenario weights must be > 0", s.name);
                }
                check_scenario(sc)
                    .map_err(|m| anyhow::anyhow!("stages[{i}] ('{}'): {m}", s.name))?;
            }
        }
        Ok(())
    }
}

/// x > 0 (false for NaN).
fn positive(x: f64) -> bool {
    x > 0.0
}

/// The bounds a scenario's drawn ranges must lie within: (key, lowest, highest).
type Bounds = (&'static str, f64, f64);
const AMPLITUDE: Bounds = ("amplitude_deg", 0.0, 720.0);
const RATE: Bounds = ("rate_deg_s", 1.0, 5000.0);
const SPEED: Bounds = ("speed_kmh", 10.0, 250.0);
const MU: Bounds = ("mu", 0.05, 1.5);
const START: Bounds = ("start_time", 0.0, 60.0);
const RMS_AMPLITUDE: Bounds = ("rms_amplitude_deg", 0.0, 360.0);

fn check_scenario(s: &ScenarioSpec) -> Result<(), String> {
    let ranges: Vec<(Bounds, &Range)> = match s {
        ScenarioSpec::SineWithDwell {
            amplitude_deg,
            speed_kmh,
            mu,
            start_time,
            ..
        } => vec![
            (AMPLITUDE, amplitude_deg),
            (SPEED, speed_kmh),
            (MU, mu),
            (START, start_time),
        ],
        ScenarioSpec::JTurn {
            amplitude_deg,
            rate_deg_s,
            speed_kmh,
            mu,
            start_time,
            ..
        } => vec![
            (AMPLITUDE, amplitude_deg),
            (RATE, rate_deg_s),
            (SPEED, speed_kmh),
            (MU, mu),
            (START, start_time),
        ],
        ScenarioSpec::LaneChange {
            standard,
            speed_kmh,
            mu,
            ..
        } => {
            if standard != "iso3888_1" && standard != "iso3888_2" {
                return Err(format!(
                    "dlc standard '{standard}': expected iso3888_1 or iso3888_2"
                ));
            }
            vec![(SPEED, speed_kmh), (MU, mu)]
        }
        ScenarioSpec::FreeDriving {
            speed_kmh,
            mu,
            rms_amplitude_deg,
            start_time,
            ..
        } => vec![
            (SPEED, speed_kmh),
            (MU, mu),
            (RMS_AMPLITUDE, rms_amplitude_deg),
            (START, start_time),
        ],
    };
    for ((name, lo, hi), r) in ranges {
        if !(r[0] <= r[1] && r[0] >= lo && r[1] <= hi) {
            return Err(format!(
                "{} {name} = {r:?}: expected lo <= hi within [{lo}, {hi}]",
                s.name()
            ));
        }
    }
    Ok(())
}
