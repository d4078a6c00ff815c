//! The reference vehicle model: a 14-DOF class double-track vehicle (sprung mass: longitudinal,
//! lateral, yaw, heave, roll, pitch; four unsprung masses moving vertically; four wheel
//! spins) with tyre relaxation, brake hydraulics and steering compliance, 36 states in all.
//!
//! # Structure (what Vehicle7 does not have)
//!
//! - **Suspension**: a linear spring and damper at each corner between the sprung mass and
//!   the unsprung mass, an anti-roll bar per axle (roll stiffness K_arb, i.e. a force pair
//!   K_arb / T^2 times the left-right difference of the compressions), roll centres (the
//!   lateral link forces act along the line from the contact patch to the roll centre:
//!   geometric load transfer and jacking), camber from body roll and camber gain, and the
//!   tyres as vertical springs with damping. Normal loads come from the tyre deflections, so
//!   load transfer is dynamic (roll, pitch, heave, wheel hop), not quasi-static.
//! - **Sprung-mass roll and pitch** about a roll axis through the roll centres and a pitch axis
//!   at ground level (no anti-dive / anti-squat: the published set gives none), coupled with
//!   the lateral / longitudinal motion (the sprung CG moves when the body rolls or pitches):
//!   m a_y - m_s h' (p' cos phi - p^2 sin phi) = sum Fy,
//!   (I_x + m_s h'^2 cos^2 phi) p' - m_s h' cos phi a_y = m_s g h' sin phi + M_susp + ...,
//!   and the same for pitch (Rajamani, *Vehicle Dynamics and Control*, 2nd ed., sect. 8.x
//!   roll-plane model; CommonRoad multi-body model for the data). The unsprung masses carry
//!   their own share of load transfer directly to the tyres (as for a rigid axle).
//! - **Tyres**: the full PAC2002 Magic Formula of [`crate::tyre::mf_full`] (shifts, camber, combined-slip
//!   curvatures, kappa-induced side force, residual torque) on lagged slips: first-order
//!   relaxation sigma dkappa'/dt = (omega R_e - v_x) - d kappa', sigma_a d(tan alpha')/dt =
//!   v_y - d tan alpha' (d = |v_x| held above `slip_v_low`), with PAC2002's load-dependent
//!   relaxation lengths; load-dependent effective rolling radius (BREFF, DREFF, FREFF) for the
//!   slip and loaded radius R0 - Fz/Cz as the lever arm of Fx; rolling resistance QSY1 Fz R0.
//!   Left tyres use the mirrored property set (as a left-side tyre in Adams), so the car is
//!   left-right symmetric although the set has ply-steer / conicity shifts.
//! - **Brake hydraulics**: dead time (a delay line of the commands) then a first-order lag,
//!   per wheel; the lagged pressure is an output.
//! - **Steering**: ratio and Ackermann geometry, then compliance: each front road wheel turns
//!   by M_k / K_kp, M_k the moment about its kingpin (aligning moment, caster trail times Fy,
//!   scrub radius times Fx).
//! - **Aero**: drag at the sprung CG height, lift at each axle.
//!
//! # Frames, signs, reference point
//!
//! ISO 8855 (CONVENTIONS.md). Planar states vx, vy, yaw rate are those of the whole car's
//! CG (the total-mass CG at rest), so ax = sum Fx / m and ay = sum Fy / m are what an IMU at
//! the CG reads in the yaw frame (no gravity components). Roll phi > 0 lifts the left side
//! (positive in a left turn); pitch theta > 0 is nose down (positive when braking).
//!
//! # Integration
//!
//! Fixed sub-steps of at most `max_substep` (0.5 ms by default) inside each communication
//! step, with the inputs held; brake commands enter the delay line at the communication
//! point. [`Integrator::Ab2`] is the default (2nd order, 1 evaluation per sub-step); its
//! memory is carried across communication steps and kept exact when the inputs jump
//! ([`Ab2Memory`]). Heun and RK4 are there for comparison (the convergence test).

use std::cell::RefCell;
use std::collections::VecDeque;

use super::params::RefParams;
use crate::lanes::{self, sum4, swap_pairs, L4};
use crate::tyre::{mf_full, MfCoefficients, MfExtras, TyreConsts};
use crate::vehicle::Input;
use crate::GRAVITY;

/// Number of states.
pub const REF_NX: usize = 36;

/// Index of the first entry of each state group in the state vector.
pub mod idx {
    /// Longitudinal velocity of the CG (yaw frame) [m/s].
    pub const VX: usize = 0;
    /// Lateral velocity of the CG [m/s].
    pub const VY: usize = 1;
    /// Yaw rate [rad/s].
    pub const R: usize = 2;
    /// Ground-frame x of the CG \[m\].
    pub const X: usize = 3;
    /// Ground-frame y of the CG \[m\].
    pub const Y: usize = 4;
    /// Yaw angle \[rad\].
    pub const YAW: usize = 5;
    /// Heave of the sprung CG from its static position, up \[m\].
    pub const ZS: usize = 6;
    /// Heave velocity [m/s].
    pub const WS: usize = 7;
    /// Roll angle of the sprung mass \[rad\].
    pub const PHI: usize = 8;
    /// Roll rate [rad/s].
    pub const P: usize = 9;
    /// Pitch angle of the sprung mass \[rad\].
    pub const THETA: usize = 10;
    /// Pitch rate [rad/s].
    pub const Q: usize = 11;
    /// Vertical displacement of the unsprung masses from static, up \[m\] (4).
    pub const ZU: usize = 12;
    /// Vertical velocity of the unsprung masses [m/s] (4).
    pub const WU: usize = 16;
    /// Wheel spin speeds [rad/s] (4).
    pub const OMEGA: usize = 20;
    /// Lagged slip ratios kappa' \[1\] (4).
    pub const KAPPA: usize = 24;
    /// Lagged tangents of the slip angles \[1\] (4).
    pub const TAN_ALPHA: usize = 28;
    /// Wheel brake pressures after the hydraulics \[bar\] (4).
    pub const PRESSURE: usize = 32;
}

/// Names of the state entries, in state-vector order.
pub const REF_STATE_NAMES: [&str; REF_NX] = [
    "vx",
    "vy",
    "yaw_rate",
    "x",
    "y",
    "yaw",
    "heave",
    "heave_rate",
    "roll",
    "roll_rate",
    "pitch",
    "pitch_rate",
    "unsprung_z_fl",
    "unsprung_z_fr",
    "unsprung_z_rl",
    "unsprung_z_rr",
    "unsprung_w_fl",
    "unsprung_w_fr",
    "unsprung_w_rl",
    "unsprung_w_rr",
    "wheel_speed_fl",
    "wheel_speed_fr",
    "wheel_speed_rl",
    "wheel_speed_rr",
    "tyre_slip_ratio_fl",
    "tyre_slip_ratio_fr",
    "tyre_slip_ratio_rl",
    "tyre_slip_ratio_rr",
    "tyre_tan_slip_angle_fl",
    "tyre_tan_slip_angle_fr",
    "tyre_tan_slip_angle_rl",
    "tyre_tan_slip_angle_rr",
    "brake_pressure_actual_fl",
    "brake_pressure_actual_fr",
    "brake_pressure_actual_rl",
    "brake_pressure_actual_rr",
];

/// Width [m/s] of the rounded corner of the slip denominator (as in [`crate::wheel`]).
const SLIP_V_ROUND: f64 = 1.0;
/// Smoothing of |v_x| at zero [m/s] in the slip denominator.
const SLIP_V_ABS_EPS: f64 = 0.01;
/// Largest default internal step \[s\] (issue 6: at most 0.5 ms).
pub const MAX_SUBSTEP: f64 = 0.5e-3;

/// Mirror factor of each wheel: -1 left, +1 right (left tyres use the mirrored set).
const MIRROR: L4 = L4::new([-1.0, 1.0, -1.0, 1.0]);

