//! Rerun sink: walls, σ2-coloured membranes, centroid tracks, mid-plane slices (2D images and
//! the speed placed on z = 0 in the 3D scene), scalar series with the passage metrics marked
//! once known, and a default layout sent with the recording.
//!
//! Cost: scalar series are buffered and sent as columns ([`SCALAR_BLOCK`] samples per chunk, or
//! at least every [`SCALAR_FLUSH_FILE`] / [`SCALAR_FLUSH_LIVE`] of wall time), so a run at one
//! sample per step does not pay one Arrow chunk (≈ 1 kB of schema) per sample; the mesh
//! topology is static; a track re-logs only its last block of [`TRACK_BLOCK`] segments.
//!
//! Deterministic content: the recording id is the case name and the wall-clock `log_time`
//! timeline is off; data carry the `step` (sequence) and `sim_time` (duration, 1 s = 1 a/U0)
//! timelines.

use super::{entities, values};
use crate::analysis::passage::Passage;
use crate::case::{Case, SliceField};
use crate::diagnostics::{MidPlane, SliceFields};
use crate::error::{Error, Result};
use crate::fluid::grid::Geometry;
use crate::log::names::{self, capsule, fluid, solver};
use crate::log::{Log, Series};
use crate::scene::walls::wall_quads;
use rerun::components::Colormap;
use rerun::{ChannelDatatype, DepthImage, ImageFormat, Mesh3D, RecordingStream, RecordingStreamBuilder};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Where the Rerun data go.
#[derive(Clone, Debug)]
pub enum Target {
    Save(PathBuf),
    Spawn,
    Connect(String),
}

/// Scalar samples per series sent as one chunk.
pub const SCALAR_BLOCK: usize = 256;
/// Segments per block of a centroid track ([`entities::capsule_track`]).
pub const TRACK_BLOCK: usize = 32;
/// Longest wall time a buffered scalar sample waits when saving to a file.
pub const SCALAR_FLUSH_FILE: Duration = Duration::from_secs(30);
/// … and when streaming to a live viewer.
pub const SCALAR_FLUSH_LIVE: Duration = Duration::from_millis(500);

/// What the recording shows and how (from the case's `[output]`).
#[derive(Clone, Debug)]
pub struct Display {
    /// Colour range of the speed slice, U0.
    pub speed_range: [f64; 2],
    /// Colour range of σ2, Gs.
    pub sigma2_range: [f64; 2],
    /// Pressure and vorticity colour ranges; `None`: fixed from the first slice.
    pub pressure_range: Option<[f64; 2]>,
    pub vorticity_range: Option<[f64; 2]>,
    /// Mid-plane fields (velocity = arrows).
    pub slices: SliceFields,
    /// Arrow spacing on the slice, a (0 = none).
    pub arrow_spacing: f64,
    pub normals: bool,
    /// Capsules the layout has panels for (ids 0..capsules).
    pub capsules: usize,
    /// Tabs the layout opens on, by name (`--open-tab`; [`layout_tabs`] lists them); each
    /// other tab group opens on its first tab.
    pub open_tabs: Vec<String>,
}

impl Display {
    pub fn from_case(case: &Case) -> Display {
        let o = &case.output;
        let on = |f: SliceField| o.slice_interval > 0.0 && o.slice_fields.contains(&f);
        let capsules = match (&case.capsule, &case.release) {
            (None, _) => 0,
            (Some(_), Some(r)) => r.count,
            (Some(_), None) => 1,
        };
        Display {
            speed_range: o.speed_range,
            sigma2_range: case.sigma2_range(),
            pressure_range: o.pressure_range,
            vorticity_range: o.vorticity_range,
            slices: SliceFields {
                speed: on(SliceField::Speed),
                velocity: o.slice_interval > 0.0 && o.slice_arrows > 0.0,
                pressure: on(SliceField::Pressure),
                vorticity: on(SliceField::Vorticity),
            },
            arrow_spacing: o.slice_arrows,
            normals: o.mesh_normals,
            capsules,
            open_tabs: Vec::new(),
        }
    }
}

/// Buffered samples of one scalar series.
#[derive(Default)]
struct Column {
    steps: Vec<i64>,
    times: Vec<f64>,
    values: Vec<f64>,
}

pub struct RerunSink {
    rec: RecordingStream,
    live: bool,
    pub display: Display,
    /// Capsules whose static content (series styling, mesh topology) is logged.
    capsules_seen: Vec<usize>,
    /// Pairs whose interspacing series is styled.
    pairs_seen: Vec<usize>,
    tracks: BTreeMap<usize, Track>,
    columns: BTreeMap<String, Column>,
    last_flush: Instant,
    /// The capsule series the passage metrics need, kept until the capsule is marked.
    history: Log,
    marked: Vec<usize>,
    /// Pressure and vorticity colour ranges once fixed from the data.
    pressure_fixed: Option<[f64; 2]>,
    vorticity_fixed: Option<[f64; 2]>,
    /// The slice legend and the solid mask are logged (first slice).
    legend_logged: bool,
    /// The first marked passage's window [t0 − 5, t0 + 10] (a/U0).
    passage_window: Option<[f64; 2]>,
}

/// Viridis colour map at `x ∈ [0, 1]` (piecewise linear through 9 samples of the matplotlib
/// table).
pub fn viridis(x: f64) -> rerun::Color {
    let [r, g, b] = viridis_rgb(x);
    rerun::Color::from_rgb(r, g, b)
}

fn viridis_rgb(x: f64) -> [u8; 3] {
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
    let s = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) * 8.0 };
    let i = (s.floor() as usize).min(7);
    let f = s - i as f64;
    let c = |k: usize| (T[i][k] + f * (T[i + 1][k] - T[i][k])).round() as u8;
    [c(0), c(1), c(2)]
}

/// Line colour of capsule `id` in every panel (matplotlib's tab10, cycled).
pub fn capsule_color(id: usize) -> rerun::Color {
    const C: [[u8; 3]; 10] = [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [127, 127, 127],
        [188, 189, 34],
        [23, 190, 207],
    ];
    let [r, g, b] = C[id % C.len()];
    rerun::Color::from_rgb(r, g, b)
}

pub(crate) fn rr<E: std::fmt::Display>(e: E) -> Error {
    Error::Record(e.to_string())
}

fn ts(title: &str, contents: impl IntoIterator<Item = String>) -> rerun::blueprint::ContainerLike {
    rerun::blueprint::TimeSeriesView::new(title).with_contents(contents.into_iter().map(|c| format!("/{c}"))).into()
}

