//! The explicit membrane step limit from the linearised membrane (`numerics.membrane_limit =
//! "spectral"`, the default).
//!
//! The nodes move with the interpolated fluid velocity, which the membrane force drives
//! through the immersed-boundary mobility M (spread, fluid, interpolate): linearised about the
//! current state, `δU = −M K δX` with the stiffness `K = −∂F/∂X` of the capsule's own force
//! (elastic with its weighting, plus bending with its operator). A mode of real rate Λ (an
//! eigenvalue of M K) is stable under the Adams–Bashforth 2 node update for `Λ Δt < 1`, so
//!
//! ```text
//! Δt_membrane = c_s / Λ_max,      c_s = numerics.spectral_cfl (default 0.5)
//! ```
//!
//! Λ_max is estimated by power iteration on M K:
//! * `K v ≈ −(F(X + εv) − F(X)) / ε`, v scaled to max_i |v_i| = 1, ε = 1e-6 a (one force
//!   evaluation per iteration; the rate needs no more than a few digits);
//! * M: the Rotne–Prager–Yamakawa tensor of blobs of radius `R_h = 1.255 Δ` (the 4-point
//!   kernel's hydrodynamic radius) in unbounded Stokes flow, divided by Ca (the momentum
//!   equation `Re_a ∂u/∂t = −∇p + Δu + f/Ca`); walls only lower the true mobility;
//! * the six rigid motions projected out (neutral in the coupled problem: a rotated loaded
//!   membrane carries its load with it);
//! * warm-started from the last estimate's vector ([`WARM_ITERATIONS`]), cold
//!   ([`COLD_ITERATIONS`]) on a capsule's first estimate; the estimate is
//!   `max(‖A v_k‖ / ‖v_k‖)` over the iterations.
//!
//! The rate depends on the stress state (compressed triangles stiffen, crushed ones soften),
//! so it is re-estimated every `numerics.spectral_interval` a/U0 and held in between; while
//! the limit moves by less than 10 % between estimates the interval doubles, up to 8× (the
//! O(N²) mobility product costs ≈ 3 s per estimate at 10 242 nodes). The
//! heuristic limits `c_el Ca h` and `c_b Ca h³/Eb*` ([`super::Capsule::dt_limits`], still
//! logged) miss it in both directions: 5–10× too small at 32 cells per diameter and level 4,
//! too large at 16 and level 4 with the one-ring fit (docs/stability.md §3, where the
//! estimate is checked against the measured stability edge).

use super::{Capsule, ForcePart};
use crate::error::{Error, Result};
use crate::membrane::geometry;
use nalgebra::Vector3;
use rayon::prelude::*;

/// Hydrodynamic radius of the 4-point kernel's blob, in grid spacings.
pub const KERNEL_RADIUS: f64 = 1.255;
/// Power iterations of a capsule's first estimate.
pub const COLD_ITERATIONS: usize = 24;
/// Power iterations of a warm-started estimate.
pub const WARM_ITERATIONS: usize = 4;
const EPS: f64 = 1e-6;

/// `out = M v` for the RPY mobility of blobs of radius `rh` at `x`, divided by `ca`
/// (deterministic: each target sums its sources in index order; parallel over targets).
pub fn rpy_apply(x: &[Vector3<f64>], rh: f64, ca: f64, v: &[Vector3<f64>], out: &mut [Vector3<f64>]) {
    let c0 = 1.0 / (6.0 * std::f64::consts::PI * rh * ca);
    out.par_iter_mut().enumerate().for_each(|(i, o)| {
        let xi = x[i];
        let mut acc = v[i];
        for (j, (xj, vj)) in x.iter().zip(v).enumerate() {
            if j == i {
                continue;
            }
            let r = xi - xj;
            let d2 = r.norm_squared();
            let d = d2.sqrt();
            let rv = r.dot(vj) / d2;
            // M_ij = c0 (a I + b r̂ r̂ᵀ)
            let (a, b) = if d >= 2.0 * rh {
                let s = rh / d;
                (0.75 * s * (1.0 + 2.0 * s * s / 3.0), 0.75 * s * (1.0 - 2.0 * s * s))
            } else {
                let s = d / rh;
                (1.0 - 9.0 * s / 32.0, 3.0 * s / 32.0)
            };
            acc += a * vj + (b * rv) * r;
        }
        *o = c0 * acc;
    });
}

