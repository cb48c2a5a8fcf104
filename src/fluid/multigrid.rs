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
//! * Coarse operators are rediscretised on the coarse grid (spacing 2h). Levels stop when the
//!   grid no longer halves exactly (3 cells across the duct for N = 3·2^k).
//! * Coarsest level: for the pressure (α = 0, fixed operator) a banded Cholesky factor computed
//!   once ([`super::band`]); for the viscous problems conjugate gradients to 1e−12 relative
//!   (with no-slip walls across the duct their coarsest operator is well conditioned, κ ≈ 6).
//!   Plain smoothing would stall on the long, thin coarsest grid of an arm.
//! * Singular problems (pure Neumann/periodic pressure of the periodic duct): the mean is
//!   removed from the coarsest right-hand side and from the final solution.
//!
//! * Moving z walls: the operator is always the homogeneous one (wall value 0 in every ghost);
//!   the inhomogeneous part of the wall ghost is a known source that [`add_wall_source`] adds
//!   to the finest right-hand side. Coarse levels solve for corrections, whose boundary data
//!   are homogeneous, so nothing else changes.
//!
//! Stopping rule: `max|b − A x| ≤ max(rel · max|b|, abs)` on the unknown slots, at most
//! `max_cycles` V-cycles; the solve reports cycles and the final residual.

use super::band::BandCholesky;
use super::grid::{for_each_unknown_column, Geometry, Layout, Status, Var, NONE, XM, XP, YM, YP};
use crate::error::Result;
use rayon::prelude::*;

