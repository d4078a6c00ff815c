//! Which sub-model differs: Vehicle7 rolled out over a trace as the validation does (from
//! its first sample alone), its internal signals against the ones the reference recorded
//! (wheel loads, slip angles and ratios, road-wheel angles, wheel pressures, roll), as RMSE
//! over the whole trace and over the samples where the car brakes (any command above
//! 1 bar). Calibration never sees these signals (a real vehicle's plant interface has none
//! of them); they show where the structure differs.
//!
//! With `--measured-steer` Vehicle7 steers its front wheels to the reference's recorded
//! road-wheel angles (each step's ratio and Ackermann factor solved from the two angles, no
//! compliance): the best any steering sub-model could do.
//!
//! Run: `cargo run --release -p learn --example internals -- PARAMS TRACE.csv [OUT.csv]
//! [--measured-steer]` (OUT.csv: the model's signals beside the reference's, for plotting).

use std::io::Write;

use anyhow::{bail, Context, Result};
use dynamics::{outputs, step_substeps, Outputs};
use learn::data::{read_trace, ColumnMap};
use learn::rollout::{brake_line_at, initial_state, MAX_STEP};

/// Signals compared: trace column, what Vehicle7 outputs, unit scale for printing.
type Pick = fn(&Outputs<f64>) -> f64;

fn signals() -> Vec<(&'static str, Pick, f64, &'static str)> {
    let deg = 180.0 / std::f64::consts::PI;
    vec![
        ("yaw_rate", |o| o.yaw_rate, deg, "deg/s"),
        ("beta", |o| o.beta, deg, "deg"),
        ("ay", |o| o.ay, 1.0, "m/s2"),
        ("ax", |o| o.ax, 1.0, "m/s2"),
        ("fz_fl", |o| o.fz[0], 1.0, "N"),
        ("fz_fr", |o| o.fz[1], 1.0, "N"),
        ("fz_rl", |o| o.fz[2], 1.0, "N"),
        ("fz_rr", |o| o.fz[3], 1.0, "N"),
        ("slip_angle_fl", |o| o.slip_angle[0], deg, "deg"),
        ("slip_angle_fr", |o| o.slip_angle[1], deg, "deg"),
        ("slip_angle_rl", |o| o.slip_angle[2], deg, "deg"),
        ("slip_angle_rr", |o| o.slip_angle[3], deg, "deg"),
        ("slip_ratio_fl", |o| o.slip_ratio[0], 1.0, "-"),
        ("slip_ratio_fr", |o| o.slip_ratio[1], 1.0, "-"),
        ("slip_ratio_rl", |o| o.slip_ratio[2], 1.0, "-"),
        ("slip_ratio_rr", |o| o.slip_ratio[3], 1.0, "-"),
        ("road_wheel_angle_fl", |o| o.road_wheel_angle[0], deg, "deg"),
        ("road_wheel_angle_fr", |o| o.road_wheel_angle[1], deg, "deg"),
        (
            "brake_pressure_actual_fl",
            |o| o.brake_pressure_actual[0],
            1.0,
            "bar",
        ),
        (
            "brake_pressure_actual_rl",
            |o| o.brake_pressure_actual[2],
            1.0,
            "bar",
        ),
    ]
}

