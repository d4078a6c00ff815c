//! Wheel and brake: spin dynamics J dω/dt = T_a - T_b - R Fx - C_f ω, brake torque from
//! pressure, and the slip quantities of each tyre with low-speed regularisation.
//!
//! Brake and rolling-resistance torques act like friction: they are multiplied by a smooth
//! sign of ω ([`smooth_sign`]`(ω / ε)`, ε = `brake_omega_eps`; C2, exactly +-1 for |ω| >= ε),
//! so they stop a wheel but never spin it backwards, and stay smooth for derivatives.
//!
//! Stiffness: near ω = 0 the wheel's eigenvalue is about
//! -(R^2 Kx / v_low + 1.875 T_b / ε) / J (Kx slip stiffness, v_low = `slip_v_low`); explicit
//! integration at step h needs h times that below 2 (Heun) or 2.78 (RK4). The defaults
//! (v_low 5 m/s, ε 12 rad/s, J 1.7 kg.m2) give about 1.5 at 200 bar and 1 ms.

use num_dual::Dual64;

use crate::params::Params;
use crate::scalar::{max_c, smooth_abs, smooth_max, smooth_sign, Scalar};
use crate::vehicle::Input;

/// Width [m/s] of the rounded corner between |v_x| and `slip_v_low` in the slip denominator.
pub const SLIP_V_ROUND: f64 = 1.0;

/// Smoothing of |v_x| at zero [m/s] inside the slip denominator.
pub const SLIP_V_ABS_EPS: f64 = 0.01;

/// Brake torque [N.m] of each wheel [FL, FR, RL, RR] from pressures in bar (negative
/// pressures count as 0).
#[inline]
pub fn brake_torques<T: Scalar>(p: &Params<T>, pressure_bar: &[T; 4]) -> [T; 4] {
    let g = brake_gains(p);
    std::array::from_fn(|i| g[i] * max_c(pressure_bar[i], 0.0))
}

/// Brake torque per bar of each wheel (FL, FR, RL, RR) \[N m/bar\]: the axle's gain.
#[inline(always)]
pub fn brake_gains<T: Scalar>(p: &Params<T>) -> [T; 4] {
    [
        p.brake_gain_front(),
        p.brake_gain_front(),
        p.brake_gain_rear(),
        p.brake_gain_rear(),
    ]
}

/// Slip denominator: a smooth max(|v_x|, slip_v_low), never below either.
#[inline(always)]
pub fn slip_denominator<T: Scalar>(p: &Params<T>, vx_wheel: T) -> T {
    smooth_max(
        smooth_abs(vx_wheel, SLIP_V_ABS_EPS),
        p.slip_v_low(),
        SLIP_V_ROUND,
    )
}

/// Slip ratio kappa = (ω R - v_x) / d (negative when braking) and tan(slip angle)
/// = v_y / d, with d = [`slip_denominator`]: finite at standstill, exact above ~2 slip_v_low.
#[inline(always)]
pub fn slips<T: Scalar>(p: &Params<T>, omega: T, vx_wheel: T, vy_wheel: T) -> (T, T) {
    let inv_d = slip_denominator(p, vx_wheel).recip();
    let kappa = (omega * p.wheel_radius() - vx_wheel) * inv_d;
    let tan_alpha = vy_wheel * inv_d;
    (kappa, tan_alpha)
}

/// Spin acceleration dω/dt [rad/s^2] of one wheel.
///
/// `fx` is the tyre's longitudinal force, `fz` its load (rolling resistance torque
/// f_r Fz R), `brake_torque` >= 0 and `drive_torque` in N.m.
#[inline(always)]
pub fn spin_acceleration<T: Scalar>(
    p: &Params<T>,
    omega: T,
    fx: T,
    fz: T,
    brake_torque: T,
    drive_torque: T,
) -> T {
    let r = p.wheel_radius();
    let friction = (brake_torque + p.rolling_resistance() * fz * r)
        * smooth_sign(omega * p.brake_omega_eps().recip());
    (drive_torque - friction - r * fx - p.wheel_damping() * omega) * p.wheel_inertia().recip()
}

/// Partial derivatives of each wheel's spin acceleration with respect to its brake pressure
/// \[rad/s^2/bar\] and its drive torque \[rad/s^2/(N.m)\] at wheel speeds `omega` and input `u`.
///
/// Brake pressures and drive torques enter the model only here (through [`brake_torques`] and
/// [`spin_acceleration`], where the torques add linearly), so the state+input Jacobian takes
/// these columns from this function instead of carrying 8 more dual directions.
pub fn spin_input_partials(
    p: &Params<Dual64>,
    omega: [f64; 4],
    u: &Input<f64>,
) -> ([f64; 4], [f64; 4]) {
    let c = Dual64::from;
    let seeded = |v: f64| Dual64::new(v, 1.0);
    let tb = brake_torques(p, &u.brake_pressure.map(seeded));
    let mut d_pressure = [0.0; 4];
    let mut d_drive = [0.0; 4];
    for w in 0..4 {
        let (om, drive) = (c(omega[w]), u.drive_torque[w]);
        let zero = c(0.0);
        let by_torque = spin_acceleration(p, om, zero, zero, seeded(tb[w].re), c(drive)).eps;
        d_pressure[w] = by_torque * tb[w].eps;
        d_drive[w] = spin_acceleration(p, om, zero, zero, c(tb[w].re), seeded(drive)).eps;
    }
    (d_pressure, d_drive)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slips_are_finite_at_standstill() {
        let p = Params::defaults();
        let (k, a) = slips(&p, 0.0, 0.0, 0.0);
        assert_eq!((k, a), (0.0, 0.0));
        let (k, a) = slips(&p, 3.0, 0.0, 0.5);
        assert!(k.is_finite() && a.is_finite() && k > 0.0);
        // exact at speed: locked wheel at 25 m/s gives kappa ~ -1
        let (k, _) = slips(&p, 0.0, 25.0, 0.0);
        assert!((k + 1.0).abs() < 2e-3, "{k}");
    }

    #[test]
    fn brake_never_spins_backwards() {
        let p = Params::defaults();
        // A standing wheel with brake torque and no tyre force stays put.
        assert_eq!(spin_acceleration(&p, 0.0, 0.0, 3000.0, 2000.0, 0.0), 0.0);
        // A wheel spinning backwards is pushed forwards by the brake.
        assert!(spin_acceleration(&p, -0.5, 0.0, 3000.0, 2000.0, 0.0) > 0.0);
        assert!(spin_acceleration(&p, 0.5, 0.0, 3000.0, 2000.0, 0.0) < 0.0);
        let t = brake_torques(&p, &[10.0, -5.0, 10.0, 0.0]);
        assert_eq!(t, [150.0, 0.0, 77.0, 0.0]);
    }
}
