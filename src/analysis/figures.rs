//! The study's figures and tables over a sweep (SPEC.md "Observables"; issue 22):
//!
//! * single capsules, when the runs span more than one (Re, Ca): V/Veq, the reduced area A and
//!   σ2 max and mean against t − t0 at each Re, one curve per Ca (`velocity_re<Re>`,
//!   `area_re<Re>`, `sigma2_max_re<Re>`, `sigma2_mean_re<Re>` area-weighted and
//!   `sigma2_mean_tri_re<Re>` over triangles, for logs that have that series); V/Veq and A at each Ca, one
//!   curve per Re (`velocity_ca<Ca>`, `area_ca<Ca>`);
//! * Amax, Vmin/Veq and Vmax/Veq against Re for each Ca (`amax_re`, `vmin_re`, `vmax_re`) and
//!   Amax against Ca for each Re (`amax_ca`); the Re axis turns logarithmic once the runs span
//!   more than a factor of 50 in Re (the study's 0.01 to 50);
//! * pairs: `pairs.csv` and `pairs.md`, the leading (capsule 0) and trailing capsule's Amax,
//!   Vmin/Veq and Vmax/Veq and the interspacing's range for every run (d min over the whole
//!   run, which for a close release is the transient just after it, and d min over the
//!   leader's passage window [t0 − 5, t0 + 10], the corner's squeeze); d(t) against t − t0 of
//!   the leader for each (Ca, Re), one curve per d0 (`interspacing_ca<Ca>_re<Re>`);
//! * trains: `trains.csv` and `trains.md`, every capsule's Amax, Vmin/Veq and Vmax/Veq by its
//!   place in the train (1 = leading) and the range of the gap to the capsule behind it (as in
//!   the pair table, the window [t0 − 5, t0 + 10] that of the gap's leading capsule); Amax and
//!   Vmin/Veq against the place, one curve per train (`train_amax`, `train_vmin`), and every gap
//!   d_i(t) of each train (`gaps_<run>`) and, for logs that have them, its membrane gaps
//!   (`membrane_gaps_<run>`, broken where a gap was beyond reach);
//! * in both tables the membrane gap's minimum over the run, `gap min` (a): the smallest signed
//!   distance between the two membranes, negative when they overlap
//!   ([`crate::membrane::proximity`]). It is logged only while below the run's
//!   `membrane_gap_reach` (0.5 a), so "> 0.5" (CSV: empty) when never closer, and "—" for logs
//!   written before it; each run with one gets a chart of them against time
//!   (`membrane_gap`, beside `interspacing`).
//! * comparisons (`comparison.md`, `comparison.csv`): each capsule of a run against the same
//!   capsule of a run that differs from it only in resolution (cells per diameter and membrane
//!   level, the finer one the reference) or only in the release distance Dc (the longer one the
//!   reference): the largest and the mean relative deviation of the speed over the passage
//!   window [t0 − 5, t0 + 10], the two curves aligned at their own t0 (and, between runs of the
//!   same release, also at equal t), and the relative differences of the passage metrics
//!   ([`compare`]).
//!
//! Every chart's data is written beside it as `<stem>.csv` ([`super::plots::chart_csv`]).

use super::charts::{
    emit, file_safe, passage_curve, run_index, time_chart, with_holes, TimeFigure, Written, TIME_FIGURES,
};
use super::passage::{gaps, membrane_gaps, min_in, value_at, PairSeries, EQ_LEAD, OVERSHOOT_WINDOW};
use super::plots::{Chart, Curve};
use super::summary::Row;
use crate::error::{Error, Result};
use crate::log::meta::Key;
use crate::log::names::{self, capsule};
use crate::log::Log;
use std::path::{Path, PathBuf};

