//! Passage metrics of a capsule through the corner, derived after the run from its logged
//! series (SPEC.md "Observables", the study's post-processing conventions).
//!
//! For capsule `i` the series `capsule/<i>/{speed, reduced_area, sigma2_max, sigma2_mean,
//! centroid_x, centroid_y}` are used:
//!
//! * **Vmin, t0** — the smallest speed while the centroid is within one duct width of the corner
//!   square (`x < W/2 + W` and `y > −W/2 − W`); t0 is its time, and every time below is also
//!   given relative to t0 (the study's `t = 0` at Vmin). Only for a complete passage: the
//!   centroid must have left that window along the secondary arm before the log ends.
//! * **Veq, Aeq** — speed and reduced area at `t0 − 5` (the study's convention: "the speed 5
//!   time units before Vmin"), linearly interpolated; `None` when the capsule was released later
//!   than that.
//! * **V_enter** — the local speed maximum on entering the corner: the largest speed in
//!   `[t0 − 5, t0]`.
//! * **Vmax** — the overshoot: the largest speed in `[t0, t0 + 10]`, and its time.
//! * **Amax** — the largest reduced area from `t0 − 5` to the end of the series, and its time.
//! * **σ2 max / mean peaks** — the largest values of the σ2 series over the same window: the
//!   maximum over triangles, the area-weighted mean (`sigma2_mean`) and the plain mean over
//!   triangles (`sigma2_mean_tri`; NaN for logs written before that series).
//!
//! Velocities are divided by a reference `Veq`: the capsule's own by default, or that of a
//! single capsule at the same Re and Ca when one is supplied ([`Normalisation`]).

use crate::error::{Error, Result};
use crate::log::names::{self, capsule};
use crate::log::{Log, Series};
use crate::scene::W;
use serde::Serialize;

/// Time before Vmin at which Veq and Aeq are read (the study's convention).
pub const EQ_LEAD: f64 = 5.0;
/// Window after Vmin in which the overshoot Vmax is sought.
pub const OVERSHOOT_WINDOW: f64 = 10.0;

/// Which Veq the velocity ratios use.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Normalisation {
    /// The capsule's own Veq.
    Own,
    /// Veq of a single-capsule run at the same Re and Ca.
    Single,
}

/// Metrics of one capsule's passage.
#[derive(Clone, Debug, Serialize)]
pub struct Passage {
    pub capsule: usize,
    /// Time of Vmin (a/U0 from the start of the run).
    pub t0: f64,
    pub v_min: f64,
    pub v_eq: Option<f64>,
    pub a_eq: Option<f64>,
    /// Largest speed in [t0 − 5, t0] and its time relative to t0.
    pub v_enter: f64,
    pub t_enter: f64,
    pub v_max: f64,
    /// Time of Vmax relative to t0.
    pub t_vmax: f64,
    pub a_max: f64,
    /// Time of Amax relative to t0.
    pub t_amax: f64,
    pub sigma2_max_peak: f64,
    pub sigma2_mean_peak: f64,
    /// Peak of the plain mean over triangles (NaN when the log has no `sigma2_mean_tri`).
    pub sigma2_mean_tri_peak: f64,
    /// The Veq the ratios use, and which one it is.
    pub v_ref: Option<f64>,
    pub normalisation: Normalisation,
    pub v_min_ratio: Option<f64>,
    pub v_max_ratio: Option<f64>,
    pub v_enter_ratio: Option<f64>,
    /// Smallest node-to-wall distance (cells) over the whole record.
    pub wall_distance_min: f64,
}

/// Linear interpolation of a series at time `t` (None outside its time range).
pub fn value_at(s: &Series, t: f64) -> Option<f64> {
    let (first, last) = (*s.t.first()?, *s.t.last()?);
    if t < first - 1e-12 || t > last + 1e-12 {
        return None;
    }
    let i = s.t.partition_point(|&x| x < t);
    if i == 0 {
        return s.v.first().copied();
    }
    if i >= s.t.len() {
        return s.v.last().copied();
    }
    let (t0, t1) = (s.t[i - 1], s.t[i]);
    let f = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
    Some(s.v[i - 1] + f * (s.v[i] - s.v[i - 1]))
}

/// Largest value of a series over `[a, b]` and its time.
fn max_in(s: &Series, a: f64, b: f64) -> Option<(f64, f64)> {
    window(s, a, b).map(|(t, v)| (v, t)).reduce(|best, x| if x.0 > best.0 { x } else { best })
}

/// The samples (t, v) of `s` with a ≤ t ≤ b (to 1e-12).
fn window(s: &Series, a: f64, b: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
    s.t.iter().zip(&s.v).filter(move |(t, _)| **t >= a - 1e-12 && **t <= b + 1e-12).map(|(t, v)| (*t, *v))
}

