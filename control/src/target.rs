//! Target yaw rate: the steady-state single-track yaw gain with the understeer gradient,
//! limited by road friction, through a first-order lag.
//!
//! r_ss = vx * delta / (L + K_us * vx^2), delta = steering-wheel angle / steering ratio,
//! |r_ss| <= k_mu * mu * g / |vx| (Rajamani, Vehicle Dynamics and Control, 2nd ed.,
//! section 8.5; ../shared/REFERENCE-DATA.md, "Target yaw rate").

use serde::{Deserialize, Serialize};

/// Standard gravity [m/s^2].
pub const G: f64 = dynamics::GRAVITY;

/// Below this speed [m/s] the friction limit uses this speed, so it stays finite at standstill.
pub const V_MIN_LIMIT: f64 = 0.1;

/// Parameters of the target yaw-rate logic.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TargetParams {
    /// Steering ratio: steering-wheel angle / road-wheel angle \[1\].
    pub steering_ratio: f64,
    /// Wheelbase L = lf + lr \[m\].
    pub wheelbase: f64,
    /// Understeer gradient K_us [s^2/m] (>= 0: the reference is neutral or understeering).
    pub understeer_gradient: f64,
    /// Road friction coefficient mu \[1\].
    pub mu: f64,
    /// Share of the friction limit the target may use, k_mu \[1\] (0.85 in Rajamani).
    pub friction_factor: f64,
    /// Time constant of the first-order lag \[s\]; 0 means no lag.
    pub lag_time_constant: f64,
}

impl Default for TargetParams {
    /// The linear handling of the default vehicle of `dynamics` (steering ratio, wheelbase,
    /// understeer gradient from its axle cornering stiffnesses), mu 1, k_mu 0.85, 50 ms lag.
    fn default() -> Self {
        Self::for_vehicle(&dynamics::Params::defaults())
    }
}

impl TargetParams {
    /// The target of a vehicle: its own linear single-track behaviour (the reference an ESC
    /// tracks), mu 1, k_mu 0.85, 50 ms lag.
    pub fn for_vehicle(p: &dynamics::Params<f64>) -> Self {
        let lin = dynamics::linear_handling(p);
        TargetParams {
            steering_ratio: lin.steering_ratio,
            wheelbase: lin.wheelbase,
            understeer_gradient: lin.understeer_gradient.max(0.0),
            mu: 1.0,
            friction_factor: 0.85,
            lag_time_constant: 0.05,
        }
    }

    /// The friction limit of the yaw rate at speed `vx` [rad/s].
    pub fn friction_limit(&self, vx: f64) -> f64 {
        self.friction_factor * self.mu * G / vx.abs().max(V_MIN_LIMIT)
    }

    /// The steady-state target yaw rate [rad/s] for a steering-wheel angle \[rad\] at `vx` [m/s].
    pub fn steady_state(&self, steering_wheel_angle: f64, vx: f64) -> f64 {
        let delta = steering_wheel_angle / self.steering_ratio;
        let r = vx * delta / (self.wheelbase + self.understeer_gradient * vx * vx);
        let lim = self.friction_limit(vx);
        r.clamp(-lim, lim)
    }
}

/// The target yaw-rate generator: the steady state through a first-order lag, advanced with
/// the exact discretisation for a step with inputs held (zero-order hold).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TargetYawRate {
    /// Parameters.
    pub params: TargetParams,
    /// The lagged target [rad/s].
    pub yaw_rate_target: f64,
}

impl TargetYawRate {
    /// A generator at rest.
    pub fn new(params: TargetParams) -> Self {
        TargetYawRate {
            params,
            yaw_rate_target: 0.0,
        }
    }

    /// Starts the lag at the steady state of the current inputs (no start-up transient).
    pub fn reset_to_steady_state(&mut self, steering_wheel_angle: f64, vx: f64) {
        self.yaw_rate_target = self.params.steady_state(steering_wheel_angle, vx);
    }

    /// Advances by `h` seconds with the inputs held over the step.
    pub fn step(&mut self, steering_wheel_angle: f64, vx: f64, h: f64) -> f64 {
        let r_ss = self.params.steady_state(steering_wheel_angle, vx);
        let tau = self.params.lag_time_constant;
        self.yaw_rate_target = if tau > 0.0 {
            r_ss + (self.yaw_rate_target - r_ss) * (-h / tau).exp()
        } else {
            r_ss
        };
        self.yaw_rate_target
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_gain_below_limit() {
        let p = TargetParams::default();
        let (swa, vx) = (0.2, 20.0);
        let expect =
            vx * (swa / p.steering_ratio) / (p.wheelbase + p.understeer_gradient * vx * vx);
        assert!((p.steady_state(swa, vx) - expect).abs() < 1e-15);
        assert!(expect < p.friction_limit(vx));
    }

    #[test]
    fn friction_limit_holds_and_is_symmetric() {
        let p = TargetParams::default();
        let vx = 25.0;
        let lim = 0.85 * G / vx;
        assert!((p.steady_state(5.0, vx) - lim).abs() < 1e-15);
        assert!((p.steady_state(-5.0, vx) + lim).abs() < 1e-15);
    }

    #[test]
    fn standstill_is_finite_and_zero() {
        let p = TargetParams::default();
        assert_eq!(p.steady_state(1.0, 0.0), 0.0);
        assert!(p.friction_limit(0.0).is_finite());
    }

    #[test]
    fn lag_settles_on_steady_state_with_exact_exponential() {
        let mut t = TargetYawRate::new(TargetParams::default());
        let r_ss = t.params.steady_state(0.1, 20.0);
        let h = 0.001;
        t.step(0.1, 20.0, h);
        let one = r_ss * (1.0 - (-h / 0.05f64).exp());
        assert!((t.yaw_rate_target - one).abs() < 1e-15);
        for _ in 0..2000 {
            t.step(0.1, 20.0, h);
        }
        assert!((t.yaw_rate_target - r_ss).abs() < 1e-12);
    }

    #[test]
    fn no_lag_is_immediate() {
        let p = TargetParams {
            lag_time_constant: 0.0,
            ..TargetParams::default()
        };
        let mut t = TargetYawRate::new(p);
        assert_eq!(t.step(0.1, 20.0, 0.001), p.steady_state(0.1, 20.0));
    }
}
