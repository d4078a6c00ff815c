//! The predictive safety filter (the paper's second and third contributions): keeps an AI
//! brake-pressure proposal where it is safe and corrects it where it is not, with minimal
//! intervention, by an MPC over the per-wheel pressures on the horizon, predicted by Vehicle7
//! from a parameter set (`dynamics`). FMI-free; `fmu/safety_filter` adapts it.
//!
//! One invocation ([`SafetyFilter::step`]), every `interval` (5 ms at 200 Hz):
//!
//! 1. [`horizon`]: steering and target yaw rate extended over N intervals (hold or
//!    first-order extrapolation from the previous sample).
//! 2. [`warm`]: P initialised from the shifted previous solution, the first interval set to
//!    the AI proposal or not.
//! 3. InitState: `dynamics::init_state_filtered` from the measurements (the same code
//!    calibration uses), its load-transfer filters (and roll mode) carried on over the
//!    measured accelerations of the invocations (`dynamics::advance_load_filters`).
//! 4. [`gradient`] mode: projected gradient descent on J(P) ([`loss`]) with exact adjoint
//!    gradients; or [`qp`] mode: one condensed QP with hard bounds and rate limits and
//!    slack-softened linearised slip limits, solved by Clarabel.
//! 5. The first interval's pressures are applied, each wheel's capped at the command that
//!    keeps the prediction's tyre within its slip limit where the command acts
//!    (`SafetyFilter::limit_slip_cap`; in gradient mode the same cap bounds the descent); the
//!    solution is kept for the next warm start. If the optimisation fails (non-finite values,
//!    solver failure) the output is the AI proposal clipped to the bounds and guarded against
//!    locking a wheel (below), with [`Status::Fallback`]; on non-finite inputs the clipped
//!    proposal itself.
//!
//! Brake hydraulics ([`actuator`]): the model is driven by the wheel pressures the commands
//! produce through the brake line of `dynamics::brake` (dead time, fractional intervals
//! exactly, then a first-order lag), from the filter's own estimate of the pressure at the
//! wheels (the same line run on the commands it issued); the horizon must then be longer
//! than the dead time, or no command on it acts within it.
//!
//! Where the numbers come from (one source): the `brake_lag` and `brake_dead_time` of the
//! parameter set the filter is built with ([`SafetyFilter::with_brake_line`]: the plant's set,
//! which may differ from the prediction model's; [`SafetyFilter::new`]: the prediction set's),
//! unless [`Config::brake_lag`] / [`Config::brake_dead_time`] override them. The horizon
//! follows from the line by default ([`AUTO_HORIZON`]): the dead time's whole intervals plus
//! [`HORIZON_PAST_DEAD_TIME`] = 6 intervals in which the commands act, so 6 (30 ms) for a plant
//! without hydraulics (plant7 with the Vehicle7 defaults) and 16 for the calibrated set's
//! 54 ms dead time at 5 ms. Vehicle7's step itself never applies the line, so the hydraulics
//! act once, in [`actuator`].
//!
//! Prediction grid: intervals of `interval` (the execution length) with `substeps` Heun
//! steps each. The defaults (5 ms, 2 sub-steps of 2.5 ms) are stable from
//! `min_speed` = 10 m/s up with the default prediction set, the calibrated one (wheel spin
//! is stiff at low speed and high load;
//! `predict::tests::prediction_grid_is_stable_above_min_speed`). The margin depends on the
//! car (the calibrated set's largest wheel-spin multiplier is 0.99; the uncalibrated nominal
//! mapping's is 1.17 at 10 m/s and 1.5 rad of steering, where its outer front wheel carries
//! about 6 kN: it needs 3 sub-steps): [`SafetyFilter::grid_margin`] finds the least stable
//! point for the filter's prediction set and [`SafetyFilter::stable_substeps`] the sub-steps
//! that fix it (the FMU warns at initialisation). Below `min_speed` the filter
//! passes the clipped proposal through ([`Status::Passive`]), guarded against locking a wheel
//! without the prediction: a wheel whose measured braking slip is beyond its axle's limit is
//! released, any other capped at the pressure whose brake torque the tyre takes at the limit
//! slip and at the pressure at the onset of its last lock, which rises again at
//! `lock_recovery_rate` while the wheel stays within its limit; below `guard_cutoff_speed`
//! (2 m/s) the guard hands the brakes back and the clipped proposal passes unguarded.

pub mod actuator;
pub mod gradient;
pub mod horizon;
pub mod loss;
pub mod predict;
pub mod qp;
pub mod warm;

#[cfg(test)]
mod tests;

use dynamics::{
    init_state_filtered, BrakeLine, Measurement, ParameterSet, Params, State, N_LOAD_FILTERS,
};
use num_dual::DualSVec64;
use serde::{Deserialize, Serialize};

pub use actuator::Actuator;
pub use horizon::Extrapolation;
pub use loss::Weights;
pub use qp::QpSettings;
pub use warm::InitMode;

use horizon::History;
use loss::{evaluate, Horizon};
use predict::{Layout, Model};

/// Which optimiser the filter runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Mode {
    /// Projected gradient descent on the soft-penalty loss (the paper's).
    #[default]
    Gradient,
    /// One QP with hard bounds, rate limits and softened linearised slip limits (Clarabel).
    Qp,
}

