//! `[[block]]` and `[[connection]]`: built-in blocks and the signals that join them to each
//! other and to the paper network (docs/blocks.md). Checked here: every block's kind and
//! parameters, unique names that cannot be mistaken for the network's participants, every
//! connection from an output that exists to an input that exists, every block input driven
//! exactly once. Feedthrough cycles are found with the whole network's schedule.

use super::raw::*;
use super::spec::*;
use super::validate::{Checker, R, Want, list, show};
use crate::blocks::Block;
use std::ops::Range;

impl Checker<'_> {
    pub(super) fn blocks(&self, raw: &RawTopology, sim: &Simulation) -> R<Vec<BlockSpec>> {
        let Some(entries) = &raw.block else {
            return Ok(Vec::new());
        };
        let mut out: Vec<BlockSpec> = Vec::with_capacity(entries.len());
        for (k, entry) in entries.iter().enumerate() {
            let field = format!("block[{}]", k + 1);
            let b = entry.get_ref();
            let span = entry.span();
            let Some(name_raw) = &b.name else {
                return Err(self.missing(
                    &span,
                    format!("{field}.name"),
                    "name",
                    "the block's name, e.g. `sat1`",
                ));
            };
            let name = name_raw.get_ref().clone();
            if let Some(why) = block_name_problem(&name) {
                return Err(self.err(&name_raw.span(), format!("{field}.name"), why));
            }
            if out.iter().any(|o| o.name == name) {
                return Err(self.err(
                    &name_raw.span(),
                    format!("{field}.name"),
                    format!("a block named `{name}` exists already: expected a unique name"),
                ));
            }
            let kind = self.choose(&b.kind, &span, &field, "kind", "block kind", &Block::KINDS)?;
            let block = self.block_kind(b, kind, &span, &field, sim)?;
            let states = block.state_names().len();
            let x0 = match &b.x0 {
                // An FMU's state count is in its modelDescription.xml: checked by the agent
                // against the FMU's states (empty: the FMU's own initial state).
                Some(v) if matches!(block, Block::Fmu(_)) => {
                    self.vector(v, &format!("{field}.x0"), None)?
                }
                Some(v) => self.vector(
                    v,
                    &format!("{field}.x0"),
                    Some((states, "the block's initial state")),
                )?,
                None => vec![0.0; states],
            };
            out.push(BlockSpec {
                name,
                block,
                x0,
                at: self.ix.location(name_raw.span().start),
            });
        }
        Ok(out)
    }

    /// The block of `kind` from its entry's parameters (other kinds' keys do not apply).
    fn block_kind(
        &self,
        b: &RawBlock,
        kind: &str,
        span: &Range<usize>,
        field: &str,
        sim: &Simulation,
    ) -> R<Block> {
        let f = |key: &str| format!("{field}.{key}");
        let what = format!("a `{kind}` block");
        let need = |v: &Option<S<Num>>, key: &str, want: Want, expected: &str| match v {
            Some(v) => self.num(v, &f(key), want),
            None => Err(self.missing(span, f(key), key, expected)),
        };
        let opt = |v: &Option<S<Num>>, key: &str, default: f64| {
            self.opt_num(v, &f(key), Want::Finite, default)
        };
        let allowed: &[&str] = match kind {
            "gain" => &["k"],
            "sum" => &["weights"],
            "saturation" => &["lo", "hi"],
            "lag" => &["tau", "k", "x0"],
            "delay" => &["steps", "initial"],
            "step" => &["at", "before", "after"],
            "sine" => &["amplitude", "omega", "phase", "offset"],
            "fmu" => &["path", "inputs", "outputs", "parameters", "x0"],
            _ => &["t", "y"],
        };
        self.only(b.present(), allowed, field, &what)?;
        Ok(match kind {
            "gain" => Block::Gain {
                k: need(&b.k, "k", Want::Finite, "the gain, a number")?,
            },
            "sum" => {
                let Some(w) = &b.weights else {
                    return Err(self.missing(
                        span,
                        f("weights"),
                        "weights",
                        "one weight per input, e.g. `[1, -1]` for u1 - u2",
                    ));
                };
                let weights = self.vector(w, &f("weights"), None)?;
                if weights.is_empty() {
                    return Err(self.err(
                        &w.span(),
                        f("weights"),
                        "expected at least one weight (one per input), found none",
                    ));
                }
                Block::Sum { weights }
            }
            "saturation" => {
                let lo = need(&b.lo, "lo", Want::Finite, "the lower limit, a number")?;
                let hi = need(&b.hi, "hi", Want::Finite, "the upper limit, a number > lo")?;
                if hi <= lo {
                    let at = b.hi.as_ref().map_or(span.clone(), |v| v.span());
                    return Err(self.err(
                        &at,
                        f("hi"),
                        format!("expected a number > lo = {}, found {}", show(lo), show(hi)),
                    ));
                }
                Block::Saturation { lo, hi }
            }
            "lag" => Block::Lag {
                tau: need(
                    &b.tau,
                    "tau",
                    Want::Positive,
                    "the time constant, a number > 0",
                )?,
                k: opt(&b.k, "k", 1.0)?,
            },
            "delay" => {
                let Some(steps_raw) = &b.steps else {
                    return Err(self.missing(
                        span,
                        f("steps"),
                        "steps",
                        "the delay in whole steps of h, an integer >= 1",
                    ));
                };
                let steps = self.int(
                    steps_raw,
                    &f("steps"),
                    1,
                    1 << 20,
                    "an integer in 1..=1048576",
                )?;
                if sim.method.is_adaptive() {
                    return Err(self.err(
                        &steps_raw.span(),
                        f("steps"),
                        format!(
                            "a delay of whole steps needs a fixed step: simulation.method = `{}` is adaptive (expected one of `euler`, `heun`, `rk3`, `rk4`)",
                            sim.method.name()
                        ),
                    ));
                }
                Block::Delay {
                    steps: steps as u64,
                    initial: opt(&b.initial, "initial", 0.0)?,
                }
            }
            "step" => Block::Step {
                at: need(&b.at, "at", Want::Finite, "the time of the step, a number")?,
                before: opt(&b.before, "before", 0.0)?,
                after: opt(&b.after, "after", 1.0)?,
            },
            "sine" => Block::Sine {
                amplitude: opt(&b.amplitude, "amplitude", 1.0)?,
                omega: need(
                    &b.omega,
                    "omega",
                    Want::Finite,
                    "the angular frequency in rad per unit time, a number",
                )?,
                phase: opt(&b.phase, "phase", 0.0)?,
                offset: opt(&b.offset, "offset", 0.0)?,
            },
            "fmu" => Block::Fmu(Box::new(self.fmu_block(b, span, field)?)),
            _ => self.table(b, span, field)?,
        })
    }

    /// A `table` block: `t` strictly increasing, `y` of the same length.
    fn table(&self, b: &RawBlock, span: &Range<usize>, field: &str) -> R<Block> {
        let f = |key: &str| format!("{field}.{key}");
        let (Some(t_raw), Some(y_raw)) = (&b.t, &b.y) else {
            let key = if b.t.is_none() { "t" } else { "y" };
            return Err(self.missing(
                span,
                f(key),
                key,
                "the table's times `t` (strictly increasing) and values `y`, arrays of the same length",
            ));
        };
        let t = self.vector(t_raw, &f("t"), None)?;
        if t.is_empty() {
            return Err(self.err(
                &t_raw.span(),
                f("t"),
                "expected at least one time, found none",
            ));
        }
        let y = self.vector(y_raw, &f("y"), Some((t.len(), "one value per time in `t`")))?;
        if let Some(k) = t.windows(2).position(|w| w[1] <= w[0]) {
            return Err(self.err(
                &t_raw.get_ref()[k + 1].span(),
                format!("{field}.t[{}]", k + 2),
                format!(
                    "expected strictly increasing times: {} follows {}",
                    show(t[k + 1]),
                    show(t[k])
                ),
            ));
        }
        Ok(Block::Table { t, y })
    }

    pub(super) fn connections(
        &self,
        raw: &RawTopology,
        graph: &crate::graph::Graph,
        blocks: &[BlockSpec],
        nodes: &[NodeSpec],
        edges: &[EdgeSpec],
        q: usize,
    ) -> R<Vec<ConnectionSpec>> {
        let Some(entries) = &raw.connection else {
            return Ok(Vec::new());
        };
        let mut out: Vec<ConnectionSpec> = Vec::with_capacity(entries.len());
        for (k, entry) in entries.iter().enumerate() {
            let field = format!("connection[{}]", k + 1);
            let c = entry.get_ref();
            let span = entry.span();
            let (Some(from), Some(to)) = (&c.from, &c.to) else {
                let key = if c.from.is_none() { "from" } else { "to" };
                return Err(self.missing(
                    &span,
                    format!("{field}.{key}"),
                    key,
                    "`from = \"a.y\"` (an output) and `to = \"b.u\"` (an input)",
                ));
            };
            let names = Names {
                blocks,
                nodes,
                edges,
                graph,
            };
            let source = names
                .source(from.get_ref())
                .map_err(|why| self.err(&from.span(), format!("{field}.from"), why.to_string()))?;
            let sink = names
                .sink(to.get_ref())
                .map_err(|why| self.err(&to.span(), format!("{field}.to"), why.to_string()))?;
            let touches_network =
                !matches!(source, Source::Block { .. }) || !matches!(sink, Sink::Block { .. });
            if touches_network && q != 1 {
                return Err(self.err(
                    &from.span(),
                    field,
                    format!(
                        "blocks connect to the network's signals only when every output is a scalar (q = 1); this network has q = {q}"
                    ),
                ));
            }
            let taken = out.iter().find(|o| match (o.to, sink) {
                (Sink::Block { .. }, Sink::Block { .. })
                | (Sink::Edge(_), Sink::Edge(_))
                | (Sink::Carried { .. }, Sink::Carried { .. }) => o.to == sink,
                _ => false,
            });
            if let Some(first) = taken {
                return Err(self.err(
                    &to.span(),
                    format!("{field}.to"),
                    format!(
                        "`{}` is driven already (by the connection at {}): an input takes one connection",
                        to.get_ref(),
                        first.at
                    ),
                ));
            }
            out.push(ConnectionSpec {
                from: source,
                to: sink,
                at: self.ix.location(from.span().start),
            });
        }
        // Every block input is driven.
        for (b, block) in blocks.iter().enumerate() {
            for (input, name) in block.block.input_names().iter().enumerate() {
                let driven = out.iter().any(|c| c.to == Sink::Block { block: b, input });
                if !driven {
                    let at = raw
                        .block
                        .as_ref()
                        .and_then(|e| e[b].get_ref().name.as_ref());
                    return Err(self.err(
                        &at.map_or(0..0, |n| n.span()),
                        format!("block[{}]", b + 1),
                        format!(
                            "input `{}.{name}` is not connected: expected a `[[connection]]` with `to = \"{}.{name}\"`",
                            block.name, block.name
                        ),
                    ));
                }
            }
        }
        Ok(out)
    }
}

