//! Pre-relaxed release (corner scene, `release.prerelax = T`): the capsule and the flow around
//! it come from a short periodic straight-duct run instead of a sphere in the undisturbed flow.
//!
//! 1. A periodic duct of length L (`release.prerelax_length`, default 12 a) with the same
//!    cross-section, grid, Re, capsule and numerics (and mirror plane) runs for T a/U0 from a
//!    sphere at (0, L/2, 0) in the developed flow.
//! 2. The capsule is moved rigidly along the axis by `s`, the whole number of cells closest to
//!    `y_r − y_d` (y_r the release centroid, y_d the duct capsule's volume centroid): it lands
//!    within h/2 of the release point, and every face of the duct grid lands on a face of the
//!    corner grid. Its shape, reference state and V0 are kept.
//! 3. The corner's initial flow takes the duct's velocity over the window `|y − (y_d + s)| < L/2`
//!    (one whole period of the duct, `u_corner(x) = u_duct(x − s)` with the periodic wrap), the
//!    developed arm profiles elsewhere, and is projected onto divergence-free fields (p = 0).
//!
//! The primary arm's flow far from the capsule is the developed profile in both scenes, so the
//! window's edges carry only the capsule's far-field disturbance at L/2.

use super::observe::{Observer, Wants};
use super::Simulation;
use crate::capsule::Capsule;
use crate::case::{Case, GeometryKind, GeometrySpec, ReleaseSpec};
use crate::error::{Error, Result};
use crate::fluid::grid::Var;
use crate::fluid::{slot_position, Fluid};
use nalgebra::Vector3;

/// The periodic duct case that pre-relaxes the capsule of corner case `case`
/// (`release.prerelax` gives its duration).
pub fn duct_case(case: &Case) -> Result<Case> {
    let (r, t) = spec(case)?;
    let mut d = case.clone();
    let len = r.prerelax_length;
    d.name = format!("{}_prerelax", case.name);
    d.geometry = GeometrySpec {
        kind: GeometryKind::Duct,
        length: Some(len),
        inlet_length: None,
        outlet_length: None,
        gap: None,
        width: None,
        mirror_z: case.geometry.mirror_z,
    };
    d.release = None;
    let cap = d.capsule.as_mut().ok_or_else(|| Error::case("capsule", "missing", "a [capsule] section"))?;
    cap.position = Some([0.0, 0.5 * len, 0.0]);
    d.stop.t_end = t;
    d.stop.steady_tol = None;
    d.validate()?;
    Ok(d)
}

/// An observer that keeps nothing (the duct run's outputs are not part of the recording).
/// An observer that keeps nothing (the runs behind a run: pre-relaxation, the base flow).
pub(super) struct Discard;

impl Observer for Discard {
    fn wants(&self) -> Wants {
        Wants::default()
    }
    fn scalars(&mut self, _: u64, _: f64, _: &crate::diagnostics::FluidScalars) -> Result<()> {
        Ok(())
    }
}

/// The release section and the pre-relaxation time of a case that asks for one.
fn spec(case: &Case) -> Result<(&ReleaseSpec, f64)> {
    case.release
        .as_ref()
        .and_then(|r| r.prerelax.map(|t| (r, t)))
        .ok_or_else(|| Error::case("release.prerelax", "missing", "a time in a/U0 (pre-relaxed release)"))
}

/// Run the duct of [`duct_case`]; `progress` sees its steps.
pub fn relax(case: &Case, progress: &mut dyn FnMut(&super::Progress)) -> Result<Simulation> {
    let d = duct_case(case)?;
    let mut sim = Simulation::from_case(&d)?;
    sim.run(&mut Discard, progress)?;
    Ok(sim)
}

/// The duct's velocity component `a` at physical position `p` (a face position of the same
/// grid, periodic in y); `None` where no face of the duct grid lies there.
fn duct_value(duct: &Fluid, a: usize, p: [f64; 3]) -> Option<f64> {
    let var = [Var::U, Var::V, Var::W][a];
    let l = duct.layout(var);
    let g = &duct.geo;
    let idx = |d: usize| -> Option<i64> {
        let off = if var.node_dir() == Some(d) { 0.0 } else { 0.5 };
        let t = (p[d] - g.origin[d]) / g.h - off;
        let r = t.round();
        ((t - r).abs() < 1e-6).then_some(r as i64)
    };
    let (i, j, k) = (idx(0)?, idx(1)?, idx(2)?);
    let c = l.col_at(i32::try_from(i).ok()?, i32::try_from(j).ok()?)?;
    let k = usize::try_from(k).ok().filter(|&k| k < l.nzv)?;
    debug_assert!({
        let q = slot_position(g, l, c, k);
        (q[0] - p[0]).abs() < 1e-9 && (q[2] - p[2]).abs() < 1e-9
    });
    Some(duct.vel[a][l.base(c) + k])
}

/// Velocity of the corner's initial flow at a face position: the duct's over the window around
/// the shifted capsule, `base` elsewhere.
fn window_velocity<'a>(
    duct: &'a Fluid,
    centre_y: f64,
    shift: f64,
    len: f64,
    base: &'a dyn Fn(usize, [f64; 3]) -> f64,
) -> impl Fn(usize, [f64; 3]) -> f64 + 'a {
    let ly = duct.geo.ny() as f64 * duct.geo.h;
    move |a, p| {
        let rel = p[1] - (centre_y + shift);
        if rel.abs() < 0.5 * len {
            let yd = (p[1] - shift - duct.geo.origin[1]).rem_euclid(ly) + duct.geo.origin[1];
            if let Some(v) = duct_value(duct, a, [p[0], yd, p[2]]) {
                return v;
            }
        }
        base(a, p)
    }
}

/// Steps 2 and 3: the corner's initial flow `corner` from `base` with the relaxed `duct`'s
/// flow over the window around the release point of `r`, and the duct's capsule moved there as
/// capsule 0.
pub fn insert(
    duct: &mut Simulation,
    r: &ReleaseSpec,
    corner: &mut Fluid,
    base: &dyn Fn(usize, [f64; 3]) -> f64,
) -> Result<Capsule> {
    if duct.capsules.is_empty() {
        return Err(Error::Geometry("pre-relaxation lost its capsule".into()));
    }
    let mut cap = duct.capsules.remove(0);
    // the whole-cell shift that brings the centroid nearest to the release point
    let centroid_y = cap.scalars()?.centroid[1];
    let h = duct.fluid.geo.h;
    let shift = ((r.centre()[1] - centroid_y) / h).round() * h;
    corner.set_velocity(window_velocity(&duct.fluid, centroid_y, shift, r.prerelax_length, base));
    cap.transplant(0, Vector3::new(0.0, shift, 0.0), corner)?;
    Ok(cap)
}
