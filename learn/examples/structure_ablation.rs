//! Which of the reference plant's effects that Vehicle7 lacks matter for the yaw rate: the
//! reference vehicle replayed open loop over each trace's recorded inputs (steering, brake
//! commands, drive torques), once with its full parameter set and once per variant with one
//! effect removed through its parameter table, and the yaw-rate RMSE [deg/s] between the full
//! reference and each variant (no fitting; seconds). The first column checks the replay: the
//! full reference against the trace itself (0 up to the CSV's rounding when the trace is
//! noise-free and made by the same reference).
//!
//! Variants (all within the reference's parameter bounds):
//! - `no_lat_relax`: lateral relaxation lengths at their floor (PTY1 at its minimum 0.1,
//!   `relaxation_length_min` 0.005 m: about 2 cm instead of 0.3-0.5 m);
//! - `no_long_relax`: longitudinal relaxation at its floor (PTX1 0.1, PTX2 = PTX3 = 0);
//! - `no_relax`: both;
//! - `rigid_roll`: roll, pitch and heave made nearly quasi-static: springs and anti-roll bars
//!   20x stiffer (the same front/rear roll-stiffness split, so the same steady lateral load
//!   transfer distribution), dampers sqrt(20)x (the same damping ratio), so the body modes
//!   are 4.5x faster and the roll angle (and roll camber) 20x smaller;
//! - `no_camber`: camber gains 0 (no camber from compression and roll);
//! - `rigid_steer`: kingpin stiffness 1e6 N.m/rad (no steering compliance);
//! - `simple_mf`: the PAC2002 terms Vehicle7's Magic Formula does not have set to 0 (shifts,
//!   camber terms, kappa-induced side force, combined-slip curvatures and shifts, residual
//!   torque, the trail's camber and shift terms; what `nominal_vehicle7` maps is kept);
//! - `no_lift`: aero lift 0;
//! - `all_but_body`: `no_relax`, `no_camber`, `rigid_steer`, `simple_mf` and `no_lift` at
//!   once: what differs from Vehicle7 then is the body (heave, pitch and roll on springs and
//!   dampers, unsprung masses, a wheel in the air) and the brake hydraulics.
//!
//! Run: `cargo run --release -p learn --example structure_ablation [-- DIR]` (DIR default
//! runs/traces, made by `yawguard traces`; both sets, validation first).
//! `... -- DIR --write VARIANT OUT`: writes OUT/train and OUT/validation, the traces of DIR's
//! validation set replayed through the variant (same inputs, the variant's observables), so
//! `yawguard calibrate --traces OUT` fits on them (the structure bound against the variant:
//! `scripts/bench_calibrate.sh ablation`).

use std::io::Write;
use std::path::Path;

use dynamics::reference::params::RefParams;
use dynamics::reference::ReferenceVehicle;
use learn::data::{read_set, ColumnMap, Trace, NOBS, YAW_RATE};
use learn::rollout::rmse;

/// Sub-step of the variants with relaxation lengths at their floor [s]: a 2 cm relaxation
/// length at 25 m/s is a 1 ms time constant, too stiff for the reference's 0.5 ms AB2
/// sub-steps (those runs diverge). The column `fine` measures what the finer sub-step alone
/// changes (full reference at this sub-step against the default).
const FINE_SUBSTEP: f64 = 2.5e-5;

/// Sub-step of a variant.
fn substep_of(name: &str) -> f64 {
    if name.contains("relax") || name == "all_but_body" {
        FINE_SUBSTEP
    } else {
        dynamics::reference::MAX_SUBSTEP
    }
}

