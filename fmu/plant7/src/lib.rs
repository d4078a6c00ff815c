//! FMU `plant7`: adapts the 7-DOF double-track model of [`dynamics`] to FMI 2.0
//! Co-Simulation with the plant interface of CONVENTIONS.md. Every model parameter of
//! `dynamics::PARAM_INFO` is an FMI parameter (name, unit, bounds, description from there);
//! `vx0` sets the initial speed. No physics lives here.
//!
//! The brake line (`dynamics::brake`: the hydraulics' dead time and lag, parameters
//! `brake_lag`, `brake_dead_time`) sits in front of Vehicle7's brake input and is stepped on
//! the internal step; with both 0 (the default) it is bypassed and the pressure at the wheel
//! is the command, as before the line existed.

use dynamics::{BrakeLine, Input, Outputs, Params, State, NU, NX, PARAM_INFO};
use fmu_export::modeldesc::DefaultExperiment;
use fmu_export::{export_fmu, Context, FmuModel, Log, ModelInfo, StepOutcome, Variable};
use plant_interface::{
    input_variables, output_variables, parameter_variables, vx0_variable, Output, ParamRow,
    ScalarOut, VR_CALCULATED,
};
use serde::{Deserialize, Serialize};

/// Largest internal integration step \[s\]: a longer communication step is split evenly
/// ([`dynamics::step_substeps`]).
pub const MAX_INTERNAL_STEP: f64 = dynamics::DEFAULT_STEP;

/// The plant: parameters, state, held inputs and the outputs of the last evaluation.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(into = "Saved", from = "Saved")]
pub struct Plant7 {
    params: Params<f64>,
    state: State<f64>,
    input: Input<f64>,
    out: Outputs<f64>,
    vx0: f64,
    /// The brake line between the commands (`input`) and the wheels.
    brake: BrakeLine<f64>,
    /// Linear handling of the parameter set (calculated parameters), set at initialisation.
    lin: dynamics::LinearHandling,
}

/// The serialised form of [`Plant7`]: what determines it; outputs are recomputed.
#[derive(Serialize, Deserialize)]
struct Saved {
    params: Vec<f64>,
    state: [f64; NX],
    input: [f64; NU],
    vx0: f64,
    #[serde(default)]
    brake: Option<BrakeLine<f64>>,
}

impl From<Plant7> for Saved {
    fn from(p: Plant7) -> Self {
        Saved {
            params: p.params.v.to_vec(),
            state: p.state.to_array(),
            input: p.input.to_array(),
            vx0: p.vx0,
            brake: Some(p.brake),
        }
    }
}

impl From<Saved> for Plant7 {
    fn from(s: Saved) -> Self {
        let mut params = Params::defaults();
        for (d, v) in params.v.iter_mut().zip(s.params) {
            *d = v;
        }
        let state = State::from_array(&s.state);
        let input = Input::from_array(&s.input);
        let brake = s
            .brake
            .unwrap_or_else(|| BrakeLine::from_params(&params, MAX_INTERNAL_STEP));
        let mut plant = Plant7 {
            lin: dynamics::linear_handling(&params),
            out: dynamics::outputs(&params, &state, &input),
            params,
            state,
            input,
            vx0: s.vx0,
            brake,
        };
        plant.evaluate();
        plant
    }
}

/// Plant7's outputs beyond the plant interface: aerodynamic loads.
const EXTRA_SCALARS: &[ScalarOut<Outputs<f64>>] = &[
    ("aero_fx", "N", "Aerodynamic force along body x", |o| {
        o.aero_fx
    }),
    ("aero_fy", "N", "Aerodynamic force along body y", |o| {
        o.aero_fy
    }),
    ("aero_mz", "N.m", "Aerodynamic yaw moment", |o| o.aero_mz),
];

impl Plant7 {
    /// The outputs at the current state, with the pressures at the wheels now (the commands
    /// when the brake line is off).
    fn evaluate(&mut self) {
        let mut u = self.input;
        if !self.brake.is_off() {
            u.brake_pressure = self.brake.pressure();
        }
        self.out = dynamics::outputs(&self.params, &self.state, &u);
    }
}

impl FmuModel for Plant7 {
    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "plant7",
            model_identifier: "plant7",
            description: "Differentiable 7-DOF double-track vehicle (vx, vy, yaw rate, four wheel \
                          spins; pose) with Pacejka Magic Formula tyres, quasi-static load \
                          transfer, aero, steering and brakes. Default vehicle: BMW 320i \
                          (CommonRoad parameters_vehicle2) with the Pacejka 2006 Table A3.1 tyre.",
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
        let mut vars = input_variables(
            |m: &Self| &m.input,
            |m: &mut Self| &mut m.input,
            "Wheel brake pressure command",
        );
        vars.push(vx0_variable(
            |m: &Self| m.vx0,
            |m, v| m.vx0 = v,
            "Initial speed: straight running, wheels free rolling",
        ));
        vars.extend(output_variables(
            |m: &Self| &m.out,
            &[(
                Output::BrakePressureActual,
                "after the brake line (dead time brake_dead_time, lag brake_lag); the command \
                 when both are 0",
            )],
            EXTRA_SCALARS,
            &[],
        ));
        type LinGet = fn(&dynamics::LinearHandling) -> f64;
        let calculated: [(&str, &str, &str, LinGet); 4] = [
            ("cornering_stiffness_front", "N/rad", "Front axle cornering stiffness at the static loads (both tyres, with compliance steer)", |l| l.cf),
            ("cornering_stiffness_rear", "N/rad", "Rear axle cornering stiffness at the static loads (both tyres)", |l| l.cr),
            ("understeer_gradient", "s2/m", "Understeer gradient of the linear single-track model at the static loads, including the tyres' pneumatic trails (dynamics::linear_handling)", |l| l.understeer_gradient),
            ("wheelbase", "m", "Wheelbase L = lf + lr", |l| l.wheelbase),
        ];
        for (k, (name, unit, desc, get)) in calculated.into_iter().enumerate() {
            vars.push(
                Variable::real(name, VR_CALCULATED + k as u32, move |m: &Self| get(&m.lin))
                    .calculated_parameter()
                    .unit(unit)
                    .describe(desc),
            );
        }
        vars.extend(parameter_variables(
            PARAM_INFO.iter().map(ParamRow::from),
            |m: &Self, i| m.params.v[i],
            |m, i, x| m.params.v[i] = x,
        ));
        vars
    }

    fn instantiate(_ctx: &Context) -> Result<Self, String> {
        let params = Params::defaults();
        let state = State::straight(&params, 0.0);
        let input = Input::default();
        let out = dynamics::outputs(&params, &state, &input);
        Ok(Plant7 {
            lin: dynamics::linear_handling(&params),
            params,
            state,
            input,
            out,
            vx0: 0.0,
            brake: BrakeLine::from_params(&params, MAX_INTERNAL_STEP),
        })
    }

    fn initialize(&mut self, _log: &Log, _start_time: f64) -> Result<(), String> {
        self.state = State::straight(&self.params, self.vx0);
        self.brake = BrakeLine::from_params(&self.params, MAX_INTERNAL_STEP);
        self.lin = dynamics::linear_handling(&self.params);
        self.evaluate();
        Ok(())
    }

    fn do_step(&mut self, _log: &Log, _t: f64, h: f64) -> Result<StepOutcome, String> {
        self.state = dynamics::step_substeps_braked(
            &self.params,
            &self.state,
            &self.input,
            &mut self.brake,
            h,
            MAX_INTERNAL_STEP,
        );
        self.evaluate();
        Ok(StepOutcome::Done)
    }
}

export_fmu!(Plant7);
