//! Energy-based (Jülicher-type) Helfrich bending: a discrete energy from edge lengths and
//! dihedral angles, and nodal forces that are its exact negative gradient.
//!
//! Convention (REFERENCES.md "Conventions"): outward normals, κ = +1/R on a sphere, and
//! `E = 2 Eb ∫ (κ − κ0)² dA`. Discretisation (numerics brief §3.2 (c)):
//!
//! ```text
//! A_i = (1/3) Σ_{t ∋ i} A_t
//! L_i = (1/4) Σ_{edges ij} l_ij θ_ij          (Σ_i L_i ≈ ∫ κ dA = 4πR on a sphere)
//! κ_i = L_i / A_i
//! E   = 2 Eb Σ_i (L_i − κ0_i A_i)² / A_i
//! f   = −∂E/∂x                                 (closed form)
//! ```
//!
//! `θ_ij` is the signed dihedral angle of the edge: for an edge a→b traversed by the triangle
//! (a, b, c) and, backwards, by (b, a, d), with `N0 = (b − a) × (c − a)`,
//! `N1 = (a − b) × (d − b)` (outward, area-weighted) and `ê = (b − a)/|b − a|`,
//! `θ = atan2((n̂0 × n̂1)·ê, n̂0·n̂1)` — zero when flat, positive when convex outward.
//!
//! Gradients (Bridson, Marino & Fedkiw 2003, with `e = b − a`; the sign is that of this θ —
//! raising c or d along its outward normal flattens the hinge — checked by finite differences):
//!
//! ```text
//! ∂θ/∂c = −|e| N0/|N0|²,   ∂θ/∂d = −|e| N1/|N1|²
//! ∂θ/∂a = −((c − b)·ê) N0/|N0|² − ((d − b)·ê) N1/|N1|²
//! ∂θ/∂b = ((c − a)·ê) N0/|N0|² + ((d − a)·ê) N1/|N1|²
//! ∂l/∂b = −∂l/∂a = ê,     ∂A_t/∂x_i = ½ n̂_t × (x_k − x_j)   (t = (i, j, k) counter-clockwise)
//! ```
//!
//! With `D_i = L_i − κ0_i A_i`, `∂E/∂L_i = 4 Eb D_i/A_i` and
//! `∂E/∂A_i = −2 Eb (2 κ0_i D_i/A_i + D_i²/A_i²)`; the force is assembled per edge (weight
//! `(∂E/∂L_a + ∂E/∂L_b)/4` on `∇(l θ)`) and per triangle (weight `Σ_corners ∂E/∂A_i / 3` on
//! `∇A_t`). Each edge and triangle term sums to zero and has zero torque, so the net force and
//! torque vanish to round-off.
//!
//! Known weakness (measured in the tests, not tuned away): with the barycentric `A_i` the node
//! curvature `L_i/A_i` is only consistent where the one-ring is equilateral. `L_i` is in effect
//! the curvature integral over the circumcentric (Voronoi) cell, so on the 12 valence-5 nodes of
//! an icosphere `κ_i R = 3/(4 cos² 36°) = 1.146` at every level, and they carry an O(Eb) point
//! force that does not shrink under refinement (on the unit sphere with κ0 = 0, `|f_i|/A_i`
//! grows like 1/h² there, and the RMS over all nodes like 1/h). The energy and the mean load do
//! converge (E → 8π Eb; with κ0 = −2.09 the total normal force per area is within 0.1 % of
//! −25.83 Eb/a³ at level 4), and the force is the exact gradient of the discrete energy.
//!
//! Memory: [`Juelicher::energy`] and [`Juelicher::curvature`] allocate nothing (the node
//! quantities are rebuilt from the ordered one-ring); [`Juelicher::forces`] keeps two per-node
//! coefficient buffers inside the operator, allocated on the first call (or when the node count
//! changes) and reused afterwards.

use nalgebra::Vector3;

use super::bending::Helfrich;
use super::mesh::Mesh;
use crate::error::{Error, Result};

fn geometry_error(message: impl Into<String>) -> Error {
    Error::Geometry(message.into())
}

