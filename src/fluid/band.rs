//! Banded Cholesky factorisation of the coarsest pressure operator.
//!
//! The coarsest pressure grid (3 cells across, h = a) of a long arm is long and thin, where
//! conjugate gradients need hundreds of iterations; the operator never changes (α = 0), so it
//! is factored once, `A = L Lᵀ` in band storage (half-bandwidth = the largest index distance of
//! two coupled unknowns), and every coarse solve is two triangular sweeps. A singular
//! (pure-Neumann) operator is made regular by pinning its first unknown, which is exact for
//! the consistent right-hand sides multigrid hands it (the mean is removed afterwards).
//!
//! The unknowns are numbered by reverse Cuthill–McKee ([`rcm_order`]) before factoring: the
//! grid's own numbering (row by row in y, then z) gives a half-bandwidth of a whole row of
//! the outlet arm times nz — tens of thousands once the coarsest level is 9 or 18 cells
//! across (12, 24, 48 cells per diameter) — while breadth-first fronts along the duct keep it
//! near twice the duct's cross-section (in unknowns), whatever the arms' lengths.

/// `L` of `A = L Lᵀ`, row i holding columns `i − bw ..= i`.
pub struct BandCholesky {
    n: usize,
    bw: usize,
    l: Vec<f64>,
}

/// Largest |i − j| over the entries (i = row index) of `rows`.
pub fn half_bandwidth(rows: &[Vec<(usize, f64)>]) -> usize {
    rows.iter().enumerate().flat_map(|(i, r)| r.iter().map(move |&(j, _)| i.abs_diff(j))).max().unwrap_or(0)
}

/// Entries of the band factor of an `n`-row matrix of half-bandwidth `bw`, or `None` above
/// `max_entries` (the rule of [`BandCholesky::factor`]).
pub fn band_entries(n: usize, bw: usize, max_entries: usize) -> Option<usize> {
    n.checked_mul(bw + 1).filter(|&e| e <= max_entries)
}

impl BandCholesky {
    /// Memory of the factor's band, in bytes.
    pub fn bytes(&self) -> usize {
        8 * self.l.len()
    }

    /// Factor the symmetric positive definite matrix given by `entries(i)` = list of
    /// (column, value) of row i (all columns, both triangles). Returns `None` if it is not
    /// positive definite or the band would exceed `max_entries`.
    pub fn factor(n: usize, entries: &dyn Fn(usize) -> Vec<(usize, f64)>, max_entries: usize) -> Option<BandCholesky> {
        let rows: Vec<Vec<(usize, f64)>> = (0..n).map(entries).collect();
        let bw = half_bandwidth(&rows);
        band_entries(n, bw, max_entries)?;
        let w = bw + 1;
        let mut l = vec![0.0; n * w];
        // store lower triangle: l[i*w + (j + bw - i)] for i-bw <= j <= i
        for (i, r) in rows.iter().enumerate() {
            for &(j, v) in r {
                if j <= i {
                    l[i * w + (j + bw - i)] += v;
                }
            }
        }
        for i in 0..n {
            let j0 = i.saturating_sub(bw);
            for j in j0..=i {
                let mut s = l[i * w + (j + bw - i)];
                let k0 = j0.max(j.saturating_sub(bw));
                for k in k0..j {
                    s -= l[i * w + (k + bw - i)] * l[j * w + (k + bw - j)];
                }
                if j == i {
                    if s <= 0.0 || !s.is_finite() {
                        return None;
                    }
                    l[i * w + bw] = s.sqrt();
                } else {
                    l[i * w + (j + bw - i)] = s / l[j * w + bw];
                }
            }
        }
        Some(BandCholesky { n, bw, l })
    }

    /// Solve `A x = b` in place: `L y = b` by rows (each a dot product over the row's band,
    /// four partial sums so that the additions do not wait on each other), then `Lᵀ x = y` by
    /// columns of `Lᵀ`, i.e. rows of `L` (each an independent update of the unknowns before
    /// it) — both sweeps read `L` row by row, in storage order.
    pub fn solve(&self, x: &mut [f64]) {
        let (n, bw, w) = (self.n, self.bw, self.bw + 1);
        for i in 0..n {
            let k0 = i.saturating_sub(bw);
            let row = &self.l[i * w + (k0 + bw - i)..i * w + bw];
            x[i] = (x[i] - dot(row, &x[k0..i])) / self.l[i * w + bw];
        }
        for i in (0..n).rev() {
            x[i] /= self.l[i * w + bw];
            let xi = x[i];
            let k0 = i.saturating_sub(bw);
            let row = &self.l[i * w + (k0 + bw - i)..i * w + bw];
            for (xk, &lik) in x[k0..i].iter_mut().zip(row) {
                *xk -= lik * xi;
            }
        }
    }
}

