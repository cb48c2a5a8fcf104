//! Every Rerun entity path and MCAP topic of a recording, in one place.
//!
//! A scalar series has the same name in both: Rerun entity `/<name>` and MCAP topic `/<name>`.

use crate::diagnostics::FluidScalars;

pub const WALLS: &str = "world/walls";
/// Mid-plane images for the 2D view (one pixel per cell, values as f32).
pub const SLICE_SPEED: &str = "slice/speed";
pub const SLICE_PRESSURE: &str = "slice/pressure";
pub const SLICE_VORTICITY: &str = "slice/vorticity";
/// In-plane velocity arrows over the 2D images (pixel coordinates).
pub const SLICE_ARROWS: &str = "slice/arrows";
pub const SLICE_LEGEND: &str = "slice/legend";
/// The solid (non-fluid) part of the mid-plane, a static grey mask over the 2D images.
pub const SLICE_SOLID: &str = "slice/solid";
/// The speed slice placed in the 3D scene: colour-mapped grid maps on z = 0, one per fluid
/// rectangle (`world/slice/speed/<k>`: the corner's two arms), and its arrows.
pub const WORLD_SLICE: &str = "world/slice/speed";
pub const WORLD_SLICE_ARROWS: &str = "world/slice/arrows";
pub const CASE_TEXT: &str = "case";

/// Timelines.
pub const TIMELINE_STEP: &str = "step";
pub const TIMELINE_SIM: &str = "sim_time";

/// Scalar series: (name, unit, meaning).
pub const FLUID_SERIES: [(&str, &str, &str); 13] = [
    ("fluid/flow_rate_in", "U0 a^2", "flux through the inlet plane (duct: section y = 0)"),
    ("fluid/flow_rate_out", "U0 a^2", "flux through the outlet plane (duct: mid-length section)"),
    ("fluid/max_speed", "U0", "largest speed at cell centres"),
    ("fluid/max_divergence", "U0/a", "max |div u| after the projection"),
    ("fluid/kinetic_energy", "rho U0^2 a^3", "1/2 sum over faces of u_f^2 h^3"),
    ("fluid/rate_of_change", "U0^2/a", "max |u^(n+1) - u^n| / dt"),
    ("fluid/drive_gradient", "mu U0/a^2", "driving pressure gradient -dp/dy (periodic duct)"),
    ("solver/dt", "a/U0", "time step"),
    ("solver/dt_limit", "1", "limit that set dt: 0 CFL, 1 dt_max, 2 growth, 3 output landing, 4 heuristic elastic, 5 heuristic bending, 6 spectral membrane"),
    ("solver/pressure_cycles", "1", "multigrid V-cycles of the pressure solve"),
    ("solver/pressure_residual", "U0/a", "final max residual of the pressure solve (= max |div u|)"),
    ("solver/viscous_cycles", "1", "V-cycles of the three viscous solves, summed"),
    ("solver/viscous_residual", "U0", "largest final residual of the viscous solves over the diagonal α + 6/h² (their velocity error estimate)"),
];

