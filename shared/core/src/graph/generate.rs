//! Generated graphs: the families a topology's `[graph] generator` names (docs/topology.md,
//! "Generated graphs") and `coordinator bench --graph` builds, written once.
//!
//! The random families draw from ChaCha8 seeded with the graph's seed (stream
//! [`STREAM_GRAPH`]), using integer arithmetic and exact conversions only — a probability test
//! is `(next_u64() >> 11) · 2⁻⁵³ < p` and an index is drawn by rejection, never through `ln`,
//! whose last bit depends on the platform's libm — so the same seed gives the same graph on
//! every machine. Edges are 0-based `(from, to)` pairs; a random family lists them ascending
//! with `from < to`, a deterministic family in the order its documentation gives.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use std::collections::BTreeSet;

/// Stream kind of a generated graph's structure (the topology's initial-state draws use
/// kinds 1–4, the generated weights 6; `topology::draw`).
pub const STREAM_GRAPH: u64 = 5;

/// Most edges a generator builds (a complete graph of 2,000 nodes has 1,999,000).
pub const MAX_GENERATED_EDGES: u128 = 2_000_000;

/// Most node pairs Erdős–Rényi tests one by one (N = 10,000 has 49,995,000).
pub const MAX_PAIRS: u128 = 50_000_000;

/// A graph family and its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Family {
    /// Node i joined to i + 1, and node N to node 1 (N = 2: the one edge).
    Ring,
    /// Node i joined to i + 1.
    Path,
    /// Node 1 joined to every other node.
    Star,
    /// Every pair, ascending.
    Complete,
    /// A rows × cols lattice, node `r·cols + c + 1` at row r, column c; each node's edge to
    /// its right neighbour, then to the one below.
    Grid { rows: usize, cols: usize },
    /// G(N, p): each pair independently with probability p.
    ErdosRenyi { p: f64 },
    /// A ring lattice where each node is joined to its k nearest neighbours (k/2 on each
    /// side), each lattice edge's far end rewired with probability p to a uniformly drawn
    /// node that is neither the near end nor already its neighbour.
    WattsStrogatz { k: usize, p: f64 },
    /// Preferential attachment: a complete graph on m + 1 nodes, then each further node
    /// joined to m distinct earlier nodes drawn with probability proportional to degree.
    BarabasiAlbert { m: usize },
}

/// The names a topology writes (`generator = "…"`), in the documentation's order.
pub const FAMILY_NAMES: &[&str] = &[
    "ring",
    "path",
    "star",
    "complete",
    "grid",
    "erdos-renyi",
    "watts-strogatz",
    "barabasi-albert",
];

/// Why a family's parameters cannot give a graph. `key` is the parameter at fault.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GenerateError {
    #[error("a {family} graph needs at least {min} nodes, found {n}")]
    TooFewNodes {
        family: &'static str,
        min: usize,
        n: usize,
    },
    #[error("expected {expected}, found {found}")]
    Parameter {
        key: &'static str,
        expected: String,
        found: String,
    },
    #[error(
        "a {family} graph of {n} nodes would have about {edges} edges; at most {MAX_GENERATED_EDGES} are generated"
    )]
    TooManyEdges {
        family: &'static str,
        n: usize,
        edges: u128,
    },
    #[error(
        "an erdos-renyi graph of {n} nodes tests {pairs} node pairs; at most {MAX_PAIRS} are drawn"
    )]
    TooManyPairs { n: usize, pairs: u128 },
    #[error("no {d}-regular graph on {n} nodes (need 0 < d < n and n·d even)")]
    NoRegularGraph { d: usize, n: usize },
    #[error("could not draw a connected {d}-regular graph on {n} nodes")]
    RegularNotConnected { d: usize, n: usize },
}

