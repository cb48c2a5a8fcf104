//! Immersed-boundary coupling: the only module that sees both the fluid grid and membrane nodes.
//!
//! # Kernel (SPEC.md "Coupling", REFERENCES.md "Regularised delta")
//!
//! ```text
//! δ(r) = φ(r_x/h) φ(r_y/h) φ(r_z/h) / h³,   φ(s) = (1 + cos(π s / 2)) / 4  for |s| < 2, else 0
//! ```
//!
//! With `t` the node coordinate in units of h relative to the first grid point of a staggered
//! component along an axis, `i0 = ⌊t⌋`, `s = t − i0 ∈ [0, 1)`, the four weights on points
//! `i0 − 1 … i0 + 2` are `(1 − S)/4, (1 + C)/4, (1 + S)/4, (1 − C)/4` with `S = sin(πs/2)`,
//! `C = cos(πs/2)`; they sum to 1 exactly for any offset.
//!
//! # Interpolation and spreading (an adjoint pair)
//!
//! Each velocity component is interpolated at its own face positions (u on x-faces, v on y-faces,
//! w on z-faces) with the 4 × 4 × 4 weights `w_m` of the node's stencil for that component:
//!
//! ```text
//! U_a(X) = Σ_m w_m u_a[m]                               (interpolate)
//! f_a[m] += s · w_m F_a / h³                            (spread, s = 1/Ca)
//! ```
//!
//! so `Σ_nodes U·F = Σ_grid u·f h³ / s` exactly (power is conserved) and, with no dropped points,
//! `Σ_grid f h³ = s Σ_nodes F` (total force conserved).
//!
//! # Walls
//!
//! A stencil point that is not a solved slot of the component (outside the fluid, or a wall face
//! holding an imposed value) is dropped from both operations (weight 0), which keeps them adjoint
//! but no longer force-conserving for that node. Such a node is *near a wall*: its kernel
//! crosses a wall, which SPEC.md forbids (keep ≥ 2 cells between nodes and walls). The count is
//! returned by [`Stencils::update`] for the caller to report or stop on.
//!
//! # Mirror plane
//!
//! On the upper half of a flow symmetric about `z = 0` ([`crate::fluid::grid::Geometry::mirror_z`])
//! the membrane stays whole. Spreading keeps the points above the plane: the full-domain force
//! there is the sum over all nodes, those below the plane included, so nothing else is needed.
//! Interpolation reads the mirror images of the points below the plane (`u, v` even, `w` odd),
//! which is the full-domain interpolation of the symmetric field. The pair is then the
//! restriction of the full-domain pair, and is adjoint over the full domain (not over the half).
//!
//! # Caching, parallelism, determinism
//!
//! Stencils (64 slot indices and weights per node and component) are rebuilt once per step after
//! the nodes move ([`Stencils::update`], parallel over nodes). Interpolation is parallel over
//! nodes (read-only). Spreading is parallel over the three components — each task writes only
//! its own force array and visits nodes in index order — so it is race-free and bitwise
//! deterministic whatever the thread count.

use crate::error::{Error, Result};
use crate::fluid::grid::{Layout, Status, Var};
use crate::fluid::Fluid;
use nalgebra::Vector3;
use rayon::prelude::*;
use std::f64::consts::FRAC_PI_2;

/// Points per stencil (4 per direction).
pub const POINTS: usize = 64;

/// The 1D cosine kernel φ(s) (s in cells).
#[inline]
pub fn phi(s: f64) -> f64 {
    if s.abs() < 2.0 {
        0.25 * (1.0 + (FRAC_PI_2 * s).cos())
    } else {
        0.0
    }
}

/// The four 1D weights for offset `s ∈ [0, 1)` from the lower neighbour (points −1, 0, 1, 2).
#[inline]
pub fn weights(s: f64) -> [f64; 4] {
    let (sn, cs) = (FRAC_PI_2 * s).sin_cos();
    [0.25 * (1.0 - sn), 0.25 * (1.0 + cs), 0.25 * (1.0 + sn), 0.25 * (1.0 - cs)]
}

/// One node's stencil for one component: slot indices into the component's array and weights
/// (dropped points have weight 0 and index 0).
#[derive(Clone, Copy, Debug)]
pub struct Stencil {
    pub idx: [u32; POINTS],
    pub w: [f64; POINTS],
}

impl Default for Stencil {
    fn default() -> Self {
        Stencil { idx: [0; POINTS], w: [0.0; POINTS] }
    }
}