/// Orthonormal basis of the six rigid motions of positions `x` (3 translations, 3 rotations
/// about the node centroid).
pub fn rigid_basis(x: &[Vector3<f64>]) -> Vec<Vec<Vector3<f64>>> {
    let c = geometry::node_mean(x);
    let mut basis: Vec<Vec<Vector3<f64>>> = Vec::with_capacity(6);
    for axis in 0..6 {
        let mut e = Vector3::zeros();
        e[axis % 3] = 1.0;
        let mut v: Vec<Vector3<f64>> = x.iter().map(|p| if axis < 3 { e } else { e.cross(&(p - c)) }).collect();
        for b in &basis {
            let d: f64 = v.iter().zip(b).map(|(a, b)| a.dot(b)).sum();
            v.iter_mut().zip(b).for_each(|(a, b)| *a -= d * b);
        }
        let n = v.iter().map(|a| a.norm_squared()).sum::<f64>().sqrt();
        v.iter_mut().for_each(|a| *a /= n);
        basis.push(v);
    }
    basis
}

/// Remove the components of `v` along the orthonormal `basis`.
pub fn project_out(basis: &[Vec<Vector3<f64>>], v: &mut [Vector3<f64>]) {
    for b in basis {
        let d: f64 = v.iter().zip(b).map(|(a, b)| a.dot(b)).sum();
        v.iter_mut().zip(b).for_each(|(a, b)| *a -= d * b);
    }
}

/// Deterministic start vector (a mesh-scale pattern with every component).
pub fn start_vector(n: usize) -> Vec<Vector3<f64>> {
    let r = |k: usize| ((k as f64 * 12.9898 + 78.233).sin() * 43758.5453).fract() - 0.5;
    (0..n).map(|i| Vector3::new(r(3 * i), r(3 * i + 1), r(3 * i + 2))).collect()
}

fn norm(v: &[Vector3<f64>]) -> f64 {
    v.iter().map(|a| a.norm_squared()).sum::<f64>().sqrt()
}

impl Capsule {
    /// Estimate the largest rate Λ of M K at the current positions on a grid of spacing
    /// `grid_h` (module docs), warm-started from the previous estimate's vector; stores and
    /// returns it.
    pub fn estimate_rate(&mut self, grid_h: f64) -> Result<f64> {
        let n = self.x.len();
        let cold = self.spectral_vector.len() != n;
        if cold {
            self.spectral_vector = start_vector(n);
        }
        let iterations = if cold { COLD_ITERATIONS } else { WARM_ITERATIONS };
        let basis = rigid_basis(&self.x);
        let x0 = self.x.clone();
        let (mut xp, mut fp, mut f0) = (x0.clone(), vec![Vector3::zeros(); n], vec![Vector3::zeros(); n]);
        self.forces_at(&x0, ForcePart::Total, &mut f0)?;
        let mut kv = vec![Vector3::zeros(); n];
        let mut v = std::mem::take(&mut self.spectral_vector);
        let rh = KERNEL_RADIUS * grid_h;
        let mut rate: f64 = 0.0;
        for _ in 0..iterations {
            project_out(&basis, &mut v);
            let scale = v.iter().map(|a| a.amax()).fold(0.0, f64::max);
            if !(scale > 0.0 && scale.is_finite()) {
                return Err(Error::Geometry(format!("capsule {}: spectral estimate lost its vector", self.id)));
            }
            v.iter_mut().for_each(|a| *a /= scale);
            let nv = norm(&v);
            for ((p, q), a) in xp.iter_mut().zip(&x0).zip(&v) {
                *p = q + EPS * a;
            }
            self.forces_at(&xp, ForcePart::Total, &mut fp)?;
            for ((k, a), b) in kv.iter_mut().zip(&fp).zip(&f0) {
                *k = -(a - b) / EPS;
            }
            project_out(&basis, &mut kv);
            rpy_apply(&x0, rh, self.params.ca, &kv, &mut v);
            if self.params.numerics.mesh_mobility > 0.0 {
                super::mesh_mobility::add_mesh_scale_velocity(
                    &self.mesh,
                    &x0,
                    &kv,
                    self.params.ca,
                    self.params.numerics.mesh_mobility,
                    &mut v,
                )?;
            }
            let r = norm(&v) / nv;
            if r.is_finite() {
                rate = rate.max(r);
            }
        }
        self.spectral_vector = v;
        self.spectral_rate = rate;
        Ok(rate)
    }

