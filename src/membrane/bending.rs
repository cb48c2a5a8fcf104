//! Helfrich bending: nodal curvatures by local surface fitting (two-ring quartic by default, the
//! study's one-ring paraboloid as an option), and the bending force and energy.
//!
//! Convention (SPEC.md, REFERENCES.md "Conventions"): outward normal n, mean curvature
//! κ = +1/R on a sphere of radius R, Gaussian curvature κg, surface Laplacian Δs,
//! spontaneous curvature κ0 (per node, or one value for all nodes).
//!
//! ```text
//! force per area  f = +2 Eb (Δsκ + 2 (κ − κ0)(κ² − κg + κ0 κ)) n
//! nodal force     f_i = f(x_i) A_i
//! energy          E = 2 Eb Σ_i (κ_i − κ0_i)² A_i
//! ```
//!
//! `A_i` is the **mixed Voronoi area** of Meyer et al. (2003), as in the study: per triangle of the
//! one-ring, the Voronoi share `(|x_i − x_k|² cot γ_l + |x_i − x_l|² cot γ_k)/8` if the triangle
//! is not obtuse, half the triangle area if it is obtuse at `x_i`, a quarter otherwise; the `A_i`
//! sum to the total area exactly.
//!
//! # Curvatures, two-ring stencil ([`Stencil::TwoRing`], the default)
//!
//! The patch is the two-ring (15–18 nodes on an icosphere). In the frame of the area-weighted
//! start normal, `w` is fitted by the full quartic of [`super::fit`] (14 coefficients, linear
//! terms included; Householder QR), and κ, κg follow from its first five coefficients by the
//! graph formulas below (which account for the tilt β3, β4 exactly); the stored normal is the
//! fitted one. Δsκ: a full cubic (9 coefficients) fit of `κ_j − κ_i` over the two-ring in the
//! frame of the fitted normal, `Δsκ = 2 (β0 + β2)`. κ, κg are then O(h³) accurate (O(h⁴) on a
//! sphere) and Δsκ converges pointwise, where the one-ring's fit of a fit does not
//! (docs/validation.md §5).
//!
//! # Curvatures, one-ring stencil ([`Stencil::OneRing`], as in the study's `curvature-ft.h`)
//!
//! At node i, with a local orthonormal frame (t1, t2, n), every ring neighbour j gives
//! `d = x_j − x_i`, `(u, v, w) = (d·t1, d·t2, d·n)`, and
//! `w ≈ β0 u² + β1 uv + β2 v² + β3 u + β4 v` is fitted by least squares (u, v, w scaled by the
//! mean neighbour distance for conditioning; 5 × 5 normal equations, Gaussian elimination with
//! partial pivoting, fixed-size stack arrays). The normal is then tilted to the fitted one,
//! `n ← normalise(n − β3 t1 − β4 t2)`, and the fit repeated, at most [`MAX_NORMAL_FITS`] fits in
//! all (stopping once `β3² + β4² < 1e-24`). The start normal is the area-weighted one of the ring
//! triangles. From the last fit (with `g = 1 + β3² + β4²`):
//!
//! ```text
//! κ  = −(β0 + β2 + β0 β4² + β2 β3² − β1 β3 β4) / g^{3/2}
//! κg = (4 β0 β2 − β1²) / g²
//! ```
//!
//! The sign: with n outward the sphere near x_i is `w ≈ −(u² + v²)/(2R)`, so β0 = β2 = −1/(2R)
//! and κ = +1/R (the numerics brief's formula, which is written for this orientation).
//! The normal stored (and used for the force) is the fitted one.
//!
//! Δsκ: a second fit of `κ_j − κ_i` over the ring, in the same final frame,
//! `κ_j − κ_i ≈ β0 u² + β1 uv + β2 v² + β3 u + β4 v`, gives `Δsκ = 2 (β0 + β2)` (exact for the
//! Laplace–Beltrami operator at a point where the coordinate plane is tangent, since the metric
//! of the graph parametrisation is stationary there).
//!
//! Rings need [`MIN_RING`]..=[`MAX_RING`] neighbours; others are rejected with an error. No heap
//! allocation per node; the output lives in a caller-owned [`Curvatures`] workspace. The parallel
//! variants ([`curvatures_par`], [`Bending::forces_par`]) do the same per-node work on rayon
//! threads and give bitwise the serial result (nodes are independent; no reductions).

use nalgebra::Vector3;
use rayon::prelude::*;

use super::fit::{self, MAX_PATCH};
use super::mesh::Mesh;
use crate::error::{Error, Result};

/// Largest one-ring accepted.
pub const MAX_RING: usize = 12;
/// Smallest one-ring accepted (five unknowns in the fit).
pub const MIN_RING: usize = 5;
/// Maximum number of paraboloid fits per node (normal re-fitting).
pub const MAX_NORMAL_FITS: usize = 5;

/// Which patch and polynomial the curvatures are fitted with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stencil {
    /// The study's: paraboloid on the one-ring for κ, κg and again for Δsκ.
    OneRing,
    /// Quartic on the two-ring for κ, κg; cubic on the two-ring for Δsκ (the default: the
    /// κ0 = 0 sphere residual converges in the max norm, see docs/validation.md §5).
    #[default]
    TwoRing,
}

