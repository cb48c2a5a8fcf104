//! Fluid-only storage of an extruded, axis-aligned domain, and the per-variable column tables.
//!
//! # Geometry
//! The domain is a union of *rows*: row `j` (cell index along y) holds the cells
//! `x0(j) ≤ i < x1(j)`, and every (i, j) column holds the full `nz` cells in z. A straight duct
//! along y is one x-range repeated; the L-shaped corner is the primary arm's rows
//! (`0 ≤ i < N`) followed by the corner rows that run on into the secondary arm
//! (`0 ≤ i < N + M`). Only fluid cells are stored — never the L's bounding box. Walls lie exactly
//! on cell faces.
//!
//! # Variables on the MAC grid
//! `p` at cell centres, `u` on x-faces, `v` on y-faces, `w` on z-faces. Each variable is stored
//! column by column (contiguous in z). A face is indexed by the cell on its *high* side (face `i`
//! lies between cells `i-1` and `i`), and boundary faces are stored too, as `Fixed` slots (wall:
//! 0, inlet: the imposed profile) or `Outlet` slots (normal velocity on the outflow plane).
//!
//! Every column carries, for its four in-plane neighbours, a descriptor `(column, selfc)`: the
//! neighbour value is `x[column][k] + selfc · x[self][k]`, where a missing neighbour points to
//! the reserved zero column. This encodes every boundary condition in one branch-free form:
//! a stored neighbour (`selfc = 0`), a reflection for a Dirichlet condition half a cell away
//! (`selfc = −1`: no-slip for tangential velocity, p = 0 at the outlet), and a zero-gradient
//! condition (`selfc = +1`: walls and inlet for p, outlet for velocity, and the tangential
//! velocity at a free-slip wall). The same tables serve the operator, the smoother, the
//! multigrid transfers and the advection stencils.
//!
//! In z every column ends on the walls `z = 0` and `z = nz·h`. The normal velocity w has
//! `Fixed` slots there (0); a cell-type variable q (p, u, v) takes its image half a cell beyond
//! the wall from the layout's `zselfc` and wall value `zwall` (the wall's tangential velocity,
//! 0 for p):
//!
//! ```text
//! q_ghost = zselfc · q_1 + (1 − zselfc) · zwall      (u, v: 2 U_w − q_1;  p: q_1)
//! ```
//!
//! Second-order no-slip closure (`quad` / `zquad`, viscous operator on the finest level):
//! the ghost is the quadratic through the wall value and the two nearest unknowns,
//! `q_ghost = (8/3) U_w − 2 q_1 + q_2/3`. The operator tables encode only the homogeneous part
//! (`U_w = 0`: `wq`, `sq`, `zquad`); the part proportional to `U_w` is a known source that
//! [`super::multigrid::add_wall_source`] moves to the right-hand side, so multigrid always
//! works on the homogeneous operator (and its corrections have homogeneous boundary data).
//!
//! # Wall kinds
//! * no-slip, stationary: every wall by default (`selfc = −1` for tangential velocity);
//! * moving z walls: [`Geometry::z_wall_velocity`] gives the tangential velocity (u, v) of the
//!   low (`z = 0`) and the high (`z = nz·h`) wall — the shear box's Couette walls;
//! * free-slip (symmetry) planes at the x ends of the rows ([`Geometry::free_slip_x`]):
//!   `u = 0` (a `Fixed` normal face), `∂v/∂x = ∂w/∂x = 0` (`selfc = +1`, no quadratic
//!   closure). A body between two such planes sees its mirror images.
//! * a mirror plane at the low z end ([`Geometry::mirror_z`]): the grid is the upper half of a
//!   flow symmetric about `z = origin_z`; `w = 0` there (its `Fixed` slot), u and v take the
//!   image `+q_1` (`zselfc[0] = +1`, no closure), and the advection stencils read the mirror
//!   images of the values beyond it, so the half grid reproduces the full one.

use crate::error::{Error, Result};

