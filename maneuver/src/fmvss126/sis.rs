//! The slowly increasing steer (S7.6): steering ramps at 13.5 deg/s at 80 km/h until about
//! 0.5 g; A is the steering-wheel angle for 0.3 g from a linear regression, averaged over
//! three runs each way and rounded to 0.1 deg. Also a bisection on the steady-state response,
//! the check the SIS is tested against.

use super::{Fmvss126Error, DEG, G, LATERAL_ACCEL_CUTOFF, STEERING_CUTOFF, TEST_SPEED};
use crate::filter::phaseless_12_pole;
use crate::Direction;
use serde::{Deserialize, Serialize};

/// SIS steering rate [rad/s] (S7.6: 13.5 deg/s).
pub const SIS_RATE: f64 = 13.5 * DEG;
/// SIS ends at about this lateral acceleration \[g\] (S7.6: about 0.5 g).
pub const SIS_END_G: f64 = 0.5;
/// A is the steering-wheel angle for this lateral acceleration \[g\] (S7.6: 0.3 g).
pub const SIS_A_G: f64 = 0.3;

/// A plant for the slowly increasing steer: steering-wheel angle in, lateral acceleration
/// out, at a constant (or held) speed. Implemented for the vehicle models of `dynamics` in
/// [`crate::plants`].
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
/// regression of steering angle on lateral acceleration over `fit_window_g`
/// ([`sis_angle_at_a_g`]).
pub fn sis_run<P: LateralPlant>(
    plant: &mut P,
    direction: Direction,
    cfg: &SisConfig,
) -> Result<SisRun, Fmvss126Error> {
    plant.reset(cfg.speed);
    let s = direction.sign();
    let (mut swa, mut ay) = (vec![], vec![]);
    let mut n = 0u64;
    let mut reached: f64 = 0.0;
    loop {
        let t = n as f64 * cfg.step;
        let d = s * (cfg.rate * (t - cfg.lead_time)).max(0.0);
        let a = plant.step(d, cfg.step);
        n += 1;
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
    sis_angle_at_a_g(&swa, &ay, direction, cfg)
}

/// The regression of one SIS run on its record (steering-wheel angle \[rad\] and lateral
/// acceleration [m/s^2], sampled every `cfg.step`), wherever the record comes from (a
/// [`LateralPlant`], or a run of plant FMUs in the master): the record is cut where
/// |ay| first reaches `end_g` (the end of the ramp), filtered as S7.11 says if `cfg.filter`,
/// and the steering angle is regressed on |ay| over `fit_window_g`; returns the angle at
/// 0.3 g. `cfg.speed`, `rate`, `lead_time` and `max_angle` are not used here.
pub fn sis_angle_at_a_g(
    steering_wheel_angle: &[f64],
    lateral_acceleration: &[f64],
    direction: Direction,
    cfg: &SisConfig,
) -> Result<SisRun, Fmvss126Error> {
    if steering_wheel_angle.len() != lateral_acceleration.len() {
        return Err(Fmvss126Error::BadData(format!(
            "steering has {} samples, lateral acceleration {}",
            steering_wheel_angle.len(),
            lateral_acceleration.len()
        )));
    }
    let s = direction.sign();
    let end = lateral_acceleration
        .iter()
        .position(|a| s * a >= cfg.end_g * G)
        .map_or(lateral_acceleration.len(), |k| k + 1);
    let (swa, ay) = (&steering_wheel_angle[..end], &lateral_acceleration[..end]);
    let reached = ay.iter().fold(0.0f64, |m, a| m.max(s * a));
    let fs = 1.0 / cfg.step;
    let (swa, ay) = if cfg.filter && swa.len() > 2 {
        (
            phaseless_12_pole(swa, STEERING_CUTOFF, fs),
            phaseless_12_pole(ay, LATERAL_ACCEL_CUTOFF, fs),
        )
    } else {
        (swa.to_vec(), ay.to_vec())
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

/// A from the SIS runs (S7.6): the mean of their |angle at 0.3 g|, rounded to 0.1 deg.
pub fn amplitude_unit(runs: Vec<SisRun>) -> SisResult {
    let a_unrounded =
        runs.iter().map(|r| r.angle_at_a_g.abs()).sum::<f64>() / runs.len().max(1) as f64;
    let a = (a_unrounded / DEG * 10.0).round() / 10.0 * DEG;
    SisResult {
        runs,
        a_unrounded,
        a,
    }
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
    Ok(amplitude_unit(runs))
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
mod tests {
    use super::*;
    use dynamics::bicycle::{SingleTrack, SingleTrackParams};
    use std::f64::consts::PI;

    #[test]
    fn sis_finds_a_within_1_percent_of_bisection_on_the_single_track_model() {
        // At a tenth of the standard's rate the SIS is quasi-static: A agrees with a bisection
        // on the steady-state response of the same plant to within 1 %.
        let mut plant = SingleTrack::new(SingleTrackParams::default(), TEST_SPEED);
        let slow = SisConfig {
            rate: SIS_RATE / 10.0,
            runs_per_direction: 1,
            ..SisConfig::default()
        };
        let sis = slowly_increasing_steer(&mut plant, &slow).unwrap();
        assert_eq!(sis.runs.len(), 2);
        assert!(sis.runs[0].angle_at_a_g > 0.0 && sis.runs[1].angle_at_a_g < 0.0);
        let bis = steady_state_angle_bisection(&mut plant, SIS_A_G * G, TEST_SPEED, 4.0, 1e-3, PI);
        let rel = (sis.a_unrounded - bis).abs() / bis;
        assert!(
            rel < 0.01,
            "SIS {} deg vs bisection {} deg",
            sis.a_unrounded / DEG,
            bis / DEG
        );
        // Rounded to 0.1 deg.
        let tenths = sis.a / DEG * 10.0;
        assert!((tenths - tenths.round()).abs() < 1e-9);
        assert!((sis.a - sis.a_unrounded).abs() <= 0.05 * DEG + 1e-12);
    }

    #[test]
    fn sis_at_the_standard_rate_reads_the_plant_lag() {
        // At 13.5 deg/s the lateral acceleration lags the steering by the plant's response time
        // (about 0.1 s for this single-track model at 80 km/h), so the procedure reads A larger
        // than the steady state by about rate x lag: a property of the standard's procedure.
        let mut plant = SingleTrack::new(SingleTrackParams::default(), TEST_SPEED);
        let cfg = SisConfig {
            runs_per_direction: 1,
            ..SisConfig::default()
        };
        let sis = slowly_increasing_steer(&mut plant, &cfg).unwrap();
        let bis = steady_state_angle_bisection(&mut plant, SIS_A_G * G, TEST_SPEED, 4.0, 1e-3, PI);
        let lag = (sis.a_unrounded - bis) / SIS_RATE;
        assert!(lag > 0.05 && lag < 0.2, "lag {lag} s");
    }

    /// The regression on a record (as the master records a run of plant FMUs) gives what the
    /// procedure gives on the plant, also when the record goes on past the end of the ramp
    /// (here: a spin, the lateral acceleration collapsing), and for a ramp to the right.
    #[test]
    fn sis_on_a_record_equals_the_procedure_and_ignores_what_follows_the_ramp() {
        let cfg = SisConfig::default();
        for direction in [Direction::Left, Direction::Right] {
            let mut plant = SingleTrack::new(SingleTrackParams::default(), TEST_SPEED);
            let run = sis_run(&mut plant, direction, &cfg).unwrap();
            plant.reset(cfg.speed);
            let sgn = direction.sign();
            let (mut swa, mut ay) = (vec![], vec![]);
            let mut n = 0u64;
            loop {
                let d = sgn * (cfg.rate * (n as f64 * cfg.step - cfg.lead_time)).max(0.0);
                let a = plant.step(d, cfg.step);
                n += 1;
                swa.push(d);
                ay.push(a);
                if sgn * a >= cfg.end_g * G {
                    break;
                }
            }
            let cut = sis_angle_at_a_g(&swa, &ay, direction, &cfg).unwrap();
            assert_eq!(cut, run);
            let k = swa.len();
            let last = swa[k - 1];
            swa.extend((0..2000).map(|i| last + sgn * i as f64 * 1e-3));
            ay.extend((0..2000).map(|i| sgn * (cfg.end_g * G) * (1.0 - i as f64 / 2000.0)));
            assert_eq!(sis_angle_at_a_g(&swa, &ay, direction, &cfg).unwrap(), run);
        }
        let a = amplitude_unit(vec![
            SisRun {
                direction: Direction::Left,
                angle_at_a_g: 20.04 * DEG,
                slope: 0.0,
                samples: 9,
            },
            SisRun {
                direction: Direction::Right,
                angle_at_a_g: -20.2 * DEG,
                slope: 0.0,
                samples: 9,
            },
        ]);
        assert!((a.a / DEG - 20.1).abs() < 1e-9, "{}", a.a / DEG);
    }

    #[test]
    fn sis_reports_an_unreachable_acceleration() {
        let p = SingleTrackParams {
            mu: 0.3,
            ..SingleTrackParams::default()
        };
        let mut plant = SingleTrack::new(p, TEST_SPEED);
        let e = sis_run(&mut plant, Direction::Left, &SisConfig::default()).unwrap_err();
        assert!(matches!(e, Fmvss126Error::SisNotReached { .. }), "{e}");
    }
}
