//! What the report's charts and the study's figures share: the passage figures against
//! t − t0, the chart helpers, and the file names.

use super::plots::{write_chart, Chart, Curve};
use super::summary::Row;
use crate::error::Result;
use crate::log::names::capsule;
use crate::log::{Log, Series};
use std::path::{Path, PathBuf};

/// `name` with every character outside `[A-Za-z0-9._-]` replaced by `_`.
pub(crate) fn file_safe(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || "._-".contains(c) { c } else { '_' }).collect()
}

/// Times shown around Vmin in the time plots.
pub(crate) const PLOT_WINDOW: (f64, f64) = (-10.0, 20.0);

/// The series `capsule/<id>/<q>` of a row's capsule divided by `scale`, against t − t0 over
/// [`PLOT_WINDOW`].
pub(crate) fn passage_curve(log: &Log, r: &Row, q: &str, scale: f64, label: String) -> Option<super::plots::Curve> {
    let s = log.capsule(r.passage.capsule, q).ok()?;
    let t0 = r.passage.t0;
    let points =
        s.t.iter()
            .zip(&s.v)
            .map(|(t, v)| (t - t0, v / scale))
            .filter(|(t, _)| *t >= PLOT_WINDOW.0 && *t <= PLOT_WINDOW.1)
            .collect();
    Some(super::plots::Curve::line(label, points))
}

/// The points (t, v) of a series, with a point (NaN, NaN) wherever two samples lie more than four
/// times the median sampling interval apart, so that a plot does not join across a hole (a
/// series logged only part of the time, such as the membrane gap beyond its reach).
pub(crate) fn with_holes(s: &Series) -> Vec<(f64, f64)> {
    let mut dt: Vec<f64> = s.t.windows(2).map(|w| w[1] - w[0]).collect();
    dt.sort_unstable_by(f64::total_cmp);
    let limit = dt.get(dt.len() / 2).map_or(f64::INFINITY, |m| 4.0 * m);
    let mut out = Vec::with_capacity(s.t.len());
    for (k, (&t, &v)) in s.t.iter().zip(&s.v).enumerate() {
        if k > 0 && t - s.t[k - 1] > limit {
            out.push((f64::NAN, f64::NAN));
        }
        out.push((t, v));
    }
    out
}

/// A figure of a passage series against t − t0.
pub(crate) struct TimeFigure {
    pub stem: &'static str,
    /// The capsule series (`capsule/<id>/<series>`).
    pub series: &'static str,
    /// Divided by the row's Veq reference (else plotted as logged).
    pub by_v_ref: bool,
    pub title: &'static str,
    pub y_label: &'static str,
}

/// The passage figures of the report and of the study's set: speed, reduced area, σ2 max and
/// mean (the study's fixed-Ca figures use the first two).
pub(crate) const TIME_FIGURES: [TimeFigure; 5] = [
    TimeFigure {
        stem: "velocity",
        series: capsule::SPEED,
        by_v_ref: true,
        title: "Capsule speed through the corner",
        y_label: "V / Veq",
    },
    TimeFigure {
        stem: "area",
        series: capsule::REDUCED_AREA,
        by_v_ref: false,
        title: "Reduced membrane area",
        y_label: "A = area / 4πa²",
    },
    TimeFigure {
        stem: "sigma2_max",
        series: capsule::SIGMA2_MAX,
        by_v_ref: false,
        title: "Largest principal tension, maximum",
        y_label: "σ2 max (Gs)",
    },
    TimeFigure {
        stem: "sigma2_mean",
        series: capsule::SIGMA2_MEAN,
        by_v_ref: false,
        title: "Largest principal tension, area-weighted mean",
        y_label: "σ2 mean (Gs)",
    },
    // the study's code stores tensions per triangle: its average may be this one
    TimeFigure {
        stem: "sigma2_mean_tri",
        series: capsule::SIGMA2_MEAN_TRI,
        by_v_ref: false,
        title: "Largest principal tension, plain mean over triangles",
        y_label: "σ2 mean over triangles (Gs)",
    },
];

/// Index in `runs` of the run a summary row belongs to.
pub(crate) fn run_index(runs: &[(PathBuf, Log)], r: &Row) -> Option<usize> {
    runs.iter().position(|(p, _)| p.display().to_string() == r.run)
}

/// Write a chart unless it has no points; record its stem.
pub(crate) fn emit(dir: &Path, stem: &str, chart: &Chart<'_>, written: &mut Vec<String>) -> Result<()> {
    if chart.curves.iter().all(|c| c.points.is_empty()) {
        return Ok(());
    }
    write_chart(dir, stem, chart)?;
    written.push(stem.to_string());
    Ok(())
}

/// A chart against t − t0.
pub(crate) fn time_chart<'a>(title: &'a str, y: &'a str, curves: &'a [Curve]) -> Chart<'a> {
    Chart {
        title,
        x_label: "t − t0 (a/U0), t0 = time of Vmin",
        y_label: y,
        curves,
        markers: false,
        duct_outline: None,
        view: None,
    }
}

/// Everything this module writes into `dir`: the chart stems and the table files.
#[derive(Debug, Default)]
pub struct Written {
    pub charts: Vec<String>,
    pub tables: Vec<PathBuf>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hole_in_a_series_breaks_its_curve() {
        // sampled every 0.1 from 0 to 1, then not again until 3 (beyond reach), then to 3.5
        let t: Vec<f64> = (0..=10).map(|k| 0.1 * k as f64).chain((0..=5).map(|k| 3.0 + 0.1 * k as f64)).collect();
        let s = Series { step: (0..t.len() as u32).collect(), v: t.iter().map(|x| x * 2.0).collect(), t };
        let p = with_holes(&s);
        assert_eq!(p.len(), 11 + 1 + 6);
        assert!(p[11].0.is_nan() && p[11].1.is_nan(), "{p:?}");
        assert_eq!((p[10], p[12]), ((1.0, 2.0), (3.0, 6.0)));
        assert!(p.iter().enumerate().all(|(k, q)| k == 11 || q.0.is_finite()));
    }
}
