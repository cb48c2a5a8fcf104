//! Read an MCAP scalar log (format: [`crate::log::format`]) back into series.

use crate::error::{Error, Result};
use crate::log::format::{decode_f64ma, for_each_message, mcap_err};
use crate::log::{meta, names};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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

/// The note a reader prints for a log cut short, if it was.
pub fn cut_short_note(path: &Path, log: &Log) -> Option<String> {
    log.truncated.then(|| {
        format!(
            "note: {}: the log was cut short (a run still writing, or killed): read up to its last whole record",
            path.display()
        )
    })
}

/// The logs of a command that reads capsules (`report`, `steady`): each read ([`read`]) and
/// holding at least one capsule's series, else an [`Error::Log`] naming it.
pub fn read_capsule_logs(paths: &[PathBuf]) -> Result<Vec<(PathBuf, Log)>> {
    paths
        .iter()
        .map(|p| {
            let log = read(p)?;
            if log.capsule_ids().is_empty() {
                return Err(Error::log(
                    p,
                    format!(
                        "no capsule series in this log (capsule/<id>/{}): a run without capsules",
                        names::capsule::SPEED
                    ),
                ));
            }
            Ok((p.clone(), log))
        })
        .collect()
}

/// The series `names` of the log at `path` side by side, tab-separated, every `every`-th row: a
/// header `t name…`, then one row per step that any of them has (capsules come and go), "-"
/// where a series has no sample. A name the log lacks is an [`Error::Log`].
pub fn series_table(path: &Path, log: &Log, names: &[String], every: usize) -> Result<Vec<String>> {
    let cols = names
        .iter()
        .map(|n| {
            log.series.get(n).ok_or_else(|| {
                Error::log(
                    path,
                    format!("no series {n:?} in this log (list them: capsule-view series {})", path.display()),
                )
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let mut rows: BTreeMap<u32, (f64, Vec<Option<f64>>)> = BTreeMap::new();
    for (k, c) in cols.iter().enumerate() {
        for i in 0..c.v.len() {
            let r = rows.entry(c.step[i]).or_insert_with(|| (c.t[i], vec![None; cols.len()]));
            r.1[k] = Some(c.v[i]);
        }
    }
    let mut out = vec![format!("t\t{}", names.join("\t"))];
    for (t, vals) in rows.values().step_by(every.max(1)) {
        let row: Vec<String> = vals.iter().map(|v| v.map_or_else(|| "-".to_string(), |v| format!("{v:.6e}"))).collect();
        out.push(format!("{t:.6}\t{}", row.join("\t")));
    }
    Ok(out)
}

/// Read the whole log. Works on files without a summary (a run that was cut short) too, since
/// it streams the records linearly, and then reads up to the last whole record ([`Log::truncated`]).
/// A file that is not an MCAP file, a damaged one, or an MCAP file without this tool's metadata
/// record is an [`Error::Log`] naming the file and the reason.
pub fn read(path: impl AsRef<Path>) -> Result<Log> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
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
    let mut ours = false;
    let records = if bytes.len() < mcap::MAGIC.len() {
        None
    } else {
        Some(mcap::read::LinearReader::new(&bytes).map_err(|e| mcap_err(path, e))?)
    };
    for rec in records.into_iter().flatten() {
        // the reader keeps yielding the same error on a truncated file: stop at the first one
        let Ok(rec) = rec else { break };
        if let mcap::records::Record::Metadata(md) = rec {
            match md.name.as_str() {
                meta::RUN_RECORD => {
                    ours = true;
                    log.metadata.extend(md.metadata)
                }
                meta::PROFILE_RECORD => log.profile.extend(md.metadata),
                _ => {}
            }
        }
    }
    match (ours, truncated) {
        (true, _) => Ok(log),
        (false, true) => Err(Error::log(path, "cut short before its `capsule-view` metadata record: nothing to read")),
        (false, false) => {
            Err(Error::log(path, "an MCAP file without the `capsule-view` metadata record: not a run log of this tool"))
        }
    }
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
        // every cut: each reads up to its last whole record, or (before the end of the metadata
        // record, the first ≈ 300 bytes) says that it was cut short; none is mistaken for another file
        let mut readable = false;
        let mut n_before = 0;
        let len = bytes.len();
        // every byte of the head and the tail, every 37th between (each cut is a full parse)
        let cuts = (1..600).chain((600..len - 600).step_by(37)).chain(len - 600..len);
        for cut in cuts {
            let p = dir.join("cut.mcap");
            std::fs::write(&p, &bytes[..cut]).unwrap();
            let log = match read(&p) {
                Ok(log) => log,
                Err(Error::Log { reason, .. }) if !readable && reason.contains("cut short") => continue,
                Err(e) => panic!("cut at {cut} of {}: {e}", bytes.len()),
            };
            readable = true;
            let n = log.series.get("a/x").map_or(0, |s| s.v.len());
            assert!(log.truncated, "cut at {cut}");
            // a later cut keeps at least what an earlier one had; one in the summary loses nothing
            assert!(n >= n_before, "cut at {cut}: {n} < {n_before}");
            n_before = n;
            if let Some(s) = log.series.get("a/x") {
                assert!(s.v.iter().enumerate().all(|(i, v)| *v == i as f64), "values in order up to the cut");
            }
        }
        assert_eq!(n_before, 3000, "a cut in the summary section loses no messages");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// Not a log: an empty file, garbage, an MCAP file of another tool, a damaged one — each an
    /// [`Error::Log`] that names the file and the reason.
    #[test]
    fn files_that_are_not_run_logs_say_why() {
        let dir = std::env::temp_dir().join(format!("cv_notlog_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let reason = |name: &str, bytes: &[u8]| {
            let p = dir.join(name);
            std::fs::write(&p, bytes).unwrap();
            match read(&p) {
                Err(Error::Log { path, reason }) => {
                    assert!(path.ends_with(name), "{path}");
                    reason
                }
                other => panic!("{name}: {other:?}"),
            }
        };
        assert!(reason("empty.mcap", b"").contains("empty file"));
        assert!(reason("bad.mcap", b"this is not an MCAP file at all").contains("not an MCAP file"));
        // another tool's MCAP: a valid file without the capsule-view record
        let mut buf = std::io::Cursor::new(Vec::new());
        {
            let mut w = mcap::Writer::new(&mut buf).unwrap();
            let ch = w.add_channel(0, "/chatter", "json", &BTreeMap::new()).unwrap();
            let h = mcap::records::MessageHeader { channel_id: ch, sequence: 0, log_time: 0, publish_time: 0 };
            w.write_to_known_channel(&h, b"{}").unwrap();
            w.finish().unwrap();
        }
        assert!(reason("other.mcap", buf.get_ref()).contains("not a run log of this tool"));
        // the magic, then a header record whose content cannot be parsed (its profile string
        // claims more bytes than the record holds)
        let mut damaged = mcap::MAGIC.to_vec();
        damaged.push(0x01);
        damaged.extend_from_slice(&8u64.to_le_bytes());
        damaged.extend_from_slice(&[0xff; 8]);
        damaged.extend_from_slice(&[0x00; 64]);
        let r = reason("damaged.mcap", &damaged);
        assert!(r.contains("damaged MCAP file"), "{r}");
        // the magic, then bytes that read as a record longer than the file: a log cut short
        let mut cut = mcap::MAGIC.to_vec();
        cut.extend_from_slice(&[0x77; 64]);
        assert!(reason("cut.mcap", &cut).contains("cut short"));
        // a missing file is an I/O error whose cause prints once in the chain
        let e = read(dir.join("missing.mcap")).unwrap_err();
        let chain = format!("{:#}", anyhow::Error::from(e));
        assert_eq!(chain.matches("os error 2").count(), 1, "{chain}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
