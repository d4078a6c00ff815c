//! Metrics computed during a run, reported in summary.json.
//!
//! Online kinds (`rmse`, `max_abs_error`, `mean`, `mean_abs`, `min`, `max`, `max_abs`,
//! `final`, `steps_over`) fold every sample in as it comes; with several `signals` they fold
//! in every channel (e.g. the largest |slip ratio| of four wheels; `steps_over` counts the
//! samples at which any channel is over its limit). Record kinds (`fmvss126`,
//! `cone_hits`) keep their channels over the window and evaluate at the end with the
//! criteria code of the `maneuver` crate (never reimplemented here); they write several
//! keys, `<name>_<what>`.

use maneuver::dlc::{DlcCourse, DlcStandard};
use maneuver::fmvss126::{evaluate_run, sis_angle_at_a_g, EvalOptions, RunRecord, SisConfig};
use maneuver::Direction;
use serde::Deserialize;
use serde_json::Value;
use toml::Spanned;

/// What a metric computes over its time window (at every base step).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MetricKind {
    /// Root mean square of (signal - reference), or of the signal alone.
    Rmse,
    /// Maximum of |signal - reference|.
    MaxAbsError,
    /// Mean of the signal.
    Mean,
    /// Mean of |signal|.
    MeanAbs,
    /// Minimum of the signal.
    Min,
    /// Maximum of the signal.
    Max,
    /// Maximum of |signal|.
    MaxAbs,
    /// The signal's value at the end of the run (of the window: with `to = 0.0`, the
    /// initial value).
    Final,
    /// The number of samples (base steps in the window) at which some channel's |value|
    /// (scaled) exceeds its limit: option `limit` (one for every channel) or `limits` (one
    /// per signal, e.g. the safety filter's per-axle slip limits).
    StepsOver,
    /// FMVSS 126 sine-with-dwell criteria (`maneuver::fmvss126::evaluate_run`):
    /// signals = [steering_wheel_angle \[rad\], yaw_rate [rad/s], ay [m/s^2]]; options
    /// `filter` (default true), `zeroing_end` \[s\], `heavy_vehicle`, `amplitude_in_a`.
    /// Writes `<name>_ratio_1000`, `_ratio_1750`, `_lateral_displacement` \[m\],
    /// `_yaw_rate_peak` [deg/s], `_bos_time`, `_cos_time` \[s\], `_pass_ratio_1000`,
    /// `_pass_ratio_1750`, `_pass_displacement`, `_pass` (booleans), or `_error`.
    Fmvss126,
    /// ISO 3888 cone hits (`maneuver::dlc::DlcCourse::cone_hits`): signals =
    /// [x, y, yaw] of the CG in the ground frame [m, m, rad]; options `standard`
    /// ("iso3888_1" or "iso3888_2", default 2), `vehicle_width` \[m\] (default 1.61, the
    /// course's b and the body width), `vehicle_length` \[m\] (4.5), `start_x` \[m\] (30, where
    /// lane 1 starts), `cone_radius` \[m\] (0). Writes `<name>` (distinct cones touched) and
    /// `<name>_min_clearance` \[m\] (negative: a corner left a lane).
    ConeHits,
    /// FMVSS 126 slowly increasing steer, one run (`maneuver::fmvss126::sis_angle_at_a_g`):
    /// signals = [steering_wheel_angle \[rad\], ay [m/s^2]] of a steering ramp; option
    /// `filter` (default true). The direction is that of the steering's largest |value|.
    /// Writes `<name>_angle_at_0_3g` [deg, signed: the steering angle for 0.3 g] and
    /// `<name>_samples` (in the regression window), or `<name>_error`.
    Sis,
}

impl MetricKind {
    /// The channels a record kind needs (their meaning), or None for online kinds.
    pub fn channels(self) -> Option<&'static [&'static str]> {
        match self {
            MetricKind::Fmvss126 => Some(&["steering_wheel_angle", "yaw_rate", "ay"]),
            MetricKind::ConeHits => Some(&["x", "y", "yaw"]),
            MetricKind::Sis => Some(&["steering_wheel_angle", "ay"]),
            _ => None,
        }
    }
}

