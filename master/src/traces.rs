//! `yawguard traces`: the trace data sets of issue 6, from the reference plant
//! (`dist/reference.fmu`, the stand-in for CarSim) driven by the driver FMU
//! (`dist/driver.fmu`) through this master's own system loading and stepping (one generated
//! system file per maneuver, run by [`crate::system::load`] and [`crate::sim::run`]).
//!
//! `DIR/train/`: the paper's 12 calibration maneuvers (section "Training Setup": 5 FMVSS
//! 126 sines with dwell of different amplitudes, 1 J-turn, 6 double lane changes with
//! different steering), 9 s each at 1 ms. `DIR/validation/`: maneuvers not in the training
//! set (other amplitudes, directions and speeds, a slowly increasing steer, free driving).
//! On every maneuver, seeded brake-pressure pulses (single wheels, front axle, all wheels)
//! excite the brake hydraulics and the wheel dynamics.
//!
//! Each set holds `<name>.csv` (cross-check format: `time` first, then the plant inputs
//! steering_wheel_angle and brake_pressure_fl..rr, then every observable of the plant
//! interface of CONVENTIONS.md plus roll, pitch and their rates), `systems/<name>.toml` and
//! `systems/<name>_brakes.csv` (run them with `yawguard run` to reproduce a trace without
//! noise), and `manifest.json` (maneuvers, settings, brake pulses, seed, noise, vehicle,
//! FMU and master versions, columns and units). Rows: t_k = k h, k = 0..N-1 (9000 rows for
//! 9 s); the inputs in row k are those the plant held over [t_k, t_k + h), the observables
//! are the plant's outputs at t_k. The same seed gives byte-identical files.
//!
//! Optional measurement noise (`--noise`): zero-mean Gaussian, seeded, added to the
//! observables only, with the standard deviations of [`NOISE`] (typical automotive sensor
//! levels; estimates).

use std::path::{Path, PathBuf};

use rand::{RngExt, SeedableRng};
use serde_json::{json, Value as Json};

use crate::fmu::Fmu;
use crate::input::Table;
use crate::record::CsvRecorder;
use crate::sim::{self, RunOptions, Status};
use crate::system::{self, FmuOverride, LoadOptions};

/// Communication step \[s\].
pub const STEP: f64 = 0.001;

/// Wheel suffixes (CONVENTIONS.md order).
const WHEELS: [&str; 4] = ["fl", "fr", "rl", "rr"];

/// Format version of `manifest.json`.
pub const MANIFEST_VERSION: u32 = 1;

/// Options of `yawguard traces`.
#[derive(Debug, Clone)]
pub struct TracesOptions {
    /// Output directory (receives `train/` and `validation/`).
    pub out: PathBuf,
    /// The reference plant FMU.
    pub reference: PathBuf,
    /// The driver FMU.
    pub driver: PathBuf,
    /// Seed of the brake pulses, the free-driving steering and the noise.
    pub seed: u64,
    /// Add seeded measurement noise to the observables.
    pub noise: bool,
    /// Generate only the maneuvers with these names (empty: all).
    pub only: Vec<String>,
    /// `--fmu inst=FMU` of the runs (`plant` or `driver`): e.g. a CarSim plant in the
    /// reference plant's place. The generated system files keep naming `reference` and
    /// `driver`, whose units the traces are in; a replacement's units are converted to them.
    pub fmus: Vec<FmuOverride>,
    /// `--map inst=MAP` of the runs: the replacement's variable names (as for `yawguard run`).
    pub maps: Vec<FmuOverride>,
}

