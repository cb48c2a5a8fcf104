//! Sweeps: many cases on this machine with a bounded number of concurrent runs, or a Slurm job
//! array for a cluster.
//!
//! Each case runs as a child process `capsule-view run CASE --save OUT/<name>.rrd --mcap
//! OUT/<name>.mcap --checkpoint OUT/<name>.ckpt --checkpoint-every T --plain` (plus the
//! overrides), its output in `OUT/<name>.log`. When the child ends, `OUT/<name>.done` records
//! the outcome on its first line and the child's summary below it:
//!
//! * `outcome: complete — <stop reason> …`: the run ended normally (all capsules out, t_end,
//!   steady);
//! * `outcome: stopped — <diagnosis>`: the run stopped itself on a numerical limit (exit 3,
//!   [`crate::error::Error::Unstable`]); its recordings are valid up to the stop, and running
//!   it again would stop at the same step, so it is not rerun.
//!
//! * a case interrupted by Ctrl-C or SIGTERM (exit 130) gets no marker: it wrote its
//!   checkpoint, and the next sweep resumes it. Ctrl-C in the sweep's terminal reaches the
//!   running cases (one process group); the sweep then starts no further case, lists the
//!   interrupted and the not-started ones in its table and exits with 130. A second Ctrl-C quits
//!   at once.
//!
//! A case with a `.done` marker and an MCAP log that reads back whole is skipped by a later
//! sweep, and so is one whose marker and compact log are in the `--results` folder (the
//! committed results of a fresh checkout, which has none of the recordings). Any other case
//! runs; if its checkpoint exists, belongs to the same case (the
//! checkpoint's fingerprint) and lies before t_end, the run **resumes** from it (`--resume`)
//! instead of starting again, writing `OUT/<name>.resume-<step>.{rrd,mcap}`; the resumed MCAP
//! starts with the earlier log's messages up to the checkpoint, so when the case ends it is
//! renamed to `OUT/<name>.mcap` and covers the whole run (the Rerun parts stay side by side).
//! Each child gets `RAYON_NUM_THREADS = max(1, cores / jobs)` so that concurrent runs do not
//! oversubscribe the cores. The sweep's progress bar counts work, not cases: each case weighs
//! `cells · (t_end − t_start) / h` (steps ∝ t/h at a fixed CFL number), so the ETA holds across
//! resolutions.

use crate::case::Case;
use crate::checkpoint::Checkpoint;
use crate::error::{Error, Result};
use crate::log::names::{self, solver};
use crate::log::McapSink;
use crate::log::{self as run_log, format as log_format};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// One case of a sweep and where its outputs go.
#[derive(Clone, Debug)]
pub struct Job {
    pub case_path: PathBuf,
    pub case: Case,
    pub rrd: PathBuf,
    pub mcap: PathBuf,
    pub log: PathBuf,
    pub done: PathBuf,
    pub ckpt: PathBuf,
}

/// The overrides of a case (the CLI's `check`, `run`, `sweep` flags), handed to every run of a
/// sweep as the same flags ([`Overrides::args`]). Each `Some` replaces the case's value.
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    /// `numerics.cells_per_diameter`.
    pub cells_per_diameter: Option<u32>,
    /// `capsule.mesh_level`.
    pub mesh_level: Option<usize>,
    /// `capsule.force_area` ("reference" or "current").
    pub force_area: Option<String>,
    /// `geometry.mirror_z = true` when set.
    pub mirror_z: bool,
    /// `output.scalars_every`.
    pub scalars_every: Option<u64>,
    /// `output.slice_interval`.
    pub slice_interval: Option<f64>,
    /// `output.mesh_interval`.
    pub mesh_interval: Option<f64>,
    /// Any case field, `KEY=VALUE` with a dotted key, applied first.
    pub set: Vec<String>,
}

impl Overrides {
    /// The case file at `path` with these overrides: first the `--set` keys, then the rest.
    pub fn load(&self, path: &Path) -> Result<Case> {
        self.apply(Case::load_with(path, &self.set)?)
    }

