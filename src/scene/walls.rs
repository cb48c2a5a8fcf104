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
        // z walls (a mirror plane is not one)
        for z in [z0, z1].into_iter().skip(usize::from(geo.mirror_z)) {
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

/// Rows searched on each side of a point by [`wall_distance`].
pub const WALL_SEARCH_CELLS: i32 = 16;

/// Distance (a) from a point inside the fluid to the nearest no-slip wall of `geo`: the z walls
/// and the solid parts of the rows (the x ends of each row, the rows beyond a closed y end).
/// Open boundaries — the inflow plane, the outflow ends of rows, periodic ends, free-slip x
/// planes, a mirror z plane (whose image wall below it counts) — are not walls. Exact whenever the nearest wall lies within [`WALL_SEARCH_CELLS`]
/// rows (always in the ducts: the z walls and the point's own row are at most W/2 away).
pub fn wall_distance(geo: &Geometry, p: [f64; 3]) -> f64 {
    let h = geo.h;
    let [ox, oy, oz] = geo.origin;
    let (z0, z1) = (oz, oz + geo.nz as f64 * h);
    // on a half grid the low wall is the mirror image of the high one
    let z0 = if geo.mirror_z { 2.0 * oz - z1 } else { z0 };
    let mut best = (p[2] - z0).min(z1 - p[2]);
    if geo.free_slip_x {
        // the shear box: periodic in y, free-slip in x — only the z walls are walls
        return best.max(0.0);
    }
    let jp = ((p[1] - oy) / h).floor() as i32;
    for j in (jp - WALL_SEARCH_CELLS)..=(jp + WALL_SEARCH_CELLS) {
        let (y_lo, y_hi) = (oy + j as f64 * h, oy + (j + 1) as f64 * h);
        let dy = (y_lo - p[1]).max(p[1] - y_hi).max(0.0);
        if dy >= best {
            continue;
        }
        let row = match geo.wrap_row(j) {
            Some(jj) => Some(geo.rows[jj as usize]),
            // below the first row: the inflow plane (open) or a closing wall
            None if j < 0 && geo.inlet => continue,
            None => None,
        };
        let dx = match row {
            // a whole solid row: the distance in y alone
            None => 0.0,
            Some(r) => {
                let lo = p[0] - (ox + r.x0 as f64 * h);
                let hi = if r.outlet { f64::INFINITY } else { ox + r.x1 as f64 * h - p[0] };
                lo.min(hi).max(0.0)
            }
        };
        best = best.min((dx * dx + dy * dy).sqrt());
    }
    best.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{corner_geometry, duct_geometry};

    #[test]
    fn wall_distance_in_duct_and_corner() {
        let duct = duct_geometry(24, 8.0);
        // on the axis: half the width to all four walls
        assert!((wall_distance(&duct, [0.0, 3.0, 0.0]) - 1.5).abs() < 1e-12);
        assert!((wall_distance(&duct, [1.0, 0.01, -0.2]) - 0.5).abs() < 1e-12);
        // across the periodic seam nothing changes
        assert!((wall_distance(&duct, [0.0, 7.99, 1.2]) - 0.3).abs() < 1e-12);
        let c = corner_geometry(24, 12.0, 12.0);
        // primary arm far from the corner: side walls
        assert!((wall_distance(&c, [0.7, -8.0, 0.0]) - 0.8).abs() < 1e-12);
        // near the inlet plane: open, still the side walls
        assert!((wall_distance(&c, [0.0, -13.4, 0.0]) - 1.5).abs() < 1e-12);
        // in the corner square, near the outer wall y = W/2
        assert!((wall_distance(&c, [0.0, 1.2, 0.0]) - 0.3).abs() < 1e-12);
        // near the inner corner edge (W/2, −W/2): the Euclidean distance to the edge
        let e = wall_distance(&c, [1.2, -1.1, 0.0]);
        assert!((e - (0.3f64 * 0.3 + 0.4 * 0.4).sqrt()).abs() < 1e-12, "{e}");
        // secondary arm near the outlet: open end, side walls only
        assert!((wall_distance(&c, [13.4, 0.5, 0.0]) - 1.0).abs() < 1e-12);
        // the centre of the corner square: 1.5 to the outer walls and the z walls
        assert!((wall_distance(&c, [0.0, 0.0, 0.0]) - 1.5).abs() < 1e-12);
    }
}
