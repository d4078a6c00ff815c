//! The RL environment: one closed loop of driver (the project's maneuvers and the target yaw
//! rate of `control::target`), plant (Vehicle7 with a parameter set, or the reference plant)
//! and the policy's four brake pressures, on the 1 ms grid, with random initial conditions
//! and noise; and [`VecEnv`], N of them stepped in parallel (rayon), each with its own seeded
//! generator so results do not depend on the thread count.
//!
//! Timing replicates the master's Gauss-Seidel loop `driver -> policy (every k) -> plant`:
//! at tick n the driver steps first (steering and target for t_{n+1}, from the pose at t_n),
//! the policy observes the plant at t_n with that steering and target, and its pressures
//! are held over the next k plant steps. The tracking error is taken at every tick as the
//! master's `rmse` metric takes it (plant yaw rate and driver target at the same t_n).

use super::config::{EnvConfig, NoiseConfig, PlantKind, RewardConfig, ScenarioSpec};
use super::reward::{huber, reward, RewardTerms};
use control::policy::{Observation, ACT_DIM, OBS_DIM};
use control::target::{TargetParams, TargetYawRate};
use dynamics::reference::{RefParams, ReferenceVehicle};
use dynamics::{BrakeLine, Input, Measurement, ParameterSet, Params, State, P};
use maneuver::dlc::{DlcCourse, DlcStandard, FollowerParams, PathFollower};
use maneuver::fmvss126::SineWithDwell;
use maneuver::free::{HumanParams, HumanSteering};
use maneuver::jturn::RampHold;
use maneuver::{Direction, Maneuver, Pose};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use std::f64::consts::PI;
use std::path::Path;
use std::sync::Arc;

const DEG: f64 = PI / 180.0;

/// The vehicle an environment simulates: a Vehicle7 parameter set (the plant for
/// [`PlantKind::Vehicle7`], and the source of the target's linear handling in both cases) and
/// the reference plant's parameters.
#[derive(Debug, Clone)]
pub struct Vehicle {
    /// Vehicle7 parameters (and their vehicle name).
    pub set: ParameterSet,
    /// Reference plant parameters.
    pub reference: RefParams,
}

impl Vehicle {
    /// From an optional Vehicle7 parameter file; without one, the nominal Vehicle7 mapping of
    /// the reference vehicle.
    pub fn load(params: Option<&Path>) -> anyhow::Result<Vehicle> {
        let reference = RefParams::escort();
        let set = match params {
            Some(p) => ParameterSet::load(p).map_err(|e| anyhow::anyhow!("{e}"))?,
            None => dynamics::reference::model::nominal_vehicle7(&reference),
        };
        Ok(Vehicle { set, reference })
    }

    /// A name for the policy file.
    pub fn name(&self, plant: PlantKind) -> String {
        match plant {
            PlantKind::Vehicle7 => format!("Vehicle7: {}", self.set.vehicle),
            PlantKind::Reference => format!(
                "reference plant: {} (target from {})",
                dynamics::reference::REF_VEHICLE,
                self.set.vehicle
            ),
        }
    }
}

/// What the environment reads off the plant at a decision instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantSignals {
    /// Longitudinal velocity [m/s].
    pub vx: f64,
    /// Lateral velocity [m/s].
    pub vy: f64,
    /// Longitudinal acceleration [m/s^2].
    pub ax: f64,
    /// Lateral acceleration [m/s^2].
    pub ay: f64,
    /// Yaw rate [rad/s].
    pub yaw_rate: f64,
    /// Side slip angle \[rad\].
    pub beta: f64,
    /// Wheel spin speeds [rad/s].
    pub wheel_speed: [f64; 4],
    /// Slip ratios \[1\].
    pub slip_ratio: [f64; 4],
    /// Pressures at the wheels \[bar\].
    pub brake_pressure_actual: [f64; 4],
}

