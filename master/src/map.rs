//! Variable maps (`--map inst=MAP.toml`): the names a system file uses for an instance's
//! variables, and the variables of the FMU actually loaded for it (a CarSim or Simulink
//! plant in place of ours). The system file stays untouched; the FMU's variables are
//! renamed when it is loaded. Units are not written here: they come from the FMUs'
//! `UnitDefinitions` (see [`crate::units`]); a `gain`/`offset` given here replaces the
//! conversion the units would give, and the run reports it.
//!
//! ```toml
//! description = "CarSim's usual names"
//! [variables]
//! steering_wheel_angle = "IMP_STEER_SW"            # system name = FMU name
//! vx = "Vx"
//! yaw = { name = "Yaw", gain = 0.017453292519943295, offset = 0.0 }
//! ```
//!
//! `gain` and `offset` state `system value = gain * FMU value + offset`, for outputs and
//! inputs alike (an input is given `(system value - offset) / gain`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::units::Affine;

/// One entry of `[variables]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum EntrySpec {
    Name(String),
    Full(FullSpec),
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct FullSpec {
    name: String,
    gain: Option<f64>,
    offset: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MapFile {
    #[allow(dead_code)]
    description: Option<String>,
    variables: BTreeMap<String, EntrySpec>,
}

/// One renamed variable.
#[derive(Debug, Clone, PartialEq)]
pub struct MapEntry {
    /// The name the system file uses.
    pub system: String,
    /// The FMU's name.
    pub fmu: String,
    /// `system = gain * fmu + offset`, when the map gives one (it wins over the units).
    pub explicit: Option<Affine>,
}

/// A variable map, read from a file.
#[derive(Debug, Clone, PartialEq)]
pub struct VarMap {
    /// The file.
    pub file: PathBuf,
    /// The entries, sorted by system name.
    pub entries: Vec<MapEntry>,
}

impl VarMap {
    /// Reads and checks a map file: TOML with a `[variables]` table of
    /// `system_name = "FMU_NAME"` or `{ name, gain, offset }`; every error names the file.
    pub fn load(file: &Path) -> Result<VarMap, String> {
        let text = std::fs::read_to_string(file)
            .map_err(|e| format!("{}: cannot read the map: {e}", file.display()))?;
        Self::parse(file, &text)
    }

    /// Parses the text of a map file (see [`VarMap::load`]).
    pub fn parse(file: &Path, text: &str) -> Result<VarMap, String> {
        let spec: MapFile = toml::from_str(text)
            .map_err(|e| format!("{}: {}", file.display(), e.to_string().trim_end()))?;
        let mut entries = Vec::new();
        let mut seen: BTreeMap<String, String> = BTreeMap::new();
        for (system, e) in spec.variables {
            let (fmu, gain, offset) = match e {
                EntrySpec::Name(n) => (n, None, None),
                EntrySpec::Full(f) => (f.name, f.gain, f.offset),
            };
            if let Some(prev) = seen.insert(fmu.clone(), system.clone()) {
                return Err(format!(
                    "{}: variables.{system}: the FMU variable '{fmu}' is already mapped to '{prev}'",
                    file.display()
                ));
            }
            let explicit = match (gain, offset) {
                (None, None) => None,
                (g, o) => {
                    let a = Affine {
                        gain: g.unwrap_or(1.0),
                        offset: o.unwrap_or(0.0),
                    };
                    if !(a.gain.is_finite() && a.gain != 0.0 && a.offset.is_finite()) {
                        return Err(format!(
                            "{}: variables.{system}: gain must be finite and non-zero and offset finite (gain {}, offset {})",
                            file.display(),
                            a.gain,
                            a.offset
                        ));
                    }
                    Some(a)
                }
            };
            entries.push(MapEntry {
                system,
                fmu,
                explicit,
            });
        }
        Ok(VarMap {
            file: file.to_path_buf(),
            entries,
        })
    }

    /// The entry of an FMU variable name.
    pub fn by_fmu_name(&self, fmu: &str) -> Option<&MapEntry> {
        self.entries.iter().find(|e| e.fmu == fmu)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_names_and_explicit_conversions() {
        let m = VarMap::parse(
            Path::new("m.toml"),
            "[variables]\nvx = \"Vx\"\nyaw = { name = \"Yaw\", gain = 2.0 }\n",
        )
        .unwrap();
        assert_eq!(m.entries.len(), 2);
        assert_eq!(m.by_fmu_name("Vx").unwrap().system, "vx");
        assert_eq!(
            m.by_fmu_name("Yaw").unwrap().explicit,
            Some(Affine {
                gain: 2.0,
                offset: 0.0
            })
        );
        let e =
            VarMap::parse(Path::new("m.toml"), "[variables]\na = \"X\"\nb = \"X\"\n").unwrap_err();
        assert!(e.contains("already mapped"), "{e}");
        let e = VarMap::parse(
            Path::new("m.toml"),
            "[variables]\na = { name = \"X\", gain = 0.0 }\n",
        )
        .unwrap_err();
        assert!(e.contains("non-zero"), "{e}");
        let e = VarMap::parse(Path::new("m.toml"), "[variabls]\n").unwrap_err();
        assert!(e.starts_with("m.toml:"), "{e}");
    }
}
