//! The files of `yawguard eval`: eval.json, table.csv, table.md and the plots.

use std::fmt::Write as _;
use std::path::Path;

use plot::{figure, Panel, RGBColor, Series, PANEL_SIZE};

use super::{Config, EvalReport, Row, CONTROLLERS, MANEUVERS};
use crate::report::Table;

/// Colours of the controllers in the plots (by position in [`CONTROLLERS`]), and the target's.
const CONTROLLER_COLORS: [RGBColor; 5] = [
    RGBColor(127, 127, 127),
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
];
const TARGET_COLOR: RGBColor = RGBColor(0, 0, 0);

fn label(id: &str) -> &str {
    CONTROLLERS
        .iter()
        .find(|c| c.id == id)
        .map_or(id, |c| c.label)
}

fn color(id: &str) -> RGBColor {
    CONTROLLERS
        .iter()
        .position(|c| c.id == id)
        .map_or(TARGET_COLOR, |k| CONTROLLER_COLORS[k])
}

/// Writes every file; the error names the file.
pub fn write_all(cfg: &Config, report: &EvalReport, out: &Path) -> Result<(), String> {
    let json = serde_json::to_string_pretty(report).map_err(|e| e.to_string())? + "\n";
    let write = |name: &str, text: &str| {
        std::fs::write(out.join(name), text)
            .map_err(|e| format!("{}: {e}", out.join(name).display()))
    };
    write("eval.json", &json)?;
    write(
        "table.csv",
        &csv_text(&report.rows).map_err(|e| format!("table.csv: {e}"))?,
    )?;
    let plots = plots(cfg, &report.rows, &out.join("plots"))?;
    write("table.md", &markdown(cfg, report, &plots))?;
    Ok(())
}

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| format!("{x:?}"))
}

fn optb(v: Option<bool>) -> String {
    v.map_or(String::new(), |x| x.to_string())
}

/// table.csv: one line per row, the scalar columns of eval.json.
fn csv_text(rows: &[Row]) -> Result<String, csv::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "plant",
        "maneuver",
        "controller",
        "mu",
        "direction",
        "amplitude_deg",
        "amplitude_in_a",
        "status",
        "yaw_rate_rmse",
        "yaw_rate_rmse_change_pct",
        "beta_max_abs",
        "slip_ratio_max_abs",
        "slip_violation_steps",
        "fmvss126_ratio_1000",
        "fmvss126_ratio_1750",
        "fmvss126_lateral_displacement",
        "fmvss126_pass_ratio_1000",
        "fmvss126_pass_ratio_1750",
        "fmvss126_pass_displacement",
        "fmvss126_pass",
        "speed_initial",
        "speed_final",
        "speed_lost",
        "step_time_mean_us",
        "step_time_p99_us",
        "run_dir",
    ])?;
    for r in rows {
        let status = serde_json::to_value(&r.status)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        w.write_record([
            r.plant.clone(),
            r.maneuver.clone(),
            r.controller.clone(),
            format!("{:?}", r.mu),
            r.direction.clone().unwrap_or_default(),
            opt(r.amplitude_deg),
            opt(r.amplitude_in_a),
            status,
            opt(r.yaw_rate_rmse),
            opt(r.yaw_rate_rmse_change_pct),
            opt(r.beta_max_abs),
            opt(r.slip_ratio_max_abs),
            opt(r.slip_violation_steps),
            opt(r.fmvss126_ratio_1000),
            opt(r.fmvss126_ratio_1750),
            opt(r.fmvss126_lateral_displacement),
            optb(r.fmvss126_pass_ratio_1000),
            optb(r.fmvss126_pass_ratio_1750),
            optb(r.fmvss126_pass_displacement),
            optb(r.fmvss126_pass),
            opt(r.speed_initial),
            opt(r.speed_final),
            opt(r.speed_lost),
            opt(r.step_time_mean_us),
            opt(r.step_time_p99_us),
            r.run_dir.display().to_string(),
        ])?;
    }
    let bytes = w.into_inner().map_err(|e| e.into_error())?;
    Ok(String::from_utf8_lossy(&bytes).into_owned())
}

fn f(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".to_string(), |x| format!("{x:.digits$}"))
}

