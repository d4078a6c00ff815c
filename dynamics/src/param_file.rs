//! The parameter-set file format (TOML), written by calibration and read by the plant and the
//! safety filter.
//!
//! ```toml
//! # yawguard Vehicle7 parameter set
//! format_version = 1
//! vehicle = "BMW 320i (CommonRoad parameters_vehicle2) + Pacejka 2006 Table A3.1 tyre"
//! frozen = ["mu", "slip_v_low"]      # optional: the freeze mask (names of frozen parameters)
//!
//! [chassis]                          # one table per group: chassis, steering, wheel_brake, tyre, aero
//! mass = 1093.3                      # SI / FMI units as in the parameter table
//! lf = 1.156
//!
//! [tyre]
//! pdy1 = -0.99
//! ```
//!
//! Rules: `format_version` must be [`FORMAT_VERSION`]; `vehicle` is required; a parameter must
//! sit in its own group's table; unknown names, NaN/inf and out-of-bounds values are errors
//! that name the parameter; parameters not in the file keep their defaults (so a file may
//! override a few values of the default vehicle); without `frozen` the default mask applies.
//! Saving writes every parameter with a round-trip exact decimal.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::params::{check_value, index_of, Group, ParamError, ParameterSet, PARAM_INFO};

/// The file format version this code reads and writes.
pub const FORMAT_VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileRepr {
    format_version: u32,
    vehicle: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    frozen: Option<Vec<String>>,
    #[serde(default)]
    chassis: BTreeMap<String, f64>,
    #[serde(default)]
    steering: BTreeMap<String, f64>,
    #[serde(default)]
    wheel_brake: BTreeMap<String, f64>,
    #[serde(default)]
    tyre: BTreeMap<String, f64>,
    #[serde(default)]
    aero: BTreeMap<String, f64>,
}

fn format_err(context: &str, message: impl ToString) -> ParamError {
    ParamError::Format {
        context: context.to_string(),
        message: message.to_string(),
    }
}

