//! Geometric quantities of a closed triangulated surface at given node positions.
//!
//! With triangle t = (x0, x1, x2) counter-clockwise seen from outside and
//! `N_t = (x1 − x0) × (x2 − x0)` (twice the area times the outward normal):
//!
//! ```text
//! area        A = Σ_t |N_t| / 2
//! volume      V = (1/3) ∮ x·n dA = Σ_t (x0 − o)·((x1 − o) × (x2 − o)) / 6      (divergence theorem)
//! centroid    X = o + Σ_t V_t (x0 + x1 + x2 − 3o)/4 / V,   V_t the signed tetrahedron (o, x0, x1, x2)
//! node normal n_i = Σ_{t∋i} N_t / |Σ_{t∋i} N_t|                               (area-weighted)
//! node area   A_i = Σ_{t∋i} |N_t| / 6                                          (one third each)
//! ```
//!
//! `o` is the mean of the nodes (it cancels exactly; it only reduces rounding). Also: the
//! area-weighted mean and the maximum of σ2 over the triangles, edge-length statistics and the
//! minimum interior angle (mesh quality).
//!
//! The smallest angle *with the smooth stretch removed* ([`min_angle_unstretched`]) tells the
//! mesh's own distortion from the material's stretch, which also closes angles (a triangle
//! stretched 2:1 along its height loses half its angle). For each triangle t, the stretch of its
//! neighbourhood (every triangle that shares a node with t, ≈ 13) is the least-squares in-plane map
//!
//! ```text
//! F_t = (Σ_e d_e D_eᵀ) (Σ_e D_e D_eᵀ)⁻¹      (2×2)
//! ```
//!
//! over the edges e of the neighbourhood, with `D_e` the reference edge projected on t's
//! reference plane and `d_e` the current edge projected on t's current plane. t's own current
//! edges pulled back by `F_t⁻¹` give its shape without the stretch: the reference triangle
//! exactly under any homogeneous stretch of a flat mesh (to O(h/R) on a curved one), but
//! distorted where neighbouring triangles deform differently (a mesh-scale mode).

use nalgebra::{Matrix2, Vector2, Vector3};

use super::elastic::TriangleState;
use super::mesh::Mesh;
use crate::error::{Error, Result};

fn check(mesh: &Mesh, x: &[Vector3<f64>]) -> Result<()> {
    if x.len() != mesh.n_nodes() {
        return Err(Error::Geometry(format!("membrane geometry: {} positions for {} nodes", x.len(), mesh.n_nodes())));
    }
    Ok(())
}

fn check_out(mesh: &Mesh, x: &[Vector3<f64>], n_out: usize) -> Result<()> {
    check(mesh, x)?;
    if n_out != mesh.n_nodes() {
        return Err(Error::Geometry(format!("membrane geometry: output of {n_out} for {} nodes", mesh.n_nodes())));
    }
    Ok(())
}

/// `N_t`: twice the triangle's area times its outward unit normal.
#[inline]
pub(crate) fn twice_area_normal(x: &[Vector3<f64>], t: &[usize; 3]) -> Vector3<f64> {
    (x[t[1]] - x[t[0]]).cross(&(x[t[2]] - x[t[0]]))
}

fn mean_node(x: &[Vector3<f64>]) -> Vector3<f64> {
    if x.is_empty() {
        return Vector3::zeros();
    }
    x.iter().sum::<Vector3<f64>>() / x.len() as f64
}

/// Total surface area.
pub fn area(mesh: &Mesh, x: &[Vector3<f64>]) -> Result<f64> {
    check(mesh, x)?;
    Ok(mesh.triangles().iter().map(|t| 0.5 * twice_area_normal(x, t).norm()).sum())
}

/// Enclosed volume (positive for outward-oriented triangles).
pub fn volume(mesh: &Mesh, x: &[Vector3<f64>]) -> Result<f64> {
    check(mesh, x)?;
    let o = mean_node(x);
    Ok(mesh.triangles().iter().map(|t| (x[t[0]] - o).dot(&(x[t[1]] - o).cross(&(x[t[2]] - o)))).sum::<f64>() / 6.0)
}

/// Volume centroid of the enclosed region.
pub fn centroid(mesh: &Mesh, x: &[Vector3<f64>]) -> Result<Vector3<f64>> {
    check(mesh, x)?;
    let o = mean_node(x);
    let mut v = 0.0;
    let mut m = Vector3::zeros();
    for t in mesh.triangles() {
        let (a, b, c) = (x[t[0]] - o, x[t[1]] - o, x[t[2]] - o);
        let vt = a.dot(&b.cross(&c)) / 6.0;
        v += vt;
        m += vt * (a + b + c) / 4.0;
    }
    if v == 0.0 || !v.is_finite() {
        return Err(Error::Geometry("membrane geometry: zero enclosed volume".into()));
    }
    Ok(o + m / v)
}

