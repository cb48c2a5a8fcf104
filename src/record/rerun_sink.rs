//! Rerun sink: walls, mid-plane slice, scalar series.
//!
//! Deterministic files: the recording id is the case name and the wall-clock `log_time`
//! timeline is off; data carry the `step` (sequence) and `sim_time` (duration, 1 s = 1 a/U0)
//! timelines.

use super::paths;
use crate::error::{Error, Result};
use crate::fluid::grid::Geometry;
use crate::scene::walls::wall_quads;
use rerun::components::Colormap;
use rerun::{ChannelDatatype, DepthImage, ImageFormat, Mesh3D, RecordingStream, RecordingStreamBuilder};
use std::path::PathBuf;
use std::time::Duration;

/// Where the Rerun data go.
#[derive(Clone, Debug)]
pub enum Target {
    Save(PathBuf),
    Spawn,
    Connect(String),
}

pub struct RerunSink {
    rec: RecordingStream,
    live: bool,
    bytes: Vec<u8>,
    /// Colour range of σ2 (Gs), fixed for the run.
    pub sigma2_range: [f64; 2],
    /// Capsules whose static content (series styling, mesh topology) is logged.
    capsules_seen: Vec<usize>,
    /// Pairs whose interspacing series is styled.
    pairs_seen: Vec<usize>,
    tracks: std::collections::BTreeMap<usize, Vec<[f32; 3]>>,
}

/// Points of the centroid track logged with each mesh frame (a trailing window, so that the
/// file grows linearly with the number of frames).
const TRACK_POINTS: usize = 400;

/// Viridis colour map at `x ∈ [0, 1]` (piecewise linear through 9 samples of the matplotlib
/// table).
pub fn viridis(x: f64) -> rerun::Color {
    const T: [[f64; 3]; 9] = [
        [68.0, 1.0, 84.0],
        [71.0, 44.0, 122.0],
        [59.0, 81.0, 139.0],
        [44.0, 113.0, 142.0],
        [33.0, 144.0, 141.0],
        [39.0, 173.0, 129.0],
        [92.0, 200.0, 99.0],
        [170.0, 220.0, 50.0],
        [253.0, 231.0, 37.0],
    ];
    let s = x.clamp(0.0, 1.0) * 8.0;
    let i = (s.floor() as usize).min(7);
    let f = s - i as f64;
    let c = |k: usize| (T[i][k] + f * (T[i + 1][k] - T[i][k])).round() as u8;
    rerun::Color::from_rgb(c(0), c(1), c(2))
}

fn rr<E: std::fmt::Display>(e: E) -> Error {
    Error::Record(e.to_string())
}

/// Default layout: 3D scene and mid-plane slice on the left, the case text and legend below
/// them, time-series panels on the right (flow rates, speed, divergence, energy, steadiness,
/// step size, solver work and residuals).
pub fn blueprint() -> rerun::blueprint::Blueprint {
    use rerun::blueprint::{
        Blueprint, Grid, Horizontal, Spatial2DView, Spatial3DView, Tabs, TextDocumentView, TimeSeriesView, Vertical,
    };
    let ts = |title: &str, contents: &[&str]| -> rerun::blueprint::ContainerLike {
        TimeSeriesView::new(title).with_contents(contents.iter().map(|c| format!("/{c}"))).into()
    };
    Blueprint::new(Horizontal::new([
        Vertical::new([
            Spatial3DView::new("Scene").with_origin("/world").into(),
            Spatial2DView::new("Mid-plane speed |u| (z = 0)").with_origin("/slice").into(),
            Tabs::new([
                TextDocumentView::new("Colour scale").with_origin(format!("/{}", paths::SLICE_LEGEND)).into(),
                TextDocumentView::new("Membrane colours").with_origin(format!("/{}", paths::MESH_LEGEND)).into(),
                TextDocumentView::new("Case").with_origin(format!("/{}", paths::CASE_TEXT)).into(),
            ])
            .into(),
        ])
        .with_row_shares([3.0, 3.0, 1.0])
        .into(),
        Grid::new([
            ts("Flow rate in / out [U0 a²]", &["fluid/flow_rate_in", "fluid/flow_rate_out"]),
            ts("Max speed [U0]", &["fluid/max_speed"]),
            ts("Max |div u| [U0/a]", &["fluid/max_divergence"]),
            ts("Kinetic energy", &["fluid/kinetic_energy"]),
            ts("max |∂u/∂t| [U0²/a]", &["fluid/rate_of_change"]),
            ts("Δt [a/U0]", &["solver/dt"]),
            ts("V-cycles", &["solver/pressure_cycles", "solver/viscous_cycles"]),
            ts("Final residuals", &["solver/pressure_residual", "solver/viscous_residual"]),
            ts("Driving gradient (duct)", &["fluid/drive_gradient"]),
            ts("Capsule 0 speed [U0]", &["capsule/0/speed", "capsule/0/velocity_x", "capsule/0/velocity_y"]),
            ts("Capsule 0 σ2 max / mean [Gs]", &["capsule/0/sigma2_max", "capsule/0/sigma2_mean"]),
            ts("Capsule 0 volume drift", &["capsule/0/volume_drift"]),
            ts("Capsule 0 Taylor D / long semi-axis", &["capsule/0/taylor_d", "capsule/0/axis_long"]),
            ts("Δt and membrane limits [a/U0]", &["solver/dt", "solver/dt_elastic", "solver/dt_bending"]),
        ])
        .into(),
    ]))
}

