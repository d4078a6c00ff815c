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
//! series is [`Direction::Left`].

use super::filter::phaseless_12_pole;
use super::Direction;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Degrees per radian.
const DEG: f64 = PI / 180.0;

/// Sine frequency of the sine-with-dwell profile \[Hz\] (S7.9.1: 0.7 Hz).
pub const FREQUENCY: f64 = 0.7;
/// Dwell at the second peak \[s\] (S7.9.1: 500 ms).
pub const DWELL: f64 = 0.5;
/// Steering angle that marks the beginning of steer \[rad\] (S7.11.5 / REFERENCE-DATA: 5 deg).
pub const BOS_THRESHOLD: f64 = 5.0 * DEG;
/// First series amplitude in units of A (S7.9.3: 1.5A).
pub const SERIES_START: f64 = 1.5;
/// Amplitude increment in units of A (S7.9.3: 0.5A).
pub const SERIES_STEP: f64 = 0.5;
/// The series runs to at least this many A ... (S7.9.3: 6.5A)
pub const SERIES_END_A: f64 = 6.5;
/// ... or to at least this steering angle, whichever is greater \[rad\] (S7.9.3: 270 deg) ...
pub const SERIES_END_MIN: f64 = 270.0 * DEG;
/// ... but never beyond this angle \[rad\] (S7.9.3: 300 deg).
pub const SERIES_END_MAX: f64 = 300.0 * DEG;
/// Lateral displacement applies to runs of at least this many A (S5.2.3: 5A and greater).
pub const RESPONSIVENESS_FROM_A: f64 = 5.0;
/// Yaw-rate ratio limit 1.000 s after COS (S5.2.1: 35 %).
pub const RATIO_1000_LIMIT: f64 = 0.35;
/// Yaw-rate ratio limit 1.750 s after COS (S5.2.2: 20 %).
pub const RATIO_1750_LIMIT: f64 = 0.20;
/// Time after COS of the first yaw-rate ratio \[s\] (S5.2.1).
pub const RATIO_1000_TIME: f64 = 1.000;
/// Time after COS of the second yaw-rate ratio \[s\] (S5.2.2).
pub const RATIO_1750_TIME: f64 = 1.750;
/// Time after BOS of the lateral displacement \[s\] (S5.2.3: 1.07 s).
pub const DISPLACEMENT_TIME: f64 = 1.07;
/// Minimum lateral displacement, GVWR up to 3500 kg \[m\] (S5.2.3: 1.83 m).
pub const DISPLACEMENT_MIN: f64 = 1.83;
/// Minimum lateral displacement, GVWR over 3500 kg \[m\] (S5.2.3: 1.52 m).
pub const DISPLACEMENT_MIN_HEAVY: f64 = 1.52;
/// Cutoff of the 12-pole phaseless Butterworth for steering-wheel angle \[Hz\] (S7.11: 10 Hz).
pub const STEERING_CUTOFF: f64 = 10.0;
/// Cutoff for yaw rate \[Hz\] (S7.11: 6 Hz).
pub const YAW_RATE_CUTOFF: f64 = 6.0;
/// Cutoff for lateral acceleration \[Hz\] (S7.11: 6 Hz).
pub const LATERAL_ACCEL_CUTOFF: f64 = 6.0;
/// Test speed [m/s] (S7.6, S7.9: 80 +- 2 km/h).
pub const TEST_SPEED: f64 = 80.0 / 3.6;
/// SIS steering rate [rad/s] (S7.6: 13.5 deg/s).
pub const SIS_RATE: f64 = 13.5 * DEG;
/// SIS ends at about this lateral acceleration \[g\] (S7.6: about 0.5 g).
pub const SIS_END_G: f64 = 0.5;
/// A is the steering-wheel angle for this lateral acceleration \[g\] (S7.6: 0.3 g).
pub const SIS_A_G: f64 = 0.3;
/// Standard gravity [m/s^2].
pub const G: f64 = dynamics::GRAVITY;
/// Share of the second peak at which the return to zero is extrapolated to find COS \[1\];
/// ours, not the standard's (see [`evaluate_run`]).
pub const COS_LEVEL: f64 = 0.2;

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

