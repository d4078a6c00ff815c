//! FMU `policy`: adapts [`control::policy::Policy`] (the trained MLP brake policy) to FMI 2.0
//! Co-Simulation. Inputs are named as the plant interface and the driver publish them (the
//! observation of [`control::policy::OBSERVATION`]); outputs are the proposed pressures
//! `brake_pressure_ai_fl.._rr` \[bar\], for a safety filter to check or a plant to apply.
//!
//! The policy is read at initialisation from the file the `policy_file` parameter names,
//! relative to the FMU's resources/ (default `policy.json`, the committed policy packaged
//! there: stage 2 of `scenarios/train_reference.toml`, trained on the reference plant; see
//! RESULTS.md section 4) or absolute: another policy drops in without rebuilding. It is read
//! once per instance: the export layer's further `initialize` calls (before reads in
//! initialisation mode, and at its end) read it again only if `policy_file` names another
//! file by then (fmi2Reset starts a fresh model, which reads it at its initialisation).
//! The pressures at t + h are the policy's action for the inputs set at t, held over the
//! step; the policy was trained to act every `decision_period` seconds (its policy.json),
//! so a system file steps it with `every = decision_period / step`. No control logic here.

use control::policy::{Observation, Policy, Scratch, ACTION, ACT_DIM};
use fmu_export::modeldesc::DefaultExperiment;
use fmu_export::{export_fmu, Context, FmuModel, Log, ModelInfo, Start, StepOutcome, Variable};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The FMU's model: the policy file setting, the loaded policy, inputs and outputs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PolicyFmu {
    policy_file: String,
    resources: Option<PathBuf>,
    policy: Option<Policy>,
    loaded_from: Option<PathBuf>,
    #[serde(skip)]
    scratch: Option<Scratch>,
    obs: Observation,
    pressure: [f64; ACT_DIM],
}

type V = Variable<PolicyFmu>;

fn input(
    name: &'static str,
    vr: u32,
    unit: &str,
    text: &str,
    get: fn(&Observation) -> f64,
    set: fn(&mut Observation, f64),
) -> V {
    Variable::real(name, vr, move |m: &PolicyFmu| get(&m.obs))
        .set_real(move |m, v| set(&mut m.obs, v))
        .input(0.0.into())
        .signal_range()
        .unit(unit)
        .describe(text)
}

impl PolicyFmu {
    fn path(&self) -> Result<PathBuf, String> {
        let p = PathBuf::from(&self.policy_file);
        if p.is_absolute() {
            return Ok(p);
        }
        match &self.resources {
            Some(r) => Ok(r.join(p)),
            None => Err(format!(
                "parameter 'policy_file' is the relative path '{}' but the FMU has no resources directory; give an absolute path",
                self.policy_file
            )),
        }
    }
}

