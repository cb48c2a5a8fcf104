//! Summary of many runs: the passage metrics of every capsule of every log, with the
//! normalisation of SPEC.md (pairs and trains by the single capsule's Veq at the same Re and Ca
//! when that run is among the inputs), written as `summary.json` and `summary.csv`, and the
//! legend name of each run.

use super::passage::{passage, Passage};
use crate::error::{Error, Result};
use crate::log::meta::Key;
use crate::log::Log;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::charts::file_safe;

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
