//! `[[event]]` planned before a run: the topology of every interval between events (an edge
//! removed has weight 0 in the run and is left out of the theory's graph; a `set` is applied
//! to the file's text exactly as `run --set`, so it is validated exactly like one), and from
//! the differences between consecutive intervals' networks, each participant's changes
//! ([`cosync_core::event::Schedule`]) that both run modes apply at the same step boundary.

use cosync_core::event::{Change, Schedule};
use cosync_core::network::Network;
use cosync_core::topology::{EventAction, EventSpec, Topology};

use crate::load::Source;
use crate::overrides::Set;

/// Why the events of a topology cannot be run (exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum EventError {
    #[error(transparent)]
    Override(#[from] crate::overrides::OverrideError),
    #[error("{at}: event `{action}`: {why}")]
    Refused {
        at: String,
        action: String,
        why: String,
    },
}

/// The stretch of a run between two event boundaries.
#[derive(Clone, Debug)]
pub struct Interval {
    pub from_step: u64,
    /// Exclusive.
    pub to_step: u64,
    /// The events that started it (none for the first).
    pub cause: Vec<String>,
    /// The topology the theory judges: removed edges left out of the graph.
    pub theory: Topology,
}

/// The intervals and the participants' changes of a topology with events.
#[derive(Clone, Debug)]
pub struct Planned {
    pub intervals: Vec<Interval>,
    pub schedule: Schedule,
    pub events: Vec<EventSpec>,
}

/// `topology` (as parsed from `source` with `sets`) with the removed edges at weight 0.
fn zero_removed(topology: &Topology, removed: &[bool]) -> Topology {
    let mut t = topology.clone();
    for (g, e) in t.graph.edges.iter_mut().enumerate() {
        if removed[g] {
            e.weight = 0.0;
        }
    }
    t
}

/// `topology` without the removed edges, for the theory (connectivity, λ2).
fn without_removed(topology: &Topology, removed: &[bool]) -> Topology {
    let mut t = topology.clone();
    let keep: Vec<bool> = removed.iter().map(|r| !r).collect();
    let mut k = keep.iter();
    t.graph.edges.retain(|_| *k.next().unwrap_or(&true));
    let mut k = keep.iter();
    t.edges.retain(|_| *k.next().unwrap_or(&true));
    t
}

