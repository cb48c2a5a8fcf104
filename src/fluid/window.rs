//! The fine window: the cells the passage solves for, over the steady flow without capsules.
//!
//! Far from every capsule the flow of a passage is the steady flow of the empty duct `u_b`
//! (docs/performance.md, "Cells the passage does not need": 83 % of the cells lie more than
//! 5 a from the membrane). A windowed run solves the full discrete equations of [`super`] only
//! on the cells of a few boxes around the capsules, and holds every other slot at `u_b`:
//!
//! ```text
//! u = u_b,  p = p_b,  N(u) = N(u_b)      outside the window (held, never solved for)
//! ```
//!
//! Inside, nothing changes: the same operators, solves and projection, on the window's cells.
//! A face with an inactive cell on either side keeps its base value (a Dirichlet condition on
//! the normal velocity), a velocity next to the window's edge reads the held value one cell
//! out (Dirichlet on the tangential velocity), the advection stencils read two cells of held
//! values beyond the edge, and the pressure increment sees the edge as a wall (zero normal
//! gradient: the normal velocity there is imposed). Because `u_b` is a steady solution of the
//! same discrete equations, a window with no capsule in it stays at `u_b` (to the solvers'
//! tolerances); the only approximation is the truncation of the capsules' disturbance at the
//! window's edge, which falls with the margin and is measured (docs/adaptive.md).
//!
//! The boxes are whole blocks of the coarsest multigrid level (`block` finest cells), so every
//! level solves on the same region, and each is a pure function of the capsules' bounding
//! boxes: `[floor((lo − m)/B) B, ceil((hi + m)/B) B)` in cells, for margin `m` (a). A run
//! continued from a checkpoint therefore regrids exactly when the uninterrupted one does.
//!
//! **Regrid.** When the boxes change, the slots that leave the window are reset to the base
//! flow, the solvers are rebuilt on the new region, and the velocity is projected once more
//! (the reset moves the window's edge values to `u_b`), so that it is discretely divergence
//! free after every regrid.

/// One box of the window in cell indices, all of z: `i0 ≤ i < i1`, `j0 ≤ j < j1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WindowBox {
    pub i0: i32,
    pub i1: i32,
    pub j0: i32,
    pub j1: i32,
}

impl WindowBox {
    pub fn contains(&self, i: i32, j: i32) -> bool {
        i >= self.i0 && i < self.i1 && j >= self.j0 && j < self.j1
    }
}

/// The region solved for: a union of boxes (they may overlap).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Window {
    pub boxes: Vec<WindowBox>,
}

impl Window {
    /// Whether cell column (i, j) is solved for.
    pub fn active(&self, i: i32, j: i32) -> bool {
        self.boxes.iter().any(|b| b.contains(i, j))
    }

    /// The boxes around bounding boxes `[lo, hi]` (physical x and y, in a) grown by `margin`
    /// (a) and rounded out to whole blocks of `block` cells of spacing `h` from `origin`.
    pub fn around(bounds: &[([f64; 2], [f64; 2])], margin: f64, h: f64, origin: [f64; 2], block: i32) -> Window {
        let b = block as f64;
        let lo = |x: f64, o: f64| (((x - margin - o) / h / b).floor() * b) as i32;
        let hi = |x: f64, o: f64| (((x + margin - o) / h / b).ceil() * b) as i32;
        let boxes = bounds
            .iter()
            .map(|(l, u)| WindowBox {
                i0: lo(l[0], origin[0]),
                i1: hi(u[0], origin[0]),
                j0: lo(l[1], origin[1]),
                j1: hi(u[1], origin[1]),
            })
            .collect();
        Window { boxes }
    }

    /// Distance in cells from (fractional) cell position (x, y) to the nearest edge of a box
    /// that holds it, or `None` outside every box.
    pub fn depth(&self, x: f64, y: f64) -> Option<f64> {
        self.boxes
            .iter()
            .filter(|b| x >= b.i0 as f64 && x < b.i1 as f64 && y >= b.j0 as f64 && y < b.j1 as f64)
            .map(|b| (x - b.i0 as f64).min(b.i1 as f64 - x).min(y - b.j0 as f64).min(b.j1 as f64 - y))
            .fold(None, |m: Option<f64>, d| Some(m.map_or(d, |m| m.max(d))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_are_whole_blocks_around_the_grown_bounds() {
        let w = Window::around(&[([0.1, -3.0], [1.9, -1.2])], 1.0, 0.25, [0.0, -10.0], 4);
        let b = w.boxes[0];
        // x: (0.1 − 1)/0.25 = −3.6 → −4; (1.9 + 1)/0.25 = 11.6 → 12; y: (−3 − 1 + 10)/0.25 = 24
        // → 24, (−1.2 + 1 + 10)/0.25 = 39.2 → 40
        assert_eq!(b, WindowBox { i0: -4, i1: 12, j0: 24, j1: 40 });
        assert!(w.active(-4, 24) && w.active(11, 35) && !w.active(12, 30) && !w.active(0, 23));
        assert_eq!(w.depth(0.0, 30.0), Some(4.0));
        assert_eq!(w.depth(20.0, 30.0), None);
    }
}