/// A block's name may not look like a network participant's (`node3`, `exo1`, `edge2`) or
/// contain the `.` that separates it from its signal.
fn block_name_problem(name: &str) -> Option<String> {
    let valid = name
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if !valid {
        return Some(format!(
            "expected a name of letters, digits, `_` and `-` that starts with a letter or `_`, found {name:?}"
        ));
    }
    for prefix in ["node", "exo", "edge"] {
        if let Some(rest) = name.strip_prefix(prefix)
            && !rest.is_empty()
            && rest.chars().all(|c| c.is_ascii_digit())
        {
            return Some(format!(
                "`{name}` is the name of a network participant: expected another name"
            ));
        }
    }
    None
}

/// Why a connection's `from` or `to` names nothing it can use.
#[derive(Debug, thiserror::Error)]
enum Unusable {
    #[error(
        "expected `participant.{role}` such as `node1.{example}` or `sat1.{example}`, found {text:?}"
    )]
    Malformed {
        text: String,
        role: &'static str,
        example: &'static str,
    },
    #[error(
        "no `{name}`: the network has {count} {prefix}{} ({prefix}1 … {prefix}{count})",
        if *count == 1 { "" } else { "s" }
    )]
    NoSuch {
        name: String,
        prefix: &'static str,
        count: usize,
    },
    #[error("no `{name}`: node {node} has no exosystem")]
    NoExosystem { name: String, node: usize },
    #[error("`{participant}` has no output `{signal}` (its output is `{has}`)")]
    NoOutput {
        participant: String,
        signal: String,
        has: &'static str,
    },
    #[error(
        "no block or network participant named `{name}` (blocks: {}; the network's are node<i>, edge<g>, exo<i>)",
        if known.is_empty() { "none".to_string() } else { names(known) }
    )]
    NoBlock { name: String, known: Vec<String> },
    #[error(
        "`{name}` has no element (a plain weighted edge computes no `v`): expected an edge with a controller, dynamics or a custom agent"
    )]
    PlainEdge { name: String },
    #[error(
        "block `{block}` has no output `{signal}` (its outputs: {})",
        names(outputs)
    )]
    NoBlockOutput {
        block: String,
        signal: String,
        outputs: Vec<String>,
    },
    #[error(
        "`{participant}` has no input `{signal}`: a block drives a node through `{participant}.u`, added to its plant input"
    )]
    NodeInput { participant: String, signal: String },
    #[error(
        "`{participant}` joins nodes {i} and {j}: expected `{participant}.y{i}` or `{participant}.y{j}`, found `{participant}.{signal}`"
    )]
    NotAnEnd {
        participant: String,
        signal: String,
        i: usize,
        j: usize,
    },
    #[error(
        "`{participant}` has no input `{signal}`: a block replaces what the edge carries through `{participant}.y{i}` or `{participant}.y{j}` (a node's output), or `{participant}.v` (its element's signal)"
    )]
    EdgeInput {
        participant: String,
        signal: String,
        i: usize,
        j: usize,
    },
    #[error("`{participant}` has no inputs: an exosystem is autonomous")]
    ExosystemInput { participant: String },
    #[error("block `{block}` has no inputs (a `{kind}` block is a source)")]
    Source { block: String, kind: &'static str },
    #[error(
        "block `{block}` has no input `{signal}` (its inputs: {})",
        names(inputs)
    )]
    NoBlockInput {
        block: String,
        signal: String,
        inputs: Vec<String>,
    },
}

