//! The master's own benchmark (issue 17): the cost of recording and of the parallel Jacobi
//! scheme, in process, on this machine.
//!
//! ```text
//! cargo run --release -p master --example bench_master -- [record] [loop] [jacobi]
//!     [--rounds N] [--busy-us US]
//! ```
//!
//! - `record`: the recorders alone: 20 000 rows of 30 channels (three instances of ten)
//!   to CSV and MCAP, CSV only, MCAP only; ns per row.
//! - `loop`: the FMVSS 126 closed loop of three FMUs (`scenarios/fmvss126_baseline.toml`
//!   on dist/*.fmu: driver, baseline ESC, plant7), 30 recorded channels, with CSV
//!   and MCAP on and with both off. Per-step cost = (wall(21 s) - wall(1 s)) / 20 000 steps of
//!   `sim::run` (loading and extraction excluded), which removes instantiation and set-up.
//! - `jacobi`: the parallel Jacobi scheme against serial stepping: two instances of the C
//!   test FMU (tests/c_fmu/model.c) that spin `--busy-us` (default 100) of CPU time per doStep,
//!   connected both ways, with `--threads 1`, `--threads 2` and the default (automatic);
//!   then the closed loop above as Jacobi (recording off) with the same three settings.
//!
//! - `once STOP on|off`: the closed loop above once to STOP seconds, recording on or off,
//!   printing nothing: for counting instructions per thread, e.g.
//!   `valgrind --tool=callgrind --separate-threads=yes target/release/examples/bench_master
//!   once 21 on` (the loop's thread and the recording thread in files of their own; per
//!   step: the difference of STOP 21 and STOP 1 over 20 000 steps).
//!
//! Every configuration runs `--rounds` times (default 7), configurations interleaved so
//! that a disturbed minute of a shared machine hits all of them; printed: the least
//! disturbed round (min) and the median. dist/*.fmu: `cargo run --release -p packaging`.

#[path = "../tests/c_fmu/mod.rs"]
mod c_fmu;

use std::path::{Path, PathBuf};
use std::time::Instant;

use master::record::{CsvRecorder, McapRecorder, Recorders};
use master::sim::{self, RunOptions, Status};
use master::system::{self, LoadOptions, Scheme, System, VarRef};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

/// CPU time of the whole process so far (every thread), in seconds.
fn cpu_time() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec it is given.
    let r = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    assert_eq!(r, 0, "clock_gettime");
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Minimum and median.
fn stats(v: &[f64]) -> (f64, f64) {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    (s[0], s[s.len() / 2])
}

/// A signal value with the digits of a simulation output (not a short decimal).
fn value(row: usize, ch: usize) -> f64 {
    let t = row as f64 * 1e-3;
    (t * (1.0 + ch as f64 * 0.37)).sin() * (10.0 + ch as f64) + 1e-3 * ch as f64
}

const CHANNELS: usize = 30;
const ROWS: usize = 20_000;

/// One recorder round: ns per row for (csv, mcap).
fn record_round(dir: &Path, csv: bool, mcap: bool) -> f64 {
    let names: Vec<String> = (0..CHANNELS)
        .map(|c| format!("inst{}.signal_{c}", c / 10))
        .collect();
    let groups: Vec<master::record::ChannelGroup> = (0..3)
        .map(|g| {
            let vars = (0..10)
                .map(|k| {
                    let c = g * 10 + k;
                    (format!("signal_{c}"), Some("m/s".to_string()), c)
                })
                .collect();
            (format!("inst{g}"), format!("model{g}"), vars)
        })
        .collect();
    let rows: Vec<Vec<f64>> = (0..ROWS)
        .map(|r| (0..CHANNELS).map(|c| value(r, c)).collect())
        .collect();
    let c = csv.then(|| CsvRecorder::create(&dir.join("r.csv"), &names).expect("csv"));
    let m = mcap.then(|| McapRecorder::create(&dir.join("r.mcap"), &groups).expect("mcap"));
    let mut rec = Recorders::new(c, m, CHANNELS);
    let t0 = Instant::now();
    for (r, row) in rows.iter().enumerate() {
        rec.row(r as f64 * 1e-3, row).expect("row");
    }
    let dt = t0.elapsed().as_secs_f64();
    rec.finish().expect("finish");
    dt / ROWS as f64 * 1e9
}

