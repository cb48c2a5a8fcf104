//! The run log's metadata: one `capsule-view` record with the case and its parameters (written
//! at the start, so a log cut short still has it), and one `capsule-view profile` record with
//! the stage times (written at the end). Every key is a [`Key`]; the writer ([`run_metadata`],
//! [`mark_resumed`], [`profile_record`]) and the readers ([`Log::meta`], [`Log::meta_as`]) go
//! through the same names, which docs/recording.md lists.

use super::Log;
use crate::case::Case;
use std::collections::BTreeMap;
use std::path::Path;
use std::str::FromStr;

/// Name of the metadata record with the case and its parameters.
pub const RUN_RECORD: &str = "capsule-view";
/// Name of the metadata record with the stage profile (`<stage>_seconds`, [`PROFILE_STEPS`]).
pub const PROFILE_RECORD: &str = "capsule-view profile";
/// Key of the step count in the profile record.
pub const PROFILE_STEPS: &str = "steps";

/// A key of the [`RUN_RECORD`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Key {
    Case,
    Re,
    CellsPerDiameter,
    CellsAcross,
    Geometry,
    MirrorZ,
    TimeUnit,
    Version,
    Ca,
    MeshLevel,
    Bending,
    Kappa0,
    ForceArea,
    BendingStencil,
    BendingOperator,
    MeshMobility,
    VolumeCorrection,
    Cfl,
    DtMax,
    SpectralCfl,
    InletLength,
    OutletLength,
    Length,
    Gap,
    Width,
    ReleaseDistance,
    ReleaseCount,
    MembraneGapReach,
    ReleaseSpacing,
    ReleasePrerelax,
    ReleasePrerelaxLength,
    ResumedFrom,
    ResumedAtStep,
}

/// The geometry's optional lengths, in the order the case lists them.
pub const GEOMETRY_LENGTHS: [Key; 5] = [Key::InletLength, Key::OutletLength, Key::Length, Key::Gap, Key::Width];

impl Key {
    /// The key as the record spells it.
    pub const fn name(self) -> &'static str {
        match self {
            Key::Case => "case",
            Key::Re => "re",
            Key::CellsPerDiameter => "cells_per_diameter",
            Key::CellsAcross => "cells_across",
            Key::Geometry => "geometry",
            Key::MirrorZ => "mirror_z",
            Key::TimeUnit => "time_unit",
            Key::Version => "version",
            Key::Ca => "ca",
            Key::MeshLevel => "mesh_level",
            Key::Bending => "bending",
            Key::Kappa0 => "kappa0",
            Key::ForceArea => "force_area",
            Key::BendingStencil => "bending_stencil",
            Key::BendingOperator => "bending_operator",
            Key::MeshMobility => "mesh_mobility",
            Key::VolumeCorrection => "volume_correction",
            Key::Cfl => "cfl",
            Key::DtMax => "dt_max",
            Key::SpectralCfl => "spectral_cfl",
            Key::InletLength => "inlet_length",
            Key::OutletLength => "outlet_length",
            Key::Length => "length",
            Key::Gap => "gap",
            Key::Width => "width",
            Key::ReleaseDistance => "release_distance",
            Key::ReleaseCount => "release_count",
            Key::MembraneGapReach => "membrane_gap_reach",
            Key::ReleaseSpacing => "release_spacing",
            Key::ReleasePrerelax => "release_prerelax",
            Key::ReleasePrerelaxLength => "release_prerelax_length",
            Key::ResumedFrom => "resumed_from",
            Key::ResumedAtStep => "resumed_at_step",
        }
    }
}

/// The metadata record being built.
struct Record(BTreeMap<String, String>);

impl Record {
    fn put(&mut self, k: Key, v: impl ToString) {
        self.0.insert(k.name().to_string(), v.to_string());
    }
}

