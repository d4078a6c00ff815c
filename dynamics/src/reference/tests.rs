//! Physics tests of the reference vehicle (issue 6): static loads, steady-state roll and
//! braking pitch against their stiffness predictions, agreement with Vehicle7 at low lateral
//! acceleration and difference near the friction limit, hydraulics, symmetry, step
//! convergence, backend identity, state save/restore.

use super::model::{idx, nominal_vehicle7, Integrator, ReferenceVehicle};
use super::params::RefParams;
use crate::vehicle::Input;
use crate::GRAVITY;

const H: f64 = 1e-3;

fn input(swa: f64, brake: [f64; 4], drive: [f64; 4]) -> Input<f64> {
    Input {
        steering_wheel_angle: swa,
        brake_pressure: brake,
        drive_torque: drive,
    }
}

/// Run `seconds` with the input from `u(t, outputs)`.
fn run(
    v: &mut ReferenceVehicle,
    seconds: f64,
    mut u: impl FnMut(f64, &super::RefOutputs) -> Input<f64>,
) {
    let n = (seconds / H).round() as usize;
    let t0 = v.time;
    for k in 0..n {
        let o = v.outputs();
        let ui = u(t0 + k as f64 * H, &o);
        v.step(&ui, H);
    }
}

/// Front-wheel drive torque holding `v_target` (a proportional speed controller).
fn cruise(o: &super::RefOutputs, v_target: f64) -> [f64; 4] {
    let t = 400.0 * (v_target - o.vx) + 60.0;
    [t, t, 0.0, 0.0]
}

#[test]
fn static_wheel_loads_sum_to_weight() {
    let p = RefParams::escort();
    let mut v = ReferenceVehicle::new(p);
    let m = p.total_mass();
    let o = v.outputs();
    let sum: f64 = o.fz.iter().sum();
    assert!((sum - m * GRAVITY).abs() < 1e-9 * m * GRAVITY, "{sum}");
    // axle split from the CG position: front share = lr / L of the whole car
    let d = v.derived().clone();
    let l = d.x.as_array()[0] - d.x.as_array()[2];
    let front = o.fz[0] + o.fz[1];
    let expect = m * GRAVITY * (-d.x.as_array()[2]) / l;
    // (to 1e-5: the PAC2002 set's ply-steer and conicity shifts leave small tyre forces at
    // rest, left and right mirrored)
    assert!(
        (front - expect).abs() < 1e-5 * m * GRAVITY,
        "{front} {expect}"
    );
    // dropped from 3 cm (body and wheels), it settles back to the same loads
    v.state[idx::ZS] += 0.03;
    for i in 0..4 {
        v.state[idx::ZU + i] += 0.01;
    }
    run(&mut v, 4.0, |_, _| Input::default());
    let o = v.outputs();
    let sum: f64 = o.fz.iter().sum();
    assert!(
        (sum - m * GRAVITY).abs() < 1e-5 * m * GRAVITY,
        "settled {sum} vs {}",
        m * GRAVITY
    );
    assert!(v.state[idx::ZS].abs() < 1e-5 && o.roll.abs() < 1e-9);
}

/// Steady-state roll angle predicted from the roll stiffnesses: per axle the suspension
/// (springs k T^2 / 2 plus anti-roll bar) in series with the tyres (k_t T^2 / 2), the unsprung
/// masses' own load transfer m_u h_u a_y through the tyres, and the sprung mass's moment
/// m_s h' (a_y cos phi + g sin phi) about the roll axis (roll centres at ground here).
fn predicted_roll(p: &RefParams, ay: f64) -> f64 {
    let axles = [
        (
            p.track_front(),
            p.spring_rate_front(),
            p.anti_roll_front(),
            p.unsprung_mass_front(),
        ),
        (
            p.track_rear(),
            p.spring_rate_rear(),
            p.anti_roll_rear(),
            p.unsprung_mass_rear(),
        ),
    ];
    let h = p.sprung_cg_height();
    let ms = p.sprung_mass();
    // f(phi) = sum K_eff sin(phi) - sum K_s M_u / (K_s + K_t) - ms h (ay cos + g sin) = 0
    let f = |phi: f64| {
        let mut acc = -ms * h * (ay * phi.cos() + GRAVITY * phi.sin());
        for &(t, k, arb, mu) in &axles {
            let ks = k * t * t * 0.5 + arb;
            let kt = p.tyre_vertical_stiffness() * t * t * 0.5;
            let m_u = mu * p.unsprung_cg_height() * ay;
            acc += ks * kt / (ks + kt) * phi.sin() - ks * m_u / (ks + kt);
        }
        acc
    };
    let mut phi = 0.05;
    for _ in 0..50 {
        let d = (f(phi + 1e-7) - f(phi - 1e-7)) / 2e-7;
        phi -= f(phi) / d;
    }
    phi
}

