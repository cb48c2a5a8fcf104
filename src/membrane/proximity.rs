//! The distance between two membranes: how close two capsules' surfaces come, and whether they
//! overlap.
//!
//! For a node p of membrane B, let q be the nearest node of membrane A, n_q its area-weighted
//! outward normal and c the closest point to p on the triangles around q. Then
//!
//! ```text
//! δ_A(p) = sign((p − q)·n_q) |p − c|          (δ < 0: p lies inside A)
//! g      = min( min_{p ∈ B} δ_A(p),  min_{p ∈ A} δ_B(p) )
//! ```
//!
//! is the membrane gap: the smallest surface-to-surface distance while the membranes are apart;
//! negative when they overlap, and then minus the depth of the node that lies deepest inside the
//! other membrane. Only nodes within `reach` of the other membrane's
//! bounding box take part, which keeps the search to the facing parts of the two surfaces; a
//! nearest node closer than `reach` is then always among them, so g is found whenever g < reach
//! and reported as `None` otherwise. The closest point is sought on q's one-ring, exact for a
//! mesh whose triangles are small against the surface's radii of curvature (the study's 2562
//! nodes: edge ≈ 0.075 a).

use nalgebra::Vector3;

use super::geometry::twice_area_normal;
use super::mesh::Mesh;

/// One closed membrane at its current positions.
#[derive(Clone, Copy)]
pub struct Surface<'a> {
    pub mesh: &'a Mesh,
    pub x: &'a [Vector3<f64>],
}

/// The membrane gap g of two surfaces (see the module docs), `None` when g ≥ `reach`.
pub fn membrane_gap(a: Surface<'_>, b: Surface<'_>, reach: f64) -> Option<f64> {
    let g = one_way(a, b, reach).min(one_way(b, a, reach));
    (g < reach).then_some(g)
}

/// min over the nodes p of `b` near `a` of δ_a(p); +∞ when none is near.
fn one_way(a: Surface<'_>, b: Surface<'_>, reach: f64) -> f64 {
    let (a_lo, a_hi) = bounds(a.x, reach);
    let (b_lo, b_hi) = bounds(b.x, reach);
    let near_a: Vec<usize> = (0..a.x.len()).filter(|&i| inside(&a.x[i], &b_lo, &b_hi)).collect();
    let tris = a.mesh.triangles();
    let mut best = f64::INFINITY;
    for p in b.x.iter().filter(|p| inside(p, &a_lo, &a_hi)) {
        let Some(q) =
            near_a.iter().copied().min_by(|&i, &j| (a.x[i] - p).norm_squared().total_cmp(&(a.x[j] - p).norm_squared()))
        else {
            return best; // no node of a near b
        };
        // over q's one-ring: the closest point and the (unnormalised) area-weighted normal n_q
        let (mut dist, mut n_q) = (f64::INFINITY, Vector3::zeros());
        for &(t, _) in a.mesh.node_corners(q) {
            let [i, j, k] = tris[t];
            dist = dist.min((closest_on_triangle(p, &a.x[i], &a.x[j], &a.x[k]) - p).norm());
            n_q += twice_area_normal(a.x, &tris[t]);
        }
        best = best.min(if (p - a.x[q]).dot(&n_q) < 0.0 { -dist } else { dist });
    }
    best
}

/// The bounding box of `x`, widened by `pad` on every side.
fn bounds(x: &[Vector3<f64>], pad: f64) -> (Vector3<f64>, Vector3<f64>) {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in x {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (lo.add_scalar(-pad), hi.add_scalar(pad))
}

fn inside(p: &Vector3<f64>, lo: &Vector3<f64>, hi: &Vector3<f64>) -> bool {
    (0..3).all(|k| p[k] >= lo[k] && p[k] <= hi[k])
}

/// The point of triangle (a, b, c) closest to p (Ericson, *Real-Time Collision Detection*,
/// §5.1.5: the Voronoi regions of the vertices, edges and face in turn).
pub fn closest_on_triangle(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> Vector3<f64> {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return *a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return *b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return *c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Result;

    fn shifted(m: &Mesh, shift: [f64; 3], scale: f64) -> Vec<Vector3<f64>> {
        m.reference.iter().map(|p| p * scale + Vector3::from(shift)).collect()
    }

    #[test]
    fn closest_point_in_each_region_of_a_triangle() {
        let (a, b, c) = (Vector3::zeros(), Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.0, 1.0, 0.0));
        let cases = [
            ([0.2, 0.2, 0.7], [0.2, 0.2, 0.0]),   // face
            ([-1.0, -1.0, 0.3], [0.0, 0.0, 0.0]), // vertex a
            ([2.0, -0.5, 0.0], [1.0, 0.0, 0.0]),  // vertex b
            ([-0.3, 3.0, 1.0], [0.0, 1.0, 0.0]),  // vertex c
            ([0.5, -2.0, 0.0], [0.5, 0.0, 0.0]),  // edge ab
            ([-2.0, 0.4, 0.0], [0.0, 0.4, 0.0]),  // edge ac
            ([1.0, 1.0, -0.5], [0.5, 0.5, 0.0]),  // edge bc
        ];
        for (p, want) in cases {
            let got = closest_on_triangle(&Vector3::from(p), &a, &b, &c);
            assert!((got - Vector3::from(want)).norm() < 1e-12, "{p:?}: {got:?} not {want:?}");
        }
    }

    /// Two unit spheres with centroids 2 + g apart: the gap is g (to the chordal error of the
    /// mesh, ≈ edge²/8 = 0.003 at level 3), negative when they overlap, absent beyond reach.
    #[test]
    fn gap_of_two_spheres_and_their_overlap() -> Result<()> {
        let m = Mesh::icosphere(3)?;
        let xa = shifted(&m, [0.0; 3], 1.0);
        for g in [0.3, 0.05, -0.2] {
            let xb = shifted(&m, [2.0 + g, 0.0, 0.0], 1.0);
            let got = membrane_gap(Surface { mesh: &m, x: &xa }, Surface { mesh: &m, x: &xb }, 0.5)
                .ok_or_else(|| crate::error::Error::Geometry(format!("no gap found at {g}")))?;
            assert!((got - g).abs() < 0.01, "g = {g}: {got}");
        }
        let far = shifted(&m, [2.6, 0.0, 0.0], 1.0);
        assert_eq!(membrane_gap(Surface { mesh: &m, x: &xa }, Surface { mesh: &m, x: &far }, 0.5), None);
        Ok(())
    }

    /// A small sphere inside a big one: the membranes never cross, but one capsule lies inside
    /// the other, which the sign reports: g is minus the depth of the small sphere's deepest
    /// node, 1 − 0.2 = 0.8 (radius 0.4 centred 0.2 off the big one's centre).
    #[test]
    fn a_sphere_inside_another_is_an_overlap() -> Result<()> {
        let m = Mesh::icosphere(3)?;
        let big = shifted(&m, [0.0; 3], 1.0);
        let small = shifted(&m, [0.2, 0.0, 0.0], 0.4);
        let got = membrane_gap(Surface { mesh: &m, x: &big }, Surface { mesh: &m, x: &small }, 1.0)
            .ok_or_else(|| crate::error::Error::Geometry("no gap".into()))?;
        assert!((got + 0.8).abs() < 0.01, "{got}");
        Ok(())
    }
}
