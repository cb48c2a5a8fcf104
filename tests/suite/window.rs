//! The fine window (`numerics.window`, docs/adaptive.md) at reduced size: a pair through a
//! short corner (16 cells per diameter, level-2 membranes, half grid), windowed and uniform
//! from the same base flow; the window without capsules; a margin too small; bad settings.

use crate::common;
use capsule_view::fluid::window::{Window, WindowBox};
use capsule_view::sim::{base, Simulation};

/// Two capsules, Ca 0.15 (level 2 folds at Ca 0.35), Re 50, from the steady flow (`window` is appended to `[numerics]`).
fn pair_text(window: &str) -> String {
    format!(
        r#"name = "window_pair"
[physics]
re = 50.0
[geometry]
kind = "corner"
inlet_length = 8.0
outlet_length = 8.0
mirror_z = true
[numerics]
cells_per_diameter = 16
initial = "steady"
{window}
[output]
slice_interval = 0.0
mesh_interval = 0.5
[stop]
t_end = 4.0
[capsule]
ca = 0.15
bending = 0.015
kappa0 = -2.09
mesh_level = 2
[release]
distance = 4.0
count = 2
spacing = 0.25
"#
    )
}

const BASE_TOL: &str = "[numerics.window]\nmargin = 3.0\nbase_tol = 1e-4";

/// Largest relative difference of the reduced area, and largest centroid distance (a), between
/// two runs' capsule records at the same steps.
fn differences(
    a: &[(u64, f64, Vec<capsule_view::diagnostics::CapsuleScalars>)],
    b: &[(u64, f64, Vec<capsule_view::diagnostics::CapsuleScalars>)],
) -> (f64, f64, usize) {
    let (mut da, mut dx, mut n) = (0.0f64, 0.0f64, 0);
    for (ra, rb) in a.iter().zip(b.iter()) {
        assert_eq!(ra.0, rb.0, "the runs took the same steps");
        for (ca, cb) in ra.2.iter().zip(rb.2.iter()) {
            da = da.max(((ca.reduced_area - cb.reduced_area) / ca.reduced_area).abs());
            let d: f64 = (0..3).map(|k| (ca.centroid[k] - cb.centroid[k]).powi(2)).sum();
            dx = dx.max(d.sqrt());
            n += 1;
        }
    }
    (da, dx, n)
}

/// Largest |∇·u| over the solved cells of `f` for the velocity `vel` (on `f`'s layouts).
fn max_divergence(f: &capsule_view::fluid::Fluid, vel: &[Vec<f64>; 3]) -> f64 {
    use capsule_view::fluid::grid::Var;
    let m = capsule_view::fluid::ops::Mac {
        p: f.layout(Var::P),
        u: f.layout(Var::U),
        v: f.layout(Var::V),
        w: f.layout(Var::W),
    };
    let mut div = vec![0.0; f.p.len()];
    capsule_view::fluid::ops::divergence(&m, vel, &mut div);
    let lp = f.layout(Var::P);
    lp.unknown.iter().flat_map(|&c| div[lp.base(c)..lp.base(c) + lp.nzv].iter()).fold(0.0f64, |m, v| m.max(v.abs()))
}

