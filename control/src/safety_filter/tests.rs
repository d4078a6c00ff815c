//! Behaviour of the whole filter on Vehicle7 with the nominal reference-vehicle parameters.

use super::*;
use dynamics::reference::{model::nominal_vehicle7, RefParams};
use dynamics::{outputs, Input, Measurement};
use rand::{RngExt, SeedableRng};

fn set() -> ParameterSet {
    nominal_vehicle7(&RefParams::default())
}

/// The filter for a plant without brake hydraulics (Vehicle7 itself): none in the
/// prediction, the 30 ms horizon.
fn filter(mode: Mode) -> SafetyFilter {
    SafetyFilter::new(
        Config {
            mode,
            horizon: 6,
            brake_lag: Some(0.0),
            brake_dead_time: Some(0.0),
            ..Config::default()
        },
        &set(),
    )
    .unwrap()
}

fn measure(p: &Params<f64>, x: &State<f64>, u: &Input<f64>) -> Measurement<f64> {
    let o = outputs(p, x, u);
    Measurement::from(&o)
}

/// A left turn at `vx` with steering `swa`, settled for 1 s at 1 ms without brakes.
fn cornering(p: &Params<f64>, vx: f64, swa: f64) -> State<f64> {
    let mut x = State::straight(p, vx);
    let u = predict::input(swa, [0.0; 4]);
    for _ in 0..1000 {
        x = dynamics::step(p, &x, &u, 1e-3);
    }
    x
}

fn input_at(p: &Params<f64>, x: &State<f64>, swa: f64, target: f64, ai: [f64; 4]) -> FilterInput {
    FilterInput {
        measurement: measure(p, x, &predict::input(swa, ai)),
        steering_wheel_angle: swa,
        yaw_rate_target: target,
        ai_pressure: ai,
    }
}

/// The adjoint gradient equals central finite differences of J(P) through the roll-out,
/// without brake hydraulics in the prediction and with a lag and a dead time.
#[test]
fn gradient_matches_finite_differences() {
    gradient_matches_finite_differences_with(Actuator::none());
    let pending = vec![[30.0, 0.0, 10.0, 60.0], [25.0, 5.0, 0.0, 70.0]];
    gradient_matches_finite_differences_with(Actuator::new(
        0.03,
        2,
        0.005,
        [12.0, 40.0, 4.0, 50.0],
        pending,
    ));
}

fn gradient_matches_finite_differences_with(actuator: Actuator) {
    let f = filter(Mode::Gradient);
    let m = f.model();
    let p = m.params;
    let x = cornering(&p, 22.0, 1.5);
    let prep = Prepared { p4: p.cast() };
    let mut w = Weights {
        ax_limit: 0.5, // make the comfort hinge active too
        slip_limit_front: 0.02,
        slip_limit_rear: 0.02,
        ..Weights::default()
    };
    w.yaw_tolerance = 0.0;
    let n = 6;
    let h = Horizon {
        swa: (0..n).map(|k| 1.5 + 0.05 * k as f64).collect(),
        target: (0..n)
            .map(|k| x.yaw_rate + 0.08 + 0.01 * k as f64)
            .collect(),
        ai: [10.0, 60.0, 20.0, 80.0],
        previous: [5.0, 50.0, 0.0, 70.0],
        interval: 0.005,
        actuator,
    };
    let pr: Vec<[f64; 4]> = (0..n)
        .map(|k| [20.0 + 3.0 * k as f64, 40.0, 30.0 - 2.0 * k as f64, 60.0])
        .collect();
    let cost = |pp: &[[f64; 4]]| {
        let xs = m.rollout(&x, &h.swa, &h.actuator.wheel_pressures(pp));
        loss::evaluate(&w, &h, &m.layout, &prep.p4, &xs, pp, false)
    };
    let (v, g) = gradient::value_and_gradient(&m, &prep, &w, &h, &x, &pr);
    let v0 = cost(&pr);
    assert_eq!(v.cost, v0.cost);
    assert!(v0.max_slip > 0.02, "slip hinge active: {}", v0.max_slip);
    let mut largest = 0.0f64;
    for k in 0..n {
        for wh in 0..4 {
            let e = 1e-3;
            let (mut pp, mut pm) = (pr.clone(), pr.clone());
            pp[k][wh] += e;
            pm[k][wh] -= e;
            let fd = (cost(&pp).cost - cost(&pm).cost) / (2.0 * e);
            largest = largest.max(fd.abs());
            assert!(
                (fd - g[k][wh]).abs() <= 1e-5 * fd.abs().max(1e-3),
                "dJ/dP[{k}][{wh}]: finite differences {fd}, adjoint {}",
                g[k][wh]
            );
        }
    }
    assert!(
        largest > 1e-3,
        "the gradient is not trivially zero: {largest}"
    );
}

/// A safe proposal passes nearly unchanged: straight running with no braking, and steady
/// cornering on target with a light brake pulse; the intervention stays below 1 bar.
#[test]
fn safe_proposal_passes_nearly_unchanged() {
    for mode in [Mode::Gradient, Mode::Qp] {
        let mut f = filter(mode);
        let p = f.params();
        let x = State::straight(&p, 22.0);
        for i in 0..20 {
            let out = f.step(0.005 * i as f64, &input_at(&p, &x, 0.0, 0.0, [0.0; 4]));
            assert_eq!(out.status, Status::Ok);
            assert!(out.intervention < 1.0, "{mode:?} straight: {out:?}");
        }
        let mut f = filter(mode);
        let x = cornering(&p, 22.0, 1.0);
        let ai = [0.0, 8.0, 0.0, 8.0];
        for i in 0..20 {
            let out = f.step(0.005 * i as f64, &input_at(&p, &x, 1.0, x.yaw_rate, ai));
            assert_eq!(out.status, Status::Ok);
            assert!(out.intervention < 1.0, "{mode:?} cornering: {out:?}");
        }
    }
}

