//! `yawguard eval`: the closed-loop evaluation of issue 16, the matrix controllers x
//! maneuvers x plants x road friction (and the FMVSS 126 amplitude series) run through the
//! master, then `OUT/eval.json`, `OUT/table.md`, `OUT/table.csv` and `OUT/plots/`.
//!
//! Every run is a system file of `scenarios/` (`<maneuver>_{open,baseline,policy,policy_sf}.toml`)
//! run by [`crate::batch`] (the runs of `yawguard batch`, on a rayon pool with a progress
//! bar) with the overrides of its matrix point: the plant (`--fmu plant=...`,
//! `--map plant=...`, `--params plant=...`, and the filter's brake line, the plant's:
//! `safety_filter.plant_params_file`), the friction (`plant.mu`, `driver.mu`), the controllers' car
//! ([`config::ConfigFile::vehicle`]), the filter's mode, the series amplitude and
//! direction. Every number comes from the run's summary.json: the metrics of the system
//! files (computed by [`crate::metrics`], the FMVSS 126 criteria by the `maneuver` crate)
//! and the doStep statistics. Nothing is simulated or measured here a second time.
//!
//! The FMVSS 126 series needs A, the steering angle for 0.3 g: the slowly increasing steer
//! `sis_open.toml` runs on each series plant, left and right, and its `sis` metric gives
//! each run's angle; A is their mean rounded to 0.1 deg
//! (`maneuver::fmvss126::amplitude_unit`), the amplitudes `amplitude_series(A)`. Whether
//! the lateral-displacement criterion applies to a run (5A and above) is decided here from
//! the run's amplitude; the three criteria themselves are the run's metrics.
//!
//! A control step's time is the sum over the controller's instances (baseline; policy;
//! policy and safety filter) of their mean doStep time, and of their p99 (an upper bound
//! of the p99 of the sum): one invocation of each.

pub mod config;
mod output;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use maneuver::fmvss126::{amplitude_series, amplitude_unit, SisRun, RESPONSIVENESS_FROM_A};
use maneuver::Direction;
use serde::Serialize;
use serde_json::Value;

use crate::batch::{self, Job, JobResult};
use crate::sim::Status;
use crate::system::{FmuOverride, Override};
pub use config::{Config, ControllerDef, PlantSpec, CONTROLLERS, MANEUVERS};

/// How to run an evaluation.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// The output directory.
    pub out: PathBuf,
    /// Parallel runs (default: all cores).
    pub jobs: Option<usize>,
    /// Show a progress bar.
    pub progress: bool,
}

/// One row of eval.json / table.csv: one run of the matrix.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// Plant id.
    pub plant: String,
    /// Maneuver id (`fmvss126`, `jturn`, `free`, `dlc`, `fmvss126_series_<deg>`).
    pub maneuver: String,
    /// Controller id.
    pub controller: String,
    /// Road friction.
    pub mu: f64,
    /// Series runs: the first half-wave, "left" (counter-clockwise) or "right"; else null.
    pub direction: Option<String>,
    /// FMVSS 126 runs: the steering amplitude \[deg\].
    pub amplitude_deg: Option<f64>,
    /// Series runs: the amplitude in units of A.
    pub amplitude_in_a: Option<f64>,
    /// completed, discarded or failed.
    pub status: Status,
    /// Why a run ended early.
    pub message: Option<String>,
    /// Yaw-rate RMSE against the target from 1 s \[deg/s\].
    pub yaw_rate_rmse: Option<f64>,
    /// Its change against the reference controller (baseline) on the same plant, maneuver,
    /// friction and direction \[%\].
    pub yaw_rate_rmse_change_pct: Option<f64>,
    /// Largest |side slip| \[deg\].
    pub beta_max_abs: Option<f64>,
    /// Largest |slip ratio| of the four wheels.
    pub slip_ratio_max_abs: Option<f64>,
    /// 1 ms steps with some wheel over the safety filter's slip limits.
    pub slip_violation_steps: Option<f64>,
    /// FMVSS 126 runs: yaw rate 1.000 s after COS over the first peak.
    pub fmvss126_ratio_1000: Option<f64>,
    /// ... 1.750 s after COS.
    pub fmvss126_ratio_1750: Option<f64>,
    /// Lateral displacement 1.07 s after BOS \[m\].
    pub fmvss126_lateral_displacement: Option<f64>,
    /// Criterion S5.2.1 (ratio at 1.000 s <= 0.35).
    pub fmvss126_pass_ratio_1000: Option<bool>,
    /// Criterion S5.2.2 (ratio at 1.750 s <= 0.20).
    pub fmvss126_pass_ratio_1750: Option<bool>,
    /// Criterion S5.2.3 (displacement >= 1.83 m); null where it does not apply (below 5A).
    pub fmvss126_pass_displacement: Option<bool>,
    /// Every applicable criterion passes (null for the other maneuvers).
    pub fmvss126_pass: Option<bool>,
    /// Why the FMVSS 126 evaluation failed, if it did.
    pub fmvss126_error: Option<String>,
    /// vx at t = 0 [m/s].
    pub speed_initial: Option<f64>,
    /// vx at the end [m/s].
    pub speed_final: Option<f64>,
    /// speed_initial - speed_final [m/s].
    pub speed_lost: Option<f64>,
    /// Mean time of one control step (sum over the controller's instances of their mean
    /// doStep time) \[us\]; null for open loop.
    pub step_time_mean_us: Option<f64>,
    /// Sum of the instances' p99 doStep times \[us\].
    pub step_time_p99_us: Option<f64>,
    /// Per controller instance: doStep mean and p99 \[us\] and calls.
    pub step_times: BTreeMap<String, Value>,
    /// Every metric of the run's summary.json.
    pub metrics: serde_json::Map<String, Value>,
    /// The run directory.
    pub run_dir: PathBuf,
    /// result.csv was written (the plotted runs).
    #[serde(skip)]
    pub recorded: bool,
}

