//! Sinks: Rerun (file or live viewer), MCAP (scalar log), memory (tests).
//!
//! `record` reads `diagnostics` only, never solver internals. It implements the time loop's
//! output interface ([`crate::sim::observe`]): outputs depend on the simulation, never the
//! other way round. Its Rerun-only entity paths are in [`entities`]; the series and topic names in
//! [`crate::log::names`].

pub mod entities;
pub mod from_log;
pub mod rerun_sink;
pub mod values;

use crate::diagnostics::{CapsuleScalars, FluidScalars, MidPlane};
use crate::error::Result;
use crate::fluid::grid::Geometry;
use crate::log::{names, McapSink};
use crate::sim::observe::{MeshFrame, Observer, SimState, SimStateView, Wants};
use rerun_sink::RerunSink;

/// The set of sinks of one run.
#[derive(Default)]
pub struct Recorders {
    pub rerun: Option<RerunSink>,
    pub mcap: Option<McapSink>,
    /// Scalars kept in memory (tests, summaries).
    pub memory: Option<Vec<(u64, f64, FluidScalars)>>,
    /// Capsule scalars kept in memory (tests, summaries).
    pub capsule_memory: Option<Vec<(u64, f64, Vec<CapsuleScalars>)>>,
    /// Where checkpoints go (the sinks are flushed first, so the recordings on disk reach at
    /// least the checkpoint's step).
    pub checkpoint: Option<CheckpointTarget>,
    /// Checkpoints kept in memory (tests).
    pub checkpoint_memory: Option<Vec<SimState>>,
    /// Flush the MCAP log and the Rerun file at least this often (wall time), so that a hard
    /// kill loses at most this much of the recordings (none: only at checkpoints and the end).
    pub flush_every: Option<std::time::Duration>,
    /// When the files were last flushed (set by [`Recorders::flush`]).
    pub last_flush: Option<std::time::Instant>,
}

/// The checkpoint file of a run and what goes into it beside the state.
pub struct CheckpointTarget {
    pub path: std::path::PathBuf,
    pub case: crate::case::Case,
    /// Checkpoints written so far.
    pub written: usize,
}

impl Recorders {
    /// Write the static content (walls, case text).
    pub fn begin(&mut self, geo: &Geometry, case_text: &str, walls: bool) -> Result<()> {
        if let Some(r) = self.rerun.as_mut() {
            r.begin(geo, case_text, walls)?;
        }
        Ok(())
    }

    /// Write everything recorded so far to the files (the MCAP chunk in progress, the Rerun
    /// buffers).
    pub fn flush(&mut self) -> Result<()> {
        if let Some(m) = self.mcap.as_mut() {
            m.flush()?;
        }
        if let Some(r) = self.rerun.as_mut() {
            r.flush()?;
        }
        self.last_flush = Some(std::time::Instant::now());
        Ok(())
    }

    /// Flush and close every sink; returns the warnings of sinks that could not finish cleanly
    /// (a live viewer that was not reachable) — the MCAP error, if any, is returned as an error.
    pub fn finish(&mut self) -> Result<Vec<String>> {
        let mut warnings = Vec::new();
        if let Some(r) = self.rerun.take() {
            if let Err(e) = r.finish() {
                warnings.push(e.to_string());
            }
        }
        if let Some(m) = self.mcap.as_mut() {
            m.finish()?;
        }
        Ok(warnings)
    }
}

impl Observer for Recorders {
    fn wants(&self) -> Wants {
        let rerun = self.rerun.as_ref().map(RerunSink::wants).unwrap_or_default();
        Wants {
            scalars: self.rerun.is_some()
                || self.mcap.is_some()
                || self.memory.is_some()
                || self.capsule_memory.is_some(),
            // the MCAP keeps the mid-plane outline of each mesh frame
            outlines: self.mcap.is_some(),
            ..rerun
        }
    }

    fn scalars(&mut self, step: u64, t: f64, s: &FluidScalars) -> Result<()> {
        let values = values::fluid_values(s);
        if let Some(m) = self.mcap.as_mut() {
            for ((name, _, _), v) in names::FLUID_SERIES.iter().zip(values.iter()) {
                m.write(name, step, t, *v)?;
            }
        }
        if let Some(r) = self.rerun.as_mut() {
            r.scalars(step, t, &values)?;
        }
        if let Some(mem) = self.memory.as_mut() {
            mem.push((step, t, *s));
        }
        if let Some(every) = self.flush_every {
            let last = *self.last_flush.get_or_insert_with(std::time::Instant::now);
            if last.elapsed() >= every {
                self.flush()?;
            }
        }
        Ok(())
    }

    fn slice(&mut self, step: u64, t: f64, plane: &MidPlane) -> Result<()> {
        if let Some(r) = self.rerun.as_mut() {
            r.slice(step, t, plane)?;
        }
        Ok(())
    }

    fn capsules(
        &mut self,
        step: u64,
        t: f64,
        s: &[CapsuleScalars],
        membrane: [f64; 5],
        pairs: &[crate::diagnostics::PairScalars],
    ) -> Result<()> {
        if let Some(m) = self.mcap.as_mut() {
            for ((name, _, _), v) in names::MEMBRANE_SOLVER_SERIES.iter().zip(membrane.iter()) {
                m.write(name, step, t, *v)?;
            }
            for c in s {
                for ((suffix, _, _), v) in names::CAPSULE_SERIES.iter().zip(values::capsule_values(c).iter()) {
                    m.write(&names::capsule_series(c.id, suffix), step, t, *v)?;
                }
            }
            for p in pairs {
                m.write(&names::pair_series(p.i), step, t, p.d)?;
                if let Some(g) = p.gap {
                    m.write(&names::pair_gap_series(p.i), step, t, g)?;
                }
            }
        }
        if let Some(r) = self.rerun.as_mut() {
            r.capsules(step, t, s, membrane, pairs)?;
        }
        if let Some(mem) = self.capsule_memory.as_mut() {
            mem.push((step, t, s.to_vec()));
        }
        Ok(())
    }

    fn capsule_removed(&mut self, step: u64, t: f64, id: usize) -> Result<()> {
        if let Some(r) = self.rerun.as_mut() {
            r.capsule_removed(step, t, id)?;
        }
        Ok(())
    }

    fn checkpoint(&mut self, state: &SimStateView<'_>) -> Result<()> {
        if let Some(mem) = self.checkpoint_memory.as_mut() {
            mem.push(state.to_state());
        }
        if self.checkpoint.is_none() {
            return Ok(());
        }
        self.flush()?;
        let Some(target) = self.checkpoint.as_mut() else { return Ok(()) };
        let mcap = self.mcap.as_ref().map(|m| m.path());
        crate::checkpoint::write(&target.case, mcap, state, &target.path)?;
        target.written += 1;
        Ok(())
    }

    fn mesh(&mut self, step: u64, t: f64, frame: &MeshFrame<'_>) -> Result<()> {
        if let Some(m) = self.mcap.as_mut() {
            let flat: Vec<f64> = frame.outline.iter().flatten().copied().collect();
            m.write_values(&names::capsule_series(frame.id, names::OUTLINE_SERIES.0), step, t, &flat)?;
        }
        if let Some(r) = self.rerun.as_mut() {
            r.mesh(step, t, frame)?;
        }
        Ok(())
    }

    fn window(&mut self, step: u64, t: f64, boxes: &[[[f64; 3]; 2]]) -> Result<()> {
        if let Some(r) = self.rerun.as_mut() {
            r.window(step, t, boxes)?;
        }
        Ok(())
    }
}
