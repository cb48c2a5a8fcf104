//! The time loop and nothing else: clock, Δt policy, stepping, observers, stop rules.
//!
//! Each step: choose Δt (advective CFL `Δt = cfl·h / max_cells(|u| + |v| + |w|)`, `dt_max`, growth ≤ 20 % per step for the variable
//! BDF2, shortened to land exactly on the next slice time and on `t_end`) → advance the
//! fluid → check stability → hand scalars and slices to the observers when due → test the
//! stop rules (end time, step budget, steady state).

use crate::case::{Case, GeometryKind, Initial};
use crate::diagnostics::{self, slice_size};
use crate::error::{Error, Result};
use crate::fluid::grid::Status;
use crate::fluid::{slot_position, Fluid, FluidConfig};
use crate::record::Observer;
use crate::scene::{profile::DuctProfile, W};
use std::time::Instant;

/// Why a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    EndTime,
    MaxSteps,
    Steady,
}

/// What a finished run reports.
#[derive(Clone, Debug)]
pub struct Summary {
    pub steps: u64,
    pub sim_time: f64,
    pub wall_seconds: f64,
    pub cells: usize,
    pub cell_updates_per_second: f64,
    pub stop: StopReason,
}

/// Progress report handed to the caller after every step.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub step: u64,
    pub time: f64,
    pub t_end: f64,
    pub dt: f64,
    pub wall_seconds: f64,
}

/// Which limit set the last Δt.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DtLimit {
    Cfl,
    DtMax,
    Growth,
    Output,
}

/// A case being run: the fluid state plus the clock.
pub struct Simulation {
    pub case: Case,
    pub fluid: Fluid,
    next_slice: f64,
    slice_buf: Vec<f32>,
    pub dt_limit: DtLimit,
    dt_limit_prev: DtLimit,
    dt_prev: Option<f64>,
}

impl Simulation {
    /// Build the solver and the initial state of a validated case.
    pub fn from_case(case: &Case) -> Result<Simulation> {
        let geo = case.geometry();
        let n = &case.numerics;
        let periodic = case.geometry.kind == GeometryKind::Duct;
        let cfg = FluidConfig {
            re_a: case.physics.re / 3.0,
            visc_tol: n.visc_tol,
            div_tol: n.div_tol,
            max_cycles: n.max_cycles,
            flux_target: periodic.then_some(W * W),
        };
        let prof = DuctProfile::new(W);
        let inflow = |x: f64, z: f64| prof.velocity(x, z);
        let mut fluid = Fluid::new(geo, cfg, (!periodic).then_some((&inflow as &dyn Fn(f64, f64) -> f64, W * W)))?;
        match (n.initial, case.geometry.kind) {
            (Initial::Rest, _) => fluid.set_velocity(|_, _| 0.0),
            (Initial::Developed, GeometryKind::Duct) => {
                fluid.set_velocity(|a, x| if a == 1 { prof.velocity(x[0], x[2]) } else { 0.0 })
            }
            (Initial::Developed, GeometryKind::Corner) => fluid.set_velocity(|a, x| {
                let half = W / 2.0;
                if a == 1 && x[1] < -half {
                    prof.velocity(x[0], x[2])
                } else if a == 0 && x[0] > half {
                    prof.velocity(x[1], x[2])
                } else {
                    0.0
                }
            }),
        }
        let (w, h) = slice_size(&fluid.geo);
        Ok(Simulation {
            case: case.clone(),
            fluid,
            next_slice: 0.0,
            slice_buf: vec![0.0; w * h],
            dt_limit: DtLimit::Cfl,
            dt_limit_prev: DtLimit::Cfl,
            dt_prev: None,
        })
    }

    /// Next step size and the limit that set it.
    fn next_dt(&mut self, t_end: f64) -> f64 {
        self.dt_limit_prev = self.dt_limit;
        let speed = self.fluid.max_cell_speed_sum().max(1e-12);
        let n = &self.case.numerics;
        let mut dt = n.cfl * self.fluid.geo.h / speed;
        self.dt_limit = DtLimit::Cfl;
        if dt > n.dt_max {
            dt = n.dt_max;
            self.dt_limit = DtLimit::DtMax;
        }
        if let Some(p) = self.dt_prev {
            // variable-step BDF2 is zero-stable for ratios below 1 + √2: grow by at most 20 %
            // per step, or recover by up to 2× after a step shortened to land on an output time
            let g = if self.dt_limit_prev == DtLimit::Output { 2.0 } else { 1.2 };
            if dt > g * p {
                dt = g * p;
                self.dt_limit = DtLimit::Growth;
            }
        }
        let t = self.fluid.time;
        let mut target = t_end;
        if self.case.output.slice_interval > 0.0 && self.next_slice > t && self.next_slice < target {
            target = self.next_slice;
        }
        let left = target - t;
        if dt >= left * (1.0 - 1e-9) {
            dt = left;
            self.dt_limit = DtLimit::Output;
        } else if 2.0 * dt > left {
            dt = 0.5 * left;
            self.dt_limit = DtLimit::Output;
        }
        dt
    }