/// A maneuver of a trace set: name, driver settings, initial speed, duration.
#[derive(Debug, Clone)]
pub struct ManeuverSpec {
    /// File stem.
    pub name: String,
    /// What it is, in words.
    pub description: String,
    /// Driver FMU parameters (maneuver kind, amplitude, ...), in TOML value form.
    pub driver: Vec<(&'static str, toml::Value)>,
    /// Initial speed [m/s].
    pub vx0: f64,
    /// Duration \[s\].
    pub duration: f64,
}

/// One brake pulse: pressure `bar` on the wheels `wheels` from `t0` to `t1` (command).
#[derive(Debug, Clone, PartialEq)]
pub struct BrakePulse {
    /// Wheel indices (FL, FR, RL, RR = 0..3).
    pub wheels: Vec<usize>,
    /// Start \[s\], on the 1 ms grid.
    pub t0: f64,
    /// End \[s\], on the 1 ms grid.
    pub t1: f64,
    /// Commanded pressure \[bar\].
    pub bar: f64,
}

/// Standard deviations of the measurement noise (`--noise`), per observable (name
/// prefix): speeds (optical / GNSS speed sensor), accelerations and rates (automotive MEMS
/// IMU), wheel speeds (ABS sensors), loads, angles, pressures (estimates).
pub const NOISE: &[(&str, f64)] = &[
    ("vx", 0.02),
    ("vy", 0.02),
    ("ax", 0.05),
    ("ay", 0.05),
    ("yaw_rate", 0.002),
    ("yaw", 0.001),
    ("x", 0.02),
    ("y", 0.02),
    ("beta", 0.002),
    ("wheel_speed_", 0.05),
    ("slip_ratio_", 0.002),
    ("slip_angle_", 0.002),
    ("fz_", 20.0),
    ("road_wheel_angle_", 0.0005),
    ("brake_pressure_actual_", 0.5),
    ("roll", 0.0005),
    ("pitch", 0.0005),
    ("roll_rate", 0.002),
    ("pitch_rate", 0.002),
];

/// The input columns of a trace.
fn input_columns() -> Vec<String> {
    let mut v = vec!["steering_wheel_angle".to_string()];
    v.extend(WHEELS.iter().map(|w| format!("brake_pressure_{w}")));
    v
}

/// The observable columns of a trace: the plant interface of CONVENTIONS.md, then roll,
/// pitch and their rates.
fn observable_columns() -> Vec<String> {
    let mut v: Vec<String> = ["vx", "vy", "ax", "ay", "yaw_rate", "yaw", "x", "y", "beta"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    for p in ["wheel_speed", "slip_ratio", "slip_angle", "fz"] {
        v.extend(WHEELS.iter().map(|w| format!("{p}_{w}")));
    }
    v.push("road_wheel_angle_fl".into());
    v.push("road_wheel_angle_fr".into());
    v.extend(WHEELS.iter().map(|w| format!("brake_pressure_actual_{w}")));
    for s in ["roll", "pitch", "roll_rate", "pitch_rate"] {
        v.push(s.into());
    }
    v
}

fn deg(d: f64) -> toml::Value {
    toml::Value::Float(d.to_radians())
}

fn int(i: i64) -> toml::Value {
    toml::Value::Integer(i)
}

fn float(f: f64) -> toml::Value {
    toml::Value::Float(f)
}

/// Driver settings shared by every maneuver: the reference car's steering ratio, wheelbase
/// and width (CommonRoad Ford Escort) and an understeer gradient measured on the reference
/// in steady cornering, for the target yaw rate and the path follower.
fn car() -> Vec<(&'static str, toml::Value)> {
    vec![
        ("steering_ratio", float(16.0)),
        ("wheelbase", float(2.392_68)),
        ("understeer_gradient", float(0.0029)),
        ("vehicle_width", float(1.674)),
    ]
}

fn spec(
    name: &str,
    description: &str,
    vx0_kmh: f64,
    driver: Vec<(&'static str, toml::Value)>,
) -> ManeuverSpec {
    let mut d = car();
    d.extend(driver);
    ManeuverSpec {
        name: name.to_string(),
        description: description.to_string(),
        driver: d,
        vx0: vx0_kmh / 3.6,
        duration: 9.0,
    }
}

/// Sine with dwell (FMVSS 126 profile: 0.7 Hz, 500 ms dwell) of `amp` degrees.
fn sine(name: &str, amp: f64, dir: i64, kmh: f64) -> ManeuverSpec {
    spec(
        name,
        &format!(
            "FMVSS 126 sine with dwell, {amp} deg, first to the {}, from {kmh} km/h, coasting",
            if dir > 0 { "left" } else { "right" }
        ),
        kmh,
        vec![
            ("maneuver", int(1)),
            ("amplitude", deg(amp)),
            ("direction", int(dir)),
            ("start_time", float(1.0)),
        ],
    )
}

/// J-turn: ramp at about 1000 deg/s to `amp` degrees, held.
fn jturn(name: &str, amp: f64, dir: i64, kmh: f64) -> ManeuverSpec {
    spec(
        name,
        &format!(
            "J-turn to {amp} deg at 1000 deg/s to the {} from {kmh} km/h",
            if dir > 0 { "left" } else { "right" }
        ),
        kmh,
        vec![
            ("maneuver", int(3)),
            ("amplitude", deg(amp)),
            ("direction", int(dir)),
            ("jturn_rate", deg(1000.0)),
            ("start_time", float(1.0)),
        ],
    )
}

/// Double lane change (`standard` 4 = ISO 3888-1, 5 = ISO 3888-2) steered by the path
/// follower with look-ahead `preview` \[s\] and steering-rate limit `rate` [deg/s].
fn dlc(name: &str, standard: i64, kmh: f64, preview: f64, rate: f64) -> ManeuverSpec {
    spec(
        name,
        &format!(
            "ISO 3888-{} double lane change from {kmh} km/h, path follower look-ahead {preview} s, \
             steering rate limit {rate} deg/s",
            standard - 3
        ),
        kmh,
        vec![
            ("maneuver", int(standard)),
            ("dlc_start_x", float(20.0)),
            ("preview_time", float(preview)),
            ("max_steering_rate", deg(rate)),
        ],
    )
}

/// The training set: the paper's 12 maneuvers.
pub fn train_set() -> Vec<ManeuverSpec> {
    vec![
        sine("fmvss126_030deg_left", 30.0, 1, 80.0),
        sine("fmvss126_060deg_left", 60.0, 1, 80.0),
        sine("fmvss126_090deg_left", 90.0, 1, 80.0),
        sine("fmvss126_130deg_left", 130.0, 1, 80.0),
        sine("fmvss126_180deg_left", 180.0, 1, 80.0),
        jturn("jturn_120deg_left", 120.0, 1, 85.0),
        dlc("dlc_iso3888_1_60kmh", 4, 60.0, 0.8, 600.0),
        dlc("dlc_iso3888_1_70kmh", 4, 70.0, 0.6, 900.0),
        dlc("dlc_iso3888_1_80kmh", 4, 80.0, 0.5, 1200.0),
        dlc("dlc_iso3888_2_50kmh", 5, 50.0, 0.7, 800.0),
        dlc("dlc_iso3888_2_60kmh", 5, 60.0, 0.5, 1200.0),
        dlc("dlc_iso3888_2_70kmh", 5, 70.0, 0.4, 1200.0),
    ]
}

/// The validation set: maneuvers not in the training set.
pub fn validation_set() -> Vec<ManeuverSpec> {
    let free = |name: &str, kmh: f64, seed: i64| {
        spec(
            name,
            &format!("free driving: human-like random steering (seed {seed}) from {kmh} km/h"),
            kmh,
            vec![
                ("maneuver", int(6)),
                ("seed", int(seed)),
                ("start_time", float(0.5)),
            ],
        )
    };
    let (free_a, free_b) = (free("free_60kmh", 60.0, 11), free("free_100kmh", 100.0, 12));
    vec![
        sine("fmvss126_110deg_right", 110.0, -1, 80.0),
        sine("fmvss126_150deg_right_90kmh", 150.0, -1, 90.0),
        sine("fmvss126_070deg_left_60kmh", 70.0, 1, 60.0),
        jturn("jturn_150deg_right", 150.0, -1, 95.0),
        dlc("dlc_iso3888_1_75kmh", 4, 75.0, 0.7, 1000.0),
        dlc("dlc_iso3888_2_65kmh", 5, 65.0, 0.6, 1000.0),
        spec(
            "steer_ramp_left",
            "slowly increasing steer (13.5 deg/s) to 180 deg, left, from 80 km/h",
            80.0,
            vec![
                ("maneuver", int(2)),
                ("amplitude", deg(180.0)),
                ("direction", int(1)),
                ("start_time", float(0.5)),
            ],
        ),
        free_a,
        free_b,
    ]
}

/// Seeded brake pulses for maneuver number `index` of the set (seed, index decide them all).
pub fn brake_pulses(seed: u64, index: u64, duration: f64) -> Vec<BrakePulse> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed.wrapping_mul(1_000_003) ^ index);
    let n = 3 + (rng.random::<f64>() * 3.0) as usize;
    // whole milliseconds, so the edges sit on the communication grid
    let ms = |t: f64| (t * 1000.0).round();
    let mut pulses = Vec::with_capacity(n);
    for _ in 0..n {
        let kind = rng.random::<f64>();
        let wheels = if kind < 0.6 {
            vec![((rng.random::<f64>() * 4.0) as usize).min(3)]
        } else if kind < 0.8 {
            vec![0, 1]
        } else {
            vec![0, 1, 2, 3]
        };
        let t0 = ms(0.8 + rng.random::<f64>() * (duration - 1.8));
        let len = ms(0.15 + rng.random::<f64>() * 0.65);
        let bar = (10.0 + rng.random::<f64>() * 50.0).round();
        pulses.push(BrakePulse {
            wheels,
            t0: t0 / 1000.0,
            t1: (t0 + len) / 1000.0,
            bar,
        });
    }
    pulses
}

/// The brake command table of `pulses` (zero-order hold): one row at 0 and at every edge.
fn brake_table(pulses: &[BrakePulse]) -> Vec<(f64, [f64; 4])> {
    let mut times: Vec<f64> = vec![0.0];
    for p in pulses {
        times.push(p.t0);
        times.push(p.t1);
    }
    times.sort_by(f64::total_cmp);
    times.dedup();
    times
        .into_iter()
        .map(|t| {
            let mut v = [0.0; 4];
            for p in pulses {
                if p.t0 <= t + 1e-9 && t + 1e-9 < p.t1 {
                    for &w in &p.wheels {
                        v[w] = (v[w] + p.bar).min(200.0);
                    }
                }
            }
            (t, v)
        })
        .collect()
}

fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// The system file of one maneuver (FMUs by absolute path, brakes from `brakes_csv`).
fn system_toml(
    m: &ManeuverSpec,
    reference: &Path,
    driver: &Path,
    brakes_csv: &str,
    flags: &str,
) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "# yawguard traces: {}\n# Reproduce (without noise): yawguard run <this file> --out DIR{flags}\n",
        m.description
    ));
    s.push_str(&format!("name = {}\n", toml_string(&m.name)));
    s.push_str(&format!(
        "start = 0.0\nstop = {:?}\nstep = {STEP:?}\nscheme = \"gauss-seidel\"\n",
        m.duration
    ));
    s.push_str("order = [\"driver\", \"plant\"]\nmcap = false\n");
    let mut rec: Vec<String> = input_columns();
    rec.extend(observable_columns());
    let rec: Vec<String> = rec
        .iter()
        .map(|n| toml_string(&format!("plant.{n}")))
        .collect();
    s.push_str(&format!("record = [{}]\n\n", rec.join(", ")));
    s.push_str("[[instance]]\nname = \"driver\"\n");
    s.push_str(&format!(
        "fmu = {}\n",
        toml_string(&driver.to_string_lossy())
    ));
    let params: Vec<String> = m.driver.iter().map(|(k, v)| format!("{k} = {v}")).collect();
    s.push_str(&format!("parameters = {{ {} }}\n\n", params.join(", ")));
    s.push_str("[[instance]]\nname = \"plant\"\n");
    s.push_str(&format!(
        "fmu = {}\n",
        toml_string(&reference.to_string_lossy())
    ));
    s.push_str(&format!("parameters = {{ vx0 = {:?} }}\n\n", m.vx0));
    s.push_str("[[connection]]\nfrom = \"driver.steering_wheel_angle\"\nto = \"plant.steering_wheel_angle\"\n\n");
    for v in ["x", "y", "yaw", "vx"] {
        s.push_str(&format!(
            "[[connection]]\nfrom = \"plant.{v}\"\nto = \"driver.{v}\"\n\n"
        ));
    }
    s.push_str(&format!(
        "[[input]]\nfile = {}\ninterpolation = \"hold\"\ncolumns = {{ {} }}\n",
        toml_string(brakes_csv),
        WHEELS
            .iter()
            .map(|w| format!("brake_pressure_{w} = \"plant.brake_pressure_{w}\""))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    s
}

/// Model facts of an FMU for the manifest.
fn fmu_facts(path: &Path) -> Result<Json, String> {
    let f = Fmu::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let m = &f.model;
    Ok(json!({
        "file": path.file_name().map(|s| s.to_string_lossy().to_string()),
        "model_name": m.model_name,
        "model_identifier": m.model_identifier,
        "guid": m.guid,
        "version": m.version(),
        "generation_tool": m.generation_tool(),
        "description": m.raw.description,
    }))
}

fn noise_sigma(name: &str) -> f64 {
    // exact names first (yaw vs yaw_rate, roll vs roll_rate), then prefixes
    NOISE
        .iter()
        .find(|(n, _)| *n == name)
        .or_else(|| {
            NOISE
                .iter()
                .find(|(n, _)| n.ends_with('_') && name.starts_with(n))
        })
        .map_or(0.0, |(_, s)| *s)
}

/// Write one trace from a run's result.csv: inputs shifted to "held over [t_k, t_k + h)",
/// N rows, optional noise on the observables. An observable the plant lacks (a foreign plant
/// without roll or pitch outputs) is left out; returns those left out.
fn write_trace(
    result: &Path,
    out: &Path,
    rows: usize,
    noise: Option<&mut rand_chacha::ChaCha8Rng>,
) -> Result<Vec<String>, String> {
    let t = Table::read(result).map_err(|e| e.to_string())?;
    if t.time.len() < rows + 1 {
        return Err(format!(
            "{}: {} rows recorded, {} needed",
            result.display(),
            t.time.len(),
            rows + 1
        ));
    }
    let inputs = input_columns();
    let (observables, dropped): (Vec<String>, Vec<String>) = observable_columns()
        .into_iter()
        .partition(|n| t.column(n).is_some());
    let idx = |n: &str| {
        t.column(n)
            .ok_or_else(|| format!("{}: no column '{n}'", result.display()))
    };
    let ii: Vec<usize> = inputs.iter().map(|n| idx(n)).collect::<Result<_, _>>()?;
    let oi: Vec<usize> = observables
        .iter()
        .map(|n| idx(n))
        .collect::<Result<_, _>>()?;
    let sigma: Vec<f64> = observables.iter().map(|n| noise_sigma(n)).collect();
    let mut names = inputs.clone();
    names.extend(observables.iter().cloned());
    let mut rec = CsvRecorder::create(out, &names).map_err(|e| e.to_string())?;
    let mut noise = noise;
    let mut values = vec![0.0; names.len()];
    for k in 0..rows {
        for (j, &c) in ii.iter().enumerate() {
            values[j] = t.columns[c][k + 1];
        }
        for (j, &c) in oi.iter().enumerate() {
            let mut v = t.columns[c][k];
            if let Some(rng) = noise.as_deref_mut() {
                // Box-Muller: a standard normal from two uniforms in (0, 1]
                let u1: f64 = 1.0 - rng.random::<f64>();
                let u2: f64 = rng.random::<f64>();
                let z = (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos();
                v += sigma[j] * z;
            }
            values[ii.len() + j] = v;
        }
        rec.row(k as f64 * STEP, &values)
            .map_err(|e| e.to_string())?;
    }
    rec.finish().map_err(|e| e.to_string())?;
    Ok(dropped)
}

/// What one set's runs found besides the manifest entries.
struct SetRun {
    entries: Vec<Json>,
    /// Observables the plant lacks (left out of the traces).
    dropped: Vec<String>,
    /// The loader's warnings and notes, each once.
    messages: Vec<String>,
}

/// Generate one set into `dir`; returns its manifest entries.
fn run_set(
    opts: &TracesOptions,
    set: &str,
    maneuvers: &[ManeuverSpec],
    work: &Path,
    started: &mut bool,
) -> Result<SetRun, String> {
    let dir = opts.out.join(set);
    let sys_dir = dir.join("systems");
    std::fs::create_dir_all(&sys_dir).map_err(|e| format!("{}: {e}", sys_dir.display()))?;
    let abs = |p: &Path| std::fs::canonicalize(p).map_err(|e| format!("{}: {e}", p.display()));
    let (reference, driver) = (abs(&opts.reference)?, abs(&opts.driver)?);
    let mut entries = Vec::new();
    let mut dropped: Vec<String> = Vec::new();
    let mut messages: Vec<String> = Vec::new();
    let mut flags = String::new();
    for (flag, list) in [("--fmu", &opts.fmus), ("--map", &opts.maps)] {
        for o in list.iter() {
            flags += &format!(" {flag} {}={}", o.instance, o.path.display());
        }
    }
    let load_opts = LoadOptions {
        fmus: opts.fmus.clone(),
        maps: opts.maps.clone(),
        ..Default::default()
    };
    let all = if set == "train" {
        train_set()
    } else {
        validation_set()
    };
    for m in maneuvers {
        // the maneuver's place in its full set decides its random streams (so --only
        // reproduces the same trace)
        let i = all.iter().position(|a| a.name == m.name).unwrap_or(0);
        let set_index = if set == "train" { 0 } else { 1000 };
        let index = (set_index + i) as u64;
        let pulses = brake_pulses(opts.seed, index, m.duration);
        // brake command table
        let brakes_name = format!("{}_brakes.csv", m.name);
        let brakes_path = sys_dir.join(&brakes_name);
        {
            let names: Vec<String> = WHEELS
                .iter()
                .map(|w| format!("brake_pressure_{w}"))
                .collect();
            let mut rec = CsvRecorder::create(&brakes_path, &names).map_err(|e| e.to_string())?;
            for (t, v) in brake_table(&pulses) {
                rec.row(t, &v).map_err(|e| e.to_string())?;
            }
            rec.finish().map_err(|e| e.to_string())?;
        }
        let mut driver_params = m.driver.clone();
        if m.driver.iter().any(|(k, _)| *k == "seed") {
            // free driving: the steering follows the trace seed too
            for (k, v) in driver_params.iter_mut() {
                if *k == "seed" {
                    let base = v.as_integer().unwrap_or(0);
                    *v = int(base + 100 * (opts.seed as i64 % 1_000_000));
                }
            }
        }
        let m_run = ManeuverSpec {
            driver: driver_params.clone(),
            ..m.clone()
        };
        let toml_text = system_toml(&m_run, &reference, &driver, &brakes_name, &flags);
        let sys_path = sys_dir.join(format!("{}.toml", m.name));
        std::fs::write(&sys_path, &toml_text)
            .map_err(|e| format!("{}: {e}", sys_path.display()))?;
        // run through the master
        let run_dir = work.join(set).join(&m.name);
        std::fs::create_dir_all(&run_dir).map_err(|e| format!("{}: {e}", run_dir.display()))?;
        let sys = system::load(&sys_path, &run_dir, &load_opts).map_err(|e| e.to_string())?;
        if let Some(p) = sys.instances.iter().find(|i| i.name == "plant") {
            // a replacement without it would start every trace at its own speed (the
            // loader only warns about a file parameter a replaced FMU lacks)
            if p.fmu.model.variable("vx0").is_none() {
                return Err(format!(
                    "the plant FMU {} has no parameter 'vx0', the initial speed of every trace \
                     ({} m/s for {set}/{}); name the FMU's initial-speed parameter in its map \
                     (--map plant=MAP.toml, under [variables]: vx0 = \"ITS_NAME\")",
                    p.fmu.path.display(),
                    m.vx0,
                    m.name
                ));
            }
        }
        for w in sys
            .warnings
            .iter()
            .map(|w| format!("warning: {w}"))
            .chain(sys.notes.iter().map(|n| format!("note: {n}")))
        {
            if !messages.contains(&w) {
                messages.push(w);
            }
        }
        *started = true;
        let outcome = sim::run(
            sys,
            &RunOptions {
                out_dir: run_dir.clone(),
                threads: Some(1),
                bare_names: true,
            },
        );
        if let Some(e) = &outcome.error {
            return Err(format!("{set}/{}: the run failed: {e}", m.name));
        }
        if outcome.summary.status != Status::Completed {
            return Err(format!(
                "{set}/{}: the run stopped early: {}",
                m.name,
                outcome.summary.message.clone().unwrap_or_default()
            ));
        }
        let rows = (m.duration / STEP).round() as usize;
        let trace = dir.join(format!("{}.csv", m.name));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
            opts.seed.wrapping_mul(2_000_003) ^ (index + 7_777_777),
        );
        let left_out = write_trace(
            &run_dir.join("result.csv"),
            &trace,
            rows,
            if opts.noise { Some(&mut rng) } else { None },
        )?;
        if !dropped.is_empty() && left_out != dropped {
            return Err(format!(
                "{set}/{}: the plant's outputs differ between maneuvers ({} left out, before {})",
                m.name,
                left_out.join(", "),
                dropped.join(", ")
            ));
        }
        dropped = left_out;
        let settings: serde_json::Map<String, Json> = driver_params
            .iter()
            .map(|(k, v)| {
                let j = match v {
                    toml::Value::Integer(i) => json!(i),
                    toml::Value::Float(f) => json!(f),
                    other => json!(other.to_string()),
                };
                (k.to_string(), j)
            })
            .collect();
        entries.push(json!({
            "name": m.name,
            "file": format!("{}.csv", m.name),
            "system": format!("systems/{}.toml", m.name),
            "description": m.description,
            "vx0": m.vx0,
            "duration": m.duration,
            "samples": rows,
            "driver_settings": Json::Object(settings),
            "brake_pulses": pulses.iter().map(|p| json!({
                "wheels": p.wheels.iter().map(|&w| WHEELS[w]).collect::<Vec<_>>(),
                "t0": p.t0, "t1": p.t1, "bar": p.bar,
            })).collect::<Vec<_>>(),
        }));
    }
    Ok(SetRun {
        entries,
        dropped,
        messages,
    })
}

fn unit_of(name: &str) -> &'static str {
    match name {
        "steering_wheel_angle" | "yaw" | "beta" | "roll" | "pitch" => "rad",
        "vx" | "vy" => "m/s",
        "ax" | "ay" => "m/s2",
        "yaw_rate" | "roll_rate" | "pitch_rate" => "rad/s",
        "x" | "y" => "m",
        _ if name.starts_with("brake_pressure") => "bar",
        _ if name.starts_with("wheel_speed") => "rad/s",
        _ if name.starts_with("slip_ratio") => "1",
        _ if name.starts_with("slip_angle") || name.starts_with("road_wheel_angle") => "rad",
        _ if name.starts_with("fz") => "N",
        _ => "",
    }
}

