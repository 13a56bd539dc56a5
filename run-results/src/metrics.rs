//! Numbers computed from the recorded rows while they are written: the output sync error
//! `max_i |y_i - ȳ|` over time, the spread of `x_{i,1}`, the adaptive gains, and — for runs
//! the paper's proofs cover — the Lyapunov function of Theorem 1 or Theorem 2 (docs/model.md#lyapunov-functions).
//!
//! Lyapunov functions, with `Φ(x, x') = ½ (x - x')ᵀ P (x - x')` (paper Prop. 4's storage for a
//! Lur'e plant):
//!
//! ```text
//! Theorem 1: V = ½ xᵀ (L ⊗ P) x + ½ Σ_i |ξ_i - w_i|² + Σ_i (k_i - k*)² / (2 γ_i)
//! Theorem 2: W = (1/2N) Σ_i Σ_j Φ(x_i, x_j) + ½ Σ_g |ζ_g - w|² + Σ_g (κ_g - κ*)² / (2 δ_g)
//! ```
//!
//! with `k* = κ* = 2σ/λ2` (so `k* λ2 > σ` whenever σ > 0). `½ xᵀ (L ⊗ P) x` is the paper's
//! eq. (V1), `½ Σ_i Σ_j a_ij Φ(x_i, x_j)`; it is evaluated as `½ Σ_{edges} a_ij (x_i - x_j)ᵀ P
//! (x_i - x_j)`, the same number without the cancellation of the expanded quadratic form.
//! The proofs give `V̇ ≤ -(k* λ2 - σ) λ2 |ỹ|²` and `Ẇ ≤ -(κ* λ2 - σ) |ỹ|²`: neither may grow
//! along a run beyond integration error.

use cosync_core::network::Network;
use cosync_core::record::Layout;
use cosync_core::topology::{EdgeSpec, NodeLaw, PlantKind, Topology};
use serde_json::{Map, Value, json};

/// Which of the paper's Lyapunov functions applies to a run: the theory's
/// ([`cosync_core::theory::Coverage::lyapunov`]), not decided here.
pub use cosync_core::theory::LyapunovFunction as LyapunovKind;

/// The summary's name of a Lyapunov function.
fn kind_name(kind: LyapunovKind) -> &'static str {
    match kind {
        LyapunovKind::Theorem1 => "theorem1",
        LyapunovKind::Theorem2 => "theorem2",
    }
}

/// The topology facts a Lyapunov function needs.
#[derive(Clone, Debug, PartialEq)]
pub struct LyapunovSpec {
    pub kind: LyapunovKind,
    /// Plant state dimension n (every node has the same plant dimension).
    pub n: usize,
    /// `P` (n×n, row-major), the same for every node.
    pub p: Vec<f64>,
    /// σ = max over plants of the shortage of passivity.
    pub sigma: f64,
    pub lambda2: f64,
    /// `k* = κ* = 2σ/λ2`.
    pub k_star: f64,
    /// Graph edges `(i, j, a_ij)`, 0-based.
    pub edges: Vec<(usize, usize, f64)>,
    /// γ_i per node (Theorem 1) or δ_g per edge (Theorem 2).
    pub rates: Vec<f64>,
}

/// What [`Metrics`] needs to know about the topology beyond the record layout.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricsSpec {
    /// N, the number of nodes.
    pub nodes: usize,
    /// Plant state dimension per node (`None` for a custom plant).
    pub dims: Vec<Option<usize>>,
    /// Storage matrix P of each node's plant, n×n row-major (`None` for a custom plant or a
    /// Lur'e plant without `p`).
    pub p: Vec<Option<Vec<f64>>>,
    /// The off-diagonal nonzeros of the Laplacian as `(i, j, a_ij = -L_ij)` with i < j, sorted
    /// (O(E), not the dense N×N L, so that a large network's run does not allocate N²).
    pub laplacian_edges: Vec<(usize, usize, f64)>,
    pub lambda2: f64,
    /// σ = max over plants (`None` when a custom plant makes it unknown).
    pub sigma: Option<f64>,
    /// The Lyapunov function of the covering result's proof, from the theory's verdict
    /// (Theorem 1's V: every node in mode `full`; Theorem 2's W: every edge in mode `full`).
    pub kind: Option<LyapunovKind>,
    /// γ_i of each node's adaptive Theorem 1 controller.
    pub gamma: Vec<Option<f64>>,
    /// δ_g of each edge's adaptive Theorem 2 controller.
    pub delta: Vec<Option<f64>>,
}

