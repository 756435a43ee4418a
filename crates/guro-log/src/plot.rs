//! PNG charts (plotters): line charts (a run's learning curves), lines with ± sd bands (curves
//! over seeds) and heat maps. Each is drawn
//! into a temporary sibling file and renamed onto its path, so a chart is complete or absent.

use std::path::Path;
use std::sync::OnceLock;

use crate::error::ContextError;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Fonts searched for the axis labels (DejaVu ships with Debian and most Linux systems).
const FONTS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
];

/// Registers a system font for plotters once; false when none is found.
fn font() -> bool {
    static FOUND: OnceLock<bool> = OnceLock::new();
    *FOUND.get_or_init(|| {
        for f in FONTS {
            if let Ok(bytes) = std::fs::read(f) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

/// Draws one line chart of `series` (name, points) into `path`. Without a system TrueType
/// font the chart is drawn without any text (title, axis labels, legend).
///
/// # Errors
/// Nothing to plot, or drawing/encoding errors.
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(&str, Vec<(f64, f64)>)],
) -> Result<(), ContextError> {
    let banded: Vec<BandSeries> =
        series.iter().map(|(n, pts)| (*n, pts.iter().map(|&(x, y)| (x, y, 0.0)).collect())).collect();
    chart(path, title, x_label, y_label, &banded, false)
}

/// A point of a banded curve: x, the mean, and the standard deviation around it.
pub type BandPoint = (f64, f64, f64);

/// A named banded curve, as [`band_chart`] draws it.
pub type BandSeries<'a> = (&'a str, Vec<BandPoint>);

/// Draws lines with shaded bands into `path`: each series is (name, points (x, mean, sd)),
/// drawn as its mean with the band mean ± sd shaded in the line's colour (e.g. a learning
/// curve over seeds). Without a system TrueType font the chart has no text.
///
/// # Errors
/// Nothing to plot, or drawing/encoding errors.
pub fn band_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[BandSeries<'_>],
) -> Result<(), ContextError> {
    chart(path, title, x_label, y_label, series, true)
}

/// [`line_chart`] and [`band_chart`]: lines of (x, y, sd) points, bands drawn when `bands`.
fn chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[BandSeries<'_>],
    bands: bool,
) -> Result<(), ContextError> {
    let text = font();
    if !text {
        tracing::warn!("no TrueType font found (looked for {}): '{}' has no labels", FONTS.join(", "), path.display());
    }
    let sd = |s: f64| if bands && s.is_finite() { s } else { 0.0 };
    let pts: Vec<BandPoint> =
        series.iter().flat_map(|s| s.1.iter().copied()).filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
    if pts.is_empty() {
        crate::bail!("nothing to plot in '{}'", path.display());
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for (x, y, s) in &pts {
        x0 = x0.min(*x);
        x1 = x1.max(*x);
        y0 = y0.min(*y - sd(*s));
        y1 = y1.max(*y + sd(*s));
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let pad = ((y1 - y0) * 0.05).max(1e-3);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let draw = |out: &Path| -> Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::new(out, (900, 560)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut builder = ChartBuilder::on(&root);
        builder.margin(12);
        if text {
            builder.caption(title, ("sans-serif", 22)).x_label_area_size(42).y_label_area_size(64);
        }
        let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1)?;
        if text {
            chart.configure_mesh().x_desc(x_label).y_desc(y_label).label_style(("sans-serif", 14)).draw()?;
        } else {
            chart.configure_mesh().x_labels(0).y_labels(0).draw()?;
        }
        for (i, (name, s)) in series.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            let line: Vec<BandPoint> = s.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
            if bands && line.iter().any(|p| sd(p.2) > 0.0) {
                let mut outline: Vec<(f64, f64)> = line.iter().map(|p| (p.0, p.1 + sd(p.2))).collect();
                outline.extend(line.iter().rev().map(|p| (p.0, p.1 - sd(p.2))));
                chart.draw_series(std::iter::once(Polygon::new(outline, color.mix(0.18).filled())))?;
            }
            let drawn = chart
                .draw_series(LineSeries::new(line.iter().map(|p| (p.0, p.1)), color.stroke_width(2)).point_size(3))?;
            if text && !name.is_empty() {
                drawn
                    .label(*name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
            }
        }
        if text && series.iter().any(|s| !s.0.is_empty()) {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .draw()?;
        }
        root.present()?;
        Ok(())
    };
    write_png(path, draw)
}

/// Draws a heat map into `path`: one cell per (column, row) of `values[row][column]` (NaN
/// cells are left blank), coloured from red (`lo`) to green (`hi`) and labelled with
/// `label(value)`; `columns` and `rows` name the cells along x and y (a single row or column
/// leaves an empty band beside it).
///
/// # Errors
/// Drawing or encoding errors, or `values` whose shape does not match the labels.
#[allow(clippy::too_many_arguments)]
pub fn heat_map(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    columns: &[String],
    rows: &[String],
    values: &[Vec<f64>],
    (lo, hi): (f64, f64),
    label: &dyn Fn(f64) -> String,
) -> Result<(), ContextError> {
    if values.len() != rows.len() || values.iter().any(|r| r.len() != columns.len()) {
        crate::bail!(
            "heat map '{}': {} × {} labels for values of another shape",
            path.display(),
            rows.len(),
            columns.len()
        );
    }
    let text = font();
    let (nx, ny) = (columns.len(), rows.len());
    let draw = |out: &Path| -> Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::new(out, ((160 + 110 * nx as u32).max(560), (120 + 60 * ny as u32).max(220)))
            .into_drawing_area();
        root.fill(&WHITE)?;
        let mut builder = ChartBuilder::on(&root);
        builder.margin(12);
        if text {
            builder.caption(title, ("sans-serif", 20)).x_label_area_size(42).y_label_area_size(70);
        }
        let (cols, rws) = (nx as i32, ny as i32);
        let mut chart = builder
            .build_cartesian_2d((0..(cols - 1).max(1)).into_segmented(), (0..(rws - 1).max(1)).into_segmented())?;
        let name = |labels: &[String], v: &SegmentValue<i32>| match v {
            SegmentValue::CenterOf(i) => labels.get(*i as usize).cloned().unwrap_or_default(),
            _ => String::new(),
        };
        let cx = |v: &SegmentValue<i32>| name(columns, v);
        let cy = |v: &SegmentValue<i32>| name(rows, v);
        let mut mesh = chart.configure_mesh();
        mesh.disable_mesh();
        if text {
            mesh.x_desc(x_label).y_desc(y_label).x_label_formatter(&cx).y_label_formatter(&cy);
            mesh.label_style(("sans-serif", 14)).draw()?;
        } else {
            mesh.x_labels(0).y_labels(0).draw()?;
        }
        for (j, row) in values.iter().enumerate() {
            for (i, &v) in row.iter().enumerate() {
                if !v.is_finite() {
                    continue;
                }
                let f = ((v - lo) / (hi - lo)).clamp(0.0, 1.0);
                let color = RGBColor((220.0 * (1.0 - f)) as u8 + 30, (190.0 * f) as u8 + 40, 60);
                let (x, y) = (i as i32, j as i32);
                let cell = [
                    (SegmentValue::Exact(x), SegmentValue::Exact(y)),
                    (SegmentValue::Exact(x + 1), SegmentValue::Exact(y + 1)),
                ];
                chart.draw_series(std::iter::once(Rectangle::new(cell, color.filled())))?;
                if text {
                    let style = ("sans-serif", 15).into_font().color(&WHITE).pos(Pos::new(HPos::Center, VPos::Center));
                    chart.draw_series(std::iter::once(Text::new(
                        label(v),
                        (SegmentValue::CenterOf(x), SegmentValue::CenterOf(y)),
                        style,
                    )))?;
                }
            }
        }
        root.present()?;
        Ok(())
    };
    write_png(path, draw)
}

/// Runs `draw` on a temporary sibling of `path` (same `.png` extension, which plotters reads
/// the format from) and renames it onto `path`; on failure the temporary file is removed.
fn write_png(
    path: &Path,
    draw: impl FnOnce(&Path) -> Result<(), Box<dyn std::error::Error>>,
) -> Result<(), ContextError> {
    let name = path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp.png", std::process::id()));
    if let Err(e) = draw(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        crate::bail!("cannot draw '{}': {e}", path.display());
    }
    crate::commit_atomic(&tmp, path)
}
