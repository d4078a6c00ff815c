//! FMU `reference`: adapts the reference vehicle of [`dynamics::reference`] (the
//! higher-fidelity stand-in for CarSim, issue 6) to FMI 2.0 Co-Simulation with the plant
//! interface of CONVENTIONS.md: the same inputs as `plant7` (so it drops in where plant7
//! sits), the same `vx0` and `mu` parameters, the plant outputs plus roll, pitch, their rates
//! and the wheel pressures after the hydraulics. Every parameter of
//! `dynamics::reference::REF_PARAM_INFO` is an FMI parameter (name, unit, bounds, source in the
//! description). No physics lives here.

use dynamics::reference::{RefOutputs, RefParams, ReferenceVehicle, SavedReference};
use dynamics::reference::{MAX_SUBSTEP, REF_PARAM_INFO, REF_VEHICLE};
use dynamics::{Input, NU};
use fmu_export::modeldesc::DefaultExperiment;
use fmu_export::{export_fmu, Context, FmuModel, Log, ModelInfo, StepOutcome, Variable};
use plant_interface::{
    input_variables, output_variables, parameter_variables, vx0_variable, Output, ParamRow,
    ScalarOut, WheelOut,
};
use serde::{Deserialize, Serialize};

/// The plant: the simulator, the parameters and inputs as last set, the outputs of the last
/// evaluation.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(into = "Saved", from = "Saved")]
pub struct Reference {
    vehicle: ReferenceVehicle,
    params: RefParams,
    input: Input<f64>,
    out: RefOutputs,
    vx0: f64,
}

/// The serialised form of [`Reference`]: what determines it; outputs are recomputed.
#[derive(Serialize, Deserialize)]
struct Saved {
    vehicle: SavedReference,
    params: Vec<f64>,
    input: [f64; NU],
    vx0: f64,
}

impl From<Reference> for Saved {
    fn from(r: Reference) -> Self {
        Saved {
            vehicle: r.vehicle.save(),
            params: r.params.v.to_vec(),
            input: r.input.to_array(),
            vx0: r.vx0,
        }
    }
}

impl From<Saved> for Reference {
    fn from(s: Saved) -> Self {
        let vehicle = ReferenceVehicle::restore(&s.vehicle);
        let mut params = RefParams::escort();
        for (d, v) in params.v.iter_mut().zip(&s.params) {
            *d = *v;
        }
        let out = vehicle.outputs();
        Reference {
            vehicle,
            params,
            input: Input::from_array(&s.input),
            out,
            vx0: s.vx0,
        }
    }
}

/// What the reference model means by some of the plant interface's outputs.
const NOTES: &[(Output, &str)] = &[
    (Output::Vx, "the yaw frame, without roll and pitch"),
    (Output::Vy, "the yaw frame, without roll and pitch"),
    (Output::Ax, "yaw frame, no gravity"),
    (Output::Ay, "yaw frame, no gravity"),
    (Output::SlipRatio, "(omega R_e - v_x) / max(|v_x|, v_low)"),
    (Output::SlipAngle, "atan(v_y / max(|v_x|, v_low))"),
    (Output::Fz, "from the tyre deflection"),
    (
        Output::BrakePressureActual,
        "after the hydraulics (dead time and lag)",
    ),
    (Output::RoadWheelAngle, "kinematic plus compliance"),
];

/// The reference plant's outputs beyond the plant interface: body motion and aero.
const EXTRA_SCALARS: &[ScalarOut<RefOutputs>] = &[
    (
        "roll",
        "rad",
        "Roll angle of the sprung mass, left side up positive (positive in a left turn)",
        |o| o.roll,
    ),
    (
        "pitch",
        "rad",
        "Pitch angle of the sprung mass, nose down positive (positive when braking)",
        |o| o.pitch,
    ),
    ("roll_rate", "rad/s", "Roll rate of the sprung mass", |o| {
        o.roll_rate
    }),
    (
        "pitch_rate",
        "rad/s",
        "Pitch rate of the sprung mass",
        |o| o.pitch_rate,
    ),
    (
        "heave",
        "m",
        "Heave of the sprung-mass CG from its static position, up positive",
        |o| o.heave,
    ),
    ("aero_drag", "N", "Aerodynamic drag force", |o| o.aero_drag),
    (
        "aero_lift_front",
        "N",
        "Aerodynamic lift on the front axle, up positive",
        |o| o.aero_lift[0],
    ),
    (
        "aero_lift_rear",
        "N",
        "Aerodynamic lift on the rear axle, up positive",
        |o| o.aero_lift[1],
    ),
];