/// The plant of one environment.
// V7 is the hot variant and holds its parameters and state inline (no pointer per step); it
// outgrew the lint's threshold with Vehicle7's relaxation states and lengths
#[allow(
    clippy::large_enum_variant,
    reason = "V7 is the variant every step uses: boxing it would add an indirection there"
)]
#[derive(Debug, Clone)]
enum Plant {
    V7 {
        base: Params<f64>,
        p: Params<f64>,
        x: State<f64>,
        u: Input<f64>,
        /// The brake line (`dynamics::brake`) in front of Vehicle7's brake input; `None`
        /// when it is off (the pressure at the wheel is the command).
        brake: Option<Box<BrakeLine<f64>>>,
    },
    Ref {
        base: RefParams,
        v: Box<ReferenceVehicle>,
    },
}

impl Plant {
    fn new(env: &EnvConfig, vehicle: &Vehicle) -> Plant {
        match env.plant {
            PlantKind::Vehicle7 => {
                // the whole plant is the set, its brake line included
                let p = *vehicle.set.params();
                let line = BrakeLine::from_params(&p, env.step);
                Plant::V7 {
                    base: p,
                    p,
                    x: State::straight(&p, 0.0),
                    u: Input::default(),
                    brake: (!line.is_off()).then(|| Box::new(line)),
                }
            }
            PlantKind::Reference => Plant::Ref {
                base: vehicle.reference,
                v: Box::new(ReferenceVehicle::new(vehicle.reference)),
            },
        }
    }

    /// Straight running at `vx0` on a road of friction `mu`, brakes released, at the origin;
    /// the parameters of `factors` (index, factor) scaled.
    fn reset(&mut self, vx0: f64, mu: f64, factors: &[(usize, f64)]) {
        match self {
            Plant::V7 {
                base,
                p,
                x,
                u,
                brake,
            } => {
                *p = *base;
                for &(i, f) in factors {
                    let info = &dynamics::PARAM_INFO[i];
                    p.v[i] = (p.v[i] * f).clamp(info.min, info.max);
                }
                p.v[P::mu as usize] = mu;
                if let Some(line) = brake {
                    // released, with the episode's (possibly randomised) parameters
                    **line = BrakeLine::from_params(p, line.coefficients().step);
                }
                *u = Input::default();
                // InitState from the measurements of straight running (DECISIONS.md 4)
                let w = dynamics::free_rolling_wheel_speeds(p, u, vx0, 0.0, 0.0);
                let m = Measurement {
                    ax: 0.0,
                    ay: 0.0,
                    vx: vx0,
                    vy: 0.0,
                    yaw_rate: 0.0,
                    wheel_speed: w,
                };
                *x = dynamics::init_state(p, u, &m).0;
            }
            Plant::Ref { base, v } => {
                let mut rp = *base;
                for &(i, f) in factors {
                    let info = &dynamics::reference::REF_PARAM_INFO[i];
                    rp.v[i] = (rp.v[i] * f).clamp(info.min, info.max);
                }
                let _ = rp.set_by_name("mu", mu);
                v.set_params(rp);
                v.reset_straight(vx0, 0.0);
            }
        }
    }

    #[inline]
    fn step(&mut self, input: &Input<f64>, h: f64) {
        match self {
            Plant::V7 { p, x, u, brake, .. } => {
                *u = *input;
                if let Some(line) = brake {
                    u.brake_pressure = line.step(input.brake_pressure);
                }
                *x = dynamics::step(p, x, u, h);
            }
            Plant::Ref { v, .. } => v.step(input, h),
        }
    }

    #[inline]
    fn pose(&self) -> Pose {
        match self {
            Plant::V7 { x, .. } => Pose {
                x: x.x,
                y: x.y,
                yaw: x.yaw,
                vx: x.vx,
            },
            Plant::Ref { v, .. } => {
                use dynamics::reference::model::idx;
                Pose {
                    x: v.state[idx::X],
                    y: v.state[idx::Y],
                    yaw: v.state[idx::YAW],
                    vx: v.state[idx::VX],
                }
            }
        }
    }

