//! Stability stress matrix (`capsule-view bench-stress`): Ca × Re × Δt multiplier × membrane
//! level on a short corner, plus a capsule released off-axis next to the inner wall and a
//! train at d0 = 0.05.
//!
//! Every point is a child `capsule-view run` (the production path: case validation, sinks,
//! error handling). A point **passes the stress test** when the run either finishes or stops
//! with a diagnosis (exit 3, "run stopped at step N …: which capsule/node/triangle/face and
//! which limit"), never panics or fails otherwise, and leaves readable outputs: the MCAP log
//! reads back whole with finite values, the `.rrd` decodes to its end, and the diagnosed step
//! is the last recorded step or the one after it (scalars are written every step): the stop
//! came within one step of the first value out of bounds. The checks of node speed, volume and
//! fluid speed run at the end of every step N and report N (its scalars are not written: the
//! last recorded step is N − 1); the triangle checks (degenerate, folded) run when the forces
//! of the next step are computed from the positions of step N, and report N (recorded).
//!
//! The Δt multiplier m scales every Δt limit: `numerics.spectral_cfl` 0.5 m, `numerics.cfl` 0.4 m, `numerics.membrane_cfl`
//! [m, m], `numerics.dt_max` 0.1 m.

use super::batch::{self, RunRecord};
use crate::error::Result;
use crate::sweep::Outcome;
use std::path::Path;

/// The short corner of the matrix: 16 cells per diameter, half grid, arms 7 a and 8 a,
/// release 3 a before the corner, scalars every step; t_end long enough for the capsule to
/// leave (AllExited ends the run first).
pub const BASE: &str = r#"
description = "Stress matrix point (bench-stress)"
[physics]
re = 50.0
[geometry]
kind = "corner"
inlet_length = 7.0
outlet_length = 8.0
mirror_z = true
[numerics]
cells_per_diameter = 16
[output]
scalars_every = 1
slice_interval = 1.0
mesh_interval = 0.5
[stop]
t_end = 12.0
[capsule]
ca = 0.15
bending = 0.015
kappa0 = -2.09
mesh_level = 3
[release]
distance = 3.0
count = 1
"#;

pub const CAS: [f64; 3] = [0.075, 0.35, 1.0];
pub const RES: [f64; 3] = [0.01, 50.0, 100.0];
pub const DT_MULTS: [f64; 3] = [1.0, 2.0, 4.0];
pub const LEVELS: [i64; 2] = [2, 4];

/// One point of the matrix.
#[derive(Clone, Debug)]
pub struct Point {
    pub name: String,
    pub kind: &'static str,
    pub ca: f64,
    pub re: f64,
    pub dt_mult: f64,
    pub level: i64,
}

fn base() -> Result<toml::Table> {
    BASE.parse::<toml::Table>()
        .map_err(|e| crate::error::Error::Parse { path: "bench-stress base".into(), message: e.to_string() })
}

fn variant(p: &Point, t_end: Option<f64>) -> Result<toml::Table> {
    let mut d = base()?;
    batch::set(&mut d, "physics.re", p.re);
    batch::set(&mut d, "capsule.ca", p.ca);
    batch::set(&mut d, "capsule.mesh_level", p.level);
    let m = p.dt_mult;
    batch::set(&mut d, "numerics.cfl", 0.4 * m);
    batch::set(&mut d, "numerics.dt_max", 0.1 * m);
    batch::set(&mut d, "numerics.membrane_cfl", toml::Value::Array(vec![m.into(), m.into()]));
    batch::set(&mut d, "numerics.spectral_cfl", crate::case::Numerics::default().spectral_cfl * m);
    match p.kind {
        "off-axis" => {
            // centred 0.2 a towards the inner corner edge and 0.2 a towards the top wall: its
            // sphere (+ 2 cells of kernel) comes within 0.05 a of the limit the validation allows; no mirror
            batch::remove(&mut d, "release");
            batch::set(&mut d, "geometry.mirror_z", false);
            batch::set(&mut d, "capsule.position", toml::Value::Array(vec![0.2.into(), (-4.5).into(), 0.2.into()]));
            // without the release protocol nothing removes it: stop before it reaches the outlet
            batch::set(&mut d, "stop.t_end", 6.0);
        }
        "train" => {
            batch::set(&mut d, "release.count", 10_i64);
            batch::set(&mut d, "release.spacing", 0.05);
            batch::set(&mut d, "stop.t_end", 30.0);
        }
        _ => {}
    }
    if let Some(t) = t_end {
        batch::set(&mut d, "stop.t_end", t);
    }
    Ok(d)
}