fn fmvss_cell(r: &Row) -> String {
    if !r.maneuver.starts_with("fmvss126") {
        return "–".into();
    }
    if let Some(e) = &r.fmvss126_error {
        return format!("fail ({e})");
    }
    format!(
        "{} / {}, {}, {}",
        f(r.fmvss126_ratio_1000, 2),
        f(r.fmvss126_ratio_1750, 2),
        f(r.fmvss126_lateral_displacement, 2),
        match r.fmvss126_pass {
            Some(true) => "pass",
            Some(false) => "**fail**",
            None => "–",
        }
    )
}

fn status_note(r: &Row) -> String {
    match (&r.status, &r.message) {
        (crate::sim::Status::Completed, _) => String::new(),
        (s, m) => format!(
            " ({}{})",
            serde_json::to_value(s)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default(),
            m.as_deref().map_or(String::new(), |m| format!(": {m}"))
        ),
    }
}

fn maneuver_label(id: &str) -> String {
    MANEUVERS
        .iter()
        .find(|m| m.0 == id)
        .map_or(id.to_string(), |m| m.1.to_string())
}

/// The header and one line of the main table.
const MAIN_HEADER: &str = "| maneuver | controller | yaw-rate RMSE [deg/s] | vs baseline | max \\|beta\\| [deg] | max \\|slip\\| | slip-limit steps [1 ms] | FMVSS 126 ratio 1.0 s / 1.75 s, disp. [m], pass | speed lost [m/s] | control step mean / p99 [us] |\n|---|---|---|---|---|---|---|---|---|---|\n";

/// Microseconds with 2 significant digits below 100.
fn us(x: f64) -> String {
    if x < 10.0 {
        format!("{x:.1}")
    } else {
        format!("{x:.0}")
    }
}

fn main_line(r: &Row, reference: &str) -> String {
    format!(
        "| {} | {}{} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
        maneuver_label(&r.maneuver),
        label(&r.controller),
        status_note(r),
        f(r.yaw_rate_rmse, 2),
        r.yaw_rate_rmse_change_pct
            .filter(|_| r.controller != reference)
            .map_or("–".into(), |p| format!("{p:+.0} %")),
        f(r.beta_max_abs, 1),
        f(r.slip_ratio_max_abs, 3),
        f(r.slip_violation_steps, 0),
        fmvss_cell(r),
        f(r.speed_lost, 1),
        match (r.step_time_mean_us, r.step_time_p99_us) {
            (Some(a), Some(b)) => format!("{} / {}", us(a), us(b)),
            _ => "–".into(),
        },
    )
}

