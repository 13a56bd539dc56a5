//! `run --set key.path=value` and `run --seed N`: vary a topology without editing the file.
//!
//! The path is written as the field paths of error messages: `simulation.h`,
//! `node[2].plant.nu` (`[[node]]`/`[[edge]]` entries by their `id`), `sat1.hi` (a `[[block]]`
//! entry by its `name`), `graph.edges[1].weight`
//! (other arrays by 1-based position), `node_defaults.controller.gamma`. The value is a TOML
//! value (`0.005`, `[1.0, 2.0]`, `{ uniform = [-1, 1] }`, `"chua"`; a bare word that is not
//! TOML is taken as a string). The override edits the file's text before validation: a key
//! that exists gets the new value in place, a missing key of an existing table is added to it.
//! So the validator checks the result exactly as if the file said it, and its messages keep
//! pointing into the file; a message about an overridden value ends with `(from --set …)`.

use cosync_core::topology::{self, Topology, TopologyError};
use std::ops::Range;
use toml::de::{DeTable, DeValue};

use crate::load::Source;

/// Why an override cannot be applied, or the overridden topology is not valid (exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum OverrideError {
    /// The override itself: `origin` is how the user wrote it (`--set simulation.h=0.005`).
    #[error("{origin}: {problem}")]
    Set { origin: String, problem: Problem },
    /// The edited topology is not valid; located in the original file (`(from --set …)`
    /// when the error is inside an override).
    #[error(transparent)]
    Topology(#[from] TopologyError),
}

/// What is wrong with one override.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum Problem {
    #[error(
        "expected key.path=value, e.g. `--set simulation.h=0.005` or `--set node[2].plant.nu=2.0`"
    )]
    NoEquals,
    #[error("expected key.path=value with a non-empty path and value")]
    Empty,
    /// The parser's own message, trimmed (its span is not a place in the topology file
    /// once an earlier override has edited the text).
    #[error("the topology is not valid TOML ({}), so it cannot be overridden", source.message().trim())]
    NotToml { source: Box<toml::de::Error> },
    #[error(
        "{why} (expected a dotted path as in error messages, e.g. `simulation.h`, `node[2].plant.nu`, `graph.edges[1].weight`)"
    )]
    BadPath { why: BadStep },
    #[error(
        "the topology has no `{path}`{hint}; expected a path to an existing table, as in error messages (e.g. `simulation.h`, `node[2].plant.nu`)"
    )]
    Unknown { path: String, hint: String },
    #[error(
        "`{key}` is not a table of the topology; expected a key inside one, e.g. `simulation.seed`"
    )]
    NotATable { key: String },
    #[error(
        "`{path}` is a whole table written with a `[header]` in the file; expected a key inside it, e.g. `{path}.{example}`"
    )]
    WholeTable { path: String, example: String },
    #[error("cannot add `{key}` after the last line of the file; add it to the file")]
    AfterLastLine { key: String },
    #[error("cannot add `{key}` to a table written with dotted keys; add it to the file")]
    DottedTable { key: String },
}

impl Set {
    fn error(&self, problem: Problem) -> OverrideError {
        OverrideError::Set {
            origin: self.origin.clone(),
            problem,
        }
    }
}

/// One `--set` (or `--seed`, as `simulation.seed=N`).
#[derive(Clone, Debug, PartialEq)]
pub struct Set {
    pub path: String,
    pub value: String,
    /// How the user wrote it, for messages (`--set simulation.h=0.005`, `--seed 3`).
    pub origin: String,
}

impl Set {
    /// Parses `key.path=value`.
    pub fn parse(arg: &str) -> Result<Self, OverrideError> {
        let bad = |problem| OverrideError::Set {
            origin: format!("--set {arg}"),
            problem,
        };
        let Some((path, value)) = arg.split_once('=') else {
            return Err(bad(Problem::NoEquals));
        };
        let (path, value) = (path.trim(), value.trim());
        if path.is_empty() || value.is_empty() {
            return Err(bad(Problem::Empty));
        }
        Ok(Self {
            path: path.to_string(),
            value: value.to_string(),
            origin: format!("--set {path}={value}"),
        })
    }

    pub fn seed(seed: u64) -> Self {
        Self {
            path: "simulation.seed".into(),
            value: seed.to_string(),
            origin: format!("--seed {seed}"),
        }
    }
}

/// One text edit: `old_len` bytes at `start` became `new_len` bytes.
#[derive(Clone, Debug)]
struct Edit {
    start: usize,
    old_len: usize,
    new_len: usize,
    origin: String,
}

