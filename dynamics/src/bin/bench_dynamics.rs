//! Benchmark of the Vehicle7 model: f64 step time (steps/s on one core) and the time of the
//! exact state+input Jacobian of one step, plus the parameter Jacobian for the free parameters.
//!
//! Run: `taskset -c 1 cargo run --release -p dynamics --bin bench_dynamics` (optionally
//! `-- <seconds>` of simulated time per repetition, default 9). Results go to BENCHMARKS.md by
//! hand. Besides wall-clock time it reports the thread's CPU time (Linux schedstat), which is
//! the better number on a machine shared with other builds.

use std::hint::black_box;
use std::time::Instant;

use dynamics::{
    step, step_jacobian, step_param_jacobian, BrakeJacobian, Input, ParameterSet, State,
};

/// A 9 s sine-with-dwell like input with some ESC-style braking, so every code path runs.
fn input_at(t: f64) -> Input<f64> {
    let f = 0.7;
    let amp = 100f64.to_radians();
    let swa = if t < 0.5 {
        0.0
    } else {
        let tt = t - 0.5;
        let period = 1.0 / f;
        if tt < 0.75 * period {
            amp * (2.0 * std::f64::consts::PI * f * tt).sin()
        } else if tt < 0.75 * period + 0.5 {
            -amp
        } else if tt < period + 0.5 {
            amp * (2.0 * std::f64::consts::PI * f * (tt - 0.5)).sin()
        } else {
            0.0
        }
    };
    let b = if (1.0..2.5).contains(&t) { 20.0 } else { 0.0 };
    Input {
        steering_wheel_angle: swa,
        brake_pressure: [b, 0.0, 0.0, b * 0.5],
        drive_torque: [0.0; 4],
    }
}

/// CPU time of this thread \[s\] from /proc/thread-self/schedstat (Linux), robust against other
/// processes taking turns on the core; `None` elsewhere.
fn thread_cpu_time() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// Best wall time and mean CPU time per call of `f` at the `picks` points over `reps`
/// repetitions \[s\].
fn per_point(reps: usize, picks: &[usize], mut f: impl FnMut(usize)) -> (f64, f64) {
    let mut best = f64::INFINITY;
    let (_, cpu) = timed(|| {
        for _ in 0..reps {
            let (wall, _) = timed(|| picks.iter().for_each(|&k| f(k)));
            best = best.min(wall / picks.len() as f64);
        }
    });
    (best, cpu / (reps * picks.len()) as f64)
}

/// Wall-clock and CPU seconds of `f`.
fn timed(f: impl FnOnce()) -> (f64, f64) {
    let c0 = thread_cpu_time();
    let t0 = Instant::now();
    f();
    let wall = t0.elapsed().as_secs_f64();
    let cpu = match (c0, thread_cpu_time()) {
        (Some(a), Some(b)) => b - a,
        _ => wall,
    };
    (wall, cpu)
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

fn main() {
    let sim_time: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(9.0);
    println!(
        "bench_dynamics: Vehicle7 ({} states), default scheme (Heun), h = 1 ms, one thread; CPU: {}",
        dynamics::NX,
        cpu_model()
    );
    let set = ParameterSet::bmw_320i();
    println!("-- default set (tyre relaxation off)");
    bench(&set, sim_time);
    // the lagged slips live (names looked up, so this file also builds against a tree
    // without them, for before/after runs)
    let mut relaxed = set.clone();
    let front = relaxed.set_by_name("relaxation_length_front", 0.5);
    let rear = relaxed.set_by_name("relaxation_length_rear", 0.35);
    if front.is_ok() && rear.is_ok() {
        println!("-- tyre relaxation on (0.5 m front, 0.35 m rear)");
        bench(&relaxed, sim_time);
    }
}

fn bench(set: &ParameterSet, sim_time: f64) {
    let h = dynamics::DEFAULT_STEP;
    let n = (sim_time / h).round() as usize;
    let p = *set.params();
    let inputs: Vec<Input<f64>> = (0..n).map(|k| input_at(k as f64 * h)).collect();
    let x0 = State::straight(&p, 80.0 / 3.6);

    // ---- f64 steps (CPU time over all repetitions: schedstat may tick at only 4 ms)
    let reps = 40;
    let mut best = f64::INFINITY;
    let mut x = x0;
    let (_, cpu) = timed(|| {
        for _ in 0..reps {
            let (wall, _) = timed(|| {
                x = x0;
                for u in &inputs {
                    x = step(black_box(&p), black_box(&x), black_box(u), h);
                }
            });
            best = best.min(wall / n as f64);
        }
    });
    let cpu_step = cpu / (reps * n) as f64;
    assert!(x.vx.is_finite());
    println!(
        "f64 step:             {:8.1} ns/step wall (best), {:8.1} ns/step CPU (mean)  ({:.2} M steps/s; {reps} x {n} steps)",
        best * 1e9,
        cpu_step * 1e9,
        1e-6 / best.max(cpu_step)
    );

    // ---- state+input Jacobian at states along the trajectory
    let mut states = Vec::with_capacity(n);
    let mut x = x0;
    for u in &inputs {
        states.push(x);
        x = step(&p, &x, u, h);
    }
    let stride = 7;
    let picks: Vec<usize> = (0..n).step_by(stride).collect();
    let jreps = 8;
    let (best_j, cpu_j) = per_point(jreps, &picks, |k| {
        let j = step_jacobian(
            black_box(&p),
            black_box(&states[k]),
            black_box(&inputs[k]),
            h,
        );
        black_box(&j);
    });
    println!(
        "state+input Jacobian: {:8.2} us/step wall (best), {:8.2} us/step CPU (mean)  ({nx} x ({nx} + {nu}), {} points)",
        best_j * 1e6,
        cpu_j * 1e6,
        picks.len(),
        nx = dynamics::NX,
        nu = dynamics::NU,
    );

    // ---- the safety filter's state + brake-pressure Jacobian
    let bj = BrakeJacobian::new(&p);
    let (best_b, cpu_b) = per_point(jreps, &picks, |k| {
        let j = bj.step(black_box(&states[k]), black_box(&inputs[k]), h);
        black_box(&j);
    });
    println!(
        "BrakeJacobian:        {:8.2} us/step wall (best), {:8.2} us/step CPU (mean)  (state + 4 pressures)",
        best_b * 1e6,
        cpu_b * 1e6,
    );

    // ---- parameter Jacobian (all free parameters)
    let free = set.free_indices();
    let picks: Vec<usize> = (0..n).step_by(stride * 10).collect();
    let (wall, cpu) = timed(|| {
        for &k in &picks {
            let j = step_param_jacobian(
                black_box(&p),
                black_box(&states[k]),
                black_box(&inputs[k]),
                h,
                &free,
            );
            black_box(&j);
        }
    });
    println!(
        "parameter Jacobian:   {:8.2} us/step wall, {:8.2} us/step CPU  ({} x {} free parameters)",
        wall / picks.len() as f64 * 1e6,
        cpu / picks.len() as f64 * 1e6,
        dynamics::NX,
        free.len()
    );
}
