//! Test shapes with exact curvatures: the biconcave (Evans–Fung) red-cell profile.
//!
//! Profile (REFERENCES.md, "Biconcave"): `z = ±(a/2) √(1 − ρ²) (c0 + c1 ρ² + c2 ρ⁴)`, ρ = r/a,
//! c0 = 0.2072, c1 = 2.0026, c2 = −1.1228, axisymmetric about z.
//!
//! # Mesh
//!
//! Each node p = (x, y, z) of the unit icosphere is mapped to
//! `(a x, a y, (a/2) z P(x² + y²))`, `P(s) = c0 + c1 s + c2 s²`. With the polar angle θ of p,
//! ρ = sin θ and √(1 − ρ²) = |cos θ| = ±z, so the image lies exactly on the profile (upper sheet
//! for z > 0); the map is smooth (a polynomial), so the triangles stay well shaped across the rim,
//! where the surface is locally an ellipse of semi-axes a and (a/2)(c0 + c1 + c2) ≈ 0.54 a.
//! Triangle orientation is kept (the map has positive Jacobian determinant since P > 0 on [0, 1]).
//!
//! # Exact curvatures
//!
//! The meridian is parametrised by the polar angle θ ∈ [0, π] of the sphere point,
//! `r(θ) = a sin θ`, `z(θ) = (a/2) cos θ P(sin² θ)`, which is smooth through the rim (θ = π/2,
//! where dz/dr blows up). With primes d/dθ, `s' = √(r'² + z'²)`, outward meridian normal
//! `(n_r, n_z) = (−z', r')/s'`:
//!
//! ```text
//! k1 = (z' r'' − r' z'')/s'³       (meridional principal curvature)
//! k2 = −z'/(s' r)                  (parallel principal curvature, n_r / r)
//! κ = (k1 + k2)/2,  κg = k1 k2
//! Δsκ = (1/r) d/ds (r dκ/ds) = (1/(r s')) d/dθ (r κ_θ / s')
//! ```
//!
//! All derivatives are **analytic**: r and z are evaluated as truncated Taylor series in θ
//! (order 4, exact coefficients of sin and cos) and the formulas above are evaluated in
//! truncated-series arithmetic (Taylor-mode automatic differentiation), so κ, κg and Δsκ are
//! exact to rounding. On the axis (sin θ < 1e-3, where r → 0 and k2, Δsκ are 0/0 forms) the even
//! functions of the distance t to the pole are extrapolated from t = δ and 2δ (δ = 1e-3):
//! `f(0) = (4 f(δ) − f(2δ))/3`, `f(t) = f(0) + (f(δ) − f(0)) t²/δ²`, error O(δ⁴) ≈ 1e-12 relative.

use nalgebra::Vector3;

use super::mesh::Mesh;
use crate::error::{Error, Result};

/// Evans–Fung coefficients (c0, c1, c2).
pub const BICONCAVE_C: [f64; 3] = [0.2072, 2.0026, -1.1228];

/// Polynomial factor `P(s) = c0 + c1 s + c2 s²` of the profile, s = ρ².
#[inline]
fn profile_factor(s: f64) -> f64 {
    BICONCAVE_C[0] + BICONCAVE_C[1] * s + BICONCAVE_C[2] * s * s
}

/// Biconcave surface point for a unit-sphere point `p` (see the module docs).
pub fn biconcave_point(a: f64, p: &Vector3<f64>) -> Vector3<f64> {
    let s = p.x * p.x + p.y * p.y;
    Vector3::new(a * p.x, a * p.y, 0.5 * a * p.z * profile_factor(s))
}

/// Biconcave capsule of radius `a` from the icosphere of the given level; reference = current.
pub fn biconcave(level: usize, a: f64) -> Result<Mesh> {
    if !(a.is_finite() && a > 0.0) {
        return Err(Error::case("membrane.radius", a, "a finite, positive length"));
    }
    let sphere = Mesh::icosphere(level)?;
    let x: Vec<Vector3<f64>> = sphere.positions.iter().map(|p| biconcave_point(a, &p.normalize())).collect();
    Mesh::from_triangles(x, sphere.triangles().to_vec())
}

