//! The shear box: a capsule in simple shear flow between two parallel walls moving in opposite
//! directions.
//!
//! Box centred at the origin, lengths in units of a:
//! * flow direction y: periodic, length `Ly`;
//! * velocity-gradient direction z: walls at `z = ∓Lz/2` moving tangentially with `v = ∓U_w`;
//! * vorticity direction x: free-slip (symmetry) planes at `x = ∓Lx/2` — the capsule sees its
//!   mirror images in them.
//!
//! The undisturbed flow is plane Couette flow, `v = γ̇ z` with `γ̇ = 2 U_w / Lz` (zero net flux
//! along y: the flux hold must be off). The grid has `nz` cells across the gap, `h = Lz/nz`;
//! `Lx` and `Ly` are rounded to multiples of `m h`, with `m = 2^L` the number of exact halvings
//! of `nz` that [`Geometry::multigrid_hierarchy`] takes, so that every level coarsens as deep as
//! the gap does.
//!
//! Start-up from rest (walls started impulsively at t = 0), `Re_a ∂v/∂t = ∂²v/∂z²` with
//! `v(∓Lz/2, t) = ∓U_w`, `v(z, 0) = 0`; with `ξ = z/Lz + 1/2` the deviation from the linear
//! profile is a sine series with only even modes (it is odd about the mid-plane):
//!
//! ```text
//! v(z, t) = U_w (2ξ − 1) + Σ_{m≥1} (2 U_w / (m π)) sin(2 m π ξ) exp(−4 m² π² t / (Re_a Lz²))
//! ```
//!
//! (the coefficients are `−2 ∫₀¹ U_w (2ξ − 1) sin(nπξ) dξ = 2 U_w (1 + (−1)ⁿ)/(nπ)`; at t = 0
//! the series is `U_w (1 − 2ξ)`, cancelling the linear part).

use crate::fluid::grid::{Geometry, Row};
use std::f64::consts::PI;

/// `2^L`, with L the exact halvings of `nz` that keep at least 3 cells across (the rule of
/// [`Geometry::multigrid_hierarchy`]).
pub fn coarsening_multiple(nz: usize) -> usize {
    let (mut n, mut m) = (nz, 1);
    while n > 0 && n.is_multiple_of(2) && n / 2 >= 3 {
        n /= 2;
        m *= 2;
    }
    m
}

/// The shear box with `nz` cells across the gap `lz`, extents `lx` (vorticity direction) and
/// `ly` (flow direction) rounded to multiples of the coarsening block (at least one block), and
/// walls moving at `∓wall_speed` along y. Expects `nz ≥ 1`, `lz > 0` (validated by the caller,
/// as for the other scenes).
pub fn shear_geometry(nz: usize, lz: f64, lx: f64, ly: f64, wall_speed: f64) -> Geometry {
    let nz = nz.max(1);
    let h = lz / nz as f64;
    let m = coarsening_multiple(nz);
    let cells = |l: f64| ((l / (h * m as f64)).round().max(1.0) as usize) * m;
    let (nx, ny) = (cells(lx), cells(ly));
    Geometry {
        h,
        nz,
        rows: vec![Row { x0: 0, x1: nx as i32, outlet: false }; ny],
        periodic_y: true,
        inlet: false,
        origin: [-0.5 * nx as f64 * h, -0.5 * ny as f64 * h, -0.5 * lz],
        z_wall_velocity: [[0.0, -wall_speed], [0.0, wall_speed]],
        free_slip_x: true,
        mirror_z: false,
    }
}

/// Wall speed `U_w = γ̇ Lz / 2` that gives shear rate `γ̇` across the gap `lz`.
pub fn shear_wall_speed(shear_rate: f64, lz: f64) -> f64 {
    0.5 * shear_rate * lz
}

/// Shear rate `∂v/∂z` of the undisturbed flow of `geo` (its wall velocities across the gap).
pub fn shear_rate(geo: &Geometry) -> f64 {
    let [lo, hi] = geo.z_wall_velocity;
    (hi[1] - lo[1]) / (geo.nz as f64 * geo.h)
}

