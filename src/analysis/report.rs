//! Summary of many runs: the passage metrics of every capsule of every log, with the
//! normalisation of SPEC.md (pairs and trains by the single capsule's Veq at the same Re and Ca
//! when that run is among the inputs), written as `summary.json` and `summary.csv`.

use super::passage::{gaps, membrane_gaps, passage, PairSeries, Passage};
use crate::error::{Error, Result};
use crate::log::meta::Key;
use crate::log::names::{self, capsule};
use crate::log::{Log, Series};
use crate::scene::W;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// One capsule of one run.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub run: String,
    pub case: String,
    pub re: Option<f64>,
    pub ca: Option<f64>,
    /// Capsules of the run's release protocol.
    pub count: Option<usize>,
    pub spacing: Option<f64>,
    pub cells_per_diameter: Option<u32>,
    /// Area weighting of the elastic forces ("reference" or "current", [`force_area`]).
    pub force_area: String,
    #[serde(flatten)]
    pub passage: Passage,
}

/// Passage metrics of every capsule of every run. A capsule that never reached the corner is
/// skipped (listed in the returned notes).
pub fn summarize(runs: &[(PathBuf, Log)]) -> (Vec<Row>, Vec<String>) {
    let mut rows = Vec::new();
    let mut notes = Vec::new();
    // Veq of the single-capsule runs, by (Re, Ca, resolution, membrane model)
    let key = |log: &Log| {
        (
            log.meta_as::<f64>(Key::Re),
            log.meta_as::<f64>(Key::Ca),
            log.meta_as::<u32>(Key::CellsPerDiameter),
            log.force_area(),
        )
    };
    let singles: Vec<_> = runs
        .iter()
        .filter(|(_, log)| log.meta_as::<usize>(Key::ReleaseCount) == Some(1))
        .filter_map(|(_, log)| Some((key(log), passage(log, 0, None).ok()?.v_eq?)))
        .collect();
    for (path, log) in runs {
        let count = log.meta_as::<usize>(Key::ReleaseCount);
        let v_ref =
            if count.unwrap_or(1) > 1 { singles.iter().find(|(k, _)| *k == key(log)).map(|(_, v)| *v) } else { None };
        for id in log.capsule_ids() {
            match passage(log, id, v_ref) {
                Ok(p) => rows.push(Row {
                    run: path.display().to_string(),
                    case: log.meta(Key::Case).unwrap_or_default().to_string(),
                    re: log.meta_as(Key::Re),
                    ca: log.meta_as(Key::Ca),
                    count,
                    spacing: log.meta_as(Key::ReleaseSpacing),
                    cells_per_diameter: log.meta_as(Key::CellsPerDiameter),
                    force_area: log.force_area(),
                    passage: p,
                }),
                Err(e) => notes.push(format!("{}: {e}", path.display())),
            }
        }
    }
    (rows, notes)
}

/// CSV columns, in order (the JSON has the same fields).
pub const CSV_COLUMNS: [&str; 28] = [
    "run",
    "case",
    "re",
    "ca",
    "count",
    "spacing",
    "cells_per_diameter",
    "force_area",
    "capsule",
    "t0",
    "v_min",
    "v_eq",
    "a_eq",
    "v_enter",
    "t_enter",
    "v_max",
    "t_vmax",
    "a_max",
    "t_amax",
    "sigma2_max_peak",
    "sigma2_mean_peak",
    "sigma2_mean_tri_peak",
    "v_ref",
    "normalisation",
    "v_min_ratio",
    "v_max_ratio",
    "v_enter_ratio",
    "wall_distance_min",
];

