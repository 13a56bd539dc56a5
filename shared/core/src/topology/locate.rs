//! Dotted field paths for errors that come from the toml crate (syntax errors, unknown fields,
//! wrong types), found by walking the parsed document for the deepest key or value whose span
//! holds the error's position.

use toml::de::{DeTable, DeValue};

/// Path of the deepest item at byte `offset`, e.g. `simulation.bogus` or `node[3].plant.x0`;
/// `document` when nothing deeper matches. `[[node]]`/`[[edge]]` entries are named by their
/// `id` when it is an integer (as the validator names them), other array items by their
/// 1-based position.
pub(crate) fn path_at(root: &DeTable<'_>, source: &str, offset: usize) -> String {
    let mut best: (usize, Vec<String>) = (0, Vec::new());
    let mut path = Vec::new();
    walk_table(root, offset, true, &mut path, &mut best);
    if best.1.is_empty() {
        // Nothing holds the position (a syntax error between items): name the table whose
        // header comes last before it, where the broken line lives.
        let mut last: Option<(usize, Vec<String>)> = None;
        last_table_before(root, source, offset, true, &mut path, &mut last);
        if let Some((_, p)) = last {
            best.1 = p;
        }
    }
    if best.1.is_empty() {
        "document".to_string()
    } else {
        join(&best.1)
    }
}

/// For a syntax error on a table header line (`[graph`, `[[node]`), the table it names, e.g.
/// `graph`: the recovered document of a broken header attributes the header's text to the next
/// table, so walking it would name the wrong one.
pub(crate) fn header_at(source: &str, offset: usize) -> Option<String> {
    let mut offset = offset.min(source.len());
    while !source.is_char_boundary(offset) {
        offset -= 1;
    }
    let start = source[..offset].rfind('\n').map_or(0, |k| k + 1);
    let end = source[offset..]
        .find('\n')
        .map_or(source.len(), |k| offset + k);
    let line = source[start..end].trim();
    if !line.starts_with('[') {
        return None;
    }
    let name = line.split('#').next().unwrap_or("");
    let name = name.trim_matches(|c: char| c == '[' || c == ']' || c.is_whitespace());
    // A header names keys: not a line of a multi-line array such as `[1.0, 2.0],`.
    let key_like = name.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_' || c == '"')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.\" ".contains(c));
    if !key_like {
        return None;
    }
    let name: String = name
        .split('.')
        .map(|part| key_part(part.trim().trim_matches('"')))
        .collect::<Vec<_>>()
        .join(".");
    Some(name)
}

fn last_table_before(
    table: &DeTable<'_>,
    source: &str,
    offset: usize,
    top: bool,
    path: &mut Vec<String>,
    last: &mut Option<(usize, Vec<String>)>,
) {
    for (key, value) in table.iter() {
        path.push(key_part(key.get_ref()));
        let by_id = top && matches!(key.get_ref().as_ref(), "node" | "edge");
        match value.get_ref() {
            DeValue::Table(t) => {
                note_table(source, value.span().start, offset, path, last);
                last_table_before(t, source, offset, false, path, last);
            }
            DeValue::Array(items) => {
                for (k, item) in items.iter().enumerate() {
                    if let DeValue::Table(t) = item.get_ref() {
                        let label = by_id
                            .then(|| entry_id(item.get_ref()))
                            .flatten()
                            .unwrap_or(k as i64 + 1);
                        path.push(format!("[{label}]"));
                        note_table(source, item.span().start, offset, path, last);
                        last_table_before(t, source, offset, false, path, last);
                        path.pop();
                    }
                }
            }
            _ => {}
        }
        path.pop();
    }
}

/// Only `[header]` tables count: a syntax error after an inline table is not inside it.
fn note_table(
    source: &str,
    start: usize,
    offset: usize,
    path: &[String],
    last: &mut Option<(usize, Vec<String>)>,
) {
    if start <= offset
        && source.as_bytes().get(start) == Some(&b'[')
        && last.as_ref().is_none_or(|(s, _)| start >= *s)
    {
        *last = Some((start, path.to_vec()));
    }
}