/// The paper's case: understeer in a left turn (yaw rate below target) and an AI that
/// brakes the right wheels, a yaw moment in the wrong direction. The filter corrects it: the
/// predicted yaw-rate error of its solution is smaller than that of the proposal, and in a
/// closed-loop simulation on Vehicle7 the yaw-rate error after 0.3 s is smaller with it.
#[test]
fn wrong_direction_under_understeer_is_corrected() {
    for mode in [Mode::Gradient, Mode::Qp] {
        let mut f = filter(mode);
        let p = f.params();
        let swa = 1.5;
        let x0 = cornering(&p, 22.0, swa);
        let target = x0.yaw_rate + 0.08;
        let ai = [0.0, 80.0, 0.0, 80.0];
        // predicted error: the proposal held vs the filter's solution
        let out = f.step(0.0, &input_at(&p, &x0, swa, target, ai));
        assert_eq!(out.status, Status::Ok);
        assert!(out.intervention > 10.0, "{mode:?}: {out:?}");
        let m = f.model();
        let n = f.horizon();
        let err = |pp: &[[f64; 4]]| {
            let xs = m.rollout(&x0, &vec![swa; n], pp);
            (xs[n][m.layout.r] - target).abs()
        };
        let e_ai = err(&vec![ai; n]);
        let e_sf = err(f.solution());
        assert!(
            e_sf < e_ai,
            "{mode:?}: predicted error {e_sf} vs {e_ai} with the AI"
        );
        // closed loop, 0.3 s: plant at 1 ms, filter every 5 ms
        let run = |filtered: bool| {
            let mut f = filter(mode);
            let mut x = x0;
            let mut cmd = ai;
            for i in 0..300 {
                if i % 5 == 0 && filtered {
                    cmd = f
                        .step(i as f64 * 1e-3, &input_at(&p, &x, swa, target, ai))
                        .pressure;
                }
                x = dynamics::step(&p, &x, &predict::input(swa, cmd), 1e-3);
            }
            (x.yaw_rate - target).abs()
        };
        let (open, closed) = (run(false), run(true));
        assert!(
            closed < 0.7 * open,
            "{mode:?}: simulated error {closed} vs {open} with the AI"
        );
    }
}

/// Whatever comes in (pressures far outside the range, NaN), the output lies in
/// [0, max_pressure]; a NaN measurement falls back, a slow car passes through.
#[test]
fn bounds_always_hold() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for mode in [Mode::Gradient, Mode::Qp] {
        let mut f = filter(mode);
        f.config.max_pressure = 120.0;
        let p = f.params();
        let x = cornering(&p, 20.0, 1.0);
        for i in 0..60 {
            let ai: [f64; 4] = std::array::from_fn(|_| rng.random_range(-100.0..400.0));
            let target = rng.random_range(-0.8..0.8);
            let swa = rng.random_range(-2.0..2.0);
            let out = f.step(0.005 * i as f64, &input_at(&p, &x, swa, target, ai));
            for v in out.pressure {
                assert!((0.0..=120.0).contains(&v), "{mode:?}: {out:?}");
            }
        }
        let mut bad = input_at(&p, &x, 1.0, 0.3, [f64::NAN, 10.0, 500.0, -3.0]);
        let out = f.step(1.0, &bad);
        assert!(
            out.pressure.iter().all(|v| (0.0..=120.0).contains(v)),
            "{out:?}"
        );
        bad.measurement.vy = f64::NAN;
        let out = f.step(1.005, &bad);
        assert_eq!(out.status, Status::Fallback);
        assert_eq!(out.pressure, [0.0, 10.0, 120.0, 0.0]);
        let slow = input_at(&p, &State::straight(&p, 5.0), 0.0, 0.0, [30.0; 4]);
        let out = f.step(1.01, &slow);
        assert_eq!((out.status, out.pressure), (Status::Passive, [30.0; 4]));
    }
}

/// In the QP mode the linearised slip limits hold on the prediction: a proposal of heavy
/// braking on every wheel would lock the wheels; the QP's linearised slip ratios stay above
/// the per-axle limits on the braking side (slacks zero) while the pressures stay within the hard bounds and the
/// rate limits (here wide enough to release the 150 bar applied before within an interval).
#[test]
fn qp_linearised_slip_limits_hold() {
    let mut f = filter(Mode::Qp);
    f.config.qp.rate_limit = 40_000.0;
    let m = f.model();
    let p = m.params;
    let c = f.config;
    let x = cornering(&p, 22.0, 0.5);
    let prep = Prepared { p4: p.cast() };
    let n = f.horizon();
    let ai = [150.0; 4];
    let h = Horizon {
        swa: vec![0.5; n],
        target: vec![x.yaw_rate; n],
        ai,
        previous: [150.0; 4],
        interval: c.interval,
        actuator: Actuator::none(),
    };
    let w = c.weights;
    // the proposal itself violates the limits
    let xs = m.rollout(&x, &h.swa, &vec![ai; n]);
    let v = loss::evaluate(&w, &h, &m.layout, &prep.p4, &xs, &vec![ai; n], false);
    assert!(
        v.max_slip > 0.2,
        "the proposal locks wheels: {}",
        v.max_slip
    );
    let sol = qp::solve(&m, &prep, &w, &h, &x, &vec![ai; n], c.max_pressure, &c.qp).unwrap();
    for k in 0..n {
        for wh in 0..4 {
            let lim = w.slip_limit(wh);
            // the braking side (brakes only make slip ratios negative)
            assert!(
                sol.kappa[k][wh] >= -lim - 1e-4,
                "k {k} w {wh}: {:?}",
                sol.kappa[k]
            );
            assert!(sol.slack[k][wh] < 1e-4, "{:?}", sol.slack[k]);
            assert!((0.0..=c.max_pressure).contains(&sol.p[k][wh]));
        }
        let prev = if k == 0 { h.previous } else { sol.p[k - 1] };
        for (now, before) in sol.p[k].iter().zip(prev) {
            let rate = (now - before).abs() / c.interval;
            assert!(rate <= c.qp.rate_limit * (1.0 + 1e-6) + 1e-6, "rate {rate}");
        }
    }
}

