//! The report's plots over many runs ([`write_plots`]): the passage series against t − t0,
//! the interspacings, the centroid trajectories and the membrane sections of every run, then the
//! study's figures and tables ([`super::figures`]). The rows come from [`super::summary`].

use super::charts::{emit, file_safe, passage_curve, run_index, time_chart, with_holes, Written, TIME_FIGURES};
use super::passage::{gaps, membrane_gaps, PairSeries};
use super::summary::{run_labels, Row};
use crate::error::{Error, Result};
use crate::log::meta::Key;
use crate::log::names::{self, capsule};
use crate::log::Log;
use crate::scene::W;
use std::path::{Path, PathBuf};

/// The region of the mid-plane around the corner shown by the trajectory and section plots.
const CORNER_VIEW: [f64; 4] = [-W / 2.0 - 1.0, W / 2.0 + 9.0, -W / 2.0 - 7.0, W / 2.0 + 1.0];

/// Times relative to Vmin at which the mid-plane sections are drawn.
const OUTLINE_TIMES: [f64; 7] = [-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0];

/// The report's plots (PNG + SVG + CSV) in `dir`: V/Vref and A against t − t0, σ2 max and mean
/// against t − t0, the interspacings d(t), the centroid trajectories in the mid-plane and the
/// membrane sections of every run, then the study's figures and tables
/// ([`super::figures`]). Returns the chart stems and table files written.
pub fn write_plots(dir: &Path, runs: &[(PathBuf, Log)], rows: &[Row]) -> Result<Written> {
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
    Ok(Written { charts: written, tables: study.tables })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::figures::tests::run;
    use crate::analysis::summary::summarize;

    #[test]
    fn the_overview_names_a_pair_gap_by_its_run_and_a_train_gap_by_its_place() {
        let runs = vec![
            run("pair_ca0.35_re50_d1", 50.0, 0.35, 2, 1.0),
            run("train_ca0.35_re50_d1", 50.0, 0.35, 10, 1.0),
            run("pair_ca0.35_re50_d0.25", 50.0, 0.35, 2, 0.25),
        ];
        let (rows, notes) = summarize(&runs);
        assert!(notes.is_empty(), "{notes:?}");
        let font = std::env::var("CAPSULE_VIEW_FONT").is_ok()
            || crate::analysis::plots::FONT_CANDIDATES.iter().any(|p| Path::new(p).is_file());
        if !font {
            eprintln!("no font on this machine: the overview plots are not written");
            return;
        }
        let dir = std::env::temp_dir().join(format!("cv_overview_{}", std::process::id()));
        write_plots(&dir, &runs, &rows).unwrap();
        let csv = std::fs::read_to_string(dir.join("interspacing.csv")).unwrap();
        let mut labels: Vec<&str> = csv.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
        labels.dedup();
        let mut expected = vec!["pair_ca0.35_re50_d1".to_string()];
        expected.extend((1..=9).map(|i| format!("train_ca0.35_re50_d1 d{i}")));
        expected.push("pair_ca0.35_re50_d0.25".into());
        assert_eq!(labels, expected);
        // the membrane gap: only the close pair came within reach, while 0.4 + 0.001 (t − 10)² < 0.5, 0 < t < 20
        let csv = std::fs::read_to_string(dir.join("membrane_gap.csv")).unwrap();
        let pts: Vec<(&str, f64)> = csv
            .lines()
            .skip(1)
            .map(|l| (l.split(',').next().unwrap(), l.split(',').nth(1).unwrap().parse().unwrap()))
            .collect();
        assert!(pts.iter().all(|p| p.0 == "pair_ca0.35_re50_d0.25"), "{csv}");
        assert!(pts[0].1 < 0.051 && pts[pts.len() - 1].1 > 19.94, "{csv}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