/// One row of cells along x at a fixed y index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Row {
    /// First fluid cell (inclusive).
    pub x0: i32,
    /// One past the last fluid cell.
    pub x1: i32,
    /// True when the high-x end of this row is the outflow plane.
    pub outlet: bool,
}

/// An extruded fluid domain on a uniform grid of spacing `h`.
#[derive(Clone, Debug)]
pub struct Geometry {
    pub h: f64,
    pub nz: usize,
    pub rows: Vec<Row>,
    /// Rows wrap around in y (periodic straight duct).
    pub periodic_y: bool,
    /// The low-y face of row 0 is the inflow plane (else a wall, unless periodic).
    pub inlet: bool,
    /// Physical position of the low corner of cell (0, 0, 0).
    pub origin: [f64; 3],
    /// Tangential velocity `[u, v]` of the low (`z = 0`) and the high (`z = nz·h`) wall
    /// (zero: stationary walls).
    pub z_wall_velocity: [[f64; 2]; 2],
    /// The x ends of the rows are free-slip (symmetry) planes instead of no-slip walls.
    pub free_slip_x: bool,
    /// The low z plane (`z = origin_z`) is a mirror-symmetry plane instead of a wall: the grid
    /// holds the upper half of a flow symmetric about it (`w = 0`, `∂u/∂z = ∂v/∂z = ∂p/∂z = 0`).
    pub mirror_z: bool,
}

impl Geometry {
    pub fn ny(&self) -> usize {
        self.rows.len()
    }

    pub fn cell_count(&self) -> usize {
        self.rows.iter().map(|r| (r.x1 - r.x0) as usize).sum::<usize>() * self.nz
    }

    /// Whether cell column (i, j) is fluid (j already wrapped).
    pub fn has_cell(&self, i: i32, j: i32) -> bool {
        match self.wrap_row(j) {
            Some(j) => {
                let r = self.rows[j as usize];
                i >= r.x0 && i < r.x1
            }
            None => false,
        }
    }

    /// Row index with periodic wrap; `None` outside a non-periodic domain.
    pub fn wrap_row(&self, j: i32) -> Option<i32> {
        let ny = self.ny() as i32;
        if self.periodic_y {
            Some(j.rem_euclid(ny))
        } else if (0..ny).contains(&j) {
            Some(j)
        } else {
            None
        }
    }

    /// Whether the pressure Poisson problem is pure Neumann/periodic (no outlet with p = 0):
    /// its solution is then defined up to a constant.
    pub fn pressure_is_singular(&self) -> bool {
        self.periodic_y || !self.rows.iter().any(|r| r.outlet)
    }

    /// The grid with `r` times the spacing, if the rows group by `r`, every row range and nz
    /// divide by `r` exactly.
    pub fn coarsen_by(&self, r: usize) -> Option<Geometry> {
        let ri = r as i32;
        if !self.nz.is_multiple_of(r) || !self.rows.len().is_multiple_of(r) {
            return None;
        }
        let mut rows = Vec::with_capacity(self.rows.len() / r);
        for group in self.rows.chunks(r) {
            let a = group[0];
            if group.iter().any(|b| *b != a) || a.x0 % ri != 0 || a.x1 % ri != 0 {
                return None;
            }
            rows.push(Row { x0: a.x0 / ri, x1: a.x1 / ri, outlet: a.outlet });
        }
        Some(Geometry {
            h: r as f64 * self.h,
            nz: self.nz / r,
            rows,
            periodic_y: self.periodic_y,
            inlet: self.inlet,
            origin: self.origin,
            z_wall_velocity: self.z_wall_velocity,
            free_slip_x: self.free_slip_x,
            mirror_z: self.mirror_z,
        })
    }

    /// The multigrid levels: this grid and its exact coarsenings — by 2 where everything
    /// halves, else by 3 (the 9-across levels of 12, 24, 48 and 96 cells per diameter) — down
    /// to the last one that keeps at least 3 cells across (so that the coarse walls stay
    /// resolved).
    pub fn multigrid_hierarchy(&self) -> Vec<Geometry> {
        let mut out = vec![self.clone()];
        while let Some(c) = out.last().and_then(|g| g.coarsen_by(2).or_else(|| g.coarsen_by(3))).filter(|c| c.nz >= 3) {
            out.push(c);
        }
        out
    }