#[test]
fn steady_state_roll_matches_roll_stiffness() {
    let p = RefParams::escort();
    let mut v = ReferenceVehicle::new(p);
    let vt = 70.0 / 3.6;
    v.reset_straight(vt, 0.0);
    let swa = 40f64.to_radians();
    run(&mut v, 5.0, |_, o| input(swa, [0.0; 4], cruise(o, vt)));
    let o = v.outputs();
    assert!(o.ay > 3.0 && o.ay < 6.0, "ay {}", o.ay);
    assert!(
        o.roll_rate.abs() < 1e-4,
        "not steady: roll rate {}",
        o.roll_rate
    );
    let pred = predicted_roll(&p, o.ay);
    let err = (o.roll - pred) / pred;
    // the textbook roll gradient without tyre compliance, for the record
    let ks = p.spring_rate_front() * p.track_front().powi(2) * 0.5
        + p.anti_roll_front()
        + p.spring_rate_rear() * p.track_rear().powi(2) * 0.5
        + p.anti_roll_rear();
    let msh = p.sprung_mass() * p.sprung_cg_height();
    let gradient = msh / (ks - msh * GRAVITY) * GRAVITY;
    println!(
        "ay {:.3} m/s2: roll {:.4} deg, predicted {:.4} deg (error {:.2e}); suspension-only \
         gradient {:.2} deg/g",
        o.ay,
        o.roll.to_degrees(),
        pred.to_degrees(),
        err,
        gradient.to_degrees()
    );
    assert!(err.abs() < 0.01, "roll {} vs predicted {}", o.roll, pred);
}

/// Pitch under steady braking predicted from the pitch stiffnesses: the sprung mass's
/// moment m_s h (a_x cos theta - g sin theta) about the ground-level pitch axis carried as a
/// force pair F = -M / (2 L) by the springs (k_f, k_r), the unsprung masses' transfer through
/// the tyres, tyre deflections (F - m_u h_u a_x / (2 L)) / k_t.
fn predicted_pitch(p: &RefParams, ax: f64) -> f64 {
    let l = p.wheelbase();
    let h = p.sprung_cg_height();
    let ms = p.sprung_mass();
    let lon =
        (p.unsprung_mass_front() + p.unsprung_mass_rear()) * p.unsprung_cg_height() / (2.0 * l);
    let kt = p.tyre_vertical_stiffness();
    let mut th = 0.0f64;
    for _ in 0..100 {
        let f = -ms * h * (ax * th.cos() - GRAVITY * th.sin()) / (2.0 * l);
        let s = (f * (1.0 / p.spring_rate_front() + 1.0 / p.spring_rate_rear())
            + 2.0 * (f - lon * ax) / kt)
            / l;
        th = s.asin();
    }
    th
}