impl Family {
    pub fn name(&self) -> &'static str {
        match self {
            Self::Ring => "ring",
            Self::Path => "path",
            Self::Star => "star",
            Self::Complete => "complete",
            Self::Grid { .. } => "grid",
            Self::ErdosRenyi { .. } => "erdos-renyi",
            Self::WattsStrogatz { .. } => "watts-strogatz",
            Self::BarabasiAlbert { .. } => "barabasi-albert",
        }
    }

    /// Whether the family draws from the seed.
    pub fn is_random(&self) -> bool {
        matches!(
            self,
            Self::ErdosRenyi { .. } | Self::WattsStrogatz { .. } | Self::BarabasiAlbert { .. }
        )
    }

    /// The parameters as a topology writes them, e.g. `k = 4, p = 0.1` (empty for none).
    pub fn parameters(&self) -> String {
        match self {
            Self::Grid { rows, cols } => format!("rows = {rows}, cols = {cols}"),
            Self::ErdosRenyi { p } => format!("p = {p}"),
            Self::WattsStrogatz { k, p } => format!("k = {k}, p = {p}"),
            Self::BarabasiAlbert { m } => format!("m = {m}"),
            Self::Ring | Self::Path | Self::Star | Self::Complete => String::new(),
        }
    }

    /// Whether the family can build a graph on `n` nodes, and not too large a one.
    pub fn check(&self, n: usize) -> Result<(), GenerateError> {
        let family = self.name();
        let min = match self {
            Self::WattsStrogatz { k, .. } => (k + 1).max(3),
            Self::BarabasiAlbert { m } => m + 1,
            _ => 2,
        };
        let bad = |key, expected: String, found: String| {
            Err(GenerateError::Parameter {
                key,
                expected,
                found,
            })
        };
        match *self {
            Self::Grid { rows, cols } => {
                if rows == 0 || cols == 0 || rows.saturating_mul(cols) < 2 {
                    return bad(
                        "rows",
                        "rows >= 1 and cols >= 1 with rows·cols >= 2".into(),
                        format!("rows = {rows}, cols = {cols}"),
                    );
                }
                if rows.checked_mul(cols) != Some(n) {
                    return bad(
                        "nodes",
                        format!("nodes = rows·cols (rows = {rows}, cols = {cols})"),
                        n.to_string(),
                    );
                }
            }
            Self::ErdosRenyi { p } | Self::WattsStrogatz { p, .. } => {
                let lo_open = matches!(self, Self::ErdosRenyi { .. });
                let ok = if lo_open {
                    p > 0.0 && p <= 1.0
                } else {
                    (0.0..=1.0).contains(&p)
                };
                if !ok {
                    let range = if lo_open { "0 < p <= 1" } else { "0 <= p <= 1" };
                    return bad("p", format!("a probability {range}"), p.to_string());
                }
            }
            Self::BarabasiAlbert { m: 0 } => {
                return bad("m", "m >= 1 (edges per new node)".into(), "0".into());
            }
            _ => {}
        }
        if let Self::WattsStrogatz { k, .. } = *self
            && (k < 2 || !k.is_multiple_of(2))
        {
            return bad(
                "k",
                "an even number of neighbours k >= 2".into(),
                k.to_string(),
            );
        }
        if n < min {
            return Err(GenerateError::TooFewNodes { family, min, n });
        }
        let nn = n as u128;
        let edges = match *self {
            Self::Ring => nn,
            Self::Path | Self::Star => nn - 1,
            Self::Complete => nn * (nn - 1) / 2,
            Self::Grid { .. } => 2 * nn,
            Self::ErdosRenyi { p } => {
                let pairs = nn * (nn - 1) / 2;
                if pairs > MAX_PAIRS {
                    return Err(GenerateError::TooManyPairs { n, pairs });
                }
                (pairs as f64 * p).ceil() as u128
            }
            Self::WattsStrogatz { k, .. } => nn * k as u128 / 2,
            Self::BarabasiAlbert { m } => nn * m as u128,
        };
        if edges > MAX_GENERATED_EDGES {
            return Err(GenerateError::TooManyEdges { family, n, edges });
        }
        Ok(())
    }

    /// The edges of the family on `n` nodes, drawn from `seed` when random (see the module
    /// doc). Connectivity is the caller's to check: a random draw may be disconnected.
    pub fn edges(&self, n: usize, seed: u64) -> Result<Vec<(usize, usize)>, GenerateError> {
        self.check(n)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(STREAM_GRAPH << 32);
        Ok(match *self {
            Self::Ring => ring(n),
            Self::Path => (0..n - 1).map(|i| (i, i + 1)).collect(),
            Self::Star => (1..n).map(|j| (0, j)).collect(),
            Self::Complete => complete(n),
            Self::Grid { rows, cols } => grid(rows, cols),
            Self::ErdosRenyi { p } => {
                let mut out = Vec::new();
                for i in 0..n {
                    for j in i + 1..n {
                        if unit(&mut rng) < p {
                            out.push((i, j));
                        }
                    }
                }
                out
            }
            Self::WattsStrogatz { k, p } => watts_strogatz(n, k, p, &mut rng),
            Self::BarabasiAlbert { m } => barabasi_albert(n, m, &mut rng),
        })
    }
}

/// `(i, i + 1)` and `(N, 1)`; N = 2 is the one edge (no two edges join the same pair).
pub fn ring(n: usize) -> Vec<(usize, usize)> {
    if n == 2 {
        return vec![(0, 1)];
    }
    (0..n).map(|i| (i, (i + 1) % n)).collect()
}