impl Mode {
    /// The FMI integer code (0 gradient, 1 QP).
    pub fn code(self) -> i32 {
        match self {
            Mode::Gradient => 0,
            Mode::Qp => 1,
        }
    }

    /// From the FMI integer code.
    pub fn from_code(c: i32) -> Option<Self> {
        match c {
            0 => Some(Mode::Gradient),
            1 => Some(Mode::Qp),
            _ => None,
        }
    }
}

/// How the gradient mode chooses its step size.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum StepRule {
    /// alpha at every iteration ([`Config::step_size`]).
    Fixed,
    /// alpha at the first iteration, then the Barzilai-Borwein step s.s / s.y from the last
    /// two iterates and gradients (a curvature estimate along the step, no extra roll-out),
    /// kept within [alpha, [`Config::step_size_max`]]; alpha where s.y <= 0. The default
    /// since 2026-12-18: under the calibrated brake dead time two fixed steps of 0.05 moved
    /// a bad proposal too little (BENCHMARKS.md, "gradient mode under the dead time").
    #[default]
    BarzilaiBorwein,
}

impl StepRule {
    /// The FMI integer code (0 fixed, 1 Barzilai-Borwein).
    pub fn code(self) -> i32 {
        match self {
            StepRule::Fixed => 0,
            StepRule::BarzilaiBorwein => 1,
        }
    }

    /// From the FMI integer code.
    pub fn from_code(c: i32) -> Option<Self> {
        match c {
            0 => Some(StepRule::Fixed),
            1 => Some(StepRule::BarzilaiBorwein),
            _ => None,
        }
    }
}

/// What an invocation ended with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Status {
    /// The optimised pressures are applied.
    #[default]
    Ok,
    /// The optimisation failed: the AI proposal clipped to the bounds is applied, guarded
    /// against locking a wheel (`SafetyFilter::guard_proposal`; not on non-finite inputs).
    Fallback,
    /// Below `min_speed` (or not yet invoked): the clipped AI proposal passes through, guarded
    /// against locking a wheel above `guard_cutoff_speed` (`SafetyFilter::guard_proposal`).
    Passive,
}

impl Status {
    /// The FMI integer code (0 ok, 1 fallback, 2 passive).
    pub fn code(self) -> i32 {
        match self {
            Status::Ok => 0,
            Status::Fallback => 1,
            Status::Passive => 2,
        }
    }
}

/// Settings of the filter (each an FMI parameter of the FMU).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Config {
    /// Optimiser.
    pub mode: Mode,
    /// Horizon length N in intervals; [`AUTO_HORIZON`] (0, the default): the brake line's
    /// whole intervals of dead time plus [`HORIZON_PAST_DEAD_TIME`] ([`SafetyFilter::horizon`]
    /// is the one in use).
    pub horizon: usize,
    /// Heun steps of the prediction model per interval.
    pub substeps: usize,
    /// Interval (execution) length \[s\].
    pub interval: f64,
    /// Horizon construction of steering and target.
    pub extrapolation: Extrapolation,
    /// Initialisation of P.
    pub init_mode: InitMode,
    /// Gradient iterations per invocation.
    pub iterations: usize,
    /// Step size alpha of the gradient descent (on pressures scaled by [`loss::P_REF`]).
    pub step_size: f64,
    /// Step-size rule of the gradient descent.
    #[serde(default)]
    pub step_rule: StepRule,
    /// Largest step of [`StepRule::BarzilaiBorwein`] (same scale as `step_size`).
    #[serde(default = "default_step_size_max")]
    pub step_size_max: f64,
    /// Largest pressure \[bar\].
    pub max_pressure: f64,
    /// No optimisation below this speed [m/s].
    pub min_speed: f64,
    /// Below this |vx| [m/s] the passive guard hands the brakes back: the clipped proposal
    /// passes unguarded (`SafetyFilter::guard_proposal`), as production ABS does below its
    /// cut-off speed; in [0, `min_speed`].
    #[serde(default = "default_guard_cutoff_speed")]
    pub guard_cutoff_speed: f64,
    /// Rate [bar/s] at which the passive guard's memory of a wheel's lock pressure rises again
    /// while that wheel's slip is within its limit (`SafetyFilter::guard_proposal`); > 0.
    #[serde(default = "default_lock_recovery_rate")]
    pub lock_recovery_rate: f64,
    /// The share of the prediction model's tyre force at the limit slip that the cap on the
    /// optimiser's command allows (`SafetyFilter::limit_slip_cap`); in (0, 1]. Near its
    /// peak the slip is ill-conditioned in the force: a model tyre a few per cent stronger
    /// than the car's at large slip angles lets the wheel far past the limit.
    #[serde(default = "default_slip_cap_grip")]
    pub slip_cap_grip: f64,
    /// Loss weights and limits.
    pub weights: Weights,
    /// QP mode settings.
    pub qp: QpSettings,
    /// Time constant of the brake line's first-order lag in the prediction \[s\] (0: none);
    /// `None`: the prediction parameter set's `brake_lag`.
    #[serde(default)]
    pub brake_lag: Option<f64>,
    /// Dead time of the brake line in the prediction \[s\] (fractional intervals exactly;
    /// 0: none); `None`: the prediction parameter set's `brake_dead_time`.
    #[serde(default)]
    pub brake_dead_time: Option<f64>,
}

