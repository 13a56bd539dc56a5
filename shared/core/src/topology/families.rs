//! The parser's side of the plant families of `crate::plants`: each family's table is read
//! into the family's own serde struct (so two families may give one key different types:
//! FitzHugh–Nagumo's scalar `a` and a Lur'e plant's matrix `a`), and checked by the family.
//!
//! Serde reads the topology with each family table reduced to its `model`; the full tables,
//! taken out of the document before, are then read into their families' structs. Errors of
//! this second pass are toml errors with spans into the file, reported exactly as the first
//! pass's (an unknown key included: it is blanked out and reported with the family's keys).

use super::nodes::{NodeCtx, Src};
use super::raw::{RawPlant, RawTopology, S};
use super::spec::{PlantKind, PlantSpec};
use super::validate::{Checker, R, join};
use crate::models::Plant;
use crate::plants::{self, Cx, RawFamily};
use std::ops::Range;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// A family's plant table, taken out of the document: its span, model and full table.
pub(super) struct Taken<'i> {
    span: Range<usize>,
    model: String,
    table: Spanned<DeTable<'i>>,
}

/// Takes every plant table of a registered family out of `root` (`[node_defaults]` and each
/// `[[node]]`'s `plant`), leaving only its `model` key in place.
pub(super) fn take<'i>(root: &mut Spanned<DeTable<'i>>) -> Vec<Taken<'i>> {
    let mut out = Vec::new();
    let root = root.get_mut();
    if let Some(defaults) = root.get_mut("node_defaults") {
        take_plant(defaults, &mut out);
    }
    if let Some(nodes) = root.get_mut("node")
        && let DeValue::Array(items) = nodes.get_mut()
    {
        for node in items.iter_mut() {
            take_plant(node, &mut out);
        }
    }
    out
}

fn take_plant<'i>(parent: &mut Spanned<DeValue<'i>>, out: &mut Vec<Taken<'i>>) {
    let DeValue::Table(parent) = parent.get_mut() else {
        return;
    };
    let Some(plant) = parent.get_mut("plant") else {
        return;
    };
    let span = plant.span();
    let DeValue::Table(table) = plant.get_mut() else {
        return;
    };
    let Some((key, value)) = table.iter().find(|(k, _)| k.get_ref() == "model") else {
        return;
    };
    let DeValue::String(model) = value.get_ref() else {
        return;
    };
    if !plants::MODELS.contains(&model.as_ref()) {
        return;
    }
    let (key, value, model) = (key.clone(), value.clone(), model.to_string());
    // The family's struct reads the other keys; `model` stays where serde reads it.
    let mut full = std::mem::take(table);
    full.remove("model");
    table.insert(key, value);
    out.push(Taken {
        span: span.clone(),
        model,
        table: Spanned::new(span, full),
    });
}

/// Reads each taken table into its family's struct, beside the plant it came from.
pub(super) fn attach(raw: &mut RawTopology, taken: Vec<Taken<'_>>) -> Result<(), toml::de::Error> {
    for t in taken {
        let Some(family) = RawFamily::read(&t.model, t.table) else {
            continue;
        };
        let family = family?;
        if let Some(plant) = plants_of(raw).find(|p| p.span() == t.span) {
            plant.get_mut().family = Some(family);
        }
    }
    Ok(())
}

fn plants_of(raw: &mut RawTopology) -> impl Iterator<Item = &mut S<RawPlant>> {
    let defaults = raw
        .node_defaults
        .as_mut()
        .and_then(|d| d.get_mut().plant.as_mut());
    let nodes = raw
        .node
        .iter_mut()
        .flatten()
        .filter_map(|n| n.get_mut().plant.as_mut());
    defaults.into_iter().chain(nodes)
}

impl Checker<'_> {
    /// A plant of a registered family: its keys, then the family's own check.
    pub(super) fn family_plant(
        &self,
        src: &Src<'_, RawPlant>,
        node: &NodeCtx,
        model: &str,
        table: &Range<usize>,
    ) -> R<PlantSpec> {
        let prefix = src.path.as_str();
        let what = format!("plant model `{model}`");
        let Some(raw) = &src.raw.get_ref().family else {
            return Err(self.err(
                table,
                join(prefix, "model"),
                format!("{what} is only read in `[node_defaults]` and `[[node]]` tables"),
            ));
        };
        self.only(Vec::new(), raw.keys(), prefix, &what)?;
        let cx = Cx {
            checker: self,
            prefix,
            table: table.clone(),
            node: node.id,
            model,
        };
        let (plant, x0) = raw.check(&cx)?;
        Ok(PlantSpec {
            kind: PlantKind::BuiltIn(Plant::Family(plant)),
            x0,
        })
    }
}