/// Distinct values of `key` over `rows`, ascending.
fn distinct(rows: &[&Row], key: impl Fn(&Row) -> Option<f64>) -> Vec<f64> {
    let mut v: Vec<f64> = rows.iter().filter_map(|r| key(r)).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// The study's figures and tables of `runs` (their summary `rows`, legend `names` from
/// [`super::summary::run_labels`]) into `dir`.
pub fn write_study_figures(dir: &Path, runs: &[(PathBuf, Log)], rows: &[Row], names: &[String]) -> Result<Written> {
    let mut out = Written::default();
    let run_of = |r: &Row| run_index(runs, r);
    let singles: Vec<&Row> = rows.iter().filter(|r| r.count == Some(1)).collect();
    singles_at_fixed_parameter(dir, runs, &singles, names, &run_of, &mut out.charts)?;
    ratios_against_re(dir, &singles, &mut out.charts)?;
    pairs(dir, runs, rows, names, &mut out)?;
    trains(dir, runs, rows, names, &mut out)?;
    comparisons(dir, runs, rows, names, &mut out)?;
    Ok(out)
}

/// One figure per Re (the Ca as curves) and per Ca (the Re as curves).
fn singles_at_fixed_parameter(
    dir: &Path,
    runs: &[(PathBuf, Log)],
    singles: &[&Row],
    names: &[String],
    run_of: &dyn Fn(&Row) -> Option<usize>,
    written: &mut Vec<String>,
) -> Result<()> {
    let (res, cas) = (distinct(singles, |r| r.re), distinct(singles, |r| r.ca));
    if res.len() * cas.len() < 2 {
        return Ok(());
    }
    // the rows at a fixed value of one parameter, ordered by the other; each labelled by the
    // other's value, and by its run's name where that value occurs twice (two resolutions)
    let group = |fixed: &dyn Fn(&Row) -> Option<f64>, v: f64, other: &dyn Fn(&Row) -> Option<f64>, sym: &str| {
        let mut g: Vec<&Row> = singles.iter().copied().filter(|r| fixed(r) == Some(v)).collect();
        g.sort_by(|a, b| other(a).unwrap_or(f64::NAN).total_cmp(&other(b).unwrap_or(f64::NAN)));
        let labelled: Vec<(&Row, String)> = g
            .iter()
            .map(|r| {
                let o = other(r).map_or("?".to_string(), |x| x.to_string());
                let twice = g.iter().filter(|q| other(q) == other(r)).count() > 1;
                let name = run_of(r).map_or(r.case.clone(), |i| names[i].clone());
                let label = if twice { format!("{sym} = {o} · {name}") } else { format!("{sym} = {o}") };
                (*r, label)
            })
            .collect();
        labelled
    };
    let curves = |g: &[(&Row, String)], f: &TimeFigure| -> Vec<Curve> {
        g.iter()
            .filter_map(|(r, label)| {
                let log = &runs[run_of(r)?].1;
                let scale = if f.by_v_ref { r.passage.v_ref? } else { 1.0 };
                passage_curve(log, r, f.series, scale, label.clone())
            })
            .collect()
    };
    type Key = fn(&Row) -> Option<f64>;
    // one figure of each of `figs` per value of `fixed`, the values of `other` as curves
    let mut per_value = |values: Vec<f64>, fixed: Key, other: Key, syms: (&str, &str), figs: &[TimeFigure]| {
        for v in values {
            let g = group(&fixed, v, &other, syms.1);
            for f in figs {
                let c = curves(&g, f);
                let title = format!("{}, {} = {v}", f.title, syms.0);
                let stem = format!("{}_{}{v}", f.stem, syms.0.to_lowercase());
                emit(dir, &stem, &time_chart(&title, f.y_label, &c), written)?;
            }
        }
        Ok::<(), Error>(())
    };
    // at each Re the four figures; at each Ca speed and area
    per_value(res, |r| r.re, |r| r.ca, ("Re", "Ca"), &TIME_FIGURES)?;
    per_value(cas, |r| r.ca, |r| r.re, ("Ca", "Re"), &TIME_FIGURES[..2])?;
    Ok(())
}

/// Amax, Vmin/Veq and Vmax/Veq against Re (one curve per Ca) and Amax against Ca (one per Re).
fn ratios_against_re(dir: &Path, singles: &[&Row], written: &mut Vec<String>) -> Result<()> {
    if singles.len() < 2 {
        return Ok(());
    }
    let against = |key: &dyn Fn(&Row) -> Option<f64>,
                   x: &dyn Fn(&Row) -> Option<f64>,
                   y: &dyn Fn(&Row) -> Option<f64>,
                   sym: &str|
     -> Vec<Curve> {
        // one curve per value of the key, and per resolution where the runs have several
        let cpds = distinct(singles, |r| r.cells_per_diameter.map(f64::from));
        let mut curves = Vec::new();
        for k in distinct(singles, key) {
            for &c in &cpds {
                let mut pts: Vec<(f64, f64)> = singles
                    .iter()
                    .filter(|r| key(r) == Some(k) && r.cells_per_diameter.map(f64::from) == Some(c))
                    .filter_map(|r| Some((x(r)?, y(r)?)))
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                let label = if cpds.len() > 1 { format!("{sym} = {k} · {c} cpd") } else { format!("{sym} = {k}") };
                if !pts.is_empty() {
                    curves.push(Curve::line(label, pts));
                }
            }
        }
        curves
    };
    let (re, ca) = (|r: &Row| r.re, |r: &Row| r.ca);
    let charts: [(&str, &str, &str, &str, Vec<Curve>); 4] = [
        (
            "amax_re",
            "Largest reduced area against Re",
            "Re = ρU0W/μ",
            "Amax",
            against(&ca, &re, &|r| Some(r.passage.a_max), "Ca"),
        ),
        (
            "amax_ca",
            "Largest reduced area against Ca",
            "Ca = μU0a/Gs",
            "Amax",
            against(&re, &ca, &|r| Some(r.passage.a_max), "Re"),
        ),
        (
            "vmin_re",
            "Slowest speed in the corner against Re",
            "Re = ρU0W/μ",
            "Vmin / Veq",
            against(&ca, &re, &|r| r.passage.v_min_ratio, "Ca"),
        ),
        (
            "vmax_re",
            "Overshoot after the corner against Re",
            "Re = ρU0W/μ",
            "Vmax / Veq",
            against(&ca, &re, &|r| r.passage.v_max_ratio, "Ca"),
        ),
    ];
    for (stem, title, x, y, c) in &charts {
        let ch = Chart { title, x_label: x, y_label: y, curves: c, markers: true, duct_outline: None, view: None };
        emit(dir, stem, &ch, written)?;
    }
    Ok(())
}

/// The runs of `count` capsules (pairs: 2; trains: more), each with its rows by capsule id.
fn runs_of<'a>(
    runs: &'a [(PathBuf, Log)],
    rows: &'a [Row],
    names: &'a [String],
    keep: impl Fn(usize) -> bool,
) -> Vec<(&'a Log, &'a str, Vec<&'a Row>)> {
    runs.iter()
        .zip(names)
        .filter(|((_, log), _)| log.meta_as(Key::ReleaseCount).is_some_and(&keep))
        .map(|((p, log), name)| {
            let run = p.display().to_string();
            (log, name.as_str(), rows.iter().filter(|r| r.run == run).collect())
        })
        .collect()
}

/// A run's (Ca, Re, d0), as its case set them.
fn ca_re_d0(log: &Log) -> (Option<f64>, Option<f64>, Option<f64>) {
    (log.meta_as::<f64>(Key::Ca), log.meta_as::<f64>(Key::Re), log.meta_as::<f64>(Key::ReleaseSpacing))
}

/// The leading columns of a table row: Ca, Re, d0 and the cells per diameter.
fn table_keys(log: &Log) -> [String; 4] {
    let (ca, re, d0) = ca_re_d0(log);
    let cpd = log.meta(Key::CellsPerDiameter).unwrap_or_default().to_string();
    [num(ca), num(re), num(d0), cpd]
}

/// A table value to four digits, "—" where there is none.
fn cell4(v: Option<f64>) -> String {
    v.map_or_else(|| "—".to_string(), |v| format!("{v:.4}"))
}

