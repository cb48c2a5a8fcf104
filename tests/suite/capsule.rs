//! Capsules in flow: rest state, periodic straight duct, instability diagnosis.

use crate::common;

use capsule_view::error::Error;
use capsule_view::sim::Simulation;

fn duct_case(ca: f64, re: f64, t_end: f64, extra: &str) -> String {
    format!(
        r#"
name = "capsule_test"
[physics]
re = {re}
[geometry]
kind = "duct"
length = 8.0
[numerics]
cells_per_diameter = 16
{extra}
[output]
slice_interval = 0.0
[stop]
t_end = {t_end}
[capsule]
ca = {ca}
bending = 0.015
kappa0 = -2.09
mesh_level = 3
position = [0.0, 2.0, 0.0]
"#
    )
}

/// A prestressed capsule (κ0 = −2.09 puts a uniform normal load of 25.8 Eb/a³ on the sphere) in
/// fluid at rest: the load is balanced by a pressure jump, and the only motion is the spurious
/// current of the discretisation. Bound: node speeds below 1e-3 of the load's velocity scale
/// Eb·25.8/(Ca·a) (the speed an unbalanced load would drive) and a centroid drift below 1e-3 a
/// after 100 steps.
/// Max node speed over 100 steps of Δt 0.01 in fluid at rest, centroid drift, the last scalars.
fn rest_run(capsule_extra: &str) -> (f64, f64, capsule_view::diagnostics::CapsuleScalars) {
    let text = duct_case(0.15, 1.0, 1.0, "initial = \"rest\"")
        .replace("mesh_level = 3", &format!("mesh_level = 3\n{capsule_extra}"));
    let case = common::case(&text);
    let mut sim = Simulation::from_case(&case).unwrap();
    sim.fluid.cfg.flux_target = None;
    sim.fluid.set_velocity(|_, _| 0.0);
    let c0 = sim.capsule_scalars().unwrap()[0];
    let mut max_speed = 0.0f64;
    for _ in 0..100 {
        sim.step(0.01).unwrap();
        let s = sim.capsules[0].vel.iter().map(|v| v.norm()).fold(0.0, f64::max);
        max_speed = max_speed.max(s);
    }
    let c1 = sim.capsule_scalars().unwrap()[0];
    let drift = (0..3).map(|k| (c1.centroid[k] - c0.centroid[k]).powi(2)).sum::<f64>().sqrt();
    (max_speed, drift, c1)
}

#[test]
fn capsule_at_rest_stays_at_rest() {
    let scale = 0.015 * 25.83 / 0.15;
    // the fitted operator (default) and the energy-based one, whose 12 valence-5 nodes carry an
    // O(Eb) residual point force on the sphere (docs/validation.md §5): a larger spurious current
    for (op, bound) in [("fitted", 1e-3), ("energy", 5e-3)] {
        let (max_speed, drift, c1) = rest_run(&format!("bending_operator = \"{op}\""));
        println!(
            "rest, {op} bending: max node speed {max_speed:.3e} U0 ({:.3e} of the load scale {scale:.3}), centroid drift {drift:.3e} a, volume drift {:.3e}, σ2 max {:.3e}",
            max_speed / scale,
            c1.volume_drift,
            c1.sigma2_max
        );
        assert!(max_speed < bound * scale, "{op}: spurious speed {max_speed}");
        assert!(drift < 1e-3, "{op}: centroid drift {drift}");
        assert!(c1.volume_drift.abs() < 1e-3);
    }
}