impl MetricsSpec {
    /// The Lyapunov function's facts, when one applies and every plant has the same P.
    pub fn lyapunov(&self) -> Option<LyapunovSpec> {
        let kind = self.kind?;
        let sigma = self.sigma?;
        if self.lambda2 <= 0.0 {
            return None;
        }
        let p0 = self.p.first()?.clone()?;
        let n = self.dims.first().copied().flatten()?;
        if p0.len() != n * n
            || self.p.iter().any(|p| p.as_ref() != Some(&p0))
            || self.dims.iter().any(|d| *d != Some(n))
        {
            return None;
        }
        let rates: Vec<f64> = match kind {
            LyapunovKind::Theorem1 => self.gamma.iter().copied().collect::<Option<_>>()?,
            LyapunovKind::Theorem2 => self.delta.iter().copied().collect::<Option<_>>()?,
        };
        let edges = self.laplacian_edges.clone();
        // A single node has λ2 = 0 (refused above): V and W need two nodes.
        Some(LyapunovSpec {
            kind,
            n,
            p: p0,
            sigma,
            lambda2: self.lambda2,
            k_star: 2.0 * sigma / self.lambda2,
            edges,
            rates,
        })
    }
}

/// Collects the topology facts of [`MetricsSpec`]: P, σ and n per plant, L, λ2, the
/// controller modes and adaptation rates.
pub fn spec(topology: &Topology, network: &Network) -> MetricsSpec {
    let graph = &topology.graph;
    let nodes = graph.n;
    let mut p = Vec::with_capacity(nodes);
    let mut dims = Vec::with_capacity(nodes);
    let mut sigma: Option<f64> = Some(0.0);
    for node in &topology.nodes {
        match &node.plant.kind {
            PlantKind::BuiltIn(plant) => {
                p.push(plant.storage_matrix());
                dims.push(Some(plant.state_dim()));
                sigma = sigma.zip(plant.known_sigma()).map(|(s, p)| s.max(p));
            }
            PlantKind::Custom(_) => {
                p.push(None);
                dims.push(None);
                sigma = None;
            }
        }
    }
    let gamma: Vec<Option<f64>> = topology
        .nodes
        .iter()
        .map(|node| match node.controller.as_ref().map(|c| &c.law) {
            Some(NodeLaw::Theorem1 { mode, gamma, .. }) => mode.is_adaptive().then_some(*gamma),
            _ => None,
        })
        .collect();
    let delta: Vec<Option<f64>> = topology
        .edges
        .iter()
        .map(|e| match e {
            EdgeSpec::Controller { mode, delta, .. } => mode.is_adaptive().then_some(*delta),
            _ => None,
        })
        .collect();
    // -L_ij = a_ij exactly (L = Δ - A), in the order (i, j) ascending, i < j.
    let mut laplacian_edges: Vec<(usize, usize, f64)> = graph
        .edges
        .iter()
        .map(|e| (e.i.min(e.j), e.i.max(e.j), e.weight))
        .collect();
    laplacian_edges.sort_by_key(|&(i, j, _)| (i, j));
    MetricsSpec {
        nodes,
        dims,
        p,
        laplacian_edges,
        lambda2: network.lambda2,
        sigma,
        kind: cosync_core::theory::classify(topology).lyapunov(),
        gamma,
        delta,
    }
}

/// `(a - b)ᵀ P (a - b)` with P n×n row-major.
fn quad_diff(p: &[f64], a: &[f64], b: &[f64]) -> f64 {
    let n = a.len();
    let mut acc = 0.0;
    for r in 0..n {
        let dr = a[r] - b[r];
        let mut row = 0.0;
        for c in 0..n {
            row += p[r * n + c] * (a[c] - b[c]);
        }
        acc += dr * row;
    }
    acc
}

/// The Lyapunov function with its columns resolved in the record layout.
struct Lyapunov {
    spec: LyapunovSpec,
    /// Plant state columns `node<i>.x1..xn`, per node.
    x: Vec<Vec<usize>>,
    /// Pairs (controller state column, exosystem state column) compared in the |· - w|² term:
    /// Theorem 1: `(node<i>.xi<k>, exo<i>.w<k>)`; Theorem 2: `(edge<g>.zeta<k>, w_k stacked)`.
    tracking: Vec<(usize, usize)>,
    /// Adaptive gain column per node (`node<i>.k`) or per edge (`edge<g>.kappa`).
    gains: Vec<usize>,
    /// Scratch: plant states of one row, per node.
    xs: Vec<Vec<f64>>,
}