/// Fluid and solver panels (every scene).
fn fluid_panels(capsules: bool) -> Vec<rerun::blueprint::ContainerLike> {
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let mut p = vec![
        ts("Flow rate in / out [U0 a²]", s(&[fluid::FLOW_RATE_IN, fluid::FLOW_RATE_OUT])),
        ts("Max speed [U0]", s(&[fluid::MAX_SPEED])),
        ts("Max |div u| [U0/a]", s(&[fluid::MAX_DIVERGENCE])),
        ts("Kinetic energy", s(&[fluid::KINETIC_ENERGY])),
        ts("max |∂u/∂t| [U0²/a]", s(&[fluid::RATE_OF_CHANGE])),
        ts("V-cycles", s(&[solver::PRESSURE_CYCLES, solver::VISCOUS_CYCLES])),
        ts("Final residuals", s(&[solver::PRESSURE_RESIDUAL, solver::VISCOUS_RESIDUAL])),
        ts("Driving gradient (duct)", s(&[fluid::DRIVE_GRADIENT])),
    ];
    if capsules {
        p.push(ts(
            "Δt and membrane limits [a/U0]",
            s(&[solver::DT, solver::DT_SPECTRAL, solver::DT_ELASTIC, solver::DT_BENDING]),
        ));
        p.push(ts("Near-wall nodes, capsules in the domain", s(&[solver::NEAR_WALL_NODES, solver::CAPSULES])));
    } else {
        p.push(ts("Δt [a/U0]", s(&[solver::DT])));
    }
    p
}

// The tabs of the default layout, by their titles.
const TAB_CAPSULES: &str = "Capsules";
const TAB_HEALTH: &str = "Membrane health";
const TAB_FLUID: &str = "Fluid and solver";
const TAB_PASSAGES: &str = "Passage metrics";
const TAB_MESH_LEGEND: &str = "Membrane colours";
const TAB_SLICE_LEGEND: &str = "Slice colours";
const TAB_CASE: &str = "Case";
const TAB_SLICE_SPEED: &str = "Mid-plane speed |u| [U0]";
const TAB_SLICE_PRESSURE: &str = "Mid-plane pressure [μU0/a]";
const TAB_SLICE_VORTICITY: &str = "Mid-plane vorticity ω_z [U0/a]";

/// The slice views `d` records: (entity, tab title), in the layout's order.
fn slice_tabs(d: &Display) -> impl Iterator<Item = (&'static str, &'static str)> {
    [
        (d.slices.speed, entities::SLICE_SPEED, TAB_SLICE_SPEED),
        (d.slices.pressure, entities::SLICE_PRESSURE, TAB_SLICE_PRESSURE),
        (d.slices.vorticity, entities::SLICE_VORTICITY, TAB_SLICE_VORTICITY),
    ]
    .into_iter()
    .filter_map(|(on, path, title)| on.then_some((path, title)))
}

/// The tabs of the default layout of `d`, in groups (each group opens on its first tab unless
/// [`Display::open_tabs`] names another of it).
pub fn layout_tabs(d: &Display) -> Vec<Vec<&'static str>> {
    let mut groups = Vec::new();
    if d.capsules > 0 {
        groups.push(vec![TAB_CAPSULES, TAB_HEALTH, TAB_FLUID]);
    }
    let slices: Vec<_> = slice_tabs(d).map(|(_, title)| title).collect();
    if slices.len() > 1 {
        groups.push(slices);
    }
    let mut texts = if d.capsules > 0 { vec![TAB_PASSAGES] } else { Vec::new() };
    texts.extend([TAB_MESH_LEGEND, TAB_SLICE_LEGEND, TAB_CASE]);
    groups.push(texts);
    groups
}

/// Check [`Display::open_tabs`] against the layout: each name must be one of its tabs, at most
/// one per tab group, and the tab's blueprint path must be known.
pub fn check_open_tabs(d: &Display) -> Result<()> {
    let groups = layout_tabs(d);
    for (k, name) in d.open_tabs.iter().enumerate() {
        let Some(g) = groups.iter().find(|g| g.contains(&name.as_str())) else {
            let all: Vec<String> = groups.iter().flatten().map(|t| format!("\"{t}\"")).collect();
            return Err(Error::Record(format!(
                "--open-tab \"{name}\": this layout has no such tab; allowed: {}",
                all.join(", ")
            )));
        };
        if let Some(other) = d.open_tabs[..k].iter().find(|o| g.contains(&o.as_str())) {
            return Err(Error::Record(format!(
                "--open-tab \"{name}\" and \"{other}\" are tabs of the same group; name one of them"
            )));
        }
    }
    let probe = rerun::blueprint::Grid::new([]).into();
    if !d.open_tabs.is_empty() && tab_path(&probe).is_none() {
        return Err(Error::Record("--open-tab: this Rerun SDK does not reveal a tab's blueprint path".into()));
    }
    Ok(())
}

/// The blueprint path of a tab (`view/<id>` or `container/<id>`): what a Tabs container's
/// active tab names. rerun 0.36.3 gives a view's path but keeps a container's id private; the
/// container's `Debug` form starts with it (`Grid(Container { id: <uuid>, …`), which the test
/// `recording::open_tab_names_the_active_tab_of_the_layout` checks for the pinned version.
fn tab_path(c: &rerun::blueprint::ContainerLike) -> Option<String> {
    if let rerun::blueprint::ContainerLike::View(v) = c {
        return Some(v.blueprint_path().to_string());
    }
    let debug = format!("{c:?}");
    let id = debug.split("id: ").nth(1)?.split([',', ' ', '}']).next()?;
    let uuid = id.len() == 36 && id.chars().all(|ch| ch.is_ascii_hexdigit() || ch == '-');
    uuid.then(|| format!("container/{id}"))
}

/// A Tabs container of `children` (title, contents), opening on the one [`Display::open_tabs`]
/// names, else on the first.
fn tabs(children: Vec<(&str, rerun::blueprint::ContainerLike)>, open: &[String]) -> rerun::blueprint::ContainerLike {
    let active = children.iter().find(|(t, _)| open.iter().any(|o| o == t)).and_then(|(_, c)| tab_path(c));
    let t = rerun::blueprint::Tabs::new(children.into_iter().map(|(_, c)| c));
    match active {
        Some(p) => t.with_active_tab(p).into(),
        None => t.into(),
    }
}

/// Default layout. Left: the 3D scene (walls, membranes, tracks, the speed slice on z = 0)
/// above the 2D slice views and the legends. Right: with capsules, panels of V (with the
/// Vmin/Vmax/Veq markers), A (Amax), σ2 max, the interspacings d and the volume drift, and a
/// tab with the fluid and solver panels; without capsules, the fluid and solver panels.
pub fn blueprint(d: &Display) -> rerun::blueprint::Blueprint {
    blueprint_looping(d, None)
}

