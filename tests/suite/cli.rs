//! End to end: the binary runs a short corner case, writes a Rerun recording and an MCAP log;
//! the log replays into the expected series with the physics they must show; the recording
//! decodes with the expected entities; every case in cases/ passes `check`; invalid cases are
//! rejected with the field named and no panic.

use capsule_view::log as run_log;
use capsule_view::log::names;
use capsule_view::record::entities;
use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_capsule-view"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("capsule-view-tests-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Every scalar value of every entity in an .rrd, in file order.
fn rrd_scalars(path: &Path) -> BTreeMap<String, Vec<f64>> {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut out: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for msg in DecoderApp::decode_eager(file).unwrap() {
        if let LogMsg::ArrowMsg(_, arrow) = msg.unwrap() {
            let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
            let c = rerun::Scalars::descriptor_scalars().component;
            let path = chunk.entity_path().to_string();
            // the blueprint store's views carry random ids: compare the data series only
            if !(path.starts_with("/fluid/") || path.starts_with("/solver/")) {
                continue;
            }
            let e = out.entry(path).or_default();
            for b in chunk.iter_component::<rerun::components::Scalar>(c) {
                e.extend(b.iter().map(|s| s.0 .0));
            }
        }
    }
    out
}

fn run_smoke(rrd: &Path, mcap: &Path) {
    let out =
        bin().args(["run", "cases/smoke.toml", "--plain", "--save"]).arg(rrd).arg("--mcap").arg(mcap).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "run failed: {stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("cell updates / s"), "no summary: {stdout}");
}

#[test]
fn smoke_run_records_and_replays() {
    let (rrd, mcap) = (tmp("smoke.rrd"), tmp("smoke.mcap"));
    run_smoke(&rrd, &mcap);

    // --- MCAP replay: physics, not bytes
    let log = run_log::read(&mcap).unwrap();
    assert_eq!(log.metadata.get("case").map(String::as_str), Some("smoke"));
    for (name, _, _) in names::FLUID_SERIES {
        assert!(log.series.contains_key(name), "missing series {name}");
    }
    let qin = log.get("fluid/flow_rate_in").unwrap();
    let qout = log.get("fluid/flow_rate_out").unwrap();
    let div = log.get("fluid/max_divergence").unwrap();
    let dt = log.get("solver/dt").unwrap();
    let n = qin.v.len();
    assert!(n > 10);
    assert!(qin.t.windows(2).all(|w| w[1] > w[0]), "sim time not increasing");
    assert!((qin.t[n - 1] - 3.0).abs() < 1e-9, "run did not land on t_end: {}", qin.t[n - 1]);
    // the message times are the sum of the logged steps
    let tsum: f64 = dt.v.iter().sum();
    assert!((tsum - 3.0).abs() < 1e-6, "sum of dt {tsum}");
    let h = 3.0 / 12.0;
    for i in 0..n {
        assert!((qin.v[i] - 9.0).abs() < 1e-10, "inflow {}", qin.v[i]);
        assert!((qout.v[i] - qin.v[i]).abs() / 9.0 < 1e-6, "outflow {} vs inflow {}", qout.v[i], qin.v[i]);
        assert!(div.v[i] <= 1e-6 / h, "max div {}", div.v[i]);
    }
    let speed = log.get("fluid/max_speed").unwrap();
    assert!(speed.v.iter().all(|s| *s > 1.5 && *s < 3.0));

    // --- Rerun recording: entities and counts
    let file = std::io::BufReader::new(std::fs::File::open(&rrd).unwrap());
    let mut rows: BTreeMap<String, usize> = BTreeMap::new();
    let mut walls_triangles = 0;
    let mut slice_bytes = Vec::new();
    let mut app_ok = false;
    for msg in DecoderApp::decode_eager(file).unwrap() {
        match msg.unwrap() {
            LogMsg::SetStoreInfo(info) => app_ok |= info.info.application_id().as_str() == "capsule_view",
            LogMsg::ArrowMsg(_, arrow) => {
                let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
                let path = chunk.entity_path().to_string();
                *rows.entry(path.clone()).or_default() += chunk.num_rows();
                if path == format!("/{}", entities::WALLS) {
                    assert!(chunk.is_static());
                    let c = rerun::Mesh3D::descriptor_triangle_indices().component;
                    for b in chunk.iter_component::<rerun::components::TriangleIndices>(c) {
                        walls_triangles += b.len();
                    }
                }
                if path == format!("/{}", entities::SLICE_SPEED) {
                    let c = rerun::DepthImage::descriptor_buffer().component;
                    for b in chunk.iter_component::<rerun::components::ImageBuffer>(c) {
                        for img in b.iter() {
                            slice_bytes.push(img.0.len());
                        }
                    }
                }
            }
            _ => {}
        }
    }
    assert!(app_ok, "no store info");
    assert!(walls_triangles >= 12, "walls: {walls_triangles} triangles");
    // slices at t = 0, 0.5, ..., 3.0
    assert_eq!(slice_bytes.len(), 7, "slices: {slice_bytes:?}");
    // smoke geometry: x extent 12 + 36 cells, y = 24 + 12 rows, f32
    assert!(slice_bytes.iter().all(|&b| b == 48 * 36 * 4));
    let scal = rows.get("/fluid/max_speed").copied().unwrap_or(0);
    assert_eq!(scal, n + 1, "scalar rows: {scal} (+1 static styling row)");

    // --- determinism: a second run writes the same MCAP
    let (rrd2, mcap2) = (tmp("smoke2.rrd"), tmp("smoke2.mcap"));
    run_smoke(&rrd2, &mcap2);
    // the logs hold the same series and run metadata bit for bit (only the end-of-run stage
    // profile, wall times, differs)
    let (l1, l2) = (run_log::read(&mcap).unwrap(), run_log::read(&mcap2).unwrap());
    assert_eq!(l1.metadata, l2.metadata);
    assert_eq!(l1.series.keys().collect::<Vec<_>>(), l2.series.keys().collect::<Vec<_>>());
    for (k, s) in &l1.series {
        let o = &l2.series[k];
        assert!(s.v == o.v && s.t == o.t && s.step == o.step, "series {k} differs between two runs");
    }
    assert!(!l1.profile.is_empty() && l1.profile.keys().eq(l2.profile.keys()));
    // the .rrd carries random chunk and row ids, so compare its content
    let (a, b) = (rrd_scalars(&rrd), rrd_scalars(&rrd2));
    assert!(a.get("/fluid/max_speed").is_some_and(|v| v.len() == n));
    assert_eq!(a, b, "recorded scalars differ between two runs of the same case");
}