    /// The case with these overrides applied (each revalidates it); `--set` needs the file,
    /// see [`Overrides::load`].
    pub fn apply(&self, case: Case) -> Result<Case> {
        let mut case = case
            .with_cells_per_diameter(self.cells_per_diameter)?
            .with_mesh_level(self.mesh_level)?
            .with_force_area(self.force_area.as_deref())?
            .with_mirror_z(self.mirror_z)?;
        let o = &mut case.output;
        o.scalars_every = self.scalars_every.unwrap_or(o.scalars_every);
        o.slice_interval = self.slice_interval.unwrap_or(o.slice_interval);
        o.mesh_interval = self.mesh_interval.unwrap_or(o.mesh_interval);
        case.validate()?;
        Ok(case)
    }

    fn args(&self) -> Vec<String> {
        let mut a = Vec::new();
        if let Some(c) = self.cells_per_diameter {
            a.extend(["--cells-per-diameter".to_string(), c.to_string()]);
        }
        if let Some(l) = self.mesh_level {
            a.extend(["--mesh-level".to_string(), l.to_string()]);
        }
        if let Some(f) = &self.force_area {
            a.extend(["--force-area".to_string(), f.clone()]);
        }
        if self.mirror_z {
            a.push("--mirror-z".to_string());
        }
        let opt = |a: &mut Vec<String>, flag: &str, v: Option<String>| {
            if let Some(v) = v {
                a.extend([flag.to_string(), v]);
            }
        };
        opt(&mut a, "--scalars-every", self.scalars_every.map(|v| v.to_string()));
        opt(&mut a, "--slice-interval", self.slice_interval.map(|v| v.to_string()));
        opt(&mut a, "--mesh-interval", self.mesh_interval.map(|v| v.to_string()));
        for s in &self.set {
            a.extend(["--set".to_string(), s.clone()]);
        }
        a
    }
}

/// Validate every case (with the overrides) before anything runs; outputs under `out`.
pub fn plan(cases: &[PathBuf], out: &Path, over: &Overrides) -> Result<Vec<Job>> {
    let mut jobs: Vec<Job> = Vec::new();
    for p in cases {
        let case = over.load(p)?;
        if let Some(other) = jobs.iter().find(|j| j.case.name == case.name) {
            return Err(Error::case(
                "name",
                &case.name,
                format!("unique within a sweep ({} and {} share it)", other.case_path.display(), p.display()),
            ));
        }
        // names carry dots (corner_single_ca0.15_re50): append, never `with_extension`
        let file = |ext: &str| out.join(format!("{}.{ext}", case.name));
        jobs.push(Job {
            case_path: p.clone(),
            rrd: file("rrd"),
            mcap: file("mcap"),
            log: file("log"),
            done: file("done"),
            ckpt: file("ckpt"),
            case,
        });
    }
    Ok(jobs)
}

/// The `.done` marker that makes a job complete (module docs): its own in the output folder, or
/// else the one published into the results folder beside a compact log that reads back whole
/// (a fresh checkout has the committed results but none of the recordings). `None`: the job
/// still has to run.
fn completed_marker(job: &Job, results_dir: Option<&Path>) -> Option<PathBuf> {
    let whole = |mcap: &Path| run_log::read(mcap).is_ok_and(|l| !l.truncated);
    if job.done.is_file() && whole(&job.mcap) {
        return Some(job.done.clone());
    }
    let dir = results_dir?;
    let done = published(dir, job, "done");
    (done.is_file() && whole(&published(dir, job, "mcap"))).then_some(done)
}

/// A job's file in the results folder (`DIR/<name>.<ext>`, what [`publish`] writes).
fn published(dir: &Path, job: &Job, ext: &str) -> PathBuf {
    dir.join(format!("{}.{ext}", job.case.name))
}

/// The outcome line of a `.done` marker (its first line, without `outcome: `).
pub fn recorded_outcome(marker: &Path) -> String {
    let text = std::fs::read_to_string(marker).unwrap_or_default();
    let first = text.lines().next().unwrap_or("");
    first.strip_prefix("outcome: ").unwrap_or("complete (no outcome line)").to_string()
}

