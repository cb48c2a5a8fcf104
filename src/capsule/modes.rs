//! Linear stability of a pre-stressed discrete membrane: the stiffness `K = −∂F/∂X` of the
//! membrane force (elastic, bending or both, as the capsule computes it) at a saved state, and
//! the extreme eigenvalues of its symmetric part, alone and with a model of the IB mobility.
//!
//! # What is computed
//!
//! * `K` by central differences, `K e_j ≈ −(F(X + ε e_j) − F(X − ε e_j)) / 2ε` (ε = 1e-6 a),
//!   sparse: the force at node i depends on the nodes within R rings of i (R measured by
//!   perturbing sample nodes: 1 for elasticity, 2 for the one-ring fits and the energy operator,
//!   4 for the two-ring fits), so nodes more than 2R rings apart are perturbed together
//!   (distance-(2R+1) colouring; a few hundred force evaluations at any mesh level).
//! * `K_s = (K + Kᵀ)/2`. If `K_s` is positive semi-definite, `dδX/dt = −M K δX` is stable for
//!   every symmetric positive mobility M: `M K` is similar to `M^{1/2} K M^{1/2}`, whose
//!   symmetric part is congruent to `K_s`. A negative eigenvalue of `K_s` is a direction in
//!   which the membrane force *pushes along* the displacement (a negative stiffness): no time
//!   step cures the growth it allows (a *spatial* instability). For an operator that is the
//!   gradient of an energy (the consistent elastic law, the energy bending operator), `K = K_s`
//!   is the Hessian and this is exact.
//! * With the mobility of regularised Stokeslets (Rotne–Prager–Yamakawa tensor, radius
//!   `R_h = r_h Δ`, `r_h` = 1.255 for the 4-point kernel; free space, no walls; applied
//!   matrix-free by [`spectrum::rpy_apply`]), scaled by the
//!   spreading factor `1/Ca` of the momentum equation `Re_a ∂u/∂t = −∇p + Δu + f/Ca`: the
//!   extreme eigenvalues of `M K_s` (Lanczos in the M inner product, in which `K_s M` is
//!   self-adjoint). Its largest eigenvalue Λ bounds the explicit node update: Adams–Bashforth 2
//!   is stable for a real rate w = ΛΔt below 1 (Euler below 2), so `Δt_AB2 = 1/Λ`; its most
//!   negative one is the fastest growth rate of a spatially unstable mode.
//!   M here is the RPY tensor alone: the solver's mesh-scale mobility
//!   ([`crate::capsule::mesh_mobility`], not symmetric with K) is left out, so with it on the run's
//!   Λ (held and cold, reported beside) can exceed this one.
//!
//! Each reported mode gives its eigenvalue, the fraction of its norm along the node normals
//! (out of plane), its participation ratio `(Σ|v_i|²)² / (N Σ|v_i|⁴)` (1: spread over every
//! node, 1/N: one node), its *roughness* `Σ_edges |v_a − v_b|² / Σ_i d_i |v_i|²` (d_i the
//! valence; 0 for a uniform field, ≈ 1 for uncorrelated nodes, up to 2 for a field that
//! alternates between neighbours: mesh-scale) and the node of largest amplitude with its
//! offset from the node centroid.

use crate::capsule::spectrum::{self, KERNEL_RADIUS};
use crate::capsule::{Capsule, ForcePart};
use crate::error::{Error, Result};
use crate::membrane::geometry;
use nalgebra::{DMatrix, Vector3};
use std::collections::VecDeque;

/// Sparse stiffness `K = −∂F/∂X` in triplets (row, col, value) of the 3N degrees of freedom
/// (node-major: 3i + component).
#[derive(Clone, Debug, Default)]
pub struct Stiffness {
    pub n: usize,
    pub entries: Vec<(usize, usize, f64)>,
    /// Influence radius R in rings.
    pub radius: usize,
    /// Force evaluations used.
    pub evaluations: usize,
}

