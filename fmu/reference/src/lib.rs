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
    /// The simulator; none before the first initialisation (where it starts, the
    /// straight-running equilibrium, depends on the parameters and `vx0` set before it, so it
    /// is solved there and not at instantiation).
    vehicle: Option<ReferenceVehicle>,
    /// The vehicle at the start equilibrium of the last initialisation, with what it was
    /// solved for: an initialisation with the same parameters and `vx0` (the export layer
    /// runs `initialize` before reads in initialisation mode and again at its end; a
    /// parameter sweep runs the next initialisation after fmi2Reset, which keeps it) starts
    /// from a copy of it instead of solving the equilibrium again. Not serialised.
    start: Option<Start>,
    params: RefParams,
    input: Input<f64>,
    out: RefOutputs,
    vx0: f64,
    /// How many times this instance solved the start equilibrium, fmi2Reset included (for
    /// the tests).
    solves: u32,
}

/// A vehicle at its start equilibrium and what that equilibrium was solved for.
#[derive(Debug, Clone)]
struct Start {
    params: RefParams,
    vx0: f64,
    vehicle: ReferenceVehicle,
}

impl Start {
    /// Solved for exactly these values (bit for bit: a changed parameter solves again).
    fn is_for(&self, params: &RefParams, vx0: f64) -> bool {
        self.vx0.to_bits() == vx0.to_bits()
            && self
                .params
                .v
                .iter()
                .zip(&params.v)
                .all(|(a, b)| a.to_bits() == b.to_bits())
    }
}

/// The serialised form of [`Reference`]: what determines it; outputs are recomputed.
#[derive(Serialize, Deserialize)]
struct Saved {
    vehicle: Option<SavedReference>,
    params: Vec<f64>,
    input: [f64; NU],
    vx0: f64,
}

impl From<Reference> for Saved {
    fn from(r: Reference) -> Self {
        Saved {
            vehicle: r.vehicle.as_ref().map(ReferenceVehicle::save),
            params: r.params.v.to_vec(),
            input: r.input.to_array(),
            vx0: r.vx0,
        }
    }
}

impl From<Saved> for Reference {
    fn from(s: Saved) -> Self {
        let vehicle = s.vehicle.as_ref().map(ReferenceVehicle::restore);
        let mut params = RefParams::escort();
        for (d, v) in params.v.iter_mut().zip(&s.params) {
            *d = *v;
        }
        let out = vehicle
            .as_ref()
            .map(ReferenceVehicle::outputs)
            .unwrap_or_default();
        Reference {
            vehicle,
            start: None,
            params,
            input: Input::from_array(&s.input),
            out,
            vx0: s.vx0,
            solves: 0,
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
    /// The vehicle at the start equilibrium for the current parameters and `vx0` at
    /// `start_time`, solved only if the last one was for other values.
    fn vehicle_at_start(&mut self, start_time: f64) -> ReferenceVehicle {
        let reuse = self
            .start
            .as_ref()
            .filter(|s| s.is_for(&self.params, self.vx0));
        let mut vehicle = match reuse {
            Some(s) => s.vehicle.clone(),
            None => {
                let v = ReferenceVehicle::straight(self.params, self.vx0, start_time);
                self.solves += 1;
                self.start = Some(Start {
                    params: self.params,
                    vx0: self.vx0,
                    vehicle: v.clone(),
                });
                v
            }
        };
        vehicle.time = start_time;
        vehicle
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
                if let Some(v) = m.vehicle.as_mut() {
                    v.set_params(m.params);
                }
            },
        ));
        vars
    }

    fn instantiate(_ctx: &Context) -> Result<Self, String> {
        // no vehicle yet: its start depends on the parameters and vx0 still to be set
        Ok(Reference {
            vehicle: None,
            start: None,
            params: RefParams::escort(),
            input: Input::default(),
            out: RefOutputs::default(),
            vx0: 0.0,
            solves: 0,
        })
    }

    /// A fresh model that keeps the start equilibrium of the last initialisation: it is used
    /// only for the parameters and `vx0` it was solved for (bit for bit), and a vehicle at
    /// that equilibrium does not depend on anything else (the start time is set on the copy).
    fn reinstantiate(&mut self, ctx: &Context) -> Result<Self, String> {
        let mut m = Self::instantiate(ctx)?;
        m.start = self.start.take();
        m.solves = self.solves;
        Ok(m)
    }

    fn initialize(&mut self, _log: &Log, start_time: f64) -> Result<(), String> {
        let mut vehicle = self.vehicle_at_start(start_time);
        // the inputs set before initialisation are the held inputs at the start
        vehicle.hold_input(&self.input);
        vehicle.outputs_into(&mut self.out);
        self.vehicle = Some(vehicle);
        Ok(())
    }

    fn do_step(&mut self, _log: &Log, _t: f64, h: f64) -> Result<StepOutcome, String> {
        let Some(vehicle) = self.vehicle.as_mut() else {
            return Err("fmi2DoStep before initialisation".into());
        };
        let u = self.input;
        vehicle.step(&u, h);
        if vehicle.state.iter().any(|v| !v.is_finite()) {
            return Err(format!(
                "the reference vehicle's state is not finite at t = {} s",
                vehicle.time
            ));
        }
        vehicle.outputs_into(&mut self.out);
        Ok(StepOutcome::Done)
    }
}

