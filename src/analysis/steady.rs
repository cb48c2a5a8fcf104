//! Steady state of a capsule in the straight (periodic) duct, from its logged series
//! `capsule/<i>/reduced_area` (A = area/4π) and `capsule/<i>/speed` (V).
//!
//! Over the final window `[t_last − w, t_last]` straight lines are fitted to A(t) and V(t) by
//! least squares, giving the slopes `s_A`, `s_V`. The capsule is **steady** when
//!
//! ```text
//! |s_A| ≤ tol_a · max(Ā − A(0), 0.01)   (tol_a default 0.01 per a/U0: 1 % of the deformation)
//! |s_V| ≤ tol_v · V̄                     (tol_v default 1e-3 per a/U0)
//! ```
//!
//! (A(0) the first sample: the discrete sphere's A is slightly below 1; the floor 0.01 keeps
//! the test meaningful for capsules that hardly deform.)
//!
//! and no sample lies farther from its fitted line than the band below (so that the level
//! window around an extremum of an oscillation does not pass); then `Aeq`, `Veq` are the
//! window means and the **settling time** is the earliest sample
//! time after which A stays within `band_a = max(0.02, tol_a w/2) · max(Aeq − A(0), 0.01)` of
//! Aeq and V within `band_v = max(2e-3, tol_v w/2) Veq` of Veq (a series whose slope is at the
//! tolerance moves by `tol w/2` from its window mean at the window's ends, so the bands never
//! exclude a capsule the slope test calls steady). Otherwise there is **no steady state** at the end of the run, and
//! the growth rate of the area is `s_A`.
//!
//! A capsule can pass through a steady shape and leave it (a membrane mesh that degrades
//! slowly, docs/validation.md §10): every window `[t, t + w]` of the run with `t ≥ w` (past the
//! start-up from the sphere) is tested the same way, and the earliest that passes is reported as
//! the **plateau** (its start, A and V means), also when the final window fails. The thresholds are definitions, not fits: the slopes and
//! the window means are always reported, so a reader can apply another.

use super::summary::run_labels;
use crate::error::{Error, Result};
use crate::log::meta::Key;
use crate::log::names::capsule;
use crate::log::{Log, Series};
use std::path::PathBuf;

/// Thresholds of the steady-state test.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Criteria {
    /// Length w of the final window, a/U0.
    pub window: f64,
    /// Largest |dA/dt| of a steady capsule, per a/U0, relative to its deformation
    /// max(A − A(0), 0.01).
    pub tol_a: f64,
    /// Largest |dV/dt|/V of a steady capsule, per a/U0.
    pub tol_v: f64,
}

impl Default for Criteria {
    fn default() -> Self {
        Criteria { window: 4.0, tol_a: 0.01, tol_v: 1e-3 }
    }
}

/// What the series of one capsule say.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Steady {
    pub capsule: usize,
    /// Last sample time.
    pub t_last: f64,
    /// Window means of A and V.
    pub a_mean: f64,
    pub v_mean: f64,
    /// Fitted slopes over the window: dA/dt and dV/dt, per a/U0.
    pub a_slope: f64,
    pub v_slope: f64,
    /// Whether both slopes are within the criteria.
    pub steady: bool,
    /// Earliest time after which A and V stay in their bands around the window means (steady
    /// capsules only).
    pub settle_time: Option<f64>,
    /// Largest A over the run and when.
    pub a_max: f64,
    pub t_amax: f64,
    /// The earliest window that passes the test: (start time, A mean, V mean).
    pub plateau: Option<(f64, f64, f64)>,
    /// Volume drift at the last sample without the optional correction's contribution
    /// (`volume_drift − volume_correction`); NaN where the log has no volume series.
    pub volume_drift: f64,
    /// Smallest triangle angle at the last sample, degrees (NaN where not logged).
    pub min_angle: f64,
}

/// A straight line fitted to the samples of a window: slope, mean, and the largest distance
/// of a sample from the line.
#[derive(Clone, Copy, Debug)]
struct Fit {
    slope: f64,
    mean: f64,
    residual: f64,
}