    #[inline]
    fn yaw_rate(&self) -> f64 {
        match self {
            Plant::V7 { x, .. } => x.yaw_rate,
            Plant::Ref { v, .. } => v.state[dynamics::reference::model::idx::R],
        }
    }

    fn signals(&self) -> PlantSignals {
        match self {
            Plant::V7 { p, x, u, brake, .. } => {
                let y = dynamics::outputs(p, x, u);
                let brake_pressure_actual = brake
                    .as_ref()
                    .map_or(y.brake_pressure_actual, |line| line.pressure());
                PlantSignals {
                    vx: y.vx,
                    vy: y.vy,
                    ax: y.ax,
                    ay: y.ay,
                    yaw_rate: y.yaw_rate,
                    beta: y.beta,
                    wheel_speed: y.wheel_speed,
                    slip_ratio: y.slip_ratio,
                    brake_pressure_actual,
                }
            }
            Plant::Ref { v, .. } => {
                let y = v.outputs();
                PlantSignals {
                    vx: y.vx,
                    vy: y.vy,
                    ax: y.ax,
                    ay: y.ay,
                    yaw_rate: y.yaw_rate,
                    beta: y.beta,
                    wheel_speed: y.wheel_speed,
                    slip_ratio: y.slip_ratio,
                    brake_pressure_actual: y.brake_pressure_actual,
                }
            }
        }
    }
}

/// Everything the environments of one stage share: settings, vehicle, the episode mix.
#[derive(Debug, Clone)]
pub struct EnvSetup {
    /// Environment settings.
    pub env: EnvConfig,
    /// Reward settings.
    pub reward: RewardConfig,
    /// The vehicle.
    pub vehicle: Vehicle,
    /// The episode mix.
    pub scenarios: Vec<ScenarioSpec>,
    /// The target's parameters for the vehicle (mu set per episode).
    pub target: TargetParams,
}

impl EnvSetup {
    /// A setup; the target yaw rate is the vehicle's own linear handling (`control::target`).
    pub fn new(
        env: EnvConfig,
        reward: RewardConfig,
        vehicle: Vehicle,
        scenarios: Vec<ScenarioSpec>,
    ) -> EnvSetup {
        let mut target = if env.target_nominal {
            TargetParams::for_vehicle(
                dynamics::reference::model::nominal_vehicle7(&vehicle.reference).params(),
            )
        } else {
            TargetParams::for_vehicle(vehicle.set.params())
        };
        target.friction_factor = env.target_friction_factor;
        target.lag_time_constant = env.target_lag;
        EnvSetup {
            env,
            reward,
            vehicle,
            scenarios,
            target,
        }
    }

    /// Plant steps per episode.
    pub fn ticks(&self) -> usize {
        (self.env.episode_time / self.env.step).round() as usize
    }

    /// Decisions per episode.
    pub fn decisions(&self) -> usize {
        self.ticks().div_ceil(self.env.decision_steps)
    }
}

/// What an episode was, and how it went.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EpisodeStats {
    /// Index of the scenario in the stage's mix.
    pub scenario: usize,
    /// Sum of rewards.
    pub ret: f64,
    /// Yaw-rate RMSE [deg/s] from the maneuver's start to the end.
    pub rmse_deg_s: f64,
    /// Largest |side slip| [deg].
    pub max_beta_deg: f64,
    /// Entry speed [m/s].
    pub vx0: f64,
    /// Road friction.
    pub mu: f64,
    /// Speed at the end [m/s].
    pub vx_end: f64,
}

/// The result of one decision step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult {
    /// The next observation (noisy), [`control::policy::OBSERVATION`] order.
    pub obs: [f64; OBS_DIM],
    /// The reward of the interval.
    pub reward: f64,
    /// Its terms.
    pub terms: RewardTerms,
    /// The episode ended (time limit) with this step.
    pub done: bool,
}

/// Normal sample by Box-Muller from two uniforms.
#[inline]
pub(crate) fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}

