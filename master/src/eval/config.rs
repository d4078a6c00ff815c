//! The evaluation matrix: `eval.toml` (the committed default is `scenarios/eval.toml`,
//! compiled in) and its expansion into runs.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::system::{FmuOverride, Override};

/// The default matrix (`scenarios/eval.toml`), used without `--config`; its relative paths
/// are taken from `./scenarios/` (run from the repository's root).
pub const DEFAULT_CONFIG: &str = include_str!("../../../scenarios/eval.toml");

/// Where the default matrix's relative paths start: `scenarios/` of the working directory.
pub const DEFAULT_BASE: &str = "scenarios";

/// A controller of the matrix: its id, the system files it runs and what it sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControllerDef {
    /// The id in eval.json (`open`, `baseline`, `rl`, `rl_sf_gd`, `rl_sf_qp`).
    pub id: &'static str,
    /// Label in table.md and the plots.
    pub label: &'static str,
    /// The system files are `<maneuver>_<suffix>.toml`.
    pub suffix: &'static str,
    /// Overrides of the controller (the filter's mode).
    pub sets: &'static [(&'static str, &'static str)],
    /// The controller's instances, whose doStep times make up a control step.
    pub instances: &'static [&'static str],
}

/// Every controller the eval knows, in table order.
pub const CONTROLLERS: [ControllerDef; 5] = [
    ControllerDef {
        id: "open",
        label: "open loop",
        suffix: "open",
        sets: &[],
        instances: &[],
    },
    ControllerDef {
        id: "baseline",
        label: "baseline FF+PID",
        suffix: "baseline",
        sets: &[],
        instances: &["baseline"],
    },
    ControllerDef {
        id: "rl",
        label: "RL w/o filter",
        suffix: "policy",
        sets: &[],
        instances: &["policy"],
    },
    ControllerDef {
        id: "rl_sf_gd",
        label: "RL + filter (gradient)",
        suffix: "policy_sf",
        sets: &[("safety_filter.mode", "0")],
        instances: &["policy", "safety_filter"],
    },
    ControllerDef {
        id: "rl_sf_qp",
        label: "RL + filter (QP)",
        suffix: "policy_sf",
        sets: &[("safety_filter.mode", "1")],
        instances: &["policy", "safety_filter"],
    },
];

/// The maneuvers (system-file prefixes) and their labels, in table order.
pub const MANEUVERS: [(&str, &str); 4] = [
    ("fmvss126", "FMVSS 126 SwD 100 deg, 80 km/h"),
    ("jturn", "J-turn 180 deg @ 1000 deg/s, 80 km/h"),
    ("free", "free driving (seed 7), 80 km/h"),
    ("dlc", "ISO 3888-2 DLC, 55 km/h"),
];

/// One plant of the matrix.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSpec {
    /// The id in eval.json (`reference`, `plant7`, `plant7_calibrated`).
    pub id: String,
    /// Another FMU for the `plant` instance (default: the system files' plant7).
    pub fmu: Option<PathBuf>,
    /// A variable map for the `plant` instance (the file of `yawguard run --map
    /// plant=MAP.toml`): the names of a foreign plant such as a CarSim export
    /// (`scenarios/maps/carsim.toml`); units come from the FMUs.
    pub map: Option<PathBuf>,
    /// A parameter file (dynamics format) whose parameters are set on the plant.
    pub params: Option<PathBuf>,
    /// `instance.variable=value` settings for the runs on this plant, applied only where the
    /// run's system has that instance (the plant, the driver or the controller's own). The
    /// safety filter's brake line needs none: it is the plant's (`plant_params_file`: this
    /// plant's `params`, the Vehicle7 defaults, or for a plant `fmu` the `vehicle` file).
    #[serde(default)]
    pub set: Vec<String>,
}

