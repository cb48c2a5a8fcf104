//! Closed triangulated membrane surfaces with fixed topology.
//!
//! * **Icosphere** of level L: the regular icosahedron (12 vertices on the unit sphere), each
//!   triangle split L times into four by its edge midpoints, every new vertex projected back on
//!   the unit sphere. Counts: `V = 10·4^L + 2` nodes, `F = 20·4^L` triangles, `E = 30·4^L`
//!   edges (V − E + F = 2); levels 0..=5 give 12, 42, 162, 642, 2562, 10242 nodes.
//! * **Ellipsoid** with semi-axes (a, b, c): the unit icosphere scaled component-wise,
//!   `x ↦ (a x, b y, c z)`.
//!
//! Conventions: triangles are listed counter-clockwise seen from outside, so that
//! `(x1 − x0) × (x2 − x0)` points outward; every edge is shared by exactly two triangles, which
//! traverse it in opposite directions. The one-ring of a node lists its neighbours in
//! counter-clockwise order seen from outside (consecutive ring entries `r_k, r_{k+1}` form the
//! triangle `(node, r_k, r_{k+1})`). `reference` holds the stress-free positions that the
//! elasticity is measured from; `positions` the current ones.

use std::collections::HashMap;

use nalgebra::Vector3;

use crate::error::{Error, Result};

/// Largest icosphere level accepted (655 362 nodes).
pub const MAX_LEVEL: usize = 8;

/// A closed, oriented, manifold triangle mesh with current and reference node positions.
#[derive(Clone, Debug)]
pub struct Mesh {
    /// Current node positions.
    pub positions: Vec<Vector3<f64>>,
    /// Reference (stress-free) node positions.
    pub reference: Vec<Vector3<f64>>,
    triangles: Vec<[usize; 3]>,
    edges: Vec<[usize; 2]>,
    edge_triangles: Vec<[usize; 2]>,
    ring_start: Vec<usize>,
    ring: Vec<usize>,
    corner_start: Vec<usize>,
    corners: Vec<(usize, usize)>,
}

fn geometry_error(message: impl Into<String>) -> Error {
    Error::Geometry(message.into())
}

impl Mesh {
    /// Unit-sphere icosphere of the given subdivision level (0..=[`MAX_LEVEL`]).
    pub fn icosphere(level: usize) -> Result<Mesh> {
        if level > MAX_LEVEL {
            return Err(Error::case("membrane.level", level, format!("an integer in 0..={MAX_LEVEL}")));
        }
        let (mut x, mut tri) = icosahedron();
        for _ in 0..level {
            let mut midpoint: HashMap<(usize, usize), usize> = HashMap::with_capacity(tri.len() * 3 / 2);
            let mut next = Vec::with_capacity(tri.len() * 4);
            for t in &tri {
                let mut m = [0usize; 3];
                for k in 0..3 {
                    let (a, b) = (t[k], t[(k + 1) % 3]);
                    let key = (a.min(b), a.max(b));
                    m[k] = *midpoint.entry(key).or_insert_with(|| {
                        x.push((x[a] + x[b]).normalize());
                        x.len() - 1
                    });
                }
                // m[0] on edge (t0,t1), m[1] on (t1,t2), m[2] on (t2,t0); orientation kept
                next.push([t[0], m[0], m[2]]);
                next.push([t[1], m[1], m[0]]);
                next.push([t[2], m[2], m[1]]);
                next.push([m[0], m[1], m[2]]);
            }
            tri = next;
        }
        Mesh::from_triangles(x, tri)
    }

    /// Sphere of radius `radius` (a scaled icosphere); reference = current positions.
    pub fn sphere(level: usize, radius: f64) -> Result<Mesh> {
        Mesh::ellipsoid(level, [radius; 3])
    }