/// The amplitudes of one series [same unit as `a`, in rad]: 1.5A, 2A, ... in steps of 0.5A
/// up to the greater of 6.5A and 270 deg, the last run at exactly that value, never above
/// 300 deg (S7.9.3). `a` must be positive.
pub fn amplitude_series(a: f64) -> Vec<f64> {
    assert!(a > 0.0, "amplitude unit A must be positive, got {a}");
    let last = (SERIES_END_A * a).clamp(SERIES_END_MIN, SERIES_END_MAX);
    let mut out = Vec::new();
    let mut k = 0u32;
    loop {
        let amp = (SERIES_START + SERIES_STEP * k as f64) * a;
        // A relative tolerance so that 6.5A itself is not repeated through rounding.
        if amp >= last * (1.0 - 1e-9) {
            out.push(last);
            return out;
        }
        out.push(amp);
        k += 1;
    }
}

/// One run of the full test: its direction and amplitude \[rad\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SeriesRun {
    /// Direction of the first half-wave.
    pub direction: Direction,
    /// Amplitude \[rad\].
    pub amplitude: f64,
    /// Amplitude in units of A.
    pub in_a: f64,
}

impl SeriesRun {
    /// Whether the lateral-displacement criterion applies (5A and greater, S5.2.3).
    pub fn responsiveness_applies(&self) -> bool {
        self.in_a >= RESPONSIVENESS_FROM_A - 1e-9
    }
}

/// The whole test: the counter-clockwise (left-first) series, then the clockwise one
/// (S7.9.2), for amplitude unit `a` \[rad\].
pub fn test_runs(a: f64) -> Vec<SeriesRun> {
    [Direction::Left, Direction::Right]
        .into_iter()
        .flat_map(|direction| {
            amplitude_series(a)
                .into_iter()
                .map(move |amplitude| SeriesRun {
                    direction,
                    amplitude,
                    in_a: amplitude / a,
                })
        })
        .collect()
}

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

/// One run's measured channels, uniformly sampled, SI units and ISO 8855 signs.
#[derive(Debug, Clone, Copy)]
pub struct RunRecord<'a> {
    /// Time \[s\].
    pub time: &'a [f64],
    /// Steering-wheel angle \[rad\].
    pub steering_wheel_angle: &'a [f64],
    /// Yaw rate [rad/s].
    pub yaw_rate: &'a [f64],
    /// Lateral acceleration of the centre of gravity [m/s^2].
    pub lateral_acceleration: &'a [f64],
}

/// How to evaluate a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EvalOptions {
    /// Apply the standard's filters (S7.11); off only for tests on exact signals.
    pub filter: bool,
    /// Zero each channel by its mean over samples before this time \[s\] (the standard zeroes
    /// with static pretest data); `None` for no zeroing.
    pub zeroing_end: Option<f64>,
    /// Gross vehicle weight rating above 3500 kg (lateral displacement limit 1.52 m).
    pub heavy_vehicle: bool,
    /// Amplitude of the run in units of A, to decide whether the lateral-displacement
    /// criterion applies; `None` means it applies.
    pub amplitude_in_a: Option<f64>,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            filter: true,
            zeroing_end: None,
            heavy_vehicle: false,
            amplitude_in_a: None,
        }
    }
}

/// The evaluation of one sine-with-dwell run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunEvaluation {
    /// Sign of the first half-wave (+1 left / counter-clockwise, -1 right).
    pub initial_sign: f64,
    /// Beginning of steer \[s\]: the filtered, zeroed steering first reaches 5 deg.
    pub bos_time: f64,
    /// When the steering changes sign between the first and second peaks \[s\].
    pub reversal_time: f64,
    /// Completion of steer \[s\]: the steering returns to zero after the dwell.
    pub cos_time: f64,
    /// First yaw-rate peak after the steering reverses [rad/s] (signed).
    pub yaw_rate_peak: f64,
    /// Time of that peak \[s\].
    pub yaw_rate_peak_time: f64,
    /// Yaw rate 1.000 s after COS [rad/s].
    pub yaw_rate_1000: f64,
    /// Yaw rate 1.750 s after COS [rad/s].
    pub yaw_rate_1750: f64,
    /// yaw_rate_1000 / yaw_rate_peak \[1\] (S5.2.1 limit 0.35).
    pub ratio_1000: f64,
    /// yaw_rate_1750 / yaw_rate_peak \[1\] (S5.2.2 limit 0.20).
    pub ratio_1750: f64,
    /// Lateral displacement of the CG 1.07 s after BOS, positive in the direction of the
    /// first half-wave \[m\] (S5.2.3).
    pub lateral_displacement: f64,
    /// Lateral stability at 1.000 s passes.
    pub pass_ratio_1000: bool,
    /// Lateral stability at 1.750 s passes.
    pub pass_ratio_1750: bool,
    /// Whether the responsiveness criterion applies to this run (5A and greater).
    pub responsiveness_applies: bool,
    /// Responsiveness passes (true when it does not apply).
    pub pass_displacement: bool,
}

