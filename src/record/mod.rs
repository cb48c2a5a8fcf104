//! Sinks: Rerun (file or live viewer), MCAP (scalar log), memory (tests).
//!
//! `record` reads `diagnostics` only, never solver internals. Entity paths and topics are all
//! in [`paths`].

pub mod mcap_sink;
pub mod paths;
pub mod rerun_sink;

use crate::diagnostics::FluidScalars;
use crate::error::Result;
use crate::fluid::grid::Geometry;
use mcap_sink::McapSink;
use rerun_sink::RerunSink;

/// What the time loop hands to its outputs.
pub trait Observer {
    /// Whether any sink takes mid-plane slices (none are assembled otherwise).
    fn wants_slices(&self) -> bool;
    fn scalars(&mut self, step: u64, t: f64, s: &FluidScalars) -> Result<()>;
    fn slice(&mut self, step: u64, t: f64, width: usize, height: usize, data: &[f32]) -> Result<()>;
}

/// The set of sinks of one run.
pub struct Recorders {
    pub rerun: Option<RerunSink>,
    pub mcap: Option<McapSink>,
    /// Scalars kept in memory (tests, summaries).
    pub memory: Option<Vec<(u64, f64, FluidScalars)>>,
    pub speed_range: [f64; 2],
}

impl Recorders {
    /// Write the static content (walls, case text, legends).
    pub fn begin(&mut self, geo: &Geometry, case_text: &str, walls: bool) -> Result<()> {
        if let Some(r) = self.rerun.as_mut() {
            r.begin(geo, case_text, self.speed_range, walls)?;
        }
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
    fn wants_slices(&self) -> bool {
        self.rerun.is_some()
    }

    fn scalars(&mut self, step: u64, t: f64, s: &FluidScalars) -> Result<()> {
        let values = paths::fluid_values(s);
        if let Some(m) = self.mcap.as_mut() {
            for ((name, _, _), v) in paths::FLUID_SERIES.iter().zip(values.iter()) {
                m.write(name, step, t, *v)?;
            }
        }
        if let Some(r) = self.rerun.as_mut() {
            r.scalars(step, t, &values)?;
        }
        if let Some(mem) = self.memory.as_mut() {
            mem.push((step, t, *s));
        }
        Ok(())
    }

    fn slice(&mut self, step: u64, t: f64, width: usize, height: usize, data: &[f32]) -> Result<()> {
        if let Some(r) = self.rerun.as_mut() {
            r.slice(step, t, width, height, data, self.speed_range)?;
        }
        Ok(())
    }
}