/// Mean of the node positions (the study's own centroid convention).
pub fn node_mean(x: &[Vector3<f64>]) -> Vector3<f64> {
    mean_node(x)
}

/// Area-weighted outward unit normals at the nodes, written into `out`.
pub fn node_normals(mesh: &Mesh, x: &[Vector3<f64>], out: &mut [Vector3<f64>]) -> Result<()> {
    check_out(mesh, x, out.len())?;
    for (i, n) in out.iter_mut().enumerate() {
        let mut s = Vector3::zeros();
        for &(t, _) in mesh.node_corners(i) {
            s += twice_area_normal(x, &mesh.triangles()[t]);
        }
        let norm = s.norm();
        if !(norm > 0.0 && norm.is_finite()) {
            return Err(Error::Geometry(format!("membrane geometry: no normal at node {i}")));
        }
        *n = s / norm;
    }
    Ok(())
}

/// Node areas (one third of each adjacent triangle's area), written into `out`.
pub fn node_areas(mesh: &Mesh, x: &[Vector3<f64>], out: &mut [f64]) -> Result<()> {
    check_out(mesh, x, out.len())?;
    for (i, a) in out.iter_mut().enumerate() {
        *a = mesh.node_corners(i).iter().map(|&(t, _)| twice_area_normal(x, &mesh.triangles()[t]).norm()).sum::<f64>()
            / 6.0;
    }
    Ok(())
}

/// (area-weighted mean, maximum) of σ2 over the triangles, weighted by the current areas.
pub fn sigma2_stats(states: &[TriangleState]) -> Sigma2Stats {
    let w: f64 = states.iter().map(|s| s.area).sum();
    let area_mean = if w > 0.0 { states.iter().map(|s| s.area * s.sigma2).sum::<f64>() / w } else { 0.0 };
    let n = states.len() as f64;
    let triangle_mean = if n > 0.0 { states.iter().map(|s| s.sigma2).sum::<f64>() / n } else { 0.0 };
    let max = states.iter().map(|s| s.sigma2).fold(f64::NEG_INFINITY, f64::max);
    Sigma2Stats { area_mean, triangle_mean, max }
}

/// The larger principal tension σ2 over the membrane's triangles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sigma2Stats {
    /// Σ σ2_t A_t / Σ A_t: the mean over the membrane's surface.
    pub area_mean: f64,
    /// Σ σ2_t / N_t: the plain mean over triangles (the study's code stores tensions per
    /// triangle only; on a stretched mesh the two means differ by the correlation of σ2 with
    /// the triangle area).
    pub triangle_mean: f64,
    pub max: f64,
}

/// Edge-length statistics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeStats {
    pub min: f64,
    pub mean: f64,
    pub max: f64,
}

/// Minimum, mean and maximum edge length.
pub fn edge_stats(mesh: &Mesh, x: &[Vector3<f64>]) -> Result<EdgeStats> {
    check(mesh, x)?;
    let edges = mesh.edges();
    if edges.is_empty() {
        return Err(Error::Geometry("membrane geometry: mesh has no edges".into()));
    }
    let (mut min, mut max, mut sum) = (f64::INFINITY, 0.0f64, 0.0);
    for e in edges {
        let l = (x[e[1]] - x[e[0]]).norm();
        min = min.min(l);
        max = max.max(l);
        sum += l;
    }
    Ok(EdgeStats { min, mean: sum / edges.len() as f64, max })
}

/// Smallest interior angle of all triangles, in radians.
pub fn min_angle(mesh: &Mesh, x: &[Vector3<f64>]) -> Result<f64> {
    check(mesh, x)?;
    let mut m = std::f64::consts::PI;
    for t in mesh.triangles() {
        for k in 0..3 {
            let a = x[t[(k + 1) % 3]] - x[t[k]];
            let b = x[t[(k + 2) % 3]] - x[t[k]];
            m = m.min(a.cross(&b).norm().atan2(a.dot(&b)));
        }
    }
    Ok(m)
}