/// Meridian angle θ ∈ [0, π] of a point on the biconcave surface of radius `a`
/// (atan2 of sin θ = ρ and cos θ = 2z/(a P(ρ²)); well conditioned at the rim and the axis).
pub fn biconcave_theta(a: f64, x: &Vector3<f64>) -> f64 {
    let rho2 = (x.x * x.x + x.y * x.y) / (a * a);
    let cos = 2.0 * x.z / (a * profile_factor(rho2.min(1.0)));
    rho2.sqrt().atan2(cos)
}

/// Exact curvatures at a point of an axisymmetric surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisymCurvature {
    /// Mean curvature (outward normal, +1/R on a sphere).
    pub kappa: f64,
    /// Gaussian curvature.
    pub kappa_g: f64,
    /// Surface Laplacian of κ.
    pub lap_kappa: f64,
    /// Meridional principal curvature.
    pub k1: f64,
    /// Parallel (azimuthal) principal curvature.
    pub k2: f64,
    /// Outward unit normal in the meridian plane, (n_r, n_z).
    pub normal_rz: [f64; 2],
}

/// Truncated Taylor series `Σ c_k h^k`, k < 5.
#[derive(Clone, Copy, Debug)]
struct Jet([f64; 5]);

impl Jet {
    fn constant(c: f64) -> Jet {
        Jet([c, 0.0, 0.0, 0.0, 0.0])
    }
    fn scale(self, s: f64) -> Jet {
        Jet(self.0.map(|c| c * s))
    }
    fn add(self, o: Jet) -> Jet {
        let mut r = self.0;
        for (k, c) in r.iter_mut().enumerate() {
            *c += o.0[k];
        }
        Jet(r)
    }
    fn sub(self, o: Jet) -> Jet {
        self.add(o.scale(-1.0))
    }
    fn mul(self, o: Jet) -> Jet {
        let mut r = [0.0; 5];
        for (i, a) in self.0.iter().enumerate() {
            for (j, b) in o.0.iter().enumerate().take(5 - i) {
                r[i + j] += a * b;
            }
        }
        Jet(r)
    }
    fn div(self, g: Jet) -> Jet {
        let mut q = [0.0; 5];
        for k in 0..5 {
            let mut s = self.0[k];
            for j in 1..=k {
                s -= g.0[j] * q[k - j];
            }
            q[k] = s / g.0[0];
        }
        Jet(q)
    }
    fn sqrt(self) -> Jet {
        let mut y = [0.0; 5];
        y[0] = self.0[0].sqrt();
        for k in 1..5 {
            let mut s = self.0[k];
            for j in 1..k {
                s -= y[j] * y[k - j];
            }
            y[k] = s / (2.0 * y[0]);
        }
        Jet(y)
    }
    /// d/dh (one order of accuracy is lost).
    fn d(self) -> Jet {
        let c = self.0;
        Jet([c[1], 2.0 * c[2], 3.0 * c[3], 4.0 * c[4], 0.0])
    }
    fn sin_cos(theta: f64) -> (Jet, Jet) {
        let (s, c) = theta.sin_cos();
        (Jet([s, c, -s / 2.0, -c / 6.0, s / 24.0]), Jet([c, -s, -c / 2.0, s / 6.0, c / 24.0]))
    }
}

/// Curvatures of the surface of revolution with meridian `(r(θ), z(θ))` given as jets at θ,
/// away from the axis (r ≠ 0).
fn meridian_curvature(r: Jet, z: Jet) -> AxisymCurvature {
    let (rp, zp) = (r.d(), z.d());
    let (rpp, zpp) = (rp.d(), zp.d());
    let sp = rp.mul(rp).add(zp.mul(zp)).sqrt();
    let sp3 = sp.mul(sp).mul(sp);
    let k1 = zp.mul(rpp).sub(rp.mul(zpp)).div(sp3);
    let k2 = zp.scale(-1.0).div(sp.mul(r));
    let kappa = k1.add(k2).scale(0.5);
    let g = r.mul(kappa.d()).div(sp);
    let lap = g.d().0[0] / (r.0[0] * sp.0[0]);
    AxisymCurvature {
        kappa: kappa.0[0],
        kappa_g: k1.0[0] * k2.0[0],
        lap_kappa: lap,
        k1: k1.0[0],
        k2: k2.0[0],
        normal_rz: [-zp.0[0] / sp.0[0], rp.0[0] / sp.0[0]],
    }
}

