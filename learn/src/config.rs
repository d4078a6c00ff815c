//! The calibration config (`--config calib.toml`): every setting has a default, so an empty
//! file (or none) is the default run.
//!
//! ```toml
//! start = "reference"      # start guess: "reference" (the reference car mapped onto
//!                          # Vehicle7, crate::start), "default" (BMW 320i) or a parameter file
//! window = 250             # window length L [samples]
//! stride = 250             # window stride s [samples]
//! long_window = 0          # > 0: also windows of this length [samples] in the same objective
//! long_stride = 0          # their stride (0: long_window)
//! objective = "mean"       # "mean" of the window losses, or "log": the mean of their logs
//! batch = 16               # windows per Adam step
//! windows_per_epoch = 0    # 0: every training window each epoch; else a seeded sample of so many
//! holdout = 0.1            # share of the windows held out for early stopping (with stride <
//!                          # window they share samples with training windows)
//! patience = 6             # epochs without a better held-out loss before a stage ends
//! lr = 0.01                # Adam step in normalised units (a fraction of each parameter's scale)
//! lr_final = 0.1           # cosine schedule to lr * lr_final at the end of each stage
//! frozen = ["mu", "mass"]  # never fitted; REPLACES the default list ALWAYS_FROZEN (mu, air
//!                          # density, MF nominal load and radius, numerical speeds, mass, lf,
//!                          # lr, tracks, heave_pitch_gain): a name left out is fitted
//!                          # where a stage's group frees it (`yawguard calibrate` warns
//!                          # about each one)
//!
//! [weights]                # loss weight per observable (0 leaves it out); wheel_speed sets all four
//! yaw_rate = 1.0
//! wheel_speed = 0.25
//!
//! [[stage]]                # staged schedule: what is free in each stage
//! name = "chassis and steering"
//! epochs = 10
//! groups = ["chassis", "steering", "wheel_brake"]
//! params = ["lambda_ky"]   # free by name in addition to the groups
//! frozen = ["mass"]        # frozen by name even if a group frees it
//! lr = 0.02                # optional per-stage step
//! window = 8999            # optional per-stage window length and stride (own held-out share)
//! stride = 8999
//! objective = "log"        # optional per-stage objective
//! batch = 3                # optional per-stage batch
//! holdout = 0.0            # optional per-stage held-out share (own windows, own split)
//!
//! [columns.yaw_rate]       # foreign traces: column name, gain, offset per signal (data::ColumnMap)
//! name = "AVz"
//! gain = 0.017453292519943295
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{bail, Context, Result};
use dynamics::{index_of, Group, ParameterSet, N_PARAMS, PARAM_INFO};
use serde::{Deserialize, Serialize};

use crate::data::{ColumnMap, NOBS, OBSERVABLES};

/// One stage of the staged schedule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stage {
    /// Name shown in the progress bar and the report.
    pub name: String,
    /// Epochs of this stage.
    pub epochs: usize,
    /// Parameter groups freed in this stage (chassis, steering, wheel_brake, tyre, aero).
    #[serde(default)]
    pub groups: Vec<String>,
    /// Parameters freed by name.
    #[serde(default)]
    pub params: Vec<String>,
    /// Parameters frozen by name although a group frees them.
    #[serde(default)]
    pub frozen: Vec<String>,
    /// Adam step of this stage (default: the config's `lr`).
    #[serde(default)]
    pub lr: Option<f64>,
    /// Window length of this stage \[samples\] (default: the config's `window`); a stage
    /// with its own windows draws its own seeded held-out share of them, so a schedule can
    /// grow the horizon, up to whole traces.
    #[serde(default)]
    pub window: Option<usize>,
    /// Window stride of this stage \[samples\] (default: its window length when it sets
    /// one, else the config's `stride`). A window
    /// longer than the longest trace is cut to that trace's whole length.
    #[serde(default)]
    pub stride: Option<usize>,
    /// Objective of this stage (default: the config's `objective`).
    #[serde(default)]
    pub objective: Option<Objective>,
    /// Windows per Adam step in this stage (default: the config's `batch`).
    #[serde(default)]
    pub batch: Option<usize>,
    /// Held-out share of this stage's windows (default: the config's `holdout`); 0 trains on
    /// all of them, and the training windows then pick the stage's result.
    #[serde(default)]
    pub holdout: Option<f64>,
}