#[test]
fn braking_pitch_matches_pitch_stiffness() {
    let mut p = RefParams::escort();
    // aero off: drag and lift would add their own pitch moments
    for name in [
        "drag_coefficient",
        "lift_coefficient_front",
        "lift_coefficient_rear",
    ] {
        p.set_by_name(name, 0.0).unwrap();
    }
    let mut v = ReferenceVehicle::new(p);
    v.reset_straight(100.0 / 3.6, 0.0);
    let b = [40.0, 40.0, 40.0, 40.0];
    run(&mut v, 2.4, |_, _| input(0.0, b, [0.0; 4]));
    // the body still swings gently about its quasi-steady pitch (about 1.3 Hz): average pitch
    // and deceleration over two periods
    let (mut pitch, mut ax, mut n) = (0.0, 0.0, 0.0);
    run(&mut v, 1.6, |_, o| {
        pitch += o.pitch;
        ax += o.ax;
        n += 1.0;
        input(0.0, b, [0.0; 4])
    });
    let (pitch, ax) = (pitch / n, ax / n);
    assert!(ax < -3.0 && ax > -8.0, "ax {ax}");
    assert!(v.outputs().vx > 10.0);
    let pred = predicted_pitch(&p, ax);
    let err = (pitch - pred) / pred;
    println!(
        "ax {:.3} m/s2: pitch {:.4} deg, predicted {:.4} deg (error {:.2e})",
        ax,
        pitch.to_degrees(),
        pred.to_degrees(),
        err
    );
    assert!(pitch > 0.0, "nose down under braking");
    assert!(err.abs() < 0.01, "pitch {pitch} vs predicted {pred}");
}

/// RMS yaw-rate difference between the reference and Vehicle7 with the reference car's
/// nominal parameters ([`nominal_vehicle7`]), relative to the larger peak yaw rate, for one
/// 0.7 Hz sine period of steering-wheel amplitude `amp_deg` at 80 km/h (5 s); and the peak
/// lateral acceleration of the reference. `roll_mode`, `pitch_mode`: with the mapping's roll
/// and pitch modes (else Vehicle7's first-order load-transfer lag for that direction).
fn compare_with_vehicle7(amp_deg: f64, roll_mode: bool, pitch_mode: bool) -> (f64, f64) {
    let rp = RefParams::escort();
    let mut v = ReferenceVehicle::new(rp);
    let vx0 = 80.0 / 3.6;
    v.reset_straight(vx0, 0.0);
    let mut p = *nominal_vehicle7(&rp).params();
    if !roll_mode {
        p[crate::P::roll_frequency] = 0.0;
    }
    if !pitch_mode {
        p[crate::P::pitch_frequency] = 0.0;
    }
    let mut x = crate::vehicle::State::straight(&p, vx0);
    let (mut se, mut peak, mut peak_ay) = (0.0f64, 0.0f64, 0.0f64);
    let n = 5000;
    for k in 0..n {
        let t = k as f64 * H;
        let tt = t - 0.5;
        let swa = if tt > 0.0 && tt < 1.0 / 0.7 {
            amp_deg.to_radians() * (2.0 * std::f64::consts::PI * 0.7 * tt).sin()
        } else {
            0.0
        };
        let u = Input::<f64>::steer(swa);
        v.step(&u, H);
        x = crate::vehicle::step(&p, &x, &u, H);
        let o = v.outputs();
        se += (o.yaw_rate - x.yaw_rate).powi(2);
        peak = peak.max(o.yaw_rate.abs()).max(x.yaw_rate.abs());
        peak_ay = peak_ay.max(o.ay.abs());
    }
    ((se / n as f64).sqrt() / peak, peak_ay)
}