/// A from the slowly increasing steer on one plant.
#[derive(Debug, Clone, Serialize)]
pub struct AmplitudeUnit {
    /// Plant id.
    pub plant: String,
    /// A \[deg\] (rounded to 0.1 deg), or null if the SIS failed.
    pub a_deg: Option<f64>,
    /// The angle at 0.3 g of the left and the right run \[deg\].
    pub runs_deg: Vec<Option<f64>>,
    /// Speed at the end of each SIS run [m/s] (the car coasts from 80 km/h).
    pub speed_final: Vec<Option<f64>>,
    /// Why A is missing.
    pub error: Option<String>,
    /// The series amplitudes \[deg\].
    pub amplitudes_deg: Vec<f64>,
}

/// The series verdict of one controller on one plant.
#[derive(Debug, Clone, Serialize)]
pub struct SeriesVerdict {
    /// Plant id.
    pub plant: String,
    /// Controller id.
    pub controller: String,
    /// Runs (amplitudes x directions).
    pub runs: usize,
    /// Runs that passed every applicable criterion.
    pub passed: usize,
    /// Every run passed.
    pub pass: bool,
    /// The failed runs: maneuver id, direction, failed criteria.
    pub failures: Vec<Value>,
}

/// What `eval` wrote and found.
#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    /// The rows.
    pub rows: Vec<Row>,
    /// A per series plant.
    pub amplitude_unit: Vec<AmplitudeUnit>,
    /// Series verdicts.
    pub series: Vec<SeriesVerdict>,
    /// The configuration as run (paths, the controllers' car).
    pub config: Value,
    /// Wall time \[s\].
    pub wall_time_s: f64,
    /// Parallel runs and the machine's load average (/proc/loadavg) at the start and the
    /// end: the doStep times are those of a shared machine.
    pub machine: Value,
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "?".into())
}

