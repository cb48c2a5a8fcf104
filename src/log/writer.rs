//! Writer of the MCAP scalar log (the format: [`crate::log::format`]).

use crate::error::{Error, Result};
use crate::log::format::{encode_f64ma, mcap_err, RawMessage, F64MA_NAME, F64MA_SCHEMA};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Writer of the scalar log.
pub struct McapSink {
    path: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    schema: u16,
    channels: BTreeMap<String, u16>,
    buf: Vec<u8>,
}

impl McapSink {
    pub fn create(path: impl AsRef<Path>, metadata: BTreeMap<String, String>) -> Result<McapSink> {
        let path = path.as_ref().to_path_buf();
        let file = File::create(&path).map_err(|e| Error::io(&path, e))?;
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0) // deterministic, no worker threads
            .profile("")
            .create(BufWriter::new(file))
            .map_err(|e| mcap_err(&path, e))?;
        let schema =
            writer.add_schema(F64MA_NAME, "ros2msg", F64MA_SCHEMA.as_bytes()).map_err(|e| mcap_err(&path, e))?;
        writer
            .write_metadata(&mcap::records::Metadata { name: super::meta::RUN_RECORD.into(), metadata })
            .map_err(|e| mcap_err(&path, e))?;
        Ok(McapSink { path, writer: Some(writer), schema, channels: BTreeMap::new(), buf: Vec::with_capacity(32) })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Write one value of series `name` at simulated time `t`.
    pub fn write(&mut self, name: &str, step: u64, t: f64, value: f64) -> Result<()> {
        self.write_values(name, step, t, &[value])
    }

    /// Write a message of several values (e.g. an outline) on topic `name` at time `t`.
    pub fn write_values(&mut self, name: &str, step: u64, t: f64, values: &[f64]) -> Result<()> {
        encode_f64ma(values, &mut self.buf);
        let ns = (t * 1e9).round().max(0.0) as u64;
        let header = |channel_id| mcap::records::MessageHeader {
            channel_id,
            sequence: step as u32,
            log_time: ns,
            publish_time: ns,
        };
        let buf = std::mem::take(&mut self.buf);
        let r = self.write_message(name, header, &buf);
        self.buf = buf;
        r
    }

    /// Write one message on topic `/name` (the channel is added on first use).
    fn write_message(
        &mut self,
        name: &str,
        header: impl Fn(u16) -> mcap::records::MessageHeader,
        data: &[u8],
    ) -> Result<()> {
        let Some(w) = self.writer.as_mut() else { return Ok(()) };
        let path = &self.path;
        let id = match self.channels.get(name) {
            Some(&id) => id,
            None => {
                let topic = format!("/{name}");
                let id = w.add_channel(self.schema, &topic, "cdr", &BTreeMap::new()).map_err(|e| mcap_err(path, e))?;
                self.channels.insert(name.to_string(), id);
                id
            }
        };
        w.write_to_known_channel(&header(id), data).map_err(|e| mcap_err(path, e))
    }

    /// Copy messages of another log verbatim (same topics, steps, times and payloads).
    pub fn write_raw(&mut self, msgs: &[RawMessage]) -> Result<()> {
        for m in msgs {
            let header = |channel_id| mcap::records::MessageHeader {
                channel_id,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
            };
            self.write_message(m.topic.trim_start_matches('/'), header, &m.data)?;
        }
        Ok(())
    }

    /// Flush buffered chunks to the file (readable by a linear reader up to here).
    pub fn flush(&mut self) -> Result<()> {
        if let Some(w) = self.writer.as_mut() {
            w.flush().map_err(|e| mcap_err(&self.path, e))?;
        }
        Ok(())
    }

    /// Write the summary and footer.
    /// Write a metadata record (e.g. the run's stage profile at the end).
    pub fn metadata(&mut self, name: &str, metadata: BTreeMap<String, String>) -> Result<()> {
        let Some(w) = self.writer.as_mut() else { return Ok(()) };
        w.write_metadata(&mcap::records::Metadata { name: name.into(), metadata }).map_err(|e| mcap_err(&self.path, e))
    }

    pub fn finish(&mut self) -> Result<()> {
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(|e| mcap_err(&self.path, e))?;
        }
        Ok(())
    }
}
