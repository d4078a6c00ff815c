//! FMU `safety_filter`: adapts [`control::safety_filter::SafetyFilter`] to FMI 2.0
//! Co-Simulation. Inputs: the measured plant signals (vx, vy, yaw_rate, ax, ay,
//! wheel_speed_fl.._rr), steering_wheel_angle, yaw_rate_target and the AI's proposal
//! brake_pressure_ai_fl.._rr; outputs brake_pressure_fl.._rr and the filter's diagnostics.
//! Every weight, limit and setting is an FMI parameter.
//!
//! The prediction model's parameters come from a parameter file (`dynamics::param_file`
//! format) named by `params_file`, relative to the FMU's resources/ (default
//! `vehicle7.toml`) or absolute: replace that file, or point the parameter elsewhere, to
//! predict with another set without rebuilding. The set read is kept
//! ([`fmu_export::FileCache`]) across initialisations and fmi2Reset and used again only while
//! `params_file` names the same file and it holds the same bytes (each initialisation reads
//! it to compare; parsing it is what is saved). Packaging writes `resources/vehicle7.toml`
//! from [`default_parameter_file`]: the calibrated set of scenarios/calibrated/params.toml
//! (generated from it, not kept as a second copy).
//!
//! The brake line the prediction runs the commands through (`brake_lag`, `brake_dead_time`,
//! `dynamics::brake`) is the plant's: those of the parameter file named by
//! `plant_params_file` (same path rules), the set of the plant the filter brakes; empty (the
//! start value) is the Vehicle7 defaults, which have no brake line, as plant7 runs unless
//! given other parameters. So a system with plant7 and its defaults needs no setting; plant7
//! run with a parameter file gives the filter the same file; a plant that is not Vehicle7 (the
//! reference plant, a real car) gives it the set fitted to it, e.g. the calibrated file,
//! which is also the prediction model's (`plant_params_file = "vehicle7.toml"`, the one in
//! resources/). The FMI parameters `brake_lag` and `brake_dead_time` hold their start value
//! [`FROM_FILE`] (-1, take the file's); a value in [0, 1] s overrides it; other negative
//! values are refused at initialisation. The horizon follows from that line unless set
//! (`horizon` = 0, the start value: the dead time's whole intervals plus 6, see
//! `control::safety_filter`); the calculated parameters `prediction_brake_lag`,
//! `prediction_brake_dead_time` and `prediction_horizon` say what the filter uses. The same
//! file's tyre relaxation lengths are the lead of the slip on the pressure rise that the cap
//! on the filter's command allows for (`slip_cap_grip`; 0 with the Vehicle7 defaults).
//!
//! One invocation per doStep: the step size is the execution length (5 ms with `every = 5`
//! in the master); the outputs hold until the next step.

use std::path::PathBuf;

use control::safety_filter::{
    Config, Extrapolation, FilterInput, FilterOutput, InitMode, Mode, SafetyFilter, Status,
    StepRule,
};
use dynamics::reference::{model::nominal_vehicle7, RefParams};
use dynamics::{Measurement, ParameterSet};
use fmu_export::modeldesc::DefaultExperiment;
use fmu_export::{
    export_fmu, Context, FileCache, FmuModel, Log, ModelInfo, Start, StepOutcome, Variable,
};
use serde::{Deserialize, Serialize};

/// The name of the parameter file packaging puts into resources/.
pub const PARAMETER_FILE: &str = "vehicle7.toml";

/// The calibrated Vehicle7 set (issue 12), the one source of it.
const CALIBRATED: &str = include_str!("../../../scenarios/calibrated/params.toml");

/// The text of the default parameter file: the calibrated Vehicle7 set
/// (scenarios/calibrated/params.toml, Vehicle7 fitted to the reference plant's traces),
/// written out as read, so the FMU predicts with exactly that set.
pub fn default_parameter_file() -> String {
    match ParameterSet::from_toml_str(CALIBRATED, "scenarios/calibrated/params.toml") {
        Ok(set) => set.to_toml_string(),
        // a broken committed file is caught by the test below; never panic in the FMU
        Err(_) => nominal_vehicle7(&RefParams::default()).to_toml_string(),
    }
}

/// The start value of the FMI parameters `brake_lag` and `brake_dead_time`: take the number
/// from the plant's parameter file (`plant_params_file`) instead of overriding it.
pub const FROM_FILE: f64 = -1.0;

/// The FMI value of a brake-line parameter -> the filter's override (`None`: from the file).
fn brake_override(x: f64) -> Option<f64> {
    (x != FROM_FILE).then_some(x)
}

