//! FMU `driver`: adapts the maneuvers of the [`maneuver`] crate and the target yaw rate of
//! [`control::target`] to FMI 2.0 Co-Simulation. Parameters choose the maneuver and its
//! settings; inputs are the vehicle's pose and speed (for the path follower and the target);
//! outputs are the steering-wheel angle, the target yaw rate and markers for the metrics.
//! No maneuver logic lives here.
//!
//! Timing: at a step from t to t + h the steering is the maneuver's angle at t + h (time
//! profiles are exact on the grid); the path follower uses the pose set at t (the inputs of
//! the step). The target yaw rate advances over the step with the new steering angle and the
//! speed input held.
//!
//! The replay maneuver's table (`replay_file`) is kept ([`fmu_export::FileCache`]) across
//! initialisations and fmi2Reset and used again only while `replay_file` names the same file
//! and it holds the same bytes.

use control::target::{TargetParams, TargetYawRate};
use fmu_export::modeldesc::{DefaultExperiment, EnumItem, SimpleType, SimpleTypeKind};
use fmu_export::{
    export_fmu, resource_file, Context, FileCache, FmuModel, Log, ModelInfo, Start, StepOutcome,
    Variable,
};
use maneuver::dlc::{DlcCourse, DlcStandard, FollowerParams, PathFollower};
use maneuver::fmvss126::{SineWithDwell, DWELL, FREQUENCY, SIS_RATE};
use maneuver::free::{HumanParams, HumanSteering, SteeringTable};
use maneuver::jturn::{RampHold, JTURN_RATE};
use maneuver::{Direction, Maneuver, Pose};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::path::PathBuf;

const DEG: f64 = PI / 180.0;

/// The values of the `maneuver` parameter: (value, name, meaning).
pub const MANEUVERS: &[(i32, &str, &str)] = &[
    (0, "straight", "no steering"),
    (
        1,
        "sine_with_dwell",
        "FMVSS 126 sine with dwell: amplitude, direction, frequency, dwell, start_time",
    ),
    (
        2,
        "steer_ramp",
        "FMVSS 126 slowly increasing steer: ramp at sis_rate to amplitude, held",
    ),
    (3, "j_turn", "J-turn: ramp at jturn_rate to amplitude, held"),
    (
        4,
        "iso3888_1",
        "ISO 3888-1 double lane change, path follower (dlc_start_x, vehicle_width, preview)",
    ),
    (
        5,
        "iso3888_2",
        "ISO 3888-2 obstacle avoidance lane change, path follower",
    ),
    (
        6,
        "free_driving",
        "human-like random steering (seed, free_* settings)",
    ),
    (
        7,
        "replay",
        "replay of the steering CSV replay_file (time, steering_wheel_angle)",
    ),
];

/// The text of `resources/sample_steering.csv`, the default `replay_file`: 10 s of the
/// human-like generator for seed 7 at 10 ms (time with 2 decimals, angle with 6). The test
/// `tests/sample.rs` checks the shipped file against it; the example `write_sample_steering`
/// writes it.
pub fn sample_steering_csv() -> String {
    let g = HumanSteering::new(HumanParams {
        seed: 7,
        start_time: 0.5,
        duration: 9.0,
        ..HumanParams::default()
    });
    let mut s = String::from("time,steering_wheel_angle\n");
    for i in 0..=1000 {
        let t = i as f64 * 0.01;
        s.push_str(&format!("{t:.2},{:.6}\n", g.angle(t)));
    }
    s
}

/// Parameters of the driver FMU (their defaults are the start values of the variable table).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct DriverSettings {
    maneuver: i32,
    direction: i32,
    amplitude: f64,
    start_time: f64,
    frequency: f64,
    dwell: f64,
    sis_rate: f64,
    jturn_rate: f64,
    vehicle_width: f64,
    dlc_start_x: f64,
    follower: FollowerParams,
    human: HumanParams,
    seed: i32,
    replay_file: String,
}