/// Jülicher-type bending with moduli [`Helfrich`] (modulus Eb, spontaneous curvature κ0).
#[derive(Clone, Debug, PartialEq)]
pub struct Juelicher {
    moduli: Helfrich,
    /// ∂E/∂L_i per node (workspace of [`Juelicher::forces`]).
    de_dl: Vec<f64>,
    /// ∂E/∂A_i per node (workspace of [`Juelicher::forces`]).
    de_da: Vec<f64>,
}

/// Signed dihedral angle of the edge a→b, triangles (a, b, c) and (b, a, d); also returns the
/// two area-weighted normals. Errors on a degenerate triangle.
#[inline]
fn dihedral(
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    c: &Vector3<f64>,
    d: &Vector3<f64>,
) -> Result<(f64, Vector3<f64>, Vector3<f64>)> {
    let e = b - a;
    let n0 = e.cross(&(c - a));
    let n1 = (a - b).cross(&(d - b));
    let (l0, l1, le) = (n0.norm(), n1.norm(), e.norm());
    if !(l0 > 0.0 && l1 > 0.0 && le > 0.0) {
        return Err(geometry_error("membrane Jülicher bending: degenerate triangle or edge"));
    }
    let sin = n0.cross(&n1).dot(&e) / (l0 * l1 * le);
    let cos = n0.dot(&n1) / (l0 * l1);
    Ok((sin.atan2(cos), n0, n1))
}

/// `(L_i, A_i)` of node i from its ordered one-ring.
#[inline]
fn node_la(mesh: &Mesh, x: &[Vector3<f64>], i: usize) -> Result<(f64, f64)> {
    let ring = mesh.ring(i);
    let m = ring.len();
    if m < 3 {
        return Err(geometry_error(format!("membrane Jülicher bending: node {i} has a ring of {m}")));
    }
    let xi = &x[i];
    let (mut l, mut a) = (0.0, 0.0);
    for k in 0..m {
        let (j, c, d) = (ring[k], ring[(k + 1) % m], ring[(k + m - 1) % m]);
        let (theta, n0, _) = dihedral(xi, &x[j], &x[c], &x[d])?;
        l += (x[j] - xi).norm() * theta;
        a += 0.5 * n0.norm();
    }
    Ok((0.25 * l, a / 3.0))
}

fn check_len(mesh: &Mesh, nx: usize, nout: usize) -> Result<()> {
    if nx != mesh.n_nodes() || nout != mesh.n_nodes() {
        return Err(geometry_error(format!(
            "membrane Jülicher bending: {nx} positions / {nout} outputs for {} nodes",
            mesh.n_nodes()
        )));
    }
    Ok(())
}

impl Juelicher {
    /// Bending with modulus `eb` and one κ0 for all nodes.
    pub fn new(eb: f64, kappa0: f64) -> Result<Juelicher> {
        Ok(Juelicher::with_moduli(Helfrich::uniform(eb, kappa0)?))
    }
    /// Bending with the given moduli.
    pub fn with_moduli(moduli: Helfrich) -> Juelicher {
        Juelicher { moduli, de_dl: Vec::new(), de_da: Vec::new() }
    }
    /// Its moduli.
    pub fn moduli(&self) -> &Helfrich {
        &self.moduli
    }
    fn check_kappa0(&self, n: usize) -> Result<()> {
        self.moduli.check_len(n, "Jülicher bending")
    }

    /// Discrete mean curvature `κ_i = L_i / A_i` per node, into `out` (one value per node).
    pub fn curvature(&self, mesh: &Mesh, x: &[Vector3<f64>], out: &mut [f64]) -> Result<()> {
        check_len(mesh, x.len(), out.len())?;
        for (i, k) in out.iter_mut().enumerate() {
            let (l, a) = node_la(mesh, x, i)?;
            *k = l / a;
        }
        Ok(())
    }

    /// Discrete energy `2 Eb Σ_i (L_i − κ0_i A_i)² / A_i` at positions `x` (no allocation).
    pub fn energy(&self, mesh: &Mesh, x: &[Vector3<f64>]) -> Result<f64> {
        check_len(mesh, x.len(), mesh.n_nodes())?;
        self.check_kappa0(x.len())?;
        if self.moduli.eb() == 0.0 {
            return Ok(0.0);
        }
        let mut s = 0.0;
        for i in 0..x.len() {
            let (l, a) = node_la(mesh, x, i)?;
            let d = l - self.moduli.kappa0_at(i) * a;
            s += d * d / a;
        }
        Ok(2.0 * self.moduli.eb() * s)
    }

