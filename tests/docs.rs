//! The documentation holds together: every relative link in the Markdown pages and every page
//! a `--help` text names exists (with the heading an anchor names), references in code and
//! docs stay inside the repository, and the README mentions every subcommand and every `run`
//! option the binary has. The lists come from `coordinator --help` itself, so a new command or
//! option without a README line fails here.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Component, Path, PathBuf};
use std::sync::{LazyLock, Mutex};

use regex::Regex;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// `text` without fenced code blocks (their lines become empty, so line numbers stay).
fn without_fences(text: &str) -> Vec<String> {
    let mut fenced = false;
    text.lines()
        .map(|line| {
            if line.trim_start().starts_with("```") {
                fenced = !fenced;
                return String::new();
            }
            if fenced {
                String::new()
            } else {
                line.to_string()
            }
        })
        .collect()
}

/// `lines` without inline code spans (`` `…` ``), which hold examples rather than links. A
/// span may continue on the next line but never past a blank line (the end of a paragraph).
fn without_code_spans(lines: &[String]) -> Vec<String> {
    let mut in_code = false;
    lines
        .iter()
        .map(|line| {
            if line.trim().is_empty() {
                in_code = false;
            }
            let mut out = String::new();
            for c in line.chars() {
                if c == '`' {
                    in_code = !in_code;
                } else if !in_code {
                    out.push(c);
                }
            }
            out
        })
        .collect()
}

fn re(pattern: &str) -> Regex {
    Regex::new(pattern).unwrap()
}

/// `[text](target)`.
static LINK: LazyLock<Regex> = LazyLock::new(|| re(r"\[([^\]]*)\]\([^)]*\)"));
/// A Markdown heading line.
static HEADING: LazyLock<Regex> = LazyLock::new(|| re(r"^#{1,6}\s+(.*?)\s*#*\s*$"));
/// The anchors of each page read so far.
static ANCHORS: LazyLock<Mutex<HashMap<PathBuf, BTreeSet<String>>>> =
    LazyLock::new(Default::default);

/// The anchor GitHub gives a heading: its text without markup, lower case, with every character
/// that is not a letter, digit, `-`, `_` or space removed and spaces turned into `-`.
fn slug(heading: &str) -> String {
    let text = LINK.replace_all(heading, "$1");
    text.to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            '-' | '_' => Some(c),
            c if c.is_alphanumeric() => Some(c),
            _ => None,
        })
        .collect()
}

/// Every anchor of a Markdown page: one per heading, repeated headings numbered `-1`, `-2`…
fn anchors(page: &Path) -> BTreeSet<String> {
    let mut cache = ANCHORS.lock().unwrap();
    if let Some(known) = cache.get(page) {
        return known.clone();
    }
    let text = std::fs::read_to_string(page).unwrap_or_default();
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut out = BTreeSet::new();
    for line in without_fences(&text) {
        let Some(c) = HEADING.captures(&line) else {
            continue;
        };
        let base = slug(&c[1]);
        let n = seen.entry(base.clone()).or_insert(0);
        out.insert(if *n == 0 {
            base.clone()
        } else {
            format!("{base}-{n}")
        });
        *n += 1;
    }
    cache.insert(page.to_path_buf(), out.clone());
    out
}

/// `path` with `.` and `..` resolved lexically (the target may not exist).
fn normalize(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            other => out.push(other),
        }
    }
    out
}

/// Why the reference `target` (`path`, `path#anchor` or `#anchor`) made from `base` (the
/// directory it is relative to; `from` for a bare anchor) does not resolve, or `None`.
fn broken(base: &Path, from: &Path, target: &str) -> Option<String> {
    let (path, anchor) = match target.split_once('#') {
        Some((p, a)) => (p, Some(a)),
        None => (target, None),
    };
    let file = if path.is_empty() {
        from.to_path_buf()
    } else {
        normalize(&base.join(path))
    };
    if !file.starts_with(repo()) {
        return Some(format!("{target}: outside the repository"));
    }
    if !file.exists() {
        return Some(format!("{target}: no such file or directory"));
    }
    match anchor {
        Some(a) if file.extension().is_some_and(|e| e == "md") => {
            let known = anchors(&file);
            (!known.contains(a)).then(|| {
                format!(
                    "{target}: no heading with anchor `{a}` in {} (anchors: {})",
                    file.strip_prefix(repo()).unwrap_or(&file).display(),
                    known.into_iter().collect::<Vec<_>>().join(", ")
                )
            })
        }
        _ => None,
    }
}