/// Reduced straight-duct run (16 cells per diameter, 642-node membrane, t = 6): the capsule stays
/// on the axis, keeps its volume, and moves faster than the mean flow but slower than the
/// centreline (2.096 U0) — a capsule of confinement 2/3 samples the fast core of the profile.
/// Full-size values and their grid dependence: docs/validation.md §7.
#[test]
fn capsule_in_straight_duct() {
    let case = common::case(&duct_case(0.15, 1.0, 6.0, ""));
    let (sim, summary, rec) = common::run(&case);
    let caps = rec.capsule_memory.unwrap();
    let (_, t_last, last) = caps.last().unwrap();
    let s = last[0];
    // speed over the last unit of time
    let late: Vec<f64> = caps.iter().filter(|(_, t, _)| *t > t_last - 1.0).map(|(_, _, c)| c[0].speed).collect();
    let spread =
        late.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - late.iter().cloned().fold(f64::INFINITY, f64::min);
    println!(
        "duct Ca 0.15 Re 1: {} steps, V = {:.5} U0 (spread over the last 1 a/U0: {spread:.2e}), long axis {:.4}, σ2 max {:.4}, volume drift {:.3e}, off-axis ({:.2e}, {:.2e}), near-wall max {}",
        summary.steps, s.speed, s.axes[0], s.sigma2_max, s.volume_drift, s.centroid[0], s.centroid[2], sim.max_near_wall
    );
    assert!(s.speed > 1.0 && s.speed < 2.096, "speed {}", s.speed);
    assert!(spread < 0.01 * s.speed, "not settling: spread {spread}");
    // flow and icosphere are mirror-symmetric about x = 0 and z = 0: the capsule stays on the
    // axis to round-off (it drifted off it while the advection scheme was asymmetric,
    // docs/validation.md §9)
    assert!(s.centroid[0].abs() < 1e-8 && s.centroid[2].abs() < 1e-8, "off axis {:?}", s.centroid);
    assert!(s.velocity[0].abs() < 1e-8 && s.velocity[2].abs() < 1e-8);
    assert!(s.volume_drift.abs() < 0.01, "volume drift {}", s.volume_drift);
    assert!(s.axes[0] > 1.0, "elongated along the flow");
    assert_eq!(sim.max_near_wall, 0);
    // the energy-based bending operator gives the same capsule to the discretisation error
    let energy = common::case(
        &duct_case(0.15, 1.0, 6.0, "").replace("mesh_level = 3", "mesh_level = 3\nbending_operator = \"energy\""),
    );
    let (_, _, rec_e) = common::run(&energy);
    let e = rec_e.capsule_memory.unwrap().last().unwrap().2[0];
    println!(
        "energy bending: V = {:.5} U0 ({:+.2} %), long axis {:.4}, reduced area {:.4} (fitted {:.4})",
        e.speed,
        100.0 * (e.speed / s.speed - 1.0),
        e.axes[0],
        e.reduced_area,
        s.reduced_area
    );
    assert!((e.speed / s.speed - 1.0).abs() < 0.01, "V {} vs {}", e.speed, s.speed);
    assert!((e.reduced_area - s.reduced_area).abs() < 0.01);
}

/// An explicit membrane step far beyond its (heuristic) limit blows up and is stopped with a
/// diagnosis that names the capsule.
#[test]
fn membrane_instability_is_diagnosed() {
    // Ca = 0.002 with 10× the explicit membrane limits (and a large fluid CFL)
    let case = common::case(&duct_case(
        0.002,
        1.0,
        3.0,
        "membrane_limit = \"heuristic\"\nmembrane_cfl = [10.0, 10.0]\ncfl = 0.8\ndt_max = 1.0",
    ));
    let mut sim = Simulation::from_case(&case).unwrap();
    let mut rec = common::memory_recorders();
    let err = sim.run(&mut rec, &mut |_| {}).expect_err("must go unstable");
    let msg = err.to_string();
    println!("{msg}");
    assert!(matches!(err, Error::Unstable { .. }), "{err:?}");
    assert!(msg.contains("capsule 0"), "{msg}");
    // the scalars up to the failure were delivered
    assert!(!rec.capsule_memory.unwrap().is_empty());
}

