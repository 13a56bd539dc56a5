//! Graph math of the network (docs/model.md#the-network, paper §I Notation): adjacency `A`, Laplacian
//! `L = Δ - A`, incidence `B` with `L = B Bᵀ` and `Bᵀ 1_N = 0`, algebraic connectivity `λ2`,
//! `B⁺` with `B B⁺ = Π` (Lemma 3 (Projection)), and `H = (B⁺ ⊗ I_q) R` (docs/model.md#edge-controllers-theorem-2).
//!
//! Nodes and edges are 0-based in code; every error message numbers them 1-based, as the paper
//! does.

use nalgebra::{DMatrix, SymmetricEigen};
use serde::{Deserialize, Serialize};

pub mod generate;
mod sparse;
pub use sparse::{MAX_ENVELOPE, MAX_LANCZOS, MAX_WORK};

/// Up to this many nodes the graph math is dense and exact as it always was (λ2 by
/// nalgebra's `SymmetricEigen` of L, `B⁺` and `H` through the dense `L⁺`), so every result of
/// a graph of this size stays bit for bit what it was. Above it, λ2 comes from the sparse
/// solver of [`sparse`] (O(N + E) memory), and `H` (dense E×m, from the dense N×N `L⁺`) is
/// not available: a topology that needs it is refused (docs/topology.md, "Limits").
pub const DENSE_MAX_NODES: usize = 1000;

/// Relative tolerance for "equal" magnitudes and weights.
const REL_TOL: f64 = 1e-12;

/// One undirected edge with its orientation: `b_{i,g} = -sqrt(weight)`,
/// `b_{j,g} = +sqrt(weight)` (paper Notation). 0-based node indices; `weight = a_ij = a_ji`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Edge {
    pub i: usize,
    pub j: usize,
    pub weight: f64,
}

/// An undirected weighted graph on nodes `0..n`; edge g is `edges[g]` (paper edge g + 1).
///
/// Build it with [`Graph::new`] or [`Graph::from_incidence`]; deserialization validates the
/// same way. Connectivity is not required here (see [`Graph::is_connected`],
/// [`Graph::check_connected`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "GraphData")]
pub struct Graph {
    pub n: usize,
    pub edges: Vec<Edge>,
}

/// Unvalidated serde form of [`Graph`].
#[derive(Deserialize)]
struct GraphData {
    n: usize,
    edges: Vec<Edge>,
}

impl TryFrom<GraphData> for Graph {
    type Error = GraphError;
    fn try_from(d: GraphData) -> Result<Self, GraphError> {
        Graph::new(d.n, d.edges)
    }
}

/// Why a graph is not acceptable. Fields are 0-based; messages are 1-based.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GraphError {
    #[error("the graph has no nodes (N must be at least 1)")]
    NoNodes,
    #[error(
        "edge {}: node {} does not exist (the graph has {n} nodes, numbered 1 to {n})",
        edge + 1,
        node + 1
    )]
    NodeOutOfRange { edge: usize, node: usize, n: usize },
    #[error("edge {}: self-loop at node {} (an edge must join two distinct nodes)", edge + 1, node + 1)]
    SelfLoop { edge: usize, node: usize },
    #[error(
        "edges {} and {} both join nodes {} and {} (at most one edge per pair of nodes)",
        first + 1,
        second + 1,
        i + 1,
        j + 1
    )]
    DuplicateEdge {
        first: usize,
        second: usize,
        i: usize,
        j: usize,
    },
    #[error("edge {}: weight {weight} is not a positive finite number (a_ij > 0)", edge + 1)]
    NonPositiveWeight { edge: usize, weight: f64 },
    #[error("incidence matrix column {}: {reason}", column + 1)]
    BadIncidenceColumn { column: usize, reason: String },
    #[error(
        "the graph is not connected; its components are {}",
        fmt_components(components)
    )]
    Disconnected { components: Vec<Vec<usize>> },
    #[error(
        "the graph is too wide for the sparse computation of λ2 used above {DENSE_MAX_NODES} nodes: the Cholesky factor of its grounded Laplacian (reverse Cuthill–McKee order) needs {envelope} entries and about {work} multiply-adds, more than the limits of {MAX_ENVELOPE} entries and {MAX_WORK} multiply-adds, and Lanczos iteration on L itself did not converge in {MAX_LANCZOS} steps (expected a graph with a narrow band, such as a ring, grid or tree, or at most {DENSE_MAX_NODES} nodes)"
    )]
    TooWideForSparse { envelope: usize, work: u128 },
    #[error(
        "the grounded Laplacian is not positive definite in floating point (the edge weights span too many orders of magnitude for the sparse computation of λ2)"
    )]
    NotPositiveDefinite,
}

