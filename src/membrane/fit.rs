//! Small least-squares surface fits on node patches (used by [`super::bending`]).
//!
//! A patch is a node's one-ring or two-ring (the ring nodes and their ring nodes, the centre
//! excluded). In a local frame (t1, t2, n) at the centre node, neighbour j has coordinates
//! `(u, v, w) = ((x_j − x_i)·t1, ·t2, ·n)`, scaled by the mean one-ring edge length h for
//! conditioning. A field sampled on the patch is fitted by a polynomial in (u, v) without
//! constant term (it is relative to the centre value) by Householder QR on fixed-size stack
//! arrays (no heap allocation).
//!
//! Monomial order (the first five are those of the one-ring paraboloid fit):
//!
//! ```text
//! u², uv, v², u, v,  u³, u²v, uv², v³,  u⁴, u³v, u²v², uv³, v⁴
//! ```
//!
//! so that for every degree `c[0..5]` are (β0 … β4) of `w ≈ β0 u² + β1 uv + β2 v² + β3 u + β4 v`
//! (plus higher terms): the derivatives at the centre are `w_u = β3, w_v = β4, w_uu = 2β0,
//! w_uv = β1, w_vv = 2β2` whatever the degree.

use super::mesh::Mesh;

/// Largest patch accepted (two-ring of a valence-12 node stays below this).
pub const MAX_PATCH: usize = 48;

/// Number of unknowns of the quartic fit.
pub const QUARTIC: usize = 14;
/// Number of unknowns of the cubic fit.
pub const CUBIC: usize = 9;

/// Monomials of degree 1..=4 at (u, v) in the order of the module docs.
#[inline]
pub fn monomials(u: f64, v: f64) -> [f64; QUARTIC] {
    let (u2, v2) = (u * u, v * v);
    [u2, u * v, v2, u, v, u2 * u, u2 * v, u * v2, v2 * v, u2 * u2, u2 * u * v, u2 * v2, u * v2 * v, v2 * v2]
}

/// Two-ring of node `i` (ring nodes first, in ring order, then the second ring in order of
/// discovery); writes into `out`, returns the count, or `None` if it exceeds [`MAX_PATCH`].
pub fn two_ring(mesh: &Mesh, i: usize, out: &mut [usize; MAX_PATCH]) -> Option<usize> {
    let ring = mesh.ring(i);
    let mut m = 0;
    for &j in ring {
        if m == MAX_PATCH {
            return None;
        }
        out[m] = j;
        m += 1;
    }
    for &j in ring {
        for &k in mesh.ring(j) {
            if k == i || out[..m].contains(&k) {
                continue;
            }
            if m == MAX_PATCH {
                return None;
            }
            out[m] = k;
            m += 1;
        }
    }
    Some(m)
}

/// Least squares `min |A c − b|` for the first `m` rows of `a` (m × N) by Householder QR;
/// `None` if rank-deficient (a pivot below 1e-12 of the largest column norm) or m < N.
/// `a` and `b` are overwritten.
pub fn lsq<const N: usize>(a: &mut [[f64; N]; MAX_PATCH], b: &mut [f64; MAX_PATCH], m: usize) -> Option<[f64; N]> {
    if m < N {
        return None;
    }
    let mut scale = 0.0f64;
    for c in 0..N {
        let s: f64 = a[..m].iter().map(|row| row[c] * row[c]).sum::<f64>().sqrt();
        scale = scale.max(s);
    }
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    let mut diag = [0.0f64; N];
    for c in 0..N {
        let norm = (c..m).map(|r| a[r][c] * a[r][c]).sum::<f64>().sqrt();
        if norm <= 1e-12 * scale {
            return None;
        }
        let alpha = if a[c][c] > 0.0 { -norm } else { norm };
        // v = column − alpha e_c, stored in place (rows c..m of column c)
        a[c][c] -= alpha;
        let vnorm2: f64 = (c..m).map(|r| a[r][c] * a[r][c]).sum();
        if vnorm2 > 0.0 {
            for q in c + 1..N {
                let d: f64 = (c..m).map(|r| a[r][c] * a[r][q]).sum::<f64>() * 2.0 / vnorm2;
                for row in a[c..m].iter_mut() {
                    row[q] -= d * row[c];
                }
            }
            let d: f64 = (c..m).map(|r| a[r][c] * b[r]).sum::<f64>() * 2.0 / vnorm2;
            for r in c..m {
                b[r] -= d * a[r][c];
            }
        }
        diag[c] = alpha;
    }
    let mut x = [0.0f64; N];
    for c in (0..N).rev() {
        let mut s = b[c];
        for q in c + 1..N {
            s -= a[c][q] * x[q];
        }
        x[c] = s / diag[c];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lsq_recovers_a_polynomial_and_two_rings_have_the_expected_size() {
        // exact quartic on 20 scattered points is recovered to round-off
        let truth: [f64; QUARTIC] = core::array::from_fn(|k| 0.3 * k as f64 - 1.7);
        let mut a = [[0.0; QUARTIC]; MAX_PATCH];
        let mut b = [0.0; MAX_PATCH];
        for r in 0..20 {
            let t = r as f64 * 2.399963;
            let (u, v) = ((1.0 + 0.05 * r as f64) * t.cos(), (1.0 + 0.05 * r as f64) * t.sin());
            a[r] = monomials(u, v);
            b[r] = a[r].iter().zip(truth.iter()).map(|(x, y)| x * y).sum();
        }
        let c = lsq(&mut a, &mut b, 20).unwrap();
        for k in 0..QUARTIC {
            assert!((c[k] - truth[k]).abs() < 1e-9, "{k}: {} vs {}", c[k], truth[k]);
        }
        // too few rows: None, not a panic
        let mut a = [[1.0; QUARTIC]; MAX_PATCH];
        assert!(lsq(&mut a, &mut [0.0; MAX_PATCH], 10).is_none());
        // icosphere: valence-6 nodes have 18 two-ring nodes, valence-5 nodes 15
        let m = Mesh::sphere(3, 1.0).unwrap();
        let mut buf = [0; MAX_PATCH];
        for i in 0..m.n_nodes() {
            let n = two_ring(&m, i, &mut buf).unwrap();
            let expect = if m.ring(i).len() == 5 { 15 } else { 18 };
            assert!(n == expect || n == 17, "node {i}: {n}"); // 17: valence-6 next to a valence-5
        }
    }
}
