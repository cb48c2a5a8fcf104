//! Checkpoint, resume and crash safety (docs/reliability.md), on a short corner run with two
//! capsules (16 cells per diameter, level-2 membranes, half grid; the second capsule is
//! released at t ≈ 1.6):
//!
//! * a run resumed from a checkpoint is bit-identical to the uninterrupted run (library: the
//!   final state and every scalar; binary: Ctrl-C, then `--resume`, gives the same MCAP
//!   messages, byte for byte, as a run that was never stopped);
//! * checkpoints of another case, damaged checkpoints and existing outputs are refused with
//!   a message that says why;
//! * after SIGKILL the MCAP log and the .rrd read back up to the last flush.

use crate::common;
use capsule_view::log as run_log;
use capsule_view::log::format::{read_prefix, RawMessage};
use capsule_view::sim::observe::SimState;
use capsule_view::sim::Simulation;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const EXE: &str = env!("CARGO_BIN_EXE_capsule-view");

/// The two-capsule corner case (t_end set per test).
fn pair_text(t_end: f64) -> String {
    format!(
        r#"name = "ckpt_pair"
[physics]
re = 50.0
[geometry]
kind = "corner"
inlet_length = 7.0
outlet_length = 8.0
mirror_z = true
[numerics]
cells_per_diameter = 16
[output]
slice_interval = 0.5
slice_fields = ["speed"]
mesh_interval = 0.25
[stop]
t_end = {t_end}
[capsule]
ca = 0.15
bending = 0.015
kappa0 = -2.09
mesh_level = 2
[release]
distance = 4.0
count = 2
spacing = 0.25
"#
    )
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cv_ckpt_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Bit-exact text of every recorded scalar after `step` (Debug prints the shortest text that
/// parses back to the same f64).
fn scalars_after(rec: &capsule_view::record::Recorders, step: u64) -> (Vec<String>, Vec<String>) {
    let f = rec.memory.as_ref().unwrap().iter().filter(|r| r.0 > step).map(|r| format!("{r:?}")).collect();
    let c = rec.capsule_memory.as_ref().unwrap().iter().filter(|r| r.0 > step).map(|r| format!("{r:?}")).collect();
    (f, c)
}

#[test]
fn resumed_run_is_bit_identical() {
    let case = common::case(&pair_text(2.3));
    // uninterrupted, handing out a checkpoint at t = 1.8 and one at the end
    let mut a = Simulation::from_case(&case).unwrap();
    a.checkpoint_every = Some(1.8);
    let mut rec_a = common::memory_recorders();
    rec_a.checkpoint_memory = Some(Vec::new());
    a.run(&mut rec_a, &mut |_| {}).unwrap();
    let states = rec_a.checkpoint_memory.take().unwrap();
    assert_eq!(states.len(), 2, "a checkpoint at t = 1.8 and one at the end");
    let (mid, end_a): (&SimState, &SimState) = (&states[0], &states[1]);
    assert_eq!(mid.capsules.len(), 2, "both capsules are in the domain at the checkpoint");
    assert!(mid.fluid.time >= 1.8 && mid.fluid.time < 2.3, "t = {}", mid.fluid.time);

    // through the file format and back
    let ckpt = capsule_view::checkpoint::Checkpoint::new(&case, None, mid.clone());
    let bytes = ckpt.encode().unwrap();
    let back = capsule_view::checkpoint::Checkpoint::decode(&bytes, Path::new("mid.ckpt")).unwrap();
    let mut b = Simulation::resume(&case, back.state).unwrap();
    b.checkpoint_every = Some(1.8);
    let mut rec_b = common::memory_recorders();
    rec_b.checkpoint_memory = Some(Vec::new());
    b.run(&mut rec_b, &mut |_| {}).unwrap();
    let end_b = rec_b.checkpoint_memory.take().unwrap().pop().unwrap();

    assert_eq!(end_b.fluid.steps, end_a.fluid.steps);
    assert!(end_b == *end_a, "the final states differ (fluid fields, membranes or controller)");
    let step = mid.fluid.steps;
    let (fa, ca) = scalars_after(&rec_a, step);
    let (fb, cb) = scalars_after(&rec_b, step);
    assert!(!fa.is_empty() && !ca.is_empty());
    assert_eq!(fa, fb, "fluid scalars after the checkpoint");
    assert_eq!(ca, cb, "capsule scalars after the checkpoint");
    println!(
        "resumed at step {step} (t = {:.4}), {} steps later identical: {} fluid and {} capsule records, final state equal",
        mid.fluid.time,
        end_a.fluid.steps - step,
        fa.len(),
        ca.len()
    );
}

fn spawn(dir: &Path, args: &[&str]) -> Child {
    Command::new(EXE)
        .current_dir(dir)
        .args(args)
        .arg("--plain")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn run_ok(dir: &Path, args: &[&str]) -> Output {
    let out = spawn(dir, args).wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{args:?} failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn run_fails(dir: &Path, args: &[&str]) -> String {
    let out = spawn(dir, args).wait_with_output().unwrap();
    assert!(!out.status.success(), "{args:?} should fail");
    String::from_utf8_lossy(&out.stderr).to_string()
}

/// Wait until `path` holds at least `bytes` (the run is recording), at most 120 s.
fn wait_for(path: &Path, bytes: u64) {
    let start = Instant::now();
    while std::fs::metadata(path).map_or(0, |m| m.len()) < bytes {
        assert!(start.elapsed() < Duration::from_secs(120), "{} did not grow", path.display());
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill").arg(format!("-{sig}")).arg(child.id().to_string()).status().unwrap();
    assert!(ok.success(), "kill -{sig}");
}

#[test]
fn ctrl_c_then_resume_reproduces_the_uninterrupted_log() {
    let dir = scratch("sigint");
    std::fs::write(dir.join("pair.toml"), pair_text(2.3)).unwrap();
    run_ok(&dir, &["run", "pair.toml", "--save", "a.rrd"]);

    // interrupted once it is recording (the periodic flush makes the log grow)
    let child = spawn(&dir, &["run", "pair.toml", "--save", "b.rrd", "--flush-every", "0.2"]);
    wait_for(&dir.join("b.mcap"), 30_000);
    signal(&child, "INT");
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "Ctrl-C exits 130 (did the run end before the signal?):\n{err}");
    assert!(err.contains("interrupted at step") && err.contains("--resume b.ckpt"), "{err}");
    // the stage profile of the part that ran is printed like that of a completed run
    let printed = String::from_utf8_lossy(&out.stdout);
    let stages = printed.lines().find(|l| l.trim_start().starts_with("time by stage")).unwrap_or_default();
    assert!(stages.contains("fluid projection") && stages.contains('%'), "{printed}");
    // the interrupted run's log is closed properly (not cut)
    let part = run_log::read(dir.join("b.mcap")).unwrap();
    assert!(!part.truncated);

    // continue it: the new log holds the first part's messages and the rest
    let out = run_ok(&dir, &["run", "pair.toml", "--resume", "b.ckpt"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout.lines().find(|l| l.contains("mcap log")).unwrap();
    let cont = dir.join(line.split_whitespace().last().unwrap());
    let a: Vec<RawMessage> = read_prefix(&dir.join("a.mcap"), u64::MAX).unwrap();
    let b: Vec<RawMessage> = read_prefix(&cont, u64::MAX).unwrap();
    let step = part.series["solver/dt"].step.last().copied().unwrap();
    assert!(step > 5 && (step as usize) < a.len(), "interrupted at step {step}");
    assert_eq!(a.len(), b.len(), "message count, uninterrupted vs interrupted at step {step} + resumed");
    let first_diff = a.iter().zip(&b).position(|(x, y)| x != y);
    assert_eq!(first_diff, None, "first differing message: {:?}", first_diff.map(|i| (&a[i].topic, a[i].sequence)));
    // the continuation's .rrd has the membranes of the second part
    let ent = common::rrd_entities(&cont.with_extension("rrd")).0;
    assert!(ent.contains("/world/capsules/1/mesh"), "{ent:?}");
    println!("Ctrl-C at step {step}; resumed log equal to the uninterrupted one: {} messages", a.len());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn wrong_checkpoints_and_existing_outputs_are_refused() {
    let dir = scratch("refuse");
    std::fs::write(dir.join("pair.toml"), pair_text(0.2)).unwrap();
    run_ok(&dir, &["run", "pair.toml", "--save", "a.rrd", "--checkpoint-every", "0.1"]);
    // an existing output is not overwritten without --force
    let e = run_fails(&dir, &["run", "pair.toml", "--save", "a.rrd"]);
    assert!(e.contains("a.rrd exists; pass --force"), "{e}");
    run_ok(&dir, &["run", "pair.toml", "--save", "a.rrd", "--force"]);
    // another case
    std::fs::write(dir.join("other.toml"), pair_text(0.4).replace("ca = 0.15", "ca = 0.2")).unwrap();
    let e = run_fails(&dir, &["run", "other.toml", "--resume", "a.ckpt"]);
    assert!(e.contains("another case: [capsule] differs"), "{e}");
    // at its end already
    let e = run_fails(&dir, &["run", "pair.toml", "--resume", "a.ckpt"]);
    assert!(e.contains("larger --t-end"), "{e}");
    // damaged: cut, and one byte flipped
    let bytes = std::fs::read(dir.join("a.ckpt")).unwrap();
    std::fs::write(dir.join("cut.ckpt"), &bytes[..bytes.len() / 2]).unwrap();
    let e = run_fails(&dir, &["run", "pair.toml", "--t-end", "0.4", "--resume", "cut.ckpt"]);
    assert!(e.contains("cut or damaged"), "{e}");
    let mut flip = bytes.clone();
    let mid = flip.len() / 2;
    flip[mid] ^= 1;
    std::fs::write(dir.join("flip.ckpt"), &flip).unwrap();
    let e = run_fails(&dir, &["run", "pair.toml", "--t-end", "0.4", "--resume", "flip.ckpt"]);
    assert!(e.contains("checksum mismatch"), "{e}");
    let e = run_fails(&dir, &["run", "pair.toml", "--t-end", "0.4", "--resume", "pair.toml"]);
    assert!(e.contains("not a capsule-view checkpoint"), "{e}");
    // extending the run past its end works from the final checkpoint
    run_ok(&dir, &["run", "pair.toml", "--t-end", "0.3", "--resume", "a.ckpt"]);
    // a checkpoint named without --checkpoint-every is written once, at the end, and resumes
    run_ok(&dir, &["run", "pair.toml", "--save", "e.rrd", "--checkpoint", "end.ckpt"]);
    assert!(dir.join("end.ckpt").exists(), "--checkpoint alone wrote no checkpoint");
    run_ok(&dir, &["run", "pair.toml", "--t-end", "0.3", "--resume", "end.ckpt"]);
    // outputs that cannot be written: a folder in the way, a full disk
    std::fs::create_dir_all(dir.join("taken.mcap")).unwrap();
    let e = run_fails(&dir, &["run", "pair.toml", "--save", "c.rrd", "--mcap", "taken.mcap", "--force"]);
    assert!(e.contains("taken.mcap"), "{e}");
    if Path::new("/dev/full").exists() {
        let e = run_fails(&dir, &["run", "pair.toml", "--save", "d.rrd", "--mcap", "/dev/full", "--force"]);
        assert!(e.contains("/dev/full") && e.to_lowercase().contains("no space"), "{e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn hard_kill_leaves_readable_recordings() {
    let dir = scratch("sigkill");
    std::fs::write(dir.join("pair.toml"), pair_text(2.3)).unwrap();
    let child = spawn(&dir, &["run", "pair.toml", "--save", "k.rrd", "--flush-every", "0.2"]);
    wait_for(&dir.join("k.mcap"), 30_000);
    std::thread::sleep(Duration::from_millis(500));
    signal(&child, "KILL");
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), None, "killed by a signal (did the run end before it?)");
    // the MCAP: every message up to the last flushed chunk, steps contiguous from 0
    let log = run_log::read(dir.join("k.mcap")).unwrap();
    let steps = &log.series["solver/dt"].step;
    assert!(steps.len() > 5, "{} steps in the log", steps.len());
    assert!(steps.windows(2).all(|w| w[1] == w[0] + 1), "contiguous steps");
    assert!(log.series["capsule/0/speed"].v.iter().all(|v| v.is_finite()));
    // the .rrd: decodes up to where the writer was cut, with the walls and membranes in it
    let (ent, messages, tail) = common::rrd_entities(&dir.join("k.rrd"));
    assert!(messages > 10, "{messages} messages");
    for e in ["/world/capsules/0/mesh", "/solver/dt"] {
        assert!(ent.contains(e), "no {e} in the killed run's .rrd ({messages} messages, tail: {tail:?})");
    }
    println!(
        "SIGKILL: MCAP read back to step {} ({}), .rrd {messages} messages (tail: {tail:?})",
        steps.last().unwrap(),
        if log.truncated { "cut inside a record" } else { "cut at a record boundary" }
    );
    let _ = std::fs::remove_dir_all(&dir);
}
