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
    Recorders { memory: Some(Vec::new()), capsule_memory: Some(Vec::new()), ..Default::default() }
}

/// Run a case to its stop rule with in-memory scalars.
pub fn run(case: &Case) -> (Simulation, Summary, Recorders) {
    let mut sim = Simulation::from_case(case).expect("build");
    let mut rec = memory_recorders();
    let s = sim.run(&mut rec, &mut |_| {}).expect("run");
    (sim, s, rec)
}

/// Entity paths of an .rrd's recording, the number of messages decoded, and the error that
/// ended the decoding early, if any (a file cut by a hard kill ends inside a message).
pub fn rrd_entities(path: &std::path::Path) -> (std::collections::BTreeSet<String>, usize, Option<String>) {
    use rerun::external::re_log_encoding::DecoderApp;
    use rerun::log::{Chunk, LogMsg};
    let file = std::io::BufReader::new(std::fs::File::open(path).expect("open .rrd"));
    let mut out = std::collections::BTreeSet::new();
    let mut n = 0;
    for msg in DecoderApp::decode_eager(file).expect("an .rrd header") {
        match msg {
            Ok(LogMsg::ArrowMsg(store, arrow)) => {
                if store.kind() == rerun::StoreKind::Recording {
                    out.insert(Chunk::from_arrow_msg(&arrow).expect("chunk").entity_path().to_string());
                }
            }
            Ok(_) => {}
            Err(e) => return (out, n, Some(e.to_string())),
        }
        n += 1;
    }
    (out, n, None)
}