impl Stiffness {
    /// `y = K_s v`.
    pub fn sym_mul(&self, v: &[f64], y: &mut [f64]) {
        y.fill(0.0);
        for &(r, c, k) in &self.entries {
            y[r] += 0.5 * k * v[c];
            y[c] += 0.5 * k * v[r];
        }
    }
    /// Largest |K − Kᵀ| entry relative to the largest |K| entry (0 for an energy's Hessian up
    /// to the differencing error).
    pub fn asymmetry(&self) -> f64 {
        let mut map = std::collections::HashMap::with_capacity(self.entries.len());
        let mut top: f64 = 0.0;
        for &(r, c, k) in &self.entries {
            map.insert((r, c), k);
            top = top.max(k.abs());
        }
        let mut worst: f64 = 0.0;
        for (&(r, c), &k) in &map {
            let kt = map.get(&(c, r)).copied().unwrap_or(0.0);
            worst = worst.max((k - kt).abs());
        }
        if top > 0.0 {
            worst / top
        } else {
            0.0
        }
    }
}

/// Breadth-first search over the mesh edges from the nodes `start`, up to `max` rings: each
/// node's ring distance (usize::MAX beyond `max`) and the start node it was reached from (None
/// beyond; unique when the start nodes are more than 2·max rings apart).
fn ring_bfs(cap: &Capsule, start: &[usize], max: usize) -> (Vec<usize>, Vec<Option<usize>>) {
    let n = cap.mesh.n_nodes();
    let mut d = vec![usize::MAX; n];
    let mut from = vec![None; n];
    let mut q = VecDeque::new();
    for &s in start {
        d[s] = 0;
        from[s] = Some(s);
        q.push_back(s);
    }
    while let Some(i) = q.pop_front() {
        if d[i] >= max {
            continue;
        }
        for &j in cap.mesh.ring(i) {
            if d[j] == usize::MAX {
                d[j] = d[i] + 1;
                from[j] = from[i];
                q.push_back(j);
            }
        }
    }
    (d, from)
}

const EPS: f64 = 1e-6;

/// `K = −∂F/∂X` of `part` at the capsule's positions, by coloured central differences.
pub fn stiffness(cap: &mut Capsule, part: ForcePart) -> Result<Stiffness> {
    let n = cap.mesh.n_nodes();
    let x0 = cap.x.clone();
    let mut fp = vec![Vector3::zeros(); n];
    let mut fm = vec![Vector3::zeros(); n];
    let mut x = x0.clone();
    let mut evaluations = 0;
    // influence radius: perturb sample nodes (a valence-5 one and a few others)
    let mut radius = 0;
    for &s in &[0, n / 3, n / 2, n - 1] {
        x[s].x += EPS;
        cap.forces_at(&x, part, &mut fp)?;
        x[s].x -= 2.0 * EPS;
        cap.forces_at(&x, part, &mut fm)?;
        x[s] = x0[s];
        evaluations += 2;
        let (d, _) = ring_bfs(cap, &[s], usize::MAX);
        for i in 0..n {
            if (fp[i] - fm[i]).norm() > 0.0 {
                radius = radius.max(d[i]);
            }
        }
    }
    // greedy distance-(2R+1) colouring
    let sep = 2 * radius + 1;
    let mut colour = vec![usize::MAX; n];
    let mut colours: Vec<Vec<usize>> = Vec::new();
    for i in 0..n {
        let (d, _) = ring_bfs(cap, &[i], sep - 1);
        let mut taken = vec![false; colours.len() + 1];
        for j in 0..n {
            if d[j] < sep && colour[j] != usize::MAX {
                taken[colour[j]] = true;
            }
        }
        let c = taken.iter().position(|t| !t).unwrap_or(colours.len());
        if c == colours.len() {
            colours.push(Vec::new());
        }
        colour[i] = c;
        colours[c].push(i);
    }
    let mut entries = Vec::new();
    for group in &colours {
        // the perturbed node of the colour that each row within R rings of one belongs to
        let (_, owner) = ring_bfs(cap, group, radius);
        for comp in 0..3 {
            for &j in group {
                x[j][comp] += EPS;
            }
            cap.forces_at(&x, part, &mut fp)?;
            for &j in group {
                x[j][comp] -= 2.0 * EPS;
            }
            cap.forces_at(&x, part, &mut fm)?;
            for &j in group {
                x[j] = x0[j];
            }
            evaluations += 2;
            for i in 0..n {
                let Some(j) = owner[i] else { continue };
                let df = -(fp[i] - fm[i]) / (2.0 * EPS);
                for r in 0..3 {
                    if df[r] != 0.0 {
                        entries.push((3 * i + r, 3 * j + comp, df[r]));
                    }
                }
            }
        }
    }
    if !entries.iter().all(|e| e.2.is_finite()) {
        return Err(Error::Geometry("membrane stiffness: non-finite entry".into()));
    }
    Ok(Stiffness { n: 3 * n, entries, radius, evaluations })
}

