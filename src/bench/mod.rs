//! Benchmark of a full fluid step on the corner: cell updates per second, time and compulsory
//! memory traffic by stage, effective bandwidth next to a copy bandwidth measured in the same
//! run. A measurement, not a test.

pub mod accuracy;
pub mod batch;
pub mod stress;

use crate::case::{Case, GeometryKind, GeometrySpec, Initial, Krylov, Numerics, Output, Physics, Solver, Stop};
use crate::error::Result;
use crate::fluid::StageTimes;
use crate::sim::Simulation;
use rayon::prelude::*;
use std::time::Instant;

/// Result for one grid.
#[derive(Clone, Debug)]
pub struct BenchRow {
    pub n_across: usize,
    pub cells: usize,
    pub steps: usize,
    /// Median over repeats of the mean step time, seconds.
    pub step_seconds: f64,
    pub cell_updates_per_second: f64,
    pub stage_seconds: StageTimes,
    /// Compulsory traffic per step, bytes: advection, viscous, projection.
    pub stage_bytes: [u64; 3],
    /// Effective bandwidth of the whole step, bytes/s.
    pub bandwidth: f64,
    pub mean_viscous_cycles: f64,
    pub mean_pressure_cycles: f64,
}

/// Parallel copy bandwidth (read + write bytes per second), best of several passes over
/// arrays much larger than the caches.
pub fn copy_bandwidth() -> f64 {
    let n = 32 * 1024 * 1024; // 256 MiB per array
    let src = vec![1.0f64; n];
    let mut dst = vec![0.0f64; n];
    let mut best = 0.0f64;
    for _ in 0..5 {
        let t = Instant::now();
        dst.par_chunks_mut(1 << 16).zip(src.par_chunks(1 << 16)).for_each(|(d, s)| d.copy_from_slice(s));
        let s = t.elapsed().as_secs_f64();
        best = best.max(2.0 * 8.0 * n as f64 / s);
    }
    std::hint::black_box(&dst);
    best
}

/// The benchmark case: corner at Re = 50, arms 15 a and 30 a (the short-leg layout of the
/// study), developed initial flow.
pub fn bench_case(n_across: usize, re: f64) -> Case {
    Case {
        name: format!("bench_corner_{n_across}"),
        description: String::new(),
        physics: Physics { re },
        geometry: GeometrySpec {
            kind: GeometryKind::Corner,
            length: None,
            inlet_length: Some(15.0),
            outlet_length: Some(30.0),
            gap: None,
            width: None,
            mirror_z: false,
        },
        numerics: Numerics {
            cells_per_diameter: (n_across * 2 / 3) as u32,
            initial: Initial::Developed,
            ..Numerics::default()
        },
        solver: Solver::default(),
        output: Output { slice_interval: 0.0, ..Output::default() },
        stop: Stop { t_end: 1e6, max_steps: 1, steady_tol: None, max_speed: 50.0 },
        capsule: None,
        release: None,
    }
}