/// Smallest interior angle, in radians, of the triangles pulled back by the least-squares stretch
/// of their neighbourhood (module docs): the mesh's own distortion without the material stretch.
/// `reference` holds the stress-free node positions.
pub fn min_angle_unstretched(mesh: &Mesh, reference: &[Vector3<f64>], x: &[Vector3<f64>]) -> Result<f64> {
    check(mesh, x)?;
    check(mesh, reference)?;
    let tris = mesh.triangles();
    let mut worst = std::f64::consts::PI;
    for t in tris {
        let (Some(rf), Some(cf)) = (TangentFrame::of(reference, t), TangentFrame::of(x, t)) else {
            return Err(Error::Geometry("membrane geometry: degenerate triangle".into()));
        };
        // Σ d Dᵀ and Σ D Dᵀ over the edges of every triangle sharing a node with t
        let (mut dd, mut mm) = (Matrix2::zeros(), Matrix2::zeros());
        for &i in t {
            for &(nt, _) in mesh.node_corners(i) {
                let n = &tris[nt];
                for k in 0..3 {
                    let (p, q) = (n[k], n[(k + 1) % 3]);
                    let big_d = rf.project(&(reference[q] - reference[p]));
                    let small_d = cf.project(&(x[q] - x[p]));
                    dd += small_d * big_d.transpose();
                    mm += big_d * big_d.transpose();
                }
            }
        }
        let f = mm.try_inverse().map(|mi| dd * mi);
        let Some(f_inv) = f.and_then(|f| f.try_inverse()) else {
            return Err(Error::Geometry("membrane geometry: singular neighbourhood stretch".into()));
        };
        let p1 = f_inv * cf.project(&(x[t[1]] - x[t[0]]));
        let p2 = f_inv * cf.project(&(x[t[2]] - x[t[0]]));
        for (a, b) in [(p1, p2), (-p1, p2 - p1), (-p2, p1 - p2)] {
            let cross = a.x * b.y - a.y * b.x;
            worst = worst.min(cross.abs().atan2(a.dot(&b)));
        }
    }
    Ok(worst)
}

/// An orthonormal basis of a triangle's plane: the first edge's direction and its normal in-plane.
struct TangentFrame {
    u: Vector3<f64>,
    v: Vector3<f64>,
}

impl TangentFrame {
    fn of(x: &[Vector3<f64>], t: &[usize; 3]) -> Option<TangentFrame> {
        let n = twice_area_normal(x, t).try_normalize(0.0)?;
        let u = (x[t[1]] - x[t[0]]).try_normalize(0.0)?;
        Some(TangentFrame { u, v: n.cross(&u) })
    }
    fn project(&self, e: &Vector3<f64>) -> Vector2<f64> {
        Vector2::new(self.u.dot(e), self.v.dot(e))
    }
}