/// A CSV value to six digits, empty where there is none.
fn cell6(v: Option<f64>) -> String {
    v.map_or_else(String::new, |v| format!("{v:.6}"))
}

/// A parameter as the case wrote it (empty where the log has none).
fn num(v: Option<f64>) -> String {
    v.map_or_else(String::new, |v| format!("{v}"))
}

/// A run name fit for a CSV cell.
fn csv_name(name: &str) -> String {
    if name.contains(',') {
        format!("\"{name}\"")
    } else {
        name.to_string()
    }
}

/// The range of a gap series `d` whose leading capsule passed as `lead`: d min over the whole
/// run (for a close release the transient just after it), d min over the leader's passage
/// window [t0 − 5, t0 + 10] (the corner's squeeze), d max, d at the end of the series.
fn gap_range(d: Option<&crate::log::Series>, lead: Option<&Row>) -> [Option<f64>; 4] {
    let d_min = d.and_then(|s| s.v.iter().copied().reduce(f64::min));
    let d_min_passage =
        d.zip(lead).and_then(|(s, r)| min_in(s, r.passage.t0 - EQ_LEAD, r.passage.t0 + OVERSHOOT_WINDOW));
    let d_max = d.and_then(|s| s.v.iter().copied().reduce(f64::max));
    [d_min, d_min_passage, d_max, d.and_then(|s| s.last())]
}

/// The normalisation of a row's speeds, as the tables name it.
fn norm_name(r: Option<&Row>) -> &'static str {
    r.map_or("—", |r| match r.passage.normalisation {
        super::passage::Normalisation::Own => "own",
        super::passage::Normalisation::Single => "single",
    })
}

/// Appends one row to a table: its keys, the values (four digits in Markdown, six in CSV), the
/// membrane gap's minimum ([`gap_min`]) and the normalisation.
fn push_row(
    md: &mut String,
    csv: &mut String,
    md_keys: &[String],
    csv_keys: &[String],
    vals: &[Option<f64>],
    gap: GapMin,
    norm: &str,
) {
    let md_cells: Vec<String> = md_keys.iter().cloned().chain(vals.iter().map(|v| cell4(*v))).collect();
    *md += &format!("| {} | {} | {norm} |\n", md_cells.join(" | "), gap.md());
    let csv_cells: Vec<String> = csv_keys.iter().cloned().chain(vals.iter().map(|v| cell6(*v))).collect();
    *csv += &format!("{},{},{norm}\n", csv_cells.join(","), cell6(gap.value()));
}

/// The smallest membrane gap of a pair of neighbours over a run.
#[derive(Clone, Copy, Debug, PartialEq)]
enum GapMin {
    /// The minimum of the logged series (a).
    Min(f64),
    /// The log has the series' reach but no sample: the membranes never came that close.
    Beyond(f64),
    /// The log predates the series.
    NotLogged,
}

impl GapMin {
    fn md(self) -> String {
        match self {
            GapMin::Min(v) => format!("{v:.4}"),
            GapMin::Beyond(r) => format!("> {r}"),
            GapMin::NotLogged => "—".into(),
        }
    }
    fn value(self) -> Option<f64> {
        match self {
            GapMin::Min(v) => Some(v),
            _ => None,
        }
    }
}

/// The membrane gap's minimum for gap `i` (between capsules i and i + 1) of a run.
fn gap_min(log: &Log, i: usize) -> GapMin {
    let logged = membrane_gaps(log).into_iter().find(|g| g.0 == i).and_then(|g| g.1.v.iter().copied().reduce(f64::min));
    match (logged, log.meta_as::<f64>(Key::MembraneGapReach)) {
        (Some(v), _) => GapMin::Min(v),
        (None, Some(r)) => GapMin::Beyond(r),
        (None, None) => GapMin::NotLogged,
    }
}

/// Writes a table as `<stem>.md` and `<stem>.csv`.
fn write_table(dir: &Path, stem: &str, md: String, csv: String, out: &mut Written) -> Result<()> {
    for (ext, text) in [("md", md), ("csv", csv)] {
        let p = dir.join(format!("{stem}.{ext}"));
        std::fs::write(&p, text).map_err(|e| Error::io(&p, e))?;
        out.tables.push(p);
    }
    Ok(())
}