/// Name of the vehicle of the default parameter set (for the documentation).
pub const VEHICLE: &str = REF_VEHICLE;

/// Largest internal step of the model \[s\].
pub const INTERNAL_STEP: f64 = MAX_SUBSTEP;

export_fmu!(Reference);

#[cfg(test)]
mod tests {
    use super::*;
    use fmu_export::instance::Instance;

    fn vr(name: &str) -> u32 {
        fmu_export::testing::value_reference::<Reference>(name)
    }

    fn instance() -> Instance<Reference> {
        fmu_export::testing::instance("reference", None)
    }

    /// The start equilibrium as solved from scratch for `params` and `vx0`.
    fn fresh_state(params: RefParams, vx0: f64) -> Vec<f64> {
        let mut v = ReferenceVehicle::new(RefParams::escort());
        v.set_params(params);
        v.reset_straight(vx0, 0.0);
        v.state.to_vec()
    }

    fn state(i: &Instance<Reference>) -> Vec<f64> {
        i.model().vehicle.as_ref().unwrap().state.to_vec()
    }

    /// Instantiation solves nothing, a run through initialisation mode the way the master
    /// does it (outputs read, inputs set, outputs read again, exit) solves the equilibrium
    /// once, and a changed parameter or vx0 solves it again; every start is the one a fresh
    /// solve gives, bit for bit.
    #[test]
    fn equilibrium_solved_once_per_initialisation_and_again_on_a_change() {
        let mut i = instance();
        assert_eq!(i.model().solves, 0);
        assert!(i.model().vehicle.is_none());
        let (vx0, mass, swa, yaw) = (
            vr("vx0"),
            vr("sprung_mass"),
            vr("steering_wheel_angle"),
            vr("yaw_rate"),
        );
        i.setup_experiment(0.0, Some(1.0)).unwrap();
        i.enter_initialization_mode().unwrap();
        i.set_real(&[vx0], &[22.0]).unwrap();
        let mut y = [0.0];
        i.get_real(&[yaw], &mut y).unwrap();
        i.set_real(&[swa], &[0.3]).unwrap();
        i.get_real(&[yaw], &mut y).unwrap();
        i.exit_initialization_mode().unwrap();
        assert_eq!(i.model().solves, 1);
        assert_eq!(state(&i), fresh_state(RefParams::escort(), 22.0));
        assert_eq!(
            i.model().vehicle.as_ref().unwrap().input(),
            &i.model().input
        );

        // a changed parameter is honoured: solved again, for the new value
        i.reset().unwrap();
        i.setup_experiment(0.0, Some(1.0)).unwrap();
        i.enter_initialization_mode().unwrap();
        i.set_real(&[vx0], &[22.0]).unwrap();
        i.get_real(&[yaw], &mut y).unwrap();
        assert_eq!(i.model().solves, 1);
        let mut p = RefParams::escort();
        let m = p.v[RefParams::index_of("sprung_mass").unwrap()] * 1.2;
        p.set_by_name("sprung_mass", m).unwrap();
        i.set_real(&[mass], &[m]).unwrap();
        i.get_real(&[yaw], &mut y).unwrap();
        assert_eq!(i.model().solves, 2);
        assert_eq!(state(&i), fresh_state(p, 22.0));
        i.set_real(&[vx0], &[25.0]).unwrap();
        i.exit_initialization_mode().unwrap();
        assert_eq!(i.model().solves, 3);
        assert_eq!(state(&i), fresh_state(p, 25.0));
        i.do_step(0.0, 0.001).unwrap();
    }

    /// The Real outputs' value references.
    fn outputs() -> Vec<u32> {
        Reference::variables()
            .iter()
            .filter(|v| {
                v.desc.causality == fmu_export::modeldesc::Causality::Output
                    && v.base_type() == fmu_export::table::BaseType::Real
            })
            .map(|v| v.desc.value_reference)
            .collect()
    }

