//! The parameter container: every physical parameter of Vehicle7, declared once with its name,
//! group, unit, default, physical bounds and a one-line description.
//!
//! The FMU adapter exposes each entry as an FMI parameter (by [`ParamInfo::name`] and
//! [`ParamInfo::unit`]), calibration fits the free ones ([`ParameterSet::free_values`]), and the
//! safety filter loads a fitted set from the file format of [`crate::param_file`].
//!
//! Defaults:
//! - chassis and wheel: CommonRoad vehicle models, `parameters_vehicle2` (BMW 320i, from
//!   DOT HS 807 956): m, Iz, lf, lr, tracks, CG height, wheel radius, wheel inertia (an
//!   estimate there), front brake share 0.66 (here 15 / (15 + 7.7) = 0.661 with per-wheel gains
//!   in the 14-16 / 6-8 N.m/bar ranges of ../shared/REFERENCE-DATA.md "Brakes").
//! - tyre: Pacejka, *Tire and Vehicle Dynamics* (2006), Table A3.1, 205/60R15 (see
//!   [`crate::tyre`] for which coefficients are used and the transcriptions they come from).
//! - steering ratio, drag coefficient, frontal area: typical values (unverified), REFERENCE-DATA.md.
//! - brake line (`brake_lag`, `brake_dead_time`, [`crate::brake`]): 0, no hydraulics, so the
//!   default car behaves as before the line existed; the reference car's mapping and the
//!   calibrated set carry values (REFERENCE-DATA.md: about 40 ms dead time, 13-50 ms lag).
//! - lateral relaxation lengths (`relaxation_length_front`, `relaxation_length_rear`): 0,
//!   quasi-static slip angles, so the default car behaves as before the lagged slips existed
//!   (the reference car's mapping carries its PAC2002 lengths at the static loads).
//! - the rest (roll-stiffness split, load-transfer lag, aero side force / yaw moment slopes,
//!   damping, rolling resistance, regularisation speeds): engineering estimates, marked as such
//!   in their descriptions; they are meant to be calibrated or left as they are.

use std::fmt;
use std::ops::{Index, IndexMut};

use crate::scalar::Scalar;

/// The parameter groups of the paper (section "Preliminary"): the unit of freezing and of
/// the file layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Group {
    /// Mass, inertia, geometry, load transfer.
    Chassis,
    /// Steering-wheel to road-wheel mapping.
    Steering,
    /// Wheel spin inertia, brakes, damping.
    WheelBrake,
    /// Magic Formula tyre, road friction, rolling resistance.
    Tyre,
    /// Aerodynamic drag, side force, yaw moment.
    Aero,
}

impl Group {
    /// All groups in file order.
    pub const ALL: [Group; 5] = [
        Group::Chassis,
        Group::Steering,
        Group::WheelBrake,
        Group::Tyre,
        Group::Aero,
    ];

    /// The lower_snake_case name (table name in the parameter file).
    pub fn as_str(self) -> &'static str {
        match self {
            Group::Chassis => "chassis",
            Group::Steering => "steering",
            Group::WheelBrake => "wheel_brake",
            Group::Tyre => "tyre",
            Group::Aero => "aero",
        }
    }

    /// The group with this name, if any.
    pub fn from_name(name: &str) -> Option<Group> {
        Group::ALL.into_iter().find(|g| g.as_str() == name)
    }
}