    /// Bounding box of the domain in cell indices: (i_min, i_max_exclusive).
    pub fn x_extent(&self) -> (i32, i32) {
        let lo = self.rows.iter().map(|r| r.x0).min().unwrap_or(0);
        let hi = self.rows.iter().map(|r| r.x1).max().unwrap_or(0);
        (lo, hi)
    }
}

/// The four fields of the MAC grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Var {
    P,
    U,
    V,
    W,
}

impl Var {
    /// The direction in which this variable sits on faces (0 = x, 1 = y, 2 = z).
    pub fn node_dir(self) -> Option<usize> {
        match self {
            Var::P => None,
            Var::U => Some(0),
            Var::V => Some(1),
            Var::W => Some(2),
        }
    }
    pub fn is_velocity(self) -> bool {
        self != Var::P
    }
}

/// What a column's slots are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Unknowns of the solves.
    Unknown,
    /// Boundary faces with an imposed value (walls, inlet).
    Fixed,
    /// Normal velocity on the outflow plane: zero gradient in the viscous solve, corrected by the
    /// projection.
    Outlet,
}

/// In-plane neighbour directions: −x, +x, −y, +y.
pub const XM: usize = 0;
pub const XP: usize = 1;
pub const YM: usize = 2;
pub const YP: usize = 3;

/// Sentinel for "no stored neighbour": the descriptor points at the zero column.
pub const NONE: u32 = u32::MAX;

/// One column of one variable.
#[derive(Clone, Copy, Debug)]
pub struct Column {
    pub i: i32,
    pub j: i32,
    pub status: Status,
    /// Neighbour column index per direction (`NONE` = boundary, value from `selfc`).
    pub nb: [u32; 4],
    /// Coefficient of the own value in the neighbour value (0 stored, −1 reflect, +1 copy).
    pub selfc: [f64; 4],
    /// Operator only: extra weight of each neighbour and extra self coefficient from the
    /// second-order wall closure (see [`Layout::build`]).
    pub wq: [f64; 4],
    pub sq: f64,
}

/// Column table of one variable on one grid level.
#[derive(Clone, Debug)]
pub struct Layout {
    pub var: Var,
    /// Grid spacing of the level.
    pub h: f64,
    /// Slots per column (nz, or nz + 1 for w).
    pub nzv: usize,
    pub columns: Vec<Column>,
    /// Per y-index (row or face row): first i, one-past-last i, first column.
    row_index: Vec<(i32, i32, usize)>,
    pub periodic_y: bool,
    /// z boundary coefficient for cell-type-in-z variables on the low and the high z boundary
    /// (−1 no-slip, +1 Neumann: p everywhere, u and v on a mirror plane).
    pub zselfc: [f64; 2],
    /// Wall value of this variable on the low and high z walls (tangential wall velocity for
    /// u and v, 0 for p and w): the image is `zselfc · q_1 + (1 − zselfc) · zwall`.
    pub zwall: [f64; 2],
    /// Indices of the columns with status `Unknown`.
    pub unknown: Vec<u32>,
    /// Second-order no-slip closure on the low and the high z wall (operator only).
    pub zquad: [bool; 2],
    /// The low z boundary is a mirror plane ([`Geometry::mirror_z`]): values beyond it are the
    /// mirror images `q(−k−1) = q(k)` of cell-type variables and `w(−k) = −w(k)`.
    pub zmirror: bool,
}

