//! Sweeps: many cases on this machine with a bounded number of concurrent runs, or a Slurm job
//! array for a cluster.
//!
//! Each case runs as a child process `capsule-view run CASE --save OUT/<name>.rrd --plain`
//! (plus the resolution overrides), its output in `OUT/<name>.log`; on success the child's
//! summary is copied to `OUT/<name>.done`. A case is **complete** — and skipped by a later
//! sweep — when its `.done` marker exists and its MCAP log reads back whole (not truncated);
//! a run that failed or was cut short is run again. Each child gets `RAYON_NUM_THREADS =
//! max(1, cores / jobs)` so that concurrent runs do not oversubscribe the cores.

use crate::analysis::replay;
use crate::case::Case;
use crate::error::{Error, Result};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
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
}

/// The command-line overrides of a case (`check`, `run`, `sweep`), handed to every run of a
/// sweep as the same flags.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct Overrides {
    /// Override numerics.cells_per_diameter (4, 8, 12, 16, 24, 32, 48, 64, 96, 128).
    #[arg(long)]
    pub cells_per_diameter: Option<u32>,
    /// Override capsule.mesh_level (2..=5: 162, 642, 2562, 10242 nodes).
    #[arg(long)]
    pub mesh_level: Option<usize>,
    /// Override capsule.force_area: "reference" (consistent forces) or "current" (the study's
    /// code: forces weighted by the current triangle area).
    #[arg(long, value_parser = ["reference", "current"])]
    pub force_area: Option<String>,
    /// Switch geometry.mirror_z on: solve the half z > 0 with a mirror plane at z = 0.
    #[arg(long)]
    pub mirror_z: bool,
    /// Override output.scalars_every (steps between scalar samples, ≥ 1).
    #[arg(long)]
    pub scalars_every: Option<u64>,
    /// Override output.slice_interval (a/U0 between mid-plane slices; 0 = none).
    #[arg(long)]
    pub slice_interval: Option<f64>,
    /// Override output.mesh_interval (a/U0 between membrane mesh frames; 0 = none).
    #[arg(long)]
    pub mesh_interval: Option<f64>,
}

impl Overrides {
    /// The case with these overrides applied (each revalidates it).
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
        a
    }
}

/// Validate every case (with the overrides) before anything runs; outputs under `out`.
pub fn plan(cases: &[PathBuf], out: &Path, over: &Overrides) -> Result<Vec<Job>> {
    let mut jobs: Vec<Job> = Vec::new();
    for p in cases {
        let case = over.apply(Case::load(p)?)?;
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
            case,
        });
    }
    Ok(jobs)
}

/// Whether a job's outputs are complete (module docs).
pub fn is_complete(job: &Job) -> bool {
    job.done.is_file() && replay::read(&job.mcap).is_ok_and(|l| !l.truncated)
}

/// Outcome of one job.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    Skipped,
    Finished { seconds: f64 },
    Failed { code: Option<i32>, last_line: String, seconds: f64 },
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

