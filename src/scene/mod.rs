//! Geometries and flow conditions of the study's scenes.
//!
//! Units: lengths in the capsule radius a; the duct width is W = 3 (confinement 2a/W = 2/3).
//!
//! * `duct` — straight square duct along +y, periodic in y, cross-section
//!   `−W/2 < x, z < W/2`, flow rate held at mean velocity 1.
//! * `corner` — the L-shaped duct of SPEC.md: the primary arm along +y occupies
//!   `−W/2 < x < W/2` from the inlet plane `y = −W/2 − L_in` up to the corner region
//!   `|x|, |y| < W/2`; the secondary arm along +x occupies `−W/2 < y < W/2` from `x = W/2` to the
//!   outlet plane `x = W/2 + L_out`. The outer wall of the turn is `y = +W/2`; the inner corner
//!   edge is the line `x = W/2, y = −W/2`. The mid-plane of both arms is `z = 0`. The arm lengths
//!   are measured from the corner region, as in the study's code (its release distance Dc is
//!   measured from the corner entrance `y = −W/2`).
//! * `shear` — the shear box ([`shear`]): periodic in y, walls at `z = ∓Lz/2` moving at
//!   `v = ∓U_w`, free-slip planes at `x = ∓Lx/2`, centred at the origin; undisturbed flow
//!   `v = γ̇ z`, `γ̇ = 2 U_w/Lz`, no flux hold.
//!
//! The ducts are symmetric about `z = 0`; [`upper_half`] keeps the half `z > 0` with a mirror
//! plane at `z = 0` (`geometry.mirror_z`), for half the fluid cost when the capsules are centred
//! on the mid-plane (their membranes stay whole; see [`crate::coupling`]).

pub mod profile;
pub mod shear;
pub mod walls;

pub use shear::{shear_geometry, shear_wall_speed};

use crate::fluid::grid::{Geometry, Row};

/// Duct width in units of a.
pub const W: f64 = 3.0;

/// Straight periodic duct with `n` cells across and length `len` (a whole number of radii).
pub fn duct_geometry(n: usize, len: f64) -> Geometry {
    let h = W / n as f64;
    let ny = (len / h).round() as usize;
    Geometry {
        h,
        nz: n,
        rows: vec![Row { x0: 0, x1: n as i32, outlet: false }; ny],
        periodic_y: true,
        inlet: false,
        origin: [-W / 2.0, 0.0, -W / 2.0],
        z_wall_velocity: [[0.0; 2]; 2],
        free_slip_x: false,
        mirror_z: false,
    }
}

/// L-shaped corner duct with `n` cells across, inlet arm `l_in` and outlet arm `l_out`.
pub fn corner_geometry(n: usize, l_in: f64, l_out: f64) -> Geometry {
    let h = W / n as f64;
    let n_in = (l_in / h).round() as usize;
    let n_out = (l_out / h).round() as i32;
    let mut rows = vec![Row { x0: 0, x1: n as i32, outlet: false }; n_in];
    rows.extend(std::iter::repeat_n(Row { x0: 0, x1: n as i32 + n_out, outlet: true }, n));
    Geometry {
        h,
        nz: n,
        rows,
        periodic_y: false,
        inlet: true,
        origin: [-W / 2.0, -W / 2.0 - l_in, -W / 2.0],
        z_wall_velocity: [[0.0; 2]; 2],
        free_slip_x: false,
        mirror_z: false,
    }
}

/// The upper half `z > 0` of a geometry symmetric about its mid-plane `z = 0` (the ducts), with
/// a mirror plane at `z = 0` ([`Geometry::mirror_z`]); `None` when `nz` is odd (the mid-plane
/// must be a face plane) or the geometry is not centred on `z = 0`.
pub fn upper_half(geo: &Geometry) -> Option<Geometry> {
    let centred = (geo.origin[2] + 0.5 * geo.nz as f64 * geo.h).abs() < 1e-9 * geo.h;
    if !geo.nz.is_multiple_of(2) || !centred || geo.mirror_z || geo.z_wall_velocity != [[0.0; 2]; 2] {
        return None;
    }
    let mut g = geo.clone();
    g.nz /= 2;
    g.origin[2] = 0.0;
    g.mirror_z = true;
    Some(g)
}
