//! What the brake hydraulics Vehicle7 lacks cost: each trace of a set rolled out with the start
//! guess, once with the commanded brake pressures as the input (what Vehicle7 gets) and once
//! with the reference's pressures at the wheel (after its dead time and lag), yaw-rate RMSE
//! in deg/s. Run: `cargo run --release -p learn --example hydraulics_effect [-- DIR [PARAMS]]`
//! (default runs/traces, written by `yawguard traces`; PARAMS: a parameter file, e.g. a
//! calibration's params.toml, instead of the start guess).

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
    println!("{:32} {:>10} {:>14}", "trace", "commanded", "at the wheel");
    for t in set.train.iter().chain(&set.validation) {
        let Some(actual) = &t.pressure_actual else {
            println!("{:32} (no brake_pressure_actual_* columns)", t.name);
            continue;
        };
        let mut at_wheel = t.clone();
        // the pressure the wheel sees over [t_k, t_k+1): the one measured at t_k+1
        for (k, u) in at_wheel.inputs.iter_mut().enumerate() {
            u.brake_pressure = actual[(k + 1).min(actual.len() - 1)];
        }
        let a = rmse(&rollout(&p, t), t)[YAW_RATE].to_degrees();
        let b = rmse(&rollout(&p, &at_wheel), t)[YAW_RATE].to_degrees();
        println!("{:32} {a:10.3} {b:14.3}", t.name);
    }
    Ok(())
}
