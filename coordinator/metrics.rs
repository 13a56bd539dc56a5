//! Numbers computed from the recorded rows while they are written: the output sync error
//! `max_i |y_i - ȳ|` over time, the spread of `x_{i,1}`, the adaptive gains, and — for runs
//! the paper's proofs cover — the Lyapunov function of Theorem 1 or Theorem 2 (SPEC §7).
//!
//! Lyapunov functions, with `Φ(x, x') = ½ (x - x')ᵀ P (x - x')` (paper Prop. 5's storage for a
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

use cosync::models::ControllerMode;
use cosync::network::Network;
use cosync::record::Layout;
use cosync::topology::{EdgeSpec, NodeLaw, PlantKind, Topology};
use serde_json::{Map, Value, json};

/// Which of the paper's Lyapunov functions applies to a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LyapunovKind {
    /// Every node carries Theorem 1's controller in mode `full` and no edge is an element.
    Theorem1,
    /// Every edge carries Theorem 2's controller in mode `full` and no node has a controller.
    Theorem2,
}

impl LyapunovKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Theorem1 => "theorem1",
            Self::Theorem2 => "theorem2",
        }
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
    /// Theorem 1 controller mode per node (`None`: no Theorem 1 controller).
    pub node_modes: Vec<Option<ControllerMode>>,
    /// Whether each node has any node controller (Theorem 1 or Remark 1).
    pub node_controlled: Vec<bool>,
    /// γ_i of each node's Theorem 1 controller.
    pub gamma: Vec<Option<f64>>,
    /// Theorem 2 controller mode per edge (`None`: not a Theorem 2 controller).
    pub edge_modes: Vec<Option<ControllerMode>>,
    /// Whether each edge is a participant (controller, dynamic or custom edge).
    pub edge_elements: Vec<bool>,
    /// δ_g of each edge's Theorem 2 controller.
    pub delta: Vec<Option<f64>>,
}

impl MetricsSpec {
    /// Which Lyapunov function the paper's proofs give for this network, if any: Theorem 1
    /// when every node runs Theorem 1 in mode `full` and no edge is an element; Theorem 2
    /// when every edge runs Theorem 2 in mode `full` and no node has a controller.
    pub fn kind(&self) -> Option<LyapunovKind> {
        let full = |m: &Option<ControllerMode>| *m == Some(ControllerMode::Full);
        if self.nodes >= 2
            && self.node_modes.iter().all(full)
            && !self.edge_elements.iter().any(|&e| e)
        {
            Some(LyapunovKind::Theorem1)
        } else if !self.edge_modes.is_empty()
            && self.edge_modes.iter().all(full)
            && !self.node_controlled.iter().any(|&c| c)
        {
            Some(LyapunovKind::Theorem2)
        } else {
            None
        }
    }

    /// The Lyapunov function's facts, when one applies and every plant has the same P.
    pub fn lyapunov(&self) -> Option<LyapunovSpec> {
        let kind = self.kind()?;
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
                sigma = sigma.map(|s| s.max(plant.sigma()));
            }
            PlantKind::Custom(_) => {
                p.push(None);
                dims.push(None);
                sigma = None;
            }
        }
    }
    let (node_modes, gamma): (Vec<_>, Vec<_>) = topology
        .nodes
        .iter()
        .map(|node| match node.controller.as_ref().map(|c| &c.law) {
            Some(NodeLaw::Theorem1 { mode, gamma, .. }) => {
                (Some(*mode), mode.is_adaptive().then_some(*gamma))
            }
            _ => (None, None),
        })
        .unzip();
    let (edge_modes, delta): (Vec<_>, Vec<_>) = topology
        .edges
        .iter()
        .map(|e| match e {
            EdgeSpec::Controller { mode, delta, .. } => {
                (Some(*mode), mode.is_adaptive().then_some(*delta))
            }
            _ => (None, None),
        })
        .unzip();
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
        node_modes,
        node_controlled: topology
            .nodes
            .iter()
            .map(|n| n.controller.is_some())
            .collect(),
        gamma,
        edge_modes,
        edge_elements: topology.edges.iter().map(EdgeSpec::is_element).collect(),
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