#[test]
fn every_case_file_passes_check() {
    let mut n = 0;
    for e in std::fs::read_dir("cases").unwrap() {
        let p = e.unwrap().path();
        if p.extension().and_then(|x| x.to_str()) != Some("toml") {
            continue;
        }
        let out = bin().arg("check").arg(&p).output().unwrap();
        assert!(out.status.success(), "{}: {}", p.display(), String::from_utf8_lossy(&out.stderr));
        let s = String::from_utf8_lossy(&out.stdout);
        assert!(s.contains("fluid cells") && s.contains("memory estimate") && s.contains("dt (advective CFL)"), "{s}");
        n += 1;
    }
    assert!(n >= 5);
}

#[test]
fn invalid_cases_name_the_field() {
    let base = "name = \"bad\"\n[physics]\nre = 50.0\n[geometry]\nkind = \"corner\"\ninlet_length = 6.0\noutlet_length = 9.0\n[numerics]\ncells_per_diameter = 8\n[stop]\nt_end = 1.0\n";
    let cases: Vec<(String, &str)> = vec![
        (base.replace("re = 50.0", "re = 0.0"), "physics.re"),
        (base.replace("re = 50.0", "re = -3.0"), "physics.re"),
        (base.replace("re = 50.0", "re = \"fast\""), "re"),
        (base.replace("cells_per_diameter = 8", "cells_per_diameter = 20"), "numerics.cells_per_diameter"),
        (base.replace("inlet_length = 6.0", "inlet_length = 2.0"), "geometry.inlet_length"),
        (base.replace("outlet_length = 9.0", "outlet_length = 9.5"), "geometry.outlet_length"),
        (base.replace("[stop]", "[stop]\nspeed = 3"), "speed"),
        (base.replace("kind = \"corner\"", "kind = \"bend\""), "kind"),
        (base.replace("t_end = 1.0", "t_end = nan"), "stop.t_end"),
        (base.replace("[numerics]", "[numerics]\ncfl = 2.5"), "numerics.cfl"),
        (base.replace("[numerics]", "[numerics]\nmax_fold_angle = 10.0"), "numerics.max_fold_angle"),
        (base.replace("inlet_length = 6.0\n", ""), "geometry.inlet_length"),
        (base.replace("name = \"bad\"\n", ""), "name"),
    ];
    for (i, (text, field)) in cases.iter().enumerate() {
        let p = tmp(&format!("bad{i}.toml"));
        std::fs::write(&p, text).unwrap();
        for cmd in ["check", "run"] {
            let out = bin().arg(cmd).arg(&p).output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{cmd} case {i}: {err}");
            assert!(err.contains(field), "case {i}: error does not name {field}: {err}");
            assert!(!err.contains("panicked"), "case {i}: panic: {err}");
        }
    }
    // a missing file is an I/O error naming the path
    let out = bin().args(["check", "no/such/case.toml"]).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such/case.toml"));
}

