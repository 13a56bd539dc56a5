//! `[[event]]`: scheduled changes during a run, validated against the simulation and graph
//! (a time that is a whole number of steps inside the run, an edge that exists, a participant
//! that exists). What a `set` key means is checked by the coordinator, which applies it to the
//! file's text exactly as `run --set` does.

use super::raw::*;
use super::spec::*;
use super::validate::{Checker, R, Want};
use crate::graph::Graph;

const ACTIONS: &str = "`remove-edge`, `restore-edge`, `set` or `set-state`";

impl Checker<'_> {
    pub(super) fn events(
        &self,
        raw: &RawTopology,
        sim: &Simulation,
        graph: &Graph,
        nodes: &[NodeSpec],
        edges: &[EdgeSpec],
    ) -> R<Vec<EventSpec>> {
        let Some(list) = &raw.event else {
            return Ok(Vec::new());
        };
        let mut out = Vec::with_capacity(list.len());
        for (k, entry) in list.iter().enumerate() {
            let field = format!("event[{}]", k + 1);
            let e = entry.get_ref();
            let span = entry.span();
            let Some(t_raw) = &e.t else {
                return Err(self.missing(
                    &span,
                    field.clone(),
                    "t",
                    "the event's time, a multiple of h",
                ));
            };
            let t = self.num(t_raw, &format!("{field}.t"), Want::Positive)?;
            let ratio = t / sim.h;
            let step = ratio.round();
            if (step * sim.h - t).abs() > 1e-9 * t.max(sim.h) {
                return Err(self.err(
                    &t_raw.span(),
                    format!("{field}.t"),
                    format!(
                        "an event's t must be a whole number of steps: t / h = {ratio} (expected a multiple of h = {})",
                        sim.h
                    ),
                ));
            }
            if step < 1.0 || step >= sim.steps as f64 {
                return Err(self.err(
                    &t_raw.span(),
                    format!("{field}.t"),
                    format!(
                        "expected a time after 0 and before t_end = {}, found {t}",
                        sim.t_end
                    ),
                ));
            }
            let Some(action_raw) = &e.action else {
                return Err(self.missing(&span, field.clone(), "action", ACTIONS));
            };
            let action_name = action_raw.get_ref().as_str();
            let allowed: &[&str] = match action_name {
                "remove-edge" | "restore-edge" => &["edge"],
                "set" => &["key", "value"],
                "set-state" => &["participant", "state", "value", "add"],
                other => {
                    return Err(self.err(
                        &action_raw.span(),
                        format!("{field}.action"),
                        format!("expected {ACTIONS}, found `{other}`"),
                    ));
                }
            };
            let present: [(&str, Option<std::ops::Range<usize>>); 6] = [
                ("edge", e.edge.as_ref().map(|v| v.span())),
                ("key", e.key.as_ref().map(|v| v.span())),
                ("value", e.value.as_ref().map(|v| v.span())),
                ("participant", e.participant.as_ref().map(|v| v.span())),
                ("state", e.state.as_ref().map(|v| v.span())),
                ("add", e.add.as_ref().map(|v| v.span())),
            ];
            for (name, sp) in &present {
                if let Some(sp) = sp
                    && !allowed.contains(name)
                {
                    return Err(self.err(
                        sp,
                        format!("{field}.{name}"),
                        format!(
                            "`{name}` does not belong to action `{action_name}` (it takes {})",
                            allowed
                                .iter()
                                .map(|a| format!("`{a}`"))
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    ));
                }
            }
            let need = |name: &str, what: &str| self.missing(&span, field.clone(), name, what);
            let action = match action_name {
                "remove-edge" | "restore-edge" => {
                    let Some(edge) = &e.edge else {
                        return Err(need("edge", "the edge's id (1-based)"));
                    };
                    let n = graph.n_edges() as i64;
                    let g = self.int(
                        edge,
                        &format!("{field}.edge"),
                        1,
                        n.max(1),
                        &format!("an edge id from 1 to {n}"),
                    )? as usize
                        - 1;
                    if action_name == "remove-edge" {
                        EventAction::RemoveEdge { edge: g }
                    } else {
                        EventAction::RestoreEdge { edge: g }
                    }
                }
                "set" => {
                    let Some(key) = &e.key else {
                        return Err(need(
                            "key",
                            "a dotted path as for `run --set`, e.g. \"node[2].plant.nu\"",
                        ));
                    };
                    let Some(value) = &e.value else {
                        return Err(need("value", "the new value, a number"));
                    };
                    let k = key.get_ref().trim();
                    if k.is_empty() || k.starts_with("simulation") || k.starts_with("event") {
                        return Err(self.err(
                            &key.span(),
                            format!("{field}.key"),
                            format!(
                                "expected a parameter of a participant (e.g. \"node[2].plant.nu\", \"graph.edges[1].weight\"), found \"{k}\""
                            ),
                        ));
                    }
                    EventAction::Set {
                        key: k.to_string(),
                        value: self.num(value, &format!("{field}.value"), Want::Finite)?,
                    }
                }
                _ => {
                    let Some(p) = &e.participant else {
                        return Err(need(
                            "participant",
                            "a participant's name, e.g. \"node1\", \"exo2\", \"edge3\"",
                        ));
                    };
                    let Some(state) = &e.state else {
                        return Err(need("state", "a state component's name, e.g. \"x1\""));
                    };
                    let name = p.get_ref().trim();
                    if let Some(why) = participant_problem(name, nodes, edges) {
                        return Err(self.err(&p.span(), format!("{field}.participant"), why));
                    }
                    let op = match (&e.value, &e.add) {
                        (Some(v), None) => {
                            StateOp::Set(self.num(v, &format!("{field}.value"), Want::Finite)?)
                        }
                        (None, Some(a)) => {
                            StateOp::Add(self.num(a, &format!("{field}.add"), Want::Finite)?)
                        }
                        (Some(_), Some(a)) => {
                            return Err(self.err(
                                &a.span(),
                                format!("{field}.add"),
                                "expected one of `value` (set the state) and `add` (an impulse), not both",
                            ));
                        }
                        (None, None) => {
                            return Err(need(
                                "value",
                                "`value` (the new state) or `add` (an impulse added to it)",
                            ));
                        }
                    };
                    EventAction::SetState {
                        participant: name.to_string(),
                        state: state.get_ref().trim().to_string(),
                        op,
                    }
                }
            };
            out.push(EventSpec {
                t,
                step: step as u64,
                action,
                at: self.ix.location(t_raw.span().start),
            });
        }
        out.sort_by_key(|e| e.step);
        Ok(out)
    }
}

/// Why `name` is no participant of this topology (`None` if it is one).
fn participant_problem(name: &str, nodes: &[NodeSpec], edges: &[EdgeSpec]) -> Option<String> {
    let number = |prefix: &str| {
        name.strip_prefix(prefix)
            .and_then(|n| n.parse::<usize>().ok())
            .filter(|&n| n >= 1)
    };
    let ok = if let Some(i) = number("node") {
        i <= nodes.len()
    } else if let Some(i) = number("exo") {
        nodes.get(i - 1).is_some_and(|n| n.exosystem.is_some())
    } else if let Some(g) = number("edge") {
        edges.get(g - 1).is_some_and(EdgeSpec::is_element)
    } else {
        false
    };
    (!ok).then(|| {
        format!(
            "expected a participant of this topology (node1..node{}, exo<i> of a node with an exosystem, edge<g> of an edge with an element), found \"{name}\"",
            nodes.len()
        )
    })
}
