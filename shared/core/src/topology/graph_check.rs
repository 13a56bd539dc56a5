//! `[graph]`: an edge list or a paper-style incidence matrix → a connected [`Graph`], with
//! every rejection pointing at the edge or matrix entry at fault.

use super::draw::{STREAM_GRAPH_WEIGHT, uniform_draws};
use super::raw::*;
use super::spec::{GeneratedGraph, GeneratedWeight};
use super::validate::{Checker, R, Want, join, show};
use crate::graph::generate::{FAMILY_NAMES, Family, GenerateError, components};
use crate::graph::{Edge, Graph, GraphError};
use std::ops::Range;

/// The generator keys present in `[graph]` (for "does not apply" checks).
fn generator_keys(g: &RawGraph) -> Present {
    let mut out: Present = Vec::new();
    let mut add = |key: &'static str, span: Option<Range<usize>>| {
        if let Some(span) = span {
            out.push((key, span));
        }
    };
    add("p", g.p.as_ref().map(|v| v.span()));
    add("k", g.k.as_ref().map(|v| v.span()));
    add("m", g.m.as_ref().map(|v| v.span()));
    add("rows", g.rows.as_ref().map(|v| v.span()));
    add("cols", g.cols.as_ref().map(|v| v.span()));
    add("weight", g.weight.as_ref().map(|v| v.span()));
    add("seed", g.seed.as_ref().map(|v| v.span()));
    out
}

/// Above this many nodes an edge list too short to connect them is rejected before any
/// per-node allocation, so a mistyped `nodes` cannot exhaust memory.
pub(super) const MAX_NODES_WITHOUT_EDGES: usize = 100_000;

