//! `yawguard batch`: many runs (systems x parameter sweeps) in parallel over
//! the cores (a rayon pool), each in its own run directory, with a progress bar.
//! `yawguard eval` runs its matrix through the same [`run_all`].

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;

use crate::sim::{self, InstanceSummary, RunOptions, Status};
use crate::system::{self, FmuOverride, LoadOptions, Override};

/// `inst.var=a:b:n`: n values evenly spaced from a to b (inclusive).
#[derive(Debug, Clone)]
pub struct Sweep {
    /// `instance.variable`.
    pub target: String,
    /// The values.
    pub values: Vec<f64>,
}

impl std::str::FromStr for Sweep {
    type Err = String;
    fn from_str(s: &str) -> Result<Sweep, String> {
        let bad = || format!("--sweep expects inst.var=a:b:n, got '{s}'");
        let (target, range) = s.split_once('=').ok_or_else(bad)?;
        let parts: Vec<&str> = range.split(':').collect();
        if parts.len() != 3 {
            return Err(bad());
        }
        let a: f64 = parts[0].trim().parse().map_err(|_| bad())?;
        let b: f64 = parts[1].trim().parse().map_err(|_| bad())?;
        let n: usize = parts[2].trim().parse().map_err(|_| bad())?;
        if n == 0 {
            return Err(format!("--sweep {s}: n must be at least 1"));
        }
        let values = (0..n)
            .map(|i| {
                if n == 1 {
                    a
                } else {
                    a + (b - a) * (i as f64) / ((n - 1) as f64)
                }
            })
            .collect();
        Ok(Sweep {
            target: target.trim().to_string(),
            values,
        })
    }
}

/// One planned run.
#[derive(Debug, Clone, Serialize)]
pub struct Job {
    /// The system file.
    pub system: PathBuf,
    /// Its overrides (the sweep point plus `--set`).
    #[serde(serialize_with = "ser_overrides")]
    pub overrides: Vec<Override>,
    /// `--fmu` replacements.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub fmus: Vec<FmuOverride>,
    /// `--map` variable maps.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub maps: Vec<FmuOverride>,
    /// The run directory.
    pub out: PathBuf,
    /// Write result.csv / result.mcap: None as the system file says.
    #[serde(skip)]
    pub csv: Option<bool>,
    /// See `csv`.
    #[serde(skip)]
    pub mcap: Option<bool>,
}

fn ser_overrides<S: serde::Serializer>(o: &[Override], s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut m = s.serialize_map(Some(o.len()))?;
    for x in o {
        m.serialize_entry(&x.target, &x.value)?;
    }
    m.end()
}

/// The result of one run.
#[derive(Debug, Clone, Serialize)]
pub struct JobResult {
    /// The job.
    #[serde(flatten)]
    pub job: Job,
    /// completed, discarded or failed.
    pub status: Status,
    /// The message of an early stop or error.
    pub message: Option<String>,
    /// The metrics.
    pub metrics: serde_json::Map<String, serde_json::Value>,
    /// Per instance: FMU, step multiple, doStep statistics (as in summary.json).
    #[serde(skip)]
    pub instances: Vec<InstanceSummary>,
}

/// Expands systems x sweeps (cartesian product) into jobs under `out`.
pub fn plan(
    systems: &[PathBuf],
    sweeps: &[Sweep],
    sets: &[Override],
    fmus: &[FmuOverride],
    out: &Path,
) -> Vec<Job> {
    let mut points: Vec<Vec<Override>> = vec![Vec::new()];
    for s in sweeps {
        let mut next = Vec::new();
        for p in &points {
            for v in &s.values {
                let mut q = p.clone();
                q.push(Override {
                    target: s.target.clone(),
                    value: format!("{v:?}"),
                });
                next.push(q);
            }
        }
        points = next;
    }
    let mut jobs = Vec::new();
    for sys in systems {
        let stem = sys
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "system".into());
        for (k, p) in points.iter().enumerate() {
            let mut overrides = sets.to_vec();
            overrides.extend(p.iter().cloned());
            let dir = if points.len() == 1 {
                out.join(&stem)
            } else {
                out.join(&stem).join(format!("run_{k:04}"))
            };
            jobs.push(Job {
                system: sys.clone(),
                overrides,
                fmus: fmus.to_vec(),
                maps: Vec::new(),
                out: dir,
                csv: None,
                mcap: None,
            });
        }
    }
    jobs
}

/// Runs one job to completion.
pub fn run_job(job: &Job, stop: Option<f64>) -> JobResult {
    let opts = LoadOptions {
        overrides: job.overrides.clone(),
        stop,
        fmus: job.fmus.clone(),
        maps: job.maps.clone(),
        ..Default::default()
    };
    if let Err(e) = std::fs::create_dir_all(&job.out) {
        return JobResult {
            job: job.clone(),
            status: Status::Failed,
            message: Some(format!("{}: {e}", job.out.display())),
            metrics: Default::default(),
            instances: Vec::new(),
        };
    }
    match system::load(&job.system, &job.out, &opts) {
        Err(e) => JobResult {
            job: job.clone(),
            status: Status::Failed,
            message: Some(e.to_string()),
            metrics: Default::default(),
            instances: Vec::new(),
        },
        Ok(mut sys) => {
            sys.csv = job.csv.unwrap_or(sys.csv);
            sys.mcap = job.mcap.unwrap_or(sys.mcap);
            let out = sim::run(
                sys,
                &RunOptions {
                    out_dir: job.out.clone(),
                    threads: Some(1),
                    bare_names: false,
                },
            );
            JobResult {
                job: job.clone(),
                status: out.summary.status.clone(),
                message: out.summary.message.clone(),
                metrics: out.summary.metrics,
                instances: out.summary.instances,
            }
        }
    }
}