fn default_step_size_max() -> f64 {
    0.5
}

/// 2 m/s (7.2 km/h): the filter's slip ratio is (omega R - vx) / max(|vx|, `slip_v_low`) with
/// the calibrated set's `slip_v_low` = 5 m/s, so near standstill a braked wheel's slip says
/// little about its grip (a wheel that stops a few tenths of a second before the car reads
/// "locked" down to 0.6 m/s), while a wheel locked from 2 m/s slides at most v^2 / (2 mu g)
/// = 0.2 m at mu 1 (0.4 m at mu 0.5), at a speed where no yaw motion worth guarding is left.
fn default_guard_cutoff_speed() -> f64 {
    2.0
}

/// 100 bar/s: a wheel that locked at p bar is allowed p again once it has spun up, and 10 bar
/// more per 100 ms it stays within its limit, the slow build-up phase of an ABS cycle (the
/// memory is forgotten when it reaches `max_pressure`, 2 s from 0 at the defaults).
fn default_lock_recovery_rate() -> f64 {
    100.0
}

/// 0.85: of 1.0, 0.9 and 0.85, the largest that kept every braked wheel of the reference
/// plant's four maneuvers within its limit in both modes (RESULTS.md, section 5: at 0.9 the
/// J-turn's outer front wheel reached -0.124 for 30 ms; at 1.0, -0.144 for 80 ms).
fn default_slip_cap_grip() -> f64 {
    0.85
}

/// [`Config::horizon`] for a horizon that follows from the brake line's dead time.
pub const AUTO_HORIZON: usize = 0;

/// The intervals an automatic horizon extends past the whole intervals of the brake line's
/// dead time (the intervals in which the first command acts on the prediction: 6 x 5 ms).
pub const HORIZON_PAST_DEAD_TIME: usize = 6;

/// The longest horizon \[intervals\], explicit or automatic.
pub const MAX_HORIZON: usize = 50;

impl Default for Config {
    fn default() -> Self {
        Config {
            mode: Mode::Gradient,
            horizon: AUTO_HORIZON,
            substeps: 2,
            interval: 0.005,
            extrapolation: Extrapolation::Linear,
            init_mode: InitMode::AiFirst,
            iterations: 2,
            step_size: 0.05,
            step_rule: StepRule::BarzilaiBorwein,
            step_size_max: default_step_size_max(),
            max_pressure: 200.0,
            min_speed: 10.0,
            guard_cutoff_speed: default_guard_cutoff_speed(),
            lock_recovery_rate: default_lock_recovery_rate(),
            slip_cap_grip: default_slip_cap_grip(),
            weights: Weights::default(),
            qp: QpSettings::default(),
            brake_lag: None,
            brake_dead_time: None,
        }
    }
}

impl Config {
    /// The brake line's (lag, dead time) \[s\]: the overrides, else those of `params`.
    pub fn hydraulics(&self, params: &Params<f64>) -> (f64, f64) {
        (
            self.brake_lag.unwrap_or(params.brake_lag()),
            self.brake_dead_time.unwrap_or(params.brake_dead_time()),
        )
    }

    /// Checks the settings; the message names the setting and the allowed range.
    pub fn validate(&self) -> Result<(), String> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{name} = {v}: must be finite and > 0"))
            }
        };
        let nonneg = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(format!("{name} = {v}: must be finite and >= 0"))
            }
        };
        if self.horizon != AUTO_HORIZON && !(1..=MAX_HORIZON).contains(&self.horizon) {
            return Err(format!(
                "horizon = {}: must be {AUTO_HORIZON} (automatic: the brake line's dead time \
                 plus {HORIZON_PAST_DEAD_TIME} intervals) or in 1..={MAX_HORIZON}",
                self.horizon
            ));
        }
        if !(1..=20).contains(&self.substeps) {
            return Err(format!("substeps = {}: must be in 1..=20", self.substeps));
        }
        if self.iterations > 100 {
            return Err(format!(
                "iterations = {}: must be in 0..=100",
                self.iterations
            ));
        }
        pos("interval", self.interval)?;
        pos("max_pressure", self.max_pressure)?;
        nonneg("step_size", self.step_size)?;
        nonneg("step_size_max", self.step_size_max)?;
        nonneg("min_speed", self.min_speed)?;
        nonneg("guard_cutoff_speed", self.guard_cutoff_speed)?;
        if self.guard_cutoff_speed > self.min_speed {
            return Err(format!(
                "guard_cutoff_speed = {} m/s: must be in [0, min_speed = {} m/s] (above \
                 min_speed the optimisation relies on the same slip ratios, and a failed one \
                 falls back to the guard)",
                self.guard_cutoff_speed, self.min_speed
            ));
        }
        pos("lock_recovery_rate", self.lock_recovery_rate)?;
        if !(self.slip_cap_grip > 0.0 && self.slip_cap_grip <= 1.0) {
            return Err(format!(
                "slip_cap_grip = {}: must be in (0, 1]",
                self.slip_cap_grip
            ));
        }
        let w = &self.weights;
        for (n, v) in [
            ("weight_yaw_rate", w.yaw),
            ("yaw_rate_tolerance", w.yaw_tolerance),
            ("weight_ai", w.ai),
            ("weight_smooth", w.smooth),
            ("weight_slip", w.slip),
            ("weight_ax", w.ax),
        ] {
            nonneg(n, v)?;
        }
        pos("slip_limit_front", w.slip_limit_front)?;
        pos("slip_limit_rear", w.slip_limit_rear)?;
        pos("ax_limit", w.ax_limit)?;
        pos("pressure_rate_limit", self.qp.rate_limit)?;
        for (name, v) in [
            ("brake_lag", self.brake_lag),
            ("brake_dead_time", self.brake_dead_time),
        ] {
            if let Some(v) = v {
                nonneg(name, v)?;
                if v > 1.0 {
                    return Err(format!("{name} = {v} s: must be in [0, 1]"));
                }
            }
        }
        if self.qp.max_iterations == 0 {
            return Err("qp_max_iterations = 0: must be >= 1".into());
        }
        Ok(())
    }
}