fn bench_record(rounds: usize) {
    let dir = tempfile::tempdir().expect("tempdir");
    let cases = [
        ("CSV + MCAP", true, true),
        ("CSV", true, false),
        ("MCAP", false, true),
    ];
    let mut t = vec![Vec::new(); cases.len()];
    for _ in 0..rounds {
        for (k, (_, csv, mcap)) in cases.iter().enumerate() {
            t[k].push(record_round(dir.path(), *csv, *mcap));
        }
    }
    println!("\nrecorders alone, {CHANNELS} channels, {ROWS} rows ({rounds} rounds)");
    println!("| recorders | ns/row min | ns/row median |");
    println!("|---|---|---|");
    for (k, (name, _, _)) in cases.iter().enumerate() {
        let (lo, med) = stats(&t[k]);
        println!("| {name} | {lo:.0} | {med:.0} |");
    }
}

/// Loads `file` with `stop`, lets `adjust` change it, runs it; returns the wall time of
/// `sim::run` and the steps taken.
fn timed_run(
    file: &Path,
    stop: f64,
    threads: Option<usize>,
    adjust: &dyn Fn(&mut System),
) -> (f64, f64, u64, u64) {
    let out = tempfile::tempdir().expect("tempdir");
    let opts = LoadOptions {
        stop: Some(stop),
        ..Default::default()
    };
    let mut sys = system::load(file, out.path(), &opts).unwrap_or_else(|e| panic!("{e}"));
    adjust(&mut sys);
    let (t0, c0) = (Instant::now(), cpu_time());
    let o = sim::run(
        sys,
        &RunOptions {
            out_dir: out.path().to_path_buf(),
            threads,
            bare_names: false,
        },
    );
    let (dt, dc) = (t0.elapsed().as_secs_f64(), cpu_time() - c0);
    if let Some(e) = o.error {
        panic!("{}: {e}", file.display());
    }
    assert_eq!(o.summary.status, Status::Completed);
    (dt, dc, o.summary.steps, o.summary.parallel_steps)
}

/// Per-step wall and CPU time (all threads) in us: (time(long) - time(short)) /
/// (steps(long) - steps(short)); and the share of the long run's steps taken on threads.
fn per_step(
    file: &Path,
    short: f64,
    long: f64,
    threads: Option<usize>,
    adjust: &dyn Fn(&mut System),
) -> (f64, f64, f64) {
    let (ts, cs, ns, _) = timed_run(file, short, threads, adjust);
    let (tl, cl, nl, pl) = timed_run(file, long, threads, adjust);
    let n = (nl - ns) as f64;
    (
        (tl - ts) / n * 1e6,
        (cl - cs) / n * 1e6,
        pl as f64 / nl.max(1) as f64,
    )
}

/// One configuration's rounds: (wall us, CPU us, share of steps on threads) per step.
type Rounds = Vec<(f64, f64, f64)>;

/// Prints a table of rounds per configuration.
fn table(title: &str, first: &str, rows: &[(&str, Rounds)]) {
    println!("\n{title}");
    println!("| {first} | wall min | wall median | CPU min | CPU median | steps on threads |");
    println!("|---|---|---|---|---|---|");
    for (name, v) in rows {
        let (wl, wm) = stats(&v.iter().map(|x| x.0).collect::<Vec<_>>());
        let (cl, cm) = stats(&v.iter().map(|x| x.1).collect::<Vec<_>>());
        let lo = v.iter().map(|x| x.2).fold(f64::INFINITY, f64::min) * 100.0;
        let hi = v.iter().map(|x| x.2).fold(0.0, f64::max) * 100.0;
        println!("| {name} | {wl:.2} | {wm:.2} | {cl:.2} | {cm:.2} | {lo:.0}-{hi:.0} % |");
    }
}