/// Why [`generate`] stopped: with `before_any_run`, the options, an FMU or a map were refused
/// before any trace ran (the CLI exits 2, as `run` does); otherwise a run failed (exit 1).
#[derive(Debug, Clone, PartialEq)]
pub struct TracesError {
    /// What went wrong.
    pub message: String,
    /// Whether no trace had started running yet.
    pub before_any_run: bool,
}

impl std::fmt::Display for TracesError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for TracesError {}

/// Generate both sets (see the module documentation).
pub fn generate(opts: &TracesOptions) -> Result<(), TracesError> {
    let mut started = false;
    generate_sets(opts, &mut started).map_err(|message| TracesError {
        message,
        before_any_run: !started,
    })
}

fn generate_sets(opts: &TracesOptions, started: &mut bool) -> Result<(), String> {
    for p in [&opts.reference, &opts.driver] {
        if !p.is_file() {
            return Err(format!(
                "{}: no such FMU (build it with `cargo run --release -p packaging`)",
                p.display()
            ));
        }
    }
    let known: Vec<String> = train_set()
        .into_iter()
        .chain(validation_set())
        .map(|m| m.name)
        .collect();
    for n in &opts.only {
        if !known.contains(n) {
            return Err(format!(
                "--only {n}: no such maneuver; known: {}",
                known.join(", ")
            ));
        }
    }
    // the replacements and maps: checked once here, not in every run
    for (flag, list) in [("--fmu", &opts.fmus), ("--map", &opts.maps)] {
        for o in list.iter() {
            if o.instance != "plant" && o.instance != "driver" {
                return Err(format!(
                    "{flag} {}={}: the trace systems have the instances 'plant' and 'driver'{}",
                    o.instance,
                    o.path.display(),
                    crate::util::suggestion(&o.instance, ["plant", "driver"])
                ));
            }
            if flag == "--fmu" && !o.path.is_file() {
                return Err(format!(
                    "--fmu {}={}: no such FMU",
                    o.instance,
                    o.path.display()
                ));
            }
            if flag == "--map" {
                crate::map::VarMap::load(&o.path)
                    .map_err(|e| format!("--map {}: {e}", o.instance))?;
            }
        }
    }
    let absolute = |list: &[FmuOverride]| -> Vec<FmuOverride> {
        list.iter()
            .map(|o| FmuOverride {
                instance: o.instance.clone(),
                path: std::fs::canonicalize(&o.path).unwrap_or_else(|_| o.path.clone()),
            })
            .collect()
    };
    let opts = &TracesOptions {
        fmus: absolute(&opts.fmus),
        maps: absolute(&opts.maps),
        ..opts.clone()
    };
    std::fs::create_dir_all(&opts.out).map_err(|e| format!("{}: {e}", opts.out.display()))?;
    let work = tempfile::Builder::new()
        .prefix(".traces-work-")
        .tempdir_in(&opts.out)
        .map_err(|e| format!("{}: {e}", opts.out.display()))?;
    // the FMUs the runs load: the replacements where given
    let used = |inst: &str, default: &Path| -> Result<Json, String> {
        let over = opts.fmus.iter().rev().find(|o| o.instance == inst);
        let mut facts = fmu_facts(over.map_or(default, |o| o.path.as_path()))?;
        if let Some(m) = opts.maps.iter().rev().find(|o| o.instance == inst) {
            facts["map"] = json!(m.path.display().to_string());
        }
        Ok(facts)
    };
    let reference = used("plant", &opts.reference)?;
    let driver = used("driver", &opts.driver)?;
    let columns = |dropped: &[String]| -> Vec<Json> {
        input_columns()
            .into_iter()
            .map(|n| (n, "input"))
            .chain(
                observable_columns()
                    .into_iter()
                    .filter(|n| !dropped.contains(n))
                    .map(|n| (n, "observable")),
            )
            .map(|(n, kind)| {
                let mut c = json!({ "name": n, "unit": unit_of(&n), "kind": kind });
                if opts.noise && kind == "observable" {
                    c["noise_std"] = json!(noise_sigma(&n));
                }
                c
            })
            .collect()
    };
    let mut printed: Vec<String> = Vec::new();
    for (set, maneuvers) in [("train", train_set()), ("validation", validation_set())] {
        let maneuvers: Vec<ManeuverSpec> = maneuvers
            .into_iter()
            .filter(|m| opts.only.is_empty() || opts.only.contains(&m.name))
            .collect();
        if maneuvers.is_empty() {
            continue;
        }
        let run = run_set(opts, set, &maneuvers, work.path(), started)?;
        for m in &run.messages {
            if !printed.contains(m) {
                eprintln!("{m}");
                printed.push(m.clone());
            }
        }
        if !run.dropped.is_empty() {
            let m = format!(
                "warning: the plant has no {}: left out of the traces",
                run.dropped.join(", ")
            );
            if !printed.contains(&m) {
                eprintln!("{m}");
                printed.push(m);
            }
        }
        let entries = run.entries;
        let manifest = json!({
            "format": "yawguard traces",
            "format_version": MANIFEST_VERSION,
            "set": set,
            "seed": opts.seed,
            "noise": if opts.noise {
                json!({ "kind": "zero-mean Gaussian, seeded, observables only",
                        "std": NOISE.iter().map(|(n, s)| (n.to_string(), json!(s)))
                            .collect::<serde_json::Map<_, _>>() })
            } else { Json::Null },
            "step": STEP,
            "time": "row k: t_k = k * step; inputs held by the plant over [t_k, t_k + step), \
                     observables are the plant outputs at t_k",
            "vehicle": reference["description"].clone(),
            "plant": reference.clone(),
            "driver": driver.clone(),
            "versions": {
                "yawguard": env!("CARGO_PKG_VERSION"),
                "reference_fmu": reference["version"].clone(),
                "driver_fmu": driver["version"].clone(),
            },
            "columns": columns(&run.dropped),
            "maneuvers": entries,
        });
        let text = serde_json::to_string_pretty(&manifest).map_err(|e| e.to_string())? + "\n";
        let path = opts.out.join(set).join("manifest.json");
        std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pulse(wheels: &[usize], t0: f64, t1: f64, bar: f64) -> BrakePulse {
        BrakePulse {
            wheels: wheels.to_vec(),
            t0,
            t1,
            bar,
        }
    }

    #[test]
    fn brake_pulses_are_a_known_answer_of_seed_and_index() {
        // A known answer (rand 0.10, rand_chacha 0.10): a change of the generator or of
        // how it is used changes every trace set, and fails here first.
        assert_eq!(
            brake_pulses(7, 0, 9.0),
            [
                pulse(&[0, 1], 5.956, 6.318, 57.0),
                pulse(&[2], 4.642, 5.147, 23.0),
                pulse(&[0, 1, 2, 3], 6.599, 7.32, 58.0),
            ]
        );
        assert_eq!(
            brake_pulses(7, 3, 9.0),
            [
                pulse(&[3], 3.279, 3.718, 58.0),
                pulse(&[1], 1.082, 1.318, 58.0),
                pulse(&[0, 1, 2, 3], 1.331, 1.495, 34.0),
                pulse(&[0, 1], 1.595, 1.751, 17.0),
                pulse(&[0, 1], 7.843, 8.108, 33.0),
            ]
        );
        assert_eq!(
            brake_pulses(8, 0, 9.0),
            [
                pulse(&[1], 1.769, 2.234, 59.0),
                pulse(&[0, 1, 2, 3], 2.356, 2.557, 56.0),
                pulse(&[0, 1, 2, 3], 3.263, 3.814, 46.0),
            ]
        );
        // Edges on the 1 ms grid, inside the run.
        for p in brake_pulses(123, 5, 9.0) {
            assert_eq!((p.t0 * 1000.0).round() / 1000.0, p.t0);
            assert!(p.t0 >= 0.8 && p.t1 < 9.0 && p.t1 > p.t0, "{p:?}");
        }
    }
}
