//! Geometric multigrid for `(α − Δh) x = b` on any variable of the MAC grid.
//!
//! The operator is the standard 7-point Laplacian on the variable's own lattice (cell centres
//! for p, faces for u, v, w), with the boundary conditions encoded in the column descriptors of
//! [`Layout`](super::grid::Layout). `α = 0` gives the pressure Poisson problem, `α > 0` the
//! implicit viscous (Helmholtz) problem.
//!
//! * Smoother: red-black Gauss–Seidel (colour = parity of i + j + k), `nu1` sweeps before and
//!   `nu2` after the coarse correction; columns are processed in parallel (rayon). The two
//!   colours never read what the other writes in the same sweep, which is what makes the raw
//!   shared writes below sound.
//! * Transfers, per direction: cell-type directions restrict by averaging the two children and
//!   prolong linearly (weights 3/4, 1/4, the boundary value from the same descriptors as the
//!   operator); face-type directions use full weighting (1/4, 1/2, 1/4) and linear interpolation.
//! * Coarse operators are rediscretised on the coarse grid (spacing 2h, or 3h). A level is
//!   halved where rows, ranges and nz allow it, else divided by 3 (the 9-across levels of
//!   N = 9·2^k); levels stop at 3 cells across (or when neither divides). With ratio 3 the
//!   transfers are the same kinds over three children (cell type: mean of 3, linear 2/3, 1/3;
//!   face type: (1, 2, 3, 2, 1)/9 and linear), and the level above it smooths twice as many
//!   sweeps ([`sweeps`]).
//! * Coarsest level: for the pressure (α = 0, fixed operator) a banded Cholesky factor computed
//!   once, its unknowns numbered by reverse Cuthill–McKee ([`super::band`]); for the viscous
//!   problems conjugate gradients to 1e−12 relative (with no-slip walls across the duct their
//!   coarsest operator is well conditioned, κ ≈ 6).
//!   Plain smoothing would stall on the long, thin coarsest grid of an arm.
//! * Singular problems (pure Neumann/periodic pressure of the periodic duct): the mean is
//!   removed from the coarsest right-hand side and from the final solution.
//!
//! * Moving z walls: the operator is always the homogeneous one (wall value 0 in every ghost);
//!   the inhomogeneous part of the wall ghost is a known source that [`add_wall_source`] adds
//!   to the finest right-hand side. Coarse levels solve for corrections, whose boundary data
//!   are homogeneous, so nothing else changes.
//!
//! * Kernels (residual, smoother, prolongation): each column's neighbour bases, weights and
//!   boundary images are resolved once, before its k loop; the interior slots run a loop with
//!   no branch and no table lookup, and only the two slots next to a z boundary of a cell-type
//!   variable go through the general stencil ([`neighbours`]). The arithmetic and its order are
//!   those of the general stencil, so the results are the same bit for bit (tested).
//!
//! * Strongly diagonally dominant problems (`α h² ≥ 6`: the implicit viscous solves at
//!   moderate and high Re) smooth on the finest level only — a cycle is then `nu1` red–black
//!   sweeps, each of which removes at least three quarters of every error component (see
//!   [`SMOOTH_ONLY_ALPHA_H2`]); after `SMOOTH_ONLY_MAX` such cycles a solve falls back to
//!   V-cycles.
//!
//! * Krylov acceleration ([`Multigrid::set_krylov`], `solver.krylov`): flexible conjugate
//!   gradients with one V-cycle as the preconditioner M,
//!   `z = M r`, `ρ = z·r`, `β = (ρ − z·r_old)/ρ_old` (Polak–Ribière, robust to the V-cycle's
//!   slight asymmetry), `p = z + β p`, `a = ρ/(p·A p)`, `x += a p`, `r −= a A p`; optionally
//!   with local relaxation around the preconditioner's V-cycle on the columns where |r| exceeds
//!   [`LOCAL_LEVEL`] of its largest value. The finest-level dot products add fixed blocks of
//!   columns in order (reproducible whatever the thread count). `cycles` then counts
//!   iterations, one V-cycle each.
//!
//! Stopping rule: `max|b − A x| ≤ max(rel · max|b|, abs)` on the unknown slots, at most
//! `max_cycles` cycles; the solve reports cycles and the final residual.

use super::band::{self, BandCholesky};
use super::grid::{for_each_unknown_column, Geometry, Layout, Nb, Status, Var, NONE, XM, XP, YM, YP};
use crate::error::Result;
use rayon::prelude::*;

/// Outcome of one solve.
#[derive(Clone, Copy, Debug, Default)]
pub struct SolveStats {
    /// V-cycles; for a strongly diagonally dominant problem (`α h² ≥ 6`, the viscous solves
    /// at moderate and high Re) smoothing-only cycles of `nu1` red–black sweeps instead.
    pub cycles: u32,
    /// Final max-norm residual.
    pub residual: f64,
    /// Residual target that was asked for.
    pub target: f64,
}

/// Tolerances of one solve.
#[derive(Clone, Copy, Debug)]
pub struct Tolerance {
    pub rel: f64,
    pub abs: f64,
    pub max_cycles: u32,
    /// Cycles done even when the warm start already meets the target.
    pub min_cycles: u32,
}

struct Level {
    layout: Layout,
    h: f64,
    x: Vec<f64>,
    b: Vec<f64>,
    r: Vec<f64>,
}

/// Multigrid hierarchy for one variable; owns all its scratch memory.
pub struct Multigrid {
    levels: Vec<Level>,
    singular: bool,
    cg_p: Vec<f64>,
    cg_q: Vec<f64>,
    cg_b: Vec<f64>,
    /// Factor of the coarsest operator at α = 0, with the unknown-slot numbering.
    direct: Option<(BandCholesky, Vec<usize>)>,
    /// Work arrays of the Krylov-accelerated solve ([`Multigrid::set_krylov`]); `None`: plain
    /// V-cycles.
    krylov: Option<Krylov>,
    pub nu1: usize,
    pub nu2: usize,
    /// Compulsory memory traffic of the kernels run so far, in bytes: each array a kernel
    /// reads or writes counted once per invocation (the effective-bandwidth model of the
    /// benchmark). Reset by the caller.
    pub traffic: u64,
}

#[derive(Clone, Copy)]
struct SyncPtr(*mut f64);
// SAFETY: used only by the red-black smoother, whose parallel tasks write disjoint slots (one
// colour, each column owned by one task) and read only slots of the other colour or of fixed
// columns, which nobody writes during that sweep.
unsafe impl Send for SyncPtr {}
unsafe impl Sync for SyncPtr {}

/// Finest-level work arrays of the flexible conjugate-gradient solve: the recursive residual
/// `r`, its value one iteration back `r_old`, the preconditioned residual `z`, the direction
/// `p`, `q = A p`, and one partial sum per block of columns for the dot products.
struct Krylov {
    r: Vec<f64>,
    r_old: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    /// Zeros: the right-hand side with which the residual kernel gives `−A p`.
    zero: Vec<f64>,
    partial: Vec<f64>,
    /// Local relaxation: sweeps, the columns of the current set, a per-column scratch.
    local_sweeps: u32,
    local: Vec<u32>,
    mark: Vec<u8>,
}

/// Local relaxation acts where the residual exceeds this fraction of its largest value
/// ([`Multigrid::set_krylov`]).
pub const LOCAL_LEVEL: f64 = 0.01;

/// Columns per block of a finest-level dot product: the blocks' partial sums are added in
/// block order, so the sum does not depend on the number of threads or on work stealing.
const DOT_BLOCK: usize = 64;

/// `α h²` from which a solve smooths on the finest level instead of running V-cycles. The
/// Jacobi iteration matrix of `(α − Δ_h)` has spectral radius below `6 / (6 + α h²)` (the
/// neighbour weights over the diagonal), red–black Gauss–Seidel its square, so at
/// `α h² ≥ 6` one sweep removes at least three quarters of every error component, the smooth
/// ones too: the coarse levels have nothing left to do, and a sweep costs about a tenth of a
/// V-cycle. This is the implicit viscous problem at moderate and high Re (α = Re_a a0/Δt with
/// Δt ∝ h); the pressure (α = 0) and low-Re viscous solves keep the V-cycles.
const SMOOTH_ONLY_ALPHA_H2: f64 = 6.0;

/// Whether a solve of `(α − Δ_h)` on a level of spacing `h` runs V-cycles (the pressure, the
/// low-Re viscous solves), rather than smoothing on the finest level only (`α h²` ≥
/// [`SMOOTH_ONLY_ALPHA_H2`]).
pub fn runs_vcycles(alpha: f64, h: f64) -> bool {
    alpha * h * h < SMOOTH_ONLY_ALPHA_H2
}