impl FmuModel for PolicyFmu {
    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "policy",
            model_identifier: "policy",
            description: "RL brake policy: an MLP trained with PPO and a three-stage curriculum \
                          (FMVSS 126, J-turn, double lane change) proposes the four wheel brake \
                          pressures from wheel speeds, wheel pressures, vx, vy, ax, ay, steering, \
                          yaw rate and target yaw rate; the policy file (resources/policy.json + \
                          policy.safetensors) is replaceable without rebuilding.",
            version: env!("CARGO_PKG_VERSION"),
            default_experiment: Some(DefaultExperiment {
                start_time: Some(0.0),
                stop_time: Some(9.0),
                tolerance: None,
                step_size: Some(0.01),
            }),
            type_definitions: vec![],
        }
    }

    #[rustfmt::skip]
    fn variables() -> Vec<V> {
        let mut v = vec![
            input("wheel_speed_fl", 1, "rad/s", "Wheel spin speed, front left (plant)", |o| o.wheel_speed[0], |o, x| o.wheel_speed[0] = x),
            input("wheel_speed_fr", 2, "rad/s", "Wheel spin speed, front right (plant)", |o| o.wheel_speed[1], |o, x| o.wheel_speed[1] = x),
            input("wheel_speed_rl", 3, "rad/s", "Wheel spin speed, rear left (plant)", |o| o.wheel_speed[2], |o, x| o.wheel_speed[2] = x),
            input("wheel_speed_rr", 4, "rad/s", "Wheel spin speed, rear right (plant)", |o| o.wheel_speed[3], |o, x| o.wheel_speed[3] = x),
            input("brake_pressure_actual_fl", 5, "bar", "Pressure at the wheel, front left (plant; the last step's pressure)", |o| o.brake_pressure[0], |o, x| o.brake_pressure[0] = x),
            input("brake_pressure_actual_fr", 6, "bar", "Pressure at the wheel, front right (plant)", |o| o.brake_pressure[1], |o, x| o.brake_pressure[1] = x),
            input("brake_pressure_actual_rl", 7, "bar", "Pressure at the wheel, rear left (plant)", |o| o.brake_pressure[2], |o, x| o.brake_pressure[2] = x),
            input("brake_pressure_actual_rr", 8, "bar", "Pressure at the wheel, rear right (plant)", |o| o.brake_pressure[3], |o, x| o.brake_pressure[3] = x),
            input("vy", 9, "m/s", "Lateral velocity of the CG, body axes (plant)", |o| o.vy, |o, x| o.vy = x),
            input("ay", 10, "m/s2", "Lateral acceleration of the CG (plant)", |o| o.ay, |o, x| o.ay = x),
            input("vx", 11, "m/s", "Longitudinal velocity of the CG, body axes (plant)", |o| o.vx, |o, x| o.vx = x),
            input("ax", 12, "m/s2", "Longitudinal acceleration of the CG (plant)", |o| o.ax, |o, x| o.ax = x),
            input("steering_wheel_angle", 13, "rad", "Steering-wheel angle (driver)", |o| o.steering_wheel_angle, |o, x| o.steering_wheel_angle = x),
            input("yaw_rate", 14, "rad/s", "Measured yaw rate (plant)", |o| o.yaw_rate, |o, x| o.yaw_rate = x),
            input("yaw_rate_target", 15, "rad/s", "Target yaw rate (driver)", |o| o.yaw_rate_target, |o, x| o.yaw_rate_target = x),
        ];
        for (i, a) in ACTION.iter().enumerate() {
            v.push(
                Variable::real(a.name, 20 + i as u32, move |m: &PolicyFmu| m.pressure[i])
                    .output()
                    .unit(a.unit)
                    .describe(&format!("Policy's brake pressure proposal: {}", a.description)),
            );
        }
        v.push(
            Variable::string("policy_file", 30, |m: &Self| m.policy_file.clone())
                .set_string(|m, v| m.policy_file = v)
                .parameter(Start::String("policy.json".into()))
                .describe("Policy file (policy.json with its .safetensors beside it); relative to the FMU's resources/ or absolute"),
        );
        v
    }

    fn instantiate(ctx: &Context) -> Result<Self, String> {
        Ok(PolicyFmu {
            policy_file: "policy.json".into(),
            resources: ctx.resources.clone(),
            policy: None,
            loaded_from: None,
            scratch: None,
            obs: Observation::default(),
            pressure: [0.0; ACT_DIM],
        })
    }

    fn initialize(&mut self, log: &Log, _start_time: f64) -> Result<(), String> {
        let path = self.path()?;
        if self.policy.is_none() || self.loaded_from.as_ref() != Some(&path) {
            let p = Policy::load(&path).map_err(|e| format!("loading the policy: {e}"))?;
            self.scratch = None;
            log.event(&format!(
                "policy: {} ({:?} layers, trained for {}; acts every {} s)",
                path.display(),
                p.mlp.sizes(),
                p.vehicle,
                p.decision_period
            ));
            self.policy = Some(p);
            self.loaded_from = Some(path);
        }
        // no braking before the first step
        self.pressure = [0.0; ACT_DIM];
        Ok(())
    }

    fn do_step(&mut self, _log: &Log, _t: f64, _h: f64) -> Result<StepOutcome, String> {
        let p = self
            .policy
            .as_ref()
            .ok_or("the policy is not loaded (initialisation did not run)")?;
        let s = self.scratch.get_or_insert_with(|| p.scratch());
        self.pressure = p.act_with(&self.obs.to_array(), s);
        Ok(StepOutcome::Done)
    }
}

export_fmu!(PolicyFmu);