/// The screening leaves the QP's solution as it is: with and without it (every row in the
/// QP, and the warm start's offset by its own sensitivity direction instead of from the
/// blocks'), at a tight tolerance, the pressures agree, for proposals that are safe (most rows
/// left out), in the wrong direction under understeer, and heavy enough to lock the wheels
/// (slip rows active), with and without hydraulics in the prediction.
#[test]
fn qp_screening_keeps_the_solution() {
    let f = filter(Mode::Qp);
    let m = f.model();
    let p = m.params;
    let prep = Prepared { p4: p.cast() };
    let mut qs = f.config.qp;
    qs.tolerance = 1e-9;
    let w = f.config.weights;
    let mut screened_out = 0;
    for (swa, ai, previous, rate) in [
        (1.0, [0.0, 8.0, 0.0, 8.0], [0.0, 6.0, 0.0, 6.0], 2000.0),
        (1.5, [0.0, 80.0, 0.0, 80.0], [0.0, 60.0, 0.0, 70.0], 2000.0),
        (0.5, [150.0; 4], [150.0; 4], 40_000.0),
        (1.2, [40.0, 0.0, 30.0, 0.0], [35.0, 0.0, 20.0, 5.0], 2000.0),
    ] {
        qs.rate_limit = rate;
        let x = cornering(&p, 22.0, swa);
        for actuator in [
            Actuator::none(),
            Actuator::new(0.03, 3, 0.005, previous, vec![previous; 3]),
        ] {
            let n = if actuator.is_identity() { 6 } else { 10 };
            let h = Horizon {
                swa: vec![swa; n],
                target: vec![x.yaw_rate + 0.05; n],
                ai,
                previous,
                interval: 0.005,
                actuator,
            };
            let pbar = vec![ai; n];
            let a = qp::solve(&m, &prep, &w, &h, &x, &pbar, 200.0, &qs).unwrap();
            let b = qp::solve_unscreened(&m, &prep, &w, &h, &x, &pbar, 200.0, &qs).unwrap();
            assert!(a.size.0 <= b.size.0 && a.size.1 <= b.size.1);
            screened_out += b.size.1 - a.size.1;
            for (pa, pb) in a.p.iter().zip(&b.p) {
                for (u, v) in pa.iter().zip(pb) {
                    assert!(
                        (u - v).abs() < 1e-3,
                        "swa {swa} ai {ai:?}: {:?} vs {:?} (sizes {:?} {:?})",
                        a.p[0],
                        b.p[0],
                        a.size,
                        b.size
                    );
                }
            }
        }
    }
    assert!(screened_out > 50, "rows left out: {screened_out}");
}

#[test]
fn bad_settings_are_refused() {
    let s = set();
    let e = SafetyFilter::new(
        Config {
            horizon: MAX_HORIZON + 1,
            ..Config::default()
        },
        &s,
    )
    .unwrap_err();
    assert!(e.contains("horizon"), "{e}");
    let mut c = Config::default();
    c.weights.slip_limit_rear = f64::NAN;
    let e = SafetyFilter::new(c, &s).unwrap_err();
    assert!(e.contains("slip_limit_rear"), "{e}");
}

/// A solver kept between invocations (data updated in place) gives the same answers as a
/// fresh one for every invocation of a closed loop.
#[test]
fn qp_cache_gives_the_fresh_solvers_answers() {
    let mut cached = filter(Mode::Qp);
    let p = cached.params();
    let swa = 1.5;
    let mut x = cornering(&p, 22.0, swa);
    let target = x.yaw_rate + 0.08;
    let ai = [0.0, 80.0, 0.0, 80.0];
    for i in 0..40 {
        let inp = input_at(&p, &x, swa, target, ai);
        let mut fresh = cached.clone(); // a clone starts with an empty cache
        let a = cached.step(0.005 * i as f64, &inp);
        let b = fresh.step(0.005 * i as f64, &inp);
        assert_eq!(a.status, Status::Ok);
        for (u, v) in a.pressure.iter().zip(&b.pressure) {
            assert!((u - v).abs() < 0.05, "invocation {i}: {a:?} vs {b:?}");
        }
        for _ in 0..5 {
            x = dynamics::step(&p, &x, &predict::input(swa, a.pressure), 1e-3);
        }
    }
}

/// When the QP solver does not finish (here: an iteration limit of 1), the output is the AI
/// proposal clipped to the bounds and the status says fallback; the next invocation starts
/// afresh.
#[test]
fn qp_failure_falls_back_to_the_clipped_proposal() {
    let mut f = filter(Mode::Qp);
    f.config.qp.max_iterations = 1;
    f.config.max_pressure = 100.0;
    let p = f.params();
    let x = cornering(&p, 22.0, 1.5);
    let ai = [0.0, 180.0, -5.0, 80.0];
    let out = f.step(0.0, &input_at(&p, &x, 1.5, x.yaw_rate + 0.08, ai));
    assert_eq!(out.status, Status::Fallback);
    assert_eq!(out.pressure, [0.0, 100.0, 0.0, 80.0]);
    assert_eq!(out.intervention, 0.0);
    assert!(f.solution().is_empty());
    f.config.qp.max_iterations = 30;
    let out = f.step(0.005, &input_at(&p, &x, 1.5, x.yaw_rate + 0.08, ai));
    assert_eq!(out.status, Status::Ok);
}

/// A plant with brake hydraulics (40 ms dead time, 30 ms lag, as the reference plant's):
/// Vehicle7 driven through the brake line of `dynamics::brake` at 1 ms.
struct LaggedPlant {
    x: State<f64>,
    line: BrakeLine<f64>,
}

impl LaggedPlant {
    fn new(x: State<f64>) -> Self {
        LaggedPlant {
            x,
            line: BrakeLine::new(dynamics::BrakeCoefficients::new(0.03, 0.04, 1e-3)),
        }
    }

    fn step(&mut self, p: &Params<f64>, swa: f64, cmd: [f64; 4]) {
        let q = self.line.step(cmd);
        self.x = dynamics::step(p, &self.x, &predict::input(swa, q), 1e-3);
    }
}