impl Layout {
    /// Storage length: the zero column plus every column.
    pub fn len(&self) -> usize {
        (self.columns.len() + 1) * self.nzv
    }
    pub fn is_empty(&self) -> bool {
        self.columns.is_empty()
    }
    /// Offset of column `c`'s first slot.
    #[inline(always)]
    pub fn base(&self, c: u32) -> usize {
        if c == NONE {
            0
        } else {
            (c as usize + 1) * self.nzv
        }
    }
    /// Column index at integer position (i, j) (j wrapped when periodic).
    pub fn col_at(&self, i: i32, j: i32) -> Option<u32> {
        let ny = self.row_index.len() as i32;
        let j = if self.periodic_y {
            j.rem_euclid(ny)
        } else if (0..ny).contains(&j) {
            j
        } else {
            return None;
        };
        let (a, b, first) = self.row_index[j as usize];
        if i >= a && i < b {
            Some((first + (i - a) as usize) as u32)
        } else {
            None
        }
    }
    /// Number of unknown slots.
    pub fn unknown_slots(&self) -> usize {
        let per = match self.var {
            Var::W => self.nzv - 2,
            _ => self.nzv,
        };
        self.unknown.len() * per
    }
    /// Range of unknown k in an unknown column.
    #[inline(always)]
    pub fn k_range(&self) -> (usize, usize) {
        match self.var {
            Var::W => (1, self.nzv - 1),
            _ => (0, self.nzv),
        }
    }

    /// Build the column table of `var` on `geo`.
    ///
    /// With `quad`, the viscous operator of a velocity component uses the second-order no-slip
    /// closure for walls half a cell away, `u_ghost = −2 u_1 + u_2/3` (quadratic through the
    /// wall value and the two nearest unknowns), instead of the reflection `u_ghost = −u_1`
    /// whose local truncation error is O(1); the global error stays O(h²) either way, with a
    /// several times smaller constant. Coarse multigrid levels use the reflection (a
    /// symmetric operator is all a coarse correction needs). Advection and transfers always
    /// use the reflection. Free-slip planes get no closure (their ghost `+u_1` is already
    /// second order). The tables hold the homogeneous closure; a moving z wall adds
    /// `(8/3) U_w` (closure) or `2 U_w` (reflection) to the ghost, a source term handled by
    /// [`super::multigrid::add_wall_source`].
    pub fn build(geo: &Geometry, var: Var, quad: bool) -> Result<Layout> {
        Layout::build_masked(geo, var, quad, None)
    }