/// The id of a series run's maneuver: `fmvss126_series_<deg>` (up to 2 decimals).
pub fn series_id(amplitude_deg: f64) -> String {
    let s = format!("{amplitude_deg:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    format!("fmvss126_series_{s}")
}

fn set(target: &str, value: impl std::fmt::Display) -> Override {
    Override {
        target: target.to_string(),
        value: value.to_string(),
    }
}

fn num(v: f64) -> String {
    format!("{v:?}")
}

/// The overrides that give a controller's system the car the controllers know: the
/// driver's target its linear handling (`dynamics::linear_handling`, as
/// `control::target::TargetParams::for_vehicle` takes it: the understeer gradient at least
/// 0), the baseline its `vehicle_file`, the filter its `params_file`.
fn vehicle_sets(vehicle: &Path, c: &ControllerDef) -> Result<Vec<Override>, String> {
    let pset = dynamics::ParameterSet::load(vehicle)
        .map_err(|e| format!("vehicle = {}: {e}", vehicle.display()))?;
    let lin = dynamics::linear_handling(pset.params());
    let mut out = vec![
        set("driver.steering_ratio", num(lin.steering_ratio)),
        set("driver.wheelbase", num(lin.wheelbase)),
        set(
            "driver.understeer_gradient",
            num(lin.understeer_gradient.max(0.0)),
        ),
    ];
    let path = vehicle.display().to_string();
    if c.instances.contains(&"baseline") {
        out.push(set("baseline.vehicle_file", &path));
    }
    if c.instances.contains(&"safety_filter") {
        out.push(set("safety_filter.params_file", &path));
    }
    Ok(out)
}

/// The safety filter's `plant_params_file` on plant `p`: the brake line the filter predicts
/// is the plant's. plant7 (no `fmu`) with a `params` file: that file; plant7 without one:
/// none (the filter's start value, the Vehicle7 defaults plant7 then runs with, no brake
/// line); another plant FMU, which is not Vehicle7: the controllers' car `vehicle`, the set
/// fitted to it (an error without one).
fn plant_brake_line(p: &PlantSpec, vehicle: Option<&Path>) -> Result<Option<Override>, String> {
    let file = match (&p.fmu, &p.params) {
        (None, None) => return Ok(None),
        (None, Some(f)) => f.as_path(),
        (Some(_), _) => vehicle.ok_or_else(|| {
            format!(
                "plant {}: the safety filter predicts the brake line of the set fitted to a plant \
                 that is not plant7: give `vehicle`",
                p.id
            )
        })?,
    };
    Ok(Some(set("safety_filter.plant_params_file", file.display())))
}

/// A planned run and the row it becomes.
struct Point {
    plant: String,
    maneuver: String,
    controller: ControllerDef,
    mu: f64,
    direction: Option<i32>,
    amplitude_deg: Option<f64>,
    amplitude_in_a: Option<f64>,
    record: bool,
}

/// What a plant changes in its runs.
struct PlantRuns {
    fmus: Vec<FmuOverride>,
    maps: Vec<FmuOverride>,
    sets: Vec<Override>,
}

struct Planner<'a> {
    cfg: &'a Config,
    out: &'a Path,
    /// Per plant: `--fmu`, `--map` (both for the `plant` instance) and the parameter file's
    /// overrides.
    plant_sets: BTreeMap<String, PlantRuns>,
    /// Per plant: its `set` entries (applied where the run has the instance).
    plant_extra: BTreeMap<String, Vec<Override>>,
}

impl Planner<'_> {
    #[allow(clippy::too_many_arguments)]
    fn job(
        &self,
        system: PathBuf,
        plant: &str,
        c: &ControllerDef,
        mu: f64,
        extra: Vec<Override>,
        dir: PathBuf,
        record: bool,
    ) -> Result<Job, String> {
        let runs = &self.plant_sets[plant];
        let mut overrides = runs.sets.clone();
        overrides.extend(c.sets.iter().map(|(k, v)| set(k, v)));
        if c.instances.contains(&"safety_filter") {
            let spec = self.cfg.plants.iter().find(|p| p.id == plant);
            if let Some(o) = spec
                .map(|p| plant_brake_line(p, self.cfg.vehicle.as_deref()))
                .transpose()?
                .flatten()
            {
                overrides.push(o);
            }
        }
        overrides.extend(
            self.plant_extra[plant]
                .iter()
                .filter(|o| {
                    let inst = o.target.split('.').next().unwrap_or("");
                    inst == "plant" || inst == "driver" || c.instances.contains(&inst)
                })
                .cloned(),
        );
        if let Some(v) = &self.cfg.vehicle {
            overrides.extend(vehicle_sets(v, c)?);
        }
        overrides.push(set("plant.mu", num(mu)));
        overrides.push(set("driver.mu", num(mu)));
        overrides.extend(extra);
        overrides.extend(self.cfg.set.iter().cloned());
        Ok(Job {
            system,
            overrides,
            fmus: runs.fmus.clone(),
            maps: runs.maps.clone(),
            out: self.out.join("runs").join(dir),
            csv: Some(record),
            mcap: Some(false),
        })
    }
}

fn mu_dir(mu: f64) -> String {
    format!("mu{}", num(mu).replace('.', "_"))
}

