//! Discrete operators of the MAC grid that couple variables: advection, divergence, gradient.
//!
//! * Advection, flux form: for each velocity component q on its own control volume,
//!   `N(q) = (1/h) Σ_faces T_f q_f`, with `T_f` the normal transport velocity at the control
//!   volume face (mean of the two nearest normal-velocity faces) and `q_f` the upwind-biased,
//!   van Leer-limited reconstruction `q_f = q_U + (q_U − q_UU)(q_D − q_U)/(q_D − q_UU)` when the
//!   two slopes agree, else `q_U` (second order where smooth, no new extrema, stable at any Re).
//!   Where the second upwind point is a boundary image the scheme falls back to first order.
//!   The z-wall images are those of the layouts (`q_ghost = 2 U_w − q_1` for the tangential
//!   velocity at a moving wall, see [`super::grid`]); the transport velocity through a wall is
//!   its normal velocity, 0, so the images only feed the limiter of the next face inward.
//! * Divergence at cell centres: `(u_{i+1} − u_i + v_{j+1} − v_j + w_{k+1} − w_k)/h`.
//! * Gradient at faces: `(p_hi − p_lo)/h`; on the outflow plane `p = 0`, so
//!   `∂p/∂x = −2 p_lo / h` there.

use super::grid::{for_each_unknown_column, Layout, Nb, Status, Var, NONE, XM, XP, YM, YP};
use rayon::prelude::*;

const PAR_MIN: usize = 16;

/// The four layouts of one grid level, in the order p, u, v, w.
pub struct Mac<'a> {
    pub p: &'a Layout,
    pub u: &'a Layout,
    pub v: &'a Layout,
    pub w: &'a Layout,
}

impl Mac<'_> {
    pub fn vel(&self, a: usize) -> &Layout {
        match a {
            0 => self.u,
            1 => self.v,
            _ => self.w,
        }
    }
}

/// Limited upwind value at a face given the upwind-upwind, upwind and downwind values.
#[inline(always)]
fn limited(uu: f64, u: f64, d: f64) -> f64 {
    let num = u - uu;
    let den = d - u;
    if num * den > 0.0 {
        u + num * den / (num + den)
    } else {
        u
    }
}

/// Face flux T·q_f for a face between q0 (low side) and q1 (high side).
#[inline(always)]
fn face_flux(t: f64, qm: Option<f64>, q0: f64, q1: f64, qp: Option<f64>) -> f64 {
    if t > 0.0 {
        t * limited(qm.unwrap_or(q0), q0, q1)
    } else {
        t * limited(qp.unwrap_or(q1), q1, q0)
    }
}

/// The five-point in-plane line of one column in direction pair (dm, dp), resolved once per
/// column: the neighbours one and two columns away on each side (the second is absent where
/// the first is a boundary image).
#[derive(Clone, Copy)]
struct Line {
    base: usize,
    m1: Nb,
    m2: Option<Nb>,
    p1: Nb,
    p2: Option<Nb>,
}

impl Line {
    #[inline(always)]
    fn new(l: &Layout, c: u32, dm: usize, dp: usize) -> Line {
        let (m1, cm1) = l.nb_recipe(c, dm);
        let (p1, cp1) = l.nb_recipe(c, dp);
        let m2 = (cm1 != NONE).then(|| l.nb_recipe(cm1, dm).0);
        let p2 = (cp1 != NONE).then(|| l.nb_recipe(cp1, dp).0);
        Line { base: l.base(c), m1, m2, p1, p2 }
    }

    /// Values of q at slot k: `[q_{−2}, q_{−1}, q_0, q_{+1}, q_{+2}]`.
    #[inline(always)]
    fn at(&self, x: &[f64], k: usize) -> [Option<f64>; 5] {
        let q0 = x[self.base + k];
        let qm1 = self.m1.get(x, k, q0);
        let qp1 = self.p1.get(x, k, q0);
        let qm2 = self.m2.map(|n| n.get(x, k, qm1));
        let qp2 = self.p2.map(|n| n.get(x, k, qp1));
        [qm2, Some(qm1), Some(q0), Some(qp1), qp2]
    }
}