/// Every pair `(i, j)`, `i < j`, ascending.
pub fn complete(n: usize) -> Vec<(usize, usize)> {
    (0..n)
        .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
        .collect()
}

fn grid(rows: usize, cols: usize) -> Vec<(usize, usize)> {
    let mut out = Vec::with_capacity(2 * rows * cols);
    for r in 0..rows {
        for c in 0..cols {
            let id = r * cols + c;
            if c + 1 < cols {
                out.push((id, id + 1));
            }
            if r + 1 < rows {
                out.push((id, id + cols));
            }
        }
    }
    out
}

/// A uniform draw in [0, 1) with 53 random bits (exact on every platform).
fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A uniform index in `0..n` (`n > 0`), by rejection so that no index is favoured.
fn below(rng: &mut ChaCha8Rng, n: usize) -> usize {
    let n = n as u64;
    let zone = u64::MAX - (u64::MAX % n + 1) % n;
    loop {
        let x = rng.next_u64();
        if x <= zone {
            return (x % n) as usize;
        }
    }
}

fn watts_strogatz(n: usize, k: usize, p: f64, rng: &mut ChaCha8Rng) -> Vec<(usize, usize)> {
    let mut adj: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); n];
    let link = |adj: &mut Vec<BTreeSet<usize>>, a: usize, b: usize| {
        adj[a].insert(b);
        adj[b].insert(a);
    };
    for j in 1..=k / 2 {
        for i in 0..n {
            link(&mut adj, i, (i + j) % n);
        }
    }
    for j in 1..=k / 2 {
        for i in 0..n {
            let v = (i + j) % n;
            if unit(rng) >= p || !adj[i].contains(&v) || adj[i].len() >= n - 1 {
                continue;
            }
            let w = loop {
                let w = below(rng, n);
                if w != i && !adj[i].contains(&w) {
                    break w;
                }
            };
            adj[i].remove(&v);
            adj[v].remove(&i);
            link(&mut adj, i, w);
        }
    }
    adj.iter()
        .enumerate()
        .flat_map(|(i, ns)| ns.range(i + 1..).map(move |&j| (i, j)))
        .collect()
}

fn barabasi_albert(n: usize, m: usize, rng: &mut ChaCha8Rng) -> Vec<(usize, usize)> {
    let mut edges = complete(m + 1);
    // Every edge's two ends: drawing an entry is drawing a node with probability ∝ degree.
    let mut ends: Vec<usize> = edges.iter().flat_map(|&(a, b)| [a, b]).collect();
    for v in m + 1..n {
        let mut chosen = BTreeSet::new();
        while chosen.len() < m {
            chosen.insert(ends[below(rng, ends.len())]);
        }
        for &t in &chosen {
            edges.push((t, v));
            ends.extend([t, v]);
        }
    }
    edges.sort_unstable();
    edges
}

/// A random d-regular graph by the pairing model, drawn again until simple and connected
/// (`bench --graph regular`; ChaCha8 seeded with `seed` on its default stream, so bench's
/// graphs are those it always drew). Ascending `(i, j)`, `i < j`.
pub fn random_regular(n: usize, d: usize, seed: u64) -> Result<Vec<(usize, usize)>, GenerateError> {
    if d == 0 || d >= n || !(n * d).is_multiple_of(2) {
        return Err(GenerateError::NoRegularGraph { d, n });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    'attempt: for _ in 0..1000 {
        let mut stubs: Vec<usize> = (0..n).flat_map(|i| std::iter::repeat_n(i, d)).collect();
        for i in (1..stubs.len()).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            stubs.swap(i, j);
        }
        let mut edges = BTreeSet::new();
        for pair in stubs.chunks(2) {
            let (a, b) = (pair[0].min(pair[1]), pair[0].max(pair[1]));
            if a == b || !edges.insert((a, b)) {
                continue 'attempt;
            }
        }
        let list: Vec<(usize, usize)> = edges.into_iter().collect();
        if is_connected(n, &list) {
            return Ok(list);
        }
    }
    Err(GenerateError::RegularNotConnected { d, n })
}

/// Connectivity of an edge list by union–find (no weights needed).
pub fn is_connected(n: usize, edges: &[(usize, usize)]) -> bool {
    components(n, edges) <= 1
}

