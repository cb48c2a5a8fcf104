//! Shear box (`scene::shear`): plane Couette flow between walls moving at ∓U_w, periodic in y,
//! free-slip planes in x.
//!
//! 1. The exact linear profile is a steady discrete solution: 50 steps at Re_a = 0.1 and 10
//!    keep it to round-off (≤ 1e-8 U_w), divergence-free.
//! 2. Start-up from rest against the exact sine series (`couette_startup`).

use capsule_view::fluid::grid::{Status, Var};
use capsule_view::fluid::ops::{divergence, Mac};
use capsule_view::fluid::{slot_position, Fluid, FluidConfig};
use capsule_view::scene::shear::{couette_startup, couette_velocity, shear_geometry};

fn config(re_a: f64) -> FluidConfig {
    FluidConfig::with_tolerances(re_a, 1e-11, 1e-11)
}

fn max_divergence(f: &Fluid) -> f64 {
    let m = Mac { p: f.layout(Var::P), u: f.layout(Var::U), v: f.layout(Var::V), w: f.layout(Var::W) };
    let mut div = vec![0.0; m.p.len()];
    divergence(&m, &f.vel, &mut div)
}

/// Max |velocity − reference(component, position)| over every non-fixed face, per component.
fn max_error(f: &Fluid, reference: impl Fn(usize, [f64; 3]) -> f64) -> [f64; 3] {
    let mut e = [0.0f64; 3];
    for (a, var) in [Var::U, Var::V, Var::W].into_iter().enumerate() {
        let l = f.layout(var);
        let (k0, k1) = l.k_range();
        for (c, col) in l.columns.iter().enumerate() {
            if col.status == Status::Fixed {
                continue;
            }
            for k in k0..k1 {
                let x = slot_position(&f.geo, l, c as u32, k);
                e[a] = e[a].max((f.vel[a][l.base(c as u32) + k] - reference(a, x)).abs());
            }
        }
    }
    e
}

#[test]
fn couette_profile_is_steady() {
    let u_w = 2.0;
    for re_a in [0.1, 10.0] {
        // 16 cells across Lz = 4 (h = 1/4), 24 × 16 in x and y
        let geo = shear_geometry(16, 4.0, 6.0, 4.0, u_w);
        assert_eq!((geo.rows[0].x1, geo.ny()), (24, 16));
        let g = geo.clone();
        let mut f = Fluid::new(geo, config(re_a), None).unwrap();
        f.set_velocity(|a, x| couette_velocity(&g, x)[a]);
        let exact = |a: usize, x: [f64; 3]| couette_velocity(&g, x)[a];
        let e0 = max_error(&f, exact);
        assert!(e0.iter().all(|e| *e <= 1e-14 * u_w), "Re_a {re_a}: initial profile changed by the projection {e0:?}");
        let dt = 0.5 * g.h / u_w;
        let mut div = 0.0f64;
        for _ in 0..50 {
            f.step(dt);
            div = div.max(max_divergence(&f));
        }
        let e = max_error(&f, exact);
        let rel = e.iter().fold(0.0f64, |m, x| m.max(*x)) / u_w;
        eprintln!(
            "steady Couette, Re_a {re_a}: 50 steps, max error {e:?} (relative {rel:.2e}), max|div| {div:.2e}, drive {}",
            f.drive
        );
        assert!(rel <= 1e-8, "Re_a {re_a}: error {e:?}");
        assert!(div <= 1e-8, "Re_a {re_a}: divergence {div:e}");
        assert_eq!(f.drive, 0.0);
    }
}

/// v(z, t) of the impulsively started walls against the series, max over the faces.
fn startup_errors(nz: usize, dt: f64, times: &[f64]) -> Vec<f64> {
    let (u_w, lz, re_a) = (1.0, 2.0, 1.0);
    let geo = shear_geometry(nz, lz, 0.0, 0.0, u_w);
    let mut f = Fluid::new(geo, config(re_a), None).unwrap();
    f.set_velocity(|_, _| 0.0);
    let mut out = Vec::new();
    for &t in times {
        let n = ((t - f.time) / dt).round() as usize;
        for _ in 0..n {
            f.step(dt);
        }
        assert!((f.time - t).abs() < 1e-9);
        let e = max_error(&f, |a, x| if a == 1 { couette_startup(u_w, lz, re_a, x[2], t) } else { 0.0 });
        assert!(e[0] < 1e-9 && e[2] < 1e-9, "cross-flow appeared: {e:?}");
        out.push(e[1] / u_w);
    }
    out
}

