//! The plant interface of ../shared/CONVENTIONS.md as FMI variables, written once for every
//! plant FMU (`plant7`, `reference`, and any later plant): the inputs (steering-wheel angle,
//! four brake pressures, four drive torques) with their value references, the `vx0`
//! parameter, the outputs every plant publishes ([`OUTPUTS`], expanded per wheel) followed
//! by a plant's own extra outputs, and the model parameters from a parameter table. A plant
//! that uses these builders drops in wherever another one sits: same names and units, and
//! the same value references for the inputs and `vx0` (outputs are found by name).
//!
//! Only the wiring lives here; a plant adds a note where its model computes an interface
//! output in its own way (e.g. pressures after hydraulics), and its physics stays in
//! `dynamics`.

use dynamics::{Input, INPUT_NAMES, NU};
use fmu_export::Variable;

/// Wheel suffixes in the order FL, FR, RL, RR (CONVENTIONS.md).
pub const WHEELS: [&str; 4] = ["fl", "fr", "rl", "rr"];

/// Value reference of the first input (inputs follow in [`dynamics::INPUT_NAMES`] order).
pub const VR_INPUT: u32 = 1;
/// Value reference of `vx0`.
pub const VR_VX0: u32 = 50;
/// Value reference of the first output.
pub const VR_OUTPUT: u32 = 100;
/// Value reference of the first calculated parameter.
pub const VR_CALCULATED: u32 = 900;
/// Value reference of the first model parameter (parameter table order).
pub const VR_PARAM: u32 = 1000;

/// Largest brake pressure command \[bar\] the inputs accept (CONVENTIONS.md range).
pub const MAX_PRESSURE: f64 = 200.0;

/// The nine plant inputs, held by the model in an [`Input`] reached through `input` /
/// `input_mut`. `pressure_text` describes what the model does with a pressure command.
pub fn input_variables<M: 'static>(
    input: fn(&M) -> &Input<f64>,
    input_mut: fn(&mut M) -> &mut Input<f64>,
    pressure_text: &str,
) -> Vec<Variable<M>> {
    (0..NU)
        .map(|i| {
            let name = INPUT_NAMES[i];
            let v = Variable::real(name, VR_INPUT + i as u32, move |m: &M| {
                input(m).to_array()[i]
            })
            .set_real(move |m, x| {
                let u = input_mut(m);
                let mut a = u.to_array();
                a[i] = x;
                *u = Input::from_array(&a);
            })
            .input(0.0.into())
            .signal_range();
            if name == "steering_wheel_angle" {
                v.unit("rad")
                    .display_unit("deg")
                    .describe("Driver steering-wheel angle, positive to the left")
            } else if name.starts_with("brake_pressure_") {
                v.unit("bar")
                    .range(0.0, MAX_PRESSURE)
                    .describe(pressure_text)
            } else {
                v.unit("N.m")
                    .describe("Wheel drive torque (positive drives forward)")
            }
        })
        .collect()
}

/// The `vx0` parameter [m/s] (initial speed; default 80 km/h, range 0-100 m/s); `text` says
/// how the model starts at that speed.
pub fn vx0_variable<M: 'static>(
    get: fn(&M) -> f64,
    set: fn(&mut M, f64),
    text: &str,
) -> Variable<M> {
    Variable::real("vx0", VR_VX0, get)
        .set_real(set)
        .parameter((80.0 / 3.6).into())
        .unit("m/s")
        .display_unit("km/h")
        .range(0.0, 100.0)
        .describe(text)
}

