//! `yawguard report DIR`: PNG plots and a markdown summary of one run directory.
//!
//! Reads `DIR/result.csv` and `DIR/summary.json` and writes `yaw_rate.png` (yaw rate vs
//! target), `steering.png`, `pressures.png` (the four wheel pressures), `speed.png` and
//! `report.md`. Columns are found by their variable name whatever the instance is called
//! (`*.yaw_rate`, `*.yaw_rate_target`, `*.steering_wheel_angle`, `*.vx`, and
//! `*.brake_pressure_actual_*`, else `*.brake_pressure_*`); a plot whose columns are
//! missing is skipped with a note in report.md. Text is drawn with DejaVu Sans, bundled by
//! the `dejavu` crate, so no system font is needed (the shared `plot` crate draws them).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use plot::{line_plot, Series, COLORS};

/// A result.csv in columns.
#[derive(Debug)]
pub struct Table {
    /// Column names, `time` first.
    pub names: Vec<String>,
    /// The columns.
    pub cols: Vec<Vec<f64>>,
}

impl Table {
    /// Reads a CSV written by the master (header row, numbers; the `csv` crate): every row
    /// has the header's fields.
    pub fn read(path: &Path) -> Result<Table> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let names: Vec<String> = reader
            .headers()
            .with_context(|| format!("{}: reading the header", path.display()))?
            .iter()
            .map(str::to_string)
            .collect();
        if names.is_empty() || names == [""] {
            bail!("{}: empty file", path.display());
        }
        let mut cols = vec![Vec::new(); names.len()];
        for record in reader.records() {
            let record = record.with_context(|| format!("{}", path.display()))?;
            let line = record.position().map_or(0, |p| p.line());
            for (k, field) in record.iter().enumerate() {
                let v: f64 = field.parse().with_context(|| {
                    format!("{}: line {line}: '{field}' is not a number", path.display())
                })?;
                cols[k].push(v);
            }
        }
        Ok(Table { names, cols })
    }

    /// Renames columns `inst.FMU_NAME` of the instances a map belongs to (`(instance,
    /// map)`) to `inst.system_name`, applying a map's explicit gain/offset: a result whose
    /// plant carries another tool's names (CarSim's `IMP_PBK_L1`) reads like ours.
    pub fn apply_maps(&mut self, maps: &[(String, crate::map::VarMap)]) {
        for (k, name) in self.names.iter_mut().enumerate() {
            let Some((inst, var)) = name
                .split_once('.')
                .map(|(i, v)| (i.to_string(), v.to_string()))
            else {
                continue;
            };
            for (i, map) in maps {
                if *i != inst {
                    continue;
                }
                if let Some(e) = map.by_fmu_name(&var) {
                    *name = format!("{inst}.{}", e.system);
                    if let Some(a) = e.explicit {
                        for v in &mut self.cols[k] {
                            *v = a.apply(*v);
                        }
                    }
                }
            }
        }
    }

    /// The first column whose variable name (after the instance's dot) is `var`.
    pub fn find(&self, var: &str) -> Option<(&str, &[f64])> {
        self.names
            .iter()
            .position(|n| n.rsplit('.').next() == Some(var) || n == var)
            .map(|i| (self.names[i].as_str(), self.cols[i].as_slice()))
    }
}

/// Writes the plots and report.md into `dir`; returns the files written.
pub fn report(dir: &Path) -> Result<Vec<PathBuf>> {
    report_with(dir, &[])
}

