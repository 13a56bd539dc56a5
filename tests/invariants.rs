//! The invariants ARCHITECTURE.md states, checked on the source tree and the lock file, so a
//! change that breaks a layer fails a test instead of going unnoticed.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Every `.rs` file under `dir`, sorted.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    crate::util::walk(dir, &mut out);
    out.retain(|p| p.extension().is_some_and(|e| e == "rs"));
    out.sort();
    out
}

/// The library crates: what users and every executable link.
const LIBRARIES: [&str; 3] = ["shared/core/src", "shared/runtime/src", "shared/sdk/src"];

/// A file's text without its `#[cfg(test)]` modules (tests may print and use strings freely).
/// A test module is the `#[cfg(test)]` line and the item after it up to its matching brace.
fn without_tests(text: &str) -> String {
    let mut out = String::new();
    let mut lines = text.lines();
    while let Some(line) = lines.next() {
        if line.trim() == "#[cfg(test)]" {
            let mut depth = 0i64;
            let mut opened = false;
            for inner in lines.by_ref() {
                depth += inner.matches('{').count() as i64;
                depth -= inner.matches('}').count() as i64;
                opened |= inner.contains('{');
                if opened && depth <= 0 || !opened && inner.trim_end().ends_with(';') {
                    break;
                }
            }
            continue;
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// Code lines only: `//` comments (doc comments included) dropped.
fn code_lines(text: &str) -> Vec<String> {
    text.lines()
        .map(|l| match l.find("//") {
            Some(i) if !l[..i].contains('"') => l[..i].to_string(),
            _ => l.to_string(),
        })
        .collect()
}

/// `file: line` of every non-test code line of the library crates matching `hit`.
fn library_lines(hit: impl Fn(&str) -> bool) -> Vec<String> {
    let mut found = Vec::new();
    for lib in LIBRARIES {
        for file in rust_files(&repo().join(lib)) {
            let text = std::fs::read_to_string(&file).unwrap();
            for line in code_lines(&without_tests(&text)) {
                if hit(&line) {
                    let rel = file.strip_prefix(repo()).unwrap().display().to_string();
                    found.push(format!("{rel}: {}", line.trim()));
                }
            }
        }
    }
    found
}

/// The packages `package` depends on when built (normal and build dependencies, not dev),
/// as `cargo tree` prints them.
fn cargo_tree(package: &str) -> BTreeSet<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args([
            "tree",
            "--offline",
            "--locked",
            "--prefix",
            "none",
            "-e",
            "normal,build",
        ])
        .args(["-p", package])
        .current_dir(repo())
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "cargo tree -p {package}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect()
}

#[test]
fn the_core_depends_on_neither_iceoryx2_nor_rustix() {
    let core = cargo_tree("cosync-core");
    assert!(
        core.contains("nalgebra"),
        "cargo tree lists the core's dependencies: {core:?}"
    );
    // The check itself can fail: the runtime does depend on both.
    let runtime = cargo_tree("cosync-runtime");
    for forbidden in ["iceoryx2", "rustix"] {
        assert!(
            runtime.contains(forbidden),
            "cosync-runtime should use {forbidden}"
        );
        assert!(
            !core.contains(forbidden),
            "cosync-core depends on {forbidden}: {core:?}"
        );
    }
    assert!(!core.iter().any(|p| p.starts_with("iceoryx2")));
}

#[test]
fn only_the_transport_knows_iceoryx2() {
    let users = library_lines(|l| l.contains("iceoryx2::"));
    let files: BTreeSet<_> = users
        .iter()
        .map(|l| l.split(':').next().unwrap().to_string())
        .collect();
    assert!(!files.is_empty(), "the data plane uses iceoryx2 somewhere");
    for file in &files {
        assert!(
            file.starts_with("shared/runtime/src/transport"),
            "{file} uses iceoryx2; only the transport module may: {users:#?}"
        );
    }
}

#[test]
fn libraries_never_print() {
    let prints = library_lines(|l| {
        ["println!", "eprintln!", "print!(", "eprint!(", "dbg!("]
            .iter()
            .any(|m| l.contains(m))
    });
    assert!(prints.is_empty(), "library code prints: {prints:#?}");
}

/// `Result<` followed, before any `;`, by `String>`: a string error, or a string success
/// type written so that it reads like one.
fn stringly(line: &str) -> bool {
    line.split(';').any(|part| {
        part.find("Result<")
            .is_some_and(|at| part[at..].contains("String>"))
    })
}

#[test]
fn library_errors_are_typed() {
    let stringly = library_lines(stringly);
    assert!(
        stringly.is_empty(),
        "`Result<_, String>` in library code: {stringly:#?}"
    );
}

/// Where the errors above the libraries live, and the libraries themselves.
const ERROR_DIRS: [&str; 17] = [
    "coordinator",
    "ssp/src",
    "runner/src",
    "run-results/src",
    "multihost/src",
    "bench/src",
    "conformance/src",
    "agents",
    "edges",
    "shared/files/src",
    "shared/fmu/src",
    "plots/src",
    "report/src",
    "python/src",
    "shared/core/src",
    "shared/runtime/src",
    "shared/sdk/src",
];

/// Error variants that hold a message string by design, each with the reason:
const MESSAGE_VARIANTS: [&str; 2] = [
    // the account of a failed run by the process that computed it: it crosses the pipe as
    // text (the other side's error type is not this process's to hold)
    "shared/core/src/reference.rs: ProcessError::Reported",
    // a custom model's own refusal of its `params`: the SDK takes any `E: Display`
    "shared/sdk/src/sdk.rs: ConfigError::Params",
];

/// `text` up to the end of the string literal that starts at its beginning (`"…"`, escapes
/// skipped), or `None` when `text` does not start one.
fn literal_len(text: &str) -> Option<usize> {
    let mut chars = text.char_indices();
    if chars.next()?.1 != '"' {
        return None;
    }
    let mut escaped = false;
    for (i, c) in chars {
        match c {
            '\\' if !escaped => escaped = true,
            '"' if !escaped => return Some(i + 1),
            _ => escaped = false,
        }
    }
    Some(text.len())
}

/// `text` with every `#[…]` attribute removed (string literals inside them skipped).
fn without_attributes(text: &str) -> String {
    let mut out = String::new();
    let mut i = 0;
    while i < text.len() {
        if text[i..].starts_with("#[") {
            let mut depth = 0;
            while i < text.len() {
                if let Some(n) = literal_len(&text[i..]) {
                    i += n;
                    continue;
                }
                let c = text[i..].chars().next().unwrap_or(' ');
                i += c.len_utf8();
                match c {
                    '[' => depth += 1,
                    ']' => {
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                    }
                    _ => {}
                }
            }
            continue;
        }
        let c = text[i..].chars().next().unwrap_or(' ');
        out.push(c);
        i += c.len_utf8();
    }
    out
}

/// Splits `body` at the commas outside any bracket.
fn top_level_items(body: &str) -> Vec<String> {
    let (mut items, mut item, mut depth) = (Vec::new(), String::new(), 0i32);
    for c in body.chars() {
        match c {
            '(' | '{' | '[' | '<' => depth += 1,
            ')' | '}' | ']' | '>' => depth -= 1,
            ',' if depth == 0 => {
                items.push(std::mem::take(&mut item));
                continue;
            }
            _ => {}
        }
        item.push(c);
    }
    items.push(item);
    items
}

/// Whether a variant (attributes removed) holds nothing but a message: `Name(String)`, or a
/// single `String` field named for a message. A variant holding a string datum under its
/// own name (`path`, `key`, `name`) says what the string is; its message is the variant's.
fn only_a_message(variant: &str) -> bool {
    let v: String = variant.split_whitespace().collect::<Vec<_>>().join(" ");
    let Some(open) = v.find(['(', '{']) else {
        return false;
    };
    let payload = v[open..].replace(' ', "");
    let payload = payload.trim_end_matches(',');
    if payload == "(String)" || payload == "(std::string::String)" {
        return true;
    }
    let Some(fields) = payload
        .strip_prefix('{')
        .and_then(|p| p.strip_suffix('}'))
        .map(|p| p.trim_end_matches(','))
    else {
        return false;
    };
    matches!(
        fields.split_once(':'),
        Some((name, "String" | "std::string::String"))
            if ["why", "message", "msg", "reason", "detail", "error"].contains(&name)
    )
}

/// `Enum::Variant` of every variant that is only a message string, in the enums of `text`
/// that derive an `Error` (outside `#[cfg(test)]` modules).
fn message_only_variants(text: &str) -> Vec<String> {
    let code = code_lines(&without_tests(text)).join("\n");
    let mut found = Vec::new();
    let mut from = 0;
    while let Some(at) = code[from..].find("enum ").map(|i| from + i) {
        from = at + 5;
        let starts_word = code[..at]
            .chars()
            .next_back()
            .is_none_or(|c| c.is_whitespace());
        // The attributes right above the enum: from the end of the item before it.
        let above = code[..at].rsplit(['}', ';']).next().unwrap_or("");
        if !(starts_word && above.contains("derive(") && above.contains("Error")) {
            continue;
        }
        let Some(open) = code[from..].find('{').map(|i| from + i) else {
            break;
        };
        let name = code[from..open].trim().to_string();
        let (mut depth, mut i, mut close) = (0, open, code.len());
        while i < code.len() {
            if let Some(n) = literal_len(&code[i..]) {
                i += n;
                continue;
            }
            let c = code[i..].chars().next().unwrap_or(' ');
            match c {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        close = i;
                        break;
                    }
                }
                _ => {}
            }
            i += c.len_utf8();
        }
        for variant in top_level_items(&without_attributes(&code[open + 1..close])) {
            if only_a_message(&variant) {
                let variant_name = variant.trim().split(['(', '{', ' ']).next().unwrap_or("");
                found.push(format!("{name}::{variant_name}"));
            }
        }
        from = close;
    }
    found
}