/// The Markdown pages a reader follows links in: the top-level pages, docs/ and the examples'
/// READMEs.
fn pages() -> Vec<PathBuf> {
    let mut out = Vec::new();
    for dir in [repo().to_path_buf(), repo().join("docs")] {
        for e in std::fs::read_dir(&dir).unwrap().flatten() {
            let p = e.path();
            if p.extension().is_some_and(|x| x == "md") {
                out.push(p);
            }
        }
    }
    for e in std::fs::read_dir(repo().join("examples"))
        .unwrap()
        .flatten()
    {
        let readme = e.path().join("README.md");
        if readme.exists() {
            out.push(readme);
        }
    }
    out.sort();
    out
}

#[test]
fn every_relative_link_in_the_docs_resolves() {
    let link = Regex::new(r"\]\(([^)\s]+)(?:\s+[^)]*)?\)").unwrap();
    let mut bad = Vec::new();
    let mut followed = 0;
    for page in pages() {
        let text = std::fs::read_to_string(&page).unwrap();
        let name = page.strip_prefix(repo()).unwrap().display().to_string();
        for (i, line) in without_code_spans(&without_fences(&text))
            .iter()
            .enumerate()
        {
            for c in link.captures_iter(line) {
                let target = c[1].trim_start_matches('<').trim_end_matches('>');
                if target.contains("://") || target.starts_with("mailto:") {
                    continue;
                }
                followed += 1;
                if let Some(why) = broken(page.parent().unwrap(), &page, target) {
                    bad.push(format!("{name}:{}: {why}", i + 1));
                }
            }
        }
    }
    assert!(
        followed > 100,
        "only {followed} links found: is the link pattern right?"
    );
    assert!(bad.is_empty(), "broken links:\n{}", bad.join("\n"));
}

/// `coordinator ARGS --help`'s text.
fn help(args: &[&str]) -> String {
    let out = crate::util::coordinator()
        .args(args)
        .arg("--help")
        .output()
        .expect("coordinator --help");
    assert!(out.status.success(), "coordinator {args:?} --help failed");
    String::from_utf8(out.stdout).unwrap()
}

/// The subcommands `coordinator --help` lists (without `help`).
fn subcommands() -> Vec<String> {
    let top = help(&[]);
    let commands = top
        .split("Commands:")
        .nth(1)
        .expect("a Commands: section")
        .split("\n\n")
        .next()
        .unwrap();
    let names: Vec<String> = commands
        .lines()
        .filter_map(|l| l.strip_prefix("  "))
        .filter(|l| !l.starts_with(' '))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|n| *n != "help")
        .map(str::to_string)
        .collect();
    assert!(
        names.iter().any(|n| n == "run") && names.len() >= 5,
        "{top}"
    );
    names
}

#[test]
fn every_page_a_help_text_names_exists() {
    let page = Regex::new(r"(?:[A-Za-z0-9_.-]+/)*[A-Za-z0-9_-]+\.md(?:#[A-Za-z0-9_-]+)?").unwrap();
    let mut texts = vec![("coordinator --help".to_string(), help(&[]))];
    for sub in subcommands() {
        texts.push((format!("coordinator {sub} --help"), help(&[&sub])));
    }
    let mut bad = Vec::new();
    let mut named = 0;
    for (what, text) in &texts {
        for m in page.find_iter(text) {
            named += 1;
            // Help texts name pages from the repository's root.
            if let Some(why) = broken(repo(), repo(), m.as_str()) {
                bad.push(format!("{what}: {why}"));
            }
        }
    }
    assert!(named >= 4, "only {named} pages named in the help texts");
    assert!(
        bad.is_empty(),
        "help texts name missing pages:\n{}",
        bad.join("\n")
    );
}