/// [`blueprint`], playing `window` (sim_time, a/U0) on a loop when given: the layout a finished
/// recording is re-sent with, looping the first capsule's passage [t0 − 5, t0 + 10].
pub fn blueprint_looping(d: &Display, window: Option<[f64; 2]>) -> rerun::blueprint::Blueprint {
    use rerun::blueprint::components::{LoopMode, PanelState, PlayState};
    use rerun::blueprint::{
        Blueprint, BlueprintPanel, Grid, Horizontal, SelectionPanel, Spatial2DView, Spatial3DView, TextDocumentView,
        TextLogView, TimePanel, Vertical,
    };
    let ids = 0..d.capsules;
    let mut slice_views: Vec<(&str, rerun::blueprint::ContainerLike)> = Vec::new();
    let arrows = if d.slices.velocity { vec![format!("/{}", entities::SLICE_ARROWS)] } else { Vec::new() };
    for (path, title) in slice_tabs(d) {
        let mut c = vec![format!("/{path}"), format!("/{}", entities::SLICE_SOLID)];
        c.extend(arrows.iter().cloned());
        slice_views.push((title, Spatial2DView::new(title).with_origin("/slice").with_contents(c).into()));
    }
    let mut texts: Vec<(&str, rerun::blueprint::ContainerLike)> = Vec::new();
    if d.capsules > 0 {
        let log = TextLogView::new(TAB_PASSAGES).with_origin(format!("/{}", entities::PASSAGE_LOG));
        texts.push((TAB_PASSAGES, log.into()));
    }
    for (name, path) in [
        (TAB_MESH_LEGEND, entities::MESH_LEGEND),
        (TAB_SLICE_LEGEND, entities::SLICE_LEGEND),
        (TAB_CASE, entities::CASE_TEXT),
    ] {
        texts.push((name, TextDocumentView::new(name).with_origin(format!("/{path}")).into()));
    }
    let text = tabs(texts, &d.open_tabs);
    let mut left: Vec<rerun::blueprint::ContainerLike> = vec![Spatial3DView::new("Scene").with_origin("/world").into()];
    // below: a close-up of the membranes (the view frames what it shows: meshes and centroids,
    // not the tracks) beside the 2D slice view(s)
    let mut lower: Vec<rerun::blueprint::ContainerLike> = Vec::new();
    if d.capsules > 0 {
        let close: Vec<String> = ids
            .clone()
            .flat_map(|i| [format!("/{}", entities::capsule_mesh(i)), format!("/{}", entities::capsule_centroid(i))])
            .collect();
        lower.push(Spatial3DView::new("Membranes (σ2)").with_origin("/world").with_contents(close).into());
    }
    match slice_views.len() {
        0 => {}
        1 => lower.extend(slice_views.into_iter().map(|(_, v)| v)),
        _ => lower.push(tabs(slice_views, &d.open_tabs)),
    }
    match lower.len() {
        0 => {}
        1 => left.extend(lower),
        _ => left.push(Horizontal::new(lower).into()),
    }
    let shares = if left.len() > 1 { vec![1.0, 1.0] } else { vec![1.0] };
    let left = Vertical::new(left).with_row_shares(shares);
    let right: rerun::blueprint::ContainerLike = if d.capsules == 0 {
        Grid::new(fluid_panels(false)).into()
    } else {
        let per = |q: &str| ids.clone().map(move |i| names::capsule_series(i, q)).collect::<Vec<_>>();
        let markers = |series: &str| {
            ids.clone()
                .flat_map(|i| {
                    entities::PASSAGE_MARKERS
                        .iter()
                        .filter(move |(_, s, _)| *s == series)
                        .map(move |(m, _, _)| entities::passage_marker(i, m))
                })
                .collect::<Vec<_>>()
        };
        let mut v = per(capsule::SPEED);
        v.extend(markers(capsule::SPEED));
        let mut a = per(capsule::REDUCED_AREA);
        a.extend(markers(capsule::REDUCED_AREA));
        let mut panels =
            vec![ts("V [U0] ◆ Veq Vmin Vmax", v), ts("A ◆ Amax", a), ts("σ2 max [Gs]", per(capsule::SIGMA2_MAX))];
        if d.capsules > 1 {
            panels.push(ts("d", (0..d.capsules - 1).map(names::pair_series)));
        }
        let mut health = vec![
            ts("(V − V0)/V0", per(capsule::VOLUME_DRIFT)),
            ts("wall gap [cells]", per(capsule::WALL_DISTANCE)),
            ts(
                "smallest triangle angle [°]: plain, unstretched",
                [per(capsule::MIN_ANGLE), per(capsule::MIN_ANGLE_UNSTRETCHED)].concat(),
            ),
            ts("near-wall nodes", per(capsule::NEAR_WALL)),
        ];
        if d.capsules > 1 {
            health.push(ts("membrane gap [a]", (0..d.capsules - 1).map(names::pair_gap_series)));
        }
        tabs(
            vec![
                (TAB_CAPSULES, Vertical::new(panels).with_name(TAB_CAPSULES).into()),
                (TAB_HEALTH, Grid::new(health).with_name(TAB_HEALTH).into()),
                (TAB_FLUID, Grid::new(fluid_panels(true)).with_name(TAB_FLUID).into()),
            ],
            &d.open_tabs,
        )
    };
    // the side panels start collapsed (more room for the views); the time cursor follows the
    // newest data (a live run as it computes; a file opens at its end)
    let right = Vertical::new([right, text]).with_row_shares([4.0, 1.3]);
    Blueprint::new(Horizontal::new([left.into(), right.into()]).with_column_shares([1.1, 1.0]))
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
        .with_time_panel(match window {
            None => TimePanel::new().with_timeline(entities::TIMELINE_SIM).with_play_state(PlayState::Following),
            Some([a, b]) => TimePanel::new()
                .with_timeline(entities::TIMELINE_SIM)
                .with_time_selection(rerun::time::TimeInt::from_secs(a)..=rerun::time::TimeInt::from_secs(b))
                .with_loop_mode(LoopMode::Selection)
                .with_play_state(PlayState::Playing),
        })
}

impl RerunSink {
    fn with_stream(rec: RecordingStream, live: bool, display: Display) -> RerunSink {
        RerunSink {
            rec,
            live,
            display,
            capsules_seen: Vec::new(),
            pairs_seen: Vec::new(),
            tracks: Default::default(),
            columns: Default::default(),
            last_flush: Instant::now(),
            history: Log::default(),
            marked: Vec::new(),
            pressure_fixed: None,
            vorticity_fixed: None,
            legend_logged: false,
            passage_window: None,
        }
    }

