//! The reference car mapped onto Vehicle7's parameters.

use super::super::params::RefParams;
use super::derived::Derived;
use crate::lanes::{self, L4};

/// The reference car mapped onto Vehicle7's parameters: what a calibration of plant7 against
/// the reference traces starts from, and what the model-comparison test uses.
///
/// Whole-car mass, yaw inertia and CG position (lf, lr from the whole car's CG), CG height,
/// tracks, the elastic roll-stiffness split (springs and anti-roll bars), the sprung mass's
/// roll mode (natural frequency and damping ratio about the roll axis: springs and anti-roll
/// bars in series with the tyres' vertical stiffness, less the gravity moment m_s g h';
/// dampers; roll inertia plus m_s h'^2, h' the sprung CG's height above the roll axis), the
/// lateral transfer the rolled body's CG shift adds (m_s g h' times the steady roll angle per
/// m h ay), the sprung mass's pitch mode (the same about the ground-level pitch axis: each
/// wheel's spring in series with its tyre at the sprung CG's distance to its axle), the sprung
/// mass's heave mode (frequency and damping of the same springs and dampers, the quasi-static
/// heave of the pitch under braking and of the roll centres' jacking), steering ratio and
/// Ackermann factor, compliance steer (caster plus pneumatic trail at the static front load over
/// twice the kingpin stiffness, per newton of front-axle lateral force), the effective
/// rolling radius at the static front load, wheel inertia, brake gains, the brake hydraulics'
/// dead time and lag (the same names and meaning: `crate::brake`), rolling resistance
/// (QSY1 R0 / R), the lateral relaxation lengths of the front and rear tyres at their static
/// loads (PAC2002: sigma_a = 2 PTY1 R0 x / (1 + x^2), x = Fz / (PTY2 Fz0), at zero camber,
/// at least `relaxation_length_min`), the pure-slip, combined-slip and trail coefficients of the PAC2002 set in
/// Vehicle7's sign convention (PDY1, PDY2 negated; shifts, camber and the other PAC2002
/// terms have no place there), drag. Vehicle7 parameters without a counterpart keep their
/// defaults; values are clamped into Vehicle7's bounds.
pub fn nominal_vehicle7(p: &RefParams) -> crate::ParameterSet {
    use crate::params::{ParameterSet, PARAM_INFO};
    let d = Derived::new(p);
    let mut set = ParameterSet::bmw_320i();
    set.vehicle = format!(
        "{} (nominal Vehicle7 mapping)",
        super::super::params::REF_VEHICLE
    );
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
    let sigma_alpha = |fz: f64| {
        let x = fz / (p.pty2() * p.tyre_fz0());
        (2.0 * p.pty1() * p.tyre_r0() * x / (1.0 + x * x)).max(p.relaxation_length_min())
    };
    let fz_rear = d.fz_static.as_array()[2];
    // the roll mode: stiffness per axle in series with the tyres' (kt t^2 / 2), damping of
    // the dampers alone, about the roll axis at the sprung CG
    let (a, b) = (p.sprung_cg_to_front_axle(), p.sprung_cg_to_rear_axle());
    let h_axis = p.roll_centre_height_front()
        + (p.roll_centre_height_rear() - p.roll_centre_height_front()) * a / (a + b);
    let h_roll = p.sprung_cg_height() - h_axis;
    let series = |k: f64, t: f64| {
        let kt = d.kt * t * t * 0.5;
        k * kt / (k + kt)
    };
    let k_roll = series(ksf, tf) + series(ksr, tr) - d.ms * crate::GRAVITY * h_roll;
    let c_roll = (p.damper_rate_front() * tf * tf + p.damper_rate_rear() * tr * tr) * 0.5;
    let i_roll = p.roll_inertia() + d.ms * h_roll * h_roll;
    let roll_omega = (k_roll.max(1.0) / i_roll).sqrt();
    // the pitch mode: the same about the ground-level pitch axis under the sprung CG
    // (springs per wheel in series with the tyre at lever arms a, b; the dampers alone)
    let wheel_series = |k: f64| k * d.kt / (k + d.kt);
    let h_pitch = p.sprung_cg_height();
    let k_pitch = 2.0
        * (wheel_series(p.spring_rate_front()) * a * a
            + wheel_series(p.spring_rate_rear()) * b * b)
        - d.ms * crate::GRAVITY * h_pitch;
    let c_pitch = 2.0 * (p.damper_rate_front() * a * a + p.damper_rate_rear() * b * b);
    let i_pitch = p.pitch_inertia() + d.ms * h_pitch * h_pitch;
    let pitch_omega = (k_pitch.max(1.0) / i_pitch).sqrt();
    // the heave mode: the sprung mass on the four springs in series with the tyres, the
    // dampers alone. Quasi-static couplings: the pitch under braking, theta = m_s h (-ax) /
    // k_pitch, moves the body up by theta (K_f a - K_r b) / (K_f + K_r) (K_f, K_r the axles'
    // stiffnesses: the vertical forces balance); the jacking forces 2 h_rc / T (Fy_out - Fy_in)
    // lift it by their sum over K_f + K_r, with each axle's side-force difference from its
    // share of the lateral transfer (tyre forces in proportion to their loads):
    // Fy_out - Fy_in = 2 ay dFz / g, dFz = m ay h (1 + shift) chi / T
    let (k_f, k_r) = (
        2.0 * wheel_series(p.spring_rate_front()),
        2.0 * wheel_series(p.spring_rate_rear()),
    );
    let k_heave = k_f + k_r;
    let c_heave = 2.0 * (p.damper_rate_front() + p.damper_rate_rear());
    let heave_omega = (k_heave / d.ms).sqrt();
    let heave_pitch_gain = d.ms * h_pitch * (k_r * b - k_f * a) / (k_pitch.max(1.0) * k_heave);
    let chi = ksf / (ksf + ksr);
    let shift = d.ms * crate::GRAVITY * h_roll * d.ms * h_roll / (k_roll.max(1.0) * d.m * h_cg);
    let heave_roll_gain = 4.0 * d.m * h_cg * (1.0 + shift) / (crate::GRAVITY * k_heave)
        * (p.roll_centre_height_front() * chi / (tf * tf)
            + p.roll_centre_height_rear() * (1.0 - chi) / (tr * tr));
    let values: &[(&str, f64)] = &[
        ("mass", d.m),
        ("yaw_inertia", p.yaw_inertia()),
        ("lf", d.x.as_array()[0]),
        ("lr", -d.x.as_array()[2]),
        ("track_front", tf),
        ("track_rear", tr),
        ("cg_height", h_cg),
        ("roll_stiffness_front", chi),
        // the sprung CG moved outboard by the steady roll angle m_s ay h' / k_roll adds
        // m_s g h' phi to the lateral transfer moment m ay h_cg
        ("roll_cg_shift", shift),
        ("roll_frequency", roll_omega / std::f64::consts::TAU),
        ("roll_damping", c_roll / (2.0 * i_roll * roll_omega)),
        ("pitch_frequency", pitch_omega / std::f64::consts::TAU),
        ("pitch_damping", c_pitch / (2.0 * i_pitch * pitch_omega)),
        ("heave_frequency", heave_omega / std::f64::consts::TAU),
        ("heave_damping", c_heave / (2.0 * d.ms * heave_omega)),
        ("heave_pitch_gain", heave_pitch_gain),
        ("heave_roll_gain", heave_roll_gain),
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
        ("brake_lag", p.brake_lag()),
        ("brake_dead_time", p.brake_dead_time()),
        ("mu", p.mu()),
        ("rolling_resistance", p.qsy1() * p.tyre_r0() / re),
        ("relaxation_length_front", sigma_alpha(fz_front)),
        ("relaxation_length_rear", sigma_alpha(fz_rear)),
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
