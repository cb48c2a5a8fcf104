//! Plots of a report (PNG and SVG, plotters): the study's figures from replayed logs.
//!
//! Text is rasterised with a TrueType font found at run time: `$CAPSULE_VIEW_FONT`, else the
//! first of [`FONT_CANDIDATES`] that exists (DejaVu Sans or Liberation Sans on most Linux
//! systems). Without one no plot is written and the error says how to provide a font.

use crate::error::{Error, Result};
use crate::scene::W;
use plotters::chart::SeriesAnno;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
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

    /// The points with both coordinates finite (the ones drawn).
    fn finite_points(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.points.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite())
    }

    /// The polyline's pieces: a point with a non-finite coordinate breaks it (a hole in a
    /// series, e.g. a membrane gap not logged while beyond its reach), so nothing is drawn
    /// across it.
    fn finite_runs(&self) -> Vec<Vec<(f64, f64)>> {
        self.points
            .split(|p| !(p.0.is_finite() && p.1.is_finite()))
            .filter(|r| !r.is_empty())
            .map(<[(f64, f64)]>::to_vec)
            .collect()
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

impl Chart<'_> {
    /// The length of the longest curve label, in characters (what the legend's width follows).
    fn longest_label(&self) -> usize {
        self.curves.iter().map(|k| k.label.chars().count()).max().unwrap_or(0)
    }

    /// Whether every x drawn is a whole number (a capsule's place in a train): such an axis is
    /// labelled 1, 2, … rather than plotters' 1.0, 2.0, ….
    fn integer_x(&self) -> bool {
        let mut xs = self.curves.iter().flat_map(|k| k.finite_points().map(|p| p.0)).peekable();
        xs.peek().is_some() && xs.all(|x| x.fract() == 0.0)
    }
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

/// Dash patterns (dash, gap in px) by round of the colour cycle: solid for the first ten curves,
/// then dashed, dotted and long-dashed, so that curves sharing a colour stay apart (40 distinct).
const DASHES: [Option<(u32, u32)>; 4] = [None, Some((10, 5)), Some((3, 4)), Some((18, 4))];

/// How curve `i` is drawn: its colour, stroke width (px) and dash pattern (`None`: solid). A
/// polyline's round of the colour cycle sets its dashes; separate segments (membrane sections,
/// a few px each) cannot show a dash, so after the first round they are drawn thin instead.
fn stroke(i: usize, segments: bool) -> (RGBAColor, u32, Option<(u32, u32)>) {
    let (r, g, b) = TAB10[i % TAB10.len()];
    let round = i / TAB10.len();
    let color = RGBColor(r, g, b).to_rgba();
    if segments {
        (color, if round == 0 { 2 } else { 1 }, None)
    } else {
        (color, 2, DASHES[round % DASHES.len()])
    }
}

/// Curves up to which the legend sits inside the plotting area; a chart with more gets its
/// legend in columns right of the chart, on a canvas widened for them ([`side_legend`]).
const LEGEND_INSIDE_MAX: usize = 10;

/// Height of a legend line at font 14 (px).
const LEGEND_LINE: i32 = 17;

/// The legend's width in pixels for labels of at most `chars` characters, as plotters lays it out
/// at font 14: about 8 px a character, 30 px of line sample, 10 px margins, 5 px from the edge.
fn legend_width(chars: usize) -> i32 {
    8 * chars as i32 + 55
}

/// The side legend of a chart with more than [`LEGEND_INSIDE_MAX`] curves: lines per column and
/// column width (px); `None` when the legend goes inside.
fn side_legend(c: &Chart<'_>) -> Option<(usize, i32)> {
    if c.curves.len() <= LEGEND_INSIDE_MAX {
        return None;
    }
    // from the top of the plotting area to the bottom of the canvas
    let rows = ((SIZE.1 as i32 - 60 - 20) / LEGEND_LINE).max(1) as usize;
    Some((rows, legend_width(c.longest_label())))
}

/// The canvas of a chart: [`SIZE`], widened by the side legend's columns where it has one.
fn canvas_size(c: &Chart<'_>) -> (u32, u32) {
    match side_legend(c) {
        Some((rows, col)) => {
            let columns = c.curves.len().div_ceil(rows) as u32;
            (SIZE.0 + columns * col as u32 + 10, SIZE.1)
        }
        None => SIZE,
    }
}

fn rr<E: std::fmt::Display>(e: E) -> Error {
    Error::Record(format!("plot: {e}"))
}

/// The extent `[x0, x1, y0, y1]` of the finite points of `curves`, or `None` when there are none.
fn extent(curves: &[Curve]) -> Option<[f64; 4]> {
    let pts = curves.iter().flat_map(Curve::finite_points);
    let e = pts.fold([f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY], |e, (x, y)| {
        [e[0].min(x), e[1].max(x), e[2].min(y), e[3].max(y)]
    });
    e[0].is_finite().then_some(e)
}

fn bounds(curves: &[Curve]) -> ((f64, f64), (f64, f64)) {
    let Some([x0, x1, y0, y1]) = extent(curves) else {
        return ((0.0, 1.0), (0.0, 1.0));
    };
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
    let side = side_legend(c);
    let plot = match side {
        Some(layout) => {
            let (left, right) = root.split_horizontally(SIZE.0);
            draw_side_legend(&right, c, layout)?;
            left
        }
        None => root.clone(),
    };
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
    let mut builder = ChartBuilder::on(&plot);
    builder.caption(c.title, ("sans-serif", 22)).margin(14).x_label_area_size(45).y_label_area_size(65);
    if let Some((lo, hi)) = log_x_range(c) {
        fill(builder.build_cartesian_2d((lo..hi).log_scale(), y0..y1).map_err(rr)?, c, true, side.is_none())?;
    } else {
        fill(builder.build_cartesian_2d(x0..x1, y0..y1).map_err(rr)?, c, false, side.is_none())?;
    }
    root.present().map_err(rr)
}

/// The legend of a chart with many curves in `area` right of the chart: columns of `rows` lines
/// `col` px wide, from the height of the plotting area's top, each a line sample drawn as its
/// curve (and its marker in marker plots) and the label.
fn draw_side_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    c: &Chart<'_>,
    (rows, col): (usize, i32),
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let font = ("sans-serif", 14).into_font().color(&BLACK);
    for (i, curve) in c.curves.iter().enumerate() {
        let (x, y) = (5 + (i / rows) as i32 * col, 60 + (i % rows) as i32 * LEGEND_LINE);
        let (color, width, dash) = stroke(i, curve.segments);
        let sample = vec![(x, y), (x + 24, y)];
        match dash {
            Some((on, off)) => area.draw(&DashedPathElement::new(sample, on, off, color.stroke_width(width))),
            None => area.draw(&PathElement::new(sample, color.stroke_width(width))),
        }
        .map_err(rr)?;
        if c.markers {
            area.draw(&Circle::new((x + 12, y), 4, color.filled())).map_err(rr)?;
        }
        area.draw(&Text::new(curve.label.clone(), (x + 32, y - 8), font.clone())).map_err(rr)?;
    }
    Ok(())
}

