//! Ramp-and-hold steering inputs: the J-turn (a fast ramp to an amplitude, held) and the
//! slow ramp of the FMVSS 126 slowly increasing steer, as time profiles for a driver.
//!
//! J-turn: NHTSA's rollover-resistance J-turn steers to about 8A at about 1000 deg/s from up
//! to 60 mph (DOT HS 809 513, details unverified); the paper's stage 2 uses a sudden input
//! above 90 deg from above 80 km/h (../shared/REFERENCE-DATA.md, "J-turn").

use super::fmvss126::BOS_THRESHOLD;
use super::Direction;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Default J-turn steering rate [rad/s]: about 1000 deg/s (DOT HS 809 513, unverified).
pub const JTURN_RATE: f64 = 1000.0 * PI / 180.0;

/// A ramp from zero at `rate` to `amplitude` in `direction`, starting at `start_time`,
/// then held (the J-turn; with the SIS rate and a large amplitude, the SIS ramp).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RampHold {
    /// Final angle \[rad\] (> 0).
    pub amplitude: f64,
    /// Direction of the steer.
    pub direction: Direction,
    /// Steering-wheel rate of the ramp [rad/s] (> 0).
    pub rate: f64,
    /// Start of the ramp \[s\].
    pub start_time: f64,
}

impl RampHold {
    /// Steering-wheel angle \[rad\] at `t`.
    pub fn angle(&self, t: f64) -> f64 {
        self.direction.sign() * (self.rate * (t - self.start_time)).clamp(0.0, self.amplitude)
    }

    /// When the steering reaches 5 deg \[s\] (`None` if the amplitude is smaller).
    pub fn bos_time(&self) -> Option<f64> {
        (self.amplitude >= BOS_THRESHOLD).then(|| self.start_time + BOS_THRESHOLD / self.rate)
    }

    /// When the ramp reaches the amplitude \[s\].
    pub fn ramp_end(&self) -> f64 {
        self.start_time + self.amplitude / self.rate
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_timing_and_hold() {
        let j = RampHold {
            amplitude: 120f64.to_radians(),
            direction: Direction::Right,
            rate: JTURN_RATE,
            start_time: 1.0,
        };
        assert_eq!(j.angle(0.5), 0.0);
        assert_eq!(j.angle(1.0), 0.0);
        assert!((j.angle(1.06) + 60f64.to_radians()).abs() < 1e-12);
        assert!((j.ramp_end() - 1.12).abs() < 1e-12);
        assert!((j.angle(5.0) + 120f64.to_radians()).abs() < 1e-12);
        assert!((j.bos_time().unwrap() - 1.005).abs() < 1e-12);
    }
}