/// Smoothing-only cycles a solve tries before it falls back to V-cycles (a safeguard for
/// boundary rows whose diagonal dominance is weaker than the interior's).
const SMOOTH_ONLY_MAX: u32 = 8;

/// Largest band (entries of `L`, 8 bytes each) of the coarsest pressure factor: 256 MB. The
/// coarsest level of 24 and 48 cells per diameter on a half grid (18 × 9 cells across, h =
/// a/6, ≈ 49 k unknowns at the corner case's arms) needs about half of it; above it the
/// coarsest solve falls back to conjugate gradients.
const DIRECT_MAX_ENTRIES: usize = 1 << 25;

/// Minimum columns per rayon task: enough work to amortise scheduling.
const PAR_MIN: usize = 32;

impl Multigrid {
    /// Build the hierarchy of `var` from the finest geometry down to the last exact halving.
    pub fn new(geo: &Geometry, var: Var, singular: bool) -> Result<Multigrid> {
        Multigrid::new_masked(geo, var, singular, None)
    }

    /// [`Multigrid::new`] solving only on the finest cells where `active(i, j)` holds (the fine
    /// window, [`super::window`]). A coarse cell is solved for when all its finest cells are,
    /// so every level's active region lies inside the finest one's; with a window aligned to
    /// the coarsest cells ([`super::window::Window::block`]) the levels cover the same region.
    pub fn new_masked(
        geo: &Geometry,
        var: Var,
        singular: bool,
        active: Option<&dyn Fn(i32, i32) -> bool>,
    ) -> Result<Multigrid> {
        let grids = geo.multigrid_hierarchy();
        let mut levels = Vec::with_capacity(grids.len());
        for (n, g) in grids.iter().enumerate() {
            // second-order wall closure on the finest level only (when there are coarse ones)
            let first = n == 0;
            let r = (g.h / geo.h).round() as i32;
            let coarse_active =
                |i: i32, j: i32| active.is_none_or(|f| (0..r).all(|a| (0..r).all(|b| f(i * r + a, j * r + b))));
            let mask: Option<&dyn Fn(i32, i32) -> bool> = active.map(|_| &coarse_active as &dyn Fn(i32, i32) -> bool);
            let layout = Layout::build_masked(g, var, first && grids.len() > 1, mask)?;
            let len = layout.len();
            levels.push(Level {
                layout,
                h: g.h,
                x: if first { Vec::new() } else { vec![0.0; len] },
                b: if first { Vec::new() } else { vec![0.0; len] },
                r: vec![0.0; len],
            });
        }
        let nc = levels.last().map(|l| l.layout.len()).unwrap_or(0);
        Ok(Multigrid {
            levels,
            singular,
            cg_p: vec![0.0; nc],
            cg_q: vec![0.0; nc],
            cg_b: vec![0.0; nc],
            direct: None,
            krylov: None,
            nu1: 2,
            nu2: 2,
            traffic: 0,
        }
        .with_direct(var))
    }

    pub fn layout(&self) -> &Layout {
        &self.levels[0].layout
    }

    /// Factor the coarsest operator for α = 0 (pressure); skipped when the band is too wide.
    fn with_direct(mut self, var: Var) -> Multigrid {
        if var != Var::P {
            return self;
        }
        let Some(l) = self.levels.last() else { return self };
        let sys = CoarsestPressure::new(&l.layout, l.h, self.singular);
        if let Some(f) = BandCholesky::factor(sys.slots.len(), &|new| sys.row(new), DIRECT_MAX_ENTRIES) {
            self.direct = Some((f, sys.slots));
        }
        self
    }

    /// Coarsest solve: direct when factored (α must be 0), else CG; returns CG iterations.
    fn coarse_solve(&mut self, alpha: f64, lvl: usize, x0: Option<(&mut [f64], &[f64])>) -> usize {
        let singular = self.singular;
        let Multigrid { levels, cg_p, cg_q, cg_b, direct, .. } = self;
        let l = &mut levels[lvl];
        let (x, b): (&mut [f64], &[f64]) = match x0 {
            Some((x, b)) => (x, b),
            None => (&mut l.x, &l.b),
        };
        if let (Some((f, slots)), true) = (direct.as_ref(), alpha == 0.0) {
            let rhs = &mut cg_p[..slots.len()];
            let mut mean = 0.0;
            for (r, &s) in rhs.iter_mut().zip(slots.iter()) {
                *r = b[s];
                mean += b[s];
            }
            if singular {
                mean /= slots.len() as f64;
                rhs.iter_mut().for_each(|r| *r -= mean);
                rhs[0] = 0.0;
            }
            f.solve(rhs);
            for (r, &s) in rhs.iter().zip(slots.iter()) {
                x[s] = *r;
            }
            if singular {
                remove_mean(&l.layout, x);
            }
            return 0;
        }
        cg(&l.layout, l.h, alpha, x, b, &mut l.r, [cg_p, cg_q, cg_b], singular)
    }
    pub fn n_levels(&self) -> usize {
        self.levels.len()
    }

    /// Accelerate [`Multigrid::solve`] by conjugate gradients with one V-cycle as the
    /// preconditioner (on; what `solver.krylov` selects by default), or run plain V-cycles
    /// (off). `local_sweeps` > 0 adds
    /// local relaxation to the preconditioner: that many red–black sweeps before and after its
    /// V-cycle on the columns within two columns of one whose residual exceeds
    /// [`LOCAL_LEVEL`] times the largest (the immersed boundary's spread force, renewed every
    /// step, leaves a sharp residual there that the V-cycle reduces slowest). Allocates the
    /// finest-level work arrays once.
    pub fn set_krylov(&mut self, on: bool, local_sweeps: u32) {
        if !on {
            self.krylov = None;
            return;
        }
        if let Some(k) = self.krylov.as_mut() {
            k.local_sweeps = local_sweeps;
            return;
        }
        let l = &self.levels[0].layout;
        let n = l.len();
        self.krylov = Some(Krylov {
            r: vec![0.0; n],
            r_old: vec![0.0; n],
            z: vec![0.0; n],
            p: vec![0.0; n],
            q: vec![0.0; n],
            zero: vec![0.0; n],
            partial: vec![0.0; l.unknown.len().div_ceil(DOT_BLOCK)],
            local_sweeps,
            local: Vec::with_capacity(l.unknown.len()),
            mark: vec![0; l.columns.len()],
        });
    }

    /// Whether solves are Krylov-accelerated.
    pub fn krylov(&self) -> bool {
        self.krylov.is_some()
    }

    /// Flexible conjugate gradients preconditioned by one V-cycle (the Polak–Ribière form of
    /// β, which stays a descent method when the preconditioner is not exactly symmetric: the
    /// cell-type restriction is not the transpose of the linear prolongation):
    ///
    /// `z = M r`, `ρ = z·r`, `β = (ρ − z·r_old)/ρ_old`, `p = z + β p`, `q = A p` (computed
    /// as `−q` by the residual kernel with a zero right-hand side), `a = ρ/(p·q)`, `x += a p`,
    /// `r −= a q`.
    ///
    /// Each iteration costs one V-cycle, one operator application and three dot products;
    /// `cycles` counts iterations. When the recursive residual meets the target, the true
    /// residual is computed and the iteration restarts from it if it does not (a restart also
    /// follows a breakdown, `p·q ≤ 0`).
    fn solve_fcg(
        &mut self,
        k: &mut Krylov,
        x: &mut [f64],
        b: &[f64],
        alpha: f64,
        tol: Tolerance,
        target: f64,
    ) -> SolveStats {
        let h = self.levels[0].h;
        let bytes0 = 8 * self.levels[0].layout.len() as u64;
        let mut res = residual(&self.levels[0].layout, h, alpha, x, b, &mut k.r);
        self.traffic += 3 * bytes0;
        let (mut cycles, mut rho_old, mut fresh) = (0, 0.0, true);
        while (res > target || cycles < tol.min_cycles) && cycles < tol.max_cycles {
            k.z.par_iter_mut().with_min_len(4096).for_each(|v| *v = 0.0);
            let nloc = k.local_sweeps;
            if nloc > 0 {
                let l = &self.levels[0].layout;
                select_local(l, &k.r, LOCAL_LEVEL * res, &mut k.mark, &mut k.local);
                local_relax(l, h, alpha, &mut k.z, &k.r, &k.local, nloc, [0, 1]);
                self.traffic += 8 * 4 * nloc as u64 * (k.local.len() * l.nzv) as u64 + 2 * bytes0;
            }
            self.vcycle(&mut k.z, &k.r, alpha);
            if nloc > 0 {
                let l = &self.levels[0].layout;
                local_relax(l, h, alpha, &mut k.z, &k.r, &k.local, nloc, [1, 0]);
                self.traffic += 8 * 4 * nloc as u64 * (k.local.len() * l.nzv) as u64;
            }
            cycles += 1;
            let l = &self.levels[0].layout;
            if self.singular {
                remove_mean(l, &mut k.z);
            }
            let rho = dot_fine(l, &k.z, &k.r, &mut k.partial);
            if fresh {
                axpy_unknown(l, &mut k.p, &k.z, 0.0);
            } else {
                let beta = (rho - dot_fine(l, &k.z, &k.r_old, &mut k.partial)) / rho_old;
                axpy_unknown(l, &mut k.p, &k.z, beta);
            }
            // q = −A p by the residual kernel (0 − A p): its branch-free interior loop
            residual_only(l, h, alpha, &k.p, &k.zero, &mut k.q);
            let pq = -dot_fine(l, &k.p, &k.q, &mut k.partial);
            // z, p, q, r_old written; dots read 2 arrays each; apply 2; update 5
            self.traffic += bytes0 * (1 + 2 + 2 * 3 + 2 + 5);
            if !(pq > 0.0 && rho > 0.0) {
                res = residual(l, h, alpha, x, b, &mut k.r);
                fresh = true;
                continue;
            }
            let a = rho / pq;
            res = fcg_update(l, a, x, &k.p, &k.q, &mut k.r, &mut k.r_old);
            rho_old = rho;
            fresh = false;
            if res <= target {
                res = residual(l, h, alpha, x, b, &mut k.r);
                self.traffic += 3 * bytes0;
                fresh = true;
            }
        }
        if self.singular {
            remove_mean(&self.levels[0].layout, x);
        }
        SolveStats { cycles, residual: res, target }
    }