/// One invocation's inputs (CONVENTIONS.md names and units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FilterInput {
    /// Measured plant signals.
    pub measurement: Measurement<f64>,
    /// Steering-wheel angle \[rad\].
    pub steering_wheel_angle: f64,
    /// Target yaw rate [rad/s].
    pub yaw_rate_target: f64,
    /// The AI's proposal brake_pressure_ai_fl..rr \[bar\].
    pub ai_pressure: [f64; 4],
}

/// One invocation's outputs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct FilterOutput {
    /// brake_pressure_fl..rr \[bar\].
    pub pressure: [f64; 4],
    /// Euclidean norm of the correction, |pressure - ai| with the proposal clipped to the
    /// bounds \[bar\].
    pub intervention: f64,
    /// J of the applied horizon solution.
    pub cost: f64,
    /// Gradient iterations or interior-point iterations taken.
    pub iterations: u32,
    /// Largest predicted |slip ratio| over the horizon of the applied solution.
    pub max_slip: f64,
    /// How the invocation ended.
    pub status: Status,
}

/// Per-invocation data derived from the parameters.
pub struct Prepared {
    /// The parameters as 4-direction duals (slip-ratio derivatives).
    pub p4: Params<DualSVec64<4>>,
}

/// The filter: settings, prediction model and the memory between invocations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SafetyFilter {
    /// Settings.
    pub config: Config,
    /// Prediction model parameters (Vehicle7).
    params: Vec<f64>,
    /// The horizon in use \[intervals\]: [`Config::horizon`], or the automatic one.
    horizon: usize,
    /// The last solution over the horizon (warm start).
    solution: Vec<[f64; 4]>,
    /// The pressures applied last.
    applied: [f64; 4],
    /// The tyre relaxation lengths (front, rear) \[m\] of the plant's parameter set (the
    /// one the brake line comes from): the lead of the slip on the force that
    /// [`SafetyFilter::limit_slip_cap`] allows for (0: a plant whose tyres have none).
    #[serde(default)]
    plant_relaxation: [f64; 2],
    /// The brake line on the prediction grid run on the issued commands: the estimated
    /// pressure at the wheels at the last invocation and the commands on their way.
    brake: BrakeLine<f64>,
    /// The command issued at the last invocation, entered into `brake` at the next one.
    #[serde(default)]
    issued: Option<[f64; 4]>,
    /// The model's load-transfer filters (ax_load, ay_load, ay_load_rate, ax_load_rate, heave,
    /// heave_rate; `dynamics::load_filters`) run
    /// over the measured accelerations of the invocations so far, with the time and the
    /// measured (ax, ay) of the last one: the prediction starts with the car's roll and pitch
    /// (not at rest at the measured ax, ay).
    #[serde(default)]
    load_filters: Option<(f64, [f64; N_LOAD_FILTERS], (f64, f64))>,
    /// Per wheel, the passive guard's memory of the wheel's last lock (a cap on the proposal
    /// there, see [`SafetyFilter::guard_proposal`]); forgotten when the optimisation runs.
    #[serde(default)]
    lock_memory: [Option<LockMemory>; 4],
    steer_history: History,
    target_history: History,
    /// The last output.
    pub output: FilterOutput,
    /// The QP solver kept between invocations (not state: rebuilt when empty).
    #[serde(skip)]
    qp_cache: qp::QpCache,
}

/// What the passive guard remembers of one wheel's last lock ([`SafetyFilter::guard_proposal`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct LockMemory {
    /// The estimated pressure at the wheel at the lock's onset (the first guarded invocation
    /// that saw its slip past the limit), raised by [`Config::lock_recovery_rate`] times the
    /// interval at each later guarded invocation that sees the slip within the limit \[bar\].
    pressure: f64,
    /// The wheel's slip was past the limit at the last guarded invocation.
    locked: bool,
}

/// Longest time between invocations \[s\] over which the load-transfer filters are carried
/// on (longer: the measurements in between are unknown, they restart at rest).
pub const LOAD_FILTER_GAP: f64 = 0.05;

fn clip(p: [f64; 4], p_max: f64) -> [f64; 4] {
    p.map(|v| {
        if v.is_finite() {
            v.clamp(0.0, p_max)
        } else {
            0.0
        }
    })
}