/// One `[[metric]]` as written in the system file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricSpec {
    /// Name in summary.json (record kinds use it as the prefix of their keys).
    pub name: String,
    /// Kind.
    pub kind: MetricKind,
    /// `instance.variable`.
    pub signal: Option<Spanned<String>>,
    /// Several `instance.variable`s instead of `signal` (channels of a record kind, or
    /// signals an online kind folds in together).
    pub signals: Option<Vec<Spanned<String>>>,
    /// `instance.variable` to compare against.
    pub reference: Option<Spanned<String>>,
    /// Scale applied to signal and reference (e.g. 57.2958 for rad -> deg); online kinds.
    pub scale: Option<f64>,
    /// Window start in s.
    pub from: Option<f64>,
    /// Window end in s.
    pub to: Option<f64>,
    /// Settings of a record kind (see [`MetricKind`]).
    pub options: Option<toml::Table>,
}

/// The parsed settings of a metric.
#[derive(Debug, Clone)]
pub enum MetricOptions {
    /// Online kinds have none.
    None,
    /// FMVSS 126 evaluation options.
    Fmvss126(EvalOptions),
    /// The slowly increasing steer's settings (the standard's, with or without filters).
    Sis(SisConfig),
    /// The limits of `steps_over`: one per channel, or one for all.
    Limits(Vec<f64>),
    /// A cone course and the body that drives through it.
    ConeHits {
        /// The course.
        course: DlcCourse,
        /// Body length \[m\].
        length: f64,
        /// Body width \[m\].
        width: f64,
        /// Cone radius \[m\].
        cone_radius: f64,
    },
}

fn take_f64(t: &mut toml::Table, key: &str, default: Option<f64>) -> Result<Option<f64>, String> {
    match t.remove(key) {
        None => Ok(default),
        Some(toml::Value::Float(x)) => Ok(Some(x)),
        Some(toml::Value::Integer(x)) => Ok(Some(x as f64)),
        Some(v) => Err(format!("options.{key} must be a number, not {v}")),
    }
}

fn toml_number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(x) => Some(*x as f64),
        _ => None,
    }
}

fn take_bool(t: &mut toml::Table, key: &str, default: bool) -> Result<bool, String> {
    match t.remove(key) {
        None => Ok(default),
        Some(toml::Value::Boolean(b)) => Ok(b),
        Some(v) => Err(format!("options.{key} must be true or false, not {v}")),
    }
}