/// The smallest value of `s` over [a, b]; `None` if no sample falls in it.
pub fn min_in(s: &Series, a: f64, b: f64) -> Option<f64> {
    window(s, a, b).map(|(_, v)| v).reduce(f64::min)
}

/// A function picking one kind of pair series from a log ([`gaps`], [`membrane_gaps`]).
pub type PairSeries = fn(&Log) -> Vec<(usize, &Series)>;

/// The interspacing series `pair/<i>/d` of a log (gap `i` between capsules `i` and `i + 1`),
/// sorted by `i`.
pub fn gaps(log: &Log) -> Vec<(usize, &Series)> {
    pair_series(log, names::PAIR_SERIES.0)
}

/// The membrane-gap series `pair/<i>/gap` of a log, sorted by `i` (logged only while the gap is
/// below the reach in the metadata's `membrane_gap_reach`; none in logs written before it).
pub fn membrane_gaps(log: &Log) -> Vec<(usize, &Series)> {
    pair_series(log, names::PAIR_GAP_SERIES.0)
}

fn pair_series<'a>(log: &'a Log, suffix: &str) -> Vec<(usize, &'a Series)> {
    let mut gaps: Vec<(usize, &Series)> = log
        .series
        .iter()
        .filter_map(|(n, s)| names::parse_pair(n).and_then(|(i, q)| (q == suffix).then_some((i, s))))
        .collect();
    gaps.sort_unstable_by_key(|g| g.0);
    gaps
}