/// The values of [`FLUID_SERIES`], in the same order.
pub fn fluid_values(s: &FluidScalars) -> [f64; 13] {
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

/// Membrane time-step series, logged when the case has capsules: (name, unit, meaning).
pub const MEMBRANE_SOLVER_SERIES: [(&str, &str, &str); 5] = [
    (
        "solver/dt_elastic",
        "a/U0",
        "heuristic elastic limit c_el Ca h_min (smallest over capsules; bounds dt in heuristic mode)",
    ),
    (
        "solver/dt_bending",
        "a/U0",
        "heuristic bending limit c_b Ca h_min^3 / Eb* (smallest over capsules; 0 = no bending; bounds dt in heuristic mode)",
    ),
    (
        "solver/dt_spectral",
        "a/U0",
        "spectral membrane limit spectral_cfl / Lambda of the linearised membrane (smallest over capsules; 0 = heuristic mode)",
    ),
    ("solver/near_wall_nodes", "1", "nodes whose kernel crosses a wall (all capsules)"),
    ("solver/capsules", "1", "capsules in the domain"),
];

/// Per-capsule series `capsule/<id>/<suffix>`: (suffix, unit, meaning).
pub const CAPSULE_SERIES: [(&str, &str, &str); 21] = [
    ("centroid_x", "a", "volume centroid x"),
    ("centroid_y", "a", "volume centroid y"),
    ("centroid_z", "a", "volume centroid z"),
    ("velocity_x", "U0", "mean node velocity x"),
    ("velocity_y", "U0", "mean node velocity y"),
    ("velocity_z", "U0", "mean node velocity z"),
    ("speed", "U0", "|mean node velocity|"),
    ("area", "a^2", "membrane area"),
    ("reduced_area", "1", "A = area / (4 pi a^2)"),
    ("volume", "a^3", "enclosed volume"),
    ("volume_drift", "1", "(V - V0)/V0, uncorrected"),
    ("sigma2_max", "Gs", "largest principal tension, max over triangles"),
    ("sigma2_mean", "Gs", "largest principal tension, area-weighted mean"),
    ("sigma2_mean_tri", "Gs", "largest principal tension, plain mean over triangles"),
    ("taylor_d", "1", "Taylor deformation (L - B)/(L + B) in the y-z (shear) plane"),
    ("axis_long", "a", "longest semi-axis of the equivalent ellipsoid"),
    ("near_wall", "1", "nodes whose kernel crosses a wall"),
    ("min_angle", "deg", "smallest triangle angle (mesh quality)"),
    (
        "min_angle_unstretched",
        "deg",
        "smallest triangle angle with the neighbourhood's stretch removed (mesh distortion, not material strain)",
    ),
    ("volume_correction", "1", "cumulative volume added by the optional correction / V0 (0 when off)"),
    ("wall_distance", "cells", "smallest node-to-wall distance in grid cells (the kernel reaches 2)"),
];

/// The membrane's section by the mid-plane z = 0, MCAP only, every mesh frame: one message of
/// 4n values `x_a, y_a, x_b, y_b` per segment (a), topic `capsule/<id>/outline_z0`.
pub const OUTLINE_SERIES: (&str, &str, &str) =
    ("outline_z0", "a", "section of the membrane by z = 0 as segments [x_a, y_a, x_b, y_b]...");

/// Interspacing series of the pair of capsules i, i + 1: `pair/<i>/d`.
pub const PAIR_SERIES: (&str, &str, &str) =
    ("d", "1", "interspacing |xc_i - xc_(i+1)| / 2 - 1 (a) of capsules i and i + 1");

/// Membrane gap of the pair of capsules i, i + 1: `pair/<i>/gap`, logged only while it is below
/// [`crate::diagnostics::MEMBRANE_GAP_REACH`].
pub const PAIR_GAP_SERIES: (&str, &str, &str) = (
    "gap",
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

/// The values of [`CAPSULE_SERIES`], in the same order.
pub fn capsule_values(s: &crate::diagnostics::CapsuleScalars) -> [f64; 21] {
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

/// Rerun entity of a capsule's membrane mesh.
pub fn capsule_mesh(id: usize) -> String {
    format!("world/capsules/{id}/mesh")
}
/// Rerun entity of a capsule's current centroid (a labelled point).
pub fn capsule_centroid(id: usize) -> String {
    format!("world/capsules/{id}/centroid")
}
/// Rerun entity of block `k` of a capsule's centroid track: the path is cut into line strips of
/// [`TRACK_BLOCK`] segments; only the growing last block is re-logged with each frame.
pub fn capsule_track(id: usize, k: usize) -> String {
    format!("world/capsules/{id}/track/{k}")
}
/// Segments per track block.
pub const TRACK_BLOCK: usize = 32;
/// Passage metrics of a capsule (text, logged once known) and their markers on the time series:
/// `capsule/<id>/passage/<marker>` for the markers of [`PASSAGE_MARKERS`].
pub fn capsule_passage(id: usize) -> String {
    format!("capsule/{id}/passage")
}
/// Markers of the passage metrics: (name, series it marks, meaning).
pub const PASSAGE_MARKERS: [(&str, &str, &str); 4] = [
    ("v_eq", "speed", "Veq: speed at t0 - 5"),
    ("v_min", "speed", "Vmin in the corner, at t0"),
    ("v_max", "speed", "Vmax: overshoot after the corner"),
    ("a_max", "reduced_area", "Amax: largest reduced area"),
];
/// Text log of every capsule's passage metrics, one entry at each capsule's t0.
pub const PASSAGE_LOG: &str = "passages";
/// Entity of one passage marker.
pub fn passage_marker(id: usize, name: &str) -> String {
    format!("capsule/{id}/passage/{name}")
}
/// The membrane's section by z = 0 in the 3D scene of a replayed log (line segments).
pub fn capsule_outline(id: usize) -> String {
    format!("world/capsules/{id}/outline")
}
/// Rerun entity holding everything of one capsule (cleared when it is removed).
pub fn capsule_root(id: usize) -> String {
    format!("world/capsules/{id}")
}
/// Rerun text entity describing the σ2 colour scale.
pub const MESH_LEGEND: &str = "world/capsules/legend";