/// The FMVSS 126 amplitude series.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeriesSpec {
    /// Plants the series runs on (at the nominal friction only: the standard's surface).
    #[serde(default)]
    pub plants: Vec<String>,
    /// Controllers (default: every controller of the matrix).
    pub controllers: Option<Vec<String>>,
    /// Instead of the standard's series from A: these amplitudes \[deg\] (tests, spot checks).
    pub amplitudes_deg: Option<Vec<f64>>,
    /// Directions of the first half-wave (default both: "left" = counter-clockwise first).
    pub directions: Option<Vec<String>>,
}

/// Where the plots come from.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlotSpec {
    /// The plant whose runs are plotted (default "reference"); "" for no plots.
    pub plant: Option<String>,
}

/// `eval.toml` as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigFile {
    /// The directory of the system files `<maneuver>_<suffix>.toml` (default: the
    /// config's own directory).
    pub systems: Option<PathBuf>,
    /// The car as the controllers and the target know it (a dynamics parameter file): the
    /// driver's target yaw rate gets its linear handling, the baseline its `vehicle_file`,
    /// the safety filter its `params_file` (the prediction model) and, on a plant that is not
    /// plant7 (a `fmu` of its own), its `plant_params_file` (the brake line). None: the FMUs'
    /// own.
    pub vehicle: Option<PathBuf>,
    /// Controller ids.
    pub controllers: Vec<String>,
    /// Maneuver ids.
    pub maneuvers: Vec<String>,
    /// Road friction values; the first is the nominal one.
    pub mu: Vec<f64>,
    /// The plants.
    #[serde(rename = "plant")]
    pub plants: Vec<PlantSpec>,
    /// The amplitude series (none without this table).
    pub series: Option<SeriesSpec>,
    /// Plots.
    pub plots: Option<PlotSpec>,
    /// The controller the change in % is taken against (default "baseline").
    pub reference_controller: Option<String>,
    /// Extra `inst.var=value` for every run.
    #[serde(default)]
    pub set: Vec<String>,
    /// Stop time of every run \[s\] (default: the system files').
    pub stop: Option<f64>,
}

/// The checked series settings.
#[derive(Debug, Clone)]
pub struct Series {
    /// Plant ids.
    pub plants: Vec<String>,
    /// Controllers.
    pub controllers: Vec<ControllerDef>,
    /// Explicit amplitudes \[deg\], or None for the standard's series from A.
    pub amplitudes_deg: Option<Vec<f64>>,
    /// Directions of the first half-wave: +1 left, -1 right.
    pub directions: Vec<i32>,
}

/// A checked configuration with absolute paths.
#[derive(Debug, Clone)]
pub struct Config {
    /// The system files' directory.
    pub systems: PathBuf,
    /// See [`ConfigFile::vehicle`].
    pub vehicle: Option<PathBuf>,
    /// The controllers, in table order.
    pub controllers: Vec<ControllerDef>,
    /// The maneuvers (id, label), in table order.
    pub maneuvers: Vec<(&'static str, &'static str)>,
    /// Road friction values, nominal first.
    pub mu: Vec<f64>,
    /// The plants.
    pub plants: Vec<PlantSpec>,
    /// The amplitude series, if any.
    pub series: Option<Series>,
    /// The plotted plant.
    pub plot_plant: Option<String>,
    /// The controller of the change in %.
    pub reference_controller: String,
    /// Extra overrides.
    pub set: Vec<Override>,
    /// Stop time.
    pub stop: Option<f64>,
}

fn did_you_mean(what: &str, got: &str, known: &[&str]) -> String {
    let best = known
        .iter()
        .map(|k| (strsim::jaro_winkler(got, k), *k))
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .filter(|(s, _)| *s > 0.7);
    let hint = best.map_or(String::new(), |(_, k)| format!(" (did you mean '{k}'?)"));
    format!("unknown {what} '{got}'{hint}; known: {}", known.join(", "))
}

