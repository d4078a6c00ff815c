//! Constants derived from the parameters once: positions, preloads, rates, the folded tyre
//! constants (in every lane), and the kinematic steering.

use super::super::params::RefParams;
use crate::lanes::L4;
use crate::tyre::{MfCoefficients, MfExtras, TyreConsts};
use crate::GRAVITY;

/// Width [m/s] of the rounded corner of the slip denominator (as in [`crate::wheel`]).
pub(crate) const SLIP_V_ROUND: f64 = 1.0;
/// Smoothing of |v_x| at zero [m/s] in the slip denominator.
pub(crate) const SLIP_V_ABS_EPS: f64 = 0.01;
/// Largest default internal step \[s\] (issue 6: at most 0.5 ms).
pub const MAX_SUBSTEP: f64 = 0.5e-3;

/// Mirror factor of each wheel: -1 left, +1 right (left tyres use the mirrored set).
pub(crate) const MIRROR: L4 = L4::new([-1.0, 1.0, -1.0, 1.0]);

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

/// The tyre constants in every lane.
#[derive(Clone, Copy, Debug)]
pub struct LaneTyre {
    /// Vehicle7's folded set.
    pub consts: TyreConsts<L4>,
    /// The full set's extras.
    pub extras: MfExtras<L4>,
}