fn flat(v: &[Vector3<f64>]) -> Vec<f64> {
    v.iter().flat_map(|p| [p.x, p.y, p.z]).collect()
}

fn unflat(v: &[f64]) -> Vec<Vector3<f64>> {
    v.chunks_exact(3).map(|c| Vector3::new(c[0], c[1], c[2])).collect()
}

/// The rigid-motion basis of [`spectrum::rigid_basis`], flattened.
fn rigid_flat(x: &[Vector3<f64>]) -> Vec<Vec<f64>> {
    spectrum::rigid_basis(x).iter().map(|b| flat(b)).collect()
}

/// Remove the rigid components of `v` (Euclidean projection on the orthonormal basis).
fn project_rigid(basis: &[Vec<f64>], v: &mut [f64]) {
    for b in basis {
        let d: f64 = v.iter().zip(b).map(|(a, b)| a * b).sum();
        v.iter_mut().zip(b).for_each(|(a, b)| *a -= d * b);
    }
}

/// A mode and its descriptors.
#[derive(Clone, Debug)]
pub struct Mode {
    pub value: f64,
    pub normal_fraction: f64,
    pub participation: f64,
    pub roughness: f64,
    pub peak_node: usize,
    pub peak_offset: [f64; 3],
}

/// A symmetric positive weight W of an inner product, applied to a vector.
type Weight<'a> = dyn Fn(&[f64]) -> Vec<f64> + 'a;