/// Reduced shear-flow validation: Ca_E = 0.1 (ca = 0.3 on Gs), 8 cells per diameter, 642-node
/// membrane, gap 8 a, t = 6/γ̇ (D settles by t ≈ 3). The published D∞ is 0.384 (Ramanujan &
/// Pozrikidis, ±4 % between codes). Measured here: 0.395 at 8 cells per diameter (+2.9 %); the
/// full table (docs/validation.md §8) shows the first-order grid error changes sign across Ca, so
/// this point is checked at the issue's 5 % and the lower-Ca points only in the recorded runs.
#[test]
fn capsule_in_shear_reaches_published_deformation() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/cases/shear_ca0.3.toml")).unwrap();
    let case = common::case(&text).with_cells_per_diameter(Some(8)).unwrap();
    let mut case = case;
    case.stop.t_end = 6.0;
    let (sim, summary, rec) = common::run(&case);
    let caps = rec.capsule_memory.unwrap();
    let late: Vec<f64> = caps.iter().filter(|(_, t, _)| *t >= 4.0).map(|(_, _, c)| c[0].taylor_d).collect();
    let d = late.iter().sum::<f64>() / late.len() as f64;
    let spread =
        late.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - late.iter().cloned().fold(f64::INFINITY, f64::min);
    let last = caps.last().unwrap().2[0];
    println!(
        "shear Ca_E 0.1, 8 cpd: {} steps, D∞ = {d:.4} (published 0.384, {:+.1} %), spread over t ≥ 4: {spread:.2e}, volume drift {:.2e}, centroid ({:.1e}, {:.1e}, {:.1e})",
        summary.steps,
        100.0 * (d / 0.384 - 1.0),
        last.volume_drift,
        last.centroid[0],
        last.centroid[1],
        last.centroid[2]
    );
    assert!((d / 0.384 - 1.0).abs() < 0.05, "D∞ = {d}");
    assert!(spread < 0.01 * d, "D not steady: spread {spread}");
    assert!(last.volume_drift.abs() < 0.01, "volume drift {}", last.volume_drift);
    // the capsule stays at the centre of the box (the undisturbed flow is zero there)
    assert!(last.centroid.iter().all(|c| c.abs() < 0.05), "{:?}", last.centroid);
    assert_eq!(sim.max_near_wall, 0);
}

/// The study's force weighting (`force_area = "current"`, forces × J = λ1λ2 per triangle)
/// reaches the capsule from the case file: at Ca 0.35, Re 50 in the duct (16 cells per diameter,
/// 642 nodes, t = 4) its membrane is stiffer where the area grew, so the capsule stretches less
/// than under the consistent law — docs/validation.md §10 measured A 1.21 against 1.31 at
/// t ≈ 2 (level 4). Both stay on the axis and keep their volume.
#[test]
fn study_force_weighting_stiffens_the_capsule_in_the_duct() {
    let run = |force_area: &str| {
        // on the axis to 1e-8: the solves well below the default velocity tolerance (1e-4 U0),
        // whose red–black ordering leaves an asymmetry of its own size
        let text = duct_case(0.35, 50.0, 4.0, "visc_tol = 1e-7")
            .replace("mesh_level = 3", &format!("mesh_level = 3\nforce_area = \"{force_area}\""));
        let (_, _, rec) = common::run(&common::case(&text));
        rec.capsule_memory.unwrap().last().unwrap().2[0]
    };
    let (reference, current) = (run("reference"), run("current"));
    println!(
        "Ca 0.35, Re 50, t = 4: A = {:.4} (reference area) vs {:.4} (current area); V = {:.4} vs {:.4}; σ2 max {:.3} vs {:.3}",
        reference.reduced_area,
        current.reduced_area,
        reference.speed,
        current.speed,
        reference.sigma2_max,
        current.sigma2_max
    );
    assert!(reference.reduced_area - 1.0 > 1.2 * (current.reduced_area - 1.0), "{reference:?} vs {current:?}");
    for c in [reference, current] {
        assert!(c.reduced_area > 1.02, "the capsule must deform: {c:?}");
        assert!(c.centroid[0].abs() < 1e-8 && c.centroid[2].abs() < 1e-8, "off axis {:?}", c.centroid);
        assert!(c.volume_drift.abs() < 0.01);
    }
}

