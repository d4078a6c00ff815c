//! FMU `baseline`: adapts [`control::baseline::Baseline`] (feed-forward + PID yaw-moment
//! control on the yaw-rate error, realised by braking one wheel) to FMI 2.0 Co-Simulation.
//! Inputs yaw_rate, yaw_rate_target, vx, ay (CONVENTIONS.md names); outputs
//! brake_pressure_ai_fl/_fr/_rl/_rr \[bar\], so a safety filter can sit behind it or a system
//! file can connect them straight to the plant's brake_pressure_*. No control logic here.
//!
//! The pressures at t + h are the controller's output for the inputs set at t, held over the
//! step.
//!
//! The car's numbers (yaw inertia, tracks, wheel radius, brake gains: a
//! [`control::baseline::BrakeModel`]) come from a Vehicle7 parameter file
//! (`dynamics::param_file`) named by the string parameter `vehicle_file` (relative to the
//! FMU's resources/ or absolute), or, when it is empty, from the defaults of `dynamics` (the
//! vehicle plant7 starts with). They are published as calculated parameters; a new file
//! replaces the model without rebuilding. The set read is kept ([`fmu_export::FileCache`])
//! across initialisations and fmi2Reset and used again only while `vehicle_file` names the
//! same file and it holds the same bytes.

use control::baseline::{Baseline, BaselineInput, BaselineParams, BrakeModel, Intervention};
use dynamics::ParameterSet;
use fmu_export::modeldesc::DefaultExperiment;
use fmu_export::{
    export_fmu, resource_file, Context, FileCache, FmuModel, Log, ModelInfo, Start, StepOutcome,
    Variable,
};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The FMU's model: the controller, its held inputs and where its car comes from.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BaselineFmu {
    ctl: Baseline,
    input: BaselineInput,
    vehicle_file: String,
    resources: Option<PathBuf>,
    /// The last parameter set read, for the path and file contents it was read from; kept
    /// across fmi2Reset.
    #[serde(skip)]
    read: FileCache<PathBuf, ParameterSet>,
}

impl BaselineFmu {
    /// The parameter set `vehicle_file` names (the defaults when it is empty).
    fn vehicle(&mut self) -> Result<ParameterSet, String> {
        if self.vehicle_file.is_empty() {
            return Ok(ParameterSet::bmw_320i());
        }
        let path = resource_file(
            self.resources.as_deref(),
            "vehicle_file",
            &self.vehicle_file,
        )?;
        let (set, _) = self
            .read
            .get(path.clone(), |r| {
                ParameterSet::load_with(&path, |p| r.read_to_string(p))
            })
            .map_err(|e| format!("parameter 'vehicle_file': {e}"))?;
        Ok(set.clone())
    }
}

/// A number of the car's model as a calculated parameter.
fn car_number(
    name: &str,
    vr: u32,
    get: fn(&BrakeModel) -> f64,
    unit: &str,
    text: &str,
) -> Variable<BaselineFmu> {
    Variable::real(name, vr, move |m: &BaselineFmu| get(&m.ctl.vehicle))
        .calculated_parameter()
        .unit(unit)
        .describe(&format!(
            "{text}, from vehicle_file (or the dynamics defaults)"
        ))
}

type V = Variable<BaselineFmu>;

/// A controller parameter (a field of [`BaselineParams`]) as an FMI parameter.
#[allow(clippy::too_many_arguments)]
fn param(
    name: &str,
    vr: u32,
    get: impl Fn(&BaselineParams) -> f64 + Send + Sync + 'static,
    set: impl Fn(&mut BaselineParams, f64) + Send + Sync + 'static,
    start: f64,
    unit: &str,
    range: (f64, f64),
    text: &str,
) -> V {
    V::real_parameter(
        name,
        vr,
        move |m: &BaselineFmu| get(&m.ctl.params),
        move |m, v| set(&mut m.ctl.params, v),
        start,
        unit,
        range,
        text,
    )
}

fn pressure_out(name: &str, vr: u32, wheel: usize, which: &str) -> V {
    Variable::real(name, vr, move |m: &BaselineFmu| m.ctl.pressure[wheel])
        .output()
        .unit("bar")
        .describe(&format!(
            "Brake pressure command, {which} wheel, after pressure and rate limits"
        ))
}