    /// Solve `(α − Δ) x = b`; `x` holds the initial guess (warm start) and the fixed
    /// boundary values.
    pub fn solve(&mut self, x: &mut [f64], b: &[f64], alpha: f64, tol: Tolerance) -> SolveStats {
        let bmax = max_unknown(&self.levels[0].layout, b);
        let target = (tol.rel * bmax).max(tol.abs);
        let bytes0 = 8 * self.levels[0].layout.len() as u64;
        self.traffic += 2 * bytes0; // max |b|
        let smooth_only = !runs_vcycles(alpha, self.levels[0].h);
        if !smooth_only {
            // the Krylov solve computes its own initial residual
            if let Some(mut k) = self.krylov.take() {
                let st = self.solve_fcg(&mut k, x, b, alpha, tol, target);
                self.krylov = Some(k);
                return st;
            }
        }
        let mut res = {
            let l0 = &mut self.levels[0];
            residual(&l0.layout, l0.h, alpha, x, b, &mut l0.r)
        };
        self.traffic += 3 * bytes0;
        let mut cycles = 0;
        while (res > target || cycles < tol.min_cycles) && cycles < tol.max_cycles {
            if smooth_only && cycles < SMOOTH_ONLY_MAX {
                self.smooth(x, b, alpha);
            } else {
                self.vcycle(x, b, alpha);
            }
            cycles += 1;
            let l0 = &mut self.levels[0];
            res = residual(&l0.layout, l0.h, alpha, x, b, &mut l0.r);
            self.traffic += 3 * bytes0;
        }
        if self.singular {
            remove_mean(&self.levels[0].layout, x);
        }
        SolveStats { cycles, residual: res, target }
    }

    /// `nu1` red–black sweeps on the finest level only (the cycle of a strongly diagonally
    /// dominant problem, see [`SMOOTH_ONLY_ALPHA_H2`]).
    fn smooth(&mut self, x: &mut [f64], b: &[f64], alpha: f64) {
        let l = &self.levels[0];
        for _ in 0..self.nu1 {
            rbgs(&l.layout, l.h, alpha, x, b, 0);
            rbgs(&l.layout, l.h, alpha, x, b, 1);
        }
        self.traffic += 8 * l.layout.len() as u64 * 2 * 2 * self.nu1 as u64;
    }

    /// One V-cycle on the finest level with the caller's arrays; assumes `levels[0].r` is not
    /// needed on entry.
    fn vcycle(&mut self, x: &mut [f64], b: &[f64], alpha: f64) {
        let nl = self.levels.len();
        // traffic model per level: smoothing half-sweep 2 arrays, residual 3, restriction 1
        // fine + 1 coarse, prolongation 2 fine + 1 coarse; coarsest CG ~ 8 arrays per iteration
        for (n, l) in self.levels.iter().enumerate() {
            let bytes = 8 * l.layout.len() as u64;
            if let Some(c) = self.levels.get(n + 1) {
                let nu = sweeps(self.nu1, l.h, c.h) + sweeps(self.nu2, l.h, c.h);
                self.traffic += bytes * (2 * 2 * nu as u64 + 3 + 1 + 2);
            }
            if n > 0 {
                self.traffic += 2 * bytes;
            }
        }
        if nl == 1 {
            let it = self.coarse_solve(alpha, 0, Some((x, b)));
            self.traffic += 8 * self.levels[0].layout.len() as u64 * (4 + 8 * it as u64);
            return;
        }
        // descend
        for lvl in 0..nl - 1 {
            let (fine, coarse) = self.levels.split_at_mut(lvl + 1);
            let f = &mut fine[lvl];
            let c = &mut coarse[0];
            let (fx, fb): (&mut [f64], &[f64]) = if lvl == 0 { (&mut *x, b) } else { (&mut f.x, &f.b) };
            for _ in 0..sweeps(self.nu1, f.h, c.h) {
                rbgs(&f.layout, f.h, alpha, fx, fb, 0);
                rbgs(&f.layout, f.h, alpha, fx, fb, 1);
            }
            residual_only(&f.layout, f.h, alpha, fx, fb, &mut f.r);
            restrict(&f.layout, &f.r, &c.layout, &mut c.b, ratio(f.h, c.h));
            c.x.iter_mut().for_each(|v| *v = 0.0);
        }
        // coarsest
        {
            let bytes = 8 * self.levels[nl - 1].layout.len() as u64;
            let it = self.coarse_solve(alpha, nl - 1, None);
            self.traffic += bytes * (4 + 8 * it as u64);
        }
        // ascend
        for lvl in (0..nl - 1).rev() {
            let (fine, coarse) = self.levels.split_at_mut(lvl + 1);
            let f = &mut fine[lvl];
            let c = &coarse[0];
            let (fx, fb): (&mut [f64], &[f64]) = if lvl == 0 { (&mut *x, b) } else { (&mut f.x, &f.b) };
            prolong_add(&c.layout, &c.x, &f.layout, fx, ratio(f.h, c.h));
            for _ in 0..sweeps(self.nu2, f.h, c.h) {
                rbgs(&f.layout, f.h, alpha, fx, fb, 1);
                rbgs(&f.layout, f.h, alpha, fx, fb, 0);
            }
        }
    }
}

/// The coarsest pressure operator (α = 0) renumbered by reverse Cuthill–McKee: what
/// [`BandCholesky`] factors once.
struct CoarsestPressure {
    /// The operator's rows in the grid's numbering: (column, coefficient) of every unknown.
    rows: Vec<Vec<(usize, f64)>>,
    /// `order[new]` = the grid-numbered row at position `new`; `pos` its inverse.
    order: Vec<usize>,
    pos: Vec<usize>,
    /// Slot of each renumbered unknown.
    slots: Vec<usize>,
    singular: bool,
}