#[test]
fn windowed_pair_matches_the_uniform_run_and_resumes_bit_for_bit() {
    let windowed = common::case(&pair_text(BASE_TOL));
    // the uniform run starts from the same base flow (its base case is the same)
    let mut uniform = windowed.clone();
    uniform.numerics.window = None;
    let b = base::base_flow(&windowed, &mut |_| {}).unwrap();

    let mut u = Simulation::from_case_with_base(&uniform, Some(b.clone()), &mut |_| {}).unwrap();
    let mut rec_u = common::memory_recorders();
    let su = u.run(&mut rec_u, &mut |_| {}).unwrap();

    let mut w = Simulation::from_case_with_base(&windowed, Some(b.clone()), &mut |_| {}).unwrap();
    w.checkpoint_every = Some(2.0);
    let mut rec_w = common::memory_recorders();
    rec_w.checkpoint_memory = Some(Vec::new());
    let sw = w.run(&mut rec_w, &mut |_| {}).unwrap();
    assert_eq!(su.steps, sw.steps, "same step sizes");
    assert!(w.regrids >= 4, "the window followed the capsules ({} regrids)", w.regrids);
    assert_eq!(w.capsules.len(), 2);
    let win = w.fluid.window().unwrap().clone();
    assert_eq!(win.boxes.len(), 2, "one box per capsule");
    let active: usize = w.fluid.layout(capsule_view::fluid::grid::Var::P).unknown.len();
    let all: usize = u.fluid.layout(capsule_view::fluid::grid::Var::P).unknown.len();
    assert!(active < all, "the window solves fewer cells ({active} of {all} columns)");

    let (ca, cw) = (rec_u.capsule_memory.as_ref().unwrap(), rec_w.capsule_memory.as_ref().unwrap());
    let (da, dx, n) = differences(ca, cw);
    println!(
        "window margin 3 a: {} regrids, {active} of {all} columns; over {n} records: max |ΔA|/A = {da:.2e}, max |Δx_c| = {dx:.2e} a; wall {:.1} s uniform, {:.1} s windowed",
        w.regrids, su.wall_seconds, sw.wall_seconds
    );
    // the issue's budget for a passage metric is 0.1 %; the reduced area is held far tighter
    assert!(n > 20 && da < 2e-4, "reduced area moved by {da:.2e} (relative)");
    assert!(dx < 2e-3, "centroids moved by {dx:.2e} a");

    // a run continued from the mid-run checkpoint takes the same steps, bit for bit
    let states = rec_w.checkpoint_memory.take().unwrap();
    let (mid, end) = (&states[0], states.last().unwrap());
    let mut r = Simulation::resume_with_base(&windowed, mid.clone(), Some(b)).unwrap();
    let mut rec_r = common::memory_recorders();
    rec_r.checkpoint_memory = Some(Vec::new());
    r.checkpoint_every = Some(2.0);
    r.run(&mut rec_r, &mut |_| {}).unwrap();
    let end_r = rec_r.checkpoint_memory.take().unwrap().pop().unwrap();
    assert_eq!(end_r.fluid.steps, end.fluid.steps);
    assert!(end_r == *end, "the resumed windowed run's final state differs");
}

#[test]
fn window_without_capsules_holds_the_base_flow_and_stays_divergence_free() {
    // tight viscous solves and a base flow steady to 1e-6: what is left is the window's doing
    let text = pair_text("visc_tol = 1e-9\n[numerics.window]\nmargin = 3.0\nbase_tol = 1e-6");
    let case = common::case(&text);
    let b = base::base_flow(&case, &mut |_| {}).unwrap();
    let mut empty = case.clone();
    empty.capsule = None;
    empty.release = None;
    empty.numerics.window = None;
    let mut sim = Simulation::from_case_with_base(&empty, Some(b.clone()), &mut |_| {}).unwrap();
    let f = &mut sim.fluid;
    let h = f.geo.h;
    let ny = f.geo.ny() as i32;
    let dt = 0.4 * h / 2.2;
    let mut worst_div = 0.0f64;
    let mut worst_dev = 0.0f64;
    for k in 0..12 {
        // a box that walks down the primary arm and back, 8-cell blocks
        let j0 = 8 * ((k * 5) % 8);
        let w = Window { boxes: vec![WindowBox { i0: -8, i1: 64, j0, j1: (j0 + 24).min(ny) }] };
        let st = f.set_window(w).unwrap().expect("a new window");
        assert!(st.residual <= st.target, "the regrid's projection converged");
        let d = max_divergence(f, &f.vel);
        worst_div = worst_div.max(d * h);
        for _ in 0..5 {
            f.step(dt);
        }
        for a in 0..3 {
            let dev = f.vel[a].iter().zip(b.vel[a].iter()).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            worst_dev = worst_dev.max(dev);
        }
    }
    println!("12 regrids × 5 steps without capsules: max |div u| h = {worst_div:.2e} after each regrid, max |u − u_b| = {worst_dev:.2e} U0");
    assert!(worst_div <= case.numerics.div_tol * 1.0001, "divergence after a regrid {worst_div:.2e} (U0, × h)");
    // the base flow is steady to 1e-6 U0²/a: 60 steps of ≈ 0.023 a/U0 move it by < 2e-6
    assert!(worst_dev < 1e-5, "the held and solved cells drifted from the base flow by {worst_dev:.2e} U0");
}

