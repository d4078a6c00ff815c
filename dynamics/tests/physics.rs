//! Physics tests of Vehicle7 (issue 3): steady cornering against the linear single-track
//! model, braking limits, mirror symmetry, single-wheel braking yaw moments, coasting losses,
//! tyre relaxation, the roll mode of the lateral load transfer.

mod common;

use common::{out, rollout, sine_with_dwell, H};
use dynamics::{
    derivative, init_state, linear_handling, Input, Integrator, Measurement, Params, State,
    GRAVITY, P,
};

/// Steady-state cornering below 0.3 g matches the linear single-track prediction
/// r = vx delta / (L + K_us vx^2), K_us from the axle cornering stiffnesses, within 5 %.
#[test]
fn steady_cornering_matches_linear_single_track() {
    let p = Params::defaults();
    let lin = linear_handling(&p);
    // The default car is close to neutral steer: K_us is small and positive; the textbook
    // formula of REFERENCE-DATA.md gives the part without the aligning moments.
    assert!(lin.understeer_gradient > lin.understeer_gradient_no_trail);
    assert!(lin.understeer_gradient_no_trail > 0.0 && lin.understeer_gradient < 2e-3);
    let tb = p.mass() * (p.lr() / lin.cf - p.lf() / lin.cr) / lin.wheelbase;
    assert_eq!(lin.understeer_gradient_no_trail, tb);
    for &v0 in &[15.0, 25.0] {
        for &ay_g in &[0.1, -0.2, 0.28] {
            let ay = ay_g * GRAVITY;
            // road-wheel angle the linear model needs for this lateral acceleration
            let delta = ay * (lin.wheelbase + lin.understeer_gradient * v0 * v0) / (v0 * v0);
            let swa = delta * lin.steering_ratio;
            // hold the speed with a rear drive-torque P controller (ISO: no steady slip angle
            // change to speak of at these torques)
            let hold = |x: &State<f64>| {
                let t = 400.0 * (v0 - x.vx) + 60.0;
                Input {
                    steering_wheel_angle: swa,
                    brake_pressure: [0.0; 4],
                    drive_torque: [0.0, 0.0, t, t],
                }
            };
            let mut x = State::straight(&p, v0);
            for _ in 0..5000 {
                let u = hold(&x);
                x = dynamics::step(&p, &x, &u, H);
            }
            let u = hold(&x);
            let o = out(&p, &x, &u);
            let d_mean = 0.5 * (o.road_wheel_angle[0] + o.road_wheel_angle[1]);
            let r_lin = lin.steady_yaw_rate(d_mean, x.vx);
            let rel = (x.yaw_rate - r_lin) / r_lin;
            eprintln!(
                "v {v0} m/s, ay {ay_g} g: r {:.5} linear {r_lin:.5} ({:+.2} %)",
                x.yaw_rate,
                rel * 100.0
            );
            assert!(
                rel.abs() < 0.05,
                "v {v0} ay {ay_g} g: r {} vs linear {r_lin} ({:.2} %)",
                x.yaw_rate,
                rel * 100.0
            );
            // and it is steady: ay = vx r within 1 %
            assert!((o.ay - x.vx * x.yaw_rate).abs() < 0.01 * o.ay.abs());
            assert!((x.vx - v0).abs() < 0.3, "speed held: {}", x.vx);
        }
    }
}