/// Parses and checks a metric's `options` for its kind; the error names the key.
pub fn parse_options(
    kind: MetricKind,
    options: Option<&toml::Table>,
) -> Result<MetricOptions, String> {
    let mut t = options.cloned().unwrap_or_default();
    let parsed = match kind {
        MetricKind::Fmvss126 => MetricOptions::Fmvss126(EvalOptions {
            filter: take_bool(&mut t, "filter", true)?,
            zeroing_end: take_f64(&mut t, "zeroing_end", None)?,
            heavy_vehicle: take_bool(&mut t, "heavy_vehicle", false)?,
            amplitude_in_a: take_f64(&mut t, "amplitude_in_a", None)?,
        }),
        MetricKind::ConeHits => {
            let standard = match t.remove("standard") {
                None => DlcStandard::Iso3888_2,
                Some(toml::Value::String(s)) if s == "iso3888_1" => DlcStandard::Iso3888_1,
                Some(toml::Value::String(s)) if s == "iso3888_2" => DlcStandard::Iso3888_2,
                Some(v) => {
                    return Err(format!(
                        "options.standard is {v}; expected \"iso3888_1\" or \"iso3888_2\""
                    ))
                }
            };
            let b = take_f64(&mut t, "vehicle_width", Some(1.61))?.unwrap_or(1.61);
            let length = take_f64(&mut t, "vehicle_length", Some(4.5))?.unwrap_or(4.5);
            let x0 = take_f64(&mut t, "start_x", Some(30.0))?.unwrap_or(30.0);
            let cone_radius = take_f64(&mut t, "cone_radius", Some(0.0))?.unwrap_or(0.0);
            for (k, v) in [("vehicle_width", b), ("vehicle_length", length)] {
                if !(v > 0.0 && v.is_finite()) {
                    return Err(format!("options.{k} is {v}; expected a positive length"));
                }
            }
            if cone_radius.is_nan() || cone_radius < 0.0 {
                return Err(format!(
                    "options.cone_radius is {cone_radius}; expected >= 0"
                ));
            }
            MetricOptions::ConeHits {
                course: DlcCourse::new(standard, b, x0),
                length,
                width: b,
                cone_radius,
            }
        }
        MetricKind::Sis => MetricOptions::Sis(SisConfig {
            filter: take_bool(&mut t, "filter", true)?,
            ..SisConfig::default()
        }),
        MetricKind::StepsOver => {
            let limits = match (t.remove("limit"), t.remove("limits")) {
                (Some(v), None) => vec![toml_number(&v)
                    .ok_or_else(|| format!("options.limit must be a number, not {v}"))?],
                (None, Some(toml::Value::Array(a))) if !a.is_empty() => a
                    .iter()
                    .map(|v| {
                        toml_number(v)
                            .ok_or_else(|| format!("options.limits must hold numbers, not {v}"))
                    })
                    .collect::<Result<_, _>>()?,
                (None, None) => {
                    return Err("steps_over needs options.limit or options.limits".into())
                }
                _ => {
                    return Err(
                        "give options.limit (a number) or options.limits (a non-empty list \
                         of numbers), not both"
                            .into(),
                    )
                }
            };
            if let Some(l) = limits.iter().find(|l| !(l.is_finite() && **l >= 0.0)) {
                return Err(format!(
                    "steps_over limit {l}: expected a finite number >= 0"
                ));
            }
            MetricOptions::Limits(limits)
        }
        _ => {
            if !t.is_empty() {
                return Err(format!("{kind:?} metrics take no options"));
            }
            MetricOptions::None
        }
    };
    if let Some(k) = t.keys().next() {
        return Err(format!("unknown option '{k}' for this kind"));
    }
    Ok(parsed)
}

/// Running state of one metric.
#[derive(Debug, Clone)]
pub struct Accumulator {
    kind: MetricKind,
    options: MetricOptions,
    n: u64,
    acc: f64,
    last: f64,
    /// Record kinds: time, then the channels, per sample.
    buf: Vec<f64>,
}

impl Accumulator {
    /// A fresh accumulator of an online kind.
    pub fn new(kind: MetricKind) -> Accumulator {
        Accumulator::with_options(kind, MetricOptions::None)
    }

    /// A fresh accumulator with parsed options (needed by record kinds).
    pub fn with_options(kind: MetricKind, options: MetricOptions) -> Accumulator {
        let acc = match kind {
            MetricKind::Min => f64::INFINITY,
            MetricKind::Max => f64::NEG_INFINITY,
            _ => 0.0,
        };
        Accumulator {
            kind,
            options,
            n: 0,
            acc,
            last: f64::NAN,
            buf: Vec::new(),
        }
    }

    /// Adds one sample of one signal (already scaled; `reference` is 0 without one).
    #[inline]
    pub fn add(&mut self, signal: f64, reference: f64) {
        let e = signal - reference;
        self.n += 1;
        self.last = signal;
        match self.kind {
            MetricKind::Rmse => self.acc += e * e,
            MetricKind::MaxAbsError => self.acc = self.acc.max(e.abs()),
            MetricKind::Mean => self.acc += signal,
            MetricKind::MeanAbs => self.acc += signal.abs(),
            MetricKind::Min => self.acc = self.acc.min(signal),
            MetricKind::Max => self.acc = self.acc.max(signal),
            MetricKind::MaxAbs => self.acc = self.acc.max(signal.abs()),
            MetricKind::Final => {}
            MetricKind::StepsOver => {
                if e.abs() > self.limit(0) {
                    self.acc += 1.0;
                }
            }
            MetricKind::Fmvss126 | MetricKind::ConeHits | MetricKind::Sis => {}
        }
    }