impl Stencil {
    /// Its name in a case file.
    pub fn name(self) -> &'static str {
        match self {
            Stencil::OneRing => "one-ring",
            Stencil::TwoRing => "two-ring",
        }
    }
}

fn geometry_error(message: impl Into<String>) -> Error {
    Error::Geometry(message.into())
}

/// Per-node curvature fields (structure of arrays), reused between evaluations.
#[derive(Clone, Debug, Default)]
pub struct Curvatures {
    /// Mean curvature κ (+1/R on a sphere).
    pub kappa: Vec<f64>,
    /// Gaussian curvature κg.
    pub kappa_g: Vec<f64>,
    /// Surface Laplacian of κ.
    pub lap_kappa: Vec<f64>,
    /// Fitted outward unit normal.
    pub normal: Vec<Vector3<f64>>,
    /// Mixed Voronoi node area.
    pub area: Vec<f64>,
}

impl Curvatures {
    /// Workspace for `n` nodes (zeros).
    pub fn new(n: usize) -> Curvatures {
        Curvatures {
            kappa: vec![0.0; n],
            kappa_g: vec![0.0; n],
            lap_kappa: vec![0.0; n],
            normal: vec![Vector3::zeros(); n],
            area: vec![0.0; n],
        }
    }
    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.kappa.len()
    }
    /// True for a workspace of no nodes.
    pub fn is_empty(&self) -> bool {
        self.kappa.is_empty()
    }
    fn check(&self, n: usize) -> Result<()> {
        let ok = self.kappa.len() == n
            && self.kappa_g.len() == n
            && self.lap_kappa.len() == n
            && self.normal.len() == n
            && self.area.len() == n;
        if ok {
            Ok(())
        } else {
            Err(geometry_error(format!("membrane bending: curvature workspace of {} for {n} nodes", self.kappa.len())))
        }
    }
}

/// Spontaneous (reference) mean curvature κ0.
#[derive(Clone, Debug, PartialEq)]
pub enum Kappa0 {
    /// The same κ0 at every node.
    Uniform(f64),
    /// One κ0 per node.
    PerNode(Vec<f64>),
}

impl Kappa0 {
    /// κ0 at node `i`.
    #[inline]
    pub fn at(&self, i: usize) -> f64 {
        match self {
            Kappa0::Uniform(k) => *k,
            Kappa0::PerNode(k) => k[i],
        }
    }
    /// Check a bending modulus and this κ0 for a bending operator's constructor.
    pub(crate) fn validate(&self, eb: f64) -> Result<()> {
        if !(eb.is_finite() && eb >= 0.0) {
            return Err(Error::case("membrane.bending_modulus", eb, "a finite value ≥ 0"));
        }
        let finite = match self {
            Kappa0::Uniform(k) => k.is_finite(),
            Kappa0::PerNode(k) => k.iter().all(|k| k.is_finite()),
        };
        if !finite {
            return Err(Error::case("membrane.reference_curvature", "non-finite", "finite values"));
        }
        Ok(())
    }
    /// Check a per-node κ0 against the node count `n`; `who` names the operator in the error.
    pub(crate) fn check_len(&self, n: usize, who: &str) -> Result<()> {
        match self {
            Kappa0::PerNode(k) if k.len() != n => {
                Err(geometry_error(format!("membrane {who}: {} values of κ0 for {n} nodes", k.len())))
            }
            _ => Ok(()),
        }
    }
}

/// The Helfrich moduli that both bending operators ([`Bending`], [`super::juelicher::Juelicher`])
/// share: the bending modulus Eb* = Eb/(Gs a²) ≥ 0 and the spontaneous curvature κ0.
#[derive(Clone, Debug, PartialEq)]
pub struct Helfrich {
    eb: f64,
    kappa0: Kappa0,
}

impl Helfrich {
    /// Modulus `eb` with one κ0 for all nodes.
    pub fn uniform(eb: f64, kappa0: f64) -> Result<Helfrich> {
        Helfrich::new(eb, Kappa0::Uniform(kappa0))
    }
    /// Modulus `eb` with the given κ0 (a per-node κ0 is checked against the mesh at evaluation).
    pub fn new(eb: f64, kappa0: Kappa0) -> Result<Helfrich> {
        kappa0.validate(eb)?;
        Ok(Helfrich { eb, kappa0 })
    }
    /// Bending modulus.
    pub fn eb(&self) -> f64 {
        self.eb
    }
    /// Spontaneous curvature.
    pub fn kappa0(&self) -> &Kappa0 {
        &self.kappa0
    }
    /// κ0 at node `i`.
    #[inline]
    pub fn kappa0_at(&self, i: usize) -> f64 {
        self.kappa0.at(i)
    }
    /// Check a per-node κ0 against the node count `n`; `who` names the operator in the error.
    pub(crate) fn check_len(&self, n: usize, who: &str) -> Result<()> {
        self.kappa0.check_len(n, who)
    }
}

