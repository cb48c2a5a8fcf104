//! Offline analysis: replay MCAP logs into time series.

pub mod replay;
