//! FMU `target_yaw_rate`: adapts [`control::target::TargetYawRate`] to FMI 2.0 Co-Simulation.
//! Inputs steering_wheel_angle and vx; parameters of the single-track target; output
//! yaw_rate_target. No algorithm lives here.

use control::target::{TargetParams, TargetYawRate};
use fmu_export::modeldesc::DefaultExperiment;
use fmu_export::{export_fmu, Context, FmuModel, Log, ModelInfo, StepOutcome, Variable};
use serde::{Deserialize, Serialize};

/// The FMU's model: the generator and its held inputs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TargetFmu {
    target: TargetYawRate,
    steering_wheel_angle: f64,
    vx: f64,
}

impl FmuModel for TargetFmu {
    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "target_yaw_rate",
            model_identifier: "target_yaw_rate",
            description: "Target yaw rate for yaw-stability control: steady-state single-track \
                          yaw gain with understeer gradient, friction-limited to \
                          k_mu*mu*g/|vx|, through a first-order lag (Rajamani 8.5).",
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

    fn variables() -> Vec<Variable<Self>> {
        let d = TargetParams::default();
        vec![
            Variable::real("steering_wheel_angle", 1, |m: &Self| m.steering_wheel_angle)
                .set_real(|m, v| m.steering_wheel_angle = v)
                .input(0.0.into())
                .signal_range()
                .unit("rad")
                .display_unit("deg")
                .describe("Driver steering-wheel angle, positive to the left"),
            Variable::real("vx", 2, |m: &Self| m.vx)
                .set_real(|m, v| m.vx = v)
                .input(0.0.into())
                .signal_range()
                .unit("m/s")
                .display_unit("km/h")
                .describe("Longitudinal velocity of the centre of gravity, body frame"),
            Variable::real("steering_ratio", 10, |m: &Self| {
                m.target.params.steering_ratio
            })
            .set_real(|m, v| m.target.params.steering_ratio = v)
            .parameter(d.steering_ratio.into())
            .unit("1")
            .range(1.0, 50.0)
            .describe("Steering-wheel angle over road-wheel angle"),
            Variable::real("wheelbase", 11, |m: &Self| m.target.params.wheelbase)
                .set_real(|m, v| m.target.params.wheelbase = v)
                .parameter(d.wheelbase.into())
                .unit("m")
                .range(0.5, 10.0)
                .describe("Wheelbase L = lf + lr"),
            Variable::real("understeer_gradient", 12, |m: &Self| {
                m.target.params.understeer_gradient
            })
            .set_real(|m, v| m.target.params.understeer_gradient = v)
            .parameter(d.understeer_gradient.into())
            .unit("s2/m")
            .range(0.0, 0.1)
            .describe("Understeer gradient K_us of the reference behaviour (>= 0)"),
            Variable::real("mu", 13, |m: &Self| m.target.params.mu)
                .set_real(|m, v| m.target.params.mu = v)
                .parameter(d.mu.into())
                .tunable()
                .unit("1")
                .range(0.05, 1.5)
                .describe("Road friction coefficient used by the friction limit"),
            Variable::real("friction_factor", 14, |m: &Self| {
                m.target.params.friction_factor
            })
            .set_real(|m, v| m.target.params.friction_factor = v)
            .parameter(d.friction_factor.into())
            .unit("1")
            .range(0.1, 1.0)
            .describe("Share k_mu of the friction limit mu*g/|vx| the target may use"),
            Variable::real("lag_time_constant", 15, |m: &Self| {
                m.target.params.lag_time_constant
            })
            .set_real(|m, v| m.target.params.lag_time_constant = v)
            .parameter(d.lag_time_constant.into())
            .unit("s")
            .range(0.0, 10.0)
            .describe("Time constant of the first-order lag; 0 gives the steady state directly"),
            Variable::real("yaw_rate_target", 20, |m: &Self| m.target.yaw_rate_target)
                .output()
                .unit("rad/s")
                .display_unit("deg/s")
                .describe("Target yaw rate, positive to the left"),
        ]
    }

    fn instantiate(_ctx: &Context) -> Result<Self, String> {
        Ok(TargetFmu {
            target: TargetYawRate::new(TargetParams::default()),
            steering_wheel_angle: 0.0,
            vx: 0.0,
        })
    }

    fn initialize(&mut self, _log: &Log, _start_time: f64) -> Result<(), String> {
        self.target
            .reset_to_steady_state(self.steering_wheel_angle, self.vx);
        Ok(())
    }

    fn do_step(&mut self, _log: &Log, _t: f64, h: f64) -> Result<StepOutcome, String> {
        self.target.step(self.steering_wheel_angle, self.vx, h);
        Ok(StepOutcome::Done)
    }
}

export_fmu!(TargetFmu);