/// Helfrich bending by local fits of the curvatures, with moduli [`Helfrich`].
#[derive(Clone, Debug, PartialEq)]
pub struct Bending {
    moduli: Helfrich,
    stencil: Stencil,
}

impl Bending {
    /// Bending with modulus `eb` and one κ0 for all nodes, on the default stencil.
    pub fn new(eb: f64, kappa0: f64) -> Result<Bending> {
        Ok(Bending::with_moduli(Helfrich::uniform(eb, kappa0)?))
    }
    /// Bending with the given moduli, on the default stencil.
    pub fn with_moduli(moduli: Helfrich) -> Bending {
        Bending { moduli, stencil: Stencil::default() }
    }
    /// The same bending with another curvature stencil.
    pub fn with_stencil(mut self, stencil: Stencil) -> Bending {
        self.stencil = stencil;
        self
    }
    /// Curvature stencil.
    pub fn stencil(&self) -> Stencil {
        self.stencil
    }
    /// Its moduli.
    pub fn moduli(&self) -> &Helfrich {
        &self.moduli
    }
    fn check_kappa0(&self, n: usize) -> Result<()> {
        self.moduli.check_len(n, "bending")
    }

    /// Normal force per unit area at node i from its curvatures:
    /// `2 Eb (Δsκ + 2 (κ − κ0)(κ² − κg + κ0 κ))` (along the outward normal).
    #[inline]
    pub fn pressure_at(&self, curv: &Curvatures, i: usize) -> f64 {
        let (k, kg, k0) = (curv.kappa[i], curv.kappa_g[i], self.moduli.kappa0_at(i));
        2.0 * self.moduli.eb * (curv.lap_kappa[i] + 2.0 * (k - k0) * (k * k - kg + k0 * k))
    }

    /// Nodal bending forces (overwriting `out`) from already computed curvatures.
    pub fn forces_from(&self, curv: &Curvatures, out: &mut [Vector3<f64>]) -> Result<()> {
        let n = out.len();
        curv.check(n)?;
        self.check_kappa0(n)?;
        if self.moduli.eb == 0.0 {
            out.fill(Vector3::zeros());
            return Ok(());
        }
        for (i, f) in out.iter_mut().enumerate() {
            *f = curv.normal[i] * (self.pressure_at(curv, i) * curv.area[i]);
        }
        Ok(())
    }

    /// Nodal bending forces at positions `x`, overwriting `out`; `curv` is the workspace (left
    /// holding the curvatures, except when Eb = 0, where nothing is computed).
    pub fn forces(
        &self,
        mesh: &Mesh,
        x: &[Vector3<f64>],
        curv: &mut Curvatures,
        out: &mut [Vector3<f64>],
    ) -> Result<()> {
        check_len(mesh, x.len(), out.len())?;
        if self.moduli.eb == 0.0 {
            out.fill(Vector3::zeros());
            return Ok(());
        }
        curvatures(mesh, x, self.stencil, curv)?;
        self.forces_from(curv, out)
    }

    /// As [`Bending::forces`], with the per-node work on rayon threads (bitwise the same result).
    pub fn forces_par(
        &self,
        mesh: &Mesh,
        x: &[Vector3<f64>],
        curv: &mut Curvatures,
        out: &mut [Vector3<f64>],
    ) -> Result<()> {
        check_len(mesh, x.len(), out.len())?;
        if self.moduli.eb == 0.0 {
            out.fill(Vector3::zeros());
            return Ok(());
        }
        curvatures_par(mesh, x, self.stencil, curv)?;
        curv.check(out.len())?;
        self.check_kappa0(out.len())?;
        out.par_iter_mut()
            .enumerate()
            .for_each(|(i, f)| *f = curv.normal[i] * (self.pressure_at(curv, i) * curv.area[i]));
        Ok(())
    }

    /// Bending energy `2 Eb Σ (κ_i − κ0_i)² A_i` from already computed curvatures.
    pub fn energy_from(&self, curv: &Curvatures) -> Result<f64> {
        let n = curv.len();
        curv.check(n)?;
        self.check_kappa0(n)?;
        if self.moduli.eb == 0.0 {
            return Ok(0.0);
        }
        let s: f64 = (0..n).map(|i| (curv.kappa[i] - self.moduli.kappa0_at(i)).powi(2) * curv.area[i]).sum();
        Ok(2.0 * self.moduli.eb * s)
    }

    /// Bending energy at positions `x` (`curv` is the workspace; untouched when Eb = 0).
    pub fn energy(&self, mesh: &Mesh, x: &[Vector3<f64>], curv: &mut Curvatures) -> Result<f64> {
        check_len(mesh, x.len(), mesh.n_nodes())?;
        if self.moduli.eb == 0.0 {
            return Ok(0.0);
        }
        curvatures(mesh, x, self.stencil, curv)?;
        self.energy_from(curv)
    }
}

fn check_len(mesh: &Mesh, nx: usize, nout: usize) -> Result<()> {
    if nx != mesh.n_nodes() || nout != mesh.n_nodes() {
        return Err(geometry_error(format!(
            "membrane bending: {nx} positions / {nout} outputs for {} nodes",
            mesh.n_nodes()
        )));
    }
    Ok(())
}