/// Everything derived from the parameters once (positions, preloads, folded tyre constants).
#[derive(Clone, Debug)]
pub struct Derived {
    /// Total mass \[kg\].
    pub m: f64,
    /// Sprung mass \[kg\].
    pub ms: f64,
    /// Unsprung mass of each wheel \[kg\].
    pub mu: L4,
    /// Its reciprocal [1/kg].
    pub inv_mu: L4,
    /// Contact-point x relative to the whole car's CG \[m\].
    pub x: L4,
    /// Contact-point y \[m\].
    pub y: L4,
    /// Corner x relative to the sprung CG \[m\].
    pub xb: L4,
    /// Offset of the sprung CG ahead of the whole car's CG \[m\].
    pub e: f64,
    /// Static spring preloads (sprung-mass weight share) \[N\].
    pub f0: L4,
    /// Static tyre loads \[N\].
    pub fz_static: L4,
    /// Spring rates [N/m].
    pub k: L4,
    /// Damper rates [N.s/m].
    pub c: L4,
    /// Anti-roll bar force per metre of compression difference, front and rear [N/m].
    pub k_arb: [f64; 2],
    /// Jacking factor mirror * 2 h_rc / T per wheel \[1\].
    pub jack: L4,
    /// Camber gain per wheel [rad/m].
    pub camber_gain: L4,
    /// Unsprung load-transfer force per unit lateral acceleration, per wheel \[kg\].
    pub du_lat: L4,
    /// Unsprung load-transfer force per unit longitudinal acceleration, per wheel \[kg\].
    pub du_lon: L4,
    /// The anti-roll bar rates per wheel, [front, front, rear, rear] [N/m].
    pub k_arb_lanes: L4,
    /// The kingpin compliance in the front lanes, 0 in the rear ones [rad/(N.m)].
    pub kingpin_lanes: L4,
    /// Tyre vertical stiffness [N/m] and damping [N.s/m].
    pub kt: f64,
    /// Tyre vertical damping [N.s/m].
    pub ct: f64,
    /// Roll lever arm h' (sprung CG above the roll axis) \[m\].
    pub h_roll: f64,
    /// Pitch lever arm (sprung CG above the ground-level pitch axis) \[m\].
    pub h_pitch: f64,
    /// Folded Magic Formula constants: Vehicle7's set and the full set's extras.
    pub tyre: (TyreConsts<f64>, MfExtras<f64>),
    /// The same constants in every lane (built once here, not at every step).
    pub tyre_lanes: LaneTyre,
    /// Brake gain per wheel [N.m/bar].
    pub brake_gain: L4,
    /// Wheel inertia [kg.m2].
    pub inv_j: f64,
    /// Front kingpin compliance [rad/(N.m)].
    pub inv_kingpin: f64,
    /// 1 / Fz0 [1/N].
    pub inv_fz0: f64,
    /// Fz0 / tyre vertical stiffness \[m\].
    pub fz0_over_kt: f64,
    /// 1 / tyre vertical stiffness [m/N].
    pub inv_kt: f64,
    /// R0 / Fz0 [m/N].
    pub r0_over_fz0: f64,
    /// 1 / (PTY2 Fz0) [1/N].
    pub inv_pty2_fz0: f64,
    /// 2 PTY1 R0 \[m\].
    pub two_pty1_r0: f64,
    /// QSY1 R0 \[m\].
    pub qsy1_r0: f64,
    /// 1 / brake_omega_eps [s/rad].
    pub inv_omega_eps: f64,
    /// 1 / brake_lag [1/s].
    pub inv_brake_lag: f64,
    /// 1 / sprung mass [1/kg].
    pub inv_ms: f64,
    /// 1 / yaw inertia [1/(kg.m2)].
    pub inv_yaw_inertia: f64,
}

impl Derived {
    /// Derive from the parameters.
    pub fn new(p: &RefParams) -> Self {
        let g = GRAVITY;
        let (a, b) = (p.sprung_cg_to_front_axle(), p.sprung_cg_to_rear_axle());
        let l = a + b;
        let ms = p.sprung_mass();
        let (muf, mur) = (p.unsprung_mass_front(), p.unsprung_mass_rear());
        let m = ms + muf + mur;
        // whole-car CG relative to the sprung CG, along x
        let xc = (muf * a - mur * b) / m;
        let e = -xc;
        let (tf, tr) = (p.track_front(), p.track_rear());
        let xf = a + e;
        let xr = -b + e;
        let f0f = ms * g * b / (2.0 * l);
        let f0r = ms * g * a / (2.0 * l);
        let mu = L4::new([muf * 0.5, muf * 0.5, mur * 0.5, mur * 0.5]);
        let f0 = L4::new([f0f, f0f, f0r, f0r]);
        let h_ra = (p.roll_centre_height_front() * b + p.roll_centre_height_rear() * a) / l;
        let jf = 2.0 * p.roll_centre_height_front() / tf;
        let jr = 2.0 * p.roll_centre_height_rear() / tr;
        let hu = p.unsprung_cg_height();
        let mu_total = muf + mur;
        let lat_f = 2.0 * (muf * 0.5) * hu / tf;
        let lat_r = 2.0 * (mur * 0.5) * hu / tr;
        let lon = mu_total * hu / (2.0 * l);
        let tyre = TyreConsts::from_coefficients(&coefficients(p));
        Derived {
            m,
            ms,
            mu,
            inv_mu: L4::ONE / mu,
            x: L4::new([xf, xf, xr, xr]),
            y: L4::new([tf * 0.5, -tf * 0.5, tr * 0.5, -tr * 0.5]),
            xb: L4::new([a, a, -b, -b]),
            e,
            f0,
            fz_static: f0 + mu * g,
            k: L4::new([
                p.spring_rate_front(),
                p.spring_rate_front(),
                p.spring_rate_rear(),
                p.spring_rate_rear(),
            ]),
            c: L4::new([
                p.damper_rate_front(),
                p.damper_rate_front(),
                p.damper_rate_rear(),
                p.damper_rate_rear(),
            ]),
            k_arb: [
                p.anti_roll_front() / (tf * tf),
                p.anti_roll_rear() / (tr * tr),
            ],
            k_arb_lanes: L4::new([
                p.anti_roll_front() / (tf * tf),
                p.anti_roll_front() / (tf * tf),
                p.anti_roll_rear() / (tr * tr),
                p.anti_roll_rear() / (tr * tr),
            ]),
            kingpin_lanes: L4::new([
                1.0 / p.kingpin_stiffness(),
                1.0 / p.kingpin_stiffness(),
                0.0,
                0.0,
            ]),
            jack: MIRROR * L4::new([jf, jf, jr, jr]),
            camber_gain: L4::new([
                p.camber_gain_front(),
                p.camber_gain_front(),
                p.camber_gain_rear(),
                p.camber_gain_rear(),
            ]),
            du_lat: MIRROR * L4::new([lat_f, lat_f, lat_r, lat_r]),
            du_lon: L4::new([-lon, -lon, lon, lon]),
            kt: p.tyre_vertical_stiffness(),
            ct: p.tyre_vertical_damping(),
            h_roll: p.sprung_cg_height() - h_ra,
            h_pitch: p.sprung_cg_height(),
            tyre_lanes: LaneTyre {
                consts: tyre.0.map(L4::splat),
                extras: tyre.1.map(L4::splat),
            },
            tyre,
            brake_gain: L4::new([
                p.brake_gain_front(),
                p.brake_gain_front(),
                p.brake_gain_rear(),
                p.brake_gain_rear(),
            ]),
            inv_j: 1.0 / p.wheel_inertia(),
            inv_kingpin: 1.0 / p.kingpin_stiffness(),
            inv_fz0: 1.0 / p.tyre_fz0(),
            fz0_over_kt: p.tyre_fz0() / p.tyre_vertical_stiffness(),
            inv_kt: 1.0 / p.tyre_vertical_stiffness(),
            r0_over_fz0: p.tyre_r0() * (1.0 / p.tyre_fz0()),
            inv_pty2_fz0: (1.0 / p.tyre_fz0()) / p.pty2(),
            two_pty1_r0: 2.0 * p.pty1() * p.tyre_r0(),
            qsy1_r0: p.qsy1() * p.tyre_r0(),
            inv_omega_eps: 1.0 / p.brake_omega_eps(),
            inv_brake_lag: 1.0 / p.brake_lag(),
            inv_ms: 1.0 / ms,
            inv_yaw_inertia: 1.0 / p.yaw_inertia(),
        }
    }
}