/// Time `steps` steps (after `warmup`) `repeats` times on a corner with `n_across` cells.
pub fn run(n_across: usize, re: f64, krylov: Krylov, warmup: usize, steps: usize, repeats: usize) -> Result<BenchRow> {
    let mut case = bench_case(n_across, re);
    case.solver.krylov = krylov;
    case.validate()?;
    let mut sim = Simulation::from_case(&case)?;
    let h = sim.fluid.geo.h;
    let dt = case.numerics.cfl * h / 2.2;
    for _ in 0..warmup {
        sim.fluid.step(dt);
    }
    let mut per_rep = Vec::new();
    let mut stage = Vec::new();
    let mut bytes = [0u64; 3];
    let (mut vc, mut pc, mut nsteps) = (0.0, 0.0, 0.0);
    for _ in 0..repeats {
        let mut st = StageTimes::default();
        let t = Instant::now();
        for _ in 0..steps {
            let s = sim.fluid.step(dt);
            let ti = sim.fluid.times;
            st.advection += ti.advection;
            st.viscous += ti.viscous;
            st.projection += ti.projection;
            st.other += ti.other;
            let tr = sim.fluid.traffic;
            bytes = [tr.advection, tr.viscous, tr.projection];
            vc += s.visc.iter().map(|v| v.cycles as f64).sum::<f64>();
            pc += s.pressure.cycles as f64;
            nsteps += 1.0;
        }
        per_rep.push(t.elapsed().as_secs_f64() / steps as f64);
        let k = 1.0 / steps as f64;
        stage.push(StageTimes {
            advection: st.advection * k,
            viscous: st.viscous * k,
            projection: st.projection * k,
            other: st.other * k,
        });
    }
    let mut order: Vec<usize> = (0..repeats).collect();
    order.sort_by(|&a, &b| per_rep[a].total_cmp(&per_rep[b]));
    let mid = order[repeats / 2];
    let step_seconds = per_rep[mid];
    let cells = sim.fluid.cell_count();
    let total: u64 = bytes.iter().sum();
    Ok(BenchRow {
        n_across,
        cells,
        steps,
        step_seconds,
        cell_updates_per_second: cells as f64 / step_seconds,
        stage_seconds: stage[mid],
        stage_bytes: bytes,
        bandwidth: total as f64 / step_seconds,
        mean_viscous_cycles: vc / nsteps,
        mean_pressure_cycles: pc / nsteps,
    })
}

/// Membrane force evaluations per second on a sphere of `level`, inflated by 5–6 % with a
/// node-to-node variation so that every triangle is strained; median of `repeats` timings of
/// `evals` evaluations each.
#[derive(Clone, Copy, Debug)]
pub struct MembraneRates {
    pub nodes: usize,
    pub elastic: [f64; 2],
    pub bending: [f64; 2],
    pub bending_one_ring: [f64; 2],
    pub both: [f64; 2],
}

/// Rates for [serial, rayon] of elastic, bending (default two-ring stencil), bending with the
/// study's one-ring paraboloid, and elastic + default bending together.
pub fn membrane(level: usize, evals: usize, repeats: usize) -> Result<MembraneRates> {
    use crate::membrane::{Bending, Curvatures, Elastic, Mesh, NeoHookean, Stencil, TriangleState};
    use nalgebra::Vector3;
    let mesh = Mesh::icosphere(level)?;
    let mut el = Elastic::new(&mesh)?;
    let law = NeoHookean::new(1.0)?;
    let bend = Bending::new(0.015, -2.09)?;
    let bend1 = bend.clone().with_stencil(Stencil::OneRing);
    let x: Vec<Vector3<f64>> =
        mesh.positions.iter().enumerate().map(|(i, p)| p * (1.05 + 0.01 * ((i * 7919 % 97) as f64 / 97.0))).collect();
    let n = x.len();
    let mut f = vec![Vector3::zeros(); n];
    let mut fb = vec![Vector3::zeros(); n];
    let mut st = vec![TriangleState::default(); mesh.n_triangles()];
    let mut curv = Curvatures::new(n);
    let mut time = |what: usize, par: bool| -> Result<f64> {
        let mut rates = Vec::new();
        for _ in 0..repeats {
            let t = Instant::now();
            for _ in 0..evals {
                if what == 0 || what == 2 {
                    if par {
                        el.forces_par(&law, &x, &mut f, &mut st)?;
                    } else {
                        el.forces(&law, &x, &mut f, &mut st)?;
                    }
                }
                if what != 0 {
                    let b = if what == 3 { &bend1 } else { &bend };
                    if par {
                        b.forces_par(&mesh, &x, &mut curv, &mut fb)?;
                    } else {
                        b.forces(&mesh, &x, &mut curv, &mut fb)?;
                    }
                }
            }
            rates.push(evals as f64 / t.elapsed().as_secs_f64());
        }
        rates.sort_by(f64::total_cmp);
        Ok(rates[rates.len() / 2])
    };
    Ok(MembraneRates {
        nodes: n,
        elastic: [time(0, false)?, time(0, true)?],
        bending: [time(1, false)?, time(1, true)?],
        bending_one_ring: [time(3, false)?, time(3, true)?],
        both: [time(2, false)?, time(2, true)?],
    })
}