/// Accumulates per-record metrics.
pub struct Metrics {
    /// Column (in a row without `t`) of each node's output y.
    y_cols: Vec<usize>,
    /// Column of each node's `x1`.
    x1_cols: Vec<usize>,
    /// Adaptive gain columns (`k`, `k_<j>`, `kappa`) with their full names.
    gain_cols: Vec<(String, usize)>,
    lyapunov: Option<Lyapunov>,
    /// Recorded (t, sync error).
    pub sync: Vec<(f64, f64)>,
    /// Recorded (t, V), when a Lyapunov function applies.
    pub lyapunov_values: Vec<(f64, f64)>,
    last_values: Vec<f64>,
    last_t: f64,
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
            .filter_map(|i| layout.column(&format!("node{i}"), "y"))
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
            sync: Vec::new(),
            lyapunov_values: Vec::new(),
            last_values: Vec::new(),
            last_t: 0.0,
        }
    }

    /// Whether this run has a Lyapunov function (and so a `lyapunov.csv`).
    pub fn has_lyapunov(&self) -> bool {
        self.lyapunov.is_some()
    }

    /// `max_i |y_i - ȳ|` of one row.
    pub fn sync_error(&self, values: &[f64]) -> f64 {
        if self.y_cols.is_empty() {
            return 0.0;
        }
        let mut mean = 0.0;
        for &c in &self.y_cols {
            mean += values[c];
        }
        mean /= self.y_cols.len() as f64;
        self.y_cols
            .iter()
            .map(|&c| (values[c] - mean).abs())
            .fold(0.0, f64::max)
    }

    /// Takes one record; returns V (or W) of it when a Lyapunov function applies.
    pub fn observe(&mut self, _step: u64, t: f64, values: &[f64]) -> Option<f64> {
        let e = self.sync_error(values);
        self.sync.push((t, e));
        self.last_values.clear();
        self.last_values.extend_from_slice(values);
        self.last_t = t;
        let v = self.lyapunov.as_mut().map(|l| l.value(values));
        if let Some(v) = v {
            self.lyapunov_values.push((t, v));
        }
        v
    }

    /// The first recorded time after which the sync error stays below `tol`.
    pub fn settles_below(&self, tol: f64) -> Option<f64> {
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

    /// The sync error at the last record at or before `t`.
    pub fn at(&self, t: f64) -> Option<f64> {
        self.sync
            .iter()
            .take_while(|(tt, _)| *tt <= t + 1e-9)
            .last()
            .filter(|(tt, _)| (*tt - t).abs() < 0.5 * (t.abs() * 1e-9 + 1e-6) || *tt <= t)
            .map(|(_, e)| *e)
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
        self.lyapunov_values
            .windows(2)
            .map(|w| w[1].1 - w[0].1)
            .reduce(f64::max)
    }

    /// The summary's `lyapunov` object (null when no Lyapunov function applies).
    fn lyapunov_summary(&self) -> Value {
        let Some(l) = &self.lyapunov else {
            return Value::Null;
        };
        json!({
            "kind": l.spec.kind.name(),
            "k_star": l.spec.k_star,
            "sigma": l.spec.sigma,
            "initial": self.lyapunov_values.first().map(|(_, v)| *v),
            "final": self.lyapunov_values.last().map(|(_, v)| *v),
            "max_increase": self.lyapunov_max_increase(),
        })
    }

    /// The summary's metric fields.
    pub fn summary(&self, t_end: f64) -> Value {
        // Only times the run reached: a run stopped (or cut short by --steps) before t = 10
        // has no sync error at t = 10.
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
            "x1_spread_final": self.x1_spread(),
            "gains_final": self.final_gains(),
            "lyapunov": self.lyapunov_summary(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cosync::record::Shape;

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
}