impl RunEvaluation {
    /// Every applicable criterion passes.
    pub fn pass(&self) -> bool {
        self.pass_ratio_1000 && self.pass_ratio_1750 && self.pass_displacement
    }
}

/// Linear interpolation of `v` sampled at increasing `t`, clamped at the ends.
pub fn interpolate(t: &[f64], v: &[f64], at: f64) -> f64 {
    match t.partition_point(|&x| x < at) {
        0 => v[0],
        i if i >= t.len() => v[t.len() - 1],
        i => {
            let (t0, t1) = (t[i - 1], t[i]);
            let s = if t1 > t0 { (at - t0) / (t1 - t0) } else { 1.0 };
            v[i - 1] + s * (v[i] - v[i - 1])
        }
    }
}

/// The time in (t[i-1], t[i]] where the linear interpolant of `v` reaches `level`.
fn crossing(t: &[f64], v: &[f64], i: usize, level: f64) -> f64 {
    let (v0, v1) = (v[i - 1], v[i]);
    if v1 == v0 {
        t[i]
    } else {
        t[i - 1] + (level - v0) / (v1 - v0) * (t[i] - t[i - 1])
    }
}

/// Checks lengths and uniform sampling; returns the sample rate \[Hz\].
fn sample_rate(time: &[f64], lens: &[usize]) -> Result<f64, Fmvss126Error> {
    let n = time.len();
    if n < 10 {
        return Err(Fmvss126Error::BadData(format!(
            "{n} samples; at least 10 needed"
        )));
    }
    if lens.iter().any(|&l| l != n) {
        return Err(Fmvss126Error::BadData(format!(
            "channels have {lens:?} samples but time has {n}"
        )));
    }
    let dt = (time[n - 1] - time[0]) / (n - 1) as f64;
    if dt.is_nan() || dt <= 0.0 {
        return Err(Fmvss126Error::BadData("time does not increase".into()));
    }
    for (i, w) in time.windows(2).enumerate() {
        if ((w[1] - w[0]) - dt).abs() > 1e-6 * dt.max(1e-3) + 1e-9 {
            return Err(Fmvss126Error::NonUniform(time[i]));
        }
    }
    Ok(1.0 / dt)
}

/// Subtracts the mean over the samples before `end`.
fn zero(time: &[f64], v: &mut [f64], end: f64) {
    let k = time.partition_point(|&t| t < end);
    if k > 0 {
        let mean = v[..k].iter().sum::<f64>() / k as f64;
        v.iter_mut().for_each(|x| *x -= mean);
    }
}