/// table.md: per plant and friction the maneuvers x controllers, then the series.
fn markdown(cfg: &Config, report: &EvalReport, plots: &[String]) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# yawguard eval\n");
    let _ = writeln!(
        md,
        "Controllers' car: {}. Every number from the runs' summary.json (metrics of the system \
         files in {}, doStep statistics); RMSE from 1 s; slip-limit steps: 1 ms steps with some \
         wheel over the safety filter's limits; control step: the controller's instances' doStep \
         times summed (mean; p99 summed, an upper bound), measured with {} runs in parallel, \
         load average {} at the start and {} at the end. {} runs, {:.0} s wall.\n",
        cfg.vehicle
            .as_ref()
            .map_or("the FMUs' own".to_string(), |p| p.display().to_string()),
        cfg.systems.display(),
        report.machine["jobs"],
        report.machine["load_average_start"].as_str().unwrap_or("?"),
        report.machine["load_average_end"].as_str().unwrap_or("?"),
        report.rows.len(),
        report.wall_time_s
    );
    for p in &cfg.plants {
        for &mu in &cfg.mu {
            let rows: Vec<&Row> = report
                .rows
                .iter()
                .filter(|r| r.plant == p.id && r.mu == mu && r.direction.is_none())
                .collect();
            if rows.is_empty() {
                continue;
            }
            let _ = writeln!(md, "## {}, mu = {mu}\n", p.id);
            if let Some(map) = &p.map {
                // a foreign plant: say what ran in this plant's place
                let fmu = p.fmu.as_ref().map_or_else(
                    || "the system files' plant FMU".to_string(),
                    |f| format!("`{}`", f.display()),
                );
                let _ = writeln!(
                    md,
                    "Plant: {fmu}, its variables through the map `{}`.\n",
                    map.display()
                );
            }
            md.push_str(MAIN_HEADER);
            for r in rows {
                md.push_str(&main_line(r, &cfg.reference_controller));
            }
            md.push('\n');
        }
    }
    if !report.amplitude_unit.is_empty() {
        let _ = writeln!(
            md,
            "## FMVSS 126 amplitude series (mu = {})\n",
            cfg.nominal_mu()
        );
        let _ = writeln!(
            md,
            "A from the slowly increasing steer (left, right; the car coasts from 80 km/h):\n"
        );
        md.push_str("| plant | A [deg] | angle at 0.3 g left / right [deg] | speed at the end left / right [m/s] | amplitudes [deg] |\n|---|---|---|---|---|\n");
        for u in &report.amplitude_unit {
            let _ = writeln!(
                md,
                "| {} | {}{} | {} | {} | {} |",
                u.plant,
                f(u.a_deg, 1),
                u.error
                    .as_deref()
                    .map_or(String::new(), |e| format!(" ({e})")),
                u.runs_deg
                    .iter()
                    .map(|x| f(*x, 2))
                    .collect::<Vec<_>>()
                    .join(" / "),
                u.speed_final
                    .iter()
                    .map(|x| f(*x, 1))
                    .collect::<Vec<_>>()
                    .join(" / "),
                u.amplitudes_deg
                    .iter()
                    .map(|x| format!("{x:.1}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        md.push_str("\nVerdicts (a run passes when every criterion that applies passes: both yaw-rate ratios, and the lateral displacement from 5A):\n\n| plant | controller | runs passed | failed runs (amplitude [deg] direction: criteria) |\n|---|---|---|---|\n");
        for v in &report.series {
            let fails: Vec<String> = v
                .failures
                .iter()
                .map(|x| {
                    format!(
                        "{:.1} {}: {}",
                        x["amplitude_deg"].as_f64().unwrap_or(f64::NAN),
                        x["direction"].as_str().unwrap_or(""),
                        x["failed"]
                            .as_array()
                            .map(|a| a
                                .iter()
                                .filter_map(|s| s.as_str())
                                .collect::<Vec<_>>()
                                .join("+"))
                            .filter(|s| !s.is_empty())
                            .unwrap_or_else(|| "error".into())
                    )
                })
                .collect();
            let _ = writeln!(
                md,
                "| {} | {} | {} / {}{} | {} |",
                v.plant,
                label(&v.controller),
                v.passed,
                v.runs,
                if v.pass { " (pass)" } else { " (**fail**)" },
                if fails.is_empty() {
                    "–".to_string()
                } else {
                    fails.join("; ")
                }
            );
        }
        md.push('\n');
        for u in &report.amplitude_unit {
            let rows: Vec<&Row> = report
                .rows
                .iter()
                .filter(|r| r.plant == u.plant && r.direction.is_some())
                .collect();
            if rows.is_empty() {
                continue;
            }
            let ctls: Vec<String> = {
                let mut c: Vec<String> = rows.iter().map(|r| r.controller.clone()).collect();
                c.dedup();
                c.sort_by_key(|id| CONTROLLERS.iter().position(|d| d.id == id));
                c.dedup();
                c
            };
            let _ = writeln!(
                md,
                "Series on {} (per run: yaw-rate ratio at 1.0 s / 1.75 s, displacement [m] where it applies; **fail** marks a failed criterion):\n",
                u.plant
            );
            let _ = write!(md, "| amplitude [deg] (A) | direction |");
            for c in &ctls {
                let _ = write!(md, " {} |", label(c));
            }
            md.push_str("\n|---|---|");
            md.push_str(&"---|".repeat(ctls.len()));
            md.push('\n');
            let mut keys: Vec<(String, String, f64, Option<f64>)> = Vec::new();
            for r in &rows {
                let k = (
                    r.maneuver.clone(),
                    r.direction.clone().unwrap_or_default(),
                    r.amplitude_deg.unwrap_or(0.0),
                    r.amplitude_in_a,
                );
                if !keys.iter().any(|x| x.0 == k.0 && x.1 == k.1) {
                    keys.push(k);
                }
            }
            for (m, d, amp, in_a) in keys {
                let _ = write!(md, "| {amp:.1} ({}) | {d} |", f(in_a, 1));
                for c in &ctls {
                    let cell = rows
                        .iter()
                        .find(|r| {
                            r.maneuver == m
                                && r.direction.as_deref() == Some(&d)
                                && &r.controller == c
                        })
                        .map_or("–".to_string(), |r| series_cell(r));
                    let _ = write!(md, " {cell} |");
                }
                md.push('\n');
            }
            md.push('\n');
        }
    }
    if !plots.is_empty() {
        let _ = writeln!(md, "## Plots\n");
        for p in plots {
            let _ = writeln!(md, "![]({p})");
        }
    }
    md
}

fn series_cell(r: &Row) -> String {
    if let Some(e) = &r.fmvss126_error {
        return format!("**fail** ({e})");
    }
    let mark = |v: Option<f64>, ok: Option<bool>| match ok {
        Some(false) => format!("**{}**", f(v, 2)),
        _ => f(v, 2),
    };
    let disp = match r.fmvss126_pass_displacement {
        None => String::new(),
        Some(ok) => format!(", {}", mark(r.fmvss126_lateral_displacement, Some(ok))),
    };
    format!(
        "{} / {}{}",
        mark(r.fmvss126_ratio_1000, r.fmvss126_pass_ratio_1000),
        mark(r.fmvss126_ratio_1750, r.fmvss126_pass_ratio_1750),
        disp
    )
}

/// Per maneuver of the plotted plant at the nominal friction: yaw rate against target
/// with every controller overlaid, and the four wheel pressures (at the wheel). Returns the
/// files, relative to the output directory.
fn plots(cfg: &Config, rows: &[Row], dir: &Path) -> Result<Vec<String>, String> {
    let Some(plant) = &cfg.plot_plant else {
        return Ok(Vec::new());
    };
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut written = Vec::new();
    for (m, title) in &cfg.maneuvers {
        let runs: Vec<(&Row, Table)> = rows
            .iter()
            .filter(|r| {
                &r.plant == plant && r.maneuver == *m && r.mu == cfg.nominal_mu() && r.recorded
            })
            .filter_map(|r| {
                Table::read(&r.run_dir.join("result.csv"))
                    .ok()
                    .map(|t| (r, t))
            })
            .collect();
        if runs.is_empty() {
            continue;
        }
        let n = runs
            .iter()
            .filter_map(|(_, t)| t.find("time").map(|c| c.1.len()))
            .min()
            .unwrap_or(0);
        let Some((_, time)) = runs[0].1.find("time") else {
            continue;
        };
        let time = &time[..n];
        let deg = 180.0 / std::f64::consts::PI;
        let mut yaw = Vec::new();
        if let Some((_, tgt)) = runs[0].1.find("yaw_rate_target") {
            yaw.push(Series {
                label: format!("target ({} run)", label(&runs[0].0.controller)),
                values: &tgt[..n],
                color: TARGET_COLOR,
            });
        }
        for (r, t) in &runs {
            if let Some((_, c)) = t.find("yaw_rate") {
                yaw.push(Series {
                    label: label(&r.controller).to_string(),
                    values: &c[..n],
                    color: color(&r.controller),
                });
            }
        }
        let file = format!("{m}_yaw_rate.png");
        figure(
            &dir.join(&file),
            PANEL_SIZE,
            &[Panel {
                title: format!("{title}, {plant}: yaw rate vs target"),
                x_label: "time [s]".into(),
                y_label: "yaw rate [deg/s]".into(),
                x: time,
                series: yaw,
                scale: deg,
                log_y: false,
            }],
        )
        .map_err(|e| format!("{}: {e:#}", dir.join(&file).display()))?;
        written.push(format!("plots/{file}"));
        let wheels = [
            ("fl", "front left"),
            ("fr", "front right"),
            ("rl", "rear left"),
            ("rr", "rear right"),
        ];
        let panels: Vec<Panel> = wheels
            .iter()
            .map(|(w, name)| Panel {
                title: format!("{title}, {plant}: brake pressure {name} (at the wheel)"),
                x_label: "time [s]".into(),
                y_label: "pressure [bar]".into(),
                x: time,
                series: runs
                    .iter()
                    .filter_map(|(r, t)| {
                        t.find(&format!("brake_pressure_actual_{w}"))
                            .map(|(_, c)| Series {
                                label: label(&r.controller).to_string(),
                                values: &c[..n],
                                color: color(&r.controller),
                            })
                    })
                    .collect(),
                scale: 1.0,
                log_y: false,
            })
            .collect();
        let file = format!("{m}_pressures.png");
        figure(
            &dir.join(&file),
            (PANEL_SIZE.0, PANEL_SIZE.1 * 3 / 4),
            &panels,
        )
        .map_err(|e| format!("{}: {e:#}", dir.join(&file).display()))?;
        written.push(format!("plots/{file}"));
    }
    Ok(written)
}
