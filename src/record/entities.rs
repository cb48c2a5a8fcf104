//! The Rerun-only entity paths of a recording: the scene, the slices, the meshes, the passage
//! markers. The scalar series (the same name as Rerun entity and MCAP topic) are named in
//! [`crate::log::names`].

use crate::log::names;

pub const WALLS: &str = "world/walls";
/// The fine window's boxes (`numerics.window`), translucent.
pub const WINDOW: &str = "world/window";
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

/// Rerun entity of a capsule's membrane mesh.
pub fn capsule_mesh(id: usize) -> String {
    format!("world/capsules/{id}/mesh")
}
/// Rerun entity of a capsule's current centroid (a labelled point).
pub fn capsule_centroid(id: usize) -> String {
    format!("world/capsules/{id}/centroid")
}
/// Rerun entity of block `k` of a capsule's centroid track: the path is cut into line strips of
/// [`super::rerun_sink::TRACK_BLOCK`] segments; only the growing last block is re-logged with each frame.
pub fn capsule_track(id: usize, k: usize) -> String {
    format!("world/capsules/{id}/track/{k}")
}
/// Passage metrics of a capsule (text, logged once known) and their markers on the time series:
/// `capsule/<id>/passage/<marker>` for the markers of [`PASSAGE_MARKERS`].
pub fn capsule_passage(id: usize) -> String {
    format!("capsule/{id}/passage")
}
/// Markers of the passage metrics: (name, series it marks, meaning).
pub const PASSAGE_MARKERS: [(&str, &str, &str); 4] = [
    ("v_eq", names::capsule::SPEED, "Veq: speed at t0 - 5"),
    ("v_min", names::capsule::SPEED, "Vmin in the corner, at t0"),
    ("v_max", names::capsule::SPEED, "Vmax: overshoot after the corner"),
    ("a_max", names::capsule::REDUCED_AREA, "Amax: largest reduced area"),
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