    /// Stop with a diagnosis when the flow has blown up.
    fn check_stability(&self) -> Result<()> {
        let f = &self.fluid;
        let limit = self.case.stop.max_speed;
        let m = f.max_components();
        if m.iter().all(|v| v.is_finite() && *v <= limit) {
            return Ok(());
        }
        // locate the worst face
        let names = ["u", "v", "w"];
        for (a, name) in names.iter().enumerate() {
            let l = f.layout(match a {
                0 => crate::fluid::grid::Var::U,
                1 => crate::fluid::grid::Var::V,
                _ => crate::fluid::grid::Var::W,
            });
            for (c, col) in l.columns.iter().enumerate() {
                if col.status == Status::Fixed {
                    continue;
                }
                for k in 0..l.nzv {
                    let v = f.vel[a][l.base(c as u32) + k];
                    if !v.is_finite() || v.abs() > limit {
                        let x = slot_position(&f.geo, l, c as u32, k);
                        return Err(Error::Unstable {
                            step: f.steps,
                            time: f.time,
                            message: format!(
                                "velocity component {name} = {v:.4e} at face (i={}, j={}, k={k}), position ({:.3}, {:.3}, {:.3}) a, exceeds the limit stop.max_speed = {limit} U0 (or is not finite); last dt = {:.3e}",
                                col.i, col.j, x[0], x[1], x[2], f.last.dt
                            ),
                        });
                    }
                }
            }
        }
        Err(Error::Unstable { step: f.steps, time: f.time, message: "non-finite velocity".into() })
    }

    /// Run to the stop rule, handing outputs to `obs` and progress to `progress`.
    pub fn run(&mut self, obs: &mut dyn Observer, progress: &mut dyn FnMut(&Progress)) -> Result<Summary> {
        let t_end = self.case.stop.t_end;
        let start = Instant::now();
        let slices = obs.wants_slices() && self.case.output.slice_interval > 0.0;
        let every = self.case.output.scalars_every;
        let first_step = self.fluid.steps;
        if slices {
            self.emit_slice(obs)?;
        }
        let stop = loop {
            let dt = self.next_dt(t_end);
            // step on a rayon worker: its parallel loops then use the worker's own deque, and
            // the step allocates nothing (tests/no_alloc.rs)
            let fluid = &mut self.fluid;
            rayon::scope(|_| fluid.step(dt));
            self.dt_prev = Some(dt);
            self.check_stability()?;
            let f = &self.fluid;
            let step = f.steps;
            let done_time = f.time >= t_end * (1.0 - 1e-12);
            let mut steady = false;
            if step.is_multiple_of(every) || done_time {
                let s = diagnostics::fluid_scalars(f);
                obs.scalars(step, f.time, &s)?;
                steady = self.case.stop.steady_tol.is_some_and(|tol| s.rate_of_change < tol);
            } else if let Some(tol) = self.case.stop.steady_tol {
                steady = f.rate_of_change() < tol;
            }
            if slices && self.fluid.time >= self.next_slice * (1.0 - 1e-12) {
                self.emit_slice(obs)?;
            }
            progress(&Progress {
                step: self.fluid.steps,
                time: self.fluid.time,
                t_end,
                dt,
                wall_seconds: start.elapsed().as_secs_f64(),
            });
            if done_time {
                break StopReason::EndTime;
            }
            if steady {
                break StopReason::Steady;
            }
            if self.fluid.steps - first_step >= self.case.stop.max_steps {
                break StopReason::MaxSteps;
            }
        };
        let wall = start.elapsed().as_secs_f64();
        let steps = self.fluid.steps - first_step;
        let cells = self.fluid.cell_count();
        Ok(Summary {
            steps,
            sim_time: self.fluid.time,
            wall_seconds: wall,
            cells,
            cell_updates_per_second: (cells as f64 * steps as f64) / wall.max(1e-9),
            stop,
        })
    }

    fn emit_slice(&mut self, obs: &mut dyn Observer) -> Result<()> {
        let (w, h) = slice_size(&self.fluid.geo);
        diagnostics::midplane_speed(&self.fluid, &mut self.slice_buf);
        obs.slice(self.fluid.steps, self.fluid.time, w, h, &self.slice_buf)?;
        let iv = self.case.output.slice_interval;
        while self.next_slice <= self.fluid.time * (1.0 + 1e-12) + 1e-12 {
            self.next_slice += iv;
        }
        Ok(())
    }
}