fn csv_line(r: &Row) -> String {
    let o = |v: Option<f64>| v.map_or_else(String::new, |v| format!("{v:.6}"));
    let f = |v: f64| format!("{v:.6}");
    let p = &r.passage;
    let norm = match p.normalisation {
        super::passage::Normalisation::Own => "own",
        super::passage::Normalisation::Single => "single",
    };
    [
        r.run.clone(),
        r.case.clone(),
        o(r.re),
        o(r.ca),
        r.count.map_or_else(String::new, |c| c.to_string()),
        o(r.spacing),
        r.cells_per_diameter.map_or_else(String::new, |c| c.to_string()),
        r.force_area.clone(),
        p.capsule.to_string(),
        f(p.t0),
        f(p.v_min),
        o(p.v_eq),
        o(p.a_eq),
        f(p.v_enter),
        f(p.t_enter),
        f(p.v_max),
        f(p.t_vmax),
        f(p.a_max),
        f(p.t_amax),
        f(p.sigma2_max_peak),
        f(p.sigma2_mean_peak),
        f(p.sigma2_mean_tri_peak),
        o(p.v_ref),
        norm.to_string(),
        o(p.v_min_ratio),
        o(p.v_max_ratio),
        o(p.v_enter_ratio),
        f(p.wall_distance_min),
    ]
    .iter()
    .map(|s| if s.contains(',') { format!("\"{s}\"") } else { s.clone() })
    .collect::<Vec<_>>()
    .join(",")
}

/// Write `summary.json` and `summary.csv` into `dir` (created if needed).
pub fn write_summary(dir: &Path, rows: &[Row]) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let json = serde_json::to_string_pretty(rows).map_err(|e| Error::Record(format!("summary.json: {e}")))?;
    let pj = dir.join("summary.json");
    std::fs::write(&pj, json + "\n").map_err(|e| Error::io(&pj, e))?;
    let mut csv = CSV_COLUMNS.join(",") + "\n";
    for r in rows {
        csv += &csv_line(r);
        csv.push('\n');
    }
    let pc = dir.join("summary.csv");
    std::fs::write(&pc, csv).map_err(|e| Error::io(&pc, e))
}

/// One legend name per run: its case name, and where runs of one case are compared, what
/// tells them apart — the cells per diameter, then the membrane level, then the force
/// weighting ("current area" for the study's), where they differ, else the log's file stem,
/// else its path.
pub fn run_labels(runs: &[(PathBuf, Log)]) -> Vec<String> {
    let mut labels: Vec<String> = runs
        .iter()
        .map(|(p, log)| log.meta(Key::Case).map_or_else(|| p.display().to_string(), str::to_string))
        .collect();
    let cpd = |i: usize| runs[i].1.meta(Key::CellsPerDiameter).map(|c| format!("{c} cpd"));
    let level = |i: usize| runs[i].1.meta(Key::MeshLevel).map(|l| format!("level {l}"));
    let weighting = |i: usize| Some(format!("{} area", runs[i].1.force_area()));
    let stem = |i: usize| runs[i].0.file_stem().map(|s| s.to_string_lossy().into_owned());
    let path = |i: usize| Some(runs[i].0.display().to_string());
    for extra in [&cpd as &dyn Fn(usize) -> Option<String>, &level, &weighting, &stem, &path] {
        let before = labels.clone();
        for (i, label) in labels.iter_mut().enumerate() {
            let group: Vec<usize> = (0..runs.len()).filter(|&j| before[j] == before[i]).collect();
            // append where the group shares the label but not this distinction
            if group.len() > 1 && group.iter().any(|&j| extra(j) != extra(i)) {
                if let Some(e) = extra(i) {
                    *label = format!("{label} · {e}");
                }
            }
        }
    }
    labels
}

/// `name` with every character outside `[A-Za-z0-9._-]` replaced by `_`.
pub(crate) fn file_safe(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || "._-".contains(c) { c } else { '_' }).collect()
}

/// The region of the mid-plane around the corner shown by the trajectory and section plots.
const CORNER_VIEW: [f64; 4] = [-W / 2.0 - 1.0, W / 2.0 + 9.0, -W / 2.0 - 7.0, W / 2.0 + 1.0];

/// Times relative to Vmin at which the mid-plane sections are drawn.
const OUTLINE_TIMES: [f64; 7] = [-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0];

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