    /// Forget the last estimate (rate and vector): the next [`Capsule::estimate_rate`] starts
    /// cold.
    pub fn forget_spectrum(&mut self) {
        self.spectral_rate = 0.0;
        self.spectral_vector.clear();
    }

    /// The explicit limit `c_s / Λ` of the last estimate (∞ before any, or for a rate of 0).
    pub fn dt_spectral(&self, c_s: f64) -> f64 {
        if self.spectral_rate > 0.0 {
            c_s / self.spectral_rate
        } else {
            f64::INFINITY
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// The matrix-free RPY product equals the dense tensor (assembled independently) and the
    /// dense tensor is symmetric positive definite on an overlapping cloud (the RPY
    /// property the stability argument needs).
    #[test]
    fn rpy_product_matches_dense_and_is_positive() {
        let x: Vec<Vector3<f64>> =
            (0..40).map(|i| Vector3::new((i as f64 * 0.37).sin(), (i as f64 * 0.91).cos(), 0.05 * i as f64)).collect();
        let (rh, ca) = (0.2, 0.5);
        let n = x.len();
        let c0 = 1.0 / (6.0 * std::f64::consts::PI * rh * ca);
        let mut m: DMatrix<f64> = DMatrix::zeros(3 * n, 3 * n);
        for i in 0..n {
            for j in 0..n {
                for a in 0..3 {
                    for b in 0..3 {
                        let id = if a == b { 1.0 } else { 0.0 };
                        let v = if i == j {
                            id
                        } else {
                            let r = x[i] - x[j];
                            let d = r.norm();
                            let rr = r[a] * r[b] / (d * d);
                            if d >= 2.0 * rh {
                                let s = rh / d;
                                0.75 * s * ((1.0 + 2.0 * s * s / 3.0) * id + (1.0 - 2.0 * s * s) * rr)
                            } else {
                                let s = d / rh;
                                (1.0 - 9.0 * s / 32.0) * id + 3.0 * s / 32.0 * rr
                            }
                        };
                        m[(3 * i + a, 3 * j + b)] = c0 * v;
                    }
                }
            }
        }
        let v: Vec<Vector3<f64>> = (0..n).map(|i| Vector3::new(1.0, -(i as f64), 0.3 * i as f64)).collect();
        let mut out = vec![Vector3::zeros(); n];
        rpy_apply(&x, rh, ca, &v, &mut out);
        let flat: Vec<f64> = v.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
        let dense = &m * nalgebra::DVector::from_vec(flat);
        for i in 0..n {
            for a in 0..3 {
                assert!((out[i][a] - dense[3 * i + a]).abs() < 1e-12 * dense.amax(), "node {i} comp {a}");
            }
        }
        assert!((&m - m.transpose()).amax() < 1e-14);
        let e = m.symmetric_eigen();
        assert!(e.eigenvalues.min() > 0.0, "RPY positive definite: {}", e.eigenvalues.min());
    }
}