fn fmt_num(x: f64) -> String {
    format!("{x}")
}

/// The matrix: every Ca × Re × m × level, then the off-axis capsule and the train (both at
/// Ca 0.15, Re 50, level 3, m = 1).
pub fn matrix() -> Vec<Point> {
    let mut v = Vec::new();
    for &ca in &CAS {
        for &re in &RES {
            for &m in &DT_MULTS {
                for &level in &LEVELS {
                    v.push(Point {
                        name: format!("stress_ca{}_re{}_dt{}_l{level}", fmt_num(ca), fmt_num(re), fmt_num(m)),
                        kind: "matrix",
                        ca,
                        re,
                        dt_mult: m,
                        level,
                    });
                }
            }
        }
    }
    for kind in ["off-axis", "train"] {
        v.push(Point { name: format!("stress_{kind}"), kind, ca: 0.15, re: 50.0, dt_mult: 1.0, level: 3 });
    }
    v
}

/// The reduced matrix that CI runs: the corners of the Ca × Re × m cube that the full matrix
/// found finishing and stopping, at level 2 (fast), plus the train.
pub fn reduced() -> Vec<Point> {
    let keep = ["stress_ca0.075_re50_dt1_l2", "stress_ca1_re100_dt4_l2", "stress_ca1_re0.01_dt4_l2", "stress_train"];
    matrix().into_iter().filter(|p| keep.contains(&p.name.as_str())).collect()
}

/// How a point ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Class {
    /// Reached its end (time, or every capsule left).
    Finished,
    /// Stopped with a diagnosis (exit 3).
    Diagnosed,
    /// Panicked (exit 101) — a bug.
    Panic,
    /// Failed in any other way (exit code, signal, missing outputs) — a bug.
    Other,
}

/// One assessed point.
#[derive(Clone, Debug)]
pub struct Row {
    pub point: Point,
    pub class: Class,
    /// How it ended: the stop reason or the diagnosis.
    pub reason: String,
    /// Step and time of the diagnosis (stopped runs).
    pub stop_step: Option<u64>,
    pub stop_time: Option<f64>,
    /// Last step and time in the MCAP log.
    pub last_step: Option<u64>,
    pub last_time: Option<f64>,
    /// MCAP read back whole with finite values, .rrd decoded to its end (message count).
    pub mcap_ok: std::result::Result<(), String>,
    pub rrd_messages: std::result::Result<usize, String>,
    pub wall_seconds: Option<f64>,
}

impl Row {
    /// The stress test's criterion for this point (module docs).
    pub fn passes(&self) -> bool {
        let within = match (self.class, self.stop_step, self.last_step) {
            (Class::Diagnosed, Some(s), Some(l)) => s == l || s == l + 1,
            (Class::Diagnosed, _, _) => false,
            _ => true,
        };
        matches!(self.class, Class::Finished | Class::Diagnosed)
            && within
            && self.mcap_ok.is_ok()
            && self.rrd_messages.is_ok()
    }
}

/// "run stopped at step N (t = T): message" → (N, T, message).
pub fn parse_stop(line: &str) -> Option<(u64, f64, String)> {
    let rest = line.split("run stopped at step ").nth(1)?;
    let (step, rest) = rest.split_once(" (t = ")?;
    let (time, msg) = rest.split_once("): ")?;
    Some((step.trim().parse().ok()?, time.trim().parse().ok()?, msg.to_string()))
}

