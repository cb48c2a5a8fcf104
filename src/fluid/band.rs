//! Banded Cholesky factorisation of the coarsest pressure operator.
//!
//! The coarsest pressure grid (3 cells across, h = a) of a long arm is long and thin, where
//! conjugate gradients need hundreds of iterations; the operator never changes (α = 0), so it
//! is factored once, `A = L Lᵀ` in band storage (half-bandwidth = the largest index distance of
//! two coupled unknowns), and every coarse solve is two triangular sweeps. A singular
//! (pure-Neumann) operator is made regular by pinning its first unknown, which is exact for
//! the consistent right-hand sides multigrid hands it (the mean is removed afterwards).

/// `L` of `A = L Lᵀ`, row i holding columns `i − bw ..= i`.
pub struct BandCholesky {
    n: usize,
    bw: usize,
    l: Vec<f64>,
}

impl BandCholesky {
    /// Factor the symmetric positive definite matrix given by `entries(i)` = list of
    /// (column, value) of row i (all columns, both triangles). Returns `None` if it is not
    /// positive definite or the band would exceed `max_entries`.
    pub fn factor(n: usize, entries: &dyn Fn(usize) -> Vec<(usize, f64)>, max_entries: usize) -> Option<BandCholesky> {
        let mut bw = 0;
        let rows: Vec<Vec<(usize, f64)>> = (0..n).map(entries).collect();
        for (i, r) in rows.iter().enumerate() {
            for &(j, _) in r {
                bw = bw.max(i.abs_diff(j));
            }
        }
        if n.checked_mul(bw + 1)? > max_entries {
            return None;
        }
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

    /// Solve `A x = b` in place.
    #[allow(clippy::needless_range_loop)] // triangular sweeps read the band by index
    pub fn solve(&self, x: &mut [f64]) {
        let (n, bw, w) = (self.n, self.bw, self.bw + 1);
        for i in 0..n {
            let mut s = x[i];
            for k in i.saturating_sub(bw)..i {
                s -= self.l[i * w + (k + bw - i)] * x[k];
            }
            x[i] = s / self.l[i * w + bw];
        }
        for i in (0..n).rev() {
            let mut s = x[i];
            for k in i + 1..n.min(i + bw + 1) {
                s -= self.l[k * w + (i + bw - k)] * x[k];
            }
            x[i] = s / self.l[i * w + bw];
        }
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
}
