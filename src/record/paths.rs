//! Every Rerun entity path and MCAP topic of a recording, in one place.
//!
//! A scalar series has the same name in both: Rerun entity `/<name>` and MCAP topic `/<name>`.

use crate::diagnostics::FluidScalars;

pub const WALLS: &str = "world/walls";
pub const SLICE_SPEED: &str = "slice/speed";
pub const SLICE_LEGEND: &str = "slice/legend";
pub const CASE_TEXT: &str = "case";

/// Timelines.
pub const TIMELINE_STEP: &str = "step";
pub const TIMELINE_SIM: &str = "sim_time";

/// Scalar series: (name, unit, meaning).
pub const FLUID_SERIES: [(&str, &str, &str); 12] = [
    ("fluid/flow_rate_in", "U0 a^2", "flux through the inlet plane (duct: section y = 0)"),
    ("fluid/flow_rate_out", "U0 a^2", "flux through the outlet plane (duct: mid-length section)"),
    ("fluid/max_speed", "U0", "largest speed at cell centres"),
    ("fluid/max_divergence", "U0/a", "max |div u| after the projection"),
    ("fluid/kinetic_energy", "rho U0^2 a^3", "1/2 sum over faces of u_f^2 h^3"),
    ("fluid/rate_of_change", "U0^2/a", "max |u^(n+1) - u^n| / dt"),
    ("fluid/drive_gradient", "mu U0/a^2", "driving pressure gradient -dp/dy (periodic duct)"),
    ("solver/dt", "a/U0", "time step"),
    ("solver/pressure_cycles", "1", "multigrid V-cycles of the pressure solve"),
    ("solver/pressure_residual", "U0/a", "final max residual of the pressure solve (= max |div u|)"),
    ("solver/viscous_cycles", "1", "V-cycles of the three viscous solves, summed"),
    ("solver/viscous_residual", "1", "largest final residual of the viscous solves, relative to max |rhs|"),
];

/// The values of [`FLUID_SERIES`], in the same order.
pub fn fluid_values(s: &FluidScalars) -> [f64; 12] {
    [
        s.flow_rate_in,
        s.flow_rate_out,
        s.max_speed,
        s.max_divergence,
        s.kinetic_energy,
        s.rate_of_change,
        s.drive_gradient,
        s.dt,
        s.pressure_cycles,
        s.pressure_residual,
        s.viscous_cycles,
        s.viscous_residual,
    ]
}