/// A brake-line override that is neither [`FROM_FILE`] nor in [0, 1] s, as a clear error.
fn check_brake_override(name: &str, v: Option<f64>) -> Result<(), String> {
    match v {
        Some(x) if !(0.0..=1.0).contains(&x) => Err(format!(
            "parameter '{name}' = {x} s: must be {FROM_FILE} (from the plant's parameter file \
             'plant_params_file') or in [0, 1] s"
        )),
        _ => Ok(()),
    }
}

/// The held inputs (CONVENTIONS.md names).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
struct Inputs {
    vx: f64,
    vy: f64,
    yaw_rate: f64,
    ax: f64,
    ay: f64,
    wheel_speed: [f64; 4],
    steering_wheel_angle: f64,
    yaw_rate_target: f64,
    ai: [f64; 4],
}

/// The FMU's model: settings (parameters), the filter once initialised, held inputs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SafetyFilterFmu {
    cfg: Config,
    params_file: String,
    plant_params_file: String,
    resources: Option<PathBuf>,
    filter: Option<SafetyFilter>,
    input: Inputs,
    out: FilterOutput,
    /// The last parameter set read, for the path and file contents it was read from; kept
    /// across fmi2Reset.
    #[serde(skip)]
    read: FileCache<PathBuf, ParameterSet>,
}

type V = Variable<SafetyFilterFmu>;

const WHEELS: [(&str, &str); 4] = [
    ("fl", "front left"),
    ("fr", "front right"),
    ("rl", "rear left"),
    ("rr", "rear right"),
];

fn real_in(
    name: &str,
    vr: u32,
    get: fn(&Inputs) -> f64,
    set: fn(&mut Inputs, f64),
    unit: &str,
    text: &str,
) -> V {
    Variable::real(name, vr, move |m: &SafetyFilterFmu| get(&m.input))
        .set_real(move |m, v| set(&mut m.input, v))
        .input(0.0.into())
        .signal_range()
        .unit(unit)
        .describe(text)
}

#[allow(clippy::too_many_arguments)]
fn real_param(
    name: &str,
    vr: u32,
    get: fn(&Config) -> f64,
    set: fn(&mut Config, f64),
    unit: &str,
    range: (f64, f64),
    text: &str,
) -> V {
    let start = get(&Config::default());
    V::real_parameter(
        name,
        vr,
        move |m| get(&m.cfg),
        move |m, v| set(&mut m.cfg, v),
        start,
        unit,
        range,
        text,
    )
}

fn int_param(
    name: &str,
    vr: u32,
    get: fn(&Config) -> i32,
    set: fn(&mut Config, i32),
    range: (i32, i32),
    text: &str,
) -> V {
    let start = get(&Config::default());
    Variable::integer(name, vr, move |m: &SafetyFilterFmu| get(&m.cfg))
        .set_integer(move |m, v| set(&mut m.cfg, v))
        .parameter(Start::Integer(start))
        .integer_range(range.0, range.1)
        .describe(text)
}

impl SafetyFilterFmu {
    fn filter_input(&self) -> FilterInput {
        let i = &self.input;
        FilterInput {
            measurement: Measurement {
                ax: i.ax,
                ay: i.ay,
                vx: i.vx,
                vy: i.vy,
                yaw_rate: i.yaw_rate,
                wheel_speed: i.wheel_speed,
            },
            steering_wheel_angle: i.steering_wheel_angle,
            yaw_rate_target: i.yaw_rate_target,
            ai_pressure: i.ai,
        }
    }

    /// The path of the file parameter `name` = `value`: relative to resources/ or absolute.
    fn parameter_path(&self, name: &str, value: &str) -> Result<PathBuf, String> {
        let p = PathBuf::from(value);
        if p.is_absolute() {
            return Ok(p);
        }
        match &self.resources {
            Some(dir) => Ok(dir.join(p)),
            None => Err(format!(
                "parameter '{name}' is the relative path '{value}' but the FMU has no resources \
                 directory; give an absolute path"
            )),
        }
    }

    /// The plant's parameter set: the file `plant_params_file`, or the Vehicle7 defaults.
    fn plant_set(&self) -> Result<ParameterSet, String> {
        if self.plant_params_file.is_empty() {
            return Ok(ParameterSet::default());
        }
        let path = self.parameter_path("plant_params_file", &self.plant_params_file)?;
        ParameterSet::load(&path)
            .map_err(|e| format!("the plant's parameter file (parameter 'plant_params_file'): {e}"))
    }