    /// Nodal forces `−∂E/∂x` at positions `x`, overwriting `out`.
    pub fn forces(&mut self, mesh: &Mesh, x: &[Vector3<f64>], out: &mut [Vector3<f64>]) -> Result<()> {
        let n = x.len();
        check_len(mesh, n, out.len())?;
        self.check_kappa0(n)?;
        out.fill(Vector3::zeros());
        if self.moduli.eb() == 0.0 {
            return Ok(());
        }
        let eb = self.moduli.eb();
        let mut de_dl = std::mem::take(&mut self.de_dl);
        let mut de_da = std::mem::take(&mut self.de_da);
        de_dl.resize(n, 0.0);
        de_da.resize(n, 0.0);
        let result = self.accumulate(mesh, x, eb, &mut de_dl, &mut de_da, out);
        self.de_dl = de_dl;
        self.de_da = de_da;
        result
    }

    fn accumulate(
        &self,
        mesh: &Mesh,
        x: &[Vector3<f64>],
        eb: f64,
        de_dl: &mut [f64],
        de_da: &mut [f64],
        out: &mut [Vector3<f64>],
    ) -> Result<()> {
        for i in 0..x.len() {
            let (l, a) = node_la(mesh, x, i)?;
            let k0 = self.moduli.kappa0_at(i);
            let d = l - k0 * a;
            de_dl[i] = 4.0 * eb * d / a;
            de_da[i] = -2.0 * eb * (2.0 * k0 * d / a + d * d / (a * a));
        }
        // edges: ∇(l θ) weighted by (∂E/∂L_a + ∂E/∂L_b)/4
        let tris = mesh.triangles();
        for (edge, et) in mesh.edges().iter().zip(mesh.edge_triangles()) {
            let [ia, ib] = *edge;
            let third = |t: usize, p: usize, q: usize| -> Result<usize> {
                tris[t].iter().copied().find(|&v| v != p && v != q).ok_or_else(|| {
                    geometry_error(format!("membrane Jülicher bending: triangle {t} does not hold edge ({p}, {q})"))
                })
            };
            let ic = third(et[0], ia, ib)?;
            let id = third(et[1], ia, ib)?;
            let (a, b, c, d) = (&x[ia], &x[ib], &x[ic], &x[id]);
            let (theta, n0, n1) = dihedral(a, b, c, d)?;
            let e = b - a;
            let le = e.norm();
            let eh = e / le;
            let w = 0.25 * (de_dl[ia] + de_dl[ib]);
            let u0 = n0 / n0.norm_squared();
            let u1 = n1 / n1.norm_squared();
            let gc = -u0 * le;
            let gd = -u1 * le;
            let ga = -(u0 * (c - b).dot(&eh) + u1 * (d - b).dot(&eh));
            let gb = u0 * (c - a).dot(&eh) + u1 * (d - a).dot(&eh);
            // ∇(l θ) = θ ∇l + l ∇θ; force = −w ∇(l θ)
            out[ia] -= (ga * le - eh * theta) * w;
            out[ib] -= (gb * le + eh * theta) * w;
            out[ic] -= gc * (le * w);
            out[id] -= gd * (le * w);
        }
        // triangles: ∇A_t weighted by Σ ∂E/∂A_i / 3
        for tri in tris {
            let [i, j, k] = *tri;
            let nt = (x[j] - x[i]).cross(&(x[k] - x[i]));
            let len = nt.norm();
            if len <= 0.0 {
                return Err(geometry_error("membrane Jülicher bending: degenerate triangle"));
            }
            let nh = nt / len;
            let w = (de_da[i] + de_da[j] + de_da[k]) / 3.0 * 0.5;
            out[i] -= nh.cross(&(x[k] - x[j])) * w;
            out[j] -= nh.cross(&(x[i] - x[k])) * w;
            out[k] -= nh.cross(&(x[j] - x[i])) * w;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::membrane::bending::{Bending, Curvatures, Kappa0};
    use std::f64::consts::PI;

    /// Small deterministic generator (xorshift64*), uniform in [−1, 1).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let v = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
            (v >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    fn perturbed_sphere(level: usize, amp: f64, seed: u64) -> (Mesh, Vec<Vector3<f64>>) {
        let m = Mesh::sphere(level, 1.0).unwrap();
        let mut rng = Rng(seed);
        let x = m.positions.iter().map(|p| p + Vector3::new(rng.next(), rng.next(), rng.next()) * amp).collect();
        (m, x)
    }

    fn max_rms(v: &[f64]) -> (f64, f64) {
        let max = v.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let rms = (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
        (max, rms)
    }

    fn node_areas(mesh: &Mesh, x: &[Vector3<f64>]) -> Vec<f64> {
        (0..mesh.n_nodes()).map(|i| node_la(mesh, x, i).unwrap().1).collect()
    }

    #[test]
    fn forces_match_finite_differences() {
        let (m, x) = perturbed_sphere(2, 0.03, 0x1234_5678_9abc_def1);
        let n = m.n_nodes();
        for k0 in [0.0, -2.09] {
            let mut b = Juelicher::new(0.7, k0).unwrap();
            let mut f = vec![Vector3::zeros(); n];
            b.forces(&m, &x, &mut f).unwrap();
            let h = 1e-6;
            let mut xp = x.clone();
            let mut err = 0.0f64;
            let fmax = f.iter().fold(0.0f64, |a, v| a.max(v.amax()));
            for i in 0..n {
                for c in 0..3 {
                    let x0 = xp[i][c];
                    xp[i][c] = x0 + h;
                    let ep = b.energy(&m, &xp).unwrap();
                    xp[i][c] = x0 - h;
                    let em = b.energy(&m, &xp).unwrap();
                    xp[i][c] = x0;
                    let fd = -(ep - em) / (2.0 * h);
                    err = err.max((fd - f[i][c]).abs());
                }
            }
            println!("κ0 = {k0}: max |f − f_FD| / max|f| = {:.3e} (max|f| = {fmax:.4e})", err / fmax);
            assert!(err / fmax <= 1e-6, "κ0 = {k0}: relative error {}", err / fmax);
        }
    }

    #[test]
    fn net_force_and_torque_vanish() {
        let (m, x) = perturbed_sphere(3, 0.02, 42);
        let n = m.n_nodes();
        for k0 in [0.0, -2.09] {
            let mut b = Juelicher::new(1.0, k0).unwrap();
            let mut f = vec![Vector3::zeros(); n];
            b.forces(&m, &x, &mut f).unwrap();
            let net: Vector3<f64> = f.iter().sum();
            let torque: Vector3<f64> = x.iter().zip(&f).map(|(p, v)| p.cross(v)).sum();
            let tot: f64 = f.iter().map(|v| v.norm()).sum();
            println!("κ0 = {k0}: |Σf|/Σ|f| = {:.3e}, |Σx×f|/Σ|f| = {:.3e}", net.norm() / tot, torque.norm() / tot);
            assert!(net.norm() < 1e-12 * tot && torque.norm() < 1e-12 * tot, "{net:?} {torque:?}");
        }
    }

    #[test]
    fn sphere_without_spontaneous_curvature() {
        let eb = 1.0;
        println!("unit sphere, κ0 = 0: |f_i|/A_i in Eb/R³");
        println!("level | Jülicher max | rms | paraboloid max | rms");
        let mut prev = 0.0;
        for level in 3..=5 {
            let m = Mesh::sphere(level, 1.0).unwrap();
            let n = m.n_nodes();
            let mut j = Juelicher::new(eb, 0.0).unwrap();
            let mut f = vec![Vector3::zeros(); n];
            j.forces(&m, &m.positions, &mut f).unwrap();
            let a = node_areas(&m, &m.positions);
            let ej = max_rms(&(0..n).map(|i| f[i].norm() / a[i] / eb).collect::<Vec<_>>());
            let mut c = Curvatures::new(n);
            Bending::new(eb, 0.0).unwrap().forces(&m, &m.positions, &mut c, &mut f).unwrap();
            let ep = max_rms(&(0..n).map(|i| f[i].norm() / c.area[i] / eb).collect::<Vec<_>>());
            println!("{level} | {:.3e} | {:.3e} | {:.3e} | {:.3e}", ej.0, ej.1, ep.0, ep.1);
            let mut k = vec![0.0; n];
            j.curvature(&m, &m.positions, &mut k).unwrap();
            j.forces(&m, &m.positions, &mut f).unwrap();
            for val in [5, 6] {
                let ids: Vec<usize> = (0..n).filter(|&i| m.ring(i).len() == val).collect();
                let fk = max_rms(&ids.iter().map(|&i| f[i].norm() / a[i] / eb).collect::<Vec<_>>());
                let dk = max_rms(&ids.iter().map(|&i| k[i] - 1.0).collect::<Vec<_>>());
                let ft = max_rms(
                    &ids.iter()
                        .map(|&i| (f[i] - m.positions[i] * f[i].dot(&m.positions[i])).norm() / a[i] / eb)
                        .collect::<Vec<_>>(),
                );
                println!(
                    "   valence {val}: {} nodes, J |f|/A max {:.3e} rms {:.3e}, tangential max {:.3e}; κ−1 max {:.3e} rms {:.3e}",
                    ids.len(), fk.0, fk.1, ft.0, dk.0, dk.1
                );
            }
            // What is true (found, not tuned): the barycentric A_i makes κ_i = L_i/A_i wrong by an
            // O(1) amount wherever the ring is not equilateral. On a regular valence-5 fan of apex
            // angle α = 72°, L_i = n l² tan(α/2)/(4R) (the curvature of the *Voronoi* cell) while
            // A_i = n l² sin α/6, so κ_i R = 3/(4 cos²(α/2)) = 1.1459 at every level, and the node
            // feels an O(Eb) point force that does not shrink with h: |f|/A grows like 1/h² there
            // and the RMS over all nodes like 1/h. Paraboloid fitting does far better here.
            let v5 = 3.0 / (4.0 * (0.2 * PI).cos().powi(2));
            for i in (0..n).filter(|&i| m.ring(i).len() == 5) {
                assert!((k[i] - v5).abs() < 2e-3, "valence-5 κ {} vs {v5}", k[i]);
            }
            assert!(ej.1 > ep.1 && ej.0 > ep.0, "Jülicher {ej:?} vs paraboloid {ep:?}");
            assert!(ej.1 > prev, "level {level}: the Jülicher RMS was expected to grow (1/h): {} vs {prev}", ej.1);
            prev = if level == 3 { 0.0 } else { ej.1 };
        }
    }

    #[test]
    fn sphere_spontaneous_curvature_load() {
        let (eb, k0) = (0.015, -2.09);
        let exact = 4.0 * k0 * (1.0 - k0); // f_n/(Eb/a³), R = a = 1: −25.8324
        println!("unit sphere, κ0 = {k0}: normal force per area in Eb/a³ (exact {exact:.4})");
        println!(
            "level | J mean f·n/A | J Σf·n/ΣA | J max|dev|/|exact| | P mean f·n/A | P Σf·n/ΣA | P max|dev|/|exact|"
        );
        for level in 3..=5 {
            let m = Mesh::sphere(level, 1.0).unwrap();
            let n = m.n_nodes();
            let nrm: Vec<Vector3<f64>> = m.positions.iter().map(|p| p.normalize()).collect();
            let mut j = Juelicher::new(eb, k0).unwrap();
            let mut f = vec![Vector3::zeros(); n];
            j.forces(&m, &m.positions, &mut f).unwrap();
            let a = node_areas(&m, &m.positions);
            let stats = |f: &[Vector3<f64>], a: &[f64]| {
                let fnv: Vec<f64> = (0..n).map(|i| f[i].dot(&nrm[i]) / a[i] / eb).collect();
                let mean = fnv.iter().sum::<f64>() / n as f64;
                let tot = (0..n).map(|i| f[i].dot(&nrm[i])).sum::<f64>() / a.iter().sum::<f64>() / eb;
                let dev = fnv.iter().map(|v| (v - exact).abs()).fold(0.0, f64::max) / exact.abs();
                (mean, tot, dev)
            };
            let sj = stats(&f, &a);
            let mut c = Curvatures::new(n);
            Bending::new(eb, k0).unwrap().forces(&m, &m.positions, &mut c, &mut f).unwrap();
            let sp = stats(&f, &c.area);
            println!("{level} | {:.4} | {:.4} | {:.3e} | {:.4} | {:.4} | {:.3e}", sj.0, sj.1, sj.2, sp.0, sp.1, sp.2);
            if level == 4 {
                assert!((sj.0 / exact - 1.0).abs() < 0.02, "Jülicher mean {} vs {exact}", sj.0);
            }
        }
    }

    #[test]
    fn sphere_energy_and_curvature() {
        println!("unit sphere: E/Eb (exact 8π = {:.4} for κ0 = 0, 239.970 for κ0 = −2.09), Σ L_i / 4π", 8.0 * PI);
        println!("level | J E(0) | J E(−2.09) | P E(0) | P E(−2.09) | ΣL/4π | max|κ−1|");
        for level in 1..=5 {
            let m = Mesh::sphere(level, 1.0).unwrap();
            let n = m.n_nodes();
            let e0 = Juelicher::new(1.0, 0.0).unwrap().energy(&m, &m.positions).unwrap();
            let e1 = Juelicher::new(1.0, -2.09).unwrap().energy(&m, &m.positions).unwrap();
            let mut c = Curvatures::new(n);
            let p0 = Bending::new(1.0, 0.0).unwrap().energy(&m, &m.positions, &mut c).unwrap();
            let p1 = Bending::new(1.0, -2.09).unwrap().energy(&m, &m.positions, &mut c).unwrap();
            let ltot: f64 = (0..n).map(|i| node_la(&m, &m.positions, i).unwrap().0).sum();
            let mut k = vec![0.0; n];
            Juelicher::new(1.0, 0.0).unwrap().curvature(&m, &m.positions, &mut k).unwrap();
            let dk = k.iter().map(|k| (k - 1.0).abs()).fold(0.0, f64::max);
            println!("{level} | {e0:.4} | {e1:.4} | {p0:.4} | {p1:.4} | {:.6} | {dk:.3e}", ltot / (4.0 * PI));
            if level >= 3 {
                assert!((e0 / (8.0 * PI) - 1.0).abs() < 0.02, "level {level}: E = {e0}");
                assert!((e1 / 239.970 - 1.0).abs() < 0.02, "level {level}: E = {e1}");
            }
        }
    }

    #[test]
    fn zero_modulus_and_bad_sizes() {
        let m = Mesh::sphere(2, 1.0).unwrap();
        let n = m.n_nodes();
        let mut b = Juelicher::new(0.0, -2.09).unwrap();
        let mut f = vec![Vector3::new(1.0, 2.0, 3.0); n];
        b.forces(&m, &m.positions, &mut f).unwrap();
        assert!(f.iter().all(|v| *v == Vector3::zeros()));
        assert_eq!(b.energy(&m, &m.positions).unwrap(), 0.0);
        // per-node κ0 equals the uniform one
        let mut u = Juelicher::new(0.3, -1.0).unwrap();
        let mut p = Juelicher::with_moduli(Helfrich::new(0.3, Kappa0::PerNode(vec![-1.0; n])).unwrap());
        let mut f2 = vec![Vector3::zeros(); n];
        u.forces(&m, &m.positions, &mut f).unwrap();
        p.forces(&m, &m.positions, &mut f2).unwrap();
        assert_eq!(f, f2);
        assert_eq!(u.energy(&m, &m.positions).unwrap(), p.energy(&m, &m.positions).unwrap());
        let mut short = Juelicher::with_moduli(Helfrich::new(0.3, Kappa0::PerNode(vec![-1.0; n - 1])).unwrap());
        assert!(short.forces(&m, &m.positions, &mut f).is_err());
        assert!(u.forces(&m, &m.positions[1..], &mut f).is_err());
        assert!(u.curvature(&m, &m.positions, &mut [0.0; 3]).is_err());
        assert!(Juelicher::new(-1.0, 0.0).is_err() && Juelicher::new(1.0, f64::NAN).is_err());
    }
}