/// The Magic Formula coefficient set of the parameters (road friction included).
pub fn coefficients(p: &RefParams) -> MfCoefficients {
    MfCoefficients {
        fz0: p.tyre_fz0(),
        r0: p.tyre_r0(),
        mu: p.mu(),
        pcx1: p.pcx1(),
        pdx1: p.pdx1(),
        pdx2: p.pdx2(),
        pdx3: p.pdx3(),
        pex1: p.pex1(),
        pex2: p.pex2(),
        pex3: p.pex3(),
        pex4: p.pex4(),
        pkx1: p.pkx1(),
        pkx2: p.pkx2(),
        pkx3: p.pkx3(),
        phx1: p.phx1(),
        phx2: p.phx2(),
        pvx1: p.pvx1(),
        pvx2: p.pvx2(),
        rbx1: p.rbx1(),
        rbx2: p.rbx2(),
        rcx1: p.rcx1(),
        rex1: p.rex1(),
        rex2: p.rex2(),
        rhx1: p.rhx1(),
        pcy1: p.pcy1(),
        pdy1: p.pdy1(),
        pdy2: p.pdy2(),
        pdy3: p.pdy3(),
        pey1: p.pey1(),
        pey2: p.pey2(),
        pey3: p.pey3(),
        pey4: p.pey4(),
        pky1: p.pky1(),
        pky2: p.pky2(),
        pky3: p.pky3(),
        phy1: p.phy1(),
        phy2: p.phy2(),
        phy3: p.phy3(),
        pvy1: p.pvy1(),
        pvy2: p.pvy2(),
        pvy3: p.pvy3(),
        pvy4: p.pvy4(),
        rby1: p.rby1(),
        rby2: p.rby2(),
        rby3: p.rby3(),
        rcy1: p.rcy1(),
        rey1: p.rey1(),
        rey2: p.rey2(),
        rhy1: p.rhy1(),
        rhy2: p.rhy2(),
        rvy1: p.rvy1(),
        rvy2: p.rvy2(),
        rvy3: p.rvy3(),
        rvy4: p.rvy4(),
        rvy5: p.rvy5(),
        rvy6: p.rvy6(),
        qbz1: p.qbz1(),
        qbz2: p.qbz2(),
        qbz3: p.qbz3(),
        qbz4: p.qbz4(),
        qbz5: p.qbz5(),
        qbz9: p.qbz9(),
        qbz10: p.qbz10(),
        qcz1: p.qcz1(),
        qdz1: p.qdz1(),
        qdz2: p.qdz2(),
        qdz3: p.qdz3(),
        qdz4: p.qdz4(),
        qdz6: p.qdz6(),
        qdz7: p.qdz7(),
        qdz8: p.qdz8(),
        qdz9: p.qdz9(),
        qez1: p.qez1(),
        qez2: p.qez2(),
        qez3: p.qez3(),
        qez4: p.qez4(),
        qez5: p.qez5(),
        qhz1: p.qhz1(),
        qhz2: p.qhz2(),
        qhz3: p.qhz3(),
        qhz4: p.qhz4(),
        ssz1: p.ssz1(),
        ssz2: p.ssz2(),
        ssz3: p.ssz3(),
        ssz4: p.ssz4(),
    }
}

/// Kinematic road-wheel angles [FL, FR] for a steering-wheel angle: mean angle swa / ratio,
/// Ackermann factor `ack` (cot d_out - cot d_in = ack T_f / L), as [`crate::steering`].
pub fn kinematic_angles(p: &RefParams, swa: f64) -> [f64; 2] {
    let d = swa / p.steering_ratio();
    if p.ackermann() == 0.0 {
        return [d, d];
    }
    let l = p.wheelbase();
    let tan_d = d.tan();
    let k = p.ackermann() * p.track_front() * 0.5 * tan_d;
    let l_min = l * 0.1;
    [
        (l * tan_d / (l - k).max(l_min)).atan(),
        (l * tan_d / (l + k).max(l_min)).atan(),
    ]
}

/// Per-substep quantities that only depend on inputs: kinematic steer, drive torques, the
/// delayed brake commands.
#[derive(Clone, Copy, Debug, Default)]
pub struct Prepared {
    /// Kinematic road-wheel angles [FL, FR] \[rad\].
    pub delta_kin: [f64; 2],
    /// Drive torques [N.m].
    pub drive: L4,
    /// Brake pressure commands after the dead time \[bar\].
    pub pressure_delayed: L4,
}

impl Prepared {
    /// True when every entry has the same bits in `other`.
    pub fn same_bits(&self, other: &Prepared) -> bool {
        let flat = |p: &Prepared| {
            let ([a, b], t, c) = (
                p.delta_kin,
                p.drive.to_array(),
                p.pressure_delayed.to_array(),
            );
            [a, b, t[0], t[1], t[2], t[3], c[0], c[1], c[2], c[3]]
        };
        same_bits(&flat(self), &flat(other))
    }
}

/// The tyre constants in every lane.
#[derive(Clone, Copy, Debug)]
pub struct LaneTyre {
    /// Vehicle7's folded set.
    pub consts: TyreConsts<L4>,
    /// The full set's extras.
    pub extras: MfExtras<L4>,
}

/// Four consecutive state entries as lanes.
#[inline(always)]
fn four(s: &[f64; REF_NX], i: usize) -> L4 {
    L4::new([s[i], s[i + 1], s[i + 2], s[i + 3]])
}

/// Write lanes `v` to four consecutive state entries.
#[inline(always)]
fn put(s: &mut [f64; REF_NX], i: usize, v: L4) {
    s[i..i + 4].copy_from_slice(v.as_array());
}

/// What an evaluation computes from the state alone, before the road-wheel angles enter:
/// body trigonometry, suspension forces, tyre loads, camber, the tyre forces (of the lagged
/// slips) and the kingpin moments, rolling radii and relaxation lengths. The steering-wheel
/// angle, drive torques and brake commands enter only after these ([`finish`]), so the AB2
/// memory keeps them and a new steering angle costs the rest of one evaluation, not a
/// restart ([`Ab2Memory`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StateTerms {
    /// sin roll, sin pitch, cos roll, cos pitch.
    pub trig: [f64; 4],
    /// Suspension compression from static \[m\].
    pub comp: L4,
    /// Spring and damper forces (static preload excluded) \[N\].
    pub fs: L4,
    /// Anti-roll bar forces \[N\].
    pub farb: L4,
    /// Tyre normal loads \[N\].
    pub fz: L4,
    /// Camber, outward positive \[rad\].
    pub camber: L4,
    /// Longitudinal tyre forces, wheel axes \[N\].
    pub fx: L4,
    /// Lateral tyre forces, wheel axes \[N\].
    pub fy: L4,
    /// Aligning moments [N.m].
    pub mz: L4,
    /// Moments about the kingpins [N.m] (front lanes; the rear ones are not used).
    pub mk: L4,
    /// Effective rolling radii \[m\].
    pub re: L4,
    /// Loaded radii \[m\].
    pub rl: L4,
    /// Longitudinal relaxation lengths \[m\].
    pub sig_k: L4,
    /// 1 + x^2 of the lateral relaxation length \[1\].
    pub q_a: L4,
    /// max(n, smin q): the lateral relaxation length times `q_a` \[m\].
    pub sig_a_q: L4,
}

/// The first part of an evaluation at state `s`: everything that depends on the state only
/// ([`StateTerms`]), with the four tyres in lanes of `V`.
#[inline(always)]
pub fn state_terms(p: &RefParams, d: &Derived, s: &[f64; REF_NX]) -> StateTerms {
    use idx::*;
    let sp = L4::splat;
    let tyre = &d.tyre_lanes;
    let mirror = MIRROR;
    let (zs, ws, phi, pr, th, q) = (s[ZS], s[WS], s[PHI], s[P], s[THETA], s[Q]);
    let (zu, wu, kap, tal) = (four(s, ZU), four(s, WU), four(s, KAPPA), four(s, TAN_ALPHA));
    // lanes 2, 3 (the rear wheels; lanes 0, 1 the front)
    let rear = lanes::lt(sp(0.5), L4::new([0.0, 0.0, 1.0, 1.0]));
    // sin and cos of roll and pitch in one kernel call
    let trig = lanes::sin_or_cos(L4::new([phi, th, phi, th]), rear).to_array();
    let (sphi, sth, cphi, cth) = (trig[0], trig[1], trig[2], trig[3]);
    let (xb, y) = (d.xb, d.y);

    // ---- suspension: compressions, spring + damper forces (static preload excluded)
    let zb = y.mul_add(sp(sphi), xb.mul_neg_add(sp(sth), sp(zs)));
    let wb = y.mul_add(sp(cphi * pr), xb.mul_neg_add(sp(cth * q), sp(ws)));
    let comp = zu - zb;
    let comp_rate = wu - wb;
    let fs = d.k.mul_add(comp, d.c * comp_rate);
    // anti-roll bars: K_arb / T^2 (c_left - c_right), the opposite force on the right wheel
    let farb = d.k_arb_lanes * (comp - swap_pairs(comp));

    // ---- tyre loads from the tyre deflections, camber
    let fz_static = d.fz_static;
    let fz = lanes::max_c(
        wu.mul_neg_add(sp(d.ct), zu.mul_neg_add(sp(d.kt), fz_static)),
        0.0,
    );
    let camber = d.camber_gain.mul_add(comp, mirror * phi);

    // ---- tyre forces from the lagged slips (left tyres mirrored)
    let f = mf_full(&tyre.consts, &tyre.extras, fz, mirror * tal, kap, camber);
    let (fx, fy, mz) = (f.fx, mirror * f.fy, mirror * f.mz);

    // ---- steering compliance: the moment about each front kingpin turns the wheel
    let mk = (mirror * fx).mul_add(
        sp(p.scrub_radius()),
        fy.mul_neg_add(sp(p.mechanical_trail()), mz),
    );

    // ---- rolling radii, relaxation lengths (PAC2002)
    let r0 = sp(p.tyre_r0());
    let rho = fz * d.inv_fz0;
    let re = lanes::atan(rho * p.breff())
        .mul_add(sp(p.dreff()), rho * p.freff())
        .mul_neg_add(sp(d.fz0_over_kt), r0);
    let rl = fz.mul_neg_add(sp(d.inv_kt), r0);
    let dfz = rho - 1.0;
    let smin = p.relaxation_length_min();
    let sig_k = lanes::max_c(
        fz * dfz.mul_add(sp(p.ptx2()), sp(p.ptx1())) * lanes::exp(dfz * -p.ptx3()) * d.r0_over_fz0,
        smin,
    );
    // sigma_alpha = max(n / q, smin) with q = xk^2 + 1 >= 1, i.e. max(n, smin q) / q
    let xk = fz * d.inv_pty2_fz0;
    let q_a = xk.mul_add(xk, sp(1.0));
    let n_a = xk * d.two_pty1_r0 * camber.abs().mul_neg_add(sp(p.pky3()), sp(1.0));
    let smin_q = q_a * smin;
    let sig_a_q = lanes::select(lanes::lt(n_a, smin_q), smin_q, n_a);
    StateTerms {
        trig,
        comp,
        fs,
        farb,
        fz,
        camber,
        fx,
        fy,
        mz,
        mk,
        re,
        rl,
        sig_k,
        q_a,
        sig_a_q,
    }
}

