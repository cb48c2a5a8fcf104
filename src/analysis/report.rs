//! Summary of many runs: the passage metrics of every capsule of every log, with the
//! normalisation of SPEC.md (pairs and trains by the single capsule's Veq at the same Re and Ca
//! when that run is among the inputs), written as `summary.json` and `summary.csv`.

use super::passage::{capsule_ids, passage, Passage};
use super::replay::Log;
use crate::error::{Error, Result};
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
    #[serde(flatten)]
    pub passage: Passage,
}

fn meta<T: std::str::FromStr>(log: &Log, key: &str) -> Option<T> {
    log.metadata.get(key).and_then(|v| v.parse().ok())
}

/// Passage metrics of every capsule of every run. A capsule that never reached the corner is
/// skipped (listed in the returned notes).
pub fn summarize(runs: &[(PathBuf, Log)]) -> (Vec<Row>, Vec<String>) {
    let mut rows = Vec::new();
    let mut notes = Vec::new();
    // Veq of the single-capsule runs, by (Re, Ca, resolution)
    let key = |log: &Log| (meta::<f64>(log, "re"), meta::<f64>(log, "ca"), meta::<u32>(log, "cells_per_diameter"));
    let singles: Vec<_> = runs
        .iter()
        .filter(|(_, log)| meta::<usize>(log, "release_count") == Some(1))
        .filter_map(|(_, log)| Some((key(log), passage(log, 0, None).ok()?.v_eq?)))
        .collect();
    for (path, log) in runs {
        let count = meta::<usize>(log, "release_count");
        let v_ref =
            if count.unwrap_or(1) > 1 { singles.iter().find(|(k, _)| *k == key(log)).map(|(_, v)| *v) } else { None };
        for id in capsule_ids(log) {
            match passage(log, id, v_ref) {
                Ok(p) => rows.push(Row {
                    run: path.display().to_string(),
                    case: log.metadata.get("case").cloned().unwrap_or_default(),
                    re: meta(log, "re"),
                    ca: meta(log, "ca"),
                    count,
                    spacing: meta(log, "release_spacing"),
                    cells_per_diameter: meta(log, "cells_per_diameter"),
                    passage: p,
                }),
                Err(e) => notes.push(format!("{}: {e}", path.display())),
            }
        }
    }
    (rows, notes)
}

/// CSV columns, in order (the JSON has the same fields).
pub const CSV_COLUMNS: [&str; 26] = [
    "run",
    "case",
    "re",
    "ca",
    "count",
    "spacing",
    "cells_per_diameter",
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