/// Decode an .rrd to its end; the number of messages.
pub fn decode_rrd(path: &Path) -> std::result::Result<usize, String> {
    let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let decoder = re_log_encoding::DecoderApp::decode_eager(std::io::BufReader::new(file))
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let mut n = 0;
    for m in decoder {
        let _msg = m.map_err(|e| format!("{}: message {n}: {e}", path.display()))?;
        n += 1;
    }
    Ok(n)
}

fn assess(point: Point, rec: &RunRecord) -> Row {
    let stop = parse_stop(&rec.error);
    let class = match (&rec.outcome, rec.exit_code()) {
        (Outcome::Finished { .. } | Outcome::Skipped { .. }, _) => Class::Finished,
        (_, Some(3)) if stop.is_some() => Class::Diagnosed,
        (_, Some(101)) => Class::Panic,
        _ => Class::Other,
    };
    let reason = match class {
        Class::Finished => rec
            .summary
            .lines()
            .find_map(|l| l.strip_prefix("done: "))
            .map(str::to_string)
            .unwrap_or_else(|| "finished".into()),
        _ => stop.as_ref().map(|s| s.2.clone()).unwrap_or_else(|| rec.error.clone()),
    };
    let (mut last_step, mut last_time) = (None, None);
    let mcap_ok = match &rec.log {
        Err(e) => Err(e.clone()),
        Ok(log) if log.truncated => Err("MCAP truncated".into()),
        Ok(log) => {
            let dt = log.series.get(crate::log::names::solver::DT);
            last_step = dt.and_then(|s| s.step.last()).map(|&s| s as u64);
            last_time = dt.and_then(|s| s.t.last()).copied();
            let bad = log.series.iter().find(|(_, s)| s.v.iter().any(|v| !v.is_finite()));
            match (dt, bad) {
                (None, _) => Err("no solver/dt series".into()),
                (_, Some((name, _))) => Err(format!("non-finite value in {name}")),
                _ => Ok(()),
            }
        }
    };
    Row {
        class,
        reason,
        stop_step: stop.as_ref().map(|s| s.0),
        stop_time: stop.as_ref().map(|s| s.1),
        last_step,
        last_time,
        mcap_ok,
        rrd_messages: decode_rrd(&rec.rrd),
        wall_seconds: rec.wall_seconds,
        point,
    }
}

/// Run `points` into `dir` (at most `jobs` at a time), assess each; optional `t_end` override.
pub fn run(dir: &Path, points: Vec<Point>, jobs: usize, t_end: Option<f64>) -> Result<Vec<Row>> {
    let variants = points.iter().map(|p| Ok((p.name.clone(), variant(p, t_end)?))).collect::<Result<Vec<_>>>()?;
    let planned = batch::plan(dir, &variants)?;
    let records = batch::run(&planned, jobs)?;
    Ok(points.into_iter().zip(&records).map(|(p, r)| assess(p, r)).collect())
}

/// Short name of a diagnosis: which check stopped the run.
pub fn limit_of(reason: &str) -> &'static str {
    if reason.contains("max_node_speed") {
        "node speed"
    } else if reason.contains("max_volume_drift") {
        "volume drift"
    } else if reason.contains("max_fold_angle") {
        "fold"
    } else if reason.contains("degenerate") {
        "degenerate triangle"
    } else if reason.contains("stop.max_speed") {
        "fluid speed"
    } else if reason.contains("non-finite") {
        "non-finite"
    } else {
        "other"
    }
}

pub const HEADER: [&str; 13] = [
    "point",
    "kind",
    "Ca",
    "Re",
    "dt ×",
    "level",
    "outcome",
    "limit",
    "stop step",
    "stop t",
    "last recorded step",
    "outputs",
    "wall s",
];

