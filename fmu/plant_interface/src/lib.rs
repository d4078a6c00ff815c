//! The plant interface of ../shared/CONVENTIONS.md as FMI variables, written once for every
//! plant FMU (`plant7`, `reference`, and any later plant): the inputs (steering-wheel angle,
//! four brake pressures, four drive torques) with their value references, the `vx0`
//! parameter, output tables expanded per wheel, and the model parameters from a parameter
//! table. A plant that uses these builders drops in wherever another one sits: same names,
//! units and value references for the inputs and `vx0`.
//!
//! Only the wiring lives here; each FMU keeps its own output tables (the descriptions say
//! what its model computes) and its physics stays in `dynamics`.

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

/// A scalar output: name, unit, description, accessor on the model's output record `O`.
pub type ScalarOut<O> = (&'static str, &'static str, &'static str, fn(&O) -> f64);

/// A per-wheel output: name prefix (the wheel suffix is appended), unit, description,
/// accessor by wheel index.
pub type WheelOut<O> = (
    &'static str,
    &'static str,
    &'static str,
    fn(&O, usize) -> f64,
);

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
            .input(0.0.into());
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

/// The outputs, numbered from [`VR_OUTPUT`]: the scalars, then each per-wheel entry for the
/// four wheels, then the front road-wheel angles (`road_wheel_angle_fl/_fr`, described by
/// `road_wheel_text`). Angles and angular rates get deg and deg/s display units.
pub fn output_variables<M: 'static, O: 'static>(
    out: fn(&M) -> &O,
    scalars: &[ScalarOut<O>],
    wheels: &[WheelOut<O>],
    road_wheel_angle: fn(&O, usize) -> f64,
    road_wheel_text: &str,
) -> Vec<Variable<M>> {
    let mut vars = Vec::new();
    let mut vr = VR_OUTPUT;
    let display = |unit: &str| match unit {
        "rad" => Some("deg"),
        "rad/s" => Some("deg/s"),
        _ => None,
    };
    for &(name, unit, text, get) in scalars {
        let mut v = Variable::real(name, vr, move |m: &M| get(out(m)))
            .output()
            .unit(unit)
            .describe(text);
        if let Some(d) = display(unit) {
            v = v.display_unit(d);
        }
        vars.push(v);
        vr += 1;
    }
    for &(prefix, unit, text, get) in wheels {
        for (i, w) in WHEELS.iter().enumerate() {
            vars.push(
                Variable::real(&format!("{prefix}_{w}"), vr, move |m: &M| get(out(m), i))
                    .output()
                    .unit(unit)
                    .describe(&format!("{text}, {}", w.to_uppercase())),
            );
            vr += 1;
        }
    }
    for (i, w) in WHEELS[..2].iter().enumerate() {
        vars.push(
            Variable::real(&format!("road_wheel_angle_{w}"), vr, move |m: &M| {
                road_wheel_angle(out(m), i)
            })
            .output()
            .unit("rad")
            .display_unit("deg")
            .describe(&format!("{road_wheel_text}, {}", w.to_uppercase())),
        );
        vr += 1;
    }
    vars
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