/// A number after `key` on a line of `text` ("peak memory           123 MB").
pub fn number_after(text: &str, key: &str) -> Option<f64> {
    text.lines().find_map(|l| l.split(key).nth(1)?.split_whitespace().next()?.parse().ok())
}

/// Wall time over all parts (s) and peak memory (MB) that a case's `.done` marker records.
pub fn recorded_costs(marker: &Path) -> (Option<f64>, Option<f64>) {
    let text = std::fs::read_to_string(marker).unwrap_or_default();
    (number_after(&text, "sweep wall time"), number_after(&text, "peak memory"))
}

/// Where a job continues from: its checkpoint's step and time, when the checkpoint exists,
/// belongs to this case and lies before t_end.
pub fn resume_point(job: &Job) -> Option<(u64, f64)> {
    if !job.ckpt.is_file() {
        return None;
    }
    let c = Checkpoint::read(&job.ckpt).ok()?;
    c.check_case(&job.case, &job.ckpt).ok()?;
    let (steps, t) = (c.state.fluid.steps, c.state.fluid.time);
    (t < job.case.stop.t_end * (1.0 - 1e-12)).then_some((steps, t))
}

/// Outcome of one job.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Complete before this sweep: the outcome line of its `.done` marker, and that marker
    /// (in the output or the results folder).
    Skipped {
        recorded: String,
        marker: PathBuf,
    },
    /// Ended normally (`stop`: the child's `done:` line); `resumed_at`: the checkpoint's step.
    Finished {
        seconds: f64,
        stop: String,
        resumed_at: Option<u64>,
    },
    /// Stopped itself on a numerical limit, with its diagnosis.
    Stopped {
        seconds: f64,
        diagnosis: String,
        resumed_at: Option<u64>,
    },
    /// Interrupted (Ctrl-C or SIGTERM, exit 130) after writing its checkpoint: `checkpoint`, the
    /// step and time the next sweep resumes from (none: the case starts again).
    Interrupted {
        seconds: f64,
        checkpoint: Option<(u64, f64)>,
    },
    /// Not started: the sweep was interrupted before this case's turn.
    NotStarted,
    Failed {
        code: Option<i32>,
        last_line: String,
        seconds: f64,
    },
}

/// The diagnosis of a stop in a `.done` marker's outcome line ([`Outcome::outcome_line`]).
pub fn stopped_diagnosis(recorded: &str) -> Option<&str> {
    recorded.strip_prefix("stopped — ")
}

impl Outcome {
    /// Stopped on a limit, in this sweep or recorded by an earlier one.
    pub fn is_stopped(&self) -> bool {
        match self {
            Outcome::Stopped { .. } => true,
            Outcome::Skipped { recorded, .. } => stopped_diagnosis(recorded).is_some(),
            _ => false,
        }
    }

    /// The outcome line a `.done` marker records (after `outcome: `) for a case that ended.
    fn outcome_line(&self) -> Option<String> {
        match self {
            Outcome::Finished { stop, .. } => Some(format!("complete — {stop}")),
            Outcome::Stopped { diagnosis, .. } => Some(format!("stopped — {diagnosis}")),
            _ => None,
        }
    }

    /// One line for the sweep's table.
    pub fn describe(&self) -> String {
        match self {
            Outcome::Skipped { recorded, .. } => format!("skipped, already {recorded}"),
            Outcome::Finished { seconds, resumed_at, .. } | Outcome::Stopped { seconds, resumed_at, .. } => {
                let from = resumed_at.map_or(String::new(), |s| format!(", resumed at step {s}"));
                format!("{} ({seconds:.1} s{from})", self.outcome_line().unwrap_or_default())
            }
            Outcome::Interrupted { seconds, checkpoint: Some((step, t)) } => format!(
                "interrupted after {seconds:.1} s, resumable: its checkpoint at step {step} (t = {t:.2}) \
                 continues it when the sweep is run again"
            ),
            Outcome::Interrupted { seconds, checkpoint: None } => {
                format!("interrupted after {seconds:.1} s, before its first checkpoint: it starts again")
            }
            Outcome::NotStarted => "not started (the sweep was interrupted)".to_string(),
            Outcome::Failed { code, last_line, seconds } => {
                format!("FAILED (exit {code:?}, after {seconds:.1} s): {last_line}")
            }
        }
    }

