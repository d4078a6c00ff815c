//! Known answers for the FMVSS 126 code on synthetic signals, the amplitude series, the
//! profile's timing, and the SIS against a bisection on the same plant.

use super::*;
use dynamics::bicycle::{SingleTrack, SingleTrackParams};

const FS: f64 = 1000.0;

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

#[test]
fn amplitude_series_small_a_runs_to_270() {
    // A = 20 deg: 6.5A = 130 < 270, so 30, 40, ..., 260, then 270.
    let s: Vec<f64> = amplitude_series(deg(20.0))
        .iter()
        .map(|x| x / DEG)
        .collect();
    let mut expect: Vec<f64> = (3..=26).map(|k| 10.0 * k as f64).collect();
    expect.push(270.0);
    assert_eq!(s.len(), expect.len());
    for (x, y) in s.iter().zip(&expect) {
        assert!((x - y).abs() < 1e-9, "{s:?}");
    }
}

#[test]
fn amplitude_series_large_a_ends_at_6_5a_or_300() {
    // A = 44 deg: 6.5A = 286 deg > 270: 66, 88, ..., 286.
    let s: Vec<f64> = amplitude_series(deg(44.0))
        .iter()
        .map(|x| x / DEG)
        .collect();
    assert_eq!(s.len(), 11);
    assert!((s[0] - 66.0).abs() < 1e-9 && (s[10] - 286.0).abs() < 1e-9);
    // A = 50 deg: 6.5A = 325 > 300: 75, 100, ..., 275, 300.
    let s: Vec<f64> = amplitude_series(deg(50.0))
        .iter()
        .map(|x| x / DEG)
        .collect();
    assert_eq!(s.last().copied(), Some(300.0));
    assert!((s[s.len() - 2] - 275.0).abs() < 1e-9);
    assert!(s.iter().all(|&x| x <= 300.0 + 1e-9));
    // A = 40 deg exactly: 6.5A = 260 < 270: ..., 260, 270 (no repeat of 260).
    let s: Vec<f64> = amplitude_series(deg(40.0))
        .iter()
        .map(|x| x / DEG)
        .collect();
    assert_eq!(s.len(), 12);
    assert!((s[10] - 260.0).abs() < 1e-9 && (s[11] - 270.0).abs() < 1e-9);
}

#[test]
fn test_runs_both_directions_and_responsiveness() {
    let a = deg(44.0);
    let runs = test_runs(a);
    assert_eq!(runs.len(), 22);
    assert!(runs[..11].iter().all(|r| r.direction == Direction::Left));
    assert!(runs[11..].iter().all(|r| r.direction == Direction::Right));
    assert!(!runs[6].responsiveness_applies()); // 4.5A
    assert!(runs[7].responsiveness_applies()); // 5A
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
        .map(|&x| g * profile.angle(x - d) - s * g * a * tail * (-((x - tm) / 0.4).powi(2)).exp())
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
