//! The mirror plane z = 0 (`geometry.mirror_z`): the half grid reproduces the full one — the
//! fluid alone in the corner and in the duct to the solver tolerance, and a capsule in the
//! corner (whole membrane, mirrored interpolation) to the same order.

use crate::common;

use capsule_view::fluid::grid::{Geometry, Var};
use capsule_view::fluid::{slot_position, Fluid, FluidConfig};
use capsule_view::scene::profile::DuctProfile;
use capsule_view::scene::{corner_geometry, duct_geometry, upper_half, W};
use capsule_view::sim::Simulation;

fn cfg(re_a: f64) -> FluidConfig {
    FluidConfig { max_cycles: 100, ..FluidConfig::with_tolerances(re_a, 1e-13, 1e-10) }
}

fn corner_fluid(geo: Geometry) -> Fluid {
    let flux = if geo.mirror_z { 0.5 * W * W } else { W * W };
    let prof = DuctProfile::new(W);
    let inflow = |x: f64, z: f64| prof.velocity(x, z);
    let mut f = Fluid::new(geo, cfg(50.0 / 3.0), Some((&inflow as &dyn Fn(f64, f64) -> f64, flux))).unwrap();
    f.set_velocity(|a, x| if a == 1 && x[1] < -W / 2.0 { prof.velocity(x[0], x[2]) } else { 0.0 });
    f
}

/// Largest difference between the half grid's velocities and the full grid's at the same
/// points (z ≥ 0), per component, relative to the component's largest value; and the largest
/// |w| the full grid has on its mid-plane (0 for a symmetric flow).
fn mirror_difference(full: &Fluid, half: &Fluid) -> ([f64; 3], f64) {
    let nz_half = half.geo.nz;
    let mut out = [0.0; 3];
    let mut w_mid = 0.0f64;
    for (a, var) in [Var::U, Var::V, Var::W].into_iter().enumerate() {
        let (lf, lh) = (full.layout(var), half.layout(var));
        assert_eq!(lf.columns.len(), lh.columns.len());
        let (mut d, mut m) = (0.0f64, 0.0f64);
        for c in 0..lh.columns.len() as u32 {
            for k in 0..lh.nzv {
                let pf = slot_position(&full.geo, lf, c, k + nz_half);
                let ph = slot_position(&half.geo, lh, c, k);
                assert!((0..3).all(|i| (pf[i] - ph[i]).abs() < 1e-12), "{pf:?} vs {ph:?}");
                let (vf, vh) = (full.vel[a][lf.base(c) + k + nz_half], half.vel[a][lh.base(c) + k]);
                d = d.max((vf - vh).abs());
                m = m.max(vf.abs());
                if var == Var::W && k == 0 {
                    w_mid = w_mid.max(vf.abs());
                }
            }
        }
        out[a] = d / m.max(1e-300);
    }
    (out, w_mid)
}

fn assert_same(full: &Fluid, half: &Fluid, what: &str) {
    let (d, w_mid) = mirror_difference(full, half);
    println!("{what}: relative differences u, v, w {d:?}; full grid's max |w| on z = 0: {w_mid:e}");
    for (a, v) in d.iter().enumerate() {
        assert!(*v < 1e-8, "{what}, component {a}: relative difference {v:e}");
    }
    assert!(w_mid < 1e-8, "{what}: the full flow lost its symmetry (|w| = {w_mid:e} on z = 0)");
}

/// `steps` steps of Δt 0.02 on both grids.
fn step_both(full: &mut Fluid, half: &mut Fluid, steps: usize) {
    for _ in 0..steps {
        full.step(0.02);
        half.step(0.02);
    }
}

