//! The inspection recording of a short capsule passage (`cases/smoke_capsule.toml`, ~10 s), read
//! back with the rerun crate's decoder: every expected entity with its kinds and counts (mesh
//! triangles and vertices, colours on the colour map, normals, slice dimensions, grid maps on
//! the fluid, arrows, track blocks, passage markers equal to the metrics of the MCAP log, the
//! removal clear, the blueprint); the replayed recording likewise; the MCAP log is valid
//! (summary, chunk and message indexes, chunk, data and summary CRCs) and every topic, schema
//! and entity path is listed in docs/recording.md.

use capsule_view::analysis::passage::passage;
use capsule_view::case::Case;
use capsule_view::diagnostics::slice_size;
use capsule_view::log as run_log;
use capsule_view::log::names;
use capsule_view::record::rerun_sink::viridis;
use capsule_view::record::{entities, rerun_sink};
use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_capsule-view"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("capsule-view-recording-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// The decoded recording store of an .rrd: chunks by entity path; whether a blueprint came too.
struct Rrd {
    chunks: BTreeMap<String, Vec<Chunk>>,
    blueprint: bool,
}

impl Rrd {
    fn read(path: &Path) -> Rrd {
        let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
        let mut chunks: BTreeMap<String, Vec<Chunk>> = BTreeMap::new();
        let mut blueprint = false;
        for msg in DecoderApp::decode_eager(file).unwrap() {
            if let LogMsg::ArrowMsg(store, arrow) = msg.unwrap() {
                if store.kind() == rerun::StoreKind::Blueprint {
                    blueprint = true;
                    continue;
                }
                let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
                chunks.entry(chunk.entity_path().to_string()).or_default().push(chunk);
            }
        }
        Rrd { chunks, blueprint }
    }

    fn get(&self, path: &str) -> &[Chunk] {
        self.chunks.get(&format!("/{path}")).map(Vec::as_slice).unwrap_or_else(|| panic!("no entity /{path}"))
    }

    /// Every row's batch of component `C` of `path`, in file order.
    fn rows<C: rerun::Component>(&self, path: &str, d: rerun::ComponentDescriptor) -> Vec<Vec<C>> {
        self.get(path)
            .iter()
            .flat_map(|c| c.iter_component::<C>(d.component).map(|b| b.to_vec()).collect::<Vec<_>>())
            .collect()
    }

    fn scalars(&self, path: &str) -> Vec<f64> {
        self.rows::<rerun::components::Scalar>(path, rerun::Scalars::descriptor_scalars())
            .into_iter()
            .flatten()
            .map(|s| s.0 .0)
            .collect()
    }
}

struct Run {
    rrd: PathBuf,
    mcap: PathBuf,
}

/// One run of the smoke capsule case for all tests of this file.
fn run() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| {
        let (rrd, mcap) = (tmp("smoke_capsule.rrd"), tmp("smoke_capsule.mcap"));
        let out = bin()
            .args(["run", "cases/smoke_capsule.toml", "--plain", "--save"])
            .arg(&rrd)
            .arg("--mcap")
            .arg(&mcap)
            .output()
            .unwrap();
        assert!(out.status.success(), "run failed: {}", String::from_utf8_lossy(&out.stderr));
        Run { rrd, mcap }
    })
}

