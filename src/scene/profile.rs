//! Fully developed laminar flow in a square duct: the exact series solution.
//!
//! Duct of side W (half-width `b = W/2`), mean velocity U, viscosity μ, pressure gradient
//! `G = −dp/dx`, on `−b < y, z < b`:
//!
//! ```text
//! u(y, z) = (16 b² G / (μ π³)) Σ_{n odd} (−1)^((n−1)/2) n⁻³ [1 − cosh(nπz/2b)/cosh(nπ/2)] cos(nπy/2b)
//! U / (G W²/μ) = (1/12) [1 − (192/π⁵) Σ_{n odd} tanh(nπ/2)/n⁵]   (= 0.0351442537)
//! ```
//!
//! The hyperbolic ratio is evaluated in exponential form so that no term overflows. The
//! velocity series alternates with terms ~n⁻³; 200 odd terms put its tail below 1e−8 (the
//! profile is evaluated only when the inflow is set up and in tests). The mean uses the n⁻⁵
//! form, whose 200-term tail is below 1e−12 (the n⁻⁴ form needs thousands of terms).

use std::f64::consts::PI;

const TERMS: usize = 200;

/// `U/(G W²/μ)` from the series.
pub fn mean_over_gradient() -> f64 {
    let s: f64 = (0..TERMS)
        .map(|m| {
            let n = (2 * m + 1) as f64;
            (n * PI / 2.0).tanh() / n.powi(5)
        })
        .sum();
    (1.0 - 192.0 / PI.powi(5) * s) / 12.0
}

/// The profile of a duct of side `w` with mean velocity 1 (μ = 1), at transverse coordinates
/// (y, z) measured from the duct axis.
#[derive(Clone, Copy, Debug)]
pub struct DuctProfile {
    w: f64,
    g: f64,
}

impl DuctProfile {
    pub fn new(w: f64) -> DuctProfile {
        DuctProfile { w, g: 1.0 / (mean_over_gradient() * w * w) }
    }
    /// Pressure gradient −dp/dx that drives mean velocity 1 (with μ = 1).
    pub fn gradient(&self) -> f64 {
        self.g
    }
    pub fn velocity(&self, y: f64, z: f64) -> f64 {
        let b = 0.5 * self.w;
        if y.abs() >= b || z.abs() >= b {
            return 0.0;
        }
        let mut s = 0.0;
        for m in 0..TERMS {
            let n = (2 * m + 1) as f64;
            let a = n * PI / (2.0 * b);
            // cosh(a z)/cosh(a b) without overflow
            let ratio = ((a * (z.abs() - b)).exp() + (-a * (z.abs() + b)).exp()) / (1.0 + (-2.0 * a * b).exp());
            let sign = if m % 2 == 0 { 1.0 } else { -1.0 };
            s += sign * n.powi(-3) * (1.0 - ratio) * (a * y).cos();
        }
        16.0 * b * b * self.g / PI.powi(3) * s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_matches_reference_values() {
        // REFERENCES.md: U/(G W²/μ) = 0.0351442537, u_max/U = 2.0962560, u(W/4, 0)/U = 1.631416
        assert!((mean_over_gradient() - 0.0351442537).abs() < 1e-10);
        let p = DuctProfile::new(3.0);
        assert!((p.velocity(0.0, 0.0) - 2.0962560).abs() < 1e-7);
        assert!((p.velocity(0.75, 0.0) - 1.631416).abs() < 1e-6);
        assert!((p.velocity(0.0, 0.75) - 1.631416).abs() < 1e-6);
        // G = 28.45415 μU/W²
        assert!((p.gradient() * 9.0 - 28.45415).abs() < 1e-4);
        // numerical mean over the section is 1
        let n = 400;
        let mut s = 0.0;
        for i in 0..n {
            for j in 0..n {
                let y = -1.5 + 3.0 * (i as f64 + 0.5) / n as f64;
                let z = -1.5 + 3.0 * (j as f64 + 0.5) / n as f64;
                s += p.velocity(y, z);
            }
        }
        assert!((s / (n * n) as f64 - 1.0).abs() < 1e-4);
    }
}