    /// Ellipsoid with semi-axes `axes` along x, y, z: the unit icosphere scaled component-wise;
    /// reference = current positions.
    pub fn ellipsoid(level: usize, axes: [f64; 3]) -> Result<Mesh> {
        if !axes.iter().all(|a| a.is_finite() && *a > 0.0) {
            return Err(Error::case("membrane.semi_axes", format!("{axes:?}"), "three finite, positive lengths"));
        }
        let mut mesh = Mesh::icosphere(level)?;
        for p in mesh.positions.iter_mut().chain(mesh.reference.iter_mut()) {
            *p = Vector3::new(axes[0] * p.x, axes[1] * p.y, axes[2] * p.z);
        }
        Ok(mesh)
    }

    /// Builds the topology of a closed oriented surface from node positions and triangles
    /// (counter-clockwise seen from outside); reference = the given positions. Fails on an open
    /// surface, inconsistent orientation, a non-manifold edge or vertex, or bad indices.
    pub fn from_triangles(positions: Vec<Vector3<f64>>, triangles: Vec<[usize; 3]>) -> Result<Mesh> {
        let n = positions.len();
        if positions.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(geometry_error("membrane mesh: non-finite node position"));
        }
        for (t, tri) in triangles.iter().enumerate() {
            if tri.iter().any(|&i| i >= n) || tri[0] == tri[1] || tri[1] == tri[2] || tri[2] == tri[0] {
                return Err(geometry_error(format!("membrane mesh: triangle {t} has bad node indices {tri:?}")));
            }
        }
        // directed edges: each must appear once, and its reverse once
        let mut directed: HashMap<(usize, usize), usize> = HashMap::with_capacity(triangles.len() * 3);
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                let key = (tri[k], tri[(k + 1) % 3]);
                if directed.insert(key, t).is_some() {
                    return Err(geometry_error(format!(
                        "membrane mesh: edge {key:?} traversed twice in the same direction \
                         (non-manifold edge or inconsistent orientation)"
                    )));
                }
            }
        }
        let mut edges = Vec::with_capacity(triangles.len() * 3 / 2);
        let mut edge_triangles = Vec::with_capacity(triangles.len() * 3 / 2);
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                if a < b {
                    let other = directed.get(&(b, a)).copied().ok_or_else(|| {
                        geometry_error(format!("membrane mesh: edge ({a}, {b}) has only one triangle (open surface)"))
                    })?;
                    edges.push([a, b]);
                    edge_triangles.push([t, other]);
                } else if !directed.contains_key(&(b, a)) {
                    return Err(geometry_error(format!(
                        "membrane mesh: edge ({b}, {a}) has only one triangle (open surface)"
                    )));
                }
            }
        }
        // node -> (triangle, corner), in triangle order
        let (corner_start, corners) = corner_lists(n, &triangles);
        // ordered one-rings
        let mut ring_start = Vec::with_capacity(n + 1);
        let mut ring = Vec::with_capacity(triangles.len() * 3);
        ring_start.push(0);
        for v in 0..n {
            let fan = &corners[corner_start[v]..corner_start[v + 1]];
            if fan.is_empty() {
                return Err(geometry_error(format!("membrane mesh: node {v} belongs to no triangle")));
            }
            let next_of = |a: usize| {
                fan.iter().find_map(|&(t, c)| {
                    let tri = triangles[t];
                    (tri[(c + 1) % 3] == a).then_some(tri[(c + 2) % 3])
                })
            };
            let (t0, c0) = fan[0];
            let first = triangles[t0][(c0 + 1) % 3];
            let mut current = first;
            for _ in 0..fan.len() {
                ring.push(current);
                current = next_of(current)
                    .ok_or_else(|| geometry_error(format!("membrane mesh: one-ring of node {v} is open")))?;
            }
            if current != first {
                return Err(geometry_error(format!("membrane mesh: node {v} is non-manifold (several fans)")));
            }
            ring_start.push(ring.len());
        }
        Ok(Mesh {
            reference: positions.clone(),
            positions,
            triangles,
            edges,
            edge_triangles,
            ring_start,
            ring,
            corner_start,
            corners,
        })
    }

    /// Number of nodes.
    pub fn n_nodes(&self) -> usize {
        self.positions.len()
    }
    /// Number of triangles.
    pub fn n_triangles(&self) -> usize {
        self.triangles.len()
    }
    /// Triangles, counter-clockwise seen from outside.
    pub fn triangles(&self) -> &[[usize; 3]] {
        &self.triangles
    }
    /// Unique edges `[a, b]` with `a < b`.
    pub fn edges(&self) -> &[[usize; 2]] {
        &self.edges
    }
    /// For each edge `[a, b]`: the triangle that traverses it as a→b, then the one that
    /// traverses it as b→a.
    pub fn edge_triangles(&self) -> &[[usize; 2]] {
        &self.edge_triangles
    }
    /// Neighbours of node `i`, counter-clockwise seen from outside.
    pub fn ring(&self, i: usize) -> &[usize] {
        &self.ring[self.ring_start[i]..self.ring_start[i + 1]]
    }
    /// `(triangle, corner)` pairs of node `i`, in increasing triangle order.
    pub fn node_corners(&self, i: usize) -> &[(usize, usize)] {
        &self.corners[self.corner_start[i]..self.corner_start[i + 1]]
    }
    /// Compressed form of [`Mesh::node_corners`]: offsets (n_nodes + 1) and the pairs.
    pub fn corner_lists(&self) -> (&[usize], &[(usize, usize)]) {
        (&self.corner_start, &self.corners)
    }
    /// Makes the current positions the new stress-free reference.
    pub fn set_reference_to_current(&mut self) {
        self.reference.clone_from(&self.positions);
    }
    /// Resets the current positions to the reference.
    pub fn reset_to_reference(&mut self) {
        self.positions.clone_from(&self.reference);
    }
    /// Moves current and reference positions by `shift`.
    pub fn translate(&mut self, shift: Vector3<f64>) {
        for p in self.positions.iter_mut().chain(self.reference.iter_mut()) {
            *p += shift;
        }
    }
}

