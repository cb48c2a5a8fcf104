//! Surface strain-energy laws of an isotropic membrane, as functions of the principal stretches.
//!
//! A law gives the strain energy per unit *reference* area `Ws(λ1, λ2)` and its derivatives
//! `∂Ws/∂λ1`, `∂Ws/∂λ2`. The principal Cauchy tensions (force per unit *deformed* length) are
//!
//! ```text
//! τ1 = (1/λ2) ∂Ws/∂λ1,     τ2 = (1/λ1) ∂Ws/∂λ2
//! ```
//!
//! * neo-Hookean (SPEC.md): `Ws = (Gs/2)(λ1² + λ2² − 3 + 1/(λ1²λ2²))`,
//!   `∂Ws/∂λ1 = Gs (λ1 − 1/(λ1³λ2²))`, hence `τ1 = Gs/(λ1λ2) (λ1² − 1/(λ1λ2)²)`.
//!   Area-dilatation modulus 3Gs, surface Young modulus Es = 3Gs.
//! * Skalak: `Ws = (Gs/4)(I1² + 2I1 − 2I2 + C I2²)`, `I1 = λ1² + λ2² − 2`, `I2 = λ1²λ2² − 1`,
//!   `∂Ws/∂λ1 = Gs λ1 (λ1² − 1 + C λ2² I2)`, hence `τ1 = Gs (λ1/λ2)(λ1² − 1 + C λ2² I2)`.
//!
//! Both vanish with their derivatives at λ1 = λ2 = 1.

use crate::error::{Error, Result};

/// An isotropic surface strain-energy law.
pub trait SurfaceLaw: Sync {
    /// Strain energy per unit reference area, `Ws(λ1, λ2)`.
    fn energy(&self, l1: f64, l2: f64) -> f64;
    /// `(∂Ws/∂λ1, ∂Ws/∂λ2)`.
    fn dw(&self, l1: f64, l2: f64) -> (f64, f64);
    /// Principal Cauchy tensions `(τ1, τ2) = ((1/λ2) ∂Ws/∂λ1, (1/λ1) ∂Ws/∂λ2)`.
    fn tensions(&self, l1: f64, l2: f64) -> (f64, f64) {
        let (d1, d2) = self.dw(l1, l2);
        (d1 / l2, d2 / l1)
    }
}

fn check_modulus(name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::case(name, value, "a finite, positive modulus"))
    }
}

/// Neo-Hookean surface law with shear modulus `gs`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeoHookean {
    /// Shear modulus Gs.
    pub gs: f64,
}

impl NeoHookean {
    /// Checked constructor: `gs` finite and positive.
    pub fn new(gs: f64) -> Result<Self> {
        check_modulus("membrane.gs", gs)?;
        Ok(NeoHookean { gs })
    }
}

impl SurfaceLaw for NeoHookean {
    fn energy(&self, l1: f64, l2: f64) -> f64 {
        let j2 = l1 * l1 * l2 * l2;
        0.5 * self.gs * (l1 * l1 + l2 * l2 - 3.0 + 1.0 / j2)
    }
    fn dw(&self, l1: f64, l2: f64) -> (f64, f64) {
        let j2 = l1 * l1 * l2 * l2;
        (self.gs * (l1 - 1.0 / (j2 * l1)), self.gs * (l2 - 1.0 / (j2 * l2)))
    }
}

/// Skalak law with shear modulus `gs` and area-dilatation parameter `c`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Skalak {
    /// Shear modulus Gs.
    pub gs: f64,
    /// Dimensionless area-dilatation parameter C (area modulus Gs(1 + 2C)).
    pub c: f64,
}

impl Skalak {
    /// Checked constructor: `gs` finite and positive, `c` finite and non-negative.
    pub fn new(gs: f64, c: f64) -> Result<Self> {
        check_modulus("membrane.gs", gs)?;
        if !(c.is_finite() && c >= 0.0) {
            return Err(Error::case("membrane.skalak_c", c, "a finite, non-negative number"));
        }
        Ok(Skalak { gs, c })
    }
}