/// An output of the plant interface (CONVENTIONS.md, "Outputs"): a scalar, a per-wheel
/// quantity (FL, FR, RL, RR) or the front road-wheel angles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Output {
    /// Longitudinal velocity of the CG \[m/s\].
    Vx,
    /// Lateral velocity of the CG \[m/s\].
    Vy,
    /// Longitudinal acceleration \[m/s^2\].
    Ax,
    /// Lateral acceleration \[m/s^2\].
    Ay,
    /// Yaw rate \[rad/s\].
    YawRate,
    /// Yaw angle \[rad\].
    Yaw,
    /// Ground-frame x \[m\].
    X,
    /// Ground-frame y \[m\].
    Y,
    /// Side slip angle \[rad\].
    Beta,
    /// Wheel spin, per wheel \[rad/s\].
    WheelSpeed,
    /// Longitudinal slip, per wheel \[1\].
    SlipRatio,
    /// Slip angle, per wheel \[rad\].
    SlipAngle,
    /// Normal load, per wheel \[N\].
    Fz,
    /// Pressure at the wheel, per wheel \[bar\].
    BrakePressureActual,
    /// Brake torque, per wheel \[N.m\].
    BrakeTorque,
    /// Tyre longitudinal force, per wheel \[N\].
    TyreFx,
    /// Tyre lateral force, per wheel \[N\].
    TyreFy,
    /// Tyre aligning moment, per wheel \[N.m\].
    TyreMz,
    /// Road-wheel angle, front left and front right \[rad\].
    RoadWheelAngle,
}

impl Output {
    /// How many variables the output expands to: 1, 4 (the wheels) or 2 (the front wheels).
    pub fn count(self) -> usize {
        use Output::*;
        match self {
            Vx | Vy | Ax | Ay | YawRate | Yaw | X | Y | Beta => 1,
            RoadWheelAngle => 2,
            _ => 4,
        }
    }
}

/// The interface outputs, written once: which, name (prefix for the per-wheel ones, the
/// wheel suffix is appended), unit, description. In value-reference order: the scalars
/// first, the per-wheel ones after a plant's extra scalars, the road-wheel angles last.
pub const OUTPUTS: [(Output, &str, &str, &str); 19] = [
    (
        Output::Vx,
        "vx",
        "m/s",
        "Longitudinal velocity of the CG, body frame",
    ),
    (
        Output::Vy,
        "vy",
        "m/s",
        "Lateral velocity of the CG, body frame",
    ),
    (
        Output::Ax,
        "ax",
        "m/s2",
        "Longitudinal acceleration of the CG as an IMU reads it",
    ),
    (
        Output::Ay,
        "ay",
        "m/s2",
        "Lateral acceleration of the CG as an IMU reads it",
    ),
    (
        Output::YawRate,
        "yaw_rate",
        "rad/s",
        "Yaw rate, positive to the left",
    ),
    (Output::Yaw, "yaw", "rad", "Yaw angle in the ground frame"),
    (Output::X, "x", "m", "CG position x in the ground frame"),
    (Output::Y, "y", "m", "CG position y in the ground frame"),
    (Output::Beta, "beta", "rad", "Side slip angle atan2(vy, vx)"),
    (
        Output::WheelSpeed,
        "wheel_speed",
        "rad/s",
        "Wheel spin speed",
    ),
    (
        Output::SlipRatio,
        "slip_ratio",
        "1",
        "Longitudinal slip ratio, braking negative",
    ),
    (
        Output::SlipAngle,
        "slip_angle",
        "rad",
        "Tyre slip angle (ISO)",
    ),
    (Output::Fz, "fz", "N", "Tyre normal load"),
    (
        Output::BrakePressureActual,
        "brake_pressure_actual",
        "bar",
        "Brake pressure at the wheel",
    ),
    (
        Output::BrakeTorque,
        "brake_torque",
        "N.m",
        "Brake torque at the wheel",
    ),
    (
        Output::TyreFx,
        "tyre_fx",
        "N",
        "Tyre longitudinal force, wheel axes",
    ),
    (
        Output::TyreFy,
        "tyre_fy",
        "N",
        "Tyre lateral force, wheel axes",
    ),
    (Output::TyreMz, "tyre_mz", "N.m", "Tyre aligning moment"),
    (
        Output::RoadWheelAngle,
        "road_wheel_angle",
        "rad",
        "Road-wheel angle",
    ),
];

/// A plant's output record, read by interface output and wheel index (0 for the scalars).
pub trait PlantOutputs: 'static {
    /// The value of `o` (of wheel `i` for the per-wheel outputs).
    fn get(&self, o: Output, i: usize) -> f64;
}