    /// Interrupted, or not started because the sweep was: running the sweep again continues it.
    pub fn is_interrupted(&self) -> bool {
        matches!(self, Outcome::Interrupted { .. } | Outcome::NotStarted)
    }
}

/// Topics of the compact log a sweep's `--results` folder keeps of each case: the capsule and
/// pair series and outlines (everything `report` reads), the capsule count and Δt. The fluid
/// and solver diagnostics stay in the full log.
pub fn compact_topic(topic: &str) -> bool {
    names::is_per_capsule(topic) || topic == solver::CAPSULES || topic == solver::DT
}

/// Write the compact log of `src` (the [`compact_topic`] messages, the run's metadata and
/// profile) to `dst`; returns the number of messages kept.
pub fn compact_log(src: &Path, dst: &Path) -> Result<usize> {
    let log = run_log::read(src)?;
    let msgs = log_format::read_messages(src, |topic, _| compact_topic(topic))?;
    let mut m = McapSink::create(dst, log.metadata.clone())?;
    m.write_raw(&msgs)?;
    if !log.profile.is_empty() {
        m.metadata(run_log::meta::PROFILE_RECORD, log.profile.clone())?;
    }
    m.finish()?;
    Ok(msgs.len())
}

/// Copy what a case left for the committed results: its compact log and its `.done` marker
/// (the outcome, the child's summary with wall time and peak memory) into `dir`.
pub fn publish(job: &Job, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    compact_log(&job.mcap, &published(dir, job, "mcap"))?;
    let done = published(dir, job, "done");
    std::fs::copy(&job.done, &done).map_err(|e| Error::io(&done, e))?;
    Ok(())
}

/// Wall time of a case over all its parts (resumed runs add theirs): `<name>.wall` holds the
/// seconds of the parts that ended, whatever their end.
fn add_wall(job: &Job, seconds: f64) -> f64 {
    let total = parts_wall(job).unwrap_or(0.0) + seconds;
    let _ = std::fs::write(job.done.with_extension("wall"), format!("{total:.1}\n"));
    total
}

/// Wall time of the parts of a case that ended so far (s), for a case not yet complete.
pub fn parts_wall(job: &Job) -> Option<f64> {
    std::fs::read_to_string(job.done.with_extension("wall")).ok()?.trim().parse().ok()
}

/// The work a job has left, in cell-steps up to a constant: `cells · (t_end − t_start) / h`.
fn work(job: &Job, t_start: f64) -> f64 {
    let (cells, h) = job.case.resolve().map_or((1, 1.0), |r| (r.cells, r.h));
    cells as f64 * (job.case.stop.t_end - t_start).max(0.0) / h
}

/// Progress of one running job, parsed from the child's plain progress lines.
fn parse_progress(line: &str) -> Option<(f64, f64)> {
    // "  step     145  t =    2.4810 / 30  dt = …"
    let rest = line.split("t =").nth(1)?;
    let mut it = rest.split('/');
    let t: f64 = it.next()?.trim().parse().ok()?;
    let end: f64 = it.next()?.split_whitespace().next()?.parse().ok()?;
    Some((t, end))
}

/// Shared progress of a sweep: the work weight and the done fraction of every job, drawn on
/// the overall bar in work units (its ETA is the work's).
struct Progress {
    weight: Vec<f64>,
    done: Mutex<Vec<f64>>,
    cases_done: std::sync::atomic::AtomicUsize,
    bar: indicatif::ProgressBar,
}

const WORK_UNITS: f64 = 1e6;

impl Progress {
    fn set(&self, i: usize, fraction: f64) {
        let Ok(mut d) = self.done.lock() else { return };
        d[i] = fraction.clamp(0.0, 1.0);
        let total: f64 = self.weight.iter().sum::<f64>().max(1e-300);
        let pos: f64 = self.weight.iter().zip(d.iter()).map(|(w, f)| w * f).sum();
        self.bar.set_position((WORK_UNITS * pos / total) as u64);
    }
    fn case_done(&self, i: usize, n: usize) {
        self.set(i, 1.0);
        let k = self.cases_done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        self.bar.set_message(format!("{k}/{n} cases"));
    }
}

