//! `check`'s lines about `[[block]]`s and `[[connection]]`s: what each block computes and
//! where each connection goes, in the words of docs/blocks.md, and that the paper's results
//! are judged on the network without them.

use cosync_core::blocks::Block;
use cosync_core::topology::{Sink, Source, Topology};

/// The lines (without indentation), empty for a topology without blocks or connections.
pub fn lines(topology: &Topology) -> Vec<String> {
    if topology.blocks.is_empty() && topology.connections.is_empty() {
        return Vec::new();
    }
    let blocks: Vec<String> = topology
        .blocks
        .iter()
        .map(|b| format!("{} ({})", b.name, describe(&b.block)))
        .collect();
    let mut out = vec![format!("blocks: {}", blocks.join(", "))];
    for c in &topology.connections {
        out.push(format!(
            "connection: {} → {}",
            source(topology, c.from),
            sink(topology, c.to)
        ));
    }
    if topology
        .connections
        .iter()
        .any(|c| !matches!(c.to, Sink::Block { .. }))
    {
        out.push(
            "blocks drive the network: the result below is judged on the network without them"
                .to_string(),
        );
    }
    out
}

fn describe(b: &Block) -> String {
    match b {
        Block::Gain { k } => format!("gain, y = {k}·u"),
        Block::Sum { weights } => {
            let terms: Vec<String> = weights
                .iter()
                .enumerate()
                .map(|(k, w)| format!("{w}·u{}", k + 1))
                .collect();
            format!("sum, y = {}", terms.join(" + "))
        }
        Block::Saturation { lo, hi } => format!("saturation to [{lo}, {hi}]"),
        Block::Lag { tau, k } => format!("lag, ẋ = ({k}·u − x)/{tau}"),
        Block::Delay { steps, initial } => format!(
            "delay of {steps} step{}, {initial} before",
            if *steps == 1 { "" } else { "s" }
        ),
        Block::Step { at, before, after } => format!("step from {before} to {after} at t = {at}"),
        Block::Sine {
            amplitude,
            omega,
            phase,
            offset,
        } => format!("sine, y = {offset} + {amplitude}·sin({omega}·t + {phase})"),
        Block::Table { t, .. } => format!("table of {} points", t.len()),
        Block::Fmu(d) => format!(
            "FMU {}, inputs {}, outputs {}",
            d.path,
            if d.inputs.is_empty() {
                "none".to_string()
            } else {
                d.inputs.join(", ")
            },
            d.outputs.join(", ")
        ),
    }
}

fn source(topology: &Topology, s: Source) -> String {
    match s {
        Source::Block { block, output } => {
            let b = &topology.blocks[block];
            format!("{}.{}", b.name, b.block.output_names()[output])
        }
        Source::Node(i) => format!("node{}.y", i + 1),
        Source::Edge(g) => format!("edge{}.v", g + 1),
        Source::Exosystem(i) => format!("exo{}.d", i + 1),
    }
}

fn sink(topology: &Topology, s: Sink) -> String {
    match s {
        Sink::Block { block, input } => {
            let b = &topology.blocks[block];
            format!("{}.{}", b.name, b.block.input_names()[input])
        }
        Sink::Node(i) => format!("node{0}.u (added to u_{0})", i + 1),
        Sink::Edge(g) => format!("edge{0}.v (replaces v_{0} at its nodes)", g + 1),
        Sink::Carried { edge, node } => format!(
            "edge{}.y{} (node {}'s output as edge {} carries it)",
            edge + 1,
            node + 1,
            node + 1,
            edge + 1
        ),
    }
}