impl Stage {
    /// Whether this stage trains on windows of its own (not the config's).
    pub fn own_windows(&self) -> bool {
        self.window.is_some() || self.stride.is_some() || self.holdout.is_some()
    }
}

/// How the windows' losses make the objective.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Objective {
    /// The mean of the windows' losses: windows with large errors (near-limit manoeuvres)
    /// dominate the gradient.
    #[default]
    Mean,
    /// The mean of their logarithms (the geometric mean): every window's relative
    /// improvement counts the same, so a fit cannot buy a large trace's gain with a small
    /// trace's accuracy.
    Log,
}

/// The whole config; see the module documentation for the file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Start guess: "reference", "default" or a parameter file path.
    pub start: String,
    /// Window length L \[samples\].
    pub window: usize,
    /// Window stride s \[samples\].
    pub stride: usize,
    /// Length of a second set of windows in the same objective \[samples\] (0: none): long
    /// roll-outs weigh the drift a whole-trace roll-out accumulates near the limit, which
    /// short windows that restart from the measured state do not see.
    pub long_window: usize,
    /// Stride of the long windows \[samples\] (0: `long_window`).
    pub long_stride: usize,
    /// How the windows' losses make the objective (`"mean"` or `"log"`).
    pub objective: Objective,
    /// Windows per Adam step.
    pub batch: usize,
    /// Training windows drawn per epoch (0: all).
    pub windows_per_epoch: usize,
    /// Share of the windows held out for early stopping.
    pub holdout: f64,
    /// Epochs without improvement of the held-out loss before a stage ends.
    pub patience: usize,
    /// Adam step in normalised units.
    pub lr: f64,
    /// Final step of the cosine schedule as a share of the stage's step.
    pub lr_final: f64,
    /// Parameters never fitted.
    pub frozen: Vec<String>,
    /// Loss weight per observable (`wheel_speed` sets the four wheel speeds).
    pub weights: BTreeMap<String, f64>,
    /// The staged schedule.
    #[serde(rename = "stage")]
    pub stages: Vec<Stage>,
    /// Column mapping for traces from elsewhere.
    pub columns: ColumnMap,
}

/// Parameters that are never fitted by default: the road (mu: the traces are on the dry
/// reference surface, its effect is the tyre's friction coefficients'), constants of the
/// environment and of the Magic Formula set (air density, the MF nominal load and radius,
/// which only rescale other coefficients), geometry known from the vehicle's configuration
/// (mass, lf, lr, tracks), numerical regularisation speeds, and the heave mode's
/// pitch coupling, which the reference's springs give (fitted, it turns to the opposite sign
/// and the validation traces get worse: BENCHMARKS.md, "The heave mode").
pub const ALWAYS_FROZEN: [&str; 12] = [
    "mu",
    "air_density",
    "tyre_fz0",
    "tyre_r0",
    "slip_v_low",
    "brake_omega_eps",
    "mass",
    "lf",
    "lr",
    "track_front",
    "track_rear",
    "heave_pitch_gain",
];

impl Default for Config {
    fn default() -> Self {
        let stage = |name: &str, epochs, groups: &[&str], lr| Stage {
            name: name.to_string(),
            epochs,
            groups: groups.iter().map(|s| s.to_string()).collect(),
            params: Vec::new(),
            frozen: Vec::new(),
            lr,
            window: None,
            stride: None,
            objective: None,
            batch: None,
            holdout: None,
        };
        Config {
            start: "reference".into(),
            window: 250,
            stride: 250,
            long_window: 0,
            long_stride: 0,
            objective: Objective::Mean,
            batch: 16,
            windows_per_epoch: 0,
            holdout: 0.1,
            patience: 6,
            lr: 0.01,
            lr_final: 0.1,
            frozen: ALWAYS_FROZEN.iter().map(|s| s.to_string()).collect(),
            weights: [
                ("yaw_rate", 1.0),
                ("vx", 0.5),
                ("vy", 0.5),
                ("ax", 0.5),
                ("ay", 0.5),
                ("wheel_speed", 0.25),
            ]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect(),
            stages: vec![
                stage(
                    "chassis, steering, wheel and brake",
                    8,
                    &["chassis", "steering", "wheel_brake", "aero"],
                    Some(0.02),
                ),
                stage("tyre", 16, &["tyre"], None),
                stage(
                    "all",
                    16,
                    &["chassis", "steering", "wheel_brake", "tyre", "aero"],
                    Some(0.005),
                ),
                // 3 s windows, each window's relative error alike: the drift that a
                // near-limit roll-out accumulates, without letting those traces decide alone.
                // 2999 steps tile a 9000-sample trace with 3 windows (3000 leave the last 3 s
                // out); no held-out share: a few long windows held out select by chance.
                Stage {
                    window: Some(2999),
                    objective: Some(Objective::Log),
                    batch: Some(4),
                    holdout: Some(0.0),
                    ..stage(
                        "all, 3 s windows",
                        20,
                        &["chassis", "steering", "wheel_brake", "tyre", "aero"],
                        Some(0.002),
                    )
                },
            ],
            columns: ColumnMap::default(),
        }
    }
}

