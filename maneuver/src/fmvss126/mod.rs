//! FMVSS 126 / UN GTR 8 electronic-stability-control test: the sine-with-dwell steering
//! profile, the amplitude series, the slowly increasing steer (SIS) that fixes the amplitude
//! unit A, and the evaluation of a run: beginning and completion of steer (BOS, COS), the
//! two yaw-rate ratios and the lateral displacement, on data filtered as the standard says.
//!
//! Source of every number: 49 CFR 571.126 (S5.2, S7.6, S7.9, S7.11) as summarised in
//! ../shared/REFERENCE-DATA.md, "FMVSS 126 / UN GTR 8 sine with dwell". Where the
//! standard is silent (numerical tolerances, the regression window of the SIS), the choice is
//! marked as ours.
//!
//! Signs follow ISO 8855 (CONVENTIONS.md): positive steering and yaw rate are to the left,
//! i.e. counter-clockwise at the steering wheel. The standard's "counter-clockwise first"
//! series is [`Direction::Left`](crate::Direction::Left).
//!
//! The code is in four parts, re-exported here: [`profile`] (the sine-with-dwell steering),
//! [`series`] (the amplitudes of a test), [`criteria`] (evaluating one run) and [`sis`] (the
//! slowly increasing steer that fixes A).

pub mod criteria;
pub mod profile;
pub mod series;
pub mod sis;

pub use criteria::*;
pub use profile::*;
pub use series::*;
pub use sis::*;

use std::f64::consts::PI;

/// Degrees per radian.
pub(crate) const DEG: f64 = PI / 180.0;

/// Cutoff of the 12-pole phaseless Butterworth for steering-wheel angle \[Hz\] (S7.11: 10 Hz).
pub const STEERING_CUTOFF: f64 = 10.0;
/// Cutoff for yaw rate \[Hz\] (S7.11: 6 Hz).
pub const YAW_RATE_CUTOFF: f64 = 6.0;
/// Cutoff for lateral acceleration \[Hz\] (S7.11: 6 Hz).
pub const LATERAL_ACCEL_CUTOFF: f64 = 6.0;
/// Test speed [m/s] (S7.6, S7.9: 80 +- 2 km/h).
pub const TEST_SPEED: f64 = 80.0 / 3.6;
/// Standard gravity [m/s^2].
pub const G: f64 = dynamics::GRAVITY;

/// Why a run could not be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Fmvss126Error {
    /// The channels have different lengths, or too few samples.
    #[error("FMVSS 126 data: {0}")]
    BadData(String),
    /// The time base is not uniform (the filters need a fixed sample rate).
    #[error("FMVSS 126 data: time is not uniformly sampled near t = {0} s")]
    NonUniform(f64),
    /// The steering never reached 5 deg.
    #[error("FMVSS 126: the steering never reaches 5 deg, so there is no beginning of steer")]
    NoBeginOfSteer,
    /// The steering did not reverse, or not return to zero after the dwell.
    #[error("FMVSS 126: {0}")]
    NoCompletionOfSteer(String),
    /// No yaw-rate peak after the steering reversed.
    #[error("FMVSS 126: no yaw-rate peak after the steering reverses (between {0} s and the end)")]
    NoYawRatePeak(f64),
    /// The record ends before a time the criteria need.
    #[error("FMVSS 126: the record ends at {end} s, before {needed} s ({what})")]
    TooShort {
        /// Last time in the record \[s\].
        end: f64,
        /// The time needed \[s\].
        needed: f64,
        /// Which criterion needs it.
        what: &'static str,
    },
    /// The SIS never reached the lateral acceleration it needs.
    #[error("SIS: lateral acceleration reached only {reached:.3} g of the {needed:.3} g needed")]
    SisNotReached {
        /// Largest |ay| reached \[g\].
        reached: f64,
        /// Lateral acceleration needed \[g\].
        needed: f64,
    },
}
