//! The sine-with-dwell steering profile of FMVSS 126 (S7.9.1) and the steering angle that
//! marks the beginning of steer.

use super::DEG;
use crate::Direction;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Sine frequency of the sine-with-dwell profile \[Hz\] (S7.9.1: 0.7 Hz).
pub const FREQUENCY: f64 = 0.7;
/// Dwell at the second peak \[s\] (S7.9.1: 500 ms).
pub const DWELL: f64 = 0.5;
/// Steering angle that marks the beginning of steer \[rad\] (S7.11.5 / REFERENCE-DATA: 5 deg).
pub const BOS_THRESHOLD: f64 = 5.0 * DEG;

/// The sine-with-dwell steering profile (S7.9.1): a 0.7 Hz sine of amplitude A whose second
/// peak is held for 500 ms, then the sine completes and the steering stays at zero.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SineWithDwell {
    /// Amplitude \[rad\] (> 0); the sign comes from `direction`.
    pub amplitude: f64,
    /// Direction of the first half-wave.
    pub direction: Direction,
    /// Sine frequency \[Hz\].
    pub frequency: f64,
    /// Dwell at the second peak \[s\].
    pub dwell: f64,
    /// Time the sine starts \[s\].
    pub start_time: f64,
}

impl SineWithDwell {
    /// The standard's profile (0.7 Hz, 500 ms dwell) of amplitude \[rad\] from `start_time`.
    pub fn standard(amplitude: f64, direction: Direction, start_time: f64) -> Self {
        SineWithDwell {
            amplitude,
            direction,
            frequency: FREQUENCY,
            dwell: DWELL,
            start_time,
        }
    }

    /// Period of the sine \[s\].
    pub fn period(&self) -> f64 {
        1.0 / self.frequency
    }

    /// Steering-wheel angle \[rad\] at time `t`.
    pub fn angle(&self, t: f64) -> f64 {
        let tau = t - self.start_time;
        let period = self.period();
        let w = 2.0 * PI * self.frequency;
        let a = self.amplitude * self.direction.sign();
        if tau <= 0.0 {
            0.0
        } else if tau < 0.75 * period {
            a * (w * tau).sin()
        } else if tau < 0.75 * period + self.dwell {
            -a
        } else if tau < period + self.dwell {
            a * (w * (tau - self.dwell)).sin()
        } else {
            0.0
        }
    }

    /// Commanded beginning of steer: when |angle| first reaches 5 deg \[s\]; `None` for
    /// amplitudes below 5 deg.
    pub fn bos_time(&self) -> Option<f64> {
        (self.amplitude >= BOS_THRESHOLD).then(|| {
            self.start_time + (BOS_THRESHOLD / self.amplitude).asin() / (2.0 * PI * self.frequency)
        })
    }

    /// Commanded completion of steer: the steering is back at zero after the dwell \[s\].
    pub fn cos_time(&self) -> f64 {
        self.start_time + self.period() + self.dwell
    }

    /// Start of the dwell (the second peak) \[s\].
    pub fn dwell_start(&self) -> f64 {
        self.start_time + 0.75 * self.period()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn deg(x: f64) -> f64 {
        x * DEG
    }

    #[test]
    fn profile_timing_and_shape() {
        let a = deg(100.0);
        let s = SineWithDwell::standard(a, Direction::Left, 1.0);
        let period = 1.0 / 0.7;
        assert_eq!(s.angle(0.9), 0.0);
        assert!(
            (s.angle(1.0 + 0.25 * period) - a).abs() < 1e-12,
            "first peak"
        );
        assert!(s.angle(1.0 + 0.5 * period).abs() < 1e-12, "reversal");
        // The dwell: held at -A for 500 ms from the second peak.
        let t2 = s.dwell_start();
        assert!((t2 - (1.0 + 0.75 * period)).abs() < 1e-12);
        for dt in [0.0, 0.1, 0.25, 0.499] {
            assert!((s.angle(t2 + dt) + a).abs() < 1e-9, "dwell at +{dt}");
        }
        assert!((s.cos_time() - (1.0 + period + 0.5)).abs() < 1e-12);
        assert!(s.angle(s.cos_time() - 1e-9).abs() < 1e-6);
        assert_eq!(s.angle(s.cos_time() + 0.01), 0.0);
        // Continuous everywhere (no jump at the dwell's ends).
        let mut prev = s.angle(0.0);
        for i in 1..4000 {
            let v = s.angle(i as f64 * 1e-3);
            assert!((v - prev).abs() < 2.0 * PI * 0.7 * a * 1e-3 * 1.01);
            prev = v;
        }
        // BOS: asin(5/100)/(2 pi 0.7) after the start.
        let bos = 1.0 + (0.05f64).asin() / (2.0 * PI * 0.7);
        assert!((s.bos_time().unwrap() - bos).abs() < 1e-12);
        assert!((s.angle(bos) - BOS_THRESHOLD).abs() < 1e-12);
        // Clockwise mirrors it.
        let c = SineWithDwell::standard(a, Direction::Right, 1.0);
        assert_eq!(c.angle(1.3), -s.angle(1.3));
        // Peak steering rate 2 pi 0.7 A (REFERENCE-DATA: about 1190 deg/s at 270 deg).
        let r = 2.0 * PI * 0.7 * 270.0;
        assert!((r - 1187.5).abs() < 0.5);
    }
}