impl FmuModel for BaselineFmu {
    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "baseline",
            model_identifier: "baseline",
            description: "Baseline ESC: feed-forward + PID yaw-moment control on the yaw-rate \
                          error (dead band, anti-windup), realised by one-sided braking (oversteer: \
                          outer front wheel; understeer: inner rear wheel) with p = 2M/track R_w / K_b, \
                          pressure limits and pressure-rate limits.",
            version: env!("CARGO_PKG_VERSION"),
            default_experiment: Some(DefaultExperiment {
                start_time: Some(0.0),
                stop_time: Some(9.0),
                tolerance: None,
                step_size: Some(0.001),
            }),
            type_definitions: vec![],
        }
    }

    #[rustfmt::skip]
    fn variables() -> Vec<V> {
        let d = BaselineParams::default();
        vec![
            Variable::real("yaw_rate", 1, |m: &Self| m.input.yaw_rate).set_real(|m, v| m.input.yaw_rate = v)
                .input(0.0.into()).signal_range().unit("rad/s").display_unit("deg/s").describe("Measured yaw rate, positive to the left"),
            Variable::real("yaw_rate_target", 2, |m: &Self| m.input.yaw_rate_target).set_real(|m, v| m.input.yaw_rate_target = v)
                .input(0.0.into()).signal_range().unit("rad/s").display_unit("deg/s").describe("Target yaw rate (driver FMU)"),
            Variable::real("vx", 3, |m: &Self| m.input.vx).set_real(|m, v| m.input.vx = v)
                .input(0.0.into()).unit("m/s").display_unit("km/h").range(-100.0, 100.0)
                .describe("Longitudinal speed of the CG, body frame (no braking below min_speed)"),
            Variable::real("ay", 4, |m: &Self| m.input.ay).set_real(|m, v| m.input.ay = v)
                .input(0.0.into()).signal_range().unit("m/s2").describe("Lateral acceleration of the CG (side-slip rate ay/vx - r; used when beta_rate_gain > 0)"),
            pressure_out("brake_pressure_ai_fl", 10, 0, "front left"),
            pressure_out("brake_pressure_ai_fr", 11, 1, "front right"),
            pressure_out("brake_pressure_ai_rl", 12, 2, "rear left"),
            pressure_out("brake_pressure_ai_rr", 13, 3, "rear right"),
            Variable::real("yaw_moment_demand", 14, |m: &Self| m.ctl.moment).output().unit("N.m")
                .describe("Yaw moment the controller asks for (FF + PID), positive to the left; 0 when not engaged"),
            Variable::integer("intervention", 15, |m: &Self| match m.ctl.intervention {
                Intervention::None => 0,
                Intervention::Oversteer => 1,
                Intervention::Understeer => 2,
            }).output().describe("0 none, 1 oversteer (outer front braked), 2 understeer (inner rear braked)"),
            param("kp", 20, |p| p.kp, |p, v| p.kp = v, d.kp, "N.m.s/rad", (0.0, 1e7), "Proportional gain Kp on the yaw-rate error (ours, to be tuned)"),
            param("ki", 21, |p| p.ki, |p, v| p.ki = v, d.ki, "N.m/rad", (0.0, 1e8), "Integral gain Ki (ours, to be tuned)"),
            param("derivative_time", 22, |p| p.derivative_time, |p, v| p.derivative_time = v, d.derivative_time, "s", (0.0, 10.0), "Derivative time Td, Kd = Kp Td (ours)"),
            param("filter_time", 23, |p| p.filter_time, |p, v| p.filter_time = v, d.filter_time, "s", (0.0, 10.0), "Time constant of the derivative and feed-forward filters (ours)"),
            param("feedforward_gain", 24, |p| p.feedforward_gain, |p, v| p.feedforward_gain = v, d.feedforward_gain, "1", (0.0, 10.0), "Feed-forward share k_ff of Iz dr_des/dt (ours)"),
            car_number("yaw_inertia", 25, |c| c.yaw_inertia, "kg.m2", "Yaw inertia Iz of the feed-forward"),
            param("beta_rate_gain", 26, |p| p.beta_rate_gain, |p, v| p.beta_rate_gain = v, d.beta_rate_gain, "N.m.s/rad", (-1e7, 1e7), "Gain on the side-slip rate ay/vx - r (0: off)"),
            param("dead_band", 27, |p| p.dead_band, |p, v| p.dead_band = v, d.dead_band, "rad/s", (0.0, 10.0), "Dead band on the yaw-rate error (2 deg/s, ours)"),
            param("integral_limit", 28, |p| p.integral_limit, |p, v| p.integral_limit = v, d.integral_limit, "N.m", (0.0, 1e6), "Largest |Ki int(e)| (anti-windup)"),
            param("integral_decay_time", 29, |p| p.integral_decay_time, |p, v| p.integral_decay_time = v, d.integral_decay_time, "s", (0.0, 100.0), "Decay time of the integral inside the dead band (0: reset at once)"),
            param("min_speed", 30, |p| p.min_speed, |p, v| p.min_speed = v, d.min_speed, "m/s", (0.0, 100.0), "No braking below this speed"),
            car_number("track_front", 31, |c| c.track_front, "m", "Front track"),
            car_number("track_rear", 32, |c| c.track_rear, "m", "Rear track"),
            car_number("wheel_radius", 33, |c| c.wheel_radius, "m", "Wheel radius R_w"),
            car_number("brake_gain_front", 34, |c| c.brake_gain_front, "N.m/bar", "Front brake torque per pressure K_b"),
            car_number("brake_gain_rear", 35, |c| c.brake_gain_rear, "N.m/bar", "Rear brake torque per pressure K_b"),
            Variable::string("vehicle_file", 1, |m: &Self| m.vehicle_file.clone())
                .set_string(|m, v| m.vehicle_file = v).parameter(Start::String(String::new()))
                .describe("Vehicle7 parameter file (dynamics::param_file format) the controller's car comes from, relative to the FMU's resources/ or absolute; empty: the defaults of dynamics (plant7's start values)"),
            param("max_pressure", 36, |p| p.max_pressure, |p, v| p.max_pressure = v, d.max_pressure, "bar", (0.0, 400.0), "Largest pressure command (200 bar)"),
            param("pressure_rise_rate", 37, |p| p.pressure_rise_rate, |p, v| p.pressure_rise_rate = v, d.pressure_rise_rate, "bar/s", (1.0, 1e6), "Largest pressure rise rate (1000 bar/s, ours)"),
            param("pressure_fall_rate", 38, |p| p.pressure_fall_rate, |p, v| p.pressure_fall_rate = v, d.pressure_fall_rate, "bar/s", (1.0, 1e6), "Largest pressure fall rate (2000 bar/s, ours)"),
        ]
    }

    fn instantiate(ctx: &Context) -> Result<Self, String> {
        Ok(BaselineFmu {
            ctl: Baseline::new(BaselineParams::default(), BrakeModel::default()),
            input: BaselineInput::default(),
            vehicle_file: String::new(),
            resources: ctx.resources.clone(),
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
        // At rest: no braking before the first step; parameters as set, the car from its file.
        let set = self.vehicle()?;
        self.ctl = Baseline::new(self.ctl.params, BrakeModel::from_set(&set));
        log.event(&format!("baseline: vehicle model '{}'", set.vehicle));
        Ok(())
    }

    fn do_step(&mut self, _log: &Log, _t: f64, h: f64) -> Result<StepOutcome, String> {
        self.ctl.step(&self.input, h);
        Ok(StepOutcome::Done)
    }
}

export_fmu!(BaselineFmu);

#[cfg(test)]
mod tests {
    use super::*;
    use fmu_export::instance::Instance;
    use fmu_export::testing::{check_reset_keeps_file, ScratchDir};
    use std::path::Path;

    fn vr(name: &str) -> u32 {
        fmu_export::testing::value_reference::<BaselineFmu>(name)
    }

    fn instance() -> Instance<BaselineFmu> {
        fmu_export::testing::instance("baseline", None)
    }

    /// A run with the car of `file`: an understeering car at 20 m/s, 50 steps of 1 ms; the
    /// bits of the pressures and the car's numbers.
    fn run(i: &mut Instance<BaselineFmu>, file: &Path) -> Vec<u64> {
        i.set_string(&[vr("vehicle_file")], &[file.display().to_string()])
            .unwrap();
        let outs: Vec<u32> = ["fl", "fr", "rl", "rr"]
            .iter()
            .map(|w| vr(&format!("brake_pressure_ai_{w}")))
            .chain(["track_front", "yaw_inertia", "brake_gain_rear"].map(vr))
            .collect();
        let ins = [vr("vx"), vr("yaw_rate"), vr("yaw_rate_target")];
        let mut y = vec![0.0; outs.len()];
        i.setup_experiment(0.0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        i.set_real(&ins, &[20.0, 0.1, 0.4]).unwrap();
        i.get_real(&outs, &mut y).unwrap();
        i.exit_initialization_mode().unwrap();
        let mut bits = Vec::new();
        for k in 0..50 {
            i.do_step(k as f64 * 0.001, 0.001).unwrap();
            i.get_real(&outs, &mut y).unwrap();
            bits.extend(y.iter().map(|x| x.to_bits()));
        }
        i.terminate().unwrap();
        bits
    }

    /// fmi2Reset keeps the car read: the reset instance is a fresh one (same serialised
    /// state) and reruns bit for bit as one without parsing the file again; the file
    /// rewritten in place (a heavier, wider car) is read again and runs as in a fresh
    /// instance.
    #[test]
    fn reset_keeps_the_vehicle_while_its_file_reads_the_same() {
        let dir = ScratchDir::new("baseline-reset");
        let file = dir.join("car.toml");
        ParameterSet::bmw_320i().save(&file).unwrap();
        check_reset_keeps_file(
            instance,
            &file,
            run,
            |m| m.read.loads(),
            |file| {
                let mut set = ParameterSet::bmw_320i();
                for (name, f) in [("yaw_inertia", 1.3), ("track_front", 1.1)] {
                    let x = set.get_by_name(name).unwrap();
                    set.set_by_name(name, x * f).unwrap();
                }
                set.save(file).unwrap();
            },
        );
    }
}