/// Straight braking on friction mu decelerates at most mu g (times the tyre's peak friction
/// coefficient at the actual loads, plus aero drag), and no wheel ever turns backwards.
#[test]
fn straight_braking_is_friction_limited_and_wheels_never_reverse() {
    for &(mu, bar) in &[(1.0, 200.0), (1.0, 60.0), (0.4, 200.0), (0.4, 40.0)] {
        let mut p = Params::defaults();
        p[P::mu] = mu;
        let m = p.mass();
        let x0 = State::straight(&p, 25.0);
        let u = Input {
            steering_wheel_angle: 0.0,
            brake_pressure: [bar; 4],
            drive_torque: [0.0; 4],
        };
        let mut max_decel_ratio = 0.0f64;
        let mut min_omega = f64::INFINITY;
        let mut min_vx = f64::INFINITY;
        let xe = rollout(
            &p,
            x0,
            4000,
            1,
            Integrator::Heun,
            |_| u,
            |_, x, u| {
                let o = out(&p, x, u);
                // peak friction of each tyre at its load (Pacejka: mu_x = pdx1 + pdx2 dfz)
                let limit: f64 =
                    o.fz.iter()
                        .map(|&fz| {
                            let dfz = (fz - p.tyre_fz0()) / p.tyre_fz0();
                            mu * p.lambda_mux() * (p.pdx1() + p.pdx2() * dfz) * fz
                        })
                        .sum();
                let tyre_decel_force = -m * o.ax - (-o.aero_fx);
                max_decel_ratio = max_decel_ratio.max(tyre_decel_force / limit);
                min_omega =
                    min_omega.min(x.wheel_speed.iter().copied().fold(f64::INFINITY, f64::min));
                min_vx = min_vx.min(x.vx);
                for v in x.to_array() {
                    assert!(v.is_finite());
                }
                // slip ratios are negative (braking) or zero
                assert!(o.slip_ratio.iter().all(|&k| k <= 1e-12));
            },
        );
        assert!(
            max_decel_ratio <= 1.0 + 1e-12,
            "mu {mu} {bar} bar: {max_decel_ratio}"
        );
        assert!(
            max_decel_ratio > 0.5,
            "the brakes do work: {max_decel_ratio}"
        );
        // i.e. at most mu g times the largest peak friction coefficient (~1.22 here)
        assert!(
            min_omega >= 0.0,
            "mu {mu} {bar} bar: a wheel turned backwards: {min_omega}"
        );
        assert!(min_vx >= 0.0, "the car does not reverse");
        if mu == 1.0 && bar > 100.0 {
            assert!(xe.vx < 0.05, "stopped within 4 s: {}", xe.vx);
        }
    }
}

fn mirror_input(u: &Input<f64>) -> Input<f64> {
    let b = u.brake_pressure;
    let d = u.drive_torque;
    Input {
        steering_wheel_angle: -u.steering_wheel_angle,
        brake_pressure: [b[1], b[0], b[3], b[2]],
        drive_torque: [d[1], d[0], d[3], d[2]],
    }
}

/// Mirrored steering (and mirrored braking) gives mirrored yaw, vy and ay to 1e-12.
#[test]
fn mirrored_steering_gives_mirrored_response() {
    for ackermann in [0.0, 0.7] {
        let mut p = Params::defaults();
        p[P::ackermann] = ackermann;
        p[P::steering_compliance] = if ackermann > 0.0 { 3e-6 } else { 0.0 };
        let amp = 120f64.to_radians();
        let input = |k: usize| {
            let t = k as f64 * H;
            let b = if (1.0..2.0).contains(&t) { 30.0 } else { 0.0 };
            Input {
                steering_wheel_angle: sine_with_dwell(t - 0.2, amp),
                brake_pressure: [b, 0.0, 0.5 * b, 0.0],
                drive_torque: [0.0; 4],
            }
        };
        let x0 = State::straight(&p, 80.0 / 3.6);
        let mut a = Vec::new();
        rollout(&p, x0, 4000, 1, Integrator::Heun, input, |_, x, u| {
            a.push((*x, out(&p, x, u)))
        });
        let mut worst = 0.0f64;
        let mut k = 0;
        rollout(
            &p,
            x0,
            4000,
            1,
            Integrator::Heun,
            |k| mirror_input(&input(k)),
            |_, x, u| {
                let (xa, oa) = &a[k];
                let o = out(&p, x, u);
                for (l, r) in [
                    (xa.yaw_rate, -x.yaw_rate),
                    (xa.vy, -x.vy),
                    (oa.ay, -o.ay),
                    (xa.yaw, -x.yaw),
                    (xa.y, -x.y),
                    (xa.vx, x.vx),
                    (xa.wheel_speed[0], x.wheel_speed[1]),
                    (xa.wheel_speed[2], x.wheel_speed[3]),
                    (oa.fz[0], o.fz[1]),
                ] {
                    worst = worst.max((l - r).abs());
                }
                k += 1;
            },
        );
        let peak = a.iter().map(|(x, _)| x.yaw_rate.abs()).fold(0.0, f64::max);
        assert!(peak > 0.3, "a real maneuver: peak yaw rate {peak}");
        assert!(
            worst <= 1e-12,
            "ackermann {ackermann}: mirror error {worst}"
        );
    }
}

