//! Elastic nodal forces by linear (constant-strain) finite elements.
//!
//! Per triangle (nodes x0, x1, x2), precomputed once from the reference positions X: the local
//! orthonormal frame `e1 = (X1 − X0)/|X1 − X0|`, `e2 = n × e1` (n the unit normal), the
//! reference edge matrix `Dm = [[e1·(X1−X0), e1·(X2−X0)], [e2·(X1−X0), e2·(X2−X0)]]` (2×2), its
//! inverse and the reference area `A0 = det(Dm)/2`. At each evaluation:
//!
//! ```text
//! F = [x1 − x0, x2 − x0] Dm⁻¹                     (3×2 deformation gradient)
//! C = FᵀF = [[c11, c12], [c12, c22]]
//! r = √((c11 − c22)² + 4 c12²),  λ1² = (c11 + c22 + r)/2,  λ2² = det C / λ1²   (λ1 ≥ λ2)
//! s_i = (1/λi) ∂Ws/∂λi
//! S = ½(s1 + s2) I + ½(s1 − s2) [[cos2θ, sin2θ], [sin2θ, −cos2θ]],
//!     cos2θ = (c11 − c22)/r, sin2θ = 2c12/r          (θ the angle of e1; S = Σ s_i e_i e_iᵀ)
//! P = F S,   [f1, f2] = −A0 P Dm⁻ᵀ,   f0 = −f1 − f2
//! ```
//!
//! # Force weighting (`capsule.force_area`)
//!
//! [`ForceArea::Reference`] (default) is the consistent model above: the triangle's forces are
//! weighted by its reference area A0, so that `f = −∂E/∂x`. [`ForceArea::Current`] is the corner
//! study's code (Huet's front-tracking sandbox, `elasticity-ft.h`): the same ∂Ws/∂λ per unit
//! reference area, but the nodal forces multiplied by the triangle's *current* area
//! `A = J A0`, `J = λ1 λ2`:
//!
//! ```text
//! [f1, f2] = −J A0 P Dm⁻ᵀ,   f0 = −f1 − f2          (ForceArea::Current)
//! ```
//!
//! Each triangle's forces are J times the consistent ones: the membrane behaves as if its
//! principal tensions were `J τi` (neo-Hookean: `Gs (λi² − 1/(λ1λ2)²)`; isotropic inflation
//! `Gs (λ² − λ⁻⁴)`, unbounded, where the consistent `Gs (1 − λ⁻⁶)` saturates), so it stiffens
//! where the area grows. Both have the same small-strain moduli (Gs, area modulus 3Gs). The
//! weighted forces still sum to zero with zero torque per triangle (a scalar multiple of a
//! balanced triple), but they are not the gradient of `E = Σ A0 Ws`, which stays the reported
//! energy; the reported tensions τi and σ2 are the law's Cauchy tensions under both weightings.
//!
//! S is written with the unit-norm deviator of C rather than with the eigenvector projectors
//! `(C − λj² I)/(λi² − λj²)`, so that it stays smooth and well conditioned as λ1 → λ2 (there
//! `s1 − s2 → 0` multiplies a bounded matrix; at r = 0 exactly, S = s I).
//!
//! Since `S = 2 ∂Ws/∂C`, `f = −∂E/∂x` exactly for `E = Σ A0 Ws(λ1, λ2)`; each triangle's forces
//! sum to zero and have zero torque (S symmetric), so momentum and angular momentum are
//! conserved to rounding.
//!
//! The parallel evaluation ([`Elastic::forces_par`]) computes each triangle's force triple into a
//! preallocated buffer and gathers them per node in a fixed order (the node → (triangle, corner)
//! lists of the mesh), so its result does not depend on the number of threads and is bitwise
//! equal to the serial one ([`Elastic::forces`]), which follows the same path.

use nalgebra::{Matrix2, Matrix3x2, Vector3};
use rayon::prelude::*;

use super::law::SurfaceLaw;
use super::mesh::Mesh;
use crate::error::{Error, Result};