/// Pole handling shared by the axisymmetric evaluators: `eval` must be valid for sin θ ≥ δ.
fn with_axis(theta: f64, eval: impl Fn(f64) -> AxisymCurvature) -> AxisymCurvature {
    const DELTA: f64 = 1e-3;
    let theta = theta.clamp(0.0, std::f64::consts::PI);
    let (pole, side) = if theta < 0.5 * std::f64::consts::PI { (0.0, 1.0) } else { (std::f64::consts::PI, -1.0) };
    let t = (theta - pole).abs();
    if t >= DELTA {
        return eval(theta);
    }
    let f1 = eval(pole + side * DELTA);
    let f2 = eval(pole + side * 2.0 * DELTA);
    let w = (t / DELTA).powi(2);
    let blend = |a: f64, b: f64| {
        let f0 = (4.0 * a - b) / 3.0;
        f0 + (a - f0) * w
    };
    AxisymCurvature {
        kappa: blend(f1.kappa, f2.kappa),
        kappa_g: blend(f1.kappa_g, f2.kappa_g),
        lap_kappa: blend(f1.lap_kappa, f2.lap_kappa),
        k1: blend(f1.k1, f2.k1),
        k2: blend(f1.k2, f2.k2),
        normal_rz: [0.0, if pole == 0.0 { 1.0 } else { -1.0 }],
    }
}

/// Exact κ, κg, Δsκ (and principal curvatures, normal) of the biconcave surface of radius `a`
/// at meridian angle θ ∈ [0, π] (see [`biconcave_theta`]).
pub fn biconcave_curvature(a: f64, theta: f64) -> AxisymCurvature {
    with_axis(theta, |th| {
        let (s, c) = Jet::sin_cos(th);
        let s2 = s.mul(s);
        let p = Jet::constant(BICONCAVE_C[0]).add(s2.scale(BICONCAVE_C[1])).add(s2.mul(s2).scale(BICONCAVE_C[2]));
        meridian_curvature(s.scale(a), c.mul(p).scale(0.5 * a))
    })
}

/// Exact curvatures at a point `x` of the biconcave surface of radius `a`, with the outward
/// normal as a 3D vector.
pub fn biconcave_curvature_at(a: f64, x: &Vector3<f64>) -> (AxisymCurvature, Vector3<f64>) {
    let c = biconcave_curvature(a, biconcave_theta(a, x));
    let r = (x.x * x.x + x.y * x.y).sqrt();
    let (cx, cy) = if r > 0.0 { (x.x / r, x.y / r) } else { (0.0, 0.0) };
    (c, Vector3::new(c.normal_rz[0] * cx, c.normal_rz[0] * cy, c.normal_rz[1]))
}