/// (name, parameter values) of each variant.
fn variants() -> Vec<(&'static str, Vec<(&'static str, f64)>)> {
    let p = RefParams::escort();
    let k = 20.0_f64;
    let mf_zero = [
        "pdx3", "pex4", "phx1", "phx2", "pvx1", "pvx2", "rex1", "rex2", "rhx1", "pdy3", "pey3",
        "pey4", "pky3", "phy1", "phy2", "phy3", "pvy1", "pvy2", "pvy3", "pvy4", "rby3", "rey1",
        "rey2", "rhy1", "rhy2", "rvy1", "rvy2", "rvy3", "rvy4", "rvy5", "rvy6", "qbz4", "qbz5",
        "qbz9", "qbz10", "qdz3", "qdz4", "qdz6", "qdz7", "qdz8", "qdz9", "qez3", "qez4", "qez5",
        "qhz1", "qhz2", "qhz3", "qhz4", "ssz1", "ssz3", "ssz4",
    ];
    let mut v = vec![
        (
            "no_lat_relax",
            vec![("pty1", 0.1), ("relaxation_length_min", 0.005)],
        ),
        (
            "no_long_relax",
            vec![
                ("ptx1", 0.1),
                ("ptx2", 0.0),
                ("ptx3", 0.0),
                ("relaxation_length_min", 0.005),
            ],
        ),
        (
            "no_relax",
            vec![
                ("pty1", 0.1),
                ("ptx1", 0.1),
                ("ptx2", 0.0),
                ("ptx3", 0.0),
                ("relaxation_length_min", 0.005),
            ],
        ),
        (
            "rigid_roll",
            vec![
                ("spring_rate_front", p.spring_rate_front() * k),
                ("spring_rate_rear", p.spring_rate_rear() * k),
                ("anti_roll_front", p.anti_roll_front() * k),
                ("anti_roll_rear", p.anti_roll_rear() * k),
                ("damper_rate_front", p.damper_rate_front() * k.sqrt()),
                ("damper_rate_rear", p.damper_rate_rear() * k.sqrt()),
            ],
        ),
        (
            "no_camber",
            vec![("camber_gain_front", 0.0), ("camber_gain_rear", 0.0)],
        ),
        ("rigid_steer", vec![("kingpin_stiffness", 1.0e6)]),
        ("simple_mf", mf_zero.iter().map(|&n| (n, 0.0)).collect()),
        (
            "no_lift",
            vec![
                ("lift_coefficient_front", 0.0),
                ("lift_coefficient_rear", 0.0),
            ],
        ),
    ];
    // every effect above but the body's at once: what is left is the 14-DOF body
    // (heave, pitch, roll on springs, unsprung masses, a wheel in the air)
    let all_but_body: Vec<(&str, f64)> = v
        .iter()
        .filter(|(n, _)| {
            [
                "no_relax",
                "no_camber",
                "rigid_steer",
                "simple_mf",
                "no_lift",
            ]
            .contains(n)
        })
        .flat_map(|(_, vals)| vals.iter().copied())
        .collect();
    v.push(("all_but_body", all_but_body));
    v
}

fn variant_params(name: &str) -> anyhow::Result<RefParams> {
    let (_, values) = variants()
        .into_iter()
        .find(|(n, _)| *n == name)
        .ok_or_else(|| anyhow::anyhow!("no variant '{name}'"))?;
    let mut p = RefParams::escort();
    for (k, v) in values {
        p.set_by_name(k, v).map_err(anyhow::Error::msg)?;
    }
    Ok(p)
}

/// The reference's observables along `t`'s inputs, from straight driving at its first vx.
/// Also the wheel pressures (brake_pressure_actual). Rows after a divergence are NaN.
fn replay(p: &RefParams, t: &Trace) -> (Vec<[f64; NOBS]>, Vec<[f64; 4]>) {
    replay_with(p, t, dynamics::reference::MAX_SUBSTEP)
}

/// [`replay`] with sub-steps of at most `max_substep` [s].
fn replay_with(p: &RefParams, t: &Trace, max_substep: f64) -> (Vec<[f64; NOBS]>, Vec<[f64; 4]>) {
    let mut v = ReferenceVehicle::new(*p);
    v.max_substep = max_substep;
    v.reset_straight(t.obs[0][1], 0.0);
    let mut obs = Vec::with_capacity(t.len());
    let mut pa = Vec::with_capacity(t.len());
    for k in 0..t.len() {
        let o = v.outputs();
        let w = o.wheel_speed;
        obs.push(if o.vx.is_finite() {
            [
                o.yaw_rate, o.vx, o.vy, o.beta, o.ax, o.ay, w[0], w[1], w[2], w[3],
            ]
        } else {
            [f64::NAN; NOBS]
        });
        pa.push(o.brake_pressure_actual);
        if k + 1 < t.len() {
            v.step(&t.inputs[k], t.dt);
        }
    }
    (obs, pa)
}

