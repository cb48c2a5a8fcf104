//! Every series and topic name of the run log, in one place, with the helpers that its writers
//! and readers share.
//!
//! A scalar series has the same name in the Rerun recording and the MCAP log: entity `/<name>`,
//! topic `/<name>`. Fluid and solver series are global (`fluid/…`, `solver/…`); a capsule's are
//! `capsule/<id>/<suffix>` ([`capsule_series`]); a pair's `pair/<i>/<suffix>`. The tables'
//! order is the order of the MCAP channels and of the values the recorder writes
//! (`crate::record::values`): append, never reorder. Rerun-only entities (meshes, slices, the
//! scene) are in `crate::record::entities`.

/// Names of the fluid series.
pub mod fluid {
    pub const FLOW_RATE_IN: &str = "fluid/flow_rate_in";
    pub const FLOW_RATE_OUT: &str = "fluid/flow_rate_out";
    pub const MAX_SPEED: &str = "fluid/max_speed";
    pub const MAX_DIVERGENCE: &str = "fluid/max_divergence";
    pub const KINETIC_ENERGY: &str = "fluid/kinetic_energy";
    pub const RATE_OF_CHANGE: &str = "fluid/rate_of_change";
    pub const DRIVE_GRADIENT: &str = "fluid/drive_gradient";
}

/// Names of the solver series.
pub mod solver {
    pub const DT: &str = "solver/dt";
    pub const DT_LIMIT: &str = "solver/dt_limit";
    pub const PRESSURE_CYCLES: &str = "solver/pressure_cycles";
    pub const PRESSURE_RESIDUAL: &str = "solver/pressure_residual";
    pub const VISCOUS_CYCLES: &str = "solver/viscous_cycles";
    pub const VISCOUS_RESIDUAL: &str = "solver/viscous_residual";
    pub const DT_ELASTIC: &str = "solver/dt_elastic";
    pub const DT_BENDING: &str = "solver/dt_bending";
    pub const DT_SPECTRAL: &str = "solver/dt_spectral";
    pub const NEAR_WALL_NODES: &str = "solver/near_wall_nodes";
    pub const CAPSULES: &str = "solver/capsules";
}

/// Suffixes of the per-capsule series `capsule/<id>/<suffix>`.
pub mod capsule {
    pub const CENTROID_X: &str = "centroid_x";
    pub const CENTROID_Y: &str = "centroid_y";
    pub const CENTROID_Z: &str = "centroid_z";
    pub const VELOCITY_X: &str = "velocity_x";
    pub const VELOCITY_Y: &str = "velocity_y";
    pub const VELOCITY_Z: &str = "velocity_z";
    pub const SPEED: &str = "speed";
    pub const AREA: &str = "area";
    pub const REDUCED_AREA: &str = "reduced_area";
    pub const VOLUME: &str = "volume";
    pub const VOLUME_DRIFT: &str = "volume_drift";
    pub const SIGMA2_MAX: &str = "sigma2_max";
    pub const SIGMA2_MEAN: &str = "sigma2_mean";
    pub const SIGMA2_MEAN_TRI: &str = "sigma2_mean_tri";
    pub const TAYLOR_D: &str = "taylor_d";
    pub const AXIS_LONG: &str = "axis_long";
    pub const NEAR_WALL: &str = "near_wall";
    pub const MIN_ANGLE: &str = "min_angle";
    pub const MIN_ANGLE_UNSTRETCHED: &str = "min_angle_unstretched";
    pub const VOLUME_CORRECTION: &str = "volume_correction";
    pub const WALL_DISTANCE: &str = "wall_distance";
    /// The membrane's section by z = 0 (MCAP only, one array per mesh frame).
    pub const OUTLINE_Z0: &str = "outline_z0";
}

/// Suffixes of the pair series `pair/<i>/<suffix>` (capsules i and i + 1).
pub mod pair {
    pub const D: &str = "d";
    pub const GAP: &str = "gap";
}

