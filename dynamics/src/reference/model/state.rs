//! The state layout: 36 entries, named groups of one or four (one per wheel, FL, FR, RL, RR),
//! and their access as lanes.

use crate::lanes::L4;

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

/// Four consecutive state entries as lanes.
#[inline(always)]
pub(crate) fn four(s: &[f64; REF_NX], i: usize) -> L4 {
    L4::new([s[i], s[i + 1], s[i + 2], s[i + 3]])
}

/// Write lanes `v` to four consecutive state entries.
#[inline(always)]
pub(crate) fn put(s: &mut [f64; REF_NX], i: usize, v: L4) {
    s[i..i + 4].copy_from_slice(v.as_array());
}

/// True when `a` and `b` hold the same bits (no early exit: one vectorisable pass).
pub(crate) fn same_bits<const N: usize>(a: &[f64; N], b: &[f64; N]) -> bool {
    a.iter()
        .zip(b)
        .fold(0, |acc, (x, y)| acc | (x.to_bits() ^ y.to_bits()))
        == 0
}