impl Config {
    /// Reads a config file (missing keys take their defaults) and checks it.
    pub fn load(path: &Path) -> Result<Config> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let c: Config =
            toml::from_str(&text).with_context(|| format!("{}: invalid config", path.display()))?;
        c.check().with_context(|| format!("{}", path.display()))?;
        Ok(c)
    }

    /// Checks values and names (windows, rates, weights, stage groups and parameters).
    pub fn check(&self) -> Result<()> {
        if self.window == 0 || self.stride == 0 || self.batch == 0 {
            bail!("window, stride and batch must be at least 1");
        }
        if !(0.0..0.9).contains(&self.holdout) {
            bail!("holdout = {} must be in [0, 0.9)", self.holdout);
        }
        if !(self.lr > 0.0 && self.lr.is_finite() && self.lr_final > 0.0 && self.lr_final <= 1.0) {
            bail!("lr must be positive and lr_final in (0, 1]");
        }
        self.weights()?;
        self.columns.check()?;
        if self.stages.is_empty() {
            bail!("no [[stage]]: nothing would be fitted");
        }
        for n in &self.frozen {
            param(n).with_context(|| "frozen".to_string())?;
        }
        for (i, s) in self.stages.iter().enumerate() {
            let ctx = || format!("stage[{i}] ({})", s.name);
            for g in &s.groups {
                if Group::from_name(g).is_none() {
                    bail!(
                        "{}: unknown group '{g}' (chassis, steering, wheel_brake, tyre, aero)",
                        ctx()
                    );
                }
            }
            for n in s.params.iter().chain(&s.frozen) {
                param(n).with_context(ctx)?;
            }
            if let Some(lr) = s.lr {
                if !(lr > 0.0 && lr.is_finite()) {
                    bail!("{}: lr = {lr} must be positive", ctx());
                }
            }
            if let Some(h) = s.holdout {
                if !(0.0..0.9).contains(&h) {
                    bail!("{}: holdout = {h} must be in [0, 0.9)", ctx());
                }
            }
            if s.window == Some(0) || s.stride == Some(0) || s.batch == Some(0) {
                bail!("{}: window, stride and batch must be at least 1", ctx());
            }
            if self.free_in(s).is_empty() {
                bail!("{}: no parameter is free", ctx());
            }
        }
        Ok(())
    }

    /// Loss weights in [`OBSERVABLES`] order.
    pub fn weights(&self) -> Result<[f64; NOBS]> {
        let mut w = [0.0; NOBS];
        for (k, &v) in &self.weights {
            if !(v >= 0.0 && v.is_finite()) {
                bail!("weights.{k} = {v} must be finite and >= 0");
            }
            if k == "wheel_speed" {
                for s in &mut w[6..10] {
                    *s = v;
                }
                continue;
            }
            let i = OBSERVABLES.iter().position(|o| o == k).with_context(|| {
                format!(
                    "weights.{k}: not an observable ({}, wheel_speed)",
                    OBSERVABLES.join(", ")
                )
            })?;
            w[i] = v;
        }
        if w.iter().all(|&v| v == 0.0) {
            bail!("every loss weight is 0");
        }
        Ok(w)
    }

    /// Indices of the parameters free in `stage`, in table order.
    pub fn free_in(&self, stage: &Stage) -> Vec<usize> {
        let mut free = [false; N_PARAMS];
        for (i, info) in PARAM_INFO.iter().enumerate() {
            if stage.groups.iter().any(|g| g == info.group.as_str()) {
                free[i] = true;
            }
        }
        for n in &stage.params {
            if let Some(i) = index_of(n) {
                free[i] = true;
            }
        }
        for n in stage.frozen.iter().chain(&self.frozen) {
            if let Some(i) = index_of(n) {
                free[i] = false;
            }
        }
        (0..N_PARAMS).filter(|&i| free[i]).collect()
    }

    /// The names of [`ALWAYS_FROZEN`] that this config fits in some stage (a file's `frozen`
    /// list replaces the default one, so leaving a name out frees it): worth a warning, since
    /// mass, geometry and the numerical speeds are not meant to be fitted.
    pub fn fitted_defaults(&self) -> Vec<&'static str> {
        let free = self.ever_free();
        ALWAYS_FROZEN
            .iter()
            .copied()
            .filter(|n| index_of(n).is_some_and(|i| free[i]))
            .collect()
    }

    /// Parameters free in at least one stage.
    pub fn ever_free(&self) -> [bool; N_PARAMS] {
        let mut f = [false; N_PARAMS];
        for s in &self.stages {
            for i in self.free_in(s) {
                f[i] = true;
            }
        }
        f
    }

    /// The start guess this config names.
    pub fn start_set(&self) -> Result<ParameterSet> {
        match self.start.as_str() {
            "reference" => Ok(crate::start::reference_vehicle()),
            "default" => Ok(ParameterSet::bmw_320i()),
            path => ParameterSet::load(path).with_context(|| format!("start = \"{path}\"")),
        }
    }

    /// Distributes a total epoch budget over the stages in proportion to their epochs (each
    /// stage at least one).
    pub fn scale_epochs(&mut self, total: usize) {
        let sum: usize = self.stages.iter().map(|s| s.epochs).sum::<usize>().max(1);
        for s in &mut self.stages {
            s.epochs = ((s.epochs * total) as f64 / sum as f64).round().max(1.0) as usize;
        }
    }
}