/// Validates the topology read into `source` with the overrides applied (as
/// [`Source::parse`] without them).
pub fn parse(source: &Source, sets: &[Set]) -> Result<Topology, OverrideError> {
    if sets.is_empty() {
        return Ok(source.parse()?);
    }
    let text = &source.text;
    let (edited, edits) = apply(text, sets)?;
    let parsed = topology::parse(&edited, &source.name, source.base.as_deref())
        .map_err(|e| OverrideError::from(map_back(e, text, &edited, &edits)))?;
    Ok(crate::load::finish(parsed)?)
}

/// Applies every override to `text`, in order.
fn apply(text: &str, sets: &[Set]) -> Result<(String, Vec<Edit>), OverrideError> {
    let mut text = text.to_string();
    let mut edits = Vec::new();
    for set in sets {
        let root = DeTable::parse(&text).map_err(|e| {
            set.error(Problem::NotToml {
                source: Box::new(e),
            })
        })?;
        let value = value_text(&set.value);
        let (start, old_len, insert) = locate(root.get_ref(), &text, set)?;
        let new = match insert {
            Insert::Replace => value,
            Insert::Inline { key, empty } => {
                if empty {
                    format!(" {key} = {value} ")
                } else {
                    format!(", {key} = {value} ")
                }
            }
            Insert::Line { key } => format!("{key} = {value}\n"),
        };
        text.replace_range(start..start + old_len, &new);
        edits.push(Edit {
            start,
            old_len,
            new_len: new.len(),
            origin: set.origin.clone(),
        });
    }
    Ok((text, edits))
}

/// The value as TOML text: as written when it is a TOML value, else a quoted string.
fn value_text(value: &str) -> String {
    let probe = format!("v = {value}\n");
    match probe.parse::<toml::Table>() {
        Ok(t) if t.len() == 1 => value.to_string(),
        _ => toml::Value::String(value.to_string()).to_string(),
    }
}

enum Insert {
    /// Replace the existing value.
    Replace,
    /// Add `key = value` to an inline table (before its `}`).
    Inline { key: String, empty: bool },
    /// Add a line `key = value` after a `[header]`.
    Line { key: String },
}

/// What is wrong with one step of an override's path.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BadStep {
    #[error("empty key")]
    EmptyKey,
    #[error("`{part}` is not `key[number]`")]
    NotIndexed { part: String },
}

/// One step of a path: a key, optionally indexed (`node[2]`, `edges[1]`).
struct Step<'p> {
    key: &'p str,
    index: Option<i64>,
}

fn steps<'p>(set: &'p Set) -> Result<Vec<Step<'p>>, OverrideError> {
    let bad = |why: BadStep| set.error(Problem::BadPath { why });
    set.path
        .split('.')
        .map(|part| {
            let (key, index) = match part.split_once('[') {
                None => (part, None),
                Some((key, rest)) => {
                    let n = rest
                        .strip_suffix(']')
                        .and_then(|n| n.parse::<i64>().ok())
                        .ok_or_else(|| {
                            bad(BadStep::NotIndexed {
                                part: part.to_string(),
                            })
                        })?;
                    (key, Some(n))
                }
            };
            if key.is_empty() {
                return Err(bad(BadStep::EmptyKey));
            }
            Ok(Step { key, index })
        })
        .collect()
}