    /// Adds the sample at time `t` of every channel: online kinds fold each channel in
    /// with [`Accumulator::add`], record kinds keep them.
    #[inline]
    pub fn add_channels(&mut self, t: f64, channels: &[f64], reference: f64) {
        if self.kind.channels().is_some() {
            self.n += 1;
            self.buf.push(t);
            self.buf.extend_from_slice(channels);
        } else if self.kind == MetricKind::StepsOver {
            self.n += 1;
            self.last = channels.first().copied().unwrap_or(f64::NAN);
            let over = channels
                .iter()
                .enumerate()
                .any(|(k, &c)| (c - reference).abs() > self.limit(k));
            if over {
                self.acc += 1.0;
            }
        } else {
            for &c in channels {
                self.add(c, reference);
            }
        }
    }

    /// The limit of channel `k` of `steps_over` (the one limit, or the k-th).
    #[inline]
    fn limit(&self, k: usize) -> f64 {
        match &self.options {
            MetricOptions::Limits(l) if l.len() == 1 => l[0],
            MetricOptions::Limits(l) => l.get(k).copied().unwrap_or(f64::INFINITY),
            _ => f64::INFINITY,
        }
    }

    /// The value of an online kind (the number of samples of a record kind), or None
    /// without samples.
    pub fn value(&self) -> Option<f64> {
        if self.n == 0 {
            return None;
        }
        Some(match self.kind {
            MetricKind::Rmse => (self.acc / self.n as f64).sqrt(),
            MetricKind::Mean | MetricKind::MeanAbs => self.acc / self.n as f64,
            MetricKind::Final => self.last,
            MetricKind::Fmvss126 | MetricKind::ConeHits | MetricKind::Sis => self.n as f64,
            _ => self.acc,
        })
    }