/// Slot `kk` of a column in z, or its image beyond a wall or mirror plane (`None` where the
/// stencil has no value: beyond the image).
#[inline(always)]
fn zvalue(l: &Layout, x: &[f64], base: usize, kk: i64) -> Option<f64> {
    let n = l.nzv as i64;
    if kk >= 0 && kk < n {
        Some(x[base + kk as usize])
    } else if l.zmirror && kk < 0 {
        // mirror images below the symmetry plane: q(−k−1) = q(k), w(−k) = −w(k)
        if l.var == Var::W {
            (-kk < n).then(|| -x[base + (-kk) as usize])
        } else {
            (-kk - 1 < n).then(|| x[base + (-kk - 1) as usize])
        }
    } else if l.var != Var::W && kk == -1 {
        // image across the wall half a cell away (2 U_w − q_1 for a moving wall)
        Some(l.z_image(0, x[base]))
    } else if l.var != Var::W && kk == n {
        Some(l.z_image(1, x[base + (n - 1) as usize]))
    } else {
        None
    }
}

/// Flux `T q_f` through the z face between slots `kf − 1` and `kf` of a column (the face of
/// [`flux_diff`]'s z line, computed once and shared by the two slots it separates: the same
/// operands, so the same bits as two separate evaluations).
#[inline(always)]
fn z_face_flux(l: &Layout, x: &[f64], base: usize, kf: usize, t: f64) -> f64 {
    let kf = kf as i64;
    let lo = zvalue(l, x, base, kf - 1).unwrap_or(0.0);
    let hi = zvalue(l, x, base, kf).unwrap_or(0.0);
    face_flux(t, zvalue(l, x, base, kf - 2), lo, hi, zvalue(l, x, base, kf + 1))
}

/// Flux difference along one direction from a five-point line and the two transport velocities.
#[inline(always)]
fn flux_diff(q: &[Option<f64>; 5], t_lo: f64, t_hi: f64) -> f64 {
    let q0 = q[2].unwrap_or(0.0);
    let qm = q[1].unwrap_or(0.0);
    let qp = q[3].unwrap_or(0.0);
    face_flux(t_hi, q[1], q0, qp, q[4]) - face_flux(t_lo, q[0], qm, q0, q[3])
}

/// `out_a = N(u_a)` on the unknown slots of each velocity component `a`.
pub fn advection(m: &Mac, vel: &[Vec<f64>; 3], out: &mut [Vec<f64>; 3]) {
    let [ou, ov, ow] = out;
    advect_component(m, vel, 0, ou);
    advect_component(m, vel, 1, ov);
    advect_component(m, vel, 2, ow);
}