    /// The brake line (lag, dead time) \[s\] and horizon the filter uses: the initialised
    /// filter's; before, the overrides (or [`FROM_FILE`]) and the setting.
    fn prediction(&self) -> (f64, f64, usize) {
        match &self.filter {
            Some(f) => {
                let (lag, dead) = f.hydraulics();
                (lag, dead, f.horizon())
            }
            None => (
                self.cfg.brake_lag.unwrap_or(FROM_FILE),
                self.cfg.brake_dead_time.unwrap_or(FROM_FILE),
                self.cfg.horizon,
            ),
        }
    }
}

impl FmuModel for SafetyFilterFmu {
    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "safety_filter",
            model_identifier: "safety_filter",
            description: "Predictive safety filter: keeps the AI's brake-pressure proposal where \
                          it is safe and corrects it where it is not, by an MPC over the four \
                          wheel pressures on a short horizon, predicted by the Vehicle7 model \
                          from the parameter file in resources/. Gradient mode: projected \
                          gradient descent on a soft-penalty loss with exact adjoint gradients; \
                          QP mode: one condensed QP with hard bounds and rate limits and \
                          slack-softened linearised slip limits (Clarabel). Falls back to the \
                          clipped proposal if the optimisation fails.",
            version: env!("CARGO_PKG_VERSION"),
            default_experiment: Some(DefaultExperiment {
                start_time: Some(0.0),
                stop_time: Some(9.0),
                tolerance: None,
                step_size: Some(0.005),
            }),
            type_definitions: vec![],
        }
    }

    #[rustfmt::skip]
    fn variables() -> Vec<V> {
        let mut v = vec![
            real_in("vx", 1, |i| i.vx, |i, x| i.vx = x, "m/s", "Measured longitudinal velocity of the CG, body frame"),
            real_in("vy", 2, |i| i.vy, |i, x| i.vy = x, "m/s", "Measured lateral velocity of the CG, body frame"),
            real_in("yaw_rate", 3, |i| i.yaw_rate, |i, x| i.yaw_rate = x, "rad/s", "Measured yaw rate, positive to the left"),
            real_in("ax", 4, |i| i.ax, |i, x| i.ax = x, "m/s2", "Measured longitudinal acceleration (IMU)"),
            real_in("ay", 5, |i| i.ay, |i, x| i.ay = x, "m/s2", "Measured lateral acceleration (IMU)"),
            real_in("steering_wheel_angle", 10, |i| i.steering_wheel_angle, |i, x| i.steering_wheel_angle = x, "rad", "Driver steering-wheel angle"),
            real_in("yaw_rate_target", 11, |i| i.yaw_rate_target, |i, x| i.yaw_rate_target = x, "rad/s", "Target yaw rate (driver FMU)"),
        ];
        for (w, (s, which)) in WHEELS.iter().enumerate() {
            v.push(Variable::real(&format!("wheel_speed_{s}"), 6 + w as u32, move |m: &Self| m.input.wheel_speed[w])
                .set_real(move |m, x| m.input.wheel_speed[w] = x).input(0.0.into()).signal_range().unit("rad/s")
                .describe(&format!("Measured wheel spin speed, {which}")));
        }
        for (w, (s, which)) in WHEELS.iter().enumerate() {
            v.push(Variable::real(&format!("brake_pressure_ai_{s}"), 12 + w as u32, move |m: &Self| m.input.ai[w])
                .set_real(move |m, x| m.input.ai[w] = x).input(0.0.into()).signal_range().unit("bar")
                .describe(&format!("The AI's proposed brake pressure, {which} wheel")));
        }
        for (w, (s, which)) in WHEELS.iter().enumerate() {
            v.push(Variable::real(&format!("brake_pressure_{s}"), 20 + w as u32, move |m: &Self| m.out.pressure[w])
                .output().unit("bar")
                .describe(&format!("Filtered brake pressure command, {which} wheel, in [0, max_pressure]")));
        }
        v.extend([
            Variable::real("intervention", 24, |m: &Self| m.out.intervention).output().unit("bar")
                .describe("Euclidean norm of the correction |brake_pressure - brake_pressure_ai| (the proposal clipped to [0, max_pressure])"),
            Variable::real("cost", 25, |m: &Self| m.out.cost).output().unit("1")
                .describe("Loss J of the applied horizon solution (0 when passive or fallback)"),
            Variable::integer("iterations", 26, |m: &Self| m.out.iterations as i32).output()
                .describe("Gradient iterations (gradient mode) or interior-point iterations (QP mode) of the last invocation"),
            Variable::real("predicted_slip_max", 27, |m: &Self| m.out.max_slip).output().unit("1")
                .describe("Largest predicted |slip ratio| over the horizon of the applied solution"),
            Variable::integer("status", 28, |m: &Self| m.out.status.code()).output()
                .describe("0 ok, 1 fallback (optimisation failed: the clipped proposal is applied, guarded against wheel lock), 2 passive (below min_speed: the clipped proposal passes, guarded against wheel lock above guard_cutoff_speed)"),
            Variable::string("params_file", 1, |m: &Self| m.params_file.clone())
                .set_string(|m, s| m.params_file = s).parameter(Start::String(PARAMETER_FILE.into()))
                .describe("Prediction model parameter file (dynamics format): relative to the FMU's resources/ or absolute"),
            Variable::string("plant_params_file", 2, |m: &Self| m.plant_params_file.clone())
                .set_string(|m, s| m.plant_params_file = s).parameter(Start::String(String::new()))
                .describe("The plant's parameter file (dynamics format; relative to resources/ or absolute), whose brake line (brake_lag, brake_dead_time) the prediction uses and whose tyre relaxation lengths the limit-slip cap allows for: empty (start), the Vehicle7 defaults (no brake line: plant7 with its defaults); for plant7 with a parameter file the same file; for a plant that is not Vehicle7 the set fitted to it (vehicle7.toml: the calibrated set in resources/)"),
            int_param("mode", 40, |c| c.mode.code(), |c, x| c.mode = Mode::from_code(x).unwrap_or_default(), (0, 1), "0 gradient descent (soft penalties), 1 QP with hard bounds and rate limits (Clarabel)"),
            int_param("horizon", 41, |c| c.horizon as i32, |c, x| c.horizon = x.max(0) as usize, (0, 50), "Horizon length N in intervals of the step size; 0 (start): automatic, the brake line's dead time in whole intervals plus 6 (6 without a brake line, 16 for the calibrated set's 54 ms at 5 ms)"),
            int_param("substeps", 42, |c| c.substeps as i32, |c, x| c.substeps = x.max(0) as usize, (1, 20), "Heun steps of the prediction model per interval (2: 2.5 ms at 5 ms); too few for the prediction set (an unstable wheel-spin mode from min_speed up) is warned about at initialisation, with the number that fixes it"),
            int_param("gradient_iterations", 43, |c| c.iterations as i32, |c, x| c.iterations = x.max(0) as usize, (0, 100), "Gradient-descent iterations per invocation"),
            int_param("init_mode", 44, |c| c.init_mode.code(), |c, x| c.init_mode = InitMode::from_code(x).unwrap_or_default(), (0, 1), "0 first interval from the AI proposal, the rest from the shifted previous solution; 1 pure warm start"),
            int_param("extrapolation", 45, |c| c.extrapolation.code(), |c, x| c.extrapolation = Extrapolation::from_code(x).unwrap_or_default(), (0, 1), "Steering and target over the horizon: 0 hold, 1 first-order from the previous sample"),
            int_param("qp_max_iterations", 46, |c| c.qp.max_iterations as i32, |c, x| c.qp.max_iterations = x.max(0) as u32, (1, 1000), "Clarabel's iteration limit"),
            int_param("qp_blocks", 47, |c| c.qp.blocks as i32, |c, x| c.qp.blocks = x.max(1) as usize, (1, 50), "QP move blocking: distinct pressure vectors over the horizon (interval 0, ..., the rest)"),
            int_param("step_rule", 48, |c| c.step_rule.code(), |c, x| c.step_rule = StepRule::from_code(x).unwrap_or_default(), (0, 1), "Gradient step size: 0 step_size at every iteration; 1 (default) step_size at the first, then the Barzilai-Borwein step from the last two iterates, within [step_size, step_size_max]"),
            real_param("step_size", 50, |c| c.step_size, |c, x| c.step_size = x, "1", (0.0, 100.0), "Gradient step size alpha on pressures scaled by 100 bar"),
            real_param("step_size_max", 66, |c| c.step_size_max, |c, x| c.step_size_max = x, "1", (0.0, 100.0), "Largest gradient step of step_rule 1 (Barzilai-Borwein), same scale as step_size"),
            real_param("max_pressure", 51, |c| c.max_pressure, |c, x| c.max_pressure = x, "bar", (1.0, 400.0), "Largest pressure (hard bound in both modes)"),
            real_param("min_speed", 52, |c| c.min_speed, |c, x| c.min_speed = x, "m/s", (0.0, 100.0), "Below this speed the proposal passes (the prediction grid must be stable above it: checked at initialisation, see substeps), guarded against wheel lock above guard_cutoff_speed"),
            real_param("guard_cutoff_speed", 69, |c| c.guard_cutoff_speed, |c, x| c.guard_cutoff_speed = x, "m/s", (0.0, 100.0), "Below this |vx| the guard of the passed proposal hands the brakes back: the clipped proposal passes unguarded (as ABS below its cut-off speed: near standstill the slip ratio says little); at most min_speed (refused at initialisation otherwise)"),
            real_param("lock_recovery_rate", 70, |c| c.lock_recovery_rate, |c, x| c.lock_recovery_rate = x, "bar/s", (1.0, 1e6), "Rate at which the guard's cap on a wheel it released (the pressure at its brake at the lock's onset) rises again while the wheel's slip is within its limit; forgotten at max_pressure"),
            real_param("slip_cap_grip", 71, |c| c.slip_cap_grip, |c, x| c.slip_cap_grip = x, "1", (0.01, 1.0), "Share of the prediction tyre's braking force at the slip limit that the cap on the optimiser's command allows (per wheel, at the predicted load and slip angle where the command acts, with the tyre's relaxation lead on the pressure rise)"),
            real_param("weight_yaw_rate", 53, |c| c.weights.yaw, |c, x| c.weights.yaw = x, "1", (0.0, 1e9), "Weight of yaw-rate tracking (error scale 0.01 rad/s)"),
            real_param("yaw_rate_tolerance", 54, |c| c.weights.yaw_tolerance, |c, x| c.weights.yaw_tolerance = x, "rad/s", (0.0, 10.0), "Yaw-rate error left unpenalised"),
            real_param("weight_ai", 55, |c| c.weights.ai, |c, x| c.weights.ai = x, "1", (0.0, 1e9), "Weight of closeness to the AI proposal (scale 100 bar)"),
            real_param("weight_smooth", 56, |c| c.weights.smooth, |c, x| c.weights.smooth = x, "1", (0.0, 1e9), "Weight of pressure smoothness between intervals (scale 100 bar)"),
            real_param("weight_slip", 57, |c| c.weights.slip, |c, x| c.weights.slip = x, "1", (0.0, 1e9), "Weight of the slip-ratio hinge (scale 0.01)"),
            real_param("slip_limit_front", 58, |c| c.weights.slip_limit_front, |c, x| c.weights.slip_limit_front = x, "1", (0.001, 1.0), "Largest |slip ratio| of the front wheels"),
            real_param("slip_limit_rear", 59, |c| c.weights.slip_limit_rear, |c, x| c.weights.slip_limit_rear = x, "1", (0.001, 1.0), "Largest |slip ratio| of the rear wheels"),
            real_param("weight_ax", 60, |c| c.weights.ax, |c, x| c.weights.ax = x, "1", (0.0, 1e9), "Weight of the |ax| comfort hinge (scale 1 m/s2)"),
            real_param("ax_limit", 61, |c| c.weights.ax_limit, |c, x| c.weights.ax_limit = x, "m/s2", (0.1, 50.0), "Largest |ax| before the comfort hinge acts"),
            real_param("pressure_rate_limit", 62, |c| c.qp.rate_limit, |c, x| c.qp.rate_limit = x, "bar/s", (1.0, 1e7), "Largest pressure rise or fall rate (hard, QP mode)"),
            real_param("qp_tolerance", 63, |c| c.qp.tolerance, |c, x| c.qp.tolerance = x, "1", (1e-12, 1e-1), "Clarabel's gap and feasibility tolerances"),
        ]);
        // the brake line: -1 (the start value), the plant's parameter file's numbers;
        // a value in [0, 1] s overrides them
        v.extend([
            V::real_parameter(
                "brake_lag", 64,
                |m| m.cfg.brake_lag.unwrap_or(FROM_FILE),
                |m, x| m.cfg.brake_lag = brake_override(x),
                FROM_FILE, "s", (FROM_FILE, 1.0),
                "Time constant of the brake line's first-order lag in the prediction (dynamics::brake). -1 (start): brake_lag of the plant's parameter file plant_params_file (0 for the Vehicle7 defaults); 0..1 s: overrides it; other negative values are refused",
            ),
            V::real_parameter(
                "brake_dead_time", 65,
                |m| m.cfg.brake_dead_time.unwrap_or(FROM_FILE),
                |m, x| m.cfg.brake_dead_time = brake_override(x),
                FROM_FILE, "s", (FROM_FILE, 1.0),
                "Dead time of the brake line in the prediction (fractional intervals exactly); the horizon must be longer. -1 (start): brake_dead_time of the plant's parameter file plant_params_file (0 for the Vehicle7 defaults); 0..1 s: overrides it; other negative values are refused",
            ),
            Variable::real("prediction_brake_lag", 67, |m: &Self| m.prediction().0)
                .calculated_parameter().unit("s")
                .describe("The brake line's lag the prediction uses (brake_lag, or the plant's parameter file's), set at initialisation"),
            Variable::real("prediction_brake_dead_time", 68, |m: &Self| m.prediction().1)
                .calculated_parameter().unit("s")
                .describe("The brake line's dead time the prediction uses (brake_dead_time, or the plant's parameter file's), set at initialisation"),
            Variable::integer("prediction_horizon", 49, |m: &Self| m.prediction().2 as i32)
                .calculated_parameter()
                .describe("The horizon in intervals the filter uses (horizon, or the automatic one), set at initialisation and when the step size changes"),
        ]);
        v
    }

    fn instantiate(ctx: &Context) -> Result<Self, String> {
        Ok(SafetyFilterFmu {
            cfg: Config::default(),
            params_file: PARAMETER_FILE.into(),
            plant_params_file: String::new(),
            resources: ctx.resources.clone(),
            filter: None,
            input: Inputs::default(),
            out: FilterOutput {
                status: Status::Passive,
                ..Default::default()
            },
            read: FileCache::default(),
        })
    }

    /// A fresh model that keeps the last parameter set read: it is used again only for the
    /// same path and the same bytes.
    fn reinstantiate(&mut self, ctx: &Context) -> Result<Self, String> {
        let mut m = Self::instantiate(ctx)?;
        m.read = std::mem::take(&mut self.read);
        Ok(m)
    }

    fn initialize(&mut self, log: &Log, _start_time: f64) -> Result<(), String> {
        check_brake_override("brake_lag", self.cfg.brake_lag)?;
        check_brake_override("brake_dead_time", self.cfg.brake_dead_time)?;
        let plant = self.plant_set()?;
        let path = self.parameter_path("params_file", &self.params_file)?;
        let (set, _) = self
            .read
            .get(path.clone(), |r| {
                ParameterSet::load_with(&path, |p| r.read_to_string(p))
            })
            .map_err(|e| format!("prediction parameter file (parameter 'params_file'): {e}"))?;
        let mut filter = SafetyFilter::with_brake_line(self.cfg, set, &plant)?;
        filter.reset();
        warn_if_grid_unstable(log, &filter);
        // before the first step the clipped proposal passes
        let ai = self.input.ai.map(|p| p.clamp(0.0, self.cfg.max_pressure));
        self.out = FilterOutput {
            pressure: ai,
            status: Status::Passive,
            ..Default::default()
        };
        self.filter = Some(filter);
        Ok(())
    }

    fn do_step(&mut self, log: &Log, t: f64, h: f64) -> Result<StepOutcome, String> {
        let inp = self.filter_input();
        let filter = self.filter.as_mut().ok_or("doStep before initialisation")?;
        if (filter.config.interval - h).abs() > 1e-12 * h.max(1.0) {
            // the execution length is the step size; a new one starts a fresh horizon
            filter.set_interval(h)?;
            warn_if_grid_unstable(log, filter);
        }
        self.out = filter.step(t, &inp);
        Ok(StepOutcome::Done)
    }

    fn generated_resources() -> Vec<(String, String)> {
        vec![(PARAMETER_FILE.to_string(), default_parameter_file())]
    }
}