/// A standard normal sample for the environment's noise: the ziggurat of `rand_distr`
/// (mostly one 64-bit draw, a multiply and a table lookup per sample, against a log, a sqrt
/// and a cos for [`normal`]: the noise was a quarter of an env step's cost at k = 1).
#[inline]
fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(StandardNormal)
}

fn uniform(rng: &mut ChaCha8Rng, r: &[f64; 2]) -> f64 {
    if r[1] > r[0] {
        r[0] + (r[1] - r[0]) * rng.random::<f64>()
    } else {
        r[0]
    }
}

/// Mixes a seed with indices (splitmix64), for independent per-environment streams.
pub fn mix_seed(seed: u64, a: u64, b: u64) -> u64 {
    let mut z = seed
        ^ a.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ b.wrapping_mul(0xD1B5_4A32_D192_ED03).rotate_left(17);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One environment.
#[derive(Debug, Clone)]
pub struct Env {
    setup: Arc<EnvSetup>,
    plant: Plant,
    maneuver: Maneuver,
    mirror: bool,
    target: TargetYawRate,
    rng: ChaCha8Rng,
    noise: NoiseConfig,
    tick: usize,
    ticks: usize,
    swa: f64,
    stats: EpisodeStats,
    metric_from: f64,
    sq_err: f64,
    n_err: usize,
}

impl Env {
    /// An environment of `setup` (call [`Env::reset`] before stepping).
    pub fn new(setup: Arc<EnvSetup>) -> Env {
        let plant = Plant::new(&setup.env, &setup.vehicle);
        let noise = setup.env.noise.clone();
        let target = TargetYawRate::new(setup.target);
        let ticks = setup.ticks();
        Env {
            setup,
            plant,
            maneuver: Maneuver::Straight,
            mirror: false,
            target,
            rng: ChaCha8Rng::seed_from_u64(0),
            noise,
            tick: 0,
            ticks,
            swa: 0.0,
            stats: EpisodeStats::default(),
            metric_from: 0.0,
            sq_err: 0.0,
            n_err: 0,
        }
    }

    /// Replaces the noise settings (evaluation runs without noise).
    pub fn set_noise(&mut self, noise: NoiseConfig) {
        self.noise = noise;
    }

    /// The shared setup.
    pub fn setup(&self) -> &Arc<EnvSetup> {
        &self.setup
    }

    /// Statistics of the episode so far (complete after the step that returned `done`).
    pub fn stats(&self) -> EpisodeStats {
        let mut s = self.stats;
        s.rmse_deg_s = if self.n_err > 0 {
            (self.sq_err / self.n_err as f64).sqrt() / DEG
        } else {
            0.0
        };
        s
    }

    /// The steering-wheel angle the driver gives for the current tick \[rad\].
    pub fn steering(&self) -> f64 {
        self.swa
    }

    /// The target yaw rate for the current tick [rad/s].
    pub fn target(&self) -> f64 {
        self.target.yaw_rate_target
    }

    /// Current time \[s\].
    pub fn time(&self) -> f64 {
        self.tick as f64 * self.setup.env.step
    }

    fn pose(&self) -> Pose {
        let p = self.plant.pose();
        if self.mirror {
            Pose {
                y: -p.y,
                yaw: -p.yaw,
                ..p
            }
        } else {
            p
        }
    }

    /// The driver's step for the tick it is at: steering and target at t_{n+1} from the
    /// pose at t_n (the driver FMU's `do_step`).
    fn driver_step(&mut self) {
        let h = self.setup.env.step;
        let t1 = (self.tick + 1) as f64 * h;
        let pose = self.pose();
        let s = self.maneuver.steer(t1, &pose, h);
        self.swa = if self.mirror { -s } else { s };
        let vx = self.plant.pose().vx;
        self.target.step(self.swa, vx, h);
    }

    /// Starts an episode drawn with `seed` (scenario from the mix, initial conditions,
    /// noise stream); returns the first observation.
    pub fn reset(&mut self, seed: u64) -> [f64; OBS_DIM] {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let setup = self.setup.clone();
        let total: f64 = setup.scenarios.iter().map(|s| s.weight()).sum();
        let mut pick = rng.random::<f64>() * total;
        let mut index = setup.scenarios.len() - 1;
        for (i, s) in setup.scenarios.iter().enumerate() {
            if pick < s.weight() {
                index = i;
                break;
            }
            pick -= s.weight();
        }
        let dir = if rng.random::<f64>() < 0.5 {
            Direction::Left
        } else {
            Direction::Right
        };
        let (maneuver, vx0, mu, from, mirror) = match &setup.scenarios[index] {
            ScenarioSpec::SineWithDwell {
                amplitude_deg,
                speed_kmh,
                mu,
                start_time,
                ..
            } => {
                let start = uniform(&mut rng, start_time);
                let m = Maneuver::SineWithDwell(SineWithDwell::standard(
                    uniform(&mut rng, amplitude_deg) * DEG,
                    dir,
                    start,
                ));
                (
                    m,
                    uniform(&mut rng, speed_kmh) / 3.6,
                    uniform(&mut rng, mu),
                    start,
                    false,
                )
            }
            ScenarioSpec::JTurn {
                amplitude_deg,
                rate_deg_s,
                speed_kmh,
                mu,
                start_time,
                ..
            } => {
                let start = uniform(&mut rng, start_time);
                let m = Maneuver::JTurn(RampHold {
                    amplitude: uniform(&mut rng, amplitude_deg) * DEG,
                    direction: dir,
                    rate: uniform(&mut rng, rate_deg_s) * DEG,
                    start_time: start,
                });
                (
                    m,
                    uniform(&mut rng, speed_kmh) / 3.6,
                    uniform(&mut rng, mu),
                    start,
                    false,
                )
            }
            ScenarioSpec::LaneChange {
                standard,
                speed_kmh,
                mu,
                start_x,
                vehicle_width,
                ..
            } => {
                let std = if standard == "iso3888_1" {
                    DlcStandard::Iso3888_1
                } else {
                    DlcStandard::Iso3888_2
                };
                let follower = FollowerParams {
                    wheelbase: setup.target.wheelbase,
                    steering_ratio: setup.target.steering_ratio,
                    understeer_gradient: setup.target.understeer_gradient,
                    ..FollowerParams::default()
                };
                let course = DlcCourse::new(std, *vehicle_width, *start_x);
                let m = Maneuver::LaneChange(PathFollower::new(course, follower));
                let vx0 = uniform(&mut rng, speed_kmh) / 3.6;
                (m, vx0, uniform(&mut rng, mu), 0.0, dir == Direction::Right)
            }
            ScenarioSpec::FreeDriving {
                speed_kmh,
                mu,
                rms_amplitude_deg,
                start_time,
                ..
            } => {
                let start = uniform(&mut rng, start_time);
                let m = Maneuver::FreeDriving(HumanSteering::new(HumanParams {
                    seed: rng.random::<u64>(),
                    rms_amplitude: uniform(&mut rng, rms_amplitude_deg) * DEG,
                    start_time: start,
                    duration: setup.env.episode_time,
                    ..HumanParams::default()
                }));
                (
                    m,
                    uniform(&mut rng, speed_kmh) / 3.6,
                    uniform(&mut rng, mu),
                    start,
                    false,
                )
            }
        };
        // domain randomisation (no draws without it: unchanged episodes)
        let factors: Vec<(usize, f64)> = setup
            .env
            .randomize
            .iter()
            .filter_map(|(name, r)| {
                let i = match setup.env.plant {
                    PlantKind::Vehicle7 => dynamics::index_of(name),
                    PlantKind::Reference => RefParams::index_of(name),
                }?;
                Some((i, uniform(&mut rng, r)))
            })
            .collect();
        self.rng = rng;
        self.maneuver = maneuver;
        self.mirror = mirror;
        self.plant.reset(vx0, mu, &factors);
        let mut tp = setup.target;
        tp.mu = if setup.env.target_knows_mu { mu } else { 1.0 };
        self.target = TargetYawRate::new(tp);
        self.tick = 0;
        // the driver FMU's initialisation: maneuver reset, steering at t0, target at its
        // steady state
        let pose = self.pose();
        self.maneuver.reset(0.0, &pose);
        let s0 = self.maneuver.steer(0.0, &pose, 0.0);
        self.swa = if mirror { -s0 } else { s0 };
        self.target.reset_to_steady_state(self.swa, vx0);
        self.stats = EpisodeStats {
            scenario: index,
            vx0,
            mu,
            vx_end: vx0,
            ..EpisodeStats::default()
        };
        self.metric_from = from;
        self.sq_err = 0.0;
        self.n_err = 0;
        self.driver_step();
        self.observe(&self.plant.signals())
    }

    /// The noisy observation for plant signals `y` (steering and target of the current tick).
    fn observe(&mut self, y: &PlantSignals) -> [f64; OBS_DIM] {
        let o = Observation {
            wheel_speed: y.wheel_speed,
            brake_pressure: y.brake_pressure_actual,
            vy: y.vy,
            ay: y.ay,
            vx: y.vx,
            ax: y.ax,
            steering_wheel_angle: self.swa,
            yaw_rate: y.yaw_rate,
            yaw_rate_target: self.target.yaw_rate_target,
        };
        let mut a = o.to_array();
        let n = &self.noise;
        let sd: [f64; OBS_DIM] = [
            n.wheel_speed,
            n.wheel_speed,
            n.wheel_speed,
            n.wheel_speed,
            n.pressure,
            n.pressure,
            n.pressure,
            n.pressure,
            n.vy,
            n.accel,
            n.vx,
            n.accel,
            n.steering,
            n.yaw_rate,
            0.0,
        ];
        for (v, s) in a.iter_mut().zip(sd) {
            if s > 0.0 {
                *v += s * gauss(&mut self.rng);
            }
        }
        a
    }

    /// Whether the episode is over.
    pub fn done(&self) -> bool {
        self.tick >= self.ticks
    }

    /// Applies pressures `cmd` \[bar\] (clipped to [0, p_max]) for one decision interval.
    pub fn step(&mut self, cmd: &[f64; ACT_DIM]) -> StepResult {
        let e = &self.setup.env;
        let (h, k, p_max) = (e.step, e.decision_steps, e.p_max);
        let scale = self.setup.reward.tracking_scale;
        let r0 = self.plant.yaw_rate();
        let target0 = self.target.yaw_rate_target;
        let cmd = cmd.map(|v| {
            if v.is_finite() {
                v.clamp(0.0, p_max)
            } else {
                0.0
            }
        });
        let mut p = cmd;
        let rel = self.noise.pressure_input_rel;
        if rel > 0.0 {
            for v in &mut p {
                *v = (*v * (1.0 + rel * gauss(&mut self.rng))).clamp(0.0, p_max);
            }
        }
        let steer_noise = if self.noise.steering_input > 0.0 {
            self.noise.steering_input * gauss(&mut self.rng)
        } else {
            0.0
        };
        let mut input = Input {
            steering_wheel_angle: 0.0,
            brake_pressure: p,
            drive_torque: [0.0; 4],
        };
        let mut hub = 0.0;
        let mut n = 0;
        for _ in 0..k {
            if self.tick >= self.ticks {
                break;
            }
            input.steering_wheel_angle = self.swa + steer_noise;
            self.plant.step(&input, h);
            self.tick += 1;
            let err = self.plant.yaw_rate() - self.target.yaw_rate_target;
            hub += huber(err / scale);
            n += 1;
            if self.tick as f64 * h >= self.metric_from - 1e-9 {
                self.sq_err += err * err;
                self.n_err += 1;
            }
            self.driver_step();
        }
        let y = self.plant.signals();
        let terms = reward(
            &self.setup.reward,
            p_max,
            hub / n.max(1) as f64,
            r0,
            target0,
            &cmd,
            &y.slip_ratio,
        );
        let r = terms.total();
        self.stats.ret += r;
        self.stats.max_beta_deg = self.stats.max_beta_deg.max(y.beta.abs() / DEG);
        self.stats.vx_end = y.vx;
        let obs = self.observe(&y);
        StepResult {
            obs,
            reward: r,
            terms,
            done: self.done(),
        }
    }
}

/// N environments stepped in parallel; environment i's episode e is drawn with seed
/// `mix_seed(seed, i, e)`, so a run is reproducible whatever the number of threads.
#[derive(Debug, Clone)]
pub struct VecEnv {
    /// The environments.
    pub envs: Vec<Env>,
    seed: u64,
    episodes: Vec<u64>,
}

impl VecEnv {
    /// `n` environments of `setup` with master seed `seed`.
    pub fn new(setup: Arc<EnvSetup>, n: usize, seed: u64) -> VecEnv {
        VecEnv {
            envs: (0..n).map(|_| Env::new(setup.clone())).collect(),
            seed,
            episodes: vec![0; n],
        }
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// True without environments.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Resets every environment (next episode of each); returns the observations.
    pub fn reset(&mut self) -> Vec<[f64; OBS_DIM]> {
        let seed = self.seed;
        self.envs
            .par_iter_mut()
            .zip(self.episodes.par_iter_mut())
            .enumerate()
            .map(|(i, (env, ep))| {
                let o = env.reset(mix_seed(seed, i as u64, *ep));
                *ep += 1;
                o
            })
            .collect()
    }

    /// Steps every environment with its pressures; an environment whose episode ended is
    /// reset at once (its result's `obs` is then the next episode's first observation and
    /// the finished episode's statistics are in the second element).
    pub fn step(&mut self, actions: &[[f64; ACT_DIM]]) -> Vec<(StepResult, Option<EpisodeStats>)> {
        assert_eq!(actions.len(), self.envs.len(), "one action per environment");
        let seed = self.seed;
        self.envs
            .par_iter_mut()
            .zip(self.episodes.par_iter_mut())
            .zip(actions.par_iter())
            .enumerate()
            .map(|(i, ((env, ep), a))| {
                let mut r = env.step(a);
                if r.done {
                    let stats = env.stats();
                    r.obs = env.reset(mix_seed(seed, i as u64, *ep));
                    *ep += 1;
                    (r, Some(stats))
                } else {
                    (r, None)
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_samples_are_standard_normal() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = 400_000;
        let z: Vec<f64> = (0..n).map(|_| gauss(&mut rng)).collect();
        let mean = z.iter().sum::<f64>() / n as f64;
        let var = z.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64;
        let kurt = z.iter().map(|x| x.powi(4)).sum::<f64>() / n as f64;
        // standard errors: mean 1/sqrt(n) = 0.0016, variance sqrt(2/n) = 0.0022, 4th
        // moment sqrt(96/n) = 0.015; the bounds are about 4 of them
        assert!(mean.abs() < 0.007, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        assert!((kurt - 3.0).abs() < 0.06, "fourth moment {kurt}");
        // the tails (the ziggurat's base strip) and successive samples' independence
        let tail = z.iter().filter(|x| x.abs() > 1.959964).count() as f64 / n as f64;
        assert!((tail - 0.05).abs() < 0.0015, "P(|z| > 1.96) {tail}");
        let far = z.iter().filter(|x| x.abs() > 3.0).count() as f64 / n as f64;
        assert!((far - 0.0027).abs() < 0.0004, "P(|z| > 3) {far}");
        let corr = z.windows(2).map(|p| p[0] * p[1]).sum::<f64>() / (n - 1) as f64;
        assert!(corr.abs() < 0.008, "lag-1 correlation {corr}");
    }
}
