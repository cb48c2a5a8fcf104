//! Straight periodic duct against the exact series solution (REFERENCES.md):
//! convergence at second order, the centreline value, the held flow rate and the divergence.

use crate::common;

use capsule_view::fluid::grid::{Status, Var};
use capsule_view::fluid::slot_position;
use capsule_view::scene::{profile::DuctProfile, W};
use capsule_view::sim::StopReason;

struct DuctResult {
    l2: f64,
    centre: f64,
    max_div: f64,
    flux_err: f64,
    steps: u64,
}

/// Run the duct from a plug flow to a steady state and compare with the series at the
/// axial-velocity faces.
fn duct(re: f64, cpd: u32) -> DuctResult {
    let c = common::case(&format!(
        r#"
        name = "duct_test"
        [physics]
        re = {re}
        [geometry]
        kind = "duct"
        length = 1.0
        [numerics]
        cells_per_diameter = {cpd}
        initial = "rest"
        visc_tol = 1e-9
        [output]
        slice_interval = 0.0
        [stop]
        t_end = 400.0
        steady_tol = 1e-6
        "#
    ));
    let (sim, summary, rec) = common::run(&c);
    assert_eq!(summary.stop, StopReason::Steady, "Re {re}, {cpd} cells/D: no steady state");
    let f = &sim.fluid;
    let p = DuctProfile::new(W);
    let l = f.layout(Var::V);
    let (mut e2, mut n) = (0.0, 0.0);
    for (c, col) in l.columns.iter().enumerate() {
        if col.j != 0 || col.status != Status::Unknown {
            continue;
        }
        for k in 0..l.nzv {
            let x = slot_position(&f.geo, l, c as u32, k);
            let v = f.vel[1][l.base(c as u32) + k];
            e2 += (v - p.velocity(x[0], x[2])).powi(2);
            n += 1.0;
        }
    }
    // centreline: 4-point cubic interpolation in x and z of the axial faces to the axis
    let m = (c.n_across() / 2) as i32;
    let g = |i: i32, k: i32| f.vel[1][l.base(l.col_at(i, 0).unwrap()) + k as usize];
    let cub = |a: f64, b: f64, c: f64, d: f64| (-a + 9.0 * b + 9.0 * c - d) / 16.0;
    let rows: Vec<f64> = (m - 2..m + 2).map(|i| cub(g(i, m - 2), g(i, m - 1), g(i, m), g(i, m + 1))).collect();
    let centre = cub(rows[0], rows[1], rows[2], rows[3]);
    let mem = rec.memory.unwrap();
    let max_div = mem.iter().map(|(_, _, s)| s.max_divergence).fold(0.0, f64::max);
    let flux_err = mem
        .iter()
        .map(|(_, _, s)| (s.flow_rate_in - W * W).abs().max((s.flow_rate_out - W * W).abs()))
        .fold(0.0, f64::max);
    DuctResult { l2: (e2 / n).sqrt(), centre, max_div, flux_err, steps: summary.steps }
}

fn check(re: f64) {
    let r: Vec<DuctResult> = [8, 16, 32].iter().map(|&cpd| duct(re, cpd)).collect();
    let umax = 2.0962560;
    for (cpd, x) in [8, 16, 32].iter().zip(&r) {
        eprintln!(
            "Re {re}: {cpd} cells/D ({} across): steps {}, L2 error {:.4e}, centre {:.7} ({:+.3}%), max|div| {:.2e}, flux error {:.2e}",
            cpd * 3 / 2, x.steps, x.l2, x.centre, 100.0 * (x.centre - umax) / umax, x.max_div, x.flux_err
        );
    }
    let o1 = (r[0].l2 / r[1].l2).log2();
    let o2 = (r[1].l2 / r[2].l2).log2();
    eprintln!("Re {re}: observed orders {o1:.3} (12→24), {o2:.3} (24→48)");
    assert!(o1 > 1.8 && o2 > 1.8, "orders {o1} {o2}");
    // u_max/U within 0.5% at 24 cells across
    assert!((r[1].centre - umax).abs() / umax < 0.005, "centre {}", r[1].centre);
    for (x, cpd) in r.iter().zip([8.0, 16.0, 32.0]) {
        let h = W / (1.5 * cpd);
        // max |div u| after each projection within the default tolerance 1e-6 U/h
        assert!(x.max_div <= 1e-6 / h, "max div {}", x.max_div);
        // the flow rate is held exactly (round-off of the correction)
        assert!(x.flux_err < 1e-10, "flux error {}", x.flux_err);
    }
}

#[test]
fn duct_re1_converges_to_series_at_second_order() {
    check(1.0);
}