/// Braking a left wheel alone gives a positive (left) yaw moment, a right wheel a negative one.
#[test]
fn one_sided_braking_yaw_moment_signs() {
    let p = Params::defaults();
    for wheel in 0..4 {
        let mut b = [0.0; 4];
        b[wheel] = 40.0;
        let u = Input {
            steering_wheel_angle: 0.0,
            brake_pressure: b,
            drive_torque: [0.0; 4],
        };
        let sign = if wheel % 2 == 0 { 1.0 } else { -1.0 };
        let mut first_moment = None;
        let xe = rollout(
            &p,
            State::straight(&p, 20.0),
            300,
            1,
            Integrator::Heun,
            |_| u,
            |k, x, u| {
                if k == 20 {
                    first_moment = Some(out(&p, x, u).yaw_moment);
                }
            },
        );
        let m = first_moment.unwrap();
        assert!(m * sign > 10.0, "wheel {wheel}: yaw moment {m}");
        assert!(
            xe.yaw_rate * sign > 1e-3,
            "wheel {wheel}: yaw rate {}",
            xe.yaw_rate
        );
    }
}

/// Coasting loses speed only through drag, rolling resistance and wheel damping, at the rate
/// they predict (with the wheels' spin inertia added to the mass); with all three set to zero
/// the speed stays constant.
#[test]
fn coasting_losses_match_prediction() {
    let p = Params::defaults();
    let u = Input::steer(0.0);
    let r = p.wheel_radius();
    let predicted = |v: f64| {
        let drag = 0.5 * p.air_density() * p.frontal_area() * p.drag_coefficient() * v * v;
        let roll = p.rolling_resistance() * p.mass() * GRAVITY;
        let damping = 4.0 * p.wheel_damping() * (v / r) / r;
        -(drag + roll + damping) / (p.mass() + 4.0 * p.wheel_inertia() / (r * r))
    };
    let mut x = State::straight(&p, 30.0);
    let mut v = Vec::new();
    rollout(
        &p,
        x,
        3000,
        1,
        Integrator::Heun,
        |_| u,
        |_, x, _| v.push(x.vx),
    );
    // settle 1 s, then compare the mean deceleration over the next 2 s
    let rate = (v[2999] - v[999]) / 2.0;
    let pred = predicted(0.5 * (v[2999] + v[999]));
    assert!(
        (rate - pred).abs() < 0.005 * pred.abs(),
        "rate {rate} predicted {pred}"
    );
    assert!(pred < -0.2, "{pred}");

    let mut q = p;
    q[P::drag_coefficient] = 0.05; // the smallest admissible drag, then zero it below
    q.v[P::drag_coefficient as usize] = 0.0;
    q[P::rolling_resistance] = 0.0;
    q[P::wheel_damping] = 0.0;
    x = State::straight(&q, 30.0);
    let xe = rollout(&q, x, 3000, 1, Integrator::Heun, |_| u, |_, _, _| {});
    assert!((xe.vx - 30.0).abs() < 1e-9, "{}", xe.vx);
    assert_eq!(derivative(&q, &x, &u)[0], 0.0);
}