/// Which area weights a triangle's nodal forces (`capsule.force_area`, module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ForceArea {
    /// The reference area A0: `f = −A0 ∂Ws/∂x = −∂E/∂x`, the consistent model.
    #[default]
    Reference,
    /// The current area `J A0`: the corner study's code; forces J times the consistent ones.
    Current,
}

impl ForceArea {
    /// Name as in the case file.
    pub fn name(self) -> &'static str {
        match self {
            ForceArea::Reference => "reference",
            ForceArea::Current => "current",
        }
    }

    /// The weighting of a case-file name ("reference", "current").
    pub fn from_name(name: &str) -> Option<ForceArea> {
        [ForceArea::Reference, ForceArea::Current].into_iter().find(|f| f.name() == name)
    }
}

/// Per-triangle state of one evaluation (tensions in the units of the law's modulus).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TriangleState {
    /// Larger principal stretch.
    pub l1: f64,
    /// Smaller principal stretch.
    pub l2: f64,
    /// Principal Cauchy tension along the λ1 direction.
    pub tau1: f64,
    /// Principal Cauchy tension along the λ2 direction.
    pub tau2: f64,
    /// max(τ1, τ2).
    pub sigma2: f64,
    /// Current triangle area.
    pub area: f64,
    /// Elastic energy of the triangle, A0·Ws.
    pub energy: f64,
}

/// Precomputed reference data of every triangle, and the gather lists.
#[derive(Clone, Debug)]
struct Reference {
    triangles: Vec<[usize; 3]>,
    dm_inv: Vec<Matrix2<f64>>,
    area0: Vec<f64>,
    corner_start: Vec<usize>,
    corners: Vec<(usize, usize)>,
    force_area: ForceArea,
}

/// Constant-strain-triangle elasticity of one membrane.
#[derive(Clone, Debug)]
pub struct Elastic {
    reference: Reference,
    scratch: Vec<[Vector3<f64>; 3]>,
}

type Triple = [Vector3<f64>; 3];

impl Elastic {
    /// From a mesh's topology and its `reference` positions.
    pub fn new(mesh: &Mesh) -> Result<Elastic> {
        Elastic::from_reference(&mesh.reference, mesh.triangles())
    }

    /// From reference positions and triangles (any set of triangles, closed or not).
    pub fn from_reference(reference: &[Vector3<f64>], triangles: &[[usize; 3]]) -> Result<Elastic> {
        let n = reference.len();
        let mut dm_inv = Vec::with_capacity(triangles.len());
        let mut area0 = Vec::with_capacity(triangles.len());
        for (t, tri) in triangles.iter().enumerate() {
            if tri.iter().any(|&i| i >= n) {
                return Err(Error::Geometry(format!("elastic: triangle {t} has a node index out of range")));
            }
            let d1 = reference[tri[1]] - reference[tri[0]];
            let d2 = reference[tri[2]] - reference[tri[0]];
            let normal = d1.cross(&d2);
            let l1 = d1.norm();
            let twice_area = normal.norm();
            if !(twice_area > 1e-14 * l1 * l1 && twice_area.is_finite()) {
                return Err(Error::Geometry(format!("elastic: reference triangle {t} is degenerate")));
            }
            let e1 = d1 / l1;
            let e2 = (normal / twice_area).cross(&e1);
            let dm = Matrix2::new(l1, e1.dot(&d2), 0.0, e2.dot(&d2));
            let inv = dm
                .try_inverse()
                .ok_or_else(|| Error::Geometry(format!("elastic: reference triangle {t} is singular")))?;
            dm_inv.push(inv);
            area0.push(0.5 * dm.determinant());
        }
        let (corner_start, corners) = super::mesh::corner_lists(n, triangles);
        Ok(Elastic {
            reference: Reference {
                triangles: triangles.to_vec(),
                dm_inv,
                area0,
                corner_start,
                corners,
                force_area: ForceArea::Reference,
            },
            scratch: vec![[Vector3::zeros(); 3]; triangles.len()],
        })
    }

