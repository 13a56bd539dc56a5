//! The catalogue of malformed topologies in `tests/bad-topologies/`: every file is
//! refused as bad input by the real `coordinator run` — exit code 2, a message naming the
//! file, the line (and column), the field and what is wrong, no panic, and nothing run or
//! written — and by `coordinator check` as well, unless the file's header says the rejection
//! comes from `run` itself (missing commands, feedthrough loops, the participant limit).
//!
//! Each file starts with comment lines that say what it must produce:
//!
//! ```text
//! # expect-field: graph.edges[1].weight
//! # expect-line: 13
//! # expect-column: 39          (optional)
//! # expect: expected a finite number > 0, found 0     (one or more)
//! # checked-by: run            (optional: not a parser error, `check` does not see it)
//! ```

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use crate::util::{arg, coordinator, show};

/// What one file of the catalogue must produce.
#[derive(Debug)]
struct Expected {
    field: String,
    line: usize,
    column: Option<usize>,
    messages: Vec<String>,
    /// Refused by `coordinator run` (after parsing), not by the parser.
    by_run: bool,
}

fn catalogue_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad-topologies")
}

/// Every `*.toml` of the catalogue, sorted.
fn catalogue() -> Vec<PathBuf> {
    let dir = catalogue_dir();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("reading {}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

/// The `# expect…` header of a catalogue file.
fn expected(path: &Path) -> Expected {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    let (mut field, mut line, mut column) = (None, None, None);
    let mut messages = Vec::new();
    let mut by_run = false;
    for l in text.lines().take_while(|l| l.starts_with('#')) {
        let Some((key, value)) = l.trim_start_matches('#').trim().split_once(':') else {
            continue;
        };
        let value = value.trim().to_string();
        let number = |v: &str| {
            v.parse::<usize>()
                .unwrap_or_else(|e| panic!("{}: `{l}`: {e}", path.display()))
        };
        match key.trim() {
            "expect-field" => field = Some(value),
            "expect-line" => line = Some(number(&value)),
            "expect-column" => column = Some(number(&value)),
            "expect" => messages.push(value),
            "checked-by" => {
                assert_eq!(value, "run", "{}: `{l}`", path.display());
                by_run = true;
            }
            _ => {}
        }
    }
    let missing = |what: &str| -> ! {
        panic!(
            "{}: the header has no `# {what}:` line (see tests/bad_topologies.rs)",
            path.display()
        )
    };
    let expected = Expected {
        field: field.unwrap_or_else(|| missing("expect-field")),
        line: line.unwrap_or_else(|| missing("expect-line")),
        column,
        messages,
        by_run,
    };
    if expected.messages.is_empty() {
        missing("expect");
    }
    assert!(
        expected.line >= 1 && expected.line <= text.lines().count().max(1),
        "{}: expect-line {} is outside the file",
        path.display(),
        expected.line
    );
    expected
}

/// Everything wrong with one command's answer to a bad file (empty: all as expected).
fn judge(what: &str, path: &Path, want: &Expected, code: Option<i32>, stderr: &str) -> Vec<String> {
    let mut wrong = Vec::new();
    if stderr.contains("panicked") {
        wrong.push(format!("{what} panicked"));
    }
    if code != Some(2) {
        wrong.push(format!(
            "{what} exited with {code:?}, expected 2 (bad input)"
        ));
    }
    let file = path.display();
    let at = match want.column {
        Some(c) => format!("{file}:{}:{c}: {}: ", want.line, want.field),
        None => format!("{file}:{}:", want.line),
    };
    if !stderr.contains(&at) {
        wrong.push(format!("{what}: stderr does not contain {at:?}"));
    }
    let field = format!(": {}: ", want.field);
    if !stderr.contains(&field) {
        wrong.push(format!(
            "{what}: stderr does not name the field ({field:?})"
        ));
    }
    for m in &want.messages {
        if !stderr.contains(m.as_str()) {
            wrong.push(format!("{what}: stderr does not contain {m:?}"));
        }
    }
    wrong
}

/// Runs `coordinator run FILE --out OUT` and `coordinator check FILE` on one file; returns
/// what went wrong, as text.
fn try_file(path: &Path, scratch: &Path) -> Vec<String> {
    let want = expected(path);
    let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
    let out = scratch.join(&stem);
    let args = ["run", arg(path), "--out", arg(&out)];
    let ran = coordinator()
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .output()
        .unwrap_or_else(|e| panic!("cannot start the coordinator: {e}"));
    let stderr = String::from_utf8_lossy(&ran.stderr).into_owned();
    let mut wrong = judge(
        &format!("`{}`", show(&args)),
        path,
        &want,
        ran.status.code(),
        &stderr,
    );
    // Bad input runs nothing: no output directory, so no trajectory.csv, no logs.
    if out.exists() {
        let entries: Vec<String> = std::fs::read_dir(&out)
            .map(|rd| {
                rd.flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        wrong.push(format!(
            "`{}` created {} ({entries:?})",
            show(&args),
            out.display()
        ));
    }
    let mut report = Vec::new();
    if !wrong.is_empty() {
        report.push(format!("--- stderr of `{}` ---\n{stderr}", show(&args)));
    }

    // `check` parses the same way; the rejections of `run` itself are not its business, and
    // it analyses a network (slowly, for the participant-limit file), so it skips those.
    if !want.by_run {
        let checked = Command::new(env!("CARGO_BIN_EXE_coordinator"))
            .arg("check")
            .arg(path)
            .env_remove("COSYNC_LOG")
            .stdin(Stdio::null())
            .output()
            .unwrap_or_else(|e| panic!("cannot start the coordinator: {e}"));
        let check_err = String::from_utf8_lossy(&checked.stderr).into_owned();
        let what = format!("`coordinator check {}`", path.display());
        let check_wrong = judge(&what, path, &want, checked.status.code(), &check_err);
        if !check_wrong.is_empty() {
            report.push(format!("--- stderr of {what} ---\n{check_err}"));
        }
        wrong.extend(check_wrong);
    }
    if wrong.is_empty() {
        return wrong;
    }
    let mut lines = vec![format!("{}:", path.display())];
    lines.extend(wrong.iter().map(|w| format!("  {w}")));
    lines.extend(report);
    vec![lines.join("\n")]
}

#[test]
fn every_bad_topology_is_refused_with_file_line_field_and_message() {
    let files = catalogue();
    assert!(
        files.len() >= 30,
        "the catalogue {} has only {} files",
        catalogue_dir().display(),
        files.len()
    );
    let scratch = tempfile::tempdir().unwrap();
    // A few at a time: each is a couple of short-lived processes.
    let workers = 4;
    let failures: Vec<String> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..workers)
            .map(|w| {
                let files = &files;
                let scratch = scratch.path();
                s.spawn(move || {
                    files
                        .iter()
                        .skip(w)
                        .step_by(workers)
                        .flat_map(|f| try_file(f, scratch))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a worker panicked"))
            .collect()
    });
    assert!(
        failures.is_empty(),
        "{} of {} bad topologies were not refused as expected:\n\n{}",
        failures.len(),
        files.len(),
        failures.join("\n\n")
    );
}

/// The catalogue covers every kind of bad input docs/failures.md lists; a file renamed away would silently drop a case.
#[test]
fn catalogue_covers_every_kind_of_mistake() {
    let names: Vec<String> = catalogue()
        .iter()
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    for want in [
        "toml-syntax-error",
        "unknown-field",
        "unknown-plant-model",
        "unknown-node-controller-mode",
        "unknown-edge-controller-mode",
        "x0-wrong-length",
        "lure-a-not-square",
        "lure-p-not-symmetric",
        "disconnected-graph",
        "self-loop",
        "duplicate-edge",
        "zero-weight",
        "negative-weight",
        "edge-to-missing-node",
        "negative-node-gain",
        "h-zero",
        "h-negative",
        "t-end-below-h",
        "record-every-zero",
        "method-unknown",
        "exosystem-not-dissipative",
        "edge-internal-model-without-exosystem",
        "command-does-not-exist",
        "too-many-participants",
        "feedthrough-loop",
        "duplicate-node-id",
    ] {
        assert!(
            names.iter().any(|n| n == want),
            "tests/bad-topologies/{want}.toml is missing"
        );
    }
    // The non-executable agent must stay non-executable for its case to mean anything.
    use std::os::unix::fs::PermissionsExt;
    let agent = catalogue_dir().join("not-executable.sh");
    let mode = std::fs::metadata(&agent)
        .unwrap_or_else(|e| panic!("{}: {e}", agent.display()))
        .permissions()
        .mode();
    assert_eq!(mode & 0o111, 0, "{} is executable", agent.display());
}