/// The sweep's summary (Markdown, as printed and written to `OUT/sweep-summary.md`): one row per
/// case (outcome, wall time of all its parts, peak memory, from its marker; a case skipped on
/// committed results reads the marker there, an interrupted one sums the parts so far), then
/// the counts and the sweep's own wall time `wall` (s).
pub fn summary_table(list: &[Job], results: &[(String, Outcome)], wall: f64) -> String {
    let failed = results.iter().filter(|(_, o)| matches!(o, Outcome::Failed { .. })).count();
    let stopped = results.iter().filter(|(_, o)| o.is_stopped()).count();
    let interrupted = results.iter().filter(|(_, o)| o.is_interrupted()).count();
    let mut table =
        String::from("| case | outcome | wall time, all parts [s] | peak memory [MB] |\n|---|---|---|---|\n");
    for (job, (name, o)) in list.iter().zip(results) {
        let marker = match o {
            Outcome::Skipped { marker, .. } => marker,
            _ => &job.done,
        };
        let (case_wall, peak) = match o {
            Outcome::Interrupted { .. } => (parts_wall(job), None),
            _ => recorded_costs(marker),
        };
        let f = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.1}"));
        table.push_str(&format!("| {name} | {} | {} | {} |\n", o.describe(), f(case_wall), f(peak)));
    }
    table.push_str(&format!(
        "\n{} cases: {stopped} stopped on a limit, {interrupted} interrupted or not started, {failed} failed; \
         sweep wall time {wall:.1} s\n",
        results.len()
    ));
    table
}