/// The model's right-hand side at state `s` (and, if `diag` is given, the outputs there),
/// with the four tyres in lanes.
#[inline(always)]
pub fn evaluate(
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    s: &[f64; REF_NX],
    diag: Option<&mut RefOutputs>,
) -> ([f64; REF_NX], StateTerms) {
    let t = state_terms(p, d, s);
    (finish(p, d, pre, s, &t, diag), t)
}

/// The second part of an evaluation: the right-hand side at state `s` from its
/// [`StateTerms`] `t` and the inputs `pre` (road-wheel angles, drive torques, delayed brake
/// commands); the outputs at `s` go to `diag` if given.
#[inline(always)]
pub fn finish(
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    s: &[f64; REF_NX],
    t: &StateTerms,
    diag: Option<&mut RefOutputs>,
) -> [f64; REF_NX] {
    use idx::*;
    let g = GRAVITY;
    let sp = L4::splat;
    let (vx, vy, r, yaw) = (s[VX], s[VY], s[R], s[YAW]);
    let (ws, pr, q) = (s[WS], s[P], s[Q]);
    let (wu, om, kap, tal, pb) = (
        four(s, WU),
        four(s, OMEGA),
        four(s, KAPPA),
        four(s, TAN_ALPHA),
        four(s, PRESSURE),
    );
    let [sphi, sth, cphi, cth] = t.trig;
    let (fz, fx, fy, mz) = (t.fz, t.fx, t.fy, t.mz);
    // lanes 0, 1 (the front wheels; lanes 2, 3 the rear)
    let front = lanes::lt(L4::new([0.0, 0.0, 1.0, 1.0]), sp(0.5));
    let (xb, y, x) = (d.xb, d.y, d.x);

    // lanes: the two front road-wheel angles, the yaw angle (mk * 0 adds nothing), 0; their
    // sines and cosines in one call, the rear lanes exactly (0, 1)
    let angles = t.mk.mul_add(
        d.kingpin_lanes,
        L4::new([pre.delta_kin[0], pre.delta_kin[1], yaw, 0.0]),
    );
    let (sdy, cdy) = lanes::sin_cos(angles);
    let sd = lanes::select(front, sdy, sp(0.0));
    let cd = lanes::select(front, cdy, sp(1.0));
    let (sy, cy) = (sdy.to_array()[2], cdy.to_array()[2]);

    // ---- forces in the yaw frame, contact-point velocities in wheel axes
    let fxb = fy.mul_neg_add(sd, fx * cd);
    let fyb = fx.mul_add(sd, fy * cd);
    let vxc = y.mul_neg_add(sp(r), sp(vx));
    let vyc = x.mul_add(sp(r), sp(vy));
    let vxw = vxc.mul_add(cd, vyc * sd);
    let vyw = vxc.mul_neg_add(sd, vyc * cd);
    let den = lanes::smooth_max(
        lanes::smooth_abs(vxw, SLIP_V_ABS_EPS),
        sp(p.slip_v_low()),
        SLIP_V_ROUND,
    );

    // ---- lagged slips: dkappa = a / sigma_kappa, dtan = b q / (sigma_alpha q): one
    //      division for both
    let (sig_k, sig_a_q) = (t.sig_k, t.sig_a_q);
    let slip_num = om.mul_add(t.re, -vxw);
    let inv = sp(1.0) / (sig_k * sig_a_q);
    let dkap = den.mul_neg_add(kap, slip_num) * (sig_a_q * inv);
    let dtal = den.mul_neg_add(tal, vyw) * (t.q_a * sig_k * inv);

    // ---- wheel spin, brakes
    let tb = d.brake_gain * lanes::max_c(pb, 0.0);
    let my = fz * d.qsy1_r0;
    let sgn = lanes::smooth_sign(om * d.inv_omega_eps);
    let dom = om.mul_neg_add(
        sp(p.wheel_damping()),
        t.rl.mul_neg_add(fx, (tb + my).mul_neg_add(sgn, pre.drive)),
    ) * d.inv_j;
    let dpb = (pre.pressure_delayed - pb) * d.inv_brake_lag;

    // ---- aero
    let v2 = vx * vx + vy * vy;
    let qa = 0.5 * p.air_density() * p.frontal_area();
    let drag = qa * p.drag_coefficient() * vx * v2.sqrt();
    let lift = [
        qa * p.lift_coefficient_front() * v2,
        qa * p.lift_coefficient_rear() * v2,
    ];

    // ---- whole car: forces and yaw moment; sprung mass: jacking, heave, roll (about the
    //      roll axis), pitch (ground-level axis). Wheel sums four at a time.
    let jack = d.jack * fyb;
    let fsa = t.fs + t.farb;
    let fv = fsa + jack;
    let sums1 = sum4(fxb, fyb, y.mul_neg_add(fxb, x * fyb), mz).to_array();
    let sums2 = sum4(fv, y * fsa, xb * fv, sp(0.0)).to_array();
    let sfx = sums1[0] - drag;
    let sfy = sums1[1];
    let smz = sums1[2] + sums1[3];
    let (m, ms) = (d.m, d.ms);
    let dws = (sums2[0] + lift[0] + lift[1]) * d.inv_ms;
    let mx = sums2[1];
    let my_p =
        -sums2[2] - d.xb.as_array()[0] * lift[0] - d.xb.as_array()[2] * lift[1] - drag * d.h_pitch;
    // lateral / roll: [m, -ms h c; -ms h c, Ix + ms h^2 c^2] [ay_o; p'] = [r1; r2]
    let h = d.h_roll;
    let b12 = -ms * h * cphi;
    let a22 = p.roll_inertia() + ms * h * h * cphi * cphi;
    let r1 = sfy - ms * h * pr * pr * sphi;
    let r2 = ms * g * h * sphi + mx + ms * h * h * cphi * sphi * pr * pr;
    let det = m * a22 - b12 * b12;
    // longitudinal / pitch: [m, ms h c; ms h c, Iy + ms h^2 c^2] [ax_o; q'] = [s1; s2]
    let hp = d.h_pitch;
    let c12 = ms * hp * cth;
    let b22 = p.pitch_inertia() + ms * hp * hp * cth * cth;
    let s1 = sfx + ms * hp * q * q * sth;
    let s2 = ms * g * hp * sth + my_p + ms * hp * hp * cth * sth * q * q;
    let det_p = m * b22 - c12 * c12;
    // one division for both determinants
    let inv = 1.0 / (det * det_p);
    let (inv_det, inv_det_p) = (det_p * inv, det * inv);
    let ay_o = (r1 * a22 - b12 * r2) * inv_det;
    let dp = (m * r2 - b12 * r1) * inv_det;
    let ax_o = (s1 * b22 - c12 * s2) * inv_det_p;
    let dq = (m * s2 - c12 * s1) * inv_det_p;

    // ---- unsprung masses (their own load transfer goes straight to the tyres)
    let du = d.du_lat * ay_o + d.du_lon * ax_o;
    let dwu = (fz - d.fz_static - t.fs - t.farb - jack - du) * d.inv_mu;

    // written four entries at a time, as the integrators read it (`LaneState`): a wider or
    // narrower read of entries just stored would wait for the stores (no store forwarding)
    let body = [
        [
            ax_o + vy * r,
            ay_o - vx * r,
            smz * d.inv_yaw_inertia,
            vx * cy - vy * sy,
        ],
        [vx * sy + vy * cy, r, ws, dws],
        [pr, dp, q, dq],
    ];
    let mut dx = [0.0; REF_NX];
    for (i, v) in body.into_iter().map(L4::new).enumerate() {
        put(&mut dx, 4 * i, v);
    }
    for (i, v) in [wu, dwu, dom, dkap, dtal, dpb].into_iter().enumerate() {
        put(&mut dx, ZU + 4 * i, v);
    }
    if let Some(o) = diag {
        // the outputs, in place (the state's own entries, then what was computed)
        let a = |v: L4| v.to_array();
        let st = |i: usize| [s[i], s[i + 1], s[i + 2], s[i + 3]];
        let delta = a(angles);
        let tan_slip = vyw / den;
        *o = RefOutputs {
            vx,
            vy,
            ax: sfx / m,
            ay: sfy / m,
            yaw_rate: r,
            yaw,
            x: s[X],
            y: s[Y],
            // atan2 by the lane kernel where v_x > 0 (the ratio is then finite), else libm's
            beta: if vx > 0.0 {
                lanes::atan(sp(vy / vx)).to_array()[0]
            } else {
                vy.atan2(vx)
            },
            roll: s[PHI],
            pitch: s[THETA],
            roll_rate: pr,
            pitch_rate: q,
            heave: s[ZS],
            wheel_speed: st(OMEGA),
            slip_ratio: a(slip_num / den),
            slip_angle: a(lanes::atan(tan_slip)),
            tyre_slip_ratio: st(KAPPA),
            tyre_slip_angle: a(lanes::atan(tal)),
            fz: a(fz),
            road_wheel_angle: [delta[0], delta[1]],
            brake_pressure_actual: st(PRESSURE),
            brake_torque: a(tb),
            tyre_fx: a(fx),
            tyre_fy: a(fy),
            tyre_mz: a(mz),
            camber: a(t.camber),
            suspension_compression: a(t.comp),
            rolling_radius: a(t.re),
            aero_drag: drag,
            aero_lift: lift,
        };
    }
    dx
}