/// Implements [`PlantOutputs`] for an output record whose fields carry the interface's
/// names (`vx`, ..., `wheel_speed: [f64; 4]`, ..., `road_wheel_angle: [f64; 2]`).
macro_rules! plant_outputs_by_field {
    ($t:ty) => {
        impl PlantOutputs for $t {
            fn get(&self, o: Output, i: usize) -> f64 {
                match o {
                    Output::Vx => self.vx,
                    Output::Vy => self.vy,
                    Output::Ax => self.ax,
                    Output::Ay => self.ay,
                    Output::YawRate => self.yaw_rate,
                    Output::Yaw => self.yaw,
                    Output::X => self.x,
                    Output::Y => self.y,
                    Output::Beta => self.beta,
                    Output::WheelSpeed => self.wheel_speed[i],
                    Output::SlipRatio => self.slip_ratio[i],
                    Output::SlipAngle => self.slip_angle[i],
                    Output::Fz => self.fz[i],
                    Output::BrakePressureActual => self.brake_pressure_actual[i],
                    Output::BrakeTorque => self.brake_torque[i],
                    Output::TyreFx => self.tyre_fx[i],
                    Output::TyreFy => self.tyre_fy[i],
                    Output::TyreMz => self.tyre_mz[i],
                    Output::RoadWheelAngle => self.road_wheel_angle[i],
                }
            }
        }
    };
}

plant_outputs_by_field!(dynamics::Outputs<f64>);
plant_outputs_by_field!(dynamics::reference::RefOutputs);

/// A plant's extra scalar output: name, unit, description, accessor on its output record.
pub type ScalarOut<O> = (&'static str, &'static str, &'static str, fn(&O) -> f64);

/// A plant's extra per-wheel output: name prefix (the wheel suffix is appended), unit,
/// description, accessor by wheel index.
pub type WheelOut<O> = (
    &'static str,
    &'static str,
    &'static str,
    fn(&O, usize) -> f64,
);

/// The outputs, numbered from [`VR_OUTPUT`]: the interface's scalars, the plant's `scalars`,
/// the interface's per-wheel outputs, the plant's `wheels` (each for the four wheels), the
/// front road-wheel angles. `notes` adds, after a colon, what a plant's model means by an
/// interface output. Angles and angular rates get deg and deg/s display units.
pub fn output_variables<M: 'static, O: PlantOutputs>(
    out: fn(&M) -> &O,
    notes: &[(Output, &str)],
    scalars: &[ScalarOut<O>],
    wheels: &[WheelOut<O>],
) -> Vec<Variable<M>> {
    let note = |o: Output, base: &str| match notes.iter().find(|(n, _)| *n == o) {
        Some((_, note)) => format!("{base}: {note}"),
        None => base.to_string(),
    };
    let interface = |per_wheel: usize| OUTPUTS.iter().filter(move |(o, ..)| o.count() == per_wheel);
    let mut t = Builder {
        out,
        vr: VR_OUTPUT,
        vars: Vec::new(),
    };
    for &(o, name, unit, base) in interface(1) {
        t.push(name.into(), unit, note(o, base), true, move |r: &O| {
            r.get(o, 0)
        });
    }
    for &(name, unit, text, get) in scalars {
        t.push(name.into(), unit, text.into(), true, get);
    }
    for &(o, name, unit, base) in interface(4) {
        for (i, w) in WHEELS.iter().enumerate() {
            let text = format!("{}, {}", note(o, base), w.to_uppercase());
            t.push(format!("{name}_{w}"), unit, text, false, move |r: &O| {
                r.get(o, i)
            });
        }
    }
    for &(prefix, unit, text, get) in wheels {
        for (i, w) in WHEELS.iter().enumerate() {
            let text = format!("{text}, {}", w.to_uppercase());
            t.push(format!("{prefix}_{w}"), unit, text, false, move |r: &O| {
                get(r, i)
            });
        }
    }
    for &(o, name, unit, base) in interface(2) {
        for (i, w) in WHEELS[..2].iter().enumerate() {
            let text = format!("{}, {}", note(o, base), w.to_uppercase());
            t.push(format!("{name}_{w}"), unit, text, true, move |r: &O| {
                r.get(o, i)
            });
        }
    }
    t.vars
}