fn metric_f64(m: &serde_json::Map<String, Value>, k: &str) -> Option<f64> {
    m.get(k).and_then(Value::as_f64)
}

fn metric_bool(m: &serde_json::Map<String, Value>, k: &str) -> Option<bool> {
    m.get(k).and_then(Value::as_bool)
}

fn row_of(p: &Point, r: &JobResult) -> Row {
    let m = &r.metrics;
    let f = |k: &str| metric_f64(m, k);
    let mut step_times = BTreeMap::new();
    let (mut mean, mut p99) = (0.0, 0.0);
    let mut found = 0;
    for name in p.controller.instances {
        if let Some(i) = r.instances.iter().find(|i| i.name == *name) {
            mean += i.do_step.mean_us;
            p99 += i.do_step.p99_us;
            found += 1;
            step_times.insert(
                name.to_string(),
                serde_json::json!({"mean_us": i.do_step.mean_us, "p99_us": i.do_step.p99_us,
                                   "count": i.do_step.count, "every": i.every}),
            );
        }
    }
    let timed = found > 0 && found == p.controller.instances.len();
    let is_fmvss = p.maneuver.starts_with("fmvss126");
    let (mut pass_disp, mut pass) = (None, None);
    if is_fmvss {
        pass_disp = metric_bool(m, "fmvss126_pass_displacement");
        let applies = p
            .amplitude_in_a
            .is_none_or(|a| a >= RESPONSIVENESS_FROM_A - 1e-9);
        if !applies {
            pass_disp = None;
        }
        pass = match (
            metric_bool(m, "fmvss126_pass_ratio_1000"),
            metric_bool(m, "fmvss126_pass_ratio_1750"),
        ) {
            (Some(a), Some(b)) => Some(a && b && pass_disp.unwrap_or(true)),
            _ => metric_bool(m, "fmvss126_pass").map(|_| false),
        };
        if r.status == Status::Failed {
            pass = Some(false);
        }
    }
    let speed_lost = match (f("speed_initial"), f("speed_final")) {
        (Some(a), Some(b)) => Some(a - b),
        _ => None,
    };
    Row {
        plant: p.plant.clone(),
        maneuver: p.maneuver.clone(),
        controller: p.controller.id.to_string(),
        mu: p.mu,
        direction: p
            .direction
            .map(|d| if d > 0 { "left" } else { "right" }.to_string()),
        amplitude_deg: p.amplitude_deg,
        amplitude_in_a: p.amplitude_in_a,
        status: r.status.clone(),
        message: r.message.clone(),
        yaw_rate_rmse: f("yaw_rate_rmse"),
        yaw_rate_rmse_change_pct: None,
        beta_max_abs: f("beta_max_abs"),
        slip_ratio_max_abs: f("slip_ratio_max_abs"),
        slip_violation_steps: f("slip_violation_steps"),
        fmvss126_ratio_1000: f("fmvss126_ratio_1000"),
        fmvss126_ratio_1750: f("fmvss126_ratio_1750"),
        fmvss126_lateral_displacement: f("fmvss126_lateral_displacement"),
        fmvss126_pass_ratio_1000: metric_bool(m, "fmvss126_pass_ratio_1000"),
        fmvss126_pass_ratio_1750: metric_bool(m, "fmvss126_pass_ratio_1750"),
        fmvss126_pass_displacement: pass_disp,
        fmvss126_pass: pass,
        fmvss126_error: m
            .get("fmvss126_error")
            .and_then(Value::as_str)
            .map(str::to_string),
        speed_initial: f("speed_initial"),
        speed_final: f("speed_final"),
        speed_lost,
        step_time_mean_us: timed.then_some(mean),
        step_time_p99_us: timed.then_some(p99),
        step_times,
        metrics: m.clone(),
        run_dir: r.job.out.clone(),
        recorded: p.record && r.status != Status::Failed,
    }
}

