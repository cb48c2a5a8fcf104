//! The time loop and nothing else: clock, Δt policy, stepping, observers, stop rules.
//!
//! Each step: choose Δt (advective CFL `Δt = cfl·h / max_cells(|u| + |v| + |w|)`, `dt_max`,
//! the explicit membrane limit (spectral or heuristic), growth ≤ 20 % per step for the variable
//! BDF2, shortened to land exactly on the next slice time and on `t_end`) → [`Simulation::step`]
//! → check stability → hand scalars, meshes and slices to the observers when due → test the
//! stop rules (end time, step budget, steady state).
//!
//! # The stages of one step (DESIGN.md "The time step")
//!
//! ```text
//! 1. interpolate   U^n = Σ w(X^n) u^n            node velocities, stencils cached at X^n
//! 2. forces        F^n = F_el(X^n) + F_bend(X^n) (+ triangle checks)
//!    mobility      U^n += β P_t (F^n − a f̄^n)/(6π Ca √a)   mesh-scale mobility ([`crate::capsule::mesh_mobility`])
//! 3. spread        f = Σ F^n δ(x − X^n) / Ca     into Fluid::force (same stencils)
//! 4. fluid         u^n → u^{n+1}                 SBDF2 + projection, f held over the step
//! 5. move          X^{n+1} = X^n + Δt AB2(U^n, U^{n−1}); stencils rebuilt; wall count
//! 6. check         node speeds, volume drift, wall contact
//! 7. release        corner protocol: remove capsules near the outlet, release the next one
//! 8. regrid         fine window (numerics.window): boxes around X^{n+1}; when they change,
//!                   held slots reset to the base flow, solvers rebuilt, u projected
//! ```
//!
//! After the outputs of a step: a checkpoint when one is due ([`Simulation::checkpoint_every`],
//! the state of [`SimState`] to [`Observer::checkpoint`]; it never changes Δt), and the stop
//! on an interrupt ([`Simulation::interrupt`], with a final checkpoint). A run continued by
//! [`Simulation::resume`] takes the same steps, bit for bit, as the uninterrupted one.
//!
//! The step-size policy is in `step_size.rs` ([`DtLimit`]), the corner's release protocol in
//! `release.rs` (stage 7). The σ2 reported with an output step is that of step 2 (positions
//! X^n), the shape that of X^{n+1}.

use crate::capsule::{Capsule, Limits};
use crate::case::{Case, GeometryKind, Initial};
use crate::diagnostics::{self, CapsuleScalars, MidPlane, PairScalars};
use crate::error::{Error, Result};
use crate::fluid::grid::Status;
use crate::fluid::window::Window;
use crate::fluid::{slot_position, Fluid, FluidConfig, FluidState};
use crate::membrane::proximity::{membrane_gap, Surface};
use crate::scene::{profile::DuctProfile, walls::wall_distance, W};
use observe::{MeshFrame, Observer, SimState, SimStateView, Wants};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

pub mod base;
pub mod observe;
pub mod prerelax;
mod release;
mod step_size;

pub use release::OUTLET_REMOVAL;
use release::{release_protocol, Release};
pub use step_size::{DtLimit, SPECTRAL_INTERVAL_GROWTH};

/// Why a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    EndTime,
    MaxSteps,
    Steady,
    /// Every capsule of the release protocol has been released and removed at the outlet.
    AllExited,
    /// [`Simulation::interrupt`] was raised (Ctrl-C): stopped at the end of a whole step.
    Interrupted,
}

/// What a finished run reports.
#[derive(Clone, Debug)]
pub struct Summary {
    pub steps: u64,
    pub sim_time: f64,
    pub wall_seconds: f64,
    pub cells: usize,
    pub cell_updates_per_second: f64,
    pub stop: StopReason,
    /// Wall time by stage over this run.
    pub profile: Profile,
}

/// Wall time by stage, summed over a run (seconds; the fluid stages as timed inside
/// [`Fluid::step`], the rest around the calls of [`Simulation::step`] and [`Simulation::run`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct Profile {
    /// Node velocities: from the grid, plus the mesh-scale mobility.
    pub interpolation: f64,
    /// Elastic membrane forces and the triangle checks.
    pub elastic: f64,
    pub bending: f64,
    /// Force density onto the grid (with zeroing the force arrays).
    pub spreading: f64,
    pub advection: f64,
    /// The three implicit viscous solves.
    pub viscous: f64,
    /// Pressure solve and correction.
    pub projection: f64,
    /// The rest of the fluid step (boundary values, flux control, copies).
    pub fluid_other: f64,
    /// Node advance and stencil rebuild.
    pub nodes: f64,
    /// Estimates of the spectral membrane limit.
    pub spectrum: f64,
    /// Capsule health checks, releases and removals, the stability check.
    pub checks: f64,
    /// Diagnostics, slices, meshes and the sinks (on this thread; Rerun's encoder threads run
    /// beside it).
    pub recording: f64,
    /// Moving the fine window: the solvers rebuilt on the new region and its projection.
    pub regrid: f64,
}

