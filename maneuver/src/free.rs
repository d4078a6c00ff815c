//! Free driving: a seeded, human-like random steering generator, and the replay of a
//! recorded steering trace.
//!
//! The generator follows the finding that a human driver's steering is a sequence of
//! corrections, each with a bell-shaped steering-rate profile, whose duration is nearly
//! constant while the peak rate grows with the size of the correction (Benderius & Markkula,
//! "Evidence for a fundamental property of steering", Proc. HFES Annual Meeting 58(1), 2014).
//! Here each correction moves the steering-wheel angle from one target to the next along a
//! minimum-jerk profile S(u) = 10u^3 - 15u^4 + 6u^5 (Flash & Hogan, J. Neurosci. 5(7), 1985),
//! whose rate is bell-shaped with peak 1.875 |change| / duration. Targets are Gaussian with
//! a given standard deviation, clipped to the amplitude limit; corrections start at random
//! intervals and never overlap, so the angle and rate limits hold by construction:
//!
//! - amplitude: |angle| <= max_amplitude (the angle always lies between two targets);
//! - rate: a correction lasts max(1/bandwidth, 1.875 |change| / max_rate);
//! - bandwidth: a correction of duration D carries its energy below about 1/D, so
//!   `bandwidth` \[Hz\] sets the shortest correction.
//!
//! The default numbers are ours, for brisk country-road driving at 80 km/h; they are not
//! measured statistics.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Settings of the human-like steering generator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HumanParams {
    /// Seed of the ChaCha8 generator.
    pub seed: u64,
    /// Standard deviation of the correction targets \[rad\] (default 30 deg).
    pub rms_amplitude: f64,
    /// Largest |angle| \[rad\] (default 120 deg).
    pub max_amplitude: f64,
    /// Largest steering-wheel rate [rad/s] (default 400 deg/s).
    pub max_rate: f64,
    /// Bandwidth \[Hz\]: the shortest correction lasts 1/bandwidth (default 2.5 Hz, 0.4 s).
    pub bandwidth: f64,
    /// Mean time between the starts of corrections \[s\] (default 1.2 s; drawn uniformly in
    /// 0.5..1.5 times it).
    pub mean_interval: f64,
    /// When the first correction starts \[s\].
    pub start_time: f64,
    /// How long corrections are generated \[s\]; the last target is held after it.
    pub duration: f64,
}

impl Default for HumanParams {
    fn default() -> Self {
        HumanParams {
            seed: 1,
            rms_amplitude: 30.0 * PI / 180.0,
            max_amplitude: 120.0 * PI / 180.0,
            max_rate: 400.0 * PI / 180.0,
            bandwidth: 2.5,
            mean_interval: 1.2,
            start_time: 0.5,
            duration: 600.0,
        }
    }
}

/// One steering correction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Correction {
    /// Start \[s\].
    pub t0: f64,
    /// Duration \[s\].
    pub duration: f64,
    /// Angle before \[rad\].
    pub from: f64,
    /// Angle after \[rad\].
    pub to: f64,
}

fn min_jerk(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
}

/// The human-like steering generator: its corrections, drawn once from the seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HumanSteering {
    /// Its settings.
    pub params: HumanParams,
    /// The corrections, in time order, not overlapping.
    pub corrections: Vec<Correction>,
}

impl HumanSteering {
    /// Draws the corrections for `params` (the same seed gives the same steering).
    pub fn new(params: HumanParams) -> Self {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(params.seed);
        let mut corrections = Vec::new();
        let mut t = params.start_time;
        let mut from = 0.0;
        let end = params.start_time + params.duration.max(0.0);
        let d_min = 1.0 / params.bandwidth.max(1e-3);
        while t < end {
            // Box-Muller: a standard normal from two uniforms in (0, 1].
            let u1: f64 = 1.0 - rng.random::<f64>();
            let u2: f64 = rng.random::<f64>();
            let z = (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos();
            let to = (params.rms_amplitude * z).clamp(-params.max_amplitude, params.max_amplitude);
            let duration = d_min.max(1.875 * (to - from).abs() / params.max_rate.max(1e-9));
            corrections.push(Correction {
                t0: t,
                duration,
                from,
                to,
            });
            let gap = params.mean_interval * (0.5 + rng.random::<f64>());
            t += gap.max(duration);
            from = to;
        }
        HumanSteering {
            params,
            corrections,
        }
    }

    /// Steering-wheel angle \[rad\] at `t`.
    pub fn angle(&self, t: f64) -> f64 {
        let i = self.corrections.partition_point(|c| c.t0 <= t);
        if i == 0 {
            return 0.0;
        }
        let c = &self.corrections[i - 1];
        c.from + (c.to - c.from) * min_jerk((t - c.t0) / c.duration)
    }
}

/// Why a steering trace could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReplayError {
    /// The file could not be read.
    #[error("steering trace {path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// The content is not a valid trace.
    #[error("steering trace, line {line}: {message}")]
    Format {
        /// 1-based line number.
        line: usize,
        /// What was expected.
        message: String,
    },
}