/// The spectral membrane limit brackets the stability edge of the explicit node update: a stiff
/// capsule (Ca 0.005, where the membrane, not the CFL, bounds Δt) runs stably at the default
/// fraction 0.5 of the estimated edge 1/Λ, with the limit active and σ2 small, and goes unstable
/// at 4× that, twice the estimated edge: mesh-scale oscillations that saturate (σ2 max 0.43 by
/// t = 0.15, against 0.02 when stable) and pump volume until the drift limit (1 % here) stops
/// the run with a diagnosis. Λ ∝ 1/Ca, so the test is the same at every Ca.
#[test]
fn spectral_limit_brackets_the_stability_edge() {
    let run = |spectral_cfl: f64, t_end: f64| {
        let extra = format!("spectral_cfl = {spectral_cfl}\nmax_volume_drift = 0.01");
        let case = common::case(&duct_case(0.005, 1.0, t_end, &extra));
        let mut sim = Simulation::from_case(&case).unwrap();
        let mut rec = common::memory_recorders();
        let out = sim.run(&mut rec, &mut |_| {});
        let rate = sim.capsules.first().map(|c| c.spectral_rate).unwrap_or(0.0);
        let sigma = sim.capsule_scalars().ok().and_then(|s| s.first().map(|c| c.sigma2_max)).unwrap_or(f64::NAN);
        (out, sim.dt_spectral, sim.fluid.steps, rate, sigma)
    };
    let (ok, dt, steps, rate, sigma) = run(0.5, 0.4);
    let summary = ok.expect("stable at half the estimated edge");
    println!("spectral_cfl 0.5: Λ = {rate:.4e}, Δt = {dt:.4e}, {steps} steps, σ2 max {sigma:.4}, {:?}", summary.stop);
    // the membrane limit is the binding one (the CFL step here is 0.024)
    assert!(dt < 0.01 && (dt - 0.5 / rate).abs() < 1e-12 * dt, "Δt {dt} vs 0.5/Λ {}", 0.5 / rate);
    assert!(steps as f64 > 0.4 / dt * 0.9, "{steps} steps at Δt {dt}");
    assert!(sigma < 0.1, "σ2 max {sigma} at half the edge");
    let (bad, dt2, steps2, _, _) = run(2.0, 3.0);
    println!("spectral_cfl 2.0: Δt = {dt2:.4e}, {steps2} steps, {bad:?}");
    let err = bad.expect_err("unstable at twice the estimated edge");
    assert!(matches!(err, Error::Unstable { .. }), "{err:?}");
    assert!(err.to_string().contains("capsule 0"), "{err}");
}

/// The creep of the study's resolution (docs/stability.md §2, §8): at 32 cells per diameter and
/// 2562 nodes, Ca 0.35, Re 50, study's force weighting, the compressed triangles on the rear
/// band crushed (smallest angle 40° → 9° by t = 14) and an edge folded at t = 14.8 with the
/// plain IB node velocity. With the default mesh-scale mobility the mesh must stay healthy to
/// t = 16: no fold, smallest angle above 38° and not falling, at the CFL step.
#[test]
fn mesh_scale_mobility_holds_the_compressed_rear_at_the_study_resolution() {
    let text = duct_case(0.35, 50.0, 16.0, "cells_per_diameter = 32")
        .replace("cells_per_diameter = 16\n", "")
        .replace("length = 8.0", "length = 8.0\nmirror_z = true")
        .replace("mesh_level = 3", "mesh_level = 4\nforce_area = \"current\"");
    let case = common::case(&text);
    assert_eq!(case.numerics.cells_per_diameter, 32);
    assert!(case.numerics.mesh_mobility > 0.0, "the default holds the mesh");
    let (sim, summary, rec) = common::run(&case);
    let caps = rec.capsule_memory.unwrap();
    let at = |t: f64| caps.iter().find(|(_, ts, _)| *ts >= t).map(|(_, _, c)| c[0]).unwrap();
    let (early, last) = (at(4.0), caps.last().unwrap().2[0]);
    println!(
        "32/L4 Ca 0.35 Re 50 (current weighting), {} steps to t = {:.2}: smallest angle {:.2}° (t 4) → {:.2}°, A {:.4}, V {:.4}, σ2 max {:.4}, Δt {:.3e}",
        summary.steps, summary.sim_time, early.min_angle, last.min_angle, last.reduced_area, last.speed, last.sigma2_max, sim.dt_spectral
    );
    assert!(summary.sim_time >= 16.0 - 1e-9, "ended at {}", summary.sim_time);
    assert!(last.min_angle > 38.0, "mesh degraded: smallest angle {}", last.min_angle);
    assert!(
        last.min_angle > 0.97 * early.min_angle,
        "smallest angle falling: {} → {}",
        early.min_angle,
        last.min_angle
    );
    assert!(last.reduced_area > 1.1 && last.reduced_area < 1.2, "A {}", last.reduced_area);
    // the membrane does not bound Δt here: the CFL step (≈ 1.19e-2) is taken
    assert!(summary.steps < 1450, "{} steps: the membrane limit bound Δt", summary.steps);
}

