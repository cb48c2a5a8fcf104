//! Batches of case variants, run as child processes by the sweep runner and read back: the
//! common part of `bench-stress` and `bench-accuracy`.
//!
//! A variant is a base case file (as a TOML table) with some fields replaced
//! ([`set`]); each is written to `DIR/cases/<name>.toml`, validated, and run as
//! `capsule-view run … --save DIR/<name>.rrd --mcap DIR/<name>.mcap` ([`crate::sweep`]): a
//! child that panics or dies cannot take the batch with it, its exit code and last line say
//! what happened, and the outputs are read back as a user would read them. Runs whose outputs
//! are complete or that stopped with a diagnosis (a `.done` marker with its outcome line and a
//! whole MCAP, or the `.stopped` marker of earlier versions) are not run again, so an
//! interrupted batch resumes.

use crate::error::{Error, Result};
use crate::log::{self as run_log, Log};
use crate::sweep::{self, number_after, stopped_diagnosis, Job, Outcome, Overrides};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// Replace (or create) the field at a dotted `path` ("numerics.cfl") of a case table.
pub fn set(doc: &mut toml::Table, path: &str, value: impl Into<toml::Value>) {
    let mut parts: Vec<&str> = path.split('.').collect();
    let last = parts.pop().unwrap_or(path);
    let mut t = doc;
    for p in parts {
        let entry = t.entry(p.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if !entry.is_table() {
            *entry = toml::Value::Table(toml::Table::new());
        }
        t = match entry {
            toml::Value::Table(t) => t,
            _ => return,
        };
    }
    t.insert(last.to_string(), value.into());
}

/// Remove the field at a dotted `path` (a missing one is fine).
pub fn remove(doc: &mut toml::Table, path: &str) {
    let mut parts: Vec<&str> = path.split('.').collect();
    let last = parts.pop().unwrap_or(path);
    let mut t = doc;
    for p in parts {
        match t.get_mut(p) {
            Some(toml::Value::Table(inner)) => t = inner,
            _ => return,
        }
    }
    t.remove(last);
}

/// Parse a case file's text into a table (the base of a batch).
pub fn load_table(path: &Path) -> Result<toml::Table> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    text.parse::<toml::Table>().map_err(|e| Error::Parse { path: path.display().to_string(), message: e.to_string() })
}

/// Write the variants to `dir/cases/<name>.toml` and plan their runs (outputs in `dir`); every
/// variant is validated before anything runs.
pub fn plan(dir: &Path, variants: &[(String, toml::Table)]) -> Result<Vec<Job>> {
    let cases = dir.join("cases");
    std::fs::create_dir_all(&cases).map_err(|e| Error::io(&cases, e))?;
    let mut paths = Vec::with_capacity(variants.len());
    for (name, doc) in variants {
        let mut doc = doc.clone();
        set(&mut doc, "name", name.clone());
        let text = toml::to_string(&doc).map_err(|e| Error::Record(format!("writing case {name}: {e}")))?;
        let p = cases.join(format!("{name}.toml"));
        std::fs::write(&p, text).map_err(|e| Error::io(&p, e))?;
        paths.push(p);
    }
    sweep::plan(&paths, dir, &Overrides::default())
}

/// What one run of a batch left behind.
#[derive(Debug)]
pub struct RunRecord {
    pub name: String,
    pub outcome: Outcome,
    /// Wall time of the child process (pre-relaxation included), s.
    pub wall_seconds: Option<f64>,
    /// The child's peak resident memory (its summary line), MB.
    pub peak_mb: Option<f64>,
    /// The child's summary of a finished run (its `.done` marker), else empty.
    pub summary: String,
    /// The error line of a failed run ("error: …"), else empty.
    pub error: String,
    /// The MCAP log read back, or why it could not be.
    pub log: std::result::Result<Log, String>,
    pub rrd: PathBuf,
    pub mcap: PathBuf,
}

impl RunRecord {
    /// Exit code of a run that did not finish (3: stopped with a diagnosis; None: finished,
    /// or killed by a signal).
    pub fn exit_code(&self) -> Option<i32> {
        match self.outcome {
            Outcome::Failed { code, .. } => code,
            Outcome::Stopped { .. } => Some(3),
            Outcome::Interrupted { .. } => Some(130),
            _ => None,
        }
    }

    /// The run did not finish: stopped with a diagnosis, interrupted, or failed.
    pub fn failed(&self) -> bool {
        !matches!(self.outcome, Outcome::Finished { .. } | Outcome::Skipped { .. })
    }
}

/// The marker of earlier versions for a run that stopped with a diagnosis (exit 3) and left a
/// whole MCAP (the sweep now records stops in `.done`): a stop is a result of a bench, not a
/// failure to redo. Holds the error line and the wall time.
fn stopped_marker(job: &Job) -> PathBuf {
    job.done.with_extension("stopped")
}

/// A previous stop of this job (its marker, with a whole MCAP): the outcome it had.
fn previous_stop(job: &Job) -> Option<Outcome> {
    let text = std::fs::read_to_string(stopped_marker(job)).ok()?;
    if !run_log::read(&job.mcap).is_ok_and(|l| !l.truncated) {
        return None;
    }
    let last_line = text.lines().next()?.to_string();
    let diagnosis = last_line.strip_prefix("error: ").unwrap_or(&last_line).to_string();
    Some(Outcome::Stopped { seconds: number_after(&text, "sweep wall time")?, diagnosis, resumed_at: None })
}

