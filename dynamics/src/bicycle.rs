//! A nonlinear single-track ("bicycle") model at constant speed, with saturating axle
//! forces: a small, self-contained plant for testing maneuvers and drivers (the `maneuver`
//! crate's tests) without the 7-DOF model. Not a calibrated vehicle.
//!
//! Equations (Rajamani, Vehicle Dynamics and Control, 2nd ed., section 2.3, with the small
//! steer-angle approximation cos(delta) = 1): alpha_f = delta - (vy + lf r)/vx,
//! alpha_r = -(vy - lr r)/vx, m (vy' + vx r) = Fyf + Fyr, Iz r' = lf Fyf - lr Fyr, and an
//! axle force Fy = mu Fz tanh(C alpha / (mu Fz)) that is linear (stiffness C) for small slip
//! and saturates at mu Fz. Pose: x' = vx cos(psi) - vy sin(psi), y' = vx sin(psi) +
//! vy cos(psi), psi' = r. Fourth-order Runge-Kutta with the input held over the step.

use crate::GRAVITY as G;
use serde::{Deserialize, Serialize};

/// Parameters of the single-track model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SingleTrackParams {
    /// Mass \[kg\].
    pub mass: f64,
    /// Yaw inertia [kg m^2].
    pub yaw_inertia: f64,
    /// CG to front axle \[m\].
    pub lf: f64,
    /// CG to rear axle \[m\].
    pub lr: f64,
    /// Front axle cornering stiffness [N/rad].
    pub cf: f64,
    /// Rear axle cornering stiffness [N/rad].
    pub cr: f64,
    /// Road friction \[1\].
    pub mu: f64,
    /// Steering ratio \[1\].
    pub steering_ratio: f64,
}

impl Default for SingleTrackParams {
    /// Mass, inertia and axle positions of the BMW 320i of REFERENCE-DATA.md ("Vehicles",
    /// CommonRoad parameters_vehicle2); cornering stiffnesses 80 and 110 kN/rad are ours, chosen
    /// for a mildly understeering car (K_us about 0.0031 s^2/m); steering ratio 15
    /// (REFERENCE-DATA.md, "typical").
    fn default() -> Self {
        SingleTrackParams {
            mass: 1093.3,
            yaw_inertia: 1791.6,
            lf: 1.156,
            lr: 1.423,
            cf: 80_000.0,
            cr: 110_000.0,
            mu: 1.0,
            steering_ratio: 15.0,
        }
    }
}

impl SingleTrackParams {
    /// Understeer gradient K_us = m (lr/Cf - lf/Cr) / L [s^2/m].
    pub fn understeer_gradient(&self) -> f64 {
        let l = self.lf + self.lr;
        self.mass * (self.lr / self.cf - self.lf / self.cr) / l
    }
}

/// State of the single-track model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SingleTrack {
    /// Parameters.
    pub params: SingleTrackParams,
    /// Longitudinal speed, held constant [m/s].
    pub vx: f64,
    /// Lateral velocity [m/s].
    pub vy: f64,
    /// Yaw rate [rad/s].
    pub yaw_rate: f64,
    /// Ground-frame position x \[m\].
    pub x: f64,
    /// Ground-frame position y \[m\].
    pub y: f64,
    /// Yaw angle \[rad\].
    pub yaw: f64,
    /// Lateral acceleration at the end of the last step [m/s^2].
    pub ay: f64,
}

impl SingleTrack {
    /// Straight driving at `vx` from the origin.
    pub fn new(params: SingleTrackParams, vx: f64) -> Self {
        SingleTrack {
            params,
            vx,
            vy: 0.0,
            yaw_rate: 0.0,
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
            ay: 0.0,
        }
    }

    /// (vy', r', lateral acceleration) for state (vy, r) and road-wheel angle delta.
    fn lateral(&self, vy: f64, r: f64, delta: f64) -> (f64, f64, f64) {
        let p = &self.params;
        let l = p.lf + p.lr;
        let vx = self.vx.max(0.1);
        let fzf = p.mass * G * p.lr / l;
        let fzr = p.mass * G * p.lf / l;
        let force = |c: f64, fz: f64, alpha: f64| {
            let cap = p.mu * fz;
            cap * (c * alpha / cap).tanh()
        };
        let fyf = force(p.cf, fzf, delta - (vy + p.lf * r) / vx);
        let fyr = force(p.cr, fzr, -(vy - p.lr * r) / vx);
        let ay = (fyf + fyr) / p.mass;
        (ay - vx * r, (p.lf * fyf - p.lr * fyr) / p.yaw_inertia, ay)
    }

    /// Advances by `h` with steering-wheel angle `swa` \[rad\] held (RK4).
    pub fn advance(&mut self, swa: f64, h: f64) {
        let delta = swa / self.params.steering_ratio;
        let vx = self.vx;
        let f = |s: &SingleTrack, st: [f64; 5]| -> [f64; 5] {
            let [vy, r, _, _, psi] = st;
            let (dvy, dr, _) = s.lateral(vy, r, delta);
            [
                dvy,
                dr,
                vx * psi.cos() - vy * psi.sin(),
                vx * psi.sin() + vy * psi.cos(),
                r,
            ]
        };
        let x0 = [self.vy, self.yaw_rate, self.x, self.y, self.yaw];
        let add = |a: [f64; 5], k: [f64; 5], c: f64| {
            let mut o = a;
            for i in 0..5 {
                o[i] += c * k[i];
            }
            o
        };
        let k1 = f(self, x0);
        let k2 = f(self, add(x0, k1, 0.5 * h));
        let k3 = f(self, add(x0, k2, 0.5 * h));
        let k4 = f(self, add(x0, k3, h));
        let mut x1 = x0;
        for i in 0..5 {
            x1[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        [self.vy, self.yaw_rate, self.x, self.y, self.yaw] = x1;
        self.ay = self.lateral(self.vy, self.yaw_rate, delta).2;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steady_state_matches_linear_theory_at_small_steer() {
        let p = SingleTrackParams::default();
        let mut v = SingleTrack::new(p, 20.0);
        let swa = 0.05;
        for _ in 0..5000 {
            v.advance(swa, 1e-3);
        }
        let l = p.lf + p.lr;
        let r_lin = 20.0 * (swa / 15.0) / (l + p.understeer_gradient() * 400.0);
        assert!(
            (v.yaw_rate - r_lin).abs() / r_lin < 2e-3,
            "{} vs {r_lin}",
            v.yaw_rate
        );
        assert!((v.ay - 20.0 * v.yaw_rate).abs() < 1e-6);
        assert!(v.y > 0.0 && v.yaw > 0.0, "positive steer turns left");
    }

    #[test]
    fn lateral_acceleration_saturates_at_friction() {
        let mut v = SingleTrack::new(SingleTrackParams::default(), 22.0);
        let mut peak: f64 = 0.0;
        for _ in 0..3000 {
            v.advance(3.0, 1e-3);
            peak = peak.max(v.ay.abs());
        }
        assert!(peak <= 1.0 * G * (1.0 + 1e-9), "peak {peak}");
    }
}
