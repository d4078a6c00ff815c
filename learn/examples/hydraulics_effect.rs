//! What the brake hydraulics do to a roll-out: each trace of a set rolled out with a
//! parameter set (default: the start guess) three ways, yaw-rate RMSE in deg/s:
//! - "no line": the commanded pressures straight into Vehicle7 (brake_lag = brake_dead_time
//!   = 0, the structure before `dynamics::brake`);
//! - "brake line": the commands through the set's brake line (what calibration now fits);
//! - "at the wheel": the reference's measured wheel pressures (after its own dead time and
//!   lag) straight into Vehicle7, no line: the best any hydraulics model could do.
//!
//! Run: `cargo run --release -p learn --example hydraulics_effect [-- DIR [PARAMS]]`
//! (default runs/traces, written by `yawguard traces`; PARAMS: a parameter file, e.g. a
//! calibration's params.toml, instead of the start guess).

use dynamics::P;
use learn::data::{read_set, ColumnMap, YAW_RATE};
use learn::rollout::{rmse, rollout};

fn main() -> anyhow::Result<()> {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "runs/traces".into());
    let set = read_set(std::path::Path::new(&dir), &ColumnMap::default())?;
    let set_p = match std::env::args().nth(2) {
        Some(f) => dynamics::ParameterSet::load(&f)?,
        None => learn::start::reference_vehicle(),
    };
    let p = *set_p.params();
    let mut p_off = p;
    p_off[P::brake_lag] = 0.0;
    p_off[P::brake_dead_time] = 0.0;
    println!(
        "brake line: lag {:.4} s, dead time {:.4} s",
        p.brake_lag(),
        p.brake_dead_time()
    );
    println!(
        "{:32} {:>10} {:>11} {:>13}",
        "trace", "no line", "brake line", "at the wheel"
    );
    for t in set.train.iter().chain(&set.validation) {
        let a = rmse(&rollout(&p_off, t), t)[YAW_RATE].to_degrees();
        let b = rmse(&rollout(&p, t), t)[YAW_RATE].to_degrees();
        let Some(actual) = &t.pressure_actual else {
            println!(
                "{:32} {a:10.3} {b:11.3} (no brake_pressure_actual_*)",
                t.name
            );
            continue;
        };
        let mut at_wheel = t.clone();
        // the pressure the wheel sees over [t_k, t_k+1): the one measured at t_k+1
        for (k, u) in at_wheel.inputs.iter_mut().enumerate() {
            u.brake_pressure = actual[(k + 1).min(actual.len() - 1)];
        }
        let c = rmse(&rollout(&p_off, &at_wheel), t)[YAW_RATE].to_degrees();
        println!("{:32} {a:10.3} {b:11.3} {c:13.3}", t.name);
    }
    Ok(())
}
