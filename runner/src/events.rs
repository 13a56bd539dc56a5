//! `[[event]]` planned before a run: the topology of every interval between events (an edge
//! removed has weight 0 in the run and is left out of the theory's graph; a `set` is applied
//! to the file's text exactly as `run --set`, so it is validated exactly like one), and from
//! the differences between consecutive intervals' networks, each participant's changes
//! ([`cosync_core::event::Schedule`]) that both run modes apply at the same step boundary.
//!
//! Planning is linear in the number of events: a `set` re-validates the file's text with the
//! `[[event]]` tables blanked out (they were validated with the file; what a set can change is
//! the network), later sets of a key replace earlier ones, and intervals whose graph did not
//! change share one theory topology (a `set-state` changes no hypothesis).

use std::sync::Arc;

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
    /// The topology the theory judges: removed edges left out of the graph, no events.
    /// Consecutive intervals with the same graph and parameters share it.
    pub theory: Arc<Topology>,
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

/// `source` with its `[[event]]` tables blanked (each line of them left empty, so every other
/// line keeps its number and its columns for messages, and blank lines at the end dropped),
/// when that leaves valid TOML without an `event` key; else `source` itself. A table starts
/// at its `[[event]]` header line and ends before the next header line.
fn without_event_tables(source: &Source) -> Source {
    let mut text = String::with_capacity(source.text.len());
    let mut in_event = false;
    let mut blanked = false;
    for line in source.text.split_inclusive('\n') {
        let head = line.trim_start();
        if head.starts_with('[') {
            let name: String = head
                .trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or_default()
                .chars()
                .filter(|c| !c.is_whitespace())
                .collect();
            in_event = head.starts_with("[[") && name == "event";
        }
        if in_event {
            blanked = true;
            if line.ends_with('\n') {
                text.push('\n');
            }
        } else {
            text.push_str(line);
        }
    }
    text.truncate(text.trim_end().len());
    text.push('\n');
    let valid = blanked
        && toml::de::DeTable::parse(&text).is_ok_and(|t| !t.get_ref().contains_key("event"));
    if valid {
        Source {
            text,
            ..source.clone()
        }
    } else {
        source.clone()
    }
}

/// A combination of sets (key, value, in order) and removed edges.
type DerivedKey = (Vec<(String, String)>, Vec<bool>);

/// What a combination of sets and removed edges makes: the interval's topology, the run's
/// network and the theory's topology.
#[derive(Clone)]
struct Derived {
    topology: Arc<Topology>,
    network: Arc<Network>,
    theory: Arc<Topology>,
}

/// How many distinct combinations of `set` values [`plan`] keeps validated topologies of.
const SEEN_SETS: usize = 64;

/// Adds `set` to the overrides, dropping an earlier one of the same key: the later value
/// replaces it whole, so only the last of each key changes the result, and a run of many
/// `set` events re-applies each key once.
fn push_set(sets: &mut Vec<Set>, set: Set) {
    sets.retain(|s| s.path != set.path);
    sets.push(set);
}

/// `topology` without its events: what an interval's theory judges.
fn eventless(topology: &Topology) -> Topology {
    let mut t = topology.clone();
    t.events = Vec::new();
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
    let base = without_event_tables(source);
    let mut all_sets: Vec<Set> = Vec::new();
    for s in sets {
        push_set(&mut all_sets, s.clone());
    }
    let mut parsed = Arc::new(eventless(topology));
    // Sets that switch between a few values (a gain toggled) validate each combination once.
    let mut seen: std::collections::HashMap<DerivedKey, Derived> = Default::default();
    let mut network = Arc::new(Network::build(topology));
    let mut schedule: Schedule = vec![Vec::new(); network.participants.len()];
    let mut theory = Arc::clone(&parsed);
    let mut intervals = vec![Interval {
        from_step: 0,
        to_step: steps,
        cause: Vec::new(),
        theory: Arc::clone(&theory),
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
        let mut regraph = false;
        for e in &group {
            match &e.action {
                EventAction::RemoveEdge { edge } => {
                    removed[*edge] = true;
                    regraph = true;
                }
                EventAction::RestoreEdge { edge } => {
                    removed[*edge] = false;
                    regraph = true;
                }
                EventAction::Set { key, value } => {
                    push_set(
                        &mut all_sets,
                        Set {
                            path: key.clone(),
                            value: format!("{value:?}"),
                            origin: format!("{}: event `set {key}`", e.at),
                        },
                    );
                    reparse = true;
                }
                EventAction::SetState { .. } => {}
            }
        }
        let next = if reparse || regraph {
            let key = (
                all_sets
                    .iter()
                    .map(|s| (s.path.clone(), s.value.clone()))
                    .collect::<Vec<_>>(),
                removed.clone(),
            );
            let derived = match seen.get(&key) {
                Some(d) => d.clone(),
                None => {
                    let topology = if reparse {
                        eventless(&crate::overrides::parse(&base, &all_sets)?)
                    } else {
                        Topology::clone(&parsed)
                    };
                    let d = Derived {
                        network: Arc::new(Network::build(&zero_removed(&topology, &removed))),
                        theory: Arc::new(without_removed(&topology, &removed)),
                        topology: Arc::new(topology),
                    };
                    if seen.len() >= SEEN_SETS {
                        seen.clear();
                    }
                    seen.insert(key, d.clone());
                    d
                }
            };
            parsed = derived.topology;
            theory = derived.theory;
            derived.network
        } else {
            Arc::clone(&network)
        };
        let mut changes: Vec<Change> = (0..network.participants.len())
            .map(|_| Change {
                step,
                element: None,
                state: Vec::new(),
            })
            .collect();
        let same = Arc::ptr_eq(&network, &next);
        for (p, (old, new)) in network
            .participants
            .iter()
            .zip(&next.participants)
            .enumerate()
            .filter(|_| !same)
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
            theory: Arc::clone(&theory),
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
    // Intervals sharing a theory topology share its findings: analysed once.
    let mut known: Vec<(Arc<Topology>, Vec<String>)> = Vec::new();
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
            let findings = match known.iter().find(|(t, _)| Arc::ptr_eq(t, &iv.theory)) {
                Some((_, f)) => f.clone(),
                None => {
                    let f = crate::check::run_warnings(&crate::check::analyze(&iv.theory));
                    if known.len() >= SEEN_SETS {
                        known.clear();
                    }
                    known.push((Arc::clone(&iv.theory), f.clone()));
                    f
                }
            };
            (heading, findings)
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
