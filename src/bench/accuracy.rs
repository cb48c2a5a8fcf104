//! Run time against error (`capsule-view bench-accuracy`): one capsule case rerun at several
//! grid resolutions, membrane levels and Δt policies; for each point the wall time (median of
//! repeats), the peak memory and the passage metrics (Vmin/Veq, Vmax/Veq, Amax, σ2 max peak,
//! [`crate::analysis::passage`]); errors against the reference point.
//!
//! Reference: the completed point with the most cells per diameter, then the highest membrane
//! level, then the smallest Δt multiplier. Error of a metric: |m − m_ref| / |m_ref|; the point's
//! error is the largest of the four. With three or more completed resolutions at the
//! reference's level and Δt, the observed order of the three finest is reported per metric
//! ([`observed_order`]) — whether they are in the asymptotic range, i.e. whether the finest
//! point can stand for the converged value.
//!
//! The Δt multiplier m scales every Δt limit (`numerics.cfl`, `numerics.spectral_cfl`, `numerics.membrane_cfl`,
//! `numerics.dt_max`), as in [`super::stress`]. The Pareto front: points that no other point
//! beats in both wall time and error.

use super::batch;
use crate::analysis::passage::passage;
use crate::analysis::plots::{write_chart, Chart, Curve};
use crate::error::{Error, Result};
use std::path::Path;

/// One point: resolution, membrane level, Δt multiplier.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub cpd: i64,
    pub level: i64,
    pub dt_mult: f64,
}

impl Point {
    /// "CPD:LEVEL:DT", e.g. "16:3:1".
    pub fn parse(s: &str) -> Result<Point> {
        let bad = || Error::case("--points", s, "CPD:LEVEL:DT, e.g. 16:3:1");
        let f: Vec<&str> = s.split(':').collect();
        if f.len() != 3 {
            return Err(bad());
        }
        Ok(Point {
            cpd: f[0].parse().map_err(|_| bad())?,
            level: f[1].parse().map_err(|_| bad())?,
            dt_mult: f[2].parse().map_err(|_| bad())?,
        })
    }

    fn name(&self, base: &str) -> String {
        format!("{base}_acc_c{}_l{}_dt{}", self.cpd, self.level, self.dt_mult)
    }
}

/// The four metrics.
pub const METRICS: [&str; 4] = ["Vmin/Veq", "Vmax/Veq", "Amax", "σ2 max peak"];

/// One measured point.
#[derive(Clone, Debug)]
pub struct Row {
    pub point: Point,
    /// "half" (mirror plane z = 0) or "full".
    pub grid: &'static str,
    pub wall_seconds: Vec<f64>,
    pub peak_mb: Option<f64>,
    pub steps: Option<f64>,
    /// How the run ended ("finished", or the diagnosis of a stop).
    pub end: String,
    /// The metrics, or why there are none (the run stopped, the passage is incomplete).
    pub metrics: std::result::Result<[f64; 4], String>,
    /// Relative errors against the reference (None for the reference and failed points).
    pub errors: Option<[f64; 4]>,
}

impl Row {
    pub fn median_wall(&self) -> f64 {
        let mut w = self.wall_seconds.clone();
        w.sort_by(f64::total_cmp);
        if w.is_empty() {
            f64::NAN
        } else {
            w[w.len() / 2]
        }
    }

    pub fn max_error(&self) -> Option<f64> {
        self.errors.map(|e| e.iter().copied().fold(0.0, f64::max))
    }
}

/// Every combination of the lists (cells per diameter × levels × Δt multipliers).
pub fn points(cpds: &[i64], levels: &[i64], dts: &[f64]) -> Vec<Point> {
    let mut v = Vec::new();
    for &cpd in cpds {
        for &level in levels {
            for &dt_mult in dts {
                v.push(Point { cpd, level, dt_mult });
            }
        }
    }
    v
}