impl CoarsestPressure {
    fn new(lay: &Layout, h: f64, singular: bool) -> CoarsestPressure {
        let (k0, k1) = lay.k_range();
        let natural: Vec<usize> = lay.unknown.iter().flat_map(|&c| (k0..k1).map(move |k| lay.base(c) + k)).collect();
        let mut index = vec![usize::MAX; lay.len()];
        for (row, &s) in natural.iter().enumerate() {
            index[s] = row;
        }
        let ih2 = 1.0 / (h * h);
        let rows: Vec<Vec<(usize, f64)>> = natural
            .iter()
            .enumerate()
            .map(|(row, &s)| {
                let c = (s / lay.nzv - 1) as u32;
                let k = s % lay.nzv;
                let (nb, sc_in) = nb_bases(lay, c);
                // probe the stencil: coefficient of each stored neighbour
                let mut out = Vec::with_capacity(7);
                let mut push = |idx: usize, w: f64| {
                    let j = index[idx];
                    if j != usize::MAX {
                        out.push((j, -w * ih2));
                    }
                };
                for d in 0..4 {
                    if nb.base[d] != 0 {
                        push(nb.base[d] + k, nb.w[d]);
                    }
                }
                let base = lay.base(c);
                let mut sc = 0.0;
                if k > 0 {
                    push(base + k - 1, 1.0);
                } else {
                    sc += lay.zselfc[0];
                }
                if k + 1 < lay.nzv {
                    push(base + k + 1, 1.0);
                } else {
                    sc += lay.zselfc[1];
                }
                out.push((row, (6.0 - sc_in - sc) * ih2));
                out
            })
            .collect();
        // renumber by reverse Cuthill–McKee: the band of the grid's own order grows with the
        // length of the outlet arm's rows, that of RCM with the cross-section only
        let adj: Vec<Vec<usize>> =
            rows.iter().enumerate().map(|(r, row)| row.iter().map(|&(j, _)| j).filter(|&j| j != r).collect()).collect();
        let order = band::rcm_order(&adj);
        let mut pos = vec![0; order.len()];
        for (new, &old) in order.iter().enumerate() {
            pos[old] = new;
        }
        let slots = order.iter().map(|&old| natural[old]).collect();
        CoarsestPressure { rows, order, pos, slots, singular }
    }

    /// Row `new` of the renumbered operator; a singular (pure Neumann) one gets its first
    /// unknown pinned.
    fn row(&self, new: usize) -> Vec<(usize, f64)> {
        if self.singular && new == 0 {
            return vec![(0, 1.0)];
        }
        let pinned = |j: usize| self.singular && j == 0;
        self.rows[self.order[new]].iter().map(|&(j, v)| (self.pos[j], v)).filter(|&(j, _)| !pinned(j)).collect()
    }

    /// Bytes of its band factor, or 0 where the band is over [`DIRECT_MAX_ENTRIES`] (the
    /// coarsest solve then runs conjugate gradients).
    fn factor_bytes(&self) -> usize {
        let n = self.slots.len();
        let rows: Vec<Vec<(usize, f64)>> = (0..n).map(|i| self.row(i)).collect();
        band::band_entries(n, band::half_bandwidth(&rows), DIRECT_MAX_ENTRIES).map_or(0, |e| 8 * e)
    }
}

/// Memory of the coarsest pressure factor of `geo`'s hierarchy, in bytes (without building
/// the fine levels): `check`'s memory estimate and the multigrid depth reported with it.
pub fn coarsest_factor_bytes(geo: &Geometry) -> Result<usize> {
    let Some(g) = geo.multigrid_hierarchy().pop() else { return Ok(0) };
    let layout = Layout::build(&g, Var::P, false)?;
    Ok(CoarsestPressure::new(&layout, g.h, geo.pressure_is_singular()).factor_bytes())
}

/// Coarsening ratio between a level of spacing `hf` and the next of spacing `hc` (2 or 3).
fn ratio(hf: f64, hc: f64) -> i32 {
    (hc / hf).round() as i32
}

/// Red–black sweeps before (after) the coarse correction on a level of spacing `hf` whose
/// next level has spacing `hc`: `nu`, doubled where the next level is 3 times coarser (the
/// coarse grid then leaves the error between wavelengths 4h and 6h to the smoother, which
/// damps it less per sweep; measured in `converges_fast_on_each_variable`: the asymptotic
/// rate per cycle goes from ≈ 0.24 to ≈ 0.13 with the doubled sweeps on that level).
fn sweeps(nu: usize, hf: f64, hc: f64) -> usize {
    if ratio(hf, hc) == 3 {
        2 * nu
    } else {
        nu
    }
}

/// `b += (inhomogeneous part of −Δ_h's wall ghosts)` for the moving z walls of `l`, so that
/// the homogeneous operator `(α − Δ_h) x = b` imposes the wall values: the ghost beyond a wall
/// with velocity `U_w` is `(8/3) U_w − 2 x_1 + x_2/3` with the second-order closure
/// (`l.zquad`), else `2 U_w − x_1`, and its `U_w` part, times `1/h²`, moves to the right-hand
/// side. No-op for stationary walls, p and w. Use on the finest level only.
pub fn add_wall_source(l: &Layout, b: &mut [f64]) {
    if l.var == Var::W || !l.var.is_velocity() || !l.has_moving_walls() {
        return;
    }
    let c = |side: usize| if l.zquad[side] { 8.0 / 3.0 } else { 2.0 } / (l.h * l.h);
    let (lo, hi) = (c(0) * l.zwall[0], c(1) * l.zwall[1]);
    let last = l.nzv - 1;
    for &col in &l.unknown {
        let o = l.base(col);
        b[o] += lo;
        b[o + last] += hi;
    }
}

/// Max |v| over the unknown slots.
pub fn max_unknown(l: &Layout, v: &[f64]) -> f64 {
    let (k0, k1) = l.k_range();
    l.unknown
        .par_iter()
        .with_min_len(PAR_MIN)
        .map(|&c| {
            let b = l.base(c);
            v[b + k0..b + k1].iter().fold(0.0f64, |m, x| m.max(x.abs()))
        })
        .reduce(|| 0.0, f64::max)
}

/// Dot product over the unknown slots, summed serially in a fixed order: a parallel float sum
/// would depend on rayon's work stealing and make runs irreproducible (it only runs on the
/// small coarsest level).
fn dot_unknown(l: &Layout, a: &[f64], b: &[f64]) -> f64 {
    let (k0, k1) = l.k_range();
    l.unknown
        .iter()
        .map(|&c| {
            let o = l.base(c);
            (k0..k1).map(|k| a[o + k] * b[o + k]).sum::<f64>()
        })
        .sum()
}

/// Σ a·b over the unknown slots of a (fine) level, in parallel but reproducibly: one partial
/// sum per block of [`DOT_BLOCK`] columns, the partials added in block order.
fn dot_fine(l: &Layout, a: &[f64], b: &[f64], partial: &mut [f64]) -> f64 {
    let (k0, k1) = l.k_range();
    partial.par_iter_mut().zip(l.unknown.par_chunks(DOT_BLOCK)).for_each(|(s, cols)| {
        *s = cols
            .iter()
            .map(|&c| {
                let o = l.base(c);
                a[o + k0..o + k1].iter().zip(&b[o + k0..o + k1]).map(|(x, y)| x * y).sum::<f64>()
            })
            .sum();
    });
    partial.iter().sum()
}

/// The unknown columns within two columns of one whose largest |r| exceeds `level`, into
/// `local` (`mark` is a per-column scratch).
fn select_local(l: &Layout, r: &[f64], level: f64, mark: &mut [u8], local: &mut Vec<u32>) {
    let (k0, k1) = l.k_range();
    mark.iter_mut().for_each(|m| *m = 0);
    for &c in &l.unknown {
        let o = l.base(c);
        if r[o + k0..o + k1].iter().any(|v| v.abs() > level) {
            mark[c as usize] = 3;
        }
    }
    for pass in (1..3).rev() {
        for c in 0..l.columns.len() {
            if mark[c] == pass + 1 {
                for &n in &l.columns[c].nb {
                    if n != NONE && mark[n as usize] == 0 {
                        mark[n as usize] = pass;
                    }
                }
            }
        }
    }
    local.clear();
    local.extend(l.unknown.iter().copied().filter(|&c| mark[c as usize] > 0));
}

/// `sweeps` red–black sweeps on the columns `cols`, the colours in `order` (reversed after the
/// V-cycle, as its own smoother does).
#[allow(clippy::too_many_arguments)]
fn local_relax(l: &Layout, h: f64, alpha: f64, z: &mut [f64], r: &[f64], cols: &[u32], sweeps: u32, order: [usize; 2]) {
    for _ in 0..sweeps {
        for color in order {
            rbgs_cols(l, h, alpha, z, r, color, cols);
        }
    }
}

/// `p = z + β p` on the unknown slots.
fn axpy_unknown(l: &Layout, p: &mut [f64], z: &[f64], beta: f64) {
    let (k0, k1) = l.k_range();
    for_each_unknown_column(l, p, |c, _, o| {
        let zb = &z[l.base(c)..];
        for k in k0..k1 {
            o[k] = zb[k] + beta * o[k];
        }
    });
}