/// `--set KEY=VALUE` reaches any case field, the later one wins, the run's MCAP metadata says
/// which numerics it ran with, and a bad key or value is named with exit code 2.
#[test]
fn set_overrides_any_field_and_the_log_records_it() {
    let case = "cases/smoke_capsule.toml";
    let sets = ["--set", "numerics.mesh_mobility=0.5", "--set", "numerics.mesh_mobility=0.07"];
    let out =
        bin().arg("check").arg(case).args(sets).args(["--set", "capsule.bending_stencil=one-ring"]).output().unwrap();
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(s.contains("β = 0.07") && s.contains("one-ring curvature fit"), "{s}");
    let (rrd, mcap) = (tmp("set.rrd"), tmp("set.mcap"));
    let out = bin()
        .args(["run", case, "--plain", "--t-end", "0.2", "--save"])
        .arg(&rrd)
        .arg("--mcap")
        .arg(&mcap)
        .args(sets)
        .args(["--set", "capsule.bending_stencil=one-ring", "--set", "numerics.volume_correction=true"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let m = run_log::read(&mcap).unwrap().metadata;
    assert_eq!(m.get("mesh_mobility").map(String::as_str), Some("0.07"));
    assert_eq!(m.get("bending_stencil").map(String::as_str), Some("one-ring"));
    assert_eq!(m.get("volume_correction").map(String::as_str), Some("true"));
    for (set, named) in [
        ("numerics.bogus=1", "bogus"),
        ("numerics.cfl=7", "numerics.cfl"),
        ("numerics.cfl", "KEY=VALUE"),
        ("capsule.bending_stencil=three-ring", "three-ring"),
        ("physics.re.x=1", "physics.re is a value"),
    ] {
        let out = bin().args(["check", case, "--set", set]).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{set}: {err}");
        assert!(err.contains(named), "{set}: error does not name {named}: {err}");
    }
}

#[test]
fn unreachable_live_viewer_warns_and_the_run_goes_on() {
    // --connect to a port where nothing listens: warning at the end, MCAP complete, exit 0
    let mcap = tmp("live.mcap");
    let out = bin()
        .args(["run", "cases/smoke.toml", "--plain", "--t-end", "0.5", "--connect", "127.0.0.1:9"])
        .arg("--mcap")
        .arg(&mcap)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("warning:") && err.contains("viewer"), "no warning: {err}");
    let log = run_log::read(&mcap).unwrap();
    assert!((log.get("fluid/max_speed").unwrap().t.last().unwrap() - 0.5).abs() < 1e-9);

    // --spawn with no viewer executable on PATH: warning at once, MCAP complete, exit 0
    let mcap = tmp("spawn.mcap");
    let out = bin()
        .env("PATH", "/nonexistent")
        .args(["run", "cases/smoke.toml", "--plain", "--t-end", "0.5", "--spawn"])
        .arg("--mcap")
        .arg(&mcap)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("warning: no Rerun viewer"), "{err}");
    assert!(run_log::read(&mcap).unwrap().get("fluid/max_speed").is_ok());
}