/// Cached stencils of one node set (one capsule) for the three velocity components.
#[derive(Clone, Debug, Default)]
pub struct Stencils {
    per: [Vec<Stencil>; 3],
    /// Interpolation stencils with the mirror images, on a half grid with a mirror plane
    /// (`per` then serves spreading only).
    mirrored: Option<[Vec<Stencil>; 3]>,
    /// Per node: true when a stencil point of any component was dropped at a wall.
    pub near_wall: Vec<bool>,
    h: f64,
}

/// Build the stencil of component layout `l` at position `x`; returns whether a point was
/// dropped at a wall. On a half grid with a mirror plane (`l.zmirror`), the points below the
/// plane are the mirror images of stored slots: `mirror_reads` takes them (interpolation:
/// `q(−k−1) = q(k)`, `w(−k) = −w(k)`, and `w = 0` on the plane), else they are left out
/// without counting as dropped (spreading: the force below the plane belongs to the other half,
/// whose own nodes are part of the membrane too).
fn build(l: &Layout, origin: [f64; 3], h: f64, x: &Vector3<f64>, mirror_reads: bool, out: &mut Stencil) -> bool {
    let nd = l.var.node_dir();
    let mut i0 = [0i64; 3];
    let mut w1 = [[0.0; 4]; 3];
    for d in 0..3 {
        let off = if nd == Some(d) { 0.0 } else { 0.5 };
        let t = (x[d] - origin[d]) / h - off;
        let f = t.floor();
        i0[d] = f as i64 - 1;
        w1[d] = weights(t - f);
    }
    let (klo, khi) = (l.k_range().0 as i64, l.k_range().1 as i64);
    let is_w = l.var == Var::W;
    let mut dropped = false;
    let mut m = 0;
    for a in 0..4 {
        let i = i0[0] + a as i64;
        for b in 0..4 {
            let j = i0[1] + b as i64;
            let col = (i32::try_from(i).ok().zip(i32::try_from(j).ok()))
                .and_then(|(i, j)| l.col_at(i, j))
                .filter(|&c| l.columns[c as usize].status != Status::Fixed);
            let wab = w1[0][a] * w1[1][b];
            for (c, wc) in w1[2].iter().enumerate() {
                let k = i0[2] + c as i64;
                // (slot, sign) of the value this point reads, None: no value (weight 0)
                let slot = match col {
                    Some(_) if k >= klo && k < khi => Some((k, 1.0)),
                    Some(_) if l.zmirror && k < klo => {
                        // below (or, for w, on) the mirror plane
                        let image = if is_w { (k < 0).then_some((-k, -1.0)) } else { Some((-k - 1, 1.0)) };
                        match image.filter(|_| mirror_reads) {
                            Some((kk, sign)) if kk < khi => Some((kk, sign)),
                            Some(_) => {
                                dropped = true;
                                None
                            }
                            None => None,
                        }
                    }
                    _ => {
                        dropped = true;
                        None
                    }
                };
                match (col, slot) {
                    (Some(cidx), Some((kk, sign))) => {
                        out.idx[m] = (l.base(cidx) + kk as usize) as u32;
                        out.w[m] = sign * wab * wc;
                    }
                    _ => {
                        out.idx[m] = 0;
                        out.w[m] = 0.0;
                    }
                }
                m += 1;
            }
        }
    }
    dropped
}

impl Stencils {
    /// Workspace for `n` nodes.
    pub fn new(n: usize) -> Stencils {
        Stencils {
            per: [vec![Stencil::default(); n], vec![Stencil::default(); n], vec![Stencil::default(); n]],
            mirrored: None,
            near_wall: vec![false; n],
            h: 0.0,
        }
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.near_wall.len()
    }

    /// True for no nodes.
    pub fn is_empty(&self) -> bool {
        self.near_wall.is_empty()
    }