/// The regular icosahedron on the unit sphere, triangles oriented outward.
fn icosahedron() -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
    let t = 0.5 * (1.0 + 5f64.sqrt());
    let raw = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ];
    let x: Vec<Vector3<f64>> = raw.iter().map(|p| Vector3::new(p[0], p[1], p[2]).normalize()).collect();
    let mut tri = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    // make the orientation outward whatever the table says (convex, centred at the origin)
    for tr in tri.iter_mut() {
        let n = (x[tr[1]] - x[tr[0]]).cross(&(x[tr[2]] - x[tr[0]]));
        if n.dot(&(x[tr[0]] + x[tr[1]] + x[tr[2]])) < 0.0 {
            tr.swap(1, 2);
        }
    }
    (x, tri)
}

/// Node → (triangle, corner) lists in compressed form: `corners[start[i]..start[i + 1]]` are the
/// corners of node i, in triangle order.
pub(crate) fn corner_lists(n: usize, triangles: &[[usize; 3]]) -> (Vec<usize>, Vec<(usize, usize)>) {
    let mut start = vec![0usize; n + 1];
    for tri in triangles {
        for &i in tri {
            start[i + 1] += 1;
        }
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut corners = vec![(0usize, 0usize); triangles.len() * 3];
    for (t, tri) in triangles.iter().enumerate() {
        for (c, &i) in tri.iter().enumerate() {
            corners[fill[i]] = (t, c);
            fill[i] += 1;
        }
    }
    (start, corners)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn icosphere_counts_and_topology() {
        for level in 0..=5 {
            let m = Mesh::icosphere(level).unwrap();
            let p = 4usize.pow(level as u32);
            assert_eq!(m.n_nodes(), 10 * p + 2, "level {level}");
            assert_eq!(m.n_triangles(), 20 * p);
            assert_eq!(m.edges().len(), 30 * p);
            assert_eq!(m.n_nodes() + m.n_triangles() - m.edges().len(), 2, "Euler characteristic");
            // every edge shared by exactly two triangles
            let mut count: HashMap<(usize, usize), usize> = HashMap::new();
            for t in m.triangles() {
                for k in 0..3 {
                    let (a, b) = (t[k], t[(k + 1) % 3]);
                    *count.entry((a.min(b), a.max(b))).or_default() += 1;
                }
            }
            assert_eq!(count.len(), m.edges().len());
            assert!(count.values().all(|&c| c == 2));
            for (e, [ta, tb]) in m.edges().iter().zip(m.edge_triangles()) {
                assert!(m.triangles()[*ta].contains(&e[0]) && m.triangles()[*ta].contains(&e[1]));
                assert!(m.triangles()[*tb].contains(&e[0]) && m.triangles()[*tb].contains(&e[1]));
                assert_ne!(ta, tb);
            }
            // nodes on the unit sphere, triangles oriented outward
            assert!(m.positions.iter().all(|p| (p.norm() - 1.0).abs() < 1e-14));
            for t in m.triangles() {
                let x = &m.positions;
                let n = (x[t[1]] - x[t[0]]).cross(&(x[t[2]] - x[t[0]]));
                assert!(n.dot(&(x[t[0]] + x[t[1]] + x[t[2]])) > 0.0);
            }
            // one-rings: valence 5 or 6, ordered counter-clockwise
            for v in 0..m.n_nodes() {
                let r = m.ring(v);
                assert!(r.len() == 5 || r.len() == 6);
                assert_eq!(r.len(), m.node_corners(v).len());
                for k in 0..r.len() {
                    let (a, b) = (r[k], r[(k + 1) % r.len()]);
                    let found = m.node_corners(v).iter().any(|&(t, c)| {
                        let tr = m.triangles()[t];
                        tr[(c + 1) % 3] == a && tr[(c + 2) % 3] == b
                    });
                    assert!(found, "ring of {v} not ordered");
                }
            }
            assert_eq!(m.reference, m.positions);
        }
        assert!(Mesh::icosphere(MAX_LEVEL + 1).is_err());
    }

    #[test]
    fn sphere_area_volume_converge() {
        let mut prev = (f64::INFINITY, f64::INFINITY);
        for level in 0..=5 {
            let m = Mesh::icosphere(level).unwrap();
            let area = crate::membrane::geometry::area(&m, &m.positions).unwrap();
            let vol = crate::membrane::geometry::volume(&m, &m.positions).unwrap();
            let ea = (area / (4.0 * PI) - 1.0).abs();
            let ev = (vol / (4.0 * PI / 3.0) - 1.0).abs();
            println!("level {level}: area rel. error {ea:.3e}, volume rel. error {ev:.3e}");
            assert!(ea < prev.0 && ev < prev.1);
            prev = (ea, ev);
        }
        assert!(prev.0 < 2e-3 && prev.1 < 3e-3, "{prev:?}");
    }

    #[test]
    fn ellipsoid_volume_and_reference() {
        let axes = [1.5, 1.0, 0.6];
        let m = Mesh::ellipsoid(5, axes).unwrap();
        let vol = crate::membrane::geometry::volume(&m, &m.positions).unwrap();
        let exact = 4.0 * PI / 3.0 * axes[0] * axes[1] * axes[2];
        assert!((vol / exact - 1.0).abs() < 3e-3);
        assert_eq!(m.reference, m.positions);
        assert!(Mesh::ellipsoid(2, [1.0, 0.0, 1.0]).is_err());
        let s = Mesh::sphere(3, 2.0).unwrap();
        assert!(s.positions.iter().all(|p| (p.norm() - 2.0).abs() < 1e-14));
    }

    #[test]
    fn open_surface_rejected() {
        let m = Mesh::icosphere(1).unwrap();
        let mut tri = m.triangles().to_vec();
        tri.pop();
        assert!(Mesh::from_triangles(m.positions.clone(), tri).is_err());
        let mut flipped = m.triangles().to_vec();
        flipped[0].swap(1, 2);
        assert!(Mesh::from_triangles(m.positions.clone(), flipped).is_err());
    }
}