/// Fluid and solver series: (name, unit, meaning).
pub const FLUID_SERIES: [(&str, &str, &str); 13] = [
    (fluid::FLOW_RATE_IN, "U0 a^2", "flux through the inlet plane (duct: section y = 0)"),
    (fluid::FLOW_RATE_OUT, "U0 a^2", "flux through the outlet plane (duct: mid-length section)"),
    (fluid::MAX_SPEED, "U0", "largest speed at cell centres"),
    (fluid::MAX_DIVERGENCE, "U0/a", "max |div u| after the projection"),
    (fluid::KINETIC_ENERGY, "rho U0^2 a^3", "1/2 sum over faces of u_f^2 h^3"),
    (fluid::RATE_OF_CHANGE, "U0^2/a", "max |u^(n+1) - u^n| / dt"),
    (fluid::DRIVE_GRADIENT, "mu U0/a^2", "driving pressure gradient -dp/dy (periodic duct)"),
    (solver::DT, "a/U0", "time step"),
    (solver::DT_LIMIT, "1", "limit that set dt: 0 CFL, 1 dt_max, 2 growth, 3 output landing, 4 heuristic elastic, 5 heuristic bending, 6 spectral membrane"),
    (solver::PRESSURE_CYCLES, "1", "multigrid V-cycles of the pressure solve"),
    (solver::PRESSURE_RESIDUAL, "U0/a", "final max residual of the pressure solve (= max |div u|)"),
    (solver::VISCOUS_CYCLES, "1", "V-cycles of the three viscous solves, summed"),
    (solver::VISCOUS_RESIDUAL, "U0", "largest final residual of the viscous solves over the diagonal α + 6/h² (their velocity error estimate)"),
];

/// Membrane time-step series, logged when the case has capsules: (name, unit, meaning).
pub const MEMBRANE_SOLVER_SERIES: [(&str, &str, &str); 5] = [
    (
        solver::DT_ELASTIC,
        "a/U0",
        "heuristic elastic limit c_el Ca h_min (smallest over capsules; bounds dt in heuristic mode)",
    ),
    (
        solver::DT_BENDING,
        "a/U0",
        "heuristic bending limit c_b Ca h_min^3 / Eb* (smallest over capsules; 0 = no bending; bounds dt in heuristic mode)",
    ),
    (
        solver::DT_SPECTRAL,
        "a/U0",
        "spectral membrane limit spectral_cfl / Lambda of the linearised membrane (smallest over capsules; 0 = heuristic mode)",
    ),
    (solver::NEAR_WALL_NODES, "1", "nodes whose kernel crosses a wall (all capsules)"),
    (solver::CAPSULES, "1", "capsules in the domain"),
];

/// Per-capsule series `capsule/<id>/<suffix>`: (suffix, unit, meaning).
pub const CAPSULE_SERIES: [(&str, &str, &str); 21] = [
    (capsule::CENTROID_X, "a", "volume centroid x"),
    (capsule::CENTROID_Y, "a", "volume centroid y"),
    (capsule::CENTROID_Z, "a", "volume centroid z"),
    (capsule::VELOCITY_X, "U0", "mean node velocity x"),
    (capsule::VELOCITY_Y, "U0", "mean node velocity y"),
    (capsule::VELOCITY_Z, "U0", "mean node velocity z"),
    (capsule::SPEED, "U0", "|mean node velocity|"),
    (capsule::AREA, "a^2", "membrane area"),
    (capsule::REDUCED_AREA, "1", "A = area / (4 pi a^2)"),
    (capsule::VOLUME, "a^3", "enclosed volume"),
    (capsule::VOLUME_DRIFT, "1", "(V - V0)/V0, uncorrected"),
    (capsule::SIGMA2_MAX, "Gs", "largest principal tension, max over triangles"),
    (capsule::SIGMA2_MEAN, "Gs", "largest principal tension, area-weighted mean"),
    (capsule::SIGMA2_MEAN_TRI, "Gs", "largest principal tension, plain mean over triangles"),
    (capsule::TAYLOR_D, "1", "Taylor deformation (L - B)/(L + B) in the y-z (shear) plane"),
    (capsule::AXIS_LONG, "a", "longest semi-axis of the equivalent ellipsoid"),
    (capsule::NEAR_WALL, "1", "nodes whose kernel crosses a wall"),
    (capsule::MIN_ANGLE, "deg", "smallest triangle angle (mesh quality)"),
    (
        capsule::MIN_ANGLE_UNSTRETCHED,
        "deg",
        "smallest triangle angle with the neighbourhood's stretch removed (mesh distortion, not material strain)",
    ),
    (capsule::VOLUME_CORRECTION, "1", "cumulative volume added by the optional correction / V0 (0 when off)"),
    (capsule::WALL_DISTANCE, "cells", "smallest node-to-wall distance in grid cells (the kernel reaches 2)"),
];

