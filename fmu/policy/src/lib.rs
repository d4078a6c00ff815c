//! FMU `policy`: adapts [`control::policy::Policy`] (the trained MLP brake policy) to FMI 2.0
//! Co-Simulation. Inputs are named as the plant interface and the driver publish them (the
//! observation of [`control::policy::OBSERVATION`]); outputs are the proposed pressures
//! `brake_pressure_ai_fl.._rr` \[bar\], for a safety filter to check or a plant to apply.
//!
//! The policy is read at initialisation from the file the `policy_file` parameter names,
//! relative to the FMU's resources/ (default `policy.json`, the committed policy packaged
//! there: stage 2 of `scenarios/train_reference.toml`, trained on the reference plant; see
//! RESULTS.md section 4) or absolute: another policy drops in without rebuilding. The policy
//! read is kept ([`fmu_export::FileCache`]) across the export layer's further `initialize`
//! calls (before reads in initialisation mode, and at its end) and across fmi2Reset, and used
//! again only while `policy_file` names the same file and policy.json and its weights file
//! hold the same bytes (each initialisation reads both to compare; parsing and checking them
//! is what is saved): a policy rewritten in place is read again, as a fresh instance would.
//! The pressures at t + h are the policy's action for the inputs set at t, held over the
//! step; the policy was trained to act every `decision_period` seconds (its policy.json),
//! so a system file steps it with `every = decision_period / step`. No control logic here.