/// `{1, 2}, {3}`: components with 1-based nodes.
fn fmt_components(components: &[Vec<usize>]) -> String {
    components
        .iter()
        .map(|c| {
            let nodes: Vec<String> = c.iter().map(|k| (k + 1).to_string()).collect();
            format!("{{{}}}", nodes.join(", "))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// `|a - b| <= REL_TOL * max(|a|, |b|)`.
fn rel_eq(a: f64, b: f64) -> bool {
    (a - b).abs() <= REL_TOL * a.abs().max(b.abs())
}

impl Graph {
    /// Validates: n >= 1, indices < n, no self-loop, no duplicate (unordered pair),
    /// weight > 0 and finite. Does NOT require connectivity (callers check
    /// [`Graph::is_connected`] / [`Graph::connected_components`] separately).
    pub fn new(n: usize, edges: Vec<Edge>) -> Result<Self, GraphError> {
        let g = Graph { n, edges };
        g.validate()?;
        Ok(g)
    }

    /// The checks of [`Graph::new`], for a graph whose public fields were set directly.
    pub fn validate(&self) -> Result<(), GraphError> {
        if self.n == 0 {
            return Err(GraphError::NoNodes);
        }
        let mut seen = std::collections::HashMap::with_capacity(self.edges.len());
        for (g, e) in self.edges.iter().enumerate() {
            for node in [e.i, e.j] {
                if node >= self.n {
                    return Err(GraphError::NodeOutOfRange {
                        edge: g,
                        node,
                        n: self.n,
                    });
                }
            }
            if e.i == e.j {
                return Err(GraphError::SelfLoop { edge: g, node: e.i });
            }
            if !(e.weight.is_finite() && e.weight > 0.0) {
                return Err(GraphError::NonPositiveWeight {
                    edge: g,
                    weight: e.weight,
                });
            }
            let key = (e.i.min(e.j), e.i.max(e.j));
            if let Some(&first) = seen.get(&key) {
                return Err(GraphError::DuplicateEdge {
                    first,
                    second: g,
                    i: key.0,
                    j: key.1,
                });
            }
            seen.insert(key, g);
        }
        Ok(())
    }

    /// From a paper-style incidence matrix (N×E, paper Notation): each column must have exactly
    /// one negative and one positive nonzero entry of equal magnitude (relative tol 1e-12);
    /// `i` = row of the negative entry, `j` = row of the positive one, and
    /// `weight = |b_ig| · |b_jg|` (= entry² when the two are equal).
    pub fn from_incidence(b: &DMatrix<f64>) -> Result<Self, GraphError> {
        if b.nrows() == 0 {
            return Err(GraphError::NoNodes);
        }
        let mut edges = Vec::with_capacity(b.ncols());
        for g in 0..b.ncols() {
            let bad = |reason: String| GraphError::BadIncidenceColumn { column: g, reason };
            let mut neg: Option<(usize, f64)> = None;
            let mut pos: Option<(usize, f64)> = None;
            for r in 0..b.nrows() {
                let v = b[(r, g)];
                if !v.is_finite() {
                    return Err(bad(format!("entry in row {} is {v}", r + 1)));
                }
                if v == 0.0 {
                    continue;
                }
                let slot = if v < 0.0 { &mut neg } else { &mut pos };
                if let Some((r0, _)) = *slot {
                    let sign = if v < 0.0 { "negative" } else { "positive" };
                    return Err(bad(format!(
                        "more than one {sign} entry (rows {} and {})",
                        r0 + 1,
                        r + 1
                    )));
                }
                *slot = Some((r, v));
            }
            let ((i, bi), (j, bj)) = match (neg, pos) {
                (Some(n), Some(p)) => (n, p),
                (None, None) => return Err(bad("all entries are zero".to_string())),
                (None, Some(_)) => return Err(bad("no negative entry".to_string())),
                (Some(_), None) => return Err(bad("no positive entry".to_string())),
            };
            if !rel_eq(-bi, bj) {
                return Err(bad(format!(
                    "magnitudes differ: {bi} in row {} and {bj} in row {}",
                    i + 1,
                    j + 1
                )));
            }
            edges.push(Edge {
                i,
                j,
                weight: (-bi) * bj,
            });
        }
        Graph::new(b.nrows(), edges)
    }

    /// E, the number of edges.
    pub fn n_edges(&self) -> usize {
        self.edges.len()
    }

    /// Adjacency `A = [a_ij]`, symmetric, zero diagonal (paper Notation).
    pub fn adjacency(&self) -> DMatrix<f64> {
        let mut a = DMatrix::zeros(self.n, self.n);
        for e in &self.edges {
            a[(e.i, e.j)] = e.weight;
            a[(e.j, e.i)] = e.weight;
        }
        a
    }

    /// `L = diag(Σ_j a_ij) - A` (paper Notation). Degrees are summed in neighbour order.
    pub fn laplacian(&self) -> DMatrix<f64> {
        let mut l = -self.adjacency();
        for k in 0..self.n {
            l[(k, k)] = self.neighbors(k).iter().map(|&(_, a)| a).sum();
        }
        l
    }

    /// `B` (N×E, paper Notation): column g holds [`Graph::b`]`(g)` at rows `i`, `j`.
    pub fn incidence(&self) -> DMatrix<f64> {
        let mut b = DMatrix::zeros(self.n, self.edges.len());
        for (g, e) in self.edges.iter().enumerate() {
            let (bi, bj) = self.b(g);
            b[(e.i, g)] = bi;
            b[(e.j, g)] = bj;
        }
        b
    }

    /// `(b_{i,g}, b_{j,g}) = (-sqrt(w), +sqrt(w))` for edge g — the single place these numbers
    /// are computed, so every user gets identical bits. Panics if `g >= E`.
    pub fn b(&self, g: usize) -> (f64, f64) {
        let s = self.edges[g].weight.sqrt();
        (-s, s)
    }

    /// Connected components, each sorted ascending, ordered by smallest member.
    pub fn connected_components(&self) -> Vec<Vec<usize>> {
        // Union-find with the smaller root kept, so roots are component minima.
        let mut parent: Vec<usize> = (0..self.n).collect();
        fn find(p: &mut [usize], mut x: usize) -> usize {
            while p[x] != x {
                p[x] = p[p[x]];
                x = p[x];
            }
            x
        }
        for e in &self.edges {
            let (ri, rj) = (find(&mut parent, e.i), find(&mut parent, e.j));
            if ri != rj {
                parent[ri.max(rj)] = ri.min(rj);
            }
        }
        let mut index_of_root = vec![usize::MAX; self.n];
        let mut comps: Vec<Vec<usize>> = Vec::new();
        for k in 0..self.n {
            let r = find(&mut parent, k);
            if index_of_root[r] == usize::MAX {
                index_of_root[r] = comps.len();
                comps.push(Vec::new());
            }
            comps[index_of_root[r]].push(k);
        }
        comps
    }

    /// True iff there is a path between every two nodes (paper Notation); n = 1 is connected.
    pub fn is_connected(&self) -> bool {
        self.connected_components().len() <= 1
    }

    /// `Ok(())` if connected, else [`GraphError::Disconnected`] with the components.
    pub fn check_connected(&self) -> Result<(), GraphError> {
        let components = self.connected_components();
        if components.len() <= 1 {
            Ok(())
        } else {
            Err(GraphError::Disconnected { components })
        }
    }

    /// Eigenvalues of L ascending (nalgebra `SymmetricEigen`).
    pub fn laplacian_eigenvalues(&self) -> Vec<f64> {
        let mut ev: Vec<f64> = SymmetricEigen::new(self.laplacian())
            .eigenvalues
            .iter()
            .copied()
            .collect();
        ev.sort_by(f64::total_cmp);
        ev
    }

    /// λ2: second smallest eigenvalue of L (algebraic connectivity, docs/model.md#the-network); 0 for a
    /// disconnected graph (decided combinatorially) and for n = 1. Dense and exact up to
    /// [`DENSE_MAX_NODES`] nodes, sparse above (see [`Graph::try_lambda2`]); NaN for a large
    /// graph the sparse solver refuses (topology validation refuses such graphs first, see
    /// [`Graph::check_size_limits`]).
    pub fn lambda2(&self) -> f64 {
        self.try_lambda2().unwrap_or(f64::NAN)
    }

    /// [`Graph::lambda2`], with the reason when a graph above [`DENSE_MAX_NODES`] nodes is too
    /// wide for the sparse solver (Lanczos on `L⁺`, module `graph::sparse`).
    pub fn try_lambda2(&self) -> Result<f64, GraphError> {
        if self.n < 2 || !self.is_connected() {
            return Ok(0.0);
        }
        if self.n <= DENSE_MAX_NODES {
            Ok(self.laplacian_eigenvalues()[1])
        } else {
            sparse::lambda2(self)
        }
    }

    /// λ2 by the sparse solver whatever N (for comparing it with the dense one).
    pub fn lambda2_sparse(&self) -> Result<f64, GraphError> {
        if self.n < 2 || !self.is_connected() {
            return Ok(0.0);
        }
        sparse::lambda2(self)
    }

    /// Whether [`Graph::lambda2`] can be computed within its memory and work limits, decided
    /// in O(N + E) without factorising (always for at most [`DENSE_MAX_NODES`] nodes).
    pub fn check_size_limits(&self) -> Result<(), GraphError> {
        if self.n <= DENSE_MAX_NODES || !self.is_connected() {
            return Ok(());
        }
        sparse::check_limits(self)
    }

    /// [`Graph::neighbors`] of every node at once, in O(N + E) (same entries, same order).
    pub fn neighbor_lists(&self) -> Vec<Vec<(usize, f64)>> {
        let mut out = vec![Vec::new(); self.n];
        for e in &self.edges {
            out[e.i].push((e.j, e.weight));
            out[e.j].push((e.i, e.weight));
        }
        for nb in &mut out {
            nb.sort_by_key(|&(j, _)| j);
        }
        out
    }

    /// [`Graph::incident_edges`] of every node at once, in O(N + E) (same entries, same order).
    pub fn incident_edge_lists(&self) -> Vec<Vec<(usize, f64)>> {
        let mut out = vec![Vec::new(); self.n];
        for (g, e) in self.edges.iter().enumerate() {
            let (bi, bj) = self.b(g);
            out[e.i].push((g, bi));
            out[e.j].push((g, bj));
        }
        out
    }

    /// `L⁺`, the Moore–Penrose pseudo-inverse of L (N×N): `L⁺ = (L + P)⁻¹ - P`, where
    /// `P = Σ_c 1_c 1_cᵀ / |c|` over the connected components c projects onto ker L
    /// (so `L⁺ = (L + 1 1ᵀ/N)⁻¹ - 1 1ᵀ/N` on a connected graph). `L + P` is symmetric
    /// positive definite and is inverted by Cholesky.
    pub fn laplacian_pinv(&self) -> DMatrix<f64> {
        let mut p = DMatrix::zeros(self.n, self.n);
        for c in self.connected_components() {
            let v = 1.0 / c.len() as f64;
            for &r in &c {
                for &s in &c {
                    p[(r, s)] = v;
                }
            }
        }
        let m = self.laplacian() + &p;
        let inv = match m.clone().cholesky() {
            Some(ch) => ch.inverse(),
            None => m
                .try_inverse()
                .expect("L + P is positive definite for a valid graph"),
        };
        inv - p
    }

    /// `B⁺` (E×N), the Moore–Penrose pseudo-inverse of B, as `B⁺ = Bᵀ (B Bᵀ)⁺ = Bᵀ L⁺`
    /// (see [`Graph::laplacian_pinv`]); `B B⁺ = Π` on a connected graph (Lemma 3
    /// (Projection)). Not nalgebra's SVD `pseudo_inverse`: in nalgebra 0.35 that returns
    /// `B B⁺` off from Π by ~1e-3 for some weighted triangles (see the regression test).
    pub fn incidence_pinv(&self) -> DMatrix<f64> {
        self.incidence().transpose() * self.laplacian_pinv()
    }

    /// `Π = I_N - 1_N 1_Nᵀ / N` (docs/model.md#notation).
    pub fn projector(n: usize) -> DMatrix<f64> {
        let c = 1.0 / n as f64;
        DMatrix::from_fn(n, n, |r, s| if r == s { 1.0 - c } else { -c })
    }

    /// Neighbours of node i as `(j, a_ij)`, sorted by j ascending. This fixed order is the
    /// summation order of `ρ_i = Σ_j a_ij (y_j - y_i)` everywhere (docs/model.md#the-network).
    pub fn neighbors(&self, i: usize) -> Vec<(usize, f64)> {
        let mut nb: Vec<(usize, f64)> = self
            .edges
            .iter()
            .filter_map(|e| {
                if e.i == i {
                    Some((e.j, e.weight))
                } else if e.j == i {
                    Some((e.i, e.weight))
                } else {
                    None
                }
            })
            .collect();
        nb.sort_by_key(|&(j, _)| j);
        nb
    }

    /// Edges incident to node i as `(g, b_ig)`, sorted by g ascending (the nonzeros of row i
    /// of B; `u_i = -Σ_g b_ig v_g`, paper (OutputCouplingAtEdges)).
    pub fn incident_edges(&self, i: usize) -> Vec<(usize, f64)> {
        self.edges
            .iter()
            .enumerate()
            .filter_map(|(g, e)| {
                let (bi, bj) = self.b(g);
                if e.i == i {
                    Some((g, bi))
                } else if e.j == i {
                    Some((g, bj))
                } else {
                    None
                }
            })
            .collect()
    }

    /// `Some(a)` (a = weight of edge 1) if the graph is complete with all weights equal to a
    /// (Prop. 2's assumption `a_ij = a`), relative tol 1e-12; else `None` (also for n = 1).
    pub fn complete_uniform_weight(&self) -> Option<f64> {
        let a = self.edges.first()?.weight;
        // Edges are distinct unordered pairs (validated), so N(N-1)/2 of them is complete.
        if self.edges.len() != self.n * (self.n - 1) / 2 {
            return None;
        }
        self.edges.iter().all(|e| rel_eq(e.weight, a)).then_some(a)
    }

    /// `H = (B⁺ ⊗ I_q) R` with q = 1 and `R = diag(R_1, …, R_N)` (docs/model.md#edge-controllers-theorem-2): `r_blocks[i]` is
    /// `R_i` (a 1×m_i row, possibly empty for a node without exosystem). Returns E×m with
    /// `m = Σ m_i`; on a connected graph `B H = Π R` (Lemma 3 (Projection)).
    /// Panics unless `r_blocks.len() == N`.
    pub fn h_matrix(&self, r_blocks: &[Vec<f64>]) -> DMatrix<f64> {
        assert_eq!(
            r_blocks.len(),
            self.n,
            "h_matrix: need one R_i per node ({} nodes, {} blocks)",
            self.n,
            r_blocks.len()
        );
        self.incidence_pinv() * block_diag_rows(r_blocks)
    }
}

impl Graph {
    /// `H = (B⁺ ⊗ I_q) R` for any q (docs/model.md#edge-controllers-theorem-2): `r_blocks[i]` is `R_i`, q×m_i
    /// row-major (empty without exosystem). Returns `E q × m`; block row g (rows
    /// `g q .. g q + q`) is `H_g`. Row `g q + c`, node i's columns, is `B⁺[g,i] R_i[c, ·]`
    /// (one product per entry). q = 1 is [`Graph::h_matrix`], bit for bit.
    pub fn h_matrix_q(&self, r_blocks: &[Vec<f64>], q: usize) -> DMatrix<f64> {
        if q == 1 {
            return self.h_matrix(r_blocks);
        }
        let pinv = self.incidence_pinv();
        let m: usize = r_blocks.iter().map(|r| r.len() / q).sum();
        let e = self.n_edges();
        let mut h = DMatrix::zeros(e * q, m);
        let mut col = 0;
        for (i, r) in r_blocks.iter().enumerate() {
            let mi = r.len() / q;
            for g in 0..e {
                let b = pinv[(g, i)];
                for c in 0..q {
                    for k in 0..mi {
                        h[(g * q + c, col + k)] = b * r[c * mi + k];
                    }
                }
            }
            col += mi;
        }
        h
    }
}

/// `R = diag(R_1, …, R_N)` for 1×m_i rows: N×Σm_i.
fn block_diag_rows(r_blocks: &[Vec<f64>]) -> DMatrix<f64> {
    let m: usize = r_blocks.iter().map(Vec::len).sum();
    let mut r = DMatrix::zeros(r_blocks.len(), m);
    let mut col = 0;
    for (k, row) in r_blocks.iter().enumerate() {
        for &v in row {
            r[(k, col)] = v;
            col += 1;
        }
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn e(i: usize, j: usize, weight: f64) -> Edge {
        Edge { i, j, weight }
    }

    fn max_abs_diff(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
        assert_eq!(a.shape(), b.shape(), "shape mismatch");
        (a - b).abs().max()
    }

    const LBAR: [f64; 16] = [
        5., -1., 0., -4., -1., 14., -9., -4., 0., -9., 10., -1., -4., -4., -1., 9.,
    ];
    const BBAR: [f64; 20] = [
        1., 0., 0., 0., 2., -1., 3., 2., 0., 0., 0., -3., 0., 1., 0., 0., 0., -2., -1., -2.,
    ];
    /// λ2(G1) = 0.09 · smallest nonzero root of det(λI - L̄) = λ(λ³ - 38λ² + 406λ - 1140),
    /// computed with 40-digit decimal bisection.
    const LAMBDA2_G1: f64 = 0.398_860_048_757_089_2;

    fn g1_edges() -> Vec<Edge> {
        vec![
            e(1, 0, 0.09),
            e(2, 1, 0.81),
            e(3, 1, 0.36),
            e(3, 2, 0.09),
            e(3, 0, 0.36),
        ]
    }
    fn g1() -> Graph {
        Graph::new(4, g1_edges()).unwrap()
    }
    fn g2_incidence() -> DMatrix<f64> {
        DMatrix::from_row_slice(
            4,
            6,
            &[
                1., 1., 1., 0., 0., 0., -1., 0., 0., 1., 1., 0., 0., -1., 0., 0., -1., 1., 0., 0.,
                -1., -1., 0., -1.,
            ],
        )
    }
    fn g2() -> Graph {
        Graph::from_incidence(&g2_incidence()).unwrap()
    }

    /// L = B Bᵀ, Bᵀ 1 = 0, B B⁺ = Π, B⁺ shape.
    fn check_identities(g: &Graph) {
        let l = g.laplacian();
        let b = g.incidence();
        let scale = 1.0 + l.abs().max();
        assert!(max_abs_diff(&l, &(&b * b.transpose())) <= 1e-12 * scale);
        let bt1 = b.transpose() * DMatrix::from_element(g.n, 1, 1.0);
        assert!(bt1.abs().max() <= 1e-12 * scale);
        let bp = g.incidence_pinv();
        assert_eq!(bp.shape(), (g.n_edges(), g.n));
        assert!(max_abs_diff(&(&b * &bp), &Graph::projector(g.n)) <= 1e-10);
        check_penrose(&b, &bp);
        // Eigenvalues: Σλ = tr L, Σλ² = ‖L‖_F².
        let ev = g.laplacian_eigenvalues();
        assert!((ev.iter().sum::<f64>() - l.trace()).abs() <= 1e-12 * scale * g.n as f64);
        let sq: f64 = ev.iter().map(|x| x * x).sum();
        assert!((sq - l.norm_squared()).abs() <= 1e-12 * scale * scale * g.n as f64);
        // The eigen-decomposition behind them is a true one: L V = V Λ, Vᵀ V = I.
        let se = SymmetricEigen::new(l.clone());
        let v = &se.eigenvectors;
        let lv = &l * v - v * DMatrix::from_diagonal(&se.eigenvalues);
        assert!(lv.abs().max() <= 1e-12 * scale * g.n as f64, "L V != V Λ");
        let id = DMatrix::<f64>::identity(g.n, g.n);
        assert!(max_abs_diff(&(v.transpose() * v), &id) <= 1e-12 * g.n as f64);
    }

    /// The four Penrose conditions for `X = B⁺`, with tolerance 1e-10 relative to ‖B‖, ‖X‖.
    fn check_penrose(b: &DMatrix<f64>, x: &DMatrix<f64>) {
        let (nb, nx) = (1.0 + b.abs().max(), 1.0 + x.abs().max());
        let (bx, xb) = (b * x, x * b);
        assert!(max_abs_diff(&(&bx * b), b) <= 1e-10 * nb, "B X B != B");
        assert!(max_abs_diff(&(&xb * x), x) <= 1e-10 * nx, "X B X != X");
        assert!(
            max_abs_diff(&bx, &bx.transpose()) <= 1e-10,
            "B X not symmetric"
        );
        assert!(
            max_abs_diff(&xb, &xb.transpose()) <= 1e-10,
            "X B not symmetric"
        );
    }

    #[test]
    fn graph_pinv_regression_weighted_triangle() {
        // nalgebra 0.35's SVD pseudo_inverse gives ‖B B⁺ - Π‖ ≈ 1e-3 on this graph.
        let g = Graph::new(
            3,
            vec![
                e(1, 0, 6.575301355597359),
                e(2, 1, 9.483164140413509),
                e(2, 0, 9.880653104360707),
            ],
        )
        .unwrap();
        check_identities(&g);
        let lp = g.laplacian_pinv();
        check_penrose(&g.laplacian(), &lp);
        assert!(max_abs_diff(&(g.laplacian() * &lp), &Graph::projector(3)) <= 1e-12);
    }

    #[test]
    fn graph_pinv_disconnected() {
        let g = Graph::new(5, vec![e(0, 3, 1.0), e(4, 1, 2.0), e(3, 2, 0.5)]).unwrap();
        let (b, bp) = (g.incidence(), g.incidence_pinv());
        check_penrose(&b, &bp);
        // B B⁺ = I - P: the orthogonal projector onto (ker L)⊥, P = per-component averaging.
        let mut expect = DMatrix::<f64>::identity(5, 5);
        for c in g.connected_components() {
            for &r in &c {
                for &s in &c {
                    expect[(r, s)] -= 1.0 / c.len() as f64;
                }
            }
        }
        assert!(max_abs_diff(&(&b * &bp), &expect) <= 1e-12);
    }

    #[test]
    fn graph_g1_from_edges_and_incidence_agree() {
        let a = g1();
        let b = Graph::from_incidence(&(0.3 * DMatrix::from_row_slice(4, 5, &BBAR))).unwrap();
        assert_eq!(a.n, b.n);
        assert_eq!(a.n_edges(), 5);
        assert_eq!(b.n_edges(), 5);
        for (x, y) in a.edges.iter().zip(&b.edges) {
            assert_eq!((x.i, x.j), (y.i, y.j));
            assert!(rel_eq(x.weight, y.weight), "{x:?} vs {y:?}");
        }
        assert!(max_abs_diff(&a.incidence(), &b.incidence()) <= 1e-15);
        assert!(max_abs_diff(&a.laplacian(), &b.laplacian()) <= 1e-15);
    }

    #[test]
    fn graph_g1_matrices() {
        let g = g1();
        let lbar = DMatrix::from_row_slice(4, 4, &LBAR);
        assert!(max_abs_diff(&g.laplacian(), &(0.09 * lbar)) <= 1e-12);
        let bbar = DMatrix::from_row_slice(4, 5, &BBAR);
        assert!(max_abs_diff(&g.incidence(), &(0.3 * bbar)) <= 1e-12);
        let a = g.adjacency();
        assert_eq!(a, a.transpose());
        assert_eq!(a[(0, 1)], 0.09);
        assert_eq!(a[(0, 2)], 0.0);
        check_identities(&g);
        assert!(g.is_connected());
        assert!(g.check_connected().is_ok());
    }

    #[test]
    fn graph_g1_lambda2() {
        let g = g1();
        let l2 = g.lambda2();
        assert!((l2 - 0.398860).abs() < 1e-6, "λ2 = {l2}");
        assert!((l2 - LAMBDA2_G1).abs() < 1e-12, "λ2 = {l2}");
        let ev = g.laplacian_eigenvalues();
        assert_eq!(ev.len(), 4);
        assert!(ev.windows(2).all(|w| w[0] <= w[1]));
        assert!(ev[0].abs() < 1e-12);
        // Trace of L̄ is 38: the eigenvalues of L sum to 0.09 · 38.
        assert!((ev.iter().sum::<f64>() - 0.09 * 38.0).abs() < 1e-12);
        assert!(
            l2 < 1.0,
            "G1 fails the strong coupling condition λ2 > σ = 1"
        );
    }

    #[test]
    fn graph_g2_complete() {
        let g = g2();
        assert_eq!(g.n_edges(), 6);
        assert!(g.edges.iter().all(|x| x.weight == 1.0));
        assert_eq!(g.incidence(), g2_incidence());
        assert!(max_abs_diff(&g.laplacian(), &(4.0 * Graph::projector(4))) <= 1e-12);
        assert!((g.lambda2() - 4.0).abs() <= 1e-12);
        check_identities(&g);
        assert_eq!(g.complete_uniform_weight(), Some(1.0));
        assert_eq!(g1().complete_uniform_weight(), None);
    }

    #[test]
    fn graph_complete_uniform_weight_cases() {
        let tri = |w3: f64| Graph::new(3, vec![e(0, 1, 2.0), e(1, 2, 2.0), e(2, 0, w3)]).unwrap();
        assert_eq!(tri(2.0).complete_uniform_weight(), Some(2.0));
        assert_eq!(
            tri(2.0 * (1.0 + 1e-14)).complete_uniform_weight(),
            Some(2.0)
        );
        assert_eq!(tri(2.0 * (1.0 + 1e-9)).complete_uniform_weight(), None);
        let path = Graph::new(3, vec![e(0, 1, 1.0), e(1, 2, 1.0)]).unwrap();
        assert_eq!(path.complete_uniform_weight(), None);
        assert_eq!(
            Graph::new(1, vec![]).unwrap().complete_uniform_weight(),
            None
        );
        let k2 = Graph::new(2, vec![e(1, 0, 0.5)]).unwrap();
        assert_eq!(k2.complete_uniform_weight(), Some(0.5));
    }

    #[test]
    fn graph_h_matrix_projection_g1() {
        // Paper §V: nodes 1, 2 constant (R = [1]), nodes 3, 4 harmonic (R = [1 0]).
        let g = g1();
        let blocks = vec![vec![1.0], vec![1.0], vec![1.0, 0.0], vec![1.0, 0.0]];
        let h = g.h_matrix(&blocks);
        assert_eq!(h.shape(), (5, 6));
        let r = block_diag_rows(&blocks);
        assert_eq!(
            r,
            DMatrix::from_row_slice(
                4,
                6,
                &[
                    1., 0., 0., 0., 0., 0., 0., 1., 0., 0., 0., 0., 0., 0., 1., 0., 0., 0., 0., 0.,
                    0., 0., 1., 0.,
                ]
            )
        );
        // Lemma 3 consequence: (B ⊗ I) H = (Π ⊗ I) R.
        let lhs = g.incidence() * &h;
        assert!(max_abs_diff(&lhs, &(Graph::projector(4) * &r)) <= 1e-10);
        // Columns of the unused harmonic components are zero.
        assert!(h.column(3).abs().max() == 0.0 && h.column(5).abs().max() == 0.0);
        // A node without exosystem contributes no column.
        let h2 = g.h_matrix(&[vec![], vec![1.0], vec![], vec![0.5, 0.0]]);
        assert_eq!(h2.shape(), (5, 3));
    }

    #[test]
    #[should_panic(expected = "one R_i per node")]
    fn graph_h_matrix_wrong_block_count_panics() {
        g1().h_matrix(&[vec![1.0]]);
    }

    #[test]
    fn graph_orientation_independence() {
        let g = g1();
        let (b, bp, l, l2) = (
            g.incidence(),
            g.incidence_pinv(),
            g.laplacian(),
            g.lambda2(),
        );
        for flip in 0..g.n_edges() {
            let mut edges = g1_edges();
            let x = edges[flip];
            edges[flip] = e(x.j, x.i, x.weight);
            let f = Graph::new(4, edges).unwrap();
            let (fb, fbp) = (f.incidence(), f.incidence_pinv());
            for g_ in 0..g.n_edges() {
                let sign = if g_ == flip { -1.0 } else { 1.0 };
                assert_eq!(fb.column(g_), sign * b.column(g_));
                assert!((fbp.row(g_) - sign * bp.row(g_)).abs().max() <= 1e-10);
            }
            assert_eq!(f.laplacian(), l);
            assert_eq!(f.lambda2(), l2);
            check_identities(&f);
        }
    }

    #[test]
    fn graph_errors_new() {
        assert_eq!(Graph::new(0, vec![]), Err(GraphError::NoNodes));
        assert_eq!(
            Graph::new(3, vec![e(0, 1, 1.0), e(2, 2, 1.0)]),
            Err(GraphError::SelfLoop { edge: 1, node: 2 })
        );
        assert_eq!(
            Graph::new(3, vec![e(0, 1, 1.0), e(1, 2, 1.0), e(0, 1, 2.0)]),
            Err(GraphError::DuplicateEdge {
                first: 0,
                second: 2,
                i: 0,
                j: 1
            })
        );
        assert_eq!(
            Graph::new(3, vec![e(2, 1, 1.0), e(0, 1, 1.0), e(1, 2, 2.0)]),
            Err(GraphError::DuplicateEdge {
                first: 0,
                second: 2,
                i: 1,
                j: 2
            })
        );
        for w in [0.0, -1.0, -0.0, f64::INFINITY] {
            assert_eq!(
                Graph::new(2, vec![e(0, 1, w)]),
                Err(GraphError::NonPositiveWeight { edge: 0, weight: w })
            );
        }
        assert!(matches!(
            Graph::new(2, vec![e(0, 1, f64::NAN)]),
            Err(GraphError::NonPositiveWeight { edge: 0, weight }) if weight.is_nan()
        ));
        assert_eq!(
            Graph::new(3, vec![e(0, 1, 1.0), e(1, 3, 1.0)]),
            Err(GraphError::NodeOutOfRange {
                edge: 1,
                node: 3,
                n: 3
            })
        );
        assert_eq!(
            Graph::new(3, vec![e(7, 1, 1.0)]),
            Err(GraphError::NodeOutOfRange {
                edge: 0,
                node: 7,
                n: 3
            })
        );
    }

    #[test]
    fn graph_error_messages_are_one_based() {
        let msg = |r: Result<Graph, GraphError>| r.unwrap_err().to_string();
        let m = msg(Graph::new(3, vec![e(0, 1, 1.0), e(1, 3, 1.0)]));
        assert!(
            m.contains("edge 2") && m.contains("node 4") && m.contains("3 nodes"),
            "{m}"
        );
        let m = msg(Graph::new(3, vec![e(0, 0, 1.0)]));
        assert!(m.contains("edge 1") && m.contains("node 1"), "{m}");
        let m = msg(Graph::new(3, vec![e(0, 1, 1.0), e(1, 0, 1.0)]));
        assert!(
            m.contains("edges 1 and 2") && m.contains("nodes 1 and 2"),
            "{m}"
        );
        let m = msg(Graph::new(2, vec![e(0, 1, -2.0)]));
        assert!(m.contains("edge 1") && m.contains("-2"), "{m}");
        let m = msg(Graph::from_incidence(&DMatrix::from_row_slice(
            2,
            2,
            &[1.0, 1.0, -1.0, 1.0],
        )));
        assert!(m.contains("column 2"), "{m}");
        let d = Graph::new(4, vec![e(0, 2, 1.0)]).unwrap();
        let m = d.check_connected().unwrap_err().to_string();
        assert!(m.contains("{1, 3}, {2}, {4}"), "{m}");
    }

    #[test]
    fn graph_errors_from_incidence() {
        let col = |v: &[f64]| Graph::from_incidence(&DMatrix::from_column_slice(v.len(), 1, v));
        let column_err = |r: Result<Graph, GraphError>| match r {
            Err(GraphError::BadIncidenceColumn { column, reason }) => (column, reason),
            other => panic!("expected BadIncidenceColumn, got {other:?}"),
        };
        let (c, why) = column_err(col(&[1.0, 1.0, -1.0]));
        assert_eq!(c, 0);
        assert!(why.contains("positive"), "{why}");
        let (_, why) = column_err(col(&[-1.0, -1.0, 1.0]));
        assert!(why.contains("negative"), "{why}");
        let (_, why) = column_err(col(&[1.0, -2.0, 0.0]));
        assert!(why.contains("magnitudes differ"), "{why}");
        let (_, why) = column_err(col(&[0.0, 1.0, 0.0]));
        assert!(why.contains("no negative"), "{why}");
        let (_, why) = column_err(col(&[0.0, -1.0, 0.0]));
        assert!(why.contains("no positive"), "{why}");
        let (_, why) = column_err(col(&[0.0, 0.0, 0.0]));
        assert!(why.contains("zero"), "{why}");
        column_err(col(&[f64::NAN, -1.0, 1.0]));
        column_err(col(&[f64::INFINITY, -1.0, 0.0]));
        // Equal within the relative tolerance is accepted; weight = |b_i| |b_j|.
        let ok = col(&[0.0, -2.0, 2.0 * (1.0 + 1e-14)]).unwrap();
        assert_eq!((ok.edges[0].i, ok.edges[0].j), (1, 2));
        assert!(rel_eq(ok.edges[0].weight, 4.0));
        // Bad column reported with its own (0-based) index.
        let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, -1.0, 1.0, 0.0, 1.0]);
        assert_eq!(column_err(Graph::from_incidence(&b)).0, 1);
        // Duplicate columns are caught by the edge validation.
        let b = DMatrix::from_row_slice(2, 2, &[1.0, -1.0, -1.0, 1.0]);
        assert!(matches!(
            Graph::from_incidence(&b),
            Err(GraphError::DuplicateEdge {
                first: 0,
                second: 1,
                ..
            })
        ));
        assert_eq!(
            Graph::from_incidence(&DMatrix::zeros(0, 0)),
            Err(GraphError::NoNodes)
        );
    }

    #[test]
    fn graph_disconnected() {
        let g = Graph::new(5, vec![e(0, 3, 1.0), e(4, 1, 2.0), e(3, 2, 0.5)]).unwrap();
        assert_eq!(g.connected_components(), vec![vec![0, 2, 3], vec![1, 4]]);
        assert!(!g.is_connected());
        assert_eq!(g.lambda2(), 0.0);
        assert_eq!(
            g.check_connected(),
            Err(GraphError::Disconnected {
                components: vec![vec![0, 2, 3], vec![1, 4]]
            })
        );
        // Two zero eigenvalues, one per component.
        let ev = g.laplacian_eigenvalues();
        assert!(ev[0].abs() < 1e-12 && ev[1].abs() < 1e-12 && ev[2] > 0.1);
        let isolated = Graph::new(3, vec![]).unwrap();
        assert_eq!(
            isolated.connected_components(),
            vec![vec![0], vec![1], vec![2]]
        );
        assert_eq!(isolated.incidence_pinv().shape(), (0, 3));
        let single = Graph::new(1, vec![]).unwrap();
        assert!(single.is_connected());
        assert_eq!(single.lambda2(), 0.0);
        assert_eq!(single.connected_components(), vec![vec![0]]);
    }

    #[test]
    fn graph_neighbors_and_incident_edges_order() {
        let g = g1();
        let s = |w: f64| w.sqrt();
        assert_eq!(g.neighbors(0), vec![(1, 0.09), (3, 0.36)]);
        assert_eq!(g.neighbors(1), vec![(0, 0.09), (2, 0.81), (3, 0.36)]);
        assert_eq!(g.neighbors(2), vec![(1, 0.81), (3, 0.09)]);
        assert_eq!(g.neighbors(3), vec![(0, 0.36), (1, 0.36), (2, 0.09)]);
        assert_eq!(g.incident_edges(0), vec![(0, s(0.09)), (4, s(0.36))]);
        assert_eq!(
            g.incident_edges(1),
            vec![(0, -s(0.09)), (1, s(0.81)), (2, s(0.36))]
        );
        assert_eq!(g.incident_edges(2), vec![(1, -s(0.81)), (3, s(0.09))]);
        assert_eq!(
            g.incident_edges(3),
            vec![(2, -s(0.36)), (3, -s(0.09)), (4, -s(0.36))]
        );
        // incident_edges is exactly row i of B, bit for bit.
        let b = g.incidence();
        for i in 0..4 {
            for (gg, v) in g.incident_edges(i) {
                assert_eq!(b[(i, gg)].to_bits(), v.to_bits());
            }
            assert_eq!(
                g.incident_edges(i).len(),
                b.row(i).iter().filter(|v| **v != 0.0).count()
            );
        }
        assert_eq!(g.b(1), (-(0.81f64.sqrt()), 0.81f64.sqrt()));
    }

    #[test]
    fn graph_projector() {
        let p = Graph::projector(4);
        assert!(max_abs_diff(&(&p * &p), &p) <= 1e-15);
        assert!((p.row_sum()).abs().max() <= 1e-15);
        assert_eq!(p[(0, 0)], 0.75);
        assert_eq!(p[(0, 1)], -0.25);
        assert_eq!(Graph::projector(1), DMatrix::from_element(1, 1, 0.0));
    }

    #[test]
    fn graph_serde_round_trip_validates() {
        let g = g1();
        let s = serde_json::to_string(&g).unwrap();
        let back: Graph = serde_json::from_str(&s).unwrap();
        assert_eq!(back, g);
        let bad = r#"{"n":2,"edges":[{"i":0,"j":0,"weight":1.0}]}"#;
        let err = serde_json::from_str::<Graph>(bad).unwrap_err().to_string();
        assert!(err.contains("self-loop"), "{err}");
    }

    /// A random connected graph: random spanning tree (node k hangs off a node < k) plus
    /// random extra edges, random weights and orientations.
    fn connected_graph() -> impl Strategy<Value = (Graph, Vec<bool>)> {
        (2usize..12).prop_flat_map(|n| {
            let pairs = n * (n - 1) / 2;
            (
                Just(n),
                proptest::collection::vec(any::<proptest::sample::Index>(), n - 1),
                proptest::collection::vec(proptest::bool::weighted(0.3), pairs),
                proptest::collection::vec(0.01f64..10.0, pairs),
                proptest::collection::vec(any::<bool>(), pairs),
                proptest::collection::vec(any::<bool>(), pairs),
            )
                .prop_map(|(n, parents, extra, weights, orient, flips)| {
                    let mut pairs_used = Vec::new();
                    for (k, p) in parents.iter().enumerate() {
                        pairs_used.push((p.index(k + 1), k + 1));
                    }
                    let mut idx = 0;
                    for a in 0..n {
                        for b in (a + 1)..n {
                            if extra[idx] && !pairs_used.contains(&(a, b)) {
                                pairs_used.push((a, b));
                            }
                            idx += 1;
                        }
                    }
                    let edges = pairs_used
                        .iter()
                        .enumerate()
                        .map(|(g, &(a, b))| {
                            let (i, j) = if orient[g] { (a, b) } else { (b, a) };
                            e(i, j, weights[g])
                        })
                        .collect();
                    let flips = flips[..pairs_used.len()].to_vec();
                    (Graph::new(n, edges).unwrap(), flips)
                })
        })
    }

    proptest! {
        #[test]
        fn graph_prop_connected_identities((g, flips) in connected_graph()) {
            prop_assert!(g.is_connected());
            check_identities(&g);
            // The all-nodes lists are the per-node ones, entry for entry and bit for bit.
            let (nl, il) = (g.neighbor_lists(), g.incident_edge_lists());
            for i in 0..g.n {
                prop_assert_eq!(&nl[i], &g.neighbors(i));
                prop_assert_eq!(&il[i], &g.incident_edges(i));
            }
            // Below DENSE_MAX_NODES λ2 is the dense eigenvalue, unchanged; the sparse solver
            // agrees with it.
            prop_assert_eq!(g.lambda2().to_bits(), g.laplacian_eigenvalues()[1].to_bits());
            let sparse = g.lambda2_sparse().unwrap();
            prop_assert!((sparse - g.lambda2()).abs() <= 1e-9 * g.lambda2().max(1.0));
            let l2 = g.lambda2();
            prop_assert!(l2 > 1e-6, "λ2 = {}", l2);
            let flipped = Graph::new(
                g.n,
                g.edges
                    .iter()
                    .zip(&flips)
                    .map(|(x, &f)| if f { e(x.j, x.i, x.weight) } else { *x })
                    .collect(),
            )
            .unwrap();
            prop_assert_eq!(flipped.laplacian(), g.laplacian());
            prop_assert!((flipped.lambda2() - l2).abs() <= 1e-12 * (1.0 + l2));
            check_identities(&flipped);
            let (b, fb) = (g.incidence(), flipped.incidence());
            let (bp, fbp) = (g.incidence_pinv(), flipped.incidence_pinv());
            for (k, &f) in flips.iter().enumerate() {
                let sign = if f { -1.0 } else { 1.0 };
                prop_assert_eq!(fb.column(k), sign * b.column(k));
                prop_assert!((fbp.row(k) - sign * bp.row(k)).abs().max() <= 1e-10);
            }
        }
    }
}