/// Tangent frame (t1, t2) of a unit normal; deterministic.
#[inline]
fn frame(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let (ax, ay, az) = (n.x.abs(), n.y.abs(), n.z.abs());
    let e = if ax <= ay && ax <= az {
        Vector3::x()
    } else if ay <= az {
        Vector3::y()
    } else {
        Vector3::z()
    };
    let t1 = e.cross(n).normalize();
    let t2 = n.cross(&t1);
    (t1, t2)
}

/// Least-squares fit of `w ≈ β0 u² + β1 uv + β2 v² + β3 u + β4 v` over `m` samples; `None` if
/// singular.
fn fit5(u: &[f64], v: &[f64], w: &[f64]) -> Option<[f64; 5]> {
    let mut a = [[0.0f64; 5]; 5];
    let mut b = [0.0f64; 5];
    for k in 0..u.len() {
        let row = [u[k] * u[k], u[k] * v[k], v[k] * v[k], u[k], v[k]];
        for p in 0..5 {
            b[p] += row[p] * w[k];
            for q in 0..5 {
                a[p][q] += row[p] * row[q];
            }
        }
    }
    let scale = (0..5).map(|p| a[p][p]).fold(0.0f64, f64::max);
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    // Gaussian elimination with partial pivoting
    for c in 0..5 {
        let mut piv = c;
        for r in c + 1..5 {
            if a[r][c].abs() > a[piv][c].abs() {
                piv = r;
            }
        }
        if a[piv][c].abs() <= 1e-13 * scale {
            return None;
        }
        a.swap(c, piv);
        b.swap(c, piv);
        let (prow, pb) = (a[c], b[c]);
        for (ar, br) in a.iter_mut().zip(b.iter_mut()).skip(c + 1) {
            let f = ar[c] / prow[c];
            for (aq, pq) in ar.iter_mut().zip(prow.iter()).skip(c) {
                *aq -= f * pq;
            }
            *br -= f * pb;
        }
    }
    let mut beta = [0.0f64; 5];
    for c in (0..5).rev() {
        let mut s = b[c];
        for q in c + 1..5 {
            s -= a[c][q] * beta[q];
        }
        beta[c] = s / a[c][c];
    }
    Some(beta)
}

/// Node results of the first pass.
struct NodeFit {
    kappa: f64,
    kappa_g: f64,
    normal: Vector3<f64>,
    area: f64,
}

fn ring_of(mesh: &Mesh, i: usize) -> Result<&[usize]> {
    let ring = mesh.ring(i);
    if ring.len() < MIN_RING || ring.len() > MAX_RING {
        return Err(geometry_error(format!(
            "membrane bending: node {i} has {} neighbours ({MIN_RING}..={MAX_RING} supported)",
            ring.len()
        )));
    }
    Ok(ring)
}

/// Mixed Voronoi area and area-weighted normal (unnormalised) of node i.
fn voronoi(x: &[Vector3<f64>], i: usize, ring: &[usize]) -> (f64, Vector3<f64>) {
    let xi = x[i];
    let m = ring.len();
    let mut area = 0.0;
    let mut nsum = Vector3::zeros();
    for k in 0..m {
        let (pk, pl) = (x[ring[k]], x[ring[(k + 1) % m]]);
        let (ek, el) = (pk - xi, pl - xi);
        let cr = ek.cross(&el);
        nsum += cr;
        let twice = cr.norm();
        let ta = 0.5 * twice;
        // angles: at i between ek, el; at k between (xi − pk), (pl − pk); at l
        let dot_i = ek.dot(&el);
        let dot_k = (-ek).dot(&(pl - pk));
        let dot_l = (-el).dot(&(pk - pl));
        if dot_i < 0.0 {
            area += 0.5 * ta;
        } else if dot_k < 0.0 || dot_l < 0.0 {
            area += 0.25 * ta;
        } else if twice > 0.0 {
            // cot γ = dot / |cross|, same |cross| (twice the area) for every corner
            area += (ek.norm_squared() * dot_l + el.norm_squared() * dot_k) / (8.0 * twice);
        }
    }
    (area, nsum)
}

/// Local coordinates (scaled by h) of the ring neighbours, on the stack.
struct Local {
    u: [f64; MAX_RING],
    v: [f64; MAX_RING],
    w: [f64; MAX_RING],
}

impl Local {
    fn new() -> Local {
        Local { u: [0.0; MAX_RING], v: [0.0; MAX_RING], w: [0.0; MAX_RING] }
    }
    /// Fills (u, v, w)/h of the neighbours in the frame of n; returns (t1, t2).
    #[inline]
    fn fill(
        &mut self,
        x: &[Vector3<f64>],
        i: usize,
        ring: &[usize],
        n: &Vector3<f64>,
        h: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let (t1, t2) = frame(n);
        for (k, &j) in ring.iter().enumerate() {
            let d = (x[j] - x[i]) / h;
            self.u[k] = d.dot(&t1);
            self.v[k] = d.dot(&t2);
            self.w[k] = d.dot(n);
        }
        (t1, t2)
    }
    fn fit(&self, m: usize) -> Option<[f64; 5]> {
        fit5(&self.u[..m], &self.v[..m], &self.w[..m])
    }
}