/// Evaluates one sine-with-dwell run (S7.11, S5.2): filters and zeroes the channels, finds
/// BOS, the steering reversal and COS, the first yaw-rate peak after the reversal, the two
/// yaw-rate ratios and the lateral displacement (double integral of the lateral acceleration
/// from BOS, starting at zero lateral velocity and displacement).
pub fn evaluate_run(rec: &RunRecord, opt: &EvalOptions) -> Result<RunEvaluation, Fmvss126Error> {
    let t = rec.time;
    let fs = sample_rate(
        t,
        &[
            rec.steering_wheel_angle.len(),
            rec.yaw_rate.len(),
            rec.lateral_acceleration.len(),
        ],
    )?;
    let prep = |x: &[f64], fc: f64| {
        let mut y = if opt.filter {
            phaseless_12_pole(x, fc, fs)
        } else {
            x.to_vec()
        };
        if let Some(end) = opt.zeroing_end {
            zero(t, &mut y, end);
        }
        y
    };
    let swa = prep(rec.steering_wheel_angle, STEERING_CUTOFF);
    let r = prep(rec.yaw_rate, YAW_RATE_CUTOFF);
    let ay = prep(rec.lateral_acceleration, LATERAL_ACCEL_CUTOFF);
    let n = t.len();
    let end = t[n - 1];

    // BOS: first reaching 5 deg (either way); its sign is the initial direction.
    let i_bos = (0..n)
        .find(|&i| swa[i].abs() >= BOS_THRESHOLD)
        .ok_or(Fmvss126Error::NoBeginOfSteer)?;
    let s0 = swa[i_bos].signum();
    let sd: Vec<f64> = swa.iter().map(|x| s0 * x).collect();
    let bos_time = if i_bos == 0 {
        t[0]
    } else {
        crossing(t, &sd, i_bos, BOS_THRESHOLD)
    };

    // Reversal: the steering changes sign after BOS.
    let i_rev = (i_bos..n).find(|&i| sd[i] < 0.0).ok_or_else(|| {
        Fmvss126Error::NoCompletionOfSteer("the steering never changes sign after BOS".into())
    })?;
    let reversal_time = crossing(t, &sd, i_rev, 0.0);
    // The second half-wave: its extremum, then the return to zero.
    let i_second = (i_rev..n)
        .find(|&i| sd[i] <= -BOS_THRESHOLD)
        .ok_or_else(|| {
            Fmvss126Error::NoCompletionOfSteer("the second half-wave never reaches 5 deg".into())
        })?;
    let i_ret = (i_second..n)
        .find(|&i| sd[i] >= -BOS_THRESHOLD)
        .unwrap_or(n - 1);
    let i_peak2 = (i_second..=i_ret)
        .min_by(|&a, &b| sd[a].total_cmp(&sd[b]))
        .unwrap_or(i_second);
    // COS: where the final quarter-wave returns to zero. The filter rounds the kink where
    // the sine meets the zero that follows, so the zero is found by extrapolating the
    // return from the level COS_LEVEL of the second peak, where it is still a clean sine,
    // along its local slope (ours; for a 0.7 Hz sine the extrapolation is exact to 1 ms).
    let level = COS_LEVEL * sd[i_peak2].abs();
    let i_lvl = (i_peak2..n).find(|&i| sd[i] >= -level).ok_or_else(|| {
        Fmvss126Error::NoCompletionOfSteer(
            "the steering does not return to zero after the dwell".into(),
        )
    })?;
    let t_lvl = crossing(t, &sd, i_lvl, -level);
    let (i0, i1) = (i_lvl.saturating_sub(1), (i_lvl + 1).min(n - 1));
    let slope = (sd[i1] - sd[i0]) / (t[i1] - t[i0]);
    let cos_time = if slope > 0.0 {
        t_lvl + level / slope
    } else {
        t_lvl
    };
    if cos_time > end {
        return Err(Fmvss126Error::NoCompletionOfSteer(
            "the record ends before the steering returns to zero".into(),
        ));
    }

    // First yaw-rate peak after the reversal, in the direction of the second half-wave:
    // the first local maximum of -s0 r that is positive and the largest within +-50 ms.
    let win = ((0.05 * fs).round() as usize).max(1);
    let q: Vec<f64> = r.iter().map(|x| -s0 * x).collect();
    let i_rpk = (i_rev.max(1)..n - 1)
        .find(|&i| {
            q[i] > 0.0 && q[i] >= q[i - 1] && q[i] >= q[i + 1] && {
                let lo = i.saturating_sub(win);
                let hi = (i + win).min(n - 1);
                q[lo..=hi].iter().all(|&x| x <= q[i])
            }
        })
        .ok_or(Fmvss126Error::NoYawRatePeak(reversal_time))?;
    let yaw_rate_peak = r[i_rpk];

    let need = |at: f64, what: &'static str| {
        if at > end + 1e-9 {
            Err(Fmvss126Error::TooShort {
                end,
                needed: at,
                what,
            })
        } else {
            Ok(at)
        }
    };
    let t1 = need(cos_time + RATIO_1000_TIME, "yaw rate at COS + 1.000 s")?;
    let t2 = need(cos_time + RATIO_1750_TIME, "yaw rate at COS + 1.750 s")?;
    let tl = need(
        bos_time + DISPLACEMENT_TIME,
        "lateral displacement at BOS + 1.07 s",
    )?;
    let yaw_rate_1000 = interpolate(t, &r, t1);
    let yaw_rate_1750 = interpolate(t, &r, t2);
    let ratio_1000 = yaw_rate_1000 / yaw_rate_peak;
    let ratio_1750 = yaw_rate_1750 / yaw_rate_peak;

    // Double integral of ay from BOS to BOS + 1.07 s, trapezoidal on the samples, starting
    // from the interpolated value at BOS and ending on the interpolated value at tl.
    let mut knots = vec![(bos_time, interpolate(t, &ay, bos_time))];
    knots.extend(
        (0..n)
            .filter(|&i| t[i] > bos_time && t[i] < tl)
            .map(|i| (t[i], ay[i])),
    );
    knots.push((tl, interpolate(t, &ay, tl)));
    let (mut v, mut y) = (0.0, 0.0);
    for w in knots.windows(2) {
        let h = w[1].0 - w[0].0;
        let v_next = v + 0.5 * h * (w[0].1 + w[1].1);
        y += 0.5 * h * (v + v_next);
        v = v_next;
    }
    let lateral_displacement = s0 * y;
    let limit = if opt.heavy_vehicle {
        DISPLACEMENT_MIN_HEAVY
    } else {
        DISPLACEMENT_MIN
    };
    let responsiveness_applies = opt
        .amplitude_in_a
        .is_none_or(|k| k >= RESPONSIVENESS_FROM_A - 1e-9);
    Ok(RunEvaluation {
        initial_sign: s0,
        bos_time,
        reversal_time,
        cos_time,
        yaw_rate_peak,
        yaw_rate_peak_time: t[i_rpk],
        yaw_rate_1000,
        yaw_rate_1750,
        ratio_1000,
        ratio_1750,
        lateral_displacement,
        pass_ratio_1000: ratio_1000 <= RATIO_1000_LIMIT,
        pass_ratio_1750: ratio_1750 <= RATIO_1750_LIMIT,
        responsiveness_applies,
        pass_displacement: !responsiveness_applies || lateral_displacement >= limit,
    })
}