/// Table rows (markdown/CSV) of the assessed points; the full reason follows in `reasons`.
pub fn table(rows: &[Row]) -> Vec<Vec<String>> {
    rows.iter()
        .map(|r| {
            let p = &r.point;
            let outcome = match r.class {
                Class::Finished => format!("finished ({})", r.reason.split_whitespace().next().unwrap_or("")),
                Class::Diagnosed => "stopped, diagnosed".into(),
                Class::Panic => "PANIC".into(),
                Class::Other => "FAILED".into(),
            };
            let limit = if r.class == Class::Finished { "—" } else { limit_of(&r.reason) };
            let outputs = match (&r.mcap_ok, &r.rrd_messages) {
                (Ok(()), Ok(n)) => format!("readable (rrd {n} msgs)"),
                (Err(e), _) | (_, Err(e)) => format!("BAD: {e}"),
            };
            let o = |v: Option<String>| v.unwrap_or_else(|| "—".into());
            vec![
                p.name.clone(),
                p.kind.to_string(),
                fmt_num(p.ca),
                fmt_num(p.re),
                fmt_num(p.dt_mult),
                p.level.to_string(),
                outcome,
                limit.to_string(),
                o(r.stop_step.map(|s| s.to_string())),
                o(r.stop_time.map(|t| format!("{t:.3}"))),
                o(r.last_step.map(|s| s.to_string())),
                outputs,
                o(r.wall_seconds.map(|s| format!("{s:.0}"))),
            ]
        })
        .collect()
}

/// The stability boundary per (Ca, Re, level): the largest Δt multiplier that finished.
pub fn boundary(rows: &[Row]) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for &ca in &CAS {
        for &re in &RES {
            for &level in &LEVELS {
                let pts: Vec<&Row> = rows
                    .iter()
                    .filter(|r| {
                        r.point.kind == "matrix" && r.point.ca == ca && r.point.re == re && r.point.level == level
                    })
                    .collect();
                if pts.is_empty() {
                    continue;
                }
                let ok = pts.iter().filter(|r| r.class == Class::Finished).map(|r| r.point.dt_mult).fold(0.0, f64::max);
                let first_bad = pts
                    .iter()
                    .filter(|r| r.class != Class::Finished)
                    .min_by(|a, b| a.point.dt_mult.total_cmp(&b.point.dt_mult));
                out.push(vec![
                    fmt_num(ca),
                    fmt_num(re),
                    level.to_string(),
                    if ok > 0.0 { fmt_num(ok).to_string() } else { "none".into() },
                    first_bad
                        .map(|r| {
                            format!(
                                "×{}: {} at t = {:.2}",
                                fmt_num(r.point.dt_mult),
                                limit_of(&r.reason),
                                r.stop_time.unwrap_or(f64::NAN)
                            )
                        })
                        .unwrap_or_else(|| "—".into()),
                ]);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_point_is_a_valid_case() {
        let m = matrix();
        assert_eq!(m.len(), 3 * 3 * 3 * 2 + 2);
        for p in &m {
            let mut d = variant(p, None).unwrap();
            batch::set(&mut d, "name", p.name.clone());
            let text = toml::to_string(&d).unwrap();
            crate::case::Case::parse(&text, &p.name).unwrap_or_else(|e| panic!("{}: {e}", p.name));
        }
        assert_eq!(reduced().len(), 4);
    }

    #[test]
    fn stop_lines_parse() {
        let l = "error: run stopped at step 412 (t = 3.250000): capsule 0: node 17 speed 2.1e1 U0 exceeds";
        let (s, t, m) = parse_stop(l).unwrap();
        assert_eq!((s, t), (412, 3.25));
        assert!(m.starts_with("capsule 0: node 17"));
        assert_eq!(limit_of(&m), "other");
        assert_eq!(limit_of("… (numerics.max_node_speed)"), "node speed");
    }
}