/// With the plant's hydraulics in its prediction (and a horizon longer than the dead time)
/// the filter still corrects the wrong-direction AI under understeer on a plant with those
/// hydraulics, in both modes: the yaw-rate error after 0.4 s is clearly smaller than with the
/// AI alone; and its own estimate of the wheel pressures is the plant's.
#[test]
fn hydraulics_in_the_prediction_correct_a_lagged_plant() {
    for mode in [Mode::Gradient, Mode::Qp] {
        let cfg = Config {
            mode,
            horizon: 16,
            brake_lag: Some(0.03),
            brake_dead_time: Some(0.04),
            ..Config::default()
        };
        let s = set();
        let p = *s.params();
        let swa = 1.5;
        let x0 = cornering(&p, 22.0, swa);
        let target = x0.yaw_rate + 0.08;
        let ai = [0.0, 80.0, 0.0, 80.0];
        let run = |filtered: bool| {
            let mut f = SafetyFilter::new(cfg, &s).unwrap();
            let mut plant = LaggedPlant::new(x0);
            let mut cmd = ai;
            let mut worst = 0.0f64;
            for i in 0..400 {
                if i % 5 == 0 && filtered {
                    let o = f.step(i as f64 * 1e-3, &input_at(&p, &plant.x, swa, target, ai));
                    assert_eq!(o.status, Status::Ok);
                    cmd = o.pressure;
                    for w in 0..4 {
                        let est = f.wheel_pressure()[w];
                        worst = worst.max((est - plant.line.pressure()[w]).abs());
                    }
                }
                plant.step(&p, swa, cmd);
            }
            ((plant.x.yaw_rate - target).abs(), worst)
        };
        let ((open, _), (closed, worst)) = (run(false), run(true));
        assert!(
            closed < 0.7 * open,
            "{mode:?}: simulated error {closed} vs {open} with the AI"
        );
        // commands held over 5 ms, a dead time of whole intervals: the estimate is exact
        assert!(
            worst < 1e-9,
            "{mode:?}: pressure estimate off by {worst} bar"
        );
    }
}

/// A dead time as long as the horizon is refused with a message naming both.
#[test]
fn dead_time_longer_than_the_horizon_is_refused() {
    let c = Config {
        horizon: 6,
        brake_dead_time: Some(0.04),
        ..Config::default()
    };
    let e = SafetyFilter::new(c, &set()).unwrap_err();
    assert!(
        e.contains("brake_dead_time") && e.contains("horizon"),
        "{e}"
    );
}

/// Under a long dead time (the calibrated set's 14 ms lag, 54 ms dead time: 11 of the 16
/// intervals dead) the Barzilai-Borwein step reaches a lower loss in the same two
/// iterations than the fixed step, and corrects the wrong-direction moment further; the
/// bounds hold.
#[test]
fn barzilai_borwein_moves_further_under_a_dead_time() {
    let s = set();
    let p = *s.params();
    let swa = 1.5;
    let x0 = cornering(&p, 22.0, swa);
    let target = x0.yaw_rate + 0.08;
    let ai = [0.0, 80.0, 0.0, 80.0];
    let solve = |rule: StepRule| {
        let cfg = Config {
            step_rule: rule,
            brake_lag: Some(0.0142),
            brake_dead_time: Some(0.0543),
            ..Config::default()
        };
        let mut f = SafetyFilter::new(cfg, &s).unwrap();
        let o = f.step(0.0, &input_at(&p, &x0, swa, target, ai));
        assert_eq!(o.status, Status::Ok);
        assert!(f
            .solution()
            .iter()
            .flatten()
            .all(|v| (0.0..=200.0).contains(v)));
        o
    };
    let (fixed, bb) = (solve(StepRule::Fixed), solve(StepRule::BarzilaiBorwein));
    assert!(
        bb.cost < fixed.cost,
        "J {} (BB) vs {} (fixed)",
        bb.cost,
        fixed.cost
    );
    assert!(
        bb.intervention > fixed.intervention,
        "intervention {} (BB) vs {} (fixed)",
        bb.intervention,
        fixed.intervention
    );
}

/// The brake line is the plant set's, the model the prediction set's; the automatic horizon
/// is the dead time's whole intervals plus 6: 6 without a line, 14 for the nominal set's
/// 40 ms, 16 for 54.3 ms (the calibrated set's); an explicit horizon is kept; a new interval
/// moves the automatic horizon, and one whose horizon would exceed the limit is refused
/// with the filter left as it was.
#[test]
fn brake_line_from_the_plant_set_and_the_horizon_follows_it() {
    let model = set();
    assert_eq!(model.params().brake_dead_time(), 0.04);
    let mut no_line = set();
    no_line.set_by_name("brake_lag", 0.0).unwrap();
    no_line.set_by_name("brake_dead_time", 0.0).unwrap();
    no_line.set_by_name("yaw_inertia", 2345.6).unwrap();
    let auto = Config::default();
    assert_eq!(auto.horizon, AUTO_HORIZON);

    let f = SafetyFilter::with_brake_line(auto, &model, &no_line).unwrap();
    assert_eq!((f.hydraulics(), f.horizon()), ((0.0, 0.0), 6));
    // every other parameter is the prediction set's
    let mut q = *model.params();
    q[dynamics::P::brake_lag] = 0.0;
    q[dynamics::P::brake_dead_time] = 0.0;
    assert_eq!(f.params(), q);

    let f = SafetyFilter::with_brake_line(auto, &no_line, &model).unwrap();
    assert_eq!((f.hydraulics(), f.horizon()), ((0.03, 0.04), 14));
    assert_eq!(f.params().yaw_inertia(), 2345.6);
    assert_eq!(SafetyFilter::new(auto, &model).unwrap().horizon(), 14);

    let calibrated = Config {
        brake_lag: Some(0.0142),
        brake_dead_time: Some(0.0543),
        ..auto
    };
    let mut f = SafetyFilter::with_brake_line(calibrated, &model, &no_line).unwrap();
    assert_eq!((f.hydraulics(), f.horizon()), ((0.0142, 0.0543), 16));
    f.set_interval(0.01).unwrap();
    assert_eq!(f.horizon(), 5 + HORIZON_PAST_DEAD_TIME);
    let e = f.set_interval(0.001).unwrap_err();
    assert!(
        e.contains("automatic") && e.contains("54 whole intervals"),
        "{e}"
    );
    assert_eq!((f.config.interval, f.horizon()), (0.01, 11));

    let explicit = Config {
        horizon: 20,
        ..auto
    };
    let f = SafetyFilter::with_brake_line(explicit, &model, &no_line).unwrap();
    assert_eq!(f.horizon(), 20);
}

