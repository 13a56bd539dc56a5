//! Random mutations of the shipped topologies (`topologies/*.toml`) fed to
//! `cosync_core::topology::parse` (bad input must be an error, never a panic or a hang): bytes deleted, inserted and replaced, lines deleted,
//! duplicated and swapped, numbers replaced by awkward values (0, negative, NaN, infinite,
//! huge, fractional), keys and table names renamed. Whatever the text, `parse` must not panic,
//! and every rejection must point inside the text (line ≥ 1, column ≥ 1, both within the
//! text's bounds) with a non-empty field and message. What it accepts must be consistent.

use std::path::{Path, PathBuf};

use cosync_core::topology::{Topology, TopologyError, parse};
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{Config, TestCaseError, TestRunner};

/// Cases per shipped topology (14 files: a few seconds in a debug build).
const CASES: u32 = 256;

fn topologies() -> Vec<(PathBuf, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../topologies");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("reading {}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(
        files.len() >= 4,
        "expected the shipped topologies in {}",
        dir.display()
    );
    files
        .into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p)
                .unwrap_or_else(|e| panic!("reading {}: {e}", p.display()));
            (p, text)
        })
        .collect()
}

/// One edit of the text.
#[derive(Clone, Debug)]
enum Mutation {
    DeleteByte(Index),
    InsertByte(Index, u8),
    ReplaceByte(Index, u8),
    DeleteLine(Index),
    DuplicateLine(Index),
    SwapLines(Index, Index),
    /// The k-th number in the text becomes this literal.
    ReplaceNumber(Index, String),
    /// The k-th `key =` in the text gets this name.
    RenameKey(Index, String),
    /// The k-th `[table]` / `[[array]]` header gets this name.
    RenameTable(Index, String),
}

/// Literals that probe every numeric check: zero, signs, non-finite, overflow, fractions where
/// integers belong, TOML's other integer forms.
fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec![
            "0",
            "-0.0",
            "-1",
            "1",
            "2",
            "1.5",
            "nan",
            "-nan",
            "inf",
            "-inf",
            "1e308",
            "-1e308",
            "1e-320",
            "1e999",
            "9007199254740993",
            "99999999999999999999",
            "-9223372036854775808",
            "9223372036854775807",
            "4294967297",
            "100001",
            "0x10",
            "0o7",
            "0b1",
            "1_000",
            "+3",
            "1e",
            ".5",
            "--1",
        ])
        .prop_map(str::to_string),
        any::<f64>().prop_map(|v| format!("{v:?}")),
        any::<i64>().prop_map(|v| v.to_string()),
        (-5i64..=10).prop_map(|v| v.to_string()),
    ]
}

/// Every key and table name of the format, so that renames often land on a real one.
const KEYS: &[&str] = &[
    "name",
    "description",
    "simulation",
    "h",
    "t_end",
    "record_every",
    "seed",
    "output_dir",
    "stage_timeout_s",
    "graph",
    "nodes",
    "edges",
    "incidence",
    "incidence_scale",
    "from",
    "to",
    "weight",
    "node_defaults",
    "node",
    "edge_defaults",
    "edge",
    "id",
    "plant",
    "exosystem",
    "controller",
    "dynamics",
    "custom",
    "model",
    "mode",
    "kind",
    "nu",
    "c1",
    "c2",
    "c3",
    "z0",
    "z1",
    "z2",
    "tau_b",
    "tau_star",
    "a",
    "b",
    "c",
    "p",
    "phi",
    "slopes",
    "breakpoints",
    "omega",
    "s",
    "r",
    "x0",
    "w0",
    "xi0",
    "k0",
    "zeta0",
    "kappa0",
    "eta0",
    "uniform",
    "gamma",
    "gain",
    "delta",
    "internal_model",
    "adaptive",
    "command",
    "args",
    "working_dir",
    "params",
    "feedthrough",
];

fn key() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => prop::sample::select(KEYS).prop_map(str::to_string),
        1 => "[a-z_][a-z0-9_-]{0,8}",
        1 => prop::sample::select(vec!["\"quoted key\"", "a.b", "\"\"", "x y", "é"]).prop_map(str::to_string),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        1 => any::<Index>().prop_map(Mutation::DeleteByte),
        1 => (any::<Index>(), any::<u8>()).prop_map(|(i, b)| Mutation::InsertByte(i, b)),
        1 => (any::<Index>(), any::<u8>()).prop_map(|(i, b)| Mutation::ReplaceByte(i, b)),
        1 => any::<Index>().prop_map(Mutation::DeleteLine),
        1 => any::<Index>().prop_map(Mutation::DuplicateLine),
        1 => (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        4 => (any::<Index>(), number()).prop_map(|(i, v)| Mutation::ReplaceNumber(i, v)),
        2 => (any::<Index>(), key()).prop_map(|(i, k)| Mutation::RenameKey(i, k)),
        1 => (any::<Index>(), key()).prop_map(|(i, k)| Mutation::RenameTable(i, k)),
    ]
}