/// The x range of a logarithmic axis, where one suits: sparse points (`markers`) all at x > 0
/// spanning more than a factor of 50 (Re from 0.01 to 50 would crowd the small values into
/// one column on a linear axis). Padded by a fifth of a decade on both sides.
fn log_x_range(c: &Chart<'_>) -> Option<(f64, f64)> {
    if !c.markers || c.duct_outline.is_some() {
        return None;
    }
    let [lo, hi, ..] = extent(c.curves)?;
    let pad = 10f64.powf(0.2);
    (lo > 0.0 && hi >= 50.0 * lo).then(|| (lo / pad, hi * pad))
}

/// A log-axis tick: three significant digits, no trailing zeros (0.01, 0.2, 1, 50).
fn tick_label(v: f64) -> String {
    if v <= 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let scale = 10f64.powi(2 - v.log10().floor() as i32);
    format!("{}", (v * scale).round() / scale)
}

/// Mesh, duct outline, curves and (with `legend`) the legend of a chart inside its plotting area,
/// on a linear or a logarithmic x axis.
fn fill<'a, DB, X>(
    mut chart: ChartContext<'a, DB, Cartesian2d<X, RangedCoordf64>>,
    c: &Chart<'_>,
    log_x: bool,
    legend: bool,
) -> Result<()>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(c.x_label)
        .y_desc(c.y_label)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(235, 235, 235));
    if log_x || c.integer_x() {
        mesh.x_label_formatter(&|v| tick_label(*v));
    }
    mesh.draw().map_err(rr)?;
    if let Some((l_in, l_out)) = c.duct_outline {
        let h = W / 2.0;
        let outline = vec![(-h, -h - l_in), (-h, h), (h + l_out, h), (h + l_out, -h), (h, -h), (h, -h - l_in)];
        chart.draw_series(std::iter::once(PathElement::new(outline, BLACK.stroke_width(2)))).map_err(rr)?;
    }
    for (i, curve) in c.curves.iter().enumerate() {
        let (color, width, dash) = stroke(i, curve.segments);
        let pts: Vec<(f64, f64)> = curve.finite_points().collect();
        let series = if curve.segments {
            chart
                .draw_series(pts.chunks_exact(2).map(|p| PathElement::new(vec![p[0], p[1]], color.stroke_width(width))))
                .map_err(rr)?
                .label(curve.label.clone())
        } else if c.markers {
            // the points, joined by a thin line in their order
            for run in curve.finite_runs() {
                draw_line(&mut chart, run, color.stroke_width(1), dash)?;
            }
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))
                .map_err(rr)?
                .label(curve.label.clone())
        } else {
            // the first piece carries the legend entry
            let mut runs = curve.finite_runs().into_iter();
            let first = runs.next().unwrap_or_default();
            for run in runs {
                draw_line(&mut chart, run, color.stroke_width(width), dash)?;
            }
            draw_line(&mut chart, first, color.stroke_width(width), dash)?.label(curve.label.clone())
        };
        series.legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
    }
    if legend && (c.curves.len() > 1 || c.curves.iter().any(|k| !k.label.is_empty())) {
        let position = legend_position(&chart, c);
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(position)
            .draw()
            .map_err(rr)?;
    }
    Ok(())
}

