//! The values of the scalar series, in the order of the tables in [`crate::log::names`] (the
//! arrays' lengths are the tables': a row added without its value does not compile).

use crate::log::names;

/// The values of [`names::FLUID_SERIES`], in the same order.
pub fn fluid_values(s: &crate::diagnostics::FluidScalars) -> [f64; names::FLUID_SERIES.len()] {
    [
        s.flow_rate_in,
        s.flow_rate_out,
        s.max_speed,
        s.max_divergence,
        s.kinetic_energy,
        s.rate_of_change,
        s.drive_gradient,
        s.dt,
        s.dt_limit,
        s.pressure_cycles,
        s.pressure_residual,
        s.viscous_cycles,
        s.viscous_residual,
    ]
}

/// The values of [`names::CAPSULE_SERIES`], in the same order.
pub fn capsule_values(s: &crate::diagnostics::CapsuleScalars) -> [f64; names::CAPSULE_SERIES.len()] {
    [
        s.centroid[0],
        s.centroid[1],
        s.centroid[2],
        s.velocity[0],
        s.velocity[1],
        s.velocity[2],
        s.speed,
        s.area,
        s.reduced_area,
        s.volume,
        s.volume_drift,
        s.sigma2_max,
        s.sigma2_mean,
        s.sigma2_mean_tri,
        s.taylor_d,
        s.axes[0],
        s.near_wall as f64,
        s.min_angle,
        s.min_angle_unstretched,
        s.volume_correction,
        s.wall_distance,
    ]
}
