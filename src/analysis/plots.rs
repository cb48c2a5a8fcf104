//! Plots of a report (PNG and SVG, plotters): the study's figures from replayed logs.
//!
//! Text is rasterised with a TrueType font found at run time: `$CAPSULE_VIEW_FONT`, else the
//! first of [`FONT_CANDIDATES`] that exists (DejaVu Sans or Liberation Sans on most Linux
//! systems). Without one no plot is written and the error says how to provide a font.

use crate::error::{Error, Result};
use crate::scene::W;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// Fonts tried in order when `$CAPSULE_VIEW_FONT` is not set.
pub const FONT_CANDIDATES: [&str; 4] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// Register the font once per process.
fn ensure_font() -> Result<()> {
    static FONT: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let env = std::env::var("CAPSULE_VIEW_FONT").ok();
        let path = env.iter().map(String::as_str).chain(FONT_CANDIDATES).find(|p| Path::new(p).is_file()).ok_or_else(
            || {
                format!(
                    "no TrueType font for the plot labels: set CAPSULE_VIEW_FONT to a .ttf file (tried {})",
                    FONT_CANDIDATES.join(", ")
                )
            },
        )?;
        let bytes = std::fs::read(path).map_err(|e| format!("reading the font {path}: {e}"))?;
        // plotters keeps fonts for the life of the process
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| format!("{path} is not a usable TrueType font"))
    })
    .clone()
    .map_err(Error::Record)
}

/// One curve of a chart.
pub struct Curve {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// Points taken in pairs as separate segments (membrane sections) instead of a polyline.
    pub segments: bool,
}

impl Curve {
    pub fn line(label: String, points: Vec<(f64, f64)>) -> Curve {
        Curve { label, points, segments: false }
    }
}

/// A chart of curves with labelled axes.
pub struct Chart<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub curves: &'a [Curve],
    /// Draw points, joined by thin lines, for sparse data such as Amax against Re.
    pub markers: bool,
    /// Equal scales on both axes, with the corner duct's mid-plane outline (inlet and outlet
    /// arm lengths) — trajectories, membrane sections.
    pub duct_outline: Option<(f64, f64)>,
    /// With `duct_outline`: the region shown [x0, x1, y0, y1] (default: the whole duct).
    pub view: Option<[f64; 4]>,
}

const SIZE: (u32, u32) = (900, 600);

/// Curve colours: the "tab10" set (distinct on white, colour-blind friendlier than a rainbow).
const TAB10: [(u8, u8, u8); 10] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
];

fn colour(i: usize) -> RGBAColor {
    let (r, g, b) = TAB10[i % TAB10.len()];
    RGBColor(r, g, b).to_rgba()
}

fn rr<E: std::fmt::Display>(e: E) -> Error {
    Error::Record(format!("plot: {e}"))
}

fn bounds(curves: &[Curve]) -> ((f64, f64), (f64, f64)) {
    let pts = curves.iter().flat_map(|c| c.points.iter()).filter(|p| p.0.is_finite() && p.1.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    let pad = |a: f64, b: f64| {
        let d = if b > a { 0.08 * (b - a) } else { 0.5 * a.abs().max(1e-3) };
        (a - d, b + d)
    };
    (pad(x0, x1), pad(y0, y1))
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, c: &Chart<'_>) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(rr)?;
    let ((mut x0, mut x1), (mut y0, mut y1)) = bounds(c.curves);
    if let Some((l_in, l_out)) = c.duct_outline {
        // the whole mid-plane of the corner duct, equal scales
        [x0, x1, y0, y1] =
            c.view.unwrap_or([-W / 2.0 - 0.5, W / 2.0 + l_out + 0.5, -W / 2.0 - l_in - 0.5, W / 2.0 + 0.5]);
        let (w, h) = (SIZE.0 as f64 - 100.0, SIZE.1 as f64 - 100.0);
        let s = ((x1 - x0) / w).max((y1 - y0) / h);
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        x0 = cx - 0.5 * s * w;
        x1 = cx + 0.5 * s * w;
        y0 = cy - 0.5 * s * h;
        y1 = cy + 0.5 * s * h;
    }
    let mut chart = ChartBuilder::on(&root)
        .caption(c.title, ("sans-serif", 22))
        .margin(14)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(rr)?;
    chart
        .configure_mesh()
        .x_desc(c.x_label)
        .y_desc(c.y_label)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(rr)?;
    if let Some((l_in, l_out)) = c.duct_outline {
        let h = W / 2.0;
        let outline = vec![(-h, -h - l_in), (-h, h), (h + l_out, h), (h + l_out, -h), (h, -h), (h, -h - l_in)];
        chart.draw_series(std::iter::once(PathElement::new(outline, BLACK.stroke_width(2)))).map_err(rr)?;
    }
    for (i, curve) in c.curves.iter().enumerate() {
        let color = colour(i);
        let pts: Vec<(f64, f64)> =
            curve.points.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
        let series = if curve.segments {
            chart
                .draw_series(pts.chunks_exact(2).map(|p| PathElement::new(vec![p[0], p[1]], color.stroke_width(2))))
                .map_err(rr)?
                .label(curve.label.clone())
        } else if c.markers {
            // the points, joined by a thin line in their order
            chart.draw_series(LineSeries::new(pts.clone(), color.stroke_width(1))).map_err(rr)?;
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))
                .map_err(rr)?
                .label(curve.label.clone())
        } else {
            chart.draw_series(LineSeries::new(pts, color.stroke_width(2))).map_err(rr)?.label(curve.label.clone())
        };
        series.legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
    }
    if c.curves.len() > 1 || c.curves.iter().any(|k| !k.label.is_empty()) {
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            // in the duct plots the upper right is the secondary arm; in the marker plots Amax
            // rises with Re and Ca, so the upper left stays free
            .position(if c.duct_outline.is_some() {
                SeriesLabelPosition::LowerRight
            } else if c.markers {
                SeriesLabelPosition::UpperLeft
            } else {
                SeriesLabelPosition::UpperRight
            })
            .draw()
            .map_err(rr)?;
    }
    root.present().map_err(rr)
}

/// The data behind a chart, one row per point: curve label, x, y, under a header of the axis
/// labels (membrane sections: consecutive rows pair into segments).
pub fn chart_csv(chart: &Chart<'_>) -> String {
    let quote =
        |s: &str| if s.contains([',', '"']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() };
    let mut csv = format!("curve,{},{}\n", quote(chart.x_label), quote(chart.y_label));
    for c in chart.curves {
        let label = quote(&c.label);
        for (x, y) in &c.points {
            csv += &format!("{label},{x:.6},{y:.6}\n");
        }
    }
    csv
}

/// Write `<stem>.png`, `<stem>.svg` and the data behind them, `<stem>.csv` ([`chart_csv`]), in
/// `dir`.
pub fn write_chart(dir: &Path, stem: &str, chart: &Chart<'_>) -> Result<()> {
    ensure_font()?;
    let png = dir.join(format!("{stem}.png"));
    draw(BitMapBackend::new(&png, SIZE).into_drawing_area(), chart)?;
    let svg = dir.join(format!("{stem}.svg"));
    draw(SVGBackend::new(&svg, SIZE).into_drawing_area(), chart)?;
    let csv = dir.join(format!("{stem}.csv"));
    std::fs::write(&csv, chart_csv(chart)).map_err(|e| Error::io(&csv, e))
}