fn fit_node(x: &[Vector3<f64>], i: usize, ring: &[usize]) -> Result<NodeFit> {
    let m = ring.len();
    let (mut n, area, h) = node_start(x, i, ring)?;
    let mut loc = Local::new();
    let mut beta = [0.0; 5];
    for _ in 0..MAX_NORMAL_FITS {
        let (t1, t2) = loc.fill(x, i, ring, &n, h);
        beta = loc
            .fit(m)
            .ok_or_else(|| geometry_error(format!("membrane bending: singular paraboloid fit at node {i}")))?;
        let grad2 = beta[3] * beta[3] + beta[4] * beta[4];
        // tilt to the fitted normal; the last fit's β and this normal go together
        n = (n - beta[3] * t1 - beta[4] * t2).normalize();
        if grad2 < 1e-24 {
            break;
        }
    }
    let (kappa, kappa_g) = graph_curvatures(&beta, h);
    Ok(NodeFit { kappa, kappa_g, normal: n, area })
}

/// κ and κg at the centre of the graph `w(u, v)` whose derivatives are given by the first five
/// fit coefficients (in units scaled by h).
#[inline]
fn graph_curvatures(beta: &[f64], h: f64) -> (f64, f64) {
    // undo the length scaling: w/h = β0 h (u/h)² + β3 (u/h) → β0,1,2 carry 1/h
    let (b0, b1, b2, b3, b4) = (beta[0] / h, beta[1] / h, beta[2] / h, beta[3], beta[4]);
    let g = 1.0 + b3 * b3 + b4 * b4;
    let kappa = -(b0 + b2 + b0 * b4 * b4 + b2 * b3 * b3 - b1 * b3 * b4) / (g * g.sqrt());
    let kappa_g = (4.0 * b0 * b2 - b1 * b1) / (g * g);
    (kappa, kappa_g)
}

/// Start normal, area and length scale of node i (shared by both stencils).
fn node_start(x: &[Vector3<f64>], i: usize, ring: &[usize]) -> Result<(Vector3<f64>, f64, f64)> {
    let (area, nsum) = voronoi(x, i, ring);
    let nn = nsum.norm();
    if !(nn > 0.0 && nn.is_finite()) {
        return Err(geometry_error(format!("membrane bending: no normal at node {i}")));
    }
    let h = ring.iter().map(|&j| (x[j] - x[i]).norm()).sum::<f64>() / ring.len() as f64;
    if !(h > 0.0 && h.is_finite()) {
        return Err(geometry_error(format!("membrane bending: degenerate ring at node {i}")));
    }
    Ok((nsum / nn, area, h))
}

fn patch_of(mesh: &Mesh, i: usize, buf: &mut [usize; MAX_PATCH]) -> Result<usize> {
    fit::two_ring(mesh, i, buf)
        .ok_or_else(|| geometry_error(format!("membrane bending: two-ring of node {i} exceeds {MAX_PATCH} nodes")))
}

/// Fits `f_j − f_i ≈ Σ c_k monomial_k(u_j, v_j)` (N = [`fit::QUARTIC`] or [`fit::CUBIC`]) over the
/// patch in the frame (t1, t2) with scale h; `f` gives the sampled value of patch entry k.
fn fit_patch<const N: usize>(
    x: &[Vector3<f64>],
    i: usize,
    patch: &[usize],
    (t1, t2): (Vector3<f64>, Vector3<f64>),
    h: f64,
    f: impl Fn(usize, &Vector3<f64>) -> f64,
) -> Option<[f64; N]> {
    let mut a = [[0.0f64; N]; MAX_PATCH];
    let mut b = [0.0f64; MAX_PATCH];
    for (k, &j) in patch.iter().enumerate() {
        let d = (x[j] - x[i]) / h;
        let mono = fit::monomials(d.dot(&t1), d.dot(&t2));
        a[k].copy_from_slice(&mono[..N]);
        b[k] = f(j, &d);
    }
    fit::lsq(&mut a, &mut b, patch.len())
}

/// Two-ring stencil: one quartic height fit (with linear terms, so that the curvature formula
/// accounts for the tilt of the start normal exactly); the normal is the fitted one.
fn fit_node_two(mesh: &Mesh, x: &[Vector3<f64>], i: usize) -> Result<NodeFit> {
    let (n, area, h) = node_start(x, i, ring_of(mesh, i)?)?;
    let mut buf = [0usize; MAX_PATCH];
    let len = patch_of(mesh, i, &mut buf)?;
    let frame = frame(&n);
    let beta = fit_patch::<{ fit::QUARTIC }>(x, i, &buf[..len], frame, h, |_, d| d.dot(&n))
        .ok_or_else(|| geometry_error(format!("membrane bending: singular quartic fit at node {i}")))?;
    let (kappa, kappa_g) = graph_curvatures(&beta, h);
    let normal = (n - beta[3] * frame.0 - beta[4] * frame.1).normalize();
    Ok(NodeFit { kappa, kappa_g, normal, area })
}

