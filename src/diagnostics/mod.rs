//! Pure functions of the state → numbers and arrays (no I/O).

use crate::fluid::grid::{Geometry, Status, Var};
use crate::fluid::{outlet_flux, section_flux, Fluid};
use rayon::prelude::*;

/// Per-capsule scalars of one output step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CapsuleScalars {
    pub id: usize,
    pub centroid: [f64; 3],
    /// Mean node velocity.
    pub velocity: [f64; 3],
    pub speed: f64,
    pub area: f64,
    /// Reduced area A = area / (4π a²) (SPEC.md), 1 for the initial sphere.
    pub reduced_area: f64,
    pub volume: f64,
    /// (V − V0)/V0.
    pub volume_drift: f64,
    pub sigma2_max: f64,
    /// Area-weighted mean of σ2 over the triangles (the surface mean).
    pub sigma2_mean: f64,
    /// Plain mean of σ2 over the triangles (each triangle counts once).
    pub sigma2_mean_tri: f64,
    /// Taylor deformation in the y–z (shear) plane.
    pub taylor_d: f64,
    /// Semi-axes of the equivalent ellipsoid, descending.
    pub axes: [f64; 3],
    /// Nodes whose kernel crosses a wall.
    pub near_wall: usize,
    /// Smallest triangle angle (degrees): mesh quality.
    pub min_angle: f64,
    /// Smallest triangle angle (degrees) with the neighbourhood's least-squares stretch removed:
    /// the mesh's own distortion, which the material stretch does not close.
    pub min_angle_unstretched: f64,
    /// Smallest node-to-wall distance in grid cells (filled by the simulation, which knows the
    /// walls; the kernel reaches 2 cells).
    pub wall_distance: f64,
    /// Cumulative volume added by the optional correction, relative to V0 (0 when off); the
    /// uncorrected drift is `volume_drift − volume_correction`.
    pub volume_correction: f64,
}

/// How far apart two membranes may be for their gap to be sought (a): half a radius, 8 cells at
/// 32 cells per diameter (the interpolation kernel reaches 2 cells). Farther apart, the two
/// membranes do not interact through the grid, and no gap is reported.
pub const MEMBRANE_GAP_REACH: f64 = 0.5;

/// Scalars of a pair of capsules released one after the other (ids `i` and `i + 1`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairScalars {
    /// The leading capsule's id.
    pub i: usize,
    /// Interspacing d = |xc_i − xc_(i+1)| / 2 − 1 (SPEC.md), from the centroids.
    pub d: f64,
    /// Membrane gap (a): the smallest signed distance between the two membranes, negative when
    /// they overlap ([`crate::membrane::proximity`]); `None` while it exceeds
    /// [`MEMBRANE_GAP_REACH`].
    pub gap: Option<f64>,
}

/// Scalar diagnostics of the flow after a step.
#[derive(Clone, Copy, Debug, Default)]
pub struct FluidScalars {
    /// Flux through the inlet plane (corner) or through section y = 0 (duct), in U0 a².
    pub flow_rate_in: f64,
    /// Flux through the outlet plane (corner) or through the mid-length section (duct).
    pub flow_rate_out: f64,
    /// Largest speed at cell centres, in U0.
    pub max_speed: f64,
    /// max |∇·u| after the projection (the Poisson residual), in U0/a.
    pub max_divergence: f64,
    /// `½ Σ_faces u_f² h³`, in ρ U0² a³.
    pub kinetic_energy: f64,
    /// max |u^{n+1} − u^n| / Δt, in U0²/a (0 on a steady state).
    pub rate_of_change: f64,
    pub dt: f64,
    pub pressure_cycles: f64,
    pub pressure_residual: f64,
    /// Sum of the three components' V-cycles.
    pub viscous_cycles: f64,
    /// Largest final residual of the three viscous solves divided by the operator's diagonal
    /// `α + 6/h²`: the velocity error estimate the solves stop on, in U0.
    pub viscous_residual: f64,
    /// Which limit set Δt ([`crate::sim::DtLimit::code`]); filled in by the time loop.
    pub dt_limit: f64,
    /// Driving pressure gradient of the periodic duct (0 for the corner), in μU0/a².
    pub drive_gradient: f64,
}