/// The pair table and d(t) of each (Ca, Re).
fn pairs(dir: &Path, runs: &[(PathBuf, Log)], rows: &[Row], names: &[String], out: &mut Written) -> Result<()> {
    let mut pairs = runs_of(runs, rows, names, |c| c == 2);
    if pairs.is_empty() {
        return Ok(());
    }
    let key = ca_re_d0;
    pairs.sort_by(|a, b| {
        let (ka, kb) = (key(a.0), key(b.0));
        let o = |x: Option<f64>| x.unwrap_or(f64::NAN);
        o(ka.0).total_cmp(&o(kb.0)).then(o(ka.1).total_cmp(&o(kb.1))).then(o(kb.2).total_cmp(&o(ka.2)))
    });
    let mut md = String::from(
        "| Ca | Re | d0 | cells/diam. | run | Amax lead | Amax trail | Vmin/Veq lead | Vmin/Veq trail | Vmax/Veq lead | Vmax/Veq trail | d min | d min in [t0 − 5, t0 + 10] | d max | d at end | gap min (a) | norm. |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::from(
        "ca,re,d0,cells_per_diameter,force_area,run,a_max_lead,a_max_trail,v_min_ratio_lead,v_min_ratio_trail,v_max_ratio_lead,v_max_ratio_trail,d_min,d_min_passage,d_max,d_end,membrane_gap_min,normalisation\n",
    );
    for (log, name, rs) in &pairs {
        let cap = |id: usize| rs.iter().copied().find(|r| r.passage.capsule == id);
        let (lead, trail) = (cap(0), cap(1));
        let forces = log.force_area();
        let mut vals = vec![
            lead.map(|r| r.passage.a_max),
            trail.map(|r| r.passage.a_max),
            lead.and_then(|r| r.passage.v_min_ratio),
            trail.and_then(|r| r.passage.v_min_ratio),
            lead.and_then(|r| r.passage.v_max_ratio),
            trail.and_then(|r| r.passage.v_max_ratio),
        ];
        vals.extend(gap_range(log.series.get(&names::pair_series(0)), lead));
        let keys = table_keys(log);
        let md_keys = [&keys[..], &[name.to_string()]].concat();
        let csv_keys = [&keys[..], &[forces, csv_name(name)]].concat();
        push_row(&mut md, &mut csv, &md_keys, &csv_keys, &vals, gap_min(log, 0), norm_name(lead));
    }
    write_table(dir, "pairs", md, csv, out)?;
    // d(t) for each (Ca, Re): the d0 as curves, against t − t0 of the leader where it passed
    let mut groups: Vec<(Option<f64>, Option<f64>)> =
        pairs.iter().map(|(log, _, _)| (key(log).0, key(log).1)).collect();
    groups.dedup();
    for (ca, re) in groups {
        let curves: Vec<Curve> = pairs
            .iter()
            .filter(|(log, _, _)| (key(log).0, key(log).1) == (ca, re))
            .filter_map(|(log, name, rs)| {
                let s = log.series.get(&names::pair_series(0))?;
                let t0 = rs.iter().find(|r| r.passage.capsule == 0).map_or(0.0, |r| r.passage.t0);
                let label = key(log).2.map_or(name.to_string(), |d0| format!("d0 = {d0}"));
                Some(Curve::line(label, s.t.iter().map(|t| t - t0).zip(s.v.iter().copied()).collect()))
            })
            .collect();
        let title = format!("Interspacing of a pair, Ca = {}, Re = {}", num(ca), num(re));
        let ch = Chart {
            title: &title,
            x_label: "t − t0 (a/U0), t0 = the leader's time of Vmin",
            y_label: "d = |xc_0 − xc_1| / 2a − 1",
            curves: &curves,
            markers: false,
            duct_outline: None,
            view: None,
        };
        emit(dir, &format!("interspacing_ca{}_re{}", num(ca), num(re)), &ch, &mut out.charts)?;
    }
    Ok(())
}

/// Each train's table (every capsule's passage and the gap to the one behind it), its Amax and
/// Vmin/Veq by place, and its gaps against time.
fn trains(dir: &Path, runs: &[(PathBuf, Log)], rows: &[Row], names: &[String], out: &mut Written) -> Result<()> {
    let trains = runs_of(runs, rows, names, |c| c > 2);
    if trains.is_empty() {
        return Ok(());
    }
    let mut md = String::from(
        "| Ca | Re | d0 | cells/diam. | run | place (1 = leading) | Amax | Vmin/Veq | Vmax/Veq | gap to the next: d min | d min in [t0 − 5, t0 + 10] | d max | d at end | gap min (a) | norm. |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::from(
        "ca,re,d0,cells_per_diameter,force_area,run,place,a_max,v_min_ratio,v_max_ratio,d_min,d_min_passage,d_max,d_end,membrane_gap_min,normalisation\n",
    );
    for (log, name, rs) in &trains {
        let keys = table_keys(log);
        let forces = log.force_area();
        let gaps = gaps(log);
        for r in rs {
            let id = r.passage.capsule;
            // gap `id` lies between this capsule and the next; the last capsule has none
            let gap = gaps.iter().find(|g| g.0 == id).map(|g| g.1);
            let mut vals = vec![Some(r.passage.a_max), r.passage.v_min_ratio, r.passage.v_max_ratio];
            vals.extend(gap_range(gap, Some(r)));
            let place = (id + 1).to_string();
            let md_keys = [&keys[..], &[name.to_string(), place.clone()]].concat();
            let csv_keys = [&keys[..], &[forces.clone(), csv_name(name), place]].concat();
            // the last capsule has no gap behind it
            let gap_min = if gap.is_some() { gap_min(log, id) } else { GapMin::NotLogged };
            push_row(&mut md, &mut csv, &md_keys, &csv_keys, &vals, gap_min, norm_name(Some(r)));
        }
    }
    write_table(dir, "trains", md, csv, out)?;
    let written = &mut out.charts;
    let by_place = |y: &dyn Fn(&Row) -> Option<f64>| -> Vec<Curve> {
        trains
            .iter()
            .map(|(_, name, rs)| {
                let pts = rs.iter().filter_map(|r| Some((r.passage.capsule as f64 + 1.0, y(r)?))).collect();
                Curve::line(name.to_string(), pts)
            })
            .collect()
    };
    let x = "capsule (1 = leading)";
    for (stem, title, y, c) in [
        ("train_amax", "Largest reduced area along a train", "Amax", by_place(&|r| Some(r.passage.a_max))),
        ("train_vmin", "Slowest speed in the corner along a train", "Vmin / Veq", by_place(&|r| r.passage.v_min_ratio)),
    ] {
        let ch = Chart { title, x_label: x, y_label: y, curves: &c, markers: true, duct_outline: None, view: None };
        emit(dir, stem, &ch, written)?;
    }
    // the centroids' gaps and, where the log has them, the membranes' gaps of each train
    let charts: [(PairSeries, &str, &str, &str); 2] = [
        (gaps, "gaps", "gaps between neighbours", "d = |xc_i − xc_i+1| / 2a − 1"),
        (membrane_gaps, "membrane_gaps", "membrane gaps between neighbours (< 0: overlap)", "gap (a)"),
    ];
    for (log, name, _) in &trains {
        for (series, stem, what, y_label) in charts {
            let curves: Vec<Curve> = series(log)
                .into_iter()
                .map(|(i, s)| Curve::line(format!("d{} (capsules {} and {})", i + 1, i + 1, i + 2), with_holes(s)))
                .collect();
            if curves.is_empty() {
                continue;
            }
            let title = format!("{name}: {what}");
            let ch = Chart {
                title: &title,
                x_label: "t (a/U0)",
                y_label,
                curves: &curves,
                markers: false,
                duct_outline: None,
                view: None,
            };
            emit(dir, &format!("{stem}_{}", file_safe(name)), &ch, written)?;
        }
    }
    Ok(())
}