/// The number of connected components of an edge list on `n` nodes.
pub fn components(n: usize, edges: &[(usize, usize)]) -> usize {
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    let mut count = n;
    for &(a, b) in edges {
        let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
        if ra != rb {
            parent[ra] = rb;
            count -= 1;
        }
    }
    count
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all(n: usize) -> Vec<(Family, usize)> {
        vec![
            (Family::Ring, n),
            (Family::Path, n),
            (Family::Star, n),
            (Family::Complete, n),
            (Family::Grid { rows: 4, cols: 5 }, 20),
            (Family::ErdosRenyi { p: 0.3 }, n),
            (Family::WattsStrogatz { k: 4, p: 0.2 }, n),
            (Family::BarabasiAlbert { m: 2 }, n),
        ]
    }

    #[test]
    fn every_family_gives_a_simple_graph_with_the_expected_edge_count() {
        for (f, n) in all(20) {
            let e = f.edges(n, 7).unwrap();
            let set: BTreeSet<(usize, usize)> =
                e.iter().map(|&(a, b)| (a.min(b), a.max(b))).collect();
            assert_eq!(set.len(), e.len(), "{f:?}: a pair twice");
            assert!(e.iter().all(|&(a, b)| a != b && a < n && b < n), "{f:?}");
            let expected = match f {
                Family::Ring => Some(20),
                Family::Path | Family::Star => Some(19),
                Family::Complete => Some(190),
                Family::Grid { .. } => Some(4 * 4 + 3 * 5),
                // Rewiring moves edges, never adds or drops one.
                Family::WattsStrogatz { .. } => Some(40),
                Family::BarabasiAlbert { .. } => Some(3 + 2 * 17),
                Family::ErdosRenyi { .. } => None,
            };
            if let Some(m) = expected {
                assert_eq!(e.len(), m, "{f:?}");
            }
            if f.is_random() {
                assert!(e.windows(2).all(|w| w[0] < w[1]), "{f:?}: not ascending");
            }
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_graph_and_another_seed_another() {
        for (f, n) in all(30).into_iter().filter(|(f, _)| f.is_random()) {
            let a = f.edges(n, 11).unwrap();
            assert_eq!(a, f.edges(n, 11).unwrap(), "{f:?}");
            assert_ne!(a, f.edges(n, 12).unwrap(), "{f:?}");
        }
    }

    #[test]
    fn watts_strogatz_without_rewiring_is_the_ring_lattice() {
        let e = Family::WattsStrogatz { k: 4, p: 0.0 }.edges(10, 1).unwrap();
        let mut want: Vec<(usize, usize)> = (0..10)
            .flat_map(|i| [1, 2].map(|s| (i.min((i + s) % 10), i.max((i + s) % 10))))
            .collect();
        want.sort_unstable();
        assert_eq!(e, want);
    }

    #[test]
    fn erdos_renyi_keeps_about_p_of_the_pairs() {
        let e = Family::ErdosRenyi { p: 0.25 }.edges(200, 3).unwrap();
        let frac = e.len() as f64 / (200.0 * 199.0 / 2.0);
        assert!((frac - 0.25).abs() < 0.02, "{frac}");
    }

    #[test]
    fn barabasi_albert_prefers_high_degree_nodes() {
        let e = Family::BarabasiAlbert { m: 1 }.edges(2000, 5).unwrap();
        let mut deg = vec![0usize; 2000];
        for (a, b) in e {
            deg[a] += 1;
            deg[b] += 1;
        }
        // A uniform attachment tree on 2,000 nodes has a largest degree near ln-scale (~10);
        // preferential attachment grows hubs of order √N.
        assert!(deg.iter().max().unwrap() > &25, "{:?}", deg.iter().max());
    }

    #[test]
    fn bad_parameters_name_their_key() {
        let key = |f: Family, n| match f.check(n) {
            Err(GenerateError::Parameter { key, .. }) => key,
            other => panic!("{other:?}"),
        };
        assert_eq!(key(Family::ErdosRenyi { p: 0.0 }, 10), "p");
        assert_eq!(key(Family::WattsStrogatz { k: 3, p: 0.1 }, 10), "k");
        assert_eq!(key(Family::BarabasiAlbert { m: 0 }, 10), "m");
        assert_eq!(key(Family::Grid { rows: 2, cols: 3 }, 7), "nodes");
        assert!(matches!(
            Family::WattsStrogatz { k: 4, p: 0.1 }.check(4),
            Err(GenerateError::TooFewNodes { min: 5, .. })
        ));
        assert!(matches!(
            Family::Complete.check(3000),
            Err(GenerateError::TooManyEdges { .. })
        ));
    }

    #[test]
    fn components_counts_union_find_classes() {
        assert_eq!(components(5, &[(0, 1), (2, 3)]), 3);
        assert!(is_connected(3, &[(0, 1), (1, 2)]));
    }
}