impl Lyapunov {
    fn resolve(layout: &Layout, spec: &LyapunovSpec, nodes: usize) -> Option<Self> {
        let x: Option<Vec<Vec<usize>>> = (1..=nodes)
            .map(|i| {
                (1..=spec.n)
                    .map(|k| layout.column(&format!("node{i}"), &format!("x{k}")))
                    .collect()
            })
            .collect();
        let x = x?;
        // Exosystem state columns of each node, in node order.
        let exo_cols = |i: usize| -> Vec<usize> {
            (1..)
                .map_while(|k| layout.column(&format!("exo{i}"), &format!("w{k}")))
                .collect()
        };
        let mut tracking = Vec::new();
        let gains: Option<Vec<usize>> = match spec.kind {
            LyapunovKind::Theorem1 => {
                for i in 1..=nodes {
                    let w = exo_cols(i);
                    let xi: Vec<usize> = (1..)
                        .map_while(|k| layout.column(&format!("node{i}"), &format!("xi{k}")))
                        .collect();
                    if w.len() != xi.len() {
                        return None;
                    }
                    tracking.extend(xi.into_iter().zip(w));
                }
                (1..=nodes)
                    .map(|i| layout.column(&format!("node{i}"), "k"))
                    .collect()
            }
            LyapunovKind::Theorem2 => {
                let w: Vec<usize> = (1..=nodes).flat_map(exo_cols).collect();
                let edges = spec.edges.len();
                for g in 1..=edges {
                    let zeta: Vec<usize> = (1..)
                        .map_while(|k| layout.column(&format!("edge{g}"), &format!("zeta{k}")))
                        .collect();
                    if zeta.len() != w.len() {
                        return None;
                    }
                    tracking.extend(zeta.into_iter().zip(w.iter().copied()));
                }
                (1..=edges)
                    .map(|g| layout.column(&format!("edge{g}"), "kappa"))
                    .collect()
            }
        };
        let gains = gains?;
        if gains.len() != spec.rates.len() {
            return None;
        }
        Some(Self {
            spec: spec.clone(),
            xs: vec![vec![0.0; spec.n]; nodes],
            x,
            tracking,
            gains,
        })
    }

    /// V (Theorem 1) or W (Theorem 2) of one row.
    fn value(&mut self, values: &[f64]) -> f64 {
        for (xs, cols) in self.xs.iter_mut().zip(&self.x) {
            for (v, &c) in xs.iter_mut().zip(cols) {
                *v = values[c];
            }
        }
        let p = &self.spec.p;
        let storage = match self.spec.kind {
            // ½ xᵀ (L ⊗ P) x = ½ Σ_{edges} a_ij (x_i - x_j)ᵀ P (x_i - x_j).
            LyapunovKind::Theorem1 => {
                let mut acc = 0.0;
                for &(i, j, a) in &self.spec.edges {
                    acc += a * quad_diff(p, &self.xs[i], &self.xs[j]);
                }
                0.5 * acc
            }
            // (1/2N) Σ_i Σ_j ½ (x_i - x_j)ᵀ P (x_i - x_j) = (1/2N) Σ_{i<j} (x_i - x_j)ᵀ P (x_i - x_j).
            LyapunovKind::Theorem2 => {
                let n = self.xs.len();
                let mut acc = 0.0;
                for i in 0..n {
                    for j in i + 1..n {
                        acc += quad_diff(p, &self.xs[i], &self.xs[j]);
                    }
                }
                acc / (2.0 * n as f64)
            }
        };
        let mut tracking = 0.0;
        for &(c, w) in &self.tracking {
            let e = values[c] - values[w];
            tracking += e * e;
        }
        let mut gains = 0.0;
        for (&c, &rate) in self.gains.iter().zip(&self.spec.rates) {
            let e = values[c] - self.spec.k_star;
            gains += e * e / (2.0 * rate);
        }
        storage + 0.5 * tracking + gains
    }
}

/// The sync-error checkpoints of the summary (`sync_error_at`).
const CHECKPOINTS: [f64; 4] = [10.0, 25.0, 50.0, 100.0];
/// The tolerances of the summary's settling times (`settles_below_1e-3`, `settles_below_1e-6`).
const TOLERANCES: [f64; 2] = [1e-3, 1e-6];