#[test]
fn the_readme_mentions_every_subcommand_and_every_run_option() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let mut missing = Vec::new();
    for sub in subcommands() {
        if !readme.contains(&format!("coordinator {sub}")) {
            missing.push(format!("`coordinator {sub}`"));
        }
    }
    let option = Regex::new(r"(?m)^\s+(?:-[A-Za-z], )?(--[a-z][a-z0-9-]*)").unwrap();
    let run_help = help(&["run"]);
    let options: Vec<&str> = option
        .captures_iter(&run_help)
        .map(|c| c.get(1).unwrap().as_str())
        .filter(|o| *o != "--help")
        .collect();
    assert!(
        options.len() >= 10,
        "options of run --help: {options:?}\n{run_help}"
    );
    for o in options {
        // As a word: `--plot` must not pass on the strength of `--plotting`.
        let word = Regex::new(&format!(r"{}(?:[^a-z0-9-]|$)", regex::escape(o))).unwrap();
        if !word.is_match(&readme) {
            missing.push(format!("`run {o}`"));
        }
    }
    assert!(
        missing.is_empty(),
        "README.md does not mention: {}",
        missing.join(", ")
    );
}

/// Files git tracks (a fresh clone's files), as paths relative to the repository.
fn tracked() -> Vec<String> {
    let out = std::process::Command::new("git")
        .args([
            "ls-files",
            "-z",
            "--cached",
            "--others",
            "--exclude-standard",
        ])
        .current_dir(repo())
        .output()
        .expect("git ls-files");
    assert!(out.status.success(), "git ls-files failed");
    out.stdout
        .split(|&b| b == 0)
        .filter(|n| !n.is_empty())
        .map(|n| String::from_utf8_lossy(n).into_owned())
        .collect()
}

#[test]
fn references_in_code_and_docs_point_into_the_repository() {
    let text_file = |n: &str| {
        [".rs", ".md", ".toml", ".py", ".sh", ".c", ".h"]
            .iter()
            .any(|e| n.ends_with(e))
            || n == ".ci/run"
    };
    // Pages of this repository named from code and comments: `docs/<page>.md`, with `#anchor`,
    // `ARCHITECTURE.md`, … — always from the repository's root.
    let page =
        Regex::new(r"(?:^|[^A-Za-z0-9_./-])((?:docs/[a-z0-9-]+|[A-Z]+)\.md(?:#[\w-]+)?)").unwrap();
    // Files beside a checkout that a clone does not have, and history instead of reasons.
    let outside = [
        concat!("SP", "EC §"),
        concat!("SP", "EC", ".md"),
        concat!("DESIGN", "-NOTES"),
        concat!("../sha", "red/paper"),
    ];
    let history = Regex::new(concat!(r"[Ii]ssue ", r"#[0-9]+")).unwrap();
    let mut bad = Vec::new();
    for name in tracked().into_iter().filter(|n| text_file(n)) {
        if name == "CHANGELOG.md" || name == "BENCHMARKS.md" {
            continue; // a record of what happened: history is their subject
        }
        let Ok(text) = std::fs::read_to_string(repo().join(&name)) else {
            continue;
        };
        for (i, line) in text.lines().enumerate() {
            let at = format!("{name}:{}", i + 1);
            for o in outside {
                if line.contains(o) {
                    bad.push(format!("{at}: names `{o}`, which is not in the repository"));
                }
            }
            if name.ends_with(".rs") && history.is_match(line) {
                bad.push(format!("{at}: names an issue; say why instead: {line}"));
            }
            if name.ends_with(".md") {
                continue; // their relative links: every_relative_link_in_the_docs_resolves
            }
            for c in page.captures_iter(line) {
                if let Some(why) = broken(repo(), repo(), &c[1]) {
                    bad.push(format!("{at}: {why}"));
                }
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}
