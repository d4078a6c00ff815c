//! Trace sets: reading the CSV traces calibration fits to, in the layout `yawguard traces`
//! writes (`DIR/train/`, `DIR/validation/`, each with `manifest.json` and one CSV per
//! maneuver; see master/src/traces.rs), or traces from elsewhere (a CarSim or test-rig export)
//! through a [`ColumnMap`]: per signal of CONVENTIONS.md a column name, a gain and an offset,
//! value = gain * column + offset, so km/h, deg, g, rpm or MPa need no conversion script.
//!
//! Time base: row k holds t_k, the inputs the plant held over [t_k, t_k+1) and the
//! observables at t_k (the `yawguard traces` convention). The sample interval must be
//! uniform; the model steps it in equal sub-steps of at most 1 ms.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use dynamics::Input;
use serde::{Deserialize, Serialize};

/// The observables calibration compares, in this order everywhere (loss weights, spreads,
/// report keys): CONVENTIONS.md names, SI units.
pub const OBSERVABLES: [&str; 10] = [
    "yaw_rate",
    "vx",
    "vy",
    "beta",
    "ax",
    "ay",
    "wheel_speed_fl",
    "wheel_speed_fr",
    "wheel_speed_rl",
    "wheel_speed_rr",
];

/// Number of observables.
pub const NOBS: usize = OBSERVABLES.len();

/// Index of the yaw rate in [`OBSERVABLES`].
pub const YAW_RATE: usize = 0;

/// Report key and unit factor of each observable (RMSEs are reported in these units: the
/// yaw rate in deg/s as the paper and the issue quote it, beta in deg, the rest in SI).
pub const REPORT_KEYS: [(&str, f64); NOBS] = [
    ("yaw_rate_deg_s", 180.0 / std::f64::consts::PI),
    ("vx_m_s", 1.0),
    ("vy_m_s", 1.0),
    ("beta_deg", 180.0 / std::f64::consts::PI),
    ("ax_m_s2", 1.0),
    ("ay_m_s2", 1.0),
    ("wheel_speed_fl_rad_s", 1.0),
    ("wheel_speed_fr_rad_s", 1.0),
    ("wheel_speed_rl_rad_s", 1.0),
    ("wheel_speed_rr_rad_s", 1.0),
];

const WHEELS: [&str; 4] = ["fl", "fr", "rl", "rr"];

/// Where one signal comes from in a CSV: value = gain * column + offset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Column {
    /// Column name in the CSV header.
    pub name: String,
    /// Factor to the CONVENTIONS.md unit (e.g. 0.0174533 for deg -> rad).
    #[serde(default = "one")]
    pub gain: f64,
    /// Offset added after the gain.
    #[serde(default)]
    pub offset: f64,
}

fn one() -> f64 {
    1.0
}

/// Mapping from CONVENTIONS.md signal names (`time`, `steering_wheel_angle`,
/// `brake_pressure_fl`, `vx`, `yaw_rate`, `wheel_speed_rr`, ...) to columns. A signal not in
/// the map is read from the column of its own name with gain 1 and offset 0.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct ColumnMap(pub BTreeMap<String, Column>);

/// Every signal name a [`ColumnMap`] may map.
pub fn signal_names() -> Vec<String> {
    let mut v = vec!["time".to_string(), "steering_wheel_angle".to_string()];
    for p in [
        "brake_pressure",
        "drive_torque",
        "wheel_speed",
        "brake_pressure_actual",
    ] {
        v.extend(WHEELS.iter().map(|w| format!("{p}_{w}")));
    }
    v.extend(["vx", "vy", "beta", "ax", "ay", "yaw_rate"].map(String::from));
    v
}

