//! Benchmark of the reference vehicle (issue 6): real-time factor at a 1 ms communication
//! step on one core (internal sub-steps of 0.5 ms), for each integrator.
//!
//! Run: `taskset -c 1 cargo run --release -p dynamics --bin bench_reference` (optional
//! arguments: repetitions of a 9 s run per round, default 20; a filter, only the
//! configurations whose name contains it, e.g. `-- 20 AB2`; rounds, default 7: each
//! configuration is measured once per round, the configurations interleaved, so that a
//! disturbed minute of a shared machine spreads over all of them).
//!
//! The run: a 9 s FMVSS 126-like sine with dwell at 80 km/h (100 deg) with ESC-like braking,
//! so every code path runs (the steering changes in about a fifth of the steps, each of which
//! recomputes the AB2 memory's derivative from its kept state terms, about a third of an
//! evaluation); and the worst case, every input changing at every step; each also with the
//! outputs computed after every step, as the FMU's doStep does (they leave their state terms
//! and derivative to the next step's first sub-step). Reports the thread's CPU time per step
//! (Linux schedstat) of the least disturbed and of the median round, and the wall time of the
//! fastest single 9 s run without its reset; real-time factors are 1 ms over each. Results go
//! to BENCHMARKS.md by hand.

use std::hint::black_box;
use std::time::Instant;

use dynamics::lanes::backend_name;
use dynamics::reference::{Integrator, RefOutputs, RefParams, ReferenceVehicle};
use dynamics::Input;

/// Steering and braking of the benchmark run at time `t`.
fn input_at(t: f64) -> Input<f64> {
    let f = 0.7;
    let amp = 100f64.to_radians();
    let w = 2.0 * std::f64::consts::PI * f;
    let tt = t - 0.5;
    let swa = if tt < 0.0 {
        0.0
    } else if tt < 0.75 / f {
        amp * (w * tt).sin()
    } else if tt < 0.75 / f + 0.5 {
        -amp
    } else if tt < 1.0 / f + 0.5 {
        amp * (w * (tt - 0.5)).sin()
    } else {
        0.0
    };
    let b = if (1.0..2.5).contains(&t) { 20.0 } else { 0.0 };
    Input {
        steering_wheel_angle: swa,
        brake_pressure: [b, 0.0, 0.0, b * 0.5],
        drive_torque: [0.0; 4],
    }
}

/// The worst case for the multistep scheme: every input changes at every step (steering
/// weave, ESC-like pressure modulation, drive torque), so every step recomputes the AB2
/// memory for the new steering angle.
fn busy_input_at(t: f64) -> Input<f64> {
    let tau = 2.0 * std::f64::consts::PI;
    let swa = 90f64.to_radians() * (tau * 0.5 * t).sin();
    let p = 20.0 + 15.0 * (tau * 3.0 * t).sin();
    let td = 100.0 * (tau * 1.3 * t).sin();
    Input {
        steering_wheel_angle: swa,
        brake_pressure: [p, 0.0, 0.0, 0.5 * p],
        drive_torque: [0.0, 0.0, td, td],
    }
}

/// CPU time of this thread \[s\] from /proc/thread-self/schedstat (Linux); `None` elsewhere.
fn thread_cpu_time() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// Per 1 ms step, over `reps` runs of 9 s: CPU time (wall time where the OS gives none), and
/// the wall time of the fastest single run (the least disturbed one on a shared machine; wall
/// time because this VM's CPU-time accounting moves in 4 ms ticks, too coarse for one run).
/// `outputs`: also compute the outputs after every step, as the FMU's doStep does.
fn measure(integrator: Integrator, busy: bool, outputs: bool, reps: usize) -> [f64; 2] {
    let h = 1e-3;
    let n = 9000;
    let input = if busy { busy_input_at } else { input_at };
    let inputs: Vec<Input<f64>> = (0..n).map(|k| input(k as f64 * h)).collect();
    let mut v = ReferenceVehicle::new(RefParams::escort());
    v.integrator = integrator;
    // warm-up
    v.reset_straight(80.0 / 3.6, 0.0);
    for u in inputs.iter().take(1000) {
        v.step(u, h);
    }
    let c0 = thread_cpu_time();
    let t0 = Instant::now();
    let mut best = f64::INFINITY;
    let mut out = RefOutputs::default();
    for _ in 0..reps {
        v.reset_straight(80.0 / 3.6, 0.0);
        let w0 = Instant::now();
        for u in &inputs {
            v.step(black_box(u), h);
            if outputs {
                // as the FMU's doStep: into the record the getters read
                v.outputs_into(&mut out);
                black_box(&out);
            }
        }
        black_box(v.state);
        best = best.min(w0.elapsed().as_secs_f64());
    }
    let wall = t0.elapsed().as_secs_f64();
    let cpu = match (c0, thread_cpu_time()) {
        (Some(a), Some(b)) => b - a,
        _ => wall,
    };
    let steps = (reps * n) as f64;
    [cpu / steps, best / n as f64]
}

fn main() {
    let arg = |i: usize| std::env::args().nth(i);
    let reps: usize = arg(1).and_then(|s| s.parse().ok()).unwrap_or(20);
    // optional second argument: run only the configurations whose name contains it
    let only = arg(2).unwrap_or_default();
    // optional third argument: rounds (each configuration measured once per round, the
    // configurations interleaved, so that a disturbed minute of a shared machine spreads
    // over all of them)
    let rounds: usize = arg(3).and_then(|s| s.parse().ok()).unwrap_or(7).max(1);
    println!(
        "reference plant, 1 ms communication step, sub-steps <= 0.5 ms; {rounds} rounds of \
         {reps} x 9 s; lanes: {}",
        backend_name()
    );
    println!(
        "per 1 ms step [us]: CPU time of the least disturbed round and the median round, \
         fastest single 9 s run; real-time factor = 1 ms / time per step"
    );
    println!(
        "{:<26} {:>8} {:>8} {:>8} {:>9} {:>9} {:>9}",
        "configuration", "cpu min", "cpu med", "best run", "RT x min", "RT x med", "RT x best"
    );
    let configs = [
        ("AB2 (default)", Integrator::Ab2, false, false),
        ("AB2, + outputs (FMU step)", Integrator::Ab2, false, true),
        ("AB2, steering every step", Integrator::Ab2, true, false),
        ("AB2, every step + outputs", Integrator::Ab2, true, true),
        ("Heun", Integrator::Heun, false, false),
    ];
    let chosen: Vec<_> = configs
        .iter()
        .filter(|(name, ..)| name.contains(only.as_str()))
        .collect();
    // per configuration: CPU time per step of each round, fastest single run
    let mut cpu = vec![Vec::new(); chosen.len()];
    let mut best = vec![f64::INFINITY; chosen.len()];
    for _ in 0..rounds {
        for (i, (_, integrator, busy, outputs)) in chosen.iter().enumerate() {
            let [c, b] = measure(*integrator, *busy, *outputs, reps);
            cpu[i].push(c);
            best[i] = best[i].min(b);
        }
    }
    for (i, (name, ..)) in chosen.iter().enumerate() {
        let c = &mut cpu[i];
        c.sort_by(f64::total_cmp);
        let (min, med) = (c[0], c[c.len() / 2]);
        println!(
            "{:<26} {:>8.3} {:>8.3} {:>8.3} {:>9.0} {:>9.0} {:>9.0}",
            name,
            min * 1e6,
            med * 1e6,
            best[i] * 1e6,
            1e-3 / min,
            1e-3 / med,
            1e-3 / best[i]
        );
    }
}
