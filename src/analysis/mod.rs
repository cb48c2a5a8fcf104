//! Offline analysis: replay MCAP logs into time series, derive passage metrics, the study's
//! figures and tables (`figures`) and the straight-duct steady state.

pub mod charts;
pub mod figures;
pub mod passage;
pub mod plots;
pub mod report;
pub mod steady;
pub mod summary;
