//! Wall surfaces of a fluid geometry, as quads (for display).

use crate::fluid::grid::Geometry;

/// A rectangle given by its four corners (counter-clockwise seen from the fluid side is not
/// guaranteed; meshes are rendered double-sided).
pub type Quad = [[f64; 3]; 4];

/// All wall rectangles of `geo`: side walls in x and y, and the two z walls (moving or not),
/// with runs of equal rows merged. Inflow, outflow and periodic ends are open, and so are
/// free-slip x planes (symmetry planes, not walls).
pub fn wall_quads(geo: &Geometry) -> Vec<Quad> {
    let h = geo.h;
    let [ox, oy, oz] = geo.origin;
    let (z0, z1) = (oz, oz + geo.nz as f64 * h);
    let x = |i: i32| ox + i as f64 * h;
    let y = |j: usize| oy + j as f64 * h;
    let mut q = Vec::new();
    let ny = geo.ny();
    // runs of rows with identical ranges
    let mut runs: Vec<(usize, usize)> = Vec::new();
    let mut start = 0;
    for j in 1..=ny {
        if j == ny || geo.rows[j] != geo.rows[start] {
            runs.push((start, j));
            start = j;
        }
    }
    for &(a, b) in &runs {
        let r = geo.rows[a];
        // x walls
        if !geo.free_slip_x {
            q.push([[x(r.x0), y(a), z0], [x(r.x0), y(b), z0], [x(r.x0), y(b), z1], [x(r.x0), y(a), z1]]);
        }
        if !r.outlet && !geo.free_slip_x {
            q.push([[x(r.x1), y(a), z0], [x(r.x1), y(b), z0], [x(r.x1), y(b), z1], [x(r.x1), y(a), z1]]);
        }
        // z walls
        for z in [z0, z1] {
            q.push([[x(r.x0), y(a), z], [x(r.x1), y(a), z], [x(r.x1), y(b), z], [x(r.x0), y(b), z]]);
        }
    }
    // y walls: where the fluid ranges of consecutive rows differ, and at the ends
    for j in 0..=ny {
        let below = if j > 0 { Some(geo.rows[j - 1]) } else { None };
        let above = if j < ny { Some(geo.rows[j]) } else { None };
        let open_end = geo.periodic_y || (j == 0 && geo.inlet);
        let segs: Vec<(i32, i32)> = match (below, above) {
            (None, Some(r)) | (Some(r), None) if !open_end => vec![(r.x0, r.x1)],
            (Some(b), Some(a)) => {
                let mut s = Vec::new();
                let (lo, hi) = (b.x0.min(a.x0), b.x1.max(a.x1));
                let mut i = lo;
                while i < hi {
                    let in_b = i >= b.x0 && i < b.x1;
                    let in_a = i >= a.x0 && i < a.x1;
                    if in_a != in_b {
                        let s0 = i;
                        while i < hi && ((i >= b.x0 && i < b.x1) != (i >= a.x0 && i < a.x1)) {
                            i += 1;
                        }
                        s.push((s0, i));
                    } else {
                        i += 1;
                    }
                }
                s
            }
            _ => vec![],
        };
        for (a, b) in segs {
            q.push([[x(a), y(j), z0], [x(b), y(j), z0], [x(b), y(j), z1], [x(a), y(j), z1]]);
        }
    }
    q
}