#[test]
fn agrees_with_vehicle7_at_low_ay_and_differs_near_the_limit() {
    // 20 deg: about 0.28 g. Differences there: relaxation lag, roll, camber, compliance;
    // with and without the pitch mode (the mapping's default has it).
    let (low, ay_low) = compare_with_vehicle7(20.0, true, true);
    let (low_no_pitch, _) = compare_with_vehicle7(20.0, true, false);
    // 150 deg: about 1.07 g, beyond the tyres' peak: the models part ways (less with the
    // roll mode, whose underdamped load transfer the first-order lag lacks). The roll mode's
    // effect is compared without the pitch mode: with it, the uncalibrated mapping spins out
    // in this sine where the reference recovers (about 30 %), a bifurcation rather than a
    // measure of either mode.
    let (high, ay_high) = compare_with_vehicle7(150.0, true, false);
    let (high_lag, _) = compare_with_vehicle7(150.0, false, false);
    let (high_pitch, _) = compare_with_vehicle7(150.0, true, true);
    println!(
        "rms yaw-rate difference / peak: {:.1} % ({:.1} % without the pitch mode) at peak ay \
         {:.2} m/s2, {:.1} % at {:.2} m/s2 ({:.1} % with the first-order lag, {:.1} % with \
         the pitch mode as well)",
        low * 100.0,
        low_no_pitch * 100.0,
        ay_low,
        high * 100.0,
        ay_high,
        high_lag * 100.0,
        high_pitch * 100.0
    );
    assert!(ay_low < 0.35 * GRAVITY && ay_high > 0.95 * GRAVITY);
    assert!(low < 0.05, "low-ay difference {low}");
    assert!(low_no_pitch < 0.05, "low-ay difference {low_no_pitch}");
    assert!(high > 0.05, "near-limit difference {high}");
    assert!(
        high_lag > 0.15,
        "near-limit difference, first-order lag {high_lag}"
    );
    assert!(high < 0.6 * high_lag, "{high} vs {high_lag}");
}

#[test]
fn brake_pressure_has_dead_time_and_lag() {
    let p = RefParams::escort();
    let mut v = ReferenceVehicle::new(p);
    v.reset_straight(20.0, 0.0);
    let b = [100.0, 0.0, 50.0, 0.0];
    let mut seen = Vec::new();
    run(&mut v, 0.2, |t, o| {
        seen.push((t, o.brake_pressure_actual));
        input(0.0, if t >= 0.05 - 1e-9 { b } else { [0.0; 4] }, [0.0; 4])
    });
    let at = |t: f64| {
        seen.iter()
            .find(|(ti, _)| (ti - t).abs() < 1e-6)
            .map(|(_, p)| *p)
            .unwrap()
    };
    // nothing before the command has waited out the 40 ms dead time
    assert_eq!(at(0.09)[0], 0.0);
    // one lag time constant (30 ms) later: 1 - 1/e of the command
    let p1 = at(0.09 + 0.03)[0];
    assert!((p1 / 100.0 - (1.0 - (-1.0f64).exp())).abs() < 0.02, "{p1}");
    assert!((at(0.09 + 0.03)[2] / 50.0 - p1 / 100.0).abs() < 1e-9);
    assert_eq!(at(0.15)[1], 0.0);
}

#[test]
fn mirrored_steering_gives_mirrored_motion() {
    let p = RefParams::escort();
    let mut l = ReferenceVehicle::new(p);
    let mut r = ReferenceVehicle::new(p);
    l.reset_straight(22.0, 0.0);
    r.reset_straight(22.0, 0.0);
    for k in 0..3000 {
        let swa = 1.5 * (k as f64 * H * 4.0).sin();
        let b = [10.0, 0.0, 0.0, 5.0];
        l.step(&input(swa, b, [0.0; 4]), H);
        r.step(&input(-swa, [b[1], b[0], b[3], b[2]], [0.0; 4]), H);
    }
    let (a, b) = (l.outputs(), r.outputs());
    assert!(a.yaw_rate.abs() > 0.1);
    assert!((a.yaw_rate + b.yaw_rate).abs() < 1e-12);
    assert!((a.vy + b.vy).abs() < 1e-12 && (a.ay + b.ay).abs() < 1e-12);
    assert!((a.roll + b.roll).abs() < 1e-12 && (a.pitch - b.pitch).abs() < 1e-12);
    assert!((a.fz[0] - b.fz[1]).abs() < 1e-8);
}