    /// Open the sink. `spawn` fails at once when no `rerun` viewer executable is found; an
    /// unreachable `connect` address only shows when flushing (reported by [`RerunSink::finish`]).
    pub fn open(target: &Target, recording_id: &str, display: Display) -> Result<RerunSink> {
        let (rec, live) = open_stream(target, recording_id, blueprint(&display))?;
        Ok(RerunSink::with_stream(rec, live, display))
    }

    /// In-memory sink for tests: returns the sink and its storage.
    pub fn memory(recording_id: &str, display: Display) -> Result<(RerunSink, rerun::sink::MemorySinkStorage)> {
        let (rec, storage) = RecordingStreamBuilder::new("capsule_view")
            .recording_id(recording_id)
            .with_default_blueprint(blueprint(&display))
            .memory()
            .map_err(rr)?;
        rec.set_log_time_enabled(false);
        Ok((RerunSink::with_stream(rec, false, display), storage))
    }

    /// What this sink takes from the time loop.
    pub fn wants(&self) -> crate::sim::observe::Wants {
        crate::sim::observe::Wants {
            scalars: true,
            slices: self.display.slices,
            meshes: true,
            normals: self.display.normals,
            outlines: false,
        }
    }

    fn time(&self, step: u64, t: f64) {
        self.rec.set_time_sequence(entities::TIMELINE_STEP, step as i64);
        self.rec.set_duration_secs(entities::TIMELINE_SIM, t);
    }

