//! Unknown keys in a model table (`mu` in a `van-der-pol` plant): the raw tables hold every
//! model's parameters, so serde's "unknown field" message would list all of them. Instead
//! the key is blanked out of the text (spaces, so every line and column stays where it was)
//! and the file is validated again, remembering the key: the model's own check
//! ([`super::validate::Checker::only`]) then reports it with the keys of that model only.

use super::locate::path_at;
use std::ops::Range;
use toml::de::{DeTable, DeValue};

/// An unknown key found by serde in a model table.
#[derive(Clone, Debug)]
pub(super) struct Unknown {
    /// Dotted path of its table as the validator names it, e.g. `node[3].plant`.
    pub(super) table: String,
    pub(super) key: String,
    /// The key's span.
    pub(super) span: Range<usize>,
}

/// Tables whose accepted keys depend on their `model`/`mode`/`kind`.
const MODEL_TABLES: &[&str] = &["plant", "exosystem", "controller", "phi"];

/// For serde's `unknown field` error `e` inside a model table: the key, and `source` with
/// its `key = value` entry (and one separating comma) replaced by spaces.
pub(super) fn blank_unknown(
    source: &str,
    root: &DeTable<'_>,
    e: &toml::de::Error,
) -> Option<(Unknown, String)> {
    let key = e
        .message()
        .strip_prefix("unknown field `")?
        .split('`')
        .next()?
        .to_string();
    let at = e.span()?.start;
    let path = path_at(root, source, at);
    let table = path.strip_suffix(key.as_str())?.strip_suffix('.')?;
    let last = table.rsplit(['.', ']']).next()?;
    if !MODEL_TABLES.contains(&last) {
        return None;
    }
    let (kspan, vspan) = entry_at(root, at)?;
    let bytes = source.as_bytes();
    let (mut start, mut end) = (kspan.start, vspan.end);
    let blank = |b: u8| b == b' ' || b == b'\t';
    let mut after = end;
    while after < bytes.len() && blank(bytes[after]) {
        after += 1;
    }
    if bytes.get(after) == Some(&b',') {
        end = after + 1;
    } else {
        let mut before = start;
        while before > 0 && blank(bytes[before - 1]) {
            before -= 1;
        }
        if before > 0 && bytes[before - 1] == b',' {
            start = before - 1;
        }
    }
    let mut text = String::with_capacity(source.len());
    text.push_str(&source[..start]);
    text.extend(
        source[start..end]
            .chars()
            .map(|c| if c == '\n' || c == '\r' { c } else { ' ' }),
    );
    text.push_str(&source[end..]);
    // Multi-byte characters became one space each: pad so offsets after them stay put.
    let lost = source.len() - text.len();
    if lost > 0 {
        text.insert_str(end - lost, &" ".repeat(lost));
    }
    Some((
        Unknown {
            table: table.to_string(),
            key,
            span: kspan,
        },
        text,
    ))
}

/// `(key span, value span)` of the innermost entry whose key holds `offset`.
fn entry_at(table: &DeTable<'_>, offset: usize) -> Option<(Range<usize>, Range<usize>)> {
    for (key, value) in table.iter() {
        if key.span().contains(&offset) {
            return Some((key.span(), value.span()));
        }
        if let Some(found) = in_value(value.get_ref(), offset) {
            return Some(found);
        }
    }
    None
}

fn in_value(value: &DeValue<'_>, offset: usize) -> Option<(Range<usize>, Range<usize>)> {
    match value {
        DeValue::Table(t) => entry_at(t, offset),
        DeValue::Array(items) => items.iter().find_map(|v| in_value(v.get_ref(), offset)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use crate::topology::parse;

    fn message(plant: &str) -> String {
        let text = format!(
            "[simulation]\nh = 0.01\nt_end = 1.0\n[graph]\nnodes = 2\nedges = [{{ from = 1, to = 2 }}]\n[node_defaults]\nplant = {plant}\n"
        );
        parse(&text, "t.toml", None).unwrap_err().to_string()
    }

    #[test]
    fn unknown_keys_list_the_keys_of_their_model_only() {
        let vdp = "(it takes `nu`, `x0`)";
        // First, middle and last item of an inline table; several unknown keys.
        for plant in [
            "{ mu = 1, model = \"van-der-pol\", x0 = [0.1, 0.2] }",
            "{ model = \"van-der-pol\", mu = 1, x0 = [0.1, 0.2] }",
            "{ model = \"van-der-pol\", x0 = [0.1, 0.2], mu = 1 }",
            "{ model = \"van-der-pol\", x0 = [0.1, 0.2], mu = \"ü\", bogus = 2 }",
        ] {
            let m = message(plant);
            assert!(
                m.contains("node_defaults.plant.mu: unknown key `mu`"),
                "{m}"
            );
            assert!(m.contains(vdp), "{m}");
            // Line and column of `mu`, unchanged by the blanking.
            let col = plant.find("mu").unwrap() + "plant = ".len() + 1;
            assert!(m.starts_with(&format!("t.toml:8:{col}:")), "{m}");
        }
        // The unknown key that comes first in the file is the one reported.
        let m = message("{ model = \"chua\", bogus = 1, c1 = 2.0, mu = 1, x0 = [0, 0, 0] }");
        assert!(
            m.contains("unknown key `bogus` for plant model `chua`"),
            "{m}"
        );
        // A parameter of another model still says so, at its value, in every model's table
        // that shares the paper's keys.
        let m = message("{ model = \"chua\", nu = 1, x0 = [0, 0, 0] }");
        assert!(m.contains("parameter `nu` does not apply"), "{m}");
        assert!(m.starts_with("t.toml:8:32:"), "{m}");
        let m = message("{ model = \"custom\", command = \"a\", c1 = 1 }");
        assert!(
            m.contains("parameter `c1` does not apply to plant model `custom`"),
            "{m}"
        );
        let m = message("{ model = \"lure\", command = \"a\", nu = 1 }");
        assert!(
            m.contains("parameter `command` does not apply to plant model `lure`"),
            "{m}"
        );
        // FitzHugh–Nagumo's table is its own: another model's key is unknown there.
        let m = message("{ model = \"fitzhugh-nagumo\", nu = 1, x0 = [0, 0] }");
        assert!(
            m.contains("unknown key `nu` for plant model `fitzhugh-nagumo`"),
            "{m}"
        );
    }

    #[test]
    fn another_models_key_in_an_unused_default_is_not_an_error() {
        let node = |id: usize| {
            format!("[[node]]\nid = {id}\nplant = {{ model = \"van-der-pol\", x0 = [0, 0] }}\n")
        };
        let text = format!(
            "[simulation]\nh = 0.01\nt_end = 1.0\n[graph]\nnodes = 2\nedges = [{{ from = 1, to = 2 }}]\n[node_defaults]\nplant = {{ model = \"van-der-pol\", c1 = 2 }}\n{}{}",
            node(1),
            node(2)
        );
        let t = parse(&text, "t.toml", None);
        assert!(t.is_ok(), "{:?}", t.err());
    }
}