/// Exact curvatures of the spheroid with equatorial radius `a` and polar semi-axis `c` at polar
/// angle θ (`r = a sin θ`, `z = c cos θ`); used to check the series evaluation.
pub fn spheroid_curvature(a: f64, c: f64, theta: f64) -> AxisymCurvature {
    with_axis(theta, |th| {
        let (s, co) = Jet::sin_cos(th);
        meridian_curvature(s.scale(a), co.scale(c))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::membrane::bending::{curvatures, Curvatures, Stencil};
    use std::f64::consts::PI;

    #[test]
    fn series_curvatures_of_sphere_and_spheroid() {
        for &th in &[0.0, 1e-4, 0.3, 1.0, PI / 2.0, 2.5, PI - 2e-4, PI] {
            let s = spheroid_curvature(2.0, 2.0, th);
            assert!((s.kappa - 0.5).abs() < 1e-12 && (s.kappa_g - 0.25).abs() < 1e-12, "{th}: {s:?}");
            assert!(s.lap_kappa.abs() < 1e-10, "{th}: {s:?}");
            let (a, c) = (1.0, 0.4);
            let e = spheroid_curvature(a, c, th);
            let q = (a * a * th.cos().powi(2) + c * c * th.sin().powi(2)).sqrt();
            let (k1, k2) = (a * c / q.powi(3), c / (a * q));
            assert!((e.k1 - k1).abs() < 1e-11 * k1 && (e.k2 - k2).abs() < 1e-11 * k2, "{th}: {e:?} {k1} {k2}");
        }
    }

    /// Δsκ of the series evaluation against nested central differences of κ(θ) with steps h
    /// and h/2 (h = 2e-3) and their Richardson extrapolation (error O(h⁴)): the exact reference is
    /// accurate far below the mesh errors.
    #[test]
    fn biconcave_laplacian_matches_finite_differences() {
        let a = 1.0;
        let geo = |th: f64| {
            // r and s' = |dX/dθ| of the profile, by the series
            let (s, c) = Jet::sin_cos(th);
            let s2 = s.mul(s);
            let p = Jet::constant(BICONCAVE_C[0]).add(s2.scale(BICONCAVE_C[1])).add(s2.mul(s2).scale(BICONCAVE_C[2]));
            let (r, z) = (s.scale(a), c.mul(p).scale(0.5 * a));
            let (rp, zp) = (r.d().0[0], z.d().0[0]);
            (r.0[0], (rp * rp + zp * zp).sqrt())
        };
        let fd = |th: f64, h: f64| {
            let flux = |t: f64| {
                let (r, sp) = geo(t);
                let dk = (biconcave_curvature(a, t + h / 2.0).kappa - biconcave_curvature(a, t - h / 2.0).kappa) / h;
                r * dk / sp
            };
            let (r, sp) = geo(th);
            (flux(th + h / 2.0) - flux(th - h / 2.0)) / (h * r * sp)
        };
        let h = 2e-3;
        let (mut w1, mut w2, mut wr): (f64, f64, f64) = (0.0, 0.0, 0.0);
        for k in 1..40 {
            let th = k as f64 * PI / 40.0;
            let ex = biconcave_curvature(a, th).lap_kappa;
            let (f1, f2) = (fd(th, h), fd(th, h / 2.0));
            let rel = |v: f64| (v - ex).abs() / (1.0 + ex.abs());
            w1 = w1.max(rel(f1));
            w2 = w2.max(rel(f2));
            wr = wr.max(rel((4.0 * f2 - f1) / 3.0));
        }
        println!("biconcave Δsκ, series vs finite differences: max rel. diff. h: {w1:.2e}, h/2: {w2:.2e}, Richardson: {wr:.2e}");
        assert!(w2 < 0.3 * w1 && wr < 1e-6, "{w1} {w2} {wr}");
        // near the axis the extrapolation joins the direct evaluation smoothly
        let (c0, c1) = (biconcave_curvature(a, 0.0), biconcave_curvature(a, 1.5e-3));
        assert!((c0.k1 - c0.k2).abs() < 1e-9 && (c0.lap_kappa - c1.lap_kappa).abs() < 1e-4 * c0.lap_kappa.abs());
    }

    #[test]
    fn biconcave_mesh_lies_on_profile() {
        let a = 1.0;
        let m = biconcave(3, a).unwrap();
        for x in &m.positions {
            let rho = (x.x * x.x + x.y * x.y).sqrt() / a;
            let zp = 0.5 * a * (1.0 - rho * rho).max(0.0).sqrt() * profile_factor(rho * rho);
            assert!((x.z.abs() - zp).abs() < 1e-12);
        }
        let vol = crate::membrane::geometry::volume(&m, &m.positions).unwrap();
        assert!(vol > 0.0);
        assert!(biconcave(3, 0.0).is_err());
    }

    /// Max and RMS of the Δsκ error over all nodes, relative to `scale`.
    fn stats_lap(c: &Curvatures, ex: &[AxisymCurvature], scale: f64) -> (f64, f64) {
        let d: Vec<f64> = (0..c.len()).map(|i| (c.lap_kappa[i] - ex[i].lap_kappa) / scale).collect();
        let max = d.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        (max, (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt())
    }

    #[test]
    fn biconcave_curvature_errors() {
        let a = 1.0;
        for stencil in [Stencil::OneRing, Stencil::TwoRing] {
            println!("biconcave a = 1: errors of the {stencil:?} fit vs exact, relative to max|exact|");
            println!("level | set | κ max | κ rms | κg max | κg rms | Δsκ max | Δsκ rms");
            let mut prev = (f64::INFINITY, f64::INFINITY);
            for level in 3..=5 {
                let m = biconcave(level, a).unwrap();
                let n = m.n_nodes();
                let mut c = Curvatures::new(n);
                curvatures(&m, &m.positions, stencil, &mut c).unwrap();
                let ex: Vec<AxisymCurvature> = m.positions.iter().map(|x| biconcave_curvature_at(a, x).0).collect();
                let scale = |f: fn(&AxisymCurvature) -> f64| ex.iter().map(|e| f(e).abs()).fold(0.0, f64::max);
                let (sk, sg, sl) = (scale(|e| e.kappa), scale(|e| e.kappa_g), scale(|e| e.lap_kappa));
                let mut rms_all = (0.0, 0.0);
                for (name, rim_ok) in [("all", true), ("ρ≤0.9", false)] {
                    let idx: Vec<usize> = (0..n)
                        .filter(|&i| rim_ok || (m.positions[i].x.powi(2) + m.positions[i].y.powi(2)).sqrt() <= 0.9 * a)
                        .collect();
                    let stats = |d: &dyn Fn(usize) -> f64| {
                        let max = idx.iter().map(|&i| d(i).abs()).fold(0.0, f64::max);
                        let rms = (idx.iter().map(|&i| d(i).powi(2)).sum::<f64>() / idx.len() as f64).sqrt();
                        (max, rms)
                    };
                    let ek = stats(&|i| (c.kappa[i] - ex[i].kappa) / sk);
                    let eg = stats(&|i| (c.kappa_g[i] - ex[i].kappa_g) / sg);
                    let el = stats(&|i| (c.lap_kappa[i] - ex[i].lap_kappa) / sl);
                    println!(
                        "{level} | {name} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e}",
                        ek.0, ek.1, eg.0, eg.1, el.0, el.1
                    );
                    if rim_ok {
                        rms_all = (ek.1, eg.1);
                    }
                }
                println!("      scales: max|κ| = {sk:.4}, max|κg| = {sg:.4}, max|Δsκ| = {sl:.4}");
                let worst = (0..n)
                    .max_by(|&i, &j| {
                        let (di, dj) =
                            ((c.lap_kappa[i] - ex[i].lap_kappa).abs(), (c.lap_kappa[j] - ex[j].lap_kappa).abs());
                        di.total_cmp(&dj)
                    })
                    .unwrap_or(0);
                println!(
                    "      worst Δsκ node: θ = {:.3}, valence {}, fitted {:.3}, exact {:.3}",
                    biconcave_theta(a, &m.positions[worst]),
                    m.ring(worst).len(),
                    c.lap_kappa[worst],
                    ex[worst].lap_kappa
                );
                assert!(rms_all.0 < prev.0 && rms_all.1 < prev.1, "level {level}: {rms_all:?} vs {prev:?}");
                if stencil == Stencil::TwoRing && level == 5 {
                    let lap = stats_lap(&c, &ex, sl);
                    // Δsκ converges with the two-ring stencil (measured max 0.43 / 0.17 / 0.049)
                    assert!(lap.0 < 0.1 && lap.1 < 0.03, "level 5 Δsκ {lap:?}");
                }
                prev = rms_all;
            }
            assert!(prev.0 < 0.03 && prev.1 < 0.03, "level 5 rms {prev:?}");
        }
    }
}
