//! MCAP log → Rerun recording (`capsule-view replay`): offline inspection of a run without
//! rerunning it.
//!
//! What the log holds becomes what the live recording shows of it: every scalar series under
//! the same entity path (one chunk per series, styled with its unit and meaning, one colour per
//! capsule), the passage metrics marked on V and A ([`super::rerun_sink::mark_passage`]), each
//! capsule's centroid track and labelled centroid at its mesh-frame times, its mid-plane section
//! (`outline_z0`) as line segments on z = 0, the walls rebuilt from the geometry in the
//! metadata, and the default layout. Membrane meshes and flow slices are not in the log.

use super::entities;
use super::rerun_sink::{self, capsule_color, rr, step_at, style_series, Display, Target, Track};
use crate::analysis::passage::passage;
use crate::case::Case;
use crate::diagnostics::SliceFields;
use crate::error::{Error, Result};
use crate::log::meta::{Key, GEOMETRY_LENGTHS};
use crate::log::names::{self, capsule};
use crate::log::{Log, Series};
use rerun::RecordingStream;
use std::time::Duration;

/// What a replay wrote.
#[derive(Debug, Default)]
pub struct ReplayStats {
    pub series: usize,
    pub samples: usize,
    pub outline_frames: usize,
    pub passages: usize,
    /// Capsules without a passage, walls that could not be rebuilt, …
    pub notes: Vec<String>,
}

/// The case geometry described by the metadata (for the walls), if the log has enough of it.
fn geometry_case(log: &Log) -> Result<Case> {
    let get = |k: Key| log.meta(k).ok_or_else(|| Error::Mcap(format!("metadata has no {:?}", k.name())));
    let mut geo =
        format!("kind = \"{}\"\nmirror_z = {}\n", get(Key::Geometry)?, log.meta(Key::MirrorZ).unwrap_or("false"));
    for k in GEOMETRY_LENGTHS {
        if let Some(v) = log.meta(k) {
            geo += &format!("{} = {v}\n", k.name());
        }
    }
    let text = format!(
        "name = \"replay\"\n[physics]\nre = {}\n[geometry]\n{geo}[numerics]\ncells_per_diameter = {}\n[stop]\nt_end = 1.0\n",
        get(Key::Re)?,
        get(Key::CellsPerDiameter)?
    );
    Case::parse(&text, "MCAP metadata")
}

/// Send one series as columns (blocks of at most 4096 samples).
fn send_series(rec: &RecordingStream, name: &str, s: &Series) -> Result<()> {
    const BLOCK: usize = 4096;
    for start in (0..s.v.len()).step_by(BLOCK) {
        let end = (start + BLOCK).min(s.v.len());
        let times = [
            rerun::TimeColumn::new_sequence(entities::TIMELINE_STEP, s.step[start..end].iter().map(|&k| k as i64)),
            rerun::TimeColumn::new_duration_secs(entities::TIMELINE_SIM, s.t[start..end].iter().copied()),
        ];
        let cols = rerun::Scalars::new(s.v[start..end].iter().copied()).columns_of_unit_batches().map_err(rr)?;
        rec.send_columns(name, times, cols).map_err(rr)?;
    }
    Ok(())
}