/// Outcome of one solve.
#[derive(Clone, Copy, Debug, Default)]
pub struct SolveStats {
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

/// Minimum columns per rayon task: enough work to amortise scheduling.
const PAR_MIN: usize = 32;

impl Multigrid {
    /// Build the hierarchy of `var` from the finest geometry down to the last exact halving.
    pub fn new(geo: &Geometry, var: Var, singular: bool) -> Result<Multigrid> {
        let grids = geo.multigrid_hierarchy();
        let mut levels = Vec::with_capacity(grids.len());
        for (n, g) in grids.iter().enumerate() {
            // second-order wall closure on the finest level only (when there are coarse ones)
            let first = n == 0;
            let layout = Layout::build(g, var, first && grids.len() > 1)?;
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
        let lay = &l.layout;
        let (k0, k1) = lay.k_range();
        let mut slots = Vec::new();
        let mut index = vec![usize::MAX; lay.len()];
        for &c in &lay.unknown {
            for k in k0..k1 {
                index[lay.base(c) + k] = slots.len();
                slots.push(lay.base(c) + k);
            }
        }
        let ih2 = 1.0 / (l.h * l.h);
        let singular = self.singular;
        let entries = |row: usize| -> Vec<(usize, f64)> {
            if singular && row == 0 {
                return vec![(0, 1.0)];
            }
            let s = slots[row];
            let c = (s / lay.nzv - 1) as u32;
            let k = s % lay.nzv;
            let (nb, sc_in) = nb_bases(lay, c);
            // probe the stencil: coefficient of each stored neighbour
            let mut out = Vec::with_capacity(7);
            let mut push = |idx: usize, w: f64| {
                let j = index[idx];
                if j != usize::MAX && !(singular && j == 0) {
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
        };
        if let Some(f) = BandCholesky::factor(slots.len(), &entries, 1 << 24) {
            self.direct = Some((f, slots));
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

    /// Solve `(α − Δ) x = b`; `x` holds the initial guess (warm start) and the fixed
    /// boundary values.
    pub fn solve(&mut self, x: &mut [f64], b: &[f64], alpha: f64, tol: Tolerance) -> SolveStats {
        let bmax = max_unknown(&self.levels[0].layout, b);
        let target = (tol.rel * bmax).max(tol.abs);
        let bytes0 = 8 * self.levels[0].layout.len() as u64;
        self.traffic += 2 * bytes0; // max |b|
        let mut res = {
            let l0 = &mut self.levels[0];
            residual(&l0.layout, l0.h, alpha, x, b, &mut l0.r)
        };
        self.traffic += 3 * bytes0;
        let mut cycles = 0;
        while (res > target || cycles < tol.min_cycles) && cycles < tol.max_cycles {
            self.vcycle(x, b, alpha);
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

    /// One V-cycle on the finest level with the caller's arrays; assumes `levels[0].r` is not
    /// needed on entry.
    fn vcycle(&mut self, x: &mut [f64], b: &[f64], alpha: f64) {
        let nl = self.levels.len();
        // traffic model per level: smoothing half-sweep 2 arrays, residual 3, restriction 1
        // fine + 1 coarse, prolongation 2 fine + 1 coarse; coarsest CG ~ 8 arrays per iteration
        for (n, l) in self.levels.iter().enumerate() {
            let bytes = 8 * l.layout.len() as u64;
            if n + 1 < nl {
                self.traffic += bytes * (2 * 2 * (self.nu1 + self.nu2) as u64 + 3 + 1 + 2);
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
            for _ in 0..self.nu1 {
                rbgs(&f.layout, f.h, alpha, fx, fb, 0);
                rbgs(&f.layout, f.h, alpha, fx, fb, 1);
            }
            residual(&f.layout, f.h, alpha, fx, fb, &mut f.r);
            restrict(&f.layout, &f.r, &c.layout, &mut c.b);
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
            prolong_add(&c.layout, &c.x, &f.layout, fx);
            for _ in 0..self.nu2 {
                rbgs(&f.layout, f.h, alpha, fx, fb, 1);
                rbgs(&f.layout, f.h, alpha, fx, fb, 0);
            }
        }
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
    let ih2 = 1.0 / (h * h);
    let nzv = l.nzv;
    let (k0, k1) = l.k_range();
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
            let mut m = 0.0f64;
            for k in k0..k1 {
                let (s, sc) = neighbours(l, &nb, base, k, |i| x[i]);
                let diag = alpha + (6.0 - sc_in - sc) * ih2;
                let r = b[base + k] - (diag * x[base + k] - s * ih2);
                o[k] = r;
                m = m.max(r.abs());
            }
            m
        })
        .reduce(|| 0.0, f64::max)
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
    let ih2 = 1.0 / (h * h);
    let (k0, k1) = l.k_range();
    let ptr = SyncPtr(x.as_mut_ptr());
    let len = x.len();
    l.unknown.par_iter().with_min_len(PAR_MIN).for_each(|&c| {
        let p = ptr;
        let col = &l.columns[c as usize];
        let base = l.base(c);
        let (nb, sc_in) = nb_bases(l, c);
        let parity = ((col.i + col.j) as usize + color) & 1;
        let mut k = k0 + ((k0 + parity) & 1);
        while k < k1 {
            // SAFETY: indices are < len by construction of the layout; see `SyncPtr`.
            let get = |i: usize| unsafe {
                debug_assert!(i < len);
                *p.0.add(i)
            };
            let (s, sc) = neighbours(l, &nb, base, k, get);
            let diag = alpha + (6.0 - sc_in - sc) * ih2;
            unsafe {
                *p.0.add(base + k) = (b[base + k] + s * ih2) / diag;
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

/// 1D transfer weights: (fine offset from 2I, weight).
fn restrict_weights(node: bool) -> &'static [(i32, f64)] {
    if node {
        &[(-1, 0.25), (0, 0.5), (1, 0.25)]
    } else {
        &[(0, 0.5), (1, 0.5)]
    }
}

/// Coarse right-hand side = restriction of the fine residual.
fn restrict(fl: &Layout, r: &[f64], cl: &Layout, cb: &mut [f64]) {
    let nd = fl.var.node_dir();
    let wx = restrict_weights(nd == Some(0));
    let wy = restrict_weights(nd == Some(1));
    let wz = restrict_weights(nd == Some(2));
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
                let Some(fc) = fl.col_at(2 * col.i + dx, 2 * col.j + dy) else { continue };
                if fl.columns[fc as usize].status != Status::Unknown {
                    continue;
                }
                let fb = fl.base(fc);
                let axy = ax * ay;
                for (k, ok) in o.iter_mut().enumerate().take(k1).skip(k0) {
                    let mut s = 0.0;
                    for &(dz, az) in wz {
                        let fk = 2 * k as i32 + dz;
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

/// In-plane bilinear corner values at coarse slot k: (c00, c10, c01, c11).
#[inline(always)]
fn plane_corners(l: &Layout, x: &[f64], c: u32, dx: usize, dy: usize, k: usize) -> [f64; 4] {
    let c00 = x[l.base(c) + k];
    let (c10, n10) = l.nb_value(x, c, dx, k, c00);
    let (c01, n01) = l.nb_value(x, c, dy, k, c00);
    let c11 = if n01 != NONE {
        l.nb_value(x, n01, dx, k, c01).0
    } else if n10 != NONE {
        l.nb_value(x, n10, dy, k, c10).0
    } else {
        l.columns[c as usize].selfc[dx] * c01
    };
    [c00, c10, c01, c11]
}

/// 1D prolongation: (coarse index, neighbour direction sign, main weight, neighbour weight).
#[inline(always)]
fn prolong_1d(f: i32, node: bool) -> (i32, i32, f64, f64) {
    let ci = f.div_euclid(2);
    let odd = f.rem_euclid(2) == 1;
    if node {
        if odd {
            (ci, 1, 0.5, 0.5)
        } else {
            (ci, 1, 1.0, 0.0)
        }
    } else if odd {
        (ci, 1, 0.75, 0.25)
    } else {
        (ci, -1, 0.75, 0.25)
    }
}

/// Fine x += interpolated coarse correction, on the fine unknown slots.
fn prolong_add(cl: &Layout, cx: &[f64], fl: &Layout, fx: &mut [f64]) {
    let nd = fl.var.node_dir();
    let nzv_f = fl.nzv;
    let nz_c = cl.nzv as i32;
    let zs = cl.zselfc;
    fx[nzv_f..].par_chunks_mut(nzv_f).zip(fl.columns.par_iter()).with_min_len(PAR_MIN).for_each(|(o, col)| {
        if col.status != Status::Unknown {
            return;
        }
        let (ci, sx, wx0, wx1) = prolong_1d(col.i, nd == Some(0));
        let (cj, sy, wy0, wy1) = prolong_1d(col.j, nd == Some(1));
        // coarse column containing (or at) this fine column; periodic wrap by col_at
        let Some(cc) = cl.col_at(ci, cj) else { return };
        let dx = if sx > 0 { XP } else { XM };
        let dy = if sy > 0 { YP } else { YM };
        let w = [wx0 * wy0, wx1 * wy0, wx0 * wy1, wx1 * wy1];
        let (k0, k1) = fl.k_range();
        for (k, ok) in o.iter_mut().enumerate().take(k1).skip(k0) {
            let (kc, sz, wz0, wz1) = prolong_1d(k as i32, nd == Some(2));
            let kn = kc + sz;
            let a = plane_corners(cl, cx, cc, dx, dy, kc as usize);
            let va = w[0] * a[0] + w[1] * a[1] + w[2] * a[2] + w[3] * a[3];
            let vb = if wz1 == 0.0 {
                0.0
            } else if kn >= 0 && kn < nz_c {
                let b = plane_corners(cl, cx, cc, dx, dy, kn as usize);
                w[0] * b[0] + w[1] * b[1] + w[2] * b[2] + w[3] * b[3]
            } else {
                zs[usize::from(kn >= 0)] * va
            };
            *ok += wz0 * va + wz1 * vb;
        }
    });
}

#[cfg(test)]
mod tests {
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

    /// The multigrid reduces the residual of a Helmholtz and of a singular Poisson problem by
    /// a large factor per cycle, between no-slip and between free-slip x walls.
    #[test]
    fn converges_fast_on_each_variable() {
        let mut free_slip = duct(12, 24, true);
        free_slip.free_slip_x = true;
        for (g, var) in [duct(12, 24, true), free_slip]
            .iter()
            .flat_map(|g| [Var::P, Var::U, Var::V, Var::W].map(|v| (g.clone(), v)))
        {
            for alpha in [0.0, 1.0, 1e4] {
                let singular = var == Var::P && alpha == 0.0;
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