/// Distance (in 8-bit units) from a colour to the viridis curve.
fn viridis_distance(c: [u8; 4]) -> f64 {
    (0..=1024)
        .map(|k| {
            let v = viridis(k as f64 / 1024.0).to_array();
            (0..3).map(|i| (v[i] as f64 - c[i] as f64).powi(2)).sum::<f64>().sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn capsule_run_recording_has_every_entity() {
    let r = run();
    let rrd = Rrd::read(&r.rrd);
    let log = run_log::read(&r.mcap).unwrap();
    let case = Case::load("cases/smoke_capsule.toml").unwrap();
    assert!(rrd.blueprint, "no default blueprint in the recording");

    // --- membrane mesh: level 3 icosphere, topology static once, frames every 0.25 a/U0
    let mesh = entities::capsule_mesh(0);
    let tri = rrd.rows::<rerun::components::TriangleIndices>(&mesh, rerun::Mesh3D::descriptor_triangle_indices());
    assert_eq!(tri.len(), 1, "triangle indices logged once");
    assert_eq!(tri[0].len(), 1280);
    assert!(rrd.get(&mesh).iter().any(|c| c.is_static()));
    let pos = rrd.rows::<rerun::components::Position3D>(&mesh, rerun::Mesh3D::descriptor_vertex_positions());
    let col = rrd.rows::<rerun::components::Color>(&mesh, rerun::Mesh3D::descriptor_vertex_colors());
    let nrm = rrd.rows::<rerun::components::Vector3D>(&mesh, rerun::Mesh3D::descriptor_vertex_normals());
    let t_last = log.get("capsule/0/speed").unwrap().t.last().copied().unwrap();
    let frames = (t_last / case.output.mesh_interval).floor() as usize + 1;
    assert!(pos.len() + 1 >= frames && pos.len() <= frames + 1, "{} mesh frames for t ≤ {t_last}", pos.len());
    assert_eq!(col.len(), pos.len());
    assert_eq!(nrm.len(), pos.len());
    let mut distinct = std::collections::BTreeSet::new();
    for ((p, c), n) in pos.iter().zip(&col).zip(&nrm) {
        assert_eq!((p.len(), c.len(), n.len()), (642, 642, 642));
        for k in 0..642 {
            let rgba = c[k].0.to_array();
            assert!(viridis_distance(rgba) <= 1.5, "vertex colour {rgba:?} is not on the colour map");
            distinct.insert(rgba);
            let v = n[k].0;
            let len = (v.x() * v.x() + v.y() * v.y() + v.z() * v.z()).sqrt();
            assert!((len - 1.0).abs() < 1e-4, "normal of length {len}");
        }
    }
    assert!(distinct.len() > 50, "σ2 colours barely vary: {} distinct", distinct.len());

    // --- centroid and track blocks (no whole-path re-logging)
    let labels =
        rrd.rows::<rerun::components::Text>(&entities::capsule_centroid(0), rerun::Points3D::descriptor_labels());
    assert_eq!(labels.len(), pos.len());
    assert!(labels.iter().all(|l| l.len() == 1 && l[0].as_str() == "0"));
    let blocks = (pos.len() - 1).div_ceil(rerun_sink::TRACK_BLOCK);
    let mut points = 0;
    for k in 0..blocks {
        let strips = rrd.rows::<rerun::components::LineStrip3D>(
            &entities::capsule_track(0, k),
            rerun::LineStrips3D::descriptor_strips(),
        );
        let last = strips.last().unwrap();
        assert!(last[0].0.len() <= rerun_sink::TRACK_BLOCK + 1);
        points += last[0].0.len() - usize::from(k > 0);
        // each block's rows grow by one point
        assert!(strips.len() <= rerun_sink::TRACK_BLOCK + 1);
    }
    assert_eq!(points, pos.len(), "the track blocks hold every centroid");
    assert!(!rrd.chunks.contains_key(&format!("/{}", entities::capsule_track(0, blocks))));

    // --- slices: 2D image of the grid's size, grid maps covering the fluid, arrows
    let geo = case.resolve().unwrap().geometry;
    let (w, h) = slice_size(&geo);
    let fmt = rrd.rows::<rerun::components::ImageFormat>(entities::SLICE_SPEED, rerun::DepthImage::descriptor_format());
    let slices = (t_last / case.output.slice_interval).floor() as usize + 1;
    assert!(fmt.len() == slices || fmt.len() == slices + 1, "{} slices", fmt.len());
    assert!(fmt.iter().all(|f| f[0].width == w as u32 && f[0].height == h as u32));
    let buf = rrd.rows::<rerun::components::ImageBuffer>(entities::SLICE_SPEED, rerun::DepthImage::descriptor_buffer());
    let image = |k: usize| -> Vec<f32> {
        let raw: &[u8] = &buf[k][0].0;
        raw.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
    };
    let first = image(0);
    assert_eq!(first.len(), w * h);
    let fluid = first.iter().filter(|v| !v.is_nan()).count();
    assert_eq!(fluid * geo.nz, geo.cell_count(), "one pixel per fluid cell column");
    // on the half grid the slice holds the first cell layer: the fastest cells of the flow are
    // there, so the slice at t = 0.5 peaks at fluid/max_speed of that step
    let max = image(1).iter().filter(|v| !v.is_nan()).fold(0.0f32, |m, &v| m.max(v)) as f64;
    let speed = log.get("fluid/max_speed").unwrap();
    let max_flow = speed.v[speed.t.iter().position(|&t| (t - 0.5).abs() < 1e-9).unwrap()];
    assert!(max <= max_flow * (1.0 + 1e-6) && max > 0.98 * max_flow, "slice max {max} vs flow max {max_flow}");
    // the corner's two arms: two grid maps whose cells add up to the fluid pixels
    let mut cells = 0;
    for k in 0..2 {
        let p = format!("{}/{k}", entities::WORLD_SLICE);
        let f = rrd.rows::<rerun::components::ImageFormat>(&p, rerun::GridMap::descriptor_format());
        assert_eq!(f.len(), fmt.len());
        cells += (f[0][0].width * f[0][0].height) as usize;
        let size = rrd.rows::<rerun::components::CellSize>(&p, rerun::GridMap::descriptor_cell_size());
        assert!((size[0][0].0 .0 as f64 - geo.h).abs() < 1e-6);
    }
    assert_eq!(cells, fluid);
    assert!(!rrd.chunks.contains_key(&format!("/{}/2", entities::WORLD_SLICE)));
    // the optional fields: images of the same size, pressure falling along the flow
    for path in [entities::SLICE_PRESSURE, entities::SLICE_VORTICITY] {
        let f = rrd.rows::<rerun::components::ImageFormat>(path, rerun::DepthImage::descriptor_format());
        assert_eq!(f.len(), fmt.len(), "{path}");
        assert!(f.iter().all(|f| f[0].width == w as u32 && f[0].height == h as u32));
    }
    let pbuf =
        rrd.rows::<rerun::components::ImageBuffer>(entities::SLICE_PRESSURE, rerun::DepthImage::descriptor_buffer());
    let raw: &[u8] = &pbuf[1][0].0;
    let pressure: Vec<f32> = raw.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
    // along the primary arm's centre column, rows j = 0 (inlet) … the corner entrance
    let arm_rows = geo.rows.iter().take_while(|r| r.x1 == geo.rows[0].x1).count();
    let col = ((geo.rows[0].x0 + geo.rows[0].x1) / 2 - geo.x_extent().0) as usize;
    let along: Vec<f32> = (0..arm_rows).map(|j| pressure[(h - 1 - j) * w + col]).collect();
    println!("pressure along the primary arm (inlet → corner) at t = 0.5: {along:?}");
    assert!(along.iter().all(|p| p.is_finite()));
    assert!(along[0] > along[arm_rows - 1] + 5.0, "pressure must fall along the arm: {along:?}");
    let arrows = rrd.rows::<rerun::components::Vector2D>(entities::SLICE_ARROWS, rerun::Arrows2D::descriptor_vectors());
    assert_eq!(arrows.len(), fmt.len());
    let k = (case.output.slice_arrows / geo.h).round() as usize;
    assert!(arrows[0].len() * k * k <= fluid && arrows[0].len() * k * k * 2 >= fluid, "{} arrows", arrows[0].len());
    assert_eq!(
        rrd.rows::<rerun::components::Vector3D>(entities::WORLD_SLICE_ARROWS, rerun::Arrows3D::descriptor_vectors())
            .len(),
        fmt.len()
    );
    assert!(rrd.get(entities::SLICE_SOLID).iter().all(|c| c.is_static()));

    // --- scalar series equal to the MCAP's, passage markers equal to its metrics
    for name in ["capsule/0/speed", "capsule/0/reduced_area", "capsule/0/sigma2_max", "fluid/max_speed", "solver/dt"] {
        assert_eq!(rrd.scalars(name), log.get(name).unwrap().v, "{name}");
    }
    let p = passage(&log, 0, None).unwrap();
    assert_eq!(rrd.scalars(&entities::passage_marker(0, "v_min")), vec![p.v_min]);
    assert_eq!(rrd.scalars(&entities::passage_marker(0, "v_max")), vec![p.v_max]);
    assert_eq!(rrd.scalars(&entities::passage_marker(0, "a_max")), vec![p.a_max]);
    // released 4 a before the corner: no t0 − 5, no Veq marker
    assert!(p.v_eq.is_none() && rrd.scalars(&entities::passage_marker(0, "v_eq")).is_empty());
    let entries = rrd.rows::<rerun::components::Text>(entities::PASSAGE_LOG, rerun::TextLog::descriptor_text());
    assert_eq!(entries.len(), 1);
    assert!(entries[0][0].as_str().contains(&format!("Vmin = {:.4}", p.v_min)));
    // removed at the outlet: one recursive clear
    assert_eq!(
        rrd.rows::<rerun::components::ClearIsRecursive>(
            &entities::capsule_root(0),
            rerun::Clear::descriptor_is_recursive()
        )
        .len(),
        1
    );

    // --- every entity path is documented
    let doc = std::fs::read_to_string("docs/recording.md").unwrap();
    for path in rrd.chunks.keys() {
        let generic = generic_path(path);
        assert!(doc.contains(&format!("`{generic}`")), "entity {path} (as `{generic}`) is not in docs/recording.md");
    }
}

/// An entity path or topic with its numbers replaced by the placeholders of docs/recording.md.
fn generic_path(path: &str) -> String {
    let parts: Vec<&str> = path.trim_start_matches('/').split('/').collect();
    let mut out = Vec::new();
    for (i, p) in parts.iter().enumerate() {
        let numeric = p.parse::<usize>().is_ok();
        let prev = if i > 0 { parts[i - 1] } else { "" };
        out.push(match (numeric, prev) {
            (true, "capsule" | "capsules") => "<id>",
            (true, "pair") => "<i>",
            (true, _) => "<k>",
            _ => p,
        });
    }
    out.join("/")
}

#[test]
fn replayed_log_has_the_series_markers_and_sections() {
    let r = run();
    let out_rrd = tmp("replayed.rrd");
    let out = bin().arg("replay").arg(&r.mcap).arg("--save").arg(&out_rrd).output().unwrap();
    assert!(out.status.success(), "replay failed: {}", String::from_utf8_lossy(&out.stderr));
    let rrd = Rrd::read(&out_rrd);
    let log = run_log::read(&r.mcap).unwrap();
    assert!(rrd.blueprint);
    for (name, s) in &log.series {
        assert_eq!(rrd.scalars(name), s.v, "{name}");
    }
    let p = passage(&log, 0, None).unwrap();
    assert_eq!(rrd.scalars(&entities::passage_marker(0, "v_min")), vec![p.v_min]);
    assert_eq!(rrd.scalars(&entities::passage_marker(0, "a_max")), vec![p.a_max]);
    // one section per mesh frame of the run, on z = 0, with the MCAP's segments
    let outline = &log.arrays[&names::capsule_series(0, names::OUTLINE_SERIES.0)];
    let strips = rrd.rows::<rerun::components::LineStrip3D>(
        &entities::capsule_outline(0),
        rerun::LineStrips3D::descriptor_strips(),
    );
    assert_eq!(strips.len(), outline.len());
    for (s, (_, v)) in strips.iter().zip(outline) {
        assert_eq!(s.len() * 4, v.len());
        assert!(s.iter().all(|seg| seg.0.iter().all(|q| q.z() == 0.0)));
    }
    assert_eq!(
        rrd.rows::<rerun::components::Text>(&entities::capsule_centroid(0), rerun::Points3D::descriptor_labels()).len(),
        outline.len()
    );
    let walls =
        rrd.rows::<rerun::components::TriangleIndices>(entities::WALLS, rerun::Mesh3D::descriptor_triangle_indices());
    assert!(walls.len() == 1 && walls[0].len() >= 12);
    assert!(rrd.chunks.contains_key(&format!("/{}", entities::capsule_track(0, 0))));
    let doc = std::fs::read_to_string("docs/recording.md").unwrap();
    for path in rrd.chunks.keys() {
        let generic = generic_path(path);
        assert!(doc.contains(&format!("`{generic}`")), "entity {path} (as `{generic}`) is not in docs/recording.md");
    }
}

#[test]
fn mcap_log_is_valid_and_documented() {
    let r = run();
    let bytes = std::fs::read(&r.mcap).unwrap();
    // summary: statistics, channels, schemas and chunk indexes
    let summary = mcap::read::Summary::read(&bytes).unwrap().expect("a summary section");
    let stats = summary.stats.as_ref().expect("statistics");
    assert!(!summary.chunk_indexes.is_empty());
    assert_eq!(stats.channel_count as usize, summary.channels.len());
    // every message, read through the chunk and message indexes, CRC-checked chunk by chunk
    let mut indexed = 0u64;
    for ci in &summary.chunk_indexes {
        if ci.message_index_offsets.is_empty() {
            // a chunk of records only (the schema before the metadata record closes it)
            assert_eq!(summary.stream_chunk(&bytes, ci).unwrap().count(), 0);
            continue;
        }
        let idx = summary.read_message_indexes(&bytes, ci).unwrap();
        let n: usize = idx.values().map(Vec::len).sum();
        assert_eq!(summary.stream_chunk(&bytes, ci).unwrap().count(), n);
        indexed += n as u64;
    }
    assert_eq!(indexed, stats.message_count);
    let opts = enumset::EnumSet::only(mcap::read::Options::ValidateChunkCrcs);
    let mut streamed = 0u64;
    for m in mcap::MessageStream::new_with_options(&bytes, opts).unwrap() {
        m.unwrap();
        streamed += 1;
    }
    assert_eq!(streamed, stats.message_count);
    // data and summary section CRCs (footer: opcode, length, summary_start, summary_offset_start, crc; then magic)
    let n = bytes.len();
    let footer = &bytes[n - 8 - 29..n - 8];
    assert_eq!(footer[0], 0x02, "footer opcode");
    let u64_at = |b: &[u8], i: usize| u64::from_le_bytes(b[i..i + 8].try_into().unwrap());
    let summary_start = u64_at(footer, 9) as usize;
    let summary_crc = u32::from_le_bytes(footer[25..29].try_into().unwrap());
    assert_eq!(crc32fast::hash(&bytes[summary_start..n - 8 - 4]), summary_crc, "summary CRC");
    let data_end = &bytes[summary_start - 13..summary_start];
    assert_eq!(data_end[0], 0x0F, "data end opcode");
    let data_crc = u32::from_le_bytes(data_end[9..13].try_into().unwrap());
    assert_eq!(crc32fast::hash(&bytes[..summary_start - 13]), data_crc, "data section CRC");

    // the stage profile written at the end of the run
    let doc = std::fs::read_to_string("docs/recording.md").unwrap();
    let log = run_log::read(&r.mcap).unwrap();
    let secs = |k: &str| log.profile.get(k).and_then(|v| v.parse::<f64>().ok()).unwrap_or(-1.0);
    for stage in [
        "interpolation",
        "membrane_elastic",
        "membrane_bending",
        "spreading",
        "fluid_advection",
        "fluid_viscous",
        "fluid_projection",
        "fluid_other",
        "node_advance",
        "membrane_spectrum",
        "checks",
        "recording",
    ] {
        assert!(secs(&format!("{stage}_seconds")) >= 0.0, "profile has no {stage}: {:?}", log.profile);
        assert!(doc.contains(&format!("`{stage}_seconds`")), "profile key {stage}_seconds not documented");
    }
    assert!(secs("fluid_viscous_seconds") > 0.0 && secs("recording_seconds") > 0.0);

    // schemas and topics as docs/recording.md states them
    for ch in summary.channels.values() {
        let schema = ch.schema.as_ref().expect("every channel has a schema");
        assert!(doc.contains(&format!("`{}`", schema.name)), "schema {} not documented", schema.name);
        assert!(doc.contains(&format!("schema encoding `{}`", schema.encoding)));
        assert!(doc.contains(&format!("message encoding `{}`", ch.message_encoding)));
        let def = std::str::from_utf8(&schema.data).unwrap();
        assert!(def.starts_with("MultiArrayLayout layout\nfloat64[] data\n"), "{def}");
        let topic = ch.topic.trim_start_matches('/');
        let generic = generic_path(topic);
        assert!(doc.contains(&format!("`{generic}`")), "topic {topic} (as `{generic}`) is not in docs/recording.md");
    }
}

/// `--open-tab`: the layout's Tabs containers name the chosen tabs as active (the blueprint
/// path of the container or view of that title), only those, and a name the layout lacks or
/// two tabs of one group are refused with the allowed names.
#[test]
fn open_tab_names_the_active_tab_of_the_layout() {
    use rerun::blueprint::components::ActiveTab;
    let case = Case::load("cases/smoke_capsule.toml").unwrap();
    let display = |open: &[&str]| rerun_sink::Display {
        open_tabs: open.iter().map(|s| s.to_string()).collect(),
        ..rerun_sink::Display::from_case(&case)
    };
    // blueprint chunks by entity path, read back from a saved recording
    let written = |open: &[&str], name: &str| {
        let d = display(open);
        rerun_sink::check_open_tabs(&d).unwrap();
        let p = tmp(name);
        let target = rerun_sink::Target::Save(p.clone());
        let (rec, _) = rerun_sink::open_stream(&target, name, rerun_sink::blueprint(&d)).unwrap();
        rec.flush_blocking().unwrap();
        drop(rec);
        let mut chunks: BTreeMap<String, Vec<Chunk>> = BTreeMap::new();
        for msg in DecoderApp::decode_eager(std::io::BufReader::new(std::fs::File::open(&p).unwrap())).unwrap() {
            if let LogMsg::ArrowMsg(store, arrow) = msg.unwrap() {
                if store.kind() == rerun::StoreKind::Blueprint {
                    let c = Chunk::from_arrow_msg(&arrow).unwrap();
                    chunks.entry(c.entity_path().to_string()).or_default().push(c);
                }
            }
        }
        chunks
    };
    let names_of = |chunks: &BTreeMap<String, Vec<Chunk>>, path: &str, component: &'static str| -> Vec<String> {
        let key = if path.starts_with('/') { path.to_string() } else { format!("/{path}") };
        chunks
            .get(&key)
            .unwrap_or_else(|| panic!("no blueprint entity {key}"))
            .iter()
            .flat_map(|c| {
                c.iter_component::<rerun::components::Name>(component.into())
                    .flat_map(|b| b.iter().map(|n| n.to_string()).collect::<Vec<_>>())
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    let active = |chunks: &BTreeMap<String, Vec<Chunk>>| -> Vec<String> {
        let mut out: Vec<String> = chunks
            .values()
            .flatten()
            .flat_map(|c| {
                c.iter_component::<ActiveTab>("ContainerBlueprint:active_tab".into())
                    .flat_map(|b| b.iter().map(|a| a.0.to_string()).collect::<Vec<_>>())
                    .collect::<Vec<_>>()
            })
            .collect();
        out.sort();
        out
    };
    assert!(active(&written(&[], "tabs_default.rrd")).is_empty(), "the default layout names no active tab");
    let chunks = written(&["Membrane health", "Case"], "tabs_open.rrd");
    let paths = active(&chunks);
    assert_eq!(paths.len(), 2, "{paths:?}");
    let mut titles: Vec<String> = paths
        .iter()
        .flat_map(|p| {
            let view = p.trim_start_matches('/').starts_with("view/");
            names_of(&chunks, p, if view { "ViewBlueprint:display_name" } else { "ContainerBlueprint:display_name" })
        })
        .collect();
    titles.sort();
    assert_eq!(titles, ["Case", "Membrane health"]);

    let err = rerun_sink::check_open_tabs(&display(&["Nope"])).unwrap_err().to_string();
    assert!(err.contains("\"Nope\"") && err.contains("\"Membrane health\"") && err.contains("\"Case\""), "{err}");
    let err = rerun_sink::check_open_tabs(&display(&["Capsules", "Fluid and solver"])).unwrap_err().to_string();
    assert!(err.contains("same group"), "{err}");
    // the same through the command line, before anything is written
    let rrd = tmp("tabs_cli.rrd");
    let out = bin()
        .args(["run", "cases/smoke_capsule.toml", "--t-end", "0.1", "--open-tab", "Nope", "--save"])
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(!out.status.success() && !rrd.exists());
    assert!(String::from_utf8_lossy(&out.stderr).contains("allowed: \"Capsules\""));
}