    /// The same operator with forces weighted by `force_area` (default: the reference area).
    pub fn with_force_area(mut self, force_area: ForceArea) -> Elastic {
        self.reference.force_area = force_area;
        self
    }

    /// The force weighting in use.
    pub fn force_area(&self) -> ForceArea {
        self.reference.force_area
    }

    /// Number of nodes the forces are written for.
    pub fn n_nodes(&self) -> usize {
        self.reference.corner_start.len() - 1
    }
    /// Number of triangles.
    pub fn n_triangles(&self) -> usize {
        self.reference.triangles.len()
    }
    /// Reference areas A0 of the triangles.
    pub fn reference_areas(&self) -> &[f64] {
        &self.reference.area0
    }

    fn check(&self, x: &[Vector3<f64>], forces: &[Vector3<f64>], states: &[TriangleState]) -> Result<()> {
        if x.len() != self.n_nodes() || forces.len() != self.n_nodes() || states.len() != self.n_triangles() {
            return Err(Error::Geometry(format!(
                "elastic: buffer sizes (positions {}, forces {}, states {}) do not match the mesh \
                 ({} nodes, {} triangles)",
                x.len(),
                forces.len(),
                states.len(),
                self.n_nodes(),
                self.n_triangles()
            )));
        }
        Ok(())
    }

    /// Nodal elastic forces at positions `x` (`f = −∂E/∂x` with the reference-area weighting, J
    /// times that per triangle with the current-area one), written (overwritten) into `forces`,
    /// and per-triangle states into `states`; returns the total energy `E = Σ A0 Ws`. Serial.
    pub fn forces<L: SurfaceLaw + ?Sized>(
        &mut self,
        law: &L,
        x: &[Vector3<f64>],
        forces: &mut [Vector3<f64>],
        states: &mut [TriangleState],
    ) -> Result<f64> {
        self.check(x, forces, states)?;
        let r = &self.reference;
        let bad = self
            .scratch
            .iter_mut()
            .zip(states.iter_mut())
            .enumerate()
            .map(|(t, (triple, state))| r.evaluate(law, x, t, triple, state))
            .min()
            .unwrap_or(usize::MAX);
        finish(bad)?;
        let scratch = &self.scratch;
        forces.iter_mut().enumerate().for_each(|(i, f)| *f = r.gather(scratch, i));
        Ok(states.iter().map(|s| s.energy).sum())
    }

    /// Same as [`Elastic::forces`], parallel over triangles then over nodes; deterministic and
    /// bitwise equal to the serial result.
    pub fn forces_par<L: SurfaceLaw + ?Sized>(
        &mut self,
        law: &L,
        x: &[Vector3<f64>],
        forces: &mut [Vector3<f64>],
        states: &mut [TriangleState],
    ) -> Result<f64> {
        self.check(x, forces, states)?;
        let r = &self.reference;
        let bad = self
            .scratch
            .par_iter_mut()
            .zip(states.par_iter_mut())
            .enumerate()
            .map(|(t, (triple, state))| r.evaluate(law, x, t, triple, state))
            .min()
            .unwrap_or(usize::MAX);
        finish(bad)?;
        let scratch = &self.scratch;
        forces.par_iter_mut().enumerate().for_each(|(i, f)| *f = r.gather(scratch, i));
        Ok(states.iter().map(|s| s.energy).sum())
    }

    /// Total elastic energy `E = Σ A0 Ws(λ1, λ2)` at positions `x` (no forces).
    pub fn energy<L: SurfaceLaw + ?Sized>(&self, law: &L, x: &[Vector3<f64>]) -> Result<f64> {
        if x.len() != self.n_nodes() {
            return Err(Error::Geometry(format!("elastic: {} positions for {} nodes", x.len(), self.n_nodes())));
        }
        let r = &self.reference;
        let mut e = 0.0;
        for t in 0..r.triangles.len() {
            let (_, c) = r.deformation(x, t);
            let (l1, l2) = principal(&c).ok_or_else(|| bad_triangle(t))?;
            e += r.area0[t] * law.energy(l1, l2);
        }
        Ok(e)
    }
}

