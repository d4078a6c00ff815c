//! The reference vehicle's parameter table: every parameter declared once with name, group,
//! unit, default, physical bounds and a description that cites its source. The `reference`
//! FMU exposes each entry as an FMI parameter.
//!
//! The default vehicle is a Ford Escort (the US Escort of the late 1980s):
//!
//! - **\[A92\]**: masses, inertias, geometry, springs, dampers, anti-roll stiffness, tyre
//!   vertical stiffness, camber gains and roll-axis heights of the Ford Escort from Allen et
//!   al. (1992), Appendix A / Table E-5, as tabulated for vehicle 1 in M. Althoff,
//!   *CommonRoad: Vehicle Models* (version 2019b), and in imperial units in CommonRoad's
//!   `parameters_vehicle1.py` (slug, ft, lb); converted here with 1 slug = 14.593903 kg,
//!   1 ft = 0.3048 m, 1 lbf = 4.4482216 N. Allen's lengths a and b (LENA, LENB) are measured
//!   from the *sprung* mass CG; the whole car's CG lies 33 mm behind it.
//! - **\[PAC2002\]**: the tyre, the MSC Adams/Tire PAC2002 sample property file (FNOMIN
//!   4850 N, R0 0.344 m), full coefficient set. Two independent transcriptions (a MATLAB
//!   parameter file labelled "Tire 235/60R16" and a Python PAC2002 implementation) agree on
//!   every value used here except PDX3 (0 vs 5; 0 taken, as CommonRoad's table has it);
//!   ../shared/REFERENCE-DATA.md quotes a subset of the same values (labelled 245/40R18
//!   there). Not checked against the MSC documentation itself (unverified).
//! - **\[CR\]**: CommonRoad `parameters_vehicle1`: wheel spin inertia 1.7 kg m^2, effective
//!   radius 0.344 m (from PAC2002), front brake torque share 0.76.
//! - **\[RD\]**: ../shared/REFERENCE-DATA.md (brake gains, hydraulic dead time and lag).
//! - **(estimate)**: not published for this car; a typical value, stated as such.

use std::fmt;

/// Parameter groups of the reference vehicle (the FMI parameter descriptions start with the
/// group name, as plant7's do).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RefGroup {
    /// Masses, inertias, geometry.
    Chassis,
    /// Springs, dampers, anti-roll bars, roll centres, camber, tyre vertical properties.
    Suspension,
    /// Steering ratio, Ackermann, compliance.
    Steering,
    /// Wheel spin, brakes, hydraulics.
    WheelBrake,
    /// Magic Formula coefficients, road friction, relaxation, rolling radius.
    Tyre,
    /// Drag and lift.
    Aero,
    /// Regularisation of the slips and friction torques at low speed.
    Numerics,
}

impl RefGroup {
    /// The lower_snake_case name.
    pub fn as_str(self) -> &'static str {
        match self {
            RefGroup::Chassis => "chassis",
            RefGroup::Suspension => "suspension",
            RefGroup::Steering => "steering",
            RefGroup::WheelBrake => "wheel_brake",
            RefGroup::Tyre => "tyre",
            RefGroup::Aero => "aero",
            RefGroup::Numerics => "numerics",
        }
    }
}