/// A plant for the slowly increasing steer: steering-wheel angle in, lateral acceleration
/// out, at a constant (or held) speed. Implemented by test models here and by the 7-DOF
/// vehicle of `dynamics`.
pub trait LateralPlant {
    /// Puts the plant in straight-ahead driving at `speed` [m/s].
    fn reset(&mut self, speed: f64);
    /// Advances by `h` \[s\] with the steering-wheel angle \[rad\] held; returns the lateral
    /// acceleration of the CG [m/s^2] at the end of the step.
    fn step(&mut self, steering_wheel_angle: f64, h: f64) -> f64;
}

/// Settings of the slowly increasing steer (S7.6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SisConfig {
    /// Speed [m/s] (80 km/h).
    pub speed: f64,
    /// Steering rate [rad/s] (13.5 deg/s).
    pub rate: f64,
    /// Straight driving before the ramp \[s\] (ours: lets the plant settle).
    pub lead_time: f64,
    /// End of the ramp: |ay| reaches this \[g\] (about 0.5 g).
    pub end_g: f64,
    /// Give up beyond this steering-wheel angle \[rad\] (ours: 360 deg).
    pub max_angle: f64,
    /// Regression window on |ay| \[g\]. Ours: the standard only says "linear regression"; a
    /// window around 0.3 g inside the linear range keeps the fit away from the saturation
    /// near 0.5 g and from the noise near zero (NHTSA's procedure is reported to use
    /// 0.1 g to 0.375 g; unverified).
    pub fit_window_g: (f64, f64),
    /// Runs per direction (S7.6: three left, three right).
    pub runs_per_direction: usize,
    /// Step size \[s\] (the project's 1 ms grid).
    pub step: f64,
    /// Filter the channels as S7.11 says before the regression.
    pub filter: bool,
}

impl Default for SisConfig {
    fn default() -> Self {
        SisConfig {
            speed: TEST_SPEED,
            rate: SIS_RATE,
            lead_time: 1.0,
            end_g: SIS_END_G,
            max_angle: 360.0 * DEG,
            fit_window_g: (0.1, 0.375),
            runs_per_direction: 3,
            step: 1e-3,
            filter: true,
        }
    }
}

/// One SIS run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SisRun {
    /// Direction of the ramp.
    pub direction: Direction,
    /// Steering-wheel angle for 0.3 g from the regression \[rad\] (signed).
    pub angle_at_a_g: f64,
    /// Slope of the regression [rad per m/s^2].
    pub slope: f64,
    /// Samples in the regression window.
    pub samples: usize,
}

/// The result of the SIS: its runs and A.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SisResult {
    /// Every run, left ones first.
    pub runs: Vec<SisRun>,
    /// Mean of the |angle at 0.3 g| \[rad\], before rounding.
    pub a_unrounded: f64,
    /// A \[rad\]: that mean rounded to 0.1 deg (S7.6).
    pub a: f64,
}

/// Least-squares line y = c0 + c1 x.
fn fit_line(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    let c1 = sxy / sxx;
    (my - c1 * mx, c1)
}