/// Numbers the outputs as they are pushed.
struct Builder<M, O> {
    out: fn(&M) -> &O,
    vr: u32,
    vars: Vec<Variable<M>>,
}

impl<M: 'static, O: 'static> Builder<M, O> {
    /// One output; `display`: angles in deg and angular rates in deg/s for display.
    fn push(
        &mut self,
        name: String,
        unit: &str,
        text: String,
        display: bool,
        get: impl Fn(&O) -> f64 + Send + Sync + 'static,
    ) {
        let out = self.out;
        let mut v = Variable::real(&name, self.vr, move |m: &M| get(out(m)))
            .output()
            .unit(unit)
            .describe(&text);
        match (display, unit) {
            (true, "rad") => v = v.display_unit("deg"),
            (true, "rad/s") => v = v.display_unit("deg/s"),
            _ => {}
        }
        self.vars.push(v);
        self.vr += 1;
    }
}

/// One model parameter as published: the fields of a parameter table entry
/// (`dynamics::ParamInfo`, `dynamics::reference::RefParamInfo`).
#[derive(Clone, Copy, Debug)]
pub struct ParamRow {
    /// FMI name.
    pub name: &'static str,
    /// Group name (shown in the description).
    pub group: &'static str,
    /// FMI unit.
    pub unit: &'static str,
    /// Start value.
    pub default: f64,
    /// Smallest admissible value.
    pub min: f64,
    /// Largest admissible value.
    pub max: f64,
    /// Meaning and source.
    pub description: &'static str,
}

impl From<&dynamics::ParamInfo> for ParamRow {
    fn from(p: &dynamics::ParamInfo) -> Self {
        ParamRow {
            name: p.name,
            group: p.group.as_str(),
            unit: p.unit,
            default: p.default,
            min: p.min,
            max: p.max,
            description: p.description,
        }
    }
}

impl From<&dynamics::reference::RefParamInfo> for ParamRow {
    fn from(p: &dynamics::reference::RefParamInfo) -> Self {
        let &dynamics::reference::RefParamInfo {
            name,
            unit,
            default,
            min,
            max,
            description,
            ..
        } = p;
        let group = p.group.as_str();
        ParamRow {
            name,
            group,
            unit,
            default,
            min,
            max,
            description,
        }
    }
}