impl Checker<'_> {
    /// The graph, and how it was generated when `generator` built it.
    pub(super) fn graph(&self, raw: &RawTopology) -> R<(Graph, Option<GeneratedGraph>)> {
        let Some(g) = &raw.graph else {
            return Err(self.err(
                &(0..0),
                "graph",
                "missing table `[graph]`: expected `nodes` and either `edges`, `incidence` or `generator`",
            ));
        };
        let table = g.span();
        let g = g.get_ref();
        if let Some(generator) = &g.generator {
            let (graph, generated) = self.generated(g, generator, &table)?;
            graph
                .check_size_limits()
                .map_err(|e| self.err(&generator.span(), "graph.generator", e.to_string()))?;
            return Ok((graph, Some(generated)));
        }
        if let Some((key, span)) = generator_keys(g).into_iter().min_by_key(|(_, s)| s.start) {
            return Err(self.err(
                &span,
                join("graph", key),
                format!("parameter `{key}` applies only with `generator` (expected `generator = \"…\"` or no `{key}`)"),
            ));
        }
        let Some(nodes) = &g.nodes else {
            return Err(self.missing(
                &table,
                "graph.nodes".into(),
                "nodes",
                "the number of nodes, an integer >= 1",
            ));
        };
        let n = self.int(nodes, "graph.nodes", 1, i64::MAX, "an integer >= 1")?;
        let n = usize::try_from(n).unwrap_or(usize::MAX);
        if let (Some(scale), None) = (&g.incidence_scale, &g.incidence) {
            return Err(self.err(
                &scale.span(),
                "graph.incidence_scale",
                "parameter `incidence_scale` applies only with `incidence` (expected `incidence = [[...], ...]` or no `incidence_scale`)",
            ));
        }
        let (graph, list_span, list_field) = match (&g.edges, &g.incidence) {
            (Some(edges), Some(inc)) => {
                return Err(self.err(
                    &inc.span(),
                    "graph.incidence",
                    format!(
                        "expected exactly one of `edges` and `incidence`, found both (`edges` is at line {})",
                        self.line_of(&edges.span())
                    ),
                ));
            }
            (None, None) => {
                return Err(self.missing(
                    &table,
                    "graph.edges".into(),
                    "edges",
                    "`edges = [{ from = 2, to = 1, weight = 1.0 }, ...]` or `incidence = [[...], ...]`",
                ));
            }
            (Some(edges), None) => (
                self.edge_list(edges, n, nodes)?,
                edges.span(),
                "graph.edges",
            ),
            (None, Some(inc)) => (
                self.incidence(inc, &g.incidence_scale, n)?,
                inc.span(),
                "graph.incidence",
            ),
        };
        graph.check_connected().map_err(|e| {
            self.err(
                &list_span,
                list_field,
                format!("{e} (expected a connected graph)"),
            )
        })?;
        // λ2 of a large graph is computed sparsely within fixed memory and work limits:
        // decided here in O(N + E), so that no later step runs out of memory.
        graph
            .check_size_limits()
            .map_err(|e| self.err(&list_span, list_field, e.to_string()))?;
        Ok((graph, None))
    }

    /// `generator = "…"` with its parameters: the family's edges, their weights, checked
    /// connected (a disconnected random draw names its seed).
    fn generated(
        &self,
        g: &RawGraph,
        generator: &S<String>,
        table: &Range<usize>,
    ) -> R<(Graph, GeneratedGraph)> {
        let at = self.line_of(&generator.span());
        for (key, span) in [
            ("edges", g.edges.as_ref().map(|v| v.span())),
            ("incidence", g.incidence.as_ref().map(|v| v.span())),
            (
                "incidence_scale",
                g.incidence_scale.as_ref().map(|v| v.span()),
            ),
        ] {
            if let Some(span) = span {
                return Err(self.err(
                    &span,
                    join("graph", key),
                    format!("expected either `generator` or `{key}`, found both (`generator` is at line {at})"),
                ));
            }
        }
        let name = self.choose(
            &g.generator,
            table,
            "graph",
            "generator",
            "graph generator",
            FAMILY_NAMES,
        )?;
        let allowed: &[&str] = match name {
            "grid" => &["rows", "cols", "weight", "seed"],
            "erdos-renyi" => &["p", "weight", "seed"],
            "watts-strogatz" => &["k", "p", "weight", "seed"],
            "barabasi-albert" => &["m", "weight", "seed"],
            _ => &["weight", "seed"],
        };
        self.only(
            generator_keys(g),
            allowed,
            "graph",
            &format!("generator `{name}`"),
        )?;
        let count = |v: &Option<S<Int>>, key: &str, what: &str| -> R<usize> {
            match v {
                Some(v) => Ok(self.int(v, &join("graph", key), 0, i64::MAX, what)? as usize),
                None => Err(self.missing(table, join("graph", key), key, what)),
            }
        };
        let prob = |what: &str| -> R<f64> {
            match &g.p {
                Some(v) => self.num(v, "graph.p", Want::Finite),
                None => Err(self.missing(table, "graph.p".into(), "p", what)),
            }
        };
        let family = match name {
            "ring" => Family::Ring,
            "path" => Family::Path,
            "star" => Family::Star,
            "complete" => Family::Complete,
            "grid" => Family::Grid {
                rows: count(&g.rows, "rows", "the number of rows, an integer >= 1")?,
                cols: count(&g.cols, "cols", "the number of columns, an integer >= 1")?,
            },
            "erdos-renyi" => Family::ErdosRenyi {
                p: prob("the probability of each edge, 0 < p <= 1")?,
            },
            "watts-strogatz" => Family::WattsStrogatz {
                k: count(
                    &g.k,
                    "k",
                    "the even number of ring neighbours of each node, >= 2",
                )?,
                p: prob("the rewiring probability, 0 <= p <= 1")?,
            },
            _ => Family::BarabasiAlbert {
                m: count(
                    &g.m,
                    "m",
                    "the number of edges of each new node, an integer >= 1",
                )?,
            },
        };
        let n = match (&g.nodes, family) {
            (Some(nodes), _) => {
                self.int(nodes, "graph.nodes", 1, i64::MAX, "an integer >= 1")? as usize
            }
            (None, Family::Grid { rows, cols }) => rows.saturating_mul(cols),
            (None, _) => {
                return Err(self.missing(
                    table,
                    "graph.nodes".into(),
                    "nodes",
                    "the number of nodes, an integer >= 2",
                ));
            }
        };
        let seed = match &g.seed {
            Some(v) => self.int(v, "graph.seed", 0, i64::MAX, "an integer >= 0")? as u64,
            None => self.seed,
        };
        let key_span = |key: &str| -> Range<usize> {
            let span = match key {
                "p" => g.p.as_ref().map(|v| v.span()),
                "k" => g.k.as_ref().map(|v| v.span()),
                "m" => g.m.as_ref().map(|v| v.span()),
                "rows" => g.rows.as_ref().map(|v| v.span()),
                "cols" => g.cols.as_ref().map(|v| v.span()),
                "nodes" => g.nodes.as_ref().map(|v| v.span()),
                _ => None,
            };
            span.unwrap_or_else(|| generator.span())
        };
        let pairs = family.edges(n, seed).map_err(|e| match &e {
            GenerateError::Parameter { key, .. } => {
                self.err(&key_span(key), join("graph", key), e.to_string())
            }
            _ => self.err(&key_span("nodes"), "graph.nodes", e.to_string()),
        })?;
        let weight = self.generated_weight(g)?;
        let weights = match weight {
            GeneratedWeight::Fixed(w) => vec![w; pairs.len()],
            GeneratedWeight::Uniform { lo, hi } => {
                uniform_draws(seed, STREAM_GRAPH_WEIGHT, 0, lo, hi, pairs.len())
            }
        };
        let components = components(n, &pairs);
        if components > 1 {
            let hint = match family {
                Family::ErdosRenyi { .. } => ", or a larger `p`",
                Family::WattsStrogatz { .. } => ", or a smaller `p`",
                _ => "",
            };
            let params = family.parameters();
            return Err(self.err(
                &generator.span(),
                "graph.generator",
                format!(
                    "the {name} graph drawn with seed {seed} (nodes = {n}{}{params}) is not connected: {components} components (expected a connected graph: try another `seed`{hint})",
                    if params.is_empty() { "" } else { ", " }
                ),
            ));
        }
        let edges = pairs
            .iter()
            .zip(weights)
            .map(|(&(i, j), weight)| Edge { i, j, weight })
            .collect();
        let graph = Graph::new(n, edges)
            .map_err(|e| self.err(&generator.span(), "graph.generator", e.to_string()))?;
        Ok((
            graph,
            GeneratedGraph {
                family,
                seed,
                weight,
            },
        ))
    }

    /// `weight = w` (> 0) or `weight = { uniform = [lo, hi] }` (0 < lo < hi); default 1.
    fn generated_weight(&self, g: &RawGraph) -> R<GeneratedWeight> {
        let Some(w) = &g.weight else {
            return Ok(GeneratedWeight::Fixed(1.0));
        };
        let field = "graph.weight";
        match w.get_ref() {
            RawWeight::Num(x) => Ok(GeneratedWeight::Fixed(self.num(
                &S::new(w.span(), *x),
                field,
                Want::Positive,
            )?)),
            RawWeight::Uniform(range) => {
                let r = self.vector(range, "graph.weight.uniform", Some((2, "`[lo, hi]`")))?;
                if !(r[0] > 0.0 && r[0] < r[1] && r[1].is_finite()) {
                    return Err(self.err(
                        &range.span(),
                        "graph.weight.uniform",
                        format!(
                            "expected `[lo, hi]` with 0 < lo < hi (weights are positive), found [{}, {}]",
                            show(r[0]),
                            show(r[1])
                        ),
                    ));
                }
                Ok(GeneratedWeight::Uniform { lo: r[0], hi: r[1] })
            }
            RawWeight::Empty => Err(self.err(
                &w.span(),
                field,
                "expected a number > 0 or `{ uniform = [lo, hi] }`, found an empty table",
            )),
        }
    }

    fn edge_list(&self, edges: &S<Vec<S<RawEdgeDef>>>, n: usize, nodes: &S<Int>) -> R<Graph> {
        if n > MAX_NODES_WITHOUT_EDGES && n - 1 > edges.get_ref().len() {
            return Err(self.err(
                &nodes.span(),
                "graph.nodes",
                format!(
                    "the graph is not connected: {n} nodes need at least {} edges, found {} (expected a connected graph)",
                    n - 1,
                    edges.get_ref().len()
                ),
            ));
        }
        let hi = i64::try_from(n).unwrap_or(i64::MAX);
        let range = format!("a node number in 1..={n} (graph.nodes = {n})");
        let mut list = Vec::with_capacity(edges.get_ref().len());
        for (g, e) in edges.get_ref().iter().enumerate() {
            let prefix = format!("graph.edges[{}]", g + 1);
            let raw = e.get_ref();
            let end = |v: &Option<S<Int>>, key: &str| -> R<usize> {
                match v {
                    Some(v) => Ok(self.int(v, &join(&prefix, key), 1, hi, &range)? as usize - 1),
                    None => Err(self.missing(&e.span(), join(&prefix, key), key, &range)),
                }
            };
            let i = end(&raw.from, "from")?;
            let j = end(&raw.to, "to")?;
            if i == j
                && let Some(to) = &raw.to
            {
                return Err(self.err(
                    &to.span(),
                    join(&prefix, "to"),
                    format!(
                        "self-loop: `from` and `to` are both node {} (expected two distinct nodes)",
                        i + 1
                    ),
                ));
            }
            let weight =
                self.opt_num(&raw.weight, &join(&prefix, "weight"), Want::Positive, 1.0)?;
            list.push(Edge { i, j, weight });
        }
        Graph::new(n, list).map_err(|e| {
            let g = match &e {
                GraphError::DuplicateEdge { second, .. } => Some(*second),
                GraphError::NodeOutOfRange { edge, .. }
                | GraphError::SelfLoop { edge, .. }
                | GraphError::NonPositiveWeight { edge, .. } => Some(*edge),
                _ => None,
            };
            match g.and_then(|g| edges.get_ref().get(g).map(|item| (g, item))) {
                Some((g, item)) => self.err(
                    &item.span(),
                    format!("graph.edges[{}]", g + 1),
                    e.to_string(),
                ),
                None => self.err(&edges.span(), "graph.edges", e.to_string()),
            }
        })
    }

    fn incidence(&self, inc: &Matrix, scale: &Option<S<Num>>, n: usize) -> R<Graph> {
        let scale = self.opt_num(scale, "graph.incidence_scale", Want::Positive, 1.0)?;
        let what = format!("one row per node (graph.nodes = {n}), one column per edge");
        let (cols, values) = self.matrix(inc, "graph.incidence", n, None, &what)?;
        let entry = |r: usize, c: usize| &inc.get_ref()[r].get_ref()[c];
        let field = |r: usize, c: usize| format!("graph.incidence[{}][{}]", r + 1, c + 1);
        let mut b = nalgebra::DMatrix::zeros(n, cols);
        for r in 0..n {
            for c in 0..cols {
                let v = values[r * cols + c] * scale;
                if !v.is_finite() {
                    return Err(self.err(
                        &entry(r, c).span(),
                        field(r, c),
                        format!(
                            "expected a finite number after `incidence_scale`, found {}",
                            show(v)
                        ),
                    ));
                }
                b[(r, c)] = v;
            }
        }
        Graph::from_incidence(&b).map_err(|e| {
            let at = match &e {
                GraphError::BadIncidenceColumn { column, .. } => {
                    Some((offending_row(&b, *column), *column))
                }
                GraphError::DuplicateEdge { second, .. } => {
                    Some((offending_row(&b, *second), *second))
                }
                _ => None,
            };
            match at {
                Some((r, c)) if r < n && c < cols => {
                    self.err(&entry(r, c).span(), field(r, c), e.to_string())
                }
                _ => self.err(&inc.span(), "graph.incidence", e.to_string()),
            }
        })
    }
}

/// The row to point at for a bad incidence column: the entry that breaks the rule
/// (a second entry of one sign, the second of two unequal magnitudes), else the first nonzero.
fn offending_row(b: &nalgebra::DMatrix<f64>, col: usize) -> usize {
    if col >= b.ncols() {
        return 0;
    }
    let (mut neg, mut pos) = (None, None);
    let mut first = None;
    for r in 0..b.nrows() {
        let v = b[(r, col)];
        if v == 0.0 {
            continue;
        }
        first.get_or_insert(r);
        let slot = if v < 0.0 { &mut neg } else { &mut pos };
        if slot.is_some() {
            return r;
        }
        *slot = Some(r);
    }
    match (neg, pos) {
        (Some(a), Some(b)) => a.max(b),
        _ => first.unwrap_or(0),
    }
}