#[test]
fn a_margin_too_small_stops_with_a_diagnosis_and_bad_settings_are_refused() {
    // the boxes round out to whole blocks (0.5 a here): as the capsules travel, their extreme
    // nodes come within 3 cells of an edge
    let case = common::case(&pair_text("[numerics.window]\nmargin = 0.01\nbase_tol = 1e-4"));
    let Err(e) = Simulation::from_case(&case).and_then(|mut s| s.run(&mut common::memory_recorders(), &mut |_| {}))
    else {
        panic!("a window that cuts the kernel runs to its end");
    };
    let msg = e.to_string();
    assert!(msg.contains("fine window's edge") && msg.contains("numerics.window.margin"), "{msg}");

    let bad = pair_text(BASE_TOL).replace("initial = \"steady\"", "initial = \"developed\"");
    let e = capsule_view::case::Case::parse(&bad, "test").expect_err("refused");
    assert!(e.to_string().contains("numerics.initial"), "{e}");
    let bad = pair_text("[numerics.window]\nmargin = -1.0");
    let e = capsule_view::case::Case::parse(&bad, "test").expect_err("refused");
    assert!(e.to_string().contains("numerics.window.margin"), "{e}");
}

#[test]
fn a_base_flow_interpolated_from_a_coarser_grid_converges_to_the_fine_one() {
    // Re 0.01 (a base flow in a few dozen steps): the steady empty corner at 8, 16 and 32 cells
    // per diameter, the coarser two interpolated to the next grid and projected there
    let text = |n: u32| {
        pair_text("[numerics.window]\nmargin = 3.0\nbase_tol = 1e-6")
            .replace("re = 50.0", "re = 0.01")
            .replace("cells_per_diameter = 16", &format!("cells_per_diameter = {n}"))
            .split("[capsule]")
            .next()
            .unwrap_or_default()
            .to_string()
    };
    let case = |n: u32| common::case(&text(n));
    let flows: Vec<_> = [8, 16, 32].iter().map(|&n| base::base_flow(&case(n), &mut |_| {}).unwrap()).collect();
    let mut errors = Vec::new();
    for (k, n) in [16u32, 32].into_iter().enumerate() {
        let mut fine = case(n);
        fine.numerics.window.as_mut().unwrap().base_cells_per_diameter = Some(n / 2);
        fine.validate().unwrap();
        let coarse = base::coarse_case(&fine).expect("a coarse case");
        assert_eq!(coarse.numerics.cells_per_diameter, n / 2);
        let p = base::prolonged(&fine, &coarse, flows[k].clone()).unwrap();
        let exact = &flows[k + 1];
        // divergence-free on the fine grid, as a base flow must be
        let sim = Simulation::from_case_with_base(&fine, Some(p.clone()), &mut |_| {}).unwrap();
        let f = &sim.fluid;
        let h = f.geo.h;
        let d = max_divergence(f, &p.vel);
        assert!(d * h <= fine.numerics.div_tol * 1.0001, "interpolated base flow: max |div u| h = {:.2e}", d * h);
        // root-mean-square and largest difference from the fine grid's own steady flow, over
        // all slots and over those more than 1 a from the re-entrant corner's edge (where the
        // flow is singular: u ~ r^0.54, so no grid converges there at second order)
        let geo = &f.geo;
        let arm = geo.rows[0].x1;
        let jc = geo.rows.iter().position(|r| r.x1 > arm).expect("a corner");
        let edge = [geo.origin[0] + arm as f64 * h, geo.origin[1] + jc as f64 * h];
        let vars =
            [capsule_view::fluid::grid::Var::U, capsule_view::fluid::grid::Var::V, capsule_view::fluid::grid::Var::W];
        let (mut sq, mut cnt, mut worst) = (0.0f64, 0usize, 0.0f64);
        let (mut sq_far, mut cnt_far, mut worst_far) = (0.0f64, 0usize, 0.0f64);
        for (a, &var) in vars.iter().enumerate() {
            let l = f.layout(var);
            for (c, _) in l.columns.iter().enumerate() {
                for k in 0..l.nzv {
                    let idx = l.base(c as u32) + k;
                    let e = (p.vel[a][idx] - exact.vel[a][idx]).abs();
                    let x = capsule_view::fluid::slot_position(geo, l, c as u32, k);
                    sq += e * e;
                    cnt += 1;
                    worst = worst.max(e);
                    if (x[0] - edge[0]).hypot(x[1] - edge[1]) > 1.0 {
                        sq_far += e * e;
                        cnt_far += 1;
                        worst_far = worst_far.max(e);
                    }
                }
            }
        }
        let far = (sq_far / cnt_far as f64).sqrt();
        let rms = (sq / cnt as f64).sqrt();
        println!(
            "base flow {} → {n} cells per diameter: rms |u − u_{n}| = {rms:.3e} U0, max {worst:.3e} U0; more than 1 a from the corner's edge rms {far:.3e}, max {worst_far:.3e}; max |div u| h = {:.1e}",
            n / 2,
            d * h
        );
        errors.push((rms, far, worst_far));
    }
    // the re-entrant corner's singularity sets the order: the L2 error of a grid solution
    // falls as H^(2λ) ≈ H^1.09 there (λ = 0.5445, the 270° corner), and it pollutes the rest
    let order = (errors[0].0 / errors[1].0).log2();
    let order_far = (errors[0].1 / errors[1].1).log2();
    println!(
        "observed order of the interpolated base flow (rms): {order:.2}; more than 1 a from the edge {order_far:.2}"
    );
    assert!(order > 1.09, "the interpolated base flow converges at order {order:.2} (rms errors {errors:?})");
    assert!(order_far > 1.3, "away from the corner's edge at order {order_far:.2} (rms errors {errors:?})");
    assert!(errors[1].2 < 0.02, "16 → 32 away from the corner's edge: max error {:.3e} U0", errors[1].2);
}

