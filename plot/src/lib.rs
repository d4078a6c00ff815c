//! Line plots into PNG files, the one plotting helper of the workspace (DECISIONS.md 6): the
//! master's `yawguard report` and learn's calibration report both draw with it.
//!
//! A [`Panel`] is one chart (title, axis labels, x values, one or more [`Series`]); a
//! figure stacks panels vertically ([`figure`]); [`line_plot`] is the one-panel case. Text
//! is drawn with DejaVu Sans, bundled by the `dejavu` crate, so no system font is needed;
//! PNGs are encoded by the `png` crate.

use std::path::Path;
use std::sync::Once;

use anyhow::{anyhow, Context, Result};
use plotters::prelude::*;

pub use plotters::style::RGBColor;

/// Default size of one panel in pixels (width, height).
pub const PANEL_SIZE: (u32, u32) = (900, 420);

/// A colour cycle (matplotlib's first four) for series without a colour of their own.
pub const COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
];

/// One line: legend label, y values (same length as the panel's x values), colour.
#[derive(Clone, Debug)]
pub struct Series<'a> {
    /// Legend label.
    pub label: String,
    /// Values, drawn against the panel's x values (multiplied by the panel's `scale`).
    pub values: &'a [f64],
    /// Line colour.
    pub color: RGBColor,
}

/// One chart of a figure.
#[derive(Clone, Debug)]
pub struct Panel<'a> {
    /// Caption above the chart.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// x values shared by every series.
    pub x: &'a [f64],
    /// The lines.
    pub series: Vec<Series<'a>>,
    /// Factor applied to every y value before drawing (e.g. rad -> deg).
    pub scale: f64,
    /// Logarithmic y axis (non-positive values are left out).
    pub log_y: bool,
}

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // Registered under the family name plotters' default text style asks for.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("{e}")
}

/// Range of the finite (and, for a log axis, positive) scaled values, padded by 5 %.
fn y_range(panel: &Panel) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &panel.series {
        for &v in s.values {
            let y = v * panel.scale;
            if y.is_finite() && (!panel.log_y || y > 0.0) {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
    }
    if !lo.is_finite() {
        return if panel.log_y {
            (0.1, 10.0)
        } else {
            (-1.0, 1.0)
        };
    }
    if panel.log_y {
        let (l, h) = (lo.log10(), hi.log10().max(lo.log10() + 1e-3));
        let pad = (h - l) * 0.05;
        (10f64.powf(l - pad), 10f64.powf(h + pad))
    } else {
        let pad = ((hi - lo) * 0.05).max(1e-6);
        (lo - pad, hi + pad)
    }
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    panel: &Panel,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let x0 = panel.x.first().copied().unwrap_or(0.0);
    let x1 = panel.x.last().copied().unwrap_or(1.0).max(x0 + 1e-9);
    let (lo, hi) = y_range(panel);
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(&panel.title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70);
    let points = |s: &Series| {
        let scale = panel.scale;
        let log = panel.log_y;
        panel
            .x
            .iter()
            .zip(s.values.iter())
            .map(move |(&x, &v)| (x, v * scale))
            .filter(move |&(x, y)| x.is_finite() && y.is_finite() && (!log || y > 0.0))
            .collect::<Vec<_>>()
    };
    macro_rules! finish {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(panel.x_label.as_str())
                .y_desc(panel.y_label.as_str())
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(err)?;
            for s in &panel.series {
                let c = s.color;
                chart
                    .draw_series(LineSeries::new(points(s), c.stroke_width(2)))
                    .map_err(err)?
                    .label(s.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .draw()
                .map_err(err)?;
        }};
    }
    if panel.log_y {
        finish!(builder
            .build_cartesian_2d(x0..x1, (lo..hi).log_scale())
            .map_err(err)?);
    } else {
        finish!(builder.build_cartesian_2d(x0..x1, lo..hi).map_err(err)?);
    }
    Ok(())
}

/// Draws `panels` stacked vertically, each `panel_size` pixels, into the PNG file `path`.
pub fn figure(path: &Path, panel_size: (u32, u32), panels: &[Panel]) -> Result<()> {
    register_font();
    let (w, ph) = panel_size;
    let h = ph * panels.len().max(1) as u32;
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let areas = root.split_evenly((panels.len().max(1), 1));
        for (area, panel) in areas.iter().zip(panels) {
            draw_panel(area, panel)?;
        }
        root.present().map_err(err)?;
    }
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc
        .write_header()
        .with_context(|| format!("writing {}", path.display()))?;
    writer
        .write_image_data(&buf)
        .with_context(|| format!("writing {}", path.display()))?;
    writer
        .finish()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// One panel of [`PANEL_SIZE`]: `series` against `time` (scaled by `scale`), into `path`.
pub fn line_plot(
    path: &Path,
    title: &str,
    y_label: &str,
    time: &[f64],
    series: &[Series],
    scale: f64,
) -> Result<()> {
    figure(
        path,
        PANEL_SIZE,
        &[Panel {
            title: title.to_string(),
            x_label: "time [s]".to_string(),
            y_label: y_label.to_string(),
            x: time,
            series: series.to_vec(),
            scale,
            log_y: false,
        }],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png_size(path: &Path) -> (u32, u32) {
        let bytes = std::fs::read(path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
        (be(16), be(20))
    }

    #[test]
    fn figure_writes_a_png_of_the_stacked_size() {
        let dir = tempfile_dir();
        let x: Vec<f64> = (0..100).map(|i| i as f64 * 0.1).collect();
        let a: Vec<f64> = x.iter().map(|t| t.sin()).collect();
        let b: Vec<f64> = x.iter().map(|t| (t + 1.0).exp()).collect();
        let panels = [
            Panel {
                title: "sine".into(),
                x_label: "t".into(),
                y_label: "y".into(),
                x: &x,
                series: vec![Series {
                    label: "sin".into(),
                    values: &a,
                    color: COLORS[0],
                }],
                scale: 1.0,
                log_y: false,
            },
            Panel {
                title: "exp".into(),
                x_label: "t".into(),
                y_label: "y".into(),
                x: &x,
                series: vec![Series {
                    label: "exp".into(),
                    values: &b,
                    color: COLORS[1],
                }],
                scale: 1.0,
                log_y: true,
            },
        ];
        let p = dir.join("f.png");
        figure(&p, (400, 200), &panels).unwrap();
        assert_eq!(png_size(&p), (400, 400));
        let q = dir.join("l.png");
        line_plot(&q, "one", "y", &x, &panels[0].series, 2.0).unwrap();
        assert_eq!(png_size(&q), PANEL_SIZE);
        assert!(figure(&dir.join("no/such/dir.png"), (100, 100), &panels).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn tempfile_dir() -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("plot-test-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }
}