/// Logs a warning when the prediction grid (step size, `substeps`) is unstable for the
/// prediction set from `min_speed` up (`SafetyFilter::grid_margin`): the filter still runs,
/// but a wheel-speed error grows over its horizon there; the message says which `substeps`
/// would fix it.
fn warn_if_grid_unstable(log: &Log, filter: &SafetyFilter) {
    let m = filter.grid_margin();
    if !m.unstable() {
        return;
    }
    let c = &filter.config;
    let fix = match filter.stable_substeps() {
        Some(n) => format!("substeps = {n} makes it stable"),
        None => "no substeps up to 20 make it stable: raise min_speed".to_string(),
    };
    log.warning(&format!(
        "the prediction grid ({} s steps, substeps = {}) is unstable for the prediction set \
         (params_file) from min_speed = {} m/s: at {} m/s, {} rad of steering and {} bar, \
         wheel {} multiplies a wheel-speed error by {:.3} per step (on a converged grid by \
         {:.3}); {fix}",
        c.interval,
        c.substeps,
        c.min_speed,
        m.vx,
        m.steering,
        m.pressure,
        ["FL", "FR", "RL", "RR"][m.wheel],
        m.multiplier,
        m.converged
    ));
}

export_fmu!(SafetyFilterFmu);

#[cfg(test)]
mod tests {
    use super::*;
    use fmu_export::instance::Instance;
    use fmu_export::testing::{check_reset_keeps_file, ScratchDir};
    use std::path::Path;

