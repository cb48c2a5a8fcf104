//! Hostile case files (property-based, bounded): real case files with values replaced by
//! hostile ones (negative, zero, huge, NaN, infinite, wrong types, empty arrays), lines
//! deleted, duplicated or garbled, text cut at any byte, unknown keys. For every input:
//! parsing + validation + resolving never panics; every rejection says where — a validation
//! error names a field (and the message contains it), a parse error names the line.
//!
//! Bounded: `FUZZ_CASES` inputs (default 4000, about 10 s here; set `CAPSULE_FUZZ_CASES` for a
//! longer run), from proptest's default seeding; a failure is shrunk and printed.

use capsule_view::case::Case;
use capsule_view::error::Error;
use proptest::prelude::*;

const BASES: [&str; 6] = [
    include_str!("../../cases/quickstart.toml"),
    include_str!("../../cases/smoke_capsule.toml"),
    include_str!("../../cases/corner_pair_ca0.15_re50_d0.5.toml"),
    include_str!("../../cases/corner_prerelax_dc10_ca0.15_re50.toml"),
    include_str!("../../cases/shear_ca0.15.toml"),
    include_str!("../../cases/duct_re1.toml"),
];

const HOSTILE: [&str; 28] = [
    "-1",
    "0",
    "-0.0",
    "1e308",
    "-1e308",
    "1e-308",
    "nan",
    "inf",
    "-inf",
    "18446744073709551616",
    "-9223372036854775808",
    "9223372036854775807",
    "\"x\"",
    "\"\"",
    "[]",
    "[1.0]",
    "[1e9, -1e9, 0]",
    "[nan, nan]",
    "true",
    "{ a = 1 }",
    "0.5",
    "3",
    "64",
    "1024",
    "2e9",
    "[\"speed\", \"nope\"]",
    "\"duct\"",
    "[0.0, -1e300, 0.0]",
];

/// One edit of a case file.
#[derive(Clone, Debug)]
enum Edit {
    /// Replace the value of the n-th `key = value` line.
    Value(usize, String),
    Delete(usize),
    Duplicate(usize),
    /// Insert a line of arbitrary text before line n.
    Insert(usize, String),
    /// Cut the text at byte n (at the nearest char boundary below).
    Cut(usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    let hostile = prop_oneof![
        3 => (0..HOSTILE.len()).prop_map(|i| HOSTILE[i].to_string()),
        1 => any::<f64>().prop_map(|v| format!("{v:e}")),
        1 => any::<i64>().prop_map(|v| v.to_string()),
        1 => "[ -~]{0,12}",
    ];
    prop_oneof![
        4 => (any::<usize>(), hostile).prop_map(|(n, v)| Edit::Value(n, v)),
        1 => any::<usize>().prop_map(Edit::Delete),
        1 => any::<usize>().prop_map(Edit::Duplicate),
        1 => (any::<usize>(), "[ -~]{0,24}").prop_map(|(n, t)| Edit::Insert(n, t)),
        1 => any::<usize>().prop_map(Edit::Cut),
    ]
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for e in edits {
        if lines.is_empty() {
            break;
        }
        match e {
            Edit::Value(n, v) => {
                let assign: Vec<usize> = (0..lines.len()).filter(|&i| lines[i].contains(" = ")).collect();
                if let Some(&i) = assign.get(n % assign.len().max(1)) {
                    let key = lines[i].split(" = ").next().unwrap_or("").to_string();
                    lines[i] = format!("{key} = {v}");
                }
            }
            Edit::Delete(n) => {
                let i = n % lines.len();
                lines.remove(i);
            }
            Edit::Duplicate(n) => {
                let i = n % lines.len();
                let l = lines[i].clone();
                lines.insert(i, l);
            }
            Edit::Insert(n, t) => {
                let i = n % lines.len();
                lines.insert(i, t.clone());
            }
            Edit::Cut(n) => {
                let mut s = lines.join("\n");
                let mut at = n % (s.len() + 1);
                while !s.is_char_boundary(at) {
                    at -= 1;
                }
                s.truncate(at);
                lines = s.lines().map(str::to_string).collect();
            }
        }
    }
    lines.join("\n")
}

/// The property: no panic; a rejection says where.
fn check(text: &str) -> Result<(), TestCaseError> {
    let parsed = std::panic::catch_unwind(|| Case::parse(text, "fuzz.toml").map(|c| c.resolve().map(|_| c)));
    let Ok(result) = parsed else {
        return Err(TestCaseError::fail(format!("panicked on:\n{text}")));
    };
    match result {
        Ok(Ok(_)) => Ok(()),
        Ok(Err(e)) | Err(e) => match &e {
            Error::Case { field, .. } => {
                prop_assert!(!field.is_empty() && e.to_string().contains(field.as_str()), "{e}\n--- on:\n{text}");
                Ok(())
            }
            Error::Parse { message, .. } => {
                prop_assert!(message.contains("line"), "a parse error must name the line: {message}\n--- on:\n{text}");
                Ok(())
            }
            other => Err(TestCaseError::fail(format!("rejected without naming a field: {other}\n--- on:\n{text}"))),
        },
    }
}

fn cases() -> u32 {
    std::env::var("CAPSULE_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(4000)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn hostile_case_files_never_panic_and_name_the_field(
        base in 0..BASES.len(),
        edits in proptest::collection::vec(edit(), 1..5),
    ) {
        let text = apply(BASES[base], &edits);
        check(&text)?;
    }
}

#[test]
fn the_bases_are_valid() {
    for b in BASES {
        Case::parse(b, "base").unwrap().resolve().unwrap();
    }
}