fn advect_component(m: &Mac, vel: &[Vec<f64>; 3], a: usize, out: &mut [f64]) {
    let l = m.vel(a);
    let x = &vel[a];
    let (u, v, w) = (&vel[0], &vel[1], &vel[2]);
    for_each_unknown_column(l, out, |c, col, o| {
        let base = l.base(c);
        let (i, j) = (col.i, col.j);
        let (k0, k1) = l.k_range();
        let (line_x, line_y) = (Line::new(l, c, XM, XP), Line::new(l, c, YM, YP));
        match a {
            0 => {
                // u at x-face (i, j): cells (i-1, j) and (i, j)
                let vs = [m.v.base_at(i - 1, j), m.v.base_at(i, j)];
                let vn = [m.v.base_at(i - 1, j + 1), m.v.base_at(i, j + 1)];
                let wc = [m.w.base_at(i - 1, j), m.w.base_at(i, j)];
                let tz = |k: usize| 0.5 * (w[wc[0] + k] + w[wc[1] + k]);
                let mut f_lo = z_face_flux(l, x, base, k0, tz(k0));
                for k in k0..k1 {
                    let lx = line_x.at(x, k);
                    let q0 = x[base + k];
                    let te = 0.5 * (q0 + lx[3].unwrap_or(0.0));
                    let tw = 0.5 * (q0 + lx[1].unwrap_or(0.0));
                    let tn = 0.5 * (v[vn[0] + k] + v[vn[1] + k]);
                    let ts = 0.5 * (v[vs[0] + k] + v[vs[1] + k]);
                    let f_hi = z_face_flux(l, x, base, k + 1, tz(k + 1));
                    o[k] = flux_diff(&lx, tw, te) + flux_diff(&line_y.at(x, k), ts, tn) + (f_hi - f_lo);
                    f_lo = f_hi;
                }
            }
            1 => {
                // v at y-face (i, j): cells (i, j-1) and (i, j)
                let uw = [m.u.base_at(i, j - 1), m.u.base_at(i, j)];
                let ue = [m.u.base_at(i + 1, j - 1), m.u.base_at(i + 1, j)];
                let wc = [m.w.base_at(i, j - 1), m.w.base_at(i, j)];
                let tz = |k: usize| 0.5 * (w[wc[0] + k] + w[wc[1] + k]);
                let mut f_lo = z_face_flux(l, x, base, k0, tz(k0));
                for k in k0..k1 {
                    let ly = line_y.at(x, k);
                    let q0 = x[base + k];
                    let tn = 0.5 * (q0 + ly[3].unwrap_or(0.0));
                    let ts = 0.5 * (q0 + ly[1].unwrap_or(0.0));
                    let te = 0.5 * (u[ue[0] + k] + u[ue[1] + k]);
                    let tw = 0.5 * (u[uw[0] + k] + u[uw[1] + k]);
                    let f_hi = z_face_flux(l, x, base, k + 1, tz(k + 1));
                    o[k] = flux_diff(&line_x.at(x, k), tw, te) + flux_diff(&ly, ts, tn) + (f_hi - f_lo);
                    f_lo = f_hi;
                }
            }
            _ => {
                // w at z-face k of cell column (i, j): cells k-1 and k
                let uw = m.u.base_at(i, j);
                let ue = m.u.base_at(i + 1, j);
                let vs = m.v.base_at(i, j);
                let vn = m.v.base_at(i, j + 1);
                // transport through the cell face between slots k−1 and k: the cell's mean w
                // (the slot's own value on the wall side, as the five-point line gave it)
                let tz = |k: usize| 0.5 * (x[base + k] + zvalue(l, x, base, k as i64 - 1).unwrap_or(0.0));
                let mut f_lo = z_face_flux(l, x, base, k0, tz(k0));
                for k in k0..k1 {
                    let te = 0.5 * (u[ue + k - 1] + u[ue + k]);
                    let tw = 0.5 * (u[uw + k - 1] + u[uw + k]);
                    let tn = 0.5 * (v[vn + k - 1] + v[vn + k]);
                    let ts = 0.5 * (v[vs + k - 1] + v[vs + k]);
                    let f_hi = z_face_flux(l, x, base, k + 1, tz(k + 1));
                    o[k] = flux_diff(&line_x.at(x, k), tw, te) + flux_diff(&line_y.at(x, k), ts, tn) + (f_hi - f_lo);
                    f_lo = f_hi;
                }
            }
        }
        let ihh = 1.0 / m.h();
        for v in o[k0..k1].iter_mut() {
            *v *= ihh;
        }
    });
}

impl Mac<'_> {
    /// Grid spacing, read from the layouts' owner (stored on p's layout).
    pub fn h(&self) -> f64 {
        self.p.h
    }
}

/// `div[p-slot] = div u` at every solved cell (every cell, without a window; the slots of
/// held cells are left alone); returns max |div u| over them.
pub fn divergence(m: &Mac, vel: &[Vec<f64>; 3], div: &mut [f64]) -> f64 {
    let l = m.p;
    let nz = l.nzv;
    let ih = 1.0 / m.h();
    let (u, v, w) = (&vel[0], &vel[1], &vel[2]);
    div[nz..]
        .par_chunks_mut(nz)
        .zip(l.columns.par_iter())
        .enumerate()
        .with_min_len(PAR_MIN)
        .map(|(c, (o, col))| {
            if col.status != Status::Unknown {
                return 0.0;
            }
            let (i, j) = (col.i, col.j);
            let (ul, uh) = (m.u.base_at(i, j), m.u.base_at(i + 1, j));
            let (vl, vh) = (m.v.base_at(i, j), m.v.base_at(i, j + 1));
            let wb = m.w.base(c as u32);
            let mut mx = 0.0f64;
            for k in 0..nz {
                let d = (u[uh + k] - u[ul + k] + v[vh + k] - v[vl + k] + w[wb + k + 1] - w[wb + k]) * ih;
                o[k] = d;
                mx = mx.max(d.abs());
            }
            mx
        })
        .reduce(|| 0.0, f64::max)
}