/// The conjugate-gradient update on the unknown slots, with `q = −A p`: `r_old = r`,
/// `x += a p`, `r += a q`; returns max |r|.
fn fcg_update(l: &Layout, a: f64, x: &mut [f64], p: &[f64], q: &[f64], r: &mut [f64], r_old: &mut [f64]) -> f64 {
    let (k0, k1) = l.k_range();
    let nzv = l.nzv;
    x[nzv..]
        .par_chunks_mut(nzv)
        .zip(r[nzv..].par_chunks_mut(nzv))
        .zip(r_old[nzv..].par_chunks_mut(nzv))
        .zip(l.columns.par_iter())
        .enumerate()
        .with_min_len(16)
        .map(|(c, (((x, r), ro), col))| {
            if col.status != Status::Unknown {
                return 0.0;
            }
            let o = (c + 1) * nzv;
            let mut m = 0.0f64;
            for k in k0..k1 {
                ro[k] = r[k];
                x[k] += a * p[o + k];
                r[k] += a * q[o + k];
                m = max_abs(m, r[k]);
            }
            m
        })
        .reduce(|| 0.0, f64::max)
}

fn remove_mean(l: &Layout, x: &mut [f64]) {
    let (k0, k1) = l.k_range();
    let n = l.unknown_slots().max(1) as f64;
    let s: f64 = l.unknown.iter().map(|&c| x[l.base(c) + k0..l.base(c) + k1].iter().sum::<f64>()).sum();
    let m = s / n;
    for &c in &l.unknown {
        let o = l.base(c);
        x[o + k0..o + k1].iter_mut().for_each(|v| *v -= m);
    }
}

/// Neighbour sum and the accumulated self-coefficient of slot k of column `c`.
///
/// `get` reads a slot; z-neighbours of cell-type variables fold the wall coefficient in.
#[inline(always)]
fn neighbours(l: &Layout, nb: &Stencil, base: usize, k: usize, get: impl Fn(usize) -> f64) -> (f64, f64) {
    let b = &nb.base;
    let w = &nb.w;
    let mut s = w[0] * get(b[0] + k) + w[1] * get(b[1] + k) + w[2] * get(b[2] + k) + w[3] * get(b[3] + k);
    let mut sc = 0.0;
    if l.var == Var::W {
        s += get(base + k - 1) + get(base + k + 1);
    } else {
        let last = l.nzv - 1;
        if k > 0 {
            s += get(base + k - 1);
        } else {
            sc += l.zselfc[0];
            if l.zquad[0] {
                sc -= 1.0;
                s += get(base + 1) / 3.0;
            }
        }
        if k < last {
            s += get(base + k + 1);
        } else {
            sc += l.zselfc[1];
            if l.zquad[1] {
                sc -= 1.0;
                s += get(base + last - 1) / 3.0;
            }
        }
    }
    (s, sc)
}

/// Neighbour bases and weights of one column, and its in-plane self coefficient.
struct Stencil {
    base: [usize; 4],
    w: [f64; 4],
}

#[inline(always)]
fn nb_bases(l: &Layout, c: u32) -> (Stencil, f64) {
    let col = &l.columns[c as usize];
    (
        Stencil {
            base: [l.base(col.nb[XM]), l.base(col.nb[XP]), l.base(col.nb[YM]), l.base(col.nb[YP])],
            w: [1.0 + col.wq[0], 1.0 + col.wq[1], 1.0 + col.wq[2], 1.0 + col.wq[3]],
        },
        col.selfc.iter().sum::<f64>() + col.sq,
    )
}

/// `out = b − (α − Δ) x` on unknown slots (0 elsewhere); returns max |out|.
pub fn residual(l: &Layout, h: f64, alpha: f64, x: &[f64], b: &[f64], out: &mut [f64]) -> f64 {
    residual_kernel::<true>(l, h, alpha, x, b, out)
}

/// [`residual`] without its maximum (the V-cycle's residual before restriction, whose size
/// nobody reads): the same values, in a loop the compiler can vectorise.
fn residual_only(l: &Layout, h: f64, alpha: f64, x: &[f64], b: &[f64], out: &mut [f64]) {
    residual_kernel::<false>(l, h, alpha, x, b, out);
}

/// `out = b − (α − Δ) x` on unknown slots; with `MAX`, returns max |out| (else 0).
fn residual_kernel<const MAX: bool>(l: &Layout, h: f64, alpha: f64, x: &[f64], b: &[f64], out: &mut [f64]) -> f64 {
    let ih2 = 1.0 / (h * h);
    let nzv = l.nzv;
    out[nzv..]
        .par_chunks_mut(nzv)
        .zip(l.columns.par_iter())
        .enumerate()
        .with_min_len(PAR_MIN)
        .map(|(c, (o, col))| {
            if col.status != Status::Unknown {
                return 0.0;
            }
            let c = c as u32;
            let base = l.base(c);
            let (nb, sc_in) = nb_bases(l, c);
            let (xs, bs) = (&x[base..base + nzv], &b[base..base + nzv]);
            let mut m = 0.0f64;
            // the slots next to a z boundary (cell-type variables), through the general stencil
            for k in z_end_slots(l) {
                let (s, sc) = neighbours(l, &nb, base, k, |i| x[i]);
                let diag = alpha + (6.0 - sc_in - sc) * ih2;
                let r = bs[k] - (diag * xs[k] - s * ih2);
                o[k] = r;
                if MAX {
                    m = max_abs(m, r);
                }
            }
            // the interior slots k = 1 .. nzv − 2: the same arithmetic in the same order, on
            // slices of one length (no bounds check, no branch)
            let Some(len) = nzv.checked_sub(2) else { return m };
            let diag = alpha + (6.0 - sc_in - 0.0) * ih2;
            let [n0, n1, n2, n3] = nb.base.map(|b| &x[b + 1..b + 1 + len]);
            let [w0, w1, w2, w3] = nb.w;
            let (xm, xc, xp) = (&xs[..len], &xs[1..1 + len], &xs[2..2 + len]);
            let (bc, o) = (&bs[1..1 + len], &mut o[1..1 + len]);
            let is_w = l.var == Var::W;
            for i in 0..len {
                let inplane = w0 * n0[i] + w1 * n1[i] + w2 * n2[i] + w3 * n3[i];
                let s = if is_w { inplane + (xm[i] + xp[i]) } else { inplane + xm[i] + xp[i] };
                let r = bc[i] - (diag * xc[i] - s * ih2);
                o[i] = r;
                if MAX {
                    m = max_abs(m, r);
                }
            }
            m
        })
        .reduce(|| 0.0, f64::max)
}

/// `max(m, |r|)` for a running maximum `m` that is never NaN: one compare (the NaN-aware
/// `f64::max` costs a dependent chain of five instructions per slot). A NaN `r` leaves `m` as
/// it is, as `f64::max` would.
#[inline(always)]
fn max_abs(m: f64, r: f64) -> f64 {
    let a = r.abs();
    if a > m {
        a
    } else {
        m
    }
}

/// The slots that [`neighbours`] treats specially: the first and the last slot of a cell-type
/// variable (next to a z wall or mirror plane); none for w, whose unknowns are all interior.
#[inline(always)]
fn z_end_slots(l: &Layout) -> impl Iterator<Item = usize> {
    let ends = if l.var == Var::W {
        0
    } else if l.nzv > 1 {
        2
    } else {
        1
    };
    let last = l.nzv - 1;
    (0..ends).map(move |e| if e == 0 { 0 } else { last })
}

/// `out = (α − Δ) x` on unknown slots.
fn apply(l: &Layout, h: f64, alpha: f64, x: &[f64], out: &mut [f64]) {
    let ih2 = 1.0 / (h * h);
    let (k0, k1) = l.k_range();
    for_each_unknown_column(l, out, |c, _, o| {
        let base = l.base(c);
        let (nb, sc_in) = nb_bases(l, c);
        for k in k0..k1 {
            let (s, sc) = neighbours(l, &nb, base, k, |i| x[i]);
            o[k] = (alpha + (6.0 - sc_in - sc) * ih2) * x[base + k] - s * ih2;
        }
    });
}

/// One red-black Gauss–Seidel half-sweep over the slots of `color`.
pub fn rbgs(l: &Layout, h: f64, alpha: f64, x: &mut [f64], b: &[f64], color: usize) {
    rbgs_cols(l, h, alpha, x, b, color, &l.unknown);
}