impl ColumnMap {
    /// Refuses keys that are no signal of CONVENTIONS.md, and non-finite gains or offsets.
    pub fn check(&self) -> Result<()> {
        let known = signal_names();
        for (k, c) in &self.0 {
            if !known.contains(k) {
                bail!(
                    "columns.{k}: not a signal calibration reads (known: {})",
                    known.join(", ")
                );
            }
            if !c.gain.is_finite() || !c.offset.is_finite() || c.gain == 0.0 {
                bail!(
                    "columns.{k}: gain {} / offset {} must be finite, gain non-zero",
                    c.gain,
                    c.offset
                );
            }
        }
        Ok(())
    }

    fn column(&self, signal: &str) -> Column {
        self.0.get(signal).cloned().unwrap_or(Column {
            name: signal.to_string(),
            gain: 1.0,
            offset: 0.0,
        })
    }
}

/// One trace in model form: inputs per sample and the measured observables.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// Name (file stem).
    pub name: String,
    /// Sample interval \[s\].
    pub dt: f64,
    /// Inputs held over [t_k, t_k+1) (steering, brake commands in bar, drive torques).
    pub inputs: Vec<Input<f64>>,
    /// Observables at t_k, in [`OBSERVABLES`] order.
    pub obs: Vec<[f64; NOBS]>,
    /// Brake pressure at the wheels, where the trace has it \[bar\].
    pub pressure_actual: Option<Vec<[f64; 4]>>,
    /// Whether the wheel speeds were measured (else they are free-rolling estimates).
    pub has_wheel_speeds: bool,
}

impl Trace {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.obs.len()
    }

    /// True when the trace has no samples.
    pub fn is_empty(&self) -> bool {
        self.obs.is_empty()
    }
}

/// A training and a validation set.
#[derive(Clone, Debug)]
pub struct TraceSet {
    /// The traces fitted to.
    pub train: Vec<Trace>,
    /// The unseen traces rolled out for validation.
    pub validation: Vec<Trace>,
}

/// The CSV files of one set directory: the manifest's order where there is one, else the
/// `*.csv` files sorted by name.
fn set_files(dir: &Path) -> Result<Vec<PathBuf>> {
    if !dir.is_dir() {
        bail!(
            "{}: no such directory (a trace set has train/ and validation/)",
            dir.display()
        );
    }
    let manifest = dir.join("manifest.json");
    if manifest.is_file() {
        let text = std::fs::read_to_string(&manifest)
            .with_context(|| format!("reading {}", manifest.display()))?;
        let m: serde_json::Value = serde_json::from_str(&text)
            .with_context(|| format!("{}: not valid JSON", manifest.display()))?;
        let list = m
            .get("maneuvers")
            .and_then(|v| v.as_array())
            .with_context(|| format!("{}: no \"maneuvers\" list", manifest.display()))?;
        let mut files = Vec::new();
        for (i, e) in list.iter().enumerate() {
            let f = e.get("file").and_then(|v| v.as_str()).with_context(|| {
                format!("{}: maneuvers[{i}] has no \"file\"", manifest.display())
            })?;
            files.push(dir.join(f));
        }
        return Ok(files);
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "csv"))
        .collect();
    files.sort();
    if files.is_empty() {
        bail!("{}: no *.csv traces and no manifest.json", dir.display());
    }
    Ok(files)
}

