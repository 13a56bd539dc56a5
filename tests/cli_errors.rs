//! Bad input: exit code 2, a message naming the file, the line (and column) and the field,
//! and nothing run or written.

use std::path::{Path, PathBuf};

use crate::util::{Ran, arg, run, show, topology};

/// fig2-left.toml with the first line equal to `line` replaced by `with`; returns the text
/// and the 1-based number of that line.
fn edited(line: &str, with: &str) -> (String, usize) {
    let text = std::fs::read_to_string(topology("fig2-left")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let k = lines
        .iter()
        .position(|l| *l == line)
        .unwrap_or_else(|| panic!("fig2-left.toml has no line {line:?}"));
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    out[k] = with.to_string();
    (out.join("\n") + "\n", k + 1)
}

/// Writes `text` as `dir/name` and runs it (multi-process unless `extra` says otherwise);
/// asserts exit code 2 and that no result was written.
fn run_bad(dir: &Path, name: &str, text: Option<&str>, extra: &[&str]) -> (PathBuf, String) {
    let file = dir.join(name);
    if let Some(text) = text {
        std::fs::write(&file, text).unwrap();
    }
    let out = dir.join("out");
    let mut args = vec!["run", arg(&file), "--out", arg(&out)];
    args.extend(extra);
    let ran: Ran = run(&args);
    let stderr = ran.stderr();
    assert_eq!(
        ran.code(),
        Some(2),
        "`{}` should exit with code 2 (bad input), got {}:\n--- stderr ---\n{stderr}\n--- stdout ---\n{}",
        show(&args),
        ran.output.status,
        ran.stdout()
    );
    assert!(
        !out.join("summary.json").exists() && !out.join("trajectory.csv").exists(),
        "bad input must not run: {} holds results",
        out.display()
    );
    (file, stderr)
}

fn assert_mentions(stderr: &str, what: &str) {
    assert!(
        stderr.contains(what),
        "stderr does not mention {what:?}:\n{stderr}"
    );
}

#[test]
fn negative_step_size_is_rejected_with_file_line_and_field() {
    let (text, line) = edited("h = 0.01", "h = -0.01");
    let dir = tempfile::tempdir().unwrap();
    for mode in [&[][..], &["--in-process"][..]] {
        let (file, stderr) = run_bad(dir.path(), "bad-h.toml", Some(&text), mode);
        // "<file>:<line>:<column>: simulation.h: ..."; the value starts in column 5.
        assert_mentions(&stderr, &format!("{}:{line}:5:", file.display()));
        assert_mentions(&stderr, "simulation.h");
        assert_mentions(&stderr, "-0.01");
    }
}

#[test]
fn out_of_range_edge_endpoint_is_rejected_with_file_line_column_and_field() {
    let old = "  { from = 4, to = 3, weight = 0.09 },  # edge 4: [0, 0, 1, -1]";
    let new = "  { from = 4, to = 5, weight = 0.09 },  # edge 4: [0, 0, 1, -1]";
    let (text, line) = edited(old, new);
    let col = new.find("to = 5").unwrap() + "to = ".len() + 1;
    let dir = tempfile::tempdir().unwrap();
    let (file, stderr) = run_bad(dir.path(), "bad-edge.toml", Some(&text), &[]);
    assert_mentions(&stderr, &format!("{}:{line}:{col}:", file.display()));
    assert_mentions(&stderr, "graph.edges[4].to");
}

#[test]
fn toml_syntax_error_is_rejected_with_line() {
    let (text, line) = edited("[graph]", "[graph");
    let dir = tempfile::tempdir().unwrap();
    let (file, stderr) = run_bad(dir.path(), "syntax.toml", Some(&text), &[]);
    assert_mentions(&stderr, &format!("{}:{line}:", file.display()));
}

#[test]
fn missing_topology_file_is_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let (file, stderr) = run_bad(dir.path(), "does-not-exist.toml", None, &[]);
    assert_mentions(&stderr, &file.display().to_string());
}

#[test]
fn unknown_field_is_rejected_naming_it() {
    let (text, line) = edited("record_every = 10", "record_every = 10\nbogus_field = 3");
    let line = line + 1;
    let dir = tempfile::tempdir().unwrap();
    let (file, stderr) = run_bad(dir.path(), "unknown.toml", Some(&text), &[]);
    assert_mentions(&stderr, &format!("{}:{line}:", file.display()));
    assert_mentions(&stderr, "bogus_field");
}