impl Profile {
    /// (stage, seconds), in step order.
    pub fn rows(&self) -> [(&'static str, f64); 13] {
        [
            ("regrid", self.regrid),
            ("interpolation", self.interpolation),
            ("membrane elastic", self.elastic),
            ("membrane bending", self.bending),
            ("spreading", self.spreading),
            ("fluid advection", self.advection),
            ("fluid viscous", self.viscous),
            ("fluid projection", self.projection),
            ("fluid other", self.fluid_other),
            ("node advance", self.nodes),
            ("membrane spectrum", self.spectrum),
            ("checks", self.checks),
            ("recording", self.recording),
        ]
    }

    pub fn total(&self) -> f64 {
        self.rows().iter().map(|r| r.1).sum()
    }

    /// The time spent since `earlier` (a copy of this profile taken then).
    pub fn since(&self, earlier: &Profile) -> Profile {
        let d = |a: f64, b: f64| a - b;
        Profile {
            interpolation: d(self.interpolation, earlier.interpolation),
            elastic: d(self.elastic, earlier.elastic),
            bending: d(self.bending, earlier.bending),
            spreading: d(self.spreading, earlier.spreading),
            advection: d(self.advection, earlier.advection),
            viscous: d(self.viscous, earlier.viscous),
            projection: d(self.projection, earlier.projection),
            fluid_other: d(self.fluid_other, earlier.fluid_other),
            nodes: d(self.nodes, earlier.nodes),
            spectrum: d(self.spectrum, earlier.spectrum),
            checks: d(self.checks, earlier.checks),
            recording: d(self.recording, earlier.recording),
            regrid: d(self.regrid, earlier.regrid),
        }
    }
}

/// Progress report handed to the caller after every step.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub step: u64,
    pub time: f64,
    pub t_end: f64,
    pub dt: f64,
    pub wall_seconds: f64,
}

/// A case being run: the fluid state plus the clock.
pub struct Simulation {
    pub case: Case,
    pub fluid: Fluid,
    next_slice: f64,
    /// Mid-plane buffers, allocated by [`Simulation::run`] when a sink takes slices.
    plane: Option<MidPlane>,
    pub dt_limit: DtLimit,
    dt_limit_prev: DtLimit,
    dt_prev: Option<f64>,
    pub capsules: Vec<Capsule>,
    /// Last heuristic membrane limits (Δt_elastic, Δt_bending), ∞ without capsules (they bound
    /// Δt only with `numerics.membrane_limit = "heuristic"`).
    pub dt_membrane: (f64, f64),
    /// Last spectral membrane limit `spectral_cfl/Λ` (smallest over capsules; ∞ without
    /// capsules or in heuristic mode).
    pub dt_spectral: f64,
    /// Simulated time at which the rates Λ are re-estimated next, and the current interval.
    next_spectrum: f64,
    spectrum_every: f64,
    limits: Limits,
    /// Largest number of near-wall nodes seen in one step.
    pub max_near_wall: usize,
    next_mesh: f64,
    sigma_buf: Vec<f32>,
    normal_buf: Vec<nalgebra::Vector3<f64>>,
    outline_buf: Vec<[f64; 4]>,
    release: Option<Release>,
    /// Capsules removed at the outlet by the last step (ids), for the observers.
    removed: Vec<usize>,
    /// Every removal so far: (id, time).
    pub exits: Vec<(usize, f64)>,
    /// Wall time by stage since the simulation was built.
    pub profile: Profile,
    /// Hand a checkpoint ([`Observer::checkpoint`]) every this much simulated time, and at the
    /// end of the run.
    pub checkpoint_every: Option<f64>,
    /// Hand a checkpoint at the end of the run even without `checkpoint_every` (the user named
    /// a checkpoint file).
    pub checkpoint_at_end: bool,
    next_checkpoint: f64,
    /// Raised from outside (Ctrl-C): the run stops after the current step, with a checkpoint.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Continued from a checkpoint: the outputs of the current step were recorded before.
    resumed: bool,
    /// The fine window's margin (a) and block (finest cells per coarsest cell), when the case
    /// has one.
    window: Option<(f64, i32)>,
    /// Times the window moved.
    pub regrids: u64,
}

/// Kernel half-width plus the staggering: a node is this many cells inside the window.
pub const WINDOW_DEPTH: f64 = 3.0;

/// Finest cells per coarsest multigrid cell of `geo`: the fine window's boxes are whole blocks
/// of it, so every level solves on the same region.
fn fluid_block(geo: &crate::fluid::grid::Geometry) -> i32 {
    geo.multigrid_hierarchy().last().map_or(1, |c| (c.h / geo.h).round() as i32)
}