fn bad_triangle(t: usize) -> Error {
    Error::Geometry(format!("elastic: triangle {t} is degenerate or inverted (det C ≤ 0 or not finite)"))
}

fn finish(bad: usize) -> Result<()> {
    if bad == usize::MAX {
        Ok(())
    } else {
        Err(bad_triangle(bad))
    }
}

/// Principal stretches (λ1 ≥ λ2) of a 2×2 right Cauchy–Green tensor, or `None` if not positive.
fn principal(c: &Matrix2<f64>) -> Option<(f64, f64)> {
    let (c11, c12, c22) = (c[(0, 0)], c[(0, 1)], c[(1, 1)]);
    let r = (c11 - c22).hypot(2.0 * c12);
    let mu1 = 0.5 * (c11 + c22 + r);
    let det = c11 * c22 - c12 * c12;
    if !(mu1 > 0.0 && det > 0.0 && mu1.is_finite() && det.is_finite()) {
        return None;
    }
    Some((mu1.sqrt(), (det / mu1).sqrt()))
}

impl Reference {
    /// Deformation gradient F (3×2) and C = FᵀF of triangle t.
    #[inline]
    fn deformation(&self, x: &[Vector3<f64>], t: usize) -> (Matrix3x2<f64>, Matrix2<f64>) {
        let tri = self.triangles[t];
        let d = Matrix3x2::from_columns(&[x[tri[1]] - x[tri[0]], x[tri[2]] - x[tri[0]]]);
        let f = d * self.dm_inv[t];
        let c = f.transpose() * f;
        (f, c)
    }

    /// Force triple and state of triangle t; returns `usize::MAX` on success, `t` on failure.
    #[inline]
    fn evaluate<L: SurfaceLaw + ?Sized>(
        &self,
        law: &L,
        x: &[Vector3<f64>],
        t: usize,
        triple: &mut Triple,
        state: &mut TriangleState,
    ) -> usize {
        let (f, c) = self.deformation(x, t);
        let Some((l1, l2)) = principal(&c) else {
            return t;
        };
        let (w1, w2) = law.dw(l1, l2);
        let (s1, s2) = (w1 / l1, w2 / l2);
        let (c11, c12, c22) = (c[(0, 0)], c[(0, 1)], c[(1, 1)]);
        let r = (c11 - c22).hypot(2.0 * c12);
        let (cos2, sin2) = if r > 0.0 { ((c11 - c22) / r, 2.0 * c12 / r) } else { (1.0, 0.0) };
        let mean = 0.5 * (s1 + s2);
        let half = 0.5 * (s1 - s2);
        let s = Matrix2::new(mean + half * cos2, half * sin2, half * sin2, mean - half * cos2);
        let a0 = self.area0[t];
        let weight = match self.force_area {
            ForceArea::Reference => a0,
            ForceArea::Current => a0 * (l1 * l2),
        };
        let g = (f * s) * self.dm_inv[t].transpose() * (-weight);
        let f1: Vector3<f64> = g.column(0).into_owned();
        let f2: Vector3<f64> = g.column(1).into_owned();
        *triple = [-f1 - f2, f1, f2];
        let (tau1, tau2) = law.tensions(l1, l2);
        let tri = self.triangles[t];
        let area = 0.5 * (x[tri[1]] - x[tri[0]]).cross(&(x[tri[2]] - x[tri[0]])).norm();
        *state = TriangleState { l1, l2, tau1, tau2, sigma2: tau1.max(tau2), area, energy: a0 * law.energy(l1, l2) };
        usize::MAX
    }