#[test]
fn the_message_only_variant_check_can_fail() {
    let text = r#"
/// Why.
#[derive(Debug, thiserror::Error)]
pub enum SomeError {
    #[error("bad: {0} (see \"{{x}}\")")]
    Bad(String),
    #[error("{why}")]
    Listen { why: String },
    #[error("{path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("the name {name:?} is declared twice")]
    Twice { name: String },
    #[error("nested {0}")]
    Nested(#[from] Other),
}

#[derive(Debug)]
enum Token {
    Name(String),
}

#[cfg(test)]
mod tests {
    #[derive(Debug, thiserror::Error)]
    enum TestError {
        #[error("{0}")]
        Any(String),
    }
}
"#;
    assert_eq!(
        message_only_variants(text),
        ["SomeError::Bad", "SomeError::Listen"]
    );
}

#[test]
fn errors_are_typed_up_to_the_command_line() {
    let mut found = Vec::new();
    let mut messages = Vec::new();
    for dir in ERROR_DIRS {
        // `*_tests.rs` are test modules in files of their own.
        for file in rust_files(&repo().join(dir))
            .into_iter()
            .filter(|f| !f.to_string_lossy().ends_with("_tests.rs"))
        {
            let text = std::fs::read_to_string(&file).unwrap();
            let rel = file.strip_prefix(repo()).unwrap().display().to_string();
            for line in code_lines(&without_tests(&text)) {
                if stringly(&line) {
                    found.push(format!("{rel}: {}", line.trim()));
                }
            }
            for variant in message_only_variants(&text) {
                let at = format!("{rel}: {variant}");
                if !MESSAGE_VARIANTS.contains(&at.as_str()) {
                    messages.push(at);
                }
            }
        }
    }
    assert!(
        found.is_empty(),
        "`Result<_, String>` above the libraries: {found:#?}"
    );
    assert!(
        messages.is_empty(),
        "error variants that hold only a message string (give them typed fields: the source \
         error, the values the message shows): {messages:#?}"
    );
}

#[test]
fn unsafe_code_is_confined_to_the_barrier() {
    let core = std::fs::read_to_string(repo().join("shared/core/src/lib.rs")).unwrap();
    assert!(core.contains("#![forbid(unsafe_code)]"));
    let sdk = std::fs::read_to_string(repo().join("shared/sdk/src/lib.rs")).unwrap();
    assert!(sdk.contains("#![forbid(unsafe_code)]"));
    let runtime = std::fs::read_to_string(repo().join("shared/runtime/src/lib.rs")).unwrap();
    assert!(runtime.contains("#![deny(unsafe_code)]"));
    let unsafe_users: BTreeSet<_> = library_lines(|l| l.contains("unsafe "))
        .iter()
        .map(|l| l.split(':').next().unwrap().to_string())
        .collect();
    assert_eq!(
        unsafe_users,
        BTreeSet::from(["shared/runtime/src/barrier.rs".to_string()]),
        "unsafe outside the barrier"
    );
}

/// The FMU crate: FFI `unsafe` only in shared/fmu/src/ffi.rs, the rest denied.
#[test]
fn fmu_ffi_unsafe_is_confined_to_one_module() {
    let lib = std::fs::read_to_string(repo().join("shared/fmu/src/lib.rs")).unwrap();
    assert!(lib.contains("#![deny(unsafe_code)]"));
    let mut users = BTreeSet::new();
    for file in rust_files(&repo().join("shared/fmu/src")) {
        let text = std::fs::read_to_string(&file).unwrap();
        if code_lines(&without_tests(&text))
            .iter()
            .any(|l| l.contains("unsafe ") || l.contains("allow(unsafe_code)"))
        {
            users.insert(file.strip_prefix(repo()).unwrap().display().to_string());
        }
    }
    assert_eq!(
        users,
        BTreeSet::from([
            "shared/fmu/src/ffi.rs".to_string(),
            "shared/fmu/src/lib.rs".to_string()
        ]),
        "FFI unsafe outside shared/fmu/src/ffi.rs (lib.rs only allows it for that module)"
    );
    let lib_unsafe: Vec<_> = code_lines(&lib)
        .into_iter()
        .filter(|l| l.contains("unsafe"))
        .collect();
    assert_eq!(
        lib_unsafe,
        ["#![deny(unsafe_code)]", "#[allow(unsafe_code)]"],
        "lib.rs may only deny unsafe and allow it for `mod ffi`"
    );
}

#[test]
fn the_core_does_no_io() {
    let io = library_lines(|l| {
        [
            "std::fs",
            "std::net",
            "std::process",
            "File::",
            "std::io::stdin",
            "std::env::var",
        ]
        .iter()
        .any(|m| l.contains(m))
    });
    let core: Vec<_> = io
        .iter()
        .filter(|l| l.starts_with("shared/core/"))
        .collect();
    assert!(core.is_empty(), "the core does IO: {core:#?}");
}

#[test]
fn libraries_read_no_files() {
    // The topology format is parsed from text in the core (`topology::parse`); reading a
    // topology file is the run orchestration's job (runner/src/load.rs), never a library's.
    let reads = library_lines(|l| {
        ["read_to_string", "fs::read(", "File::open", "OpenOptions"]
            .iter()
            .any(|m| l.contains(m))
    });
    let outside_barrier: Vec<_> = reads
        .iter()
        .filter(|l| !l.starts_with("shared/runtime/src/barrier.rs"))
        .collect();
    assert!(
        outside_barrier.is_empty(),
        "a library reads files: {outside_barrier:#?}"
    );
}

#[test]
fn only_the_wire_module_serializes_protocol_messages() {
    // The domain types the handshake carries have no serde derives: renaming a model field
    // cannot change protocol 1 (shared/runtime/src/wire/ converts explicitly).
    let domain = [
        "shared/core/src/models",
        "shared/core/src/element.rs",
        "shared/core/src/network.rs",
        "shared/core/src/schedule.rs",
        "shared/runtime/src/protocol.rs",
        "shared/runtime/src/in_process.rs",
    ];
    let derives: Vec<_> = library_lines(|l| {
        l.contains("derive(") && (l.contains("Serialize") || l.contains("Deserialize"))
    })
    .into_iter()
    .filter(|l| domain.iter().any(|d| l.starts_with(d)))
    .collect();
    assert!(
        derives.is_empty(),
        "serde derives on domain types: {derives:#?}"
    );
    let wire = std::fs::read_to_string(repo().join("shared/runtime/src/wire/participant.rs"))
        .expect("the wire module exists");
    assert!(wire.contains("Serialize"), "the wire types are serde types");
}

#[test]
fn the_core_has_no_stringly_typed_errors() {
    let stringly: Vec<_> = library_lines(|l| l.contains("Result<") && l.contains(", String>"))
        .into_iter()
        .filter(|l| l.starts_with("shared/core/"))
        .collect();
    assert!(stringly.is_empty(), "{stringly:#?}");
}

#[test]
fn only_the_zenoh_link_knows_zenoh_and_only_with_the_multi_host_feature() {
    // Every use of the zenoh crate is in multihost/src/zenoh_link.rs.
    let mut users = Vec::new();
    for dir in [
        "coordinator",
        "runner",
        "run-results",
        "plots",
        "multihost",
        "bench",
        "conformance",
        "shared",
        "agents",
        "edges",
        "examples",
    ] {
        for file in rust_files(&repo().join(dir)) {
            let text = std::fs::read_to_string(&file).unwrap();
            for line in code_lines(&without_tests(&text)) {
                if line.contains("zenoh::") || line.contains("use zenoh") {
                    let rel = file.strip_prefix(repo()).unwrap().display().to_string();
                    users.push(format!("{rel}: {}", line.trim()));
                }
            }
        }
    }
    let files: BTreeSet<_> = users
        .iter()
        .map(|l| l.split(':').next().unwrap().to_string())
        .collect();
    assert_eq!(
        files.into_iter().collect::<Vec<_>>(),
        vec!["multihost/src/zenoh_link.rs".to_string()],
        "zenoh outside its module: {users:#?}"
    );
    // The default build (the quick start) does not compile Zenoh at all.
    let default = cargo_tree("cosync-cli");
    assert!(default.contains("iceoryx2"), "{default:?}");
    assert!(
        !default.iter().any(|p| p.starts_with("zenoh")),
        "the default build depends on zenoh: {default:?}"
    );
}

/// No merge left its conflict markers in a file of the repository: Markdown, TOML, scripts and
/// the like are read by no compiler, so a marker there would pass every other check.
#[test]
fn no_file_holds_merge_conflict_markers() {
    let out = std::process::Command::new("git")
        .args(["ls-files", "-z"])
        .current_dir(repo())
        .output()
        .expect("git ls-files");
    assert!(out.status.success(), "git ls-files failed");
    let mut found = Vec::new();
    for name in out.stdout.split(|&b| b == 0).filter(|n| !n.is_empty()) {
        let name = String::from_utf8_lossy(name);
        let Ok(text) = std::fs::read_to_string(repo().join(name.as_ref())) else {
            continue; // binary files (figures, fonts)
        };
        for (i, line) in text.lines().enumerate() {
            if line.starts_with("<<<<<<< ") || line.starts_with(">>>>>>> ") {
                found.push(format!("{name}:{}: {line}", i + 1));
            }
        }
    }
    assert!(found.is_empty(), "conflict markers:\n{}", found.join("\n"));
}

/// The crates above the libraries, and the coordinator: the folders whose module imports
/// must form no cycle.
const ABOVE_THE_LIBRARIES: [&str; 7] = [
    "coordinator",
    "runner/src",
    "run-results/src",
    "plots/src",
    "multihost/src",
    "bench/src",
    "conformance/src",
];

/// The module graph of the crate in `dir`: each top-level module (a file, or a folder of
/// files) and the modules of the same crate its non-test code names as `crate::<module>`.
fn module_imports(dir: &Path) -> std::collections::BTreeMap<String, BTreeSet<String>> {
    let mut graph = std::collections::BTreeMap::<String, BTreeSet<String>>::new();
    for file in rust_files(dir) {
        let rel = file.strip_prefix(dir).unwrap();
        let first = rel.iter().next().unwrap().to_string_lossy().into_owned();
        let module = first.strip_suffix(".rs").unwrap_or(&first).to_string();
        // `drive_tests.rs` is `drive`'s test module.
        if module.ends_with("_tests") {
            continue;
        }
        let text = std::fs::read_to_string(&file).unwrap();
        let names = graph.entry(module).or_default();
        for line in code_lines(&without_tests(&text)) {
            for (i, _) in line.match_indices("crate::") {
                let name: String = line[i + 7..]
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect();
                names.insert(name);
            }
        }
    }
    let modules: BTreeSet<String> = graph.keys().cloned().collect();
    for (module, names) in &mut graph {
        names.retain(|n| modules.contains(n) && n != module);
    }
    graph
}

/// A cycle of `graph`, if it has one (depth-first search for a back edge).
fn find_cycle(graph: &std::collections::BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        graph: &std::collections::BTreeMap<String, BTreeSet<String>>,
        node: &str,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(at) = path.iter().position(|p| p == node) {
            let mut cycle = path[at..].to_vec();
            cycle.push(node.to_string());
            return Some(cycle);
        }
        if done.contains(node) {
            return None;
        }
        path.push(node.to_string());
        for next in &graph[node] {
            if let Some(c) = visit(graph, next, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(node.to_string());
        None
    }
    let mut done = BTreeSet::new();
    graph
        .keys()
        .find_map(|n| visit(graph, n, &mut Vec::new(), &mut done))
}

#[test]
fn no_module_import_cycle_in_the_coordinator_or_the_crates_above_the_libraries() {
    // Cargo refuses a cycle between crates; inside a crate only this test does.
    for dir in ABOVE_THE_LIBRARIES {
        let graph = module_imports(&repo().join(dir));
        assert!(graph.len() > 1, "{dir}: {graph:?}");
        if let Some(cycle) = find_cycle(&graph) {
            panic!(
                "{dir}: the modules import each other in a cycle: {}",
                cycle.join(" -> ")
            );
        }
    }
    // The check finds a cycle where there is one.
    let looped = std::collections::BTreeMap::from([
        ("a".to_string(), BTreeSet::from(["b".to_string()])),
        ("b".to_string(), BTreeSet::from(["a".to_string()])),
    ]);
    assert_eq!(
        find_cycle(&looped),
        Some(vec!["a".into(), "b".into(), "a".into()])
    );
}

#[test]
fn the_coordinator_is_a_thin_command_line() {
    // Argument parsing, dispatch, printing and exit codes; the work is in the library crates.
    let lines: usize = rust_files(&repo().join("coordinator"))
        .iter()
        .map(|f| std::fs::read_to_string(f).unwrap().lines().count())
        .sum();
    assert!(lines <= 2500, "coordinator/ has {lines} lines of Rust");
}
