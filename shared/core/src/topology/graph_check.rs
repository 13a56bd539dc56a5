//! `[graph]`: an edge list or a paper-style incidence matrix → a connected [`Graph`], with
//! every rejection pointing at the edge or matrix entry at fault.

use super::raw::*;
use super::validate::{Checker, R, Want, join, show};
use crate::graph::{Edge, Graph, GraphError};

/// Above this many nodes an edge list too short to connect them is rejected before any
/// per-node allocation, so a mistyped `nodes` cannot exhaust memory.
pub(super) const MAX_NODES_WITHOUT_EDGES: usize = 100_000;

impl Checker<'_> {
    pub(super) fn graph(&self, raw: &RawTopology) -> R<Graph> {
        let Some(g) = &raw.graph else {
            return Err(self.err(
                &(0..0),
                "graph",
                "missing table `[graph]`: expected `nodes` and either `edges` or `incidence`",
            ));
        };
        let table = g.span();
        let g = g.get_ref();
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
        Ok(graph)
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