/// [`rbgs`] on the unknown columns `cols` only.
fn rbgs_cols(l: &Layout, h: f64, alpha: f64, x: &mut [f64], b: &[f64], color: usize, cols: &[u32]) {
    let ih2 = 1.0 / (h * h);
    let (k0, k1) = l.k_range();
    let nzv = l.nzv;
    let is_w = l.var == Var::W;
    let ptr = SyncPtr(x.as_mut_ptr());
    let len = x.len();
    cols.par_iter().with_min_len(PAR_MIN).for_each(|&c| {
        let p = ptr;
        // copies: the loop below writes through a raw pointer, so anything it reads through a
        // reference would be reloaded from memory at every slot
        let (alpha, ih2, nzv, k1) = (alpha, ih2, nzv, k1);
        let col = &l.columns[c as usize];
        let base = l.base(c);
        let (nb, sc_in) = nb_bases(l, c);
        let parity = ((col.i + col.j) as usize + color) & 1;
        // SAFETY: indices are < len by construction of the layout; see `SyncPtr`.
        let get = |i: usize| unsafe {
            debug_assert!(i < len);
            *p.0.add(i)
        };
        // the slots next to a z boundary of a cell-type variable, through the general stencil
        for k in z_end_slots(l) {
            if k & 1 == parity {
                let (s, sc) = neighbours(l, &nb, base, k, get);
                let inv_diag = 1.0 / (alpha + (6.0 - sc_in - sc) * ih2);
                unsafe {
                    *p.0.add(base + k) = (b[base + k] + s * ih2) * inv_diag;
                }
            }
        }
        // the interior slots of this colour: the same arithmetic in the same order, no branch
        // one division per column: the interior slots share the diagonal
        let inv_diag = 1.0 / (alpha + (6.0 - sc_in - 0.0) * ih2);
        let [b0, b1, b2, b3] = nb.base;
        let [w0, w1, w2, w3] = nb.w;
        let bs = &b[base..base + nzv];
        let mut k = k0 + ((k0 + parity) & 1);
        if k == 0 {
            k = 2; // slot 0 of a cell-type variable is a z-end slot, done above
        }
        let end = if is_w { k1 } else { nzv.saturating_sub(1) };
        while k < end {
            let inplane = w0 * get(b0 + k) + w1 * get(b1 + k) + w2 * get(b2 + k) + w3 * get(b3 + k);
            let s = if is_w {
                inplane + (get(base + k - 1) + get(base + k + 1))
            } else {
                inplane + get(base + k - 1) + get(base + k + 1)
            };
            unsafe {
                *p.0.add(base + k) = (bs[k] + s * ih2) * inv_diag;
            }
            k += 2;
        }
    });
}

/// Conjugate gradients on the unknown slots (coarsest level); returns the iterations done.
/// `r` and `scratch` are work arrays.
#[allow(clippy::too_many_arguments)]
fn cg(
    l: &Layout,
    h: f64,
    alpha: f64,
    x: &mut [f64],
    b: &[f64],
    r: &mut [f64],
    scratch: [&mut Vec<f64>; 3],
    singular: bool,
) -> usize {
    let (k0, k1) = l.k_range();
    let [p, q, bb] = scratch;
    bb.copy_from_slice(b);
    if singular {
        remove_mean(l, bb);
    }
    let bb: &[f64] = bb;
    residual(l, h, alpha, x, bb, r);
    let bnorm = dot_unknown(l, bb, bb).sqrt();
    if bnorm == 0.0 {
        return 0;
    }
    p.copy_from_slice(r);
    let mut rr = dot_unknown(l, r, r);
    let n = l.unknown_slots();
    let mut it = 0;
    while it < (4 * n).max(50) {
        if rr.sqrt() <= 1e-12 * bnorm {
            break;
        }
        it += 1;
        apply(l, h, alpha, p, q);
        let pq = dot_unknown(l, p, q);
        if pq <= 0.0 {
            break;
        }
        let a = rr / pq;
        for &c in &l.unknown {
            let o = l.base(c);
            for k in k0..k1 {
                x[o + k] += a * p[o + k];
                r[o + k] -= a * q[o + k];
            }
        }
        if singular {
            remove_mean(l, r);
        }
        let rr_new = dot_unknown(l, r, r);
        let beta = rr_new / rr;
        rr = rr_new;
        for &c in &l.unknown {
            let o = l.base(c);
            for k in k0..k1 {
                p[o + k] = r[o + k] + beta * p[o + k];
            }
        }
    }
    it
}

/// 1D restriction weights for the coarsening ratio `r` (2 or 3): (fine offset from r·I,
/// weight). Cell-type directions average the r children; face-type directions use full
/// weighting, the transpose of linear interpolation over r (1/4, 1/2, 1/4 for r = 2;
/// 1, 2, 3, 2, 1 over 9 for r = 3).
fn restrict_weights(node: bool, r: i32) -> &'static [(i32, f64)] {
    match (node, r) {
        (true, 3) => &[(-2, 1.0 / 9.0), (-1, 2.0 / 9.0), (0, 3.0 / 9.0), (1, 2.0 / 9.0), (2, 1.0 / 9.0)],
        (false, 3) => &[(0, 1.0 / 3.0), (1, 1.0 / 3.0), (2, 1.0 / 3.0)],
        (true, _) => &[(-1, 0.25), (0, 0.5), (1, 0.25)],
        (false, _) => &[(0, 0.5), (1, 0.5)],
    }
}

/// Coarse right-hand side = restriction of the fine residual (coarsening ratio `ratio`).
fn restrict(fl: &Layout, r: &[f64], cl: &Layout, cb: &mut [f64], ratio: i32) {
    let nd = fl.var.node_dir();
    let wx = restrict_weights(nd == Some(0), ratio);
    let wy = restrict_weights(nd == Some(1), ratio);
    let wz = restrict_weights(nd == Some(2), ratio);
    let nzv_c = cl.nzv;
    let nzv_f = fl.nzv as i32;
    cb[nzv_c..].par_chunks_mut(nzv_c).zip(cl.columns.par_iter()).with_min_len(PAR_MIN).for_each(|(o, col)| {
        if col.status != Status::Unknown {
            o.iter_mut().for_each(|v| *v = 0.0);
            return;
        }
        let (k0, k1) = cl.k_range();
        o.iter_mut().for_each(|v| *v = 0.0);
        for &(dx, ax) in wx {
            for &(dy, ay) in wy {
                let Some(fc) = fl.col_at(ratio * col.i + dx, ratio * col.j + dy) else { continue };
                if fl.columns[fc as usize].status != Status::Unknown {
                    continue;
                }
                let fb = fl.base(fc);
                let axy = ax * ay;
                for (k, ok) in o.iter_mut().enumerate().take(k1).skip(k0) {
                    let mut s = 0.0;
                    for &(dz, az) in wz {
                        let fk = ratio * k as i32 + dz;
                        if fk >= 0 && fk < nzv_f {
                            s += az * r[fb + fk as usize];
                        }
                    }
                    *ok += axy * s;
                }
            }
        }
    });
}

/// The in-plane bilinear corners of a coarse column `c` toward (dx, dy), resolved once per
/// column: c00 is the column itself, c10 and c01 its neighbours, c11 the diagonal one, reached
/// through c01 (or through c10 when c01 is a boundary image); a boundary image scales the
/// corner it is taken from.
struct Corners {
    base: usize,
    c10: Nb,
    c01: Nb,
    c11: Nb,
    c11_from_c10: bool,
}

impl Corners {
    #[inline(always)]
    fn new(l: &Layout, c: u32, dx: usize, dy: usize) -> Corners {
        let (c10, n10) = l.nb_recipe(c, dx);
        let (c01, n01) = l.nb_recipe(c, dy);
        let (c11, c11_from_c10) = if n01 != NONE {
            (l.nb_recipe(n01, dx).0, false)
        } else if n10 != NONE {
            (l.nb_recipe(n10, dy).0, true)
        } else {
            (Nb::Scale(l.columns[c as usize].selfc[dx]), false)
        };
        Corners { base: l.base(c), c10, c01, c11, c11_from_c10 }
    }

    /// (c00, c10, c01, c11) at coarse slot k.
    #[inline(always)]
    fn at(&self, x: &[f64], k: usize) -> [f64; 4] {
        let c00 = x[self.base + k];
        let c10 = self.c10.get(x, k, c00);
        let c01 = self.c01.get(x, k, c00);
        let c11 = self.c11.get(x, k, if self.c11_from_c10 { c10 } else { c01 });
        [c00, c10, c01, c11]
    }
}