impl RerunSink {
    fn with_stream(rec: RecordingStream, live: bool) -> RerunSink {
        RerunSink {
            rec,
            live,
            bytes: Vec::new(),
            sigma2_range: [0.0, 1.0],
            capsules_seen: Vec::new(),
            pairs_seen: Vec::new(),
            tracks: Default::default(),
        }
    }

    /// Open the sink. `spawn` fails at once when no `rerun` viewer executable is found; an
    /// unreachable `connect` address only shows when flushing (reported by [`RerunSink::finish`]).
    pub fn open(target: &Target, recording_id: &str) -> Result<RerunSink> {
        let b =
            RecordingStreamBuilder::new("capsule_view").recording_id(recording_id).with_default_blueprint(blueprint());
        let (rec, live) = match target {
            Target::Save(p) => (b.save(p).map_err(rr)?, false),
            Target::Spawn => (b.spawn().map_err(rr)?, true),
            Target::Connect(addr) => {
                let url = if addr.contains("://") { addr.clone() } else { format!("rerun+http://{addr}/proxy") };
                (b.connect_grpc_opts(url).map_err(rr)?, true)
            }
        };
        rec.set_log_time_enabled(false);
        Ok(RerunSink::with_stream(rec, live))
    }

    /// In-memory sink for tests: returns the sink and its storage.
    pub fn memory(recording_id: &str) -> Result<(RerunSink, rerun::sink::MemorySinkStorage)> {
        let (rec, storage) =
            RecordingStreamBuilder::new("capsule_view").recording_id(recording_id).memory().map_err(rr)?;
        rec.set_log_time_enabled(false);
        Ok((RerunSink::with_stream(rec, false), storage))
    }

    fn time(&self, step: u64, t: f64) {
        self.rec.set_time_sequence(paths::TIMELINE_STEP, step as i64);
        self.rec.set_duration_secs(paths::TIMELINE_SIM, t);
    }