impl SurfaceLaw for Skalak {
    fn energy(&self, l1: f64, l2: f64) -> f64 {
        let i1 = l1 * l1 + l2 * l2 - 2.0;
        let i2 = l1 * l1 * l2 * l2 - 1.0;
        0.25 * self.gs * (i1 * i1 + 2.0 * i1 - 2.0 * i2 + self.c * i2 * i2)
    }
    fn dw(&self, l1: f64, l2: f64) -> (f64, f64) {
        let i2 = l1 * l1 * l2 * l2 - 1.0;
        (self.gs * l1 * (l1 * l1 - 1.0 + self.c * l2 * l2 * i2), self.gs * l2 * (l2 * l2 - 1.0 + self.c * l1 * l1 * i2))
    }
}

/// Either law, chosen at run time (e.g. from a case file).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MembraneLaw {
    NeoHookean(NeoHookean),
    Skalak(Skalak),
}

impl SurfaceLaw for MembraneLaw {
    fn energy(&self, l1: f64, l2: f64) -> f64 {
        match self {
            MembraneLaw::NeoHookean(l) => l.energy(l1, l2),
            MembraneLaw::Skalak(l) => l.energy(l1, l2),
        }
    }
    fn dw(&self, l1: f64, l2: f64) -> (f64, f64) {
        match self {
            MembraneLaw::NeoHookean(l) => l.dw(l1, l2),
            MembraneLaw::Skalak(l) => l.dw(l1, l2),
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Small deterministic generator (64-bit LCG), uniform in [0, 1).
    pub(crate) struct Lcg(pub u64);
    impl Lcg {
        pub(crate) fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        pub(crate) fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
    }

    fn laws() -> Vec<(&'static str, MembraneLaw)> {
        vec![
            ("neo-Hookean", MembraneLaw::NeoHookean(NeoHookean { gs: 1.3 })),
            ("Skalak C=1", MembraneLaw::Skalak(Skalak { gs: 0.7, c: 1.0 })),
            ("Skalak C=10", MembraneLaw::Skalak(Skalak { gs: 1.0, c: 10.0 })),
        ]
    }

    #[test]
    fn dw_matches_finite_differences() {
        let mut rng = Lcg(12345);
        let h = 1e-5;
        for (name, law) in laws() {
            let mut worst: f64 = 0.0;
            for _ in 0..40 {
                let l1 = rng.range(0.7, 1.8);
                let l2 = rng.range(0.7, 1.8);
                let (d1, d2) = law.dw(l1, l2);
                let fd1 = (law.energy(l1 + h, l2) - law.energy(l1 - h, l2)) / (2.0 * h);
                let fd2 = (law.energy(l1, l2 + h) - law.energy(l1, l2 - h)) / (2.0 * h);
                // relative error, floored at 1e-3 Gs where a derivative happens to cross zero
                let e1 = (d1 - fd1).abs() / d1.abs().max(1e-3);
                let e2 = (d2 - fd2).abs() / d2.abs().max(1e-3);
                worst = worst.max(e1).max(e2);
            }
            println!("{name}: worst relative error of dw vs central differences = {worst:.3e}");
            assert!(worst <= 1e-6, "{name}: {worst}");
        }
    }

    #[test]
    fn zero_at_rest() {
        for (name, law) in laws() {
            assert!(law.energy(1.0, 1.0).abs() < 1e-15, "{name}");
            let (d1, d2) = law.dw(1.0, 1.0);
            assert!(d1.abs() < 1e-15 && d2.abs() < 1e-15, "{name}");
        }
    }

    #[test]
    fn neo_hookean_tension_formula() {
        let law = NeoHookean { gs: 2.0 };
        let mut rng = Lcg(7);
        for _ in 0..20 {
            let l1 = rng.range(0.7, 1.8);
            let l2 = rng.range(0.7, 1.8);
            let (t1, t2) = law.tensions(l1, l2);
            let j = l1 * l2;
            let e1 = law.gs / j * (l1 * l1 - 1.0 / (j * j));
            let e2 = law.gs / j * (l2 * l2 - 1.0 / (j * j));
            assert!((t1 - e1).abs() <= 1e-13 * e1.abs().max(1.0));
            assert!((t2 - e2).abs() <= 1e-13 * e2.abs().max(1.0));
        }
    }

    #[test]
    fn constructors_validate() {
        assert!(NeoHookean::new(1.0).is_ok());
        assert!(NeoHookean::new(0.0).is_err());
        assert!(NeoHookean::new(f64::NAN).is_err());
        assert!(Skalak::new(1.0, 1.0).is_ok());
        assert!(Skalak::new(1.0, -1.0).is_err());
    }
}
