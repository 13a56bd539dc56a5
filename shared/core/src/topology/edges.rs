//! Edges: `[edge_defaults]` merged into `[[edge]]` entries; edge controllers (Theorem 2),
//! dynamic edges (Props. 1–2) and custom edge agents.

use super::draw::STREAM_EDGE;
use super::plants::CustomParts;
use super::raw::*;
use super::spec::*;
use super::validate::{Checker, R, Want, controller_mode, join};
use crate::edges;
use crate::graph::{DENSE_MAX_NODES, Graph};
use crate::models::DynamicEdge;
use std::ops::Range;

const EDGE_MODES: &[&str] = &["full", "adaptive", "internal-model", "static", "none"];

impl Checker<'_> {
    pub(super) fn edges(
        &self,
        raw: &RawTopology,
        graph: &Graph,
        m_total: usize,
        q: usize,
    ) -> R<Vec<EdgeSpec>> {
        let count = graph.n_edges();
        let entries = self.entries_by_id(
            raw.edge.as_deref().unwrap_or(&[]),
            count,
            "edge",
            |e| &e.id,
            &format!(
                "an edge number in 1..={count} (the graph has {count} edge{})",
                if count == 1 { "" } else { "s" }
            ),
        )?;
        let defaults = match &raw.edge_defaults {
            Some(d) => {
                let d = d.get_ref();
                self.edge_kind(&d.controller, &d.dynamics, &d.custom, "edge_defaults")?
            }
            None => None,
        };
        let mut out = Vec::with_capacity(count);
        for (k, entry) in entries.iter().enumerate() {
            let id = k + 1;
            let own = match entry {
                Some(e) => {
                    let e = e.get_ref();
                    self.edge_kind(
                        &e.controller,
                        &e.dynamics,
                        &e.custom,
                        &format!("edge[{id}]"),
                    )?
                }
                None => None,
            };
            let spec = match own.or_else(|| defaults.clone()) {
                None => EdgeSpec::Plain,
                Some((kind, path)) => match kind {
                    EdgeKind::Controller(c) => {
                        self.edge_controller(c, &path, id, m_total, graph.n)?
                    }
                    EdgeKind::Dynamics(d) => self.dynamics(d, &path, id, q)?,
                    EdgeKind::Custom(c) if q > 1 => {
                        return Err(self.err(
                            &c.span(),
                            path,
                            format!(
                                "custom edges have q = 1 output, the plants have q = {q} (expected a built-in `controller` or `dynamics` on this edge)"
                            ),
                        ));
                    }
                    EdgeKind::Custom(c) => {
                        let cr = c.get_ref();
                        let parts = CustomParts {
                            command: &cr.command,
                            args: &cr.args,
                            working_dir: &cr.working_dir,
                            params: &cr.params,
                            feedthrough: &cr.feedthrough,
                            x0: &cr.x0,
                        };
                        EdgeSpec::Custom(self.custom(parts, &c.span(), &path)?)
                    }
                },
            };
            out.push(spec);
        }
        Ok(out)
    }

    /// The one edge kind given at `prefix` (at most one of controller, dynamics, custom).
    fn edge_kind<'r>(
        &self,
        controller: &'r Option<S<RawEdgeController>>,
        dynamics: &'r Option<S<RawDynamics>>,
        custom: &'r Option<S<RawCustom>>,
        prefix: &str,
    ) -> R<Option<(EdgeKind<'r>, String)>> {
        let mut given: Vec<(&str, Range<usize>, EdgeKind<'r>)> = Vec::new();
        if let Some(c) = controller {
            given.push(("controller", c.span(), EdgeKind::Controller(c)));
        }
        if let Some(d) = dynamics {
            given.push(("dynamics", d.span(), EdgeKind::Dynamics(d)));
        }
        if let Some(c) = custom {
            given.push(("custom", c.span(), EdgeKind::Custom(c)));
        }
        given.sort_by_key(|g| g.1.start);
        if given.len() > 1 {
            let (first, second) = (given[0].0, given[1].0);
            return Err(self.err(
                &given[1].1,
                join(prefix, second),
                format!(
                    "an edge takes at most one of `controller`, `dynamics`, `custom`: found both `{first}` and `{second}`"
                ),
            ));
        }
        Ok(given
            .pop()
            .map(|(name, _, kind)| (kind, join(prefix, name))))
    }

    fn edge_controller(
        &self,
        raw: &S<RawEdgeController>,
        prefix: &str,
        id: usize,
        m_total: usize,
        nodes: usize,
    ) -> R<EdgeSpec> {
        let (c, table) = (raw.get_ref(), raw.span());
        let mode_name = self.choose(
            &c.mode,
            &table,
            prefix,
            "mode",
            "edge controller mode",
            EDGE_MODES,
        )?;
        let what = format!("edge controller mode `{mode_name}`");
        let f = |key: &str| join(prefix, key);
        if mode_name == "none" {
            self.only(c.present(), &[], prefix, &what)?;
            return Ok(EdgeSpec::Plain);
        }
        let mode = controller_mode(mode_name);
        let mut allowed = vec![if mode.is_adaptive() { "delta" } else { "gain" }];
        if mode.has_internal_model() {
            allowed.push("zeta0");
        }
        if mode.is_adaptive() {
            allowed.push("kappa0");
        }
        self.only(c.present(), &allowed, prefix, &what)?;
        let delta = self.opt_num(&c.delta, &f("delta"), Want::Positive, 1.0)?;
        let gain = self.opt_num(&c.gain, &f("gain"), Want::NonNegative, 1.0)?;
        let kappa0 = self.opt_num(&c.kappa0, &f("kappa0"), Want::Finite, 0.0)?;
        let mut state0 = Vec::new();
        if mode.has_internal_model() {
            if nodes > DENSE_MAX_NODES {
                let span = c.mode.as_ref().map_or(table.clone(), |m| m.span());
                return Err(self.err(
                    &span,
                    f("mode"),
                    format!(
                        "mode `{mode_name}`: Theorem 2's internal model needs H = (B⁺ ⊗ I)R, a dense matrix computed from the dense N×N pseudo-inverse of L, supported up to {DENSE_MAX_NODES} nodes; the graph has {nodes} (expected at most {DENSE_MAX_NODES} nodes, or mode `{}`)",
                        if mode.is_adaptive() { "adaptive" } else { "static" }
                    ),
                ));
            }
            if m_total == 0 {
                let span = c.mode.as_ref().map_or(table.clone(), |m| m.span());
                return Err(self.err(
                    &span,
                    f("mode"),
                    format!(
                        "mode `{mode_name}`: Theorem 2's internal model needs at least one exosystem in the network (or use mode `{}`)",
                        if mode.is_adaptive() { "adaptive" } else { "static" }
                    ),
                ));
            }
            state0 = self.opt_init(
                &c.zeta0,
                &f("zeta0"),
                m_total,
                "m, the total dimension of all exosystems",
                STREAM_EDGE,
                id,
            )?;
        }
        if mode.is_adaptive() {
            state0.push(kappa0);
        }
        Ok(EdgeSpec::Controller {
            mode,
            delta,
            gain,
            state0,
        })
    }

    /// A dynamic edge: the family named by `model` checks its table
    /// ([`crate::edges`]); keys of the other families do not apply.
    fn dynamics(&self, raw: &S<RawDynamics>, prefix: &str, id: usize, q: usize) -> R<EdgeSpec> {
        let (d, table) = (raw.get_ref(), raw.span());
        let model = self.choose(
            &d.model,
            &table,
            prefix,
            "model",
            "edge dynamics model",
            edges::MODELS,
        )?;
        if let Some((key, span)) = edges::foreign_key(model, d) {
            return Err(self.err(
                &span,
                join(prefix, key),
                format!(
                    "`{key}` does not apply to edge dynamics model `{model}` (it takes {})",
                    edges::keys_of(model)
                ),
            ));
        }
        let cx = edges::Cx {
            checker: self,
            raw: d,
            prefix,
            table,
            id,
            q,
        };
        let (dynamics, adaptive_delta, state0) = edges::check(model, &cx)?;
        Ok(EdgeSpec::Dynamic {
            model: DynamicEdge {
                dynamics,
                adaptive_delta,
                q,
            },
            state0,
        })
    }
}

#[derive(Clone)]
enum EdgeKind<'r> {
    Controller(&'r S<RawEdgeController>),
    Dynamics(&'r S<RawDynamics>),
    Custom(&'r S<RawCustom>),
}
