//! The corner reaches a steady state at Re = 50 and Re = 0.01, and the outflow equals the
//! inflow; Re = 100 runs stably with the same step policy.

use crate::common;

use capsule_view::sim::StopReason;

fn corner(
    re: f64,
    steady_tol: f64,
    t_end: f64,
) -> (capsule_view::sim::Summary, Vec<capsule_view::diagnostics::FluidScalars>) {
    let c = common::case(&format!(
        r#"
        name = "corner_test"
        [physics]
        re = {re}
        [geometry]
        kind = "corner"
        inlet_length = 6.0
        outlet_length = 9.0
        [numerics]
        cells_per_diameter = 8
        [output]
        slice_interval = 0.0
        [stop]
        t_end = {t_end}
        steady_tol = {steady_tol}
        "#
    ));
    let (_, s, rec) = common::run(&c);
    (s, rec.memory.unwrap().into_iter().map(|x| x.2).collect())
}

fn check(re: f64, steady_tol: f64) {
    let (s, series) = corner(re, steady_tol, 200.0);
    let last = series.last().unwrap();
    eprintln!(
        "Re {re}: {:?} after {} steps, t = {:.2}; in {:.12} out {:.12} rel {:.2e}; max|div| {:.2e}; max speed {:.4}",
        s.stop,
        s.steps,
        s.sim_time,
        last.flow_rate_in,
        last.flow_rate_out,
        (last.flow_rate_out - last.flow_rate_in).abs() / last.flow_rate_in,
        last.max_divergence,
        last.max_speed
    );
    assert_eq!(s.stop, StopReason::Steady);
    assert!((last.flow_rate_in - 9.0).abs() < 1e-10, "inflow {}", last.flow_rate_in);
    assert!((last.flow_rate_out - last.flow_rate_in).abs() / last.flow_rate_in < 1e-6);
    // no instability: bounded speed (a developed duct peaks at 2.096 U0)
    assert!(series.iter().all(|x| x.max_speed.is_finite() && x.max_speed < 3.0));
}

#[test]
fn corner_re50_steady_and_mass_conserving() {
    check(50.0, 1e-3);
}

#[test]
fn corner_re001_steady_and_mass_conserving() {
    check(0.01, 1e-4);
}

#[test]
fn corner_re100_is_stable() {
    let (s, series) = corner(100.0, 1e-3, 30.0);
    eprintln!("Re 100: {:?} after {} steps, max speed {:.4}", s.stop, s.steps, series.last().unwrap().max_speed);
    assert!(series.iter().all(|x| x.max_speed.is_finite() && x.max_speed < 3.0));
    let last = series.last().unwrap();
    assert!((last.flow_rate_out - last.flow_rate_in).abs() / last.flow_rate_in < 1e-5);
}