#[test]
fn duct_re50_converges_to_series_at_second_order() {
    check(50.0);
}

/// The acceleration hook: with the flow-rate control off, a uniform axial body force
/// G = 1/(0.0351442537 W²) per face must drive the duct to mean velocity 1 (the exact series
/// relation U = 0.0351442537 G W²/μ), and the flow must follow the force when it is removed.
#[test]
fn body_force_hook_drives_the_exact_flow_rate() {
    use capsule_view::fluid::{section_flux, Fluid, FluidConfig};
    use capsule_view::scene::duct_geometry;
    let geo = duct_geometry(24, 1.0);
    let cfg = FluidConfig::with_tolerances(1.0 / 3.0, 1e-9, 1e-8);
    let mut f = Fluid::new(geo, cfg, None).unwrap();
    let g = 1.0 / (0.0351442537 * W * W);
    f.force[1].iter_mut().for_each(|x| *x = g);
    let lv = f.layout(Var::V).clone();
    let mut q = 0.0;
    for _ in 0..400 {
        f.step(0.02);
        q = section_flux(&f.geo, &lv, &f.vel[1], 0).0;
    }
    let mean = q / (W * W);
    eprintln!("body force {g:.6}: mean velocity {mean:.6}");
    assert!((mean - 1.0).abs() < 0.005, "mean velocity {mean}");
    // switch the force off: the flow decays (viscous e-folding time W²Re_a/(2π²) ≈ 0.15)
    f.force[1].iter_mut().for_each(|x| *x = 0.0);
    for _ in 0..100 {
        f.step(0.02);
    }
    let q = section_flux(&f.geo, &lv, &f.vel[1], 0).0;
    assert!(q.abs() / (W * W) < 1e-3, "flow did not decay: {q}");
}

/// The mid-plane slice fields of the developed duct (the exact series on the faces) against the
/// series: the speed on z = 0 (mean of the two cells at ±h/2) at second order, the vorticity
/// ω_z = ∂v/∂x at second order inside (central differences) and first order in the cells next
/// to the walls (one-sided); no in-plane velocity across the duct.
#[test]
fn midplane_slice_fields_match_the_series() {
    use capsule_view::diagnostics::{MidPlane, SliceFields};
    let p = DuctProfile::new(W);
    let mut errs = Vec::new();
    for cpd in [8u32, 16] {
        let c = common::case(&format!(
            "name = \"slice\"\n[physics]\nre = 1.0\n[geometry]\nkind = \"duct\"\nlength = 1.0\n[numerics]\ncells_per_diameter = {cpd}\n[stop]\nt_end = 1.0\n"
        ));
        let sim = capsule_view::sim::Simulation::from_case(&c).unwrap();
        let fields = SliceFields { speed: true, velocity: true, pressure: false, vorticity: true };
        let mut plane = MidPlane::new(&sim.fluid.geo, fields);
        plane.update(&sim.fluid);
        let (h, w) = (plane.h, plane.width);
        let (mut e_speed, mut e_inner, mut e_wall, mut u_max) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for row in 0..plane.height {
            for px in 0..w {
                let k = row * w + px;
                let x = plane.corner[0] + (px as f64 + 0.5) * h;
                let d = 1e-6;
                let dvdx = (p.velocity(x + d, 0.0) - p.velocity(x - d, 0.0)) / (2.0 * d);
                e_speed = e_speed.max((plane.speed[k] as f64 - p.velocity(x, 0.0)).abs());
                let e = (plane.vorticity[k] as f64 - dvdx).abs();
                if px == 0 || px == w - 1 {
                    e_wall = e_wall.max(e);
                } else {
                    e_inner = e_inner.max(e);
                }
                u_max = u_max.max((plane.u[k] as f64).abs());
            }
        }
        println!("cpd {cpd}: speed {e_speed:.3e}, vorticity inside {e_inner:.3e}, next to the walls {e_wall:.3e}, |u| {u_max:.1e}");
        assert!(u_max < 1e-9, "no flow across the duct: {u_max}");
        errs.push((e_speed, e_inner, e_wall));
    }
    let (a, b) = (errs[0], errs[1]);
    assert!(a.0 / b.0 > 3.0, "speed error {:.3e} → {:.3e}: not second order", a.0, b.0);
    assert!(a.1 / b.1 > 3.0, "vorticity error inside {:.3e} → {:.3e}: not second order", a.1, b.1);
    assert!(a.2 / b.2 > 1.6, "vorticity error at the walls {:.3e} → {:.3e}: not first order", a.2, b.2);
    // the wall shear rate of the duct is ≈ 5 U0/a: the errors are small against it
    assert!(b.1 < 0.05 && b.2 < 1.0, "{b:?}");
}