/// The fluid solver of a case (geometry, multigrid, inflow), at rest.
fn new_fluid(case: &Case) -> Result<Fluid> {
    let geo = case.geometry();
    let n = &case.numerics;
    let periodic = case.geometry.kind == GeometryKind::Duct;
    // the flux through the duct's cross-section (the half of it on a half grid)
    let flux = if geo.mirror_z { 0.5 * W * W } else { W * W };
    let cfg = FluidConfig {
        re_a: case.re_a(),
        visc_tol: n.visc_tol,
        rate_tol: case.stop.steady_tol,
        div_tol: n.div_tol,
        max_cycles: n.max_cycles,
        flux_target: periodic.then_some(flux),
        pressure_krylov: case.solver.krylov_pressure(),
        viscous_krylov: case.solver.krylov_viscous(),
        local_sweeps: case.solver.local_sweeps(),
    };
    let prof = DuctProfile::new(W);
    let inflow = |x: f64, z: f64| prof.velocity(x, z);
    let has_inlet = case.geometry.kind == GeometryKind::Corner;
    Fluid::new(geo, cfg, has_inlet.then_some((&inflow as &dyn Fn(f64, f64) -> f64, flux)))
}

impl Simulation {
    /// Build the solver and the initial state of a validated case.
    pub fn from_case(case: &Case) -> Result<Simulation> {
        Simulation::from_case_reporting(case, &mut |_| {})
    }

    /// [`Simulation::from_case`]; `progress` sees the steps of a pre-relaxation run
    /// (`release.prerelax`, [`prerelax`]), if any.
    pub fn from_case_reporting(case: &Case, progress: &mut dyn FnMut(&Progress)) -> Result<Simulation> {
        let base = match case.numerics.initial {
            Initial::Steady => Some(base::base_flow(case, progress)?),
            _ => None,
        };
        Simulation::from_case_with_base(case, base, progress)
    }

    /// [`Simulation::from_case_reporting`] with the base flow of `numerics.initial = "steady"`
    /// given ([`base::base_flow`] of this case, or of any case with the same
    /// [`base::base_case`]): computed when `None` and the case needs it.
    pub fn from_case_with_base(
        case: &Case,
        base: Option<FluidState>,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<Simulation> {
        let n = &case.numerics;
        let mut fluid = new_fluid(case)?;
        let base = match (n.initial, base) {
            (Initial::Steady, None) => Some(base::base_flow(case, progress)?),
            (Initial::Steady, b) => b,
            _ => None,
        };
        let prof = DuctProfile::new(W);
        let g = fluid.geo.clone();
        let initial = |a: usize, x: [f64; 3]| -> f64 {
            match (n.initial, case.geometry.kind) {
                (Initial::Rest | Initial::Steady, _) => 0.0,
                (Initial::Developed, GeometryKind::Duct) => {
                    if a == 1 {
                        prof.velocity(x[0], x[2])
                    } else {
                        0.0
                    }
                }
                (Initial::Developed, GeometryKind::Shear) => crate::scene::shear::couette_velocity(&g, x)[a],
                (Initial::Developed, GeometryKind::Corner) => {
                    let half = W / 2.0;
                    if a == 1 && x[1] < -half {
                        prof.velocity(x[0], x[2])
                    } else if a == 0 && x[0] > half {
                        prof.velocity(x[1], x[2])
                    } else {
                        0.0
                    }
                }
            }
        };
        // pre-relaxed release: the capsule and the flow around it from a periodic duct run
        let relaxed = match case.release.as_ref().filter(|r| r.prerelax.is_some()) {
            Some(r) => Some(prerelax::insert(&mut prerelax::relax(case, progress)?, r, &mut fluid, &initial)?),
            None => {
                match base {
                    Some(b) => fluid.start_from_base(b)?,
                    None => fluid.set_velocity(initial),
                }
                None
            }
        };
        let mut capsules = Vec::new();
        if let Some(c) = &case.capsule {
            let p = match &case.release {
                Some(r) => r.centre(),
                None => c.position.ok_or_else(|| Error::case("capsule.position", "missing", "[x, y, z] in a"))?,
            };
            match relaxed {
                Some(cap) => capsules.push(cap),
                None => {
                    capsules.push(Capsule::sphere(0, c.params(n)?, nalgebra::Vector3::new(p[0], p[1], p[2]), &fluid)?)
                }
            }
        }
        let release = release_protocol(case, &fluid, 1)?;
        let mut sim = Simulation::assemble(case, fluid, capsules, release);
        sim.regrid()?;
        // forces, velocities and membrane limits of the initial state, for the first output
        sim.interpolate()?;
        sim.forces()?;
        sim.mesh_mobility()?;
        sim.dt_membrane = sim.membrane_limits();
        Ok(sim)
    }

    /// A simulation at the start of its clock with these parts (no output or checkpoint done).
    fn assemble(case: &Case, fluid: Fluid, capsules: Vec<Capsule>, release: Option<Release>) -> Simulation {
        let n = &case.numerics;
        Simulation {
            case: case.clone(),
            fluid,
            next_slice: 0.0,
            plane: None,
            dt_limit: DtLimit::Cfl,
            dt_limit_prev: DtLimit::Cfl,
            dt_prev: None,
            capsules,
            dt_membrane: (f64::INFINITY, f64::INFINITY),
            dt_spectral: f64::INFINITY,
            next_spectrum: 0.0,
            spectrum_every: 0.0,
            limits: Limits { max_node_speed: n.max_node_speed, max_volume_drift: n.max_volume_drift },
            max_near_wall: 0,
            next_mesh: 0.0,
            sigma_buf: Vec::new(),
            normal_buf: Vec::new(),
            outline_buf: Vec::new(),
            release,
            removed: Vec::new(),
            exits: Vec::new(),
            profile: Profile::default(),
            checkpoint_every: None,
            checkpoint_at_end: false,
            next_checkpoint: 0.0,
            interrupt: None,
            resumed: false,
            window: n.window.as_ref().map(|w| (w.margin, fluid_block(&case.geometry()))),
            regrids: 0,
        }
    }

    /// The state a checkpoint keeps ([`SimState`]), copied.
    pub fn state(&self) -> SimState {
        self.view().to_state()
    }

    /// The state a checkpoint keeps, the fluid fields by reference.
    pub fn view(&self) -> SimStateView<'_> {
        SimState {
            fluid: self.fluid.view(),
            capsules: self.capsules.iter().map(Capsule::state).collect(),
            released: self.release.as_ref().map(|r| r.released),
            exits: self.exits.clone(),
            next_slice: self.next_slice,
            next_mesh: self.next_mesh,
            next_checkpoint: self.next_checkpoint,
            dt_limit: self.dt_limit,
            dt_prev: self.dt_prev,
            max_near_wall: self.max_near_wall,
            next_spectrum: self.next_spectrum,
            spectrum_every: self.spectrum_every,
        }
    }