/// Least-squares line through the samples of `s` with `from ≤ t ≤ to`.
fn fit(s: &Series, from: f64, to: f64) -> Option<Fit> {
    let (lo, hi) = (s.t.partition_point(|t| *t < from), s.t.partition_point(|t| *t <= to));
    let (t, v) = (&s.t[lo..hi], &s.v[lo..hi]);
    if t.len() < 3 {
        return None;
    }
    let n = t.len() as f64;
    let tm = t.iter().sum::<f64>() / n;
    let vm = v.iter().sum::<f64>() / n;
    let stt: f64 = t.iter().map(|ti| (ti - tm).powi(2)).sum();
    let stv: f64 = t.iter().zip(v).map(|(ti, vi)| (ti - tm) * (vi - vm)).sum();
    if stt <= 0.0 {
        return None;
    }
    let slope = stv / stt;
    let residual = t.iter().zip(v).map(|(ti, vi)| (vi - vm - slope * (ti - tm)).abs()).fold(0.0, f64::max);
    Some(Fit { slope, mean: vm, residual })
}

/// Deformation scale of the area test: max(A − A(0), 0.01).
fn excess(a_mean: f64, a0: f64) -> f64 {
    (a_mean - a0).max(0.01)
}

/// Half-widths of the bands around A and V (module docs).
fn bands(c: &Criteria, a0: f64, a: &Fit, v: &Fit) -> (f64, f64) {
    let half = 0.5 * c.window;
    ((0.02f64).max(c.tol_a * half) * excess(a.mean, a0), (2e-3f64).max(c.tol_v * half) * v.mean.abs())
}

/// Whether a window passes: both slopes within the tolerances and no sample farther from its
/// line than the band (an extremum of an oscillation has a level line but curved samples).
fn passes(c: &Criteria, a0: f64, a: &Fit, v: &Fit) -> bool {
    let (band_a, band_v) = bands(c, a0, a, v);
    a.slope.abs() <= c.tol_a * excess(a.mean, a0)
        && v.slope.abs() <= c.tol_v * v.mean.abs()
        && a.residual <= band_a
        && v.residual <= band_v
}

/// The earliest window `[t_i, t_i + w]` (t_i ≥ w a sample time of A) in which both slopes
/// pass: (t_i, A mean, V mean).
fn first_plateau(a: &Series, v: &Series, c: &Criteria) -> Option<(f64, f64, f64)> {
    let t_last = *a.t.last()?;
    let (t_first, a0) = (*a.t.first()?, *a.v.first()?);
    a.t.iter().filter(|t| **t >= t_first + c.window).take_while(|t| **t + c.window <= t_last).find_map(|&t0| {
        let (fa, fv) = (fit(a, t0, t0 + c.window)?, fit(v, t0, t0 + c.window)?);
        passes(c, a0, &fa, &fv).then_some((t0, fa.mean, fv.mean))
    })
}

/// Earliest time after which every sample of `s` lies within `band` of `centre`.
fn settled_from(s: &Series, centre: f64, band: f64) -> Option<f64> {
    let last_out = s.v.iter().rposition(|v| (v - centre).abs() > band);
    match last_out {
        None => s.t.first().copied(),
        Some(i) => s.t.get(i + 1).copied(),
    }
}

/// The steady-state test of capsule `id` of `log`.
pub fn steady(log: &Log, id: usize, c: &Criteria) -> Result<Steady> {
    let a = log.capsule(id, capsule::REDUCED_AREA)?;
    let v = log.capsule(id, capsule::SPEED)?;
    let t_last = a.t.last().copied().ok_or_else(|| Error::Mcap(format!("capsule {id}: empty series")))?;
    let from = t_last - c.window;
    if a.t.first().is_none_or(|t0| *t0 > from) {
        return Err(Error::Mcap(format!(
            "capsule {id}: the log spans less than the window of {} a/U0 (last sample t = {t_last:.3})",
            c.window
        )));
    }
    let too_few = || Error::Mcap(format!("capsule {id}: fewer than 3 samples in the final window"));
    let (fa, fv) = (fit(a, from, t_last).ok_or_else(too_few)?, fit(v, from, t_last).ok_or_else(too_few)?);
    let a0 = a.v[0];
    let steady = passes(c, a0, &fa, &fv);
    let settle_time = if steady {
        let (band_a, band_v) = bands(c, a0, &fa, &fv);
        let ta = settled_from(a, fa.mean, band_a);
        let tv = settled_from(v, fv.mean, band_v);
        ta.zip(tv).map(|(x, y)| x.max(y))
    } else {
        None
    };
    let (a_mean, a_slope, v_mean, v_slope) = (fa.mean, fa.slope, fv.mean, fv.slope);
    let (i_max, a_max) =
        a.v.iter().copied().enumerate().fold((0, f64::NEG_INFINITY), |m, (i, x)| if x > m.1 { (i, x) } else { m });
    let plateau = first_plateau(a, v, c);
    let last = |q: &str| log.capsule(id, q).ok().and_then(|s| s.last());
    let volume_drift =
        last(capsule::VOLUME_DRIFT).unwrap_or(f64::NAN) - last(capsule::VOLUME_CORRECTION).unwrap_or(0.0);
    Ok(Steady {
        capsule: id,
        t_last,
        a_mean,
        v_mean,
        a_slope,
        v_slope,
        steady,
        settle_time,
        a_max,
        t_amax: a.t[i_max],
        plateau,
        volume_drift,
        min_angle: last(capsule::MIN_ANGLE).unwrap_or(f64::NAN),
    })
}

