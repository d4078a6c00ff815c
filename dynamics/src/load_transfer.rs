//! Load transfer: static axle loads plus quasi-static longitudinal and lateral transfer from
//! the CG height, wheelbase, tracks and the front/rear roll-stiffness split.
//!
//! The accelerations that drive the transfer are first-order filtered states of the model
//! (time constant `load_transfer_lag`, the roll/pitch lag of the suspension). This keeps the
//! model an explicit ODE (no algebraic loop accelerations -> loads -> forces -> accelerations)
//! whose result does not depend on the step size, and gives InitState a place to put measured
//! accelerations.
//!
//! # A lifted wheel
//!
//! An axle's lateral transfer cannot exceed its wheel load: once the inner wheel lifts, the
//! axle carries no more of the roll moment, and the rest of it goes to the other axle (as
//! in a car on springs, whose lifted tyre no longer pulls). Each axle's transfer is
//! therefore capped softly ([`LIFT_ROUND`]) at its per-wheel load and the excess moment moved
//! to the other axle; the loads then still sum to the weight and balance the roll moment
//! until both axles lift (a rollover, outside the model). Away from lift (every transfer at
//! least [`LIFT_ROUND`] below its cap) the cap is exactly the identity.

use crate::params::Params;
use crate::scalar::{max_c, smooth_pos, Scalar};
use crate::GRAVITY;

/// Width \[N\] of the smooth positive part applied to each load (a lifted wheel keeps a
/// vanishing positive load instead of a negative one).
pub const FZ_ROUND: f64 = 20.0;

/// Width \[N\] of the soft cap on an axle's lateral transfer (see the module doc).
pub const LIFT_ROUND: f64 = 50.0;

/// `x` capped in magnitude at `cap` (> [`LIFT_ROUND`]): the identity up to `cap - LIFT_ROUND`,
/// then a quadratic blend (C1) that reaches `cap` with zero slope at `cap + LIFT_ROUND`.
#[inline(always)]
fn soft_cap<T: Scalar>(x: T, cap: T) -> T {
    let (mag, sign) = if x.re() >= 0.0 { (x, 1.0) } else { (-x, -1.0) };
    let e = mag - cap + LIFT_ROUND;
    if e.re() <= 0.0 {
        return x;
    }
    let capped = if e.re() >= 2.0 * LIFT_ROUND {
        cap
    } else {
        cap - LIFT_ROUND + e - e * e * (0.25 / LIFT_ROUND)
    };
    capped * sign
}

/// Normal loads [FL, FR, RL, RR] \[N\] for longitudinal and lateral accelerations `ax`, `ay`
/// [m/s^2] (ISO: ax > 0 accelerating moves load rearwards, ay > 0 (left turn) moves load to
/// the right wheels).
#[inline(always)]
pub fn normal_loads<T: Scalar>(p: &Params<T>, ax: T, ay: T) -> [T; 4] {
    normal_loads_heaved(p, ax, ay, None)
}