/// `Σ a_k b_k` with four partial sums.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(p, q)| p * q).sum();
    for (p, q) in ca.zip(cb) {
        for ((s, &x), &y) in acc.iter_mut().zip(p).zip(q) {
            *s += x * y;
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// Reverse Cuthill–McKee numbering of the symmetric graph `adj` (neighbour lists): the
/// permutation `order[new] = old`. Each connected component is numbered breadth-first from a
/// pseudo-peripheral node (George & Liu: restart from the lowest-degree node of the last
/// front until the eccentricity stops growing), neighbours in order of increasing degree, and
/// the whole numbering is reversed. Two unknowns coupled by an edge then lie in the same or in
/// neighbouring fronts, so the half-bandwidth is below the size of the two largest adjacent
/// fronts.
pub fn rcm_order(adj: &[Vec<usize>]) -> Vec<usize> {
    let n = adj.len();
    let mut order = Vec::with_capacity(n);
    let mut seen = vec![false; n];
    for s in 0..n {
        if seen[s] {
            continue;
        }
        let root = peripheral(adj, s);
        let mut head = order.len();
        seen[root] = true;
        order.push(root);
        while head < order.len() {
            let v = order[head];
            head += 1;
            let mut next: Vec<usize> = adj[v].iter().copied().filter(|&u| !seen[u]).collect();
            next.sort_by_key(|&u| adj[u].len());
            for u in next {
                if !seen[u] {
                    seen[u] = true;
                    order.push(u);
                }
            }
        }
    }
    order.reverse();
    order
}

/// A pseudo-peripheral node of the component of `s`.
fn peripheral(adj: &[Vec<usize>], s: usize) -> usize {
    let (mut root, (mut ecc, mut last)) = (s, fronts(adj, s));
    loop {
        let Some(&cand) = last.iter().min_by_key(|&&u| adj[u].len()) else { return root };
        let (e, l) = fronts(adj, cand);
        if e <= ecc {
            return root;
        }
        (root, ecc, last) = (cand, e, l);
    }
}

/// Breadth-first search from `root`: its eccentricity and its last front.
fn fronts(adj: &[Vec<usize>], root: usize) -> (usize, Vec<usize>) {
    let mut seen = vec![false; adj.len()];
    seen[root] = true;
    let mut front = vec![root];
    let mut ecc = 0;
    loop {
        let mut next = Vec::new();
        for &v in &front {
            for &u in &adj[v] {
                if !seen[u] {
                    seen[u] = true;
                    next.push(u);
                }
            }
        }
        if next.is_empty() {
            return (ecc, front);
        }
        ecc += 1;
        front = next;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_banded_spd_system() {
        let n = 50;
        // 1D Laplacian plus a second band: SPD
        let e = |i: usize| {
            let mut r = vec![(i, 4.5)];
            if i > 0 {
                r.push((i - 1, -1.0));
            }
            if i + 1 < n {
                r.push((i + 1, -1.0));
            }
            if i >= 3 {
                r.push((i - 3, -0.5));
            }
            if i + 3 < n {
                r.push((i + 3, -0.5));
            }
            r
        };
        let ch = BandCholesky::factor(n, &e, 1 << 20).unwrap();
        let xs: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut b = vec![0.0; n];
        for (i, bi) in b.iter_mut().enumerate() {
            *bi = e(i).iter().map(|&(j, v)| v * xs[j]).sum();
        }
        ch.solve(&mut b);
        for i in 0..n {
            assert!((b[i] - xs[i]).abs() < 1e-12);
        }
    }

    /// Half-bandwidth of `adj` under the numbering `order[new] = old`.
    fn bandwidth(adj: &[Vec<usize>], order: &[usize]) -> usize {
        let mut pos = vec![0; order.len()];
        for (new, &old) in order.iter().enumerate() {
            pos[old] = new;
        }
        let mut bw = 0;
        for (v, nb) in adj.iter().enumerate() {
            for &u in nb {
                bw = bw.max(pos[v].abs_diff(pos[u]));
            }
        }
        bw
    }

    /// 7-point graph of an L-shaped duct, `w` × `w` cells across and `nz` deep: a vertical arm
    /// of `len` rows, then a horizontal arm of `len` columns leaving the top `w` rows, numbered
    /// row by row (y), each row in x, each column in z — the grid layout's own order.
    fn l_duct(w: usize, len: usize, nz: usize) -> Vec<Vec<usize>> {
        let rows: Vec<(usize, usize)> = (0..len + w).map(|j| if j < len { (0, w) } else { (0, w + len) }).collect();
        let mut id = std::collections::HashMap::new();
        for (j, &(x0, x1)) in rows.iter().enumerate() {
            for i in x0..x1 {
                for k in 0..nz {
                    let n = id.len();
                    id.insert((i, j, k), n);
                }
            }
        }
        let mut adj = vec![Vec::new(); id.len()];
        for (&(i, j, k), &v) in &id {
            let nbs = [(i + 1, j, k), (i, j + 1, k), (i, j, k + 1)];
            for q in nbs {
                if let Some(&u) = id.get(&q) {
                    adj[v].push(u);
                    adj[u].push(v);
                }
            }
        }
        adj
    }

    #[test]
    fn rcm_keeps_the_band_of_a_long_duct_near_its_cross_section() {
        // 9 × 9 cross-section, 9 deep, arms of 120 cells: the natural numbering couples a
        // column to the one a whole outlet row (129 columns × 9) away
        let (w, len, nz) = (9, 120, 9);
        let adj = l_duct(w, len, nz);
        let n = adj.len();
        let natural: Vec<usize> = (0..n).collect();
        let order = rcm_order(&adj);
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, natural, "a permutation");
        let (b0, b1) = (bandwidth(&adj, &natural), bandwidth(&adj, &order));
        assert!(b0 >= (w + len - 1) * nz, "natural band {b0}");
        // two adjacent fronts of a cross-section (w·nz unknowns) each, with slack for the
        // diagonal fronts that sweep around the corner
        assert!(b1 <= 3 * w * nz, "RCM band {b1} against cross-section {}", w * nz);
    }

    #[test]
    fn rcm_numbers_every_component() {
        // two separate paths and an isolated node
        let adj = vec![vec![1], vec![0, 2], vec![1], vec![4], vec![3], vec![]];
        let order = rcm_order(&adj);
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..6).collect::<Vec<_>>());
        assert!(bandwidth(&adj, &order) <= 1);
    }
}