/// The test for every capsule of a log.
pub fn steady_all(log: &Log, c: &Criteria) -> Result<Vec<Steady>> {
    log.capsule_ids().into_iter().map(|id| steady(log, id, c)).collect()
}

/// The `steady` command's table of `runs`: one row per capsule (a run too short to judge gets a
/// row that says why), as Markdown lines and as CSV lines (with a header).
pub struct Table {
    pub markdown: Vec<String>,
    pub csv: Vec<String>,
}

/// The steady-state table of `runs` ([`Table`]), rows labelled as in the report's legends.
pub fn table(runs: &[(PathBuf, Log)], criteria: &Criteria) -> Table {
    let labels = run_labels(runs);
    let mut md = vec![
"| run | Re | Ca | forces | t end | A (window) | dA/dt | V (window) | dV/dt / V | outcome | settled at | first plateau: t, A, V | Amax (t) | volume drift (uncorrected) | min angle |".to_string(),
"|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|".to_string(),
    ];
    let mut lines = vec![
        "run,re,ca,cells_per_diameter,mesh_level,force_area,t_last,a_mean,a_slope,v_mean,v_slope_rel,steady,settle_time,plateau_t,plateau_a,plateau_v,a_max,t_amax,volume_drift,min_angle"
            .to_string(),
    ];
    for ((path, log), label) in runs.iter().zip(&labels) {
        let m = |k: Key| log.meta(k).unwrap_or_default().to_string();
        let (re, ca, forces) = (m(Key::Re), m(Key::Ca), log.force_area());
        let results = match steady_all(log, criteria) {
            Ok(r) => r,
            Err(e) => {
                // a run too short to judge still gets its row
                md.push(format!(
                    "| {label} | {re} | {ca} | {forces} | — | — | — | — | — | not judged: {e} | — | — | — | — | — |"
                ));
                continue;
            }
        };
        for s in results {
            let v_slope_rel = s.v_slope / s.v_mean;
            let outcome = if s.steady { "steady" } else { "no steady state" };
            let settled = s.settle_time.map_or_else(|| "—".to_string(), |t| format!("{t:.1}"));
            let plateau = s.plateau.map_or_else(|| "—".to_string(), |(t, a, v)| format!("{t:.1}, {a:.4}, {v:.4}"));
            md.push(format!(
                "| {label} | {re} | {ca} | {forces} | {:.1} | {:.4} | {:+.1e} | {:.4} | {v_slope_rel:+.1e} | {outcome} | {settled} | {plateau} | {:.4} ({:.1}) | {:+.2} % | {:.1}° |",
                s.t_last,
                s.a_mean,
                s.a_slope,
                s.v_mean,
                s.a_max,
                s.t_amax,
                100.0 * s.volume_drift,
                s.min_angle
            ));
            let settle_csv = s.settle_time.map_or_else(String::new, |t| format!("{t:.3}"));
            let plateau_csv = s.plateau.map_or_else(|| ",,".to_string(), |(t, a, v)| format!("{t:.3},{a:.6},{v:.6}"));
            lines.push(format!(
                "{},{re},{ca},{},{},{forces},{:.4},{:.6},{:.3e},{:.6},{v_slope_rel:.3e},{},{settle_csv},{plateau_csv},{:.6},{:.4},{:.4e},{:.2}",
                path.display(),
                m(Key::CellsPerDiameter),
                m(Key::MeshLevel),
                s.t_last,
                s.a_mean,
                s.a_slope,
                s.v_mean,
                s.steady,
                s.a_max,
                s.t_amax,
                s.volume_drift,
                s.min_angle
            ));
        }
    }
    Table { markdown: md, csv: lines }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::names;

    fn log(f_a: impl Fn(f64) -> f64, f_v: impl Fn(f64) -> f64, t_end: f64) -> Log {
        let t: Vec<f64> = (0..=(t_end * 20.0) as usize).map(|i| i as f64 * 0.05).collect();
        let mut l = Log::default();
        let s = |f: &dyn Fn(f64) -> f64| Series {
            t: t.clone(),
            step: vec![0; t.len()],
            v: t.iter().map(|x| f(*x)).collect(),
        };
        l.series.insert(names::capsule_series(0, capsule::REDUCED_AREA), s(&f_a));
        l.series.insert(names::capsule_series(0, capsule::SPEED), s(&f_v));
        l
    }

    #[test]
    fn exponential_approach_is_steady_and_settles_when_the_band_is_reached() {
        // A = 1.1 − 0.1 e^{−t/2} (A(0) = 1, deformation 0.1): within max(0.02, 0.01·4/2)·0.1
        // = 2e-3 of 1.1 once 0.1 e^{−t/2} ≤ 2e-3, t ≥ 2 ln 50 (V is in its band long before)
        let l = log(|t| 1.1 - 0.1 * (-t / 2.0).exp(), |t| 1.5 + 0.01 * (-t).exp(), 30.0);
        let s = steady(&l, 0, &Criteria::default()).unwrap();
        assert!(s.steady, "{s:?}");
        assert!((s.a_mean - 1.1).abs() < 1e-5 && (s.v_mean - 1.5).abs() < 1e-6);
        let expect = 2.0 * 50f64.ln();
        let settle = s.settle_time.unwrap();
        assert!((settle - expect).abs() <= 0.05 + 1e-9, "{settle} vs {expect}");
    }

    #[test]
    fn growing_area_is_not_steady_and_reports_its_rate() {
        let l = log(|t| 1.2 + 0.013 * t, |_| 1.5, 26.0);
        let s = steady(&l, 0, &Criteria::default()).unwrap();
        assert!(!s.steady && s.settle_time.is_none());
        assert!((s.a_slope - 0.013).abs() < 1e-12, "{}", s.a_slope);
        assert!((s.a_max - (1.2 + 0.013 * 26.0)).abs() < 1e-12 && (s.t_amax - 26.0).abs() < 1e-12);
        // a log shorter than the window is refused, not judged
        let short = log(|_| 1.0, |_| 1.5, 2.0);
        assert!(steady(&short, 0, &Criteria::default()).is_err());
    }

    #[test]
    fn a_slope_at_the_tolerance_is_steady_and_has_a_settling_time() {
        // A(0) = 1.02, deformation floor 0.01: dA/dt = 0.9e-4 passes the slope test (≤ 1e-4);
        // the band must then admit the window's ends
        let l = log(|t| 1.02 + 0.9e-4 * t, |_| 1.5, 30.0);
        let s = steady(&l, 0, &Criteria::default()).unwrap();
        assert!(s.steady && s.settle_time.is_some(), "{s:?}");
    }

    #[test]
    fn a_plateau_left_later_is_reported_beside_the_final_drift() {
        // from A(0) = 1 up to 1.15 (deformation 0.15: slopes within 1.5e-3 pass), then a creep
        // at 0.01 per a/U0 from t = 10
        let l = log(|t| 1.15 - 0.15 * (-t).exp() + 0.01 * (t - 10.0).max(0.0), |_| 1.5, 16.0);
        let s = steady(&l, 0, &Criteria::default()).unwrap();
        assert!(!s.steady, "{s:?}");
        let (t0, a, _) = s.plateau.expect("a plateau");
        // windows start at t ≥ w = 4, where the decay has slowed enough
        assert!((4.0..=5.0).contains(&t0) && (a - 1.15).abs() < 2e-3, "{t0} {a}");
        // a growing capsule has none
        let g = log(|t| 1.2 + 0.013 * t, |_| 1.5, 26.0);
        assert!(steady(&g, 0, &Criteria::default()).unwrap().plateau.is_none());
    }

    #[test]
    fn the_turning_point_of_an_oscillation_is_no_plateau() {
        // A oscillates by ±0.04 about 1.3 with period 8: level windows around its extrema are
        // curved far beyond the band 0.02·0.3
        let l = log(|t| 1.3 + 0.04 * (std::f64::consts::PI * t / 4.0).sin() - 0.3 * (-t).exp(), |_| 1.5, 30.0);
        let s = steady(&l, 0, &Criteria::default()).unwrap();
        assert!(!s.steady && s.plateau.is_none(), "{s:?}");
    }

    #[test]
    fn drifting_speed_alone_is_not_steady() {
        let l = log(|_| 1.05, |t| 1.5 - 0.003 * t, 20.0);
        assert!(!steady(&l, 0, &Criteria::default()).unwrap().steady);
    }
}