/// Plans the events of `topology` over `steps` steps (`None` without events). `source` and
/// `sets` are what `topology` was parsed from, so that a `set` event edits the same text.
pub fn plan(
    source: &Source,
    sets: &[Set],
    topology: &Topology,
    steps: u64,
) -> Result<Option<Planned>, EventError> {
    if topology.events.is_empty() {
        return Ok(None);
    }
    let n_edges = topology.graph.n_edges();
    let mut removed = vec![false; n_edges];
    let mut all_sets: Vec<Set> = sets.to_vec();
    let mut parsed = topology.clone();
    let mut network = Network::build(topology);
    let mut schedule: Schedule = vec![Vec::new(); network.participants.len()];
    let mut intervals = vec![Interval {
        from_step: 0,
        to_step: steps,
        cause: Vec::new(),
        theory: topology.clone(),
    }];
    let events: Vec<&EventSpec> = topology.events.iter().filter(|e| e.step < steps).collect();
    let mut i = 0;
    while i < events.len() {
        let step = events[i].step;
        let group: Vec<&EventSpec> = events[i..]
            .iter()
            .take_while(|e| e.step == step)
            .copied()
            .collect();
        i += group.len();
        let mut reparse = false;
        for e in &group {
            match &e.action {
                EventAction::RemoveEdge { edge } => removed[*edge] = true,
                EventAction::RestoreEdge { edge } => removed[*edge] = false,
                EventAction::Set { key, value } => {
                    all_sets.push(Set {
                        path: key.clone(),
                        value: format!("{value:?}"),
                        origin: format!("{}: event `set {key}`", e.at),
                    });
                    reparse = true;
                }
                EventAction::SetState { .. } => {}
            }
        }
        if reparse {
            parsed = crate::overrides::parse(source, &all_sets)?;
        }
        let next = Network::build(&zero_removed(&parsed, &removed));
        let mut changes: Vec<Change> = (0..network.participants.len())
            .map(|_| Change {
                step,
                element: None,
                state: Vec::new(),
            })
            .collect();
        for (p, (old, new)) in network
            .participants
            .iter()
            .zip(&next.participants)
            .enumerate()
        {
            if old.element == new.element {
                continue;
            }
            let refuse = |why: String| {
                let e = group[0];
                EventError::Refused {
                    at: e.at.to_string(),
                    action: e.action.describe(),
                    why,
                }
            };
            if old.inputs != new.inputs || old.name != new.name {
                return Err(refuse(format!(
                    "it changes how {} is wired; an event may change values, not the network",
                    old.name
                )));
            }
            let (Some(a), Some(b)) = (old.element.build(), new.element.build()) else {
                return Err(refuse(format!(
                    "it changes {}, a custom agent; events change built-in participants only",
                    old.name
                )));
            };
            if a.state_names() != b.state_names()
                || a.output_names() != b.output_names()
                || a.signal_names() != b.signal_names()
                || a.feedthrough() != b.feedthrough()
            {
                return Err(refuse(format!(
                    "it changes the states, outputs or feedthrough of {}; an event may change values, not a participant's shape",
                    old.name
                )));
            }
            changes[p].element = Some(new.element.clone());
        }
        for e in &group {
            if let EventAction::SetState {
                participant,
                state,
                op,
            } = &e.action
            {
                let refuse = |why: String| EventError::Refused {
                    at: e.at.to_string(),
                    action: e.action.describe(),
                    why,
                };
                let p = next
                    .participants
                    .iter()
                    .position(|q| &q.name == participant)
                    .ok_or_else(|| refuse(format!("no participant {participant}")))?;
                let Some(element) = next.participants[p].element.build() else {
                    return Err(refuse(format!(
                        "{participant} is a custom agent; set-state works on built-in participants"
                    )));
                };
                let names = element.state_names();
                let k = names.iter().position(|n| n == state).ok_or_else(|| {
                    refuse(format!(
                        "{participant} has no state `{state}` (its states: {})",
                        names.join(", ")
                    ))
                })?;
                changes[p].state.push((k, *op));
            }
        }
        for (p, c) in changes.into_iter().enumerate() {
            if c.element.is_some() || !c.state.is_empty() {
                schedule[p].push(c);
            }
        }
        if let Some(last) = intervals.last_mut() {
            last.to_step = step;
        }
        intervals.push(Interval {
            from_step: step,
            to_step: steps,
            cause: group
                .iter()
                .map(|e| format!("{} at t = {}", e.action.describe(), e.t))
                .collect(),
            theory: without_removed(&parsed, &removed),
        });
        network = next;
    }
    Ok(Some(Planned {
        intervals,
        schedule,
        events: events.into_iter().cloned().collect(),
    }))
}

/// The theory's findings for each interval, worded as `check` and `run` word them:
/// `(heading, findings)`, the heading naming the interval and the events that started it.
pub fn interval_findings(planned: &Planned, h: f64) -> Vec<(String, Vec<String>)> {
    planned
        .intervals
        .iter()
        .enumerate()
        .map(|(k, iv)| {
            let span = format!(
                "interval {} (t in [{}, {}) s)",
                k + 1,
                iv.from_step as f64 * h,
                iv.to_step as f64 * h
            );
            let heading = if iv.cause.is_empty() {
                format!("{span}, before any event")
            } else {
                format!("{span}, after {}", iv.cause.join(", "))
            };
            let analysis = crate::check::analyze(&iv.theory);
            (heading, crate::check::run_warnings(&analysis))
        })
        .collect()
}

/// `check`'s section on the intervals between events, and whether every interval's
/// hypotheses hold.
pub fn interval_report(planned: &Planned, h: f64) -> (String, bool) {
    let mut out = String::from("events: the hypotheses in each interval between events\n");
    let mut hold = true;
    for (heading, findings) in interval_findings(planned, h) {
        if findings.is_empty() {
            out.push_str(&format!("  {heading}: the hypotheses hold\n"));
        } else {
            hold = false;
            for f in findings {
                out.push_str(&format!("  {heading}: breaks: {f}\n"));
            }
        }
    }
    (out, hold)
}