/// InitState: a state rebuilt from measurements of a running model gives the same augmented
/// state (loads, slips, forces) and the same continuation.
#[test]
fn init_state_is_consistent_with_a_running_model() {
    let p = Params::defaults();
    // a steady corner (constant steer) where the load-transfer filters have settled
    let input = |_k: usize| Input::steer(40f64.to_radians());
    let mut hist = Vec::new();
    rollout(
        &p,
        State::straight(&p, 22.0),
        3000,
        1,
        Integrator::Heun,
        input,
        |_, x, _| hist.push(*x),
    );
    let k = 2999;
    let x = hist[k];
    let u = input(k + 1);
    let o = out(&p, &x, &u);
    let m = Measurement::from(&o);
    let (x0, z) = init_state(&p, &u, &m);
    for i in 0..4 {
        assert!(
            (z.fz[i] - o.fz[i]).abs() < 1e-2 * o.fz[i],
            "fz {i}: {} vs {}, ax {} {}, ay {} {}",
            z.fz[i],
            o.fz[i],
            o.ax,
            x.ax_load,
            o.ay,
            x.ay_load
        );
        assert_eq!(z.slip_angle[i], o.slip_angle[i]);
        assert_eq!(z.slip_ratio[i], o.slip_ratio[i]);
        assert!((z.tyre_fy[i] - o.tyre_fy[i]).abs() < 1e-2 * o.tyre_fy[i].abs() + 1.0);
    }
    assert_eq!(z.road_wheel_angle, o.road_wheel_angle);
    // roll out 300 ms from both and compare the yaw rate
    let mut a = x;
    let mut b = x0;
    for j in 1..300 {
        let u = input(k + j);
        a = dynamics::step(&p, &a, &u, H);
        b = dynamics::step(&p, &b, &u, H);
    }
    assert!((a.yaw_rate - b.yaw_rate).abs() < 1e-3 * a.yaw_rate.abs());
}

/// Standstill and low speed: every output stays finite (slips regularised).
#[test]
fn standstill_is_finite() {
    let p = Params::defaults();
    let x = State::straight(&p, 0.0);
    for swa in [0.0, 1.0] {
        let u = Input {
            steering_wheel_angle: swa,
            brake_pressure: [50.0; 4],
            drive_torque: [100.0, 100.0, 0.0, 0.0],
        };
        let o = out(&p, &x, &u);
        let all = [o.ax, o.ay, o.beta, o.yaw_moment]
            .into_iter()
            .chain(o.slip_angle)
            .chain(o.slip_ratio)
            .chain(o.tyre_fx)
            .chain(o.tyre_fy)
            .chain(o.tyre_mz);
        for v in all {
            assert!(v.is_finite());
        }
        let mut y = x;
        for _ in 0..2000 {
            y = dynamics::step(&p, &y, &u, H);
        }
        assert!(y.to_array().iter().all(|v| v.is_finite()));
        // drive torque below the brake torque: the wheels creep at most by the regularisation
        assert!(y.wheel_speed[0].abs() < p.brake_omega_eps());
        assert!(y.vx.abs() < 0.5);
    }
}

