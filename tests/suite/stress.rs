//! The reduced stress matrix (docs/stability.md): `capsule-view bench-stress --reduced` runs four
//! points of the full matrix as child processes — two that finish, two that go unstable — and
//! must report every one as finished or stopped with a diagnosis, within one step, with
//! readable outputs. The outputs are then read back here independently: the stopped runs'
//! .rrd decodes with the membrane and the series in it, their MCAP logs replay up to the
//! diagnosed step, and the diagnosis names the capsule and the node, edge or triangle.

use capsule_view::log as run_log;
use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

/// Entity paths of an .rrd's recording (decoding every message; the file must be whole).
fn entities(path: &Path) -> BTreeSet<String> {
    let (ent, n, tail) = crate::common::rrd_entities(path);
    assert!(tail.is_none(), "{}: decoding stopped after {n} messages: {tail:?}", path.display());
    ent
}

/// Fields of one CSV line (double-quoted fields may hold commas; "" is a quote).
fn split_csv(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted) = (Vec::new(), String::new(), false);
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

#[test]
fn reduced_stress_matrix_finishes_or_diagnoses() {
    let dir = std::env::temp_dir().join(format!("capsule-view-stress-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_capsule-view"))
        .args(["bench-stress", "--reduced", "--jobs", "2", "--t-end", "6", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "bench-stress failed:\n{stdout}\n{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");

    let csv = std::fs::read_to_string(dir.join("stress.csv")).unwrap();
    let rows: Vec<Vec<String>> = csv.lines().skip(1).map(split_csv).collect();
    assert_eq!(rows.len(), 4, "{csv}");
    let (mut finished, mut stopped) = (0, 0);
    for r in &rows {
        let (name, outcome) = (&r[0], &r[6]);
        assert!(r[11].starts_with("readable"), "{name}: outputs {}", r[11]);
        if outcome.starts_with("finished") {
            finished += 1;
            continue;
        }
        assert_eq!(outcome, "stopped, diagnosed", "{name}");
        stopped += 1;
        // within one step: the diagnosed step is the last recorded one or the next
        let (stop, last): (u64, u64) = (r[8].parse().unwrap(), r[10].parse().unwrap());
        assert!(stop == last || stop == last + 1, "{name}: stopped at {stop}, last recorded {last}");

        // the diagnosis names the capsule and where
        let md = std::fs::read_to_string(dir.join("stress.md")).unwrap();
        let diag = md.lines().find(|l| l.starts_with(&format!("* `{name}`"))).unwrap();
        assert!(diag.contains("capsule 0:"), "{diag}");
        assert!(["node ", "edge ", "triangle "].iter().any(|w| diag.contains(w)), "{diag}");

        // the outputs read back as a user reads them
        let log = run_log::read(dir.join(format!("{name}.mcap"))).unwrap();
        assert!(!log.truncated);
        let dt = &log.series["solver/dt"];
        assert_eq!(*dt.step.last().unwrap() as u64, last);
        assert!(log.series["capsule/0/speed"].v.iter().all(|v| v.is_finite()));
        assert!(!log.profile.is_empty(), "the stage profile is written also for a stopped run");
        let ent = entities(&dir.join(format!("{name}.rrd")));
        for e in ["/world/capsules/0/mesh", "/capsule/0/speed", "/solver/dt"] {
            assert!(ent.contains(e), "{name}: no {e} in the .rrd ({} entities)", ent.len());
        }
    }
    assert!(finished >= 1 && stopped >= 1, "the reduced matrix must exercise both ends:\n{csv}");
    let _ = std::fs::remove_dir_all(&dir);
}