fn main() -> Result<()> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let measured_steer = args.iter().any(|a| a == "--measured-steer");
    args.retain(|a| a != "--measured-steer");
    if args.len() < 2 {
        bail!("usage: internals PARAMS TRACE.csv [OUT.csv]");
    }
    let set = dynamics::ParameterSet::load(&args[0])?;
    let p = *set.params();
    let path = std::path::Path::new(&args[1]);
    let t = read_trace(path, &ColumnMap::default())?;
    // the reference's internal columns, read by name
    let mut rdr = csv::Reader::from_path(path)?;
    let header: Vec<String> = rdr.headers()?.iter().map(String::from).collect();
    let rows: Vec<Vec<f64>> = rdr
        .records()
        .map(|r| Ok(r?.iter().map(|f| f.parse().unwrap_or(f64::NAN)).collect()))
        .collect::<Result<_>>()?;
    let col = |name: &str| -> Result<usize> {
        header
            .iter()
            .position(|h| h == name)
            .with_context(|| format!("{}: no column '{name}'", path.display()))
    };
    let sig = signals();
    let cols: Vec<usize> = sig.iter().map(|s| col(s.0)).collect::<Result<_>>()?;

    let (c_fl, c_fr) = (col("road_wheel_angle_fl")?, col("road_wheel_angle_fr")?);
    // the set with the steering of sample k: ratio and Ackermann factor that give the
    // recorded angles (cot fr - cot fl = a T / L, tan d = 2 / (cot fl + cot fr))
    let steer_at = |k: usize| {
        let mut q = p;
        if !measured_steer {
            return q;
        }
        q[dynamics::P::steering_compliance] = 0.0;
        let (fl, fr) = (rows[k][c_fl], rows[k][c_fr]);
        let swa = t.inputs[k].steering_wheel_angle;
        let l = p.lf() + p.lr();
        if fl.abs() > 1e-3 && fr.abs() > 1e-3 && fl * fr > 0.0 && swa.abs() > 1e-4 {
            let (cl, cr) = (1.0 / fl.tan(), 1.0 / fr.tan());
            let d = (2.0 / (cl + cr)).atan();
            q[dynamics::P::steering_ratio] = swa / d;
            q[dynamics::P::ackermann] = (cr - cl) * l / p.track_front();
        } else if swa.abs() > 1e-4 && (fl + fr).abs() > 1e-6 {
            q[dynamics::P::steering_ratio] = swa / (0.5 * (fl + fr));
            q[dynamics::P::ackermann] = 0.0;
        }
        q
    };
    let mut x = initial_state(&p, &t, 0);
    let mut line = brake_line_at(&p, &t, 0);
    let mut model: Vec<Outputs<f64>> = vec![outputs(&p, &x, &t.inputs[0])];
    for k in 0..t.len() - 1 {
        let mut u = t.inputs[k];
        if let Some(l) = line.as_mut() {
            u.brake_pressure = l.step(u.brake_pressure);
        }
        let q = steer_at(k);
        x = step_substeps(&q, &x, &u, t.dt, MAX_STEP);
        model.push(outputs(&q, &x, &u));
    }
    let braking: Vec<bool> = t
        .inputs
        .iter()
        .map(|u| u.brake_pressure.iter().any(|&b| b > 1.0))
        .collect();
    println!(
        "{}: {} samples, {} braking",
        t.name,
        t.len(),
        braking.iter().filter(|&&b| b).count()
    );
    println!(
        "{:26} {:>10} {:>10} {:>10} {:>6}",
        "signal", "RMSE", "braking", "ref RMS", "unit"
    );
    for (s, &c) in sig.iter().zip(&cols) {
        let (mut n, mut sq, mut nb, mut sqb, mut r2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (k, o) in model.iter().enumerate() {
            let e = (s.1(o) - rows[k][c]) * s.2;
            n += 1.0;
            sq += e * e;
            r2 += (rows[k][c] * s.2).powi(2);
            if braking[k] {
                nb += 1.0;
                sqb += e * e;
            }
        }
        println!(
            "{:26} {:10.4} {:10.4} {:10.4} {:>6}",
            s.0,
            (sq / n).sqrt(),
            if nb > 0.0 {
                (sqb / nb).sqrt()
            } else {
                f64::NAN
            },
            (r2 / n).sqrt(),
            s.3
        );
    }
    if let Some(out) = args.get(2) {
        let mut f = std::io::BufWriter::new(std::fs::File::create(out)?);
        write!(f, "time")?;
        for s in &sig {
            write!(f, ",{0},{0}_model", s.0)?;
        }
        writeln!(f)?;
        for (k, o) in model.iter().enumerate() {
            write!(f, "{}", k as f64 * t.dt)?;
            for (s, &c) in sig.iter().zip(&cols) {
                write!(f, ",{},{}", rows[k][c] * s.2, s.1(o) * s.2)?;
            }
            writeln!(f)?;
        }
    }
    Ok(())
}