    /// Static content: walls, the case text, series styling.
    pub fn begin(&mut self, geo: &Geometry, case_text: &str, walls: bool) -> Result<()> {
        self.rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP()).map_err(rr)?;
        if walls {
            log_walls(&self.rec, geo)?;
        }
        self.rec.log_static(entities::CASE_TEXT, &rerun::TextDocument::new(case_text.to_string())).map_err(rr)?;
        for (name, unit, what) in names::FLUID_SERIES {
            style_series(&self.rec, name, unit, what, None)?;
        }
        Ok(())
    }

    /// Buffer one scalar sample; flushes the buffers when they are full or old.
    fn push(&mut self, name: &str, step: u64, t: f64, v: f64) -> Result<()> {
        let c = match self.columns.get_mut(name) {
            Some(c) => c,
            None => self.columns.entry(name.to_string()).or_default(),
        };
        c.steps.push(step as i64);
        c.times.push(t);
        c.values.push(v);
        let full = c.values.len() >= SCALAR_BLOCK;
        let age = if self.live { SCALAR_FLUSH_LIVE } else { SCALAR_FLUSH_FILE };
        if full || self.last_flush.elapsed() >= age {
            self.flush_scalars()?;
        }
        Ok(())
    }

    /// Send every buffered scalar sample (one chunk per series).
    fn flush_scalars(&mut self) -> Result<()> {
        for (name, c) in &mut self.columns {
            if c.values.is_empty() {
                continue;
            }
            let times = [
                rerun::TimeColumn::new_sequence(entities::TIMELINE_STEP, c.steps.drain(..)),
                rerun::TimeColumn::new_duration_secs(entities::TIMELINE_SIM, c.times.drain(..)),
            ];
            let cols = rerun::Scalars::new(c.values.drain(..)).columns_of_unit_batches().map_err(rr)?;
            self.rec.send_columns(name.as_str(), times, cols).map_err(rr)?;
        }
        self.last_flush = Instant::now();
        Ok(())
    }

    pub fn scalars(&mut self, step: u64, t: f64, values: &[f64]) -> Result<()> {
        for ((name, _, _), v) in names::FLUID_SERIES.iter().zip(values) {
            self.push(name, step, t, *v)?;
        }
        Ok(())
    }

    /// The fixed pressure and vorticity colour ranges: the case's, else from this (first) slice.
    /// The pressure and vorticity colour ranges: the case's, else fixed from the first slice on
    /// which the field is not uniform (a run from rest, or the pressure before the first step,
    /// is uniform: those frames get a provisional ±1 around the value). The legend is (re)logged
    /// whenever a range is fixed.
    fn slice_ranges(&mut self, plane: &MidPlane) -> Result<([f64; 2], [f64; 2])> {
        let (pr, p_new) = colour_range(&mut self.pressure_fixed, self.display.pressure_range, &plane.pressure, false);
        let (vr, v_new) = colour_range(&mut self.vorticity_fixed, self.display.vorticity_range, &plane.vorticity, true);
        let changed = !self.legend_logged || p_new || v_new;
        if changed {
            self.log_slice_legend(pr, vr)?;
        }
        Ok((pr, vr))
    }

    fn log_slice_legend(&mut self, pr: [f64; 2], vr: [f64; 2]) -> Result<()> {
        let d = &self.display;
        let mut legend = format!(
            "Mid-plane z = 0, one pixel per cell (image row 0 = highest y, column 0 = lowest x); pixels outside \
             the fluid are NaN (covered in grey in 2D, not drawn in 3D).\n\n\
             * speed |u| [U0]: viridis, fixed range [{:.3}, {:.3}] (dark = low, yellow = high); also on z = 0 in \
             the 3D scene.\n",
            d.speed_range[0], d.speed_range[1]
        );
        let src = |case: Option<[f64; 2]>, fixed: Option<[f64; 2]>| match (case, fixed) {
            (Some(_), _) => "fixed by the case",
            (None, Some(_)) => "fixed from the first non-uniform slice",
            (None, None) => "provisional: the field is uniform so far",
        };
        if d.slices.pressure {
            legend += &format!(
                "* pressure p [μU0/a]: plasma, range [{:.3}, {:.3}] ({}).\n",
                pr[0],
                pr[1],
                src(d.pressure_range, self.pressure_fixed)
            );
        }
        if d.slices.vorticity {
            legend += &format!(
                "* vorticity ω_z = ∂v/∂x − ∂u/∂y [U0/a]: spectral (diverging), range [{:.3}, {:.3}] ({}).\n",
                vr[0],
                vr[1],
                src(d.vorticity_range, self.vorticity_fixed)
            );
        }
        if d.slices.velocity {
            legend += &format!(
                "* arrows: in-plane velocity (u, v) every {:.3} a; an arrow of length 0.9 × spacing is {:.3} U0.\n",
                d.arrow_spacing, d.speed_range[1]
            );
        }
        self.rec.log_static(entities::SLICE_LEGEND, &rerun::TextDocument::from_markdown(legend)).map_err(rr)?;
        self.legend_logged = true;
        Ok(())
    }

    /// One mid-plane frame: the 2D images, the speed on z = 0 in 3D, the arrows.
    pub fn slice(&mut self, step: u64, t: f64, plane: &MidPlane) -> Result<()> {
        if !self.legend_logged {
            self.log_solid(plane)?;
        }
        let (pr, vr) = self.slice_ranges(plane)?;
        self.time(step, t);
        let (w, h) = (plane.width, plane.height);
        let d = &self.display;
        for (on, path, data, map, range) in [
            (d.slices.speed, entities::SLICE_SPEED, &plane.speed, Colormap::Viridis, d.speed_range),
            (d.slices.pressure, entities::SLICE_PRESSURE, &plane.pressure, Colormap::Plasma, pr),
            (d.slices.vorticity, entities::SLICE_VORTICITY, &plane.vorticity, Colormap::Spectral, vr),
        ] {
            if !on || data.len() != w * h {
                continue;
            }
            let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
            let img = DepthImage::new(bytes, ImageFormat::depth([w as u32, h as u32], ChannelDatatype::F32))
                .with_colormap(map)
                .with_depth_range([range[0], range[1]]);
            self.rec.log(path, &img).map_err(rr)?;
        }
        if d.slices.speed && plane.speed.len() == w * h {
            // one grid map per fluid rectangle (rows of equal x extent), so that no solid region
            // is painted on z = 0; grid-map rows run from the lowest y up
            let [lo, hi] = d.speed_range;
            for (k, (r0, r1, c0, c1)) in fluid_rectangles(plane).into_iter().enumerate() {
                let (rw, rh) = (c1 - c0, r1 - r0);
                let mut rgba = Vec::with_capacity(4 * rw * rh);
                for row in (r0..r1).rev() {
                    for &s in &plane.speed[row * w + c0..row * w + c1] {
                        let [r, g, b] = viridis_rgb((s as f64 - lo) / (hi - lo));
                        rgba.extend([r, g, b, 255]);
                    }
                }
                let x = plane.corner[0] + c0 as f64 * plane.h;
                let y = plane.corner[1] + (h - r1) as f64 * plane.h;
                let map = rerun::GridMap::new(rgba, ImageFormat::rgba8([rw as u32, rh as u32]), plane.h as f32)
                    .with_translation([x as f32, y as f32, 0.0]);
                self.rec.log(format!("{}/{k}", entities::WORLD_SLICE), &map).map_err(rr)?;
            }
        }
        if d.slices.velocity && plane.u.len() == w * h {
            self.arrows(plane)?;
        }
        Ok(())
    }

    /// The solid part of the mid-plane (static, grey, drawn over the 2D images: the viewer
    /// paints their NaN pixels with the lowest colour of the map).
    fn log_solid(&mut self, plane: &MidPlane) -> Result<()> {
        let field = [&plane.speed, &plane.pressure, &plane.u].into_iter().find(|f| !f.is_empty());
        let Some(field) = field else { return Ok(()) };
        let rgba: Vec<u8> =
            field.iter().flat_map(|v| if v.is_nan() { [64, 64, 70, 255] } else { [0, 0, 0, 0] }).collect();
        let img = rerun::Image::from_rgba32(rgba, [plane.width as u32, plane.height as u32])
            .with_draw_order(5.0)
            .with_opacity(0.99);
        self.rec.log_static(entities::SLICE_SOLID, &img).map_err(rr)
    }

    /// In-plane velocity arrows on a lattice of spacing `arrow_spacing`, in the 2D view (pixel
    /// coordinates) and on z = 0 in 3D.
    fn arrows(&mut self, plane: &MidPlane) -> Result<()> {
        let (w, hgt) = (plane.width, plane.height);
        let k = ((self.display.arrow_spacing / plane.h).round() as usize).max(1);
        let scale = 0.9 * self.display.arrow_spacing / self.display.speed_range[1].max(1e-12);
        let (mut o2, mut v2, mut o3, mut v3) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for row in 0..hgt {
            let j = hgt - 1 - row;
            if j % k != k / 2 {
                continue;
            }
            for px in (k / 2..w).step_by(k) {
                let (u, v) = (plane.u[row * w + px], plane.v[row * w + px]);
                if u.is_nan() || v.is_nan() {
                    continue;
                }
                let x = plane.corner[0] + (px as f64 + 0.5) * plane.h;
                let y = plane.corner[1] + (j as f64 + 0.5) * plane.h;
                let (du, dv) = (u as f64 * scale, v as f64 * scale);
                o2.push([px as f32 + 0.5, row as f32 + 0.5]);
                v2.push([(du / plane.h) as f32, (-dv / plane.h) as f32]);
                o3.push([x as f32, y as f32, 0.02]);
                v3.push([du as f32, dv as f32, 0.0]);
            }
        }
        let white = rerun::Color::from_rgb(255, 255, 255);
        self.rec
            .log(
                entities::SLICE_ARROWS,
                &rerun::Arrows2D::from_vectors(v2).with_origins(o2).with_colors([white]).with_radii([0.3]),
            )
            .map_err(rr)?;
        self.rec
            .log(
                entities::WORLD_SLICE_ARROWS,
                &rerun::Arrows3D::from_vectors(v3).with_origins(o3).with_colors([white]).with_radii([0.01]),
            )
            .map_err(rr)
    }

    /// Per-capsule series (names registered with their meaning on first use).
    pub fn capsules(
        &mut self,
        step: u64,
        t: f64,
        s: &[crate::diagnostics::CapsuleScalars],
        membrane: [f64; 5],
        pairs: &[crate::diagnostics::PairScalars],
    ) -> Result<()> {
        if self.capsules_seen.is_empty() && !s.is_empty() {
            for (name, unit, what) in names::MEMBRANE_SOLVER_SERIES {
                style_series(&self.rec, name, unit, what, None)?;
            }
        }
        for ((name, _, _), v) in names::MEMBRANE_SOLVER_SERIES.iter().zip(membrane) {
            self.push(name, step, t, v)?;
        }
        for c in s {
            self.begin_capsule(c.id)?;
            for ((suffix, _, _), v) in names::CAPSULE_SERIES.iter().zip(values::capsule_values(c)) {
                let name = names::capsule_series(c.id, suffix);
                if !self.marked.contains(&c.id) && PASSAGE_INPUTS.contains(suffix) {
                    let e = self.history.series.entry(name.clone()).or_default();
                    e.t.push(t);
                    e.step.push(step as u32);
                    e.v.push(v);
                }
                self.push(&name, step, t, v)?;
            }
        }
        for p in pairs {
            let (name, gap) = (names::pair_series(p.i), names::pair_gap_series(p.i));
            if !self.pairs_seen.contains(&p.i) {
                self.pairs_seen.push(p.i);
                for (n, (_, unit, what)) in [(&name, names::PAIR_SERIES), (&gap, names::PAIR_GAP_SERIES)] {
                    style_series(&self.rec, n, unit, what, Some(capsule_color(p.i)))?;
                }
            }
            self.push(&name, step, t, p.d)?;
            if let Some(g) = p.gap {
                self.push(&gap, step, t, g)?;
            }
        }
        Ok(())
    }

    /// A capsule left at the outlet: clear its mesh, centroid and track from this time on, and
    /// mark its passage metrics.
    pub fn capsule_removed(&mut self, step: u64, t: f64, id: usize) -> Result<()> {
        self.time(step, t);
        self.tracks.remove(&id);
        self.rec.log(entities::capsule_root(id), &rerun::Clear::recursive()).map_err(rr)?;
        self.mark_from_history(id)
    }

    fn mark_from_history(&mut self, id: usize) -> Result<()> {
        if self.marked.contains(&id) {
            return Ok(());
        }
        self.marked.push(id);
        let log = &self.history;
        if let Ok(p) = crate::analysis::passage::passage(log, id, None) {
            mark_passage(&self.rec, log, &p)?;
            let lead = crate::analysis::passage::EQ_LEAD;
            let start = log.capsule(id, capsule::SPEED).ok().and_then(|s| s.t.first().copied());
            let a = (p.t0 - lead).max(start.unwrap_or(0.0));
            self.passage_window.get_or_insert([a, p.t0 + crate::analysis::passage::OVERSHOOT_WINDOW]);
        }
        // keep the other capsules' history only
        self.history.series.retain(|k, _| names::parse_capsule(k).is_none_or(|(i, _)| i != id));
        Ok(())
    }

    /// Static content of a capsule, once: series styling (its colour), the σ2 legend.
    fn begin_capsule(&mut self, id: usize) -> Result<()> {
        if self.capsules_seen.contains(&id) {
            return Ok(());
        }
        self.capsules_seen.push(id);
        for (suffix, unit, what) in names::CAPSULE_SERIES {
            style_series(&self.rec, &names::capsule_series(id, suffix), unit, what, Some(capsule_color(id)))?;
        }
        style_markers(&self.rec, id)?;
        if self.capsules_seen.len() == 1 {
            let [lo, hi] = self.display.sigma2_range;
            let legend = format!(
                "Membranes coloured by the larger principal tension σ2 (Gs), per vertex the area-weighted mean \
                 of its triangles. Colour map: viridis, fixed range [{lo:.3}, {hi:.3}] Gs for the whole run \
                 (dark = {lo:.3} or below, yellow = {hi:.3} or above).\n\nPoints: current centroids, labelled \
                 with the capsule number; lines: the centroid tracks (one colour per capsule, as in the time \
                 series). Plane z = 0: the speed slice (see Slice colours). Walls translucent."
            );
            self.rec.log_static(entities::MESH_LEGEND, &rerun::TextDocument::new(legend)).map_err(rr)?;
        }
        Ok(())
    }

    /// One membrane frame: topology once (static), then vertex positions, σ2 colours and
    /// (optionally) normals; the centroid as a labelled point; the track's last block.
    pub fn mesh(&mut self, step: u64, t: f64, f: &crate::sim::observe::MeshFrame<'_>) -> Result<()> {
        self.begin_capsule(f.id)?;
        let path = entities::capsule_mesh(f.id);
        if !self.tracks.contains_key(&f.id) {
            let tri: Vec<[u32; 3]> = f.triangles.iter().map(|t| [t[0] as u32, t[1] as u32, t[2] as u32]).collect();
            self.rec.log_static(path.as_str(), &Mesh3D::update_fields().with_triangle_indices(tri)).map_err(rr)?;
        }
        self.time(step, t);
        let pos: Vec<[f32; 3]> = f.positions.iter().map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect();
        let [lo, hi] = self.display.sigma2_range;
        let colors: Vec<rerun::Color> = f.sigma2.iter().map(|&s| viridis((s as f64 - lo) / (hi - lo))).collect();
        let mut m = Mesh3D::update_fields().with_vertex_positions(pos).with_vertex_colors(colors);
        if !f.normals.is_empty() {
            m = m.with_vertex_normals(f.normals.iter().map(|n| [n.x as f32, n.y as f32, n.z as f32]));
        }
        self.rec.log(path.as_str(), &m).map_err(rr)?;
        let c = [f.centroid[0] as f32, f.centroid[1] as f32, f.centroid[2] as f32];
        self.rec
            .log(
                entities::capsule_centroid(f.id),
                &rerun::Points3D::new([c])
                    .with_radii([0.06])
                    .with_labels([format!("{}", f.id)])
                    .with_colors([rerun::Color::from_rgb(255, 255, 255)]),
            )
            .map_err(rr)?;
        self.tracks.entry(f.id).or_default().push(&self.rec, f.id, c)
    }

    /// The fine window: one translucent box per region solved for.
    pub fn window(&mut self, step: u64, t: f64, boxes: &[[[f64; 3]; 2]]) -> Result<()> {
        self.time(step, t);
        let half = |b: &[[f64; 3]; 2]| [0, 1, 2].map(|d| (0.5 * (b[1][d] - b[0][d])) as f32);
        let centre = |b: &[[f64; 3]; 2]| [0, 1, 2].map(|d| (0.5 * (b[1][d] + b[0][d])) as f32);
        let arch = rerun::Boxes3D::from_centers_and_half_sizes(boxes.iter().map(centre), boxes.iter().map(half))
            .with_colors([rerun::Color::from_unmultiplied_rgba(255, 200, 60, 40)])
            .with_fill_mode(rerun::FillMode::Solid);
        self.rec.log(entities::WINDOW, &arch).map_err(rr)
    }

    /// Send the buffered scalar series and, for a file, wait until everything logged so far is
    /// written to it (a checkpoint, the periodic flush of a run: what a hard kill would lose).
    pub fn flush(&mut self) -> Result<()> {
        self.flush_scalars()?;
        if !self.live {
            self.rec
                .flush_with_timeout(Duration::from_secs(60))
                .map_err(|e| Error::Record(format!("flushing the Rerun file: {e}")))?;
        }
        Ok(())
    }

    /// Flush and close: marks the passages of capsules still in the domain, sends the buffered
    /// series. For a live viewer that cannot be reached this returns an error that callers
    /// report as a warning, after at most ~10 s.
    pub fn finish(mut self) -> Result<()> {
        for id in self.capsules_seen.clone() {
            self.mark_from_history(id)?;
        }
        self.flush_scalars()?;
        if let (false, Some(w)) = (self.live, self.passage_window) {
            // a finished file opens on the first passage, playing on a loop
            blueprint_looping(&self.display, Some(w))
                .send(&self.rec, rerun::blueprint::BlueprintActivation { make_active: true, make_default: true })
                .map_err(rr)?;
        }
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
            Ok(Err(e)) => Err(Error::Record(format!(
                "the live Rerun viewer did not take all the data ({e}; is it running at that address?); the MCAP log is complete"
            ))),
            Err(_) => Err(Error::Record(
                "the live Rerun viewer did not take the data within 10 s (is it running at that address?); the MCAP log is complete".into(),
            )),
        }
    }
}