#[test]
fn invalid_release_sections_name_the_field() {
    let base = "name = \"bad\"\n[physics]\nre = 50.0\n[geometry]\nkind = \"corner\"\ninlet_length = 12.0\noutlet_length = 9.0\n[numerics]\ncells_per_diameter = 8\n[stop]\nt_end = 1.0\n[capsule]\nca = 0.1\n[release]\ndistance = 6.0\n";
    let cases: Vec<(String, &str)> = vec![
        (base.replace("distance = 6.0", "distance = 10.0"), "release.distance"),
        (base.replace("distance = 6.0", "distance = 6.0\ncount = 2"), "release.spacing"),
        (base.replace("distance = 6.0", "distance = 6.0\ncount = 0"), "release.count"),
        (base.replace("ca = 0.1", "ca = 0.1\nposition = [0.0, -8.0, 0.0]"), "capsule.position"),
        (base.replace("[capsule]\nca = 0.1\n", ""), "capsule"),
        (
            base.replace(
                "kind = \"corner\"\ninlet_length = 12.0\noutlet_length = 9.0",
                "kind = \"duct\"\nlength = 8.0",
            ),
            "release",
        ),
        // pre-relaxation: one capsule only, a window that fits the arm, a positive time
        (base.replace("distance = 6.0", "distance = 6.0\ncount = 2\nspacing = 1.0\nprerelax = 5.0"), "release.prerelax"),
        (base.replace("distance = 6.0", "distance = 6.0\nprerelax = -1.0"), "release.prerelax"),
        (base.replace("distance = 6.0", "distance = 6.0\nprerelax = 5.0"), "release.distance"),
        (base.replace("distance = 6.0", "distance = 6.0\nprerelax_length = 8.0"), "release.prerelax_length"),
        // the mirror plane: centred capsules, ducts only
        (
            base.replace("kind = \"corner\"\ninlet_length = 12.0\noutlet_length = 9.0", "kind = \"duct\"\nlength = 8.0\nmirror_z = true")
                .replace("[release]\ndistance = 6.0\n", "")
                .replace("ca = 0.1", "ca = 0.1\nposition = [0.0, 4.0, 0.2]"),
            "capsule.position[2]",
        ),
        (
            "name = \"bad\"\n[physics]\nre = 1.0\n[geometry]\nkind = \"shear\"\ngap = 8.0\nwidth = 8.0\nlength = 8.0\nmirror_z = true\n[stop]\nt_end = 1.0\n".to_string(),
            "geometry.mirror_z",
        ),
    ];
    for (i, (text, field)) in cases.iter().enumerate() {
        let p = tmp(&format!("badrel{i}.toml"));
        std::fs::write(&p, text).unwrap();
        let out = bin().arg("check").arg(&p).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "case {i}: {err}");
        assert!(err.contains(field), "case {i}: error does not name {field}: {err}");
    }
}