/// A capsule's passage against the same capsule's in a reference run.
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    /// Largest and mean of |V(t − t0) − Vref(t − t0)| / Vref(t − t0) over the samples of the
    /// run in [t0 − 5, t0 + 10].
    pub v_dev_max: f64,
    pub v_dev_mean: f64,
    /// The last t − t0 of those samples: the window's end, t0 + 10, unless a run's log ends
    /// earlier (a grid check run only part of the way, resumed later or not at all).
    pub window_end: f64,
    /// The same at equal times t (no alignment at t0), for runs with the same clock (the same
    /// release): None when compared across release distances.
    pub v_dev_max_same_t: Option<f64>,
    pub v_dev_mean_same_t: Option<f64>,
    /// t0 − t0,ref (a/U0).
    pub dt0: f64,
    /// Relative differences (run − reference)/reference of Veq, Vmin/Veq, Vmax/Veq, Amax and the
    /// σ2 max peak.
    pub d_v_eq: Option<f64>,
    pub d_v_min_ratio: Option<f64>,
    pub d_v_max_ratio: Option<f64>,
    pub d_a_max: f64,
    pub d_sigma2_peak: f64,
}

/// Compare the passage `r` (log `log`) with the reference passage `q` (log `qlog`);
/// `same_clock`: the two runs released their capsules at the same times, so that equal t is
/// also compared.
pub fn compare(log: &Log, r: &Row, qlog: &Log, q: &Row, same_clock: bool) -> Option<Comparison> {
    let sp = |l: &'_ Log, row: &Row| l.capsule(row.passage.capsule, capsule::SPEED).ok().cloned();
    let (v, vr) = (sp(log, r)?, sp(qlog, q)?);
    let (t0, t0r) = (r.passage.t0, q.passage.t0);
    // relative deviations over the run's passage window, the reference read at t + shift
    let devs = |shift: f64| -> Vec<(f64, f64)> {
        v.t.iter()
            .zip(&v.v)
            .filter(|(t, _)| **t >= t0 - EQ_LEAD && **t <= t0 + OVERSHOOT_WINDOW)
            .filter_map(|(&t, x)| {
                let y = value_at(&vr, t + shift)?;
                Some((t, (x - y).abs() / y))
            })
            .collect()
    };
    let max_mean = |d: &[(f64, f64)]| {
        (d.iter().map(|p| p.1).fold(0.0, f64::max), d.iter().map(|p| p.1).sum::<f64>() / d.len() as f64)
    };
    let aligned = devs(t0r - t0);
    let window_end = aligned.last()?.0 - t0;
    let (v_dev_max, v_dev_mean) = max_mean(&aligned);
    let same_t = if same_clock { Some(devs(0.0)).filter(|d| !d.is_empty()).map(|d| max_mean(&d)) } else { None };
    let rel = |a: f64, b: f64| (a - b) / b;
    let opt = |a: Option<f64>, b: Option<f64>| Some(rel(a?, b?));
    let (p, pr) = (&r.passage, &q.passage);
    Some(Comparison {
        v_dev_max,
        v_dev_mean,
        window_end,
        v_dev_max_same_t: same_t.map(|d| d.0),
        v_dev_mean_same_t: same_t.map(|d| d.1),
        dt0: t0 - t0r,
        d_v_eq: opt(p.v_eq, pr.v_eq),
        d_v_min_ratio: opt(p.v_min_ratio, pr.v_min_ratio),
        d_v_max_ratio: opt(p.v_max_ratio, pr.v_max_ratio),
        d_a_max: rel(p.a_max, pr.a_max),
        d_sigma2_peak: rel(p.sigma2_max_peak, pr.sigma2_max_peak),
    })
}