fn names(names: &[String]) -> String {
    list(&names.iter().map(String::as_str).collect::<Vec<_>>())
}

/// The names a connection may use.
struct Names<'a> {
    blocks: &'a [BlockSpec],
    graph: &'a crate::graph::Graph,
    nodes: &'a [NodeSpec],
    edges: &'a [EdgeSpec],
}

impl Names<'_> {
    /// `participant.signal` split at its one `.`.
    fn split<'s>(&self, text: &'s str, role: &'static str) -> Result<(&'s str, &'s str), Unusable> {
        match text.split_once('.') {
            Some((p, s)) if !p.is_empty() && !s.is_empty() && !s.contains('.') => Ok((p, s)),
            _ => Err(Unusable::Malformed {
                text: text.to_string(),
                role,
                example: if role == "output" { "y" } else { "u" },
            }),
        }
    }

    /// `node<i>` (1-based) → i - 1, when it exists.
    fn numbered(
        &self,
        name: &str,
        prefix: &'static str,
        count: usize,
    ) -> Option<Result<usize, Unusable>> {
        let digits = name.strip_prefix(prefix)?;
        if digits.is_empty() || !digits.chars().all(|c| c.is_ascii_digit()) {
            return None;
        }
        Some(match digits.parse::<usize>() {
            Ok(k) if (1..=count).contains(&k) => Ok(k - 1),
            _ => Err(Unusable::NoSuch {
                name: name.to_string(),
                prefix,
                count,
            }),
        })
    }

    fn block(&self, name: &str) -> Result<usize, Unusable> {
        self.blocks
            .iter()
            .position(|b| b.name == name)
            .ok_or_else(|| Unusable::NoBlock {
                name: name.to_string(),
                known: self.blocks.iter().map(|b| b.name.clone()).collect(),
            })
    }

    fn edge_element(&self, g: usize, name: &str) -> Result<usize, Unusable> {
        if self.edges[g].is_element() {
            Ok(g)
        } else {
            Err(Unusable::PlainEdge {
                name: name.to_string(),
            })
        }
    }

    fn source(&self, text: &str) -> Result<Source, Unusable> {
        let (p, s) = self.split(text, "output")?;
        let wrong = |has: &'static str| Unusable::NoOutput {
            participant: p.to_string(),
            signal: s.to_string(),
            has,
        };
        if let Some(i) = self.numbered(p, "node", self.nodes.len()) {
            let i = i?;
            return if s == "y" {
                Ok(Source::Node(i))
            } else {
                Err(wrong("y"))
            };
        }
        if let Some(g) = self.numbered(p, "edge", self.edges.len()) {
            let g = self.edge_element(g?, p)?;
            return if s == "v" {
                Ok(Source::Edge(g))
            } else {
                Err(wrong("v"))
            };
        }
        if let Some(i) = self.numbered(p, "exo", self.nodes.len()) {
            let i = i?;
            if self.nodes[i].exosystem.is_none() {
                return Err(Unusable::NoExosystem {
                    name: p.to_string(),
                    node: i + 1,
                });
            }
            return if s == "d" {
                Ok(Source::Exosystem(i))
            } else {
                Err(wrong("d"))
            };
        }
        let block = self.block(p)?;
        let outputs = self.blocks[block].block.output_names();
        match outputs.iter().position(|o| o == s) {
            Some(output) => Ok(Source::Block { block, output }),
            None => Err(Unusable::NoBlockOutput {
                block: p.to_string(),
                signal: s.to_string(),
                outputs,
            }),
        }
    }

    fn sink(&self, text: &str) -> Result<Sink, Unusable> {
        let (p, s) = self.split(text, "input")?;
        if let Some(i) = self.numbered(p, "node", self.nodes.len()) {
            let i = i?;
            return if s == "u" {
                Ok(Sink::Node(i))
            } else {
                Err(Unusable::NodeInput {
                    participant: p.to_string(),
                    signal: s.to_string(),
                })
            };
        }
        if let Some(g) = self.numbered(p, "edge", self.edges.len()) {
            let g = g?;
            let e = self.graph.edges[g];
            let (i, j) = (e.i + 1, e.j + 1);
            if let Some(node) = s.strip_prefix('y').and_then(|k| k.parse::<usize>().ok()) {
                return if node == i || node == j {
                    Ok(Sink::Carried {
                        edge: g,
                        node: node - 1,
                    })
                } else {
                    Err(Unusable::NotAnEnd {
                        participant: p.to_string(),
                        signal: s.to_string(),
                        i,
                        j,
                    })
                };
            }
            if s == "v" {
                return Ok(Sink::Edge(self.edge_element(g, p)?));
            }
            return Err(Unusable::EdgeInput {
                participant: p.to_string(),
                signal: s.to_string(),
                i,
                j,
            });
        }
        if self.numbered(p, "exo", self.nodes.len()).is_some() {
            return Err(Unusable::ExosystemInput {
                participant: p.to_string(),
            });
        }
        let block = self.block(p)?;
        let inputs = self.blocks[block].block.input_names();
        match inputs.iter().position(|i| i == s) {
            Some(input) => Ok(Sink::Block { block, input }),
            None if inputs.is_empty() => Err(Unusable::Source {
                block: p.to_string(),
                kind: self.blocks[block].block.kind(),
            }),
            None => Err(Unusable::NoBlockInput {
                block: p.to_string(),
                signal: s.to_string(),
                inputs,
            }),
        }
    }
}