/// `sweep` runs two cases two at a time, marks them complete, skips them the second time, and
/// writes a Slurm array for the same list. The names carry dots, as the study's do
/// (corner_single_ca0.15_re50): each case keeps its own output files.
#[test]
fn sweep_runs_skips_and_emits_slurm() {
    let smoke = std::fs::read_to_string("cases/smoke.toml").unwrap().replace("t_end = 3.0", "t_end = 0.3");
    let (a, b) = (tmp("sweep_a.toml"), tmp("sweep_b.toml"));
    std::fs::write(&a, smoke.replace("name = \"smoke\"", "name = \"sweep_ca0.1_a\"")).unwrap();
    std::fs::write(&b, smoke.replace("name = \"smoke\"", "name = \"sweep_ca0.1_b\"").replace("re = 50.0", "re = 1.0"))
        .unwrap();
    let out_dir = tmp("sweep_out");
    let go = || bin().arg("sweep").arg(&a).arg(&b).args(["--jobs", "2", "--out"]).arg(&out_dir).output().unwrap();
    let first = go();
    let s1 = String::from_utf8_lossy(&first.stdout);
    assert!(first.status.success(), "{s1}{}", String::from_utf8_lossy(&first.stderr));
    assert_eq!(s1.matches("complete — EndTime").count(), 2, "{s1}");
    for n in ["sweep_ca0.1_a", "sweep_ca0.1_b"] {
        assert!(out_dir.join(format!("{n}.done")).is_file());
        let log = run_log::read(out_dir.join(format!("{n}.mcap"))).unwrap();
        assert!(!log.truncated && log.get("solver/dt").unwrap().v.len() > 3);
        assert!(out_dir.join(format!("{n}.rrd")).is_file() && out_dir.join(format!("{n}.log")).is_file());
    }
    let second = go();
    let s2 = String::from_utf8_lossy(&second.stdout);
    assert!(second.status.success());
    assert_eq!(s2.matches("skipped, already complete").count(), 2, "{s2}");
    let slurm = tmp("sweep_slurm");
    let em =
        bin().arg("sweep").arg(&a).arg(&b).arg("--emit-slurm").arg(&slurm).arg("--out").arg(&out_dir).output().unwrap();
    assert!(em.status.success(), "{}", String::from_utf8_lossy(&em.stderr));
    let script = std::fs::read_to_string(slurm.join("sweep.slurm")).unwrap();
    assert!(script.contains("#SBATCH --array=1-2") && script.contains("\"$BIN\" sweep \"$CASE\" --out"), "{script}");
    assert!(script.contains("--checkpoint-every 5"), "{script}");
    // the script names the binary that wrote it, so a node without capsule-view on PATH runs it
    let exe = std::fs::canonicalize(env!("CARGO_BIN_EXE_capsule-view")).unwrap();
    assert!(script.contains(&format!("BIN=${{CAPSULE_VIEW:-{}}}", exe.display())), "{script}");
    assert_eq!(std::fs::read_to_string(slurm.join("cases.txt")).unwrap().lines().count(), 2);
}