/// One evaluation of the model ([`evaluate`]), compiled once: the integrators call it through
/// here, so the sub-step loop holds no inlined copies of the model (one copy fits the
/// instruction cache; five did not). Its [`StateTerms`] go to `terms` if given.
#[inline(never)]
pub fn eval(
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    s: &[f64; REF_NX],
    diag: Option<&mut RefOutputs>,
    terms: Option<&mut StateTerms>,
) -> [f64; REF_NX] {
    let (dx, t) = evaluate(p, d, pre, s, diag);
    if let Some(out) = terms {
        *out = t;
    }
    dx
}

/// [`finish`] alone, compiled once: the right-hand side at `s` from its known [`StateTerms`]
/// (the same bits as [`eval`] at `s`).
#[inline(never)]
pub fn eval_finish(
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    s: &[f64; REF_NX],
    terms: &StateTerms,
) -> [f64; REF_NX] {
    finish(p, d, pre, s, terms, None)
}

/// Fixed-step scheme of the sub-steps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Integrator {
    /// Two-step Adams-Bashforth, 2nd order, 1 evaluation per sub-step (the derivative of the
    /// previous sub-step is kept; variable-step form; a Heun step starts it). The default:
    /// half the cost of Heun at the same order (CarSim's default is a 2nd-order Adams
    /// method too).
    #[default]
    Ab2,
    /// Heun's method (explicit trapezoid), 2nd order, 2 evaluations per sub-step.
    Heun,
    /// Classical Runge-Kutta, 4th order, 4 evaluations per sub-step (for convergence checks).
    Rk4,
}

/// The multistep memory of [`Integrator::Ab2`]: the derivative at the start of the previous
/// sub-step, what it was computed from, and that sub-step's length.
///
/// The inputs jump at communication points. Drive torques and delayed brake commands enter
/// one equation each, linearly, so the derivative is corrected in place; a new steering
/// angle enters through the road-wheel angles, after the [`StateTerms`] (which depend on the
/// state only): the derivative is then recomputed at the kept state from the kept terms
/// ([`eval_finish`], about a third of an evaluation) before the next sub-step uses it.
/// Either way AB2 continues on the current right-hand side, exactly, without a restart.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ab2Memory {
    /// The derivative \[per s\].
    pub f: [f64; REF_NX],
    /// The length of the sub-step it started \[s\].
    pub h: f64,
    /// The state it was evaluated at.
    pub x: [f64; REF_NX],
    /// The delayed brake command it was evaluated with \[bar\].
    pub pressure: L4,
    /// The state's [`StateTerms`], if `has_terms`.
    pub terms: StateTerms,
    /// False after a restore: the terms are then recomputed when needed.
    pub has_terms: bool,
    /// The steering changed since `f` was computed: recompute it before use.
    pub stale: bool,
}

/// x + a k, element-wise.
#[inline(always)]
fn axpy(x: &[f64; REF_NX], a: f64, k: &[f64; REF_NX]) -> [f64; REF_NX] {
    let mut out = *x;
    for (o, ki) in out.iter_mut().zip(k) {
        *o += ki * a;
    }
    out
}

/// A Heun step of length `h` from `s` whose first stage `k1` is known.
#[inline(always)]
fn heun(
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    s: &[f64; REF_NX],
    k1: &[f64; REF_NX],
    h: f64,
) -> [f64; REF_NX] {
    let k2 = eval(p, d, pre, &axpy(s, h, k1), None, None);
    let h2 = 0.5 * h;
    let mut out = *s;
    for i in 0..REF_NX {
        out[i] += (k1[i] + k2[i]) * h2;
    }
    out
}

/// What the outputs evaluated at a state, left for the next step's first sub-step.
#[derive(Clone, Copy, Debug)]
struct Known {
    /// The state.
    x: [f64; REF_NX],
    /// Its [`StateTerms`].
    terms: StateTerms,
    /// The inputs of that evaluation.
    pre: Prepared,
    /// The derivative at `x` under `pre`.
    f: [f64; REF_NX],
}

/// The derivative at `s` (the state of `known`, if given): the known one when the inputs
/// are those it was computed with (same bits; read in place), else from the known
/// [`StateTerms`] (the rest of an evaluation, the same bits), else a whole evaluation, both
/// into `fresh`; the terms go to `terms` if given.
#[inline(always)]
fn first_stage<'a>(
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    s: &[f64; REF_NX],
    known: Option<&'a Known>,
    terms: Option<&mut StateTerms>,
    fresh: &'a mut [f64; REF_NX],
) -> &'a [f64; REF_NX] {
    match known {
        Some(k) => {
            if let Some(out) = terms {
                *out = k.terms;
            }
            if k.pre.same_bits(pre) {
                return &k.f;
            }
            *fresh = eval_finish(p, d, pre, s, &k.terms);
        }
        None => *fresh = eval(p, d, pre, s, None, terms),
    }
    fresh
}

/// One sub-step of length `h` from `s` (whose [`StateTerms`] may be `known`); `last`: no
/// further sub-step follows in this call (so the AB2 memory must keep its state's terms).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn substep(
    method: Integrator,
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    s: &mut [f64; REF_NX],
    h: f64,
    memory: &mut Option<Ab2Memory>,
    known: Option<&Known>,
    last: bool,
) {
    match method {
        Integrator::Ab2 => match memory {
            Some(m) => {
                // the terms go to the memory, which needs them only when it is kept past the
                // step (a new steering angle then recomputes its derivative from them): a
                // following sub-step replaces them, so they are not copied before one
                let mut fresh = [0.0; REF_NX];
                let terms = if last { Some(&mut m.terms) } else { None };
                let k1 = first_stage(p, d, pre, s, known, terms, &mut fresh);
                m.has_terms = last;
                let w = 0.5 * h / m.h;
                let (a, b) = ((1.0 + w) * h, w * h);
                // one pass, four entries at a time as `finish` wrote them: the update, and the
                // memory becomes this sub-step's (no copies)
                let (av, bv) = (L4::splat(a), L4::splat(b));
                for i in (0..REF_NX).step_by(4) {
                    let (x, k) = (four(s, i), four(k1, i));
                    put(s, i, x + (k * av - four(&m.f, i) * bv));
                    put(&mut m.x, i, x);
                    put(&mut m.f, i, k);
                }
                m.h = h;
                m.pressure = pre.pressure_delayed;
                m.stale = false;
            }
            None => {
                let mut terms = StateTerms::default();
                let k1 = *first_stage(p, d, pre, s, known, Some(&mut terms), &mut [0.0; REF_NX]);
                *memory = Some(Ab2Memory {
                    f: k1,
                    h,
                    x: *s,
                    pressure: pre.pressure_delayed,
                    terms,
                    has_terms: true,
                    stale: false,
                });
                *s = heun(p, d, pre, s, &k1, h);
            }
        },
        Integrator::Heun => {
            let k1 = *first_stage(p, d, pre, s, known, None, &mut [0.0; REF_NX]);
            *s = heun(p, d, pre, s, &k1, h);
        }
        Integrator::Rk4 => {
            let k1 = *first_stage(p, d, pre, s, known, None, &mut [0.0; REF_NX]);
            let k2 = eval(p, d, pre, &axpy(s, 0.5 * h, &k1), None, None);
            let k3 = eval(p, d, pre, &axpy(s, 0.5 * h, &k2), None, None);
            let k4 = eval(p, d, pre, &axpy(s, h, &k3), None, None);
            let h6 = h / 6.0;
            for i in 0..REF_NX {
                s[i] += (k1[i] + (k2[i] + k3[i]) * 2.0 + k4[i]) * h6;
            }
        }
    }
}