/// Re = 50 corner flow from the developed arms, 30 steps: the inertial start-up, advection in
/// both directions of every axis (the secondary flow of the turn), the inlet and the outlet.
#[test]
fn half_corner_flow_matches_the_full_one() {
    let full_geo = corner_geometry(12, 6.0, 6.0);
    let half_geo = upper_half(&full_geo).unwrap();
    assert_eq!((half_geo.nz, half_geo.origin[2]), (6, 0.0));
    let mut full = corner_fluid(full_geo);
    let mut half = corner_fluid(half_geo);
    assert_same(&full, &half, "corner, initial");
    step_both(&mut full, &mut half, 30);
    assert_same(&full, &half, "corner, 30 steps");
}

/// Periodic duct driven by a body force that varies in x, y and z (even in z).
#[test]
fn half_duct_flow_matches_the_full_one() {
    let full_geo = duct_geometry(12, 2.0);
    let half_geo = upper_half(&full_geo).unwrap();
    let mut full = Fluid::new(full_geo, cfg(1.0), None).unwrap();
    let mut half = Fluid::new(half_geo, cfg(1.0), None).unwrap();
    for f in [&mut full, &mut half] {
        let l = f.layout(Var::V).clone();
        let g = f.geo.clone();
        for c in 0..l.columns.len() as u32 {
            for k in 0..l.nzv {
                let p = slot_position(&g, &l, c, k);
                f.force[1][l.base(c) + k] =
                    1.0 + p[0] * 0.3 + (p[1] * 2.0 * std::f64::consts::PI).sin() * (1.0 - p[2] * p[2]);
            }
        }
    }
    step_both(&mut full, &mut half, 20);
    assert_same(&full, &half, "duct, 20 steps");
}

/// A capsule released in the corner at Re 50: node positions and velocities of the half-grid run
/// match the full-grid run, and the full run keeps the capsule on the mid-plane.
#[test]
fn half_grid_capsule_matches_the_full_one() {
    let text = |mirror: bool| {
        format!(
            r#"
name = "mirror"
[physics]
re = 50
[geometry]
kind = "corner"
inlet_length = 10
outlet_length = 6
mirror_z = {mirror}
[numerics]
cells_per_diameter = 16
# the grids agree to 1e-7 a only with the solves far below the default velocity tolerance
visc_tol = 1e-8
[output]
scalars_every = 1000
slice_interval = 0.0
[stop]
t_end = 0.6
[capsule]
ca = 0.15
bending = 0.015
kappa0 = -2.09
mesh_level = 3
[release]
distance = 4
count = 1
"#
        )
    };
    let run = |mirror: bool| {
        let case = common::case(&text(mirror));
        let mut sim = Simulation::from_case(&case).unwrap();
        let mut rec = common::memory_recorders();
        sim.run(&mut rec, &mut |_| {}).unwrap();
        sim
    };
    let (full, half) = (run(false), run(true));
    assert_eq!(full.fluid.steps, half.fluid.steps, "same step sequence");
    let (a, b) = (&full.capsules[0], &half.capsules[0]);
    let dx = a.x.iter().zip(&b.x).map(|(p, q)| (p - q).norm()).fold(0.0f64, f64::max);
    let dv = a.vel.iter().zip(&b.vel).map(|(p, q)| (p - q).norm()).fold(0.0f64, f64::max);
    let vmax = a.vel.iter().map(|v| v.norm()).fold(0.0f64, f64::max);
    let (sa, sb) = (a.scalars().unwrap(), b.scalars().unwrap());
    println!(
        "t = {:.3} ({} steps): max node offset {dx:e} a, max node velocity difference {dv:e} (max speed {vmax:.3}); \
         centroid z full {:e}, half {:e}; σ2 max {} vs {}",
        full.fluid.time, full.fluid.steps, sa.centroid[2], sb.centroid[2], sa.sigma2_max, sb.sigma2_max
    );
    assert!(dx < 1e-7, "node positions differ by {dx:e} a");
    assert!(dv < 1e-6 * vmax, "node velocities differ by {dv:e}");
    assert!(sa.centroid[2].abs() < 1e-9 && sb.centroid[2].abs() < 1e-9);
    assert!((sa.sigma2_max - sb.sigma2_max).abs() < 1e-6 * sa.sigma2_max);
}