/// `sweep` resumes an interrupted case from its checkpoint instead of starting it again: the
/// first part runs to t = 0.3 with a checkpoint (as a sweep cut short leaves it), the sweep
/// continues it to t_end = 0.6, and the case's MCAP then covers the whole run (its first
/// samples from the first part, its last near t_end) with no resumed part's log left beside it.
/// A case that stops itself on a limit is recorded as stopped, with its diagnosis, and not run
/// again; the outcomes land in a table (stdout and OUT/sweep-summary.md).
#[test]
fn sweep_resumes_from_checkpoints_and_records_stops() {
    let smoke = std::fs::read_to_string("cases/smoke.toml").unwrap().replace("t_end = 3.0", "t_end = 0.6");
    let a = tmp("resume_a.toml");
    std::fs::write(&a, smoke.replace("name = \"smoke\"", "name = \"sweep_resume_a\"")).unwrap();
    // a capsule that moves faster than the (absurd) node speed limit: an explained stop
    let stop = std::fs::read_to_string("cases/smoke_capsule.toml")
        .unwrap()
        .replace("name = \"smoke_capsule\"", "name = \"sweep_stop_b\"")
        .replace("cells_per_diameter = 16", "cells_per_diameter = 16\nmax_node_speed = 0.2");
    let b = tmp("stop_b.toml");
    std::fs::write(&b, stop).unwrap();
    let out_dir = tmp("resume_out");
    std::fs::create_dir_all(&out_dir).unwrap();
    let file = |n: &str, ext: &str| out_dir.join(format!("{n}.{ext}"));
    let first = bin()
        .arg("run")
        .arg(&a)
        .args(["--t-end", "0.3", "--plain", "--save"])
        .arg(file("sweep_resume_a", "rrd"))
        .arg("--mcap")
        .arg(file("sweep_resume_a", "mcap"))
        .arg("--checkpoint")
        .arg(file("sweep_resume_a", "ckpt"))
        .args(["--checkpoint-every", "0.1"])
        .output()
        .unwrap();
    assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
    let part = run_log::read(file("sweep_resume_a", "mcap")).unwrap();
    let part_dt = part.get("solver/dt").unwrap().clone();
    let results = tmp("resume_results");
    let go = || {
        bin()
            .arg("sweep")
            .arg(&a)
            .arg(&b)
            .args(["--checkpoint-every", "0.2", "--out"])
            .arg(&out_dir)
            .arg("--results")
            .arg(&results)
            .output()
            .unwrap()
    };
    let sweep = go();
    let s = String::from_utf8_lossy(&sweep.stdout);
    assert!(sweep.status.success(), "{s}{}", String::from_utf8_lossy(&sweep.stderr));
    let row_a = s.lines().find(|l| l.starts_with("| sweep_resume_a |")).unwrap_or_else(|| panic!("{s}"));
    assert!(row_a.contains("complete — EndTime") && row_a.contains("resumed at step"), "{row_a}");
    let row_b = s.lines().find(|l| l.starts_with("| sweep_stop_b |")).unwrap_or_else(|| panic!("{s}"));
    assert!(row_b.contains("stopped — ") && row_b.contains("speed"), "{row_b}");
    // the whole run's log: the first part's samples, then the rest up to t_end
    let whole = run_log::read(file("sweep_resume_a", "mcap")).unwrap();
    assert!(!whole.truncated);
    let dt = whole.get("solver/dt").unwrap();
    assert_eq!(dt.t[..part_dt.t.len()], part_dt.t[..], "the first part's samples come first");
    assert!(*dt.t.last().unwrap() > 0.6 - 0.05 && dt.t.len() > part_dt.t.len() + 3, "{:?}", dt.t.last());
    let left: Vec<String> = std::fs::read_dir(&out_dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.contains(".resume-") && n.ends_with(".mcap"))
        .collect();
    assert!(left.is_empty(), "resumed parts' logs left: {left:?}");
    let done = std::fs::read_to_string(file("sweep_resume_a", "done")).unwrap();
    assert!(done.starts_with("outcome: complete — EndTime"), "{done}");
    let stopped = std::fs::read_to_string(file("sweep_stop_b", "done")).unwrap();
    assert!(stopped.starts_with("outcome: stopped — "), "{stopped}");
    let table = std::fs::read_to_string(out_dir.join("sweep-summary.md")).unwrap();
    assert!(
        table.contains("| sweep_stop_b | stopped — ")
            && table.contains("1 stopped on a limit, 0 interrupted or not started, 0 failed"),
        "{table}"
    );
    // the committed results: compact logs (capsule series and Δt, no fluid diagnostics) and the
    // markers
    let compact = run_log::read(results.join("sweep_stop_b.mcap")).unwrap();
    assert!(compact.get("capsule/0/speed").is_ok() && compact.get("solver/capsules").is_ok());
    assert!(compact.metadata.get("case").is_some_and(|c| c == "sweep_stop_b"));
    let compact_a = run_log::read(results.join("sweep_resume_a.mcap")).unwrap();
    assert_eq!(compact_a.get("solver/dt").unwrap().t, dt.t, "the compact log keeps every Δt sample");
    assert!(whole.get("fluid/max_speed").is_ok() && compact_a.get("fluid/max_speed").is_err());
    assert!(std::fs::read_to_string(results.join("sweep_resume_a.done")).unwrap().starts_with("outcome: complete"));
    // a second sweep runs neither again
    let again = go();
    let s2 = String::from_utf8_lossy(&again.stdout);
    assert!(again.status.success());
    assert_eq!(s2.matches("skipped, already").count(), 2, "{s2}");
    assert!(s2.contains("skipped, already stopped — "), "{s2}");
    // a fresh checkout: the committed results without the recordings; nothing runs again, and
    // the table keeps the recorded outcomes and costs
    std::fs::remove_dir_all(&out_dir).unwrap();
    let fresh = go();
    let s3 = String::from_utf8_lossy(&fresh.stdout);
    assert!(fresh.status.success(), "{s3}{}", String::from_utf8_lossy(&fresh.stderr));
    assert_eq!(s3.matches("skipped, already").count(), 2, "{s3}");
    let row = s3.lines().find(|l| l.starts_with("| sweep_resume_a |")).unwrap_or_else(|| panic!("{s3}"));
    assert!(row.contains("skipped, already complete — EndTime") && !row.contains("| — |"), "{row}");
    assert!(!out_dir.join("sweep_resume_a.mcap").exists(), "the case ran again");
}