/// A 9 s sine-with-dwell-like run (0.7 Hz, 90 deg, dwell 0.5 s, some braking); yaw rates.
fn sine_dwell(integrator: Integrator, max_substep: f64) -> Vec<f64> {
    let p = RefParams::escort();
    let mut v = ReferenceVehicle::new(p);
    v.integrator = integrator;
    v.max_substep = max_substep;
    v.reset_straight(80.0 / 3.6, 0.0);
    let amp = 90f64.to_radians();
    let w = 2.0 * std::f64::consts::PI * 0.7;
    let mut out = Vec::with_capacity(9000);
    for k in 0..9000 {
        let t = k as f64 * H - 1.0;
        let swa = if t < 0.0 {
            0.0
        } else if t < 0.75 / 0.7 {
            amp * (w * t).sin()
        } else if t < 0.75 / 0.7 + 0.5 {
            -amp
        } else if t < 1.0 / 0.7 + 0.5 {
            amp * (w * (t - 0.5)).sin()
        } else {
            0.0
        };
        let b = if (2.0..3.0).contains(&t) {
            [30.0, 0.0, 0.0, 10.0]
        } else {
            [0.0; 4]
        };
        v.step(&input(swa, b, [0.0; 4]), H);
        out.push(v.state[idx::R]);
    }
    out
}

#[test]
fn halving_the_internal_step_changes_little() {
    let max_diff = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    let ab2 = sine_dwell(Integrator::Ab2, 0.5e-3);
    let ab2_half = sine_dwell(Integrator::Ab2, 0.25e-3);
    let heun = sine_dwell(Integrator::Heun, 0.5e-3);
    let rk4 = sine_dwell(Integrator::Rk4, 0.125e-3);
    let peak = ab2.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let (e1, e2) = (max_diff(&ab2, &rk4), max_diff(&ab2_half, &rk4));
    println!(
        "peak yaw rate {peak:.3} rad/s; AB2 error at 0.5 ms {e1:.2e}, at 0.25 ms {e2:.2e}; \
         Heun at 0.5 ms {:.2e}",
        max_diff(&heun, &rk4)
    );
    assert!(peak > 0.4);
    assert!(e1 < 1e-3, "{e1}");
    // second order: halving the step divides the error by about 4
    assert!(e2 < e1 / 3.0, "{e1} {e2}");
}

#[test]
fn save_restore_is_bit_identical() {
    // save in the middle of a braking manoeuvre, restore, continue: same trajectory
    let p = RefParams::escort();
    let mut v = ReferenceVehicle::new(p);
    v.reset_straight(25.0, 0.0);
    let u = |k: usize| {
        input(
            0.3 * (k as f64 * 0.01).sin(),
            [20.0, 5.0, 0.0, 8.0],
            [0.0; 4],
        )
    };
    for k in 0..500 {
        v.step(&u(k), H);
    }
    // the next steering angle is already set (as between fmi2SetReal and fmi2DoStep): the
    // saved memory is stale and must be recomputed after the restore
    v.hold_input(&u(500));
    let saved = v.save();
    assert!(saved.memory_stale);
    let text = toml::to_string(&saved).unwrap();
    let mut w = ReferenceVehicle::restore(&toml::from_str(&text).unwrap());
    for k in 500..1500 {
        v.step(&u(k), H);
        w.step(&u(k), H);
    }
    assert_eq!(v.state.map(f64::to_bits), w.state.map(f64::to_bits));
}