impl fmt::Display for RefGroup {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Metadata of one reference-vehicle parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefParamInfo {
    /// lower_snake_case name, also the FMI parameter name.
    pub name: &'static str,
    /// Group.
    pub group: RefGroup,
    /// FMI unit string.
    pub unit: &'static str,
    /// Default value (Ford Escort set).
    pub default: f64,
    /// Smallest admissible value.
    pub min: f64,
    /// Largest admissible value.
    pub max: f64,
    /// One line: meaning and source.
    pub description: &'static str,
}

macro_rules! ref_parameters {
    ($( $id:ident : $group:ident, $unit:literal, $default:expr, [$min:expr, $max:expr], $desc:literal; )*) => {
        /// Index of each reference parameter in [`RefParams`] and [`REF_PARAM_INFO`].
        #[allow(non_camel_case_types)]
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        #[repr(usize)]
        pub enum R { $( #[doc = $desc] $id, )* }

        /// Number of reference-vehicle parameters.
        pub const N_REF_PARAMS: usize = [$(R::$id),*].len();

        /// The table: single source of names, units, defaults, bounds and sources.
        pub static REF_PARAM_INFO: [RefParamInfo; N_REF_PARAMS] = [
            $( RefParamInfo {
                name: stringify!($id),
                group: RefGroup::$group,
                unit: $unit,
                default: $default,
                min: $min,
                max: $max,
                description: $desc,
            }, )*
        ];

        impl RefParams {
            $(
                #[doc = $desc]
                #[inline(always)]
                pub fn $id(&self) -> f64 {
                    self.v[R::$id as usize]
                }
            )*
        }
    };
}

/// slug in kg.
const SLUG: f64 = 14.593_903;
/// ft in m.
const FT: f64 = 0.3048;
/// lbf/ft in N/m (also lbf.s/ft in N.s/m, and slug in kg).
const LB_FT: f64 = 14.593_903;
/// slug.ft^2 in kg.m^2 (also ft.lbf in N.m).
const SLUG_FT2: f64 = 1.355_817_9;

ref_parameters! {
    // ---- chassis [A92]
    sprung_mass: Chassis, "kg", 75.0 * SLUG, [200.0, 5000.0],
        "sprung mass m_s (A92 SMASS 75 slug)";
    unsprung_mass_front: Chassis, "kg", 4.5 * SLUG, [5.0, 500.0],
        "unsprung mass of the front axle, both wheels (A92 UMASSF 4.5 slug)";
    unsprung_mass_rear: Chassis, "kg", 4.5 * SLUG, [5.0, 500.0],
        "unsprung mass of the rear axle, both wheels (A92 UMASSR 4.5 slug)";
    sprung_cg_to_front_axle: Chassis, "m", 2.9 * FT, [0.2, 3.5],
        "distance from the sprung-mass CG to the front axle (A92 LENA 2.9 ft)";
    sprung_cg_to_rear_axle: Chassis, "m", 4.95 * FT, [0.2, 3.5],
        "distance from the sprung-mass CG to the rear axle (A92 LENB 4.95 ft)";
    sprung_cg_height: Chassis, "m", 1.95 * FT, [0.15, 2.0],
        "sprung-mass CG height above ground (A92 HS 1.95 ft)";
    unsprung_cg_height: Chassis, "m", (84.0 * 1.83 - 75.0 * 1.95) / 9.0 * FT, [0.05, 1.0],
        "unsprung-mass CG height, derived so the whole car's CG is at A92 HCG 1.83 ft";
    track_front: Chassis, "m", 4.56 * FT, [0.8, 2.5],
        "front track width (A92 TRWF 4.56 ft)";
    track_rear: Chassis, "m", 4.67 * FT, [0.8, 2.5],
        "rear track width (A92 TRWB 4.67 ft)";
    roll_inertia: Chassis, "kg.m2", 180.0 * SLUG_FT2, [20.0, 5000.0],
        "sprung-mass roll moment of inertia about its CG (A92 IXS 180 slug ft2)";
    pitch_inertia: Chassis, "kg.m2", 990.0 * SLUG_FT2, [100.0, 20000.0],
        "sprung-mass pitch moment of inertia about its CG (A92 IYS 990 slug ft2)";
    yaw_inertia: Chassis, "kg.m2", 1135.0 * SLUG_FT2, [200.0, 20000.0],
        "yaw moment of inertia of the whole car about its CG (A92 IZZ 1135 slug ft2)";
    // ---- suspension [A92]
    spring_rate_front: Suspension, "N/m", 1500.0 * LB_FT, [1000.0, 500000.0],
        "suspension spring rate at each front wheel (A92 KSF 1500 lb/ft)";
    spring_rate_rear: Suspension, "N/m", 1500.0 * LB_FT, [1000.0, 500000.0],
        "suspension spring rate at each rear wheel (A92 KSR 1500 lb/ft)";
    damper_rate_front: Suspension, "N.s/m", 100.0 * LB_FT, [0.0, 50000.0],
        "suspension damping rate at each front wheel (A92 KSDF 100 lb s/ft)";
    damper_rate_rear: Suspension, "N.s/m", 100.0 * LB_FT, [0.0, 50000.0],
        "suspension damping rate at each rear wheel (A92 KSDR 100 lb s/ft)";
    anti_roll_front: Suspension, "N.m/rad", 9500.0 * SLUG_FT2, [0.0, 500000.0],
        "front anti-roll bar roll stiffness (A92 KTSF -9500 ft lb/rad; negative in its sign convention)";
    anti_roll_rear: Suspension, "N.m/rad", 0.0, [0.0, 500000.0],
        "rear anti-roll bar roll stiffness (A92 KTSR 0)";
    roll_centre_height_front: Suspension, "m", 0.0, [-0.2, 0.6],
        "front roll-centre height above ground (A92 HRAF 0)";
    roll_centre_height_rear: Suspension, "m", 0.0, [-0.2, 0.6],
        "rear roll-centre height above ground (A92 HRAR 0)";
    camber_gain_front: Suspension, "rad/m", -0.19 / FT, [-5.0, 5.0],
        "front camber change per metre of suspension compression, outward positive (A92 DF -0.19 rad/ft)";
    camber_gain_rear: Suspension, "rad/m", -0.064 / FT, [-5.0, 5.0],
        "rear camber change per metre of suspension compression, outward positive (A92 DR -0.064 rad/ft)";
    tyre_vertical_stiffness: Suspension, "N/m", 13000.0 * LB_FT, [20000.0, 2000000.0],
        "tyre vertical spring rate (A92 TSPRINGR 13000 lb/ft)";
    tyre_vertical_damping: Suspension, "N.s/m", 50.0, [0.0, 10000.0],
        "tyre vertical damping (PAC2002 VERTICAL_DAMPING)";
    // ---- steering
    steering_ratio: Steering, "1", 16.0, [5.0, 40.0],
        "steering-wheel angle / mean road-wheel angle (estimate; RD: about 15:1 typical)";
    ackermann: Steering, "1", 0.5, [0.0, 1.2],
        "Ackermann factor, 0 parallel steer, 1 full Ackermann (estimate)";
    kingpin_stiffness: Steering, "N.m/rad", 15000.0, [500.0, 1.0e6],
        "steering compliance: moment about the kingpin per radian of road-wheel angle, each front wheel (estimate)";
    mechanical_trail: Steering, "m", 0.02, [-0.1, 0.2],
        "caster (mechanical) trail: lever arm of the lateral tyre force about the kingpin (estimate)";
    scrub_radius: Steering, "m", 0.0, [-0.1, 0.1],
        "kingpin offset at the ground, positive outboard: lever arm of the longitudinal force (estimate)";
    // ---- wheel and brake
    wheel_inertia: WheelBrake, "kg.m2", 1.7, [0.2, 10.0],
        "spin inertia of one wheel (CR I_y_w)";
    brake_gain_front: WheelBrake, "N.m/bar", 14.0, [0.0, 60.0],
        "brake torque per bar at the wheel, each front wheel (RD range 14-16)";
    brake_gain_rear: WheelBrake, "N.m/bar", 14.0 * 0.24 / 0.76, [0.0, 60.0],
        "brake torque per bar at the wheel, each rear wheel: CR front share 0.76 of 14 (rear drums)";
    brake_dead_time: WheelBrake, "s", 0.04, [0.0, 0.2],
        "hydraulic dead time between command and wheel pressure (RD: about 40 ms)";
    brake_lag: WheelBrake, "s", 0.03, [0.002, 0.2],
        "hydraulic first-order lag time constant after the dead time (RD: 13-50 ms)";
    wheel_damping: WheelBrake, "N.m.s/rad", 0.05, [0.0, 10.0],
        "viscous spin damping of one wheel: bearings, seals (estimate)";
    // ---- tyre [PAC2002]
    mu: Tyre, "1", 1.0, [0.05, 1.5],
        "road friction scale, multiplies the tyre peak friction (1 = dry reference surface)";
    tyre_fz0: Tyre, "N", 4850.0, [1000.0, 12000.0], "PAC2002 FNOMIN nominal load";
    tyre_r0: Tyre, "m", 0.344, [0.15, 0.6], "PAC2002 UNLOADED_RADIUS";
    breff: Tyre, "1", 8.4, [0.0, 50.0], "PAC2002 BREFF effective rolling radius, low-load stiffness";
    dreff: Tyre, "1", 0.27, [0.0, 2.0], "PAC2002 DREFF effective rolling radius, peak value";
    freff: Tyre, "1", 0.07, [0.0, 2.0], "PAC2002 FREFF effective rolling radius, high-load stiffness";
    qsy1: Tyre, "1", 0.01, [0.0, 0.05], "PAC2002 QSY1 rolling resistance moment coefficient";
    pcx1: Tyre, "1", 1.6411, [1.0, 2.5], "PAC2002 PCX1 shape factor Cfx";
    pdx1: Tyre, "1", 1.1739, [0.3, 2.5], "PAC2002 PDX1 longitudinal friction Mux at Fznom";
    pdx2: Tyre, "1", -0.16395, [-0.5, 0.5], "PAC2002 PDX2 variation of Mux with load";
    pdx3: Tyre, "1", 0.0, [-10.0, 10.0], "PAC2002 PDX3 variation of Mux with camber squared";
    pex1: Tyre, "1", 0.46403, [-5.0, 1.0], "PAC2002 PEX1 longitudinal curvature Efx at Fznom";
    pex2: Tyre, "1", 0.25022, [-5.0, 5.0], "PAC2002 PEX2 variation of Efx with load";
    pex3: Tyre, "1", 0.067842, [-5.0, 5.0], "PAC2002 PEX3 variation of Efx with load squared";
    pex4: Tyre, "1", -3.7604e-5, [-1.0, 1.0], "PAC2002 PEX4 factor in Efx while driving";
    pkx1: Tyre, "1", 22.303, [5.0, 60.0], "PAC2002 PKX1 slip stiffness Kfx/Fz at Fznom";
    pkx2: Tyre, "1", 0.48896, [-20.0, 20.0], "PAC2002 PKX2 variation of Kfx/Fz with load";
    pkx3: Tyre, "1", 0.21253, [-2.0, 2.0], "PAC2002 PKX3 exponent of Kfx/Fz with load";
    phx1: Tyre, "1", 0.0012297, [-0.05, 0.05], "PAC2002 PHX1 horizontal shift Shx at Fznom";
    phx2: Tyre, "1", 0.0004318, [-0.05, 0.05], "PAC2002 PHX2 variation of Shx with load";
    pvx1: Tyre, "1", -8.8098e-6, [-0.05, 0.05], "PAC2002 PVX1 vertical shift Svx/Fz at Fznom";
    pvx2: Tyre, "1", 1.862e-5, [-0.05, 0.05], "PAC2002 PVX2 variation of Svx/Fz with load";
    rbx1: Tyre, "1", 13.276, [0.0, 50.0], "PAC2002 RBX1 slope factor of the combined Fx reduction";
    rbx2: Tyre, "1", -13.778, [-50.0, 50.0], "PAC2002 RBX2 variation of that slope with kappa";
    rcx1: Tyre, "1", 1.2568, [0.5, 2.0], "PAC2002 RCX1 shape factor of the combined Fx reduction";
    rex1: Tyre, "1", 0.65225, [-5.0, 1.0], "PAC2002 REX1 curvature of the combined Fx reduction";
    rex2: Tyre, "1", -0.24948, [-5.0, 5.0], "PAC2002 REX2 variation of REX1 with load";
    rhx1: Tyre, "1", 0.0050722, [-0.1, 0.1], "PAC2002 RHX1 shift of the combined Fx reduction";
    ptx1: Tyre, "1", 2.3657, [0.1, 10.0], "PAC2002 PTX1 longitudinal relaxation length SigKap0/Fz at Fznom (in R0)";
    ptx2: Tyre, "1", 1.4112, [-5.0, 5.0], "PAC2002 PTX2 variation of SigKap0/Fz with load";
    ptx3: Tyre, "1", 0.56626, [-5.0, 5.0], "PAC2002 PTX3 variation of SigKap0/Fz with exponent of load";
    pcy1: Tyre, "1", 1.3507, [0.8, 2.5], "PAC2002 PCY1 shape factor Cfy";
    pdy1: Tyre, "1", 1.0489, [0.3, 2.5], "PAC2002 PDY1 lateral friction Muy at Fznom (published sign, positive)";
    pdy2: Tyre, "1", -0.18033, [-0.5, 0.5], "PAC2002 PDY2 variation of Muy with load";
    pdy3: Tyre, "1", -2.8821, [-10.0, 10.0], "PAC2002 PDY3 variation of Muy with camber squared";
    pey1: Tyre, "1", -0.0074722, [-5.0, 1.0], "PAC2002 PEY1 lateral curvature Efy at Fznom";
    pey2: Tyre, "1", -0.0063208, [-5.0, 5.0], "PAC2002 PEY2 variation of Efy with load";
    pey3: Tyre, "1", -9.9935, [-20.0, 20.0], "PAC2002 PEY3 sign-of-alpha dependence of Efy";
    pey4: Tyre, "1", -760.14, [-2000.0, 2000.0], "PAC2002 PEY4 variation of Efy with camber";
    pky1: Tyre, "1", -21.92, [-50.0, -3.0], "PAC2002 PKY1 maximum cornering stiffness Kfy/Fznom (ISO sign, negative)";
    pky2: Tyre, "1", 2.0012, [0.5, 6.0], "PAC2002 PKY2 load (in Fznom) at which Kfy peaks";
    pky3: Tyre, "1", -0.024778, [-2.0, 2.0], "PAC2002 PKY3 variation of Kfy/Fznom with camber";
    phy1: Tyre, "1", 0.0026747, [-0.05, 0.05], "PAC2002 PHY1 horizontal shift Shy at Fznom";
    phy2: Tyre, "1", 8.9094e-5, [-0.05, 0.05], "PAC2002 PHY2 variation of Shy with load";
    phy3: Tyre, "1", 0.031415, [-1.0, 1.0], "PAC2002 PHY3 variation of Shy with camber";
    pvy1: Tyre, "1", 0.037318, [-0.2, 0.2], "PAC2002 PVY1 vertical shift Svy/Fz at Fznom";
    pvy2: Tyre, "1", -0.010049, [-0.2, 0.2], "PAC2002 PVY2 variation of Svy/Fz with load";
    pvy3: Tyre, "1", -0.32931, [-2.0, 2.0], "PAC2002 PVY3 variation of Svy/Fz with camber";
    pvy4: Tyre, "1", -0.69553, [-2.0, 2.0], "PAC2002 PVY4 variation of Svy/Fz with camber and load";
    rby1: Tyre, "1", 7.1433, [0.0, 50.0], "PAC2002 RBY1 slope factor of the combined Fy reduction";
    rby2: Tyre, "1", 9.1916, [-50.0, 50.0], "PAC2002 RBY2 variation of that slope with alpha";
    rby3: Tyre, "1", -0.027856, [-0.5, 0.5], "PAC2002 RBY3 alpha shift in that slope";
    rcy1: Tyre, "1", 1.0719, [0.5, 2.0], "PAC2002 RCY1 shape factor of the combined Fy reduction";
    rey1: Tyre, "1", -0.27572, [-5.0, 1.0], "PAC2002 REY1 curvature of the combined Fy reduction";
    rey2: Tyre, "1", 0.32802, [-5.0, 5.0], "PAC2002 REY2 variation of REY1 with load";
    rhy1: Tyre, "1", 5.7448e-6, [-0.1, 0.1], "PAC2002 RHY1 shift of the combined Fy reduction";
    rhy2: Tyre, "1", -3.1368e-5, [-0.1, 0.1], "PAC2002 RHY2 variation of RHY1 with load";
    rvy1: Tyre, "1", -0.027825, [-1.0, 1.0], "PAC2002 RVY1 kappa-induced side force Svyk/(Muy Fz) at Fznom";
    rvy2: Tyre, "1", 0.053604, [-1.0, 1.0], "PAC2002 RVY2 variation of Svyk/(Muy Fz) with load";
    rvy3: Tyre, "1", -0.27568, [-5.0, 5.0], "PAC2002 RVY3 variation of Svyk/(Muy Fz) with camber";
    rvy4: Tyre, "1", 12.12, [0.0, 100.0], "PAC2002 RVY4 variation of Svyk/(Muy Fz) with alpha";
    rvy5: Tyre, "1", 1.9, [0.0, 10.0], "PAC2002 RVY5 variation of Svyk/(Muy Fz) with kappa";
    rvy6: Tyre, "1", -10.704, [-100.0, 100.0], "PAC2002 RVY6 variation of Svyk/(Muy Fz) with atan(kappa)";
    pty1: Tyre, "1", 2.1439, [0.1, 10.0], "PAC2002 PTY1 peak lateral relaxation length SigAlp0/R0";
    pty2: Tyre, "1", 1.9829, [0.2, 10.0], "PAC2002 PTY2 load (in Fznom) where SigAlp0 peaks";
    qbz1: Tyre, "1", 10.904, [1.0, 30.0], "PAC2002 QBZ1 trail slope factor Bpt at Fznom";
    qbz2: Tyre, "1", -1.8412, [-10.0, 10.0], "PAC2002 QBZ2 variation of Bpt with load";
    qbz3: Tyre, "1", -0.52041, [-10.0, 10.0], "PAC2002 QBZ3 variation of Bpt with load squared";
    qbz4: Tyre, "1", 0.039211, [-5.0, 5.0], "PAC2002 QBZ4 variation of Bpt with camber";
    qbz5: Tyre, "1", 0.41511, [-5.0, 5.0], "PAC2002 QBZ5 variation of Bpt with absolute camber";
    qbz9: Tyre, "1", 8.9846, [0.0, 50.0], "PAC2002 QBZ9 slope factor Br of the residual torque";
    qbz10: Tyre, "1", 0.0, [-5.0, 5.0], "PAC2002 QBZ10 slope factor Br of the residual torque (By Cy part)";
    qcz1: Tyre, "1", 1.2136, [0.5, 2.5], "PAC2002 QCZ1 shape factor Cpt of the pneumatic trail";
    qdz1: Tyre, "1", 0.093509, [0.0, 0.5], "PAC2002 QDZ1 peak trail Dpt/R0 at Fznom";
    qdz2: Tyre, "1", -0.0092183, [-0.2, 0.2], "PAC2002 QDZ2 variation of the peak trail with load";
    qdz3: Tyre, "1", -0.057061, [-5.0, 5.0], "PAC2002 QDZ3 variation of the peak trail with camber";
    qdz4: Tyre, "1", 0.73954, [-10.0, 10.0], "PAC2002 QDZ4 variation of the peak trail with camber squared";
    qdz6: Tyre, "1", -0.0067783, [-0.1, 0.1], "PAC2002 QDZ6 peak residual torque Dmr/(Fz R0)";
    qdz7: Tyre, "1", 0.0052254, [-0.1, 0.1], "PAC2002 QDZ7 variation of Dmr with load";
    qdz8: Tyre, "1", -0.18175, [-5.0, 5.0], "PAC2002 QDZ8 variation of Dmr with camber";
    qdz9: Tyre, "1", 0.029952, [-5.0, 5.0], "PAC2002 QDZ9 variation of Dmr with camber and load";
    qez1: Tyre, "1", -1.5697, [-10.0, 1.0], "PAC2002 QEZ1 trail curvature Ept at Fznom";
    qez2: Tyre, "1", 0.33394, [-10.0, 10.0], "PAC2002 QEZ2 variation of Ept with load";
    qez3: Tyre, "1", 0.0, [-10.0, 10.0], "PAC2002 QEZ3 variation of Ept with load squared";
    qez4: Tyre, "1", 0.26711, [-10.0, 10.0], "PAC2002 QEZ4 variation of Ept with the sign of alpha_t";
    qez5: Tyre, "1", -3.594, [-20.0, 20.0], "PAC2002 QEZ5 variation of Ept with camber and sign of alpha_t";
    qhz1: Tyre, "1", 0.0047326, [-0.1, 0.1], "PAC2002 QHZ1 trail horizontal shift Sht at Fznom";
    qhz2: Tyre, "1", 0.0026687, [-0.1, 0.1], "PAC2002 QHZ2 variation of Sht with load";
    qhz3: Tyre, "1", 0.11998, [-2.0, 2.0], "PAC2002 QHZ3 variation of Sht with camber";
    qhz4: Tyre, "1", 0.059083, [-2.0, 2.0], "PAC2002 QHZ4 variation of Sht with camber and load";
    ssz1: Tyre, "1", 0.033372, [-0.5, 0.5], "PAC2002 SSZ1 lever arm s/R0 of Fx in Mz";
    ssz2: Tyre, "1", 0.0043624, [-0.5, 0.5], "PAC2002 SSZ2 variation of s/R0 with Fy/Fznom";
    ssz3: Tyre, "1", 0.56742, [-5.0, 5.0], "PAC2002 SSZ3 variation of s/R0 with camber";
    ssz4: Tyre, "1", -0.24116, [-5.0, 5.0], "PAC2002 SSZ4 variation of s/R0 with load and camber";
    // ---- aerodynamics (estimates for a late-1980s compact hatchback)
    air_density: Aero, "kg/m3", 1.204, [0.8, 1.5],
        "air density (dry air at 20 degC, 1013 hPa)";
    frontal_area: Aero, "m2", 1.9, [0.5, 10.0],
        "frontal area (estimate: 0.85 x width 1.674 m (CR) x height about 1.34 m)";
    drag_coefficient: Aero, "1", 0.38, [0.0, 1.5],
        "drag coefficient (estimate for a 1980s compact car; unverified)";
    lift_coefficient_front: Aero, "1", 0.10, [-2.0, 2.0],
        "lift coefficient of the front axle share, positive up (estimate)";
    lift_coefficient_rear: Aero, "1", 0.12, [-2.0, 2.0],
        "lift coefficient of the rear axle share, positive up (estimate)";
    // ---- numerics
    slip_v_low: Numerics, "m/s", 1.0, [0.2, 10.0],
        "speed below which slip denominators are held (keeps slips finite at standstill)";
    relaxation_length_min: Numerics, "m", 0.05, [0.005, 1.0],
        "floor of both relaxation lengths (a nearly unloaded tyre stays non-stiff)";
    brake_omega_eps: Numerics, "rad/s", 5.0, [0.5, 40.0],
        "spin speed above which brake and rolling-resistance torque act fully (smooth sign)";
}

/// A value for every reference parameter, in [`REF_PARAM_INFO`] order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefParams {
    /// Values in table order.
    pub v: [f64; N_REF_PARAMS],
}

impl Default for RefParams {
    fn default() -> Self {
        RefParams::escort()
    }
}

/// Name of the default vehicle.
pub const REF_VEHICLE: &str =
    "Ford Escort (Allen et al. 1992 via CommonRoad parameters_vehicle1) + MSC PAC2002 sample tyre";

impl RefParams {
    /// The default vehicle (Ford Escort set).
    pub fn escort() -> Self {
        RefParams {
            v: std::array::from_fn(|i| REF_PARAM_INFO[i].default),
        }
    }

    /// Index of a parameter by name.
    pub fn index_of(name: &str) -> Option<usize> {
        REF_PARAM_INFO.iter().position(|p| p.name == name)
    }

    /// Set by name, refusing unknown names, NaN/inf and values outside the bounds.
    pub fn set_by_name(&mut self, name: &str, value: f64) -> Result<(), String> {
        let i = Self::index_of(name).ok_or_else(|| format!("unknown parameter '{name}'"))?;
        let info = &REF_PARAM_INFO[i];
        if !value.is_finite() || value < info.min || value > info.max {
            return Err(format!(
                "parameter '{name}' = {value} is outside [{}, {}] {}",
                info.min, info.max, info.unit
            ));
        }
        self.v[i] = value;
        Ok(())
    }

    /// Total mass \[kg\].
    pub fn total_mass(&self) -> f64 {
        self.sprung_mass() + self.unsprung_mass_front() + self.unsprung_mass_rear()
    }

    /// Wheelbase \[m\].
    pub fn wheelbase(&self) -> f64 {
        self.sprung_cg_to_front_axle() + self.sprung_cg_to_rear_axle()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_consistent() {
        let mut names = std::collections::HashSet::new();
        for (i, p) in REF_PARAM_INFO.iter().enumerate() {
            assert!(names.insert(p.name), "duplicate {}", p.name);
            assert!(p.min < p.max, "{}", p.name);
            assert!(p.default >= p.min && p.default <= p.max, "{}", p.name);
            assert_eq!(RefParams::index_of(p.name), Some(i));
            assert!(!p.description.is_empty() && !p.description.contains('\n'));
        }
        let p = RefParams::escort();
        // A92 / CommonRoad table, SI: m 1225.9 kg, m_s 1094.5 kg, a 0.884 m, Iz 1538.9 kg m^2
        assert!((p.total_mass() - 1225.89).abs() < 0.01);
        assert!((p.sprung_mass() - 1094.54).abs() < 0.01);
        assert!((p.yaw_inertia() - 1538.85).abs() < 0.01);
        assert!((p.spring_rate_front() - 21890.9).abs() < 0.1);
        assert!((p.tyre_vertical_stiffness() - 189720.7).abs() < 0.1);
        assert!((p.camber_gain_front() + 0.6234).abs() < 1e-4);
        let h = (p.sprung_mass() * p.sprung_cg_height()
            + (p.unsprung_mass_front() + p.unsprung_mass_rear()) * p.unsprung_cg_height())
            / p.total_mass();
        assert!((h - 1.83 * FT).abs() < 1e-9, "whole-car CG height {h}");
        let mut q = p;
        assert!(q.set_by_name("mu", 0.5).is_ok());
        assert!(q.set_by_name("mu", f64::NAN).is_err());
        assert!(q.set_by_name("nope", 1.0).is_err());
    }
}