/// The membrane's section by the mid-plane z = 0, MCAP only, every mesh frame: one message of
/// 4n values `x_a, y_a, x_b, y_b` per segment (a), topic `capsule/<id>/outline_z0`.
pub const OUTLINE_SERIES: (&str, &str, &str) =
    (capsule::OUTLINE_Z0, "a", "section of the membrane by z = 0 as segments [x_a, y_a, x_b, y_b]...");

/// Interspacing series of the pair of capsules i, i + 1: `pair/<i>/d`.
pub const PAIR_SERIES: (&str, &str, &str) =
    (pair::D, "1", "interspacing |xc_i - xc_(i+1)| / 2 - 1 (a) of capsules i and i + 1");

/// Membrane gap of the pair of capsules i, i + 1: `pair/<i>/gap`, logged only while it is below
/// [`crate::diagnostics::MEMBRANE_GAP_REACH`].
pub const PAIR_GAP_SERIES: (&str, &str, &str) = (
    pair::GAP,
    "a",
    "membrane gap: smallest signed distance between the membranes of capsules i and i + 1 (negative: overlap depth), logged while below 0.5 a",
);

/// Series name of a pair quantity.
pub fn pair_series(i: usize) -> String {
    format!("pair/{i}/{}", PAIR_SERIES.0)
}

/// Series name of a pair's membrane gap.
pub fn pair_gap_series(i: usize) -> String {
    format!("pair/{i}/{}", PAIR_GAP_SERIES.0)
}

/// Series name of a capsule quantity.
pub fn capsule_series(id: usize, suffix: &str) -> String {
    format!("capsule/{id}/{suffix}")
}

/// The id and suffix of a per-capsule series name `capsule/<id>/<suffix>`.
pub fn parse_capsule(name: &str) -> Option<(usize, &str)> {
    let (id, suffix) = name.strip_prefix("capsule/")?.split_once('/')?;
    Some((id.parse().ok()?, suffix))
}

/// The index and suffix of a pair series name `pair/<i>/<suffix>`.
pub fn parse_pair(name: &str) -> Option<(usize, &str)> {
    let (i, suffix) = name.strip_prefix("pair/")?.split_once('/')?;
    Some((i.parse().ok()?, suffix))
}

/// Whether a series belongs to one capsule or one pair (`capsule/…`, `pair/…`).
pub fn is_per_capsule(name: &str) -> bool {
    name.starts_with("capsule/") || name.starts_with("pair/")
}

/// The capsule id of a `capsule/<id>/…` or pair index of a `pair/<i>/…` name.
pub fn owner(name: &str) -> Option<usize> {
    parse_capsule(name).or_else(|| parse_pair(name)).map(|(i, _)| i)
}

/// Unit and meaning of a series name, from the tables above (`("", "")` when unknown).
pub fn describe(name: &str) -> (&'static str, &'static str) {
    let all = FLUID_SERIES.iter().chain(MEMBRANE_SOLVER_SERIES.iter());
    if let Some((_, u, w)) = all.clone().find(|(n, _, _)| *n == name) {
        return (u, w);
    }
    let suffix = name.rsplit('/').next().unwrap_or(name);
    if name.starts_with("pair/") {
        let (_, u, w) = if suffix == PAIR_GAP_SERIES.0 { PAIR_GAP_SERIES } else { PAIR_SERIES };
        return (u, w);
    }
    CAPSULE_SERIES.iter().find(|(s, _, _)| *s == suffix).map_or(("", ""), |(_, u, w)| (*u, *w))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The parsers invert the builders, and odd names parse to nothing.
    #[test]
    fn names_round_trip() {
        assert_eq!(parse_capsule(&capsule_series(3, capsule::SPEED)), Some((3, "speed")));
        assert_eq!(parse_pair(&pair_gap_series(1)), Some((1, "gap")));
        assert_eq!(owner(&pair_series(2)), Some(2));
        assert_eq!(parse_capsule("capsule/x/speed"), None);
        assert_eq!(parse_capsule("fluid/max_speed"), None);
        assert!(is_per_capsule("pair/0/d") && !is_per_capsule(solver::DT));
        assert_eq!(describe(&capsule_series(0, capsule::REDUCED_AREA)).0, "1");
        assert_eq!(describe(solver::DT).0, "a/U0");
    }
}