#[test]
fn full_formula_reduces_to_vehicle7s_and_has_the_published_stiffnesses() {
    use crate::tyre::{mf_core, mf_full, MfExtras, TyreConsts};
    let p = RefParams::escort();
    let (k, x) = TyreConsts::from_coefficients(&super::model::coefficients(&p));
    // with every extra coefficient zero the full formula is Vehicle7's: the same values (a
    // zero may come out with the other sign, as x + 0.0 is +0.0 for x = -0.0)
    let zero: MfExtras<f64> = x.map(|_| 0.0);
    for &(fz, a, kap) in &[
        (3000.0, 0.05, -0.02),
        (5200.0, -0.2, 0.1),
        (800.0, 0.0, -0.9),
    ] {
        let f = mf_full(&k, &zero, fz, a, kap, 0.0);
        let g = mf_core(&k, fz, a, kap);
        assert_eq!([f.fx, f.fy, f.mz], [g.fx, g.fy, g.mz]);
    }
    // slopes at Fz0 (central differences about the free-rolling point, shifts included):
    // Kx = PKX1 Fz0 = 108.2 kN, Ky = PKY1 Fz0 sin(2 atan(1 / PKY2)) = 85.0 kN/rad
    let fz0 = p.tyre_fz0();
    let e = 1e-6;
    let shx = p.phx1();
    let kx = (mf_full(&k, &x, fz0, 0.0, e - shx, 0.0).fx
        - mf_full(&k, &x, fz0, 0.0, -e - shx, 0.0).fx)
        / (2.0 * e);
    let shy = p.phy1();
    let ky = (mf_full(&k, &x, fz0, e - shy, 0.0, 0.0).fy
        - mf_full(&k, &x, fz0, -e - shy, 0.0, 0.0).fy)
        / (2.0 * e);
    let ky_pub = p.pky1() * fz0 * (2.0 * (1.0 / p.pky2()).atan()).sin();
    assert!((kx / (p.pkx1() * fz0) - 1.0).abs() < 0.01, "Kx {kx}");
    assert!((ky / ky_pub - 1.0).abs() < 0.01, "Ky {ky} vs {ky_pub}");
    // peak friction about PDX1 at Fz0 (braking)
    let peak = (1..400)
        .map(|i| {
            mf_full(&k, &x, fz0, 0.0, -(i as f64) * 0.0025, 0.0)
                .fx
                .abs()
        })
        .fold(0.0, f64::max);
    assert!((peak / (p.pdx1() * fz0) - 1.0).abs() < 0.01, "peak {peak}");
}

/// Steering, brake pressures and drive torques that change at every step: the AB2 memory
/// is carried across the steps (corrected for the new pressures and torques, recomputed from
/// its state terms for the new steering angle).
fn modulated(integrator: Integrator, max_substep: f64) -> (Vec<[f64; 3]>, bool) {
    let mut v = ReferenceVehicle::new(RefParams::escort());
    v.integrator = integrator;
    v.max_substep = max_substep;
    v.reset_straight(80.0 / 3.6, 0.0);
    let tau = 2.0 * std::f64::consts::PI;
    let mut out = Vec::with_capacity(4000);
    let mut carried = true;
    for k in 0..4000 {
        let t = k as f64 * H;
        let swa = 60f64.to_radians() * (tau * 0.8 * t).sin();
        let p = if t > 0.6 {
            20.0 + 15.0 * (tau * 3.0 * t).sin()
        } else {
            0.0
        };
        let td = 150.0 * (tau * 1.3 * t).sin();
        v.step(&input(swa, [p, 0.0, 0.0, 0.5 * p], [0.0, 0.0, td, td]), H);
        if k > 0 {
            carried &= v.memory.is_some();
        }
        let s = &v.state;
        out.push([s[idx::R], s[idx::PRESSURE], s[idx::OMEGA + 2]]);
    }
    (out, carried)
}

#[test]
fn multistep_memory_follows_steering_pressure_and_torque_changes() {
    let (ab2, carried) = modulated(Integrator::Ab2, 0.5e-3);
    let (rk4, _) = modulated(Integrator::Rk4, 0.125e-3);
    assert!(
        carried,
        "the memory should survive steering, pressure and torque changes"
    );
    let err = |j: usize| {
        ab2.iter()
            .zip(&rk4)
            .map(|(a, b)| (a[j] - b[j]).abs())
            .fold(0.0, f64::max)
    };
    let (e_r, e_p, e_w) = (err(0), err(1), err(2));
    println!("AB2 vs RK4: yaw rate {e_r:.2e} rad/s, pressure {e_p:.2e} bar, wheel {e_w:.2e} rad/s");
    assert!(ab2.iter().any(|x| x[1] > 20.0), "the brake was applied");
    assert!(e_r < 2e-5, "yaw rate {e_r}");
    assert!(e_p < 3e-3, "pressure {e_p}");
    assert!(e_w < 1e-3, "wheel speed {e_w}");
}