fn norm(a: [f64; 4], b: [f64; 4]) -> f64 {
    a.iter()
        .zip(&b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// The pressure \[bar\] at wheel `w` whose brake torque equals its tyre's braking force at
/// the slip ratio -`limit` (the prediction model's tyre at the load and slip angle of the
/// outputs `o`): the largest steady pressure that keeps that wheel within the limit.
fn limit_slip_pressure(p: &Params<f64>, o: &dynamics::Outputs<f64>, w: usize, limit: f64) -> f64 {
    let fx = dynamics::tyre::magic_formula(p, o.fz[w], o.slip_angle[w].tan(), -limit).fx;
    fx.abs() * p.wheel_radius() / dynamics::wheel::brake_gains(p)[w]
}

impl SafetyFilter {
    /// A filter predicting with the parameter set `set` and its brake line (unless the config
    /// overrides it); fails on invalid settings.
    pub fn new(config: Config, set: &ParameterSet) -> Result<Self, String> {
        Self::with_brake_line(config, set, set)
    }

    /// A filter predicting with the parameter set `set` and the brake line (`brake_lag`,
    /// `brake_dead_time`) of `plant`, the set of the plant it brakes (unless the config
    /// overrides them), whose tyre relaxation lengths the limit-slip cap allows for
    /// (`SafetyFilter::limit_slip_cap`); fails on invalid settings.
    pub fn with_brake_line(
        config: Config,
        set: &ParameterSet,
        plant: &ParameterSet,
    ) -> Result<Self, String> {
        config.validate()?;
        let mut params = *set.params();
        let (lag, dead) = config.hydraulics(plant.params());
        for (name, v) in [("brake_lag", lag), ("brake_dead_time", dead)] {
            dynamics::index_of(name)
                .ok_or_else(|| name.to_string())
                .and_then(|i| dynamics::params::check_value(i, v).map_err(|e| e.to_string()))?;
        }
        params[dynamics::P::brake_lag] = lag;
        params[dynamics::P::brake_dead_time] = dead;
        let pp = plant.params();
        let mut filter = SafetyFilter {
            config,
            params: params.v.to_vec(),
            plant_relaxation: [pp.relaxation_length_front(), pp.relaxation_length_rear()],
            horizon: 0,
            solution: Vec::new(),
            applied: [0.0; 4],
            brake: Self::line(&params, config.interval),
            issued: None,
            load_filters: None,
            lock_memory: [None; 4],
            steer_history: History::default(),
            target_history: History::default(),
            output: FilterOutput {
                status: Status::Passive,
                ..Default::default()
            },
            qp_cache: qp::QpCache::default(),
        };
        filter.horizon = filter.resolve_horizon()?;
        Ok(filter)
    }

    /// The horizon for the configured interval: the explicit one, or the dead time's whole
    /// intervals plus [`HORIZON_PAST_DEAD_TIME`]; an error if the dead time fills it.
    fn resolve_horizon(&self) -> Result<usize, String> {
        let c = &self.config;
        let dead = self.params().brake_dead_time();
        let d = Self::line(&self.params(), c.interval).coefficients().delay;
        if c.horizon == AUTO_HORIZON {
            let n = d + HORIZON_PAST_DEAD_TIME;
            if n > MAX_HORIZON {
                return Err(format!(
                    "brake_dead_time = {dead} s is {d} whole intervals of {} s: the automatic \
                     horizon ({n}) is longer than {MAX_HORIZON}; give the horizon or a longer \
                     interval",
                    c.interval
                ));
            }
            return Ok(n);
        }
        if d >= c.horizon {
            return Err(format!(
                "brake_dead_time = {dead} s is {d} whole intervals of {} s: the horizon ({}) \
                 must be longer, or no command on it acts within it",
                c.interval, c.horizon
            ));
        }
        Ok(c.horizon)
    }

    /// The horizon in use \[intervals\] ([`Config::horizon`], or the automatic one).
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// A new interval (execution length) \[s\]: the horizon follows (if automatic) and the
    /// memory is forgotten ([`SafetyFilter::reset`]); an error if the dead time then fills
    /// the horizon (the filter is left unchanged).
    pub fn set_interval(&mut self, interval: f64) -> Result<(), String> {
        if !(interval.is_finite() && interval > 0.0) {
            return Err(format!("interval = {interval} s: must be finite and > 0"));
        }
        let mut next = self.clone();
        next.config.interval = interval;
        next.horizon = next.resolve_horizon()?;
        next.reset();
        *self = next;
        Ok(())
    }

    /// The released brake line of `params` on the grid `interval`.
    fn line(params: &Params<f64>, interval: f64) -> BrakeLine<f64> {
        BrakeLine::from_params(params, interval)
    }

    /// The estimated pressure at the wheels at the last invocation (the brake line run on
    /// the commands issued before it) \[bar\].
    pub fn wheel_pressure(&self) -> [f64; 4] {
        self.brake.pressure()
    }

    /// The brake line's (lag, dead time) \[s\] the prediction uses.
    pub fn hydraulics(&self) -> (f64, f64) {
        let p = self.params();
        (p.brake_lag(), p.brake_dead_time())
    }

    /// The prediction model's parameters (with the brake line's values the filter uses).
    pub fn params(&self) -> Params<f64> {
        let mut p = Params::defaults();
        for (d, v) in p.v.iter_mut().zip(&self.params) {
            *d = *v;
        }
        p
    }

    /// Forgets the memory (warm start, history, last output): a new run.
    pub fn reset(&mut self) {
        self.solution.clear();
        self.applied = [0.0; 4];
        self.brake = Self::line(&self.params(), self.config.interval);
        self.issued = None;
        self.load_filters = None;
        self.lock_memory = [None; 4];
        self.steer_history.clear();
        self.target_history.clear();
        self.output = FilterOutput {
            status: Status::Passive,
            ..Default::default()
        };
    }

    /// The prediction model on the configured grid.
    pub fn model(&self) -> Model {
        Model {
            params: self.params(),
            interval: self.config.interval,
            substeps: self.config.substeps,
            layout: Layout::new(),
        }
    }

    /// Where the prediction grid (interval, `substeps`) is least stable for this filter's
    /// prediction set from `min_speed` up ([`predict::Model::grid_margin`]); where it is
    /// [`predict::GridMargin::unstable`], a wheel-speed error grows over the horizon that
    /// the car itself would damp.
    pub fn grid_margin(&self) -> predict::GridMargin {
        self.model().grid_margin(self.config.min_speed)
    }

    /// The fewest sub-steps (from the configured ones up to 20) with which the grid is stable
    /// for this prediction set from `min_speed` up; `None` if none of them is.
    pub fn stable_substeps(&self) -> Option<usize> {
        let model = self.model();
        (self.config.substeps..=20).find(|&n| {
            !Model {
                substeps: n,
                ..model.clone()
            }
            .grid_margin(self.config.min_speed)
            .unstable()
        })
    }

    /// The last solution over the horizon (the next warm start).
    pub fn solution(&self) -> &[[f64; 4]] {
        &self.solution
    }

    /// The horizon's steering, targets and pressures for an invocation at time `t`
    /// (records the history), and the prediction's initial state.
    fn horizon_inputs(&mut self, t: f64, inp: &FilterInput) -> (Horizon, State<f64>) {
        let c = &self.config;
        let (n, dt) = (self.horizon, c.interval);
        let s_slope = self.steer_history.push(t, inp.steering_wheel_angle);
        let r_slope = self.target_history.push(t, inp.yaw_rate_target);
        let how = c.extrapolation;
        // steering over interval k at its midpoint, target at its end
        let swa = horizon::extend(how, inp.steering_wheel_angle, s_slope, dt, 0.5, n);
        let target = horizon::extend(how, inp.yaw_rate_target, r_slope, dt, 1.0, n);
        let ai = clip(inp.ai_pressure, c.max_pressure);
        // the hydraulics: the line advanced over the last interval by the command issued then,
        // so at the pressure at the wheels now, with the commands on their way
        if let Some(c) = self.issued.take() {
            self.brake.step(c);
        }
        let h = Horizon {
            swa,
            target,
            ai,
            previous: self.applied,
            interval: dt,
            actuator: Actuator::from_line(self.brake.clone()),
        };
        // InitState with the pressures acting at the wheels now (without hydraulics in the
        // prediction: those applied last)
        let u = predict::input(inp.steering_wheel_angle, self.brake.pressure());
        let params = self.params();
        let filters = self.advance_load_filters(&params, t, &inp.measurement);
        let (x0, _) = init_state_filtered(&params, &u, &inp.measurement, filters);
        (h, x0)
    }

    /// The load-transfer filter states at time `t`: the last invocation's advanced by the
    /// measured accelerations over the time since (at most [`LOAD_FILTER_GAP`]; after a longer
    /// gap, at the first invocation, or on non-finite values, at rest at the measured ones).
    fn advance_load_filters(
        &mut self,
        p: &Params<f64>,
        t: f64,
        m: &Measurement<f64>,
    ) -> [f64; N_LOAD_FILTERS] {
        let at_rest = dynamics::load_filters_at_rest(p, m.ax, m.ay);
        let acc = (m.ax, m.ay);
        let f = match self.load_filters {
            Some((t0, f, _)) if t == t0 => f,
            Some((t0, f, a0)) if t > t0 && t - t0 <= LOAD_FILTER_GAP => {
                dynamics::advance_load_filters(p, &f, a0, acc, t - t0)
            }
            _ => at_rest,
        };
        let f = if f.iter().all(|v| v.is_finite()) {
            f
        } else {
            at_rest
        };
        self.load_filters = f.iter().all(|v| v.is_finite()).then_some((t, f, acc));
        f
    }

    /// One invocation at time `t` \[s\]: returns (and keeps) the output.
    pub fn step(&mut self, t: f64, inp: &FilterInput) -> FilterOutput {
        let (h, x0) = self.horizon_inputs(t, inp);
        let c = self.config;
        let ai = h.ai;
        let finite_inputs = inp.measurement.vx.is_finite()
            && x0.to_array().iter().all(|v| v.is_finite())
            && h.swa.iter().chain(&h.target).all(|v| v.is_finite());
        let swa = inp.steering_wheel_angle;
        if !finite_inputs || inp.measurement.vx < c.min_speed {
            if !finite_inputs {
                return self.finish_passthrough(ai, ai, Status::Fallback);
            }
            let guarded = self.guard_proposal(&x0, swa, ai);
            return self.finish_passthrough(guarded, ai, Status::Passive);
        }
        let model = self.model();
        let prep = Prepared {
            p4: model.params.cast(),
        };
        let mut p = warm::initial(c.init_mode, &self.solution, ai, self.horizon);
        // the states over the dead time: the same for every P, rolled out once
        let prefix = gradient::fixed_prefix(&model, &h, &x0, &p);
        let iterations = match c.mode {
            Mode::Gradient => {
                // the wheels' limit-slip caps at the warm start's roll-out bound the descent, so
                // it plans with the pressures the cap lets through (the other wheels take over)
                let warm = model.rollout_from(&prefix, &h.swa, &h.actuator.wheel_pressures(&p));
                let cap = self.limit_slip_cap(&model, &h, &warm, p[0]);
                let upper = cap.map(|v| v.min(c.max_pressure));
                let ok = gradient::descend(
                    &model,
                    &prep,
                    &c.weights,
                    &h,
                    &prefix,
                    &mut p,
                    c.iterations,
                    c.step_size,
                    c.step_size_max,
                    c.step_rule,
                    upper,
                );
                if !ok {
                    let guarded = self.guard_proposal(&x0, swa, ai);
                    return self.finish_passthrough(guarded, ai, Status::Fallback);
                }
                c.iterations as u32
            }
            Mode::Qp => {
                let cache = &mut self.qp_cache;
                let solved = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    qp::solve_cached(
                        &model,
                        &prep,
                        &c.weights,
                        &h,
                        &prefix,
                        &p,
                        c.max_pressure,
                        &c.qp,
                        cache,
                    )
                }));
                if solved.is_err() {
                    // a solver that panicked is not reused
                    self.qp_cache = qp::QpCache::default();
                }
                match solved {
                    Ok(Some(sol)) => {
                        p = sol.p;
                        sol.iterations
                    }
                    _ => {
                        let guarded = self.guard_proposal(&x0, swa, ai);
                        return self.finish_passthrough(guarded, ai, Status::Fallback);
                    }
                }
            }
        };
        let x = model.rollout_from(&prefix, &h.swa, &h.actuator.wheel_pressures(&p));
        let v = evaluate(&c.weights, &h, &model.layout, &prep.p4, &x, &p, false);
        if !v.cost.is_finite() || p.iter().flatten().any(|q| !q.is_finite()) {
            let guarded = self.guard_proposal(&x0, swa, ai);
            return self.finish_passthrough(guarded, ai, Status::Fallback);
        }
        let cap = self.limit_slip_cap(&model, &h, &x, p[0]);
        let applied: [f64; 4] = std::array::from_fn(|w| p[0][w].min(cap[w]));
        p[0] = applied;
        self.lock_memory = [None; 4];
        self.solution = p;
        self.record(applied);
        self.output = FilterOutput {
            pressure: applied,
            intervention: norm(applied, ai),
            cost: v.cost,
            iterations,
            max_slip: v.max_slip,
            status: Status::Ok,
        };
        self.output
    }

    /// Per wheel, the largest command that, held, keeps the prediction model's tyre within the
    /// axle's slip limit where it acts (the intervals after the dead time, at the loads and
    /// slip angles of the roll-out `x` of the pressures `p0` first; infinite where nothing
    /// limits it): the cap on the optimiser's first command (both modes) and the gradient
    /// mode's upper bound.
    ///
    /// Per wheel and acting interval k the cap is the wheel pressure whose brake torque equals
    /// [`Config::slip_cap_grip`] times the tyre's braking force at the limit slip (as in
    /// [`SafetyFilter::guard_proposal`], there without the factor), applied to
    /// Q_k + tau dQ_k/dt with tau = sigma / max(|vx|, `slip_v_low`) (sigma the axle's
    /// relaxation length of the plant's set, as for the brake line: 0 for a plant whose tyres
    /// have none, e.g. Vehicle7 with its defaults): a tyre whose force lags its slip by tau
    /// lets the wheel's slip lead the force, so a wheel whose brake pressure rises at dQ/dt
    /// reaches the slip of the steady pressure Q + tau dQ/dt. Q_k is affine in the held command
    /// through the brake line (the commands already on their way, plus the step response), so
    /// the cap is the smallest over k of (limit pressure - the part already in the line) / the
    /// step response; a wheel the line alone takes past its limit gets 0 bar. A wheel whose
    /// measured braking slip (the state `x[0]`) is already past its limit, where the model's
    /// tyre was stronger than the car's, gets at most its estimated pressure now times
    /// limit / |slip|.
    fn limit_slip_cap(
        &self,
        model: &Model,
        h: &Horizon,
        x: &[[f64; dynamics::NX]],
        p0: [f64; 4],
    ) -> [f64; 4] {
        let p = &model.params;
        let n = h.swa.len();
        let d = h.fixed_intervals();
        // the wheel pressures of the commands already issued, and those of 1 bar held from now
        let pending = h.actuator.wheel_pressures(&vec![[0.0; 4]; n]);
        let unit = Actuator::from_line(BrakeLine::new(*h.actuator.line.coefficients()))
            .wheel_pressures(&vec![[1.0; 4]; n]);
        let now = h.actuator.line.pressure();
        let [front, rear] = self.plant_relaxation;
        let sigma = [front, front, rear, rear];
        let grip = self.config.slip_cap_grip;
        let mut cap = [f64::INFINITY; 4];
        for k in d..n {
            let xe = State::from_array(&x[k + 1]);
            let q: [f64; 4] = std::array::from_fn(|w| pending[k][w] + p0[w] * unit[k][w]);
            let o = dynamics::outputs(p, &xe, &predict::input(h.swa[k], q));
            let v = xe.vx.abs().max(p.slip_v_low());
            for w in 0..4 {
                let limit = self.config.weights.slip_limit(w);
                let limit_pressure = grip * limit_slip_pressure(p, &o, w, limit);
                let lead = sigma[w] / (v * h.interval);
                let (before, unit_before) = if k == 0 {
                    (now[w], 0.0)
                } else {
                    (pending[k - 1][w], unit[k - 1][w])
                };
                let a = pending[k][w] + lead * (pending[k][w] - before);
                let b = unit[k][w] + lead * (unit[k][w] - unit_before);
                if b > 1e-9 && limit_pressure.is_finite() {
                    cap[w] = cap[w].min(((limit_pressure - a) / b).max(0.0));
                }
            }
        }
        // a wheel the measurements show past its limit already: at most its pressure now scaled
        // by limit / |slip| (the model's tyre was too strong for it)
        let p4: Params<DualSVec64<4>> = p.cast();
        let (measured, _) = predict::slip_ratios(&p4, &model.layout, &x[0], h.swa[0]);
        for (w, c) in cap.iter_mut().enumerate() {
            let limit = self.config.weights.slip_limit(w);
            if measured[w] < -limit {
                *c = c.min(now[w] * limit / -measured[w]);
            }
        }
        cap
    }

    /// Keeps the command issued now (warm start, smoothness, the hydraulics' history).
    fn record(&mut self, applied: [f64; 4]) {
        self.applied = applied;
        self.issued = Some(applied);
    }

    /// The clipped proposal `ai` as far as the measured state `x0` (steering `swa`) says it
    /// keeps every wheel within its axle's slip limit ([`Weights::slip_limit`]): what passes
    /// when the prediction is not used (below `min_speed`, or after a failed optimisation).
    ///
    /// - Below [`Config::guard_cutoff_speed`] (|vx|) `ai` passes unguarded and the memory is
    ///   forgotten: near standstill the slip ratio says little, and a guard that releases a
    ///   stopping car's brakes keeps it from coming to rest.
    /// - A wheel whose braking slip is beyond the limit is released (0 bar). At the onset of
    ///   such a lock (the first guarded invocation past the limit) the estimated pressure at its
    ///   brake then (the brake line's) is remembered ([`LockMemory`]): the pressure that locked
    ///   it, not the lower ones the line decays through while the wheel is still locked after
    ///   the release, which would ratchet the memory down to nothing.
    /// - Any other wheel's pressure is capped at the one whose brake torque equals the tyre's
    ///   braking force at the limit slip (the prediction model's tyre at the wheel's load and
    ///   slip angle now: the largest steady torque that keeps it within the limit) and at the
    ///   remembered lock pressure (the plant's tyre may lock earlier than the model's). From
    ///   the second guarded invocation with the wheel within its limit on, the memory rises at
    ///   [`Config::lock_recovery_rate`] (rate x interval per invocation) and is forgotten once
    ///   it reaches `max_pressure`, so one lock (on a patch of low friction, or in the
    ///   transient of a step in pressure) does not keep the wheel from braking for the rest of
    ///   the stop; a new lock replaces it with that lock's onset pressure.
    ///
    /// The commands already in the brake line still arrive.
    fn guard_proposal(&mut self, x0: &State<f64>, swa: f64, ai: [f64; 4]) -> [f64; 4] {
        let c = self.config;
        if x0.vx.abs() < c.guard_cutoff_speed {
            self.lock_memory = [None; 4];
            return ai;
        }
        let model = self.model();
        let p = &model.params;
        let p4: Params<DualSVec64<4>> = p.cast();
        let (kappa, _) = predict::slip_ratios(&p4, &model.layout, &x0.to_array(), swa);
        let o = dynamics::outputs(p, x0, &predict::input(swa, self.brake.pressure()));
        let wheel = self.brake.pressure();
        let rise = c.lock_recovery_rate * c.interval;
        let mut out = [0.0; 4];
        for w in 0..4 {
            let limit = c.weights.slip_limit(w);
            let memory = &mut self.lock_memory[w];
            if kappa[w] < -limit {
                *memory = Some(match *memory {
                    Some(m) if m.locked => m,
                    _ => LockMemory {
                        pressure: wheel[w],
                        locked: true,
                    },
                });
                continue;
            }
            if let Some(m) = memory.as_mut() {
                if m.locked {
                    m.locked = false;
                } else {
                    m.pressure += rise;
                }
            }
            if memory.is_some_and(|m| m.pressure >= c.max_pressure) {
                *memory = None;
            }
            let cap = limit_slip_pressure(p, &o, w, limit)
                .min(memory.map_or(f64::INFINITY, |m| m.pressure));
            if cap.is_finite() {
                out[w] = ai[w].min(cap);
            }
        }
        out
    }

    /// Ends an invocation without the optimisation: `pressure` (the clipped proposal `ai`
    /// guarded by [`SafetyFilter::guard_proposal`], or `ai` itself) is applied.
    fn finish_passthrough(
        &mut self,
        pressure: [f64; 4],
        ai: [f64; 4],
        status: Status,
    ) -> FilterOutput {
        self.solution.clear();
        self.record(pressure);
        self.output = FilterOutput {
            pressure,
            intervention: norm(pressure, ai),
            cost: 0.0,
            iterations: 0,
            max_slip: 0.0,
            status,
        };
        self.output
    }
}