fn variant(base: &toml::Table, p: &Point) -> toml::Table {
    let mut d = base.clone();
    batch::set(&mut d, "numerics.cells_per_diameter", p.cpd);
    batch::set(&mut d, "capsule.mesh_level", p.level);
    let num = |key: &str, default: f64| {
        d.get("numerics").and_then(|n| n.get(key)).and_then(|v| v.as_float()).unwrap_or(default)
    };
    let defaults = crate::case::Numerics::default();
    let (cfl, dt_max) = (num("cfl", defaults.cfl), num("dt_max", defaults.dt_max));
    let spectral = num("spectral_cfl", defaults.spectral_cfl);
    let mcfl: Vec<f64> = d
        .get("numerics")
        .and_then(|n| n.get("membrane_cfl"))
        .and_then(|v| v.as_array())
        .map(|a| a.iter().filter_map(|x| x.as_float()).collect())
        .filter(|a: &Vec<f64>| a.len() == 2)
        .unwrap_or(defaults.membrane_cfl.to_vec());
    let m = p.dt_mult;
    batch::set(&mut d, "numerics.cfl", cfl * m);
    batch::set(&mut d, "numerics.dt_max", dt_max * m);
    batch::set(&mut d, "numerics.membrane_cfl", toml::Value::Array(mcfl.iter().map(|c| (c * m).into()).collect()));
    batch::set(&mut d, "numerics.spectral_cfl", spectral * m);
    d
}

/// Metrics of capsule 0's passage in a log.
fn metrics(log: &crate::log::Log) -> std::result::Result<[f64; 4], String> {
    let p = passage(log, 0, None).map_err(|e| e.to_string())?;
    match (p.v_min_ratio, p.v_max_ratio) {
        (Some(a), Some(b)) => Ok([a, b, p.a_max, p.sigma2_max_peak]),
        _ => Err("no Veq (the run starts less than 5 a/U0 before Vmin)".into()),
    }
}

/// Run every point `repeats` times (one at a time: the wall times are the measurement) into
/// `dir`, then compute the errors.
pub fn run(base_path: &Path, dir: &Path, pts: &[Point], repeats: usize) -> Result<Vec<Row>> {
    let base = batch::load_table(base_path)?;
    let stem = base.get("name").and_then(|v| v.as_str()).unwrap_or("case").to_string();
    let mut variants = Vec::new();
    let mut grids = Vec::new();
    for p in pts {
        let d = variant(&base, p);
        let half = d.get("geometry").and_then(|g| g.get("mirror_z")).and_then(|v| v.as_bool()).unwrap_or(false);
        grids.push(if half { "half" } else { "full" });
        for r in 0..repeats.max(1) {
            let name = if r == 0 { p.name(&stem) } else { format!("{}_rep{r}", p.name(&stem)) };
            variants.push((name, d.clone()));
        }
    }
    let jobs = batch::plan(dir, &variants)?;
    let records = batch::run(&jobs, 1)?;
    let mut rows = Vec::new();
    for (k, p) in pts.iter().enumerate() {
        let recs = &records[k * repeats.max(1)..(k + 1) * repeats.max(1)];
        let first = &recs[0];
        // a run that stopped after the capsule's passage still has its metrics
        let metrics = match &first.log {
            Ok(log) => metrics(log),
            Err(e) => Err(e.clone()),
        };
        let end = if first.failed() {
            let e = first.error.trim_start_matches("error: ");
            let short = super::stress::parse_stop(e)
                .map_or(e.to_string(), |(_, t, m)| format!("stopped at t = {t:.2}: {}", super::stress::limit_of(&m)));
            if metrics.is_ok() {
                format!("{short} (after the passage)")
            } else {
                short
            }
        } else {
            "finished".into()
        };
        let steps = first
            .log
            .as_ref()
            .ok()
            .and_then(|l| l.profile.get(crate::log::meta::PROFILE_STEPS))
            .and_then(|s| s.parse().ok());
        rows.push(Row {
            point: p.clone(),
            grid: grids[k],
            wall_seconds: recs.iter().filter_map(|r| r.wall_seconds).collect(),
            peak_mb: first.peak_mb,
            steps,
            end,
            metrics,
            errors: None,
        });
    }
    with_errors(&mut rows);
    Ok(rows)
}

/// Index of the reference row (module docs).
pub fn reference(rows: &[Row]) -> Option<usize> {
    (0..rows.len()).filter(|&i| rows[i].metrics.is_ok()).max_by(|&a, &b| {
        let (p, q) = (&rows[a].point, &rows[b].point);
        (p.cpd, p.level).cmp(&(q.cpd, q.level)).then(q.dt_mult.total_cmp(&p.dt_mult))
    })
}

/// Fill the relative errors against the reference.
pub fn with_errors(rows: &mut [Row]) {
    let Some(r) = reference(rows) else { return };
    let Ok(m_ref) = rows[r].metrics.clone() else { return };
    for (i, row) in rows.iter_mut().enumerate() {
        if i == r {
            continue;
        }
        if let Ok(m) = &row.metrics {
            row.errors = Some(std::array::from_fn(|k| ((m[k] - m_ref[k]) / m_ref[k]).abs()));
        }
    }
}