/// The 1-based line of the first record at or after byte `at` of `text`: blank lines and
/// `#` comment lines are passed over, as the CSV reader does.
fn line_at(text: &str, at: u64) -> u64 {
    let mut pos = (at as usize).min(text.len());
    while pos < text.len() {
        let line = text[pos..].split('\n').next().unwrap_or("");
        if !(line.trim().is_empty() || line.starts_with('#')) {
            break;
        }
        pos += line.len() + 1;
    }
    let pos = pos.min(text.len());
    1 + text.as_bytes()[..pos]
        .iter()
        .filter(|&&b| b == b'\n')
        .count() as u64
}

/// A recorded steering trace (CSV with a header row naming `time` \[s\] and
/// `steering_wheel_angle` \[rad\], in any column order; CONVENTIONS.md "Time series"), replayed
/// by linear interpolation and held at its first and last values outside its time span.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SteeringTable {
    /// Times \[s\], strictly increasing.
    pub time: Vec<f64>,
    /// Steering-wheel angles \[rad\].
    pub angle: Vec<f64>,
}

impl SteeringTable {
    /// Parses CSV text (the `csv` crate reads it: quoting, surrounding spaces, blank lines
    /// and `#` comment lines are handled there; extra columns are ignored).
    pub fn from_csv(text: &str) -> Result<Self, ReplayError> {
        let fmt = |line: u64, message: String| ReplayError::Format {
            line: line as usize,
            message,
        };
        // csv's positions point where it began reading, before the blank and comment lines
        // it skipped, and its line count leaves those lines out: find the line from the byte.
        let line_of = |p: Option<&csv::Position>| p.map_or(1, |p| line_at(text, p.byte()));
        let mut rd = csv::ReaderBuilder::new()
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(text.as_bytes());
        let header = rd
            .headers()
            .map_err(|e| fmt(line_of(e.position()), e.to_string()))?
            .clone();
        if header.iter().all(str::is_empty) {
            return Err(fmt(1, "empty file; expected a header row".into()));
        }
        let hl = line_of(header.position());
        let find = |name: &str| {
            header.iter().position(|c| c == name).ok_or_else(|| {
                let cols: Vec<&str> = header.iter().collect();
                fmt(
                    hl,
                    format!("header {cols:?} has no column '{name}' (need 'time' and 'steering_wheel_angle')"),
                )
            })
        };
        let (it, ia) = (find("time")?, find("steering_wheel_angle")?);
        let (mut time, mut angle) = (Vec::new(), Vec::new());
        for row in rd.records() {
            let row = row.map_err(|e| fmt(line_of(e.position()), e.to_string()))?;
            let ln = line_of(row.position());
            let get = |i: usize, name: &str| -> Result<f64, ReplayError> {
                let s = row.get(i).ok_or_else(|| {
                    fmt(
                        ln,
                        format!("{} fields, no '{name}' (column {})", row.len(), i + 1),
                    )
                })?;
                let v: f64 = s
                    .parse()
                    .map_err(|_| fmt(ln, format!("'{s}' in column '{name}' is not a number")))?;
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(fmt(ln, format!("'{name}' is {v}; finite values only")))
                }
            };
            let (t, a) = (get(it, "time")?, get(ia, "steering_wheel_angle")?);
            if let Some(&last) = time.last() {
                if t <= last {
                    return Err(fmt(
                        ln,
                        format!("time {t} does not increase (previous {last})"),
                    ));
                }
            }
            time.push(t);
            angle.push(a);
        }
        if time.is_empty() {
            return Err(fmt(hl, "no data rows after the header".into()));
        }
        Ok(SteeringTable { time, angle })
    }

    /// Reads and parses a CSV file.
    pub fn load(path: &std::path::Path) -> Result<Self, ReplayError> {
        Self::load_with(path, |p| std::fs::read_to_string(p))
    }

    /// [`SteeringTable::load`] with the file read by `read` (as `std::fs::read_to_string`),
    /// for a caller that keeps what it read (the driver FMU keeps the table while the file
    /// reads the same).
    pub fn load_with(
        path: &std::path::Path,
        read: impl FnOnce(&std::path::Path) -> std::io::Result<String>,
    ) -> Result<Self, ReplayError> {
        let text = read(path).map_err(|e| ReplayError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_csv(&text).map_err(|e| match e {
            ReplayError::Format { line, message } => ReplayError::Format {
                line,
                message: format!("{}: {message}", path.display()),
            },
            other => other,
        })
    }

    /// Steering-wheel angle \[rad\] at `t`.
    pub fn angle(&self, t: f64) -> f64 {
        crate::interpolate(&self.time, &self.angle, t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(h: &HumanSteering, dt: f64, n: usize) -> Vec<f64> {
        (0..n).map(|i| h.angle(i as f64 * dt)).collect()
    }

    #[test]
    fn seeded_and_reproducible() {
        let p = HumanParams::default();
        let a = HumanSteering::new(p);
        let b = HumanSteering::new(p);
        assert_eq!(a, b);
        let c = HumanSteering::new(HumanParams { seed: 2, ..p });
        assert_ne!(a.corrections, c.corrections);
    }

    #[test]
    fn respects_amplitude_rate_and_bandwidth() {
        let p = HumanParams {
            duration: 300.0,
            ..HumanParams::default()
        };
        let h = HumanSteering::new(p);
        let dt = 1e-3;
        let x = sample(&h, dt, 300_000);
        let max = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(max <= p.max_amplitude + 1e-12);
        let rate = x
            .windows(2)
            .fold(0.0f64, |m, w| m.max((w[1] - w[0]).abs() / dt));
        assert!(rate <= p.max_rate * 1.001, "rate {rate}");
        for c in &h.corrections {
            assert!(c.duration >= 1.0 / p.bandwidth - 1e-12);
        }
        for w in h.corrections.windows(2) {
            assert!(w[1].t0 >= w[0].t0 + w[0].duration - 1e-12, "overlap");
        }
        // The spread is of the order of the target deviation (clipping makes it smaller).
        let rms = (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
        assert!(
            rms > 0.5 * p.rms_amplitude && rms < 1.2 * p.rms_amplitude,
            "rms {rms}"
        );
        // Starts at zero, continuous.
        assert_eq!(h.angle(0.0), 0.0);
        assert!(x.windows(2).all(|w| (w[1] - w[0]).abs() < 0.01));
    }

    #[test]
    fn replay_interpolates_and_holds() {
        let t =
            SteeringTable::from_csv("time,steering_wheel_angle,other\n0,0,9\n1,0.5,9\n2,-0.5,9\n")
                .unwrap();
        assert_eq!(t.angle(-1.0), 0.0);
        assert!((t.angle(0.5) - 0.25).abs() < 1e-15);
        assert!((t.angle(1.5) - 0.0).abs() < 1e-15);
        assert_eq!(t.angle(7.0), -0.5);
        // Column order is free; quoted headers, comments and blank lines are fine.
        let u = SteeringTable::from_csv("steering_wheel_angle, time\n1.0, 0.0\n3.0, 2.0").unwrap();
        assert!((u.angle(1.0) - 2.0).abs() < 1e-15);
        let q = SteeringTable::from_csv(
            "# recorded\n\"time\",\"steering_wheel_angle\"\n\n0,1\n# pause\n2,3\n",
        )
        .unwrap();
        assert_eq!(
            (q.time.clone(), q.angle.clone()),
            (vec![0.0, 2.0], vec![1.0, 3.0])
        );
    }

    #[test]
    fn replay_errors_name_the_line() {
        let e = SteeringTable::from_csv("time,angle\n0,1\n").unwrap_err();
        assert!(e.to_string().contains("steering_wheel_angle"), "{e}");
        let e = SteeringTable::from_csv("time,steering_wheel_angle\n0,1\n0,2\n").unwrap_err();
        assert!(e.to_string().contains("line 3"), "{e}");
        let e = SteeringTable::from_csv("time,steering_wheel_angle\n0,x\n").unwrap_err();
        assert!(e.to_string().contains("not a number"), "{e}");
        let e = SteeringTable::from_csv("time,steering_wheel_angle\n").unwrap_err();
        assert!(e.to_string().contains("no data"), "{e}");
        // Line numbers count comment and blank lines too.
        let e =
            SteeringTable::from_csv("# a trace\ntime,steering_wheel_angle\n\n0,1\n# note\n1,nan\n")
                .unwrap_err();
        assert!(
            e.to_string().contains("line 6") && e.to_string().contains("finite"),
            "{e}"
        );
        let e = SteeringTable::from_csv("time,steering_wheel_angle\n0,1\n1\n").unwrap_err();
        assert!(
            e.to_string().contains("line 3") && e.to_string().contains("1 fields"),
            "{e}"
        );
        let e = SteeringTable::from_csv("# x\n\n# y\ntime,angle\n0,1\n").unwrap_err();
        assert!(e.to_string().contains("line 4"), "{e}");
        let e =
            SteeringTable::from_csv("time,steering_wheel_angle\r\n0,1\r\n\r\n0,2\r\n").unwrap_err();
        assert!(e.to_string().contains("line 4"), "{e}");
        let e = SteeringTable::from_csv("").unwrap_err();
        assert!(e.to_string().contains("empty file"), "{e}");
        let e = SteeringTable::load(std::path::Path::new("/nonexistent/trace.csv")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/trace.csv"), "{e}");
    }
}