/// The prediction starts with the car's roll: over invocations every 5 ms the filter carries
/// the model's load-transfer filters (the mapping's roll mode) on over the measured
/// accelerations, as `dynamics::load_filters` runs them over the same samples; a gap longer
/// than `LOAD_FILTER_GAP`, a reset or a non-finite measurement restarts them at rest.
#[test]
fn load_filters_carry_the_roll_across_invocations() {
    let mut f = filter(Mode::Gradient);
    let p = f.params();
    assert!(p.roll_frequency() > 0.5);
    let x = cornering(&p, 20.0, 0.8);
    let mut samples = Vec::new();
    for k in 0..40 {
        let mut inp = input_at(&p, &x, 0.8, x.yaw_rate, [0.0; 4]);
        // a step of ay at the second invocation, held (the car's ay as measured)
        if k == 0 {
            inp.measurement.ay = 0.0;
            inp.measurement.ax = 0.0;
        }
        samples.push((inp.measurement.ax, inp.measurement.ay));
        let (_, x0) = f.horizon_inputs(k as f64 * 0.005, &inp);
        let want: [f64; dynamics::N_LOAD_FILTERS] = dynamics::load_filters(&p, &samples, 0.005);
        // (to rounding: the filter steps over differences of invocation times)
        let got = [
            x0.ax_load,
            x0.ay_load,
            x0.ay_load_rate,
            x0.ax_load_rate,
            x0.heave,
            x0.heave_rate,
        ];
        for (g, w) in got.iter().zip(want) {
            assert!(
                (g - w).abs() <= 1e-12 * w.abs().max(1.0),
                "{k}: {got:?} vs {want:?}"
            );
        }
    }
    // the roll mode is under way, not at rest at the measured ay
    let (_, x0) = f.horizon_inputs(0.2, &input_at(&p, &x, 0.8, x.yaw_rate, [0.0; 4]));
    assert!(x0.ay_load_rate.abs() > 0.1, "{x0:?}");
    // a gap: at rest at the measured values
    let inp = input_at(&p, &x, 0.8, x.yaw_rate, [0.0; 4]);
    let (_, x0) = f.horizon_inputs(0.2 + 2.0 * LOAD_FILTER_GAP, &inp);
    assert_eq!(
        [
            x0.ax_load,
            x0.ay_load,
            x0.ay_load_rate,
            x0.ax_load_rate,
            x0.heave,
            x0.heave_rate
        ],
        dynamics::load_filters_at_rest(&p, inp.measurement.ax, inp.measurement.ay)
    );
    // non-finite: at rest, and the next finite invocation starts from there
    let mut bad = inp;
    bad.measurement.ay = f64::NAN;
    let _ = f.horizon_inputs(0.305, &bad);
    assert!(f.load_filters.is_none());
    f.reset();
    assert!(f.load_filters.is_none());
}

/// Below `min_speed` the filter does not predict, but a proposal that locks a wheel does not
/// pass: the faulty AI's full pressure on the front right wheel of a slow car in a left turn
/// (the J-turn's end on the reference plant) locks that wheel when passed through (slip
/// ratio below -0.5 for most of the run); with the filter, on a plant without hydraulics and
/// on one with a 40 ms dead time and a 30 ms lag, the pressure is capped at the wheel's
/// limit-slip pressure (and released past the limit), so the slip stays near the front limit
/// (0.12), and the other wheels' proposal (0 bar) passes unchanged.
#[test]
fn slow_car_does_not_lock_a_wheel_on_the_proposal() {
    let ai = [0.0, 200.0, 0.0, 0.0];
    for hydraulics in [false, true] {
        let mut f = if hydraulics {
            SafetyFilter::new(
                Config {
                    horizon: 16,
                    brake_lag: Some(0.03),
                    brake_dead_time: Some(0.04),
                    ..Config::default()
                },
                &set(),
            )
            .unwrap()
        } else {
            filter(Mode::Gradient)
        };
        let p = f.params();
        let swa = 1.5;
        let x = cornering(&p, 9.0, swa);
        let (mut filtered, mut open) = (LaggedPlant::new(x), LaggedPlant::new(x));
        if !hydraulics {
            for plant in [&mut filtered, &mut open] {
                plant.line = BrakeLine::new(dynamics::BrakeCoefficients::new(0.0, 0.0, 1e-3));
            }
        }
        let mut cmd = [0.0; 4];
        let (mut locked_filtered, mut locked_open, mut worst) = (0, 0, 0.0_f64);
        let n = 800;
        for i in 0..n {
            if i % 5 == 0 {
                let inp = input_at(&p, &filtered.x, swa, filtered.x.yaw_rate, ai);
                let out = f.step(i as f64 * 1e-3, &inp);
                assert_eq!(out.status, Status::Passive, "{out:?}");
                assert_eq!(
                    [out.pressure[0], out.pressure[2], out.pressure[3]],
                    [0.0; 3]
                );
                cmd = out.pressure;
            }
            filtered.step(&p, swa, cmd);
            open.step(&p, swa, ai);
            let k = |x: &State<f64>| outputs(&p, x, &predict::input(swa, ai)).slip_ratio[1];
            let (kf, ko) = (k(&filtered.x), k(&open.x));
            worst = worst.min(kf);
            locked_filtered += usize::from(kf < -0.5);
            locked_open += usize::from(ko < -0.5);
        }
        assert!(
            locked_open > n / 2,
            "hydraulics {hydraulics}: open loop locked {locked_open} ms"
        );
        assert!(
            locked_filtered == 0 && worst > -0.2,
            "hydraulics {hydraulics}: locked {locked_filtered} ms of {n}, worst slip {worst}"
        );
    }
}