    /// [`Layout::build`] with only the cells where `active(i, j)` holds solved for (the fine
    /// window, [`super::window`]): the other cells' slots stay stored but become `Fixed`, and
    /// so does every face with an inactive cell on either side. A velocity slot next to an
    /// inactive column reads its stored (held) value, a Dirichlet condition one cell away; the
    /// pressure sees the window's edge as a wall (zero normal gradient), as it sees every face
    /// whose normal velocity is imposed.
    pub fn build_masked(
        geo: &Geometry,
        var: Var,
        quad: bool,
        active: Option<&dyn Fn(i32, i32) -> bool>,
    ) -> Result<Layout> {
        let on = |i: i32, j: i32| active.is_none_or(|f| f(i, j));
        let ny = geo.ny() as i32;
        let nzv = if var == Var::W { geo.nz + 1 } else { geo.nz };
        // 1. positions and status
        let mut cols: Vec<(i32, i32, Status)> = Vec::new();
        let mut row_index = Vec::new();
        match var {
            Var::P | Var::W => {
                for (j, r) in geo.rows.iter().enumerate() {
                    row_index.push((r.x0, r.x1, cols.len()));
                    for i in r.x0..r.x1 {
                        cols.push((i, j as i32, if on(i, j as i32) { Status::Unknown } else { Status::Fixed }));
                    }
                }
            }
            Var::U => {
                for (j, r) in geo.rows.iter().enumerate() {
                    row_index.push((r.x0, r.x1 + 1, cols.len()));
                    for i in r.x0..=r.x1 {
                        let j = j as i32;
                        let st = if i == r.x0 || !on(i - 1, j) || (i < r.x1 && !on(i, j)) {
                            Status::Fixed
                        } else if i == r.x1 {
                            if r.outlet {
                                Status::Outlet
                            } else {
                                Status::Fixed
                            }
                        } else {
                            Status::Unknown
                        };
                        cols.push((i, j, st));
                    }
                }
            }
            Var::V => {
                let nfaces = if geo.periodic_y { ny } else { ny + 1 };
                for jf in 0..nfaces {
                    let below = geo.wrap_row(jf - 1).map(|j| geo.rows[j as usize]);
                    let above = geo.wrap_row(jf).map(|j| geo.rows[j as usize]);
                    let lo = below.iter().chain(above.iter()).map(|r| r.x0).min().unwrap_or(0);
                    let hi = below.iter().chain(above.iter()).map(|r| r.x1).max().unwrap_or(0);
                    row_index.push((lo, hi, cols.len()));
                    for i in lo..hi {
                        let b = geo.has_cell(i, jf - 1);
                        let a = geo.has_cell(i, jf);
                        if !a && !b {
                            return Err(Error::Geometry(format!(
                                "rows {} and {} leave a gap at x index {i}: x-ranges of neighbouring rows must overlap contiguously",
                                jf - 1,
                                jf
                            )));
                        }
                        let st = if a && b && on(i, jf - 1) && on(i, jf) { Status::Unknown } else { Status::Fixed };
                        cols.push((i, jf, st));
                    }
                }
            }
        }
        let mut layout = Layout {
            var,
            h: geo.h,
            nzv,
            columns: Vec::with_capacity(cols.len()),
            row_index,
            periodic_y: geo.periodic_y,
            zselfc: match (var.is_velocity(), geo.mirror_z) {
                (false, _) => [1.0; 2],
                (true, false) => [-1.0; 2],
                (true, true) => [1.0, -1.0],
            },
            zwall: match var {
                Var::U => [geo.z_wall_velocity[0][0], geo.z_wall_velocity[1][0]],
                Var::V => [geo.z_wall_velocity[0][1], geo.z_wall_velocity[1][1]],
                Var::P | Var::W => [0.0; 2],
            },
            unknown: Vec::new(),
            zquad: {
                let q = quad && var.is_velocity() && var != Var::W && geo.nz >= 2;
                [q && !geo.mirror_z, q]
            },
            zmirror: geo.mirror_z,
        };
        // 2. neighbour descriptors
        let mut descr = Vec::with_capacity(cols.len());
        for &(i, j, st) in &cols {
            let mut nb = [NONE; 4];
            let mut selfc = [0.0; 4];
            let dirs = [(-1, 0), (1, 0), (0, -1), (0, 1)];
            for (d, (di, dj)) in dirs.iter().enumerate() {
                let axis = if *di != 0 { 0 } else { 1 };
                match layout.col_at(i + di, j + dj) {
                    // the pressure: an inactive neighbour cell is a wall (its face is imposed)
                    Some(c) if var == Var::P && cols[c as usize].2 != Status::Unknown => {
                        selfc[d] = 1.0;
                    }
                    Some(c) => {
                        let nst = cols[c as usize].2;
                        if nst == Status::Outlet && var.node_dir() == Some(axis) {
                            // zero-gradient outflow for the normal velocity
                            selfc[d] = 1.0;
                        } else {
                            nb[d] = c;
                        }
                    }
                    None => {
                        selfc[d] = boundary_selfc(geo, var, i, j, *di, *dj);
                    }
                }
            }
            let mut wq = [0.0; 4];
            let mut sq = 0.0;
            if quad && var.is_velocity() {
                for d in 0..4 {
                    let o = d ^ 1;
                    if nb[d] == NONE && selfc[d] == -1.0 && nb[o] != NONE {
                        wq[o] += 1.0 / 3.0;
                        sq -= 1.0;
                    }
                }
            }
            descr.push(Column { i, j, status: st, nb, selfc, wq, sq });
        }
        layout.unknown =
            descr.iter().enumerate().filter(|(_, c)| c.status == Status::Unknown).map(|(n, _)| n as u32).collect();
        layout.columns = descr;
        Ok(layout)
    }
}

