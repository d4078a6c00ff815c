//! Time per invocation of the safety filter at its default settings but a horizon of 16
//! intervals (the automatic one for this set's 40 ms dead time would be 14; 16 is the horizon
//! of the calibrated set's 54 ms, which the FMU predicts with), both modes.
//!
//! `cargo run --release -p control --bin bench_safety_filter [-- ROUNDS [gradient|qp|both [braked|bare [fixed|bb]]]]`
//! (default 3 rounds, both modes, the braked plant, the default step rule; a mode alone for
//! profiling; `fixed` / `bb`: the gradient mode's step rule, `StepRule`)
//!
//! A closed loop on Vehicle7 (the nominal reference-vehicle parameters, as the FMU's default
//! parameter file) with, by default, the brake line of those parameters in front of its brake
//! input (`dynamics::step_substeps_braked`: the reference plant's 40 ms dead time and 30 ms
//! lag), the same line the filter predicts with; `bare`: Vehicle7 without it (the bench
//! before 2026-12-18 evening: the filter then predicts hydraulics the plant lacks, brakes
//! too hard, and in the gradient mode the car fell below `min_speed` at 4.3 s). A 100 deg
//! sine with dwell at 80 km/h (0.7 Hz, 500 ms dwell, from 1 s), the target yaw rate of
//! `control::target`, and as the AI the baseline ESC (with the same car's brake data) with
//! its left and right wheels swapped (a wrong-direction yaw moment); the filter runs every
//! 5 ms and its output brakes the plant; 9 s, 1800 invocations. Every active invocation (not
//! passive below `min_speed`) is timed (wall clock, `Instant`); per mode and round the median,
//! p90, p99 and max are printed, the mean CPU time of an invocation (the thread's schedstat,
//! robust against other processes on the core; it includes two reads of that file), the mean
//! iterations, the invocations per status and the lowest speed, and a digest of the run's
//! results (FNV-1a over the bits of every invocation's output and the plant's last state):
//! two builds whose digests agree computed the same closed loop bit for bit.
//! Rounds alternate the modes, so both see the same machine load.

use std::time::Instant;

use control::baseline::{Baseline, BaselineInput, BaselineParams, BrakeModel};
use control::fault::Fault;
use control::safety_filter::{Config, FilterInput, Mode, SafetyFilter, Status, StepRule};
use control::target::{TargetParams, TargetYawRate};
use dynamics::reference::{model::nominal_vehicle7, RefParams};
use dynamics::{outputs, step_substeps_braked, BrakeLine, Input, Measurement, State};

/// The horizon of every run \[intervals of 5 ms\].
const HORIZON: usize = 16;

fn steering(t: f64) -> f64 {
    let a = 100f64.to_radians();
    let f = 0.7;
    let t1 = 1.0;
    let q3 = t1 + 0.75 / f; // the third quarter-period ends at the dwell
    if t < t1 {
        0.0
    } else if t < q3 {
        a * (2.0 * std::f64::consts::PI * f * (t - t1)).sin()
    } else if t < q3 + 0.5 {
        -a
    } else if t < q3 + 0.5 + 0.25 / f {
        -a * (2.0 * std::f64::consts::PI * f * (t - q3 - 0.5)).cos()
    } else {
        0.0
    }
}

/// CPU time of this thread \[s\] from /proc/thread-self/schedstat (Linux): what the
/// invocations cost when other processes take turns on the core; `None` elsewhere.
fn thread_cpu_time() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

struct Stats {
    /// Wall time of each active (not passive) invocation.
    times_us: Vec<f64>,
    /// CPU time of the active invocations, summed \[s\].
    cpu: f64,
    status: [usize; 3],
    iterations: u64,
    /// The lowest vx of the run [m/s].
    min_vx: f64,
    /// FNV-1a 64 over the bits of every output (pressures, intervention, cost, slip,
    /// iterations, status) and of the plant's state at the end.
    digest: u64,
}

