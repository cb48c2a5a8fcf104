//! Read an MCAP scalar log (format: [`crate::log::format`]) back into series.

use crate::error::{Error, Result};
use crate::log::format::{decode_f64ma, for_each_message};
use crate::log::{meta, names};
use std::collections::BTreeMap;
use std::path::Path;

/// One scalar series: simulated times, steps and values, in log order.
#[derive(Clone, Debug, Default)]
pub struct Series {
    pub t: Vec<f64>,
    pub step: Vec<u32>,
    pub v: Vec<f64>,
}

impl Series {
    pub fn last(&self) -> Option<f64> {
        self.v.last().copied()
    }
}

/// A replayed log: series by name (topic without the leading '/') and the metadata.
#[derive(Clone, Debug, Default)]
pub struct Log {
    pub series: BTreeMap<String, Series>,
    pub metadata: BTreeMap<String, String>,
    /// The run's wall time by stage (metadata record `capsule-view profile`, written at the end
    /// of a run: `<stage>_seconds`, `steps`); empty for a log cut short.
    pub profile: BTreeMap<String, String>,
    /// Messages of more or fewer than one value (outlines): topic → (time, values), in order.
    pub arrays: BTreeMap<String, Vec<(f64, Vec<f64>)>>,
    /// The file ended inside a record (a run still writing, or cut short): the series hold
    /// everything before that point.
    pub truncated: bool,
}

impl Log {
    pub fn get(&self, name: &str) -> Result<&Series> {
        self.series.get(name).ok_or_else(|| Error::Mcap(format!("series {name:?} not in the log")))
    }

    /// Series `capsule/<id>/<suffix>` ([`names::capsule`] holds the suffixes).
    pub fn capsule(&self, id: usize, suffix: &str) -> Result<&Series> {
        self.get(&names::capsule_series(id, suffix))
    }

    /// Ids of the capsules in the log (those with a speed series), ascending.
    pub fn capsule_ids(&self) -> Vec<usize> {
        let mut ids: Vec<usize> = self
            .series
            .keys()
            .filter_map(|k| names::parse_capsule(k).and_then(|(id, q)| (q == names::capsule::SPEED).then_some(id)))
            .collect();
        ids.sort_unstable();
        ids
    }
}

/// Read the whole log. Works on files without a summary (a run that was cut short) too, since
/// it streams the records linearly.
pub fn read(path: impl AsRef<Path>) -> Result<Log> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let err = |e: mcap::McapError| Error::Mcap(format!("{}: {e}", path.display()));
    let mut log = Log::default();
    // a partial record at the end: keep what came before it
    let truncated = for_each_message(&bytes, path, |m| {
        let Some(vals) = decode_f64ma(&m.data) else {
            return Err(Error::Mcap(format!("{}: undecodable message on {}", path.display(), m.channel.topic)));
        };
        let name = m.channel.topic.trim_start_matches('/').to_string();
        if vals.len() != 1 {
            log.arrays.entry(name).or_default().push((m.log_time as f64 * 1e-9, vals));
            return Ok(());
        }
        let s = log.series.entry(name).or_default();
        s.t.push(m.log_time as f64 * 1e-9);
        s.step.push(m.sequence);
        s.v.push(vals.first().copied().unwrap_or(f64::NAN));
        Ok(())
    })?;
    log.truncated = truncated;
    for rec in mcap::read::LinearReader::new(&bytes).map_err(err)? {
        // the reader keeps yielding the same error on a truncated file: stop at the first one
        let Ok(rec) = rec else { break };
        if let mcap::records::Record::Metadata(md) = rec {
            match md.name.as_str() {
                meta::RUN_RECORD => log.metadata.extend(md.metadata),
                meta::PROFILE_RECORD => log.profile.extend(md.metadata),
                _ => {}
            }
        }
    }
    Ok(log)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::McapSink;

    /// A log cut anywhere (a run still writing, or killed) reads back up to the cut, flagged as
    /// truncated, and never hangs.
    #[test]
    fn truncated_logs_read_up_to_the_cut() {
        let dir = std::env::temp_dir().join(format!("cv_replay_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let full = dir.join("full.mcap");
        let mut m = McapSink::create(&full, BTreeMap::new()).unwrap();
        for k in 0..3000u64 {
            m.write("a/x", k, k as f64 * 0.01, k as f64).unwrap();
            if k % 1000 == 999 {
                m.flush().unwrap();
            }
        }
        m.finish().unwrap();
        let bytes = std::fs::read(&full).unwrap();
        let whole = read(&full).unwrap();
        assert!(!whole.truncated);
        assert_eq!(whole.get("a/x").unwrap().v.len(), 3000);
        for cut in [bytes.len() / 3, bytes.len() / 2, bytes.len() - 40] {
            let p = dir.join(format!("cut{cut}.mcap"));
            std::fs::write(&p, &bytes[..cut]).unwrap();
            let log = read(&p).unwrap();
            let n = log.series.get("a/x").map_or(0, |s| s.v.len());
            assert!(log.truncated, "cut at {cut}");
            // a cut in the summary section (the last case) loses no messages
            assert!(n < 3000 || cut + 100 > bytes.len(), "cut at {cut}: {n}");
            if let Some(s) = log.series.get("a/x") {
                assert!(s.v.iter().enumerate().all(|(i, v)| *v == i as f64), "values in order up to the cut");
            }
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}