/// Below `min_speed` a wheel seen past its slip limit is released, and from then on its
/// proposal is capped at the pressure its brakes had then (the estimate of the brake line,
/// here the command itself), until the optimisation runs again or the filter is reset; the
/// other wheels' proposals pass.
#[test]
fn passive_guard_remembers_the_lock_pressure() {
    let mut f = filter(Mode::Gradient);
    let p = f.params();
    let x = cornering(&p, 8.0, 1.0);
    let mut locked = x;
    locked.wheel_speed[1] *= 0.5;
    let run = |f: &mut SafetyFilter, t: f64, x: &State<f64>, ai: [f64; 4]| {
        let out = f.step(t, &input_at(&p, x, 1.0, x.yaw_rate, ai));
        assert_eq!(out.status, Status::Passive);
        out.pressure
    };
    assert_eq!(
        run(&mut f, 0.0, &x, [10.0, 50.0, 0.0, 0.0]),
        [10.0, 50.0, 0.0, 0.0]
    );
    assert_eq!(
        run(&mut f, 0.005, &locked, [10.0, 200.0, 0.0, 0.0]),
        [10.0, 0.0, 0.0, 0.0]
    );
    assert_eq!(
        run(&mut f, 0.01, &x, [10.0, 200.0, 0.0, 0.0]),
        [10.0, 50.0, 0.0, 0.0]
    );
    f.reset();
    let free = run(&mut f, 0.0, &x, [10.0, 200.0, 0.0, 0.0]);
    assert!(free[1] > 50.0 && free[1] < 200.0, "{free:?}");
}

/// Read the passive guard's memory of wheel `w`'s lock pressure \[bar\].
fn remembered(f: &SafetyFilter, w: usize) -> Option<f64> {
    f.lock_memory[w].map(|m| m.pressure)
}

/// One filter invocation of a [`stop_on_reference`] run.
struct Invocation {
    t: f64,
    vx: f64,
    /// The filter's output \[bar\].
    pressure: [f64; 4],
    /// The filter's estimate of the pressure at the wheels \[bar\].
    wheel: [f64; 4],
    /// The guard's memory after the invocation \[bar\].
    memory: [Option<f64>; 4],
}

/// One 1 ms sample of the plant in a [`stop_on_reference`] run: time, vx, slip ratios.
struct Sample {
    t: f64,
    vx: f64,
    slip: [f64; 4],
}

/// A [`stop_on_reference`] run: the filter's invocations, the plant every 1 ms and the
/// distance travelled \[m\].
struct Stop {
    invocations: Vec<Invocation>,
    samples: Vec<Sample>,
    distance: f64,
}

/// A straight stop on the reference plant (`dynamics::reference`, the stand-in for the real
/// car: a different model from the filter's, with its own tyres, relaxation and a 40 ms / 30
/// ms brake line) on a road of friction `mu` from 9 m/s, every wheel proposed `ai` bar, the
/// filter (`cfg`, predicting with the car's nominal Vehicle7 mapping and its brake line)
/// invoked every 5 ms for 6 s.
fn stop_on_reference(cfg: Config, mu: f64, ai: [f64; 4]) -> Stop {
    use dynamics::reference::ReferenceVehicle;
    let mut rp = RefParams::default();
    rp.set_by_name("mu", mu).unwrap();
    let mut car = ReferenceVehicle::straight(rp, 9.0, 0.0);
    let mut f = SafetyFilter::new(cfg, &set()).unwrap();
    let (mut invocations, mut samples, mut distance) = (Vec::new(), Vec::new(), 0.0);
    let mut u = Input::steer(0.0);
    for i in 0..6000 {
        let t = i as f64 * 1e-3;
        let o = car.outputs();
        if i % 5 == 0 {
            let measurement = Measurement {
                ax: o.ax,
                ay: o.ay,
                vx: o.vx,
                vy: o.vy,
                yaw_rate: o.yaw_rate,
                wheel_speed: o.wheel_speed,
            };
            let inp = FilterInput {
                measurement,
                steering_wheel_angle: 0.0,
                yaw_rate_target: 0.0,
                ai_pressure: ai,
            };
            let out = f.step(t, &inp);
            assert_eq!(out.status, Status::Passive);
            u.brake_pressure = out.pressure;
            invocations.push(Invocation {
                t,
                vx: o.vx,
                pressure: out.pressure,
                wheel: f.wheel_pressure(),
                memory: std::array::from_fn(|w| remembered(&f, w)),
            });
        }
        samples.push(Sample {
            t,
            vx: o.vx,
            slip: o.slip_ratio,
        });
        car.step(&u, 1e-3);
        distance += car.outputs().vx * 1e-3;
    }
    Stop {
        invocations,
        samples,
        distance,
    }
}

/// Below `min_speed` a wheel released past its slip limit keeps, as its cap, the pressure at
/// the lock's onset, not the lower ones its brake line decays through while the wheel is
/// still locked after the release; once it has spun up it brakes again at that pressure.
/// The reference plant at mu 0.5 from 9 m/s, 200 bar proposed on every wheel: each wheel's
/// first lock (the first invocation that releases it) starts with its brake at some pressure
/// p0 (tens of bar, still rising through the line); during the lock the memory stays within
/// 0.5 bar of p0, and the first command after it is at least p0 - 0.5 bar. (Before, the
/// memory followed the line down to 17 bar on the front wheels in the first lock, 2-7 bar
/// later, and the car was still at 5.8 m/s after 6 s.)
#[test]
fn released_wheel_brakes_again_at_its_lock_pressure() {
    let tol = 0.5;
    let inv = stop_on_reference(Config::default(), 0.5, [200.0; 4]).invocations;
    for w in 0..4 {
        let start = inv
            .iter()
            .position(|k| k.pressure[w] == 0.0)
            .unwrap_or_else(|| panic!("wheel {w} never released"));
        let p0 = inv[start].wheel[w];
        assert!(p0 > 20.0, "wheel {w}: lock onset at {p0} bar");
        let end = start
            + inv[start..]
                .iter()
                .position(|k| k.pressure[w] > 0.0)
                .unwrap_or_else(|| panic!("wheel {w} released for good"));
        for k in &inv[start..end] {
            let m = k.memory[w].unwrap_or(0.0);
            assert!(
                m >= p0 - tol,
                "wheel {w} at {:.3} s: remembered {m} bar, the lock began at {p0} bar",
                k.t
            );
        }
        let again = inv[end].pressure[w];
        assert!(
            again >= p0 - tol,
            "wheel {w} at {:.3} s: brakes again at {again} bar, locked at {p0} bar",
            inv[end].t
        );
    }
}