/// The capsule series [`crate::analysis::passage::passage`] reads.
const PASSAGE_INPUTS: [&str; 8] = [
    capsule::SPEED,
    capsule::REDUCED_AREA,
    capsule::CENTROID_X,
    capsule::CENTROID_Y,
    capsule::SIGMA2_MAX,
    capsule::SIGMA2_MEAN,
    capsule::SIGMA2_MEAN_TRI,
    capsule::WALL_DISTANCE,
];

/// Static styling of a capsule's passage markers (points, not lines).
pub fn style_markers(rec: &RecordingStream, id: usize) -> Result<()> {
    for (name, _, what) in entities::PASSAGE_MARKERS {
        let s = rerun::SeriesPoints::new()
            .with_names([format!("capsule {id} {}", what.split([':', ' ']).next().unwrap_or(what))])
            .with_colors([capsule_color(id)])
            .with_markers([rerun::components::MarkerShape::Diamond])
            .with_marker_sizes([6.0]);
        rec.log_static(entities::passage_marker(id, name), &s).map_err(rr)?;
    }
    Ok(())
}

/// The step of the sample of `s` nearest to time `t`.
pub(crate) fn step_at(s: &Series, t: f64) -> i64 {
    let i = s.t.partition_point(|&x| x < t).min(s.t.len().saturating_sub(1));
    s.step.get(i).map_or(0, |&k| k as i64)
}