/// Run the planned jobs, at most `jobs` at a time, and read back what each left. Jobs that
/// finished before (`.done`) or stopped with a diagnosis before (`.stopped`) are not rerun.
pub fn run(jobs: &[Job], concurrent: usize) -> Result<Vec<RunRecord>> {
    let exe = std::env::current_exe().map_err(|e| Error::Record(format!("locating capsule-view: {e}")))?;
    let previous: Vec<Option<Outcome>> = jobs.iter().map(previous_stop).collect();
    let todo: Vec<Job> = jobs.iter().zip(&previous).filter(|(_, p)| p.is_none()).map(|(j, _)| j.clone()).collect();
    for j in &todo {
        let _ = std::fs::remove_file(stopped_marker(j));
    }
    let mut fresh =
        sweep::run(&exe, &todo, concurrent, &Overrides::default(), None, None, &AtomicBool::new(false))?.into_iter();
    let outcomes: Vec<(String, Outcome)> = jobs
        .iter()
        .zip(previous)
        .filter_map(|(j, p)| match p {
            Some(o) => Some((j.case.name.clone(), o)),
            None => fresh.next(),
        })
        .collect();
    let mut out = Vec::with_capacity(jobs.len());
    for (job, (name, outcome)) in jobs.iter().zip(outcomes) {
        let done = std::fs::read_to_string(&job.done).unwrap_or_default();
        let log_text = std::fs::read_to_string(&job.log).unwrap_or_default();
        // a stop recorded by an earlier sweep reads as the stop it was
        let outcome = match outcome {
            Outcome::Skipped { recorded, marker } => match stopped_diagnosis(&recorded) {
                Some(d) => Outcome::Stopped {
                    seconds: number_after(&done, "sweep wall time").unwrap_or(0.0),
                    diagnosis: d.to_string(),
                    resumed_at: None,
                },
                None => Outcome::Skipped { recorded, marker },
            },
            o => o,
        };
        let wall_seconds = match &outcome {
            Outcome::Finished { seconds, .. }
            | Outcome::Stopped { seconds, .. }
            | Outcome::Interrupted { seconds, .. }
            | Outcome::Failed { seconds, .. } => Some(*seconds),
            Outcome::NotStarted => None,
            Outcome::Skipped { .. } => number_after(&done, "sweep wall time"),
        };
        let error_line = |fallback: String| {
            log_text.lines().rev().find(|l| l.starts_with("error:")).map_or(fallback, str::to_string)
        };
        let error = match &outcome {
            Outcome::Failed { last_line, .. } => error_line(last_line.clone()),
            Outcome::Stopped { diagnosis, .. } => error_line(format!("error: {diagnosis}")),
            Outcome::Interrupted { .. } | Outcome::NotStarted => outcome.describe(),
            _ => String::new(),
        };
        let log = run_log::read(&job.mcap).map_err(|e| e.to_string());
        out.push(RunRecord {
            name,
            wall_seconds,
            peak_mb: number_after(&log_text, "peak memory").or_else(|| number_after(&done, "peak memory")),
            error,
            summary: done,
            log,
            rrd: job.rrd.clone(),
            mcap: job.mcap.clone(),
            outcome,
        });
    }
    Ok(out)
}

/// Markdown table from a header and rows.
pub fn markdown(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut s = format!("| {} |\n|{}\n", header.join(" | "), "---|".repeat(header.len()));
    for r in rows {
        s.push_str(&format!("| {} |\n", r.join(" | ")));
    }
    s
}

/// CSV from a header and rows (fields with commas or quotes are quoted).
pub fn csv(header: &[&str], rows: &[Vec<String>]) -> String {
    let field = |f: &str| {
        if f.contains([',', '"', '\n']) {
            format!("\"{}\"", f.replace('"', "\"\""))
        } else {
            f.to_string()
        }
    };
    let mut s = header.iter().map(|h| field(h)).collect::<Vec<_>>().join(",") + "\n";
    for r in rows {
        s.push_str(&(r.iter().map(|f| field(f)).collect::<Vec<_>>().join(",") + "\n"));
    }
    s
}

/// Write `text` to `dir/name`.
pub fn write(dir: &Path, name: &str, text: &str) -> Result<PathBuf> {
    let p = dir.join(name);
    std::fs::write(&p, text).map_err(|e| Error::io(&p, e))?;
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_and_remove_dotted_fields() {
        let mut t: toml::Table = "[physics]\nre = 50.0\n".parse().unwrap();
        set(&mut t, "physics.re", 0.01);
        set(&mut t, "numerics.membrane_cfl", toml::Value::Array(vec![2.0.into(), 2.0.into()]));
        set(&mut t, "name", "x");
        assert_eq!(t["physics"]["re"].as_float(), Some(0.01));
        assert_eq!(t["numerics"]["membrane_cfl"].as_array().map(|a| a.len()), Some(2));
        remove(&mut t, "physics.re");
        remove(&mut t, "release.count");
        assert!(t["physics"].get("re").is_none());
        assert_eq!(number_after("  peak memory           123 MB\n", "peak memory"), Some(123.0));
        assert!(csv(&["a", "b"], &[vec!["1,2".into(), "x".into()]]).contains("\"1,2\",x"));
    }
}
