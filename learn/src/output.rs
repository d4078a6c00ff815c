//! Validation roll-outs and the files of a calibration run, fixed so other tools can read
//! them:
//!
//! - `OUT/params.toml`: the fitted set in the `dynamics` parameter file format (its freeze
//!   mask: the parameters no stage fitted are frozen);
//! - `OUT/report.json`: `{"wall_time_s", "epochs", "train_loss": [per epoch],
//!   "validation": {"<trace>": {"<signal>": {"before": rmse, "after": rmse}}},
//!   "parameters": {"<name>": {"start", "fitted", "min", "max", "free"}}}` plus
//!   `heldout_loss`, `heldout_start` (each epoch's by its stage's yardstick,
//!   [`crate::calibrate::Outcome::heldout_loss`]), `objective` (mean loss over all training
//!   and over all held-out windows, at the start guess and at the fitted set), `stages` (each
//!   with its window length and stride and its window counts), `interrupted`, `windows`,
//!   `diverged_windows`, `seed`, `threads`, `config`. Signal keys carry their unit ([`REPORT_KEYS`]): the yaw
//!   rate is `yaw_rate_deg_s` (RMSE in deg/s); an RMSE of a diverged roll-out is `null`;
//! - `OUT/loss.png`: training and held-out loss per epoch;
//! - `OUT/validation_<trace>.png`: yaw rate, side slip, lateral acceleration and speed of the
//!   reference, the start guess and the fitted model over the whole trace.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use dynamics::{Params, PARAM_INFO};
use plot::{figure, Panel, Series, COLORS, PANEL_SIZE};
use rayon::prelude::*;
use serde_json::{json, Map, Value};

use crate::calibrate::Outcome;
use crate::config::Config;
use crate::data::{Trace, NOBS, REPORT_KEYS};
use crate::rollout::{rmse, rollout};

/// One validation trace rolled out from its first sample with the start guess and the
/// fitted parameters.
#[derive(Clone, Debug)]
pub struct Validation {
    /// Trace name.
    pub name: String,
    /// RMSE of each observable with the start guess (SI units, [`crate::data::OBSERVABLES`]).
    pub before: [f64; NOBS],
    /// RMSE with the fitted parameters.
    pub after: [f64; NOBS],
    /// Predicted observables with the start guess.
    pub pred_before: Vec<[f64; NOBS]>,
    /// Predicted observables with the fitted parameters.
    pub pred_after: Vec<[f64; NOBS]>,
}

/// Rolls out every trace with both parameter sets (in parallel, results in trace order).
pub fn validate(traces: &[Trace], start: &Params<f64>, fitted: &Params<f64>) -> Vec<Validation> {
    traces
        .par_iter()
        .map(|t| {
            let pred_before = rollout(start, t);
            let pred_after = rollout(fitted, t);
            Validation {
                name: t.name.clone(),
                before: rmse(&pred_before, t),
                after: rmse(&pred_after, t),
                pred_before,
                pred_after,
            }
        })
        .collect()
}