/// Accumulates the metrics record by record, in memory that does not depend on the number of
/// records (a 10^8-step run keeps the same few numbers as a 100-step one): every summary
/// number is a running quantity — the last value, the value at the last record before a
/// checkpoint, the start of the current stretch below a tolerance, the largest increase.
pub struct Metrics {
    /// Columns (in a row without `t`) of each node's output: `y`, or `y1 … yq` with q outputs.
    y_cols: Vec<Vec<usize>>,
    /// Column of each node's `x1`.
    x1_cols: Vec<usize>,
    /// Adaptive gain columns (`k`, `k_<j>`, `kappa`) with their full names.
    gain_cols: Vec<(String, usize)>,
    lyapunov: Option<Lyapunov>,
    /// (t, sync error) of the last record.
    last_sync: Option<(f64, f64)>,
    /// Sync error of the last record at or before each of [`CHECKPOINTS`].
    at_checkpoint: [Option<f64>; CHECKPOINTS.len()],
    /// Per [`TOLERANCES`]: the first time of the current run of records below it.
    below_since: [Option<f64>; TOLERANCES.len()],
    /// V (or W) of the first and of the last record.
    lyapunov_first: Option<f64>,
    lyapunov_last: Option<f64>,
    /// The largest `V(t_{r+1}) - V(t_r)` so far.
    lyapunov_max_increase: Option<f64>,
    last_values: Vec<f64>,
}

/// Whether a recorded quantity is an adaptive gain: `k`, `k_<j>` or `kappa`.
pub fn is_gain(quantity: &str) -> bool {
    quantity == "k"
        || quantity == "kappa"
        || quantity
            .strip_prefix("k_")
            .is_some_and(|j| !j.is_empty() && j.bytes().all(|b| b.is_ascii_digit()))
}

impl Metrics {
    pub fn new(layout: &Layout, spec: &MetricsSpec) -> Self {
        let nodes = spec.nodes;
        let y_cols = (1..=nodes)
            .filter_map(|i| {
                let name = format!("node{i}");
                layout.column(&name, "y").map(|c| vec![c]).or_else(|| {
                    let cols: Vec<usize> = (1..)
                        .map_while(|k| layout.column(&name, &format!("y{k}")))
                        .collect();
                    (!cols.is_empty()).then_some(cols)
                })
            })
            .collect();
        let x1_cols = (1..=nodes)
            .filter_map(|i| layout.column(&format!("node{i}"), "x1"))
            .collect();
        let gain_cols = layout
            .shapes
            .iter()
            .zip(&layout.offsets)
            .flat_map(|(s, &off)| {
                s.states
                    .iter()
                    .enumerate()
                    .filter(|(_, q)| is_gain(q))
                    .map(move |(k, q)| (format!("{}.{q}", s.name), off + k))
            })
            .collect();
        let lyapunov = spec
            .lyapunov()
            .and_then(|l| Lyapunov::resolve(layout, &l, nodes));
        Self {
            y_cols,
            x1_cols,
            gain_cols,
            lyapunov,
            last_sync: None,
            at_checkpoint: [None; CHECKPOINTS.len()],
            below_since: [None; TOLERANCES.len()],
            lyapunov_first: None,
            lyapunov_last: None,
            lyapunov_max_increase: None,
            last_values: Vec::with_capacity(layout.width),
        }
    }

    /// Whether this run has a Lyapunov function (and so a `lyapunov.csv`).
    pub fn has_lyapunov(&self) -> bool {
        self.lyapunov.is_some()
    }