fn write_set(dir: &Path, traces: &[Trace], p: &RefParams, step: f64) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)?;
    let mut files = Vec::new();
    for t in traces {
        let (obs, pa) = replay_with(p, t, step);
        let file = format!("{}.csv", t.name);
        let mut f = std::io::BufWriter::new(std::fs::File::create(dir.join(&file))?);
        let w = ["fl", "fr", "rl", "rr"];
        let mut head = vec!["time".to_string(), "steering_wheel_angle".into()];
        head.extend(w.iter().map(|s| format!("brake_pressure_{s}")));
        head.extend(w.iter().map(|s| format!("drive_torque_{s}")));
        head.extend(["yaw_rate", "vx", "vy", "beta", "ax", "ay"].map(String::from));
        head.extend(w.iter().map(|s| format!("wheel_speed_{s}")));
        head.extend(w.iter().map(|s| format!("brake_pressure_actual_{s}")));
        writeln!(f, "{}", head.join(","))?;
        for k in 0..t.len() {
            let u = &t.inputs[k];
            let mut row = vec![k as f64 * t.dt, u.steering_wheel_angle];
            row.extend(u.brake_pressure);
            row.extend(u.drive_torque);
            row.extend(obs[k]);
            row.extend(pa[k]);
            let s: Vec<String> = row.iter().map(|v| format!("{v:e}")).collect();
            writeln!(f, "{}", s.join(","))?;
        }
        files.push(serde_json::json!({ "file": file, "name": t.name }));
    }
    std::fs::write(
        dir.join("manifest.json"),
        serde_json::to_string_pretty(&serde_json::json!({ "maneuvers": files }))?,
    )?;
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = args
        .first()
        .cloned()
        .unwrap_or_else(|| "runs/traces".into());
    let set = read_set(Path::new(&dir), &ColumnMap::default())?;
    if let Some(i) = args.iter().position(|a| a == "--write") {
        let (name, out) = match (args.get(i + 1), args.get(i + 2)) {
            (Some(n), Some(o)) => (n, o),
            _ => anyhow::bail!("--write VARIANT OUT"),
        };
        let p = variant_params(name)?;
        let out = Path::new(out);
        let step = substep_of(name);
        write_set(&out.join("validation"), &set.validation, &p, step)?;
        write_set(&out.join("train"), &set.validation, &p, step)?;
        println!("wrote {} (validation traces through {name})", out.display());
        return Ok(());
    }
    let vs = variants();
    let full = RefParams::escort();
    print!(
        "{:30} {:>8} {:>8}",
        "trace (yaw RMSE deg/s)", "replay", "fine"
    );
    for (n, _) in &vs {
        print!(" {n:>13}");
    }
    println!();
    for (label, traces) in [("validation", &set.validation), ("train", &set.train)] {
        println!("-- {label}");
        for t in traces.iter() {
            let (base, _) = replay(&full, t);
            let own = rmse(&base, t)[YAW_RATE].to_degrees();
            let mut reference = t.clone();
            reference.obs = base.clone();
            let fine = rmse(&replay_with(&full, t, FINE_SUBSTEP).0, &reference)[YAW_RATE];
            print!("{:30} {own:8.4} {:8.4}", t.name, fine.to_degrees());
            for (n, _) in &vs {
                let (y, _) = replay_with(&variant_params(n)?, t, substep_of(n));
                print!(" {:13.3}", rmse(&y, &reference)[YAW_RATE].to_degrees());
            }
            println!();
        }
    }
    Ok(())
}