/// Two-ring stencil: Δsκ from a cubic fit of `κ_j − κ_i` in the frame of the fitted normal.
fn lap_node_two(mesh: &Mesh, x: &[Vector3<f64>], i: usize, kappa: &[f64], n: &Vector3<f64>) -> Result<f64> {
    let ring = ring_of(mesh, i)?;
    let h = ring.iter().map(|&j| (x[j] - x[i]).norm()).sum::<f64>() / ring.len() as f64;
    let mut buf = [0usize; MAX_PATCH];
    let len = patch_of(mesh, i, &mut buf)?;
    let patch = &buf[..len];
    let beta = fit_patch::<{ fit::CUBIC }>(x, i, patch, frame(n), h, |j, _| kappa[j] - kappa[i])
        .ok_or_else(|| geometry_error(format!("membrane bending: singular Δsκ fit at node {i}")))?;
    Ok(2.0 * (beta[0] + beta[2]) / (h * h))
}

/// First pass at node i with the given stencil.
fn fit_with(stencil: Stencil, mesh: &Mesh, x: &[Vector3<f64>], i: usize) -> Result<NodeFit> {
    match stencil {
        Stencil::OneRing => fit_node(x, i, ring_of(mesh, i)?),
        Stencil::TwoRing => fit_node_two(mesh, x, i),
    }
}

/// Second pass (Δsκ) at node i with the given stencil.
fn lap_with(
    stencil: Stencil,
    mesh: &Mesh,
    x: &[Vector3<f64>],
    i: usize,
    kappa: &[f64],
    n: &Vector3<f64>,
) -> Result<f64> {
    match stencil {
        Stencil::OneRing => lap_node(x, i, ring_of(mesh, i)?, kappa, n),
        Stencil::TwoRing => lap_node_two(mesh, x, i, kappa, n),
    }
}

/// Δsκ at node i: fit of `κ_j − κ_i` over the ring in the frame of the fitted normal.
fn lap_node(x: &[Vector3<f64>], i: usize, ring: &[usize], kappa: &[f64], n: &Vector3<f64>) -> Result<f64> {
    let m = ring.len();
    let h = ring.iter().map(|&j| (x[j] - x[i]).norm()).sum::<f64>() / m as f64;
    let mut loc = Local::new();
    loc.fill(x, i, ring, n, h);
    for (k, &j) in ring.iter().enumerate() {
        loc.w[k] = kappa[j] - kappa[i];
    }
    let beta = loc.fit(m).ok_or_else(|| geometry_error(format!("membrane bending: singular Δsκ fit at node {i}")))?;
    // κ differences are not scaled by h; (u, v) are: β0,2 carry 1/h²
    Ok(2.0 * (beta[0] + beta[2]) / (h * h))
}

/// κ, κg, Δsκ, fitted normal and mixed Voronoi area at every node of `mesh` at positions `x`.
pub fn curvatures(mesh: &Mesh, x: &[Vector3<f64>], stencil: Stencil, out: &mut Curvatures) -> Result<()> {
    let n = mesh.n_nodes();
    check_len(mesh, x.len(), n)?;
    out.check(n)?;
    for i in 0..n {
        let f = fit_with(stencil, mesh, x, i)?;
        out.kappa[i] = f.kappa;
        out.kappa_g[i] = f.kappa_g;
        out.normal[i] = f.normal;
        out.area[i] = f.area;
    }
    for i in 0..n {
        out.lap_kappa[i] = lap_with(stencil, mesh, x, i, &out.kappa, &out.normal[i])?;
    }
    Ok(())
}

