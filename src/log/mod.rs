//! The run log: the MCAP file of a run's scalar series and its metadata, in one home.
//!
//! * [`format`] — the bytes: one `Float64MultiArray` channel per series, the metadata record, the
//!   tolerant stream reader (a log cut short reads to its last whole chunk).
//! * [`names`] — every series and topic name, with the helpers that writers and readers share.
//! * [`meta`] — the metadata record's keys as types, written and read through the same functions.
//! * [`writer`] — [`McapSink`], the writer.
//! * [`reader`] — [`read`] a log back into [`Series`] and [`Log`].
//!
//! To add a scalar series: its row in the table of [`names`] (name, unit, meaning), its value in
//! `crate::record::values` in the same order, and its line in docs/recording.md (the test
//! `mcap_log_is_valid_and_documented` checks the doc against the log).

pub mod format;
pub mod meta;
pub mod names;
pub mod reader;
pub mod writer;

pub use reader::{read, Log, Series};
pub use writer::McapSink;
