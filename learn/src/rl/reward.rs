//! The reward of one decision interval (k plant steps), in its final form:
//!
//! ```text
//! r = - w_track  * mean over the interval of huber((yaw_rate - target) / s)
//!     - w_dir    * ( [yaw_rate > target] (p_fl + p_rl) + [yaw_rate < target] (p_fr + p_rr) ) / p_max
//!     - w_slip   * sum_i max(0, |kappa_i| - limit_i)
//!     - w_effort * (p_fl + p_fr + p_rl + p_rr) / (4 p_max)
//!
//! huber(x) = x^2 for |x| <= 1, 2|x| - 1 beyond
//! limit: 0.8 outer front, 0.2 inner front, 0.05 rear (the paper's numbers)
//! ```
//!
//! The second and third terms are the paper's: braking the left wheels (a left yaw moment)
//! while the car yaws more to the left than the target, or the right wheels while it yaws
//! less, and slip beyond a per-wheel limit. The paper's printed right-side condition
//! `yaw_rate < -target` is taken as the typo REFERENCE-DATA.md says it is. Its reward alone is
//! maximal with no braking at all, so the tracking term (the yaw-rate error the whole project
//! measures, quadratic like the RMSE it lowers, linear for large errors so a spin does not
//! swamp the value function) and a small effort term (no braking without need) are added.
//! "Outer" and "inner" follow the sign of the measured yaw rate: yawing left (r >= 0), the
//! right wheels are outer. Pressures are those commanded for the interval, slips those at
//! its end.

use super::config::RewardConfig;

/// The terms of one reward, each already weighted and signed (total = their sum).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RewardTerms {
    /// Yaw-rate tracking.
    pub tracking: f64,
    /// Wrong-side braking (paper).
    pub direction: f64,
    /// Slip beyond the limits (paper).
    pub slip: f64,
    /// Braking effort.
    pub effort: f64,
}

impl RewardTerms {
    /// The reward.
    pub fn total(&self) -> f64 {
        self.tracking + self.direction + self.slip + self.effort
    }
}

/// The Huber function used by the tracking term: x^2 inside |x| <= 1, 2|x| - 1 outside.
pub fn huber(x: f64) -> f64 {
    let a = x.abs();
    if a <= 1.0 {
        a * a
    } else {
        2.0 * a - 1.0
    }
}

/// The per-wheel slip limits for the current yaw direction, FL, FR, RL, RR.
pub fn slip_limits(cfg: &RewardConfig, yaw_rate: f64) -> [f64; 4] {
    let (fl, fr) = if yaw_rate >= 0.0 {
        // yawing left: right wheels outer
        (cfg.slip_inner_front, cfg.slip_outer_front)
    } else {
        (cfg.slip_outer_front, cfg.slip_inner_front)
    };
    [fl, fr, cfg.slip_rear, cfg.slip_rear]
}

/// The reward of one interval.
///
/// `mean_huber_error`: the mean over the interval's plant steps of huber((r - r_des) / s)
/// (see [`huber`], s = `cfg.tracking_scale`); `yaw_rate`, `target`: at the decision instant
/// (they choose the side the paper's penalty looks at); `pressures`: commanded \[bar\];
/// `slip`: slip ratios at the end of the interval.
pub fn reward(
    cfg: &RewardConfig,
    p_max: f64,
    mean_huber_error: f64,
    yaw_rate: f64,
    target: f64,
    pressures: &[f64; 4],
    slip: &[f64; 4],
) -> RewardTerms {
    let wrong = if yaw_rate > target {
        pressures[0] + pressures[2]
    } else if yaw_rate < target {
        pressures[1] + pressures[3]
    } else {
        0.0
    };
    let limits = slip_limits(cfg, yaw_rate);
    let excess: f64 = slip
        .iter()
        .zip(limits)
        .map(|(k, l)| (k.abs() - l).max(0.0))
        .sum();
    RewardTerms {
        tracking: -cfg.tracking * mean_huber_error,
        direction: -cfg.direction * wrong / p_max,
        slip: -cfg.slip * excess,
        effort: -cfg.effort * pressures.iter().sum::<f64>() / (4.0 * p_max),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> RewardConfig {
        RewardConfig {
            tracking: 2.0,
            tracking_scale: 0.1,
            direction: 0.5,
            slip: 3.0,
            slip_outer_front: 0.8,
            slip_inner_front: 0.2,
            slip_rear: 0.05,
            effort: 0.1,
        }
    }

    #[test]
    fn huber_is_quadratic_then_linear_and_continuous() {
        assert_eq!(huber(0.5), 0.25);
        assert_eq!(huber(-0.5), 0.25);
        assert_eq!(huber(1.0), 1.0);
        assert_eq!(huber(3.0), 5.0);
        assert!((huber(1.0 + 1e-9) - 1.0).abs() < 1e-8);
    }

    #[test]
    fn no_braking_on_target_costs_only_the_error() {
        let c = cfg();
        let r = reward(&c, 200.0, 0.3, 0.2, 0.2, &[0.0; 4], &[0.0; 4]);
        assert_eq!(r.tracking, -0.6);
        assert_eq!(r.direction, 0.0);
        assert_eq!(r.slip, 0.0);
        assert_eq!(r.effort, 0.0);
        assert_eq!(r.total(), -0.6);
    }

    #[test]
    fn wrong_side_braking_is_penalised_right_side_is_not() {
        let c = cfg();
        // yawing more to the left than the target: braking the left wheels is wrong
        let left = [40.0, 0.0, 20.0, 0.0];
        let right = [0.0, 40.0, 0.0, 20.0];
        let r = reward(&c, 200.0, 0.0, 0.5, 0.3, &left, &[0.0; 4]);
        assert!((r.direction - (-0.5 * 60.0 / 200.0)).abs() < 1e-15);
        let r = reward(&c, 200.0, 0.0, 0.5, 0.3, &right, &[0.0; 4]);
        assert_eq!(r.direction, 0.0);
        // yawing less than the target (understeer, or to the right): right wheels wrong
        let r = reward(&c, 200.0, 0.0, -0.1, 0.3, &right, &[0.0; 4]);
        assert!((r.direction - (-0.5 * 60.0 / 200.0)).abs() < 1e-15);
        let r = reward(&c, 200.0, 0.0, -0.1, 0.3, &left, &[0.0; 4]);
        assert_eq!(r.direction, 0.0);
        // effort: 60 bar over 4 wheels of 200 bar
        assert!((r.effort - (-0.1 * 60.0 / 800.0)).abs() < 1e-15);
    }

    #[test]
    fn slip_limits_follow_the_yaw_direction() {
        let c = cfg();
        // yawing left: FR is the outer front (0.8), FL the inner front (0.2)
        let slip = [-0.3, -0.5, -0.1, 0.0];
        let r = reward(&c, 200.0, 0.0, 0.4, 0.4, &[0.0; 4], &slip);
        // excess: FL 0.1, FR 0, RL 0.05, RR 0
        assert!((r.slip - (-3.0 * 0.15)).abs() < 1e-12, "{r:?}");
        // yawing right: FL outer (0.8), FR inner (0.2)
        let r = reward(&c, 200.0, 0.0, -0.4, -0.4, &[0.0; 4], &slip);
        // excess: FL 0, FR 0.3, RL 0.05
        assert!((r.slip - (-3.0 * 0.35)).abs() < 1e-12, "{r:?}");
        assert_eq!(slip_limits(&c, 1.0), [0.2, 0.8, 0.05, 0.05]);
        assert_eq!(slip_limits(&c, -1.0), [0.8, 0.2, 0.05, 0.05]);
    }
}