/// As [`curvatures`], per node on rayon threads (bitwise the same result).
pub fn curvatures_par(mesh: &Mesh, x: &[Vector3<f64>], stencil: Stencil, out: &mut Curvatures) -> Result<()> {
    let n = mesh.n_nodes();
    check_len(mesh, x.len(), n)?;
    out.check(n)?;
    (out.kappa.par_iter_mut(), out.kappa_g.par_iter_mut(), out.normal.par_iter_mut(), out.area.par_iter_mut())
        .into_par_iter()
        .enumerate()
        .try_for_each(|(i, (k, kg, nrm, a))| {
            let f = fit_with(stencil, mesh, x, i)?;
            (*k, *kg, *nrm, *a) = (f.kappa, f.kappa_g, f.normal, f.area);
            Ok::<(), Error>(())
        })?;
    let (kappa, normal) = (&out.kappa, &out.normal);
    out.lap_kappa.par_iter_mut().enumerate().try_for_each(|(i, l)| {
        *l = lap_with(stencil, mesh, x, i, kappa, &normal[i])?;
        Ok::<(), Error>(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn sphere_curv(level: usize, r: f64, stencil: Stencil) -> (Mesh, Curvatures) {
        let m = Mesh::sphere(level, r).unwrap();
        let mut c = Curvatures::new(m.n_nodes());
        curvatures(&m, &m.positions, stencil, &mut c).unwrap();
        (m, c)
    }

    fn max_rms(v: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
        let n = v.clone().count() as f64;
        let max = v.clone().fold(0.0f64, |a, b| a.max(b.abs()));
        let rms = (v.map(|x| x * x).sum::<f64>() / n).sqrt();
        (max, rms)
    }

    #[test]
    fn sphere_curvatures_converge() {
        let r = 1.0;
        for stencil in [Stencil::OneRing, Stencil::TwoRing] {
            let mut prev = (f64::INFINITY, f64::INFINITY);
            println!("{stencil:?}: level | max|κR−1| | rms | max|κg R²−1| | rms | max|Δsκ|R³ | rms | Σ A_i / 4πR² − 1");
            for level in 1..=5 {
                let (m, c) = sphere_curv(level, r, stencil);
                let ek = max_rms(c.kappa.iter().map(|k| k * r - 1.0));
                let eg = max_rms(c.kappa_g.iter().map(|k| k * r * r - 1.0));
                let el = max_rms(c.lap_kappa.iter().map(|l| l * r.powi(3)));
                let area: f64 = c.area.iter().sum();
                let exact_area = crate::membrane::geometry::area(&m, &m.positions).unwrap();
                println!(
                    "{level} | {:.3e} | {:.3e} | {:.3e} | {:.3e} | {:.3e} | {:.3e} | {:.3e}",
                    ek.0,
                    ek.1,
                    eg.0,
                    eg.1,
                    el.0,
                    el.1,
                    area / (4.0 * PI * r * r) - 1.0
                );
                assert!((area / exact_area - 1.0).abs() < 1e-12, "mixed areas sum to the mesh area");
                for i in 0..m.n_nodes() {
                    assert!((c.normal[i] - m.positions[i] / r).norm() < 1e-2 / (1 << level) as f64);
                }
                if level >= 3 {
                    assert!(ek.0 < prev.0 && eg.0 < prev.1, "level {level}: {ek:?} {eg:?} vs {prev:?}");
                }
                prev = (ek.0, eg.0);
            }
            assert!(prev.0 < 1e-3 && prev.1 < 2e-3, "{prev:?}");
        }
    }

    #[test]
    fn sphere_force_vanishes_without_spontaneous_curvature() {
        let eb = 1.0;
        for stencil in [Stencil::OneRing, Stencil::TwoRing] {
            let b = Bending::new(eb, 0.0).unwrap().with_stencil(stencil);
            for r in [1.0, 2.0] {
                let mut prev = (f64::INFINITY, f64::INFINITY);
                println!("{stencil:?} R = {r}: level | max |f_i|/A_i / (Eb/R³) | rms");
                for level in 3..=5 {
                    let m = Mesh::sphere(level, r).unwrap();
                    let mut c = Curvatures::new(m.n_nodes());
                    let mut f = vec![Vector3::new(1.0, 1.0, 1.0); m.n_nodes()];
                    b.forces(&m, &m.positions, &mut c, &mut f).unwrap();
                    let scale = eb / r.powi(3);
                    let e = max_rms((0..m.n_nodes()).map(|i| f[i].norm() / c.area[i] / scale));
                    let e5 = max_rms(
                        (0..m.n_nodes()).filter(|&i| m.ring(i).len() == 6).map(|i| f[i].norm() / c.area[i] / scale),
                    );
                    println!("{level} | {:.3e} | {:.3e} | valence-6 nodes only: {:.3e} | {:.3e}", e.0, e.1, e5.0, e5.1);
                    assert!(e.0 < prev.0 && e.1 < prev.1, "level {level}: {e:?} vs {prev:?}");
                    if stencil == Stencil::TwoRing {
                        // converges in the max norm at about second order (measured 2.2, 2.0)
                        assert!(e.0 < prev.0 / 3.0 && e.1 < prev.1 / 3.0, "level {level}: {e:?} vs {prev:?}");
                    }
                    prev = e;
                }
            }
        }
    }

    #[test]
    fn sphere_spontaneous_curvature_load() {
        let (eb, k0) = (0.015, -2.09);
        for stencil in [Stencil::OneRing, Stencil::TwoRing] {
            let b = Bending::new(eb, k0).unwrap().with_stencil(stencil);
            let exact = 4.0 * k0 * (1.0 - k0); // f_n / Eb, R = 1: −25.8324
            assert!((exact + 25.8324).abs() < 1e-4);
            println!("{stencil:?}: level | mean f_n/(Eb/a³) | max |dev|/|exact| | |Σf|/Σ|f| | E/Eb (exact 239.970)");
            for level in 3..=5 {
                let m = Mesh::sphere(level, 1.0).unwrap();
                let mut c = Curvatures::new(m.n_nodes());
                let mut f = vec![Vector3::zeros(); m.n_nodes()];
                b.forces(&m, &m.positions, &mut c, &mut f).unwrap();
                let fnorm: Vec<f64> = (0..m.n_nodes()).map(|i| f[i].dot(&c.normal[i]) / c.area[i] / eb).collect();
                let mean = fnorm.iter().sum::<f64>() / fnorm.len() as f64;
                let dev = fnorm.iter().map(|v| (v - exact).abs()).fold(0.0, f64::max) / exact.abs();
                let net: Vector3<f64> = f.iter().sum();
                let tot: f64 = f.iter().map(|v| v.norm()).sum();
                let e = b.energy(&m, &m.positions, &mut c).unwrap() / eb;
                println!("{level} | {mean:.5} | {dev:.3e} | {:.3e} | {e:.4}", net.norm() / tot);
                assert!(net.norm() < 1e-12 * tot, "net force {net:?}");
                // tangential part is zero: f ∥ fitted normal by construction
                if stencil == Stencil::TwoRing {
                    assert!(dev < [1e-2, 3e-4, 1e-4][level - 3], "level {level}: max deviation {dev}");
                }
                if level == 4 {
                    assert!((mean / exact - 1.0).abs() < 0.02, "mean {mean}");
                    assert!(dev < 0.02, "max deviation {dev}");
                    assert!((e / 239.970 - 1.0).abs() < 0.02, "energy {e}");
                }
            }
        }
    }

    #[test]
    fn zero_modulus_costs_nothing() {
        let m = Mesh::sphere(3, 1.0).unwrap();
        let b = Bending::new(0.0, -2.09).unwrap();
        let mut c = Curvatures::new(m.n_nodes());
        let mut f = vec![Vector3::new(1.0, 2.0, 3.0); m.n_nodes()];
        b.forces(&m, &m.positions, &mut c, &mut f).unwrap();
        assert!(f.iter().all(|v| *v == Vector3::zeros()));
        f.fill(Vector3::new(1.0, 2.0, 3.0));
        b.forces_par(&m, &m.positions, &mut c, &mut f).unwrap();
        assert!(f.iter().all(|v| *v == Vector3::zeros()));
        assert_eq!(b.energy(&m, &m.positions, &mut c).unwrap(), 0.0);
        assert!(c.kappa.iter().all(|k| *k == 0.0), "no curvature work done when Eb = 0");
    }

    #[test]
    fn parallel_equals_serial_and_per_node_kappa0() {
        let m = Mesh::ellipsoid(4, [1.3, 1.0, 0.7]).unwrap();
        let n = m.n_nodes();
        let (mut c1, mut c2) = (Curvatures::new(n), Curvatures::new(n));
        let b = Bending::new(0.02, -1.0).unwrap();
        let bp = Bending::with_moduli(Helfrich::new(0.02, Kappa0::PerNode(vec![-1.0; n])).unwrap());
        let (mut f1, mut f2) = (vec![Vector3::zeros(); n], vec![Vector3::zeros(); n]);
        b.forces(&m, &m.positions, &mut c1, &mut f1).unwrap();
        bp.forces_par(&m, &m.positions, &mut c2, &mut f2).unwrap();
        assert_eq!(f1, f2);
        assert_eq!(c1.lap_kappa, c2.lap_kappa);
        assert_eq!(b.energy_from(&c1).unwrap(), bp.energy_from(&c2).unwrap());
        // wrong sizes are errors, not panics
        let short = Bending::with_moduli(Helfrich::new(0.02, Kappa0::PerNode(vec![-1.0; n - 1])).unwrap());
        assert!(short.forces(&m, &m.positions, &mut c1, &mut f1).is_err());
        assert!(b.forces(&m, &m.positions[1..], &mut c1, &mut f1).is_err());
        assert!(b.forces(&m, &m.positions, &mut Curvatures::new(3), &mut f1).is_err());
        assert!(Bending::new(-1.0, 0.0).is_err() && Bending::new(1.0, f64::NAN).is_err());
    }

    #[test]
    fn ellipsoid_gauss_bonnet_and_energy_gradient() {
        // Σ κg A ≈ 4π on a non-spherical shape, and the force is close to −∇E (not exact for
        // this scheme: it is the continuum variation discretised, not the gradient of the
        // discrete energy)
        let m = Mesh::ellipsoid(4, [1.3, 1.0, 0.7]).unwrap();
        let n = m.n_nodes();
        let mut c = Curvatures::new(n);
        curvatures(&m, &m.positions, Stencil::OneRing, &mut c).unwrap();
        let gb: f64 = (0..n).map(|i| c.kappa_g[i] * c.area[i]).sum();
        println!("ellipsoid level 4: Σ κg A / 4π = {:.6}", gb / (4.0 * PI));
        assert!((gb / (4.0 * PI) - 1.0).abs() < 1e-2);
        let b = Bending::new(1.0, -0.5).unwrap();
        let mut f = vec![Vector3::zeros(); n];
        b.forces(&m, &m.positions, &mut c, &mut f).unwrap();
        // uniform inflation x → (1 + ε) x: dE/dε = −Σ f·x
        let e = |s: f64| {
            let x: Vec<Vector3<f64>> = m.positions.iter().map(|p| p * s).collect();
            let mut cc = Curvatures::new(n);
            b.energy(&m, &x, &mut cc).unwrap()
        };
        let eps = 1e-5;
        let de = (e(1.0 + eps) - e(1.0 - eps)) / (2.0 * eps);
        let work: f64 = -(0..n).map(|i| f[i].dot(&m.positions[i])).sum::<f64>();
        println!("inflation: dE/dε = {de:.5}, −Σ f·x = {work:.5}");
        assert!((de - work).abs() < 0.05 * de.abs(), "{de} vs {work}");
    }
}
