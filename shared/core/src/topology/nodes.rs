//! Nodes: `[node_defaults]` merged into `[[node]]` entries, exosystems and node controllers.

use super::draw::{STREAM_EXOSYSTEM, STREAM_NODE_CONTROLLER};
use super::raw::*;
use super::spec::*;
use super::validate::{Checker, R, Want, controller_mode, join};
use crate::exosystems;
use crate::graph::Graph;
use crate::models::Exosystem;

/// The exosystem model that means no exosystem (listed after the families).
const NO_EXOSYSTEM: &str = "none";
const NODE_MODES: &[&str] = &[
    "full",
    "adaptive",
    "internal-model",
    "static",
    "edge-wise-adaptive",
    "none",
];

/// Where a merged sub-table came from: the value and its dotted path.
pub(super) struct Src<'r, T> {
    pub(super) raw: &'r S<T>,
    pub(super) path: String,
}

/// Everything a node's checks need about the graph.
pub(super) struct NodeCtx {
    pub(super) id: usize,
    pub(super) neighbours: usize,
    /// The node plant's output dimension q (set once the plant is read).
    pub(super) q: usize,
}

impl Checker<'_> {
    pub(super) fn nodes(&self, raw: &RawTopology, graph: &Graph) -> R<Vec<NodeSpec>> {
        let n = graph.n;
        let entries = self.entries_by_id(
            raw.node.as_deref().unwrap_or(&[]),
            n,
            "node",
            |e| &e.id,
            &format!("a node number in 1..={n} (graph.nodes = {n})"),
        )?;
        let defaults = raw.node_defaults.as_ref().map(|d| d.get_ref());
        let mut degree = vec![0usize; n];
        for e in &graph.edges {
            degree[e.i] += 1;
            degree[e.j] += 1;
        }
        let nodes_span = raw
            .graph
            .as_ref()
            .and_then(|g| g.get_ref().nodes.as_ref())
            .map_or(0..0, |v| v.span());
        let mut out = Vec::with_capacity(n);
        for (k, entry) in entries.iter().enumerate() {
            let id = k + 1;
            let entry = entry.map(|e| e.get_ref());
            let mut ctx = NodeCtx {
                id,
                neighbours: degree[k],
                q: 1,
            };
            let Some(plant) = pick(
                entry.and_then(|e| e.plant.as_ref()),
                defaults.and_then(|d| d.plant.as_ref()),
                id,
                "plant",
            ) else {
                let span = entries[k].map_or(nodes_span.clone(), |e| e.span());
                return Err(self.err(
                    &span,
                    format!("node[{id}].plant"),
                    format!(
                        "node {id} has no plant: expected `plant` in a [[node]] entry with id = {id} or in [node_defaults]"
                    ),
                ));
            };
            let (plant_span, plant_path) = (plant.raw.span(), plant.path.clone());
            let plant = self.plant(&plant, &ctx)?;
            // Every plant of a network has the same output dimension q (every coupling is ⊗ I_q).
            ctx.q = plant.kind.outputs();
            if let Some(first) = out.first().map(|n: &NodeSpec| n.plant.kind.outputs())
                && first != ctx.q
            {
                return Err(self.err(
                    &plant_span,
                    plant_path,
                    format!(
                        "node {id}'s plant has q = {} output{}, node 1's has q = {first} (expected the same output dimension at every node)",
                        ctx.q,
                        if ctx.q == 1 { "" } else { "s" }
                    ),
                ));
            }
            let exosystem = match pick(
                entry.and_then(|e| e.exosystem.as_ref()),
                defaults.and_then(|d| d.exosystem.as_ref()),
                id,
                "exosystem",
            ) {
                Some(src) => self.exosystem(&src, &ctx)?,
                None => None,
            };
            let controller = match pick(
                entry.and_then(|e| e.controller.as_ref()),
                defaults.and_then(|d| d.controller.as_ref()),
                id,
                "controller",
            ) {
                Some(src) => {
                    self.node_controller(&src, &ctx, exosystem.as_ref().map(|e| &e.model))?
                }
                None => None,
            };
            out.push(NodeSpec {
                plant,
                exosystem,
                controller,
            });
        }
        Ok(out)
    }

    /// `[[node]]`/`[[edge]]` entries by 1-based id (index id - 1), each id at most once.
    pub(super) fn entries_by_id<'r, T>(
        &self,
        items: &'r [S<T>],
        count: usize,
        what: &str,
        id_of: impl Fn(&T) -> &Option<S<Int>>,
        range: &str,
    ) -> R<Vec<Option<&'r S<T>>>> {
        let mut out: Vec<Option<&S<T>>> = vec![None; count];
        let hi = i64::try_from(count).unwrap_or(i64::MAX);
        for (pos, item) in items.iter().enumerate() {
            let Some(id) = id_of(item.get_ref()) else {
                return Err(self.missing(
                    &item.span(),
                    format!("{what}[{}].id", pos + 1),
                    "id",
                    range,
                ));
            };
            let field = format!("{what}[{}].id", id.get_ref().0);
            if count == 0 {
                return Err(self.err(
                    &id.span(),
                    field,
                    format!("the graph has no edges, so there is no {what} {} (expected no [[{what}]] entries)", id.get_ref().0),
                ));
            }
            let k = self.int(id, &field, 1, hi, range)? as usize - 1;
            if let Some(first) = out[k] {
                return Err(self.err(
                    &id.span(),
                    field,
                    format!(
                        "{what} {} already has an entry at line {} (expected each id at most once)",
                        k + 1,
                        self.line_of(&first.span())
                    ),
                ));
            }
            out[k] = Some(item);
        }
        Ok(out)
    }

    fn exosystem(&self, src: &Src<'_, RawExosystem>, node: &NodeCtx) -> R<Option<ExosystemSpec>> {
        let (e, prefix, table) = (src.raw.get_ref(), src.path.as_str(), src.raw.span());
        let models: Vec<&str> = exosystems::FAMILIES
            .iter()
            .map(|f| f.model)
            .chain([NO_EXOSYSTEM])
            .collect();
        let model = self.choose(
            &e.model,
            &table,
            prefix,
            "model",
            "exosystem model",
            &models,
        )?;
        let what = format!("exosystem model `{model}`");
        let f = |key: &str| join(prefix, key);
        let Some(family) = exosystems::FAMILIES.iter().find(|f| f.model == model) else {
            // `none`: no exosystem.
            self.only(e.present(), &[], prefix, &what)?;
            return Ok(None);
        };
        self.only(e.present(), (family.keys)(node.q), prefix, &what)?;
        let cx = exosystems::Cx {
            checker: self,
            prefix,
            table: table.clone(),
            q: node.q,
            what: &what,
        };
        let exo = (family.check)(e, &cx)?;
        let Some(w0) = &e.w0 else {
            return Err(self.missing(
                &table,
                f("w0"),
                "w0",
                &format!(
                    "the initial state, {} numbers or `{{ uniform = [lo, hi] }}`",
                    exo.m
                ),
            ));
        };
        let w0 = self.init(
            w0,
            &f("w0"),
            exo.m,
            &format!("the dimension of exosystem model `{model}`"),
            STREAM_EXOSYSTEM,
            node.id,
        )?;
        Ok(Some(ExosystemSpec { model: exo, w0 }))
    }

    fn node_controller(
        &self,
        src: &Src<'_, RawNodeController>,
        node: &NodeCtx,
        exo: Option<&Exosystem>,
    ) -> R<Option<NodeControllerSpec>> {
        let (c, prefix, table) = (src.raw.get_ref(), src.path.as_str(), src.raw.span());
        let mode_name = self.choose(
            &c.mode,
            &table,
            prefix,
            "mode",
            "node controller mode",
            NODE_MODES,
        )?;
        let what = format!("node controller mode `{mode_name}`");
        let f = |key: &str| join(prefix, key);
        let id = node.id;
        let needs_exo = |alternative: &str| -> R<&Exosystem> {
            exo.ok_or_else(|| {
                let mode = c.mode.as_ref().map_or(table.clone(), |m| m.span());
                self.err(
                    &mode,
                    f("mode"),
                    format!(
                        "mode `{mode_name}` needs an exosystem at node {id} for its internal model ({alternative})"
                    ),
                )
            })
        };
        let xi = |m: &Exosystem| {
            self.opt_init(
                &c.xi0,
                &f("xi0"),
                m.m,
                &format!("the dimension of node {id}'s exosystem"),
                STREAM_NODE_CONTROLLER,
                id,
            )
        };
        let k0 = || self.opt_num(&c.k0, &f("k0"), Want::Finite, 0.0);
        let (law, state0) = match mode_name {
            "none" => {
                self.only(c.present(), &[], prefix, &what)?;
                return Ok(None);
            }
            "edge-wise-adaptive" => {
                let internal_model = c.internal_model.as_ref().is_some_and(|b| *b.get_ref());
                let allowed: &[&str] = if internal_model {
                    &["gamma", "internal_model", "xi0", "k0"]
                } else {
                    &["gamma", "internal_model", "k0"]
                };
                let what = if internal_model {
                    what
                } else {
                    format!("{what} without `internal_model = true`")
                };
                self.only(c.present(), allowed, prefix, &what)?;
                let gamma = self.opt_num(&c.gamma, &f("gamma"), Want::Positive, 1.0)?;
                let mut state0 = if internal_model {
                    xi(needs_exo("or set `internal_model = false`")?)?
                } else {
                    Vec::new()
                };
                state0.extend(std::iter::repeat_n(k0()?, node.neighbours));
                (
                    NodeLaw::EdgeWiseAdaptive {
                        gamma,
                        internal_model,
                    },
                    state0,
                )
            }
            _ => {
                let mode = controller_mode(mode_name);
                let mut allowed = Vec::new();
                if mode.is_adaptive() {
                    allowed.push("gamma");
                } else {
                    allowed.push("gain");
                }
                if mode.has_internal_model() {
                    allowed.push("xi0");
                }
                if mode.is_adaptive() {
                    allowed.push("k0");
                }
                self.only(c.present(), &allowed, prefix, &what)?;
                let gamma = self.opt_num(&c.gamma, &f("gamma"), Want::Positive, 1.0)?;
                let gain = self.opt_num(&c.gain, &f("gain"), Want::NonNegative, 1.0)?;
                let mut state0 = Vec::new();
                if mode.has_internal_model() {
                    let alternative = if mode.is_adaptive() {
                        "or use mode `adaptive`"
                    } else {
                        "or use mode `static`"
                    };
                    state0 = xi(needs_exo(alternative)?)?;
                }
                if mode.is_adaptive() {
                    state0.push(k0()?);
                }
                (NodeLaw::Theorem1 { mode, gamma, gain }, state0)
            }
        };
        Ok(Some(NodeControllerSpec { law, state0 }))
    }
}

/// An entry's own sub-table wins whole over the default's (no deep merge).
fn pick<'r, T>(
    own: Option<&'r S<T>>,
    dflt: Option<&'r S<T>>,
    id: usize,
    part: &str,
) -> Option<Src<'r, T>> {
    match (own, dflt) {
        (Some(raw), _) => Some(Src {
            raw,
            path: format!("node[{id}].{part}"),
        }),
        (None, Some(raw)) => Some(Src {
            raw,
            path: format!("node_defaults.{part}"),
        }),
        (None, None) => None,
    }
}