fn num(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

/// The report.json document.
pub fn report_json(
    outcome: &Outcome,
    validation: &[Validation],
    cfg: &Config,
    seed: u64,
    threads: usize,
    wall_time_s: f64,
) -> Value {
    let mut val = Map::new();
    for v in validation {
        let mut sig = Map::new();
        for (s, (key, f)) in REPORT_KEYS.iter().enumerate() {
            sig.insert(
                key.to_string(),
                json!({"before": num(v.before[s] * f), "after": num(v.after[s] * f)}),
            );
        }
        val.insert(v.name.clone(), Value::Object(sig));
    }
    let mut params = Map::new();
    for (i, info) in PARAM_INFO.iter().enumerate() {
        params.insert(
            info.name.to_string(),
            json!({
                "start": outcome.start.params().v[i],
                "fitted": outcome.fitted.params().v[i],
                "min": info.min,
                "max": info.max,
                "free": !outcome.fitted.is_frozen(i),
            }),
        );
    }
    json!({
        "wall_time_s": wall_time_s,
        "epochs": outcome.epochs,
        "train_loss": outcome.train_loss.iter().map(|&v| num(v)).collect::<Vec<_>>(),
        "heldout_loss": outcome.heldout_loss.iter().map(|&v| num(v)).collect::<Vec<_>>(),
        "heldout_start": num(outcome.heldout_start),
        "objective": {
            "train_start": num(outcome.train_objective.0),
            "train_fitted": num(outcome.train_objective.1),
            "heldout_start": num(outcome.heldout_start),
            "heldout_fitted": num(outcome.heldout_fitted),
        },
        "validation": Value::Object(val),
        "parameters": Value::Object(params),
        "stages": outcome.stages,
        "interrupted": outcome.interrupted,
        "windows": {"train": outcome.windows.0, "heldout": outcome.windows.1},
        "diverged_windows": outcome.diverged,
        "calibration_time_s": outcome.wall_time_s,
        "seed": seed,
        "threads": threads,
        "config": serde_json::to_value(cfg).unwrap_or(Value::Null),
    })
}

/// Writes params.toml, report.json, loss.png and one validation PNG per trace into `out`.
#[allow(clippy::too_many_arguments)]
pub fn write_outputs(
    out: &Path,
    outcome: &Outcome,
    validation: &[Validation],
    traces: &[Trace],
    cfg: &Config,
    seed: u64,
    threads: usize,
    wall_time_s: f64,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut written = Vec::new();
    let params = out.join("params.toml");
    outcome
        .fitted
        .save(&params)
        .with_context(|| format!("writing {}", params.display()))?;
    written.push(params);
    let report = out.join("report.json");
    let doc = report_json(outcome, validation, cfg, seed, threads, wall_time_s);
    let text = serde_json::to_string_pretty(&doc)? + "\n";
    std::fs::write(&report, text).with_context(|| format!("writing {}", report.display()))?;
    written.push(report);

    let epochs: Vec<f64> = (1..=outcome.epochs).map(|e| e as f64).collect();
    let loss = out.join("loss.png");
    figure(
        &loss,
        PANEL_SIZE,
        &[Panel {
            title: "Calibration loss".into(),
            x_label: "epoch".into(),
            y_label: "loss (normalised MSE)".into(),
            x: &epochs,
            series: vec![
                Series {
                    label: "training windows".into(),
                    values: &outcome.train_loss,
                    color: COLORS[0],
                },
                Series {
                    label: "held-out windows".into(),
                    values: &outcome.heldout_loss,
                    color: COLORS[1],
                },
            ],
            scale: 1.0,
            log_y: true,
        }],
    )?;
    written.push(loss);

    for (v, t) in validation.iter().zip(traces) {
        let time: Vec<f64> = (0..t.len()).map(|k| k as f64 * t.dt).collect();
        let col = |rows: &[[f64; NOBS]], s: usize| rows.iter().map(|r| r[s]).collect::<Vec<_>>();
        let signals = [
            (
                0,
                "yaw rate",
                "yaw rate [deg/s]",
                180.0 / std::f64::consts::PI,
            ),
            (
                3,
                "side slip angle",
                "beta [deg]",
                180.0 / std::f64::consts::PI,
            ),
            (5, "lateral acceleration", "ay [m/s2]", 1.0),
            (1, "speed", "vx [km/h]", 3.6),
        ];
        let data: Vec<[Vec<f64>; 3]> = signals
            .iter()
            .map(|&(s, ..)| {
                [
                    col(&t.obs, s),
                    col(&v.pred_before, s),
                    col(&v.pred_after, s),
                ]
            })
            .collect();
        let panels: Vec<Panel> = signals
            .iter()
            .zip(&data)
            .map(|(&(s, title, unit, scale), d)| Panel {
                title: format!(
                    "{}: {title} (RMSE start {:.3}, fitted {:.3} {})",
                    t.name,
                    v.before[s] * scale,
                    v.after[s] * scale,
                    unit.split('[').nth(1).unwrap_or("]").trim_end_matches(']')
                ),
                x_label: "time [s]".into(),
                y_label: unit.into(),
                x: &time,
                series: vec![
                    Series {
                        label: "reference".into(),
                        values: &d[0],
                        color: plot::RGBColor(0, 0, 0),
                    },
                    Series {
                        label: "start guess".into(),
                        values: &d[1],
                        color: COLORS[1],
                    },
                    Series {
                        label: "fitted".into(),
                        values: &d[2],
                        color: COLORS[0],
                    },
                ],
                scale,
                log_y: false,
            })
            .collect();
        let p = out.join(format!("validation_{}.png", t.name));
        figure(&p, (1000, 330), &panels)?;
        written.push(p);
    }
    Ok(written)
}
