//! Incompressible Navier–Stokes on a staggered (MAC) grid of fluid cells only.
//!
//! Dimensionless momentum and mass balance (lengths in a, velocities in U0, pressure in
//! μU0/a, `Re_a = Re/3`):
//!
//! ```text
//! Re_a (∂u/∂t + ∇·(u u)) = −∇p + Δu + f,      ∇·u = 0
//! ```
//!
//! `f` is the *acceleration hook*: a body force per face ([`Fluid::force`]), added before the
//! projection; the capsule coupling of later issues writes `f_b/Ca` there, so this module never
//! learns that capsules exist.
//!
//! # Time step (variable-step SBDF2, incremental pressure correction)
//! With ω = Δt_n/Δt_{n−1}, `a0 = (1+2ω)/(1+ω)`, `a1 = −(1+ω)`, `a2 = ω²/(1+ω)` (backward Euler,
//! `a0 = 1`, on the first step) and α = Re_a a0/Δt:
//!
//! 1. **advect** — `N^n = ∇·(u^n u^n)` (limited upwind-biased flux form, [`ops`]);
//! 2. **momentum right-hand side** — `b = −Re_a (a1 u^n + a2 u^{n−1})/Δt
//!    − Re_a ((1+ω) N^n − ω N^{n−1}) − ∇p^n + f`;
//! 3. **viscous solve** — `(α − Δ) u* = b`, one multigrid solve per component (implicit
//!    viscosity: the step is set by the advective CFL number only, at any Re; at moderate and
//!    high Re, where `α h² ≥ 6`, the solve smooths on the finest level instead of cycling, see
//!    [`multigrid`]);
//! 4. **project** — `−Δψ = −∇·u*`, `u^{n+1} = u* − ∇ψ`, and the rotational pressure update
//!    `p^{n+1} = p^n + α ψ − ∇·u*` (Guermond & Shen): the last term makes the pressure converge
//!    in a few steps in the Stokes limit, where the plain update `α ψ` would crawl like an
//!    Uzawa iteration of step α ≪ 1. After it `max|∇·u^{n+1}|` equals the Poisson residual,
//!    held below `div_tol · U/h`;
//! 5. **hold the flow rate** (periodic duct only) — a uniform axial correction restores the
//!    target flux exactly, and the driving pressure gradient `G` integrates the correction.
//!
//! At Re_a → 0 the scheme stays well posed: α → 0 and the viscous solve becomes a Stokes
//! (Poisson-like) problem that multigrid handles at the same step.
//!
//! # Boundaries
//! Walls: no slip (normal face velocity 0, tangential by reflection), ∂p/∂n = 0. Inlet: imposed
//! normal velocity (the exact duct series, scaled so that the discrete flux is exact), zero
//! tangential velocity, ∂p/∂n = 0. Outlet: ∂u/∂n = 0 for every component, p = 0.
//!
//! Moving z walls ([`Geometry::z_wall_velocity`]): w = 0 and the tangential velocity equals
//! the wall's, `u_t = U_w`, imposed through the wall ghosts (see [`grid`]): the viscous solve
//! adds their known part to its right-hand side ([`multigrid::add_wall_source`]) and the
//! advection stencils read the same images; the projection and the pressure (∂p/∂n = 0) are
//! unchanged, the walls being impermeable. Free-slip x planes ([`Geometry::free_slip_x`]):
//! u = 0, ∂v/∂x = ∂w/∂x = 0, ∂p/∂n = 0. The shear box (`scene::shear`) combines both with
//! periodic y: the linear Couette profile between the walls is an exact steady discrete
//! solution (the Laplacian of a linear field is zero and the wall ghosts are exact for it,
//! its advection vanishes, its divergence is zero).

pub mod band;
pub mod grid;
pub mod multigrid;
pub mod ops;
pub mod window;

use crate::error::{Error, Result};
use grid::{Geometry, Layout, Status, Var, XM};
use multigrid::{Multigrid, SolveStats, Tolerance};
use ops::Mac;
use rayon::prelude::*;
use window::Window;

/// Solver settings (already validated by `case`).
#[derive(Clone, Debug)]
pub struct FluidConfig {
    /// Reynolds number based on the capsule radius (Re_a = Re/3).
    pub re_a: f64,
    /// Tolerance of the viscous solves on the velocity, in U0: each solve stops when its
    /// largest residual, divided by the operator's interior diagonal `α + 6/h²`, is at most
    /// this (see [`Fluid::viscous_solve`]).
    pub visc_tol: f64,
    /// The smallest rate of change max|∂u/∂t| (U0²/a) the run must resolve: a steady-state stop
    /// asks for it (`stop.steady_tol`). The viscous solves then also hold the velocity to a
    /// tenth of that rate times Δt, so that their error cannot pass for a change of the flow
    /// (with the default `visc_tol` alone the per-step noise, ≈ visc_tol/Δt, would exceed a
    /// steady tolerance of 1e-4 at every step).
    pub rate_tol: Option<f64>,
    /// Target of max|∇·u| after projection, in units of U/h.
    pub div_tol: f64,
    /// Cap on V-cycles per solve.
    pub max_cycles: u32,
    /// Periodic duct: flux to hold through every cross-section (mean velocity × area).
    /// `None`: no flux hold and no driving gradient (the shear box, whose Couette flow carries
    /// no net flux).
    pub flux_target: Option<f64>,
    /// Conjugate gradients preconditioned by one V-cycle for the pressure solve (else plain
    /// V-cycles; [`Multigrid::set_krylov`]).
    pub pressure_krylov: bool,
    /// The same for the viscous solves that run V-cycles (low Re; the smoothing-only solves of
    /// moderate and high Re are unchanged).
    pub viscous_krylov: bool,
    /// Red–black sweeps of local relaxation before and after each preconditioning V-cycle of a
    /// Krylov solve, on the columns where the residual is large (0: none).
    pub local_sweeps: u32,
}