fn controller(id: &str, ctx: &str) -> Result<ControllerDef, String> {
    CONTROLLERS
        .iter()
        .find(|c| c.id == id)
        .copied()
        .ok_or_else(|| {
            let ids: Vec<&str> = CONTROLLERS.iter().map(|c| c.id).collect();
            format!("{ctx}: {}", did_you_mean("controller", id, &ids))
        })
}

impl Config {
    /// Parses `text` (named `name` in errors); relative paths start at `base`.
    pub fn parse(text: &str, name: &str, base: &Path) -> Result<Config, String> {
        let f: ConfigFile = toml::from_str(text).map_err(|e| format!("{name}: {e}"))?;
        let abs = |p: &Path| -> PathBuf {
            let p = if p.is_absolute() {
                p.to_path_buf()
            } else {
                base.join(p)
            };
            std::path::absolute(&p).unwrap_or(p)
        };
        let mut controllers = Vec::new();
        for id in &f.controllers {
            controllers.push(controller(id, &format!("{name}: controllers"))?);
        }
        controllers.sort_by_key(|c| CONTROLLERS.iter().position(|d| d.id == c.id));
        controllers.dedup();
        let ids: Vec<&str> = MANEUVERS.iter().map(|m| m.0).collect();
        let mut maneuvers = Vec::new();
        for m in &f.maneuvers {
            let def = MANEUVERS.iter().find(|d| d.0 == m).ok_or_else(|| {
                format!("{name}: maneuvers: {}", did_you_mean("maneuver", m, &ids))
            })?;
            maneuvers.push(*def);
        }
        maneuvers.sort_by_key(|m| MANEUVERS.iter().position(|d| d.0 == m.0));
        maneuvers.dedup();
        if f.mu.is_empty() || f.mu.iter().any(|m| !(*m > 0.0 && m.is_finite())) {
            return Err(format!(
                "{name}: mu must be a non-empty list of positive numbers, got {:?}",
                f.mu
            ));
        }
        if f.plants.is_empty() {
            return Err(format!("{name}: no [[plant]]"));
        }
        let mut plants = f.plants.clone();
        for (k, p) in plants.iter_mut().enumerate() {
            if p.id.is_empty() || !p.id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                return Err(format!(
                    "{name}: plant[{k}].id '{}': expected letters, digits and _",
                    p.id
                ));
            }
            if f.plants[..k].iter().any(|q| q.id == p.id) {
                return Err(format!("{name}: plant id '{}' given twice", p.id));
            }
            p.fmu = p.fmu.as_deref().map(abs);
            p.map = p.map.as_deref().map(abs);
            p.params = p.params.as_deref().map(abs);
        }
        let plant_ids: Vec<&str> = plants.iter().map(|p| p.id.as_str()).collect();
        let known_plant = |id: &str, ctx: &str| -> Result<(), String> {
            if plant_ids.contains(&id) {
                Ok(())
            } else {
                Err(format!(
                    "{name}: {ctx}: {}",
                    did_you_mean("plant", id, &plant_ids)
                ))
            }
        };
        let series = match &f.series {
            None => None,
            Some(s) => {
                for p in &s.plants {
                    known_plant(p, "series.plants")?;
                }
                let ctls = match &s.controllers {
                    None => controllers.clone(),
                    Some(ids) => ids
                        .iter()
                        .map(|id| controller(id, &format!("{name}: series.controllers")))
                        .collect::<Result<_, _>>()?,
                };
                if let Some(a) = &s.amplitudes_deg {
                    if a.iter().any(|x| !(*x > 0.0 && *x <= 360.0)) {
                        return Err(format!(
                            "{name}: series.amplitudes_deg {a:?}: expected angles in (0, 360]"
                        ));
                    }
                }
                let dirs = match &s.directions {
                    None => vec![1, -1],
                    Some(d) => d
                        .iter()
                        .map(|x| match x.as_str() {
                            "left" => Ok(1),
                            "right" => Ok(-1),
                            _ => Err(format!(
                                "{name}: series.directions: '{x}': expected \"left\" or \"right\""
                            )),
                        })
                        .collect::<Result<_, _>>()?,
                };
                Some(Series {
                    plants: s.plants.clone(),
                    controllers: ctls,
                    amplitudes_deg: s.amplitudes_deg.clone(),
                    directions: dirs,
                })
            }
        };
        let plot_plant = match f.plots.as_ref().and_then(|p| p.plant.clone()) {
            None => Some("reference".to_string()).filter(|p| plant_ids.contains(&p.as_str())),
            Some(p) if p.is_empty() => None,
            Some(p) => {
                known_plant(&p, "plots.plant")?;
                Some(p)
            }
        };
        let reference_controller = f
            .reference_controller
            .clone()
            .unwrap_or_else(|| "baseline".into());
        controller(
            &reference_controller,
            &format!("{name}: reference_controller"),
        )?;
        let set = f
            .set
            .iter()
            .map(|s| {
                s.parse::<Override>()
                    .map_err(|e| format!("{name}: set: {e}"))
            })
            .collect::<Result<_, _>>()?;
        if let Some(stop) = f.stop {
            if !(stop > 0.0 && stop.is_finite()) {
                return Err(format!("{name}: stop = {stop}: expected a positive time"));
            }
        }
        Ok(Config {
            systems: abs(f.systems.as_deref().unwrap_or(Path::new("."))),
            vehicle: f.vehicle.as_deref().map(abs),
            controllers,
            maneuvers,
            mu: f.mu.clone(),
            plants,
            series,
            plot_plant,
            reference_controller,
            set,
            stop: f.stop,
        })
    }

    /// Reads `path`, or the default matrix relative to `./scenarios/` without one.
    pub fn load(path: Option<&Path>) -> Result<Config, String> {
        match path {
            Some(p) => {
                let text =
                    std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
                Config::parse(
                    &text,
                    &p.display().to_string(),
                    p.parent().unwrap_or(Path::new(".")),
                )
            }
            None => Config::parse(
                DEFAULT_CONFIG,
                "the default matrix (scenarios/eval.toml)",
                Path::new(DEFAULT_BASE),
            ),
        }
    }

    /// Applies `--fmu ID=FMU` and `--map ID=MAP` of the command line: the FMU and the variable
    /// map of the `plant` instance in the runs of the plant `ID` of the matrix (they replace
    /// the file's `fmu` and `map`; relative paths start at the working directory).
    pub fn replace_plants(
        &mut self,
        fmus: &[FmuOverride],
        maps: &[FmuOverride],
    ) -> Result<(), String> {
        let ids: Vec<String> = self.plants.iter().map(|p| p.id.clone()).collect();
        let ids: Vec<&str> = ids.iter().map(String::as_str).collect();
        for (flag, list) in [("--fmu", fmus), ("--map", maps)] {
            for o in list {
                let Some(p) = self.plants.iter_mut().find(|p| p.id == o.instance) else {
                    // `plant` is the instance name `run` takes, no plant id: no did-you-mean
                    let what = if o.instance == "plant" {
                        format!(
                            "'plant' is no plant id of the matrix (known: {})",
                            ids.join(", ")
                        )
                    } else {
                        did_you_mean("plant", &o.instance, &ids)
                    };
                    let id = ids.first().copied().unwrap_or("reference");
                    return Err(format!(
                        "{flag} {}={}: {what}; eval's --fmu and --map take the id of a plant of \
                         the matrix, whose runs then load that FMU and map for their 'plant' \
                         instance: e.g. --fmu {id}=CarSim.fmu --map {id}=scenarios/maps/carsim.toml",
                        o.instance,
                        o.path.display(),
                    ));
                };
                let path = std::path::absolute(&o.path).unwrap_or_else(|_| o.path.clone());
                if flag == "--fmu" {
                    p.fmu = Some(path);
                } else {
                    p.map = Some(path);
                }
            }
        }
        Ok(())
    }

    /// The nominal road friction (the first).
    pub fn nominal_mu(&self) -> f64 {
        self.mu[0]
    }

    /// The system file of a maneuver and controller.
    pub fn system_file(&self, maneuver: &str, c: &ControllerDef) -> PathBuf {
        self.systems.join(format!("{maneuver}_{}.toml", c.suffix))
    }

    /// Every file the matrix needs that is missing (system files, FMUs, parameter files).
    pub fn missing_files(&self) -> Vec<PathBuf> {
        let mut need: Vec<PathBuf> = Vec::new();
        for m in &self.maneuvers {
            for c in &self.controllers {
                need.push(self.system_file(m.0, c));
            }
        }
        if let Some(s) = &self.series {
            need.push(self.systems.join("sis_open.toml"));
            for c in &s.controllers {
                need.push(self.system_file("fmvss126", c));
            }
        }
        need.extend(self.vehicle.clone());
        for p in &self.plants {
            need.extend(p.fmu.clone());
            need.extend(p.map.clone());
            need.extend(p.params.clone());
        }
        need.sort();
        need.dedup();
        need.into_iter().filter(|p| !p.is_file()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_matrix_parses_and_is_the_issue_s() {
        let c = Config::parse(DEFAULT_CONFIG, "default", Path::new("scenarios")).unwrap();
        let ids: Vec<&str> = c.controllers.iter().map(|c| c.id).collect();
        assert_eq!(ids, ["open", "baseline", "rl", "rl_sf_gd", "rl_sf_qp"]);
        let m: Vec<&str> = c.maneuvers.iter().map(|m| m.0).collect();
        assert_eq!(m, ["fmvss126", "jturn", "free", "dlc"]);
        let p: Vec<&str> = c.plants.iter().map(|p| p.id.as_str()).collect();
        assert_eq!(p, ["reference", "plant7", "plant7_calibrated"]);
        assert_eq!(c.mu.len(), 2);
        assert_eq!(c.nominal_mu(), 1.0);
        assert!((c.mu[1] - 0.5).abs() < 0.05);
        let s = c.series.clone().unwrap();
        assert!(s.plants.contains(&"reference".to_string()));
        assert_eq!(s.controllers.len(), 5);
        assert!(s.amplitudes_deg.is_none(), "the standard's series, from A");
        assert_eq!(s.directions, [1, -1]);
        assert_eq!(c.plot_plant.as_deref(), Some("reference"));
    }

    #[test]
    fn bad_configs_are_refused_with_the_key() {
        let base = "controllers = [\"open\"]\nmaneuvers = [\"fmvss126\"]\nmu = [1.0]\n[[plant]]\nid = \"plant7\"\n";
        assert!(Config::parse(base, "t", Path::new(".")).is_ok());
        let e = Config::parse(
            &base.replace("\"open\"", "\"baselin\""),
            "t",
            Path::new("."),
        )
        .unwrap_err();
        assert!(e.contains("did you mean 'baseline'"), "{e}");
        let e = Config::parse(&base.replace("fmvss126", "fmvss"), "t", Path::new(".")).unwrap_err();
        assert!(e.contains("maneuver 'fmvss'"), "{e}");
        let e = Config::parse(&base.replace("[1.0]", "[]"), "t", Path::new(".")).unwrap_err();
        assert!(e.contains("mu"), "{e}");
        let e = Config::parse(
            &format!("{base}[series]\nplants = [\"ref\"]\n"),
            "t",
            Path::new("."),
        )
        .unwrap_err();
        assert!(e.contains("series.plants"), "{e}");
        let e = Config::parse(&format!("{base}colour = 1\n"), "t", Path::new(".")).unwrap_err();
        assert!(e.contains("colour"), "{e}");
    }
}