/// Runs the slowly increasing steer on each series plant; A per plant.
fn amplitude_units(
    planner: &Planner,
    plants: &[String],
    explicit: &Option<Vec<f64>>,
    workers: usize,
    progress: bool,
) -> Result<Vec<AmplitudeUnit>, String> {
    let cfg = planner.cfg;
    let open = CONTROLLERS[0];
    let mut jobs = Vec::new();
    for p in plants {
        for d in [1, -1] {
            jobs.push(
                planner.job(
                    cfg.systems.join("sis_open.toml"),
                    p,
                    &open,
                    cfg.nominal_mu(),
                    vec![set("driver.direction", d)],
                    PathBuf::from(p)
                        .join(mu_dir(cfg.nominal_mu()))
                        .join(format!("sis_{}", if d > 0 { "left" } else { "right" })),
                    false,
                )?,
            );
        }
    }
    let results = batch::run_all(&jobs, workers, cfg.stop, progress);
    let mut out = Vec::new();
    for (k, p) in plants.iter().enumerate() {
        let rs = &results[2 * k..2 * k + 2];
        let angles: Vec<Option<f64>> = rs
            .iter()
            .map(|r| metric_f64(&r.metrics, "sis_angle_at_0_3g"))
            .collect();
        let errors: Vec<String> = rs
            .iter()
            .filter_map(|r| {
                r.metrics
                    .get("sis_error")
                    .and_then(Value::as_str)
                    .map(str::to_string)
                    .or_else(|| {
                        (r.status == Status::Failed).then(|| r.message.clone().unwrap_or_default())
                    })
            })
            .collect();
        let speed_final = rs
            .iter()
            .map(|r| metric_f64(&r.metrics, "speed_final"))
            .collect();
        let a = if angles.iter().all(Option::is_some) {
            let runs = angles
                .iter()
                .zip([Direction::Left, Direction::Right])
                .map(|(a, direction)| SisRun {
                    direction,
                    angle_at_a_g: a.unwrap_or(0.0).to_radians(),
                    slope: f64::NAN,
                    samples: 0,
                })
                .collect();
            Some(amplitude_unit(runs).a)
        } else {
            None
        };
        let amplitudes_deg = match (explicit, a) {
            (Some(x), _) => x.clone(),
            (None, Some(a)) => amplitude_series(a).iter().map(|x| x.to_degrees()).collect(),
            (None, None) => Vec::new(),
        };
        out.push(AmplitudeUnit {
            plant: p.clone(),
            a_deg: a.map(f64::to_degrees),
            runs_deg: angles,
            speed_final,
            error: (!errors.is_empty()).then(|| errors.join("; ")),
            amplitudes_deg,
        });
    }
    Ok(out)
}

/// Checks a plant's map against its FMU once, before the runs: its warnings (an entry naming
/// a variable the FMU lacks) are printed once, not hidden in every run's summary.json, and a
/// map none of whose names the FMU has (a map for another FMU, or a forgotten `--fmu`) is an
/// error.
fn check_map(id: &str, fmu: &Path, map: &crate::map::VarMap) -> Result<(), String> {
    let mut model = crate::fmu::read_model(fmu).map_err(|e| format!("plant {id}: {e}"))?;
    let warnings = model
        .apply_map(map)
        .map_err(|e| format!("plant {id}: {}", e.join("; ")))?;
    if !map.entries.is_empty() && warnings.len() == map.entries.len() {
        return Err(format!(
            "plant {id}: map {}: {} has none of the variables it names (is this the FMU the map \
             is for? eval's --fmu {id}=FMU sets the plant's FMU)",
            map.file.display(),
            fmu.display()
        ));
    }
    for w in warnings {
        eprintln!("warning: plant {id}: {w}");
    }
    Ok(())
}