#[test]
fn substep_count_is_the_ceiling_with_slack() {
    use super::model::substep_count;
    let max = 0.5e-3;
    for (h, n) in [
        (1e-3, 2),
        (0.5e-3, 1),
        (0.5e-3 * (1.0 + 1e-12), 1),
        (0.5e-3 * (1.0 + 1e-5), 2),
        (1e-4, 1),
        (1.2e-3, 3),
        (1e-2, 20),
        (0.0, 1),
    ] {
        assert_eq!(substep_count(h, max), n, "h = {h}");
        let by_ceil = ((h / max) - 1e-9).ceil().max(1.0) as usize;
        assert_eq!(substep_count(h, max), by_ceil, "h = {h}");
    }
    assert_eq!(substep_count(1e-3, 1e-3 / 7.0), 7);
}

#[test]
fn outputs_between_steps_leave_the_trajectory_bit_identical() {
    // The outputs leave their state terms to the next step's first sub-step; a run that asks
    // for them after every step must follow the same trajectory, bit for bit, as one that
    // never does, also across a parameter change (which must drop the kept terms) and a
    // state written from outside (which must not use them).
    let run = |with_outputs: bool| {
        let mut v = ReferenceVehicle::new(RefParams::escort());
        v.reset_straight(25.0, 0.0);
        let mut seen = 0.0;
        for k in 0..1500 {
            let t = k as f64 * H;
            if k == 700 {
                let mut p = *v.params();
                let i = RefParams::index_of("pdx1").unwrap();
                p.v[i] *= 0.9;
                v.set_params(p);
            }
            if k == 1000 {
                v.state[idx::R] += 0.01;
            }
            // the steering held for 10 steps at a time: the kept derivative is reused in the
            // steps between the changes, the kept state terms finish the others
            let u = input(
                0.4 * (6.0 * (t * 100.0).floor() / 100.0).sin(),
                [15.0 * (t > 0.3) as u8 as f64, 0.0, 0.0, 5.0],
                [0.0; 4],
            );
            v.step(&u, H);
            if with_outputs {
                seen += v.outputs().ay;
            }
        }
        (v.state.map(f64::to_bits), seen)
    };
    let (plain, _) = run(false);
    let (observed, ay_sum) = run(true);
    assert!(ay_sum.abs() > 1.0, "the outputs were computed");
    assert_eq!(plain, observed);
}

#[test]
fn kept_state_terms_are_those_of_the_memory_state_with_many_sub_steps() {
    // 10 sub-steps per step (the step loop runs them in chunks of 8 and 2) and a steering
    // angle that changes every third step: the memory's derivative is then recomputed from
    // its kept state terms. A copy saved and restored before every step has none (it
    // recomputes them from the memory's state); both must follow the same trajectory to the
    // bit, so the kept terms are exactly those of the memory's state.
    let mut v = ReferenceVehicle::new(RefParams::escort());
    v.max_substep = H / 10.0;
    v.reset_straight(25.0, 0.0);
    let mut w = v.clone();
    let u = |k: usize| {
        let swa = 0.4 * ((k / 3) as f64 * 0.02).sin();
        input(
            swa,
            [15.0 * (k as f64 * 0.003).sin().max(0.0), 0.0, 0.0, 4.0],
            [30.0, 30.0, 0.0, 0.0],
        )
    };
    let mut stale_seen = 0;
    for k in 0..1500 {
        v.step(&u(k), H);
        w = ReferenceVehicle::restore(&w.save());
        w.hold_input(&u(k));
        stale_seen += usize::from(w.save().memory_stale);
        w.step(&u(k), H);
        assert_eq!(
            v.state.map(f64::to_bits),
            w.state.map(f64::to_bits),
            "step {k}"
        );
    }
    assert!(
        stale_seen > 400,
        "the steering changed in {stale_seen} steps"
    );
}