/// Every run against the runs that differ from it only in resolution or only in Dc (the
/// finest and the longest of those the reference).
fn comparisons(dir: &Path, runs: &[(PathBuf, Log)], rows: &[Row], names: &[String], out: &mut Written) -> Result<()> {
    let m = |log: &Log, k: Key| log.meta(k).unwrap_or_default().to_string();
    let physics = |log: &Log| {
        [
            Key::Re,
            Key::Ca,
            Key::Bending,
            Key::Kappa0,
            Key::ReleaseCount,
            Key::ReleaseSpacing,
            Key::ReleasePrerelax,
            Key::Geometry,
        ]
        .map(|k| m(log, k))
        .to_vec()
        .into_iter()
        .chain([log.force_area()])
        .collect::<Vec<_>>()
    };
    // an entry a log lacks counts as below every value (and equal to itself)
    let num = |log: &Log, k: Key| log.meta_as::<f64>(k).unwrap_or(f64::NEG_INFINITY);
    let resolution = |log: &Log| (num(log, Key::CellsPerDiameter), num(log, Key::MeshLevel));
    let dc = |log: &Log| num(log, Key::ReleaseDistance);
    let pct = |v: Option<f64>| v.map_or_else(|| "—".to_string(), |v| format!("{:+.2} %", 100.0 * v));
    // a window cut short by the end of a log (a run stopped part of the way) says where it ends
    let partial = |end: f64| {
        if end < OVERSHOOT_WINDOW - 0.5 {
            format!(" (to t0 {end:+.1} only)")
        } else {
            String::new()
        }
    };
    let mut md = String::from(
        "| run | reference | differs in | capsule | max / mean ΔV/V, aligned at t0 | at equal t | t0 − t0,ref | Veq | Vmin/Veq | Vmax/Veq | Amax | σ2 max peak | thinnest layer, cells (a): run; ref |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::from(
        "run,reference,differs_in,capsule,v_dev_max,v_dev_mean,v_dev_max_same_t,v_dev_mean_same_t,dt0,d_v_eq,d_v_min_ratio,d_v_max_ratio,d_a_max,d_sigma2_max_peak,wall_distance_min,wall_distance_min_ref,window_end\n",
    );
    let mut any = false;
    for (i, (pi, li)) in runs.iter().enumerate() {
        let same = |j: usize| physics(&runs[j].1) == physics(li);
        // the reference along each property: among runs equal in the other, the largest value
        let by = |differs: &str, key: &dyn Fn(&Log) -> (f64, f64), other: &dyn Fn(&Log) -> (f64, f64)| {
            (0..runs.len())
                .filter(|&j| j != i && same(j) && other(&runs[j].1) == other(li))
                .filter(|&j| key(&runs[j].1) > key(li))
                .max_by(|&a, &b| key(&runs[a].1).partial_cmp(&key(&runs[b].1)).unwrap_or(std::cmp::Ordering::Equal))
                .map(|j| (j, differs.to_string()))
        };
        let refs = [
            by("resolution", &|l| resolution(l), &|l| (dc(l), 0.0)),
            by("release distance", &|l| (dc(l), 0.0), &|l| resolution(l)),
        ];
        for (j, differs) in refs.into_iter().flatten() {
            let (pj, lj) = &runs[j];
            let (ri, rj) = (pi.display().to_string(), pj.display().to_string());
            for r in rows.iter().filter(|r| r.run == ri) {
                let Some(q) = rows.iter().find(|q| q.run == rj && q.passage.capsule == r.passage.capsule) else {
                    continue;
                };
                let Some(c) = compare(li, r, lj, q, differs == "resolution") else { continue };
                any = true;
                md += &format!(
                    "| {} | {} | {differs} | {} | {:.2} % / {:.2} %{} | {} | {:+.3} | {} | {} | {} | {} | {} | {:.2} ({:.3}); {:.2} ({:.3}) |\n",
                    names[i],
                    names[j],
                    r.passage.capsule,
                    100.0 * c.v_dev_max,
                    100.0 * c.v_dev_mean,
                    partial(c.window_end),
                    c.v_dev_max_same_t
                        .zip(c.v_dev_mean_same_t)
                        .map_or("—".to_string(), |(a, b)| format!("{:.2} % / {:.2} %", 100.0 * a, 100.0 * b)),
                    c.dt0,
                    pct(c.d_v_eq),
                    pct(c.d_v_min_ratio),
                    pct(c.d_v_max_ratio),
                    pct(Some(c.d_a_max)),
                    pct(Some(c.d_sigma2_peak)),
                    r.passage.wall_distance_min,
                    r.passage.wall_distance_min * 2.0 / num(li, Key::CellsPerDiameter),
                    q.passage.wall_distance_min,
                    q.passage.wall_distance_min * 2.0 / num(lj, Key::CellsPerDiameter)
                );
                csv += &format!(
                    "{},{},{differs},{},{:.6},{:.6},{},{},{:.6},{},{},{},{:.6},{:.6},{:.4},{:.4},{:.4}\n",
                    csv_name(&names[i]),
                    csv_name(&names[j]),
                    r.passage.capsule,
                    c.v_dev_max,
                    c.v_dev_mean,
                    cell6(c.v_dev_max_same_t),
                    cell6(c.v_dev_mean_same_t),
                    c.dt0,
                    cell6(c.d_v_eq),
                    cell6(c.d_v_min_ratio),
                    cell6(c.d_v_max_ratio),
                    c.d_a_max,
                    c.d_sigma2_peak,
                    r.passage.wall_distance_min,
                    q.passage.wall_distance_min,
                    c.window_end
                );
            }
        }
    }
    if !any {
        return Ok(());
    }
    write_table(dir, "comparison", md, csv, out)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::analysis::summary::{run_labels, summarize};
    use crate::log::Series;

    /// A synthetic corner passage of capsule `id` (speed dip at `tc`, area peak `1 + amp`), as
    /// in the passage test: the centroid comes up the primary arm and turns into +x at `tc`.
    fn passage_series(log: &mut Log, id: usize, tc: f64, amp: f64) {
        let t: Vec<f64> = (0..=1000).map(|k| k as f64 * 0.05).collect();
        let g = |x: f64, c: f64, w: f64| (-((x - c) / w).powi(2)).exp();
        let s = |f: &dyn Fn(f64) -> f64| Series {
            t: t.clone(),
            step: (0..t.len() as u32).collect(),
            v: t.iter().map(|&x| f(x)).collect(),
        };
        let mut put = |q: &str, v: Series| {
            log.series.insert(names::capsule_series(id, q), v);
        };
        put(capsule::SPEED, s(&|x| 1.5 - 10.0 * amp * g(x, tc, 0.7) + 0.05 * g(x, tc + 2.0, 0.7)));
        put(capsule::REDUCED_AREA, s(&|x| 1.0 + amp * g(x, tc + 0.8, 1.0)));
        put(capsule::SIGMA2_MAX, s(&|x| 0.5 + 3.0 * amp * g(x, tc + 0.5, 1.0)));
        put(capsule::SIGMA2_MEAN, s(&|x| 0.2 + amp * g(x, tc + 0.5, 1.0)));
        put(capsule::CENTROID_Y, s(&|x| (1.5 * (x - tc)).min(0.0)));
        put(capsule::CENTROID_X, s(&|x| (1.5 * (x - tc)).max(0.0)));
    }

    pub(crate) fn run(case: &str, re: f64, ca: f64, count: usize, d0: f64) -> (PathBuf, Log) {
        let mut log = Log::default();
        for (k, v) in [("case", case.to_string()), ("re", re.to_string()), ("ca", ca.to_string())] {
            log.metadata.insert(k.into(), v);
        }
        log.metadata.insert("release_count".into(), count.to_string());
        log.metadata.insert("release_spacing".into(), d0.to_string());
        log.metadata.insert("cells_per_diameter".into(), "32".into());
        for id in 0..count {
            // the area peak grows with Ca and along the train
            passage_series(&mut log, id, 10.0 + 2.0 * id as f64, ca * 0.1 * (1.0 + 0.1 * id as f64));
        }
        if count > 1 {
            log.metadata.insert("membrane_gap_reach".into(), "0.5".into());
        }
        for i in 0..count.saturating_sub(1) {
            let t: Vec<f64> = (0..=1000).map(|k| k as f64 * 0.05).collect();
            if d0 < 0.5 {
                // a close release: the membranes come within reach around t = 10, closest 0.4
                let (tg, v): (Vec<f64>, Vec<f64>) =
                    t.iter().map(|&x| (x, 2.0 * d0 - 0.1 + 0.001 * (x - 10.0).powi(2))).filter(|p| p.1 < 0.5).unzip();
                log.series.insert(names::pair_gap_series(i), Series { step: (0..tg.len() as u32).collect(), t: tg, v });
            }
            let v = t.iter().map(|x| d0 + 0.01 * x).collect();
            log.series.insert(names::pair_series(i), Series { step: (0..t.len() as u32).collect(), t, v });
        }
        (PathBuf::from(format!("{case}.mcap")), log)
    }

    #[test]
    fn a_run_stopped_after_the_corner_is_compared_over_what_it_covers() {
        // the fine run stopped 3 a/U0 after Vmin (a grid check run part of the way): its
        // passage is complete (the centroid left the corner window), and the comparison is over
        // [t0 − 5, t0 + 3] only, and says so
        let (pf, full) = run("single_ca0.35_re50", 50.0, 0.35, 1, 0.0);
        let (_, mut cut) = run("single_ca0.35_re50", 50.0, 0.35, 1, 0.0);
        for s in cut.series.values_mut() {
            let n = s.t.partition_point(|&t| t <= 13.0);
            s.t.truncate(n);
            s.v.truncate(n);
            s.step.truncate(n);
        }
        cut.metadata.insert("cells_per_diameter".into(), "64".into());
        let runs = vec![(pf, full), (PathBuf::from("grid64/single_ca0.35_re50.mcap"), cut)];
        let (rows, notes) = summarize(&runs);
        assert!(notes.is_empty(), "{notes:?}");
        let (coarse, fine) = (&rows[0], &rows[1]);
        let c = compare(&runs[0].1, coarse, &runs[1].1, fine, true).expect("the windows overlap");
        assert!((c.window_end - 3.0).abs() < 0.051, "{c:?}");
        assert!(c.v_dev_max < 1e-12 && c.d_a_max.abs() < 1e-12, "the same data: {c:?}");
        let dir = std::env::temp_dir().join(format!("cv_partial_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut out = Written::default();
        comparisons(&dir, &runs, &rows, &run_labels(&runs), &mut out).unwrap();
        let md = std::fs::read_to_string(dir.join("comparison.md")).unwrap();
        assert!(md.contains("(to t0 +3.0 only)"), "{md}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn study_figures_and_pair_table() {
        let mut runs = Vec::new();
        for re in [1.0, 50.0] {
            for ca in [0.15, 0.35] {
                runs.push(run(&format!("single_ca{ca}_re{re}"), re, ca, 1, 0.0));
            }
        }
        // the same single at a coarser grid, 1 % faster throughout
        let (_, mut coarse) = run("single_ca0.35_re50", 50.0, 0.35, 1, 0.0);
        coarse.metadata.insert("cells_per_diameter".into(), "16".into());
        if let Some(s) = coarse.series.get_mut(&names::capsule_series(0, capsule::SPEED)) {
            s.v.iter_mut().for_each(|v| *v *= 1.01);
        }
        runs.push((PathBuf::from("coarse/single_ca0.35_re50.mcap"), coarse));
        runs.push(run("pair_ca0.35_re50_d1", 50.0, 0.35, 2, 1.0));
        runs.push(run("pair_ca0.35_re50_d0.25", 50.0, 0.35, 2, 0.25));
        runs.push(run("train_ca0.35_re50_d1", 50.0, 0.35, 10, 1.0));
        let (rows, notes) = summarize(&runs);
        assert!(notes.is_empty(), "{notes:?}");
        assert_eq!(rows.len(), 5 + 4 + 10);
        let dir = std::env::temp_dir().join(format!("cv_figures_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let names = run_labels(&runs);
        let font = std::env::var("CAPSULE_VIEW_FONT").is_ok()
            || super::super::plots::FONT_CANDIDATES.iter().any(|p| Path::new(p).is_file());
        if !font {
            assert!(write_study_figures(&dir, &runs, &rows, &names).is_err());
            return;
        }
        let w = write_study_figures(&dir, &runs, &rows, &names).unwrap();
        for stem in [
            "velocity_re1",
            "velocity_re50",
            "area_re50",
            "sigma2_max_re1",
            "sigma2_mean_re50",
            "velocity_ca0.15",
            "area_ca0.35",
            "amax_re",
            "amax_ca",
            "vmin_re",
            "vmax_re",
            "interspacing_ca0.35_re50",
            "train_amax",
            "train_vmin",
            "gaps_train_ca0.35_re50_d1",
        ] {
            assert!(w.charts.iter().any(|c| c == stem), "{stem} not in {:?}", w.charts);
            assert!(dir.join(format!("{stem}.png")).is_file() && dir.join(format!("{stem}.csv")).is_file());
        }
        // the CSV of a per-Re chart: one curve per Ca, labelled by Ca, t − t0 within the window
        let labels = |stem: &str| -> Vec<String> {
            let csv = std::fs::read_to_string(dir.join(format!("{stem}.csv"))).unwrap();
            let l: std::collections::BTreeSet<String> =
                csv.lines().skip(1).map(|l| l.split(',').next().unwrap().to_string()).collect();
            l.into_iter().collect()
        };
        assert_eq!(labels("area_re1"), vec!["Ca = 0.15", "Ca = 0.35"]);
        // where one Ca was run at two resolutions, the run names tell the curves apart
        assert_eq!(
            labels("area_re50"),
            vec!["Ca = 0.15", "Ca = 0.35 · single_ca0.35_re50 · 16 cpd", "Ca = 0.35 · single_ca0.35_re50 · 32 cpd"]
        );
        // Amax against Re for Ca 0.35: the two singles' Amax (1 + 0.035)
        let csv = std::fs::read_to_string(dir.join("amax_re.csv")).unwrap();
        let pts: Vec<&str> = csv.lines().filter(|l| l.starts_with("Ca = 0.35 · 32 cpd,")).collect();
        assert_eq!(pts, vec!["Ca = 0.35 · 32 cpd,1.000000,1.035000", "Ca = 0.35 · 32 cpd,50.000000,1.035000"]);
        // the coarse run against the fine one: 1 % in V everywhere, none in the shape metrics
        let cmp = std::fs::read_to_string(dir.join("comparison.csv")).unwrap();
        let lines: Vec<&str> = cmp.lines().skip(1).collect();
        assert_eq!(lines.len(), 1, "{cmp}");
        let f: Vec<&str> = lines[0].split(',').collect();
        assert!(f[0].contains("16 cpd") && f[1].contains("32 cpd") && f[2] == "resolution", "{cmp}");
        let x = |i: usize| f[i].parse::<f64>().unwrap();
        assert!((x(4) - 0.01).abs() < 1e-6 && (x(5) - 0.01).abs() < 1e-6, "{cmp}");
        // same release, same clock: the deviation at equal t is the same 1 %
        assert!((x(6) - 0.01).abs() < 1e-6 && (x(7) - 0.01).abs() < 1e-6, "{cmp}");
        assert!(x(8).abs() < 1e-9 && (x(9) - 0.01).abs() < 1e-6 && x(10).abs() < 1e-9 && x(12).abs() < 1e-12, "{cmp}");
        // both logs cover the whole window [t0 − 5, t0 + 10]
        assert!((x(16) - 10.0).abs() < 0.051, "{cmp}");
        // the pair table: d0 descending, the leader's and the follower's Amax, normalised by the
        // single at the same Re and Ca
        let md = std::fs::read_to_string(dir.join("pairs.md")).unwrap();
        let lines: Vec<&str> = md.lines().skip(2).collect();
        assert_eq!(lines.len(), 2, "{md}");
        assert!(lines[0].starts_with("| 0.35 | 50 | 1 | 32 |") && lines[1].starts_with("| 0.35 | 50 | 0.25 |"), "{md}");
        let cells: Vec<&str> = lines[0].split('|').map(str::trim).collect();
        assert_eq!((cells[6], cells[7]), ("1.0350", "1.0385"), "{md}");
        // d = d0 + 0.01 t: its minimum at t = 0, and over the leader's window [t0 − 5, t0 + 10]
        // (t0 = 10) at t = 5
        assert_eq!((cells[12], cells[13], cells[17]), ("1.0000", "1.0500", "single"), "{md}");
        // the membrane gap: never within reach at d0 = 1, its logged minimum at d0 = 0.25
        let close: Vec<&str> = lines[1].split('|').map(str::trim).collect();
        assert_eq!((cells[16], close[16]), ("> 0.5", "0.4000"), "{md}");
        let csv = std::fs::read_to_string(dir.join("pairs.csv")).unwrap();
        assert_eq!(csv.lines().count(), 3);
        // the train's Amax by place rises along the train as built
        let csv = std::fs::read_to_string(dir.join("train_amax.csv")).unwrap();
        let a: Vec<f64> = csv.lines().skip(1).map(|l| l.rsplit(',').next().unwrap().parse().unwrap()).collect();
        assert_eq!(a.len(), 10);
        assert!(a.windows(2).all(|w| w[1] > w[0]), "{a:?}");
        // the train table: a row per place, the gap behind each capsule over that capsule's
        // window [t0 − 5, t0 + 10] (t0 = 10 + 2 (place − 1), d = d0 + 0.01 t), none behind the last
        let md = std::fs::read_to_string(dir.join("trains.md")).unwrap();
        let lines: Vec<Vec<&str>> = md.lines().skip(2).map(|l| l.split('|').map(str::trim).collect()).collect();
        assert_eq!(lines.len(), 10, "{md}");
        for (k, cells) in lines.iter().enumerate() {
            let amax = 1.0 + 0.035 * (1.0 + 0.1 * k as f64);
            assert!(cells[5].contains("train_ca0.35_re50_d1"), "{md}");
            assert_eq!((cells[6], cells[7]), ((k + 1).to_string().as_str(), format!("{amax:.4}").as_str()), "{md}");
            if k < 9 {
                let passage = 1.05 + 0.02 * k as f64;
                assert_eq!(
                    (cells[10], cells[11], cells[12], cells[13]),
                    ("1.0000", format!("{passage:.4}").as_str(), "1.5000", "1.5000"),
                    "{md}"
                );
            } else {
                assert_eq!((cells[10], cells[11], cells[12], cells[13]), ("—", "—", "—", "—"), "{md}");
            }
            assert_eq!(cells[14], if k < 9 { "> 0.5" } else { "—" }, "{md}");
            assert_eq!(cells[15], "single", "{md}");
        }
        assert_eq!(std::fs::read_to_string(dir.join("trains.csv")).unwrap().lines().count(), 11);
        // ten capsules, nine gaps
        let csv = std::fs::read_to_string(dir.join("gaps_train_ca0.35_re50_d1.csv")).unwrap();
        let gaps: std::collections::BTreeSet<&str> =
            csv.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
        assert_eq!(gaps.len(), 9);
        // the d0 = 1 train's membranes never came within reach: no membrane-gap chart
        assert!(!dir.join("membrane_gaps_train_ca0.35_re50_d1.csv").exists());
        std::fs::remove_dir_all(&dir).ok();
    }
}