/// Runs the matrix of `cfg` and writes eval.json, table.md, table.csv and the plots into
/// `opts.out`.
pub fn eval(cfg: &Config, opts: &EvalOptions) -> Result<EvalReport, String> {
    let started = std::time::Instant::now();
    let load_start = load_average();
    let missing = cfg.missing_files();
    if !missing.is_empty() {
        let list: Vec<String> = missing.iter().map(|p| p.display().to_string()).collect();
        return Err(format!(
            "missing: {} (FMUs: cargo run --release -p packaging; the default matrix runs from \
             the repository's root)",
            list.join(", ")
        ));
    }
    std::fs::create_dir_all(&opts.out).map_err(|e| format!("{}: {e}", opts.out.display()))?;
    let mut plant_sets = BTreeMap::new();
    let mut plant_extra = BTreeMap::new();
    for p in &cfg.plants {
        let on_plant = |f: &Option<PathBuf>| -> Vec<FmuOverride> {
            f.iter()
                .map(|f| FmuOverride {
                    instance: "plant".into(),
                    path: f.clone(),
                })
                .collect()
        };
        if let Some(m) = &p.map {
            // a malformed map stops the evaluation here, not in each of its runs
            let map =
                crate::map::VarMap::load(m).map_err(|e| format!("plant {}: map: {e}", p.id))?;
            if let Some(fmu) = &p.fmu {
                check_map(&p.id, fmu, &map)?;
            }
        }
        let sets = crate::system::params_overrides(&on_plant(&p.params))?;
        plant_sets.insert(
            p.id.clone(),
            PlantRuns {
                fmus: on_plant(&p.fmu),
                maps: on_plant(&p.map),
                sets,
            },
        );
        let extra = p
            .set
            .iter()
            .map(|s| {
                s.parse::<Override>()
                    .map_err(|e| format!("plant {}: set: {e}", p.id))
            })
            .collect::<Result<Vec<_>, _>>()?;
        plant_extra.insert(p.id.clone(), extra);
    }
    let planner = Planner {
        cfg,
        out: &opts.out,
        plant_sets,
        plant_extra,
    };
    let workers = opts
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));

    let units = match &cfg.series {
        Some(s) if !s.plants.is_empty() => amplitude_units(
            &planner,
            &s.plants,
            &s.amplitudes_deg,
            workers,
            opts.progress,
        )?,
        _ => Vec::new(),
    };

    let mut points = Vec::new();
    let mut jobs = Vec::new();
    for p in &cfg.plants {
        for &mu in &cfg.mu {
            for (m, _) in &cfg.maneuvers {
                for c in &cfg.controllers {
                    let record =
                        cfg.plot_plant.as_deref() == Some(p.id.as_str()) && mu == cfg.nominal_mu();
                    jobs.push(planner.job(
                        cfg.system_file(m, c),
                        &p.id,
                        c,
                        mu,
                        Vec::new(),
                        PathBuf::from(&p.id).join(mu_dir(mu)).join(m).join(c.id),
                        record,
                    )?);
                    points.push(Point {
                        plant: p.id.clone(),
                        maneuver: m.to_string(),
                        controller: *c,
                        mu,
                        direction: None,
                        amplitude_deg: (*m == "fmvss126").then_some(100.0),
                        amplitude_in_a: None,
                        record,
                    });
                }
            }
        }
    }
    if let Some(series) = &cfg.series {
        for u in &units {
            for &amp in &u.amplitudes_deg {
                for &d in &series.directions {
                    for c in &series.controllers {
                        let id = series_id(amp);
                        let side = if d > 0 { "left" } else { "right" };
                        jobs.push(
                            planner.job(
                                cfg.system_file("fmvss126", c),
                                &u.plant,
                                c,
                                cfg.nominal_mu(),
                                vec![
                                    set("driver.amplitude", num(amp.to_radians())),
                                    set("driver.direction", d),
                                ],
                                PathBuf::from(&u.plant)
                                    .join(mu_dir(cfg.nominal_mu()))
                                    .join(format!("{id}_{side}"))
                                    .join(c.id),
                                false,
                            )?,
                        );
                        points.push(Point {
                            plant: u.plant.clone(),
                            maneuver: id,
                            controller: *c,
                            mu: cfg.nominal_mu(),
                            direction: Some(d),
                            amplitude_deg: Some(amp),
                            amplitude_in_a: u.a_deg.map(|a| amp / a),
                            record: false,
                        });
                    }
                }
            }
        }
    }
    let results = batch::run_all(&jobs, workers, cfg.stop, opts.progress);
    let mut rows: Vec<Row> = points
        .iter()
        .zip(&results)
        .map(|(p, r)| row_of(p, r))
        .collect();
    // the change against the reference controller at the same point
    let key = |r: &Row| {
        (
            r.plant.clone(),
            r.maneuver.clone(),
            r.mu.to_bits(),
            r.direction.clone(),
        )
    };
    let refs: BTreeMap<_, f64> = rows
        .iter()
        .filter(|r| r.controller == cfg.reference_controller)
        .filter_map(|r| r.yaw_rate_rmse.map(|v| (key(r), v)))
        .collect();
    for r in &mut rows {
        if let (Some(v), Some(b)) = (r.yaw_rate_rmse, refs.get(&key(r))) {
            if *b > 0.0 {
                r.yaw_rate_rmse_change_pct = Some(100.0 * (v / b - 1.0));
            }
        }
    }
    let series = series_verdicts(&rows);
    let report = EvalReport {
        rows,
        amplitude_unit: units,
        series,
        config: serde_json::json!({
            "systems": cfg.systems,
            "vehicle": cfg.vehicle,
            "controllers": cfg.controllers.iter().map(|c| c.id).collect::<Vec<_>>(),
            "maneuvers": cfg.maneuvers.iter().map(|m| m.0).collect::<Vec<_>>(),
            "plants": cfg.plants.iter().map(|p| serde_json::json!({"id": p.id, "fmu": p.fmu, "map": p.map, "params": p.params})).collect::<Vec<_>>(),
            "mu": cfg.mu,
            "reference_controller": cfg.reference_controller,
            "stop": cfg.stop,
            "set": cfg.set.iter().map(|o| format!("{}={}", o.target, o.value)).collect::<Vec<_>>(),
        }),
        wall_time_s: started.elapsed().as_secs_f64(),
        machine: serde_json::json!({
            "jobs": workers,
            "cores": std::thread::available_parallelism().map_or(1, |n| n.get()),
            "load_average_start": load_start,
            "load_average_end": load_average(),
        }),
    };
    output::write_all(cfg, &report, &opts.out)?;
    Ok(report)
}