/// The FMU's model: settings, the maneuver built from them, the target, held inputs, outputs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DriverFmu {
    s: DriverSettings,
    maneuver: Maneuver,
    target: TargetYawRate,
    resources: Option<PathBuf>,
    pose: Pose,
    steering_wheel_angle: f64,
    bos_time: f64,
    cos_time: f64,
    active: bool,
    lateral_error: f64,
    /// The last replay table read (maneuver 7), for the path and file contents it was read
    /// from; kept across fmi2Reset.
    #[serde(skip)]
    read: FileCache<PathBuf, SteeringTable>,
}

impl DriverFmu {
    fn build(&mut self) -> Result<Maneuver, String> {
        let s = &self.s;
        let direction = match s.direction {
            1 => Direction::Left,
            -1 => Direction::Right,
            d => {
                return Err(format!(
                    "parameter 'direction' is {d}; allowed: 1 (left, counter-clockwise first) or -1 (right)"
                ))
            }
        };
        let ramp = |rate: f64| RampHold {
            amplitude: s.amplitude,
            direction,
            rate,
            start_time: s.start_time,
        };
        let dlc = |std| {
            let course = DlcCourse::new(std, s.vehicle_width, s.dlc_start_x);
            Maneuver::LaneChange(PathFollower::new(course, s.follower))
        };
        Ok(match s.maneuver {
            0 => Maneuver::Straight,
            1 => Maneuver::SineWithDwell(SineWithDwell {
                amplitude: s.amplitude,
                direction,
                frequency: s.frequency,
                dwell: s.dwell,
                start_time: s.start_time,
            }),
            2 => Maneuver::SteerRamp(ramp(s.sis_rate)),
            3 => Maneuver::JTurn(ramp(s.jturn_rate)),
            4 => dlc(DlcStandard::Iso3888_1),
            5 => dlc(DlcStandard::Iso3888_2),
            6 => Maneuver::FreeDriving(HumanSteering::new(HumanParams {
                seed: s.seed as u32 as u64,
                start_time: s.start_time,
                ..s.human
            })),
            7 => {
                let path = resource_file(self.resources.as_deref(), "replay_file", &s.replay_file)?;
                let (table, _) = self
                    .read
                    .get(path.clone(), |r| {
                        SteeringTable::load_with(&path, |p| r.read_to_string(p))
                    })
                    .map_err(|e| e.to_string())?;
                Maneuver::Replay(table.clone())
            }
            m => {
                return Err(format!(
                    "parameter 'maneuver' is {m}; allowed: {}",
                    MANEUVERS
                        .iter()
                        .map(|(v, n, _)| format!("{v} = {n}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            }
        })
    }

    fn update_outputs(&mut self, t: f64) {
        let m = self.maneuver.markers();
        self.bos_time = m.bos_time.unwrap_or(-1.0);
        self.cos_time = m.cos_time.unwrap_or(-1.0);
        self.active = self.maneuver.active(t, &self.pose);
        self.lateral_error = match &self.maneuver {
            Maneuver::LaneChange(f) => f.lateral_error(&self.pose),
            _ => 0.0,
        };
    }
}

type V = Variable<DriverFmu>;

impl FmuModel for DriverFmu {
    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "driver",
            model_identifier: "driver",
            description: "Driver and maneuver generator for yaw-stability tests: FMVSS 126 sine \
                          with dwell and slowly increasing steer, J-turn, ISO 3888-1/-2 double \
                          lane change with a pure-pursuit path follower, human-like free driving, \
                          replay of a steering CSV; outputs the steering-wheel angle, the target \
                          yaw rate (single-track, friction-limited, lagged) and maneuver markers.",
            version: env!("CARGO_PKG_VERSION"),
            default_experiment: Some(DefaultExperiment {
                start_time: Some(0.0),
                stop_time: Some(9.0),
                tolerance: None,
                step_size: Some(0.001),
            }),
            type_definitions: vec![SimpleType {
                name: "ManeuverKind".into(),
                description: Some("Which maneuver the driver runs".into()),
                kind: SimpleTypeKind::Enumeration {
                    quantity: None,
                    items: MANEUVERS
                        .iter()
                        .map(|(v, n, d)| EnumItem {
                            name: (*n).into(),
                            value: *v,
                            description: Some((*d).into()),
                        })
                        .collect(),
                },
            }],
        }
    }

    #[rustfmt::skip]
    fn variables() -> Vec<V> {
        let t = TargetParams::default();
        let f = FollowerParams::default();
        let hp = HumanParams::default();
        vec![
            // Inputs.
            Variable::real("x", 1, |m: &Self| m.pose.x).set_real(|m, v| m.pose.x = v)
                .input(0.0.into()).signal_range().unit("m").describe("Ground-frame x of the CG (path follower)"),
            Variable::real("y", 2, |m: &Self| m.pose.y).set_real(|m, v| m.pose.y = v)
                .input(0.0.into()).signal_range().unit("m").describe("Ground-frame y of the CG, positive to the left (path follower)"),
            Variable::real("yaw", 3, |m: &Self| m.pose.yaw).set_real(|m, v| m.pose.yaw = v)
                .input(0.0.into()).signal_range().unit("rad").display_unit("deg").describe("Yaw angle (path follower)"),
            Variable::real("vx", 4, |m: &Self| m.pose.vx).set_real(|m, v| m.pose.vx = v)
                .input(0.0.into()).unit("m/s").display_unit("km/h").range(-100.0, 100.0)
                .describe("Longitudinal speed of the CG, body frame (target yaw rate, preview)"),
            // Outputs.
            Variable::real("steering_wheel_angle", 10, |m: &Self| m.steering_wheel_angle)
                .output().unit("rad").display_unit("deg")
                .describe("Steering-wheel angle, positive to the left (counter-clockwise)"),
            Variable::real("yaw_rate_target", 11, |m: &Self| m.target.yaw_rate_target)
                .output().unit("rad/s").display_unit("deg/s")
                .describe("Target yaw rate of control::target from the steering and vx"),
            Variable::real("bos_time", 12, |m: &Self| m.bos_time).output().unit("s")
                .describe("Commanded beginning of steer (steering reaches 5 deg); -1 if the maneuver has none"),
            Variable::real("cos_time", 13, |m: &Self| m.cos_time).output().unit("s")
                .describe("Commanded completion of steer (sine with dwell: back at zero after the dwell; ramps: amplitude reached); -1 if none"),
            Variable::boolean("maneuver_active", 14, |m: &Self| m.active).output()
                .describe("The maneuver is under way (sine with dwell: start to COS + 1.75 s; lane change: on the course)"),
            Variable::real("path_lateral_error", 15, |m: &Self| m.lateral_error).output().unit("m")
                .describe("Lane change: lateral distance of the CG from the reference path, positive to the left; 0 otherwise"),
            // Maneuver selection and settings.
            Variable::enumeration("maneuver", 1, "ManeuverKind", |m: &Self| m.s.maneuver)
                .set_integer(|m, v| m.s.maneuver = v).parameter(Start::Integer(1)).integer_range(0, 7)
                .describe("0 straight, 1 sine_with_dwell, 2 steer_ramp, 3 j_turn, 4 iso3888_1, 5 iso3888_2, 6 free_driving, 7 replay"),
            Variable::integer("direction", 2, |m: &Self| m.s.direction)
                .set_integer(|m, v| m.s.direction = v).parameter(Start::Integer(1)).integer_range(-1, 1)
                .describe("First steering direction: 1 left (counter-clockwise), -1 right"),
            Variable::integer("seed", 3, |m: &Self| m.s.seed)
                .set_integer(|m, v| m.s.seed = v).parameter(Start::Integer(1))
                .describe("Seed of the free-driving generator (same seed, same steering)"),
            Variable::string("replay_file", 1, |m: &Self| m.s.replay_file.clone())
                .set_string(|m, v| m.s.replay_file = v).parameter(Start::String("sample_steering.csv".into()))
                .describe("Replay: CSV with columns time [s], steering_wheel_angle [rad]; relative to the FMU's resources/ or absolute"),
            V::real_parameter("amplitude", 20, |m| m.s.amplitude, |m, v| m.s.amplitude = v, 100.0 * DEG, "rad", (0.0, 20.0),
                "Steering amplitude of sine with dwell, J-turn and steer ramp (final angle) (default 100 deg, ours)"),
            V::real_parameter("start_time", 21, |m| m.s.start_time, |m, v| m.s.start_time = v, 1.0, "s", (-1e6, 1e6),
                "When the steering program starts (sine, ramps, free driving)"),
            V::real_parameter("frequency", 22, |m| m.s.frequency, |m, v| m.s.frequency = v, FREQUENCY, "1/s", (0.01, 10.0),
                "Sine-with-dwell frequency [Hz] (FMVSS 126: 0.7 Hz)"),
            V::real_parameter("dwell", 23, |m| m.s.dwell, |m, v| m.s.dwell = v, DWELL, "s", (0.0, 10.0),
                "Dwell at the second peak (FMVSS 126: 500 ms)"),
            V::real_parameter("sis_rate", 24, |m| m.s.sis_rate, |m, v| m.s.sis_rate = v, SIS_RATE, "rad/s", (1e-4, 100.0),
                "Steer-ramp rate (FMVSS 126 slowly increasing steer: 13.5 deg/s)"),
            V::real_parameter("jturn_rate", 25, |m| m.s.jturn_rate, |m, v| m.s.jturn_rate = v, JTURN_RATE, "rad/s", (1e-3, 100.0),
                "J-turn steering rate (about 1000 deg/s, DOT HS 809 513)"),
            V::real_parameter("vehicle_width", 26, |m| m.s.vehicle_width, |m, v| m.s.vehicle_width = v, 1.61, "m", (0.5, 3.0),
                "Vehicle width b for the ISO 3888 lane widths (1.61 m: CommonRoad BMW 320i, unverified)"),
            V::real_parameter("dlc_start_x", 27, |m| m.s.dlc_start_x, |m, v| m.s.dlc_start_x = v, 30.0, "m", (-1e6, 1e6),
                "Ground x where lane 1 of the ISO 3888 course begins (lane 1 centred on y = 0)"),
            V::real_parameter("preview_time", 28, |m| m.s.follower.preview_time, |m, v| m.s.follower.preview_time = v, f.preview_time, "s", (0.0, 5.0),
                "Path follower: look-ahead time (look-ahead distance max(min_preview, preview_time vx))"),
            V::real_parameter("min_preview", 29, |m| m.s.follower.min_preview, |m, v| m.s.follower.min_preview = v, f.min_preview, "m", (0.1, 100.0),
                "Path follower: minimum look-ahead distance"),
            V::real_parameter("max_steering_angle", 30, |m| m.s.follower.max_angle, |m, v| m.s.follower.max_angle = v, f.max_angle, "rad", (0.0, 20.0),
                "Path follower: largest |steering-wheel angle| (540 deg)"),
            V::real_parameter("max_steering_rate", 31, |m| m.s.follower.max_rate, |m, v| m.s.follower.max_rate = v, f.max_rate, "rad/s", (0.0, 100.0),
                "Path follower: largest steering-wheel rate (1200 deg/s)"),
            V::real_parameter("free_rms_amplitude", 32, |m| m.s.human.rms_amplitude, |m, v| m.s.human.rms_amplitude = v, hp.rms_amplitude, "rad", (0.0, 20.0),
                "Free driving: standard deviation of the correction targets (30 deg, ours)"),
            V::real_parameter("free_max_amplitude", 33, |m| m.s.human.max_amplitude, |m, v| m.s.human.max_amplitude = v, hp.max_amplitude, "rad", (0.0, 20.0),
                "Free driving: largest |steering-wheel angle| (120 deg, ours)"),
            V::real_parameter("free_max_rate", 34, |m| m.s.human.max_rate, |m, v| m.s.human.max_rate = v, hp.max_rate, "rad/s", (1e-3, 100.0),
                "Free driving: largest steering-wheel rate (400 deg/s, ours)"),
            V::real_parameter("free_bandwidth", 35, |m| m.s.human.bandwidth, |m, v| m.s.human.bandwidth = v, hp.bandwidth, "1/s", (0.01, 50.0),
                "Free driving: bandwidth [Hz]; the shortest correction lasts 1/bandwidth (2.5 Hz, ours)"),
            V::real_parameter("free_mean_interval", 36, |m| m.s.human.mean_interval, |m, v| m.s.human.mean_interval = v, hp.mean_interval, "s", (0.01, 100.0),
                "Free driving: mean time between corrections (1.2 s, ours)"),
            V::real_parameter("free_duration", 37, |m| m.s.human.duration, |m, v| m.s.human.duration = v, hp.duration, "s", (0.0, 1e5),
                "Free driving: how long corrections are generated; the last angle is held after"),
            // Target yaw rate (control::target), as in the target_yaw_rate FMU.
            V::real_parameter("steering_ratio", 40, |m| m.target.params.steering_ratio, |m, v| m.target.params.steering_ratio = v, t.steering_ratio, "1", (1.0, 50.0),
                "Steering-wheel angle over road-wheel angle (target and path follower)"),
            V::real_parameter("wheelbase", 41, |m| m.target.params.wheelbase, |m, v| m.target.params.wheelbase = v, t.wheelbase, "m", (0.5, 10.0),
                "Wheelbase L (target and path follower)"),
            V::real_parameter("understeer_gradient", 42, |m| m.target.params.understeer_gradient, |m, v| m.target.params.understeer_gradient = v, t.understeer_gradient, "s2/m", (0.0, 0.1),
                "Understeer gradient K_us of the reference behaviour (target and path follower)"),
            V::real_parameter("mu", 43, |m| m.target.params.mu, |m, v| m.target.params.mu = v, t.mu, "1", (0.05, 1.5),
                "Road friction used by the target's friction limit").tunable(),
            V::real_parameter("friction_factor", 44, |m| m.target.params.friction_factor, |m, v| m.target.params.friction_factor = v, t.friction_factor, "1", (0.1, 1.0),
                "Share k_mu of the friction limit mu g/|vx| the target may use"),
            V::real_parameter("lag_time_constant", 45, |m| m.target.params.lag_time_constant, |m, v| m.target.params.lag_time_constant = v, t.lag_time_constant, "s", (0.0, 10.0),
                "Time constant of the target's first-order lag; 0 gives the steady state"),
        ]
    }

    fn instantiate(ctx: &Context) -> Result<Self, String> {
        Ok(DriverFmu {
            // every setting gets its start value from the variable table (applied next)
            s: DriverSettings::default(),
            maneuver: Maneuver::Straight,
            target: TargetYawRate::new(TargetParams::default()),
            resources: ctx.resources.clone(),
            pose: Pose::default(),
            steering_wheel_angle: 0.0,
            bos_time: -1.0,
            cos_time: -1.0,
            active: false,
            lateral_error: 0.0,
            read: FileCache::default(),
        })
    }

    /// A fresh model that keeps the last replay table read: it is used again only for the
    /// same path and the same bytes.
    fn reinstantiate(&mut self, ctx: &Context) -> Result<Self, String> {
        let mut m = Self::instantiate(ctx)?;
        m.read = std::mem::take(&mut self.read);
        Ok(m)
    }

    fn initialize(&mut self, log: &Log, start_time: f64) -> Result<(), String> {
        // The follower turns curvature into steer with the target's vehicle numbers.
        self.s.follower.wheelbase = self.target.params.wheelbase;
        self.s.follower.steering_ratio = self.target.params.steering_ratio;
        self.s.follower.understeer_gradient = self.target.params.understeer_gradient;
        self.maneuver = self.build()?;
        self.maneuver.reset(start_time, &self.pose);
        self.steering_wheel_angle = self.maneuver.steer(start_time, &self.pose, 0.0);
        self.target
            .reset_to_steady_state(self.steering_wheel_angle, self.pose.vx);
        self.update_outputs(start_time);
        log.event(&format!(
            "driver: maneuver {} ({})",
            self.s.maneuver,
            MANEUVERS
                .iter()
                .find(|(v, _, _)| *v == self.s.maneuver)
                .map_or("?", |(_, n, _)| n)
        ));
        Ok(())
    }

    fn do_step(&mut self, _log: &Log, t: f64, h: f64) -> Result<StepOutcome, String> {
        let t1 = t + h;
        self.steering_wheel_angle = self.maneuver.steer(t1, &self.pose, h);
        self.target.step(self.steering_wheel_angle, self.pose.vx, h);
        self.update_outputs(t1);
        Ok(StepOutcome::Done)
    }
}

export_fmu!(DriverFmu);

#[cfg(test)]
mod tests {
    use super::*;
    use fmu_export::instance::Instance;
    use fmu_export::testing::{check_reset_keeps_file, ScratchDir};
    use std::path::Path;

    fn vr(name: &str) -> u32 {
        fmu_export::testing::value_reference::<DriverFmu>(name)
    }

    fn instance() -> Instance<DriverFmu> {
        fmu_export::testing::instance("driver", None)
    }

    /// A replay of `file` at 20 m/s, 1 s at 10 ms; the bits of the steering and the target.
    fn run(i: &mut Instance<DriverFmu>, file: &Path) -> Vec<u64> {
        i.set_integer(&[vr("maneuver")], &[7]).unwrap();
        i.set_string(&[vr("replay_file")], &[file.display().to_string()])
            .unwrap();
        let outs = [vr("steering_wheel_angle"), vr("yaw_rate_target")];
        let mut y = [0.0; 2];
        i.setup_experiment(0.0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        i.set_real(&[vr("vx")], &[20.0]).unwrap();
        i.get_real(&outs, &mut y).unwrap();
        i.exit_initialization_mode().unwrap();
        let mut bits = Vec::new();
        for k in 0..100 {
            i.do_step(k as f64 * 0.01, 0.01).unwrap();
            i.get_real(&outs, &mut y).unwrap();
            bits.extend(y.iter().map(|x| x.to_bits()));
        }
        i.terminate().unwrap();
        bits
    }

    /// fmi2Reset keeps the replay table read: the reset instance is a fresh one (same
    /// serialised state) and replays bit for bit as one without parsing the file again; the
    /// file rewritten in place (the trace mirrored) is read again and replays as in a fresh
    /// instance.
    #[test]
    fn reset_keeps_the_replay_table_while_its_file_reads_the_same() {
        let dir = ScratchDir::new("driver-reset");
        let file = dir.join("steering.csv");
        let text = sample_steering_csv();
        std::fs::write(&file, &text).unwrap();
        let (first, _) = check_reset_keeps_file(
            instance,
            &file,
            run,
            |m| m.read.loads(),
            |file| {
                // every angle's sign flipped
                let mirrored: String = text
                    .lines()
                    .map(|l| match l.split_once(',') {
                        Some((t, a)) if t != "time" => {
                            format!("{t},{}\n", -a.parse::<f64>().unwrap())
                        }
                        _ => format!("{l}\n"),
                    })
                    .collect();
                std::fs::write(file, mirrored).unwrap();
            },
        );
        assert!(first.iter().any(|b| f64::from_bits(*b).abs() > 0.01));
    }
}