/// Tyre lateral relaxation: after a steering step at 20 m/s the side force lags the
/// quasi-static model's, the lagged slips settle at the kinematic ones with the time constant
/// sigma / v, and the steady corner is the quasi-static model's; InitState starts the lagged
/// slips at their steady state.
#[test]
fn relaxation_lags_the_side_force_and_keeps_the_steady_state() {
    let q = Params::defaults();
    let mut p = q;
    p[P::relaxation_length_front] = 0.5;
    p[P::relaxation_length_rear] = 0.4;
    let v0 = 20.0;
    let u = Input::steer(30f64.to_radians());
    let run = |p: &Params<f64>, n: usize| {
        let mut x = State::straight(p, v0);
        let mut ay = Vec::new();
        for _ in 0..n {
            x = dynamics::step(p, &x, &u, H);
            ay.push(out(p, &x, &u).ay);
        }
        (x, ay)
    };
    let (xq, ayq) = run(&q, 4000);
    let (xr, ayr) = run(&p, 4000);
    // 10 ms after the step (less than the front tyres' sigma / v = 25 ms) the relaxed car has
    // built up clearly less lateral acceleration
    assert!(ayr[9] < 0.7 * ayq[9], "{} vs {}", ayr[9], ayq[9]);
    // the lagged slips follow the kinematic ones: a first-order lag of sigma / v, so long
    // after the step they agree but for sigma / v times the (slow, the car coasts) change of
    // the kinematic slip
    let kin = dynamics::kinematic_tan_slip(&p, &xr, &u);
    for (i, (a, k)) in xr.tan_slip_angle.iter().zip(kin).enumerate() {
        assert!((a - k).abs() < 3e-3 * k.abs(), "tyre {i}: {a} vs {k}");
    }
    // the steady corner is the quasi-static one (speed decays slowly in both the same way)
    assert!(
        (xr.yaw_rate - xq.yaw_rate).abs() < 1e-3 * xq.yaw_rate.abs(),
        "{} vs {}",
        xr.yaw_rate,
        xq.yaw_rate
    );
    // InitState: lagged slips at the kinematic ones, so a steady state stays steady
    let o = out(&p, &xr, &u);
    let m = Measurement::from(&o);
    let (x0, _) = init_state(&p, &u, &m);
    let d = derivative(&p, &x0, &u);
    for i in 0..4 {
        assert!(
            d[dynamics::LAGGED_SLIP + i].abs() < 1e-4,
            "{i}: {}",
            d[dynamics::LAGGED_SLIP + i]
        );
    }
    // sigma = 0 on both axles: the states are unused and constant
    let xs = dynamics::step(&q, &State::straight(&q, v0), &u, H);
    assert_eq!(xs.tan_slip_angle, [0.0; 4]);
}