/// Issue 40: the mesh-scale mobility's own effect on the answer stays within its budget (0.2 %
/// on A, 0.1 % on V). The study's numerics at its resolution (32/L4, half grid, forces × J,
/// one-ring fit, volume correction), Ca 0.35, Re 50 in the periodic duct:
/// * while the plain mesh is healthy (t ≤ 4), β = 0.3 and the plain IB (β = 0) agree;
/// * to t = 12, where the plain mesh creeps, β = 0.3 against β = 0.03, which holds the mesh too,
///   extrapolated linearly to β → 0; the line puts the whole 0.03–0.3 difference on β, an upper
///   bound of its effect (over β = 0.1–1 A and V stay flat: docs/bias.md §1).
///
/// Measured (2026-12-23): at t = 2–4 β = 0.3 and the plain run agree to 0.03 % in A and V; at
/// t = 12, A 1.15610 / 1.15498 and V 1.51958 / 1.51909 (β 0.3 / 0.03): effects +0.107 % on A
/// and +0.035 % on V against the β → 0 limit. 2300 steps, ≈ 3 min on one core.
#[test]
fn mesh_scale_mobility_moves_the_answer_within_its_budget() {
    let run = |beta: f64, t_end: f64| {
        let text = duct_case(
            0.35,
            50.0,
            t_end,
            &format!("cells_per_diameter = 32\nvolume_correction = true\nmesh_mobility = {beta}"),
        )
        .replace("cells_per_diameter = 16\n", "")
        .replace("length = 8.0", "length = 8.0\nmirror_z = true")
        .replace("mesh_level = 3", "mesh_level = 4\nforce_area = \"current\"\nbending_stencil = \"one-ring\"");
        let (_, summary, rec) = common::run(&common::case(&text));
        assert!(summary.sim_time >= t_end - 1e-9, "β = {beta} ended at {}", summary.sim_time);
        rec.capsule_memory.unwrap()
    };
    type Samples = Vec<(u64, f64, Vec<capsule_view::diagnostics::CapsuleScalars>)>;
    let at = |caps: &Samples, t: f64| caps.iter().find(|(_, ts, _)| *ts >= t - 1e-9).map(|(_, _, c)| c[0]).unwrap();
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    // the healthy window: β against none at all
    let (plain, held) = (run(0.0, 4.0), run(0.3, 12.0));
    for t in [2.0, 3.0, 4.0] {
        let (p, h) = (at(&plain, t), at(&held, t));
        println!(
            "t = {t}: A {:.5} / {:.5}, V {:.5} / {:.5} (β 0.3 / 0)",
            h.reduced_area, p.reduced_area, h.speed, p.speed
        );
        assert!(
            rel(h.reduced_area, p.reduced_area) < 1e-3,
            "t = {t}: A {} against the plain {}",
            h.reduced_area,
            p.reduced_area
        );
        assert!(rel(h.speed, p.speed) < 5e-4, "t = {t}: V {} against the plain {}", h.speed, p.speed);
    }
    // past it: the β → 0 limit from β = 0.03 and 0.3
    let small = run(0.03, 12.0);
    let (s5, s12) = (at(&small, 5.0), at(&small, 12.0));
    assert!(s12.min_angle >= 0.8 * s5.min_angle, "β = 0.03 lost the mesh: {} → {}", s5.min_angle, s12.min_angle);
    for t in [8.0, 12.0] {
        let (h, s) = (at(&held, t), at(&small, t));
        let limit = |x03: f64, x003: f64| x003 - 0.03 * (x03 - x003) / 0.27;
        let (a0, v0) = (limit(h.reduced_area, s.reduced_area), limit(h.speed, s.speed));
        let (ea, ev) = (rel(h.reduced_area, a0), rel(h.speed, v0));
        println!(
            "t = {t}: A {:.5} (β 0.3) / {:.5} (β 0.03) → {a0:.5}, effect {:.3} %; V {:.5} / {:.5} → {v0:.5}, effect {:.3} %",
            h.reduced_area,
            s.reduced_area,
            100.0 * ea,
            h.speed,
            s.speed,
            100.0 * ev
        );
        assert!(ea <= 2e-3, "t = {t}: β = 0.3 moves A by {:.3} % (budget 0.2 %)", 100.0 * ea);
        assert!(ev <= 1e-3, "t = {t}: β = 0.3 moves V by {:.3} % (budget 0.1 %)", 100.0 * ev);
    }
}