/// Byte ranges of the numbers in `text` (a digit, or a sign before one, up to the first
/// character that cannot be part of a TOML number).
fn numbers(text: &str) -> Vec<std::ops::Range<usize>> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut k = 0;
    while k < b.len() {
        let starts = b[k].is_ascii_digit()
            || ((b[k] == b'-' || b[k] == b'+') && b.get(k + 1).is_some_and(u8::is_ascii_digit));
        let after_word = k > 0 && (b[k - 1].is_ascii_alphanumeric() || b[k - 1] == b'_');
        if starts && !after_word {
            let start = k;
            k += 1;
            while k < b.len()
                && (b[k].is_ascii_alphanumeric() || matches!(b[k], b'.' | b'_' | b'+' | b'-'))
            {
                k += 1;
            }
            out.push(start..k);
        } else {
            k += 1;
        }
    }
    out
}

/// Byte ranges of the bare keys followed by `=` in `text`.
fn keys(text: &str) -> Vec<std::ops::Range<usize>> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let is_key = |c: u8| c.is_ascii_alphanumeric() || c == b'_' || c == b'-';
    let mut k = 0;
    while k < b.len() {
        if is_key(b[k]) && (k == 0 || !is_key(b[k - 1])) {
            let start = k;
            while k < b.len() && is_key(b[k]) {
                k += 1;
            }
            let mut j = k;
            while j < b.len() && b[j] == b' ' {
                j += 1;
            }
            if b.get(j) == Some(&b'=') {
                out.push(start..k);
            }
        } else {
            k += 1;
        }
    }
    out
}

/// Byte ranges of the names inside `[...]` / `[[...]]` headers at the start of a line.
fn tables(text: &str) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let body = line.trim_end();
        if body.starts_with('[') && body.ends_with(']') && !body.contains('=') {
            let open = body.len() - body.trim_start_matches('[').len();
            let close = body.len() - body.trim_end_matches(']').len();
            if open + close < body.len() {
                out.push(offset + open..offset + body.len() - close);
            }
        }
        offset += line.len();
    }
    out
}

/// `text` with the range `pick` chooses among `ranges` replaced by `with`.
fn replace(
    text: &str,
    ranges: &[std::ops::Range<usize>],
    pick: impl FnOnce(usize) -> usize,
    with: &str,
) -> String {
    if ranges.is_empty() {
        return text.to_string();
    }
    let r = &ranges[pick(ranges.len())];
    format!("{}{with}{}", &text[..r.start], &text[r.end..])
}

fn apply(text: &str, m: &Mutation) -> String {
    let lines = || -> Vec<&str> { text.split_inclusive('\n').collect() };
    let bytes = || text.as_bytes().to_vec();
    let utf8 = |b: Vec<u8>| String::from_utf8_lossy(&b).into_owned();
    match m {
        Mutation::DeleteByte(i) if !text.is_empty() => {
            let mut b = bytes();
            b.remove(i.index(b.len()));
            utf8(b)
        }
        Mutation::InsertByte(i, v) => {
            let mut b = bytes();
            b.insert(i.index(b.len() + 1), *v);
            utf8(b)
        }
        Mutation::ReplaceByte(i, v) if !text.is_empty() => {
            let mut b = bytes();
            let k = i.index(b.len());
            b[k] = *v;
            utf8(b)
        }
        Mutation::DeleteLine(i) if !text.is_empty() => {
            let mut l = lines();
            l.remove(i.index(l.len()));
            l.concat()
        }
        Mutation::DuplicateLine(i) if !text.is_empty() => {
            let mut l = lines();
            let k = i.index(l.len());
            let line = if l[k].ends_with('\n') {
                l[k].to_string()
            } else {
                format!("{}\n", l[k])
            };
            let mut out: Vec<String> = l.drain(..).map(str::to_string).collect();
            out.insert(k, line);
            out.concat()
        }
        Mutation::SwapLines(a, b) if !text.is_empty() => {
            let mut l: Vec<String> = lines().into_iter().map(str::to_string).collect();
            if let Some(last) = l.last_mut()
                && !last.ends_with('\n')
            {
                last.push('\n');
            }
            let (x, y) = (a.index(l.len()), b.index(l.len()));
            l.swap(x, y);
            l.concat()
        }
        Mutation::ReplaceNumber(i, v) => replace(text, &numbers(text), |n| i.index(n), v),
        Mutation::RenameKey(i, k) => replace(text, &keys(text), |n| i.index(n), k),
        Mutation::RenameTable(i, k) => replace(text, &tables(text), |n| i.index(n), k),
        _ => text.to_string(),
    }
}

