//! Offline analysis: replay MCAP logs into time series, derive passage metrics and the
//! straight-duct steady state.

pub mod modes;
pub mod passage;
pub mod plots;
pub mod replay;
pub mod report;
pub mod steady;