impl ParameterSet {
    /// Parse a parameter file's text; `context` names the source in error messages.
    pub fn from_toml_str(text: &str, context: &str) -> Result<ParameterSet, ParamError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| format_err(context, e))?;
        match table.get("format_version") {
            Some(toml::Value::Integer(v)) if *v == FORMAT_VERSION as i64 => {}
            Some(other) => {
                return Err(ParamError::WrongVersion {
                    found: other.to_string(),
                    expected: FORMAT_VERSION,
                })
            }
            None => {
                return Err(ParamError::WrongVersion {
                    found: "missing".to_string(),
                    expected: FORMAT_VERSION,
                })
            }
        }
        let repr: FileRepr = table.try_into().map_err(|e| format_err(context, e))?;
        let mut set = ParameterSet::bmw_320i();
        set.vehicle = repr.vehicle;
        let groups = [
            (Group::Chassis, &repr.chassis),
            (Group::Steering, &repr.steering),
            (Group::WheelBrake, &repr.wheel_brake),
            (Group::Tyre, &repr.tyre),
            (Group::Aero, &repr.aero),
        ];
        for (group, values) in groups {
            for (name, &value) in values {
                let i = index_of(name).ok_or_else(|| ParamError::UnknownName(name.clone()))?;
                if PARAM_INFO[i].group != group {
                    return Err(ParamError::WrongGroup {
                        name: name.clone(),
                        expected: PARAM_INFO[i].group,
                        found: group.as_str().to_string(),
                    });
                }
                check_value(i, value)?;
                set.set(i, value)?;
            }
        }
        if let Some(frozen) = repr.frozen {
            set.unfreeze_all();
            for name in &frozen {
                set.set_frozen(name, true)?;
            }
        }
        Ok(set)
    }

    /// The file text of this set (every parameter, grouped, with the freeze mask).
    pub fn to_toml_string(&self) -> String {
        let mut repr = FileRepr {
            format_version: FORMAT_VERSION,
            vehicle: self.vehicle.clone(),
            frozen: Some(
                PARAM_INFO
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| self.is_frozen(*i))
                    .map(|(_, p)| p.name.to_string())
                    .collect(),
            ),
            chassis: BTreeMap::new(),
            steering: BTreeMap::new(),
            wheel_brake: BTreeMap::new(),
            tyre: BTreeMap::new(),
            aero: BTreeMap::new(),
        };
        for (i, info) in PARAM_INFO.iter().enumerate() {
            let v = self.params().v[i];
            let map = match info.group {
                Group::Chassis => &mut repr.chassis,
                Group::Steering => &mut repr.steering,
                Group::WheelBrake => &mut repr.wheel_brake,
                Group::Tyre => &mut repr.tyre,
                Group::Aero => &mut repr.aero,
            };
            map.insert(info.name.to_string(), v);
        }
        let body = toml::to_string(&repr).expect("a parameter set always serialises");
        format!("# yawguard Vehicle7 parameter set (format documented in dynamics/src/param_file.rs)\n{body}")
    }

    /// Load a parameter file.
    pub fn load(path: impl AsRef<Path>) -> Result<ParameterSet, ParamError> {
        Self::load_with(path, |p| std::fs::read_to_string(p))
    }

    /// [`ParameterSet::load`] with the file read by `read` (as `std::fs::read_to_string`),
    /// for a caller that keeps what it read (the safety-filter and baseline FMUs keep the set
    /// while the file reads the same).
    pub fn load_with(
        path: impl AsRef<Path>,
        read: impl FnOnce(&Path) -> std::io::Result<String>,
    ) -> Result<ParameterSet, ParamError> {
        let path = path.as_ref();
        let text = read(path).map_err(|source| ParamError::Io {
            path: path.display().to_string(),
            source,
        })?;
        ParameterSet::from_toml_str(&text, &path.display().to_string())
    }

    /// Save to a parameter file.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), ParamError> {
        let path = path.as_ref();
        std::fs::write(path, self.to_toml_string()).map_err(|source| ParamError::Io {
            path: path.display().to_string(),
            source,
        })
    }

    /// The parameters a file sets explicitly, with their values, in table order: what a
    /// master sets on a plant instance (`yawguard run --params plant=FILE`). The file is
    /// checked as by [`ParameterSet::load`].
    pub fn load_entries(path: impl AsRef<Path>) -> Result<Vec<(&'static str, f64)>, ParamError> {
        let path = path.as_ref();
        let set = ParameterSet::load(path)?;
        let text = std::fs::read_to_string(path).map_err(|source| ParamError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let table: toml::Table =
            toml::from_str(&text).map_err(|e| format_err(&path.display().to_string(), e))?;
        Ok(PARAM_INFO
            .iter()
            .enumerate()
            .filter(|(_, info)| {
                table
                    .get(info.group.as_str())
                    .and_then(|g| g.as_table())
                    .is_some_and(|g| g.contains_key(info.name))
            })
            .map(|(i, info)| (info.name, set.params().v[i]))
            .collect())
    }

    /// Unfreeze every parameter.
    pub fn unfreeze_all(&mut self) {
        for g in Group::ALL {
            self.set_group_frozen(g, false);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_exact() {
        let mut s = ParameterSet::bmw_320i();
        s.set_by_name("mass", 1_234.567_890_123).unwrap();
        s.set_by_name("pdy1", -0.987_654_321_012_345_6).unwrap();
        s.set_frozen("mass", true).unwrap();
        s.vehicle = "test car".into();
        let text = s.to_toml_string();
        let back = ParameterSet::from_toml_str(&text, "test").unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn file_on_disk() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.toml");
        let s = ParameterSet::bmw_320i();
        s.save(&path).unwrap();
        assert_eq!(ParameterSet::load(&path).unwrap(), s);
        let e = ParameterSet::load(dir.path().join("missing.toml")).unwrap_err();
        assert!(e.to_string().contains("missing.toml"), "{e}");
    }

    #[test]
    fn entries_are_the_names_in_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.toml");
        std::fs::write(
            &path,
            "format_version = 1\nvehicle = \"x\"\n[tyre]\npky1 = -20\n[chassis]\nmass = 1500\n",
        )
        .unwrap();
        let e = ParameterSet::load_entries(&path).unwrap();
        assert_eq!(e, vec![("mass", 1500.0), ("pky1", -20.0)]);
        std::fs::write(
            &path,
            "format_version = 1\nvehicle = \"x\"\n[chassis]\nmass = 1\n",
        )
        .unwrap();
        assert!(ParameterSet::load_entries(&path).is_err());
    }

    #[test]
    fn partial_file_keeps_defaults() {
        let s = ParameterSet::from_toml_str(
            "format_version = 1\nvehicle = \"x\"\n[chassis]\nmass = 1500\n",
            "t",
        )
        .unwrap();
        assert_eq!(s.get_by_name("mass").unwrap(), 1500.0);
        assert_eq!(s.get_by_name("lf").unwrap(), 1.156);
        assert_eq!(s.vehicle, "x");
    }

    fn err(text: &str) -> String {
        ParameterSet::from_toml_str(text, "f.toml")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn clear_errors() {
        let head = "format_version = 1\nvehicle = \"x\"\n";
        let e = err(&format!("{head}[chassis]\nmasss = 1\n"));
        assert!(e.contains("unknown parameter 'masss'"), "{e}");
        let e = err(&format!("{head}[chassis]\nmass = 10\n"));
        assert!(e.contains("'mass' = 10") && e.contains("bounds"), "{e}");
        let e = err(&format!("{head}[chassis]\nmass = nan\n"));
        assert!(e.contains("'mass'") && e.contains("not a finite"), "{e}");
        let e = err(&format!("{head}[tyre]\nmass = 1000\n"));
        assert!(e.contains("group [chassis]"), "{e}");
        let e = err("format_version = 2\nvehicle = \"x\"\n");
        assert!(e.contains("format_version 2"), "{e}");
        let e = err("vehicle = \"x\"\n");
        assert!(e.contains("missing"), "{e}");
        let e = err("format_version = 1\n");
        assert!(e.contains("vehicle"), "{e}");
        let e = err(&format!("{head}[chassis]\nmass = \"heavy\"\n"));
        assert!(e.contains("f.toml"), "{e}");
        let e = err(&format!("{head}frozen = [\"nope\"]\n"));
        assert!(e.contains("'nope'"), "{e}");
        let e = err(&format!("{head}[brakes]\nx = 1\n"));
        assert!(e.contains("brakes"), "{e}");
    }
}