/// One line for a finished run, for when no progress bar shows: `[done/total elapsed]`,
/// the status, the run's wall time and its directory, and the reason when it failed.
fn finished_line(done: usize, total: usize, elapsed_s: f64, wall_s: f64, r: &JobResult) -> String {
    let status = match r.status {
        Status::Completed => "completed",
        Status::Discarded => "stopped by fmi2Discard",
        Status::Failed => "FAILED",
    };
    let secs = elapsed_s.max(0.0).round() as u64;
    let mut line = format!(
        "[{done}/{total} {}m{:02}s] {status} in {wall_s:.1} s: {}",
        secs / 60,
        secs % 60,
        r.job.out.display()
    );
    if r.status == Status::Failed {
        line.push_str(": ");
        line.push_str(r.message.as_deref().unwrap_or("no message"));
    }
    line
}

/// Runs the jobs on a rayon pool of `workers` threads (each run steps serially on its
/// thread). `progress` shows a bar on stderr when stderr is a terminal; without one (no
/// bar asked for, or stderr a file or pipe, where the bar would draw nothing) a line per
/// finished run goes to stderr instead ([`finished_line`]). The results are in the order of
/// `jobs`.
pub fn run_all(jobs: &[Job], workers: usize, stop: Option<f64>, progress: bool) -> Vec<JobResult> {
    let bar = if progress {
        let b = indicatif::ProgressBar::new(jobs.len() as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} runs ({eta} left) {msg}",
        ) {
            b.set_style(style.progress_chars("=> "));
        }
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    // a hidden bar prints nothing, not even its println lines
    let lines = bar.is_hidden();
    let started = std::time::Instant::now();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let workers = workers.clamp(1, jobs.len().max(1));
    let run = || -> Vec<JobResult> {
        jobs.par_iter()
            .map(|job| {
                let t0 = std::time::Instant::now();
                let r = run_job(job, stop);
                let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                if lines {
                    eprintln!(
                        "{}",
                        finished_line(
                            n,
                            jobs.len(),
                            started.elapsed().as_secs_f64(),
                            t0.elapsed().as_secs_f64(),
                            &r
                        )
                    );
                } else if r.status == Status::Failed {
                    bar.println(format!(
                        "run {} failed: {}",
                        job.out.display(),
                        r.message.clone().unwrap_or_default()
                    ));
                }
                bar.inc(1);
                r
            })
            .collect()
    };
    let results = match rayon::ThreadPoolBuilder::new().num_threads(workers).build() {
        Ok(pool) => pool.install(run),
        // no pool of our own (the OS refused threads): rayon's global one
        Err(_) => run(),
    };
    bar.finish_and_clear();
    results
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweeps() {
        let s: Sweep = "plant.mu=0.2:1.0:5".parse().unwrap();
        assert_eq!(s.target, "plant.mu");
        assert_eq!(s.values.len(), 5);
        assert_eq!(s.values[0], 0.2);
        assert_eq!(s.values[4], 1.0);
        assert!("x=1:2".parse::<Sweep>().is_err());
        let jobs = plan(
            &[PathBuf::from("a.toml")],
            &[s, "p.k=1:2:2".parse().unwrap()],
            &[],
            &["plant=other.fmu".parse().unwrap()],
            Path::new("out"),
        );
        assert_eq!(jobs.len(), 10);
        assert_eq!(jobs[9].out, PathBuf::from("out/a/run_0009"));
        assert_eq!(jobs[9].fmus[0].path, PathBuf::from("other.fmu"));
        assert!("plant".parse::<FmuOverride>().is_err());
        assert!("=x.fmu".parse::<FmuOverride>().is_err());
    }

    #[test]
    fn finished_lines_name_the_run_and_a_failure_its_reason() {
        let job = plan(&[PathBuf::from("a.toml")], &[], &[], &[], Path::new("out"))
            .pop()
            .unwrap();
        let mut r = JobResult {
            job,
            status: Status::Completed,
            message: None,
            metrics: Default::default(),
            instances: Vec::new(),
        };
        assert_eq!(
            finished_line(3, 12, 125.4, 9.87, &r),
            "[3/12 2m05s] completed in 9.9 s: out/a"
        );
        r.status = Status::Failed;
        r.message = Some("fmi2DoStep returned fmi2Error".into());
        assert_eq!(
            finished_line(12, 12, 0.2, 0.1, &r),
            "[12/12 0m00s] FAILED in 0.1 s: out/a: fmi2DoStep returned fmi2Error"
        );
    }
}
