//! Mesh-scale mobility (`numerics.mesh_mobility = β`; 0, the default, computes nothing).
//!
//! The regularised kernel carries a membrane force to the fluid smoothed over its 4Δ support,
//! so a force pattern that alternates between neighbouring nodes moves no fluid and the nodes
//! it acts on hardly move: the IB mobility of mesh-scale modes is nearly zero, while that of
//! the continuum grows as the wavelength shrinks (a tangential force density of wavenumber k
//! on a plane moves the surface at `f / (4 μ k)`). In-plane mesh-scale distortions of a
//! compressed membrane then persist and accumulate (docs/stability.md §2). This stage restores
//! an estimate of the missing mobility for the part of the force the kernel cannot carry:
//!
//! ```text
//! f_i  = F_i / a_i                                  force density at node i (a_i node area)
//! f̄_i  = (f_i + Σ_{j ∈ ring(i)} f_j) / (1 + n_i)   one-ring mean (the smooth part)
//! U_i += β (I − n_i n_iᵀ) (F_i − a_i f̄_i) / (6π Ca ℓ_i),   ℓ_i = √a_i
//! ```
//!
//! Tangential only (no volume flux through the membrane to first order), zero for a force
//! field that is linear along the surface up to O(h²) curvature terms, so it does not act on
//! the smooth modes the fluid resolves. `6π ℓ` with β = 1 is the blob mobility of a node's own
//! patch; the plane-wave estimate for the shortest mesh mode (k = π/h, a_i ≈ 0.87 h²) is
//! β ≈ 1.6. It is a model of the sub-kernel hydrodynamics, not of the membrane: it moves
//! material relative to the interpolated flow by the mesh-scale part of the load only.
//!
//! The spectral step limit includes it (its rate adds to the RPY mobility's).

use crate::error::Result;
use crate::membrane::{geometry, Mesh};
use nalgebra::Vector3;

/// Node velocities of the mesh-scale mobility for node forces `force` at positions `x`,
/// added into `out` (`beta` = β, `ca` = Ca).
pub fn add_mesh_scale_velocity(
    mesh: &Mesh,
    x: &[Vector3<f64>],
    force: &[Vector3<f64>],
    ca: f64,
    beta: f64,
    out: &mut [Vector3<f64>],
) -> Result<()> {
    let n = x.len();
    let mut area = vec![0.0; n];
    geometry::node_areas(mesh, x, &mut area)?;
    let mut normal = vec![Vector3::zeros(); n];
    geometry::node_normals(mesh, x, &mut normal)?;
    let density: Vec<Vector3<f64>> = force.iter().zip(&area).map(|(f, a)| f / *a).collect();
    let c = beta / (6.0 * std::f64::consts::PI * ca);
    for i in 0..n {
        let ring = mesh.ring(i);
        let mean = (density[i] + ring.iter().map(|&j| density[j]).sum::<Vector3<f64>>()) / (1.0 + ring.len() as f64);
        let hf = force[i] - area[i] * mean;
        let t = hf - normal[i] * normal[i].dot(&hf);
        out[i] += c * t / area[i].sqrt();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::membrane::Mesh;

    /// A smooth (uniform or linear) force density gives (almost) no velocity; an alternating
    /// mesh-scale one gives a tangential velocity of the predicted size.
    #[test]
    fn acts_on_the_mesh_scale_only() {
        let mesh = Mesh::icosphere(4).expect("mesh");
        let x: Vec<Vector3<f64>> = mesh.positions.clone();
        let n = x.len();
        let mut area = vec![0.0; n];
        geometry::node_areas(&mesh, &x, &mut area).expect("areas");
        // smooth tangential load: f = e_z × x (a rotation field), density × area
        let smooth: Vec<Vector3<f64>> = x.iter().zip(&area).map(|(p, a)| Vector3::z().cross(p) * *a).collect();
        let mut u = vec![Vector3::zeros(); n];
        add_mesh_scale_velocity(&mesh, &x, &smooth, 1.0, 1.0, &mut u).expect("velocity");
        let u_smooth = u.iter().map(|v| v.norm()).fold(0.0, f64::max);
        // the same field's direct blob velocity, for scale
        let u_blob = smooth
            .iter()
            .zip(&area)
            .map(|(f, a)| f.norm() / (6.0 * std::f64::consts::PI * a.sqrt()))
            .fold(0.0, f64::max);
        assert!(u_smooth < 0.02 * u_blob, "smooth load moved {u_smooth:.3e} against {u_blob:.3e}");
        // alternating pattern: sign by node parity of a 2-colouring attempt (x-coordinate bands)
        let alt: Vec<Vector3<f64>> = x
            .iter()
            .zip(&area)
            .enumerate()
            .map(|(i, (p, a))| Vector3::z().cross(p) * *a * if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let mut u = vec![Vector3::zeros(); n];
        add_mesh_scale_velocity(&mesh, &x, &alt, 1.0, 1.0, &mut u).expect("velocity");
        let u_alt = u.iter().map(|v| v.norm()).fold(0.0, f64::max);
        assert!(u_alt > 0.3 * u_blob, "mesh-scale load moved only {u_alt:.3e} against {u_blob:.3e}");
        // tangential: no normal component
        let mut normal = vec![Vector3::zeros(); n];
        geometry::node_normals(&mesh, &x, &mut normal).expect("normals");
        let un = u.iter().zip(&normal).map(|(v, m)| v.dot(m).abs()).fold(0.0, f64::max);
        assert!(un < 1e-12 * u_alt.max(1.0), "normal component {un:.3e}");
    }
}
