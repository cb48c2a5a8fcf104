//! Optional minimal-norm volume correction.
//!
//! Immersed-boundary capsules lose volume slowly. When asked, the membrane nodes are moved by
//! the smallest displacement (in the sense of `Σ_i |δx_i|²`) that restores a target enclosed
//! volume `V0`. With `V(x) = (1/6) Σ_triangles x0·(x1 × x2)` and its nodal gradient
//! `g_i = ∂V/∂x_i = (1/6) Σ_{triangles (i, j, k)} x_j × x_k`, the Lagrange condition gives
//! `δx_i = μ g_i` with `μ = (V0 − V)/Σ_i |g_i|²` at first order; a few Newton passes make it exact
//! to rounding. Every use is reported by the caller (the correction changes the physics
//! slightly and must never be silent); [`Correction`] says how much was moved.

use nalgebra::Vector3;

use super::mesh::Mesh;
use crate::error::{Error, Result};

/// What one correction did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Correction {
    /// Volume before and after.
    pub volume_before: f64,
    pub volume_after: f64,
    /// Upper bound of the largest node displacement (sum over passes of each pass's largest).
    pub max_displacement: f64,
    /// Newton passes used.
    pub passes: u32,
}

/// Enclosed volume `(1/6) Σ x0·(x1 × x2)`.
pub fn enclosed_volume(mesh: &Mesh, x: &[Vector3<f64>]) -> f64 {
    mesh.triangles().iter().map(|t| x[t[0]].dot(&x[t[1]].cross(&x[t[2]]))).sum::<f64>() / 6.0
}

/// `out[i] = ∂V/∂x_i`.
pub fn volume_gradient(mesh: &Mesh, x: &[Vector3<f64>], out: &mut [Vector3<f64>]) {
    out.iter_mut().for_each(|g| *g = Vector3::zeros());
    for t in mesh.triangles() {
        let (a, b, c) = (x[t[0]], x[t[1]], x[t[2]]);
        out[t[0]] += b.cross(&c) / 6.0;
        out[t[1]] += c.cross(&a) / 6.0;
        out[t[2]] += a.cross(&b) / 6.0;
    }
}

/// Move `x` by the minimal-norm displacement that makes the enclosed volume `target` (relative
/// tolerance `tol`, at most 5 passes). `grad` is scratch of the node count.
pub fn correct_volume(
    mesh: &Mesh,
    x: &mut [Vector3<f64>],
    target: f64,
    tol: f64,
    grad: &mut [Vector3<f64>],
) -> Result<Correction> {
    if x.len() != mesh.n_nodes() || grad.len() != x.len() {
        return Err(Error::Geometry(format!(
            "volume correction: {} positions and {} scratch entries for a mesh of {} nodes",
            x.len(),
            grad.len(),
            mesh.n_nodes()
        )));
    }
    if !(target.is_finite() && target > 0.0) {
        return Err(Error::Geometry(format!("volume correction: target volume {target} must be positive")));
    }
    let v0 = enclosed_volume(mesh, x);
    let mut v = v0;
    let mut passes = 0;
    let mut max_disp = 0.0f64;
    while (v - target).abs() > tol * target && passes < 5 {
        volume_gradient(mesh, x, grad);
        let g2: f64 = grad.iter().map(|g| g.norm_squared()).sum();
        if g2 == 0.0 || !g2.is_finite() {
            return Err(Error::Geometry("volume correction: degenerate surface (zero volume gradient)".into()));
        }
        let mu = (target - v) / g2;
        let mut step_max = 0.0f64;
        for (xi, g) in x.iter_mut().zip(grad.iter()) {
            let d = mu * g;
            step_max = step_max.max(d.norm());
            *xi += d;
        }
        max_disp += step_max; // upper bound of the largest total displacement
        v = enclosed_volume(mesh, x);
        passes += 1;
    }
    Ok(Correction { volume_before: v0, volume_after: v, max_displacement: max_disp, passes })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn restores_the_volume_with_normal_minimal_displacements() {
        let mut mesh = Mesh::ellipsoid(3, [1.3, 1.0, 0.8]).unwrap();
        let target = enclosed_volume(&mesh, &mesh.positions);
        // shrink the shape anisotropically by ~2 % in volume
        let before: Vec<Vector3<f64>> =
            mesh.positions.iter().map(|p| Vector3::new(p.x * 0.99, p.y * 0.995, p.z * 0.995)).collect();
        let mut x = before.clone();
        let mut g = vec![Vector3::zeros(); x.len()];
        let c = correct_volume(&mesh, &mut x, target, 1e-13, &mut g).unwrap();
        assert!((c.volume_after - target).abs() < 1e-13 * target, "{c:?}");
        assert!(c.passes <= 3, "{c:?}");
        // minimal norm: the displacement is parallel to the volume gradient at every node
        volume_gradient(&mesh, &before, &mut g);
        let mut mu: Option<f64> = None;
        for (i, gi) in g.iter().enumerate() {
            let d = x[i] - before[i];
            let m = d.dot(gi) / gi.norm_squared();
            let perp = (d - m * gi).norm();
            assert!(perp < 1e-3 * d.norm().max(1e-300), "node {i}: displacement not along the gradient");
            if let Some(m0) = mu {
                assert!((m - m0).abs() < 1e-2 * m0.abs(), "node {i}: multiplier {m} vs {m0}");
            }
            mu = Some(m);
        }
        mesh.positions = x;
        assert!((enclosed_volume(&mesh, &mesh.positions) - target).abs() < 1e-12 * target);
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let mesh = Mesh::ellipsoid(2, [1.2, 0.9, 1.0]).unwrap();
        let mut x = mesh.positions.clone();
        let mut g = vec![Vector3::zeros(); x.len()];
        volume_gradient(&mesh, &x, &mut g);
        let h = 1e-6;
        for i in [0usize, 7, 33, 100] {
            for d in 0..3 {
                x[i][d] += h;
                let vp = enclosed_volume(&mesh, &x);
                x[i][d] -= 2.0 * h;
                let vm = enclosed_volume(&mesh, &x);
                x[i][d] += h;
                let fd = (vp - vm) / (2.0 * h);
                assert!((fd - g[i][d]).abs() < 1e-8, "node {i} dir {d}: {fd} vs {}", g[i][d]);
            }
        }
    }

    #[test]
    fn rejects_bad_input() {
        let mesh = Mesh::icosphere(1).unwrap();
        let mut x = mesh.positions.clone();
        let mut g = vec![Vector3::zeros(); 3];
        assert!(correct_volume(&mesh, &mut x, 1.0, 1e-12, &mut g).is_err());
        let mut g = vec![Vector3::zeros(); x.len()];
        assert!(correct_volume(&mesh, &mut x, -1.0, 1e-12, &mut g).is_err());
    }
}