fn dist_ok() -> bool {
    let missing: Vec<_> = ["driver", "baseline", "plant7"]
        .iter()
        .filter(|n| !root().join("dist").join(format!("{n}.fmu")).is_file())
        .collect();
    if !missing.is_empty() {
        println!("\nskipped: dist/{missing:?}.fmu missing (cargo run --release -p packaging)");
    }
    missing.is_empty()
}

/// The 30 channels the loop records: the driver's steering and target, the plant's motion,
/// wheel speeds, slips and loads, the baseline's pressure commands and yaw moment.
const LOOP_CHANNELS: [&str; CHANNELS] = [
    "driver.steering_wheel_angle",
    "driver.yaw_rate_target",
    "plant.vx",
    "plant.vy",
    "plant.ax",
    "plant.ay",
    "plant.yaw_rate",
    "plant.yaw",
    "plant.x",
    "plant.y",
    "plant.beta",
    "plant.wheel_speed_fl",
    "plant.wheel_speed_fr",
    "plant.wheel_speed_rl",
    "plant.wheel_speed_rr",
    "plant.slip_ratio_fl",
    "plant.slip_ratio_fr",
    "plant.slip_ratio_rl",
    "plant.slip_ratio_rr",
    "plant.slip_angle_fl",
    "plant.slip_angle_fr",
    "plant.slip_angle_rl",
    "plant.slip_angle_rr",
    "plant.fz_fl",
    "plant.fz_fr",
    "plant.fz_rl",
    "plant.fz_rr",
    "baseline.brake_pressure_ai_fl",
    "baseline.brake_pressure_ai_rl",
    "baseline.yaw_moment_demand",
];

/// Records exactly [`LOOP_CHANNELS`].
fn keep_30(sys: &mut System) {
    let refs: Vec<VarRef> = LOOP_CHANNELS
        .iter()
        .map(|full| {
            let (inst, var) = full.split_once('.').expect("inst.var");
            let i = sys
                .instances
                .iter()
                .position(|d| d.name == inst)
                .unwrap_or_else(|| panic!("no instance {inst}"));
            let v = sys.instances[i]
                .fmu
                .model
                .variables
                .iter()
                .position(|x| x.name == var)
                .unwrap_or_else(|| panic!("no variable {full}"));
            VarRef { inst: i, var: v }
        })
        .collect();
    sys.record_names = LOOP_CHANNELS.iter().map(|s| s.to_string()).collect();
    sys.record = refs;
}

fn bench_loop(rounds: usize) {
    if !dist_ok() {
        return;
    }
    let file = root().join("scenarios/fmvss126_baseline.toml");
    let on = |s: &mut System| keep_30(s);
    let off = |s: &mut System| {
        keep_30(s);
        s.csv = false;
        s.mcap = false;
    };
    let mut t_on = Vec::new();
    let mut t_off = Vec::new();
    let mut diff = Vec::new();
    for _ in 0..rounds {
        let a = per_step(&file, 1.0, 21.0, None, &on);
        let b = per_step(&file, 1.0, 21.0, None, &off);
        t_on.push(a);
        t_off.push(b);
        diff.push((a.0 - b.0, a.1 - b.1, 0.0));
    }
    table(
        &format!("closed loop fmvss126_baseline (driver, baseline, plant7), {CHANNELS} recorded channels, us per 1 ms step ({rounds} rounds)"),
        "recording",
        &[
            ("CSV + MCAP on", t_on),
            ("both off", t_off),
            ("difference (same round)", diff),
        ],
    );
}

