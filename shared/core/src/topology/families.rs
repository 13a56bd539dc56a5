//! The parser's side of the plant families of `crate::plants`: each family's table is read
//! into the family's own serde struct (so two families may give one key different types:
//! FitzHugh–Nagumo's scalar `a` and a Lur'e plant's matrix `a`), and checked by the family.
//!
//! Serde reads the topology with each family table reduced to its `model`; the full tables,
//! taken out of the document before, are then read into their families' structs. Errors of
//! this second pass are toml errors with spans into the file, reported exactly as the first
//! pass's (an unknown key included: it is blanked out and reported with the family's keys).
//!
//! The paper's models and the agent-run ones name each other's keys (`nu` in a `chua`
//! table) as parameters that do not apply: those keys are set aside here, with their value
//! spans, before serde reads the tables, and the model's check reports them.

use super::fmu::KEYS as FMU_KEYS;
use super::nodes::{NodeCtx, Src};
use super::plants::CUSTOM_KEYS;
use super::raw::{Present, RawPlant, RawTopology, S};
use super::spec::{PlantKind, PlantSpec};
use super::validate::{Checker, R, join};
use crate::models::Plant;
use crate::plants::{self, Cx, RawFamily};
use std::ops::Range;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// What is taken out of one plant table: a registered family's full table (its model and
/// keys), and the keys of other plant models that its model names as not applying.
pub(super) struct Taken<'i> {
    span: Range<usize>,
    family: Option<(String, Spanned<DeTable<'i>>)>,
    foreign: Present,
}

/// Takes every plant table of a registered family out of `root` (`[node_defaults]` and each
/// `[[node]]`'s `plant`), leaving only its `model` key in place, and sets aside the keys of
/// other models that a table names as not applying ([`plants::Family::SHARES_KEYS`]).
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
    let model = table
        .iter()
        .find(|(k, _)| k.get_ref() == "model")
        .and_then(|(key, value)| match value.get_ref() {
            DeValue::String(model) => Some((key.clone(), value.clone(), model.to_string())),
            _ => None,
        });
    let Some((key, value, model)) = model.filter(|(_, _, m)| plants::MODELS.contains(&m.as_str()))
    else {
        // A model checked here reads the agent models' keys; the shared keys of the
        // families it lacks are set aside.
        let foreign = set_aside(table, |k| {
            plants::shared_key(k).is_some() && agent_key(k).is_none()
        });
        if !foreign.is_empty() {
            out.push(Taken {
                span,
                family: None,
                foreign,
            });
        }
        return;
    };
    // The family's struct reads the other keys; `model` stays where serde reads it.
    let mut full = std::mem::take(table);
    full.remove("model");
    table.insert(key, value);
    let foreign = match plants::shared_keys_of(&model) {
        Some(own) => set_aside(&mut full, |k| !own.contains(&k)),
        None => Vec::new(),
    };
    out.push(Taken {
        span: span.clone(),
        family: Some((model, Spanned::new(span, full))),
        foreign,
    });
}

/// `key` as a key of the agent-run plant models, if it is one.
fn agent_key(key: &str) -> Option<&'static str> {
    CUSTOM_KEYS
        .iter()
        .chain(FMU_KEYS)
        .copied()
        .find(|k| *k == key)
}

/// Removes from `table` the shared keys (of a family that shares its keys, or of an agent
/// model) that `pick` chooses, as `(key, value span)`.
fn set_aside(table: &mut DeTable<'_>, pick: impl Fn(&str) -> bool) -> Present {
    let found: Present = table
        .iter()
        .filter_map(|(k, v)| {
            let name = plants::shared_key(k.get_ref()).or_else(|| agent_key(k.get_ref()))?;
            pick(name).then(|| (name, v.span()))
        })
        .collect();
    for (name, _) in &found {
        table.remove(*name);
    }
    found
}

/// Reads each taken family table into its family's struct, beside the plant it came from.
pub(super) fn attach(raw: &mut RawTopology, taken: Vec<Taken<'_>>) -> Result<(), toml::de::Error> {
    for t in taken {
        let family = match t.family {
            Some((model, table)) => match RawFamily::read(&model, table) {
                Some(family) => Some(family?),
                None => None,
            },
            None => None,
        };
        if let Some(plant) = plants_of(raw).find(|p| p.span() == t.span) {
            let plant = plant.get_mut();
            plant.family = family;
            plant.foreign = t.foreign;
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
        self.only(src.raw.get_ref().foreign.clone(), raw.keys(), prefix, &what)?;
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