/// Per plant and controller: how many series runs passed, and which failed on what.
fn series_verdicts(rows: &[Row]) -> Vec<SeriesVerdict> {
    let mut out: Vec<SeriesVerdict> = Vec::new();
    for r in rows.iter().filter(|r| r.direction.is_some()) {
        let k = out
            .iter()
            .position(|v| v.plant == r.plant && v.controller == r.controller)
            .unwrap_or_else(|| {
                out.push(SeriesVerdict {
                    plant: r.plant.clone(),
                    controller: r.controller.clone(),
                    runs: 0,
                    passed: 0,
                    pass: true,
                    failures: Vec::new(),
                });
                out.len() - 1
            });
        let v = &mut out[k];
        v.runs += 1;
        if r.fmvss126_pass == Some(true) {
            v.passed += 1;
        } else {
            v.pass = false;
            let mut failed = Vec::new();
            if r.fmvss126_pass_ratio_1000 != Some(true) {
                failed.push("ratio_1000");
            }
            if r.fmvss126_pass_ratio_1750 != Some(true) {
                failed.push("ratio_1750");
            }
            if r.fmvss126_pass_displacement == Some(false) {
                failed.push("displacement");
            }
            v.failures.push(serde_json::json!({
                "maneuver": r.maneuver, "direction": r.direction, "amplitude_deg": r.amplitude_deg,
                "failed": failed, "error": r.fmvss126_error, "status": r.status,
            }));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_ids() {
        assert_eq!(series_id(270.0), "fmvss126_series_270");
        assert_eq!(series_id(37.5), "fmvss126_series_37.5");
        assert_eq!(series_id(34.95), "fmvss126_series_34.95");
        assert_eq!(series_id(40.000000001), "fmvss126_series_40");
        assert_eq!(mu_dir(0.5), "mu0_5");
    }

    /// The default matrix's plants give the filter the plant's brake line: plant7 nothing (its
    /// defaults, no line), plant7_calibrated its `params` file, the reference plant the
    /// controllers' car; a plant `fmu` without `vehicle` is an error naming the plant.
    #[test]
    fn the_filter_gets_the_plants_brake_line() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let text = std::fs::read_to_string(dir.join("eval.toml")).unwrap();
        let cfg = Config::parse(&text, "eval.toml", &dir).unwrap();
        let calibrated = std::path::absolute(dir.join("calibrated/params.toml")).unwrap();
        assert_eq!(cfg.vehicle.as_deref(), Some(calibrated.as_path()));
        let line = |id: &str| {
            let p = cfg.plants.iter().find(|p| p.id == id).unwrap();
            plant_brake_line(p, cfg.vehicle.as_deref())
                .unwrap()
                .map(|o| (o.target, o.value))
        };
        let want = Some((
            "safety_filter.plant_params_file".to_string(),
            calibrated.display().to_string(),
        ));
        assert_eq!(line("plant7"), None);
        assert_eq!(line("plant7_calibrated"), want);
        assert_eq!(line("reference"), want);
        let reference = cfg.plants.iter().find(|p| p.id == "reference").unwrap();
        let e = plant_brake_line(reference, None).unwrap_err();
        assert!(
            e.contains("plant reference") && e.contains("vehicle"),
            "{e}"
        );
    }
}