/// The passage metrics of capsule `id`; `v_ref` overrides the normalisation with a single
/// capsule's Veq. An error when the capsule never came near the corner.
pub fn passage(log: &Log, id: usize, v_ref: Option<f64>) -> Result<Passage> {
    let get = |q: &str| log.capsule(id, q);
    let (speed, area) = (get(capsule::SPEED)?, get(capsule::REDUCED_AREA)?);
    let (cx, cy) = (get(capsule::CENTROID_X)?, get(capsule::CENTROID_Y)?);
    let (s2max, s2mean) = (get(capsule::SIGMA2_MAX)?, get(capsule::SIGMA2_MEAN)?);
    let near_corner = |i: usize| cx.v[i] < W / 2.0 + W && cy.v[i] > -W / 2.0 - W;
    let n = speed.v.len().min(cx.v.len()).min(cy.v.len());
    let (i0, v_min) = (0..n)
        .filter(|&i| near_corner(i))
        .map(|i| (i, speed.v[i]))
        .reduce(|a, b| if b.1 < a.1 { b } else { a })
        .ok_or_else(|| Error::Mcap(format!("capsule {id}: its centroid never came within W of the corner")))?;
    // a passage is complete once the centroid has left the corner window along the secondary
    // arm; a run that stopped inside it (or before) has no Vmin to report
    if !(i0..n).any(|i| cx.v[i] >= W / 2.0 + W) {
        return Err(Error::Mcap(format!(
            "capsule {id}: the log ends before its centroid left the corner (x ≥ W/2 + W): incomplete passage"
        )));
    }
    let t0 = speed.t[i0];
    let t_eq = t0 - EQ_LEAD;
    let v_eq = value_at(speed, t_eq);
    let a_eq = value_at(area, t_eq);
    let end = *speed.t.last().unwrap_or(&t0);
    let (v_enter, t_enter) = max_in(speed, t_eq, t0).unwrap_or((v_min, t0));
    let (v_max, t_vmax) = max_in(speed, t0, t0 + OVERSHOOT_WINDOW).unwrap_or((v_min, t0));
    let (a_max, t_amax) = max_in(area, t_eq, end).unwrap_or((f64::NAN, t0));
    let s2_peak = max_in(s2max, t_eq, end).map_or(f64::NAN, |x| x.0);
    let s2_mean_peak = max_in(s2mean, t_eq, end).map_or(f64::NAN, |x| x.0);
    let s2_mean_tri_peak =
        get(capsule::SIGMA2_MEAN_TRI).ok().and_then(|s| max_in(s, t_eq, end)).map_or(f64::NAN, |x| x.0);
    let wall =
        get(capsule::WALL_DISTANCE).map(|s| s.v.iter().copied().fold(f64::INFINITY, f64::min)).unwrap_or(f64::NAN);
    let (v_ref, normalisation) = match v_ref {
        Some(v) => (Some(v), Normalisation::Single),
        None => (v_eq, Normalisation::Own),
    };
    let ratio = |v: f64| v_ref.map(|r| v / r);
    Ok(Passage {
        capsule: id,
        t0,
        v_min,
        v_eq,
        a_eq,
        v_enter,
        t_enter: t_enter - t0,
        v_max,
        t_vmax: t_vmax - t0,
        a_max,
        t_amax: t_amax - t0,
        sigma2_max_peak: s2_peak,
        sigma2_mean_peak: s2_mean_peak,
        sigma2_mean_tri_peak: s2_mean_tri_peak,
        v_ref,
        normalisation,
        v_min_ratio: ratio(v_min),
        v_max_ratio: ratio(v_max),
        v_enter_ratio: ratio(v_enter),
        wall_distance_min: wall,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(t: &[f64], f: impl Fn(f64) -> f64) -> Series {
        Series { t: t.to_vec(), step: (0..t.len() as u32).collect(), v: t.iter().map(|&x| f(x)).collect() }
    }

    /// A synthetic passage: a capsule moving along y at speed 1.5 turns into x at t = 10; the
    /// speed dips by 0.1 at t = 10 and overshoots by 0.05 at t = 12, the area peaks at t = 10.8.
    #[test]
    fn metrics_of_a_synthetic_passage() {
        let t: Vec<f64> = (0..=400).map(|k| k as f64 * 0.05).collect();
        let g = |x: f64, c: f64, w: f64| (-((x - c) / w).powi(2)).exp();
        let mut log = Log::default();
        let ins = |log: &mut Log, q: &str, s: Series| {
            log.series.insert(names::capsule_series(0, q), s);
        };
        ins(&mut log, capsule::SPEED, series(&t, |x| 1.5 - 0.1 * g(x, 10.0, 0.7) + 0.05 * g(x, 12.0, 0.7)));
        ins(&mut log, capsule::REDUCED_AREA, series(&t, |x| 1.02 + 0.08 * g(x, 10.8, 1.0)));
        ins(&mut log, capsule::SIGMA2_MAX, series(&t, |x| 0.5 + 0.3 * g(x, 10.5, 1.0)));
        ins(&mut log, capsule::SIGMA2_MEAN, series(&t, |x| 0.2 + 0.1 * g(x, 10.5, 1.0)));
        ins(&mut log, capsule::WALL_DISTANCE, series(&t, |x| 4.0 - g(x, 10.0, 1.0)));
        ins(&mut log, capsule::SIGMA2_MEAN_TRI, series(&t, |x| 0.25 + 0.12 * g(x, 10.4, 1.0)));
        // y rises to the corner at t = 10, then x grows
        ins(&mut log, capsule::CENTROID_Y, series(&t, |x| (1.5 * (x - 10.0)).min(0.0)));
        ins(&mut log, capsule::CENTROID_X, series(&t, |x| (1.5 * (x - 10.0)).max(0.0)));
        assert_eq!(log.capsule_ids(), vec![0]);
        let p = passage(&log, 0, None).unwrap();
        assert!((p.t0 - 10.0).abs() < 0.051, "{}", p.t0);
        assert!((p.v_min - 1.4).abs() < 1e-3);
        assert!((p.v_eq.unwrap() - 1.5).abs() < 1e-6);
        assert!((p.a_eq.unwrap() - 1.02).abs() < 1e-6);
        assert!((p.t_vmax - 2.0).abs() < 0.11, "{}", p.t_vmax);
        assert!((p.v_max_ratio.unwrap() - (1.5 + 0.05 * 0.9) / 1.5).abs() < 0.01);
        assert!((p.t_amax - 0.8).abs() < 0.051 && (p.a_max - 1.10).abs() < 1e-3);
        assert!((p.sigma2_max_peak - 0.8).abs() < 1e-3 && (p.sigma2_mean_peak - 0.3).abs() < 1e-3);
        assert!((p.wall_distance_min - 3.0).abs() < 1e-3);
        assert!((p.sigma2_mean_tri_peak - 0.37).abs() < 1e-3, "{}", p.sigma2_mean_tri_peak);
        // a log written before the series: NaN, the other metrics unchanged
        let mut old = log.clone();
        old.series.remove(&names::capsule_series(0, capsule::SIGMA2_MEAN_TRI));
        let p_old = passage(&old, 0, None).unwrap();
        assert!(p_old.sigma2_mean_tri_peak.is_nan() && p_old.sigma2_mean_peak == p.sigma2_mean_peak);
        assert_eq!(p.normalisation, Normalisation::Own);
        let q = passage(&log, 0, Some(1.6)).unwrap();
        assert_eq!(q.normalisation, Normalisation::Single);
        assert!((q.v_min_ratio.unwrap() - p.v_min / 1.6).abs() < 1e-12);
        // a log that ends inside the corner is an incomplete passage, not a metric
        log.series
            .insert(names::capsule_series(0, capsule::CENTROID_X), series(&t, |x| (1.5 * (x - 10.0)).clamp(0.0, 3.0)));
        assert!(passage(&log, 0, None).is_err());
        // a capsule that never reaches the corner is an error, not a metric
        log.series.insert(names::capsule_series(0, capsule::CENTROID_Y), series(&t, |_| -20.0));
        assert!(passage(&log, 0, None).is_err());
    }
}