/// Sub-steps of length `h` with the same prepared inputs, except the delayed brake command
/// (one entry of `delayed` per sub-step).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn substeps(
    method: Integrator,
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    delayed: &[L4],
    s: &mut [f64; REF_NX],
    h: f64,
    memory: &mut Option<Ab2Memory>,
    mut known: Option<&Known>,
) {
    let mut pre = *pre;
    if let Some(m) = memory.as_mut().filter(|m| m.stale) {
        // A new steering angle: the derivative at the kept state under the current inputs
        // (the kept state's own delayed brake command).
        let at = Prepared {
            pressure_delayed: m.pressure,
            ..pre
        };
        m.f = if m.has_terms {
            eval_finish(p, d, &at, &m.x, &m.terms)
        } else {
            eval(p, d, &at, &m.x, None, Some(&mut m.terms))
        };
        m.has_terms = true;
        m.stale = false;
    }
    for (j, pd) in delayed.iter().enumerate() {
        // The memory is the derivative under the delayed pressure of its own sub-step. That
        // pressure enters only the hydraulic lag, linearly (dp/dt = (p_d - p) / lag), so a
        // new command coming into force turns the memory into the derivative under the new
        // one by adding (p_d,new - p_d,old) / lag: AB2 then continues on the current
        // right-hand side (second order kept, no restart needed).
        if let Some(m) = memory.as_mut() {
            for i in 0..4 {
                m.f[idx::PRESSURE + i] +=
                    (pd.as_array()[i] - m.pressure.as_array()[i]) * d.inv_brake_lag;
            }
            m.pressure = *pd;
        }
        pre.pressure_delayed = *pd;
        let last = j + 1 == delayed.len();
        substep(method, p, d, &pre, s, h, memory, known.take(), last);
    }
}

/// One evaluation of the model at `s` (the outputs there to `diag`, its [`StateTerms`] to
/// `terms`, if given).
pub fn evaluate_once(
    p: &RefParams,
    d: &Derived,
    pre: &Prepared,
    s: &[f64; REF_NX],
    diag: Option<&mut RefOutputs>,
    terms: Option<&mut StateTerms>,
) -> [f64; REF_NX] {
    eval(p, d, pre, s, diag, terms)
}

/// Everything the reference plant reports at a communication point.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RefOutputs {
    /// Longitudinal velocity of the CG [m/s].
    pub vx: f64,
    /// Lateral velocity of the CG [m/s].
    pub vy: f64,
    /// Longitudinal acceleration of the CG, yaw frame (IMU without gravity) [m/s^2].
    pub ax: f64,
    /// Lateral acceleration of the CG [m/s^2].
    pub ay: f64,
    /// Yaw rate [rad/s].
    pub yaw_rate: f64,
    /// Yaw angle \[rad\].
    pub yaw: f64,
    /// Ground-frame x \[m\].
    pub x: f64,
    /// Ground-frame y \[m\].
    pub y: f64,
    /// Side slip angle atan2(vy, vx) \[rad\].
    pub beta: f64,
    /// Roll angle of the sprung mass, left side up positive \[rad\].
    pub roll: f64,
    /// Pitch angle of the sprung mass, nose down positive \[rad\].
    pub pitch: f64,
    /// Roll rate [rad/s].
    pub roll_rate: f64,
    /// Pitch rate [rad/s].
    pub pitch_rate: f64,
    /// Heave of the sprung CG from static \[m\].
    pub heave: f64,
    /// Wheel spin speeds [rad/s].
    pub wheel_speed: [f64; 4],
    /// Kinematic slip ratio (omega R_e - v_x) / max(|v_x|, v_low) \[1\].
    pub slip_ratio: [f64; 4],
    /// Kinematic slip angle atan(v_y / max(|v_x|, v_low)) \[rad\].
    pub slip_angle: [f64; 4],
    /// Lagged slip ratio the tyre force follows \[1\].
    pub tyre_slip_ratio: [f64; 4],
    /// Lagged slip angle the tyre force follows \[rad\].
    pub tyre_slip_angle: [f64; 4],
    /// Tyre normal loads \[N\].
    pub fz: [f64; 4],
    /// Road-wheel angles [FL, FR] (kinematic + compliance) \[rad\].
    pub road_wheel_angle: [f64; 2],
    /// Wheel brake pressures after dead time and lag \[bar\].
    pub brake_pressure_actual: [f64; 4],
    /// Brake torques [N.m].
    pub brake_torque: [f64; 4],
    /// Tyre longitudinal forces, wheel axes \[N\].
    pub tyre_fx: [f64; 4],
    /// Tyre lateral forces, wheel axes \[N\].
    pub tyre_fy: [f64; 4],
    /// Tyre aligning moments [N.m].
    pub tyre_mz: [f64; 4],
    /// Camber angles, outward positive \[rad\].
    pub camber: [f64; 4],
    /// Suspension compressions from static \[m\].
    pub suspension_compression: [f64; 4],
    /// Effective rolling radii \[m\].
    pub rolling_radius: [f64; 4],
    /// Aerodynamic drag \[N\].
    pub aero_drag: f64,
    /// Aerodynamic lift, front and rear axle \[N\].
    pub aero_lift: [f64; 2],
}

/// True when `a` and `b` hold the same bits (no early exit: one vectorisable pass).
fn same_bits<const N: usize>(a: &[f64; N], b: &[f64; N]) -> bool {
    a.iter()
        .zip(b)
        .fold(0, |acc, (x, y)| acc | (x.to_bits() ^ y.to_bits()))
        == 0
}

/// The number of equal sub-steps of at most `max` (1e-9 of slack) in a step of `h`: the
/// ceiling of h / max - 1e-9, at least 1, without a library call (x86-64's baseline has no
/// rounding instruction).
pub(super) fn substep_count(h: f64, max: f64) -> usize {
    let q = h / max - 1e-9;
    let n = q as usize; // truncation; saturating: 0 for q < 1 or NaN
    (n + usize::from((n as f64) < q)).max(1)
}

/// The reference vehicle as a simulator: parameters, state, held input, the brake delay
/// line; [`ReferenceVehicle::step`] advances one communication step.
#[derive(Clone, Debug)]
pub struct ReferenceVehicle {
    params: RefParams,
    derived: Derived,
    /// The state vector (see [`idx`]).
    pub state: [f64; REF_NX],
    /// Time of the state \[s\].
    pub time: f64,
    input: Input<f64>,
    /// Brake commands with the time from which each applies, oldest first.
    history: VecDeque<(f64, [f64; 4])>,
    /// Command before the first history entry (the initial command).
    initial_command: [f64; 4],
    /// Integration scheme.
    pub integrator: Integrator,
    /// Largest internal step \[s\].
    pub max_substep: f64,
    /// Multistep memory of [`Integrator::Ab2`].
    pub memory: Option<Ab2Memory>,
    /// The last steering-wheel angle and its kinematic road-wheel angles (derived data).
    kinematic_cache: Option<(f64, [f64; 2])>,
    /// What [`ReferenceVehicle::outputs`] evaluated, left for the next step's first sub-step
    /// (used only while the state has the same bits and the parameters are unchanged; its
    /// derivative only under the same inputs).
    known: RefCell<Option<Known>>,
}

/// What determines a [`ReferenceVehicle`] (its serialised form; derived data is rebuilt).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SavedReference {
    /// Parameter values in table order.
    pub params: Vec<f64>,
    /// State vector.
    pub state: Vec<f64>,
    /// Time \[s\].
    pub time: f64,
    /// Held input in [`crate::vehicle::INPUT_NAMES`] order.
    pub input: Vec<f64>,
    /// Brake delay line: (time, command).
    pub history: Vec<(f64, [f64; 4])>,
    /// Initial brake command.
    pub initial_command: [f64; 4],
    /// Integration scheme.
    pub integrator: Integrator,
    /// Largest internal step \[s\].
    pub max_substep: f64,
    /// Multistep memory: derivative at the start of the last sub-step, and its length.
    pub memory: Option<(Vec<f64>, f64)>,
    /// The delayed brake command of that sub-step (absent: the memory is dropped).
    #[serde(default)]
    pub memory_pressure: Option<[f64; 4]>,
    /// The state that derivative was evaluated at (absent: the memory is dropped).
    #[serde(default)]
    pub memory_state: Option<Vec<f64>>,
    /// The steering changed since that derivative was computed.
    #[serde(default)]
    pub memory_stale: bool,
}