/// Ctrl-C in a sweep's terminal (SIGINT to its process group) stops the running case at a
/// checkpoint and starts no further case: the table lists the first as interrupted and
/// resumable, the second as not started, and the sweep exits with 130. Running it again resumes
/// the first from its checkpoint and runs the second.
#[test]
fn an_interrupted_sweep_says_so_and_continues_when_run_again() {
    use std::os::unix::process::CommandExt;
    let smoke = std::fs::read_to_string("cases/smoke.toml").unwrap();
    let (a, b) = (tmp("interrupt_a.toml"), tmp("interrupt_b.toml"));
    std::fs::write(&a, smoke.replace("name = \"smoke\"", "name = \"sweep_interrupt_a\"")).unwrap();
    std::fs::write(
        &b,
        smoke.replace("name = \"smoke\"", "name = \"sweep_interrupt_b\"").replace("t_end = 3.0", "t_end = 0.3"),
    )
    .unwrap();
    let out_dir = tmp("interrupt_out");
    let go = || {
        let mut c = bin();
        c.arg("sweep").arg(&a).arg(&b).args(["--checkpoint-every", "0.1", "--out"]).arg(&out_dir);
        c.stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped());
        c
    };
    // its own process group, as a shell gives a foreground job
    let child = go().process_group(0).spawn().unwrap();
    let ckpt = out_dir.join("sweep_interrupt_a.ckpt");
    let start = std::time::Instant::now();
    while !ckpt.is_file() {
        assert!(start.elapsed().as_secs() < 120, "no checkpoint of the first case");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let sent = Command::new("kill").args(["-INT", "--", &format!("-{}", child.id())]).status().unwrap();
    assert!(sent.success());
    let out = child.wait_with_output().unwrap();
    let (s, err) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert_eq!(out.status.code(), Some(130), "{s}{err}");
    let row = |s: &str, n: &str| s.lines().find(|l| l.starts_with(&format!("| {n} |"))).unwrap_or("").to_string();
    let row_a = row(&s, "sweep_interrupt_a");
    assert!(row_a.contains("interrupted after") && row_a.contains("resumable") && !row_a.contains("FAILED"), "{s}");
    // its wall time so far, and no peak memory (the run's summary has not been written)
    let cols: Vec<&str> = row_a.split('|').map(str::trim).collect();
    assert!(cols[3].parse::<f64>().is_ok_and(|w| w > 0.0) && cols[4] == "—", "{row_a}");
    assert!(row(&s, "sweep_interrupt_b").contains("not started"), "{s}");
    assert!(s.contains("2 interrupted or not started, 0 failed"), "{s}");
    assert!(err.contains("run the same command again"), "{err}");
    assert!(!out_dir.join("sweep_interrupt_a.done").exists() && !out_dir.join("sweep_interrupt_b.log").exists());
    // again: the first resumes from its checkpoint, the second runs
    let again = go().output().unwrap();
    let s2 = String::from_utf8_lossy(&again.stdout);
    assert!(again.status.success(), "{s2}{}", String::from_utf8_lossy(&again.stderr));
    let row_a = row(&s2, "sweep_interrupt_a");
    assert!(row_a.contains("complete — EndTime") && row_a.contains("resumed at step"), "{s2}");
    assert!(row(&s2, "sweep_interrupt_b").contains("complete — EndTime"), "{s2}");
}

