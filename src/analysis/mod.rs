//! Offline analysis: replay MCAP logs into time series, derive passage metrics.

pub mod passage;
pub mod plots;
pub mod replay;
pub mod report;