fn sci(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:.3e}")).collect::<Vec<_>>().join(", ")
}

/// Impulsive start at Re_a = 1 across Lz = 2 (slowest decay time Re_a Lz²/(4π²) = 0.10). The
/// error is spatial (a 4× smaller Δt changes it by < 5 %) and falls at second order: 16 → 32
/// cells divides it by ≥ 3.4 (order ≥ 1.75) from t = 0.1 on; at t = 0.05 the wall layer of the
/// impulsive start (thickness √(t/Re_a) ≈ 1.8 h at 16 cells) is not yet resolved and the
/// ratio is 3.3. Hence the tolerance at 16 cells: 1e-3 U_w from t = 0.1 on, 4e-3 at t = 0.05.
#[test]
fn startup_matches_series() {
    let times = [0.05, 0.1, 0.2, 0.4];
    let e: Vec<Vec<f64>> = [8, 16, 32].iter().map(|&nz| startup_errors(nz, 1e-3, &times)).collect();
    let fine_dt = startup_errors(16, 2.5e-4, &times);
    for (n, nz) in [8, 16, 32].iter().enumerate() {
        eprintln!("start-up, {nz} cells across, dt 1e-3: max|v − v_exact|/U_w at t = {times:?}: {}", sci(&e[n]));
    }
    eprintln!("start-up, 16 cells across, dt 2.5e-4: {}", sci(&fine_dt));
    for (m, t) in times.iter().enumerate() {
        let (o1, o2) = ((e[0][m] / e[1][m]).log2(), (e[1][m] / e[2][m]).log2());
        eprintln!("t = {t}: observed order 8→16 {o1:.2}, 16→32 {o2:.2}");
        assert!((fine_dt[m] - e[1][m]).abs() < 0.05 * e[1][m], "t {t}: time error not negligible");
        assert!(e[1][m] < if *t < 0.1 { 4e-3 } else { 1e-3 }, "t {t}: error {:e} at 16 cells", e[1][m]);
        if *t >= 0.1 {
            assert!(o2 >= 1.75, "t {t}: order {o2:.2} (16 → 32)");
        }
    }
}

/// A divergence-free 3D disturbance of the Couette flow (projected by `set_velocity`) decays
/// back to it: moving walls, free-slip planes and advection together, with the multigrid still
/// converging in a few cycles and the flow divergence-free at every step.
#[test]
fn disturbance_relaxes_to_couette() {
    use std::f64::consts::PI;
    let u_w = 2.0;
    let geo = shear_geometry(16, 4.0, 4.0, 4.0, u_w);
    let g = geo.clone();
    let mut f = Fluid::new(geo, config(1.0), None).unwrap();
    let exact = |a: usize, x: [f64; 3]| couette_velocity(&g, x)[a];
    f.set_velocity(|a, x| {
        let (sx, sy, sz) = ((PI * x[0] / 4.0).sin(), (PI * x[1] / 2.0).cos(), (PI * (x[2] / 4.0 + 0.5)).sin());
        exact(a, x) + 0.3 * u_w * [sy * sz, sx * sz, sx * sy][a]
    });
    let e0 = max_error(&f, exact).iter().fold(0.0f64, |m, x| m.max(*x));
    let (dt, mut div, mut cycles) = (0.5 * g.h / (1.5 * u_w), 0.0f64, 0u32);
    while f.time < 4.0 - 1e-9 {
        let st = f.step(dt);
        div = div.max(max_divergence(&f));
        cycles = cycles.max(st.pressure.cycles).max(st.visc.iter().map(|s| s.cycles).max().unwrap_or(0));
    }
    let e = max_error(&f, exact).iter().fold(0.0f64, |m, x| m.max(*x));
    eprintln!(
        "disturbance: {e0:.3e} → {e:.3e} U at t = 4 ({} steps), max|div| {div:.2e}, max cycles {cycles}",
        f.steps
    );
    assert!(e < 0.15 * e0, "disturbance did not decay: {e0:e} → {e:e}");
    assert!(div <= 1e-8, "divergence {div:e}");
    assert!(cycles <= 14, "multigrid needed {cycles} cycles");
}