impl FluidConfig {
    /// A fluid without flux hold or steady-state rate, with the given tolerances, at most 50
    /// cycles a solve and plain V-cycles (the settings of the solver's own tests).
    pub fn with_tolerances(re_a: f64, visc_tol: f64, div_tol: f64) -> FluidConfig {
        FluidConfig {
            re_a,
            visc_tol,
            rate_tol: None,
            div_tol,
            max_cycles: 50,
            flux_target: None,
            pressure_krylov: false,
            viscous_krylov: false,
            local_sweeps: 0,
        }
    }
}

/// What one step did.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepStats {
    pub dt: f64,
    pub alpha: f64,
    pub visc: [SolveStats; 3],
    pub pressure: SolveStats,
}

/// Wall-clock split of the last step by stage, in seconds.
#[derive(Clone, Copy, Debug, Default)]
pub struct StageTimes {
    pub advection: f64,
    pub viscous: f64,
    pub projection: f64,
    pub other: f64,
}

/// Compulsory memory traffic of the last step by stage, in bytes (see
/// [`Multigrid::traffic`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct StageTraffic {
    pub advection: u64,
    pub viscous: u64,
    pub projection: u64,
}

/// Inflow profile `v(x, z)` and the flux it must carry.
pub type Inflow<'a> = (&'a dyn Fn(f64, f64) -> f64, f64);

/// BDF2 coefficients for the current and previous step sizes.
#[derive(Clone, Copy, Debug)]
struct Bdf2 {
    a0: f64,
    a1: f64,
    a2: f64,
    e1: f64,
    e2: f64,
}

impl Bdf2 {
    fn new(dt: f64, dt_old: Option<f64>) -> Bdf2 {
        match dt_old {
            None => Bdf2 { a0: 1.0, a1: -1.0, a2: 0.0, e1: 1.0, e2: 0.0 },
            Some(d) => {
                let w = dt / d;
                Bdf2 { a0: (1.0 + 2.0 * w) / (1.0 + w), a1: -(1.0 + w), a2: w * w / (1.0 + w), e1: 1.0 + w, e2: -w }
            }
        }
    }
}

/// What a checkpoint keeps of the fluid: everything a step reads that the previous steps wrote
/// (the two velocity levels and the advection history of SBDF2, the pressure, the last pressure
/// increment — the initial guess of the next projection — the body force, Δt_{n−1}, the duct's
/// driving gradient and the clock). The rest of [`Fluid`] is rebuilt from the case (geometry,
/// multigrid hierarchies, inflow) or is scratch that every step overwrites before reading it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FluidState {
    pub vel: [Vec<f64>; 3],
    pub vel_old: [Vec<f64>; 3],
    pub adv_old: [Vec<f64>; 3],
    pub force: [Vec<f64>; 3],
    pub p: Vec<f64>,
    pub psi: Vec<f64>,
    pub dt_old: Option<f64>,
    pub drive: f64,
    pub time: f64,
    pub steps: u64,
}