fn bench_jacobi(rounds: usize, busy_us: f64) {
    let dir = tempfile::tempdir().expect("tempdir");
    c_fmu::build_fmu(dir.path(), "cfmu");
    let file = dir.path().join("slow.toml");
    std::fs::write(
        &file,
        format!(
            r#"
stop = 1.0
scheme = "jacobi"
csv = false
mcap = false
[[instance]]
name = "a"
fmu = "cfmu.fmu"
parameters = {{ busy_us = {busy_us:?} }}
[[instance]]
name = "b"
fmu = "cfmu.fmu"
parameters = {{ busy_us = {busy_us:?}, k = 0.5 }}
[[connection]]
from = "a.y"
to = "b.u"
[[connection]]
from = "b.y"
to = "a.u"
"#
        ),
    )
    .expect("write system");
    let settings: [(&str, Option<usize>); 3] = [
        ("--threads 1", Some(1)),
        ("--threads 2", Some(2)),
        ("default", None),
    ];
    let none = |_: &mut System| {};
    let mut slow = vec![Vec::new(); settings.len()];
    for _ in 0..rounds {
        for (k, (_, th)) in settings.iter().enumerate() {
            slow[k].push(per_step(&file, 0.5, 2.5, *th, &none));
        }
    }
    let rows: Vec<_> = settings.iter().map(|s| s.0).zip(slow).collect();
    table(
        &format!("Jacobi, two C test FMUs spinning {busy_us} us of CPU per doStep, us per step ({rounds} rounds)"),
        "threads",
        &rows,
    );

    if !dist_ok() {
        return;
    }
    let file = root().join("scenarios/fmvss126_baseline.toml");
    let jacobi = |s: &mut System| {
        s.scheme = Scheme::Jacobi;
        s.csv = false;
        s.mcap = false;
    };
    let mut fast = vec![Vec::new(); settings.len()];
    for _ in 0..rounds {
        for (k, (_, th)) in settings.iter().enumerate() {
            fast[k].push(per_step(&file, 1.0, 21.0, *th, &jacobi));
        }
    }
    let rows: Vec<_> = settings.iter().map(|s| s.0).zip(fast).collect();
    table(
        &format!("Jacobi, closed loop fmvss126_baseline (our FMUs), recording off, us per step ({rounds} rounds)"),
        "threads",
        &rows,
    );
}

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut take = |flag: &str, default: f64| -> f64 {
        match args.iter().position(|a| a == flag) {
            Some(i) if i + 1 < args.len() => {
                let v = args[i + 1].parse().unwrap_or_else(|_| {
                    eprintln!("{flag} needs a number");
                    std::process::exit(2)
                });
                args.drain(i..i + 2);
                v
            }
            Some(_) => {
                eprintln!("{flag} needs a number");
                std::process::exit(2)
            }
            None => default,
        }
    };
    let rounds = take("--rounds", 7.0).max(1.0) as usize;
    let busy = take("--busy-us", 100.0);
    if args.first().map(String::as_str) == Some("once") {
        let stop: f64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or_else(|| {
            eprintln!("once STOP on|off");
            std::process::exit(2)
        });
        let on = match args.get(2).map(String::as_str) {
            Some("on") => true,
            Some("off") => false,
            _ => {
                eprintln!("once STOP on|off");
                std::process::exit(2)
            }
        };
        if dist_ok() {
            let file = root().join("scenarios/fmvss126_baseline.toml");
            timed_run(&file, stop, None, &|s: &mut System| {
                keep_30(s);
                s.csv = on;
                s.mcap = on;
            });
        }
        return;
    }
    let all = args.is_empty();
    for a in &args {
        if !["record", "loop", "jacobi"].contains(&a.as_str()) {
            eprintln!(
                "unknown argument '{a}' (record, loop, jacobi, --rounds N, --busy-us US; or once STOP on|off)"
            );
            std::process::exit(2);
        }
    }
    let want = |s: &str| all || args.iter().any(|a| a == s);
    if want("record") {
        bench_record(rounds);
    }
    if want("loop") {
        bench_loop(rounds);
    }
    if want("jacobi") {
        bench_jacobi(rounds, busy);
    }
}