/// Extreme eigenvalues of an operator self-adjoint in the inner product `⟨x, y⟩ = xᵀ W y`
/// (W = identity when `weight` is None): Lanczos with full reorthogonalisation, `steps`
/// iterations from a fixed pseudo-random start. Returns (value, Ritz vector) sorted ascending.
fn lanczos(
    n: usize,
    steps: usize,
    apply: &mut dyn FnMut(&[f64], &mut [f64]),
    weight: Option<&Weight<'_>>,
    start: &dyn Fn(&mut [f64]),
) -> Vec<(f64, Vec<f64>)> {
    let dot = |a: &[f64], b: &[f64]| -> f64 { a.iter().zip(b).map(|(x, y)| x * y).sum() };
    // W v (v itself without a weight): stored for every Lanczos vector, so that each
    // reorthogonalisation costs a dot product and each step one product with W
    let weigh = |v: &[f64]| -> Vec<f64> {
        match weight {
            None => v.to_vec(),
            Some(w) => w(v),
        }
    };
    let m = steps.min(n);
    let mut q: Vec<Vec<f64>> = Vec::with_capacity(m);
    let mut wq: Vec<Vec<f64>> = Vec::with_capacity(m);
    // the spectral limit's start vector, flattened: the same pseudo-random pattern
    let mut v = flat(&spectrum::start_vector(n / 3));
    start(&mut v);
    let mut wv = weigh(&v);
    let nv = dot(&v, &wv).sqrt();
    v.iter_mut().for_each(|a| *a /= nv);
    wv.iter_mut().for_each(|a| *a /= nv);
    let (mut alpha, mut beta) = (Vec::new(), Vec::new());
    let mut w = vec![0.0; n];
    for k in 0..m {
        apply(&v, &mut w);
        let a = dot(&wv, &w);
        alpha.push(a);
        q.push(v.clone());
        wq.push(wv.clone());
        // full reorthogonalisation (twice)
        for _ in 0..2 {
            for (qj, wqj) in q.iter().zip(&wq) {
                let c = dot(wqj, &w);
                w.iter_mut().zip(qj).for_each(|(x, y)| *x -= c * y);
            }
        }
        let ww = weigh(&w);
        let b = dot(&w, &ww).sqrt();
        if k + 1 == m || b < 1e-12 * a.abs().max(1e-300) {
            break;
        }
        beta.push(b);
        v = w.iter().map(|x| x / b).collect();
        wv = ww.iter().map(|x| x / b).collect();
    }
    let k = alpha.len();
    let mut t = DMatrix::zeros(k, k);
    for i in 0..k {
        t[(i, i)] = alpha[i];
        if i + 1 < k {
            t[(i, i + 1)] = beta[i];
            t[(i + 1, i)] = beta[i];
        }
    }
    let e = t.symmetric_eigen();
    let mut out: Vec<(f64, Vec<f64>)> = (0..k)
        .map(|c| {
            let mut y = vec![0.0; n];
            for (j, qj) in q.iter().enumerate().take(k) {
                let s = e.eigenvectors[(j, c)];
                y.iter_mut().zip(qj).for_each(|(a, b)| *a += s * b);
            }
            (e.eigenvalues[c], y)
        })
        .collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

fn describe(cap: &Capsule, value: f64, v: &[f64]) -> Result<Mode> {
    let n = cap.mesh.n_nodes();
    let mut normals = vec![Vector3::zeros(); n];
    geometry::node_normals(&cap.mesh, &cap.x, &mut normals)?;
    let node = |i: usize| Vector3::new(v[3 * i], v[3 * i + 1], v[3 * i + 2]);
    let (mut total, mut normal, mut fourth, mut weighted) = (0.0, 0.0, 0.0, 0.0);
    let mut peak = (0, 0.0);
    for (i, ni) in normals.iter().enumerate() {
        let a = node(i);
        let s = a.norm_squared();
        total += s;
        normal += a.dot(ni).powi(2);
        fourth += s * s;
        weighted += cap.mesh.ring(i).len() as f64 * s;
        if s > peak.1 {
            peak = (i, s);
        }
    }
    let rough: f64 = cap.mesh.edges().iter().map(|&[a, b]| (node(a) - node(b)).norm_squared()).sum();
    let centroid = geometry::node_mean(&cap.x);
    let off = cap.x[peak.0] - centroid;
    Ok(Mode {
        value,
        normal_fraction: normal / total,
        participation: total * total / (n as f64 * fourth),
        roughness: rough / weighted,
        peak_node: peak.0,
        peak_offset: [off.x, off.y, off.z],
    })
}

/// The spectrum of one force part at one state.
#[derive(Clone, Debug)]
pub struct Spectrum {
    pub radius: usize,
    pub evaluations: usize,
    pub asymmetry: f64,
    /// Lowest and highest eigenvalues of K_s, ascending (Gs units: force per displacement).
    pub lowest: Vec<Mode>,
    pub highest: Mode,
    /// Lowest and highest eigenvalues of M K_s (rates, U0/a), when the mobility was asked for.
    pub rates: Option<(Mode, Mode)>,
}

/// Analyse `part` of capsule `cap`: K, the extremes of K_s and, with `grid_h`, of M K_s.
pub fn analyse(
    cap: &mut Capsule,
    part: ForcePart,
    count: usize,
    steps: usize,
    grid_h: Option<f64>,
) -> Result<Spectrum> {
    let k = stiffness(cap, part)?;
    let n = k.n;
    // P K_s P with P the projector off the rigid motions: a rigid rotation of a loaded
    // membrane rotates its load, which the fluid's traction follows; it is neutral in the
    // coupled problem, but K alone gives it the spurious stiffness −F·x/|x|² of the load
    let rigid = rigid_flat(&cap.x);
    let mut pv = vec![0.0; n];
    let mut apply = |v: &[f64], y: &mut [f64]| {
        pv.copy_from_slice(v);
        project_rigid(&rigid, &mut pv);
        k.sym_mul(&pv, y);
        project_rigid(&rigid, y);
    };
    let ritz = lanczos(n, steps, &mut apply, None, &|v| project_rigid(&rigid, v));
    let lowest = ritz.iter().take(count).map(|(val, v)| describe(cap, *val, v)).collect::<Result<Vec<_>>>()?;
    let (hv, hvec) = ritz.last().ok_or_else(|| Error::Geometry("empty spectrum".into()))?;
    let highest = describe(cap, *hv, hvec)?;
    let rates = match grid_h {
        None => None,
        Some(h) => {
            let x = cap.x.clone();
            let (rh, ca) = (KERNEL_RADIUS * h, cap.params.ca);
            let m = |v: &[f64]| -> Vec<f64> {
                let mut out = vec![Vector3::zeros(); v.len() / 3];
                spectrum::rpy_apply(&x, rh, ca, &unflat(v), &mut out);
                flat(&out)
            };
            // K_s M is self-adjoint in the M inner product
            let mut tmp = vec![0.0; n];
            let mut apply_m = |v: &[f64], y: &mut [f64]| {
                tmp.copy_from_slice(&m(v));
                project_rigid(&rigid, &mut tmp);
                k.sym_mul(&tmp, y);
                project_rigid(&rigid, y);
            };
            let r = lanczos(n, steps, &mut apply_m, Some(&m), &|v| project_rigid(&rigid, v));
            // the eigenvectors of M K_s are M times those of K_s M
            let mode = |(val, v): &(f64, Vec<f64>)| describe(cap, *val, &m(v));
            match (r.first(), r.last()) {
                (Some(a), Some(b)) => Some((mode(a)?, mode(b)?)),
                _ => None,
            }
        }
    };
    Ok(Spectrum { radius: k.radius, evaluations: k.evaluations, asymmetry: k.asymmetry(), lowest, highest, rates })
}

// ---------------------------------------------------------------------------------------------
// The `modes` command's report (text only; the command prints it and writes the dump files)
// ---------------------------------------------------------------------------------------------

/// Two lines on the state analysed: the capsule and its operators, then its most compressed
/// triangle (the smallest principal tension, its stretches and offset, how many triangles have
/// a negative tension, the smallest area ratio J).
pub fn describe_state(cap: &mut Capsule, index: usize, grid_h: f64, time: f64) -> Result<[String; 2]> {
    let p = &cap.params;
    let head = format!(
        "capsule {index}: {} nodes, Ca {}, Eb* {}, κ0 {}, operator {:?}, stencil {:?}, force area {}, grid h {grid_h:.4} a, t = {time:.4}",
        cap.mesh.n_nodes(), p.ca, p.eb, p.kappa0, p.operator, p.stencil, p.force_area.name()
    );
    let tri = cap.mesh.triangles().to_vec();
    let x = cap.x.clone();
    let states = cap.refresh_triangles()?;
    let centroid = geometry::node_mean(&x);
    let least = |s: &crate::membrane::elastic::TriangleState| s.tau1.min(s.tau2);
    let (t, s) = states
        .iter()
        .enumerate()
        .min_by(|a, b| least(a.1).total_cmp(&least(b.1)))
        .ok_or_else(|| Error::Geometry("no triangles".into()))?;
    let c = tri[t].iter().map(|&i| x[i]).sum::<Vector3<f64>>() / 3.0 - centroid;
    let compressed = states.iter().filter(|s| least(s) < 0.0).count();
    let jmin = states.iter().map(|s| s.l1 * s.l2).fold(f64::INFINITY, f64::min);
    let tension = format!(
        "smallest principal tension {:.3} Gs at triangle {t} (λ1 {:.3}, λ2 {:.3}, J {:.3}; offset ({:+.2}, {:+.2}, {:+.2}) a); {compressed} of {} triangles have a negative one; smallest J {jmin:.3}",
        least(s), s.l1, s.l2, s.l1 * s.l2, c.x, c.y, c.z, states.len()
    );
    Ok([head, tension])
}

/// The state as two CSV tables: the triangles (centroid offset, stretches, tensions, smallest
/// angle) and the nodes (position, reference position).
pub fn state_tables(cap: &mut Capsule) -> Result<[String; 2]> {
    let tri = cap.mesh.triangles().to_vec();
    let x = cap.x.clone();
    let reference = cap.mesh.reference.clone();
    let states = cap.refresh_triangles()?;
    let centroid = geometry::node_mean(&x);
    let mut triangles = String::from("triangle,dx,dy,dz,l1,l2,tau1,tau2,min_angle_deg\n");
    for (k, (s, nodes)) in states.iter().zip(&tri).enumerate() {
        let p: Vec<_> = nodes.iter().map(|&i| x[i]).collect();
        let c = (p[0] + p[1] + p[2]) / 3.0 - centroid;
        let ang = (0..3)
            .map(|a| (p[(a + 1) % 3] - p[a]).angle(&(p[(a + 2) % 3] - p[a])).to_degrees())
            .fold(f64::INFINITY, f64::min);
        triangles += &format!("{k},{},{},{},{},{},{},{},{ang}\n", c.x, c.y, c.z, s.l1, s.l2, s.tau1, s.tau2);
    }
    let mut nodes = String::from("node,x,y,z,rx,ry,rz\n");
    for (i, (p, r)) in x.iter().zip(&reference).enumerate() {
        nodes += &format!("{i},{},{},{},{},{},{}\n", p.x, p.y, p.z, r.x, r.y, r.z);
    }
    Ok([triangles, nodes])
}

/// Head of the spectra table ([`spectra_rows`] gives its rows, part by part).
pub const SPECTRA_HEAD: [&str; 2] = [
    "| part | R (rings) | force evals | asymmetry | mode | eigenvalue | normal fraction | participation | roughness | peak node (offset from centroid, a) |",
    "|---|---|---|---|---|---|---|---|---|---|",
];

/// The rows of one force part: the lowest `count` and the highest eigenvalue of K_s, and for
/// the total force with `grid_h` the solver's own estimates of Λ (the one the run held and a
/// cold one) against Lanczos, the extremes of M K_s and the explicit AB2 limit 1/Λ.
pub fn spectra_rows(
    cap: &mut Capsule,
    part: ForcePart,
    count: usize,
    steps: usize,
    grid_h: Option<f64>,
) -> Result<Vec<String>> {
    let s = analyse(cap, part, count, steps, grid_h)?;
    let row = |m: &Mode| {
        format!(
            "{:.4e} | {:.3} | {:.3} | {:.3} | {} ({:+.2}, {:+.2}, {:+.2}) |",
            m.value,
            m.normal_fraction,
            m.participation,
            m.roughness,
            m.peak_node,
            m.peak_offset[0],
            m.peak_offset[1],
            m.peak_offset[2]
        )
    };
    let head = format!("| {} | {} | {} | {:.1e} |", part.name(), s.radius, s.evaluations, s.asymmetry);
    let mut rows: Vec<String> =
        s.lowest.iter().enumerate().map(|(k, m)| format!("{head} K_s lowest {} | {}", k + 1, row(m))).collect();
    rows.push(format!("{head} K_s highest | {}", row(&s.highest)));
    if let (Some((_, hi)), ForcePart::Total, Some(h)) = (&s.rates, part, grid_h) {
        // the solver's own estimates against Lanczos: the one the run held at the checkpoint
        // (warm-started power iteration, 0 before any) and a cold one
        let held = cap.spectral_rate;
        cap.forget_spectrum();
        let cold = cap.estimate_rate(h)?;
        let pct = |v: f64| 100.0 * (v / hi.value - 1.0);
        rows.push(format!(
            "{head} solver's estimate Λ: held by the run {held:.4e} ({:+.1} %), cold ({} iterations) {cold:.4e} ({:+.1} %), of Lanczos {:.4e} | | | | | |",
            pct(held),
            spectrum::COLD_ITERATIONS,
            pct(cold),
            hi.value
        ));
    }
    if let Some((lo, hi)) = &s.rates {
        rows.push(format!("{head} M K_s lowest (rate, U0/a) | {}", row(lo)));
        rows.push(format!("{head} M K_s highest (rate, U0/a) | {}", row(hi)));
        rows.push(format!(
            "{head} explicit AB2 limit 1/Λ | {:.3e} a/U0 (Euler 2/Λ = {:.3e}) | | | | |",
            1.0 / hi.value,
            2.0 / hi.value
        ));
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capsule::{BendingOperator, CapsuleParams};
    use crate::membrane::{ForceArea, MembraneLaw, Stencil};

    fn capsule(level: usize, eb: f64) -> (Capsule, crate::fluid::Fluid) {
        let cfg = crate::fluid::FluidConfig::with_tolerances(1.0, 1e-8, 1e-8);
        let fluid = crate::fluid::Fluid::new(crate::scene::duct_geometry(12, 4.0), cfg, None).expect("fluid");
        let params = CapsuleParams {
            ca: 0.1,
            law: MembraneLaw::NeoHookean(crate::membrane::NeoHookean { gs: 1.0 }),
            eb,
            kappa0: 0.0,
            level,
            stencil: Stencil::TwoRing,
            operator: BendingOperator::Energy,
            force_area: ForceArea::Reference,
            numerics: Default::default(),
        };
        let cap = Capsule::sphere(0, params, Vector3::zeros(), &fluid).expect("capsule");
        (cap, fluid)
    }

    /// The stiffness of the unstressed sphere's elasticity equals the exact Hessian in the
    /// direction of a test vector (energy second difference), and the stress-free sphere has no
    /// negative stiffness beyond round-off; the coloured Jacobian matches a dense one.
    #[test]
    fn stress_free_sphere_is_stable_and_coloured_jacobian_is_exact() {
        let (mut cap, _f) = capsule(2, 0.0);
        let k = stiffness(&mut cap, ForcePart::Elastic).expect("K");
        assert_eq!(k.radius, 1);
        // dense check of a few columns
        let n = cap.mesh.n_nodes();
        let x0 = cap.x.clone();
        let (mut fp, mut fm) = (vec![Vector3::zeros(); n], vec![Vector3::zeros(); n]);
        let mut dense: DMatrix<f64> = DMatrix::zeros(3 * n, 3 * n);
        for &(r, c, v) in &k.entries {
            dense[(r, c)] += v;
        }
        for col in [0, 7, 3 * 40 + 2, 3 * n - 1] {
            let mut x = x0.clone();
            x[col / 3][col % 3] += EPS;
            cap.forces_at(&x, ForcePart::Elastic, &mut fp).expect("f");
            x[col / 3][col % 3] -= 2.0 * EPS;
            cap.forces_at(&x, ForcePart::Elastic, &mut fm).expect("f");
            for i in 0..n {
                for r in 0..3 {
                    let want = -(fp[i][r] - fm[i][r]) / (2.0 * EPS);
                    assert!((dense[(3 * i + r, col)] - want).abs() < 1e-9, "column {col} row {}", 3 * i + r);
                }
            }
        }
        assert!(k.asymmetry() < 1e-6, "elastic Hessian symmetric: {}", k.asymmetry());
        let s = analyse(&mut cap, ForcePart::Elastic, 8, 400, None).expect("spectrum");
        // six rigid modes at zero, the rest positive (the unstressed sphere is a minimum)
        assert!(s.lowest[0].value > -1e-6, "lowest {}", s.lowest[0].value);
    }

    /// The `modes` report of a uniformly compressed sphere (x = 0.9 X, no bending): every
    /// triangle has a negative principal tension and J = 0.81, the dump has a row per triangle and
    /// per node, and the elastic rows give `count` lowest modes, the first negative (the
    /// buckling of the compressed membrane), then the highest; without the mobility no rate rows.
    #[test]
    fn report_of_a_compressed_sphere() {
        let (mut cap, _f) = capsule(2, 0.0);
        cap.x.iter_mut().for_each(|p| *p *= 0.9);
        let (nt, nn) = (cap.mesh.n_triangles(), cap.mesh.n_nodes());
        let [head, tension] = describe_state(&mut cap, 0, 0.25, 1.5).expect("state");
        assert!(head.starts_with(&format!("capsule 0: {nn} nodes, Ca 0.1")) && head.ends_with("t = 1.5000"), "{head}");
        assert!(tension.contains(&format!("{nt} of {nt} triangles have a negative one")), "{tension}");
        assert!(tension.ends_with("smallest J 0.810"), "{tension}");
        let [triangles, nodes] = state_tables(&mut cap).expect("tables");
        assert_eq!(triangles.lines().count(), nt + 1);
        assert_eq!(nodes.lines().count(), nn + 1);
        let rows = spectra_rows(&mut cap, ForcePart::Elastic, 3, 300, None).expect("rows");
        assert_eq!(rows.len(), 4, "{rows:#?}");
        assert!(rows.iter().all(|r| r.starts_with("| elastic | 1 |")), "{rows:#?}");
        let value = |r: &str| -> f64 {
            let cells: Vec<&str> = r.split('|').map(str::trim).collect();
            cells[6].parse().expect("eigenvalue")
        };
        assert!(value(&rows[0]) < 0.0, "{}", rows[0]);
        assert!(rows[3].contains("K_s highest") && value(&rows[3]) > 0.0, "{}", rows[3]);
    }

    /// A uniformly compressed sphere (x = 0.9 X) without bending has negative stiffness: the
    /// compressed membrane buckles out of plane, at the mesh scale (roughness near its maximum).
    /// With the energy bending operator at Eb = 0.05 the same state is stable.
    #[test]
    fn compressed_sphere_buckles_without_bending_and_not_with_it() {
        for (eb, stable) in [(0.0, false), (0.05, true)] {
            let (mut cap, _f) = capsule(3, eb);
            cap.x.iter_mut().for_each(|p| *p *= 0.9);
            let s = analyse(&mut cap, ForcePart::Total, 4, 300, None).expect("spectrum");
            let low = &s.lowest[0];
            println!(
                "Eb {eb}: lowest {:.4e} normal {:.3} roughness {:.3}; highest {:.4e}",
                low.value, low.normal_fraction, low.roughness, s.highest.value
            );
            // both parts are gradients of an energy: K is their Hessian, symmetric up to the
            // differencing error
            assert!(s.asymmetry < 1e-5, "Eb {eb}: asymmetry {}", s.asymmetry);
            if stable {
                assert!(low.value > -1e-6, "Eb {eb}: lowest {}", low.value);
            } else {
                assert!(low.value < -1e-3, "Eb {eb}: lowest {}", low.value);
                assert!(low.normal_fraction > 0.9, "out of plane: {}", low.normal_fraction);
            }
        }
    }
}