    /// Sum of the corner forces of node i, in the fixed order of its corner list.
    #[inline]
    fn gather(&self, scratch: &[Triple], i: usize) -> Vector3<f64> {
        let mut acc = Vector3::zeros();
        for &(t, c) in &self.corners[self.corner_start[i]..self.corner_start[i + 1]] {
            acc += scratch[t][c];
        }
        acc
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::membrane::geometry;
    use crate::membrane::law::tests::Lcg;
    use crate::membrane::law::{MembraneLaw, NeoHookean, Skalak};

    fn laws() -> Vec<(&'static str, MembraneLaw)> {
        vec![
            ("neo-Hookean", MembraneLaw::NeoHookean(NeoHookean { gs: 1.0 })),
            ("Skalak C=1", MembraneLaw::Skalak(Skalak { gs: 1.0, c: 1.0 })),
        ]
    }

    fn perturbed_sphere(seed: u64) -> (Mesh, Vec<Vector3<f64>>) {
        let mesh = Mesh::icosphere(2).unwrap();
        let mut rng = Lcg(seed);
        let x = mesh
            .reference
            .iter()
            .map(|p| {
                let d = Vector3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
                Vector3::new(1.1 * p.x, 0.95 * p.y, 1.05 * p.z) + 0.03 * d
            })
            .collect();
        (mesh, x)
    }

    #[test]
    fn forces_are_minus_energy_gradient() {
        let (mesh, x) = perturbed_sphere(99);
        let h = 1e-6;
        for (name, law) in laws() {
            let mut el = Elastic::new(&mesh).unwrap();
            let mut f = vec![Vector3::zeros(); mesh.n_nodes()];
            let mut st = vec![TriangleState::default(); mesh.n_triangles()];
            let e = el.forces(&law, &x, &mut f, &mut st).unwrap();
            assert!((e - el.energy(&law, &x).unwrap()).abs() <= 1e-13 * e.abs());
            let mut xp = x.clone();
            let mut err: f64 = 0.0;
            let mut fmax: f64 = 0.0;
            for i in 0..mesh.n_nodes() {
                for k in 0..3 {
                    let x0 = xp[i][k];
                    xp[i][k] = x0 + h;
                    let ep = el.energy(&law, &xp).unwrap();
                    xp[i][k] = x0 - h;
                    let em = el.energy(&law, &xp).unwrap();
                    xp[i][k] = x0;
                    let fd = -(ep - em) / (2.0 * h);
                    err = err.max((fd - f[i][k]).abs());
                    fmax = fmax.max(f[i][k].abs());
                }
            }
            println!("{name}: max |f − (−∇E)_FD| / max|f| = {:.3e}", err / fmax);
            assert!(err / fmax <= 1e-6, "{name}: {}", err / fmax);
        }
    }

    #[test]
    fn momentum_and_torque_conserved_and_parallel_deterministic() {
        let (mesh, x) = perturbed_sphere(5);
        for ((name, law), force_area) in
            laws().into_iter().flat_map(|l| [(l, ForceArea::Reference), (l, ForceArea::Current)])
        {
            let name = format!("{name}, {} area", force_area.name());
            let mut el = Elastic::new(&mesh).unwrap().with_force_area(force_area);
            let mut f = vec![Vector3::zeros(); mesh.n_nodes()];
            let mut fp = f.clone();
            let mut st = vec![TriangleState::default(); mesh.n_triangles()];
            let mut stp = st.clone();
            let e = el.forces(&law, &x, &mut f, &mut st).unwrap();
            let ep = el.forces_par(&law, &x, &mut fp, &mut stp).unwrap();
            assert_eq!(e.to_bits(), ep.to_bits());
            assert_eq!(f, fp, "{name}: parallel result differs from serial");
            assert_eq!(st, stp);
            let scale: f64 = f.iter().zip(&x).map(|(fi, xi)| fi.norm() * xi.norm().max(1.0)).sum();
            let sum_f: Vector3<f64> = f.iter().sum();
            let torque: Vector3<f64> = x.iter().zip(&f).map(|(xi, fi)| xi.cross(fi)).sum();
            println!(
                "{name}: |Σf|/Σ|f| = {:.2e}, |Σx×f|/Σ|x||f| = {:.2e}",
                sum_f.norm() / scale,
                torque.norm() / scale
            );
            assert!(sum_f.norm() <= 1e-12 * scale);
            assert!(torque.norm() <= 1e-12 * scale);
        }
    }

    /// Reference triangle in the plane z = 0, deformed by diag(a, b, 1) and then rotated.
    fn stretched_triangle(a: f64, b: f64) -> (Elastic, Vec<Vector3<f64>>) {
        let xr = vec![Vector3::new(0.1, -0.2, 0.0), Vector3::new(1.2, 0.1, 0.0), Vector3::new(0.4, 0.9, 0.0)];
        let el = Elastic::from_reference(&xr, &[[0, 1, 2]]).unwrap();
        let rot = nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1);
        let x = xr.iter().map(|p| rot * Vector3::new(a * p.x, b * p.y, p.z) + Vector3::new(0.5, 2.0, -1.0)).collect();
        (el, x)
    }