/// The membrane's section by the plane `z = z0`: one segment `[x_a, y_a, x_b, y_b]` per
/// triangle that the plane cuts (edge crossings linearly interpolated; a node on the plane
/// counts as above it, so every cut triangle gives exactly two crossings).
pub fn plane_section(mesh: &Mesh, x: &[Vector3<f64>], z0: f64, out: &mut Vec<[f64; 4]>) -> Result<()> {
    check(mesh, x)?;
    out.clear();
    for t in mesh.triangles() {
        let mut pts = [[0.0; 2]; 2];
        let mut n = 0;
        for k in 0..3 {
            let (a, b) = (x[t[k]], x[t[(k + 1) % 3]]);
            if (a.z >= z0) != (b.z >= z0) && n < 2 {
                let f = (z0 - a.z) / (b.z - a.z);
                pts[n] = [a.x + f * (b.x - a.x), a.y + f * (b.y - a.y)];
                n += 1;
            }
        }
        if n == 2 {
            out.push([pts[0][0], pts[0][1], pts[1][0], pts[1][1]]);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// The section of a sphere through its centre is a closed polygon on the great circle:
    /// every segment end at the radius (to the chord sag), the total length → 2πR.
    #[test]
    fn sphere_section_is_the_great_circle() {
        let mut mesh = Mesh::icosphere(4).unwrap();
        mesh.translate(Vector3::new(1.0, -2.0, 0.0));
        let mut seg = Vec::new();
        plane_section(&mesh, &mesh.positions, 0.013, &mut seg).unwrap();
        let r = (1.0f64 - 0.013 * 0.013).sqrt();
        let len: f64 = seg.iter().map(|s| ((s[2] - s[0]).powi(2) + (s[3] - s[1]).powi(2)).sqrt()).sum();
        for s in &seg {
            for (px, py) in [(s[0], s[1]), (s[2], s[3])] {
                let d = ((px - 1.0).powi(2) + (py + 2.0).powi(2)).sqrt();
                assert!((d - r).abs() < 5e-3, "{d}");
            }
        }
        assert!((len - 2.0 * PI * r).abs() < 2e-3 * 2.0 * PI, "{len}");
        // a plane that misses the capsule cuts nothing
        plane_section(&mesh, &mesh.positions, 1.5, &mut seg).unwrap();
        assert!(seg.is_empty());
    }

    #[test]
    fn sphere_geometry() {
        let mut mesh = Mesh::icosphere(4).unwrap();
        let shift = Vector3::new(0.3, -1.2, 2.5);
        mesh.translate(shift);
        let x = &mesh.positions;
        let c = centroid(&mesh, x).unwrap();
        assert!((c - shift).norm() < 1e-12);
        assert!((node_mean(x) - shift).norm() < 1e-12);
        let a = area(&mesh, x).unwrap();
        assert!((a / (4.0 * PI) - 1.0).abs() < 5e-3);
        let mut na = vec![0.0; mesh.n_nodes()];
        node_areas(&mesh, x, &mut na).unwrap();
        assert!((na.iter().sum::<f64>() / a - 1.0).abs() < 1e-12);
        let mut n = vec![Vector3::zeros(); mesh.n_nodes()];
        node_normals(&mesh, x, &mut n).unwrap();
        let worst = n.iter().zip(x).map(|(ni, xi)| (ni - (xi - shift)).norm()).fold(0.0, f64::max);
        // area-weighted normals are only first-order accurate on the irregular icosphere (≈ 6e-3 here)
        assert!(worst < 1e-2, "{worst}");
        let es = edge_stats(&mesh, x).unwrap();
        assert!(es.min > 0.0 && es.min <= es.mean && es.mean <= es.max && es.max < 0.1);
        let ma = min_angle(&mesh, x).unwrap();
        assert!(ma > 0.8 && ma <= PI / 3.0 + 1e-12, "{ma}");
        assert!(area(&mesh, &x[1..]).is_err());
    }

    /// A homogeneous stretch closes the plain smallest angle, not the unstretched one; a mesh-scale
    /// tangential jitter closes both.
    #[test]
    fn unstretched_angle_ignores_a_smooth_stretch() {
        let mesh = Mesh::icosphere(4).unwrap();
        let r = &mesh.reference;
        let deg = |v: f64| v.to_degrees();
        let plain0 = deg(min_angle(&mesh, r).unwrap());
        let un0 = deg(min_angle_unstretched(&mesh, r, r).unwrap());
        assert!((un0 - plain0).abs() < 1e-9, "{un0} {plain0}");
        // stretch 1.8 : 1 : 0.7 with a shear
        let a = nalgebra::Matrix3::new(1.8, 0.4, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.7);
        let x: Vec<_> = r.iter().map(|p| a * p).collect();
        let plain = deg(min_angle(&mesh, &x).unwrap());
        let un = deg(min_angle_unstretched(&mesh, r, &x).unwrap());
        assert!(plain < plain0 - 10.0, "the stretch closes angles: {plain0} → {plain}");
        assert!((un - un0).abs() < 1.5, "unstretched {un0} → {un}");
        // tangential jitter of 15 % of the edge length on top of the stretch
        let es = edge_stats(&mesh, r).unwrap();
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let y: Vec<_> = r
            .iter()
            .map(|p| {
                let j = Vector3::new(rnd(), rnd(), rnd()) * 0.3 * es.mean;
                a * (p + j - p * p.dot(&j))
            })
            .collect();
        let un_j = deg(min_angle_unstretched(&mesh, r, &y).unwrap());
        eprintln!("smallest angle: reference {plain0:.2}°, stretched {plain:.2}° (unstretched {un:.2}°), jittered unstretched {un_j:.2}°");
        assert!(un_j < un0 - 8.0, "jitter closes the unstretched angle: {un0} → {un_j}");
        assert!(min_angle_unstretched(&mesh, &r[1..], &x).is_err());
    }

    #[test]
    fn ellipsoid_centroid_volume() {
        let axes = [1.4, 0.9, 0.7];
        let mut mesh = Mesh::ellipsoid(3, axes).unwrap();
        // asymmetric shape: squash the upper half
        for p in mesh.positions.iter_mut() {
            if p.z > 0.0 {
                p.z *= 0.5;
            }
        }
        let v = volume(&mesh, &mesh.positions).unwrap();
        let exact = 4.0 * PI / 3.0 * axes[0] * axes[1] * axes[2] * 0.75;
        assert!((v / exact - 1.0).abs() < 2e-2);
        // exact half-ellipsoid centroids: z = +3c'/8 and −3c/8, volume weights 1/3 and 2/3
        let zc = (0.5 * 3.0 * 0.35 / 8.0 - 3.0 * 0.7 / 8.0) / 1.5;
        let c = centroid(&mesh, &mesh.positions).unwrap();
        assert!((c.z - zc).abs() < 1e-2 && c.x.abs() < 1e-12 && c.y.abs() < 1e-12, "{c:?} vs {zc}");
    }

    #[test]
    fn sigma2_statistics() {
        let s = |sigma2, area| TriangleState { sigma2, area, ..Default::default() };
        let st = sigma2_stats(&[s(1.0, 1.0), s(3.0, 3.0)]);
        assert!((st.area_mean - 2.5).abs() < 1e-15 && (st.triangle_mean - 2.0).abs() < 1e-15 && st.max == 3.0);
    }
}