/// 1D prolongation for the coarsening ratio `r` (2 or 3), linear: (coarse index, neighbour
/// direction sign, main weight, neighbour weight).
#[inline(always)]
fn prolong_1d(f: i32, node: bool, r: i32) -> (i32, i32, f64, f64) {
    let ci = f.div_euclid(r);
    let m = f.rem_euclid(r);
    match (node, r) {
        // faces: fine face r·I + m lies m/r of the way to coarse face I + 1
        (true, 3) => match m {
            0 => (ci, 1, 1.0, 0.0),
            1 => (ci, 1, 2.0 / 3.0, 1.0 / 3.0),
            _ => (ci, 1, 1.0 / 3.0, 2.0 / 3.0),
        },
        // cells: the middle child shares the coarse centre, the outer ones lie 1/3 towards
        // the neighbour
        (false, 3) => match m {
            1 => (ci, 1, 1.0, 0.0),
            0 => (ci, -1, 2.0 / 3.0, 1.0 / 3.0),
            _ => (ci, 1, 2.0 / 3.0, 1.0 / 3.0),
        },
        (true, _) if m == 1 => (ci, 1, 0.5, 0.5),
        (true, _) => (ci, 1, 1.0, 0.0),
        (false, _) if m == 1 => (ci, 1, 0.75, 0.25),
        (false, _) => (ci, -1, 0.75, 0.25),
    }
}