    fn single(law: &MembraneLaw, a: f64, b: f64) -> TriangleState {
        let (mut el, x) = stretched_triangle(a, b);
        let mut f = vec![Vector3::zeros(); 3];
        let mut st = vec![TriangleState::default(); 1];
        el.forces(law, &x, &mut f, &mut st).unwrap();
        st[0]
    }

    #[test]
    fn single_triangle_uniaxial_neo_hookean() {
        let law = MembraneLaw::NeoHookean(NeoHookean { gs: 1.0 });
        let table = [(1.05, 0.146501), (1.1, 0.286906), (1.2, 0.553808), (1.5, 1.292786), (2.0, 2.474874)];
        for (l, tab) in table {
            let s = single(&law, l, l.powf(-0.5));
            let exact = (l * l * l - 1.0) / l.powf(1.5);
            println!("uniaxial λ1 = {l}: τ1/Gs = {:.9}, exact {exact:.9}, τ2 = {:.2e}", s.tau1, s.tau2);
            assert!((s.l1 - l).abs() <= 1e-12 * l);
            assert!((s.tau1 / exact - 1.0).abs() <= 1e-9);
            assert!(s.tau2.abs() <= 1e-9);
            assert!((s.tau1 - tab).abs() <= 1e-6);
            assert_eq!(s.sigma2, s.tau1);
        }
    }

    #[test]
    fn single_triangle_isotropic() {
        let nh = MembraneLaw::NeoHookean(NeoHookean { gs: 1.0 });
        let sk = MembraneLaw::Skalak(Skalak { gs: 1.0, c: 1.0 });
        for (l, tab_nh, tab_sk) in [
            (1.05, 0.253785, 0.340096),
            (1.1, 0.435526, 0.771561),
            (1.2, 0.665102, 1.985984),
            (1.5, 0.912209, f64::NAN),
        ] {
            let s = single(&nh, l, l);
            let exact = 1.0 - l.powi(-6);
            assert!((s.tau1 / exact - 1.0).abs() <= 1e-9 && (s.tau2 / exact - 1.0).abs() <= 1e-9);
            assert!((s.tau1 - tab_nh).abs() <= 1e-6);
            let s = single(&sk, l, l);
            let exact = (l * l - 1.0) + l * l * (l.powi(4) - 1.0);
            assert!((s.tau1 / exact - 1.0).abs() <= 1e-9 && (s.tau2 / exact - 1.0).abs() <= 1e-9);
            if tab_sk.is_finite() {
                assert!((s.tau1 - tab_sk).abs() <= 1e-6);
            }
        }
    }

    #[test]
    fn near_isotropic_triangle_is_smooth() {
        // forces at λ1 = λ2 exactly and at a 1e-9 split agree to the size of the split
        let law = MembraneLaw::Skalak(Skalak { gs: 1.0, c: 2.0 });
        let mut out = Vec::new();
        for b in [1.2, 1.2 * (1.0 + 1e-9)] {
            let (mut el, x) = stretched_triangle(1.2, b);
            let mut f = vec![Vector3::zeros(); 3];
            let mut st = vec![TriangleState::default(); 1];
            el.forces(&law, &x, &mut f, &mut st).unwrap();
            assert!(f.iter().all(|v| v.iter().all(|c| c.is_finite())));
            out.push(f);
        }
        let diff: f64 = out[0].iter().zip(&out[1]).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
        let size: f64 = out[0].iter().map(|a| a.norm()).fold(0.0, f64::max);
        assert!(diff <= 1e-7 * size, "{diff} vs {size}");
    }