fn param(name: &str) -> Result<usize> {
    index_of(name).with_context(|| format!("unknown parameter '{name}'"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_check_and_empty_file_is_the_default() {
        Config::default().check().unwrap();
        let c: Config = toml::from_str("").unwrap();
        assert_eq!(c, Config::default());
        let w = c.weights().unwrap();
        assert_eq!(w[0], 1.0);
        assert_eq!(w[9], 0.25);
    }

    #[test]
    fn freeze_by_group_and_name() {
        let c: Config = toml::from_str(
            "frozen = [\"mu\"]\n[[stage]]\nname = \"s\"\nepochs = 1\ngroups = [\"steering\"]\n\
             params = [\"pky1\", \"mu\"]\nfrozen = [\"ackermann\"]\n",
        )
        .unwrap();
        c.check().unwrap();
        let names: Vec<&str> = c
            .free_in(&c.stages[0])
            .iter()
            .map(|&i| PARAM_INFO[i].name)
            .collect();
        assert_eq!(names, ["steering_ratio", "steering_compliance", "pky1"]);
        // a file's list replaces the default one: the chassis group then frees mass and lf
        assert!(Config::default().fitted_defaults().is_empty());
        let c: Config = toml::from_str(
            "frozen = [\"mu\", \"lr\"]\n[[stage]]\nname = \"s\"\nepochs = 1\n\
             groups = [\"chassis\"]\n",
        )
        .unwrap();
        let fitted = c.fitted_defaults();
        assert!(
            fitted.contains(&"mass") && fitted.contains(&"lf"),
            "{fitted:?}"
        );
        assert!(
            !fitted.contains(&"lr") && !fitted.contains(&"mu"),
            "{fitted:?}"
        );
    }

    #[test]
    fn clear_errors() {
        let e = |t: &str| {
            let c: Config = toml::from_str(t).unwrap();
            format!("{:#}", c.check().unwrap_err())
        };
        let st = "[[stage]]\nname = \"s\"\nepochs = 1\n";
        assert!(e(&format!("{st}groups = [\"tyres\"]\n")).contains("unknown group 'tyres'"));
        assert!(e(&format!("{st}params = [\"pky9\"]\n")).contains("unknown parameter 'pky9'"));
        assert!(e(&format!("{st}params = [\"mu\"]\n")).contains("no parameter is free"));
        assert!(e("window = 0\n").contains("window"));
        assert!(e("[weights]\nyaw = 1\n").contains("weights.yaw"));
        assert!(toml::from_str::<Config>("windw = 3\n").is_err());
        let mut c = Config::default();
        c.scale_epochs(4);
        assert!(c.stages.iter().all(|s| s.epochs >= 1));
    }
}