/// [`FluidState`] by reference: what a checkpoint writes without copying the fields. Its serde
/// encoding is the same as [`FluidState`]'s (slices and vectors are both sequences), so a file
/// written from a view reads back as a [`FluidState`].
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct FluidView<'a> {
    pub vel: [&'a [f64]; 3],
    pub vel_old: [&'a [f64]; 3],
    pub adv_old: [&'a [f64]; 3],
    pub force: [&'a [f64]; 3],
    pub p: &'a [f64],
    pub psi: &'a [f64],
    pub dt_old: Option<f64>,
    pub drive: f64,
    pub time: f64,
    pub steps: u64,
}

impl FluidView<'_> {
    /// The owned copy.
    pub fn to_state(&self) -> FluidState {
        let v = |a: &[&[f64]; 3]| a.map(<[f64]>::to_vec);
        FluidState {
            vel: v(&self.vel),
            vel_old: v(&self.vel_old),
            adv_old: v(&self.adv_old),
            force: v(&self.force),
            p: self.p.to_vec(),
            psi: self.psi.to_vec(),
            dt_old: self.dt_old,
            drive: self.drive,
            time: self.time,
            steps: self.steps,
        }
    }
}

/// The fluid state and its solvers; owns all scratch memory (no allocation in [`Fluid::step`]).
pub struct Fluid {
    pub geo: Geometry,
    pub cfg: FluidConfig,
    mg: [Multigrid; 4],
    /// Face velocities u, v, w at the current time.
    pub vel: [Vec<f64>; 3],
    vel_old: [Vec<f64>; 3],
    star: [Vec<f64>; 3],
    adv: [Vec<f64>; 3],
    adv_old: [Vec<f64>; 3],
    rhs: [Vec<f64>; 3],
    /// Acceleration hook: body force per face, read by every step (zero by default).
    pub force: [Vec<f64>; 3],
    /// Pressure at cell centres.
    pub p: Vec<f64>,
    psi: Vec<f64>,
    div: Vec<f64>,
    dt_old: Option<f64>,
    /// Driving pressure gradient −dp/dy of the periodic duct.
    pub drive: f64,
    pub time: f64,
    pub steps: u64,
    pub last: StepStats,
    pub times: StageTimes,
    pub traffic: StageTraffic,
    /// The steady flow without capsules that holds the cells outside the window ([`window`]).
    base: Option<Box<FluidState>>,
    /// The cells solved for; `None`: every cell.
    window: Option<Window>,
    /// With a window: the largest |face velocity| of each component over the held slots, and
    /// the largest cell speed sum over the held cells (constant between regrids).
    held_max: ([f64; 3], f64),
}

fn mac(mg: &[Multigrid; 4]) -> Mac<'_> {
    Mac { p: mg[0].layout(), u: mg[1].layout(), v: mg[2].layout(), w: mg[3].layout() }
}

/// Physical position of slot k of column `c` of layout `l`.
pub fn slot_position(geo: &Geometry, l: &Layout, c: u32, k: usize) -> [f64; 3] {
    let col = &l.columns[c as usize];
    let nd = l.var.node_dir();
    let off = |d: usize| if nd == Some(d) { 0.0 } else { 0.5 };
    [
        geo.origin[0] + (col.i as f64 + off(0)) * geo.h,
        geo.origin[1] + (col.j as f64 + off(1)) * geo.h,
        geo.origin[2] + (k as f64 + off(2)) * geo.h,
    ]
}

impl Fluid {
    /// Build the solver on `geo`. `inlet` gives the inflow normal velocity at (x, z) when the
    /// geometry has an inlet; it is rescaled so that the discrete inflow equals `inlet_flux`.
    pub fn new(geo: Geometry, cfg: FluidConfig, inlet: Option<Inflow<'_>>) -> Result<Fluid> {
        let singular = geo.pressure_is_singular();
        let mut mg = [
            Multigrid::new(&geo, Var::P, singular)?,
            Multigrid::new(&geo, Var::U, false)?,
            Multigrid::new(&geo, Var::V, false)?,
            Multigrid::new(&geo, Var::W, false)?,
        ];
        mg[0].set_krylov(cfg.pressure_krylov, cfg.local_sweeps);
        mg[1..].iter_mut().for_each(|m| m.set_krylov(cfg.viscous_krylov, cfg.local_sweeps));
        let zeros = |v: usize| vec![0.0; mg[v].layout().len()];
        let tri = || [zeros(1), zeros(2), zeros(3)];
        let mut f = Fluid {
            vel: tri(),
            vel_old: tri(),
            star: tri(),
            adv: tri(),
            adv_old: tri(),
            rhs: tri(),
            force: tri(),
            p: zeros(0),
            psi: zeros(0),
            div: zeros(0),
            mg,
            geo,
            cfg,
            dt_old: None,
            drive: 0.0,
            time: 0.0,
            steps: 0,
            last: StepStats::default(),
            times: StageTimes::default(),
            traffic: StageTraffic::default(),
            base: None,
            window: None,
            held_max: ([0.0; 3], 0.0),
        };
        if let Some((profile, flux)) = inlet {
            f.set_inlet(profile, flux)?;
        }
        Ok(f)
    }

    /// The state a checkpoint keeps ([`FluidState`]).
    pub fn state(&self) -> FluidState {
        self.view().to_state()
    }

    /// The state a checkpoint keeps, by reference ([`FluidView`]).
    pub fn view(&self) -> FluidView<'_> {
        fn r(a: &[Vec<f64>; 3]) -> [&[f64]; 3] {
            [&a[0], &a[1], &a[2]]
        }
        FluidView {
            vel: r(&self.vel),
            vel_old: r(&self.vel_old),
            adv_old: r(&self.adv_old),
            force: r(&self.force),
            p: &self.p,
            psi: &self.psi,
            dt_old: self.dt_old,
            drive: self.drive,
            time: self.time,
            steps: self.steps,
        }
    }

    /// Continue from a saved state of a fluid built from the same case (every array must have
    /// this grid's length).
    pub fn restore(&mut self, s: FluidState) -> Result<()> {
        let check = |what: &str, got: usize, want: usize| {
            if got == want {
                Ok(())
            } else {
                Err(Error::Geometry(format!(
                    "checkpoint: fluid array {what} has {got} values, this grid {want} (another grid or case)"
                )))
            }
        };
        for a in 0..3 {
            let n = self.vel[a].len();
            check("vel", s.vel[a].len(), n)?;
            check("vel_old", s.vel_old[a].len(), n)?;
            check("adv_old", s.adv_old[a].len(), n)?;
            check("force", s.force[a].len(), n)?;
        }
        check("p", s.p.len(), self.p.len())?;
        check("psi", s.psi.len(), self.psi.len())?;
        let FluidState { vel, vel_old, adv_old, force, p, psi, dt_old, drive, time, steps } = s;
        (self.vel, self.vel_old, self.adv_old, self.force, self.p, self.psi) = (vel, vel_old, adv_old, force, p, psi);
        (self.dt_old, self.drive, self.time, self.steps) = (dt_old, drive, time, steps);
        Ok(())
    }

    pub fn layout(&self, v: Var) -> &Layout {
        match v {
            Var::P => self.mg[0].layout(),
            Var::U => self.mg[1].layout(),
            Var::V => self.mg[2].layout(),
            Var::W => self.mg[3].layout(),
        }
    }
    pub fn cell_count(&self) -> usize {
        self.geo.cell_count()
    }

    fn set_inlet(&mut self, profile: &dyn Fn(f64, f64) -> f64, flux: f64) -> Result<()> {
        let geo = &self.geo;
        let l = self.mg[2].layout();
        let mut cols = Vec::new();
        let mut q = 0.0;
        for (c, col) in l.columns.iter().enumerate() {
            if col.j == 0 && col.status == Status::Fixed && geo.has_cell(col.i, 0) {
                for k in 0..l.nzv {
                    let x = slot_position(geo, l, c as u32, k);
                    let v = profile(x[0], x[2]);
                    q += v * geo.h * geo.h;
                    cols.push((l.base(c as u32) + k, v));
                }
            }
        }
        if q <= 0.0 {
            return Err(Error::Geometry("inlet profile carries no flux".into()));
        }
        let s = flux / q;
        for (idx, v) in cols {
            for arr in [&mut self.vel[1], &mut self.vel_old[1], &mut self.star[1]] {
                arr[idx] = v * s;
            }
        }
        Ok(())
    }

    /// Set the velocity of every unknown and outflow slot from `f(component, position)`, then
    /// project it onto divergence-free fields (the pressure is reset to 0).
    pub fn set_velocity(&mut self, f: impl Fn(usize, [f64; 3]) -> f64) {
        for a in 0..3 {
            let l = self.mg[a + 1].layout();
            for (c, col) in l.columns.iter().enumerate() {
                if col.status == Status::Fixed {
                    continue;
                }
                for k in 0..l.nzv {
                    if l.var == Var::W && (k == 0 || k + 1 == l.nzv) {
                        continue;
                    }
                    let x = slot_position(&self.geo, l, c as u32, k);
                    self.star[a][l.base(c as u32) + k] = f(a, x);
                }
            }
        }
        self.project(0.0);
        self.hold_flow_rate(0.0);
        for a in 0..3 {
            self.vel[a].copy_from_slice(&self.star[a]);
            self.vel_old[a].copy_from_slice(&self.star[a]);
        }
        self.p.iter_mut().for_each(|v| *v = 0.0);
        // the increment that projected the initial field says nothing about the first step's
        self.psi.iter_mut().for_each(|v| *v = 0.0);
        self.dt_old = None;
    }

    /// Set this fluid to the flow `c` of the same domain on a grid coarser by a ratio r of 2 or
    /// 3 (`c.geo` is `self.geo` coarsened by r). Each velocity component and the pressure are
    /// interpolated linearly in each direction, with the boundary images of the grid tables
    /// (the multigrid's prolongation, [`multigrid::prolong_add`]): no-slip walls stay walls, the
    /// mirror plane a mirror. The imposed slots (walls, inflow) keep this grid's values, the
    /// normal velocity on the outflow plane is copied from the face upstream, and the field is
    /// projected onto this grid's divergence-free fields. Interpolation is second order where
    /// the flow is smooth, so the result differs from this grid's own solution by the coarse
    /// grid's O(H²) discretisation error. The advection history is this grid's advection term of
    /// the result, and the clock is `c`'s.
    pub fn prolong_from(&mut self, c: &Fluid) -> Result<()> {
        let r = (c.geo.h / self.geo.h).round() as usize;
        let same = (r == 2 || r == 3)
            && self.geo.coarsen_by(r).is_some_and(|g| {
                g.rows == c.geo.rows
                    && g.nz == c.geo.nz
                    && (g.h - c.geo.h).abs() <= 1e-9 * g.h
                    && (0..3).all(|d| (g.origin[d] - c.geo.origin[d]).abs() <= 1e-9 * g.h)
                    && g.mirror_z == c.geo.mirror_z
                    && g.inlet == c.geo.inlet
                    && g.periodic_y == c.geo.periodic_y
            });
        if !same {
            return Err(Error::Geometry(format!(
                "a flow on spacing {} cannot be interpolated to spacing {}: the grids must be the same domain, one coarser by 2 or 3",
                c.geo.h, self.geo.h
            )));
        }
        let ri = r as i32;
        for a in 0..3 {
            let (cl, fl) = (c.mg[a + 1].layout(), self.mg[a + 1].layout());
            let s = &mut self.star[a];
            for (ci, col) in fl.columns.iter().enumerate() {
                if col.status != Status::Fixed {
                    let b = fl.base(ci as u32);
                    s[b..b + fl.nzv].fill(0.0);
                }
            }
            multigrid::prolong_add(cl, &c.vel[a], fl, s, ri);
            for (ci, col) in fl.columns.iter().enumerate() {
                if col.status == Status::Outlet && col.nb[XM] != grid::NONE {
                    let (b, bu) = (fl.base(ci as u32), fl.base(col.nb[XM]));
                    s.copy_within(bu..bu + fl.nzv, b);
                }
            }
        }
        self.psi.iter_mut().for_each(|v| *v = 0.0);
        self.project(0.0);
        self.hold_flow_rate(0.0);
        for a in 0..3 {
            self.vel[a].copy_from_slice(&self.star[a]);
            self.vel_old[a].copy_from_slice(&self.star[a]);
            self.force[a].iter_mut().for_each(|v| *v = 0.0);
        }
        self.p.iter_mut().for_each(|v| *v = 0.0);
        multigrid::prolong_add(c.mg[0].layout(), &c.p, self.mg[0].layout(), &mut self.p, ri);
        self.psi.iter_mut().for_each(|v| *v = 0.0);
        self.advect();
        for a in 0..3 {
            self.adv_old[a].copy_from_slice(&self.adv[a]);
        }
        self.dt_old = None;
        self.drive = c.drive;
        self.time = c.time;
        self.steps = c.steps;
        Ok(())
    }

    /// Start from the steady state `base` of this fluid (the clock at 0) and keep it as the
    /// flow that holds the cells outside a window ([`Fluid::set_window`]).
    pub fn start_from_base(&mut self, base: FluidState) -> Result<()> {
        let base = slim(base);
        let s = FluidState {
            vel: base.vel.clone(),
            vel_old: base.vel.clone(),
            adv_old: base.adv_old.clone(),
            force: self.force.clone().map(|mut f| {
                f.fill(0.0);
                f
            }),
            p: base.p.clone(),
            psi: vec![0.0; self.psi.len()],
            dt_old: None,
            drive: base.drive,
            time: 0.0,
            steps: 0,
        };
        self.restore(s)?;
        for a in 0..3 {
            self.star[a].copy_from_slice(&self.vel[a]);
        }
        self.base = Some(Box::new(base));
        Ok(())
    }

    /// Zero the body force where the steps read it: every slot, or with a window the solved
    /// columns (the spreading stays inside them, [`crate::sim`]'s window check).
    pub fn clear_force(&mut self) {
        for a in 0..3 {
            if self.window.is_none() {
                self.force[a].par_iter_mut().with_min_len(4096).for_each(|v| *v = 0.0);
            } else {
                grid::for_each_unknown_column(self.mg[a + 1].layout(), &mut self.force[a], |_, _, o| o.fill(0.0));
            }
        }
    }

    /// The base flow of a windowed run, if one is held (velocity, advection history and
    /// pressure only).
    pub fn base(&self) -> Option<&FluidState> {
        self.base.as_deref()
    }

    /// The region solved for (`None`: every cell).
    pub fn window(&self) -> Option<&Window> {
        self.window.as_ref()
    }

    /// Solve from now on only on the cells of `w` ([`window`]); needs the base flow
    /// ([`Fluid::start_from_base`]). Slots that leave the region take the base flow's values,
    /// the solvers are rebuilt on it, and the velocity is projected again (returned: that
    /// pressure solve). Nothing happens when `w` is the current window.
    pub fn set_window(&mut self, w: Window) -> Result<Option<SolveStats>> {
        self.rebuild_window(w, true)
    }

    /// Keep `base` as the base flow of a run continued from a checkpoint (the state is
    /// restored already).
    pub fn hold_base(&mut self, base: FluidState) {
        self.base = Some(Box::new(slim(base)));
    }

    /// The solvers of window `w` for a run continued from a checkpoint: the restored state is
    /// already that of the window, so nothing is reset or projected.
    pub fn resume_window(&mut self, w: Window) -> Result<()> {
        self.rebuild_window(w, false).map(|_| ())
    }

    fn rebuild_window(&mut self, w: Window, reset: bool) -> Result<Option<SolveStats>> {
        if self.window.as_ref() == Some(&w) {
            return Ok(None);
        }
        if self.base.is_none() {
            return Err(Error::Geometry("a window needs the base flow".into()));
        }
        let geo = &self.geo;
        let active = |i: i32, j: i32| w.active(i, j);
        let mask: Option<&dyn Fn(i32, i32) -> bool> = Some(&active);
        // the pressure is pure Neumann unless the window reaches the outflow plane
        let outlet = Layout::build_masked(geo, Var::U, false, mask)?.columns.iter().any(|c| c.status == Status::Outlet);
        let singular = geo.pressure_is_singular() || !outlet;
        let mut p = Multigrid::new_masked(geo, Var::P, singular, mask)?;
        if p.layout().unknown.is_empty() {
            return Err(Error::Geometry("the window holds no fluid cell".into()));
        }
        // the hierarchies are replaced one at a time, so that at most one old one (its levels'
        // arrays and its Krylov work arrays, ≈ 7 full-size arrays) lives beside the new ones;
        // the old finest layouts are kept for the reset below
        let old: Vec<Layout> = self.mg.iter().map(|m| m.layout().clone()).collect();
        p.set_krylov(self.cfg.pressure_krylov, self.cfg.local_sweeps);
        self.mg[0] = p;
        for (a, var) in [Var::U, Var::V, Var::W].into_iter().enumerate() {
            let mut m = Multigrid::new_masked(geo, var, false, mask)?;
            m.set_krylov(self.cfg.viscous_krylov, self.cfg.local_sweeps);
            self.mg[a + 1] = m;
        }
        let base = self.base.take().ok_or_else(|| Error::Geometry("a window needs the base flow".into()))?;
        // the advection terms of the held slots are the base flow's, in both buffers that the
        // steps rotate: a slot that enters the window then starts its SBDF2 history from them
        for a in 0..3 {
            let l = self.mg[a + 1].layout();
            for (c, col) in l.columns.iter().enumerate() {
                if col.status == Status::Fixed {
                    let r = l.base(c as u32)..l.base(c as u32) + l.nzv;
                    self.adv[a][r.clone()].copy_from_slice(&base.adv_old[a][r.clone()]);
                    self.adv_old[a][r.clone()].copy_from_slice(&base.adv_old[a][r]);
                }
            }
        }
        if !reset {
            // the provisional field's held slots carry the held values, as in the rotating
            // buffers of the run that wrote the checkpoint (the windowed steps never write them)
            for a in 0..3 {
                self.star[a].copy_from_slice(&self.vel[a]);
            }
            self.window = Some(w);
            self.base = Some(base);
            self.held_max = self.held_maxima();
            return Ok(None);
        }
        // slots that leave the solved region take the base flow's values
        let left = |old: &Layout, new: &Layout, c: usize| {
            old.columns[c].status != Status::Fixed && new.columns[c].status == Status::Fixed
        };
        for a in 0..3 {
            let (old, new) = (&old[a + 1], self.mg[a + 1].layout());
            for c in (0..new.columns.len()).filter(|&c| left(old, new, c)) {
                let r = new.base(c as u32)..new.base(c as u32) + new.nzv;
                self.vel[a][r.clone()].copy_from_slice(&base.vel[a][r.clone()]);
                self.vel_old[a][r.clone()].copy_from_slice(&base.vel[a][r]);
            }
        }
        let (old, new) = (&old[0], self.mg[0].layout());
        for c in (0..new.columns.len()).filter(|&c| left(old, new, c)) {
            let r = new.base(c as u32)..new.base(c as u32) + new.nzv;
            self.p[r.clone()].copy_from_slice(&base.p[r.clone()]);
            self.psi[r].iter_mut().for_each(|v| *v = 0.0);
        }
        self.window = Some(w);
        self.base = Some(base);
        self.held_max = self.held_maxima();
        // project: the reset moved the window's edge faces to the base flow
        for a in 0..3 {
            self.star[a].copy_from_slice(&self.vel[a]);
        }
        let m = mac(&self.mg);
        ops::divergence(&m, &self.star, &mut self.div);
        self.div.par_iter_mut().for_each(|d| *d = -*d);
        let tol =
            Tolerance { rel: 0.0, abs: self.cfg.div_tol / self.geo.h, max_cycles: self.cfg.max_cycles, min_cycles: 1 };
        let mut phi = vec![0.0; self.p.len()];
        let st = self.mg[0].solve(&mut phi, &self.div, 0.0, tol);
        ops::add_gradient(&mac(&self.mg), &phi, -1.0, &mut self.star, true);
        for a in 0..3 {
            self.vel[a].copy_from_slice(&self.star[a]);
        }
        Ok(Some(st))
    }

    /// Advance the flow by `dt`.
    pub fn step(&mut self, dt: f64) -> StepStats {
        let c = Bdf2::new(dt, self.dt_old);
        let alpha = self.cfg.re_a * c.a0 / dt;
        for m in self.mg.iter_mut() {
            m.traffic = 0;
        }
        let t0 = std::time::Instant::now();
        self.advect();
        let t1 = std::time::Instant::now();
        self.momentum_rhs(dt, &c);
        let visc = self.viscous_solve(alpha, dt, &c);
        let t2 = std::time::Instant::now();
        let pressure = self.project(alpha);
        let t3 = std::time::Instant::now();
        self.hold_flow_rate(alpha);
        self.advance_clock(dt);
        let t4 = std::time::Instant::now();
        self.times = StageTimes {
            advection: (t1 - t0).as_secs_f64(),
            viscous: (t2 - t1).as_secs_f64(),
            projection: (t3 - t2).as_secs_f64(),
            other: (t4 - t3).as_secs_f64(),
        };
        // array passes outside the multigrid: advection reads 3 and writes 3 arrays; the
        // right-hand side reads 5 and writes 1 per component plus the pressure gradient (1 + 2×3);
        // warm start 3 per component plus its gradient term 1 + 2×3; divergence 3 + 1, gradient 1 + 2×3, pressure update 3
        let fb = 8 * self.vel[0].len() as u64 + 8 * self.vel[1].len() as u64 + 8 * self.vel[2].len() as u64;
        let pb = 8 * self.p.len() as u64;
        let mgt = |m: &Multigrid| m.traffic;
        self.traffic = StageTraffic {
            advection: 2 * fb,
            viscous: 6 * fb
                + pb
                + 2 * fb
                + 3 * fb
                + pb
                + 2 * fb
                + mgt(&self.mg[1])
                + mgt(&self.mg[2])
                + mgt(&self.mg[3]),
            projection: fb + pb + pb + 2 * fb + 3 * pb + mgt(&self.mg[0]),
        };
        self.last = StepStats { dt, alpha, visc, pressure };
        self.last
    }

    /// Stage 1: `N^n = ∇·(u^n u^n)`. Skipped (N = 0) when Re_a = 0.
    fn advect(&mut self) {
        if self.cfg.re_a == 0.0 {
            return;
        }
        ops::advection(&mac(&self.mg), &self.vel, &mut self.adv);
    }

    /// Stage 2: the right-hand side of the implicit viscous problem.
    fn momentum_rhs(&mut self, dt: f64, c: &Bdf2) {
        let ra = self.cfg.re_a;
        let (s1, s2) = (-ra * c.a1 / dt, -ra * c.a2 / dt);
        let (e1, e2) = (-ra * c.e1, -ra * c.e2);
        let first = self.dt_old.is_none();
        // on the unknown columns only: the solves read nothing else of b
        for a in 0..3 {
            let drive = if a == 1 { self.drive } else { 0.0 };
            let (u, uo, n, no, f) = (&self.vel[a], &self.vel_old[a], &self.adv[a], &self.adv_old[a], &self.force[a]);
            grid::for_each_unknown_column(self.mg[a + 1].layout(), &mut self.rhs[a], |c, _, out| {
                let base = (c as usize + 1) * out.len();
                for (k, b) in out.iter_mut().enumerate() {
                    let i = base + k;
                    let hist =
                        if first { s1 * u[i] + e1 * n[i] } else { s1 * u[i] + s2 * uo[i] + e1 * n[i] + e2 * no[i] };
                    *b = hist + f[i] + drive;
                }
            });
        }
        ops::add_gradient(&mac(&self.mg), &self.p, -1.0, &mut self.rhs, false);
        // moving z walls: the known part of the wall ghosts (the operator stays homogeneous)
        let [ru, rv, _] = &mut self.rhs;
        multigrid::add_wall_source(self.mg[1].layout(), ru);
        multigrid::add_wall_source(self.mg[2].layout(), rv);
    }

    /// Stage 3: `(α − Δ) u* = b` for each component, to `max|r| ≤ visc_tol · (α + 6/h²)`: the
    /// residual divided by the diagonal is the velocity correction one more Jacobi sweep would
    /// make, so the criterion holds the velocity to `visc_tol · U0` at every Re (tightened to
    /// `0.1 · rate_tol · Δt` when a steady stop asks for it) — the same
    /// meaning whether the inertial term α (high Re) or the Laplacian (Stokes limit) dominates
    /// the operator (docs/performance.md, issue 21: a residual relative to max|b| was 20× looser
    /// in velocity at Re 50 than at Re 0.01). Warm-started from the extrapolated
    /// velocity plus the last pressure increment's gradient, `e1 u^n + e2 u^{n−1} + ∇ψ^n` (an
    /// estimate of the provisional field u*, which carries the wall slip that the projection
    /// removes); the outflow faces then copy their upstream neighbour (∂u/∂n = 0).
    fn viscous_solve(&mut self, alpha: f64, dt: f64, c: &Bdf2) -> [SolveStats; 3] {
        let mut st = [SolveStats::default(); 3];
        let diag = self.viscous_diagonal(alpha);
        let vel_tol = self.cfg.rate_tol.map_or(self.cfg.visc_tol, |r| self.cfg.visc_tol.min(0.1 * r * dt));
        let tol = Tolerance { rel: 0.0, abs: vel_tol * diag, max_cycles: self.cfg.max_cycles, min_cycles: 0 };
        let (e1, e2) = if self.dt_old.is_some() { (c.e1, c.e2) } else { (1.0, 0.0) };
        for a in 0..3 {
            let (u, uo) = (&self.vel[a], &self.vel_old[a]);
            if self.window.is_none() {
                self.star[a]
                    .par_iter_mut()
                    .enumerate()
                    .with_min_len(4096)
                    .for_each(|(i, s)| *s = e1 * u[i] + e2 * uo[i]);
            } else {
                // the held slots of star keep their (constant) values: the rotation of the three
                // buffers gives them the same held value in each
                grid::for_each_unknown_column(self.mg[a + 1].layout(), &mut self.star[a], |c, _, out| {
                    let base = (c as usize + 1) * out.len();
                    for (k, s) in out.iter_mut().enumerate() {
                        *s = e1 * u[base + k] + e2 * uo[base + k];
                    }
                });
            }
        }
        // the last projection removed ∇ψ^n from u*^n, and with it the wall slip that u*^n had
        // and u*^{n+1} will have again: adding it back starts each solve next to the previous
        // provisional field instead of the projected one (docs/performance.md, issue 21)
        ops::add_gradient(&mac(&self.mg), &self.psi, 1.0, &mut self.star, false);
        for (a, st) in st.iter_mut().enumerate() {
            *st = self.mg[a + 1].solve(&mut self.star[a], &self.rhs[a], alpha, tol);
        }
        let l = self.mg[1].layout();
        let nz = l.nzv;
        for (c, col) in l.columns.iter().enumerate() {
            if col.status == Status::Outlet {
                let up = l.base(col.nb[XM]);
                let me = l.base(c as u32);
                for k in 0..nz {
                    self.star[0][me + k] = self.star[0][up + k];
                }
            }
        }
        st
    }

    /// The interior diagonal `α + 6/h²` of the viscous operator: a residual divided by it is the
    /// velocity error estimate the viscous solves stop on.
    pub fn viscous_diagonal(&self, alpha: f64) -> f64 {
        alpha + 6.0 / (self.geo.h * self.geo.h)
    }

    /// Stage 4: project `star` onto divergence-free fields (`vel` untouched here).
    fn project(&mut self, alpha: f64) -> SolveStats {
        let m = mac(&self.mg);
        ops::divergence(&m, &self.star, &mut self.div);
        self.div.par_iter_mut().for_each(|d| *d = -*d);
        // at least one cycle: a warm start that just meets the target would otherwise let the
        // residual (the divergence) linger at the tolerance and add up in the mass balance
        let tol =
            Tolerance { rel: 0.0, abs: self.cfg.div_tol / self.geo.h, max_cycles: self.cfg.max_cycles, min_cycles: 1 };
        let st = self.mg[0].solve(&mut self.psi, &self.div, 0.0, tol);
        let m = mac(&self.mg);
        ops::add_gradient(&m, &self.psi, -1.0, &mut self.star, true);
        // rotational form: p += α ψ − ∇·u*  (self.div holds −∇·u*), in the solved cells
        let (psi, div) = (&self.psi, &self.div);
        grid::for_each_unknown_column(self.mg[0].layout(), &mut self.p, |c, _, p| {
            let b = (c as usize + 1) * p.len();
            for (k, p) in p.iter_mut().enumerate() {
                *p += alpha * psi[b + k] + div[b + k];
            }
        });
        st
    }

    /// Stage 5 (periodic duct): restore the target flux, integrate the driving gradient.
    fn hold_flow_rate(&mut self, alpha: f64) {
        let Some(target) = self.cfg.flux_target else { return };
        let d = self.flux_correction(&self.star, target);
        add_uniform(self.mg[2].layout(), &mut self.star[1], d);
        self.drive += alpha * d;
    }

    /// Uniform axial velocity that brings the flux through face row 0 to `target`.
    fn flux_correction(&self, vel: &[Vec<f64>; 3], target: f64) -> f64 {
        let (q, area) = section_flux(&self.geo, self.mg[2].layout(), &vel[1], 0);
        (target - q) / area
    }

    /// Stage 6: rotate the histories and advance the clock.
    fn advance_clock(&mut self, dt: f64) {
        std::mem::swap(&mut self.vel_old, &mut self.vel);
        std::mem::swap(&mut self.vel, &mut self.star);
        std::mem::swap(&mut self.adv_old, &mut self.adv);
        self.dt_old = Some(dt);
        self.time += dt;
        self.steps += 1;
    }

    /// [`Fluid::max_components`] and [`Fluid::max_cell_speed_sum`] over the held slots only.
    fn held_maxima(&self) -> ([f64; 3], f64) {
        let held = |st: Status| st == Status::Fixed;
        ([0, 1, 2].map(|a| self.column_max(a, held)), self.cell_speed_max(held))
    }

    /// Largest |value| of velocity component `a` over the columns whose status passes `keep`.
    fn column_max(&self, a: usize, keep: impl Fn(Status) -> bool + Sync) -> f64 {
        let l = self.mg[a + 1].layout();
        let v = &self.vel[a];
        l.columns
            .par_iter()
            .enumerate()
            .with_min_len(64)
            .filter(|(_, col)| keep(col.status))
            .map(|(c, _)| v[l.base(c as u32)..l.base(c as u32) + l.nzv].iter().fold(0.0, |m, x| nan_max(m, x.abs())))
            .reduce(|| 0.0, nan_max)
    }

    /// Largest |face velocity| of each component.
    pub fn max_components(&self) -> [f64; 3] {
        if self.window.is_some() {
            // the held slots do not change between regrids
            return [0, 1, 2].map(|a| nan_max(self.held_max.0[a], self.column_max(a, |s| s != Status::Fixed)));
        }
        let mut m = [0.0; 3];
        for (a, mm) in m.iter_mut().enumerate() {
            *mm = self.vel[a].par_iter().with_min_len(4096).map(|v| v.abs()).reduce(|| 0.0, nan_max);
        }
        m
    }

    /// Largest `|u| + |v| + |w|` over the cells, each component taken as the larger magnitude
    /// of the cell's two faces (the advective CFL speed; NaN propagates).
    pub fn max_cell_speed_sum(&self) -> f64 {
        if self.window.is_some() {
            return nan_max(self.held_max.1, self.cell_speed_max(|s| s != Status::Fixed));
        }
        self.cell_speed_max(|_| true)
    }

    /// [`Fluid::max_cell_speed_sum`] over the cells whose status passes `keep`.
    fn cell_speed_max(&self, keep: impl Fn(Status) -> bool + Sync) -> f64 {
        let (lp, lu, lv, lw) = (self.mg[0].layout(), self.mg[1].layout(), self.mg[2].layout(), self.mg[3].layout());
        let (u, v, w) = (&self.vel[0], &self.vel[1], &self.vel[2]);
        let nz = lp.nzv;
        lp.columns
            .par_iter()
            .enumerate()
            .with_min_len(64)
            .map(|(c, col)| {
                if !keep(col.status) {
                    return 0.0;
                }
                let (ul, uh) = (lu.base_at(col.i, col.j), lu.base_at(col.i + 1, col.j));
                let (vl, vh) = (lv.base_at(col.i, col.j), lv.base_at(col.i, col.j + 1));
                let wb = lw.base(c as u32);
                let mut m = 0.0f64;
                for k in 0..nz {
                    let s = u[ul + k].abs().max(u[uh + k].abs())
                        + v[vl + k].abs().max(v[vh + k].abs())
                        + w[wb + k].abs().max(w[wb + k + 1].abs());
                    m = nan_max(m, s);
                }
                m
            })
            .reduce(|| 0.0, nan_max)
    }

    /// Max |u^{n} − u^{n−1}| / Δt over all faces (steady-state indicator).
    pub fn rate_of_change(&self) -> f64 {
        let Some(dt) = self.dt_old else { return f64::INFINITY };
        let mut m = 0.0f64;
        for a in 0..3 {
            let r = self.vel[a]
                .par_iter()
                .zip(self.vel_old[a].par_iter())
                .with_min_len(4096)
                .map(|(x, y)| (x - y).abs())
                .reduce(|| 0.0, f64::max);
            m = m.max(r);
        }
        m / dt
    }
}

