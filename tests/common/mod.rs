//! Shared helpers of the integration tests.
#![allow(dead_code)]

use capsule_view::case::Case;
use capsule_view::record::Recorders;
use capsule_view::sim::{Simulation, Summary};

/// A case from TOML text (validated).
pub fn case(text: &str) -> Case {
    Case::parse(text, "test").expect("valid test case")
}

/// Recorders that keep scalars in memory only.
pub fn memory_recorders() -> Recorders {
    Recorders { rerun: None, mcap: None, memory: Some(Vec::new()), capsule_memory: Some(Vec::new()) }
}

/// Run a case to its stop rule with in-memory scalars.
pub fn run(case: &Case) -> (Simulation, Summary, Recorders) {
    let mut sim = Simulation::from_case(case).expect("build");
    let mut rec = memory_recorders();
    let s = sim.run(&mut rec, &mut |_| {}).expect("run");
    (sim, s, rec)
}