/// One SIS run on `plant`: straight for `lead_time`, then the steering ramps at `rate` in
/// `direction` until |ay| reaches `end_g`; the steering angle for 0.3 g comes from a linear
/// regression of steering angle on lateral acceleration over `fit_window_g`.
pub fn sis_run<P: LateralPlant>(
    plant: &mut P,
    direction: Direction,
    cfg: &SisConfig,
) -> Result<SisRun, Fmvss126Error> {
    plant.reset(cfg.speed);
    let s = direction.sign();
    let (mut time, mut swa, mut ay) = (vec![], vec![], vec![]);
    let mut n = 0u64;
    let mut reached: f64 = 0.0;
    loop {
        let t = n as f64 * cfg.step;
        let d = s * (cfg.rate * (t - cfg.lead_time)).max(0.0);
        let a = plant.step(d, cfg.step);
        n += 1;
        time.push(n as f64 * cfg.step);
        swa.push(d);
        ay.push(a);
        reached = reached.max(s * a);
        if s * a >= cfg.end_g * G {
            break;
        }
        if d.abs() > cfg.max_angle {
            return Err(Fmvss126Error::SisNotReached {
                reached: reached / G,
                needed: cfg.end_g,
            });
        }
    }
    let fs = 1.0 / cfg.step;
    let (swa, ay) = if cfg.filter && time.len() > 2 {
        (
            phaseless_12_pole(&swa, STEERING_CUTOFF, fs),
            phaseless_12_pole(&ay, LATERAL_ACCEL_CUTOFF, fs),
        )
    } else {
        (swa, ay)
    };
    let (lo, hi) = (cfg.fit_window_g.0 * G, cfg.fit_window_g.1 * G);
    let (xs, ys): (Vec<f64>, Vec<f64>) = ay
        .iter()
        .zip(&swa)
        .filter(|(a, _)| (lo..=hi).contains(&(s * **a)))
        .map(|(a, d)| (s * a, s * d))
        .unzip();
    if xs.len() < 2 {
        return Err(Fmvss126Error::SisNotReached {
            reached: reached / G,
            needed: cfg.fit_window_g.1,
        });
    }
    let (c0, c1) = fit_line(&xs, &ys);
    Ok(SisRun {
        direction,
        angle_at_a_g: s * (c0 + c1 * SIS_A_G * G),
        slope: c1,
        samples: xs.len(),
    })
}

/// The slowly increasing steer (S7.6): `runs_per_direction` runs to the left, as many to
/// the right; A = mean |steering angle at 0.3 g|, rounded to 0.1 deg.
pub fn slowly_increasing_steer<P: LateralPlant>(
    plant: &mut P,
    cfg: &SisConfig,
) -> Result<SisResult, Fmvss126Error> {
    let mut runs = Vec::new();
    for direction in [Direction::Left, Direction::Right] {
        for _ in 0..cfg.runs_per_direction {
            runs.push(sis_run(plant, direction, cfg)?);
        }
    }
    let a_unrounded = runs.iter().map(|r| r.angle_at_a_g.abs()).sum::<f64>() / runs.len() as f64;
    let a = (a_unrounded / DEG * 10.0).round() / 10.0 * DEG;
    Ok(SisResult {
        runs,
        a_unrounded,
        a,
    })
}

/// The steering-wheel angle \[rad, > 0\] for which `plant` settles at lateral acceleration
/// `ay` [m/s^2] to the left, by bisection on a constant steering input held for `hold` \[s\]
/// from straight driving at `speed`, after bracketing by doubling from 1 deg (at most
/// `max_angle`, returned if even that falls short). A check on [`slowly_increasing_steer`], which measures
/// the same thing quasi-statically.
pub fn steady_state_angle_bisection<P: LateralPlant>(
    plant: &mut P,
    ay: f64,
    speed: f64,
    hold: f64,
    step: f64,
    max_angle: f64,
) -> f64 {
    let settle = |plant: &mut P, d: f64| {
        plant.reset(speed);
        let n = (hold / step).round() as u64;
        let mut a = 0.0;
        for _ in 0..n {
            a = plant.step(d, step);
        }
        a
    };
    // Bracket first, doubling from 1 deg: a large steering step can spin the vehicle, so
    // the response is monotonic only up to the friction limit.
    let (mut lo, mut hi) = (0.0, DEG);
    while settle(plant, hi) < ay {
        lo = hi;
        hi = (2.0 * hi).min(max_angle);
        if lo >= max_angle {
            return max_angle;
        }
    }
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if settle(plant, mid) < ay {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-6 * DEG {
            break;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests;