/// The report's plots (PNG + SVG + CSV) in `dir`: V/Vref and A against t − t0, σ2 max and mean
/// against t − t0, the interspacings d(t), the centroid trajectories in the mid-plane and the
/// membrane sections of every run, then the study's figures and tables
/// ([`super::figures`]). Returns the chart stems and table files written.
pub fn write_plots(dir: &Path, runs: &[(PathBuf, Log)], rows: &[Row]) -> Result<super::figures::Written> {
    use super::figures::{emit, run_index, time_chart, TIME_FIGURES};
    use super::plots::{write_chart, Chart, Curve};
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let names = run_labels(runs);
    let run_of = |r: &Row| run_index(runs, r);
    let log_of = |r: &Row| run_of(r).map(|i| &runs[i].1);
    let name_of = |r: &Row| run_of(r).map(|i| names[i].clone()).unwrap_or_else(|| r.case.clone());
    let several = |r: &Row| rows.iter().filter(|q| q.run == r.run).count() > 1;
    let label = |r: &Row| if several(r) { format!("{} #{}", name_of(r), r.passage.capsule) } else { name_of(r) };
    let mut written = Vec::new();
    for f in &TIME_FIGURES {
        let curves: Vec<Curve> = rows
            .iter()
            .filter_map(|r| {
                let scale = if f.by_v_ref { r.passage.v_ref? } else { 1.0 };
                passage_curve(log_of(r)?, r, f.series, scale, label(r))
            })
            .collect();
        emit(dir, f.stem, &time_chart(f.title, f.y_label, &curves), &mut written)?;
    }
    // interspacings and membrane gaps of every run: a pair's one gap by the run's name, a
    // train's gaps numbered from the front as in its own figure (d1 between capsules 1 and 2)
    let pair_charts: [(PairSeries, &str, &str, &str, bool); 2] = [
        (gaps, "interspacing", "Interspacing of neighbours", "d = |xc_i − xc_i+1| / 2a − 1", true),
        // only from logs that have it (written after the membrane gap was added)
        (membrane_gaps, "membrane_gap", "Membrane gap of neighbours (< 0: overlap)", "gap (a)", false),
    ];
    for (series, stem, title, y_label, always) in pair_charts {
        let mut d = Vec::new();
        for ((_, log), case) in runs.iter().zip(&names) {
            let run_gaps = series(log);
            for &(i, s) in &run_gaps {
                let label = if run_gaps.len() == 1 { case.clone() } else { format!("{case} d{}", i + 1) };
                d.push(Curve::line(label, with_holes(s)));
            }
        }
        if d.is_empty() && !always {
            continue;
        }
        let ch =
            Chart { title, x_label: "t (a/U0)", y_label, curves: &d, markers: false, duct_outline: None, view: None };
        emit(dir, stem, &ch, &mut written)?;
    }
    // trajectories in the mid-plane
    let mut sections: Vec<String> = Vec::new();
    let mut tr = Vec::new();
    let mut arms = None;
    for ((_, log), case) in runs.iter().zip(&names) {
        if arms.is_none() {
            arms = log.meta_as::<f64>(Key::InletLength).zip(log.meta_as::<f64>(Key::OutletLength));
        }
        for id in log.capsule_ids() {
            let (Some(x), Some(y)) =
                (log.capsule(id, capsule::CENTROID_X).ok(), log.capsule(id, capsule::CENTROID_Y).ok())
            else {
                continue;
            };
            tr.push(Curve::line(format!("{case} #{id}"), x.v.iter().copied().zip(y.v.iter().copied()).collect()));
        }
    }
    if let Some(a) = arms {
        // around the corner, where the paths differ
        let ch = Chart {
            title: "Centroid trajectories (mid-plane z = 0)",
            x_label: "x (a)",
            y_label: "y (a)",
            curves: &tr,
            markers: false,
            duct_outline: Some(a),
            view: Some(CORNER_VIEW),
        };
        if !tr.is_empty() {
            write_chart(dir, "trajectories", &ch)?;
            sections.push("trajectories".to_string());
        }
    }
    // membrane sections by the mid-plane around the corner, one figure per run, at times
    // relative to Vmin of its first capsule
    for ((p, log), name) in runs.iter().zip(&names) {
        let Some(r0) = rows.iter().find(|r| r.run == p.display().to_string()) else { continue };
        let Some(a) = log.meta_as::<f64>(Key::InletLength).zip(log.meta_as::<f64>(Key::OutletLength)) else { continue };
        let mut sec = Vec::new();
        for dt in OUTLINE_TIMES {
            let t = r0.passage.t0 + dt;
            let outlines = log.arrays.iter().filter_map(|(n, frames)| match names::parse_capsule(n) {
                Some((id, q)) if q == capsule::OUTLINE_Z0 => Some((id, frames)),
                _ => None,
            });
            for (id, frames) in outlines {
                // the frame nearest to t, if within half a second of it
                let Some((tf, v)) = frames.iter().min_by(|x, y| (x.0 - t).abs().total_cmp(&(y.0 - t).abs())) else {
                    continue;
                };
                if (tf - t).abs() > 0.5 || v.is_empty() {
                    continue;
                }
                let pts = v.chunks_exact(2).map(|q| (q[0], q[1])).collect();
                sec.push(Curve { label: format!("#{id}, t − t0 = {dt:+.0}"), points: pts, segments: true });
            }
        }
        if sec.is_empty() {
            continue;
        }
        let stem = format!("outlines_{}", file_safe(name));
        let title = format!("{name}: membrane in the mid-plane z = 0");
        let ch = Chart {
            title: &title,
            x_label: "x (a)",
            y_label: "y (a)",
            curves: &sec,
            markers: false,
            duct_outline: Some(a),
            view: Some(CORNER_VIEW),
        };
        write_chart(dir, &stem, &ch)?;
        sections.push(stem);
    }
    written.extend(sections);
    // the study's figure set and the pair table
    let mut study = super::figures::write_study_figures(dir, runs, rows, &names)?;
    written.append(&mut study.charts);
    Ok(super::figures::Written { charts: written, tables: study.tables })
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

    fn log(case: &str, cpd: u32) -> Log {
        let mut l = Log::default();
        l.metadata.insert("case".into(), case.into());
        l.metadata.insert("cells_per_diameter".into(), cpd.to_string());
        l.metadata.insert("mesh_level".into(), "3".into());
        l
    }

    #[test]
    fn legend_names_tell_runs_of_one_case_apart() {
        let mut runs = vec![
            (PathBuf::from("r/q16.mcap"), log("quickstart", 16)),
            (PathBuf::from("r/q32.mcap"), log("quickstart", 32)),
            (PathBuf::from("r/q32b.mcap"), log("quickstart", 32)),
            (PathBuf::from("r/pair.mcap"), log("pair", 16)),
            (PathBuf::from("a/x.mcap"), log("x", 16)),
            (PathBuf::from("b/x.mcap"), log("x", 16)),
            (PathBuf::from("r/q16l4.mcap"), log("quickstart", 16)),
            (PathBuf::from("r/q16l4c.mcap"), log("quickstart", 16)),
        ];
        runs[6].1.metadata.insert("mesh_level".into(), "4".into());
        runs[7].1.metadata.insert("mesh_level".into(), "4".into());
        runs[7].1.metadata.insert("force_area".into(), "current".into());
        let l = run_labels(&runs);
        assert_eq!(l[0], "quickstart · 16 cpd · level 3");
        assert_eq!(l[6], "quickstart · 16 cpd · level 4 · reference area");
        assert_eq!(l[7], "quickstart · 16 cpd · level 4 · current area");
        assert_eq!(l[1], "quickstart · 32 cpd · q32");
        assert_eq!(l[2], "quickstart · 32 cpd · q32b");
        assert_eq!(l[3], "pair");
        assert_eq!(l[4], "x · a/x.mcap");
        assert_eq!(l[5], "x · b/x.mcap");
        assert_eq!(file_safe(&l[1]), "quickstart___32_cpd___q32");
    }
}
