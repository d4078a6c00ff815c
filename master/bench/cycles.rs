//! `cycles FMU N [STEPS] [--reload]`: N times instantiate, set up, initialise, step STEPS
//! times (default 10) on a 1 ms grid, terminate and free one FMU, in one process (for
//! valgrind: scripts/reliability.sh). Exits non-zero at the first refused call.
//!
//! The FMU's library stays loaded for the whole run (a handle opened before the first
//! cycle), as in a master that keeps an FMU loaded between instances: each cycle's
//! `dlopen`/`dlclose` then only counts references. With `--reload` nothing holds the
//! library, so every cycle loads and unloads it as well (under valgrind about ten times
//! the cost of the FMU's own calls: the loader's relocations and valgrind's reading of the
//! library's symbols at every load).

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let reload = args.iter().any(|a| a == "--reload");
    args.retain(|a| a != "--reload");
    let (Some(path), Some(n)) = (
        args.first(),
        args.get(1).and_then(|s| s.parse::<u64>().ok()),
    ) else {
        eprintln!("usage: cycles FMU N [STEPS] [--reload]");
        return ExitCode::from(2);
    };
    let steps: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    let fmu = match master::fmu::Fmu::open(&PathBuf::from(path)) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let _loaded = if reload {
        None
    } else {
        match master::fmi2::Binary::open(&fmu.binary) {
            Ok(b) => Some(b),
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(2);
            }
        }
    };
    let ok = |s: i32| (master::fmi2::OK..=master::fmi2::WARNING).contains(&s);
    for k in 0..n {
        let mut inst = match fmu.instantiate("cycle", false) {
            Ok(i) => i,
            Err(e) => {
                eprintln!("cycle {k}: {e}");
                return ExitCode::from(1);
            }
        };
        let calls = [
            inst.setup_experiment(0.0, Some(steps as f64 * 1e-3)),
            inst.enter_initialization_mode(),
            inst.exit_initialization_mode(),
        ];
        if let Some(s) = calls.iter().find(|s| !ok(**s)) {
            eprintln!(
                "cycle {k}: initialisation returned {}",
                master::fmi2::status_name(*s)
            );
            return ExitCode::from(1);
        }
        for i in 0..steps {
            let t = i as f64 * 1e-3;
            let s = inst.do_step(t, (i + 1) as f64 * 1e-3 - t);
            if !ok(s) {
                eprintln!(
                    "cycle {k}: fmi2DoStep returned {}",
                    master::fmi2::status_name(s)
                );
                return ExitCode::from(1);
            }
        }
        inst.terminate();
        // fmi2FreeInstance (and, with --reload, dlclose) when `inst` drops
    }
    println!(
        "{path}: {n} cycles of {steps} steps{}",
        if reload {
            ", library loaded and unloaded in each"
        } else {
            ""
        }
    );
    ExitCode::SUCCESS
}
