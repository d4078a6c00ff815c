//! Learning-curve pictures (PNG, the shared `plot` crate) next to the CSV files: the mean
//! return, and the yaw-rate RMSE of the training episodes and of the deterministic
//! evaluations, against the iteration.

use super::train::CurveRow;
use plot::{Panel, Series, COLORS};
use std::path::Path;

/// Writes the learning curve of stage `title` as a PNG of two panels.
pub fn learning_curve(path: &Path, title: &str, rows: &[CurveRow]) -> anyhow::Result<()> {
    if rows.is_empty() {
        return Ok(());
    }
    let x: Vec<f64> = rows.iter().map(|r| r.iteration as f64).collect();
    let ret: Vec<f64> = rows.iter().map(|r| r.mean_return).collect();
    let train: Vec<f64> = rows.iter().map(|r| r.train_rmse).collect();
    // evaluations are every few iterations: hold the last one in between (NaN before)
    let mut last = f64::NAN;
    let eval: Vec<f64> = rows
        .iter()
        .map(|r| {
            if let Some(e) = r.eval_rmse {
                last = e;
            }
            last
        })
        .collect();
    plot::figure(
        path,
        plot::PANEL_SIZE,
        &[
            Panel {
                title: format!("{title}: mean episode return"),
                x_label: "iteration".into(),
                y_label: "return".into(),
                x: &x,
                series: vec![Series {
                    label: "mean return (training episodes)".into(),
                    values: &ret,
                    color: COLORS[0],
                }],
                scale: 1.0,
                log_y: false,
            },
            Panel {
                title: format!("{title}: yaw-rate RMSE"),
                x_label: "iteration".into(),
                y_label: "RMSE [deg/s]".into(),
                x: &x,
                series: vec![
                    Series {
                        label: "training episodes (sampled actions, noise)".into(),
                        values: &train,
                        color: COLORS[1],
                    },
                    Series {
                        label: "evaluation (mean action, no noise)".into(),
                        values: &eval,
                        color: COLORS[2],
                    },
                ],
                scale: 1.0,
                log_y: false,
            },
        ],
    )
}