    /// The generated resources/vehicle7.toml reads back as the calibrated set it was written
    /// from (not the nominal one), and a filter built from it is valid with the default
    /// settings.
    #[test]
    fn generated_parameter_file_is_the_calibrated_set() {
        let files = SafetyFilterFmu::generated_resources();
        assert_eq!(files.len(), 1);
        assert_eq!(files[0].0, PARAMETER_FILE);
        let set = ParameterSet::from_toml_str(&files[0].1, PARAMETER_FILE).unwrap();
        let calibrated = ParameterSet::from_toml_str(CALIBRATED, "calibrated").unwrap();
        assert_eq!(set.params(), calibrated.params());
        assert_ne!(
            set.params(),
            nominal_vehicle7(&RefParams::default()).params()
        );
        SafetyFilter::new(Config::default(), &set).unwrap();
    }

    fn vr(name: &str) -> u32 {
        fmu_export::testing::value_reference::<SafetyFilterFmu>(name)
    }

    fn instance() -> Instance<SafetyFilterFmu> {
        fmu_export::testing::instance("sf", None)
    }

    /// A run on the parameter file `file`: a car at 20 m/s turning less than the target
    /// while the AI brakes the front left wheel, 20 invocations of 5 ms; the outputs' bits.
    fn run(i: &mut Instance<SafetyFilterFmu>, file: &Path) -> Vec<u64> {
        i.set_string(&[vr("params_file")], &[file.display().to_string()])
            .unwrap();
        let outs: Vec<u32> = [
            "brake_pressure_fl",
            "brake_pressure_fr",
            "brake_pressure_rl",
        ]
        .iter()
        .chain(&[
            "brake_pressure_rr",
            "intervention",
            "cost",
            "predicted_slip_max",
        ])
        .map(|n| vr(n))
        .collect();
        let mut y = vec![0.0; outs.len()];
        i.setup_experiment(0.0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        let names = ["vx", "yaw_rate", "yaw_rate_target", "steering_wheel_angle"];
        let vrs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
        i.set_real(&vrs, &[20.0, 0.2, 0.5, 1.0]).unwrap();
        let wheels: Vec<u32> = WHEELS
            .iter()
            .map(|(s, _)| vr(&format!("wheel_speed_{s}")))
            .collect();
        i.set_real(&wheels, &[20.0 / 0.3; 4]).unwrap();
        i.set_real(&[vr("brake_pressure_ai_fl")], &[60.0]).unwrap();
        i.get_real(&outs, &mut y).unwrap();
        i.exit_initialization_mode().unwrap();
        let mut bits = Vec::new();
        for k in 0..20 {
            i.do_step(k as f64 * 0.005, 0.005).unwrap();
            i.get_real(&outs, &mut y).unwrap();
            bits.extend(y.iter().map(|x| x.to_bits()));
        }
        i.terminate().unwrap();
        bits
    }

    /// fmi2Reset keeps the parameter set read: the reset instance is a fresh one (same
    /// serialised state) and reruns bit for bit as one without parsing the file again; the
    /// file rewritten in place (a heavier car) is read again and predicts as in a fresh
    /// instance.
    #[test]
    fn reset_keeps_the_parameter_set_while_the_file_reads_the_same() {
        let dir = ScratchDir::new("sf-reset");
        let file = dir.join(PARAMETER_FILE);
        std::fs::write(&file, default_parameter_file()).unwrap();
        check_reset_keeps_file(
            instance,
            &file,
            run,
            |m| m.read.loads(),
            |file| {
                let mut set =
                    ParameterSet::from_toml_str(&default_parameter_file(), "default").unwrap();
                let m = set.get_by_name("mass").unwrap();
                set.set_by_name("mass", m * 1.3).unwrap();
                set.save(file).unwrap();
            },
        );
    }

    /// A filter instantiated with its start values in a resources/ directory holding the
    /// generated files.
    fn fresh(tag: &str) -> (SafetyFilterFmu, PathBuf) {
        let dir = std::env::temp_dir().join(format!("sf_fmu_{tag}_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (name, text) in SafetyFilterFmu::generated_resources() {
            std::fs::write(dir.join(name), text).unwrap();
        }
        let table = fmu_export::table::Table::new(SafetyFilterFmu::variables());
        let ctx = Context {
            instance_name: "sf".into(),
            resources: Some(dir.clone()),
        };
        let mut m = SafetyFilterFmu::instantiate(&ctx).unwrap();
        table.apply_starts(&mut m);
        (m, dir)
    }

    /// With its start values the filter predicts with the calibrated set but the brake line of
    /// the Vehicle7 defaults, none, and the horizon 6 (plant7 with its defaults); given the
    /// calibrated file as the plant's, that file's line and the horizon 16; an explicit value
    /// overrides the file's; a missing plant file is an error naming the parameter.
    #[test]
    fn brake_line_and_horizon_are_the_plant_files() {
        let calibrated = ParameterSet::from_toml_str(CALIBRATED, "calibrated").unwrap();
        let (lag, dead) = (
            calibrated.params().brake_lag(),
            calibrated.params().brake_dead_time(),
        );
        assert!(lag > 0.0 && dead > 0.05, "{lag} {dead}");
        let (mut m, dir) = fresh("defaults");
        assert_eq!((m.plant_params_file.as_str(), m.cfg.horizon), ("", 0));
        m.initialize(&Log::silent(), 0.0).unwrap();
        assert_eq!(m.prediction(), (0.0, 0.0, 6));
        // the rest of the model is the calibrated set's
        let f = m.filter.as_ref().unwrap();
        assert_eq!(f.params().yaw_inertia(), calibrated.params().yaw_inertia());

        let (mut m, _) = fresh("calibrated");
        m.plant_params_file = PARAMETER_FILE.into();
        m.initialize(&Log::silent(), 0.0).unwrap();
        assert_eq!(m.prediction(), (lag, dead, 16));

        let (mut m, _) = fresh("override");
        m.plant_params_file = dir.join(PARAMETER_FILE).display().to_string();
        m.cfg.brake_dead_time = brake_override(0.0);
        m.initialize(&Log::silent(), 0.0).unwrap();
        assert_eq!(m.prediction(), (lag, 0.0, 6));

        let (mut m, _) = fresh("missing");
        m.plant_params_file = "no_such.toml".into();
        let e = m.initialize(&Log::silent(), 0.0).unwrap_err();
        assert!(e.contains("plant_params_file"), "{e}");
    }

    /// The passive guard's settings are FMI parameters whose start values are the filter's
    /// defaults; a cut-off speed above min_speed is refused at initialisation, naming both.
    #[test]
    fn guard_settings_are_parameters() {
        let d = Config::default();
        let (m, _) = fresh("guard");
        assert_eq!(
            (m.cfg.guard_cutoff_speed, m.cfg.lock_recovery_rate),
            (d.guard_cutoff_speed, d.lock_recovery_rate)
        );
        let (mut m, _) = fresh("guard_bad");
        m.cfg.guard_cutoff_speed = d.min_speed + 1.0;
        let e = m.initialize(&Log::silent(), 0.0).unwrap_err();
        assert!(
            e.contains("guard_cutoff_speed") && e.contains("min_speed"),
            "{e}"
        );
        m.cfg.min_speed = d.min_speed + 1.0;
        m.initialize(&Log::silent(), 0.0).unwrap();
    }

    /// The start values (applied at instantiate, as the export layer does) leave the brake
    /// line to the plant's parameter file; a value overrides it; other negatives are refused.
    #[test]
    fn brake_line_from_the_file_unless_set() {
        let table = fmu_export::table::Table::new(SafetyFilterFmu::variables());
        let ctx = Context {
            instance_name: "sf".into(),
            resources: None,
        };
        let mut m = SafetyFilterFmu::instantiate(&ctx).unwrap();
        table.apply_starts(&mut m);
        assert_eq!((m.cfg.brake_lag, m.cfg.brake_dead_time), (None, None));
        let lag = table.by_name("brake_lag").unwrap();
        let dead = table.by_name("brake_dead_time").unwrap();
        for v in [lag, dead] {
            match &v.desc.kind {
                fmu_export::modeldesc::VariableKind::Real(a) => {
                    assert_eq!((a.start, a.min), (Some(FROM_FILE), Some(FROM_FILE)))
                }
                k => panic!("{k:?}"),
            }
        }
        m.cfg.brake_lag = brake_override(0.02);
        assert_eq!(m.cfg.brake_lag, Some(0.02));
        assert!(check_brake_override("brake_lag", Some(-0.5))
            .unwrap_err()
            .contains("-1"));
        assert!(check_brake_override("brake_lag", None).is_ok());
        assert!(check_brake_override("brake_lag", Some(0.0)).is_ok());
    }
}