/// A stop under the passive guard: from 9 m/s with 200 bar proposed on every wheel, on the
/// reference plant at mu 1 and 0.5, the car comes to rest (|vx| < 0.05 m/s from then on, with
/// the pitch rebound at the stop included) within 4 s, in at most 2.5 times the ideal
/// distance v^2 / (2 mu g) (the guard releases and re-applies through a 70 ms brake line:
/// about 2.1 and 1.8 times; before, 3.1 times at mu 1 and no stop at mu 0.5), and above
/// `guard_cutoff_speed` no wheel stays locked (plant slip ratio below -0.5) for more than
/// 150 ms at a time. Below the cut-off the proposal passes (200 bar on every wheel).
#[test]
fn passive_guard_brings_the_car_to_rest() {
    let cfg = Config::default();
    for mu in [1.0, 0.5] {
        let Stop {
            invocations: inv,
            samples,
            distance,
        } = stop_on_reference(cfg, mu, [200.0; 4]);
        let ideal = 81.0 / (2.0 * mu * 9.81);
        assert!(
            distance < 2.5 * ideal,
            "mu {mu}: {distance} m to stop, ideal {ideal} m"
        );
        let moving = samples.iter().rposition(|s| s.vx.abs() >= 0.05).unwrap();
        let rest = samples[moving].t + 1e-3;
        assert!(rest < 4.0, "mu {mu}: at rest only from {rest} s");
        let mut longest = [0usize; 4];
        let mut run = [0usize; 4];
        for s in &samples {
            for w in 0..4 {
                run[w] = if s.vx > cfg.guard_cutoff_speed && s.slip[w] < -0.5 {
                    run[w] + 1
                } else {
                    0
                };
                longest[w] = longest[w].max(run[w]);
            }
        }
        assert!(
            longest.iter().all(|&n| n <= 150),
            "mu {mu}: longest locks {longest:?} ms"
        );
        for k in inv.iter().filter(|k| k.vx.abs() < cfg.guard_cutoff_speed) {
            assert_eq!(k.pressure, [200.0; 4], "mu {mu} at {:.3} s", k.t);
        }
    }
}

/// Below `guard_cutoff_speed` the passive guard hands the brakes back: a wheel that reads
/// locked (stopped while the car rolls at 1.5 m/s) keeps the proposal, which passes clipped
/// and unguarded, and the guard's memory is forgotten; above it (3 m/s) the same wheel is
/// released, and the other wheels are capped at their limit-slip pressure.
#[test]
fn guard_hands_the_brakes_back_below_the_cutoff() {
    let ai = [250.0, 200.0, 150.0, -5.0];
    for (vx, guarded) in [(1.5, false), (3.0, true)] {
        let mut f = SafetyFilter::new(Config::default(), &set()).unwrap();
        let p = f.params();
        let mut x = State::straight(&p, vx);
        x.wheel_speed[1] = 0.0;
        let out = f.step(0.0, &input_at(&p, &x, 0.0, 0.0, ai));
        assert_eq!(out.status, Status::Passive);
        if guarded {
            assert_eq!(out.pressure[1], 0.0, "{vx} m/s: {out:?}");
            assert!(remembered(&f, 1).is_some());
            assert!(out.pressure[0] < 200.0, "{vx} m/s: {out:?}");
        } else {
            assert_eq!(out.pressure, [200.0, 200.0, 150.0, 0.0], "{vx} m/s");
            assert_eq!(f.lock_memory, [None; 4]);
        }
    }
    // a memory from above the cut-off is forgotten below it
    let mut f = SafetyFilter::new(Config::default(), &set()).unwrap();
    let p = f.params();
    let mut x = State::straight(&p, 3.0);
    x.wheel_speed[1] = 0.0;
    f.step(0.0, &input_at(&p, &x, 0.0, 0.0, ai));
    assert!(remembered(&f, 1).is_some());
    let slow = State::straight(&p, 1.0);
    f.step(0.005, &input_at(&p, &slow, 0.0, 0.0, ai));
    assert_eq!(f.lock_memory, [None; 4]);
}

/// A remembered lock pressure rises again at `lock_recovery_rate` while the wheel is within
/// its limit (from the second such invocation on) and is forgotten at `max_pressure`.
#[test]
fn lock_memory_relaxes_back_up() {
    let cfg = Config {
        lock_recovery_rate: 400.0,
        ..Config::default()
    };
    let mut f = SafetyFilter::new(cfg, &set()).unwrap();
    let p = f.params();
    let x = State::straight(&p, 8.0);
    let mut locked = x;
    locked.wheel_speed[1] *= 0.5;
    let ai = [0.0, 200.0, 0.0, 0.0];
    f.step(0.0, &input_at(&p, &x, 0.0, 0.0, [0.0, 50.0, 0.0, 0.0]));
    // the wheel pressure estimate follows the nominal line (40 ms dead time): at the lock
    // it is the pressure of the commands that have arrived by then
    let mut t = 0.005;
    for _ in 0..20 {
        f.step(t, &input_at(&p, &x, 0.0, 0.0, [0.0, 50.0, 0.0, 0.0]));
        t += 0.005;
    }
    let p0 = f.brake.pressure()[1];
    let out = f.step(t, &input_at(&p, &locked, 0.0, 0.0, ai));
    assert_eq!(out.pressure[1], 0.0);
    let onset = remembered(&f, 1).unwrap();
    assert!(onset >= p0, "{onset} vs {p0}");
    let step = cfg.lock_recovery_rate * cfg.interval;
    let mut expected = onset;
    for k in 0..200 {
        t += 0.005;
        let out = f.step(t, &input_at(&p, &x, 0.0, 0.0, ai));
        if k > 0 {
            expected += step;
        }
        match remembered(&f, 1) {
            Some(m) => {
                assert!((m - expected).abs() < 1e-9, "{k}: {m} vs {expected}");
                assert!(out.pressure[1] <= m, "{k}: {out:?} over {m}");
            }
            None => {
                assert!(expected >= cfg.max_pressure, "{k}: forgotten at {expected}");
                return;
            }
        }
    }
    panic!("the memory was never forgotten");
}