impl ReferenceVehicle {
    /// A vehicle at rest at the origin with parameters `params`.
    pub fn new(params: RefParams) -> Self {
        let derived = Derived::new(&params);
        let mut v = ReferenceVehicle {
            params,
            derived,
            state: [0.0; REF_NX],
            time: 0.0,
            input: Input::default(),
            history: VecDeque::new(),
            initial_command: [0.0; 4],
            integrator: Integrator::default(),
            max_substep: MAX_SUBSTEP,
            memory: None,
            kinematic_cache: None,
            known: RefCell::new(None),
        };
        v.reset_straight(0.0, 0.0);
        v
    }

    /// The parameters.
    pub fn params(&self) -> &RefParams {
        &self.params
    }

    /// The derived constants.
    pub fn derived(&self) -> &Derived {
        &self.derived
    }

    /// Replace the parameters (derived constants are rebuilt; the state is kept).
    pub fn set_params(&mut self, params: RefParams) {
        self.params = params;
        self.derived = Derived::new(&self.params);
        self.memory = None;
        self.kinematic_cache = None;
        *self.known.get_mut() = None;
    }

    /// The held input.
    pub fn input(&self) -> &Input<f64> {
        &self.input
    }

    /// Hold input `u` without stepping (the outputs then show its kinematic steer; brake
    /// commands enter the delay line at the next step).
    pub fn hold_input(&mut self, u: &Input<f64>) {
        let old = self.input;
        if let Some(m) = self.memory.as_mut() {
            if old.steering_wheel_angle.to_bits() != u.steering_wheel_angle.to_bits() {
                // steering enters through the road-wheel angles: the derivative is recomputed
                // from the kept state terms at the next step (`substeps_impl`)
                m.stale = true;
            } else {
                // drive torques enter only the spin equations, linearly (dw/dt = (T_d - ...)
                // / J): the memory becomes the derivative under the new torques
                for i in 0..4 {
                    m.f[idx::OMEGA + i] +=
                        (u.drive_torque[i] - old.drive_torque[i]) * self.derived.inv_j;
                }
            }
        }
        self.input = *u;
    }

    /// Straight running at `vx0` [m/s] at time `t0`, in the quasi-static equilibrium of the
    /// vertical, spin and slip states for that speed (aero lift, drag and rolling resistance
    /// included), brakes released, inputs zero.
    pub fn reset_straight(&mut self, vx0: f64, t0: f64) {
        self.input = Input::default();
        self.history.clear();
        self.initial_command = [0.0; 4];
        self.time = t0;
        self.memory = None;
        self.state = equilibrium_straight(&self.params, &self.derived, vx0);
    }

    fn prepared(&self) -> Prepared {
        let u = &self.input;
        let swa = u.steering_wheel_angle;
        Prepared {
            delta_kin: match self.kinematic_cache {
                Some((a, delta)) if a.to_bits() == swa.to_bits() => delta,
                _ => kinematic_angles(&self.params, swa),
            },
            drive: L4::new(u.drive_torque),
            pressure_delayed: L4::default(),
        }
    }

    /// The brake command in force at time `t` after the dead time.
    fn delayed_command(&self, t: f64) -> [f64; 4] {
        let td = t - self.params.brake_dead_time() + 1e-9;
        let mut cmd = self.initial_command;
        for (ti, c) in &self.history {
            if *ti <= td {
                cmd = *c;
            } else {
                break;
            }
        }
        cmd
    }

    /// Advance by `h` \[s\] with input `u` held (sub-steps of at most `max_substep`).
    pub fn step(&mut self, u: &Input<f64>, h: f64) {
        // The inputs jump at communication points (zero-order hold). The AB2 memory (the
        // derivative of the last sub-step) must be that of the current right-hand side: new
        // parameters drop it (the step starts with a Heun sub-step); a new steering angle
        // has it recomputed from its kept state terms; new drive torques and delayed brake
        // commands, which enter linearly and in one equation each, correct it exactly
        // (`hold_input`, `substeps_impl`).
        self.hold_input(u);
        let t0 = self.time;
        self.history
            .push_back((t0, u.brake_pressure.map(|v| v.max(0.0))));
        let n = substep_count(h, self.max_substep);
        let dt = h / n as f64;
        let mut delayed = [L4::default(); 8];
        let pre = self.prepared();
        self.kinematic_cache = Some((u.steering_wheel_angle, pre.delta_kin));
        // the outputs' state terms, if they are of this state (same bits; they depend on
        // nothing else but the parameters, whose change drops them)
        let cache = self.known.borrow();
        let mut known = cache.as_ref().filter(|k| same_bits(&k.x, &self.state));
        let mut k = 0;
        while k < n {
            let m = (n - k).min(delayed.len());
            for (j, slot) in delayed.iter_mut().take(m).enumerate() {
                *slot = L4::new(self.delayed_command(t0 + (k + j) as f64 * dt));
            }
            substeps(
                self.integrator,
                &self.params,
                &self.derived,
                &pre,
                &delayed[..m],
                &mut self.state,
                dt,
                &mut self.memory,
                known.take(),
            );
            k += m;
        }
        self.time = t0 + h;
        // forget commands that can no longer be in force
        let keep_after = self.time - self.params.brake_dead_time() - 1e-9;
        while self.history.len() > 1 && self.history[1].0 <= keep_after {
            let (_, c) = self.history.pop_front().unwrap_or_default();
            self.initial_command = c;
        }
    }

    /// The outputs at the current state and held input.
    pub fn outputs(&self) -> RefOutputs {
        let mut out = RefOutputs::default();
        self.outputs_into(&mut out);
        out
    }

    /// [`ReferenceVehicle::outputs`] written to `out` (no copy of the record).
    pub fn outputs_into(&self, out: &mut RefOutputs) {
        let mut pre = self.prepared();
        pre.pressure_delayed = L4::new(self.delayed_command(self.time));
        let s = &self.state;
        // the next step's first sub-step starts from this state: it needs only the rest
        let mut known = self.known.borrow_mut();
        let k = known.get_or_insert_with(|| Known {
            x: [0.0; REF_NX],
            terms: StateTerms::default(),
            pre: Prepared::default(),
            f: [0.0; REF_NX],
        });
        k.x = *s;
        k.pre = pre;
        k.f = evaluate_once(
            &self.params,
            &self.derived,
            &pre,
            s,
            Some(out),
            Some(&mut k.terms),
        );
    }

    /// The serialisable form.
    pub fn save(&self) -> SavedReference {
        SavedReference {
            params: self.params.v.to_vec(),
            state: self.state.to_vec(),
            time: self.time,
            input: self.input.to_array().to_vec(),
            history: self.history.iter().copied().collect(),
            initial_command: self.initial_command,
            integrator: self.integrator,
            max_substep: self.max_substep,
            memory: self.memory.map(|m| (m.f.to_vec(), m.h)),
            memory_pressure: self.memory.map(|m| m.pressure.to_array()),
            memory_state: self.memory.map(|m| m.x.to_vec()),
            memory_stale: self.memory.is_some_and(|m| m.stale),
        }
    }

    /// Rebuild from [`ReferenceVehicle::save`]'s output (missing entries keep defaults).
    pub fn restore(s: &SavedReference) -> Self {
        let mut params = RefParams::escort();
        for (d, v) in params.v.iter_mut().zip(&s.params) {
            *d = *v;
        }
        let mut v = ReferenceVehicle::new(params);
        for (d, x) in v.state.iter_mut().zip(&s.state) {
            *d = *x;
        }
        v.time = s.time;
        let mut u = [0.0; crate::vehicle::NU];
        for (d, x) in u.iter_mut().zip(&s.input) {
            *d = *x;
        }
        v.input = Input::from_array(&u);
        v.history = s.history.iter().copied().collect();
        v.initial_command = s.initial_command;
        v.integrator = s.integrator;
        v.max_substep = s.max_substep;
        // the memory's parts must all be there (and the right size), or it is dropped
        v.memory = (|| {
            let (f, h) = s.memory.as_ref()?;
            Some(Ab2Memory {
                f: f.as_slice().try_into().ok()?,
                h: *h,
                x: s.memory_state.as_ref()?.as_slice().try_into().ok()?,
                pressure: L4::new(s.memory_pressure?),
                terms: StateTerms::default(),
                has_terms: false,
                stale: s.memory_stale,
            })
        })();
        v
    }
}