/// The roll mode (1.3 Hz, damping ratio 0.25): its step response is the 2nd-order one of
/// theory (overshoot and peak time), the first-order lag's does not overshoot; after a
/// steering step at 20 m/s both settle at the same steady corner; with the mode off its
/// damping ratio changes nothing (bit for bit) and its rate stays 0; and
/// `dynamics::load_filters`, run over the car's own lateral accelerations, reproduces the
/// car's filter states.
#[test]
fn roll_mode_overshoots_the_load_transfer_and_keeps_the_steady_state() {
    let q = Params::defaults();
    let mut p = q;
    p[P::roll_frequency] = 1.3;
    p[P::roll_damping] = 0.25;
    let v0 = 20.0;
    let u = Input::steer(25f64.to_radians());
    let n = 6000;
    let run = |p: &Params<f64>| {
        let mut x = State::straight(p, v0);
        // the filters start at rest at 0 (the car drove straight before the steering step)
        let (mut dfz, mut acc) = (Vec::new(), vec![(0.0, 0.0)]);
        for _ in 0..n {
            x = dynamics::step(p, &x, &u, H);
            let o = out(p, &x, &u);
            // front-axle lateral load transfer (right minus left: a left turn loads the right)
            dfz.push(o.fz[1] - o.fz[0]);
            acc.push((o.ax, o.ay));
        }
        (x, dfz, acc)
    };
    let (xq, dq, _) = run(&q);
    let (xr, dr, acc) = run(&p);
    let peak = |d: &[f64]| d.iter().cloned().fold(f64::MIN, f64::max);
    let (fq, fr) = (dq[n - 1], dr[n - 1]);
    assert!(fr > 500.0, "{fr}");
    // the steady corner is the same (to the first-order lag's tracking error of tau times
    // the slow drift of ay as the car coasts down)
    assert!((fr - fq).abs() < 5e-3 * fq, "{fr} vs {fq}");
    assert!(
        (xr.yaw_rate - xq.yaw_rate).abs() < 1e-3 * xq.yaw_rate.abs(),
        "{} vs {}",
        xr.yaw_rate,
        xq.yaw_rate
    );
    // (the car's ay overshoots in the yaw transient, and both load transfers with it)
    eprintln!(
        "peak / final load transfer: lag {:.3}, roll mode {:.3}",
        peak(&dq) / fq,
        peak(&dr) / fr
    );
    // the filters' step response (the model's filter equations, driven by a measured ay
    // step of 5 m/s2): the lag's does not overshoot, the roll mode's by
    // exp(-zeta pi / sqrt(1 - zeta^2)) = 44.4 % at t = pi / (w sqrt(1 - zeta^2)) = 398 ms
    let steps: Vec<(f64, f64)> = (0..3000)
        .map(|k| (0.0, if k == 0 { 0.0 } else { 5.0 }))
        .collect();
    let response = |p: &Params<f64>| -> Vec<f64> {
        (1..steps.len())
            .map(|k| dynamics::load_filters::<f64>(p, &steps[..=k], H)[1])
            .collect()
    };
    let (rq, rr) = (response(&q), response(&p));
    assert!(peak(&rq) <= 5.0 + 1e-9, "{}", peak(&rq));
    let (zeta, w) = (0.25f64, 1.3 * std::f64::consts::TAU);
    let (k_peak, y_peak) =
        rr.iter().enumerate().fold(
            (0, f64::MIN),
            |a, (k, &y)| if y > a.1 { (k + 1, y) } else { a },
        );
    let wd = w * (1.0 - zeta * zeta).sqrt();
    let theory = 5.0 * (1.0 + (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp());
    assert!(
        (y_peak - theory).abs() < 2e-3 * theory,
        "{y_peak} vs {theory}"
    );
    let t_peak = k_peak as f64 * H;
    assert!(
        (t_peak - std::f64::consts::PI / wd).abs() < 2.0 * H,
        "{t_peak}"
    );
    assert!(
        (rr[rr.len() - 1] - 5.0).abs() < 0.01,
        "{}",
        rr[rr.len() - 1]
    );
    // mode off: its damping ratio is not used, its rate stays 0
    let mut q2 = q;
    q2[P::roll_damping] = 2.0;
    let a = dynamics::step(&q, &State::straight(&q, v0), &u, H);
    let b = dynamics::step(&q2, &State::straight(&q2, v0), &u, H);
    assert_eq!(
        a.to_array().map(f64::to_bits),
        b.to_array().map(f64::to_bits)
    );
    assert_eq!(xq.ay_load_rate, 0.0);
    // the filters run over the car's own accelerations reproduce its filter states (up to the
    // sample-and-hold of the acceleration within each step)
    for (k, tol) in [(300, 0.01), (1200, 0.01), (n, 0.01)] {
        let f: [f64; dynamics::N_LOAD_FILTERS] = dynamics::load_filters(&p, &acc[..=k], H);
        let mut x = State::straight(&p, v0);
        for _ in 0..k {
            x = dynamics::step(&p, &x, &u, H);
        }
        assert!(
            (f[1] - x.ay_load).abs() < tol * x.ay_load.abs().max(1.0),
            "{k}: {f:?} vs {x:?}"
        );
        assert!(
            (f[2] - x.ay_load_rate).abs() < 2.0 * tol * 10.0,
            "{k}: {} vs {}",
            f[2],
            x.ay_load_rate
        );
        assert!(
            (f[0] - x.ax_load).abs() < 0.02,
            "{k}: {} vs {}",
            f[0],
            x.ax_load
        );
    }
    // InitState with those filter states starts where the car is
    let o = out(&p, &xr, &u);
    let filt = dynamics::load_filters(&p, &acc, H);
    let (x0, _) = dynamics::init_state_filtered(&p, &u, &Measurement::from(&o), filt);
    assert!((x0.ay_load - xr.ay_load).abs() < 0.01, "{x0:?} vs {xr:?}");
}
