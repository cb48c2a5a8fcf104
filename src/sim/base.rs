//! The base flow: the steady flow of a case's domain without capsules, the start of
//! `numerics.initial = "steady"` and what holds the cells outside a fine window
//! ([`crate::fluid::window`]).
//!
//! It is the case itself, emptied: no capsule, no release, the developed duct profile in each
//! arm as the start, run at the case's step policy until `max|∂u/∂t| < window.base_tol`. Only
//! what shapes the flow is kept ([`base_case`]): the geometry, the Reynolds number, the grid
//! and the fluid's numerics and solvers; every other setting takes its default, so that all
//! cases of one Re and grid share one base flow (and one cached file, in the CLI).
//!
//! `numerics.window.base_cells_per_diameter` computes it on a grid coarser by 2 or 3 instead,
//! and interpolates it to the case's grid: a 64-cell window over a 32-cell base flow. The
//! held cells then carry the coarse grid's error (docs/adaptive.md measures what that costs).

use super::prerelax::Discard;
use super::{Progress, Simulation, StopReason};
use crate::case::{Case, Initial, Numerics, Output};
use crate::error::{Error, Result};
use crate::fluid::FluidState;

/// Longest run to the steady state (a/U0) before the base flow is declared not steady.
pub const BASE_T_MAX: f64 = 1000.0;

/// The case whose steady state is the base flow of `case`.
pub fn base_case(case: &Case) -> Case {
    let n = &case.numerics;
    let tol = n.window.as_ref().map_or(crate::case::Window::default().base_tol, |w| w.base_tol);
    let mut d = case.clone();
    d.name = "base".into();
    d.description = String::new();
    d.capsule = None;
    d.release = None;
    d.output = Output::default();
    d.numerics = Numerics {
        cells_per_diameter: n.cells_per_diameter,
        cfl: n.cfl,
        dt_max: n.dt_max,
        div_tol: n.div_tol,
        visc_tol: n.visc_tol,
        max_cycles: n.max_cycles,
        initial: Initial::Developed,
        ..Numerics::default()
    };
    d.stop.t_end = BASE_T_MAX;
    d.stop.steady_tol = Some(tol);
    d
}

/// Run [`base_case`] to its steady state; `progress` sees its steps. With
/// `numerics.window.base_cells_per_diameter`, the steady state of [`coarse_case`], interpolated
/// to the case's grid ([`prolonged`]).
pub fn base_flow(case: &Case, progress: &mut dyn FnMut(&Progress)) -> Result<FluidState> {
    match coarse_case(case) {
        Some(c) => prolonged(case, &c, base_run(&c, progress)?.fluid.state()),
        None => Ok(base_run(case, progress)?.fluid.state()),
    }
}

/// The case on the coarser grid whose base flow serves `case`
/// (`numerics.window.base_cells_per_diameter`), if it names one.
pub fn coarse_case(case: &Case) -> Option<Case> {
    let m = case.numerics.window.as_ref()?.base_cells_per_diameter?;
    let mut c = case.clone();
    c.numerics.cells_per_diameter = m;
    if let Some(w) = c.numerics.window.as_mut() {
        w.base_cells_per_diameter = None;
    }
    Some(c)
}

/// The base flow `coarse` of `coarse_case` (the same case on a grid coarser by 2 or 3),
/// interpolated to the grid of `case` and projected there ([`crate::fluid::Fluid::prolong_from`]).
pub fn prolonged(case: &Case, coarse_case: &Case, coarse: FluidState) -> Result<FluidState> {
    let mut c = super::new_fluid(&base_case(coarse_case))?;
    c.restore(coarse)?;
    let mut f = super::new_fluid(&base_case(case))?;
    f.prolong_from(&c)?;
    Ok(f.state())
}

/// [`base_flow`], as the finished simulation of [`base_case`] (what a cache file keeps).
pub fn base_run(case: &Case, progress: &mut dyn FnMut(&Progress)) -> Result<Simulation> {
    let d = base_case(case);
    d.validate()?;
    let mut sim = Simulation::from_case(&d)?;
    let s = sim.run(&mut Discard, progress)?;
    if s.stop != StopReason::Steady {
        return Err(Error::Unstable {
            step: s.steps,
            time: s.sim_time,
            message: format!(
                "the base flow is not steady by t = {BASE_T_MAX} a/U0 (max|∂u/∂t| = {:.3e} ≥ numerics.window.base_tol = {:.1e})",
                sim.fluid.rate_of_change(),
                d.stop.steady_tol.unwrap_or(0.0)
            ),
        });
    }
    Ok(sim)
}

/// File name (in the cache folder) of the base flow of `case`: the same for every case of one
/// [`base_case`] up to its solver settings (which the file's fingerprint checks).
pub fn cache_name(case: &Case) -> String {
    let g = &case.geometry;
    format!(
        "base_{:?}_re{}_n{}_in{}_out{}{}.ckpt",
        g.kind,
        case.physics.re,
        case.numerics.cells_per_diameter,
        g.inlet_length.unwrap_or(0.0),
        g.outlet_length.unwrap_or(0.0),
        if g.mirror_z { "_mz" } else { "" }
    )
    .to_lowercase()
}