    /// Rebuild the stencils at node positions `x`; returns the number of nodes whose kernel
    /// crosses a wall (points dropped). Errors on a size mismatch or a non-finite position.
    pub fn update(&mut self, fluid: &Fluid, x: &[Vector3<f64>]) -> Result<usize> {
        if x.len() != self.len() {
            return Err(Error::Geometry(format!("coupling: {} positions for {} stencils", x.len(), self.len())));
        }
        if let Some(i) = x.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(Error::Geometry(format!("coupling: node {i} has a non-finite position")));
        }
        let (origin, h) = (fluid.geo.origin, fluid.geo.h);
        self.h = h;
        self.near_wall.iter_mut().for_each(|b| *b = false);
        // the mirrored interpolation stencils exist exactly while the grid has a mirror plane
        let mirror = fluid.geo.mirror_z;
        if !mirror {
            self.mirrored = None;
        } else if self.mirrored.is_none() {
            let n = self.len();
            self.mirrored =
                Some([vec![Stencil::default(); n], vec![Stencil::default(); n], vec![Stencil::default(); n]]);
        }
        for (a, var) in [Var::U, Var::V, Var::W].into_iter().enumerate() {
            let l = fluid.layout(var);
            let near = &mut self.near_wall;
            // walls are counted from the stencils that read (the mirrored ones on a half grid)
            self.per[a].par_iter_mut().zip(near.par_iter_mut()).zip(x.par_iter()).for_each(|((s, nw), p)| {
                if build(l, origin, h, p, false, s) && !mirror {
                    *nw = true;
                }
            });
            if let Some(m) = self.mirrored.as_mut() {
                m[a].par_iter_mut().zip(near.par_iter_mut()).zip(x.par_iter()).for_each(|((s, nw), p)| {
                    if build(l, origin, h, p, true, s) {
                        *nw = true;
                    }
                });
            }
        }
        Ok(self.near_wall.iter().filter(|b| **b).count())
    }

    /// Velocity at every node from the fluid's current velocity (overwrites `out`).
    pub fn interpolate(&self, fluid: &Fluid, out: &mut [Vector3<f64>]) -> Result<()> {
        self.check(out.len())?;
        let vel = &fluid.vel;
        let per = self.mirrored.as_ref().unwrap_or(&self.per);
        out.par_iter_mut().enumerate().for_each(|(n, u)| {
            for a in 0..3 {
                let s = &per[a][n];
                let mut acc = 0.0;
                for m in 0..POINTS {
                    acc += s.w[m] * vel[a][s.idx[m] as usize];
                }
                u[a] = acc;
            }
        });
        Ok(())
    }

    /// Add `scale · Σ_nodes F δ` to the face force arrays (`force[a]` indexed like the fluid's
    /// component `a`). Deterministic: one task per component, nodes in index order.
    pub fn spread(&self, forces: &[Vector3<f64>], scale: f64, force: &mut [Vec<f64>; 3]) -> Result<()> {
        self.check(forces.len())?;
        let c = scale / (self.h * self.h * self.h);
        let per = &self.per;
        force.par_iter_mut().enumerate().for_each(|(a, fa)| {
            for (n, f) in forces.iter().enumerate() {
                let s = &per[a][n];
                let g = c * f[a];
                for m in 0..POINTS {
                    if s.w[m] != 0.0 {
                        fa[s.idx[m] as usize] += g * s.w[m];
                    }
                }
            }
        });
        Ok(())
    }

    fn check(&self, n: usize) -> Result<()> {
        if n != self.len() {
            return Err(Error::Geometry(format!("coupling: {n} values for {} stencils", self.len())));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fluid::FluidConfig;
    use crate::scene::duct_geometry;

    fn duct() -> Fluid {
        let cfg = FluidConfig::with_tolerances(1.0, 1e-8, 1e-8);
        Fluid::new(duct_geometry(12, 4.0), cfg, None).unwrap()
    }

    /// Deterministic pseudo-random numbers in [−1, 1).
    fn rnd(k: usize) -> f64 {
        let mut z = (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xD1B5_4A32_D192_ED03;
        z = (z ^ (z >> 31)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z ^= z >> 29;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    #[test]
    fn kernel_weights_sum_to_one_and_match_phi() {
        for n in 0..1000 {
            let s = n as f64 / 1000.0;
            let w = weights(s);
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15, "s = {s}");
            let from_phi = [phi(1.0 + s), phi(s), phi(1.0 - s), phi(2.0 - s)];
            for k in 0..4 {
                assert!((w[k] - from_phi[k]).abs() < 1e-15);
            }
            let sq: f64 = w.iter().map(|v| v * v).sum();
            assert!((sq - 0.375).abs() < 1e-15, "Σφ² = 3/8");
        }
        assert_eq!(phi(2.0), 0.0);
        assert_eq!(phi(-2.5), 0.0);
    }

    fn interior_nodes(fluid: &Fluid, n: usize) -> Vec<Vector3<f64>> {
        // inside the duct cross-section [−1.5, 1.5]² with ≥ 2 cells of clearance, anywhere along
        // the periodic axis (including across the periodic seam)
        let h = fluid.geo.h;
        let half = 1.5 - 2.0 * h - 1e-9;
        (0..n).map(|k| Vector3::new(half * rnd(3 * k), 2.0 * rnd(3 * k + 1), half * rnd(3 * k + 2))).collect()
    }

    #[test]
    fn spread_conserves_total_force_and_is_adjoint_to_interpolation() {
        let mut fluid = duct();
        let x = interior_nodes(&fluid, 300);
        let mut st = Stencils::new(x.len());
        assert_eq!(st.update(&fluid, &x).unwrap(), 0, "no node near a wall");
        let forces: Vec<Vector3<f64>> =
            (0..x.len()).map(|k| Vector3::new(rnd(7 * k), rnd(7 * k + 1), rnd(7 * k + 2))).collect();
        let mut force = fluid.force.clone();
        st.spread(&forces, 1.0, &mut force).unwrap();
        let h3 = fluid.geo.h.powi(3);
        let total: Vector3<f64> = forces.iter().sum();
        for a in 0..3 {
            let grid: f64 = force[a].iter().sum::<f64>() * h3;
            assert!((grid - total[a]).abs() < 1e-12 * forces.len() as f64, "component {a}: {grid} vs {}", total[a]);
        }
        // random velocity field on the solved slots
        for a in 0..3 {
            for (i, v) in fluid.vel[a].iter_mut().enumerate() {
                *v = rnd(1_000_003 * (a + 1) + i);
            }
            let nzv = fluid.layout([Var::U, Var::V, Var::W][a]).nzv;
            fluid.vel[a][..nzv].fill(0.0); // the zero column stays zero
        }
        let mut un = vec![Vector3::zeros(); x.len()];
        st.interpolate(&fluid, &mut un).unwrap();
        let lhs: f64 = un.iter().zip(&forces).map(|(u, f)| u.dot(f)).sum();
        let rhs: f64 =
            (0..3).map(|a| fluid.vel[a].iter().zip(&force[a]).map(|(u, f)| u * f).sum::<f64>()).sum::<f64>() * h3;
        println!("⟨interp u, F⟩ = {lhs:.15e}, ⟨u, spread F⟩ = {rhs:.15e}");
        assert!((lhs - rhs).abs() < 1e-12 * lhs.abs().max(1.0));
    }

    #[test]
    fn interpolation_is_exact_for_linear_fields_and_wall_nodes_are_counted() {
        let mut fluid = duct();
        // u_a = c_a + g_a · x on every slot: the cosine kernel's first moment is not exactly
        // zero, so linear fields are reproduced to ~0.02 h |g| only (REFERENCES.md)
        let g = [0.3, -0.2, 0.5];
        for (a, var) in [Var::U, Var::V, Var::W].into_iter().enumerate() {
            let l = fluid.layout(var).clone();
            for (c, _) in l.columns.iter().enumerate() {
                for k in 0..l.nzv {
                    let p = crate::fluid::slot_position(&fluid.geo, &l, c as u32, k);
                    fluid.vel[a][l.base(c as u32) + k] = 1.0 + g[a] * p[a];
                }
            }
        }
        let x = vec![Vector3::new(0.1, 0.37, -0.2), Vector3::new(-0.4, 1.9, 0.3)];
        let mut st = Stencils::new(2);
        assert_eq!(st.update(&fluid, &x).unwrap(), 0);
        let mut u = vec![Vector3::zeros(); 2];
        st.interpolate(&fluid, &mut u).unwrap();
        let h = fluid.geo.h;
        for (p, v) in x.iter().zip(&u) {
            for a in 0..3 {
                let exact = 1.0 + g[a] * p[a];
                assert!((v[a] - exact).abs() < 0.03 * h * g[a].abs(), "{a}: {} vs {exact}", v[a]);
            }
        }
        // a node one cell from the x wall: its kernel crosses the wall
        let near = vec![Vector3::new(1.5 - fluid.geo.h, 0.0, 0.0), Vector3::zeros()];
        assert_eq!(st.update(&fluid, &near).unwrap(), 1);
        assert!(st.near_wall[0] && !st.near_wall[1]);
        // non-finite positions are errors, not panics
        assert!(st.update(&fluid, &[Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros()]).is_err());
    }

    #[test]
    fn spreading_is_deterministic_across_thread_counts() {
        let fluid = duct();
        let x = interior_nodes(&fluid, 500);
        let forces: Vec<Vector3<f64>> = (0..x.len()).map(|k| Vector3::new(rnd(k), rnd(k + 9), rnd(k + 99))).collect();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut st = Stencils::new(x.len());
                st.update(&fluid, &x).unwrap();
                let mut force = fluid.force.clone();
                st.spread(&forces, 0.7, &mut force).unwrap();
                force
            })
        };
        assert_eq!(run(1), run(3));
    }
}