impl fmt::Display for Group {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Metadata of one parameter: what the FMU variable table and calibration need.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamInfo {
    /// lower_snake_case name, also the FMI parameter name.
    pub name: &'static str,
    /// Group (freeze unit, file table).
    pub group: Group,
    /// FMI unit string ("kg", "m", "kg.m2", "N.m/bar", "1", ...).
    pub unit: &'static str,
    /// Default value (BMW 320i set).
    pub default: f64,
    /// Smallest physically admissible value.
    pub min: f64,
    /// Largest physically admissible value.
    pub max: f64,
    /// Frozen by default (reference constants, environment, numerical regularisation).
    pub frozen_by_default: bool,
    /// One-line description.
    pub description: &'static str,
}

macro_rules! parameters {
    ($( $id:ident : $group:ident, $unit:literal, $default:expr, [$min:expr, $max:expr], $frozen:literal, $desc:literal; )*) => {
        /// Index of each parameter in [`Params`] and [`PARAM_INFO`] (variant = parameter name).
        #[allow(non_camel_case_types)]
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        #[repr(usize)]
        pub enum P { $( #[doc = $desc] $id, )* }

        /// Number of model parameters.
        pub const N_PARAMS: usize = [$(P::$id),*].len();

        /// The parameter table: the single source of truth for names, units, defaults, bounds.
        pub static PARAM_INFO: [ParamInfo; N_PARAMS] = [
            $( ParamInfo {
                name: stringify!($id),
                group: Group::$group,
                unit: $unit,
                default: $default,
                min: $min,
                max: $max,
                frozen_by_default: $frozen,
                description: $desc,
            }, )*
        ];

        impl<T: Copy> Params<T> {
            $(
                #[doc = $desc]
                #[inline(always)]
                pub fn $id(&self) -> T {
                    self.v[P::$id as usize]
                }
            )*
        }
    };
}

parameters! {
    // ---- chassis (CommonRoad parameters_vehicle2, BMW 320i, unless marked estimate)
    mass: Chassis, "kg", 1093.3, [300.0, 5000.0], false,
        "vehicle mass m (CommonRoad BMW 320i)";
    yaw_inertia: Chassis, "kg.m2", 1791.6, [200.0, 15000.0], false,
        "yaw moment of inertia Iz about the CG (CommonRoad BMW 320i)";
    lf: Chassis, "m", 1.156, [0.3, 3.0], false,
        "distance CG to front axle (CommonRoad BMW 320i)";
    lr: Chassis, "m", 1.423, [0.3, 3.0], false,
        "distance CG to rear axle (CommonRoad BMW 320i)";
    track_front: Chassis, "m", 1.387, [0.8, 2.5], false,
        "front track width (CommonRoad BMW 320i)";
    track_rear: Chassis, "m", 1.364, [0.8, 2.5], false,
        "rear track width (CommonRoad BMW 320i)";
    cg_height: Chassis, "m", 0.575, [0.1, 2.0], false,
        "CG height above ground (CommonRoad BMW 320i)";
    roll_stiffness_front: Chassis, "1", 0.55, [0.05, 0.95], false,
        "front share of the roll stiffness, splits lateral load transfer (estimate)";
    roll_cg_shift: Chassis, "1", 0.0, [0.0, 1.0], false,
        "extra lateral load transfer from the body's CG moving outboard as it rolls, a share of m h ay; 0: rigid";
    load_transfer_lag: Chassis, "s", 0.05, [0.002, 1.0], false,
        "time constant of the accelerations that drive load transfer, i.e. roll/pitch lag (estimate)";
    roll_frequency: Chassis, "Hz", 0.0, [0.0, 10.0], false,
        "natural frequency of the roll mode that drives lateral load transfer; 0: first-order lag instead";
    roll_damping: Chassis, "1", 0.5, [0.05, 3.0], false,
        "damping ratio of the roll mode (used when roll_frequency > 0)";
    pitch_frequency: Chassis, "Hz", 0.0, [0.0, 10.0], false,
        "natural frequency of the pitch mode that drives longitudinal load transfer; 0: first-order lag instead";
    pitch_damping: Chassis, "1", 0.5, [0.05, 3.0], false,
        "damping ratio of the pitch mode (used when pitch_frequency > 0)";
    heave_frequency: Chassis, "Hz", 0.0, [0.0, 10.0], false,
        "natural frequency of the heave mode that changes the total vertical load; 0: rigid body (loads sum to m g)";
    heave_damping: Chassis, "1", 0.5, [0.05, 3.0], false,
        "damping ratio of the heave mode (used when heave_frequency > 0)";
    heave_pitch_gain: Chassis, "s2", 0.0, [-0.05, 0.05], false,
        "quasi-static heave per m/s^2 of ax_load (the pitch-heave coupling)";
    heave_roll_gain: Chassis, "s4/m", 0.0, [-0.005, 0.005], false,
        "quasi-static heave per (m/s^2)^2 of ay_load (jacking of the lateral forces)";
    // ---- steering
    steering_ratio: Steering, "1", 15.0, [5.0, 40.0], false,
        "steering-wheel angle / road-wheel angle (typical, unverified)";
    ackermann: Steering, "1", 0.0, [0.0, 1.2], false,
        "Ackermann factor: 0 parallel steer, 1 full Ackermann geometry";
    steering_compliance: Steering, "rad/N", 0.0, [0.0, 2.0e-5], false,
        "road-wheel angle lost per newton of front-axle lateral force (compliance steer)";
    // ---- wheel and brake
    wheel_radius: WheelBrake, "m", 0.344, [0.15, 0.6], false,
        "effective rolling radius R (CommonRoad BMW 320i)";
    wheel_inertia: WheelBrake, "kg.m2", 1.7, [0.8, 10.0], false,
        "spin inertia J_w of one wheel (CommonRoad estimate)";
    brake_gain_front: WheelBrake, "N.m/bar", 15.0, [0.0, 60.0], false,
        "brake torque per bar of pressure, each front wheel";
    brake_gain_rear: WheelBrake, "N.m/bar", 7.7, [0.0, 60.0], false,
        "brake torque per bar of pressure, each rear wheel";
    wheel_damping: WheelBrake, "N.m.s/rad", 0.05, [0.0, 10.0], false,
        "viscous spin damping C_f of one wheel (bearings, drag; estimate)";
    brake_omega_eps: WheelBrake, "rad/s", 12.0, [2.0, 40.0], true,
        "spin speed above which brake and rolling-resistance torque act fully (smooth sign of w/eps)";
    // ---- tyre (Pacejka 2006, Table A3.1, 205/60R15; ISO signs: pdy1, pky1 < 0)
    mu: Tyre, "1", 1.0, [0.05, 1.5], true,
        "road friction scale, multiplies the tyre peak friction (1 = dry reference surface)";
    rolling_resistance: Tyre, "1", 0.013, [0.0, 0.05], false,
        "rolling resistance coefficient f_r: spin torque f_r Fz R opposing rotation (estimate)";
    slip_v_low: Tyre, "m/s", 5.0, [1.0, 15.0], true,
        "speed below which slip denominators are held, keeps slips finite and stiffness bounded";
    tyre_fz0: Tyre, "N", 4000.0, [1000.0, 12000.0], true,
        "nominal load Fz0 of the Magic Formula coefficient set";
    tyre_r0: Tyre, "m", 0.313, [0.15, 0.6], true,
        "unloaded radius R0 of the Magic Formula set (scales the aligning moment)";
    pcx1: Tyre, "1", 1.685, [1.0, 2.5], false, "MF shape factor Cx";
    pdx1: Tyre, "1", 1.210, [0.3, 2.5], false, "MF longitudinal friction mu_x at Fz0";
    pdx2: Tyre, "1", -0.037, [-0.5, 0.5], false, "MF variation of mu_x with load";
    pex1: Tyre, "1", 0.344, [-5.0, 1.0], false, "MF longitudinal curvature Ex at Fz0";
    pex2: Tyre, "1", 0.095, [-5.0, 5.0], false, "MF variation of Ex with load";
    pex3: Tyre, "1", -0.020, [-5.0, 5.0], false, "MF variation of Ex with load squared";
    pkx1: Tyre, "1", 21.51, [5.0, 60.0], false, "MF slip stiffness Kx/Fz at Fz0";
    pkx2: Tyre, "1", -0.163, [-20.0, 20.0], false, "MF variation of Kx/Fz with load";
    pkx3: Tyre, "1", 0.245, [-2.0, 2.0], false, "MF exponent of Kx/Fz with load";
    pcy1: Tyre, "1", 1.193, [0.8, 2.5], false, "MF shape factor Cy";
    pdy1: Tyre, "1", -0.990, [-2.5, -0.3], false, "MF lateral friction mu_y at Fz0 (ISO sign, negative)";
    pdy2: Tyre, "1", 0.145, [-0.5, 0.5], false, "MF variation of mu_y with load";
    pey1: Tyre, "1", -1.003, [-5.0, 1.0], false, "MF lateral curvature Ey at Fz0";
    pey2: Tyre, "1", -0.537, [-5.0, 5.0], false, "MF variation of Ey with load";
    pky1: Tyre, "1", -14.95, [-50.0, -3.0], false, "MF max cornering stiffness Ky/Fz0 (ISO sign, negative)";
    pky2: Tyre, "1", 2.130, [0.5, 6.0], false, "MF load (in Fz0) at which Ky peaks";
    rbx1: Tyre, "1", 12.35, [0.0, 50.0], false, "MF combined slip: slope of the Fx reduction with slip angle";
    rbx2: Tyre, "1", -10.77, [-50.0, 50.0], false, "MF combined slip: variation of rbx1 with slip ratio";
    rcx1: Tyre, "1", 1.092, [0.5, 2.0], false, "MF combined slip: shape of the Fx reduction";
    rby1: Tyre, "1", 6.461, [0.0, 50.0], false, "MF combined slip: slope of the Fy reduction with slip ratio";
    rby2: Tyre, "1", 4.196, [-50.0, 50.0], false, "MF combined slip: variation of rby1 with slip angle";
    rcy1: Tyre, "1", 1.081, [0.5, 2.0], false, "MF combined slip: shape of the Fy reduction";
    qbz1: Tyre, "1", 8.964, [1.0, 30.0], false, "MF pneumatic trail stiffness factor Bt at Fz0";
    qbz2: Tyre, "1", -1.106, [-10.0, 10.0], false, "MF variation of Bt with load";
    qbz3: Tyre, "1", -0.842, [-10.0, 10.0], false, "MF variation of Bt with load squared";
    qcz1: Tyre, "1", 1.180, [0.5, 2.5], false, "MF pneumatic trail shape factor Ct";
    qdz1: Tyre, "1", 0.100, [0.0, 0.5], false, "MF peak pneumatic trail Dt / R0 at Fz0";
    qdz2: Tyre, "1", -0.001, [-0.2, 0.2], false, "MF variation of the peak trail with load";
    qez1: Tyre, "1", -1.609, [-10.0, 1.0], false, "MF pneumatic trail curvature Et at Fz0";
    qez2: Tyre, "1", -0.359, [-10.0, 10.0], false, "MF variation of Et with load";
    ssz2: Tyre, "1", 0.001, [-0.1, 0.1], false, "MF lever arm of Fx in Mz per unit Fy/Fz0 (in R0)";
    lambda_mux: Tyre, "1", 1.0, [0.3, 2.0], false, "MF scaling of the longitudinal peak friction";
    lambda_muy: Tyre, "1", 1.0, [0.3, 2.0], false, "MF scaling of the lateral peak friction";
    lambda_kx: Tyre, "1", 1.0, [0.3, 3.0], false, "MF scaling of the longitudinal slip stiffness";
    lambda_ky: Tyre, "1", 1.0, [0.3, 3.0], false, "MF scaling of the cornering stiffness";
    // ---- aerodynamics
    air_density: Aero, "kg/m3", 1.204, [0.8, 1.5], true,
        "air density (dry air at 20 degC, 1013 hPa)";
    frontal_area: Aero, "m2", 2.2, [0.5, 10.0], false,
        "aerodynamic reference (frontal) area (typical, unverified)";
    aero_length: Aero, "m", 2.579, [0.5, 10.0], false,
        "characteristic length of the aerodynamic yaw moment (here the wheelbase)";
    drag_coefficient: Aero, "1", 0.30, [0.05, 1.5], false,
        "drag coefficient at zero side slip (typical, unverified)";
    drag_beta2: Aero, "1/rad2", 0.0, [0.0, 20.0], false,
        "growth of the drag coefficient with side slip squared (fitted)";
    side_force_coefficient: Aero, "1/rad", 1.0, [0.0, 10.0], false,
        "aerodynamic side-force slope, Fy = -q A c beta (estimate)";
    yaw_moment_coefficient: Aero, "1/rad", -0.2, [-5.0, 5.0], false,
        "aerodynamic yaw-moment slope, Mz = q A l c beta; negative destabilises (estimate)";
    // ---- brake line (dynamics::brake), at the end so the earlier indices and the plant7
    // FMU's value references stay as they were; 0 = no hydraulics (the default car's results
    // without them are unchanged)
    brake_lag: WheelBrake, "s", 0.0, [0.0, 0.2], false,
        "first-order lag time constant of the brake line after its dead time (0: none; dynamics::brake)";
    brake_dead_time: WheelBrake, "s", 0.0, [0.0, 0.2], false,
        "brake line dead time between pressure command and wheel, fractional steps allowed (0: none; dynamics::brake)";
    // ---- tyre lateral relaxation (lagged slip angles, crate::vehicle), at the end for the
    // same reason; 0 = quasi-static slip angles (the model as it was before)
    relaxation_length_front: Tyre, "m", 0.0, [0.0, 2.0], false,
        "lateral relaxation length sigma of each front tyre: sigma d(tan a)/dt = v_y - |v_x| tan a (0: none, quasi-static slip)";
    relaxation_length_rear: Tyre, "m", 0.0, [0.0, 2.0], false,
        "lateral relaxation length sigma of each rear tyre (0: none, quasi-static slip)";
}

/// A value for every parameter, generic over the scalar so derivatives can be taken w.r.t.
/// any of them. Index with [`P`] or use the named accessors (`p.mass()`, ...).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params<T> {
    /// Values in [`PARAM_INFO`] order.
    pub v: [T; N_PARAMS],
}

impl<T> Index<P> for Params<T> {
    type Output = T;
    #[inline(always)]
    fn index(&self, i: P) -> &T {
        &self.v[i as usize]
    }
}

impl<T> IndexMut<P> for Params<T> {
    #[inline(always)]
    fn index_mut(&mut self, i: P) -> &mut T {
        &mut self.v[i as usize]
    }
}

impl Params<f64> {
    /// The default vehicle (BMW 320i set).
    pub fn defaults() -> Self {
        Params {
            v: std::array::from_fn(|i| PARAM_INFO[i].default),
        }
    }

    /// The same values as another scalar type (constants: no derivative part).
    pub fn cast<T: Scalar>(&self) -> Params<T> {
        Params {
            v: self.v.map(T::c),
        }
    }
}

impl Default for Params<f64> {
    fn default() -> Self {
        Params::defaults()
    }
}

/// Index of a parameter by name.
pub fn index_of(name: &str) -> Option<usize> {
    PARAM_INFO.iter().position(|p| p.name == name)
}

/// Why a parameter value or file was refused.
#[derive(Debug, thiserror::Error)]
pub enum ParamError {
    /// No parameter has this name.
    #[error("unknown parameter '{0}'")]
    UnknownName(String),
    /// Index past the table.
    #[error("parameter index {index} out of range (there are {count} parameters)")]
    BadIndex {
        /// Requested index.
        index: usize,
        /// Number of parameters.
        count: usize,
    },
    /// NaN or infinite value.
    #[error("parameter '{name}' = {value} is not a finite number")]
    NotFinite {
        /// Parameter name.
        name: String,
        /// Refused value.
        value: f64,
    },
    /// Value outside the physical bounds.
    #[error("parameter '{name}' = {value} is outside its bounds [{min}, {max}] {unit}")]
    OutOfBounds {
        /// Parameter name.
        name: String,
        /// Refused value.
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
        /// Unit of the bounds.
        unit: String,
    },
    /// A parameter file table holds a parameter of another group.
    #[error("parameter '{name}' belongs to group [{expected}], found in [{found}]")]
    WrongGroup {
        /// Parameter name.
        name: String,
        /// Its group.
        expected: Group,
        /// The table it was found in.
        found: String,
    },
    /// Free-vector length does not match the free parameters.
    #[error("free-parameter vector has {found} values, {expected} parameters are free")]
    FreeLength {
        /// Number of free parameters.
        expected: usize,
        /// Length given.
        found: usize,
    },
    /// Wrong or missing file format version.
    #[error("parameter file format_version {found} is not supported (expected {expected})")]
    WrongVersion {
        /// Version found in the file (or "missing").
        found: String,
        /// The supported version.
        expected: u32,
    },
    /// The file is not valid TOML or a key has the wrong type.
    #[error("parameter file {context}: {message}")]
    Format {
        /// Where (file or key).
        context: String,
        /// What is wrong.
        message: String,
    },
    /// Reading or writing the file failed.
    #[error("parameter file {path}: {source}")]
    Io {
        /// File path.
        path: String,
        /// OS error.
        #[source]
        source: std::io::Error,
    },
}

/// Check a value against a parameter's bounds.
pub fn check_value(index: usize, value: f64) -> Result<(), ParamError> {
    let info = PARAM_INFO.get(index).ok_or(ParamError::BadIndex {
        index,
        count: N_PARAMS,
    })?;
    if !value.is_finite() {
        return Err(ParamError::NotFinite {
            name: info.name.to_string(),
            value,
        });
    }
    if value < info.min || value > info.max {
        return Err(ParamError::OutOfBounds {
            name: info.name.to_string(),
            value,
            min: info.min,
            max: info.max,
            unit: info.unit.to_string(),
        });
    }
    Ok(())
}

/// A named parameter set with a freeze mask: what calibration fits, what files hold, what the
/// plant FMU exposes.
#[derive(Clone, Debug, PartialEq)]
pub struct ParameterSet {
    /// Name of the vehicle the values belong to (written into files).
    pub vehicle: String,
    values: Params<f64>,
    frozen: [bool; N_PARAMS],
}

/// Vehicle name of the default set.
pub const DEFAULT_VEHICLE: &str =
    "BMW 320i (CommonRoad parameters_vehicle2) + Pacejka 2006 Table A3.1 tyre";

impl Default for ParameterSet {
    fn default() -> Self {
        ParameterSet::bmw_320i()
    }
}

impl ParameterSet {
    /// The default vehicle: CommonRoad BMW 320i with the Pacejka Table A3.1 tyre.
    pub fn bmw_320i() -> Self {
        ParameterSet {
            vehicle: DEFAULT_VEHICLE.to_string(),
            values: Params::defaults(),
            frozen: std::array::from_fn(|i| PARAM_INFO[i].frozen_by_default),
        }
    }

    /// The metadata table (name, group, unit, default, bounds, description), in index order.
    pub fn infos() -> &'static [ParamInfo; N_PARAMS] {
        &PARAM_INFO
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        N_PARAMS
    }

    /// Always false: the set holds every parameter.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// All values as the model's parameter struct.
    pub fn params(&self) -> &Params<f64> {
        &self.values
    }

    /// Value by index.
    pub fn get(&self, index: usize) -> Result<f64, ParamError> {
        self.values
            .v
            .get(index)
            .copied()
            .ok_or(ParamError::BadIndex {
                index,
                count: N_PARAMS,
            })
    }

    /// Value by name.
    pub fn get_by_name(&self, name: &str) -> Result<f64, ParamError> {
        let i = index_of(name).ok_or_else(|| ParamError::UnknownName(name.to_string()))?;
        Ok(self.values.v[i])
    }

    /// Set by index; refuses NaN, infinities and values outside the bounds.
    pub fn set(&mut self, index: usize, value: f64) -> Result<(), ParamError> {
        check_value(index, value)?;
        self.values.v[index] = value;
        Ok(())
    }

    /// Set by name; refuses unknown names, NaN, infinities and values outside the bounds.
    pub fn set_by_name(&mut self, name: &str, value: f64) -> Result<(), ParamError> {
        let i = index_of(name).ok_or_else(|| ParamError::UnknownName(name.to_string()))?;
        self.set(i, value)
    }

    /// Whether parameter `index` is frozen (excluded from calibration).
    pub fn is_frozen(&self, index: usize) -> bool {
        self.frozen.get(index).copied().unwrap_or(true)
    }

    /// Freeze or unfreeze one parameter by name.
    pub fn set_frozen(&mut self, name: &str, frozen: bool) -> Result<(), ParamError> {
        let i = index_of(name).ok_or_else(|| ParamError::UnknownName(name.to_string()))?;
        self.frozen[i] = frozen;
        Ok(())
    }

    /// Freeze or unfreeze every parameter of a group.
    pub fn set_group_frozen(&mut self, group: Group, frozen: bool) {
        for (f, info) in self.frozen.iter_mut().zip(PARAM_INFO.iter()) {
            if info.group == group {
                *f = frozen;
            }
        }
    }

    /// Freeze everything (start of a calibration that unfreezes what it fits).
    pub fn freeze_all(&mut self) {
        self.frozen = [true; N_PARAMS];
    }

    /// The freeze mask in index order.
    pub fn frozen_mask(&self) -> &[bool; N_PARAMS] {
        &self.frozen
    }

    /// Indices of the free parameters, in index order (the layout of the free vector).
    pub fn free_indices(&self) -> Vec<usize> {
        (0..N_PARAMS).filter(|&i| !self.frozen[i]).collect()
    }

    /// The free parameters' values as a vector (calibration's decision variable).
    pub fn free_values(&self) -> Vec<f64> {
        self.free_indices()
            .into_iter()
            .map(|i| self.values.v[i])
            .collect()
    }

    /// Bounds (min, max) of the free parameters, in free-vector order.
    pub fn free_bounds(&self) -> Vec<(f64, f64)> {
        self.free_indices()
            .into_iter()
            .map(|i| (PARAM_INFO[i].min, PARAM_INFO[i].max))
            .collect()
    }

    /// Write the free vector back; every value is checked and nothing changes on error.
    pub fn set_free_values(&mut self, values: &[f64]) -> Result<(), ParamError> {
        let idx = self.free_indices();
        if idx.len() != values.len() {
            return Err(ParamError::FreeLength {
                expected: idx.len(),
                found: values.len(),
            });
        }
        for (&i, &v) in idx.iter().zip(values) {
            check_value(i, v)?;
        }
        for (&i, &v) in idx.iter().zip(values) {
            self.values.v[i] = v;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_consistent() {
        let mut names = std::collections::HashSet::new();
        for (i, p) in PARAM_INFO.iter().enumerate() {
            assert!(names.insert(p.name), "duplicate {}", p.name);
            assert!(p.min < p.max, "{}", p.name);
            assert!(
                p.default >= p.min && p.default <= p.max,
                "default of {} out of bounds",
                p.name
            );
            assert!(
                p.name
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_'),
                "{}",
                p.name
            );
            assert_eq!(index_of(p.name), Some(i));
            assert!(!p.description.is_empty() && !p.description.contains('\n'));
        }
        let p = Params::defaults();
        assert_eq!(p.mass(), 1093.3);
        assert_eq!(p[P::lr], 1.423);
    }

    #[test]
    fn set_get_freeze() {
        let mut s = ParameterSet::bmw_320i();
        s.set_by_name("mass", 1200.0).unwrap();
        assert_eq!(s.get_by_name("mass").unwrap(), 1200.0);
        assert!(matches!(
            s.set_by_name("mass", f64::NAN),
            Err(ParamError::NotFinite { .. })
        ));
        assert!(matches!(
            s.set_by_name("mass", 1.0),
            Err(ParamError::OutOfBounds { .. })
        ));
        assert!(matches!(
            s.set_by_name("masss", 1.0),
            Err(ParamError::UnknownName(_))
        ));
        let n0 = s.free_indices().len();
        s.set_group_frozen(Group::Aero, true);
        let n1 = s.free_indices().len();
        assert!(n1 < n0);
        s.set_frozen("drag_coefficient", false).unwrap();
        assert_eq!(s.free_indices().len(), n1 + 1);
        let mut v = s.free_values();
        v[0] = 1100.0; // mass is the first free parameter
        s.set_free_values(&v).unwrap();
        assert_eq!(s.get_by_name("mass").unwrap(), 1100.0);
        v[0] = -1.0;
        assert!(s.set_free_values(&v).is_err());
        assert_eq!(s.get_by_name("mass").unwrap(), 1100.0);
        assert!(s.set_free_values(&v[1..]).is_err());
    }
}