/// The quasi-static straight-running state at `vx0`: heave, roll, pitch, unsprung
/// displacements, wheel speeds and lagged slips such that their accelerations vanish (Newton
/// with a finite-difference Jacobian; 15 unknowns), velocities of the vertical motion zero.
pub fn equilibrium_straight(p: &RefParams, d: &Derived, vx0: f64) -> [f64; REF_NX] {
    use idx::*;
    let mut s = [0.0; REF_NX];
    s[VX] = vx0;
    let re0 = {
        let fz = d.fz_static;
        let rho = fz * (1.0 / p.tyre_fz0());
        L4::splat(p.tyre_r0())
            - (lanes::atan(rho * p.breff()) * p.dreff() + rho * p.freff()) * (p.tyre_fz0() / d.kt)
    };
    for i in 0..4 {
        s[OMEGA + i] = vx0 / re0.as_array()[i];
    }
    // unknowns: ZS, PHI, THETA, ZU x4, OMEGA x4, KAPPA x4; residuals: their accelerations
    let unknowns: [usize; 15] = [
        ZS,
        PHI,
        THETA,
        ZU,
        ZU + 1,
        ZU + 2,
        ZU + 3,
        OMEGA,
        OMEGA + 1,
        OMEGA + 2,
        OMEGA + 3,
        KAPPA,
        KAPPA + 1,
        KAPPA + 2,
        KAPPA + 3,
    ];
    let residual_of: [usize; 15] = [
        WS,
        P,
        Q,
        WU,
        WU + 1,
        WU + 2,
        WU + 3,
        OMEGA,
        OMEGA + 1,
        OMEGA + 2,
        OMEGA + 3,
        KAPPA,
        KAPPA + 1,
        KAPPA + 2,
        KAPPA + 3,
    ];
    let scale: [f64; 15] = [
        1e-3, 1e-3, 1e-3, 1e-4, 1e-4, 1e-4, 1e-4, 1.0, 1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3, 1e-3,
    ];
    let pre = Prepared {
        delta_kin: [0.0; 2],
        drive: L4::default(),
        pressure_delayed: L4::default(),
    };
    let res = |s: &[f64; REF_NX]| -> [f64; 15] {
        let dx = evaluate_once(p, d, &pre, s, None, None);
        std::array::from_fn(|k| dx[residual_of[k]])
    };
    for _ in 0..8 {
        let r0 = res(&s);
        if r0.iter().all(|v| v.abs() < 1e-12) {
            break;
        }
        let mut jac = [[0.0; 15]; 15];
        for (j, &u) in unknowns.iter().enumerate() {
            let hstep = 1e-6 * scale[j].max(s[u].abs() * 1e-3);
            let mut sp = s;
            sp[u] += hstep;
            let mut sm = s;
            sm[u] -= hstep;
            let (rp, rm) = (res(&sp), res(&sm));
            for i in 0..15 {
                jac[i][j] = (rp[i] - rm[i]) / (2.0 * hstep);
            }
        }
        let step = solve(jac, r0.map(|v| -v));
        for (j, &u) in unknowns.iter().enumerate() {
            s[u] += step[j];
        }
    }
    s
}

/// Solve A x = b by Gaussian elimination with partial pivoting (small dense systems).
fn solve<const N: usize>(mut a: [[f64; N]; N], mut b: [f64; N]) -> [f64; N] {
    for col in 0..N {
        let piv = (col..N)
            .max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
            .unwrap_or(col);
        a.swap(col, piv);
        b.swap(col, piv);
        let d = a[col][col];
        if d == 0.0 {
            continue;
        }
        let pivot_row = a[col];
        for row in col + 1..N {
            let f = a[row][col] / d;
            if f != 0.0 {
                for (x, p) in a[row][col..].iter_mut().zip(&pivot_row[col..]) {
                    *x -= f * p;
                }
                b[row] -= f * b[col];
            }
        }
    }
    let mut x = [0.0; N];
    for row in (0..N).rev() {
        let mut acc = b[row];
        for (ak, xk) in a[row][row + 1..].iter().zip(&x[row + 1..]) {
            acc -= ak * xk;
        }
        x[row] = if a[row][row] != 0.0 {
            acc / a[row][row]
        } else {
            0.0
        };
    }
    x
}

/// The reference car mapped onto Vehicle7's parameters: what a calibration of plant7 against
/// the reference traces starts from, and what the model-comparison test uses.
///
/// Whole-car mass, yaw inertia and CG position (lf, lr from the whole car's CG), CG height,
/// tracks, the elastic roll-stiffness split (springs and anti-roll bars), steering ratio and
/// Ackermann factor, compliance steer (caster plus pneumatic trail at the static front load
/// over twice the kingpin stiffness, per newton of front-axle lateral force), the effective
/// rolling radius at the static front load, wheel inertia, brake gains, rolling resistance
/// (QSY1 R0 / R), the pure-slip, combined-slip and trail coefficients of the PAC2002 set in
/// Vehicle7's sign convention (PDY1, PDY2 negated; shifts, camber and the other PAC2002
/// terms have no place there), drag. Vehicle7 parameters without a counterpart keep their
/// defaults; values are clamped into Vehicle7's bounds.
pub fn nominal_vehicle7(p: &RefParams) -> crate::ParameterSet {
    use crate::params::{ParameterSet, PARAM_INFO};
    let d = Derived::new(p);
    let mut set = ParameterSet::bmw_320i();
    set.vehicle = format!("{} (nominal Vehicle7 mapping)", super::params::REF_VEHICLE);
    let h_cg = (d.ms * p.sprung_cg_height()
        + (p.unsprung_mass_front() + p.unsprung_mass_rear()) * p.unsprung_cg_height())
        / d.m;
    let (tf, tr) = (p.track_front(), p.track_rear());
    let ksf = p.spring_rate_front() * tf * tf * 0.5 + p.anti_roll_front();
    let ksr = p.spring_rate_rear() * tr * tr * 0.5 + p.anti_roll_rear();
    let fz_front = d.fz_static.as_array()[0];
    let dfz = fz_front / p.tyre_fz0() - 1.0;
    let trail = fz_front * (p.qdz1() + p.qdz2() * dfz) * p.tyre_r0() / p.tyre_fz0();
    let rho = fz_front / p.tyre_fz0();
    let re = p.tyre_r0()
        - (lanes::atan(L4::splat(rho * p.breff())).as_array()[0] * p.dreff() + rho * p.freff())
            * (p.tyre_fz0() / d.kt);
    let values: &[(&str, f64)] = &[
        ("mass", d.m),
        ("yaw_inertia", p.yaw_inertia()),
        ("lf", d.x.as_array()[0]),
        ("lr", -d.x.as_array()[2]),
        ("track_front", tf),
        ("track_rear", tr),
        ("cg_height", h_cg),
        ("roll_stiffness_front", ksf / (ksf + ksr)),
        ("steering_ratio", p.steering_ratio()),
        ("ackermann", p.ackermann()),
        (
            "steering_compliance",
            (p.mechanical_trail() + trail) / (2.0 * p.kingpin_stiffness()),
        ),
        ("wheel_radius", re),
        ("wheel_inertia", p.wheel_inertia()),
        ("brake_gain_front", p.brake_gain_front()),
        ("brake_gain_rear", p.brake_gain_rear()),
        ("wheel_damping", p.wheel_damping()),
        ("mu", p.mu()),
        ("rolling_resistance", p.qsy1() * p.tyre_r0() / re),
        ("tyre_fz0", p.tyre_fz0()),
        ("tyre_r0", p.tyre_r0()),
        ("pcx1", p.pcx1()),
        ("pdx1", p.pdx1()),
        ("pdx2", p.pdx2()),
        ("pex1", p.pex1()),
        ("pex2", p.pex2()),
        ("pex3", p.pex3()),
        ("pkx1", p.pkx1()),
        ("pkx2", p.pkx2()),
        ("pkx3", p.pkx3()),
        ("pcy1", p.pcy1()),
        ("pdy1", -p.pdy1()),
        ("pdy2", -p.pdy2()),
        ("pey1", p.pey1()),
        ("pey2", p.pey2()),
        ("pky1", p.pky1()),
        ("pky2", p.pky2()),
        ("rbx1", p.rbx1()),
        ("rbx2", p.rbx2()),
        ("rcx1", p.rcx1()),
        ("rby1", p.rby1()),
        ("rby2", p.rby2()),
        ("rcy1", p.rcy1()),
        ("qbz1", p.qbz1()),
        ("qbz2", p.qbz2()),
        ("qbz3", p.qbz3()),
        ("qcz1", p.qcz1()),
        ("qdz1", p.qdz1()),
        ("qdz2", p.qdz2()),
        ("qez1", p.qez1()),
        ("qez2", p.qez2()),
        ("ssz2", p.ssz2()),
        ("air_density", p.air_density()),
        ("frontal_area", p.frontal_area()),
        ("aero_length", p.wheelbase()),
        ("drag_coefficient", p.drag_coefficient()),
        ("side_force_coefficient", 0.0),
        ("yaw_moment_coefficient", 0.0),
    ];
    for &(name, v) in values {
        if let Some(i) = crate::params::index_of(name) {
            let info = &PARAM_INFO[i];
            let _ = set.set(i, v.clamp(info.min, info.max));
        }
    }
    set
}
