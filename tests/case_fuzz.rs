//! Property test of the case loader: random mutations of every shipped case file and
//! random `--set` values are either a valid case or a refusal that names the key at
//! fault (or, for text that is not TOML, the line) — never a panic.
//!
//! `cargo test` tries 256 mutations per property (a few seconds); set
//! `PROPTEST_CASES=100000` for a longer search.

use proptest::prelude::*;
use sphlab::case::{Case, CaseError};

/// The shipped case files, as a user would copy them.
const CASES: [&str; 6] = [
    include_str!("../cases/dam_break_wet_bed.toml"),
    include_str!("../cases/hydrostatic_2d.toml"),
    include_str!("../cases/hydrostatic_3d.toml"),
    include_str!("../cases/film_inclined_plane.toml"),
    include_str!("../cases/poiseuille.toml"),
    include_str!("../cases/couette.toml"),
];

/// Values a user might type, in TOML: edge numbers, wrong types, huge and tiny.
const VALUES: [&str; 26] = [
    "0",
    "-1",
    "1",
    "4",
    "0.5",
    "-0.0",
    "1e300",
    "-1e300",
    "1e-300",
    "nan",
    "inf",
    "-inf",
    "4294967296",
    "18446744073709551616",
    "9223372036854775807",
    "\"\"",
    "\"abc\"",
    "\"f32\"",
    "\"depth\"",
    "true",
    "[]",
    "[1.0, -2.0]",
    "{}",
    "{ x = 1 }",
    "1979-05-27",
    "0x10",
];

/// Keys a `--set` might name: every key the shipped files hold, and some that
/// no case has.
fn keys() -> Vec<String> {
    let mut keys = vec![
        "".to_owned(),
        "geometry".to_owned(),
        "nope".to_owned(),
        "time.nope".to_owned(),
        "geometry.kind".to_owned(),
        "output.snapshots.0".to_owned(),
        "..".to_owned(),
    ];
    for text in CASES {
        let table: toml::Table = text.parse().expect("shipped files are TOML");
        collect(&table, "", &mut keys);
    }
    keys.sort();
    keys.dedup();
    keys
}

fn collect(table: &toml::Table, prefix: &str, out: &mut Vec<String>) {
    for (k, v) in table {
        let dotted = format!("{prefix}{k}");
        if let toml::Value::Table(t) = v {
            collect(t, &format!("{dotted}."), out);
        }
        out.push(dotted);
    }
}

/// The property: a case, or an error that names a key or a line.
fn check(result: Result<Case, CaseError>, what: &str) -> Result<(), TestCaseError> {
    match result {
        Ok(case) => {
            prop_assert!(case.validate().is_ok(), "{what}: loaded but invalid");
        }
        Err(e) => {
            let text = e.to_string();
            let names_key = e.key().is_some_and(|k| !k.is_empty() && text.contains(k));
            let is_syntax = matches!(e.without_origin(), CaseError::Parse { .. });
            prop_assert!(
                names_key || is_syntax,
                "{what}: a refusal that names no key: {text}"
            );
            prop_assert_eq!(e.exit_code(), 2, "{}: {}", what, text);
        }
    }
    Ok(())
}

/// One edit of a case file's lines.
#[derive(Clone, Debug)]
enum Edit {
    /// Drop line `n` (modulo the line count).
    Delete(usize),
    /// Give the key on line `n` (if it has one) value `v`.
    Value(usize, usize),
    /// Repeat line `n`.
    Duplicate(usize),
    /// Put character `c` at byte `at` of line `n`.
    Insert(usize, usize, char),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        any::<usize>().prop_map(Edit::Delete),
        (any::<usize>(), 0..VALUES.len()).prop_map(|(n, v)| Edit::Value(n, v)),
        any::<usize>().prop_map(Edit::Duplicate),
        (
            any::<usize>(),
            any::<usize>(),
            prop::sample::select(vec![
                '=', '[', ']', '"', '#', '\n', '.', '-', 'e', '0', ' ', 'é'
            ])
        )
            .prop_map(|(n, at, c)| Edit::Insert(n, at, c)),
    ]
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    for e in edits {
        if lines.is_empty() {
            break;
        }
        let len = lines.len();
        match *e {
            Edit::Delete(n) => {
                lines.remove(n % len);
            }
            Edit::Value(n, v) => {
                let line = &mut lines[n % len];
                if let Some((key, _)) = line.split_once('=') {
                    *line = format!("{key}= {}", VALUES[v]);
                }
            }
            Edit::Duplicate(n) => {
                let line = lines[n % len].clone();
                lines.insert(n % len, line);
            }
            Edit::Insert(n, at, c) => {
                let line = &mut lines[n % len];
                let mut at = at % (line.len() + 1);
                while !line.is_char_boundary(at) {
                    at -= 1;
                }
                line.insert(at, c);
            }
        }
    }
    lines.join("\n")
}

proptest! {
    #[test]
    fn mutated_case_files_load_or_name_the_key(
        file in 0..CASES.len(),
        edits in prop::collection::vec(edit(), 1..4),
    ) {
        let text = apply(CASES[file], &edits);
        let result = std::panic::catch_unwind(|| Case::from_toml_str(&text));
        prop_assert!(result.is_ok(), "panicked on:\n{}", text);
        check(result.unwrap(), &format!("file {file} with {edits:?}"))?;
    }

    #[test]
    fn random_sets_load_or_name_the_key(
        file in 0..CASES.len(),
        sets in prop::collection::vec((prop::sample::select(keys()), 0..VALUES.len()), 1..4),
    ) {
        let overrides: Vec<(String, String)> = sets
            .iter()
            .map(|(k, v)| (k.clone(), VALUES[*v].to_owned()))
            .collect();
        let result = std::panic::catch_unwind(|| {
            Case::from_toml_str_with_overrides(CASES[file], &overrides)
        });
        prop_assert!(result.is_ok(), "panicked on {:?}", overrides);
        check(result.unwrap(), &format!("file {file} with --set {overrides:?}"))?;
    }
}