/// The model parameters, numbered from [`VR_PARAM`] in table order, read and written by
/// index through `get` / `set`. Road friction `mu` is tunable (it may change while running);
/// the others are fixed after initialisation.
pub fn parameter_variables<M: 'static>(
    rows: impl IntoIterator<Item = ParamRow>,
    get: fn(&M, usize) -> f64,
    set: fn(&mut M, usize, f64),
) -> Vec<Variable<M>> {
    rows.into_iter()
        .enumerate()
        .map(|(i, r)| {
            let v = Variable::real(r.name, VR_PARAM + i as u32, move |m: &M| get(m, i))
                .set_real(move |m, x| set(m, i, x))
                .parameter(r.default.into())
                .unit(r.unit)
                .range(r.min, r.max)
                .describe(&format!("[{}] {}", r.group, r.description));
            if r.name == "mu" {
                v.tunable()
            } else {
                v
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use fmu_export::modeldesc::VariableKind;
    use fmu_export::table::Access;

    struct Plant {
        out: dynamics::Outputs<f64>,
    }

    fn read(v: &Variable<Plant>, m: &Plant) -> f64 {
        match &v.access {
            Access::Real { get, .. } => get(m),
            _ => panic!("{} is not a Real", v.desc.name),
        }
    }

    #[test]
    fn interface_outputs_expand_in_order_with_notes_and_extras() {
        let p = Plant::new();
        let extra: &[ScalarOut<dynamics::Outputs<f64>>] =
            &[("aero_fx", "N", "drag", |o| o.aero_fx)];
        let extra_w: &[WheelOut<dynamics::Outputs<f64>>] =
            &[("brake_torque2", "N.m", "twice", |o, i| {
                2.0 * o.brake_torque[i]
            })];
        let vars = output_variables(
            |m: &Plant| &m.out,
            &[(Output::Fz, "a note")],
            extra,
            extra_w,
        );
        let names: Vec<&str> = vars.iter().map(|v| v.desc.name.as_str()).collect();
        // 9 scalars, 1 extra, 9 x 4 per wheel, 1 x 4 extra, 2 road-wheel angles
        assert_eq!(vars.len(), 9 + 1 + 36 + 4 + 2);
        assert_eq!(
            &names[..10],
            ["vx", "vy", "ax", "ay", "yaw_rate", "yaw", "x", "y", "beta", "aero_fx"]
        );
        assert_eq!(
            &names[10..14],
            [
                "wheel_speed_fl",
                "wheel_speed_fr",
                "wheel_speed_rl",
                "wheel_speed_rr"
            ]
        );
        assert_eq!(
            names[46..],
            [
                "brake_torque2_fl",
                "brake_torque2_fr",
                "brake_torque2_rl",
                "brake_torque2_rr",
                "road_wheel_angle_fl",
                "road_wheel_angle_fr"
            ]
        );
        for (k, v) in vars.iter().enumerate() {
            assert_eq!(
                v.desc.value_reference,
                VR_OUTPUT + k as u32,
                "{}",
                v.desc.name
            );
            assert_eq!(v.desc.causality, fmu_export::modeldesc::Causality::Output);
        }
        let by = |n: &str| vars.iter().find(|v| v.desc.name == n).unwrap();
        assert_eq!(
            by("fz_rr").desc.description.as_deref(),
            Some("Tyre normal load: a note, RR")
        );
        assert_eq!(
            by("fz_fl").desc.description.as_deref(),
            Some("Tyre normal load: a note, FL")
        );
        let unit = |n: &str| match &by(n).desc.kind {
            VariableKind::Real(a) => (a.unit.clone(), a.display_unit.clone()),
            _ => unreachable!(),
        };
        assert_eq!(
            unit("yaw_rate"),
            (Some("rad/s".into()), Some("deg/s".into()))
        );
        assert_eq!(unit("slip_angle_fl"), (Some("rad".into()), None));
        assert_eq!(
            unit("road_wheel_angle_fr"),
            (Some("rad".into()), Some("deg".into()))
        );
        // each variable reads its own field and wheel
        assert_eq!(read(by("vx"), &p), p.out.vx);
        assert_eq!(read(by("beta"), &p), p.out.beta);
        assert_eq!(read(by("aero_fx"), &p), p.out.aero_fx);
        for (i, w) in WHEELS.iter().enumerate() {
            assert_eq!(
                read(by(&format!("slip_ratio_{w}")), &p),
                p.out.slip_ratio[i]
            );
            assert_eq!(read(by(&format!("tyre_mz_{w}")), &p), p.out.tyre_mz[i]);
            assert_eq!(
                read(by(&format!("brake_torque2_{w}")), &p),
                2.0 * p.out.brake_torque[i]
            );
        }
        assert_eq!(
            read(by("road_wheel_angle_fr"), &p),
            p.out.road_wheel_angle[1]
        );
    }

    impl Plant {
        /// A braked left turn, so that every output has its own value.
        fn new() -> Self {
            let params = dynamics::Params::defaults();
            let mut x = dynamics::State::straight(&params, 20.0);
            let u = dynamics::Input {
                steering_wheel_angle: 0.8,
                brake_pressure: [10.0, 20.0, 30.0, 40.0],
                drive_torque: [0.0; 4],
            };
            for _ in 0..300 {
                x = dynamics::step(&params, &x, &u, 1e-3);
            }
            Plant {
                out: dynamics::outputs(&params, &x, &u),
            }
        }
    }
}
