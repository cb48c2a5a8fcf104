//! The scalar log's MCAP format, shared by its writer ([`crate::log::writer`]) and its
//! readers ([`crate::log::reader`], resume, the sweep's compact logs).
//!
//! One channel per series, topic `/<series name>`, schema `std_msgs/msg/Float64MultiArray`
//! (schema encoding `ros2msg`, message encoding `cdr`, XCDR1 little-endian, empty layout, one
//! value): the stock Rerun viewer plots these as time series on opening the file, Foxglove and
//! the Python `mcap` + `mcap-ros2-support` readers decode them. Message `log_time` =
//! `publish_time` = simulated time in nanoseconds of a/U0 (so t = 1 a/U0 shows as 1 s),
//! `sequence` = step. A metadata record `capsule-view` holds the case and its parameters.

use crate::error::{Error, Result};
use std::path::Path;

/// The ROS 2 message definition of `std_msgs/msg/Float64MultiArray` with its dependencies.
pub const F64MA_SCHEMA: &str = "MultiArrayLayout layout\nfloat64[] data\n================================================================================\nMSG: std_msgs/MultiArrayLayout\nMultiArrayDimension[] dim\nuint32 data_offset\n================================================================================\nMSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride\n";
pub const F64MA_NAME: &str = "std_msgs/msg/Float64MultiArray";

/// CDR (XCDR1 LE) encoding of a Float64MultiArray with an empty layout.
pub fn encode_f64ma(values: &[f64], out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]); // encapsulation: CDR_LE
    out.extend_from_slice(&0u32.to_le_bytes()); // layout.dim: length 0
    out.extend_from_slice(&0u32.to_le_bytes()); // layout.data_offset
    out.extend_from_slice(&(values.len() as u32).to_le_bytes()); // data: length
    out.extend_from_slice(&[0u8; 4]); // align the doubles to 8 (from the payload start)
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// Decode what [`encode_f64ma`] writes (also any empty-layout Float64MultiArray).
pub fn decode_f64ma(buf: &[u8]) -> Option<Vec<f64>> {
    let p = buf.get(4..)?;
    let rd = |o: usize| -> Option<usize> { Some(u32::from_le_bytes(p.get(o..o + 4)?.try_into().ok()?) as usize) };
    if rd(0)? != 0 {
        return None;
    }
    let n = rd(8)?;
    let data = p.get(16..16 + 8 * n)?;
    Some(data.chunks_exact(8).filter_map(|c| c.try_into().ok().map(f64::from_le_bytes)).collect())
}

/// One message of a log as stored (copied verbatim into a resumed run's log).
#[derive(Clone, Debug, PartialEq)]
pub struct RawMessage {
    pub topic: String,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

/// The capsule-view messages of the log at `path` whose step (sequence) is at most `last_step`,
/// in file order; reads a log cut short by a hard kill up to its last whole chunk.
pub fn read_prefix(path: &Path, last_step: u64) -> Result<Vec<RawMessage>> {
    read_messages(path, |_, step| step <= last_step)
}

/// The capsule-view messages of the log at `path` that `keep(topic, step)` accepts, in file
/// order (a log cut short: up to its last whole chunk).
pub fn read_messages(path: &Path, keep: impl Fn(&str, u64) -> bool) -> Result<Vec<RawMessage>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let mut out = Vec::new();
    for_each_message(&bytes, path, |m| {
        if keep(m.channel.topic.trim_start_matches('/'), u64::from(m.sequence)) {
            out.push(RawMessage {
                topic: m.channel.topic.clone(),
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
                data: m.data.to_vec(),
            });
        }
        Ok(())
    })?;
    Ok(out)
}

/// Hand every capsule-view message ([`F64MA_NAME`] schema, CDR) of a log's bytes to `f`, in
/// file order; stops at a record cut short (a writer killed mid-run) and returns whether it
/// did. Works on logs without a summary, since it streams the records linearly. A file that
/// does not start as an MCAP file, or whose records are damaged rather than cut short, is an
/// [`Error::Log`] naming the file and the reason.
pub fn for_each_message(
    bytes: &[u8],
    path: &Path,
    mut f: impl FnMut(&mcap::Message<'_>) -> Result<()>,
) -> Result<bool> {
    check_start(bytes, path)?;
    if bytes.len() < mcap::MAGIC.len() {
        // killed within its first bytes: nothing to read
        return Ok(true);
    }
    for m in mcap::MessageStream::new(bytes).map_err(|e| damaged(path, e))? {
        let m = match m {
            Ok(m) => m,
            Err(e) if is_truncation(&e) => return Ok(true),
            Err(e) => return Err(damaged(path, e)),
        };
        let ours = m.channel.schema.as_ref().is_some_and(|s| s.name == F64MA_NAME);
        if ours && m.channel.message_encoding == "cdr" {
            f(&m)?;
        }
    }
    Ok(false)
}

/// Whether an MCAP read error means the file ends early rather than bad content: a writer killed
/// mid-record (end of file), within the closing magic (the opening magic is checked before,
/// [`check_start`], so a bad magic here is the end one), or inside the chunk it was streaming (the
/// writer patches a chunk's lengths when it closes it, so a killed one leaves a chunk that "ends
/// in the middle of a record": seen in `hard_kill_leaves_readable_recordings`).
pub fn is_truncation(e: &mcap::McapError) -> bool {
    matches!(e, mcap::McapError::UnexpectedEof | mcap::McapError::UnexpectedEoc | mcap::McapError::BadMagic)
}

/// The error of a file that is not an MCAP file: empty, or not starting with the MCAP magic
/// (a file cut within the magic itself passes: it is a log cut short).
pub fn check_start(bytes: &[u8], path: &Path) -> Result<()> {
    let n = bytes.len().min(mcap::MAGIC.len());
    if bytes.is_empty() {
        Err(Error::log(path, "an empty file, not an MCAP log (a run killed before its first write?)"))
    } else if bytes[..n] != mcap::MAGIC[..n] {
        Err(Error::log(path, "not an MCAP file (it does not start with the MCAP magic bytes)"))
    } else {
        Ok(())
    }
}

/// A log whose records are damaged (not merely cut short).
fn damaged(path: &Path, e: mcap::McapError) -> Error {
    Error::log(path, format!("a damaged MCAP file: {}", with_causes(&e)))
}

/// The error with its causes (mcap's I/O errors keep the OS reason, e.g. a full disk, as their
/// source).
pub(crate) fn mcap_err(path: &Path, e: mcap::McapError) -> Error {
    Error::Mcap(format!("{}: {}", path.display(), with_causes(&e)))
}

/// An error's message followed by those of its causes, `: `-separated.
fn with_causes(e: &mcap::McapError) -> String {
    let mut msg = e.to_string();
    let mut cause = std::error::Error::source(e);
    while let Some(c) = cause {
        msg.push_str(&format!(": {c}"));
        cause = c.source();
    }
    msg
}