/// Run the jobs, at most `jobs` at a time, with one progress bar per running case and an
/// overall bar with the sweep's ETA. `exe` is the capsule-view executable; with
/// `checkpoint_every` every run writes a checkpoint each that many a/U0 of simulated time
/// (none: no checkpoints, and no resume). Once `interrupt` is set (the sweep's Ctrl-C handler),
/// no further case starts: the running ones, which got the same signal, stop at their
/// checkpoint, and the rest are [`Outcome::NotStarted`].
pub fn run(
    exe: &Path,
    list: &[Job],
    jobs: usize,
    over: &Overrides,
    checkpoint_every: Option<f64>,
    results_dir: Option<&Path>,
    interrupt: &AtomicBool,
) -> Result<Vec<(String, Outcome)>> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = (cores / jobs.max(1)).max(1);
    // what each job still has to do: nothing (complete), all of it, or the rest after its
    // checkpoint
    let todo: Vec<Todo> = list
        .iter()
        .map(|j| match completed_marker(j, results_dir) {
            Some(marker) => Todo::Complete(marker),
            None => Todo::Run(checkpoint_every.and_then(|_| resume_point(j))),
        })
        .collect();
    let weight: Vec<f64> = list
        .iter()
        .zip(&todo)
        .map(|(j, t)| match t {
            Todo::Complete(_) => 0.0,
            Todo::Run(r) => work(j, r.map_or(0.0, |(_, t)| t)),
        })
        .collect();
    let multi = indicatif::MultiProgress::new();
    let style = |t: &str| {
        indicatif::ProgressStyle::with_template(t).unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
    };
    let bar = multi.add(indicatif::ProgressBar::new(WORK_UNITS as u64));
    bar.set_style(style("sweep {bar:30} {percent:>3}% of the work, {msg} [{elapsed_precise}, eta {eta_precise}]"));
    let progress = Progress { weight, done: Mutex::new(vec![0.0; list.len()]), cases_done: 0.into(), bar: bar.clone() };
    progress.bar.set_message(format!("0/{} cases", list.len()));
    let queue: Arc<Mutex<std::collections::VecDeque<usize>>> = Arc::new(Mutex::new((0..list.len()).collect()));
    let results: Arc<Mutex<Vec<Option<Outcome>>>> = Arc::new(Mutex::new(vec![None; list.len()]));
    std::thread::scope(|s| {
        for _ in 0..jobs.max(1) {
            let (queue, results, multi, progress, todo) = (queue.clone(), results.clone(), &multi, &progress, &todo);
            s.spawn(move || loop {
                let Some(i) = queue.lock().ok().and_then(|mut q| q.pop_front()) else { return };
                let job = &list[i];
                let mut outcome = match &todo[i] {
                    Todo::Run(_) if interrupt.load(Ordering::SeqCst) => Outcome::NotStarted,
                    Todo::Complete(marker) => {
                        Outcome::Skipped { recorded: recorded_outcome(marker), marker: marker.clone() }
                    }
                    &Todo::Run(resume) => {
                        let case_bar = multi.add(indicatif::ProgressBar::new(1000));
                        case_bar.set_style(style("  {prefix:40} {bar:30} {msg}"));
                        case_bar.set_prefix(job.case.name.clone());
                        let t0 = resume.map_or(0.0, |(_, t)| t);
                        let span = (job.case.stop.t_end - t0).max(1e-12);
                        let report = |t: f64, end: f64| {
                            case_bar.set_position((1000.0 * t / end.max(1e-12)).min(1000.0) as u64);
                            case_bar.set_message(format!("t = {t:.2} / {end}"));
                            progress.set(i, (t - t0) / span);
                        };
                        let o = run_one(exe, job, over, threads, checkpoint_every, resume, &report);
                        case_bar.finish_and_clear();
                        multi.remove(&case_bar);
                        o
                    }
                };
                // a case that ended publishes its results; one that ended before, if they are
                // missing
                let publish_to = match &outcome {
                    Outcome::Finished { .. } | Outcome::Stopped { .. } => results_dir,
                    Outcome::Skipped { .. } => results_dir.filter(|d| !published(d, job, "done").is_file()),
                    Outcome::Interrupted { .. } | Outcome::NotStarted | Outcome::Failed { .. } => None,
                };
                if let Some(Err(e)) = publish_to.map(|dir| publish(job, dir)) {
                    let last_line = format!("publishing the results: {e}");
                    outcome = Outcome::Failed { code: None, last_line, seconds: 0.0 };
                }
                progress.case_done(i, list.len());
                if let Ok(mut r) = results.lock() {
                    r[i] = Some(outcome);
                }
            });
        }
    });
    progress.bar.finish();
    let results = results.lock().map_err(|_| Error::Record("sweep: a worker panicked".into()))?.clone();
    Ok(list
        .iter()
        .zip(results)
        .map(|(j, o)| {
            (j.case.name.clone(), o.unwrap_or(Outcome::Skipped { recorded: "unknown".into(), marker: j.done.clone() }))
        })
        .collect())
}

/// What a job has left to do when a sweep starts.
enum Todo {
    /// Nothing: complete, with the marker that says so.
    Complete(PathBuf),
    /// All of it, or the rest after its checkpoint (step, time).
    Run(Option<(u64, f64)>),
}

/// The file of a job's resumed part (`<name>.resume-<step>.<ext>`, beside its other outputs).
fn resumed_file(job: &Job, step: u64, ext: &str) -> PathBuf {
    job.mcap.with_file_name(format!("{}.resume-{step:06}.{ext}", job.case.name))
}

