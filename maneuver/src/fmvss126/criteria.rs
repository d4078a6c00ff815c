//! The evaluation of one sine-with-dwell run (S7.11, S5.2): the standard's filters, zeroing,
//! beginning and completion of steer, the two yaw-rate ratios and the lateral displacement.

use super::{
    Fmvss126Error, BOS_THRESHOLD, LATERAL_ACCEL_CUTOFF, RESPONSIVENESS_FROM_A, STEERING_CUTOFF,
    YAW_RATE_CUTOFF,
};
use crate::filter::phaseless_12_pole;
use crate::interpolate;
use serde::{Deserialize, Serialize};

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
/// Share of the second peak at which the return to zero is extrapolated to find COS \[1\];
/// ours, not the standard's (see [`evaluate_run`]).
pub const COS_LEVEL: f64 = 0.2;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmvss126::{SineWithDwell, DEG};
    use crate::Direction;

    const FS: f64 = 1000.0;

    fn deg(x: f64) -> f64 {
        x * DEG
    }

    /// A synthetic run: the standard profile of amplitude `a` from t = 1 s, a yaw rate that
    /// follows the steering with gain `g` and delay `d` plus a Gaussian bump of relative height
    /// `tail` centred at COS + 1.0 s, and a lateral acceleration ramp `c` (t - BOS) from BOS.
    struct Synthetic {
        t: Vec<f64>,
        swa: Vec<f64>,
        r: Vec<f64>,
        ay: Vec<f64>,
        profile: SineWithDwell,
        g: f64,
        a: f64,
    }

    fn synthetic(dir: Direction, tail: f64, c: f64) -> Synthetic {
        let a = deg(120.0);
        let profile = SineWithDwell::standard(a, dir, 1.0);
        let s = dir.sign();
        let (g, d) = (0.004, 0.1); // 0.48 rad/s yaw-rate peak
        let bos = profile.bos_time().unwrap();
        let tm = profile.cos_time() + 1.0;
        let n = (6.0 * FS) as usize;
        let t: Vec<f64> = (0..n).map(|i| i as f64 / FS).collect();
        let swa: Vec<f64> = t.iter().map(|&x| profile.angle(x)).collect();
        let r: Vec<f64> = t
            .iter()
            .map(|&x| {
                g * profile.angle(x - d) - s * g * a * tail * (-((x - tm) / 0.4).powi(2)).exp()
            })
            .collect();
        let ay: Vec<f64> = t.iter().map(|&x| s * c * (x - bos).max(0.0)).collect();
        Synthetic {
            t,
            swa,
            r,
            ay,
            profile,
            g,
            a,
        }
    }

    fn eval(sy: &Synthetic, filter: bool) -> RunEvaluation {
        evaluate_run(
            &RunRecord {
                time: &sy.t,
                steering_wheel_angle: &sy.swa,
                yaw_rate: &sy.r,
                lateral_acceleration: &sy.ay,
            },
            &EvalOptions {
                filter,
                ..EvalOptions::default()
            },
        )
        .unwrap()
    }

    #[test]
    fn criteria_known_answers_unfiltered() {
        for dir in [Direction::Left, Direction::Right] {
            let sy = synthetic(dir, 0.30, 10.0);
            let ev = eval(&sy, false);
            let s = dir.sign();
            assert_eq!(ev.initial_sign, s);
            assert!((ev.bos_time - sy.profile.bos_time().unwrap()).abs() < 1e-6);
            assert!(
                (ev.cos_time - sy.profile.cos_time()).abs() < 1e-3,
                "{}",
                ev.cos_time
            );
            assert!((ev.reversal_time - (1.0 + 0.5 / 0.7)).abs() < 1e-6);
            // Peak: the dwell plateau of the delayed copy, -s g A.
            assert!(
                (ev.yaw_rate_peak + s * sy.g * sy.a).abs() < 1e-6,
                "{}",
                ev.yaw_rate_peak
            );
            // At COS + 1.0 s only the bump is left: 0.30 of the peak; at COS + 1.75 s,
            // 0.30 e^-(0.75/0.4)^2.
            assert!((ev.ratio_1000 - 0.30).abs() < 1e-3, "{}", ev.ratio_1000);
            let r2 = 0.30 * (-(0.75f64 / 0.4).powi(2)).exp();
            assert!((ev.ratio_1750 - r2).abs() < 1e-3, "{}", ev.ratio_1750);
            assert!(ev.pass_ratio_1000 && ev.pass_ratio_1750);
            // Y = c T^3 / 6 at T = 1.07 s.
            let y = 10.0 * 1.07f64.powi(3) / 6.0;
            assert!(
                (ev.lateral_displacement - y).abs() < 1e-5,
                "{}",
                ev.lateral_displacement
            );
            assert!(ev.pass_displacement && ev.pass());
        }
    }

    #[test]
    fn criteria_known_answers_filtered() {
        let sy = synthetic(Direction::Left, 0.30, 10.0);
        let ev = eval(&sy, true);
        assert!((ev.bos_time - sy.profile.bos_time().unwrap()).abs() < 2e-3);
        assert!(
            (ev.cos_time - sy.profile.cos_time()).abs() < 5e-3,
            "{}",
            ev.cos_time
        );
        assert!((ev.yaw_rate_peak + sy.g * sy.a).abs() / (sy.g * sy.a) < 0.02);
        assert!((ev.ratio_1000 - 0.30).abs() < 0.01, "{}", ev.ratio_1000);
        let y = 10.0 * 1.07f64.powi(3) / 6.0;
        assert!(
            (ev.lateral_displacement - y).abs() < 0.02,
            "{}",
            ev.lateral_displacement
        );
    }

    #[test]
    fn criteria_fail_when_they_should() {
        // A yaw rate that stays at 40 % of the peak at COS + 1 s; too little displacement.
        let sy = synthetic(Direction::Right, 0.40, 5.0);
        let ev = eval(&sy, true);
        assert!(!ev.pass_ratio_1000 && ev.pass_ratio_1750);
        assert!(ev.lateral_displacement < DISPLACEMENT_MIN && !ev.pass_displacement);
        assert!(!ev.pass());
        // Below 5A the displacement criterion does not apply.
        let ev = evaluate_run(
            &RunRecord {
                time: &sy.t,
                steering_wheel_angle: &sy.swa,
                yaw_rate: &sy.r,
                lateral_acceleration: &sy.ay,
            },
            &EvalOptions {
                amplitude_in_a: Some(4.5),
                ..EvalOptions::default()
            },
        )
        .unwrap();
        assert!(!ev.responsiveness_applies && ev.pass_displacement);
        // A spinning vehicle: yaw rate stuck at the peak.
        let mut spin = synthetic(Direction::Left, 0.0, 10.0);
        let cos = spin.profile.cos_time();
        for (i, &t) in spin.t.iter().enumerate() {
            if t > cos {
                spin.r[i] = -spin.g * spin.a;
            }
        }
        let ev = eval(&spin, false);
        assert!((ev.ratio_1000 - 1.0).abs() < 1e-9 && !ev.pass_ratio_1750);
    }

    #[test]
    fn zeroing_removes_a_sensor_offset() {
        let mut sy = synthetic(Direction::Left, 0.30, 10.0);
        sy.swa.iter_mut().for_each(|x| *x += deg(2.0));
        sy.r.iter_mut().for_each(|x| *x += 0.01);
        let ev = evaluate_run(
            &RunRecord {
                time: &sy.t,
                steering_wheel_angle: &sy.swa,
                yaw_rate: &sy.r,
                lateral_acceleration: &sy.ay,
            },
            &EvalOptions {
                zeroing_end: Some(0.9),
                ..EvalOptions::default()
            },
        )
        .unwrap();
        assert!((ev.bos_time - sy.profile.bos_time().unwrap()).abs() < 2e-3);
        assert!((ev.ratio_1000 - 0.30).abs() < 0.01);
    }

    #[test]
    fn bad_records_are_refused_with_reasons() {
        let sy = synthetic(Direction::Left, 0.3, 10.0);
        let short = &sy.t[..3000]; // ends before COS + 1.75 s
        let e = evaluate_run(
            &RunRecord {
                time: short,
                steering_wheel_angle: &sy.swa[..3000],
                yaw_rate: &sy.r[..3000],
                lateral_acceleration: &sy.ay[..3000],
            },
            &EvalOptions::default(),
        )
        .unwrap_err();
        assert!(matches!(e, Fmvss126Error::TooShort { .. }), "{e}");
        let zeros = vec![0.0; sy.t.len()];
        let e = evaluate_run(
            &RunRecord {
                time: &sy.t,
                steering_wheel_angle: &zeros,
                yaw_rate: &sy.r,
                lateral_acceleration: &sy.ay,
            },
            &EvalOptions::default(),
        )
        .unwrap_err();
        assert_eq!(e, Fmvss126Error::NoBeginOfSteer);
        let mut t = sy.t.clone();
        t[100] += 3e-4;
        let e = evaluate_run(
            &RunRecord {
                time: &t,
                steering_wheel_angle: &sy.swa,
                yaw_rate: &sy.r,
                lateral_acceleration: &sy.ay,
            },
            &EvalOptions::default(),
        )
        .unwrap_err();
        assert!(matches!(e, Fmvss126Error::NonUniform(_)), "{e}");
    }
}