    #[test]
    fn inflated_sphere_pressure() {
        let mut mesh = Mesh::icosphere(4).unwrap();
        let law = MembraneLaw::NeoHookean(NeoHookean { gs: 1.0 });
        let mut el = Elastic::new(&mesh).unwrap();
        let mut f = vec![Vector3::zeros(); mesh.n_nodes()];
        let mut n = f.clone();
        let mut st = vec![TriangleState::default(); mesh.n_triangles()];
        for l in [1.05, 1.1, 1.2] {
            mesh.positions = mesh.reference.iter().map(|p| p * l).collect();
            el.forces_par(&law, &mesh.positions, &mut f, &mut st).unwrap();
            geometry::node_normals(&mesh, &mesh.positions, &mut n).unwrap();
            let area = geometry::area(&mesh, &mesh.positions).unwrap();
            // the elastic force points inward (−n): the pressure it balances is −Σ f·n / A
            let p = -f.iter().zip(&n).map(|(fi, ni)| fi.dot(ni)).sum::<f64>() / area;
            let exact = 2.0 * (1.0 - l.powi(-6)) / l;
            println!("inflation λ = {l}: Δp a/Gs = {p:.6}, exact {exact:.6}, ratio {:.6}", p / exact);
            assert!((p / exact - 1.0).abs() < 0.01);
            let geometry::Sigma2Stats { area_mean: mean, max, .. } = geometry::sigma2_stats(&st);
            assert!((mean / (1.0 - l.powi(-6)) - 1.0).abs() < 1e-9 && (max / mean - 1.0).abs() < 1e-9);
        }
    }

    /// Current-area weighting: every triangle's three forces are J = A/A0 times the consistent
    /// ones, J measured from the triangle's geometry (not from the code's λ1 λ2).
    #[test]
    fn current_area_forces_are_j_times_consistent_per_triangle() {
        let (mesh, x) = perturbed_sphere(17);
        for (name, law) in laws() {
            let mut worst: f64 = 0.0;
            let (mut jmin, mut jmax) = (f64::INFINITY, 0.0_f64);
            for tri in mesh.triangles() {
                let mut consistent = Elastic::from_reference(&mesh.reference, &[*tri]).unwrap();
                let mut current = consistent.clone().with_force_area(ForceArea::Current);
                assert_eq!(consistent.force_area(), ForceArea::Reference);
                let mut fr = vec![Vector3::zeros(); mesh.n_nodes()];
                let mut fc = fr.clone();
                let mut sr = vec![TriangleState::default(); 1];
                let mut sc = sr.clone();
                let er = consistent.forces(&law, &x, &mut fr, &mut sr).unwrap();
                let ec = current.forces(&law, &x, &mut fc, &mut sc).unwrap();
                // the energy and every per-triangle output are those of the law, whatever the weighting
                assert_eq!(er.to_bits(), ec.to_bits());
                assert_eq!(sr, sc);
                let area = |p: &[Vector3<f64>]| 0.5 * (p[tri[1]] - p[tri[0]]).cross(&(p[tri[2]] - p[tri[0]])).norm();
                let j = area(&x) / area(&mesh.reference);
                jmin = jmin.min(j);
                jmax = jmax.max(j);
                let size = tri.iter().map(|&i| fr[i].norm()).fold(0.0, f64::max);
                for &i in tri {
                    worst = worst.max((fc[i] - j * fr[i]).norm() / size);
                }
                // nodes outside the triangle get nothing under either weighting
                let others: f64 = (0..mesh.n_nodes()).filter(|i| !tri.contains(i)).map(|i| fc[i].norm()).sum();
                assert_eq!(others, 0.0);
            }
            println!("{name}: J in [{jmin:.3}, {jmax:.3}], max |f_current − J f_reference| / |f| = {worst:.2e}");
            assert!(jmax - jmin > 0.2, "the test deformation must vary J");
            assert!(worst <= 1e-12, "{name}: {worst}");
        }
    }