/// Compute the scalar diagnostics of the current state.
pub fn fluid_scalars(f: &Fluid) -> FluidScalars {
    let geo = &f.geo;
    let (qin, qout) = if geo.periodic_y {
        let lv = f.layout(Var::V);
        (section_flux(geo, lv, &f.vel[1], 0).0, section_flux(geo, lv, &f.vel[1], geo.ny() as i32 / 2).0)
    } else {
        (inlet_flux(f), outlet_flux(geo, f.layout(Var::U), &f.vel[0]))
    };
    let h3 = geo.h.powi(3);
    let ke = 0.5 * h3 * f.vel.iter().map(|v| deterministic_sum_sq(v)).sum::<f64>();
    let st = &f.last;
    FluidScalars {
        flow_rate_in: qin,
        flow_rate_out: qout,
        max_speed: max_speed(f),
        max_divergence: st.pressure.residual,
        kinetic_energy: ke,
        rate_of_change: f.rate_of_change(),
        dt: st.dt,
        dt_limit: 0.0,
        pressure_cycles: st.pressure.cycles as f64,
        pressure_residual: st.pressure.residual,
        viscous_cycles: st.visc.iter().map(|s| s.cycles as f64).sum(),
        viscous_residual: st.visc.iter().map(|s| s.residual).fold(0.0, f64::max) / f.viscous_diagonal(st.alpha),
        drive_gradient: f.drive,
    }
}

/// Σ x², in parallel over fixed chunks whose partial sums are added in order (reproducible
/// bit for bit, unlike a work-stealing reduction).
fn deterministic_sum_sq(v: &[f64]) -> f64 {
    let parts: Vec<f64> = v.par_chunks(8192).map(|c| c.iter().map(|x| x * x).sum::<f64>()).collect();
    parts.iter().sum()
}

/// Flux through the inflow plane (the fixed v faces of row 0).
pub fn inlet_flux(f: &Fluid) -> f64 {
    let l = f.layout(Var::V);
    let h2 = f.geo.h * f.geo.h;
    l.columns
        .iter()
        .enumerate()
        .filter(|(_, c)| c.j == 0 && c.status == Status::Fixed)
        .map(|(c, _)| f.vel[1][l.base(c as u32)..l.base(c as u32) + l.nzv].iter().sum::<f64>() * h2)
        .sum()
}

/// Cell-centred velocity of cell column `c` at layer k.
fn cell_velocity(f: &Fluid, c: u32, k: usize) -> [f64; 3] {
    let (lp, lu, lv, lw) = (f.layout(Var::P), f.layout(Var::U), f.layout(Var::V), f.layout(Var::W));
    let col = &lp.columns[c as usize];
    let (i, j) = (col.i, col.j);
    let u = 0.5 * (f.vel[0][lu.base_at(i, j) + k] + f.vel[0][lu.base_at(i + 1, j) + k]);
    let v = 0.5 * (f.vel[1][lv.base_at(i, j) + k] + f.vel[1][lv.base_at(i, j + 1) + k]);
    let wb = lw.base(c);
    let w = 0.5 * (f.vel[2][wb + k] + f.vel[2][wb + k + 1]);
    [u, v, w]
}

/// Largest speed at cell centres (NaN if any velocity is NaN).
pub fn max_speed(f: &Fluid) -> f64 {
    let lp = f.layout(Var::P);
    (0..lp.columns.len() as u32)
        .into_par_iter()
        .with_min_len(64)
        .map(|c| {
            (0..lp.nzv).fold(0.0f64, |m, k| {
                let [u, v, w] = cell_velocity(f, c, k);
                let s = (u * u + v * v + w * w).sqrt();
                if s.is_nan() || m.is_nan() {
                    f64::NAN
                } else {
                    m.max(s)
                }
            })
        })
        .reduce(|| 0.0, |a, b| if a.is_nan() || b.is_nan() { f64::NAN } else { a.max(b) })
}

/// Size of the mid-plane image: (width = x cells, height = y cells).
pub fn slice_size(geo: &Geometry) -> (usize, usize) {
    let (x0, x1) = geo.x_extent();
    ((x1 - x0) as usize, geo.ny())
}

/// Which mid-plane fields to assemble (nothing else is computed).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SliceFields {
    pub speed: bool,
    /// In-plane velocity (u, v), for arrows.
    pub velocity: bool,
    pub pressure: bool,
    pub vorticity: bool,
}

impl SliceFields {
    pub fn any(&self) -> bool {
        self.speed || self.velocity || self.pressure || self.vorticity
    }
}