    /// The keys and values this metric writes into summary.json under `name`.
    pub fn values(&self, name: &str) -> Vec<(String, Value)> {
        let num = |x: f64| serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number);
        let Some(nch) = self.kind.channels().map(<[_]>::len) else {
            return vec![(name.to_string(), self.value().map_or(Value::Null, num))];
        };
        let stride = nch + 1;
        let col =
            |c: usize| -> Vec<f64> { self.buf.iter().skip(c).step_by(stride).copied().collect() };
        let key = |s: &str| format!("{name}_{s}");
        match &self.options {
            MetricOptions::Fmvss126(opt) => {
                let (t, swa, r, ay) = (col(0), col(1), col(2), col(3));
                let rec = RunRecord {
                    time: &t,
                    steering_wheel_angle: &swa,
                    yaw_rate: &r,
                    lateral_acceleration: &ay,
                };
                match evaluate_run(&rec, opt) {
                    Ok(e) => vec![
                        (key("ratio_1000"), num(e.ratio_1000)),
                        (key("ratio_1750"), num(e.ratio_1750)),
                        (key("lateral_displacement"), num(e.lateral_displacement)),
                        (key("yaw_rate_peak"), num(e.yaw_rate_peak.to_degrees())),
                        (key("bos_time"), num(e.bos_time)),
                        (key("cos_time"), num(e.cos_time)),
                        (key("pass_ratio_1000"), Value::Bool(e.pass_ratio_1000)),
                        (key("pass_ratio_1750"), Value::Bool(e.pass_ratio_1750)),
                        (key("pass_displacement"), Value::Bool(e.pass_displacement)),
                        (key("pass"), Value::Bool(e.pass())),
                    ],
                    Err(e) => vec![
                        (key("pass"), Value::Bool(false)),
                        (key("error"), Value::String(e.to_string())),
                    ],
                }
            }
            MetricOptions::ConeHits {
                course,
                length,
                width,
                cone_radius,
            } => {
                let traj: Vec<(f64, f64, f64)> = self
                    .buf
                    .chunks_exact(stride)
                    .map(|s| (s[1], s[2], s[3]))
                    .collect();
                let hits = course.cone_hits(&traj, *length, *width, *cone_radius);
                vec![
                    (name.to_string(), Value::from(hits as u64)),
                    (
                        key("min_clearance"),
                        num(course.min_clearance(&traj, *length, *width)),
                    ),
                ]
            }
            MetricOptions::Sis(cfg) => {
                let (t, swa, ay) = (col(0), col(1), col(2));
                let peak = swa
                    .iter()
                    .copied()
                    .fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
                let step = if t.len() > 1 {
                    (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64
                } else {
                    cfg.step
                };
                let cfg = SisConfig { step, ..*cfg };
                match sis_angle_at_a_g(&swa, &ay, Direction::from_sign(peak), &cfg) {
                    Ok(r) => vec![
                        (key("angle_at_0_3g"), num(r.angle_at_a_g.to_degrees())),
                        (key("samples"), Value::from(r.samples as u64)),
                    ],
                    Err(e) => vec![(key("error"), Value::String(e.to_string()))],
                }
            }
            MetricOptions::None | MetricOptions::Limits(_) => {
                vec![(name.to_string(), Value::Null)]
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accumulators() {
        let mut r = Accumulator::new(MetricKind::Rmse);
        r.add(3.0, 0.0);
        r.add(-3.0, 0.0);
        assert_eq!(r.value(), Some(3.0));
        let mut m = Accumulator::new(MetricKind::MaxAbsError);
        m.add(1.0, 3.5);
        m.add(2.0, 2.0);
        assert_eq!(m.value(), Some(2.5));
        assert_eq!(Accumulator::new(MetricKind::Mean).value(), None);
        let mut a = Accumulator::new(MetricKind::MeanAbs);
        a.add(-1.0, 0.0);
        a.add(3.0, 0.0);
        assert_eq!(a.value(), Some(2.0));
    }

    #[test]
    fn max_abs_over_several_channels() {
        let mut m = Accumulator::new(MetricKind::MaxAbs);
        m.add_channels(0.0, &[0.1, -0.2, 0.05, 0.0], 0.0);
        m.add_channels(0.001, &[0.3, -0.7, 0.0, 0.2], 0.0);
        assert_eq!(m.value(), Some(0.7));
        // An RMSE of a sine against zero over whole periods is amplitude / sqrt(2).
        let mut r = Accumulator::new(MetricKind::Rmse);
        for i in 0..1000 {
            let t = i as f64 * 1e-3;
            r.add_channels(t, &[2.0 * (2.0 * std::f64::consts::PI * t).sin()], 0.0);
        }
        assert!((r.value().unwrap() - 2.0f64.sqrt()).abs() < 1e-9);
    }

    /// A synthetic sine with dwell whose yaw rate follows the steering exactly, evaluated
    /// unfiltered: the yaw rate is zero after COS, so both ratios are 0 and pass; a
    /// constant lateral acceleration of 4 m/s^2 gives 0.5 * 4 * 1.07^2 = 2.29 m (passes).
    #[test]
    fn fmvss126_on_known_signals() {
        use maneuver::fmvss126::SineWithDwell;
        use maneuver::Direction;
        let sd = SineWithDwell::standard(100f64.to_radians(), Direction::Left, 1.0);
        let opt = parse_options(
            MetricKind::Fmvss126,
            Some(&toml::from_str("filter = false").unwrap()),
        )
        .unwrap();
        let mut acc = Accumulator::with_options(MetricKind::Fmvss126, opt);
        for i in 0..=7000 {
            let t = i as f64 * 1e-3;
            let swa = sd.angle(t);
            acc.add_channels(t, &[swa, 0.2 * swa, 4.0], 0.0);
        }
        let v: serde_json::Map<String, Value> = acc.values("f").into_iter().collect();
        assert_eq!(v["f_pass"], Value::Bool(true), "{v:?}");
        assert!(v["f_ratio_1000"].as_f64().unwrap().abs() < 1e-9);
        let d = v["f_lateral_displacement"].as_f64().unwrap();
        assert!((d - 0.5 * 4.0 * 1.07f64.powi(2)).abs() < 1e-3, "{d}");
        assert!((v["f_bos_time"].as_f64().unwrap() - 1.0).abs() < 0.02);
        // A record too short for COS + 1.75 s is an error, and fails.
        let mut short = Accumulator::with_options(
            MetricKind::Fmvss126,
            MetricOptions::Fmvss126(EvalOptions::default()),
        );
        for i in 0..=3000 {
            let t = i as f64 * 1e-3;
            short.add_channels(t, &[sd.angle(t), 0.0, 0.0], 0.0);
        }
        let v: serde_json::Map<String, Value> = short.values("f").into_iter().collect();
        assert_eq!(v["f_pass"], Value::Bool(false));
        assert!(v.contains_key("f_error"));
    }

    /// Straight along y = 1 m through ISO 3888-2 runs over the left edge of lane 1 (at
    /// 1.01 m), so it hits cones and has a negative clearance; following the reference path
    /// (with its heading) hits none.
    #[test]
    fn cone_hits_on_known_paths() {
        let table: toml::Table =
            toml::from_str("standard = \"iso3888_2\"\nvehicle_width = 1.61\nstart_x = 10.0")
                .unwrap();
        let opt = parse_options(MetricKind::ConeHits, Some(&table)).unwrap();
        let MetricOptions::ConeHits { course, .. } = &opt else {
            panic!()
        };
        let course = course.clone();
        let mut straight = Accumulator::with_options(MetricKind::ConeHits, opt.clone());
        let mut centred = Accumulator::with_options(MetricKind::ConeHits, opt);
        for i in 0..=1500 {
            let x = i as f64 * 0.1;
            straight.add_channels(0.0, &[x, 1.0, 0.0], 0.0);
            let (y, yaw) = (course.reference_y(x), course.reference_heading(x));
            centred.add_channels(0.0, &[x, y, yaw], 0.0);
        }
        let s: serde_json::Map<String, Value> = straight.values("c").into_iter().collect();
        assert!(s["c"].as_u64().unwrap() > 0);
        assert!(s["c_min_clearance"].as_f64().unwrap() < 0.0);
        let c: serde_json::Map<String, Value> = centred.values("c").into_iter().collect();
        assert_eq!(c["c"].as_u64(), Some(0), "{c:?}");
        assert!(c["c_min_clearance"].as_f64().unwrap() > 0.0);
    }

    /// `steps_over` counts the samples at which any channel is over its own limit, not the
    /// channels: of three samples, the second has two wheels over, the third none.
    #[test]
    fn steps_over_counts_samples_over_per_channel_limits() {
        let t: toml::Table = toml::from_str("limits = [0.12, 0.12, 0.10, 0.10]").unwrap();
        let opt = parse_options(MetricKind::StepsOver, Some(&t)).unwrap();
        let mut a = Accumulator::with_options(MetricKind::StepsOver, opt);
        a.add_channels(0.0, &[0.0, 0.0, -0.11, 0.0], 0.0); // rear over 0.10
        a.add_channels(0.001, &[0.13, -0.2, 0.0, 0.0], 0.0); // two fronts over
        a.add_channels(0.002, &[0.12, 0.11, 0.1, -0.05], 0.0); // at the limits: not over
        assert_eq!(a.value(), Some(2.0));
        let one: toml::Table = toml::from_str("limit = 0.5").unwrap();
        let opt = parse_options(MetricKind::StepsOver, Some(&one)).unwrap();
        let mut s = Accumulator::with_options(MetricKind::StepsOver, opt);
        for x in [0.0, 2.0, 1.0, 0.0] {
            s.add_channels(0.0, &[x], 0.0);
        }
        assert_eq!(s.value(), Some(2.0));
        assert_eq!(
            Accumulator::with_options(MetricKind::StepsOver, MetricOptions::Limits(vec![1.0]))
                .value(),
            None
        );
        for bad in [
            "",
            "limit = 1\nlimits = [1]",
            "limits = []",
            "limit = -1",
            "limit = \"x\"",
        ] {
            let t: toml::Table = toml::from_str(bad).unwrap();
            assert!(
                parse_options(MetricKind::StepsOver, Some(&t)).is_err(),
                "{bad}"
            );
        }
    }

    #[test]
    fn options_are_checked() {
        let bad: toml::Table = toml::from_str("standrd = 1").unwrap();
        assert!(parse_options(MetricKind::ConeHits, Some(&bad))
            .unwrap_err()
            .contains("standrd"));
        assert!(parse_options(MetricKind::Rmse, Some(&bad)).is_err());
        let bad: toml::Table = toml::from_str("filter = 3").unwrap();
        assert!(parse_options(MetricKind::Fmvss126, Some(&bad)).is_err());
    }
}