/// `vel_a += s · ∂p/∂x_a` on the unknown faces (and, if `outlet`, on the outflow faces with the
/// p = 0 condition there).
pub fn add_gradient(m: &Mac, p: &[f64], s: f64, vel: &mut [Vec<f64>; 3], outlet: bool) {
    let ih = s / m.h();
    let pl = m.p;
    let [u, v, w] = vel;
    let nz = pl.nzv;
    // u: cells (i-1, j) and (i, j)
    let lu = m.u;
    u[lu.nzv..].par_chunks_mut(lu.nzv).zip(lu.columns.par_iter()).with_min_len(PAR_MIN).for_each(|(o, col)| {
        let lo = pl.base_at(col.i - 1, col.j);
        match col.status {
            Status::Unknown => {
                let hi = pl.base_at(col.i, col.j);
                for k in 0..nz {
                    o[k] += ih * (p[hi + k] - p[lo + k]);
                }
            }
            Status::Outlet if outlet => {
                for k in 0..nz {
                    o[k] += ih * (-2.0 * p[lo + k]);
                }
            }
            _ => {}
        }
    });
    let lv = m.v;
    v[lv.nzv..].par_chunks_mut(lv.nzv).zip(lv.columns.par_iter()).with_min_len(PAR_MIN).for_each(|(o, col)| {
        if col.status != Status::Unknown {
            return;
        }
        let lo = pl.base_at(col.i, col.j - 1);
        let hi = pl.base_at(col.i, col.j);
        for k in 0..nz {
            o[k] += ih * (p[hi + k] - p[lo + k]);
        }
    });
    let lw = m.w;
    w[lw.nzv..].par_chunks_mut(lw.nzv).zip(lw.columns.par_iter()).enumerate().with_min_len(PAR_MIN).for_each(
        |(c, (o, col))| {
            if col.status != Status::Unknown {
                return;
            }
            let b = pl.base(c as u32);
            for k in 1..nz {
                o[k] += ih * (p[b + k] - p[b + k - 1]);
            }
        },
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fluid::grid::Layout;
    use crate::fluid::multigrid::tests::{boundary_zoo, pseudo_random};

    /// Line of values in z for a column of q (with wall images).
    #[inline(always)]
    fn zline(l: &Layout, x: &[f64], base: usize, k: usize) -> [Option<f64>; 5] {
        let k = k as i64;
        let q0 = x[base + k as usize];
        [
            zvalue(l, x, base, k - 2),
            zvalue(l, x, base, k - 1),
            Some(q0),
            zvalue(l, x, base, k + 1),
            zvalue(l, x, base, k + 2),
        ]
    }

    fn reference_component(m: &Mac, vel: &[Vec<f64>; 3], a: usize, out: &mut [f64]) {
        let l = m.vel(a);
        let x = &vel[a];
        let (u, v, w) = (&vel[0], &vel[1], &vel[2]);
        for_each_unknown_column(l, out, |c, col, o| {
            let base = l.base(c);
            let (i, j) = (col.i, col.j);
            let (k0, k1) = l.k_range();
            let (line_x, line_y) = (Line::new(l, c, XM, XP), Line::new(l, c, YM, YP));
            match a {
                0 => {
                    // u at x-face (i, j): cells (i-1, j) and (i, j)
                    let vs = [m.v.base_at(i - 1, j), m.v.base_at(i, j)];
                    let vn = [m.v.base_at(i - 1, j + 1), m.v.base_at(i, j + 1)];
                    let wc = [m.w.base_at(i - 1, j), m.w.base_at(i, j)];
                    for k in k0..k1 {
                        let lx = line_x.at(x, k);
                        let q0 = x[base + k];
                        let te = 0.5 * (q0 + lx[3].unwrap_or(0.0));
                        let tw = 0.5 * (q0 + lx[1].unwrap_or(0.0));
                        let tn = 0.5 * (v[vn[0] + k] + v[vn[1] + k]);
                        let ts = 0.5 * (v[vs[0] + k] + v[vs[1] + k]);
                        let tt = 0.5 * (w[wc[0] + k + 1] + w[wc[1] + k + 1]);
                        let tb = 0.5 * (w[wc[0] + k] + w[wc[1] + k]);
                        o[k] = flux_diff(&lx, tw, te)
                            + flux_diff(&line_y.at(x, k), ts, tn)
                            + flux_diff(&zline(l, x, base, k), tb, tt);
                    }
                }
                1 => {
                    // v at y-face (i, j): cells (i, j-1) and (i, j)
                    let uw = [m.u.base_at(i, j - 1), m.u.base_at(i, j)];
                    let ue = [m.u.base_at(i + 1, j - 1), m.u.base_at(i + 1, j)];
                    let wc = [m.w.base_at(i, j - 1), m.w.base_at(i, j)];
                    for k in k0..k1 {
                        let ly = line_y.at(x, k);
                        let q0 = x[base + k];
                        let tn = 0.5 * (q0 + ly[3].unwrap_or(0.0));
                        let ts = 0.5 * (q0 + ly[1].unwrap_or(0.0));
                        let te = 0.5 * (u[ue[0] + k] + u[ue[1] + k]);
                        let tw = 0.5 * (u[uw[0] + k] + u[uw[1] + k]);
                        let tt = 0.5 * (w[wc[0] + k + 1] + w[wc[1] + k + 1]);
                        let tb = 0.5 * (w[wc[0] + k] + w[wc[1] + k]);
                        o[k] = flux_diff(&line_x.at(x, k), tw, te)
                            + flux_diff(&ly, ts, tn)
                            + flux_diff(&zline(l, x, base, k), tb, tt);
                    }
                }
                _ => {
                    // w at z-face k of cell column (i, j): cells k-1 and k
                    let uw = m.u.base_at(i, j);
                    let ue = m.u.base_at(i + 1, j);
                    let vs = m.v.base_at(i, j);
                    let vn = m.v.base_at(i, j + 1);
                    for k in k0..k1 {
                        let lz = zline(l, x, base, k);
                        let q0 = x[base + k];
                        let tt = 0.5 * (q0 + lz[3].unwrap_or(0.0));
                        let tb = 0.5 * (q0 + lz[1].unwrap_or(0.0));
                        let te = 0.5 * (u[ue + k - 1] + u[ue + k]);
                        let tw = 0.5 * (u[uw + k - 1] + u[uw + k]);
                        let tn = 0.5 * (v[vn + k - 1] + v[vn + k]);
                        let ts = 0.5 * (v[vs + k - 1] + v[vs + k]);
                        o[k] = flux_diff(&line_x.at(x, k), tw, te)
                            + flux_diff(&line_y.at(x, k), ts, tn)
                            + flux_diff(&lz, tb, tt);
                    }
                }
            }
            let ihh = 1.0 / m.h();
            for v in o[k0..k1].iter_mut() {
                *v *= ihh;
            }
        });
    }

    /// The advection shares each z face's flux between the two slots it separates; on every
    /// boundary kind of the multigrid's zoo and on the corner with its mirror plane it gives
    /// the two-evaluation reference's values bit for bit.
    #[test]
    fn shared_z_fluxes_match_the_reference_bit_for_bit() {
        let mut geos: Vec<_> = boundary_zoo().into_iter().map(|(g, _)| g).collect();
        let corner = crate::scene::corner_geometry(12, 2.0, 2.0);
        geos.push(crate::scene::upper_half(&corner).expect("half grid"));
        geos.push(corner);
        for (n, g) in geos.iter().enumerate() {
            let ls: Vec<Layout> =
                [Var::P, Var::U, Var::V, Var::W].iter().map(|&v| Layout::build(g, v, true).expect("layout")).collect();
            let m = Mac { p: &ls[0], u: &ls[1], v: &ls[2], w: &ls[3] };
            let vel = [1, 2, 3].map(|a| {
                let mut x = pseudo_random(ls[a].len(), a as u64 + 10 * n as u64);
                x[..ls[a].nzv].iter_mut().for_each(|v| *v = 0.0); // the zero column
                x
            });
            let mut fast = [1, 2, 3].map(|a| vec![0.0; ls[a].len()]);
            let mut slow = fast.clone();
            advection(&m, &vel, &mut fast);
            for (a, out) in slow.iter_mut().enumerate() {
                reference_component(&m, &vel, a, out);
            }
            for a in 0..3 {
                let same = fast[a].iter().zip(&slow[a]).all(|(x, y)| x.to_bits() == y.to_bits());
                assert!(same, "geometry {n} component {a}: shared z fluxes differ from the reference");
            }
            assert!(fast.iter().flatten().any(|v| *v != 0.0), "geometry {n}: nothing computed");
        }
    }
}