#[test]
fn interpolation_to_a_finer_grid_is_second_order_on_a_smooth_flow() {
    // the developed flow of the square duct (the series, smooth, zero on the walls) sampled on
    // a coarse grid and interpolated to a grid finer by 2 ([`Fluid::prolong_from`]): the
    // difference from the series on the fine faces falls as H²
    use capsule_view::fluid::{grid::Var, slot_position, Fluid, FluidConfig};
    use capsule_view::scene::{duct_geometry, profile::DuctProfile, W};
    let p = DuctProfile::new(W);
    let sampled = |n: usize| {
        let mut f = Fluid::new(duct_geometry(n, 2.0), FluidConfig::with_tolerances(1.0, 1e-10, 1e-10), None).unwrap();
        let l = f.layout(Var::V).clone();
        for c in 0..l.columns.len() {
            for k in 0..l.nzv {
                let x = slot_position(&f.geo, &l, c as u32, k);
                f.vel[1][l.base(c as u32) + k] = p.velocity(x[0], x[2]);
            }
        }
        f
    };
    let mut errors = Vec::new();
    for n in [6usize, 12, 24] {
        let c = sampled(n);
        let mut f = sampled(2 * n);
        f.vel[1].iter_mut().for_each(|v| *v = 0.0);
        f.prolong_from(&c).unwrap();
        let l = f.layout(Var::V);
        let mut worst = 0.0f64;
        for c in 0..l.columns.len() {
            for k in 0..l.nzv {
                let x = slot_position(&f.geo, l, c as u32, k);
                worst = worst.max((f.vel[1][l.base(c as u32) + k] - p.velocity(x[0], x[2])).abs());
            }
        }
        let across = f.vel[0].iter().chain(f.vel[2].iter()).fold(0.0f64, |m, v| m.max(v.abs()));
        println!("duct profile {n} → {} across: max error {worst:.3e} U0, max |u|, |w| = {across:.1e}", 2 * n);
        assert!(across < 1e-8, "the interpolated flow crosses the duct: {across:.1e}");
        errors.push(worst);
    }
    for e in errors.windows(2) {
        let order = (e[0] / e[1]).log2();
        assert!(order > 1.8, "interpolation converges at order {order:.2} ({errors:?})");
    }
}