/// [`report`] of a result whose columns carry another tool's names: `maps` as
/// `(instance, map)` (`yawguard report DIR --map plant=MAP.toml`). A run made with
/// `--map` records our names already and needs none.
pub fn report_with(dir: &Path, maps: &[(String, crate::map::VarMap)]) -> Result<Vec<PathBuf>> {
    let mut table = Table::read(&dir.join("result.csv"))?;
    table.apply_maps(maps);
    let summary: serde_json::Value = match std::fs::read_to_string(dir.join("summary.json")) {
        Ok(s) => {
            serde_json::from_str(&s).with_context(|| format!("{}/summary.json", dir.display()))?
        }
        Err(_) => serde_json::Value::Null,
    };
    let Some((_, time)) = table.find("time") else {
        bail!("{}/result.csv has no time column", dir.display());
    };
    let deg = 180.0 / std::f64::consts::PI;
    let mut written = Vec::new();
    let mut notes = Vec::new();
    let mut plot = |file: &str,
                    title: &str,
                    unit: &str,
                    vars: &[&str],
                    scale: f64,
                    written: &mut Vec<PathBuf>|
     -> Result<()> {
        let series: Vec<Series> = vars
            .iter()
            .filter_map(|v| table.find(v))
            .enumerate()
            .map(|(k, (name, col))| Series {
                label: name.to_string(),
                values: col,
                color: COLORS[k % COLORS.len()],
            })
            .collect();
        if series.is_empty() {
            notes.push(format!(
                "- {file}: skipped, no column named {}",
                vars.join(" or ")
            ));
            return Ok(());
        }
        let p = dir.join(file);
        line_plot(&p, title, unit, time, &series, scale)?;
        written.push(p);
        Ok(())
    };
    plot(
        "yaw_rate.png",
        "Yaw rate vs target",
        "yaw rate [deg/s]",
        &["yaw_rate_target", "yaw_rate"],
        deg,
        &mut written,
    )?;
    plot(
        "steering.png",
        "Steering wheel angle",
        "steering wheel angle [deg]",
        &["steering_wheel_angle"],
        deg,
        &mut written,
    )?;
    let wheels = ["fl", "fr", "rl", "rr"];
    let actual: Vec<String> = wheels
        .iter()
        .map(|w| format!("brake_pressure_actual_{w}"))
        .collect();
    let command: Vec<String> = wheels
        .iter()
        .map(|w| format!("brake_pressure_{w}"))
        .collect();
    let pressures: Vec<&str> = if table.find(&actual[0]).is_some() {
        actual.iter().map(String::as_str).collect()
    } else {
        command.iter().map(String::as_str).collect()
    };
    plot(
        "pressures.png",
        "Wheel brake pressures",
        "pressure [bar]",
        &pressures,
        1.0,
        &mut written,
    )?;
    plot(
        "speed.png",
        "Speed",
        "vx [km/h]",
        &["vx"],
        3.6,
        &mut written,
    )?;

    let mut md = String::new();
    let name = summary
        .get("system")
        .and_then(|v| v.as_str())
        .or_else(|| summary.get("name").and_then(|v| v.as_str()))
        .unwrap_or("run");
    md.push_str(&format!("# Run report: {name}\n\n"));
    if let Some(s) = summary.get("status").and_then(|v| v.as_str()) {
        md.push_str(&format!("Status: {s}"));
        if let Some(t) = summary.get("final_time").and_then(|v| v.as_f64()) {
            md.push_str(&format!(", final time {t} s"));
        }
        md.push_str(".\n\n");
    }
    if let Some(m) = summary.get("metrics").and_then(|v| v.as_object()) {
        md.push_str("| metric | value |\n|---|---|\n");
        for (k, v) in m {
            let text = match v {
                serde_json::Value::Number(n) => format!("{:.4}", n.as_f64().unwrap_or(f64::NAN)),
                other => other.to_string(),
            };
            md.push_str(&format!("| {k} | {text} |\n"));
        }
        md.push('\n');
    }
    for p in &written {
        let f = p.file_name().and_then(|f| f.to_str()).unwrap_or_default();
        md.push_str(&format!("![{f}]({f})\n\n"));
    }
    for n in &notes {
        md.push_str(n);
        md.push('\n');
    }
    let p = dir.join("report.md");
    std::fs::write(&p, md).with_context(|| format!("writing {}", p.display()))?;
    written.push(p);
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read_text(text: &str) -> Result<Table> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("result.csv");
        std::fs::write(&path, text).unwrap();
        Table::read(&path)
    }

    #[test]
    fn result_tables_by_column_and_their_errors() {
        let t = read_text("time,plant.yaw_rate,driver.yaw_rate_target\n0,0.5,1e-3\n0.001,-1,2\n")
            .unwrap();
        assert_eq!(t.names[0], "time");
        assert_eq!(t.cols, [vec![0.0, 0.001], vec![0.5, -1.0], vec![1e-3, 2.0]]);
        assert_eq!(
            t.find("yaw_rate"),
            Some(("plant.yaw_rate", &[0.5, -1.0][..]))
        );
        assert_eq!(
            t.find("yaw_rate_target").unwrap().0,
            "driver.yaw_rate_target"
        );
        assert!(t.find("vx").is_none());

        let e = format!("{:#}", read_text("time,a\n0,1\n1,x\n").unwrap_err());
        assert!(
            e.ends_with("result.csv: line 3: 'x' is not a number: invalid float literal"),
            "{e}"
        );
        let e = format!("{:#}", read_text("").unwrap_err());
        assert!(e.ends_with("result.csv: empty file"), "{e}");
        // A row with a field missing is refused, not read into columns of unequal length.
        let e = format!("{:#}", read_text("time,a\n0,1\n1\n").unwrap_err());
        assert!(e.contains("found record with 1 field"), "{e}");
    }
}