/// The guard's settings are checked like the others: a cut-off speed that is not finite,
/// negative or above `min_speed`, and a recovery rate that is not finite and positive, are
/// refused with a message naming the setting.
#[test]
fn guard_settings_are_validated() {
    let ok = Config::default();
    assert!(ok.validate().is_ok());
    assert_eq!((ok.guard_cutoff_speed, ok.lock_recovery_rate), (2.0, 100.0));
    for bad in [f64::NAN, -0.1, f64::INFINITY, 10.5] {
        let c = Config {
            guard_cutoff_speed: bad,
            ..ok
        };
        let e = c.validate().unwrap_err();
        assert!(e.contains("guard_cutoff_speed"), "{bad}: {e}");
        assert!(SafetyFilter::new(c, &set()).is_err());
    }
    let e = Config {
        min_speed: 1.0,
        ..ok
    }
    .validate()
    .unwrap_err();
    assert!(
        e.contains("guard_cutoff_speed") && e.contains("min_speed"),
        "{e}"
    );
    assert!(Config {
        min_speed: 1.0,
        guard_cutoff_speed: 1.0,
        ..ok
    }
    .validate()
    .is_ok());
    assert!(Config {
        guard_cutoff_speed: 0.0,
        ..ok
    }
    .validate()
    .is_ok());
    for bad in [f64::NAN, 0.0, -1.0, f64::INFINITY] {
        let e = Config {
            lock_recovery_rate: bad,
            ..ok
        }
        .validate()
        .unwrap_err();
        assert!(e.contains("lock_recovery_rate"), "{bad}: {e}");
    }
}

/// A left turn on the reference plant (`dynamics::reference`: its own tyres with longitudinal
/// relaxation, its own brake line) at 22 m/s, the steering ramped to 2.5 rad in 0.25 s and
/// held, with a target yaw rate of 0 and the AI proposing nothing: everything the filter
/// brakes is its own, the yaw it fights asks for the outer front wheel's whole grip. Returns
/// the plant's slip ratios every 1 ms and the filter's commands every 5 ms (from 0.3 s).
fn own_pressure_in_a_turn_on_reference(mode: Mode) -> (Vec<[f64; 4]>, Vec<[f64; 4]>) {
    use dynamics::reference::ReferenceVehicle;
    let mut car = ReferenceVehicle::straight(RefParams::default(), 22.0, 0.0);
    let mut f = SafetyFilter::new(
        Config {
            mode,
            ..Config::default()
        },
        &set(),
    )
    .unwrap();
    let (mut slips, mut commands) = (Vec::new(), Vec::new());
    let mut u = Input::steer(0.0);
    for i in 0..1300 {
        let t = i as f64 * 1e-3;
        let swa = 2.5 * (t / 0.25).min(1.0);
        u.steering_wheel_angle = swa;
        let o = car.outputs();
        if i % 5 == 0 {
            let inp = FilterInput {
                measurement: Measurement {
                    ax: o.ax,
                    ay: o.ay,
                    vx: o.vx,
                    vy: o.vy,
                    yaw_rate: o.yaw_rate,
                    wheel_speed: o.wheel_speed,
                },
                steering_wheel_angle: swa,
                yaw_rate_target: 0.0,
                ai_pressure: [0.0; 4],
            };
            let out = f.step(t, &inp);
            assert_eq!(out.status, Status::Ok, "at {t} s");
            u.brake_pressure = out.pressure;
            if t >= 0.3 {
                commands.push(out.pressure);
            }
        }
        slips.push(o.slip_ratio);
        car.step(&u, 1e-3);
    }
    (slips, commands)
}

/// The filter's own added pressure at the grip limit keeps the real wheels within their
/// limits: in [`own_pressure_in_a_turn_on_reference`], in both modes, the filter brakes the
/// outer front wheel with tens of bar (it is at the grip limit: that wheel's slip passes
/// half its limit) and no wheel's braking slip on the reference plant passes its axle's limit
/// on any 1 ms step (-0.103 and -0.106 at the deepest, with 111-112 bar at most; without the
/// cap on the optimiser's command, `limit_slip_cap`, 197 / 159 bar and -0.29 / -0.32).
#[test]
fn own_pressure_at_the_grip_limit_keeps_the_wheels_within_the_limit() {
    let limits = Weights::default();
    let runs: Vec<_> = [Mode::Gradient, Mode::Qp]
        .into_iter()
        .map(|m| (m, own_pressure_in_a_turn_on_reference(m)))
        .collect();
    for (mode, (slips, commands)) in runs {
        let most = commands.iter().map(|c| c[1]).fold(0.0, f64::max);
        assert!(
            most > 30.0,
            "{mode:?}: outer front wheel braked {most} bar at most"
        );
        let deepest = slips.iter().map(|s| s[1]).fold(0.0, f64::min);
        assert!(
            deepest < -0.5 * limits.slip_limit(1),
            "{mode:?}: outer front wheel's slip {deepest}: not at the grip limit"
        );
        for (i, s) in slips.iter().enumerate() {
            for (w, k) in s.iter().enumerate() {
                assert!(
                    *k >= -limits.slip_limit(w),
                    "{mode:?} at {} ms: wheel {w} slip {k} past -{}",
                    i,
                    limits.slip_limit(w)
                );
            }
        }
    }
}

/// `slip_cap_grip` is a share of the model tyre's force: in (0, 1], anything else refused with
/// a message naming it.
#[test]
fn slip_cap_grip_is_validated() {
    let ok = Config::default();
    assert!(Config {
        slip_cap_grip: 1.0,
        ..ok
    }
    .validate()
    .is_ok());
    for bad in [f64::NAN, 0.0, -0.5, 1.01, f64::INFINITY] {
        let e = Config {
            slip_cap_grip: bad,
            ..ok
        }
        .validate()
        .unwrap_err();
        assert!(e.contains("slip_cap_grip"), "{bad}: {e}");
    }
}