/// The steady Couette velocity of `geo` at `x`: linear in z between the two walls' tangential
/// velocities, w = 0 (exact steady solution; pass it to `Fluid::set_velocity`).
pub fn couette_velocity(geo: &Geometry, x: [f64; 3]) -> [f64; 3] {
    let [lo, hi] = geo.z_wall_velocity;
    let s = (x[2] - geo.origin[2]) / (geo.nz as f64 * geo.h);
    [lo[0] + (hi[0] - lo[0]) * s, lo[1] + (hi[1] - lo[1]) * s, 0.0]
}

/// Start-up series (module docs): v at height `z` (from the mid-plane) and time `t` after the
/// walls of the gap `lz` start at `∓wall_speed`, kinematic viscosity `1/re_a`. Terms are summed
/// until their exponential factor is below e^−40 (t = 0 gives the initial rest state).
pub fn couette_startup(wall_speed: f64, lz: f64, re_a: f64, z: f64, t: f64) -> f64 {
    let xi = z / lz + 0.5;
    if !(0.0..=1.0).contains(&xi) {
        return f64::NAN;
    }
    if t <= 0.0 {
        return if xi == 0.0 || xi == 1.0 { wall_speed * (2.0 * xi - 1.0) } else { 0.0 };
    }
    let rate = 4.0 * PI * PI * t / (re_a * lz * lz);
    let terms = ((40.0 / rate).sqrt().ceil() as usize).clamp(1, 1_000_000);
    let s: f64 = (1..=terms)
        .map(|m| {
            let m = m as f64;
            (2.0 * m * PI * xi).sin() * (-m * m * rate).exp() / m
        })
        .sum();
    wall_speed * (2.0 * xi - 1.0) + 2.0 * wall_speed / PI * s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_is_centred_and_coarsens() {
        let g = shear_geometry(24, 8.0, 10.0, 13.0, 4.0);
        assert_eq!(coarsening_multiple(24), 8); // 24 → 12 → 6 → 3
        assert_eq!(g.multigrid_hierarchy().len(), 4);
        let nx = g.rows[0].x1 as usize;
        assert_eq!((nx, g.ny()), (32, 40)); // 10/(8/3) → 4 blocks, 13/(8/3) → 5 blocks
        assert!(g.origin[0] == -0.5 * nx as f64 * g.h && g.origin[2] == -4.0);
        assert!((shear_rate(&g) - 1.0).abs() < 1e-15);
        assert_eq!(shear_wall_speed(1.0, 8.0), 4.0);
        let top = couette_velocity(&g, [0.0, 0.0, 4.0]);
        assert!((top[1] - 4.0).abs() < 1e-15 && couette_velocity(&g, [0.0, 0.0, 1.0])[1] == 1.0);
    }

    #[test]
    fn startup_series_solves_the_problem() {
        let (u, lz, re) = (1.5, 2.0, 3.0);
        let v = |z: f64, t: f64| couette_startup(u, lz, re, z, t);
        // boundary values, the late steady state and the rest state at small t mid-gap
        assert!((v(1.0, 0.3) - u).abs() < 1e-12 && (v(-1.0, 0.3) + u).abs() < 1e-12);
        assert!((v(0.4, 50.0) - u * 0.4).abs() < 1e-12);
        assert!(v(0.3, 1e-5).abs() < 1e-9);
        // Re ∂v/∂t = ∂²v/∂z² by finite differences
        let (t, d) = (0.1, 1e-3);
        for z in [-0.7, -0.2, 0.35, 0.8] {
            let vt = (v(z, t + d) - v(z, t - d)) / (2.0 * d);
            let vzz = (v(z + d, t) - 2.0 * v(z, t) + v(z - d, t)) / (d * d);
            assert!((re * vt - vzz).abs() < 1e-4 * vzz.abs().max(1.0), "z {z}: {} vs {vzz}", re * vt);
        }
    }
}