/// A polyline through `pts` in `style`, dashed (dash, gap in px) where `dash` says.
fn draw_line<'b, 'a, DB, X>(
    chart: &'b mut ChartContext<'a, DB, Cartesian2d<X, RangedCoordf64>>,
    pts: Vec<(f64, f64)>,
    style: ShapeStyle,
    dash: Option<(u32, u32)>,
) -> Result<&'b mut SeriesAnno<'a, DB>>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    X: Ranged<ValueType = f64>,
{
    match dash {
        Some((on, off)) => chart.draw_series(DashedLineSeries::new(pts, on, off, style)),
        None => chart.draw_series(LineSeries::new(pts, style)),
    }
    .map_err(rr)
}

/// Where the legend goes. In the duct plots the lower right (the upper right is the secondary
/// arm); elsewhere the corner of the plotting area whose legend-sized box covers the fewest
/// points of the curves (and of the lines between them), preferring on a tie the upper left in
/// marker plots (Amax rises with Re and Ca) and the upper right in time series.
fn legend_position<'a, DB, X>(
    chart: &ChartContext<'a, DB, Cartesian2d<X, RangedCoordf64>>,
    c: &Chart<'_>,
) -> SeriesLabelPosition
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64>,
{
    use SeriesLabelPosition::{LowerLeft, LowerRight, UpperLeft, UpperRight};
    if c.duct_outline.is_some() {
        return LowerRight;
    }
    let (xs, ys) = chart.plotting_area().get_pixel_range();
    let area = (xs.end - xs.start, ys.end - ys.start);
    let mut px = Vec::new();
    for curve in c.curves {
        let pts: Vec<(i32, i32)> = curve
            .finite_points()
            .map(|p| {
                let (x, y) = chart.backend_coord(&p);
                (x - xs.start, y - ys.start)
            })
            .collect();
        px.extend(sampled_path(&pts, !curve.segments));
    }
    // every curve has a legend line (each series gets a legend element, labelled or not)
    let lines = c.curves.len().max(1) as i32;
    let legend = (legend_width(c.longest_label()), LEGEND_LINE * lines + 25);
    let order = if c.markers {
        [UpperLeft, UpperRight, LowerRight, LowerLeft]
    } else {
        [UpperRight, UpperLeft, LowerRight, LowerLeft]
    };
    least_crowded(&px, area, legend, order)
}