/// The [`RUN_RECORD`] of a run of `case` on a grid `n_across` cells across the duct (`report`
/// matches runs by these parameters).
pub fn run_metadata(case: &Case, n_across: usize) -> BTreeMap<String, String> {
    let mut m = Record(BTreeMap::new());
    m.put(Key::Case, &case.name);
    m.put(Key::Re, case.physics.re);
    m.put(Key::CellsPerDiameter, case.numerics.cells_per_diameter);
    m.put(Key::CellsAcross, n_across);
    m.put(Key::Geometry, format!("{:?}", case.geometry.kind).to_lowercase());
    m.put(Key::MirrorZ, case.geometry.mirror_z);
    m.put(Key::TimeUnit, "a/U0 (message time 1 s = 1 a/U0)");
    m.put(Key::Version, env!("CARGO_PKG_VERSION"));
    if let Some(c) = &case.capsule {
        m.put(Key::Ca, c.ca);
        m.put(Key::MeshLevel, c.mesh_level);
        m.put(Key::Bending, c.bending);
        m.put(Key::Kappa0, c.kappa0);
        m.put(Key::ForceArea, c.force_area.name());
        m.put(Key::BendingStencil, c.bending_stencil.name());
        m.put(Key::BendingOperator, c.bending_operator.name());
        m.put(Key::MeshMobility, case.numerics.mesh_mobility);
        m.put(Key::VolumeCorrection, case.numerics.volume_correction);
    }
    let n = &case.numerics;
    m.put(Key::Cfl, n.cfl);
    m.put(Key::DtMax, n.dt_max);
    m.put(Key::SpectralCfl, n.spectral_cfl);
    let g = &case.geometry;
    for (k, v) in GEOMETRY_LENGTHS.into_iter().zip([g.inlet_length, g.outlet_length, g.length, g.gap, g.width]) {
        if let Some(v) = v {
            m.put(k, v);
        }
    }
    if let Some(r) = &case.release {
        m.put(Key::ReleaseDistance, r.distance);
        m.put(Key::ReleaseCount, r.count);
        if r.count > 1 {
            // pair/<i>/gap is logged only below this: its absence then means "never closer"
            m.put(Key::MembraneGapReach, crate::diagnostics::MEMBRANE_GAP_REACH);
        }
        if let Some(d) = r.spacing {
            m.put(Key::ReleaseSpacing, d);
        }
        if let Some(t) = r.prerelax {
            m.put(Key::ReleasePrerelax, t);
            m.put(Key::ReleasePrerelaxLength, r.prerelax_length);
        }
    }
    m.0
}

/// Marks a run record as resumed from the checkpoint `from` at `step`.
pub fn mark_resumed(meta: &mut BTreeMap<String, String>, from: &Path, step: u64) {
    meta.insert(Key::ResumedFrom.name().into(), from.display().to_string());
    meta.insert(Key::ResumedAtStep.name().into(), step.to_string());
}

/// The [`PROFILE_RECORD`]: each stage's wall time (`<stage, spaces as _>_seconds`) and the step
/// count.
pub fn profile_record(stages: &[(&str, f64)], steps: u64) -> BTreeMap<String, String> {
    let mut meta: BTreeMap<String, String> =
        stages.iter().map(|(k, v)| (format!("{}_seconds", k.replace(' ', "_")), format!("{v:.6}"))).collect();
    meta.insert(PROFILE_STEPS.into(), steps.to_string());
    meta
}

impl Log {
    /// A metadata entry as written.
    pub fn meta(&self, k: Key) -> Option<&str> {
        self.metadata.get(k.name()).map(String::as_str)
    }

    /// A metadata entry parsed (`None` when absent or unparsable).
    pub fn meta_as<T: FromStr>(&self, k: Key) -> Option<T> {
        self.meta(k).and_then(|v| v.parse().ok())
    }

    /// The elastic force weighting of the run ("reference" for logs that predate the key, whose
    /// runs used it).
    pub fn force_area(&self) -> String {
        self.meta(Key::ForceArea).unwrap_or("reference").to_string()
    }
}