/// Where the override goes: `(start, bytes replaced, kind)`.
fn locate(
    root: &DeTable<'_>,
    text: &str,
    set: &Set,
) -> Result<(usize, usize, Insert), OverrideError> {
    let mut steps = steps(set)?;
    // `sat1.hi`: a `[[block]]` entry by its name, when the topology has no such top-level key.
    if steps[0].index.is_none()
        && root.get(steps[0].key).is_none()
        && let Some(p) = block_position(root, steps[0].key)
    {
        steps[0] = Step {
            key: "block",
            index: Some(p as i64 + 1),
        };
    }
    let unknown = |upto: usize| {
        let so_far: Vec<String> = steps[..=upto]
            .iter()
            .map(|s| match s.index {
                Some(i) => format!("{}[{i}]", s.key),
                None => s.key.to_string(),
            })
            .collect();
        let what = so_far.join(".");
        let hint = match steps[upto].key {
            "node" | "edge" if upto == 0 => format!(
                " (no [[{}]] entry with that id: set `{}_defaults.…`, or add the entry to the file)",
                steps[upto].key, steps[upto].key
            ),
            _ => String::new(),
        };
        set.error(Problem::Unknown { path: what, hint })
    };
    let mut table = root;
    let mut table_span: Option<Range<usize>> = None;
    for (k, step) in steps.iter().enumerate() {
        let last = k + 1 == steps.len();
        let found = table.iter().find(|(key, _)| key.get_ref() == step.key);
        let Some((_, value)) = found else {
            if last && step.index.is_none() {
                return insert_into(text, table_span.as_ref(), step.key, set);
            }
            return Err(unknown(k));
        };
        let mut value = value;
        if let Some(i) = step.index {
            let DeValue::Array(items) = value.get_ref() else {
                return Err(unknown(k));
            };
            let by_id = k == 0 && matches!(step.key, "node" | "edge");
            let item = if by_id {
                items.iter().find(|it| entry_id(it.get_ref()) == Some(i))
            } else {
                usize::try_from(i - 1).ok().and_then(|p| items.get(p))
            };
            value = item.ok_or_else(|| unknown(k))?;
        }
        if last {
            let span = value.span();
            // A `[header]` table (or `[[array]]` of them) is not a value to replace: the
            // edit would leave text that points the parser somewhere unrelated.
            let headed = |v: &toml::Spanned<DeValue<'_>>| text[v.span()].starts_with('[');
            let whole = match value.get_ref() {
                DeValue::Table(t) if headed(value) => Some(t),
                DeValue::Array(items) => items
                    .iter()
                    .find(|it| headed(it))
                    .and_then(|it| it.get_ref().as_table()),
                _ => None,
            };
            if let Some(t) = whole {
                let example = t
                    .iter()
                    .map(|(k, _)| k.get_ref().to_string())
                    .find(|k| k != "id")
                    .unwrap_or_else(|| "key".into());
                return Err(set.error(Problem::WholeTable {
                    path: set.path.clone(),
                    example,
                }));
            }
            return Ok((span.start, span.end - span.start, Insert::Replace));
        }
        match value.get_ref() {
            DeValue::Table(t) => {
                table = t;
                table_span = Some(value.span());
            }
            _ => return Err(unknown(k + 1)),
        }
    }
    unreachable!("a path has at least one step")
}

/// Adds `key` to the table at `span` (an inline table or a `[header]` table).
fn insert_into(
    text: &str,
    span: Option<&Range<usize>>,
    key: &str,
    set: &Set,
) -> Result<(usize, usize, Insert), OverrideError> {
    let Some(span) = span else {
        return Err(set.error(Problem::NotATable {
            key: key.to_string(),
        }));
    };
    let body = &text[span.clone()];
    if body.starts_with('{') && body.ends_with('}') {
        let empty = body[1..body.len() - 1].trim().is_empty();
        let close = span.end - 1;
        return Ok((
            close,
            0,
            Insert::Inline {
                key: key.to_string(),
                empty,
            },
        ));
    }
    if body.starts_with('[') {
        let line_end = text[span.start..]
            .find('\n')
            .map_or(text.len(), |k| span.start + k + 1);
        if line_end == text.len() && !text.ends_with('\n') {
            return Err(set.error(Problem::AfterLastLine {
                key: key.to_string(),
            }));
        }
        return Ok((
            line_end,
            0,
            Insert::Line {
                key: key.to_string(),
            },
        ));
    }
    Err(set.error(Problem::DottedTable {
        key: key.to_string(),
    }))
}

/// The 0-based position of the `[[block]]` entry named `name`.
fn block_position(root: &DeTable<'_>, name: &str) -> Option<usize> {
    let DeValue::Array(items) = root.get("block")?.get_ref() else {
        return None;
    };
    items.iter().position(|it| {
        it.get_ref()
            .as_table()
            .and_then(|t| t.get("name"))
            .and_then(|n| n.get_ref().as_str())
            == Some(name)
    })
}

fn entry_id(item: &DeValue<'_>) -> Option<i64> {
    let id = item.as_table()?.get("id")?;
    let int = id.get_ref().as_integer()?;
    i64::from_str_radix(int.as_str(), int.radix()).ok()
}

/// A validation error of the edited text, located in the original file: inside an override
/// it points at what the override replaced (or the table it added to) and says so.
fn map_back(mut e: TopologyError, original: &str, edited: &str, edits: &[Edit]) -> TopologyError {
    let Some(mut offset) = offset_of(edited, e.location.line, e.location.column) else {
        return e;
    };
    let mut origin = None;
    for edit in edits.iter().rev() {
        if offset >= edit.start + edit.new_len {
            offset = offset - edit.new_len + edit.old_len;
        } else if offset >= edit.start && edit.new_len > 0 {
            offset = edit.start;
            origin.get_or_insert(edit.origin.clone());
        }
    }
    let mut offset = offset.min(original.len());
    while !original.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &original[..offset];
    e.location.line = before.matches('\n').count() + 1;
    e.location.column = before[before.rfind('\n').map_or(0, |k| k + 1)..]
        .chars()
        .count()
        + 1;
    if let Some(o) = origin {
        e.message = format!("{} (from {o})", e.message);
    }
    e
}

/// Byte offset of a 1-based line and character column.
fn offset_of(text: &str, line: usize, column: usize) -> Option<usize> {
    let start = if line <= 1 {
        0
    } else {
        text.match_indices('\n').nth(line - 2)?.0 + 1
    };
    let rest = &text[start..];
    let col = rest
        .char_indices()
        .nth(column.saturating_sub(1))
        .map_or(rest.len(), |(k, _)| k);
    Some(start + col)
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = "[simulation]\nh = 0.01\nt_end = 1.0\n\n[graph]\nnodes = 2\nedges = [{ from = 1, to = 2, weight = 1.0 }]\n\n[node_defaults]\nplant = { model = \"van-der-pol\", x0 = [0.1, 0.2] }\ncontroller = { mode = \"adaptive\" }\n\n[[node]]\nid = 2\nplant = { model = \"van-der-pol\", nu = 2.0, x0 = [0.3, 0.4] }\n";

    fn with(sets: &[&str]) -> Result<Topology, String> {
        let sets: Vec<Set> = sets.iter().map(|s| Set::parse(s).unwrap()).collect();
        let (edited, edits) = apply(BASE, &sets).map_err(|e| e.to_string())?;
        topology::parse(&edited, "t.toml", None)
            .map_err(|e| map_back(e, BASE, &edited, &edits).to_string())
    }

    #[test]
    fn overrides_replace_and_add_values() {
        let t = with(&[
            "simulation.h=0.005",
            "simulation.seed=7",
            "node[2].plant.nu=3.5",
            "graph.edges[1].weight=2",
            "node_defaults.controller.gamma=0.5",
            "node[2].plant.x0[1]=-1",
        ])
        .unwrap();
        assert_eq!(t.simulation.h, 0.005);
        assert_eq!(t.simulation.steps, 200);
        assert_eq!(t.simulation.seed, 7);
        assert_eq!(t.graph.edges[0].weight, 2.0);
        assert_eq!(t.nodes[1].plant.x0, [-1.0, 0.4]);
        match &t.nodes[1].plant.kind {
            topology::PlantKind::BuiltIn(p) => {
                assert_eq!(p, &cosync_core::models::Plant::van_der_pol(3.5))
            }
            other => panic!("{other:?}"),
        }
        match &t.nodes[0].controller.as_ref().unwrap().law {
            topology::NodeLaw::Theorem1 { gamma, .. } => assert_eq!(*gamma, 0.5),
            other => panic!("{other:?}"),
        }
        // A bare word is a string.
        let t = with(&["node[2].plant.model=chua", "node[2].plant.x0=[0, 0, 0]"]);
        let e = t.unwrap_err();
        assert!(
            e.contains("parameter `nu` does not apply to plant model `chua`"),
            "{e}"
        );
    }

    #[test]
    fn override_errors_name_the_path_and_point_into_the_file() {
        // An invalid value: the message points at the value it replaced and says so.
        let e = with(&["simulation.h=-1"]).unwrap_err();
        assert_eq!(
            e,
            "t.toml:2:5: simulation.h: expected a finite number > 0, found -1 (from --set simulation.h=-1)"
        );
        // An unknown key added to a header table, and to an inline model table.
        let e = with(&["simulation.hh=1"]).unwrap_err();
        assert!(
            e.starts_with("t.toml:2:1: simulation.hh: unknown field `hh`"),
            "{e}"
        );
        assert!(e.ends_with("(from --set simulation.hh=1)"), "{e}");
        let e = with(&["node[2].plant.mu=1"]).unwrap_err();
        assert!(
            e.contains("unknown key `mu` for plant model `van-der-pol` (it takes `nu`, `x0`) (from --set node[2].plant.mu=1)"),
            "{e}"
        );
        assert!(e.starts_with("t.toml:15:"), "{e}");
        // Errors elsewhere still point at their own line, after an added line.
        let e = with(&["simulation.seed=1", "node[2].plant.nu=-2"]).unwrap_err();
        assert!(e.starts_with("t.toml:15:"), "{e}");
        // Paths that do not exist.
        let e = with(&["node[5].plant.nu=1"]).unwrap_err();
        assert!(
            e.starts_with("--set node[5].plant.nu=1: the topology has no `node[5]`"),
            "{e}"
        );
        let e = with(&["simulatio.h=1"]).unwrap_err();
        assert!(e.contains("no `simulatio`"), "{e}");
        let e = with(&["graph.edges[3].weight=1"]).unwrap_err();
        assert!(e.contains("no `graph.edges[3]`"), "{e}");
        assert!(Set::parse("simulation.h").is_err());
        assert!(Set::parse("=1").is_err());
    }
}