/// Run the jobs, at most `jobs` at a time, with one progress bar per running case and an
/// overall bar. `exe` is the capsule-view executable.
pub fn run(exe: &Path, list: &[Job], jobs: usize, over: &Overrides) -> Result<Vec<(String, Outcome)>> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = (cores / jobs.max(1)).max(1);
    let multi = indicatif::MultiProgress::new();
    let total = multi.add(indicatif::ProgressBar::new(list.len() as u64));
    let style = |t: &str| {
        indicatif::ProgressStyle::with_template(t).unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
    };
    total.set_style(style("sweep {bar:30} {pos}/{len} cases [{elapsed_precise}] {msg}"));
    let queue: Arc<Mutex<std::collections::VecDeque<usize>>> = Arc::new(Mutex::new((0..list.len()).collect()));
    let results: Arc<Mutex<Vec<Option<Outcome>>>> = Arc::new(Mutex::new(vec![None; list.len()]));
    std::thread::scope(|s| {
        for _ in 0..jobs.max(1) {
            let (queue, results, multi, total) = (queue.clone(), results.clone(), &multi, &total);
            s.spawn(move || loop {
                let Some(i) = queue.lock().ok().and_then(|mut q| q.pop_front()) else { return };
                let job = &list[i];
                let outcome = if is_complete(job) {
                    Outcome::Skipped
                } else {
                    let bar = multi.add(indicatif::ProgressBar::new(1000));
                    bar.set_style(style("  {prefix:40} {bar:30} {msg}"));
                    bar.set_prefix(job.case.name.clone());
                    let o = run_one(exe, job, over, threads, &bar);
                    bar.finish_and_clear();
                    multi.remove(&bar);
                    o
                };
                total.inc(1);
                if let Ok(mut r) = results.lock() {
                    r[i] = Some(outcome);
                }
            });
        }
    });
    total.finish();
    let results = results.lock().map_err(|_| Error::Record("sweep: a worker panicked".into()))?.clone();
    Ok(list.iter().zip(results).map(|(j, o)| (j.case.name.clone(), o.unwrap_or(Outcome::Skipped))).collect())
}

fn run_one(exe: &Path, job: &Job, over: &Overrides, threads: usize, bar: &indicatif::ProgressBar) -> Outcome {
    let failed = |msg: String| Outcome::Failed { code: None, last_line: msg, seconds: 0.0 };
    if let Some(dir) = job.rrd.parent() {
        if let Err(e) = std::fs::create_dir_all(dir) {
            return failed(format!("creating {}: {e}", dir.display()));
        }
    }
    let _ = std::fs::remove_file(&job.done);
    let mut log = match std::fs::File::create(&job.log) {
        Ok(f) => f,
        Err(e) => return failed(format!("creating {}: {e}", job.log.display())),
    };
    let start = std::time::Instant::now();
    let mut cmd = Command::new(exe);
    cmd.arg("run")
        .arg(&job.case_path)
        .arg("--save")
        .arg(&job.rrd)
        .arg("--mcap")
        .arg(&job.mcap)
        .arg("--plain")
        // the sweep decided this case must run again: its old outputs are incomplete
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
                    bar.set_position((1000.0 * t / end.max(1e-12)).min(1000.0) as u64);
                    bar.set_message(format!("t = {t:.2} / {end}"));
                }
                if !line.trim().is_empty() {
                    last = line;
                }
            }
        }
        summary = out.join().unwrap_or_default();
    });
    let _ = log.write_all(summary.as_bytes());
    match child.wait() {
        Ok(st) if st.success() => {
            let seconds = start.elapsed().as_secs_f64();
            match std::fs::write(&job.done, format!("{summary}sweep wall time {seconds:.1} s\n")) {
                Ok(()) => Outcome::Finished { seconds },
                Err(e) => failed(format!("writing {}: {e}", job.done.display())),
            }
        }
        Ok(st) => Outcome::Failed { code: st.code(), last_line: last, seconds: start.elapsed().as_secs_f64() },
        Err(e) => failed(format!("waiting for the run: {e}")),
    }
}

/// Write a Slurm job array for the sweep into `dir`: `cases.txt` (one case per line, absolute
/// paths), `sweep.slurm` (one array task per case) and a `logs/` folder. Memory per task from
/// the largest case's estimate (+50 %, at least 2 GiB).
pub fn emit_slurm(
    exe: &Path,
    dir: &Path,
    list: &[Job],
    out: &Path,
    over: &Overrides,
    cpus: usize,
    time: &str,
) -> Result<PathBuf> {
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
    let over_args = over.args().join(" ");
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
# skip a case whose outputs are complete (same rule as the local sweep)
if [ -f "$OUT/$NAME.done" ]; then echo "complete: $NAME"; exit 0; fi
"$BIN" run "$CASE" --save "$OUT/$NAME.rrd" --mcap "$OUT/$NAME.mcap" --plain {over_args} > "$OUT/$NAME.summary"
mv "$OUT/$NAME.summary" "$OUT/$NAME.done"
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