/// A key as it reads in a path: bare when TOML allows it bare, else quoted (`""`, `"a.b"`), so
/// that a path is never empty and never ambiguous.
fn key_part(key: &str) -> String {
    let bare = !key.is_empty()
        && key
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if bare {
        key.to_string()
    } else {
        format!("{key:?}")
    }
}

fn join(parts: &[String]) -> String {
    let mut out = String::new();
    for p in parts {
        if !p.starts_with('[') && !out.is_empty() {
            out.push('.');
        }
        out.push_str(p);
    }
    out
}

fn holds(span: &std::ops::Range<usize>, offset: usize) -> bool {
    (span.start <= offset && offset < span.end) || (span.start == offset && span.end == offset)
}

fn consider(path: &[String], best: &mut (usize, Vec<String>)) {
    if path.len() > best.0 || best.1.is_empty() {
        *best = (path.len(), path.to_vec());
    }
}

fn walk_table(
    table: &DeTable<'_>,
    offset: usize,
    top: bool,
    path: &mut Vec<String>,
    best: &mut (usize, Vec<String>),
) {
    for (key, value) in table.iter() {
        path.push(key_part(key.get_ref()));
        if holds(&key.span(), offset) || holds(&value.span(), offset) {
            consider(path, best);
        }
        let by_id = top && matches!(key.get_ref().as_ref(), "node" | "edge");
        walk_value(value.get_ref(), offset, by_id, path, best);
        path.pop();
    }
}

fn walk_value(
    value: &DeValue<'_>,
    offset: usize,
    by_id: bool,
    path: &mut Vec<String>,
    best: &mut (usize, Vec<String>),
) {
    match value {
        DeValue::Table(t) => walk_table(t, offset, false, path, best),
        DeValue::Array(items) => {
            for (k, item) in items.iter().enumerate() {
                let label = by_id
                    .then(|| entry_id(item.get_ref()))
                    .flatten()
                    .unwrap_or(k as i64 + 1);
                path.push(format!("[{label}]"));
                if holds(&item.span(), offset) {
                    consider(path, best);
                }
                walk_value(item.get_ref(), offset, false, path, best);
                path.pop();
            }
        }
        _ => {}
    }
}

fn entry_id(item: &DeValue<'_>) -> Option<i64> {
    let id = item.as_table()?.get("id")?;
    let int = id.get_ref().as_integer()?;
    i64::from_str_radix(int.as_str(), int.radix()).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(src: &str, needle: &str) -> String {
        let root = DeTable::parse(src).unwrap();
        path_at(root.get_ref(), src, src.find(needle).unwrap())
    }

    #[test]
    fn names_the_table_of_a_broken_header() {
        let src = "[simulation]\nh = 1\n\n[graph\nnodes = 2\n[[node]\n";
        assert_eq!(
            header_at(src, src.find("[graph").unwrap() + 6),
            Some("graph".into())
        );
        assert_eq!(
            header_at(src, src.find("[[node]").unwrap() + 7),
            Some("node".into())
        );
        assert_eq!(header_at(src, src.find("h = 1").unwrap()), None);
        assert_eq!(header_at("[ \"a\" . b ", 3), Some("a.b".into()));
        assert_eq!(header_at("[", 1), None);
        assert_eq!(header_at("[\" \"\n", 2), Some("\" \"".into()));
        assert_eq!(header_at("a = [\n  [1.0, 2.0 x],\n]", 12), None);
    }

    #[test]
    fn finds_keys_values_and_entries() {
        let src = "[simulation]\nh = 1\nbogus = 2\n[[node]]\nid = 3\nplant = { model = \"x\", x0 = [1, 2] }\n[graph]\nedges = [{ from = 1 }, { from = 7 }]\n";
        assert_eq!(at(src, "bogus"), "simulation.bogus");
        assert_eq!(at(src, "[simulation]"), "simulation");
        assert_eq!(at(src, "\"x\""), "node[3].plant.model");
        assert_eq!(at(src, "2]"), "node[3].plant.x0[2]");
        assert_eq!(at(src, "7"), "graph.edges[2].from");
        assert_eq!(at(src, "[[node]]"), "node[3]");
        let src = "\"\" = 1\n[\"a.b\"]\nc = 2\n";
        assert_eq!(at(src, "1"), "\"\"");
        assert_eq!(at(src, "2"), "\"a.b\".c");
    }
}