/// Fine x += interpolated coarse correction, on the fine unknown slots.
pub(super) fn prolong_add(cl: &Layout, cx: &[f64], fl: &Layout, fx: &mut [f64], ratio: i32) {
    let nd = fl.var.node_dir();
    let nzv_f = fl.nzv;
    let nz_c = cl.nzv as i32;
    let zs = cl.zselfc;
    fx[nzv_f..].par_chunks_mut(nzv_f).zip(fl.columns.par_iter()).with_min_len(PAR_MIN).for_each(|(o, col)| {
        if col.status != Status::Unknown {
            return;
        }
        let (ci, sx, wx0, wx1) = prolong_1d(col.i, nd == Some(0), ratio);
        let (cj, sy, wy0, wy1) = prolong_1d(col.j, nd == Some(1), ratio);
        // coarse column containing (or at) this fine column; periodic wrap by col_at
        let Some(cc) = cl.col_at(ci, cj) else { return };
        let dx = if sx > 0 { XP } else { XM };
        let dy = if sy > 0 { YP } else { YM };
        let w = [wx0 * wy0, wx1 * wy0, wx0 * wy1, wx1 * wy1];
        let corners = Corners::new(cl, cc, dx, dy);
        // the in-plane interpolated coarse value at coarse slot kc; the fine slots k = 2kc−1 ..
        // 2kc+2 (ratio 2) all read it, so each is computed once: the two needed at a time (kc and kc ± 1)
        // have different parities and sit in a two-entry cache indexed by parity
        let plane = |kc: usize| {
            let a = corners.at(cx, kc);
            w[0] * a[0] + w[1] * a[1] + w[2] * a[2] + w[3] * a[3]
        };
        let mut cache = [(usize::MAX, 0.0); 2];
        let mut value = |kc: usize| {
            let e = &mut cache[kc & 1];
            if e.0 != kc {
                *e = (kc, plane(kc));
            }
            e.1
        };
        let (k0, k1) = fl.k_range();
        for (k, ok) in o.iter_mut().enumerate().take(k1).skip(k0) {
            let (kc, sz, wz0, wz1) = prolong_1d(k as i32, nd == Some(2), ratio);
            let kn = kc + sz;
            let va = value(kc as usize);
            let vb = if wz1 == 0.0 {
                0.0
            } else if kn >= 0 && kn < nz_c {
                value(kn as usize)
            } else {
                zs[usize::from(kn >= 0)] * va
            };
            *ok += wz0 * va + wz1 * vb;
        }
    });
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::fluid::grid::Row;

    fn duct(n: usize, len: usize, periodic: bool) -> Geometry {
        Geometry {
            h: 1.0 / n as f64,
            nz: n,
            rows: vec![Row { x0: 0, x1: n as i32, outlet: false }; len],
            periodic_y: periodic,
            inlet: false,
            origin: [0.0; 3],
            z_wall_velocity: [[0.0; 2]; 2],
            free_slip_x: false,
            mirror_z: false,
        }
    }

    /// The Krylov-accelerated solve (flexible CG preconditioned by one V-cycle, with and
    /// without local relaxation) meets the same target as plain V-cycles, agrees with their
    /// solution to the tolerance, and needs no more cycles; on the pressure problem of the
    /// 12-across duct with a point-like source (the spread force's sharp residual), fewer.
    #[test]
    fn krylov_solves_match_vcycles_in_fewer_cycles() {
        let mut by_three = duct(18, 36, false);
        by_three.rows.iter_mut().for_each(|r| r.outlet = true);
        by_three.mirror_z = true;
        for g in [duct(12, 24, true), by_three] {
            for (var, alpha) in [(Var::P, 0.0), (Var::U, 1.0), (Var::W, 1.0)] {
                let singular = var == Var::P && g.pressure_is_singular();
                let l = Multigrid::new(&g, var, singular).unwrap().layout().clone();
                let mut b = vec![0.0; l.len()];
                let (k0, k1) = l.k_range();
                for &c in &l.unknown {
                    let col = l.columns[c as usize];
                    for k in k0..k1 {
                        let smooth = ((col.i * 7 + col.j * 3 + k as i32 * 5) % 11) as f64 - 5.0;
                        let spike =
                            if (col.i - 5).abs() <= 1 && (col.j - 12).abs() <= 1 && k == k0 + 2 { 400.0 } else { 0.0 };
                        b[l.base(c) + k] = smooth + spike;
                    }
                }
                if singular {
                    remove_mean(&l, &mut b);
                }
                let tol = Tolerance { rel: 1e-9, abs: 0.0, max_cycles: 40, min_cycles: 0 };
                let mut plain = Multigrid::new(&g, var, singular).unwrap();
                let mut x0 = vec![0.0; l.len()];
                let s0 = plain.solve(&mut x0, &b, alpha, tol);
                assert!(s0.residual <= s0.target, "{var:?}: {s0:?}");
                for local in [0, 4] {
                    let mut mg = Multigrid::new(&g, var, singular).unwrap();
                    mg.set_krylov(true, local);
                    assert!(mg.krylov());
                    let mut x = vec![0.0; l.len()];
                    let s = mg.solve(&mut x, &b, alpha, tol);
                    assert!(s.residual <= s.target, "{var:?} local {local}: {s:?}");
                    assert!(
                        s.cycles <= s0.cycles,
                        "{var:?} local {local}: {} Krylov cycles against {}",
                        s.cycles,
                        s0.cycles
                    );
                    if var == Var::P {
                        assert!(
                            s.cycles < s0.cycles,
                            "pressure, local {local}: {} Krylov cycles against {}",
                            s.cycles,
                            s0.cycles
                        );
                    }
                    // both solutions within the tolerance of the exact one: their difference is
                    // bounded by the residual target over the smallest eigenvalue (≈ h²-scaled)
                    let lr = &l;
                    let dmax = lr
                        .unknown
                        .iter()
                        .flat_map(|&c| (k0..k1).map(move |k| lr.base(c) + k))
                        .map(|i| (x[i] - x0[i]).abs())
                        .fold(0.0, f64::max);
                    let xmax = max_unknown(&l, &x0);
                    assert!(dmax <= 1e-6 * xmax, "{var:?} local {local}: solutions differ by {dmax:e} (max {xmax:e})");
                }
            }
        }
    }

    /// Geometries that exercise every boundary branch of the stencil: no-slip walls with the
    /// second-order closure, a mirror plane, moving z walls, free-slip x planes, an outlet.
    pub(crate) fn boundary_zoo() -> Vec<(Geometry, bool)> {
        let mut out = Vec::new();
        for (n, quad) in [(8, true), (8, false), (1, false), (2, true)] {
            out.push((duct(n, 6, true), quad));
        }
        let mut g = duct(6, 6, false);
        g.mirror_z = true;
        g.rows[5].outlet = true;
        out.push((g, true));
        let mut g = duct(6, 4, true);
        g.free_slip_x = true;
        g.z_wall_velocity = [[0.3, -1.0], [-0.7, 2.0]];
        out.push((g, true));
        out
    }

    pub(crate) fn pseudo_random(len: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..len)
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect()
    }

    /// The residual and the smoother run a branch-free interior loop and send only the z-end
    /// slots through the general stencil ([`neighbours`]); on every boundary kind and every
    /// variable they give the general stencil's values bit for bit.
    #[test]
    fn interior_loops_match_the_general_stencil_bit_for_bit() {
        for (g, quad) in boundary_zoo() {
            for var in [Var::P, Var::U, Var::V, Var::W] {
                let l = Layout::build(&g, var, quad).unwrap();
                let (k0, k1) = l.k_range();
                let mut x = pseudo_random(l.len(), 1);
                x[..l.nzv].iter_mut().for_each(|v| *v = 0.0); // the zero column
                let b = pseudo_random(l.len(), 2);
                let (h, alpha) = (g.h, 0.7);
                let ih2 = 1.0 / (h * h);
                // residual
                let mut r = vec![0.0; l.len()];
                let rmax = residual(&l, h, alpha, &x, &b, &mut r);
                let mut r_only = vec![0.0; l.len()];
                residual_only(&l, h, alpha, &x, &b, &mut r_only);
                let mut want_max = 0.0f64;
                for &c in &l.unknown {
                    let base = l.base(c);
                    let (nb, sc_in) = nb_bases(&l, c);
                    for k in k0..k1 {
                        let (s, sc) = neighbours(&l, &nb, base, k, |i| x[i]);
                        let diag = alpha + (6.0 - sc_in - sc) * ih2;
                        let want = b[base + k] - (diag * x[base + k] - s * ih2);
                        let what = format!("{var:?} nz {} quad {quad} column {c} k {k}", g.nz);
                        assert_eq!(r[base + k].to_bits(), want.to_bits(), "residual {what}");
                        assert_eq!(r_only[base + k].to_bits(), want.to_bits(), "residual_only {what}");
                        want_max = want_max.max(want.abs());
                    }
                }
                assert_eq!(rmax.to_bits(), want_max.to_bits(), "{var:?}: max |r|");
                // one red and one black half-sweep against a serial general-stencil sweep
                let mut fast = x.clone();
                let mut slow = x.clone();
                for color in [0, 1] {
                    rbgs(&l, h, alpha, &mut fast, &b, color);
                    for &c in &l.unknown {
                        let col = l.columns[c as usize];
                        let base = l.base(c);
                        let (nb, sc_in) = nb_bases(&l, c);
                        let parity = ((col.i + col.j) as usize + color) & 1;
                        for k in (k0..k1).filter(|k| k & 1 == parity) {
                            let (s, sc) = neighbours(&l, &nb, base, k, |i| slow[i]);
                            let diag = alpha + (6.0 - sc_in - sc) * ih2;
                            slow[base + k] = (b[base + k] + s * ih2) * (1.0 / diag);
                        }
                    }
                    let same = fast.iter().zip(&slow).all(|(a, b)| a.to_bits() == b.to_bits());
                    assert!(same, "{var:?} nz {} quad {quad}: rbgs colour {color} differs", g.nz);
                }
            }
        }
    }

    /// At the threshold `α h² = 6` a smoothing-only cycle (two red–black sweeps) cuts the
    /// residual by at least 4× on every boundary kind and variable (the bound of
    /// [`SMOOTH_ONLY_ALPHA_H2`] gives ≈ 10× and more), and the solve takes that path and meets
    /// a tight tolerance without falling back to V-cycles.
    #[test]
    fn smoothing_only_cycles_converge_at_the_threshold() {
        for (g, _) in boundary_zoo().into_iter().filter(|(g, _)| g.nz >= 2) {
            for var in [Var::P, Var::U, Var::V, Var::W] {
                let mut mg = Multigrid::new(&g, var, false).unwrap();
                let alpha = SMOOTH_ONLY_ALPHA_H2 / (g.h * g.h);
                let l = mg.layout().clone();
                if l.unknown.is_empty() {
                    continue;
                }
                let b = pseudo_random(l.len(), 3);
                let mut x = vec![0.0; l.len()];
                let mut r = vec![0.0; l.len()];
                let mut prev = residual(&l, g.h, alpha, &x, &b, &mut r);
                for cycle in 0..4 {
                    mg.smooth(&mut x, &b, alpha);
                    let now = residual(&l, g.h, alpha, &x, &b, &mut r);
                    assert!(now <= 0.25 * prev, "{var:?} nz {} cycle {cycle}: {prev:e} -> {now:e}", g.nz);
                    prev = now;
                }
                let mut x = vec![0.0; l.len()];
                let tol = Tolerance { rel: 1e-8, abs: 0.0, max_cycles: 50, min_cycles: 0 };
                let st = mg.solve(&mut x, &b, alpha, tol);
                assert!(st.residual <= st.target && st.cycles <= SMOOTH_ONLY_MAX, "{var:?} nz {}: {st:?}", g.nz);
            }
        }
    }

    /// With the wall source, a field linear in z between the wall velocities is an exact
    /// discrete harmonic function, for u and v, with and without the second-order closure,
    /// next to free-slip planes too.
    #[test]
    fn wall_source_makes_couette_exact() {
        let n = 8;
        let mut g = duct(n, 8, true);
        g.free_slip_x = true;
        g.z_wall_velocity = [[0.3, -1.0], [-0.7, 2.0]];
        let lz = n as f64 * g.h;
        for var in [Var::U, Var::V] {
            let a = if var == Var::U { 0 } else { 1 };
            let (lo, hi) = (g.z_wall_velocity[0][a], g.z_wall_velocity[1][a]);
            for quad in [false, true] {
                let l = Layout::build(&g, var, quad).unwrap();
                let mut x = vec![0.0; l.len()];
                for c in 0..l.columns.len() as u32 {
                    for k in 0..l.nzv {
                        let z = (k as f64 + 0.5) * g.h;
                        x[l.base(c) + k] = lo + (hi - lo) * z / lz;
                    }
                }
                let mut b = vec![0.0; l.len()];
                add_wall_source(&l, &mut b);
                let mut r = vec![0.0; l.len()];
                let res = residual(&l, g.h, 0.0, &x, &b, &mut r);
                assert!(res < 1e-11, "{var:?} quad {quad}: residual {res:e}");
            }
        }
    }

    /// `check`'s estimate of the coarsest pressure factor is the factor the solver builds, on
    /// a corner that stops at 9 cells across (24 cells per diameter, half grid) and on a
    /// periodic duct.
    #[test]
    fn coarsest_factor_estimate_is_the_built_factor() {
        let corner = crate::scene::upper_half(&crate::scene::corner_geometry(36, 6.0, 9.0)).unwrap();
        for (g, singular) in [(corner, false), (duct(12, 24, true), true)] {
            let mg = Multigrid::new(&g, Var::P, singular).unwrap();
            let built = mg.direct.as_ref().map(|(f, _)| f.bytes()).unwrap_or(0);
            assert!(built > 0);
            assert_eq!(coarsest_factor_bytes(&g).unwrap(), built);
        }
    }

    /// The multigrid reduces the residual of a Helmholtz and of a singular Poisson problem by
    /// a large factor per cycle, between no-slip and between free-slip x walls, and with a
    /// level coarsened by 3 (with an outlet and a mirror plane).
    #[test]
    fn converges_fast_on_each_variable() {
        let mut free_slip = duct(12, 24, true);
        free_slip.free_slip_x = true;
        // 18 across: halved to 9, then divided by 3 (the hierarchy of 12, 24, 48 cells per
        // diameter)
        let mut by_three = duct(18, 36, false);
        by_three.rows.iter_mut().for_each(|r| r.outlet = true); // an outlet face at x = 18 h
        by_three.mirror_z = true;
        assert_eq!(by_three.multigrid_hierarchy().iter().map(|g| g.nz).collect::<Vec<_>>(), [18, 9, 3]);
        for (g, var) in [duct(12, 24, true), free_slip, duct(18, 36, true), by_three]
            .iter()
            .flat_map(|g| [Var::P, Var::U, Var::V, Var::W].map(|v| (g.clone(), v)))
        {
            for alpha in [0.0, 1.0, 1e4] {
                let singular = var == Var::P && alpha == 0.0 && g.pressure_is_singular();
                let mut mg = Multigrid::new(&g, var, singular).unwrap();
                assert!(mg.n_levels() >= 3);
                let l = mg.layout().clone();
                let mut b = vec![0.0; l.len()];
                for &c in &l.unknown {
                    let col = l.columns[c as usize];
                    let (k0, k1) = l.k_range();
                    for k in k0..k1 {
                        b[l.base(c) + k] = ((col.i * 7 + col.j * 3 + k as i32 * 5) % 11) as f64 - 5.0;
                    }
                }
                if singular {
                    remove_mean(&l, &mut b);
                }
                let mut x = vec![0.0; l.len()];
                let st = mg.solve(&mut x, &b, alpha, Tolerance { rel: 1e-10, abs: 0.0, max_cycles: 40, min_cycles: 0 });
                let fs = g.free_slip_x;
                assert!(st.residual <= st.target, "{var:?} α={alpha} free-slip {fs}: {st:?}");
                assert!(st.cycles <= 14, "{var:?} α={alpha} free-slip {fs}: too many cycles {st:?}");
            }
        }
    }
}