/// Boundary coefficient for a missing in-plane neighbour of a column of `var` at (i, j).
fn boundary_selfc(geo: &Geometry, var: Var, i: i32, j: i32, di: i32, dj: i32) -> f64 {
    // Which boundary is crossed? Outlet: +x out of a row whose high end is the outflow plane.
    let outlet = di == 1 && {
        let row = match var {
            // a v face row lies between cell rows j-1 and j; both have the same range here
            Var::V => geo.wrap_row(j).or_else(|| geo.wrap_row(j - 1)),
            _ => geo.wrap_row(j),
        };
        row.map(|r| {
            let r = geo.rows[r as usize];
            r.outlet && i + 1 == r.x1
        })
        .unwrap_or(false)
    };
    let inlet = dj == -1 && j == 0 && geo.inlet;
    if var == Var::P {
        if outlet {
            -1.0 // p = 0 on the outflow plane
        } else {
            1.0 // zero normal gradient at walls and inlet
        }
    } else if outlet || (di != 0 && geo.free_slip_x && var.node_dir() != Some(0)) {
        // zero-gradient outflow; free-slip plane: zero normal gradient of the tangential velocity
        1.0
    } else {
        let _ = inlet; // tangential velocity is zero at walls and at the inlet alike
        -1.0
    }
}

impl Layout {
    /// The neighbour of column `c` in in-plane direction `dir`, as a recipe ([`Nb`]: a stored
    /// column or the boundary image `selfc · own`), and the neighbour column (`NONE` for a
    /// boundary image). Kernels resolve their columns' recipes before the k loop, so the loop
    /// reads no column table.
    #[inline(always)]
    pub fn nb_recipe(&self, c: u32, dir: usize) -> (Nb, u32) {
        let col = &self.columns[c as usize];
        let n = col.nb[dir];
        if n == NONE {
            (Nb::Scale(col.selfc[dir]), NONE)
        } else {
            (Nb::Load(self.base(n)), n)
        }
    }
    /// Image of a cell-type-in-z variable half a cell beyond z wall `side` (0 low, 1 high),
    /// given the value `q1` of the slot next to the wall.
    #[inline(always)]
    pub fn z_image(&self, side: usize, q1: f64) -> f64 {
        self.zselfc[side] * q1 + (1.0 - self.zselfc[side]) * self.zwall[side]
    }
    /// Whether either z wall of this variable has a nonzero wall value.
    pub fn has_moving_walls(&self) -> bool {
        self.zwall != [0.0; 2]
    }
    /// Base offset of the column at (i, j), or of the zero column when there is none.
    #[inline(always)]
    pub fn base_at(&self, i: i32, j: i32) -> usize {
        self.col_at(i, j).map(|c| self.base(c)).unwrap_or(0)
    }
}

/// How a kernel gets one in-plane neighbour value at slot k: a stored slot (`Load(base)`:
/// `x[base + k]`) or a boundary image (`Scale(selfc)`: `selfc · own`, with `own` the value of the
/// column the neighbour belongs to).
#[derive(Clone, Copy, Debug)]
pub enum Nb {
    Load(usize),
    Scale(f64),
}

impl Nb {
    #[inline(always)]
    pub fn get(self, x: &[f64], k: usize, own: f64) -> f64 {
        match self {
            Nb::Load(b) => x[b + k],
            Nb::Scale(s) => s * own,
        }
    }
}

/// Run `f(column index, column, its slots of out)` in parallel over the unknown columns of
/// `l` (the other columns' slots of `out` are left alone).
pub fn for_each_unknown_column<F>(l: &Layout, out: &mut [f64], f: F)
where
    F: Fn(u32, &Column, &mut [f64]) + Sync + Send,
{
    use rayon::prelude::*;
    let nzv = l.nzv;
    out[nzv..].par_chunks_mut(nzv).zip(l.columns.par_iter()).enumerate().with_min_len(16).for_each(|(c, (o, col))| {
        if col.status == Status::Unknown {
            f(c as u32, col, o);
        }
    });
}