fn run_one(
    exe: &Path,
    job: &Job,
    over: &Overrides,
    threads: usize,
    checkpoint_every: Option<f64>,
    resume: Option<(u64, f64)>,
    report: &dyn Fn(f64, f64),
) -> Outcome {
    let failed = |msg: String| Outcome::Failed { code: None, last_line: msg, seconds: 0.0 };
    if let Some(dir) = job.rrd.parent() {
        if let Err(e) = std::fs::create_dir_all(dir) {
            return failed(format!("creating {}: {e}", dir.display()));
        }
    }
    let _ = std::fs::remove_file(&job.done);
    // a resumed part appends to the log file; a fresh run starts it again
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(resume.is_some())
        .write(true)
        .truncate(resume.is_none())
        .open(&job.log);
    let mut log = match log {
        Ok(f) => f,
        Err(e) => return failed(format!("opening {}: {e}", job.log.display())),
    };
    let (rrd, mcap) = match resume {
        Some((step, _)) => (resumed_file(job, step, "rrd"), resumed_file(job, step, "mcap")),
        None => (job.rrd.clone(), job.mcap.clone()),
    };
    let start = std::time::Instant::now();
    let mut cmd = Command::new(exe);
    cmd.arg("run").arg(&job.case_path);
    if resume.is_some() {
        cmd.arg("--resume").arg(&job.ckpt);
        let _ = writeln!(log, "--- sweep: resuming from {} ---", job.ckpt.display());
    }
    if let Some(every) = checkpoint_every {
        cmd.arg("--checkpoint").arg(&job.ckpt).arg("--checkpoint-every").arg(every.to_string());
    }
    cmd.arg("--save")
        .arg(&rrd)
        .arg("--mcap")
        .arg(&mcap)
        .arg("--plain")
        // the sweep decided this case must run (again): its old outputs are incomplete
        .arg("--force")
        .args(over.args())
        .env("RAYON_NUM_THREADS", threads.to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut child = match cmd.spawn() {
        Ok(c) => c,
        Err(e) => return failed(format!("starting {}: {e}", exe.display())),
    };
    let stdout = child.stdout.take();
    let mut last = String::new();
    let mut summary = String::new();
    std::thread::scope(|s| {
        // the summary goes to stdout, progress and errors to stderr
        let out = s.spawn(move || {
            let mut text = String::new();
            if let Some(o) = stdout {
                for line in BufReader::new(o).lines().map_while(std::result::Result::ok) {
                    text.push_str(&line);
                    text.push('\n');
                }
            }
            text
        });
        if let Some(err) = child.stderr.take() {
            for line in BufReader::new(err).lines().map_while(std::result::Result::ok) {
                let _ = writeln!(log, "{line}");
                if let Some((t, end)) = parse_progress(&line) {
                    report(t, end);
                }
                if !line.trim().is_empty() {
                    last = line;
                }
            }
        }
        summary = out.join().unwrap_or_default();
    });
    let _ = log.write_all(summary.as_bytes());
    let seconds = start.elapsed().as_secs_f64();
    if resume.is_none() {
        let _ = std::fs::remove_file(job.done.with_extension("wall"));
    }
    let total_seconds = add_wall(job, seconds);
    let resumed_at = resume.map(|(s, _)| s);
    let status = match child.wait() {
        Ok(st) => st,
        Err(e) => return failed(format!("waiting for the run: {e}")),
    };
    let outcome = match status.code() {
        Some(0) => {
            let stop = summary.lines().find_map(|l| l.strip_prefix("done: ")).unwrap_or("done").to_string();
            Outcome::Finished { seconds, stop, resumed_at }
        }
        // Error::Unstable: a diagnosed stop, final (module docs)
        Some(3) => {
            let diagnosis = last.trim().strip_prefix("error: ").unwrap_or(last.trim()).to_string();
            Outcome::Stopped { seconds, diagnosis, resumed_at }
        }
        // Ctrl-C or SIGTERM: the run wrote its checkpoint and closed its logs (cli)
        Some(130) => return Outcome::Interrupted { seconds, checkpoint: resume_point(job) },
        code => return Outcome::Failed { code, last_line: last, seconds },
    };
    // the resumed log covers the whole run: it becomes the case's log, and the logs of
    // earlier resumed parts (prefixes of it) go
    if resume.is_some() {
        if let Err(e) = std::fs::rename(&mcap, &job.mcap) {
            return failed(format!("renaming {} to {}: {e}", mcap.display(), job.mcap.display()));
        }
        let prefix = format!("{}.resume-", job.case.name);
        if let Some(entries) = job.mcap.parent().and_then(|d| std::fs::read_dir(d).ok()) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().to_string();
                if name.starts_with(&prefix) && name.ends_with(".mcap") {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }
    let line = outcome.outcome_line().unwrap_or_default();
    let parts = if resume.is_some() { " (all parts)" } else { "" };
    match std::fs::write(&job.done, format!("outcome: {line}\n{summary}sweep wall time {total_seconds:.1} s{parts}\n"))
    {
        Ok(()) => outcome,
        Err(e) => failed(format!("writing {}: {e}", job.done.display())),
    }
}

/// What a Slurm array task gets besides the cases: CPUs and time limit per task, and the
/// sweep's checkpoint interval and results folder.
pub struct SlurmOptions {
    pub cpus: usize,
    pub time: String,
    pub checkpoint_every: f64,
    pub results: Option<PathBuf>,
}

/// Write a Slurm job array for the sweep into `dir`: `cases.txt` (one case per line, absolute
/// paths), `sweep.slurm` (one array task per case) and a `logs/` folder. Memory per task from
/// the largest case's estimate (+50 %, at least 2 GiB). Each task is a sweep of its one case,
/// so a cluster run follows the same rules as a local one: a complete or stopped case is
/// skipped, an interrupted one (a task past its time limit) resumes from its checkpoint when
/// the array is submitted again.
pub fn emit_slurm(
    exe: &Path,
    dir: &Path,
    list: &[Job],
    out: &Path,
    over: &Overrides,
    o: &SlurmOptions,
) -> Result<PathBuf> {
    let SlurmOptions { cpus, time, checkpoint_every, results } = o;
    std::fs::create_dir_all(dir.join("logs")).map_err(|e| Error::io(dir, e))?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let abs = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let mut lines = String::new();
    let mut mem = 0usize;
    for j in list {
        lines.push_str(&abs(&j.case_path).display().to_string());
        lines.push('\n');
        mem = mem.max(j.case.resolve()?.memory_bytes);
    }
    let cases = dir.join("cases.txt");
    std::fs::write(&cases, lines).map_err(|e| Error::io(&cases, e))?;
    let mem_gib = ((mem as f64 * 1.5) / (1u64 << 30) as f64).ceil().max(2.0) as usize;
    let mut over_args = over.args();
    over_args.extend(["--checkpoint-every".to_string(), checkpoint_every.to_string()]);
    if let Some(r) = results {
        std::fs::create_dir_all(r).map_err(|e| Error::io(r, e))?;
        over_args.extend(["--results".to_string(), abs(r).display().to_string()]);
    }
    let over_args = over_args.join(" ");
    // the binary that writes the script runs it (a cluster node need not have `capsule-view` on
    // PATH); CAPSULE_VIEW overrides it at submission
    let exe = exe.canonicalize().unwrap_or_else(|_| exe.to_path_buf());
    let script = format!(
        r#"#!/bin/bash
# capsule-view sweep of {n} cases (written by `capsule-view sweep --emit-slurm`).
# Submit from any folder: sbatch {script_path}
#SBATCH --job-name=capsule-view
#SBATCH --array=1-{n}
#SBATCH --cpus-per-task={cpus}
#SBATCH --mem={mem_gib}G
#SBATCH --time={time}
#SBATCH --output={logs}/%A_%a.out
set -euo pipefail
CASE=$(sed -n "${{SLURM_ARRAY_TASK_ID}}p" {cases})
NAME=$(basename "$CASE" .toml)
OUT={out}
mkdir -p "$OUT"
export RAYON_NUM_THREADS=${{SLURM_CPUS_PER_TASK}}
# the binary that wrote this script; set CAPSULE_VIEW to use another
BIN=${{CAPSULE_VIEW:-{exe}}}
# a sweep of this one case: skipped when complete or stopped, resumed from its checkpoint
# when a previous task was cut short (submit the array again), run otherwise
"$BIN" sweep "$CASE" --out "$OUT" {over_args}
"#,
        n = list.len(),
        script_path = abs(dir).join("sweep.slurm").display(),
        logs = abs(&dir.join("logs")).display(),
        cases = abs(&cases).display(),
        out = abs(out).display(),
        exe = exe.display(),
    );
    let path = dir.join("sweep.slurm");
    std::fs::write(&path, script).map_err(|e| Error::io(&path, e))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_lines_parse() {
        assert_eq!(
            parse_progress("  step     145  t =    2.4810 / 30  dt = 1.708e-2  wall 10.1 s  eta 112.3 s"),
            Some((2.481, 30.0))
        );
        assert_eq!(parse_progress("capsule-view: case x — 10 fluid cells"), None);
    }
}
