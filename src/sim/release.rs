//! The release protocol (corner scene, `[release]`, SPEC.md "Several capsules").
//!
//! Capsule 0 starts as a stress-free sphere at the release point (x, y, z) = (0, −W/2 − Dc, 0)
//! at t = 0. After every step: a capsule whose leading node is within one initial diameter (2a)
//! of the outlet plane is removed (its id is not reused); while fewer than `count` capsules have
//! been released, the next one is released at the same point as soon as the volume centroid of
//! the last one released has moved `2(1 + d0)` from it. Capsule ids count releases (0, 1, …).
//! The run ends when the last capsule has been removed ([`StopReason::AllExited`]) or at t_end.
//! The step of a release is always an output step, so each capsule's first logged sample is
//! its release state. With `release.prerelax`, capsule 0 and the flow around it come from a
//! periodic duct run instead ([`super::prerelax`]).
//!

use super::Simulation;
use crate::capsule::{Capsule, CapsuleParams};
use crate::case::{Case, ReleaseSpec};
use crate::error::{Error, Result};
use crate::fluid::Fluid;

/// State of the release protocol.
pub(super) struct Release {
    spec: ReleaseSpec,
    params: CapsuleParams,
    /// Capsules released so far (= the next id).
    pub(super) released: usize,
    /// x of the outlet plane.
    outlet_x: f64,
}

/// Distance (a) before the outlet plane at which a capsule's leading node gets it removed: one
/// initial diameter (SPEC.md).
pub const OUTLET_REMOVAL: f64 = 2.0;

/// The release protocol of a case, `released` capsules out.
pub(super) fn release_protocol(case: &Case, fluid: &Fluid, released: usize) -> Result<Option<Release>> {
    let (Some(c), Some(r)) = (&case.capsule, &case.release) else { return Ok(None) };
    let g = &fluid.geo;
    let x1 = g.rows.iter().filter(|r| r.outlet).map(|r| r.x1).max().unwrap_or(0);
    Ok(Some(Release {
        spec: r.clone(),
        params: c.params(&case.numerics)?,
        released,
        outlet_x: g.origin[0] + x1 as f64 * g.h,
    }))
}

impl Simulation {
    /// Stage 7: the release protocol (module docs); removed ids are kept for the observers.
    pub(super) fn release_and_remove(&mut self) -> Result<()> {
        let Some(rel) = self.release.as_mut() else { return Ok(()) };
        let limit = rel.outlet_x - OUTLET_REMOVAL;
        let t = self.fluid.time;
        let (removed, exits) = (&mut self.removed, &mut self.exits);
        self.capsules.retain(|c| {
            let lead = c.x.iter().map(|p| p.x).fold(f64::NEG_INFINITY, f64::max);
            let keep = lead < limit;
            if !keep {
                removed.push(c.id);
                exits.push((c.id, t));
            }
            keep
        });
        if rel.released < rel.spec.count {
            let p0 = rel.spec.centre();
            let p0 = nalgebra::Vector3::new(p0[0], p0[1], p0[2]);
            let last = self.capsules.iter().find(|c| c.id == rel.released - 1);
            // the last one released has left (or travelled far enough): release the next one
            let due = last.is_none_or(|c| (c.moments().0 - p0).norm() >= rel.spec.release_travel());
            if due {
                let mut cap = Capsule::sphere(rel.released, rel.params.clone(), p0, &self.fluid)?;
                cap.interpolate(&self.fluid)?;
                let at = |e: Error| e.at(self.fluid.steps, self.fluid.time);
                cap.compute_forces().map_err(at)?;
                cap.add_mesh_mobility().map_err(at)?;
                self.capsules.push(cap);
                rel.released += 1;
            }
        }
        Ok(())
    }

    /// Whether the release protocol is complete: every capsule released and removed.
    pub fn all_exited(&self) -> bool {
        self.release.as_ref().is_some_and(|r| r.released == r.spec.count) && self.capsules.is_empty()
    }
}