/// What a window reads of the base flow (velocity, advection history, pressure); the rest is
/// dropped to save memory.
fn slim(mut b: FluidState) -> FluidState {
    b.vel_old = Default::default();
    b.force = Default::default();
    b.psi = Vec::new();
    b
}

/// Maximum that propagates NaN (so that a blown-up field cannot hide behind `f64::max`).
pub fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

fn add_uniform(l: &Layout, v: &mut [f64], d: f64) {
    let nz = l.nzv;
    for &c in &l.unknown {
        let b = l.base(c);
        v[b..b + nz].iter_mut().for_each(|x| *x += d);
    }
}

/// Flux through the interior y-face row `jf` and the area of its faces (the inflow plane is
/// [`crate::diagnostics::inlet_flux`]).
pub fn section_flux(geo: &Geometry, l: &Layout, v: &[f64], jf: i32) -> (f64, f64) {
    let h2 = geo.h * geo.h;
    let mut q = 0.0;
    let mut area = 0.0;
    for (c, col) in l.columns.iter().enumerate() {
        if col.j == jf && col.status == Status::Unknown {
            let b = l.base(c as u32);
            q += v[b..b + l.nzv].iter().sum::<f64>() * h2;
            area += l.nzv as f64 * h2;
        }
    }
    (q, area)
}

/// Flux through the outflow plane.
pub fn outlet_flux(geo: &Geometry, l: &Layout, u: &[f64]) -> f64 {
    let h2 = geo.h * geo.h;
    l.columns
        .iter()
        .enumerate()
        .filter(|(_, c)| c.status == Status::Outlet)
        .map(|(c, _)| {
            let b = l.base(c as u32);
            u[b..b + l.nzv].iter().sum::<f64>() * h2
        })
        .sum()
}