/// The readers say what is wrong: a file that is not an MCAP log, an MCAP file of another tool,
/// or a log without what the command needs is exit 2 with the file and the reason; a missing
/// file prints its cause once; a log cut short reads to its last whole record, with a note.
#[test]
fn readers_say_what_is_wrong() {
    let bad = tmp("bad.mcap");
    std::fs::write(&bad, b"these bytes are not an MCAP log").unwrap();
    // another tool's MCAP: valid, without the capsule-view record
    let other = tmp("other.mcap");
    {
        let mut w = mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(&other).unwrap())).unwrap();
        let ch = w.add_channel(0, "/chatter", "json", &BTreeMap::new()).unwrap();
        let h = mcap::records::MessageHeader { channel_id: ch, sequence: 0, log_time: 0, publish_time: 0 };
        w.write_to_known_channel(&h, b"{}").unwrap();
        w.finish().unwrap();
    }
    // a log of this tool without capsules
    let fluid = tmp("fluid_only.mcap");
    {
        let mut m = run_log::McapSink::create(&fluid, BTreeMap::from([("case".into(), "x".into())])).unwrap();
        for k in 0..10u64 {
            m.write(names::fluid::MAX_SPEED, k, k as f64 * 0.1, 1.0).unwrap();
        }
        m.finish().unwrap();
    }
    // a capsule log cut at half its length
    let whole = std::fs::read("docs/results/study40/corner_single_ca0.35_re50.mcap").unwrap();
    let cut = tmp("cut_half.mcap");
    std::fs::write(&cut, &whole[..whole.len() / 2]).unwrap();
    let missing = tmp("missing.mcap");
    let rep = tmp("readers_report");
    let run = |args: &[&std::ffi::OsStr]| {
        let o = bin().args(args).output().unwrap();
        (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let os = |s: &str| std::ffi::OsString::from(s);
    for (file, reason) in [(&bad, "not an MCAP file"), (&other, "not a run log of this tool")] {
        let f = file.as_os_str();
        for args in [
            vec![os("report"), f.into(), os("--out"), rep.clone().into()],
            vec![os("steady"), f.into()],
            vec![os("series"), f.into()],
            vec![os("replay"), f.into(), os("--save"), tmp("readers.rrd").into(), os("--force")],
        ] {
            let refs: Vec<&std::ffi::OsStr> = args.iter().map(|s| s.as_os_str()).collect();
            let (code, err) = run(&refs);
            assert_eq!(code, Some(2), "{args:?}: {err}");
            assert!(err.contains(&file.display().to_string()) && err.contains(reason), "{args:?}: {err}");
            assert!(!err.contains("panicked"), "{err}");
        }
    }
    // a log without capsules: nothing for report or steady; a series it lacks names the file
    let f = fluid.as_os_str();
    for args in [vec![os("report"), f.into(), os("--out"), rep.clone().into()], vec![os("steady"), f.into()]] {
        let refs: Vec<&std::ffi::OsStr> = args.iter().map(|s| s.as_os_str()).collect();
        let (code, err) = run(&refs);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains("fluid_only.mcap") && err.contains("no capsule series"), "{err}");
    }
    let (code, err) = run(&[&os("series"), f, &os("capsule/0/speed")]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("fluid_only.mcap") && err.contains("no series \"capsule/0/speed\""), "{err}");
    // a missing file: exit 1, its cause once
    let (code, err) = run(&[&os("report"), missing.as_os_str(), &os("--out"), rep.as_os_str()]);
    assert_eq!(code, Some(1), "{err}");
    assert_eq!(err.matches("os error 2").count(), 1, "{err}");
    // a log cut short: read to its last whole record, with a note
    let c = cut.as_os_str();
    for args in [
        vec![os("report"), c.into(), os("--out"), rep.clone().into()],
        vec![os("steady"), c.into()],
        vec![os("series"), c.into(), os("capsule/0/speed")],
    ] {
        let refs: Vec<&std::ffi::OsStr> = args.iter().map(|s| s.as_os_str()).collect();
        let (code, err) = run(&refs);
        assert_eq!(code, Some(0), "{args:?}: {err}");
        assert!(err.contains("cut_half.mcap") && err.contains("cut short"), "{args:?}: {err}");
    }
    let log = run_log::read(&cut).unwrap();
    assert!(log.truncated && log.get(&names::capsule_series(0, names::capsule::SPEED)).unwrap().v.len() > 100);
}