/// FNV-1a 64 of `words` continued from `h`.
fn fnv1a(mut h: u64, words: impl IntoIterator<Item = u64>) -> u64 {
    for w in words {
        for b in w.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

fn run(mode: Mode, braked: bool, rule: StepRule) -> Stats {
    let set = nominal_vehicle7(&RefParams::default());
    let p = *set.params();
    let mut f = SafetyFilter::new(
        Config {
            mode,
            step_rule: rule,
            horizon: HORIZON,
            ..Config::default()
        },
        &set,
    )
    .expect("default settings are valid");
    let mut ai = Baseline::new(BaselineParams::default(), BrakeModel::from_params(&p));
    let mut target = TargetYawRate::new(TargetParams::for_vehicle(&p));
    let mut x = State::straight(&p, 80.0 / 3.6);
    // the plant's brake line: the parameter set's (off for `bare`)
    let mut line = BrakeLine::from_params(&p, 1e-3);
    if !braked {
        line = BrakeLine::new(dynamics::BrakeCoefficients::new(0.0, 0.0, 1e-3));
    }
    let mut cmd = [0.0; 4];
    let mut st = Stats {
        times_us: Vec::with_capacity(1800),
        status: [0; 3],
        iterations: 0,
        cpu: 0.0,
        min_vx: f64::INFINITY,
        digest: 0xcbf2_9ce4_8422_2325,
    };
    for n in 0..9000 {
        let t = n as f64 * 1e-3;
        let swa = steering(t);
        let u = Input {
            steering_wheel_angle: swa,
            brake_pressure: cmd,
            drive_torque: [0.0; 4],
        };
        // the plant's outputs with the pressures at its wheels
        let o = outputs(
            &p,
            &x,
            &Input {
                brake_pressure: if braked { line.pressure() } else { cmd },
                ..u
            },
        );
        st.min_vx = st.min_vx.min(o.vx);
        let r_tar = target.step(swa, o.vx, 1e-3);
        let b = ai.step(
            &BaselineInput {
                yaw_rate: o.yaw_rate,
                yaw_rate_target: r_tar,
                vx: o.vx,
                ay: o.ay,
            },
            1e-3,
        );
        let faulty = Fault::SwapLeftRight.apply(b);
        if n % 5 == 0 {
            let inp = FilterInput {
                measurement: Measurement::from(&o),
                steering_wheel_angle: swa,
                yaw_rate_target: r_tar,
                ai_pressure: faulty,
            };
            let c0 = thread_cpu_time();
            let t0 = Instant::now();
            let out = f.step(t, &inp);
            let dt = t0.elapsed().as_secs_f64() * 1e6;
            let cpu = match (c0, thread_cpu_time()) {
                (Some(a), Some(b)) => b - a,
                _ => dt * 1e-6,
            };
            if out.status != Status::Passive {
                st.times_us.push(dt);
                st.cpu += cpu;
            }
            st.digest = fnv1a(
                st.digest,
                out.pressure
                    .iter()
                    .chain(&[out.intervention, out.cost, out.max_slip])
                    .map(|v| v.to_bits())
                    .chain([u64::from(out.iterations), out.status.code() as u64]),
            );
            st.status[out.status.code() as usize] += 1;
            st.iterations += out.iterations as u64;
            cmd = out.pressure;
            if out.status == Status::Fallback {
                eprintln!("fallback at t = {t:.3} s");
            }
        }
        x = step_substeps_braked(
            &p,
            &x,
            &Input {
                brake_pressure: cmd,
                ..u
            },
            &mut line,
            1e-3,
            1e-3,
        );
    }
    st.digest = fnv1a(st.digest, x.to_array().map(f64::to_bits));
    st
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i]
}

fn main() {
    let rounds: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse().expect("ROUNDS is a number"))
        .unwrap_or(3);
    let modes: Vec<Mode> = match std::env::args().nth(2).as_deref() {
        None => vec![Mode::Gradient, Mode::Qp],
        Some("gradient") => vec![Mode::Gradient],
        Some("qp") => vec![Mode::Qp],
        Some("both") => vec![Mode::Gradient, Mode::Qp],
        Some(m) => panic!("mode '{m}': expected gradient, qp or both"),
    };
    let braked = match std::env::args().nth(3).as_deref() {
        None | Some("braked") => true,
        Some("bare") => false,
        Some(m) => panic!("plant '{m}': expected braked or bare"),
    };
    let rule = match std::env::args().nth(4).as_deref() {
        None => Config::default().step_rule,
        Some("fixed") => StepRule::Fixed,
        Some("bb") => StepRule::BarzilaiBorwein,
        Some(m) => panic!("step rule '{m}': expected fixed or bb"),
    };
    let c = Config::default();
    println!("step rule: {rule:?}");
    println!(
        "defaults but the horizon: horizon {HORIZON} x {} ms ({} Heun sub-steps), {} gradient iterations, alpha {}, QP max {} iterations",
        c.interval * 1e3,
        c.substeps,
        c.iterations,
        c.step_size,
        c.qp.max_iterations
    );
    println!(
        "plant: Vehicle7 {}",
        if braked {
            "with the parameter set's brake line (braked)"
        } else {
            "without a brake line (bare)"
        }
    );
    println!(
        "mode      round  active  median_us  p90_us  p99_us  max_us  cpu_mean_us  iter  (ok/fallback/passive)  min_vx  digest"
    );
    for round in 0..rounds {
        for &mode in &modes {
            let st = run(mode, braked, rule);
            let mut act = st.times_us.clone();
            act.sort_by(f64::total_cmp);
            let active = act.len();
            println!(
                "{:<9} {:>5}  {:>6}  {:>9.1}  {:>6.1}  {:>6.1}  {:>6.1}  {:>11.1}  {:>4.1}  ({}/{}/{})  {:.1}  {:016x}",
                format!("{mode:?}"),
                round,
                active,
                quantile(&act, 0.5),
                quantile(&act, 0.9),
                quantile(&act, 0.99),
                act[act.len() - 1],
                st.cpu / active.max(1) as f64 * 1e6,
                st.iterations as f64 / (st.status[0] + st.status[1] + st.status[2]) as f64,
                st.status[0],
                st.status[1],
                st.status[2],
                st.min_vx,
                st.digest
            );
        }
    }
}
