//! The step-size policy: Δt = min(advective CFL `cfl·h / max_cells(|u| + |v| + |w|)`, `dt_max`,
//! the explicit membrane limit), grown by at most 20 % a step (the variable BDF2's zero-stability
//! bound is 1 + √2), and shortened to land exactly on the next slice time and on `t_end`.
//!
//! Forces are explicit (evaluated at X^n and held over the step), so the membrane limits bound
//! Δt: by default the spectral one, `spectral_cfl/Λ` with Λ the largest rate of the linearised
//! membrane, re-estimated every `numerics.spectral_interval` ([`crate::capsule::spectrum`]); with
//! `numerics.membrane_limit = "heuristic"` the formulas of [`crate::capsule`].

use super::Simulation;
use crate::case::MembraneLimit;
use std::time::Instant;

/// Which limit set the last Δt.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum DtLimit {
    Cfl,
    DtMax,
    Growth,
    Output,
    Elastic,
    Bending,
    /// The spectral membrane limit ([`crate::capsule::spectrum`]).
    Membrane,
}

impl DtLimit {
    /// Numeric code for the scalar logs (solver/dt_limit).
    pub fn code(self) -> f64 {
        match self {
            DtLimit::Cfl => 0.0,
            DtLimit::DtMax => 1.0,
            DtLimit::Growth => 2.0,
            DtLimit::Output => 3.0,
            DtLimit::Elastic => 4.0,
            DtLimit::Bending => 5.0,
            DtLimit::Membrane => 6.0,
        }
    }
}

/// Largest interval between two estimates of the spectral limit, in units of
/// `numerics.spectral_interval` ([`Simulation::spectral_limit`]).
pub const SPECTRAL_INTERVAL_GROWTH: f64 = 8.0;

impl Simulation {
    /// Next step size and the limit that set it.
    pub(super) fn next_dt(&mut self, t_end: f64) -> f64 {
        self.dt_limit_prev = self.dt_limit;
        let speed = self.fluid.max_cell_speed_sum().max(1e-12);
        let n = &self.case.numerics;
        let mut dt = n.cfl * self.fluid.geo.h / speed;
        self.dt_limit = DtLimit::Cfl;
        if dt > n.dt_max {
            dt = n.dt_max;
            self.dt_limit = DtLimit::DtMax;
        }
        let (el, be) = self.membrane_limits();
        self.dt_membrane = (el, be);
        match n.membrane_limit {
            MembraneLimit::Heuristic => {
                if el < dt {
                    dt = el;
                    self.dt_limit = DtLimit::Elastic;
                }
                if be < dt {
                    dt = be;
                    self.dt_limit = DtLimit::Bending;
                }
            }
            MembraneLimit::Spectral => {
                self.dt_spectral = self.spectral_limit();
                if self.dt_spectral < dt {
                    dt = self.dt_spectral;
                    self.dt_limit = DtLimit::Membrane;
                }
            }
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

    /// The spectral membrane limit: every capsule's rate Λ re-estimated when due (and at once
    /// for a capsule without an estimate), the smallest `spectral_cfl/Λ`. The interval between
    /// estimates starts at `numerics.spectral_interval`, doubles (up to
    /// [`SPECTRAL_INTERVAL_GROWTH`] times it) while the limit moves by less than 10 % from one
    /// estimate to the next, and falls back to it when the limit moves more. A failed estimate
    /// (a mesh the force cannot be evaluated on) keeps the previous rate: the next step's force
    /// checks give the diagnosis.
    fn spectral_limit(&mut self) -> f64 {
        let start = Instant::now();
        let n = &self.case.numerics;
        let (c_s, base) = (n.spectral_cfl, n.spectral_interval);
        let t = self.fluid.time;
        let due = t >= self.next_spectrum * (1.0 - 1e-12) - 1e-12;
        let h = self.fluid.geo.h;
        for cap in &mut self.capsules {
            if due || cap.spectral_rate == 0.0 {
                let _ = cap.estimate_rate(h);
            }
        }
        let limit = self.capsules.iter().map(|c| c.dt_spectral(c_s)).fold(f64::INFINITY, f64::min);
        if due {
            let steady = self.dt_spectral.is_finite() && (limit / self.dt_spectral - 1.0).abs() < 0.1;
            self.spectrum_every =
                if steady { (2.0 * self.spectrum_every.max(base)).min(SPECTRAL_INTERVAL_GROWTH * base) } else { base };
            self.next_spectrum = t + self.spectrum_every;
        }
        self.profile.spectrum += start.elapsed().as_secs_f64();
        limit
    }

    /// Smallest explicit membrane limits (Δt_elastic, Δt_bending) over the capsules.
    pub(super) fn membrane_limits(&self) -> (f64, f64) {
        let c = self.case.numerics.membrane_cfl;
        self.capsules.iter().fold((f64::INFINITY, f64::INFINITY), |(el, be), cap| {
            // a mesh whose edges cannot be measured fails the checks of the next step instead
            let (e, b) = cap.dt_limits(c[0], c[1], self.fluid.geo.h).unwrap_or((f64::INFINITY, f64::INFINITY));
            (el.min(e), be.min(b))
        })
    }
}
