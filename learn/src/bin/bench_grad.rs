//! Cost of the calibration gradient per model step (BENCHMARKS.md, "Calibration gradients"):
//! the loss gradient of one window by dual numbers carried through the roll-out (what
//! `learn::rollout` does, for several chunk sizes), against the per-step Jacobians
//! (`dynamics::step_jacobian` + `step_param_jacobian`) with the forward sensitivity
//! recursion S_{j+1} = A_j S_j + B_j (what an adjoint needs too, per step).
//!
//! Run: `cargo run --release -p learn --bin bench_grad [-- REPEATS]`. The window is 250 steps
//! of a Vehicle7 trace of a 90 deg, 0.7 Hz sine at 80 km/h with a brake pulse; the free
//! parameters are those of the default config's last stage. Reports CPU time of the thread.

use std::hint::black_box;

use dynamics::{step, step_jacobian, step_param_jacobian, Input, State, NX};
use learn::config::Config;
use learn::data::{spreads, Trace, NOBS};
use learn::rollout::{window_gradient_chunked, LossSpec, Window};

fn thread_cpu_time() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map_or_else(
            || {
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0.0, |d| d.as_secs_f64())
            },
            |ns| ns * 1e-9,
        )
}

fn main() {
    let repeats: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let start = learn::start::reference_vehicle();
    let p = *start.params();
    let h = 1e-3;
    let n = 3000;
    let inputs: Vec<Input<f64>> = (0..n)
        .map(|k| {
            let t = k as f64 * h;
            let swa = 90f64.to_radians() * (2.0 * std::f64::consts::PI * 0.7 * t).sin();
            let b = if (1.0..1.5).contains(&t) { 40.0 } else { 0.0 };
            Input {
                steering_wheel_angle: swa,
                brake_pressure: [b, 0.0, 0.0, 0.0],
                drive_torque: [0.0; 4],
            }
        })
        .collect();
    let mut x = State::straight(&p, 80.0 / 3.6);
    let mut obs = Vec::with_capacity(n);
    for k in 0..n {
        if k > 0 {
            x = step(&p, &x, &inputs[k - 1], h);
        }
        let y = dynamics::outputs(&p, &x, &inputs[k.saturating_sub(1)]);
        let w = y.wheel_speed;
        obs.push([
            y.yaw_rate,
            y.vx * 1.001,
            y.vy,
            y.beta,
            y.ax,
            y.ay,
            w[0],
            w[1],
            w[2],
            w[3],
        ]);
    }
    let trace = Trace {
        name: "bench".into(),
        dt: h,
        inputs,
        obs,
        pressure_actual: None,
        has_wheel_speeds: true,
    };
    let cfg = Config::default();
    let free = cfg.free_in(cfg.stages.last().expect("a stage"));
    let spec = LossSpec {
        weights: cfg.weights().expect("weights"),
        spread: spreads(std::slice::from_ref(&trace)),
    };
    let w = Window {
        trace: 0,
        start: 800,
        len: 250,
    };
    // each round repeats the roll-out for at least 0.5 s of CPU time (the thread's CPU clock
    // advances in scheduler ticks); the best round counts
    let per_step = |f: &dyn Fn()| {
        let mut best = f64::INFINITY;
        for _ in 0..repeats {
            let c0 = thread_cpu_time();
            let mut calls = 0usize;
            while thread_cpu_time() - c0 < 0.5 {
                f();
                calls += 1;
            }
            best = best.min((thread_cpu_time() - c0) / calls as f64);
        }
        best / w.len as f64 * 1e6
    };
    println!(
        "gradient of one {}-step window, {} free parameters, best of {repeats} (CPU us per step):",
        w.len,
        free.len()
    );
    macro_rules! duals {
        ($($n:literal),*) => {$(
            let us = per_step(&|| {
                black_box(window_gradient_chunked::<$n>(&p, &free, &trace, &w, &spec));
            });
            println!("  duals through the roll-out, chunks of {:2}: {us:8.1}", $n);
        )*};
    }
    duals!(1, 4, 8, 16);
    let no_accel = LossSpec {
        weights: {
            let mut w = spec.weights;
            w[4] = 0.0;
            w[5] = 0.0;
            w
        },
        ..spec
    };
    let us = per_step(&|| {
        black_box(window_gradient_chunked::<8>(
            &p, &free, &trace, &w, &no_accel,
        ));
    });
    println!("  the same, chunks of 8, without ax, ay:   {us:8.1}");
    let us = per_step(&|| {
        // per-step Jacobians and S = A S + B (the loss's own derivative left out: a lower
        // bound of this method's cost)
        let mut x = learn::rollout::initial_state(&p, &trace, w.start);
        let mut s = vec![[0.0; NX]; free.len()];
        for j in 0..w.len {
            let u = trace.inputs[w.start + j];
            let jac = step_jacobian(&p, &x, &u, h);
            let (_, b) = step_param_jacobian(&p, &x, &u, h, &free);
            for (sk, bk) in s.iter_mut().zip(&b) {
                let prev = *sk;
                for r in 0..NX {
                    sk[r] = bk[r]
                        + prev
                            .iter()
                            .enumerate()
                            .map(|(c, v)| jac.dx[(r, c)] * v)
                            .sum::<f64>();
                }
            }
            x = jac.next;
        }
        black_box(&s);
    });
    println!("  per-step Jacobians + forward recursion:  {us:8.1}");
    let us = per_step(&|| {
        let mut x = learn::rollout::initial_state(&p, &trace, w.start);
        for j in 0..w.len {
            x = step(&p, &x, &trace.inputs[w.start + j], h);
        }
        black_box(x);
    });
    println!("  f64 roll-out alone:                      {us:8.2}");
    let _ = NOBS;
}
