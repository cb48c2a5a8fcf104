//! A capsule membrane released from an ellipsoidal shape, with a spherical reference state,
//! relaxes under elasticity + bending with a damped explicit (gradient-flow) update
//! `x ← x + Δt f / A_node`: the total energy decreases at every step and the shape returns to
//! the unit sphere.

use capsule_view::membrane::bending::{Bending, Curvatures};
use capsule_view::membrane::geometry::node_areas;
use capsule_view::membrane::{Elastic, Mesh, NeoHookean, TriangleState};
use nalgebra::Vector3;

#[test]
fn ellipsoid_relaxes_to_sphere_with_decreasing_energy() {
    let mut mesh = Mesh::icosphere(3).unwrap(); // reference: unit sphere
    mesh.positions = mesh.reference.iter().map(|p| Vector3::new(1.25 * p.x, 0.9 * p.y, 0.9 * p.z)).collect();
    let n = mesh.n_nodes();
    let mut el = Elastic::new(&mesh).unwrap();
    let law = NeoHookean::new(1.0).unwrap();
    let bend = Bending::new(0.015, 0.0).unwrap(); // Eb* = 0.015 as in the study, κ0 = 0
    let mut curv = Curvatures::new(n);
    let (mut fe, mut fb) = (vec![Vector3::zeros(); n], vec![Vector3::zeros(); n]);
    let mut st = vec![TriangleState::default(); mesh.n_triangles()];
    let mut area = vec![0.0; n];
    let mut x = mesh.positions.clone();
    let e0 = el.forces(&law, &x, &mut fe, &mut st).unwrap() + bend.energy(&mesh, &x, &mut curv).unwrap();
    let e_sphere = 8.0 * std::f64::consts::PI * 0.015; // bending energy of the unit sphere, κ0 = 0
    let dt = 1e-3;
    let mut e_prev = e0;
    let mut worst_rise = 0.0f64;
    for step in 0..8000 {
        // forces at the current positions (the elastic call also returns the current energy)
        let e_el = el.forces(&law, &x, &mut fe, &mut st).unwrap();
        bend.forces(&mesh, &x, &mut curv, &mut fb).unwrap();
        let e = e_el + bend.energy_from(&curv).unwrap();
        if step > 0 {
            worst_rise = worst_rise.max(e - e_prev);
            assert!(e <= e_prev + 1e-9 * e0, "energy rose at step {step}: {e_prev} → {e}");
        }
        e_prev = e;
        node_areas(&mesh, &x, &mut area).unwrap();
        for i in 0..n {
            x[i] += dt * (fe[i] + fb[i]) / area[i];
        }
    }
    let c: Vector3<f64> = x.iter().sum::<Vector3<f64>>() / n as f64;
    let r: Vec<f64> = x.iter().map(|p| (p - c).norm()).collect();
    let (rmin, rmax) = r.iter().fold((f64::MAX, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
    eprintln!(
        "E0 = {e0:.6}, E_end = {e_prev:.6} (sphere {e_sphere:.6}), largest rise {worst_rise:.2e}, radius {rmin:.5}..{rmax:.5}"
    );
    assert!(rmax / rmin < 1.01, "not a sphere: radius {rmin}..{rmax}");
    assert!((e_prev - e_sphere).abs() < 0.05 * (e0 - e_sphere), "energy did not relax: {e_prev}");
}