    /// Static content: walls, the case text, the slice colour scale, series styling.
    pub fn begin(&mut self, geo: &Geometry, case_text: &str, speed_range: [f64; 2], walls: bool) -> Result<()> {
        if walls {
            let quads = wall_quads(geo);
            let mut pos = Vec::with_capacity(quads.len() * 4);
            let mut tri = Vec::with_capacity(quads.len() * 2);
            for q in &quads {
                let b = pos.len() as u32;
                pos.extend(q.iter().map(|p| [p[0] as f32, p[1] as f32, p[2] as f32]));
                tri.push([b, b + 1, b + 2]);
                tri.push([b, b + 2, b + 3]);
            }
            self.rec
                .log_static(
                    paths::WALLS,
                    &Mesh3D::new(pos)
                        .with_triangle_indices(tri)
                        .with_albedo_factor(rerun::Rgba32::from_unmultiplied_rgba(170, 180, 200, 50)),
                )
                .map_err(rr)?;
        }
        self.rec.log_static(paths::CASE_TEXT, &rerun::TextDocument::new(case_text.to_string())).map_err(rr)?;
        let legend = format!(
            "Mid-plane z = 0, speed |u| in U0. Colour map: viridis, fixed range [{:.3}, {:.3}] U0 \
             (dark = {:.3}, yellow = {:.3}); pixels outside the fluid are NaN (blank). Image row 0 is the \
             highest y; one pixel per cell.",
            speed_range[0], speed_range[1], speed_range[0], speed_range[1]
        );
        self.rec.log_static(paths::SLICE_LEGEND, &rerun::TextDocument::new(legend)).map_err(rr)?;
        for (name, unit, what) in paths::FLUID_SERIES {
            self.style_series(name, unit, what)?;
        }
        Ok(())
    }

    pub fn scalars(&mut self, step: u64, t: f64, values: &[f64]) -> Result<()> {
        self.time(step, t);
        for ((name, _, _), v) in paths::FLUID_SERIES.iter().zip(values) {
            self.rec.log(*name, &rerun::Scalars::single(*v)).map_err(rr)?;
        }
        Ok(())
    }

    pub fn slice(
        &mut self,
        step: u64,
        t: f64,
        width: usize,
        height: usize,
        data: &[f32],
        range: [f64; 2],
    ) -> Result<()> {
        self.time(step, t);
        self.bytes.clear();
        self.bytes.extend(data.iter().flat_map(|v| v.to_le_bytes()));
        let img = DepthImage::new(
            self.bytes.clone(),
            ImageFormat::depth([width as u32, height as u32], ChannelDatatype::F32),
        )
        .with_colormap(Colormap::Viridis)
        .with_depth_range([range[0], range[1]]);
        self.rec.log(paths::SLICE_SPEED, &img).map_err(rr)
    }

    /// Per-capsule series (names registered with their meaning on first use).
    pub fn capsules(
        &mut self,
        step: u64,
        t: f64,
        s: &[crate::capsule::CapsuleScalars],
        membrane: [f64; 4],
        pairs: &[(usize, f64)],
    ) -> Result<()> {
        self.time(step, t);
        for ((name, _, _), v) in paths::MEMBRANE_SOLVER_SERIES.iter().zip(membrane) {
            self.rec.log(*name, &rerun::Scalars::single(v)).map_err(rr)?;
        }
        for c in s {
            for ((suffix, _, _), v) in paths::CAPSULE_SERIES.iter().zip(paths::capsule_values(c)) {
                self.rec.log(paths::capsule_series(c.id, suffix), &rerun::Scalars::single(v)).map_err(rr)?;
            }
        }
        for (i, d) in pairs {
            let name = paths::pair_series(*i);
            if !self.pairs_seen.contains(i) {
                self.pairs_seen.push(*i);
                let (_, unit, what) = paths::PAIR_SERIES;
                self.style_series(&name, unit, what)?;
            }
            self.rec.log(name, &rerun::Scalars::single(*d)).map_err(rr)?;
        }
        Ok(())
    }

    /// A capsule left at the outlet: clear its mesh, centroid and track from this time on.
    pub fn capsule_removed(&mut self, step: u64, t: f64, id: usize) -> Result<()> {
        self.time(step, t);
        self.tracks.remove(&id);
        self.rec.log(paths::capsule_root(id), &rerun::Clear::recursive()).map_err(rr)
    }

    /// Static styling (legend name) of one scalar series.
    fn style_series(&self, name: &str, unit: &str, what: &str) -> Result<()> {
        self.rec
            .log_static(name, &rerun::SeriesLines::new().with_names([format!("{name} [{unit}]: {what}")]))
            .map_err(rr)
    }

