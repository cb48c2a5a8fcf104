//! Library error type.

use thiserror::Error;

/// Everything that can go wrong in the library, with enough context to act on.
#[derive(Debug, Error)]
pub enum Error {
    /// An invalid case file: names the field, the value and what is allowed.
    #[error("invalid case: {field} = {value}: {allowed}")]
    Case { field: String, value: String, allowed: String },
    /// The case file could not be parsed (syntax, unknown field, wrong type).
    #[error("cannot parse case file {path}: {message}")]
    Parse { path: String, message: String },
    #[error("geometry: {0}")]
    Geometry(String),
    /// The run went unstable; says where and which limit.
    #[error("run stopped at step {step} (t = {time:.6}): {message}")]
    Unstable { step: u64, time: f64, message: String },
    /// A capsule's health check or force failed (which capsule, node or triangle, which limit);
    /// the time loop places it in time ([`Error::at`]).
    #[error("{0}")]
    Membrane(String),
    #[error("recording: {0}")]
    Record(String),
    /// The cause is part of the message (not a `source`), so that a printed chain says it once.
    #[error("I/O error on {path}: {cause}")]
    Io { path: String, cause: std::io::Error },
    #[error("MCAP: {0}")]
    Mcap(String),
    /// A file that is not a run log of this tool, or lacks what a command needs from it.
    #[error("{path}: {reason}")]
    Log { path: String, reason: String },
    /// A checkpoint that cannot be written, read or used for this case.
    #[error("checkpoint {0}")]
    Checkpoint(String),
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// A [`Error::Membrane`] placed at `step` and `time` becomes [`Error::Unstable`]; any other
    /// error is returned as it is.
    pub fn at(self, step: u64, time: f64) -> Error {
        match self {
            Error::Membrane(message) => Error::Unstable { step, time, message },
            e => e,
        }
    }
    pub fn case(field: &str, value: impl std::fmt::Display, allowed: impl Into<String>) -> Error {
        Error::Case { field: field.to_string(), value: value.to_string(), allowed: allowed.into() }
    }
    pub fn io(path: impl AsRef<std::path::Path>, cause: std::io::Error) -> Error {
        Error::Io { path: path.as_ref().display().to_string(), cause }
    }
    /// A run log that is not one, or lacks what is needed, and why.
    pub fn log(path: impl AsRef<std::path::Path>, reason: impl Into<String>) -> Error {
        Error::Log { path: path.as_ref().display().to_string(), reason: reason.into() }
    }
}