/// A rejection points inside the text and says what and where.
fn check_error(text: &str, file: &str, e: &TopologyError) -> Result<(), TestCaseError> {
    let lines: Vec<&str> = text.split('\n').collect();
    let loc = &e.location;
    prop_assert_eq!(&loc.file, file);
    prop_assert!(
        loc.line >= 1 && loc.line <= lines.len(),
        "line {} outside 1..={}: {}",
        loc.line,
        lines.len(),
        e
    );
    let width = lines[loc.line - 1].chars().count();
    prop_assert!(
        loc.column >= 1 && loc.column <= width + 1,
        "column {} outside 1..={} of line {}: {}",
        loc.column,
        width + 1,
        loc.line,
        e
    );
    prop_assert!(!e.field.trim().is_empty(), "empty field: {e}");
    prop_assert!(!e.message.trim().is_empty(), "empty message: {e}");
    let shown = e.to_string();
    let prefix = format!("{file}:{}:{}: ", loc.line, loc.column);
    prop_assert!(shown.starts_with(&prefix), "{shown:?}");
    Ok(())
}

/// What `parse` accepts is a topology the rest of cosync can work from.
fn check_topology(t: &Topology) -> Result<(), TestCaseError> {
    let s = &t.simulation;
    prop_assert!(s.h.is_finite() && s.h > 0.0, "h = {}", s.h);
    prop_assert!(s.t_end.is_finite() && s.t_end >= s.h, "t_end = {}", s.t_end);
    prop_assert!(s.steps >= 1 && s.record_every >= 1);
    prop_assert!(s.stage_timeout_s.is_finite() && s.stage_timeout_s > 0.0);
    prop_assert!(!t.name.is_empty());
    prop_assert_eq!(t.nodes.len(), t.graph.n);
    prop_assert_eq!(t.edges.len(), t.graph.n_edges());
    for e in &t.graph.edges {
        prop_assert!(e.i != e.j && e.i < t.graph.n && e.j < t.graph.n);
        prop_assert!(
            e.weight.is_finite() && e.weight > 0.0,
            "weight {}",
            e.weight
        );
    }
    for n in &t.nodes {
        prop_assert!(n.plant.x0.iter().all(|v| v.is_finite()));
        if let Some(x) = &n.exosystem {
            prop_assert_eq!(x.w0.len(), x.model.m);
            prop_assert!(x.w0.iter().all(|v| v.is_finite()));
        }
    }
    Ok(())
}

fn check(text: &str, file: &str) -> Result<(), TestCaseError> {
    match parse(text, file, Some("topologies")) {
        Ok(t) => check_topology(&t),
        Err(e) => check_error(text, file, &e),
    }
}

#[test]
fn shipped_topologies_parse_unmutated() {
    for (path, text) in topologies() {
        let name = path.display().to_string();
        if let Err(e) = parse(&text, &name, Some("topologies")) {
            panic!("{e}");
        }
    }
}

#[test]
fn mutated_topologies_never_panic_and_errors_point_inside_the_text() {
    for (path, text) in topologies() {
        let file = path.file_name().unwrap().to_string_lossy().into_owned();
        let mut runner = TestRunner::new(Config {
            cases: CASES,
            failure_persistence: None,
            ..Config::default()
        });
        let edits = prop::collection::vec(mutation(), 1..=4);
        let result = runner.run(&edits, |edits| {
            let mut mutated = text.clone();
            for m in &edits {
                mutated = apply(&mutated, m);
            }
            check(&mutated, &file)
        });
        if let Err(e) = result {
            panic!("{file}: {e}");
        }
    }
}

proptest! {
    #![proptest_config(Config { cases: 256, failure_persistence: None, ..Config::default() })]

    /// Text with no relation to a topology at all.
    #[test]
    fn arbitrary_text_never_panics(text in "(?s).{0,200}") {
        check(&text, "random.toml")?;
    }

    /// Only the characters TOML is made of, so that more of it gets past the syntax check.
    #[test]
    fn toml_like_text_never_panics(text in "[\\[\\]{}=,.\"'#\n a-z0-9_+-]{0,300}") {
        check(&text, "random.toml")?;
    }
}

#[test]
fn mutation_helpers_find_numbers_keys_and_tables() {
    let text = "[simulation]\nh = 0.01\nt_end = -1e3\n[[node]]\nid = 2\nx0 = [1, +2]\n";
    let pick = |rs: Vec<std::ops::Range<usize>>| -> Vec<&str> {
        rs.into_iter().map(|r| &text[r]).collect()
    };
    assert_eq!(pick(numbers(text)), ["0.01", "-1e3", "2", "1", "+2"]);
    assert_eq!(pick(keys(text)), ["h", "t_end", "id", "x0"]);
    assert_eq!(pick(tables(text)), ["simulation", "node"]);
    let t = replace(text, &numbers(text), |_| 1, "nan");
    assert_eq!(t.lines().nth(2), Some("t_end = nan"));
    let t = replace(text, &tables(text), |_| 1, "edge");
    assert_eq!(t.lines().nth(3), Some("[[edge]]"));
}