    /// Static content of a capsule, once before its first frame: series styling, mesh topology,
    /// and (for the first capsule) the membrane solver series and the σ2 legend.
    fn begin_capsule(&mut self, f: &super::MeshFrame<'_>) -> Result<()> {
        if self.capsules_seen.contains(&f.id) {
            return Ok(());
        }
        self.capsules_seen.push(f.id);
        for (suffix, unit, what) in paths::CAPSULE_SERIES {
            self.style_series(&paths::capsule_series(f.id, suffix), unit, what)?;
        }
        let tri: Vec<[u32; 3]> = f.triangles.iter().map(|t| [t[0] as u32, t[1] as u32, t[2] as u32]).collect();
        self.rec
            .log_static(paths::capsule_mesh(f.id), &Mesh3D::update_fields().with_triangle_indices(tri))
            .map_err(rr)?;
        if self.capsules_seen.len() == 1 {
            for (name, unit, what) in paths::MEMBRANE_SOLVER_SERIES {
                self.style_series(name, unit, what)?;
            }
            let [lo, hi] = self.sigma2_range;
            let legend = format!(
                "Membranes coloured by the larger principal tension σ2 (Gs), per vertex the area-weighted mean \
                 of its triangles. Colour map: viridis, fixed range [{lo:.3}, {hi:.3}] Gs for the whole run \
                 (dark = {lo:.3} or below, yellow = {hi:.3} or above). White points: current centroids, \
                 labelled with the capsule number; lines: the centroid track."
            );
            self.rec.log_static(paths::MESH_LEGEND, &rerun::TextDocument::new(legend)).map_err(rr)?;
        }
        Ok(())
    }

    /// One membrane frame: topology once (static), then vertex positions and σ2 colours; the
    /// centroid as a labelled point and the recent track (bounded length).
    pub fn mesh(&mut self, step: u64, t: f64, f: &super::MeshFrame<'_>) -> Result<()> {
        self.begin_capsule(f)?;
        let path = paths::capsule_mesh(f.id);
        self.time(step, t);
        let pos: Vec<[f32; 3]> = f.positions.iter().map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect();
        let [lo, hi] = self.sigma2_range;
        let colors: Vec<rerun::Color> =
            f.sigma2.iter().map(|&s| viridis(((s as f64 - lo) / (hi - lo)).clamp(0.0, 1.0))).collect();
        self.rec
            .log(path.as_str(), &Mesh3D::update_fields().with_vertex_positions(pos).with_vertex_colors(colors))
            .map_err(rr)?;
        let c = [f.centroid[0] as f32, f.centroid[1] as f32, f.centroid[2] as f32];
        self.rec
            .log(
                paths::capsule_centroid(f.id),
                &rerun::Points3D::new([c])
                    .with_radii([0.05])
                    .with_labels([format!("{}", f.id)])
                    .with_colors([rerun::Color::from_rgb(255, 255, 255)]),
            )
            .map_err(rr)?;
        let track = self.tracks.entry(f.id).or_default();
        track.push(c);
        if track.len() > TRACK_POINTS {
            track.remove(0);
        }
        self.rec
            .log(paths::capsule_track(f.id), &rerun::LineStrips3D::new([track.clone()]).with_radii([0.015]))
            .map_err(rr)
    }

    /// Flush and close. For a live viewer that cannot be reached this returns an error that
    /// callers report as a warning, after at most ~10 s.
    pub fn finish(self) -> Result<()> {
        let rec = self.rec;
        if !self.live {
            let r = rec.flush_with_timeout(Duration::from_secs(600));
            drop(rec);
            return r.map_err(|e| Error::Record(format!("flushing the Rerun file: {e}")));
        }
        // With an unreachable gRPC endpoint, closing the stream joins a sink thread that never
        // gives up (rerun 0.36.3): close it on a helper thread and stop waiting after a while;
        // the process ends soon after and takes the thread with it.
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let r = rec.flush_with_timeout(Duration::from_secs(5));
            drop(rec);
            let _ = tx.send(r);
        });
        match rx.recv_timeout(Duration::from_secs(10)) {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => Err(Error::Record(format!("flushing the live Rerun stream: {e}"))),
            Err(_) => Err(Error::Record(
                "the live Rerun viewer did not take the data within 10 s (is it running at that address?); the MCAP log is complete".into(),
            )),
        }
    }
}
