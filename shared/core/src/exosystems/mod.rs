//! Built-in exosystem families as modules (paper eq. (Exosystem)). Every family builds the one
//! domain type [`Exosystem`], a linear `ẇ = S w`, `d = R w`: the families differ in their TOML
//! form, defaults and checks, not in their equations, wire form or `check` wording (those
//! follow from S and R, so a `linear` table that writes a harmonic's S reads as harmonic).
//!
//! Adding a family is a module here implementing [`Family`] and one entry in [`FAMILIES`]; the
//! topology's exosystem check picks it up from that list. The families share one table struct
//! (`topology::raw::RawExosystem`, a field per key name) because they share their key names:
//! a key of another family "does not apply" (pointing at its value) rather than being unknown.

pub mod constant;
pub mod harmonic;
pub mod linear;

use crate::models::Exosystem;
use crate::topology::TopologyError;
use crate::topology::raw::RawExosystem;
use crate::topology::validate::{Checker, join};
use std::ops::Range;

/// One built-in exosystem family.
pub(crate) trait Family {
    /// `model = "…"`.
    const MODEL: &'static str;
    /// The keys it takes for a plant with `q` outputs, in the order messages list them.
    fn keys(q: usize) -> &'static [&'static str];
    /// Validates the table (its keys already checked against [`Family::keys`]), filling
    /// defaults; `w0` is checked afterwards against the result's dimension m.
    fn check(raw: &RawExosystem, cx: &Cx<'_>) -> Result<Exosystem, TopologyError>;
}

/// A registered family, as the topology's check calls it.
pub(crate) struct Entry {
    pub(crate) model: &'static str,
    pub(crate) keys: fn(usize) -> &'static [&'static str],
    pub(crate) check: fn(&RawExosystem, &Cx<'_>) -> Result<Exosystem, TopologyError>,
}

const fn entry<F: Family>() -> Entry {
    Entry {
        model: F::MODEL,
        keys: F::keys,
        check: F::check,
    }
}

/// The registered families, in the order messages list them (`none`, no exosystem, follows
/// them). The one list a new family is added to, at its end.
pub(crate) const FAMILIES: &[Entry] = &[
    entry::<constant::Constant>(),
    entry::<harmonic::Harmonic>(),
    entry::<linear::Linear>(),
];

/// What a family's check works with: the table's place in the file, the plant's output
/// dimension q and the validator's helpers, so that its messages read as every other's.
pub(crate) struct Cx<'a> {
    pub(crate) checker: &'a Checker<'a>,
    /// Dotted path of the exosystem table, e.g. `node[2].exosystem`.
    pub(crate) prefix: &'a str,
    /// Span of the exosystem table.
    pub(crate) table: Range<usize>,
    /// The node plant's output dimension q.
    pub(crate) q: usize,
    /// `exosystem model `…``, as messages name it.
    pub(crate) what: &'a str,
}

impl Cx<'_> {
    /// The dotted path of one of the table's keys.
    pub(crate) fn field(&self, key: &str) -> String {
        join(self.prefix, key)
    }

    /// `missing `key`: expected …`, at the table.
    pub(crate) fn missing(&self, key: &str, expected: &str) -> TopologyError {
        self.checker
            .missing(&self.table, self.field(key), key, expected)
    }

    /// The 0-based channel a one-channel exosystem disturbs: `channel` (1..=q), or channel 1
    /// when q = 1. With q > 1 it must be given.
    pub(crate) fn channel(&self, raw: &RawExosystem) -> Result<usize, TopologyError> {
        let q = self.q;
        match &raw.channel {
            Some(c) => {
                let v = self.checker.int(
                    c,
                    &self.field("channel"),
                    1,
                    q as i64,
                    &format!("an output channel in 1..={q} (the plant has q = {q})"),
                )?;
                Ok(v as usize - 1)
            }
            None if q == 1 => Ok(0),
            None => Err(self.missing(
                "channel",
                &format!(
                    "the output channel in 1..={q} that {} disturbs (the plant has q = {q} outputs; or use model `linear` with a {q}×m matrix `r`)",
                    self.what
                ),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::topology::parse;

    /// A topology of two Lur'e plants with q = 2 outputs and the exosystem `exo`.
    fn message(exo: &str) -> String {
        let text = format!(
            "[simulation]\nh = 0.01\nt_end = 1.0\n[graph]\nnodes = 2\nedges = [{{ from = 1, to = 2 }}]\n[node_defaults]\nplant = {{ model = \"lure\", a = [[-1, 0], [0, -1]], b = [[1, 0], [0, 1]], c = [[1, 0], [0, 1]], phi = {{ kind = \"cubic\", c3 = 0, c1 = 0 }}, x0 = [0, 0] }}\nexosystem = {exo}\n"
        );
        parse(&text, "t.toml", None).unwrap_err().to_string()
    }

    #[test]
    fn a_one_channel_family_needs_its_channel_with_q_outputs() {
        let m = message("{ model = \"harmonic\", omega = 1, w0 = [0, 0] }");
        assert!(
            m.contains("missing `channel`: expected the output channel in 1..=2 that exosystem model `harmonic` disturbs"),
            "{m}"
        );
        let m = message("{ model = \"constant\", w0 = [0], channel = 3 }");
        assert!(
            m.contains("node_defaults.exosystem.channel: expected an output channel in 1..=2"),
            "{m}"
        );
        let m = message("{ model = \"linear\", s = [[0]], r = [1], w0 = [0] }");
        assert!(m.contains("expected a 2×m matrix (q = 2"), "{m}");
        let m = message("{ model = \"linear\", omega = 1, s = [[0]], r = [1], w0 = [0] }");
        assert!(
            m.contains("parameter `omega` does not apply to exosystem model `linear` (it takes `s`, `r`, `w0`)"),
            "{m}"
        );
    }
}