    /// Sphere inflated to R = λ: the pressure each weighting implies. Exactly (any mesh), by
    /// virtual work along the uniform dilation x = λX: `Σ f·X = −J dE/dλ` with J = λ² on every
    /// triangle for the current area, 1 for the reference area, and `E = A0_tot Ws(λ, λ)`; so the
    /// pressure balancing the forces is `p = −Σ f·X / (dV/dλ)`, `V = λ³ V0`, i.e.
    /// `p = J · 2 Gs A0_tot (λ − λ⁻⁵) / (3 λ² V0)` — on the exact sphere (A0_tot = 3 V0 = 4π)
    /// `2(1 − λ⁻⁶)/λ` (reference) and `2λ(1 − λ⁻⁶)` (current, the study's membrane).
    #[test]
    fn inflated_sphere_pressure_both_weightings() {
        let mut mesh = Mesh::icosphere(4).unwrap();
        let law = MembraneLaw::NeoHookean(NeoHookean { gs: 1.0 });
        let a0: f64 = Elastic::new(&mesh).unwrap().reference_areas().iter().sum();
        let v0 = geometry::volume(&mesh, &mesh.reference).unwrap();
        let mut f = vec![Vector3::zeros(); mesh.n_nodes()];
        let mut n = f.clone();
        let mut st = vec![TriangleState::default(); mesh.n_triangles()];
        for force_area in [ForceArea::Reference, ForceArea::Current] {
            let mut el = Elastic::new(&mesh).unwrap().with_force_area(force_area);
            for l in [1.05, 1.1, 1.2, 1.5] {
                mesh.positions = mesh.reference.iter().map(|p| p * l).collect();
                el.forces_par(&law, &mesh.positions, &mut f, &mut st).unwrap();
                let j = if force_area == ForceArea::Current { l * l } else { 1.0 };
                let virtual_work: f64 = -f.iter().zip(&mesh.reference).map(|(fi, xi)| fi.dot(xi)).sum::<f64>();
                let p_exact_mesh = j * 2.0 * a0 * (l - l.powi(-5)) / (3.0 * l * l * v0);
                let p_vw = virtual_work / (3.0 * l * l * v0);
                assert!((p_vw / p_exact_mesh - 1.0).abs() <= 1e-12, "{p_vw} vs {p_exact_mesh}");
                // the same pressure measured through the node normals, against the exact sphere
                geometry::node_normals(&mesh, &mesh.positions, &mut n).unwrap();
                let area = geometry::area(&mesh, &mesh.positions).unwrap();
                let p = -f.iter().zip(&n).map(|(fi, ni)| fi.dot(ni)).sum::<f64>() / area;
                let exact = j * 2.0 * (1.0 - l.powi(-6)) / l;
                println!(
                    "{} area, λ = {l}: Δp a/Gs = {p:.6} (normals), {p_vw:.6} (virtual work), sphere {exact:.6}",
                    force_area.name()
                );
                // measured 2e-6 at level 4 for both weightings
                assert!((p / exact - 1.0).abs() < 1e-5, "{p} vs {exact}");
                // the reported tensions stay the law's Cauchy tensions, 1 − λ⁻⁶
                let geometry::Sigma2Stats { area_mean: mean, max, .. } = geometry::sigma2_stats(&st);
                assert!((mean / (1.0 - l.powi(-6)) - 1.0).abs() < 1e-9 && (max / mean - 1.0).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn rejects_bad_input() {
        let mesh = Mesh::icosphere(1).unwrap();
        let law = NeoHookean { gs: 1.0 };
        let mut el = Elastic::new(&mesh).unwrap();
        let mut f = vec![Vector3::zeros(); mesh.n_nodes()];
        let mut st = vec![TriangleState::default(); mesh.n_triangles()];
        assert!(el.forces(&law, &mesh.positions[1..], &mut f, &mut st).is_err());
        let mut x = mesh.positions.clone();
        let t = mesh.triangles()[3];
        x[t[1]] = x[t[0]];
        assert!(el.forces_par(&law, &x, &mut f, &mut st).is_err());
    }
}