/// Mark one capsule's passage metrics: a point at each metric's time and value on its series
/// ([`entities::PASSAGE_MARKERS`]) and the metrics as text (logged at the end of the series).
pub fn mark_passage(rec: &RecordingStream, log: &Log, p: &Passage) -> Result<()> {
    let id = p.capsule;
    let speed = log.capsule(id, capsule::SPEED)?;
    let mut marks =
        vec![("v_min", p.t0, p.v_min), ("v_max", p.t0 + p.t_vmax, p.v_max), ("a_max", p.t0 + p.t_amax, p.a_max)];
    if let Some(v) = p.v_eq {
        marks.push(("v_eq", p.t0 - crate::analysis::passage::EQ_LEAD, v));
    }
    for (name, t, v) in marks {
        rec.set_time_sequence(entities::TIMELINE_STEP, step_at(speed, t));
        rec.set_duration_secs(entities::TIMELINE_SIM, t);
        rec.log(entities::passage_marker(id, name), &rerun::Scalars::single(v)).map_err(rr)?;
    }
    let o = |v: Option<f64>| v.map_or_else(|| "— (released after t0 − 5)".to_string(), |v| format!("{v:.4}"));
    let text = format!(
        "## Capsule {id}: passage metrics\n\n\
         | metric | value |\n|---|---|\n\
         | t0 (time of Vmin) | {:.3} a/U0 |\n| Veq (V at t0 − 5) | {} U0 |\n| Vmin | {:.4} U0 |\n\
         | Vmin / Veq | {} |\n| Vmax (t0 + {:.2}) | {:.4} U0 |\n| Vmax / Veq | {} |\n\
         | Amax (t0 + {:.2}) | {:.4} |\n| σ2 max peak | {:.4} Gs |\n| closest wall | {:.2} cells |\n\n\
         Definitions: `src/analysis/passage.rs` (the study's conventions).",
        p.t0,
        o(p.v_eq),
        p.v_min,
        o(p.v_min_ratio),
        p.t_vmax,
        p.v_max,
        o(p.v_max_ratio),
        p.t_amax,
        p.a_max,
        p.sigma2_max_peak,
        p.wall_distance_min
    );
    rec.set_time_sequence(entities::TIMELINE_STEP, step_at(speed, p.t0));
    rec.set_duration_secs(entities::TIMELINE_SIM, p.t0);
    let line = format!(
        "capsule {id}: t0 = {:.3}, Vmin = {:.4} (Vmin/Veq {}), Vmax = {:.4} at t0 + {:.2} (Vmax/Veq {}), Amax = {:.4} at t0 + {:.2}, σ2 peak {:.3} Gs",
        p.t0,
        p.v_min,
        o(p.v_min_ratio),
        p.v_max,
        p.t_vmax,
        o(p.v_max_ratio),
        p.a_max,
        p.t_amax,
        p.sigma2_max_peak
    );
    rec.log(entities::PASSAGE_LOG, &rerun::TextLog::new(line)).map_err(rr)?;
    let (t_last, s_last) = (speed.t.last().copied().unwrap_or(p.t0), speed.step.last().copied().unwrap_or(0));
    rec.set_time_sequence(entities::TIMELINE_STEP, s_last as i64);
    rec.set_duration_secs(entities::TIMELINE_SIM, t_last);
    rec.log(entities::capsule_passage(id), &rerun::TextDocument::from_markdown(text)).map_err(rr)
}

/// Open a recording stream to `target` with `blueprint` as its default layout; `true` when live.
pub fn open_stream(
    target: &Target,
    recording_id: &str,
    blueprint: rerun::blueprint::Blueprint,
) -> Result<(RecordingStream, bool)> {
    let b = RecordingStreamBuilder::new("capsule_view").recording_id(recording_id).with_default_blueprint(blueprint);
    let (rec, live) = match target {
        Target::Save(p) => (b.save(p).map_err(rr)?, false),
        Target::Spawn => (b.spawn().map_err(rr)?, true),
        Target::Connect(addr) => {
            let url = if addr.contains("://") { addr.clone() } else { format!("rerun+http://{addr}/proxy") };
            (b.connect_grpc_opts(url).map_err(rr)?, true)
        }
    };
    rec.set_log_time_enabled(false);
    Ok((rec, live))
}

/// The duct walls as one static translucent mesh.
pub fn log_walls(rec: &RecordingStream, geo: &Geometry) -> Result<()> {
    let quads = wall_quads(geo);
    let mut pos = Vec::with_capacity(quads.len() * 4);
    let mut tri = Vec::with_capacity(quads.len() * 2);
    for q in &quads {
        let b = pos.len() as u32;
        pos.extend(q.iter().map(|p| [p[0] as f32, p[1] as f32, p[2] as f32]));
        tri.push([b, b + 1, b + 2]);
        tri.push([b, b + 2, b + 3]);
    }
    rec.log_static(
        entities::WALLS,
        &Mesh3D::new(pos)
            .with_triangle_indices(tri)
            .with_albedo_factor(rerun::Rgba32::from_unmultiplied_rgba(170, 180, 200, 50)),
    )
    .map_err(rr)
}

