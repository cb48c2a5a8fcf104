//! Membrane mechanics of one capsule: a closed triangulated surface, its surface strain-energy
//! law and the linear finite-element (constant-strain triangle) elastic forces.
//!
//! This module knows nothing of the fluid grid: it maps node positions to nodal forces and
//! per-triangle diagnostics. Units: lengths in the capsule radius `a`, tensions in the shear
//! modulus `Gs` (so a law with `gs = 1` gives tensions in units of Gs).
//!
//! # Equations
//!
//! Strain energy per *reference* area, functions of the principal stretches λ1 ≥ λ2
//! ([`law`]):
//!
//! ```text
//! neo-Hookean:  Ws = (Gs/2) (λ1² + λ2² − 3 + 1/(λ1²λ2²))
//! Skalak:       Ws = (Gs/4) (I1² + 2 I1 − 2 I2 + C I2²),  I1 = λ1² + λ2² − 2,  I2 = λ1²λ2² − 1
//! ```
//!
//! Principal Cauchy tensions (force per *deformed* length): `τi = (1/λj) ∂Ws/∂λi`, j ≠ i;
//! neo-Hookean `τ1 = Gs/(λ1λ2) (λ1² − 1/(λ1λ2)²)`, Skalak `τ1 = Gs (λ1/λ2)(λ1² − 1 + C λ2² I2)`.
//! `σ2 = max(τ1, τ2)` per triangle.
//!
//! Discretisation ([`elastic`]): per triangle, with the reference edges `Dm` in a local
//! orthonormal 2D frame and reference area `A0`,
//!
//! ```text
//! F = [x1 − x0, x2 − x0] Dm⁻¹   (3×2),   C = FᵀF,   λi² = eigenvalues of C
//! S = Σ (1/λi) ∂Ws/∂λi  ei eiᵀ  (= 2 ∂Ws/∂C),   P = F S
//! [f1, f2] = −A0 P Dm⁻ᵀ,   f0 = −f1 − f2
//! ```
//!
//! which is the exact negative gradient of `E = Σ_triangles A0 Ws` (force per triangle sums to
//! zero and its torque vanishes because S is symmetric). The corner study's code weights each
//! triangle's forces by its current area `J A0` instead (`J = λ1λ2`), J times the consistent
//! forces; [`elastic::ForceArea`] selects either (`capsule.force_area`, default the reference
//! area).
//!
//! Sub-modules:
//! * [`mesh`] — icosphere / ellipsoid triangulations, fixed topology (edges, one-rings,
//!   node → triangle corners), reference positions.
//! * [`law`] — the [`law::SurfaceLaw`] trait, [`law::NeoHookean`], [`law::Skalak`].
//! * [`elastic`] — constant-strain triangles: nodal forces, energy, per-triangle stretches and
//!   tensions, serial and deterministic parallel versions.
//! * [`geometry`] — area, enclosed volume, volume centroid, node normals and areas, tension and
//!   mesh-quality statistics.
//! * [`bending`] — Helfrich bending: κ, κg and Δsκ by least-squares fits on the two-ring
//!   (quartic; default) or the one-ring (paraboloid, as in the study), nodal forces `2 Eb (Δsκ + 2(κ − κ0)(κ² − κg + κ0κ)) A_i n_i` (outward n, κ = +1/R
//!   on a sphere, A_i the mixed Voronoi area) and the energy `2 Eb Σ (κ_i − κ0)² A_i`.
//! * [`fit`] — two-ring patches, monomials and the small Householder least-squares solver.
//! * `shapes` (tests only) — the biconcave (Evans–Fung) test shape and its exact κ, κg, Δsκ, the
//!   source of the bending-accuracy table in docs/validation.md.
//! * [`proximity`] — the membrane gap of two capsules: smallest signed surface-to-surface
//!   distance, negative when they overlap.
//! * [`volume`] — the optional minimal-norm volume correction (reported whenever used).

pub mod bending;
pub mod elastic;
pub mod fit;
pub mod geometry;
pub mod juelicher;
pub mod law;
pub mod mesh;
pub mod proximity;
#[cfg(test)]
pub(crate) mod shapes;
pub mod volume;

pub use bending::{Bending, Curvatures, Helfrich, Kappa0, Stencil};
pub use elastic::{Elastic, ForceArea, TriangleState};
pub use law::{MembraneLaw, NeoHookean, Skalak, SurfaceLaw};
pub use mesh::Mesh;