/// The reference plant's per-wheel outputs beyond the plant interface.
const EXTRA_WHEELS: &[WheelOut<RefOutputs>] = &[
    (
        "tyre_slip_ratio",
        "1",
        "Lagged (relaxation-length) slip ratio the tyre force follows",
        |o, i| o.tyre_slip_ratio[i],
    ),
    (
        "tyre_slip_angle",
        "rad",
        "Lagged (relaxation-length) slip angle the tyre force follows",
        |o, i| o.tyre_slip_angle[i],
    ),
    (
        "camber",
        "rad",
        "Camber angle, top of the wheel outward positive",
        |o, i| o.camber[i],
    ),
    (
        "suspension_compression",
        "m",
        "Suspension compression from static",
        |o, i| o.suspension_compression[i],
    ),
    (
        "rolling_radius",
        "m",
        "Effective rolling radius (load dependent)",
        |o, i| o.rolling_radius[i],
    ),
];

impl Reference {
    fn evaluate(&mut self) {
        self.vehicle.outputs_into(&mut self.out);
    }
}

impl FmuModel for Reference {
    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "reference",
            model_identifier: "reference",
            description:
                "Reference vehicle, the higher-fidelity stand-in for CarSim: 14-DOF class \
                          double-track model (sprung mass with heave, roll and pitch on springs, \
                          dampers and anti-roll bars; four unsprung masses; four wheel spins), \
                          full PAC2002 Magic Formula on relaxation-length slips, brake \
                          hydraulics (40 ms dead time, 30 ms lag), steering compliance, drag and \
                          lift; internal steps of at most 0.5 ms. Vehicle: Ford Escort (Allen et \
                          al. 1992 via CommonRoad parameters_vehicle1) with the MSC PAC2002 \
                          sample tyre. Same inputs and vx0/mu parameters as plant7.",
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
            "Wheel brake pressure command (enters the hydraulics: dead time, then lag)",
        );
        vars.push(vx0_variable(
            |m: &Self| m.vx0,
            |m, v| m.vx0 = v,
            "Initial speed: straight running in the quasi-static equilibrium for that speed \
             (suspension, wheel spins, slips)",
        ));
        vars.extend(output_variables(
            |m: &Self| &m.out,
            NOTES,
            EXTRA_SCALARS,
            EXTRA_WHEELS,
        ));
        vars.extend(parameter_variables(
            REF_PARAM_INFO.iter().map(ParamRow::from),
            |m: &Self, i| m.params.v[i],
            |m, i, x| {
                m.params.v[i] = x;
                // a tunable parameter changed while running takes effect at once
                m.vehicle.set_params(m.params);
            },
        ));
        vars
    }

    fn instantiate(_ctx: &Context) -> Result<Self, String> {
        let params = RefParams::escort();
        let vehicle = ReferenceVehicle::new(params);
        let out = vehicle.outputs();
        Ok(Reference {
            vehicle,
            params,
            input: Input::default(),
            out,
            vx0: 0.0,
        })
    }

    fn initialize(&mut self, _log: &Log, start_time: f64) -> Result<(), String> {
        self.vehicle.set_params(self.params);
        self.vehicle.reset_straight(self.vx0, start_time);
        // the inputs set before initialisation are the held inputs at the start
        let u = self.input;
        self.vehicle.hold_input(&u);
        self.evaluate();
        Ok(())
    }

    fn do_step(&mut self, _log: &Log, _t: f64, h: f64) -> Result<StepOutcome, String> {
        let u = self.input;
        self.vehicle.step(&u, h);
        if self.vehicle.state.iter().any(|v| !v.is_finite()) {
            return Err(format!(
                "the reference vehicle's state is not finite at t = {} s",
                self.vehicle.time
            ));
        }
        self.evaluate();
        Ok(StepOutcome::Done)
    }
}

/// Name of the vehicle of the default parameter set (for the documentation).
pub const VEHICLE: &str = REF_VEHICLE;

/// Largest internal step of the model \[s\].
pub const INTERNAL_STEP: f64 = MAX_SUBSTEP;

export_fmu!(Reference);