use control::policy::{Observation, Policy, Scratch, ACTION, ACT_DIM};
use fmu_export::modeldesc::DefaultExperiment;
use fmu_export::{
    export_fmu, Context, FileCache, FmuModel, Log, ModelInfo, Start, StepOutcome, Variable,
};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The FMU's model: the policy file setting, the loaded policy, inputs and outputs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PolicyFmu {
    policy_file: String,
    resources: Option<PathBuf>,
    /// The policy of the last initialisation (part of the FMU state: a restored state steps
    /// with it).
    policy: Option<Policy>,
    /// The last policy read, for the path and file contents it was read from; kept across
    /// fmi2Reset.
    #[serde(skip)]
    read: FileCache<PathBuf, Policy>,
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
            read: FileCache::default(),
            scratch: None,
            obs: Observation::default(),
            pressure: [0.0; ACT_DIM],
        })
    }

    /// A fresh model that keeps the last policy read: it is used again only for the same
    /// path and the same bytes of both files.
    fn reinstantiate(&mut self, ctx: &Context) -> Result<Self, String> {
        let mut m = Self::instantiate(ctx)?;
        m.read = std::mem::take(&mut self.read);
        Ok(m)
    }

    fn initialize(&mut self, log: &Log, _start_time: f64) -> Result<(), String> {
        let path = self.path()?;
        let (p, read) = self
            .read
            .get(path.clone(), |r| Policy::load_with(&path, |f| r.read(f)))
            .map_err(|e| format!("loading the policy: {e}"))?;
        if read {
            log.event(&format!(
                "policy: {} ({:?} layers, trained for {}; acts every {} s)",
                path.display(),
                p.mlp.sizes(),
                p.vehicle,
                p.decision_period
            ));
        }
        self.policy = Some(p.clone());
        self.scratch = None;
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

#[cfg(test)]
mod tests {
    use super::*;
    use fmu_export::instance::Instance;
    use std::path::Path;

    fn vr(name: &str) -> u32 {
        fmu_export::testing::value_reference::<PolicyFmu>(name)
    }

    fn resources() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("resources")
    }

    fn instance() -> Instance<PolicyFmu> {
        fmu_export::testing::instance("policy", Some(resources()))
    }

    fn serialised(i: &Instance<PolicyFmu>) -> Vec<u8> {
        fmu_export::testing::serialised(i)
    }

    /// A run: `file` set (if any), initialisation with the outputs read in it, 20 steps of
    /// 10 ms with changing observations; the pressures' bits, or the error.
    fn run(i: &mut Instance<PolicyFmu>, file: Option<&Path>) -> Result<Vec<u64>, String> {
        if let Some(f) = file {
            i.set_string(&[vr("policy_file")], &[f.display().to_string()])
                .unwrap();
        }
        let act: Vec<u32> = ACTION.iter().map(|a| vr(a.name)).collect();
        let obs = [vr("vx"), vr("yaw_rate"), vr("yaw_rate_target"), vr("vy")];
        let mut p = [0.0; ACT_DIM];
        i.setup_experiment(0.0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        i.get_real(&act, &mut p).map_err(|e| e.message)?;
        i.exit_initialization_mode().map_err(|e| e.message)?;
        let mut bits = Vec::new();
        for k in 0..20 {
            let x = k as f64;
            i.set_real(&obs, &[20.0, 0.02 * x, 0.3, -0.05 * x]).unwrap();
            i.do_step(0.01 * x, 0.01).unwrap();
            i.get_real(&act, &mut p).unwrap();
            bits.extend(p.iter().map(|v| v.to_bits()));
        }
        i.terminate().unwrap();
        Ok(bits)
    }

    /// fmi2Reset keeps the policy read: the reset instance is a fresh one (same serialised
    /// state) and reruns bit for bit as one without reading the policy again; a policy
    /// rewritten in place (policy.json or only its weights), or another file, is read again
    /// and runs as in a fresh instance.
    #[test]
    fn reset_keeps_the_policy_while_its_files_read_the_same() {
        let mut i = instance();
        let first = run(&mut i, None).unwrap();
        assert!(first.iter().any(|b| f64::from_bits(*b) > 1.0));
        assert_eq!(i.model().read.loads(), 1);
        i.reset().unwrap();
        assert_eq!(serialised(&i), serialised(&instance()));
        assert!(i.model().policy.is_none());
        assert_eq!(run(&mut i, None).unwrap(), first);
        assert_eq!(i.model().read.loads(), 1, "read again though unchanged");

        // a copy elsewhere: another path, read
        let dir =
            std::env::temp_dir().join(format!("yawguard-policy-reset-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for f in ["policy.json", "policy.safetensors"] {
            std::fs::copy(resources().join(f), dir.join(f)).unwrap();
        }
        let json = dir.join("policy.json");
        i.reset().unwrap();
        assert_eq!(run(&mut i, Some(&json)).unwrap(), first);
        assert_eq!(i.model().read.loads(), 2);

        // policy.json rewritten in place after the reset: the pressure range halved
        i.reset().unwrap();
        let text = std::fs::read_to_string(&json).unwrap();
        let mut spec: serde_json::Value = serde_json::from_str(&text).unwrap();
        for a in spec["action"].as_array_mut().unwrap() {
            a["high"] = serde_json::json!(a["high"].as_f64().unwrap() * 0.5);
        }
        std::fs::write(&json, serde_json::to_string(&spec).unwrap()).unwrap();
        let halved = run(&mut i, Some(&json)).unwrap();
        assert_eq!(i.model().read.loads(), 3);
        assert_ne!(halved, first);
        assert_eq!(halved, run(&mut instance(), Some(&json)).unwrap());

        // only the weights changed (the lowest byte of the last value) before the reset
        let w = dir.join("policy.safetensors");
        let mut bytes = std::fs::read(&w).unwrap();
        let n = bytes.len();
        bytes[n - 8] ^= 0x5a;
        std::fs::write(&w, &bytes).unwrap();
        i.reset().unwrap();
        let got = run(&mut i, Some(&json)).unwrap();
        assert_eq!(i.model().read.loads(), 4);
        assert_eq!(got, run(&mut instance(), Some(&json)).unwrap());

        // the weights removed: the error a fresh instance gives, not the kept policy
        std::fs::remove_file(&w).unwrap();
        i.reset().unwrap();
        let e = run(&mut i, Some(&json)).unwrap_err();
        assert!(e.contains("policy.safetensors"), "{e}");
        assert_eq!(e, run(&mut instance(), Some(&json)).unwrap_err());

        // and back to the packaged policy
        i.reset().unwrap();
        assert_eq!(run(&mut i, None).unwrap(), first);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