    /// `max_i ‖y_i - ȳ‖` of one row (Euclidean norm over the q channels; `|·|` for q = 1).
    pub fn sync_error(&self, values: &[f64]) -> f64 {
        if self.y_cols.is_empty() {
            return 0.0;
        }
        let q = self.y_cols[0].len();
        if q == 1 {
            let mut mean = 0.0;
            for c in &self.y_cols {
                mean += values[c[0]];
            }
            mean /= self.y_cols.len() as f64;
            return self
                .y_cols
                .iter()
                .map(|c| (values[c[0]] - mean).abs())
                .fold(0.0, f64::max);
        }
        let n = self.y_cols.len() as f64;
        let means: Vec<f64> = (0..q)
            .map(|ch| {
                self.y_cols
                    .iter()
                    .map(|c| c.get(ch).map_or(0.0, |&k| values[k]))
                    .sum::<f64>()
                    / n
            })
            .collect();
        self.y_cols
            .iter()
            .map(|c| {
                c.iter()
                    .zip(&means)
                    .map(|(&k, m)| (values[k] - m).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0, f64::max)
    }

    /// Takes one record (records come in increasing `t`); returns V (or W) of it when a
    /// Lyapunov function applies.
    pub fn observe(&mut self, _step: u64, t: f64, values: &[f64]) -> Option<f64> {
        let e = self.sync_error(values);
        self.last_sync = Some((t, e));
        for (at, &c) in self.at_checkpoint.iter_mut().zip(&CHECKPOINTS) {
            if t <= c + 1e-9 {
                *at = Some(e);
            }
        }
        for (since, &tol) in self.below_since.iter_mut().zip(&TOLERANCES) {
            if e < tol {
                since.get_or_insert(t);
            } else {
                *since = None;
            }
        }
        self.last_values.clear();
        self.last_values.extend_from_slice(values);
        let v = self.lyapunov.as_mut().map(|l| l.value(values));
        if let Some(v) = v {
            if let Some(prev) = self.lyapunov_last {
                let inc = v - prev;
                self.lyapunov_max_increase =
                    Some(self.lyapunov_max_increase.map_or(inc, |m| m.max(inc)));
            }
            self.lyapunov_first.get_or_insert(v);
            self.lyapunov_last = Some(v);
        }
        v
    }

    /// The first recorded time after which the sync error stays below `tol` (one of
    /// [`TOLERANCES`]).
    pub fn settles_below(&self, tol: f64) -> Option<f64> {
        TOLERANCES
            .iter()
            .position(|&t| t == tol)
            .and_then(|k| self.below_since[k])
    }

    /// `max_i x_{i,1} - min_i x_{i,1}` at the last record.
    pub fn x1_spread(&self) -> Option<f64> {
        if self.x1_cols.is_empty() || self.last_values.is_empty() {
            return None;
        }
        let xs = self.x1_cols.iter().map(|&c| self.last_values[c]);
        let (lo, hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        });
        Some(hi - lo)
    }

    /// Final value of every adaptive gain, by column name.
    pub fn final_gains(&self) -> Map<String, Value> {
        if self.last_values.is_empty() {
            return Map::new();
        }
        self.gain_cols
            .iter()
            .map(|(name, c)| (name.clone(), json!(self.last_values[*c])))
            .collect()
    }

    /// The largest `V(t_{r+1}) - V(t_r)` over consecutive records.
    pub fn lyapunov_max_increase(&self) -> Option<f64> {
        self.lyapunov_max_increase
    }

    /// The summary's `lyapunov` object (null when no Lyapunov function applies).
    fn lyapunov_summary(&self) -> Value {
        let Some(l) = &self.lyapunov else {
            return Value::Null;
        };
        json!({
            "kind": kind_name(l.spec.kind),
            "k_star": l.spec.k_star,
            "sigma": l.spec.sigma,
            "initial": self.lyapunov_first,
            "final": self.lyapunov_last,
            "max_increase": self.lyapunov_max_increase(),
        })
    }

    /// Heap bytes held, for the test that memory does not grow with the records.
    #[cfg(test)]
    fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        let mut n = (self.y_cols.capacity() + self.x1_cols.capacity()) * size_of::<usize>()
            + self.gain_cols.capacity() * size_of::<(String, usize)>()
            + self
                .gain_cols
                .iter()
                .map(|(s, _)| s.capacity())
                .sum::<usize>()
            + self.last_values.capacity() * size_of::<f64>();
        if let Some(l) = &self.lyapunov {
            n += l.x.iter().map(|c| c.capacity()).sum::<usize>() * size_of::<usize>()
                + l.tracking.capacity() * size_of::<(usize, usize)>()
                + l.gains.capacity() * size_of::<usize>()
                + l.xs.iter().map(|c| c.capacity()).sum::<usize>() * size_of::<f64>();
        }
        n
    }