    /// A short run as a sweep makes it: `sets` in initialisation mode, outputs read there,
    /// 0.1 s at 1 ms steering and braking from 10 ms on, every output read at every step;
    /// the outputs' bits and the serialised state at the end.
    fn run(i: &mut Instance<Reference>, sets: &[(&str, f64)]) -> (Vec<u64>, Vec<u8>) {
        let outs = outputs();
        let mut y = vec![0.0; outs.len()];
        let mut bits = Vec::new();
        i.setup_experiment(0.0, Some(0.1)).unwrap();
        i.enter_initialization_mode().unwrap();
        for (name, x) in sets {
            i.set_real(&[vr(name)], &[*x]).unwrap();
        }
        i.get_real(&outs, &mut y).unwrap();
        i.exit_initialization_mode().unwrap();
        for k in 0..100 {
            if k == 10 {
                let u = [vr("steering_wheel_angle"), vr("brake_pressure_fl")];
                i.set_real(&u, &[1.5, 30.0]).unwrap();
            }
            i.do_step(k as f64 * 0.001, 0.001).unwrap();
            i.get_real(&outs, &mut y).unwrap();
            bits.extend(y.iter().map(|x| x.to_bits()));
        }
        i.terminate().unwrap();
        let state = i.serialize(&i.snapshot().unwrap()).unwrap();
        (bits, state)
    }

    fn serialised(i: &Instance<Reference>) -> Vec<u8> {
        fmu_export::testing::serialised(i)
    }

    /// fmi2Reset keeps the start equilibrium: the instance is then a fresh one (the same
    /// serialised state), a rerun with the same parameters and vx0 solves nothing and gives
    /// a fresh instance's outputs bit for bit, and a changed parameter or vx0 (set after the
    /// reset, or changed as a tunable while running before it) is solved for again.
    #[test]
    fn reset_keeps_the_equilibrium_and_runs_as_a_fresh_instance() {
        let sets = [("vx0", 22.0)];
        let mut i = instance();
        let first = run(&mut i, &sets);
        assert_eq!(i.model().solves, 1);
        i.reset().unwrap();
        assert_eq!(serialised(&i), serialised(&instance()));
        assert!(i.model().vehicle.is_none());
        assert_eq!(run(&mut i, &sets), first);
        assert_eq!(i.model().solves, 1, "the same parameters solved again");
        let mut fresh = instance();
        assert_eq!(run(&mut fresh, &sets), first);

        // a changed parameter: solved again, the fresh instance's run
        let m = RefParams::escort().v[RefParams::index_of("sprung_mass").unwrap()] * 1.2;
        let heavier = [("vx0", 22.0), ("sprung_mass", m)];
        i.reset().unwrap();
        let got = run(&mut i, &heavier);
        assert_eq!(i.model().solves, 2);
        assert_ne!(got, first);
        assert_eq!(got, run(&mut instance(), &heavier));
        // back to the start values: the kept equilibrium is the heavier car's, so solved
        i.reset().unwrap();
        assert_eq!(run(&mut i, &sets), first);
        assert_eq!(i.model().solves, 3);
        // another vx0
        i.reset().unwrap();
        let faster = [("vx0", 25.0)];
        assert_eq!(run(&mut i, &faster), run(&mut instance(), &faster));
        assert_eq!(i.model().solves, 4);

        // a tunable parameter changed while running, then reset: the start values are back
        // and the kept equilibrium (for them) is used
        let tunable = Reference::variables()
            .into_iter()
            .find(|v| {
                v.desc.causality == fmu_export::modeldesc::Causality::Parameter
                    && v.desc.variability == fmu_export::modeldesc::Variability::Tunable
            })
            .map(|v| (v.desc.name, v.desc.value_reference));
        if let Some((name, tvr)) = tunable {
            i.reset().unwrap();
            i.setup_experiment(0.0, None).unwrap();
            i.enter_initialization_mode().unwrap();
            i.set_real(&[vr("vx0")], &[22.0]).unwrap();
            i.exit_initialization_mode().unwrap();
            assert_eq!(i.model().solves, 5);
            let mut x = [0.0];
            i.get_real(&[tvr], &mut x).unwrap();
            i.set_real(&[tvr], &[x[0] * 0.9]).unwrap();
            i.do_step(0.0, 0.001).unwrap();
            i.reset().unwrap();
            assert_eq!(serialised(&i), serialised(&instance()), "{name}");
            assert_eq!(run(&mut i, &sets), first, "{name}");
            assert_eq!(i.model().solves, 5, "{name}");
        }
    }

    /// A state serialised before initialisation (no vehicle yet) and after reads back as
    /// the same state.
    #[test]
    fn serialised_state_round_trips_before_and_after_initialisation() {
        let mut i = instance();
        let bytes = i.serialize(&i.snapshot().unwrap()).unwrap();
        let s = i.deserialize(&bytes).unwrap();
        i.restore(&s).unwrap();
        assert!(i.model().vehicle.is_none());
        i.setup_experiment(0.0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        i.set_real(&[vr("vx0")], &[20.0]).unwrap();
        i.exit_initialization_mode().unwrap();
        i.do_step(0.0, 0.001).unwrap();
        let before = state(&i);
        let bytes = i.serialize(&i.snapshot().unwrap()).unwrap();
        i.do_step(0.001, 0.001).unwrap();
        let s = i.deserialize(&bytes).unwrap();
        i.restore(&s).unwrap();
        assert_eq!(state(&i), before);
    }
}
