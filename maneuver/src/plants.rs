//! The vehicle models of `dynamics` as plants for the procedures: the nonlinear single-track
//! model ([`dynamics::bicycle::SingleTrack`]) as a [`LateralPlant`] and a [`Pose`] source, and
//! the 7-DOF vehicle as a [`LateralPlant`], so the slowly increasing steer of FMVSS 126 runs
//! on the model the project calibrates and controls. Only the coupling lives here; the
//! physics is in `dynamics`.
//!
//! The SIS is driven at a held speed (S7.6: 80 +- 2 km/h), so the Vehicle7 adapter holds the
//! speed with a proportional drive torque on the rear wheels (the BMW 320i of
//! REFERENCE-DATA.md is rear driven); no brakes.

use crate::fmvss126::LateralPlant;
use crate::Pose;
use dynamics::bicycle::SingleTrack;
use dynamics::{Input, Params, State};

impl From<&SingleTrack> for Pose {
    /// The pose a driver sees of the single-track model.
    fn from(v: &SingleTrack) -> Self {
        Pose {
            x: v.x,
            y: v.y,
            yaw: v.yaw,
            vx: v.vx,
        }
    }
}

impl LateralPlant for SingleTrack {
    fn reset(&mut self, speed: f64) {
        *self = SingleTrack::new(self.params, speed);
    }

    fn step(&mut self, steering_wheel_angle: f64, h: f64) -> f64 {
        self.advance(steering_wheel_angle, h);
        self.ay
    }
}

/// Vehicle7 with a speed-holding drive torque.
#[derive(Debug, Clone)]
pub struct Vehicle7Plant {
    /// Model parameters.
    pub params: Params<f64>,
    /// Current state.
    pub state: State<f64>,
    /// Speed the drive torque holds [m/s].
    pub target_speed: f64,
    /// Drive torque per speed error, summed over the two rear wheels [N.m per m/s] (ours:
    /// 2000, which holds 80 km/h within 0.1 km/h against the cornering drag of the SIS).
    pub speed_gain: f64,
}

impl Vehicle7Plant {
    /// The model with `params`, straight at rest until [`LateralPlant::reset`].
    pub fn new(params: Params<f64>) -> Self {
        Vehicle7Plant {
            state: State::straight(&params, 0.0),
            params,
            target_speed: 0.0,
            speed_gain: 2000.0,
        }
    }
}

impl LateralPlant for Vehicle7Plant {
    fn reset(&mut self, speed: f64) {
        self.state = State::straight(&self.params, speed);
        self.target_speed = speed;
    }

    fn step(&mut self, steering_wheel_angle: f64, h: f64) -> f64 {
        let torque = self.speed_gain * (self.target_speed - self.state.vx);
        let mut u = Input::steer(steering_wheel_angle);
        u.drive_torque = [0.0, 0.0, 0.5 * torque, 0.5 * torque];
        self.state = dynamics::step(&self.params, &self.state, &u, h);
        dynamics::outputs(&self.params, &self.state, &u).ay
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmvss126::{
        slowly_increasing_steer, steady_state_angle_bisection, SisConfig, G, SIS_A_G, SIS_RATE,
        TEST_SPEED,
    };
    use std::f64::consts::PI;

    #[test]
    fn sis_on_vehicle7_finds_a_within_1_percent_of_bisection() {
        let mut plant = Vehicle7Plant::new(Params::defaults());
        // A quasi-static ramp, 1/40 of 13.5 deg/s. The default Vehicle7's lateral acceleration
        // lags its steering by about 0.26 s at 80 km/h (measured here: A read at 13.5, 1.35
        // and 0.34 deg/s exceeds the steady state by 0.257, 0.26 and 0.27 s x rate), so at the
        // standard's rate the SIS reads A about 3.5 deg (23 %) above the steady state.
        let cfg = SisConfig {
            rate: SIS_RATE / 40.0,
            runs_per_direction: 1,
            ..SisConfig::default()
        };
        let sis = slowly_increasing_steer(&mut plant, &cfg).unwrap();
        let bis = steady_state_angle_bisection(&mut plant, SIS_A_G * G, TEST_SPEED, 4.0, 1e-3, PI);
        let rel = (sis.a_unrounded - bis).abs() / bis;
        assert!(
            rel < 0.01,
            "SIS {} deg vs bisection {} deg",
            sis.a_unrounded.to_degrees(),
            bis.to_degrees()
        );
        // Left and right agree for the symmetric vehicle.
        let (l, r) = (sis.runs[0].angle_at_a_g, sis.runs[1].angle_at_a_g);
        assert!((l + r).abs() < 0.01 * l.abs(), "{l} {r}");
        // The speed was held.
        assert!((plant.state.vx - TEST_SPEED).abs() < 0.5);
    }
}