    /// The summary's metric fields.
    pub fn summary(&self, t_end: f64) -> Value {
        // Only times the run reached: a run stopped (or cut short by --steps) before t = 10
        // has no sync error at t = 10.
        let reached = self.last_sync.map_or(f64::NEG_INFINITY, |(t, _)| t);
        let checkpoints: Map<String, Value> = CHECKPOINTS
            .iter()
            .zip(&self.at_checkpoint)
            .filter(|&(&t, _)| t <= t_end + 1e-9 && t <= reached + 1e-9)
            .filter_map(|(&t, e)| e.map(|e| (format!("{t}"), json!(e))))
            .collect();
        json!({
            "sync_error_final": self.last_sync.map(|(_, e)| e),
            "sync_error_at": checkpoints,
            "settles_below_1e-3": self.settles_below(1e-3),
            "settles_below_1e-6": self.settles_below(1e-6),
            "x1_spread_final": self.x1_spread(),
            "gains_final": self.final_gains(),
            "lyapunov": self.lyapunov_summary(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cosync_core::record::{Shape, SinkError};

    fn shape(name: &str, states: &[&str], outputs: &[&str]) -> Shape {
        Shape {
            name: name.into(),
            states: states.iter().map(|s| s.to_string()).collect(),
            outputs: outputs.iter().map(|s| s.to_string()).collect(),
            signals: Vec::new(),
        }
    }

    #[test]
    fn gain_names() {
        for q in ["k", "kappa", "k_1", "k_12"] {
            assert!(is_gain(q), "{q}");
        }
        for q in ["k_", "kx", "xi1", "k_a", "eta"] {
            assert!(!is_gain(q), "{q}");
        }
    }

    /// The edge form of V1 equals `½ xᵀ (L ⊗ P) x` evaluated literally.
    #[test]
    fn theorem1_storage_is_half_x_l_kron_p_x() {
        let edges = vec![(0, 1, 0.7), (1, 2, 1.3), (0, 2, 0.4)];
        let mut l = nalgebra::DMatrix::<f64>::zeros(3, 3);
        for &(i, j, a) in &edges {
            l[(i, j)] -= a;
            l[(j, i)] -= a;
            l[(i, i)] += a;
            l[(j, j)] += a;
        }
        let p = nalgebra::DMatrix::from_row_slice(2, 2, &[2.0, 0.3, 0.3, 1.0]);
        let x = nalgebra::DVector::from_vec(vec![0.5, -1.0, 2.0, 0.25, -0.75, 1.5]);
        let kron = l.kronecker(&p);
        let literal = 0.5 * (x.transpose() * &kron * &x)[(0, 0)];
        let spec = LyapunovSpec {
            kind: LyapunovKind::Theorem1,
            n: 2,
            p: p.as_slice().to_vec(),
            sigma: 0.0,
            lambda2: 1.0,
            k_star: 0.0,
            edges,
            rates: vec![1.0; 3],
        };
        let layout = Layout::new(
            (1..=3)
                .map(|i| shape(&format!("node{i}"), &["x1", "x2", "k"], &["y"]))
                .collect(),
        );
        let mut lyap = Lyapunov::resolve(&layout, &spec, 3).expect("resolves");
        // Rows: node i block = [x1, x2, k, y]; k = k* = 0 so only the storage term counts.
        let mut row = vec![0.0; layout.width];
        for i in 0..3 {
            row[4 * i] = x[2 * i];
            row[4 * i + 1] = x[2 * i + 1];
        }
        let v = lyap.value(&row);
        assert!((v - literal).abs() < 1e-12, "{v} vs {literal}");
    }

    /// W1 = (1/2N) Σ_i Σ_j Φ(x_i, x_j) equals ½ xᵀ (Π ⊗ P) x.
    #[test]
    fn theorem2_storage_is_half_x_pi_kron_p_x() {
        let n = 4;
        let p = nalgebra::DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 3.0]);
        let pi = nalgebra::DMatrix::<f64>::identity(n, n)
            - nalgebra::DMatrix::from_element(n, n, 1.0 / n as f64);
        let x = nalgebra::DVector::from_vec(vec![0.5, -1.0, 2.0, 0.25, -0.75, 1.5, 0.1, 0.2]);
        let literal = 0.5 * (x.transpose() * pi.kronecker(&p) * &x)[(0, 0)];
        let spec = LyapunovSpec {
            kind: LyapunovKind::Theorem2,
            n: 2,
            p: p.as_slice().to_vec(),
            sigma: 1.0,
            lambda2: 1.0,
            k_star: 2.0,
            edges: vec![(0, 1, 1.0)],
            rates: vec![0.5],
        };
        let mut shapes: Vec<Shape> = (1..=n)
            .map(|i| shape(&format!("node{i}"), &["x1", "x2"], &["y"]))
            .collect();
        shapes.push(shape("exo1", &["w1"], &["d"]));
        shapes.push(shape("edge1", &["zeta1", "kappa"], &["v"]));
        let layout = Layout::new(shapes);
        let mut lyap = Lyapunov::resolve(&layout, &spec, n).expect("resolves");
        let mut row = vec![0.0; layout.width];
        for i in 0..n {
            row[3 * i] = x[2 * i];
            row[3 * i + 1] = x[2 * i + 1];
        }
        // w = 1.5, ζ = 0.5, κ = 3: ½ (0.5 - 1.5)² + (3 - 2)² / (2 · 0.5) = 0.5 + 1.
        row[12] = 1.5;
        row[14] = 0.5;
        row[15] = 3.0;
        let v = lyap.value(&row);
        assert!(
            (v - literal - 1.5).abs() < 1e-12,
            "{v} vs {}",
            literal + 1.5
        );
    }

    /// The batch computation the metrics used before they were streamed (every record kept),
    /// as the reference the streamed numbers must equal.
    struct Batch {
        sync: Vec<(f64, f64)>,
        lyapunov: Vec<(f64, f64)>,
    }

    impl Batch {
        fn settles_below(&self, tol: f64) -> Option<f64> {
            let mut since = None;
            for &(t, e) in &self.sync {
                if e < tol {
                    since.get_or_insert(t);
                } else {
                    since = None;
                }
            }
            since
        }

        fn at(&self, t: f64) -> Option<f64> {
            self.sync
                .iter()
                .take_while(|(tt, _)| *tt <= t + 1e-9)
                .last()
                .filter(|(tt, _)| (*tt - t).abs() < 0.5 * (t.abs() * 1e-9 + 1e-6) || *tt <= t)
                .map(|(_, e)| *e)
        }

        fn summary(&self, t_end: f64) -> Value {
            let reached = self.sync.last().map_or(f64::NEG_INFINITY, |(t, _)| *t);
            let checkpoints: Map<String, Value> = [10.0, 25.0, 50.0, 100.0]
                .iter()
                .filter(|&&t| t <= t_end + 1e-9 && t <= reached + 1e-9)
                .filter_map(|&t| self.at(t).map(|e| (format!("{t}"), json!(e))))
                .collect();
            json!({
                "sync_error_final": self.sync.last().map(|(_, e)| *e),
                "sync_error_at": checkpoints,
                "settles_below_1e-3": self.settles_below(1e-3),
                "settles_below_1e-6": self.settles_below(1e-6),
                "initial": self.lyapunov.first().map(|(_, v)| *v),
                "final": self.lyapunov.last().map(|(_, v)| *v),
                "max_increase": self.lyapunov.windows(2).map(|w| w[1].1 - w[0].1).reduce(f64::max),
            })
        }
    }

    /// Feeds `rows` to the streaming metrics and to [`Batch`]; asserts equal summaries at
    /// several horizons and returns the streamed summary.
    fn compare(layout: &Layout, spec: &MetricsSpec, rows: &[(u64, f64, Vec<f64>)]) -> Value {
        let mut m = Metrics::new(layout, spec);
        let mut batch = Batch {
            sync: Vec::new(),
            lyapunov: Vec::new(),
        };
        for (step, t, values) in rows {
            let v = m.observe(*step, *t, values);
            batch.sync.push((*t, m.sync_error(values)));
            if let Some(v) = v {
                batch.lyapunov.push((*t, v));
            }
        }
        let t_last = rows.last().map_or(0.0, |r| r.1);
        for horizon in [5.0, 10.0, 24.99, 25.0, t_last, 1e3] {
            let s = m.summary(horizon);
            let b = batch.summary(horizon);
            for key in [
                "sync_error_final",
                "sync_error_at",
                "settles_below_1e-3",
                "settles_below_1e-6",
            ] {
                assert_eq!(s[key], b[key], "{key} at horizon {horizon}");
            }
            if m.has_lyapunov() {
                for key in ["initial", "final", "max_increase"] {
                    assert_eq!(s["lyapunov"][key], b[key], "lyapunov.{key}");
                }
            }
        }
        m.summary(t_last)
    }

    /// Collects the rows of an in-process run.
    #[derive(Default)]
    struct Rows {
        layout: Option<Layout>,
        rows: Vec<(u64, f64, Vec<f64>)>,
    }

    impl cosync_core::record::RecordSink for Rows {
        fn begin(&mut self, layout: &Layout) -> Result<(), SinkError> {
            self.layout = Some(layout.clone());
            Ok(())
        }

        fn record(&mut self, step: u64, t: f64, values: &[f64]) -> Result<(), SinkError> {
            self.rows.push((step, t, values.to_vec()));
            Ok(())
        }
    }

    /// The streamed metrics of a recorded fig2-left trajectory (Theorem 1, with a Lyapunov
    /// function) equal the batch computation over all its records.
    #[test]
    fn streamed_metrics_equal_the_batch_ones_on_a_recorded_run() {
        let topology = cosync_core::topology::parse(
            include_str!("../../topologies/fig2-left.toml"),
            "fig2-left",
            None,
        )
        .expect("the default topology parses");
        let network = Network::build(&topology);
        let params = cosync_core::reference::RunParams {
            h: topology.simulation.h,
            steps: 3000,
            record_every: 5,
            method: Default::default(),
            control: None,
        };
        let mut rows = Rows::default();
        let stop = std::sync::atomic::AtomicBool::new(false);
        cosync_core::reference::run(&network.participants, params, &mut rows, &stop).expect("runs");
        let layout = rows.layout.expect("layout");
        let spec = spec(&topology, &network);
        let s = compare(&layout, &spec, &rows.rows);
        assert!(
            s["lyapunov"].is_object(),
            "fig2-left has Theorem 1's V: {s}"
        );
        assert!(
            s["sync_error_at"].get("10").is_some() && s["sync_error_at"].get("25").is_some(),
            "{s}"
        );
    }

    /// A made-up sync error that dips below the tolerances, rises again and settles, with
    /// records falling exactly on, just after and between the checkpoints.
    #[test]
    fn streamed_metrics_equal_the_batch_ones_on_crossings() {
        let layout = Layout::new(vec![
            shape("node1", &["x1"], &["y"]),
            shape("node2", &["x1"], &["y"]),
        ]);
        let spec = MetricsSpec {
            nodes: 2,
            dims: vec![Some(1); 2],
            p: vec![None; 2],
            laplacian_edges: vec![(0, 1, 1.0)],
            lambda2: 2.0,
            sigma: None,
            kind: Some(LyapunovKind::Theorem2),
            gamma: vec![None; 2],
            delta: vec![None],
        };
        let errs = [
            1.0, 1e-4, 1e-7, 0.5, 2e-3, 5e-4, 9e-7, 1e-8, 1e-9, 2e-7, 1e-10,
        ];
        let times = [
            0.0,
            9.5,
            10.0,
            10.0 + 5e-10,
            12.0,
            25.0,
            30.0,
            49.0,
            51.0,
            99.0,
            150.0,
        ];
        let rows: Vec<_> = errs
            .iter()
            .zip(times)
            .enumerate()
            .map(|(k, (&e, t))| (k as u64, t, vec![0.0, 3.0 + e, 0.0, 3.0 - e]))
            .collect();
        let s = compare(&layout, &spec, &rows);
        assert_eq!(s["settles_below_1e-3"], json!(25.0), "{s}");
        assert_eq!(s["settles_below_1e-6"], json!(30.0), "{s}");
    }

    /// The metrics hold the same memory after 10 records as after 100,000.
    #[test]
    fn metrics_memory_does_not_grow_with_the_records() {
        let topology = cosync_core::topology::parse(
            include_str!("../../topologies/fig2-left.toml"),
            "fig2-left",
            None,
        )
        .expect("the default topology parses");
        let network = Network::build(&topology);
        let mut rows = Rows::default();
        let stop = std::sync::atomic::AtomicBool::new(false);
        let params = cosync_core::reference::RunParams {
            h: topology.simulation.h,
            steps: 1,
            record_every: 1,
            method: Default::default(),
            control: None,
        };
        cosync_core::reference::run(&network.participants, params, &mut rows, &stop).expect("runs");
        let layout = rows.layout.expect("layout");
        let mut m = Metrics::new(&layout, &spec(&topology, &network));
        assert!(m.has_lyapunov());
        let mut row = rows.rows[0].2.clone();
        let mut feed = |m: &mut Metrics, from: u64, to: u64| {
            for k in from..to {
                row[0] = (k as f64).sin();
                m.observe(k, k as f64 * 0.01, &row);
            }
        };
        feed(&mut m, 0, 10);
        let after_10 = m.heap_bytes();
        feed(&mut m, 10, 100_000);
        assert_eq!(m.heap_bytes(), after_10);
        assert!(m.lyapunov_max_increase().is_some());
    }
}