/// Replay `log` into a recording at `target`, its layout opening on the tabs `open_tabs` names
/// ([`rerun_sink::check_open_tabs`]).
pub fn to_rerun(log: &Log, target: &Target, open_tabs: &[String]) -> Result<ReplayStats> {
    let ids = log.capsule_ids();
    let display = Display {
        speed_range: [0.0, 2.2],
        sigma2_range: [0.0, 1.0],
        pressure_range: None,
        vorticity_range: None,
        slices: SliceFields::default(),
        arrow_spacing: 0.0,
        normals: false,
        capsules: ids.last().map_or(0, |&i| i + 1),
        open_tabs: open_tabs.to_vec(),
    };
    rerun_sink::check_open_tabs(&display)?;
    let case = log.meta(Key::Case).unwrap_or("log");
    let (rec, live) = rerun_sink::open_stream(target, &format!("{case}.replay"), rerun_sink::blueprint(&display))?;
    let mut stats = ReplayStats::default();
    let mut text = format!("# {case} (replayed from its MCAP log)\n\n| metadata | value |\n|---|---|\n");
    for (k, v) in &log.metadata {
        text += &format!("| {k} | {v} |\n");
    }
    if log.truncated {
        text += "\nThe log was cut short (a run still writing or stopped): everything before the cut.\n";
    }
    text += "\nMembrane meshes and flow slices are only in the run's .rrd; this recording has the series, \
             the centroid tracks and the membranes' sections by z = 0.";
    rec.log_static(entities::CASE_TEXT, &rerun::TextDocument::from_markdown(text)).map_err(rr)?;
    match geometry_case(log) {
        Ok(c) => rerun_sink::log_walls(&rec, &c.geometry())?,
        Err(e) => stats.notes.push(format!("no walls: {e}")),
    }
    // series
    for (name, s) in &log.series {
        let (unit, what) = names::describe(name);
        let color = if names::is_per_capsule(name) { names::owner(name).map(capsule_color) } else { None };
        style_series(&rec, name, unit, what, color)?;
        send_series(&rec, name, s)?;
        stats.series += 1;
        stats.samples += s.v.len();
    }
    // the last time of the log: capsules whose series end before it were removed
    let t_last = log.series.values().filter_map(|s| s.t.last().copied()).fold(f64::NEG_INFINITY, f64::max);
    for &id in &ids {
        rerun_sink::style_markers(&rec, id)?;
        let outline = log.arrays.get(&names::capsule_series(id, names::OUTLINE_SERIES.0));
        let get = |q: &str| log.get(&names::capsule_series(id, q));
        let (cx, cy, cz) = (get(capsule::CENTROID_X)?, get(capsule::CENTROID_Y)?, get(capsule::CENTROID_Z)?);
        // frame times: the outline messages (mesh frames), else every 0.25 a/U0 of the series
        let frames: Vec<f64> = match outline {
            Some(o) if !o.is_empty() => o.iter().map(|(t, _)| *t).collect(),
            _ => {
                let mut f = Vec::new();
                for &t in &cx.t {
                    if f.last().is_none_or(|&l: &f64| t >= l + 0.25) {
                        f.push(t);
                    }
                }
                f
            }
        };
        let mut track = Track::default();
        for (k, &t) in frames.iter().enumerate() {
            let at = |s: &Series| crate::analysis::passage::value_at(s, t);
            let (Some(x), Some(y), Some(z)) = (at(cx), at(cy), at(cz)) else { continue };
            rec.set_time_sequence(entities::TIMELINE_STEP, step_at(cx, t));
            rec.set_duration_secs(entities::TIMELINE_SIM, t);
            let c = [x as f32, y as f32, z as f32];
            rec.log(
                entities::capsule_centroid(id),
                &rerun::Points3D::new([c])
                    .with_radii([0.06])
                    .with_labels([format!("{id}")])
                    .with_colors([capsule_color(id)]),
            )
            .map_err(rr)?;
            track.push(&rec, id, c)?;
            if let Some((_, v)) = outline.and_then(|o| o.get(k)) {
                let segs: Vec<[[f32; 3]; 2]> = v
                    .chunks_exact(4)
                    .map(|q| [[q[0] as f32, q[1] as f32, 0.0], [q[2] as f32, q[3] as f32, 0.0]])
                    .collect();
                rec.log(
                    entities::capsule_outline(id),
                    &rerun::LineStrips3D::new(segs).with_radii([0.015]).with_colors([capsule_color(id)]),
                )
                .map_err(rr)?;
                stats.outline_frames += 1;
            }
        }
        if let Some(&t_end) = cx.t.last() {
            if t_end < t_last - 1e-12 {
                // removed at the outlet: gone from the next sample of the log on
                let next = log
                    .series
                    .values()
                    .filter_map(|s| {
                        let i = s.t.partition_point(|&x| x <= t_end);
                        Some((*s.t.get(i)?, *s.step.get(i)?))
                    })
                    .fold((t_last, u32::MAX), |a, b| if b.0 < a.0 { b } else { a });
                rec.set_duration_secs(entities::TIMELINE_SIM, next.0);
                if next.1 != u32::MAX {
                    rec.set_time_sequence(entities::TIMELINE_STEP, next.1 as i64);
                }
                rec.log(entities::capsule_root(id), &rerun::Clear::recursive()).map_err(rr)?;
            }
        }
        match passage(log, id, None) {
            Ok(p) => {
                rerun_sink::mark_passage(&rec, log, &p)?;
                stats.passages += 1;
            }
            Err(e) => stats.notes.push(format!("no passage metrics: {e}")),
        }
    }
    let r = rec.flush_with_timeout(Duration::from_secs(if live { 10 } else { 600 }));
    drop(rec);
    r.map_err(|e| Error::Record(format!("flushing the replayed recording: {e}")))?;
    Ok(stats)
}