/// Reads one CSV trace through `map`.
pub fn read_trace(path: &Path, map: &ColumnMap) -> Result<Trace> {
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .with_context(|| format!("reading {}", path.display()))?;
    let header: Vec<String> = rdr
        .headers()
        .with_context(|| format!("{}: no header row", path.display()))?
        .iter()
        .map(String::from)
        .collect();
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); header.len()];
    for (i, rec) in rdr.records().enumerate() {
        let rec = rec.with_context(|| format!("{}: line {}", path.display(), i + 2))?;
        if rec.len() != header.len() {
            bail!(
                "{}: line {}: {} fields, the header has {}",
                path.display(),
                i + 2,
                rec.len(),
                header.len()
            );
        }
        for (k, f) in rec.iter().enumerate() {
            let v: f64 = f.parse().map_err(|_| {
                anyhow::anyhow!(
                    "{}: line {}, column '{}': '{f}' is not a number",
                    path.display(),
                    i + 2,
                    header[k]
                )
            })?;
            if !v.is_finite() {
                bail!(
                    "{}: line {}, column '{}': {v} is not finite",
                    path.display(),
                    i + 2,
                    header[k]
                );
            }
            cols[k].push(v);
        }
    }
    let n = cols.first().map_or(0, Vec::len);
    if n < 2 {
        bail!("{}: {} data rows, at least 2 needed", path.display(), n);
    }
    let get = |signal: &str| -> Option<Vec<f64>> {
        let c = map.column(signal);
        header
            .iter()
            .position(|h| *h == c.name)
            .map(|i| cols[i].iter().map(|v| c.gain * v + c.offset).collect())
    };
    let need = |signal: &str| -> Result<Vec<f64>> {
        get(signal).with_context(|| {
            format!(
                "{}: no column '{}' for signal {signal} (map it under [columns.{signal}] in the config)",
                path.display(),
                map.column(signal).name
            )
        })
    };
    let time = need("time")?;
    let dt = (time[n - 1] - time[0]) / (n - 1) as f64;
    if dt.is_nan() || dt <= 0.0 {
        bail!("{}: time does not increase", path.display());
    }
    for k in 1..n {
        let d = time[k] - time[k - 1];
        if (d - dt).abs() > 1e-6 * dt.max(1e-3) + 1e-9 {
            bail!(
                "{}: line {}: time step {d} s differs from the mean step {dt} s (uniform sampling needed)",
                path.display(),
                k + 2
            );
        }
    }
    let swa = need("steering_wheel_angle")?;
    let zeros = vec![0.0; n];
    let wheel4 = |prefix: &str| -> [Vec<f64>; 4] {
        WHEELS.map(|w| get(&format!("{prefix}_{w}")).unwrap_or_else(|| zeros.clone()))
    };
    let brake = wheel4("brake_pressure");
    let drive = wheel4("drive_torque");
    let vx = need("vx")?;
    let yaw_rate = need("yaw_rate")?;
    let ax = need("ax")?;
    let ay = need("ay")?;
    let (vy, beta) = match (get("vy"), get("beta")) {
        (Some(vy), Some(b)) => (vy, b),
        (Some(vy), None) => {
            let b = vy.iter().zip(&vx).map(|(y, x)| y.atan2(*x)).collect();
            (vy, b)
        }
        (None, Some(b)) => (b.iter().zip(&vx).map(|(b, x)| x * b.tan()).collect(), b),
        (None, None) => bail!("{}: neither vy nor beta (map one of them)", path.display()),
    };
    let ws: Vec<Option<Vec<f64>>> = WHEELS
        .iter()
        .map(|w| get(&format!("wheel_speed_{w}")))
        .collect();
    let has_wheel_speeds = ws.iter().all(Option::is_some);
    let actual: Vec<Option<Vec<f64>>> = WHEELS
        .iter()
        .map(|w| get(&format!("brake_pressure_actual_{w}")))
        .collect();
    let inputs: Vec<Input<f64>> = (0..n)
        .map(|k| Input {
            steering_wheel_angle: swa[k],
            brake_pressure: std::array::from_fn(|w| brake[w][k]),
            drive_torque: std::array::from_fn(|w| drive[w][k]),
        })
        .collect();
    let obs: Vec<[f64; NOBS]> = (0..n)
        .map(|k| {
            let w: [f64; 4] = std::array::from_fn(|i| match &ws[i] {
                Some(c) => c[k],
                None => f64::NAN,
            });
            [
                yaw_rate[k],
                vx[k],
                vy[k],
                beta[k],
                ax[k],
                ay[k],
                w[0],
                w[1],
                w[2],
                w[3],
            ]
        })
        .collect();
    let pressure_actual = if actual.iter().all(Option::is_some) {
        Some(
            (0..n)
                .map(|k| std::array::from_fn(|w| actual[w].as_ref().map_or(0.0, |c| c[k])))
                .collect(),
        )
    } else {
        None
    };
    Ok(Trace {
        name,
        dt,
        inputs,
        obs,
        pressure_actual,
        has_wheel_speeds,
    })
}