/// Observed orders per metric from the three finest completed resolutions N1 < N2 < N3 at the
/// reference's level and Δt: the p with (N1^-p − N2^-p)/(N2^-p − N3^-p) = (m1 − m2)/(m2 − m3)
/// (bisection on [0.05, 8]); None for a metric whose differences change sign (oscillating, not
/// in the asymptotic range) or whose ratio no such p matches. Returns the three resolutions.
pub fn observed_order(rows: &[Row]) -> Option<([i64; 3], [Option<f64>; 4])> {
    let r = &rows[reference(rows)?];
    let mut same: Vec<(i64, [f64; 4])> = rows
        .iter()
        .filter(|x| x.point.level == r.point.level && x.point.dt_mult == r.point.dt_mult)
        .filter_map(|x| Some((x.point.cpd, x.metrics.clone().ok()?)))
        .collect();
    same.sort_by_key(|x| x.0);
    same.dedup_by_key(|x| x.0);
    if same.len() < 3 {
        return None;
    }
    let [(n1, m1), (n2, m2), (n3, m3)] = [same[same.len() - 3], same[same.len() - 2], same[same.len() - 1]];
    let (a, b, c) = (n1 as f64, n2 as f64, n3 as f64);
    let g = |p: f64| (a.powf(-p) - b.powf(-p)) / (b.powf(-p) - c.powf(-p));
    let order = |k: usize| {
        let (d1, d2) = (m1[k] - m2[k], m2[k] - m3[k]);
        if d1 * d2 <= 0.0 {
            return None;
        }
        let q = d1 / d2;
        let (mut lo, mut hi) = (0.05, 8.0);
        if !(g(lo) <= q && q <= g(hi)) {
            return None;
        }
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if g(mid) < q {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(0.5 * (lo + hi))
    };
    Some(([n1, n2, n3], std::array::from_fn(order)))
}

/// Indices of the Pareto front (completed, non-reference points no other beats in both).
pub fn pareto(rows: &[Row]) -> Vec<usize> {
    let pts: Vec<(usize, f64, f64)> =
        rows.iter().enumerate().filter_map(|(i, r)| Some((i, r.median_wall(), r.max_error()?))).collect();
    let mut front: Vec<usize> = pts
        .iter()
        .filter(|a| !pts.iter().any(|b| b.0 != a.0 && b.1 <= a.1 && b.2 <= a.2 && (b.1 < a.1 || b.2 < a.2)))
        .map(|a| a.0)
        .collect();
    front.sort_by(|&a, &b| rows[a].median_wall().total_cmp(&rows[b].median_wall()));
    front
}

pub const HEADER: [&str; 15] = [
    "cells/diameter",
    "grid",
    "level",
    "dt ×",
    "wall s (median)",
    "runs",
    "steps",
    "peak MB",
    "end",
    "Vmin/Veq",
    "Vmax/Veq",
    "Amax",
    "σ2 max peak",
    "max rel. error",
    "Pareto",
];

/// Table rows: metrics with their relative errors in brackets.
pub fn table(rows: &[Row]) -> Vec<Vec<String>> {
    let front = pareto(rows);
    let r = reference(rows);
    rows.iter()
        .enumerate()
        .map(|(i, row)| {
            let p = &row.point;
            let mut v = vec![
                p.cpd.to_string(),
                row.grid.to_string(),
                p.level.to_string(),
                format!("{}", p.dt_mult),
                format!("{:.1}", row.median_wall()),
                row.wall_seconds.len().to_string(),
                row.steps.map_or("—".into(), |s| format!("{s}")),
                row.peak_mb.map_or("—".into(), |m| format!("{m:.0}")),
                row.end.clone(),
            ];
            match &row.metrics {
                Ok(m) => {
                    for k in 0..4 {
                        v.push(match row.errors {
                            Some(e) => format!("{:.4} ({:.2} %)", m[k], 100.0 * e[k]),
                            None => format!("{:.4}", m[k]),
                        });
                    }
                    v.push(if Some(i) == r {
                        "reference".into()
                    } else {
                        row.max_error().map_or("—".into(), |e| format!("{:.2} %", 100.0 * e))
                    });
                }
                Err(e) => {
                    v.extend(["—".to_string(), "—".into(), "—".into(), "—".into()]);
                    v.push(format!("none: {e}"));
                }
            }
            v.push(if front.contains(&i) { "◆".into() } else { String::new() });
            v
        })
        .collect()
}

/// Error against wall time, log–log (base-10 logarithms on both axes), one marker series per
/// membrane level and Δt, the Pareto front as segments; `<stem>.png` and `.svg` in `dir`.
pub fn plot(dir: &Path, stem: &str, title: &str, rows: &[Row]) -> Result<()> {
    let mut curves = Vec::new();
    let mut groups: Vec<(i64, f64)> = rows.iter().map(|r| (r.point.level, r.point.dt_mult)).collect();
    groups.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    groups.dedup();
    for (level, dt) in groups {
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.point.level == level && r.point.dt_mult == dt)
            .filter_map(|r| Some((r.median_wall().log10(), r.max_error()?.max(1e-6).log10())))
            .collect();
        if !pts.is_empty() {
            curves.push(Curve { label: format!("level {level}, dt ×{dt}"), points: pts, segments: false });
        }
    }
    let front: Vec<(f64, f64)> = pareto(rows)
        .iter()
        .filter_map(|&i| Some((rows[i].median_wall().log10(), rows[i].max_error()?.max(1e-6).log10())))
        .collect();
    if curves.is_empty() {
        return Err(Error::Record("no completed point with an error to plot".into()));
    }
    if front.len() > 1 {
        let segs = front.windows(2).flat_map(|w| [w[0], w[1]]).collect();
        curves.push(Curve { label: "Pareto front".into(), points: segs, segments: true });
    }
    write_chart(
        dir,
        stem,
        &Chart {
            title,
            x_label: "log10 wall time [s]",
            y_label: "log10 max relative error",
            curves: &curves,
            markers: true,
            duct_outline: None,
            view: None,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(cpd: i64, wall: f64, m: [f64; 4]) -> Row {
        Row {
            point: Point { cpd, level: 3, dt_mult: 1.0 },
            grid: "half",
            wall_seconds: vec![wall],
            peak_mb: None,
            steps: None,
            end: "finished".into(),
            metrics: Ok(m),
            errors: None,
        }
    }

    #[test]
    fn errors_orders_and_front() {
        // m(N) = 1 + C/N²: second order
        let f = |n: f64| [1.0 + 4.0 / (n * n), 1.0 - 2.0 / (n * n), 1.1 + 1.0 / (n * n), 2.0 + 8.0 / (n * n)];
        let mut rows = vec![row(8, 10.0, f(8.0)), row(16, 80.0, f(16.0)), row(32, 640.0, f(32.0))];
        rows.push(Row { metrics: Err("fold".into()), ..row(4, 1.0, f(4.0)) });
        with_errors(&mut rows);
        assert_eq!(reference(&rows), Some(2));
        assert!(rows[2].errors.is_none() && rows[3].errors.is_none());
        let e8 = rows[0].errors.unwrap();
        assert!((e8[0] - (f(8.0)[0] - f(32.0)[0]) / f(32.0)[0]).abs() < 1e-12);
        let (ns, p) = observed_order(&rows).unwrap();
        assert_eq!(ns, [8, 16, 32]);
        assert!(p.iter().all(|p| (p.unwrap() - 2.0).abs() < 1e-6), "{p:?}");
        // unequal ratios (12, 16, 32): still the order of m = 1 + C/N²
        let mut odd = vec![row(12, 20.0, f(12.0)), row(16, 80.0, f(16.0)), row(32, 640.0, f(32.0))];
        with_errors(&mut odd);
        let (ns, p) = observed_order(&odd).unwrap();
        assert_eq!(ns, [12, 16, 32]);
        assert!(p.iter().all(|p| (p.unwrap() - 2.0).abs() < 1e-6), "{p:?}");
        // 8 and 16 both on the front (faster or more accurate than every other)
        assert_eq!(pareto(&rows), vec![0, 1]);
        // a slower, less accurate point is dominated
        rows.push(row(8, 50.0, f(6.0)));
        with_errors(&mut rows);
        assert_eq!(pareto(&rows), vec![0, 1]);
        assert_eq!(Point::parse("16:4:0.5").unwrap(), Point { cpd: 16, level: 4, dt_mult: 0.5 });
        assert!(Point::parse("16:4").is_err() && Point::parse("a:4:1").is_err());
    }
}