    /// Continue a run of `case` from a saved state (of the same case: the caller checks the
    /// fingerprint, [`crate::checkpoint::Checkpoint::check_case`]). No pre-relaxation runs; the
    /// next [`Simulation::run`] records from the step after the saved one.
    pub fn resume(case: &Case, state: SimState) -> Result<Simulation> {
        let base = match case.numerics.window {
            Some(_) => Some(base::base_flow(case, &mut |_| {})?),
            None => None,
        };
        Simulation::resume_with_base(case, state, base)
    }

    /// [`Simulation::resume`] with the base flow of a windowed case given (computed when
    /// `None` and the case has a window).
    pub fn resume_with_base(case: &Case, state: SimState, base: Option<FluidState>) -> Result<Simulation> {
        let base = match (&case.numerics.window, base) {
            (Some(_), None) => Some(base::base_flow(case, &mut |_| {})?),
            (Some(_), b) => b,
            (None, _) => None,
        };
        let mut fluid = new_fluid(case)?;
        let SimState {
            fluid: fs,
            capsules: cs,
            released,
            exits,
            next_slice,
            next_mesh,
            next_checkpoint,
            dt_limit,
            dt_prev,
            max_near_wall,
            next_spectrum,
            spectrum_every,
        } = state;
        fluid.restore(fs)?;
        if let Some(b) = base {
            fluid.hold_base(b);
        }
        let mut capsules = Vec::with_capacity(cs.len());
        if !cs.is_empty() {
            let params = case
                .capsule
                .as_ref()
                .ok_or_else(|| {
                    Error::case("capsule", "missing", "the checkpoint holds capsules: the case needs [capsule]")
                })?
                .params(&case.numerics)?;
            for s in &cs {
                capsules.push(Capsule::restore(s, params.clone(), &fluid)?);
            }
        }
        let release = match released {
            Some(k) => release_protocol(case, &fluid, k)?,
            None => None,
        };
        let mut sim = Simulation::assemble(case, fluid, capsules, release);
        (sim.next_slice, sim.next_mesh, sim.next_checkpoint) = (next_slice, next_mesh, next_checkpoint);
        (sim.dt_limit, sim.dt_limit_prev, sim.dt_prev) = (dt_limit, dt_limit, dt_prev);
        (sim.max_near_wall, sim.exits, sim.resumed) = (max_near_wall, exits, true);
        (sim.next_spectrum, sim.spectrum_every) = (next_spectrum, spectrum_every);
        sim.dt_membrane = sim.membrane_limits();
        if let Some(w) = sim.target_window() {
            sim.fluid.resume_window(w)?;
        }
        sim.check_window()?;
        Ok(sim)
    }