/// Reads `dir/train` and `dir/validation` through `map`.
pub fn read_set(dir: &Path, map: &ColumnMap) -> Result<TraceSet> {
    map.check()?;
    let read = |sub: &str| -> Result<Vec<Trace>> {
        set_files(&dir.join(sub))?
            .iter()
            .map(|f| read_trace(f, map))
            .collect()
    };
    let set = TraceSet {
        train: read("train")?,
        validation: read("validation")?,
    };
    for (sub, traces) in [("train", &set.train), ("validation", &set.validation)] {
        let mut names = std::collections::HashSet::new();
        for t in traces {
            if !names.insert(t.name.clone()) {
                bail!(
                    "trace '{}' appears twice in {}/{sub}",
                    t.name,
                    dir.display()
                );
            }
        }
    }
    Ok(set)
}

impl TraceSet {
    /// Names of validation traces that are training traces too (their RMSEs are then not
    /// on unseen data).
    pub fn overlap(&self) -> Vec<String> {
        self.validation
            .iter()
            .filter(|v| self.train.iter().any(|t| t.name == v.name))
            .map(|v| v.name.clone())
            .collect()
    }
}

/// Standard deviation of each observable over `traces` (the loss normalisation); a signal
/// without spread (or not measured) gets 1.
pub fn spreads(traces: &[Trace]) -> [f64; NOBS] {
    let mut out = [1.0; NOBS];
    for (s, o) in out.iter_mut().enumerate() {
        let (mut n, mut sum, mut sq) = (0.0, 0.0, 0.0);
        for t in traces {
            for row in &t.obs {
                let v = row[s];
                if v.is_finite() {
                    n += 1.0;
                    sum += v;
                    sq += v * v;
                }
            }
        }
        if n > 1.0 {
            let mean = sum / n;
            let var = (sq / n - mean * mean).max(0.0);
            if var > 0.0 {
                *o = var.sqrt();
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn foreign_units_through_the_map() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(
            dir.path(),
            "rig.csv",
            "t_ms,SWA_deg,Vx_kmh,Vy,AVz_deg_s,Ax_g,Ay_g\n\
             0,10,72,0.1,5,0.1,0.2\n\
             10,20,36,0.2,10,0.0,0.1\n\
             20,30,36,0.2,10,0.0,0.1\n",
        );
        let toml_text = r#"
            time = { name = "t_ms", gain = 0.001 }
            steering_wheel_angle = { name = "SWA_deg", gain = 0.017453292519943295 }
            vx = { name = "Vx_kmh", gain = 0.2777777777777778 }
            vy = { name = "Vy" }
            yaw_rate = { name = "AVz_deg_s", gain = 0.017453292519943295 }
            ax = { name = "Ax_g", gain = 9.80665 }
            ay = { name = "Ay_g", gain = 9.80665, offset = 0.5 }
        "#;
        let map: ColumnMap = toml::from_str(toml_text).unwrap();
        map.check().unwrap();
        let t = read_trace(&p, &map).unwrap();
        assert_eq!(t.len(), 3);
        assert!((t.dt - 0.01).abs() < 1e-12);
        assert!((t.inputs[1].steering_wheel_angle - 20f64.to_radians()).abs() < 1e-12);
        assert!((t.obs[0][1] - 20.0).abs() < 1e-12);
        assert!((t.obs[0][5] - (0.2 * 9.80665 + 0.5)).abs() < 1e-12);
        assert!(
            (t.obs[0][3] - (0.1f64).atan2(20.0)).abs() < 1e-12,
            "beta from vy, vx"
        );
        assert!(!t.has_wheel_speeds && t.pressure_actual.is_none());
        assert_eq!(t.inputs[0].brake_pressure, [0.0; 4]);
    }

    /// A test-rig export in rpm and MPa, mapped by the `[columns]` tables of a config file
    /// (as `yawguard calibrate --config` reads them).
    #[test]
    fn rpm_and_mpa_through_a_config_file() {
        let dir = tempfile::tempdir().unwrap();
        let wheels = ["fl", "fr", "rl", "rr"];
        let mut header = "time,steering_wheel_angle,vx,vy,ax,ay,yaw_rate".to_string();
        for w in wheels {
            header += &format!(",P_{w}_MPa,N_{w}_rpm");
        }
        let row = |t: f64| {
            let mut r = format!("{t},0.1,20,0,0,0,0");
            for (i, _) in wheels.iter().enumerate() {
                r += &format!(",{},{}", 0.5 * (i + 1) as f64, 600.0 + i as f64);
            }
            r
        };
        let p = write(
            dir.path(),
            "rig.csv",
            &format!("{header}\n{}\n{}\n", row(0.0), row(0.001)),
        );
        let mut cfg = String::new();
        for w in wheels {
            cfg += &format!(
                "[columns.brake_pressure_{w}]\nname = \"P_{w}_MPa\"\ngain = 10.0\n\
                 [columns.wheel_speed_{w}]\nname = \"N_{w}_rpm\"\ngain = 0.10471975511965977\n"
            );
        }
        let cfg_path = write(dir.path(), "calib.toml", &cfg);
        let c = crate::config::Config::load(&cfg_path).unwrap();
        let t = read_trace(&p, &c.columns).unwrap();
        assert!(t.has_wheel_speeds);
        for i in 0..4 {
            let bar = t.inputs[1].brake_pressure[i];
            assert!((bar - 5.0 * (i + 1) as f64).abs() < 1e-12, "{bar} bar");
            let omega = t.obs[1][6 + i];
            let want = (600.0 + i as f64) * std::f64::consts::PI / 30.0;
            assert!((omega - want).abs() < 1e-12, "{omega} rad/s");
        }
        // a misspelt signal in the file is refused with the list of known ones
        let bad = write(
            dir.path(),
            "bad.toml",
            "[columns.wheel_speed_f]\nname = \"x\"\n",
        );
        let e = format!("{:#}", crate::config::Config::load(&bad).unwrap_err());
        assert!(
            e.contains("columns.wheel_speed_f") && e.contains("wheel_speed_fl"),
            "{e}"
        );
    }

    #[test]
    fn clear_errors() {
        let dir = tempfile::tempdir().unwrap();
        let map = ColumnMap::default();
        let head = "time,steering_wheel_angle,vx,vy,ax,ay,yaw_rate\n";
        let e = |text: &str| {
            let p = write(dir.path(), "x.csv", text);
            format!("{:#}", read_trace(&p, &map).unwrap_err())
        };
        assert!(e(&format!("{head}0,0,1,0,0,0,0\n0.001,0,1,0,0,0,nan\n")).contains("not finite"));
        assert!(
            e(&format!("{head}0,0,1,0,0,0,0\n0.001,0,1,0,0,0,x\n")).contains("'x' is not a number")
        );
        assert!(e("time,vx\n0,1\n0.001,1\n").contains("steering_wheel_angle"));
        assert!(e(&format!(
            "{head}0,0,1,0,0,0,0\n0.001,0,1,0,0,0,0\n0.003,0,1,0,0,0,0\n"
        ))
        .contains("uniform"));
        assert!(e(&format!("{head}0,0,1,0,0,0,0\n")).contains("at least 2"));
        let bad: ColumnMap = toml::from_str("speed = { name = \"v\" }").unwrap();
        assert!(bad
            .check()
            .unwrap_err()
            .to_string()
            .contains("columns.speed"));
        let e = read_set(&dir.path().join("nope"), &map)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no such directory"), "{e}");
    }
}