/// The points of a polyline in pixels, with the straight runs between consecutive points sampled
/// every few pixels so that a line crossing a corner counts there too (`joined`: false for
/// separate segments, whose pairs are joined and not the gaps between them).
fn sampled_path(pts: &[(i32, i32)], joined: bool) -> Vec<(i32, i32)> {
    let mut out = pts.to_vec();
    let step = if joined { 1 } else { 2 };
    for i in (0..pts.len().saturating_sub(1)).step_by(step) {
        let (a, b) = (pts[i], pts[i + 1]);
        let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()) / 4).min(400);
        for k in 1..n {
            let f = k as f64 / n as f64;
            out.push((a.0 + ((b.0 - a.0) as f64 * f) as i32, a.1 + ((b.1 - a.1) as f64 * f) as i32));
        }
    }
    out
}

/// The corner of an `area` (pixels) whose box of the `legend`'s size plus 10 px (plotters sets the
/// legend 5 px in from the edges; 5 px more of clearance) holds the fewest of `px`; the first of
/// `order` on a tie.
fn least_crowded(
    px: &[(i32, i32)],
    area: (i32, i32),
    legend: (i32, i32),
    order: [SeriesLabelPosition; 4],
) -> SeriesLabelPosition {
    use SeriesLabelPosition::{LowerLeft, UpperLeft, UpperRight};
    let count = |pos: &SeriesLabelPosition| {
        let (x0, y0) = match pos {
            UpperLeft => (0, 0),
            UpperRight => (area.0 - legend.0 - 10, 0),
            LowerLeft => (0, area.1 - legend.1 - 10),
            _ => (area.0 - legend.0 - 10, area.1 - legend.1 - 10),
        };
        let (x1, y1) = (x0 + legend.0 + 10, y0 + legend.1 + 10);
        px.iter().filter(|p| p.0 >= x0 && p.0 <= x1 && p.1 >= y0 && p.1 <= y1).count()
    };
    // `min_by_key` keeps the first of equal minima: the preferred corner on a tie
    order.into_iter().min_by_key(count).unwrap_or(UpperRight)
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
    let size = canvas_size(chart);
    let png = dir.join(format!("{stem}.png"));
    draw(BitMapBackend::new(&png, size).into_drawing_area(), chart)?;
    let svg = dir.join(format!("{stem}.svg"));
    draw(SVGBackend::new(&svg, size).into_drawing_area(), chart)?;
    let csv = dir.join(format!("{stem}.csv"));
    std::fs::write(&csv, chart_csv(chart)).map_err(|e| Error::io(&csv, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chart<'a>(curves: &'a [Curve], markers: bool) -> Chart<'a> {
        Chart { title: "t", x_label: "Re", y_label: "Amax", curves, markers, duct_outline: None, view: None }
    }

    #[test]
    fn a_non_finite_point_breaks_a_line() {
        let c =
            Curve::line("g".into(), vec![(0.0, 0.0), (1.0, 1.0), (f64::NAN, f64::NAN), (3.0, 3.0), (4.0, f64::NAN)]);
        assert_eq!(c.finite_runs(), vec![vec![(0.0, 0.0), (1.0, 1.0)], vec![(3.0, 3.0)]]);
        assert_eq!(c.finite_points().count(), 3);
    }

    #[test]
    fn sparse_points_over_decades_get_a_log_axis() {
        let study = [Curve::line("Ca = 0.15".into(), vec![(0.01, 1.1), (1.0, 1.12), (12.5, 1.13), (50.0, 1.17)])];
        let (lo, hi) = log_x_range(&chart(&study, true)).expect("Re 0.01 to 50 is 3.7 decades");
        assert!(lo < 0.01 && lo > 0.005 && hi > 50.0 && hi < 100.0, "{lo} {hi}");
        // a factor of 4 (Re 12.5 to 50), a line chart, or x <= 0 stay linear
        let narrow = [Curve::line(String::new(), vec![(12.5, 1.0), (50.0, 1.1)])];
        assert_eq!(log_x_range(&chart(&narrow, true)), None);
        assert_eq!(log_x_range(&chart(&study, false)), None);
        let zero = [Curve::line(String::new(), vec![(0.0, 1.0), (50.0, 1.1)])];
        assert_eq!(log_x_range(&chart(&zero, true)), None);
    }

    #[test]
    fn the_legend_goes_to_the_emptiest_corner() {
        use SeriesLabelPosition::{LowerLeft, LowerRight, UpperLeft, UpperRight};
        let order = [UpperRight, UpperLeft, LowerRight, LowerLeft];
        let (area, legend) = ((800, 500), (150, 80));
        let pick = |px: &[(i32, i32)]| least_crowded(px, area, legend, order.clone());
        // an empty chart, or one whose curves avoid every corner: the preferred corner
        assert_eq!(pick(&[]), UpperRight);
        assert_eq!(pick(&sampled_path(&[(300, 250), (500, 250)], true)), UpperRight);
        // a line along the top (the d0 = 1 gap of a pair ending high) sends it down, and to the
        // lower right when a line also crosses the lower left
        let mut px = sampled_path(&[(0, 30), (800, 30)], true);
        assert_eq!(pick(&px), LowerRight);
        px.extend(sampled_path(&[(0, 480), (400, 480)], true));
        assert_eq!(pick(&px), LowerRight);
        // in marker plots the upper left is preferred
        let markers = [UpperLeft, UpperRight, LowerRight, LowerLeft];
        assert_eq!(least_crowded(&[], area, legend, markers), UpperLeft);
        // two end points outside the upper right, the line between them through it
        let diagonal = [(600, 0), (800, 150)];
        assert_eq!(pick(&diagonal), UpperRight);
        assert_eq!(pick(&sampled_path(&diagonal, true)), UpperLeft);
        // separate segments (membrane sections) are not joined across the gaps between them
        let sections = [(600, 0), (610, 0), (800, 150), (790, 150)];
        assert_eq!(pick(&sampled_path(&sections, false)), UpperRight);
        assert_eq!(pick(&sampled_path(&sections, true)), UpperLeft);
    }

    #[test]
    fn many_curves_get_distinct_styles_and_a_legend_beside_the_chart() {
        let look = |i: usize, segments: bool| {
            let (c, w, d) = stroke(i, segments);
            (c.rgb(), w, d)
        };
        let styles: Vec<_> = (0..40).map(|i| look(i, false)).collect();
        for i in 0..styles.len() {
            assert!(!styles[..i].contains(&styles[i]), "curve {i} is drawn like an earlier one");
        }
        // sections: solid, thick in the first round and thin after
        let sections: Vec<_> = (0..20).map(|i| look(i, true)).collect();
        for i in 0..sections.len() {
            assert!(!sections[..i].contains(&sections[i]), "section {i} is drawn like an earlier one");
        }
        assert!(sections.iter().all(|s| s.2.is_none()));
        let curves = |n: usize| -> Vec<Curve> {
            (0..n).map(|i| Curve::line(format!("run {i:02}"), vec![(0.0, i as f64), (1.0, i as f64)])).collect()
        };
        // ten curves keep the legend inside and the canvas; forty take two columns of 30 beside it
        let ten = curves(10);
        assert_eq!(side_legend(&chart(&ten, false)), None);
        assert_eq!(canvas_size(&chart(&ten, false)), SIZE);
        let many = curves(40);
        let ch = chart(&many, false);
        assert_eq!(side_legend(&ch), Some((30, legend_width(6))));
        let (w, h) = canvas_size(&ch);
        assert_eq!((w, h), (SIZE.0 + 2 * legend_width(6) as u32 + 10, SIZE.1));
        if ensure_font().is_err() {
            eprintln!("no font on this machine: the drawing is not checked");
            return;
        }
        let mut inside = String::new();
        draw(SVGBackend::with_string(&mut inside, SIZE).into_drawing_area(), &chart(&ten, false)).expect("it draws");
        assert!(inside.contains("opacity=\"0.85\""), "ten curves: plotters' legend box inside");
        let mut svg = String::new();
        draw(SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area(), &ch).expect("the chart draws");
        let lines: Vec<&str> = svg.lines().map(str::trim).collect();
        // every label once, right of the chart's 900 px, the second column right of the first
        let x_of = |label: &str| -> i32 {
            let at = lines.iter().position(|l| *l == label).unwrap_or_else(|| panic!("{label} is not drawn"));
            assert_eq!(lines.iter().filter(|l| **l == label).count(), 1, "{label} drawn once");
            let tag = lines[..at].iter().rev().find(|l| l.starts_with("<text")).expect("its text tag");
            let x = tag.split("x=\"").nth(1).and_then(|r| r.split('"').next()).expect("an x attribute");
            x.parse::<f64>().expect("a number") as i32
        };
        let first = SIZE.0 as i32 + 5 + 32;
        assert_eq!(x_of("run 00"), first);
        assert_eq!(x_of("run 29"), first);
        assert_eq!(x_of("run 30"), first + legend_width(6));
        assert_eq!(x_of("run 39"), first + legend_width(6));
        // and nothing of the legend inside the chart: no legend box drawn by plotters
        assert!(!svg.contains("opacity=\"0.85\""), "an inside legend box was drawn");
    }

    #[test]
    fn a_place_axis_is_labelled_by_whole_numbers() {
        let places = [Curve::line("train".into(), (1..=10).map(|i| (i as f64, 1.2 + 0.001 * i as f64)).collect())];
        let ch = Chart {
            title: "t",
            x_label: "capsule",
            y_label: "Amax",
            curves: &places,
            markers: true,
            duct_outline: None,
            view: None,
        };
        assert!(ch.integer_x());
        let time = [Curve::line("run".into(), vec![(0.5, 1.0), (2.0, 1.0)])];
        assert!(!Chart { curves: &time, ..ch }.integer_x());
        assert!(!Chart { curves: &[], ..ch }.integer_x());
        if ensure_font().is_err() {
            eprintln!("no font on this machine: the drawing is not checked");
            return;
        }
        let mut svg = String::new();
        draw(SVGBackend::with_string(&mut svg, SIZE).into_drawing_area(), &ch).expect("the chart draws");
        let lines: Vec<&str> = svg.lines().map(str::trim).collect();
        for tick in ["1", "2", "5", "10"] {
            assert!(lines.contains(&tick), "tick {tick} is not drawn");
        }
        assert!(!lines.contains(&"1.0") && !lines.contains(&"10.0"), "plotters' float ticks drawn");
    }

    #[test]
    fn log_ticks_read_as_short_decimals() {
        assert_eq!(tick_label(0.01), "0.01");
        assert_eq!(tick_label(0.1 + 0.2), "0.3");
        assert_eq!(tick_label(1.0), "1");
        assert_eq!(tick_label(12.5), "12.5");
        assert_eq!(tick_label(50.000000001), "50");
    }

    #[test]
    fn a_log_axis_chart_draws_with_its_ticks() {
        if ensure_font().is_err() {
            eprintln!("no font on this machine: the drawing is not checked");
            return;
        }
        let study = [Curve::line("Ca = 0.15".into(), vec![(0.01, 1.1), (1.0, 1.12), (50.0, 1.17)])];
        let mut svg = String::new();
        draw(SVGBackend::with_string(&mut svg, SIZE).into_drawing_area(), &chart(&study, true))
            .expect("the log chart draws");
        // the SVG backend writes each label on its own line between <text> tags
        let labels: Vec<&str> = svg.lines().map(str::trim).collect();
        for tick in ["0.01", "0.1", "1", "10"] {
            assert!(labels.contains(&tick), "the log axis has the tick {tick}: {labels:?}");
        }
    }
}