/// [`normal_loads`] with the total vertical load changed by `heave` \[N\] (the body's heave
/// acceleration times the mass, see `dynamics::vehicle`), shared by the axles as the weight
/// is; `None` is [`normal_loads`] exactly.
#[inline(always)]
pub fn normal_loads_heaved<T: Scalar>(p: &Params<T>, ax: T, ay: T, heave: Option<T>) -> [T; 4] {
    let m = p.mass();
    let l = p.lf() + p.lr();
    let inv_2l = (l * 2.0).recip();
    let mh = m * p.cg_height();
    let weight = match heave {
        None => m * GRAVITY,
        Some(h) => m * GRAVITY + h,
    };
    let front = weight * p.lr() * inv_2l;
    let rear = weight * p.lf() * inv_2l;
    let dx = mh * ax * inv_2l;
    let chi = p.roll_stiffness_front();
    let (tf, tr) = (p.track_front(), p.track_rear());
    // the lateral transfer's moment: m h ay, plus the rolled body's CG shift
    let mh_lat = mh * (p.roll_cg_shift() + 1.0);
    let dyf0 = mh_lat * ay * chi * tf.recip();
    let dyr0 = mh_lat * ay * (-chi + 1.0) * tr.recip();
    // each axle's transfer capped at its wheel load, the excess moment to the other axle
    let lift_floor = 2.0 * LIFT_ROUND;
    let (cap_f, cap_r) = (max_c(front - dx, lift_floor), max_c(rear + dx, lift_floor));
    let (dyf1, dyr1) = (soft_cap(dyf0, cap_f), soft_cap(dyr0, cap_r));
    let (exf, exr) = (dyf0 - dyf1, dyr0 - dyr1);
    let dyf = if exr.re() == 0.0 {
        dyf1
    } else {
        soft_cap(dyf1 + exr * tr * tf.recip(), cap_f)
    };
    let dyr = if exf.re() == 0.0 {
        dyr1
    } else {
        soft_cap(dyr1 + exf * tf * tr.recip(), cap_r)
    };
    [
        smooth_pos(front - dx - dyf, FZ_ROUND),
        smooth_pos(front - dx + dyf, FZ_ROUND),
        smooth_pos(rear + dx - dyr, FZ_ROUND),
        smooth_pos(rear + dx + dyr, FZ_ROUND),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loads_balance_weight_and_moments() {
        let p = Params::defaults();
        let m = p.mass();
        let (ax, ay) = (-3.0, 4.0);
        let f = normal_loads(&p, ax, ay);
        let sum: f64 = f.iter().sum();
        assert!((sum - m * GRAVITY).abs() < 0.2, "{sum}");
        // pitch: rear minus front moment equals m h ax
        let l = p.lf() + p.lr();
        let pitch = (f[2] + f[3]) * p.lr() - (f[0] + f[1]) * p.lf();
        let _ = l;
        assert!((pitch - m * p.cg_height() * ax).abs() < 0.5, "{pitch}");
        // roll: right minus left moment equals m h ay
        let roll = (f[1] - f[0]) * p.track_front() / 2.0 + (f[3] - f[2]) * p.track_rear() / 2.0;
        assert!((roll - m * p.cg_height() * ay).abs() < 0.5, "{roll}");
        assert!(normal_loads(&p, 0.0, 40.0)[0] > 0.0);
    }

    /// The rolled body's CG shift scales the lateral transfer's moment by 1 + shift and
    /// leaves the weight and the pitch moment alone.
    #[test]
    fn roll_cg_shift_adds_to_the_lateral_moment_only() {
        let mut p = Params::defaults();
        p[crate::P::roll_cg_shift] = 0.12;
        let (ax, ay) = (-2.0, 3.0);
        let f = normal_loads(&p, ax, ay);
        let m = p.mass();
        let sum: f64 = f.iter().sum();
        assert!((sum - m * GRAVITY).abs() < 0.2, "{sum}");
        let pitch = (f[2] + f[3]) * p.lr() - (f[0] + f[1]) * p.lf();
        assert!((pitch - m * p.cg_height() * ax).abs() < 0.5, "{pitch}");
        let roll = (f[1] - f[0]) * p.track_front() / 2.0 + (f[3] - f[2]) * p.track_rear() / 2.0;
        let want = m * p.cg_height() * ay * 1.12;
        assert!((roll - want).abs() < 0.5, "{roll} vs {want}");
    }

    /// The loads before the lift cap (the formula without it), for comparison.
    fn uncapped(p: &Params<f64>, ax: f64, ay: f64) -> [f64; 4] {
        let m = p.mass();
        let l = p.lf() + p.lr();
        let mh = m * p.cg_height();
        let inv_2l = (l * 2.0).recip();
        let (front, rear) = (m * GRAVITY * p.lr() * inv_2l, m * GRAVITY * p.lf() * inv_2l);
        let dx = mh * ax * inv_2l;
        let chi = p.roll_stiffness_front();
        let dyf = mh * ay * chi * p.track_front().recip();
        let dyr = mh * ay * (-chi + 1.0) * p.track_rear().recip();
        [
            smooth_pos(front - dx - dyf, FZ_ROUND),
            smooth_pos(front - dx + dyf, FZ_ROUND),
            smooth_pos(rear + dx - dyr, FZ_ROUND),
            smooth_pos(rear + dx + dyr, FZ_ROUND),
        ]
    }

    /// Once the inner rear wheel lifts, the rest of the roll moment goes to the front axle:
    /// the loads still sum to the weight and balance the moments; away from lift the loads
    /// are exactly those without the cap.
    #[test]
    fn a_lifted_wheel_moves_the_roll_moment_to_the_other_axle() {
        let mut p = Params::defaults();
        p[crate::params::P::roll_stiffness_front] = 0.4;
        let m = p.mass();
        let (tf, tr) = (p.track_front(), p.track_rear());
        for ay in [-12.0, -10.0, -9.0, -8.0, 8.0, 9.0, 10.0, 12.0] {
            let f = normal_loads(&p, -1.0, ay);
            let sum: f64 = f.iter().sum();
            // (a lifted wheel keeps the FZ_ROUND / 2 of the smooth positive part)
            assert!(
                (sum - m * GRAVITY).abs() <= FZ_ROUND + 1.0,
                "ay {ay}: sum {sum}"
            );
            let roll = (f[1] - f[0]) * tf / 2.0 + (f[3] - f[2]) * tr / 2.0;
            let want = m * p.cg_height() * ay;
            let inner_rear = if ay > 0.0 { f[2] } else { f[3] };
            let inner_front = if ay > 0.0 { f[0] } else { f[1] };
            if inner_front > LIFT_ROUND {
                // the front axle still takes moment: balanced (up to the smooth positive
                // part's FZ_ROUND / 2 on a lifted wheel)
                assert!(
                    (roll - want).abs() < FZ_ROUND * tr,
                    "ay {ay}: {roll} vs {want}"
                );
            }
            let old = uncapped(&p, -1.0, ay);
            let old_inner_rear = if ay > 0.0 { old[2] } else { old[3] };
            if old_inner_rear < 1.0 {
                // the rear inner wheel lifted: it carries (nearly) nothing, the front more
                assert!(inner_rear < LIFT_ROUND, "ay {ay}: {inner_rear}");
                let old_roll = (old[1] - old[0]) * tf / 2.0 + (old[3] - old[2]) * tr / 2.0;
                assert!(
                    (old_roll - want).abs() > 100.0,
                    "the old formula loses moment"
                );
                assert!((inner_front - if ay > 0.0 { old[0] } else { old[1] }) < -100.0);
            }
        }
        // far from lift: bit-identical to the formula without the cap
        for (ax, ay) in [(0.0, 0.0), (-3.0, 4.0), (2.0, -5.0), (-4.0, 5.0)] {
            assert_eq!(
                normal_loads(&p, ax, ay),
                uncapped(&p, ax, ay),
                "ax {ax} ay {ay}"
            );
        }
    }
}