/// Static styling (legend name, colour) of one scalar series.
///
/// The legend name is short (the panels' titles carry the quantity): `capsule <id>` for a
/// capsule series, `pair <i>` for an interspacing, `<quantity> [unit]` otherwise; the meaning
/// is in docs/recording.md.
pub fn style_series(
    rec: &RecordingStream,
    name: &str,
    unit: &str,
    _what: &str,
    color: Option<rerun::Color>,
) -> Result<()> {
    let mut parts = name.split('/');
    let label = match (parts.next(), parts.next(), parts.next()) {
        (Some("capsule"), Some(id), Some(q)) => format!("capsule {id} {q}"),
        (Some("pair"), Some(i), _) => format!("pair {i}"),
        _ => format!("{} [{unit}]", name.rsplit('/').next().unwrap_or(name)),
    };
    let mut s = rerun::SeriesLines::new().with_names([label]);
    if let Some(c) = color {
        s = s.with_colors([c]);
    }
    rec.log_static(name, &s).map_err(rr)
}

/// A centroid track cut into blocks of [`TRACK_BLOCK`] segments: each new point re-logs
/// only the last block, so the recording grows linearly with the number of points.
#[derive(Default)]
pub struct Track {
    points: usize,
    block: Vec<[f32; 3]>,
}

impl Track {
    /// Append a point (at the stream's current time).
    pub fn push(&mut self, rec: &RecordingStream, id: usize, c: [f32; 3]) -> Result<()> {
        // point n closes segment n − 1, which belongs to block (n − 1) / TRACK_BLOCK
        let n = self.points;
        let k = n.saturating_sub(1) / TRACK_BLOCK;
        if n > 1 && (n - 1).is_multiple_of(TRACK_BLOCK) {
            // a new block starts where the last one ended
            let last = self.block.last().copied();
            self.block.clear();
            self.block.extend(last);
        }
        self.block.push(c);
        self.points += 1;
        let strip = rerun::LineStrips3D::new([self.block.clone()]).with_radii([0.02]).with_colors([capsule_color(id)]);
        rec.log(entities::capsule_track(id, k), &strip).map_err(rr)
    }
}

/// The colour range of one slice field: the case's (`given`), else the one `fixed` from the data
/// — [min, max], or ± max |v| when `symmetric` — on the first frame whose finite values are not
/// uniform; before that a provisional ±1 around the value. Returns the range and whether it was
/// fixed by this call.
fn colour_range(
    fixed: &mut Option<[f64; 2]>,
    given: Option<[f64; 2]>,
    data: &[f32],
    symmetric: bool,
) -> ([f64; 2], bool) {
    if let Some(r) = fixed.or(given) {
        return (r, false);
    }
    let (lo, hi) = data
        .iter()
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x as f64), b.max(x as f64)));
    let r = if symmetric { [-lo.abs().max(hi.abs()), lo.abs().max(hi.abs())] } else { [lo, hi] };
    if r[1] - r[0] > 1e-9 && r[0].is_finite() {
        *fixed = Some(r);
        return (r, true);
    }
    let c = if symmetric || !lo.is_finite() { 0.0 } else { lo };
    ([c - 1.0, c + 1.0], false)
}

/// The fluid part of a mid-plane image as rectangles (row_start, row_end, col_start, col_end) of
/// consecutive image rows with the same fluid columns (the corner: its two arms; a duct: one).
fn fluid_rectangles(plane: &MidPlane) -> Vec<(usize, usize, usize, usize)> {
    let (w, h) = (plane.width, plane.height);
    let extent = |row: usize| {
        let r = &plane.speed[row * w..(row + 1) * w];
        let first = r.iter().position(|v| !v.is_nan())?;
        let last = r.iter().rposition(|v| !v.is_nan())?;
        Some((first, last + 1))
    };
    let mut out: Vec<(usize, usize, usize, usize)> = Vec::new();
    for row in 0..h {
        let Some((c0, c1)) = extent(row) else { continue };
        match out.last_mut() {
            Some(r) if r.1 == row && r.2 == c0 && r.3 == c1 => r.1 = row + 1,
            _ => out.push((row, row + 1, c0, c1)),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An L of fluid (image row 0 = highest y): a wide top band of 2 rows, a narrow arm below.
    #[test]
    fn fluid_rectangles_of_an_l() {
        let (w, h) = (5, 4);
        let mut speed = vec![f32::NAN; w * h];
        for row in 0..h {
            let cols = if row < 2 { 0..5 } else { 0..2 };
            for c in cols {
                speed[row * w + c] = 1.0;
            }
        }
        let plane = MidPlane { width: w, height: h, speed, h: 0.5, ..Default::default() };
        assert_eq!(fluid_rectangles(&plane), vec![(0, 2, 0, 5), (2, 4, 0, 2)]);
    }

    /// Track blocks hold every point once (plus the shared end point of the previous block),
    /// and no block exceeds TRACK_BLOCK segments.
    #[test]
    fn track_blocks_partition_the_path() {
        let (rec, storage) = RecordingStreamBuilder::new("t").memory().unwrap();
        let mut t = Track::default();
        let n = 3 * TRACK_BLOCK + 5;
        for i in 0..n {
            t.push(&rec, 0, [i as f32, 0.0, 0.0]).unwrap();
        }
        rec.flush_blocking().unwrap();
        let mut last: BTreeMap<String, Vec<f32>> = BTreeMap::new();
        for msg in storage.take() {
            if let rerun::log::LogMsg::ArrowMsg(_, a) = msg {
                let c = rerun::log::Chunk::from_arrow_msg(&a).unwrap();
                let d = rerun::LineStrips3D::descriptor_strips();
                for b in c.iter_component::<rerun::components::LineStrip3D>(d.component) {
                    last.insert(c.entity_path().to_string(), b[0].0.iter().map(|p| p.x()).collect());
                }
            }
        }
        assert_eq!(last.len(), 4);
        let mut all: Vec<f32> = Vec::new();
        for (k, pts) in last.values().enumerate() {
            assert!(pts.len() <= TRACK_BLOCK + 1);
            if k > 0 {
                assert_eq!(all.last(), pts.first(), "block {k} starts where block {} ended", k - 1);
            }
            all.extend(if k > 0 { &pts[1..] } else { &pts[..] });
        }
        assert_eq!(all, (0..n).map(|i| i as f32).collect::<Vec<_>>());
    }
}