    /// The window the capsules ask for now (`None`: no window, or no capsule).
    fn target_window(&self) -> Option<Window> {
        let (margin, block) = self.window?;
        if self.capsules.is_empty() {
            return None;
        }
        let bounds: Vec<([f64; 2], [f64; 2])> = self
            .capsules
            .iter()
            .map(|c| {
                let mut lo = [f64::INFINITY; 2];
                let mut hi = [f64::NEG_INFINITY; 2];
                for p in &c.x {
                    for d in 0..2 {
                        lo[d] = lo[d].min(p[d]);
                        hi[d] = hi[d].max(p[d]);
                    }
                }
                (lo, hi)
            })
            .collect();
        let g = &self.fluid.geo;
        Some(Window::around(&bounds, margin, g.h, [g.origin[0], g.origin[1]], block))
    }

    /// Stage 8: move the fine window to the capsules (when the case has one); then every
    /// node's kernel must lie inside it.
    fn regrid(&mut self) -> Result<()> {
        let t = Instant::now();
        if let Some(w) = self.target_window() {
            if self.fluid.set_window(w)?.is_some() {
                self.regrids += 1;
            }
        }
        self.check_window()?;
        self.profile.regrid += t.elapsed().as_secs_f64();
        Ok(())
    }

    /// Every node at least [`WINDOW_DEPTH`] cells inside the window, else a diagnosis.
    fn check_window(&self) -> Result<()> {
        let Some(w) = self.fluid.window() else { return Ok(()) };
        let g = &self.fluid.geo;
        for c in &self.capsules {
            for (n, p) in c.x.iter().enumerate() {
                let (x, y) = ((p[0] - g.origin[0]) / g.h, (p[1] - g.origin[1]) / g.h);
                if w.depth(x, y).is_none_or(|d| d < WINDOW_DEPTH) {
                    return Err(Error::Unstable {
                        step: self.fluid.steps,
                        time: self.fluid.time,
                        message: format!(
                            "capsule {}, node {n} at ({:.3}, {:.3}, {:.3}) a lies within {WINDOW_DEPTH} cells of the fine window's edge (boxes {:?}): its kernel would reach held cells; raise numerics.window.margin",
                            c.id, p[0], p[1], p[2], w.boxes
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    /// Hand a checkpoint to `obs`, after scheduling the next one.
    fn emit_checkpoint(&mut self, obs: &mut dyn Observer) -> Result<()> {
        if let Some(every) = self.checkpoint_every {
            while self.next_checkpoint <= self.fluid.time * (1.0 + 1e-12) + 1e-12 {
                self.next_checkpoint += every;
            }
        }
        obs.checkpoint(&self.view())
    }

    /// Stage 1: node velocities from the fluid at the cached stencils.
    fn interpolate(&mut self) -> Result<()> {
        let f = &self.fluid;
        self.capsules.iter_mut().try_for_each(|c| c.interpolate(f))
    }

    /// Stage 2: membrane forces at the current node positions.
    fn forces(&mut self) -> Result<()> {
        let (s, t) = (self.fluid.steps, self.fluid.time);
        self.capsules.iter_mut().try_for_each(|c| c.compute_forces().map_err(|e| e.at(s, t)))
    }

    /// Stage 2, second half: the mesh-scale mobility of those forces, into the node velocities.
    fn mesh_mobility(&mut self) -> Result<()> {
        let (s, t) = (self.fluid.steps, self.fluid.time);
        self.capsules.iter_mut().try_for_each(|c| c.add_mesh_mobility().map_err(|e| e.at(s, t)))
    }

    /// Stage 3: the force density of every capsule, in capsule order, into `Fluid::force`.
    fn spread(&mut self) -> Result<()> {
        if self.capsules.is_empty() {
            return Ok(());
        }
        self.fluid.clear_force();
        let force = &mut self.fluid.force;
        self.capsules.iter().try_for_each(|c| c.spread(force))
    }

    /// Stage 5: move the nodes and rebuild the stencils; returns the near-wall node count.
    fn move_capsules(&mut self, dt: f64) -> Result<usize> {
        let f = &self.fluid;
        let mut near = 0;
        for c in self.capsules.iter_mut() {
            near += c.advance(dt, f).map_err(|e| e.at(f.steps, f.time))?;
        }
        Ok(near)
    }

    /// Stage 6: capsule health and wall contact.
    fn check_capsules(&self) -> Result<()> {
        for c in &self.capsules {
            c.check(&self.limits).map_err(|e| e.at(self.fluid.steps, self.fluid.time))?;
            if self.case.numerics.stop_on_wall_contact && c.near_wall > 0 {
                let node = c.stencils.near_wall.iter().position(|b| *b).unwrap_or(0);
                return Err(Error::Unstable {
                    step: self.fluid.steps,
                    time: self.fluid.time,
                    message: format!(
                        "capsule {}: {} nodes (first: node {node}) closer than 2 cells to a wall — the kernel crosses the wall (numerics.stop_on_wall_contact = true)",
                        c.id, c.near_wall
                    ),
                });
            }
        }
        Ok(())
    }

    /// One time step of fluid and capsules, as the ordered stages of the module docs.
    pub fn step(&mut self, dt: f64) -> Result<()> {
        let clock = Instant::now();
        let lap = |since: &mut f64| {
            let now = clock.elapsed().as_secs_f64();
            let d = now - *since;
            *since = now;
            d
        };
        let mut t = 0.0;
        self.interpolate()?;
        self.profile.interpolation += lap(&mut t);
        self.forces()?;
        let _ = lap(&mut t);
        for c in &self.capsules {
            self.profile.elastic += c.force_seconds[0];
            self.profile.bending += c.force_seconds[1];
        }
        self.mesh_mobility()?;
        self.profile.interpolation += lap(&mut t);
        self.spread()?;
        self.profile.spreading += lap(&mut t);
        let fluid = &mut self.fluid;
        // step on a rayon worker: its parallel loops then use the worker's own deque, and the
        // fluid step allocates nothing (tests/no_alloc.rs)
        rayon::scope(|_| fluid.step(dt));
        let fluid_wall = lap(&mut t);
        let st = self.fluid.times;
        self.profile.advection += st.advection;
        self.profile.viscous += st.viscous;
        self.profile.projection += st.projection;
        self.profile.fluid_other += (fluid_wall - st.advection - st.viscous - st.projection).max(0.0);
        self.dt_prev = Some(dt);
        let near = self.move_capsules(dt)?;
        self.profile.nodes += lap(&mut t);
        self.max_near_wall = self.max_near_wall.max(near);
        self.check_capsules()?;
        let r = self.release_and_remove();
        self.profile.checks += lap(&mut t);
        r?;
        // the window for X^{n+1} and the capsules now present: what a checkpoint after this
        // step holds, and what a run continued from it rebuilds
        self.regrid()
    }

    /// Scalars of every capsule (with the node-to-wall distance in cells).
    pub fn capsule_scalars(&self) -> Result<Vec<CapsuleScalars>> {
        let geo = &self.fluid.geo;
        self.capsules
            .iter()
            .map(|c| {
                let mut s = c.scalars()?;
                let d = c.x.iter().map(|p| wall_distance(geo, [p.x, p.y, p.z])).fold(f64::INFINITY, f64::min);
                s.wall_distance = d / geo.h;
                Ok(s)
            })
            .collect()
    }

    /// Each pair of capsules released one after the other (ids i and i + 1, both in the
    /// domain): the interspacing `d = |xc_i − xc_j|/2 − 1` from the scalars' centroids and the
    /// membrane gap from the meshes (pairs in parallel).
    pub fn pair_scalars(&self, scalars: &[CapsuleScalars]) -> Vec<PairScalars> {
        let surface = |id: usize| self.capsules.iter().find(|c| c.id == id).map(|c| Surface { mesh: &c.mesh, x: &c.x });
        let mut pairs = Vec::new();
        for a in scalars {
            if let Some(b) = scalars.iter().find(|b| b.id == a.id + 1) {
                let d2: f64 = (0..3).map(|k| (a.centroid[k] - b.centroid[k]).powi(2)).sum();
                pairs.push((a.id, d2.sqrt() / 2.0 - 1.0, surface(a.id).zip(surface(b.id))));
            }
        }
        pairs
            .into_par_iter()
            .map(|(i, d, s)| {
                let gap = s.and_then(|(sa, sb)| membrane_gap(sa, sb, diagnostics::MEMBRANE_GAP_REACH));
                PairScalars { i, d, gap }
            })
            .collect()
    }

    /// Stop with a diagnosis when the flow has blown up.
    fn check_stability(&self) -> Result<()> {
        let f = &self.fluid;
        let limit = self.case.stop.max_speed;
        let m = f.max_components();
        if m.iter().all(|v| v.is_finite() && *v <= limit) {
            return Ok(());
        }
        // locate the worst face
        let names = ["u", "v", "w"];
        for (a, name) in names.iter().enumerate() {
            let l = f.layout(match a {
                0 => crate::fluid::grid::Var::U,
                1 => crate::fluid::grid::Var::V,
                _ => crate::fluid::grid::Var::W,
            });
            for (c, col) in l.columns.iter().enumerate() {
                if col.status == Status::Fixed {
                    continue;
                }
                for k in 0..l.nzv {
                    let v = f.vel[a][l.base(c as u32) + k];
                    if !v.is_finite() || v.abs() > limit {
                        let x = slot_position(&f.geo, l, c as u32, k);
                        return Err(Error::Unstable {
                            step: f.steps,
                            time: f.time,
                            message: format!(
                                "velocity component {name} = {v:.4e} at face (i={}, j={}, k={k}), position ({:.3}, {:.3}, {:.3}) a, exceeds the limit stop.max_speed = {limit} U0 (or is not finite); last dt = {:.3e}{}",
                                col.i, col.j, x[0], x[1], x[2], f.last.dt, self.nearest_node(x)
                            ),
                        });
                    }
                }
            }
        }
        Err(Error::Unstable { step: f.steps, time: f.time, message: "non-finite velocity".into() })
    }

    /// "; nearest membrane node: capsule c node i at d a" for a failure at `x` (empty without
    /// capsules).
    fn nearest_node(&self, x: [f64; 3]) -> String {
        let p = nalgebra::Vector3::new(x[0], x[1], x[2]);
        let best = self
            .capsules
            .iter()
            .flat_map(|c| c.x.iter().enumerate().map(move |(i, q)| (c.id, i, (q - p).norm())))
            .min_by(|a, b| a.2.total_cmp(&b.2));
        match best {
            Some((c, i, d)) => format!(
                "; nearest membrane node: capsule {c} node {i} at {d:.3} a (Δt limits: spectral {:.3e}, heuristic elastic {:.3e}, bending {:.3e})",
                self.dt_spectral, self.dt_membrane.0, self.dt_membrane.1
            ),
            None => String::new(),
        }
    }

    /// Run to the stop rule, handing outputs to `obs` and progress to `progress`.
    pub fn run(&mut self, obs: &mut dyn Observer, progress: &mut dyn FnMut(&Progress)) -> Result<Summary> {
        let t_end = self.case.stop.t_end;
        let start = Instant::now();
        let wants = obs.wants();
        let slices = wants.slices.any() && self.case.output.slice_interval > 0.0;
        if slices && self.plane.as_ref().is_none_or(|p| p.fields != wants.slices) {
            self.plane = Some(MidPlane::new(&self.fluid.geo, wants.slices));
        }
        let every = self.case.output.scalars_every;
        let first_step = self.fluid.steps;
        let profile0 = self.profile;
        let meshes = (wants.meshes || wants.outlines) && self.case.output.mesh_interval > 0.0;
        // a resumed run recorded this step before its checkpoint
        if !std::mem::replace(&mut self.resumed, false) {
            if slices {
                self.emit_slice(obs)?;
            }
            if meshes {
                self.emit_meshes(obs, &wants)?;
            }
            if wants.scalars {
                self.emit_capsule_scalars(obs)?;
            }
        }
        if let Some(every) = self.checkpoint_every {
            if !(every.is_finite() && every > 0.0) {
                return Err(Error::case("--checkpoint-every", every, "a finite time > 0 (a/U0)"));
            }
            if self.next_checkpoint <= self.fluid.time {
                self.next_checkpoint = self.fluid.time + every;
            }
        }
        let stop = loop {
            let dt = self.next_dt(t_end);
            let released_before = self.release.as_ref().map(|r| r.released);
            self.step(dt)?;
            // a release is always an output step: each capsule's first sample is its release state
            let released = self.release.as_ref().map(|r| r.released) != released_before;
            let checks = Instant::now();
            self.check_stability()?;
            self.profile.checks += checks.elapsed().as_secs_f64();
            let outputs = Instant::now();
            for id in std::mem::take(&mut self.removed) {
                obs.capsule_removed(self.fluid.steps, self.fluid.time, id)?;
            }
            let f = &self.fluid;
            let step = f.steps;
            let done_time = f.time >= t_end * (1.0 - 1e-12);
            let mut steady = false;
            if wants.scalars && (step.is_multiple_of(every) || done_time || released || self.all_exited()) {
                let mut s = diagnostics::fluid_scalars(f);
                s.dt_limit = self.dt_limit.code();
                obs.scalars(step, f.time, &s)?;
                steady = self.case.stop.steady_tol.is_some_and(|tol| s.rate_of_change < tol);
                self.emit_capsule_scalars(obs)?;
            } else if let Some(tol) = self.case.stop.steady_tol {
                steady = f.rate_of_change() < tol;
            }
            if slices && self.fluid.time >= self.next_slice * (1.0 - 1e-12) {
                self.emit_slice(obs)?;
            }
            if meshes && self.fluid.time >= self.next_mesh * (1.0 - 1e-12) {
                self.emit_meshes(obs, &wants)?;
            }
            self.profile.recording += outputs.elapsed().as_secs_f64();
            progress(&Progress {
                step: self.fluid.steps,
                time: self.fluid.time,
                t_end,
                dt,
                wall_seconds: start.elapsed().as_secs_f64(),
            });
            if self.interrupt.as_ref().is_some_and(|f| f.load(Ordering::SeqCst)) {
                break StopReason::Interrupted;
            }
            let stop = if done_time {
                Some(StopReason::EndTime)
            } else if self.all_exited() {
                Some(StopReason::AllExited)
            } else if steady {
                Some(StopReason::Steady)
            } else if self.fluid.steps - first_step >= self.case.stop.max_steps {
                Some(StopReason::MaxSteps)
            } else {
                None
            };
            if let Some(stop) = stop {
                break stop;
            }
            if self.checkpoint_every.is_some() && self.fluid.time >= self.next_checkpoint * (1.0 - 1e-12) {
                let c = Instant::now();
                self.emit_checkpoint(obs)?;
                self.profile.recording += c.elapsed().as_secs_f64();
            }
        };
        // the final state: to extend the run later, or to continue an interrupted one
        if self.checkpoint_every.is_some() || self.checkpoint_at_end || stop == StopReason::Interrupted {
            self.emit_checkpoint(obs)?;
        }
        let wall = start.elapsed().as_secs_f64();
        let steps = self.fluid.steps - first_step;
        let cells = self.fluid.cell_count();
        Ok(Summary {
            steps,
            sim_time: self.fluid.time,
            wall_seconds: wall,
            cells,
            cell_updates_per_second: (cells as f64 * steps as f64) / wall.max(1e-9),
            stop,
            profile: self.profile.since(&profile0),
        })
    }

    fn emit_capsule_scalars(&mut self, obs: &mut dyn Observer) -> Result<()> {
        if self.capsules.is_empty() && self.release.is_none() {
            return Ok(());
        }
        let s = self.capsule_scalars()?;
        let pairs = self.pair_scalars(&s);
        let near: usize = self.capsules.iter().map(|c| c.near_wall).sum();
        let (el, be) = self.dt_membrane;
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        let membrane = [finite(el), finite(be), finite(self.dt_spectral), near as f64, s.len() as f64];
        obs.capsules(self.fluid.steps, self.fluid.time, &s, membrane, &pairs)
    }

    fn emit_meshes(&mut self, obs: &mut dyn Observer, wants: &Wants) -> Result<()> {
        let (step, t) = (self.fluid.steps, self.fluid.time);
        for c in &self.capsules {
            self.sigma_buf.clear();
            self.normal_buf.clear();
            self.outline_buf.clear();
            if wants.meshes {
                c.node_sigma2(&mut self.sigma_buf);
            }
            if wants.meshes && wants.normals {
                self.normal_buf.resize(c.x.len(), nalgebra::Vector3::zeros());
                crate::membrane::geometry::node_normals(&c.mesh, &c.x, &mut self.normal_buf)?;
            }
            if wants.outlines {
                crate::membrane::geometry::plane_section(&c.mesh, &c.x, 0.0, &mut self.outline_buf)?;
            }
            let (cen, _, _) = c.moments();
            obs.mesh(
                step,
                t,
                &MeshFrame {
                    id: c.id,
                    triangles: c.mesh.triangles(),
                    positions: &c.x,
                    sigma2: &self.sigma_buf,
                    normals: &self.normal_buf,
                    centroid: [cen.x, cen.y, cen.z],
                    outline: &self.outline_buf,
                },
            )?;
        }
        if let Some(w) = self.fluid.window() {
            let g = &self.fluid.geo;
            let top = g.origin[2] + g.nz as f64 * g.h;
            let bottom = if g.mirror_z { -top } else { g.origin[2] };
            let boxes: Vec<[[f64; 3]; 2]> = w
                .boxes
                .iter()
                .map(|b| {
                    // clipped to the bounding box of the fluid rows it spans
                    let (j0, j1) = (b.j0.clamp(0, g.ny() as i32), b.j1.clamp(0, g.ny() as i32));
                    let rows = &g.rows[j0 as usize..j1 as usize];
                    let lo = rows.iter().map(|r| r.x0).min().unwrap_or(0).max(b.i0);
                    let hi = rows.iter().map(|r| r.x1).max().unwrap_or(0).min(b.i1);
                    let x = |i: i32| g.origin[0] + i as f64 * g.h;
                    let y = |j: i32| g.origin[1] + j as f64 * g.h;
                    [[x(lo), y(j0), bottom], [x(hi.max(lo)), y(j1), top]]
                })
                .collect();
            obs.window(step, t, &boxes)?;
        }
        let iv = self.case.output.mesh_interval;
        while self.next_mesh <= t * (1.0 + 1e-12) + 1e-12 {
            self.next_mesh += iv;
        }
        Ok(())
    }

    fn emit_slice(&mut self, obs: &mut dyn Observer) -> Result<()> {
        if let Some(plane) = self.plane.as_mut() {
            plane.update(&self.fluid);
            obs.slice(self.fluid.steps, self.fluid.time, plane)?;
        }
        let iv = self.case.output.slice_interval;
        while self.next_slice <= self.fluid.time * (1.0 + 1e-12) + 1e-12 {
            self.next_slice += iv;
        }
        Ok(())
    }
}