/// Fields on the mid-plane z = 0, one value per cell column (x, y) at the cell centre, stored
/// row by row with +y up (image row 0 = the highest y, column 0 = the lowest x); NaN outside the
/// fluid. Fields that were not asked for are empty.
///
/// z = 0 is a face plane (nz even): u, v and p are averaged over the two cells that share it,
/// w is read on it (on a half grid with a mirror plane, z = 0 is its low boundary: the first
/// cell's u, v, p, and w = 0). The vorticity is ω_z = ∂v/∂x − ∂u/∂y of those cell-centre
/// values, by central differences where both neighbours are fluid, one-sided next to a wall
/// (first order there), NaN in a cell without fluid neighbours in x or y.
#[derive(Clone, Debug, Default)]
pub struct MidPlane {
    pub fields: SliceFields,
    pub width: usize,
    pub height: usize,
    /// Position (x, y) of the image's low-x, low-y corner, a.
    pub corner: [f64; 2],
    /// Pixel size = grid spacing, a.
    pub h: f64,
    /// |u| in U0.
    pub speed: Vec<f32>,
    /// In-plane velocity components, U0.
    pub u: Vec<f32>,
    pub v: Vec<f32>,
    /// Pressure, μU0/a.
    pub pressure: Vec<f32>,
    /// ω_z, U0/a.
    pub vorticity: Vec<f32>,
}

impl MidPlane {
    /// Buffers for `fields` on this grid (allocated once).
    pub fn new(geo: &Geometry, fields: SliceFields) -> MidPlane {
        let (width, height) = slice_size(geo);
        let n = width * height;
        let buf = |on: bool| if on { vec![f32::NAN; n] } else { Vec::new() };
        let (x0, _) = geo.x_extent();
        MidPlane {
            fields,
            width,
            height,
            corner: [geo.origin[0] + x0 as f64 * geo.h, geo.origin[1]],
            h: geo.h,
            speed: buf(fields.speed),
            u: buf(fields.velocity || fields.vorticity),
            v: buf(fields.velocity || fields.vorticity),
            pressure: buf(fields.pressure),
            vorticity: buf(fields.vorticity),
        }
    }

    /// Image index of cell column (i, j), if inside the image.
    fn pixel(&self, x0: i32, i: i32, j: i32) -> Option<usize> {
        let px = usize::try_from(i - x0).ok().filter(|&p| p < self.width)?;
        let row = self.height.checked_sub(1 + usize::try_from(j).ok()?)?;
        Some(row * self.width + px)
    }

    /// Assemble the requested fields from the current state.
    pub fn update(&mut self, f: &Fluid) {
        let geo = &f.geo;
        let (x0, _) = geo.x_extent();
        let lp = f.layout(Var::P);
        for b in [&mut self.speed, &mut self.u, &mut self.v, &mut self.pressure, &mut self.vorticity] {
            b.iter_mut().for_each(|v| *v = f32::NAN);
        }
        // the two cells on either side of z = 0: on a half grid, the first cell and its image
        let (k0, k1) = if geo.mirror_z { (0, 0) } else { (geo.nz / 2 - 1, geo.nz / 2) };
        for (c, col) in lp.columns.iter().enumerate() {
            let Some(idx) = self.pixel(x0, col.i, col.j) else { continue };
            let a = cell_velocity(f, c as u32, k0);
            let b = cell_velocity(f, c as u32, k1);
            let (u, v) = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]));
            if self.fields.speed {
                let ww = f.vel[2][f.layout(Var::W).base(c as u32) + k1];
                self.speed[idx] = (u * u + v * v + ww * ww).sqrt() as f32;
            }
            if !self.u.is_empty() {
                self.u[idx] = u as f32;
                self.v[idx] = v as f32;
            }
            if self.fields.pressure {
                let base = lp.base(c as u32);
                self.pressure[idx] = (0.5 * (f.p[base + k0] + f.p[base + k1])) as f32;
            }
        }
        if self.fields.vorticity {
            self.assemble_vorticity();
        }
    }

    fn assemble_vorticity(&mut self) {
        let (w, hgt, h) = (self.width, self.height, self.h as f32);
        // derivative along one image axis at pixel idx: neighbours at idx ∓ stride (NaN = no fluid)
        let d = |f: &[f32], idx: usize, lo: Option<usize>, hi: Option<usize>| -> f32 {
            let at = |k: Option<usize>| k.map(|k| f[k]).filter(|v| !v.is_nan());
            match (at(lo), at(hi)) {
                (Some(a), Some(b)) => (b - a) / (2.0 * h),
                (None, Some(b)) => (b - f[idx]) / h,
                (Some(a), None) => (f[idx] - a) / h,
                (None, None) => f32::NAN,
            }
        };
        for row in 0..hgt {
            for px in 0..w {
                let idx = row * w + px;
                if self.u[idx].is_nan() {
                    continue;
                }
                let left = px.checked_sub(1).map(|p| row * w + p);
                let right = (px + 1 < w).then(|| idx + 1);
                // row 0 is the highest y: +y is the row above
                let up = row.checked_sub(1).map(|r| r * w + px);
                let down = (row + 1 < hgt).then(|| idx + w);
                let dvdx = d(&self.v, idx, left, right);
                let dudy = d(&self.u, idx, down, up);
                self.vorticity[idx] = dvdx - dudy;
            }
        }
    }
}
