//! A second, independent implementation of the closed loops of the paper (Kim and De Persis),
//! written from its equations and docs/model.md only: it shares no code with `cosync` (neither
//! `Element`, nor the models module, nor the topology reader, nor the RK4 of `cosync_core::rk4`).
//! It reads a topology file with the `toml` crate itself, builds its own adjacency, incidence
//! `B`, Laplacian and `B⁺`, assembles the whole network (plants, exosystems, node controllers
//! of Theorem 1, edge controllers of Theorem 2, dynamic edges of §III-C) as ONE vector field on
//! one flat state vector, and integrates it with a classical RK4 of its own.
//!
//! Only scalar outputs (q = 1, as in all of the paper's examples) and the models the six
//! compared networks use (plus their obvious siblings) are implemented; anything else panics
//! with "the independent reference does not implement …", so a new feature cannot be compared
//! silently against the wrong equations.
//!
//! [`Flip`] deliberately breaks one sign or one stacking, so that tests can show the comparison
//! with cosync would catch exactly that mistake.

use std::collections::BTreeMap;

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use toml::{Table, Value};

/// A deliberate error in the reference (used only by the discrimination tests).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flip {
    /// The equations as the paper writes them.
    None,
    /// `ρ = +(L ⊗ I) y` instead of `ρ = -(L ⊗ I) y` (docs/model.md#the-network).
    Rho,
    /// `u = +(B ⊗ I) v` instead of `u = -(B ⊗ I) v` (Theorem 2, eq. (OutputCouplingAtEdges)).
    EdgeInput,
    /// The stacked exosystem field `s(ζ) = [s_1(ζ¹); …; s_N(ζᴺ)]` of Theorem 2 laid out in
    /// reverse node order, while `R = diag(R_1, …, R_N)` keeps the paper's order.
    Stacking,
}

/// Exosystem `ẇ = s(w)`, `d = R w` (paper eq. (Exosystem), docs/model.md#exosystems).
#[derive(Clone, Debug)]
enum Exo {
    /// `ẇ = 0`, `d = w`.
    Constant,
    /// `ẇ = [0 ω; -ω 0] w`, `d = [1 0] w` (eq. (VanDerPol_Disturbance)).
    Harmonic(f64),
    /// `ẇ = S w`, `d = R w`.
    Linear { s: Vec<Vec<f64>>, r: Vec<f64> },
}

impl Exo {
    fn dim(&self) -> usize {
        match self {
            Exo::Constant => 1,
            Exo::Harmonic(_) => 2,
            Exo::Linear { r, .. } => r.len(),
        }
    }

    /// `s(w)`.
    fn field(&self, w: &[f64]) -> Vec<f64> {
        match self {
            Exo::Constant => vec![0.0],
            Exo::Harmonic(om) => vec![om * w[1], -om * w[0]],
            Exo::Linear { s, .. } => s
                .iter()
                .map(|row| row.iter().zip(w).map(|(a, b)| a * b).sum())
                .collect(),
        }
    }

    /// The row `R`.
    fn r(&self) -> Vec<f64> {
        match self {
            Exo::Constant => vec![1.0],
            Exo::Harmonic(_) => vec![1.0, 0.0],
            Exo::Linear { r, .. } => r.clone(),
        }
    }
}

/// An odd, continuous, piecewise-linear φ with φ(0) = 0: slope `slopes[k]` between
/// `breaks[k-1]` and `breaks[k]` (with 0 and ∞ at the ends), mirrored for τ < 0.
fn odd_pwl(slopes: &[f64], breaks: &[f64], tau: f64) -> f64 {
    let r = tau.abs();
    let mut value = 0.0;
    let mut lo = 0.0;
    for (k, &slope) in slopes.iter().enumerate() {
        let hi = breaks.get(k).copied().unwrap_or(f64::INFINITY);
        if r > lo {
            value += slope * (r.min(hi) - lo);
        }
        lo = hi;
    }
    if tau < 0.0 { -value } else { value }
}

/// Node plants (docs/model.md#node-plants).
#[derive(Clone, Debug)]
enum Plant {
    /// eq. (VanDerPol): `ẋ1 = x2`, `ẋ2 = -x1 + ν (x2 - x2³/3) + u + d`, `y = x2`.
    VanDerPol { nu: f64 },
    /// eq. (ChuaCircuit): `ẋ1 = c1 (x2 - x1 - φ(x1) + u + d)`, `ẋ2 = x1 - x2 + x3`,
    /// `ẋ3 = -c2 x2`, `y = x1`, φ of Fig. (ChuaCircuit).
    Chua {
        c1: f64,
        c2: f64,
        slopes: [f64; 3],
        breaks: [f64; 2],
    },
    /// eq. (LureSystem): `ẋ = A x + B (-φ(y) + u + d)`, `y = C x`.
    Lure {
        a: Vec<Vec<f64>>,
        b: Vec<f64>,
        c: Vec<f64>,
        phi: Phi,
    },
}

#[derive(Clone, Debug)]
enum Phi {
    Cubic { c3: f64, c1: f64 },
    Pwl { slopes: Vec<f64>, breaks: Vec<f64> },
}

impl Phi {
    fn eval(&self, tau: f64) -> f64 {
        match self {
            Phi::Cubic { c3, c1 } => c3 * tau * tau * tau + c1 * tau,
            Phi::Pwl { slopes, breaks } => odd_pwl(slopes, breaks, tau),
        }
    }
}

impl Plant {
    fn dim(&self) -> usize {
        match self {
            Plant::VanDerPol { .. } => 2,
            Plant::Chua { .. } => 3,
            Plant::Lure { b, .. } => b.len(),
        }
    }

    fn y(&self, x: &[f64]) -> f64 {
        match self {
            Plant::VanDerPol { .. } => x[1],
            Plant::Chua { .. } => x[0],
            Plant::Lure { c, .. } => c.iter().zip(x).map(|(a, b)| a * b).sum(),
        }
    }

    fn field(&self, x: &[f64], u: f64, d: f64) -> Vec<f64> {
        match self {
            Plant::VanDerPol { nu } => {
                vec![x[1], -x[0] + nu * (x[1] - x[1] * x[1] * x[1] / 3.0) + u + d]
            }
            Plant::Chua {
                c1,
                c2,
                slopes,
                breaks,
            } => vec![
                c1 * (x[1] - x[0] - odd_pwl(slopes, breaks, x[0]) + u + d),
                x[0] - x[1] + x[2],
                -c2 * x[1],
            ],
            Plant::Lure { a, b, c: _, phi } => {
                let forcing = -phi.eval(self.y(x)) + u + d;
                a.iter()
                    .zip(b)
                    .map(|(row, bi)| {
                        row.iter().zip(x).map(|(p, q)| p * q).sum::<f64>() + bi * forcing
                    })
                    .collect()
            }
        }
    }
}

/// Node controllers (Theorem 1, eq. (ContrAtNode), and its reduced forms, docs/model.md#node-controllers-theorem-1).
#[derive(Clone, Copy, Debug)]
enum NodeCtl {
    None,
    /// `ξ̇ = s(ξ) - Rᵀρ`, `k̇ = γ ρ²`, `u = -R ξ + k ρ`.
    Full {
        gamma: f64,
    },
    /// `k̇ = γ ρ²`, `u = k ρ`.
    Adaptive {
        gamma: f64,
    },
    /// `ξ̇ = s(ξ) - Rᵀρ`, `u = -R ξ + gain ρ`.
    InternalModel {
        gain: f64,
    },
    /// `u = gain ρ`.
    Static {
        gain: f64,
    },
}

/// What sits on an edge.
#[derive(Clone, Copy, Debug)]
enum EdgeKind {
    /// Only a weight.
    Plain,
    /// Theorem 2, eq. (ContrAtEdge): `ζ̇ = s(ζ) + H_gᵀ ϱ`, `κ̇ = δ ϱ²`, `v = H_g ζ + κ ϱ`.
    Full { delta: f64 },
    /// `κ̇ = δ ϱ²`, `v = κ ϱ`.
    Adaptive { delta: f64 },
    /// `ζ̇ = s(ζ) + H_gᵀ ϱ`, `v = H_g ζ + gain ϱ`.
    InternalModel { gain: f64 },
    /// `v = gain ϱ`.
    Static { gain: f64 },
    /// §III-C: integrator `η̇ = ϱ` or lag `η̇ = -η + ϱ`, `v = η + ϱ`; Cor. 1/2 add
    /// `κ̇ = δ ϱ²`, `v₂ = κ ϱ`.
    Dynamic { lag: bool, adaptive: Option<f64> },
}

/// Where each participant's state lives in the flat state vector.
#[derive(Clone, Debug)]
struct NodeSlots {
    x: usize,
    xi: Option<usize>,
    k: Option<usize>,
    w: Option<usize>,
}

#[derive(Clone, Debug)]
struct EdgeSlots {
    zeta: Option<usize>,
    kappa: Option<usize>,
    eta: Option<usize>,
}

/// The whole closed loop.
pub struct Network {
    pub h: f64,
    plants: Vec<Plant>,
    exos: Vec<Option<Exo>>,
    node_ctl: Vec<NodeCtl>,
    edges: Vec<(usize, usize, f64)>,
    edge_kind: Vec<EdgeKind>,
    /// `B` (N × E): `b[i][g]`.
    b: Vec<Vec<f64>>,
    /// `H = (B⁺ ⊗ I) R` (E × m), Theorem 2.
    hmat: Vec<Vec<f64>>,
    /// Offsets of node i's block in the stacked internal model ζ (paper order).
    stack: Vec<(usize, usize)>,
    nodes: Vec<NodeSlots>,
    edge_slots: Vec<EdgeSlots>,
    /// A name per state component, as cosync's trajectory.csv names it.
    pub names: Vec<String>,
    pub x0: Vec<f64>,
    flip: Flip,
}

fn num(v: &Value, what: &str) -> f64 {
    match v {
        Value::Float(f) => *f,
        Value::Integer(i) => *i as f64,
        _ => panic!("{what}: expected a number, found {v}"),
    }
}

fn field(t: &Table, key: &str, default: Option<f64>, what: &str) -> f64 {
    match t.get(key) {
        Some(v) => num(v, &format!("{what}.{key}")),
        None => default.unwrap_or_else(|| panic!("{what}.{key} is required")),
    }
}

fn vector(v: &Value, what: &str) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("{what}: expected an array, found {v}"))
        .iter()
        .map(|x| num(x, what))
        .collect()
}

fn matrix(v: &Value, what: &str) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap_or_else(|| panic!("{what}: expected an array of rows, found {v}"))
        .iter()
        .map(|row| vector(row, what))
        .collect()
}

fn table<'a>(v: &'a Value, what: &str) -> &'a Table {
    v.as_table()
        .unwrap_or_else(|| panic!("{what}: expected a table, found {v}"))
}

/// Panics on keys the reference does not read, so nothing is ignored silently.
fn only(t: &Table, keys: &[&str], what: &str) {
    for k in t.keys() {
        assert!(
            keys.contains(&k.as_str()),
            "the independent reference does not implement {what}.{k}"
        );
    }
}

/// The documented draw (docs/topology.md, "Initial states"): ChaCha8 seeded with `seed`,
/// stream `(kind << 32) | id`, each component `lo + (hi - lo) · (next_u64() >> 11) · 2⁻⁵³`.
fn draws(seed: u64, kind: u64, id: u64, lo: f64, hi: f64, count: usize) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream((kind << 32) | id);
    (0..count)
        .map(|_| lo + (hi - lo) * ((rng.next_u64() >> 11) as f64 * 2f64.powi(-53)))
        .collect()
}

/// An initial state: an explicit array, or `{ uniform = [lo, hi] }`.
fn initial(v: &Value, seed: u64, kind: u64, id: u64, count: usize, what: &str) -> Vec<f64> {
    let values = match v {
        Value::Array(_) => vector(v, what),
        Value::Table(t) => {
            only(t, &["uniform"], what);
            let r = vector(&t["uniform"], what);
            draws(seed, kind, id, r[0], r[1], count)
        }
        _ => panic!("{what}: expected an array or {{ uniform = [lo, hi] }}"),
    };
    assert_eq!(values.len(), count, "{what}: wrong length");
    values
}

/// Solves `M X = I` by Gauss–Jordan elimination with partial pivoting.
fn inverse(m: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = m.len();
    let mut a: Vec<Vec<f64>> = m
        .iter()
        .enumerate()
        .map(|(i, row)| {
            let mut r = row.clone();
            r.extend((0..n).map(|j| if i == j { 1.0 } else { 0.0 }));
            r
        })
        .collect();
    for col in 0..n {
        let pivot = (col..n)
            .max_by(|&p, &q| a[p][col].abs().total_cmp(&a[q][col].abs()))
            .unwrap();
        assert!(a[pivot][col].abs() > 1e-12, "singular matrix");
        a.swap(col, pivot);
        let p = a[col][col];
        for v in a[col].iter_mut() {
            *v /= p;
        }
        for r in 0..n {
            if r != col {
                let f = a[r][col];
                if f != 0.0 {
                    let pivot_row = a[col].clone();
                    for (v, pv) in a[r].iter_mut().zip(pivot_row) {
                        *v -= f * pv;
                    }
                }
            }
        }
    }
    a.into_iter().map(|row| row[n..].to_vec()).collect()
}

fn matmul(a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let inner = b.len();
    let cols = b.first().map_or(0, Vec::len);
    a.iter()
        .map(|row| {
            (0..cols)
                .map(|j| (0..inner).map(|k| row[k] * b[k][j]).sum())
                .collect()
        })
        .collect()
}

fn transpose(a: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let cols = a.first().map_or(0, Vec::len);
    (0..cols)
        .map(|j| a.iter().map(|row| row[j]).collect())
        .collect()
}

/// `B⁺ = Bᵀ L⁺` with `L = B Bᵀ` and, for a connected graph, `L⁺ = (L + 11ᵀ/N)⁻¹ - 11ᵀ/N`.
/// Checks `B B⁺ = Π` (docs/model.md#the-network).
fn pseudo_inverse(b: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = b.len();
    let bt = transpose(b);
    let l = matmul(b, &bt);
    let j = 1.0 / n as f64;
    let shifted: Vec<Vec<f64>> = l
        .iter()
        .map(|row| row.iter().map(|v| v + j).collect())
        .collect();
    let lplus: Vec<Vec<f64>> = inverse(&shifted)
        .into_iter()
        .map(|row| row.into_iter().map(|v| v - j).collect())
        .collect();
    let bplus = matmul(&bt, &lplus);
    let pi = matmul(b, &bplus);
    for (i, row) in pi.iter().enumerate() {
        for (k, v) in row.iter().enumerate() {
            let want = if i == k { 1.0 - j } else { -j };
            assert!((v - want).abs() < 1e-12, "B B⁺ ≠ Π at ({i}, {k}): {v}");
        }
    }
    bplus
}

fn plant_of(t: &Table, what: &str) -> Plant {
    let model = t["model"].as_str().expect("plant.model");
    match model {
        "van-der-pol" => {
            only(t, &["model", "nu", "x0"], what);
            Plant::VanDerPol {
                nu: field(t, "nu", Some(1.0), what),
            }
        }
        "chua" => {
            only(
                t,
                &[
                    "model", "c1", "c2", "z0", "z1", "z2", "tau_b", "tau_star", "x0",
                ],
                what,
            );
            Plant::Chua {
                c1: field(t, "c1", Some(15.6), what),
                c2: field(t, "c2", Some(28.0), what),
                slopes: [
                    field(t, "z0", Some(-8.0 / 7.0), what),
                    field(t, "z1", Some(-5.0 / 7.0), what),
                    field(t, "z2", Some(5.0), what),
                ],
                breaks: [
                    field(t, "tau_b", Some(1.0), what),
                    field(t, "tau_star", Some(5.0), what),
                ],
            }
        }
        "lure" => {
            only(t, &["model", "a", "b", "c", "phi", "p", "x0"], what);
            let phi = table(&t["phi"], what);
            let phi = match phi["kind"].as_str().expect("phi.kind") {
                "cubic" => Phi::Cubic {
                    c3: field(phi, "c3", None, what),
                    c1: field(phi, "c1", None, what),
                },
                "piecewise-linear" => Phi::Pwl {
                    slopes: vector(&phi["slopes"], what),
                    breaks: vector(&phi["breakpoints"], what),
                },
                other => panic!("the independent reference does not implement φ kind {other}"),
            };
            Plant::Lure {
                a: matrix(&t["a"], what),
                b: vector(&t["b"], what),
                c: vector(&t["c"], what),
                phi,
            }
        }
        other => panic!("the independent reference does not implement plant model {other}"),
    }
}

fn exo_of(t: &Table, what: &str) -> Option<Exo> {
    let model = t["model"].as_str().expect("exosystem.model");
    match model {
        "none" => None,
        "constant" => {
            only(t, &["model", "w0"], what);
            Some(Exo::Constant)
        }
        "harmonic" => {
            only(t, &["model", "omega", "w0"], what);
            Some(Exo::Harmonic(field(t, "omega", None, what)))
        }
        "linear" => {
            only(t, &["model", "s", "r", "w0"], what);
            Some(Exo::Linear {
                s: matrix(&t["s"], what),
                r: vector(&t["r"], what),
            })
        }
        other => panic!("the independent reference does not implement exosystem model {other}"),
    }
}

fn node_ctl_of(t: &Table, what: &str) -> NodeCtl {
    let mode = t["mode"].as_str().expect("controller.mode");
    match mode {
        "none" => NodeCtl::None,
        "full" => {
            only(t, &["mode", "gamma"], what);
            NodeCtl::Full {
                gamma: field(t, "gamma", Some(1.0), what),
            }
        }
        "adaptive" => {
            only(t, &["mode", "gamma"], what);
            NodeCtl::Adaptive {
                gamma: field(t, "gamma", Some(1.0), what),
            }
        }
        "internal-model" => {
            only(t, &["mode", "gain"], what);
            NodeCtl::InternalModel {
                gain: field(t, "gain", Some(1.0), what),
            }
        }
        "static" => {
            only(t, &["mode", "gain"], what);
            NodeCtl::Static {
                gain: field(t, "gain", Some(1.0), what),
            }
        }
        other => panic!("the independent reference does not implement node controller {other}"),
    }
}

fn edge_kind_of(entry: &Table, what: &str) -> EdgeKind {
    if let Some(c) = entry.get("controller") {
        let t = table(c, what);
        let mode = t["mode"].as_str().expect("controller.mode");
        match mode {
            "none" => EdgeKind::Plain,
            "full" => {
                only(t, &["mode", "delta"], what);
                EdgeKind::Full {
                    delta: field(t, "delta", Some(1.0), what),
                }
            }
            "adaptive" => {
                only(t, &["mode", "delta"], what);
                EdgeKind::Adaptive {
                    delta: field(t, "delta", Some(1.0), what),
                }
            }
            "internal-model" => {
                only(t, &["mode", "gain"], what);
                EdgeKind::InternalModel {
                    gain: field(t, "gain", Some(1.0), what),
                }
            }
            "static" => {
                only(t, &["mode", "gain"], what);
                EdgeKind::Static {
                    gain: field(t, "gain", Some(1.0), what),
                }
            }
            other => {
                panic!("the independent reference does not implement edge controller {other}")
            }
        }
    } else if let Some(d) = entry.get("dynamics") {
        let t = table(d, what);
        only(t, &["model", "eta0", "adaptive"], what);
        let lag = match t["model"].as_str().expect("dynamics.model") {
            "integrator" => false,
            "lag" => true,
            other => panic!("the independent reference does not implement edge dynamics {other}"),
        };
        let adaptive = t.get("adaptive").map(|a| {
            let a = table(a, what);
            only(a, &["delta"], what);
            field(a, "delta", Some(1.0), what)
        });
        EdgeKind::Dynamic { lag, adaptive }
    } else {
        EdgeKind::Plain
    }
}

/// `[[node]]` / `[[edge]]` entries by id.
fn entries(doc: &Table, key: &str) -> BTreeMap<usize, Table> {
    doc.get(key)
        .map(|v| {
            v.as_array()
                .unwrap_or_else(|| panic!("[[{key}]] must be an array of tables"))
                .iter()
                .map(|e| {
                    let t = table(e, key).clone();
                    let id = t["id"].as_integer().expect("id") as usize;
                    (id, t)
                })
                .collect()
        })
        .unwrap_or_default()
}

/// `key` of entry `id`, else of the defaults table.
fn pick<'a>(entry: Option<&'a Table>, defaults: Option<&'a Table>, key: &str) -> Option<&'a Value> {
    entry
        .and_then(|e| e.get(key))
        .or_else(|| defaults.and_then(|d| d.get(key)))
}

impl Network {
    /// The network of a topology file's text.
    pub fn parse(text: &str, flip: Flip) -> Self {
        let doc: Table = text
            .parse()
            .unwrap_or_else(|e| panic!("not a TOML topology: {e}"));
        for k in doc.keys() {
            assert!(
                [
                    "name",
                    "description",
                    "simulation",
                    "graph",
                    "node_defaults",
                    "edge_defaults",
                    "node",
                    "edge"
                ]
                .contains(&k.as_str()),
                "the independent reference does not implement [{k}]"
            );
        }
        let sim = table(&doc["simulation"], "simulation");
        let h = field(sim, "h", None, "simulation");
        let seed = sim
            .get("seed")
            .map_or(0, |s| s.as_integer().expect("seed") as u64);
        let graph = table(&doc["graph"], "graph");
        only(graph, &["nodes", "edges"], "graph");
        let n = graph["nodes"].as_integer().expect("graph.nodes") as usize;
        let edges: Vec<(usize, usize, f64)> = graph["edges"]
            .as_array()
            .expect("graph.edges")
            .iter()
            .map(|e| {
                let e = table(e, "graph.edges");
                only(e, &["from", "to", "weight"], "graph.edges[]");
                let from = e["from"].as_integer().expect("from") as usize - 1;
                let to = e["to"].as_integer().expect("to") as usize - 1;
                (from, to, field(e, "weight", Some(1.0), "graph.edges[]"))
            })
            .collect();
        // docs/model.md#the-network: for edge g = (from, to), b_from,g = -√a, b_to,g = +√a.
        let mut b = vec![vec![0.0; edges.len()]; n];
        for (g, &(from, to, a)) in edges.iter().enumerate() {
            b[from][g] = -a.sqrt();
            b[to][g] = a.sqrt();
        }

        let node_defaults = doc.get("node_defaults").map(|v| table(v, "node_defaults"));
        let edge_defaults = doc.get("edge_defaults").map(|v| table(v, "edge_defaults"));
        let node_entries = entries(&doc, "node");
        let edge_entries = entries(&doc, "edge");

        let mut names = Vec::new();
        let mut x0 = Vec::new();
        let mut plants = Vec::new();
        let mut exos = Vec::new();
        let mut node_ctl = Vec::new();
        let mut nodes = Vec::new();
        // Plants, their controllers, then exosystems (the slots' order does not matter: every
        // component carries its name).
        for i in 0..n {
            let id = i + 1;
            let entry = node_entries.get(&id);
            if let Some(e) = entry {
                only(e, &["id", "plant", "controller", "exosystem"], "node");
            }
            let what = format!("node[{id}]");
            let pv = pick(entry, node_defaults, "plant")
                .unwrap_or_else(|| panic!("{what} has no plant"));
            let pt = table(pv, &what);
            let plant = plant_of(pt, &what);
            let exo = pick(entry, node_defaults, "exosystem")
                .map(|v| exo_of(table(v, &what), &what))
                .unwrap_or(None);
            let ctl = pick(entry, node_defaults, "controller")
                .map_or(NodeCtl::None, |v| node_ctl_of(table(v, &what), &what));

            let x = x0.len();
            x0.extend(initial(&pt["x0"], seed, 1, id as u64, plant.dim(), &what));
            names.extend((1..=plant.dim()).map(|c| format!("node{id}.x{c}")));
            let has_im = matches!(ctl, NodeCtl::Full { .. } | NodeCtl::InternalModel { .. });
            let has_k = matches!(ctl, NodeCtl::Full { .. } | NodeCtl::Adaptive { .. });
            let xi = has_im.then(|| {
                let m = exo
                    .as_ref()
                    .unwrap_or_else(|| panic!("{what}: an internal model needs an exosystem"))
                    .dim();
                let at = x0.len();
                x0.extend(std::iter::repeat_n(0.0, m));
                names.extend((1..=m).map(|c| format!("node{id}.xi{c}")));
                at
            });
            let k = has_k.then(|| {
                x0.push(0.0);
                names.push(format!("node{id}.k"));
                x0.len() - 1
            });
            let w = exo.as_ref().map(|e| {
                let ev = pick(entry, node_defaults, "exosystem").unwrap();
                let at = x0.len();
                x0.extend(initial(
                    &table(ev, &what)["w0"],
                    seed,
                    2,
                    id as u64,
                    e.dim(),
                    &what,
                ));
                names.extend((1..=e.dim()).map(|c| format!("exo{id}.w{c}")));
                at
            });
            plants.push(plant);
            exos.push(exo);
            node_ctl.push(ctl);
            nodes.push(NodeSlots { x, xi, k, w });
        }

        // Theorem 2's stacked internal model: node blocks in node order.
        let mut stack = Vec::new();
        let mut m = 0;
        for e in &exos {
            let d = e.as_ref().map_or(0, Exo::dim);
            stack.push((m, d));
            m += d;
        }
        // R = diag(R_1, …, R_N) (N × m), H = B⁺ R (E × m).
        let mut r = vec![vec![0.0; m]; n];
        for (i, e) in exos.iter().enumerate() {
            if let Some(e) = e {
                for (c, v) in e.r().into_iter().enumerate() {
                    r[i][stack[i].0 + c] = v;
                }
            }
        }
        let hmat = if m > 0 && !edges.is_empty() {
            matmul(&pseudo_inverse(&b), &r)
        } else {
            vec![vec![]; edges.len()]
        };

        let mut edge_kind = Vec::new();
        let mut edge_slots = Vec::new();
        for g in 0..edges.len() {
            let id = g + 1;
            let what = format!("edge[{id}]");
            // An [[edge]] entry that names a kind replaces the default kind whole.
            let entry = edge_entries.get(&id);
            if let Some(e) = entry {
                only(e, &["id", "controller", "dynamics"], "edge");
            }
            let source = match entry {
                Some(e) if e.contains_key("controller") || e.contains_key("dynamics") => Some(e),
                _ => edge_defaults,
            };
            let kind = source.map_or(EdgeKind::Plain, |t| edge_kind_of(t, &what));
            let mut slots = EdgeSlots {
                zeta: None,
                kappa: None,
                eta: None,
            };
            match kind {
                EdgeKind::Full { .. } | EdgeKind::InternalModel { .. } => {
                    assert!(m > 0, "{what}: an internal model needs exosystems");
                    slots.zeta = Some(x0.len());
                    x0.extend(std::iter::repeat_n(0.0, m));
                    names.extend((1..=m).map(|c| format!("edge{id}.zeta{c}")));
                }
                EdgeKind::Dynamic { .. } => {
                    let dyn_table = table(&source.unwrap()["dynamics"], &what);
                    slots.eta = Some(x0.len());
                    x0.extend(initial(&dyn_table["eta0"], seed, 3, id as u64, 1, &what));
                    names.push(format!("edge{id}.eta"));
                }
                _ => {}
            }
            if matches!(
                kind,
                EdgeKind::Full { .. }
                    | EdgeKind::Adaptive { .. }
                    | EdgeKind::Dynamic {
                        adaptive: Some(_),
                        ..
                    }
            ) {
                slots.kappa = Some(x0.len());
                x0.push(0.0);
                names.push(format!("edge{id}.kappa"));
            }
            edge_kind.push(kind);
            edge_slots.push(slots);
        }
        Network {
            h,
            plants,
            exos,
            node_ctl,
            edges,
            edge_kind,
            b,
            hmat,
            stack,
            nodes,
            edge_slots,
            names,
            x0,
            flip,
        }
    }

    /// The stacked field `s(ζ)` of Theorem 2 (or, with [`Flip::Stacking`], the node blocks laid
    /// out from the end).
    fn stacked_field(&self, zeta: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; zeta.len()];
        let m = zeta.len();
        let mut from_end = m;
        for (i, e) in self.exos.iter().enumerate() {
            let Some(e) = e else { continue };
            let (at, d) = self.stack[i];
            let at = if self.flip == Flip::Stacking {
                from_end -= d;
                from_end
            } else {
                at
            };
            let f = e.field(&zeta[at..at + d]);
            out[at..at + d].copy_from_slice(&f);
        }
        out
    }

    /// The closed loop's vector field, and the recorded outputs (`node<i>.y`, `.u`, `.rho`,
    /// `exo<i>.d`, `edge<g>.v`, `.varrho`) at state `s`.
    pub fn field(&self, s: &[f64]) -> (Vec<f64>, Vec<(String, f64)>) {
        let n = self.plants.len();
        let mut ds = vec![0.0; s.len()];
        let mut out = Vec::new();
        let y: Vec<f64> = (0..n)
            .map(|i| {
                let x = self.nodes[i].x;
                self.plants[i].y(&s[x..x + self.plants[i].dim()])
            })
            .collect();
        let d: Vec<f64> = (0..n)
            .map(|i| match (&self.exos[i], self.nodes[i].w) {
                (Some(e), Some(w)) => e
                    .r()
                    .iter()
                    .zip(&s[w..w + e.dim()])
                    .map(|(a, b)| a * b)
                    .sum(),
                _ => 0.0,
            })
            .collect();
        // ρ_i = Σ_j a_ij (y_j - y_i), i.e. ρ = -(L ⊗ I) y (docs/model.md#the-network).
        let mut rho = vec![0.0; n];
        for &(i, j, a) in &self.edges {
            rho[i] += a * (y[j] - y[i]);
            rho[j] += a * (y[i] - y[j]);
        }
        if self.flip == Flip::Rho {
            for r in &mut rho {
                *r = -*r;
            }
        }
        // ϱ_g = Σ_j b_jg y_j, i.e. ϱ = (Bᵀ ⊗ I) y.
        let varrho: Vec<f64> = (0..self.edges.len())
            .map(|g| (0..n).map(|j| self.b[j][g] * y[j]).sum())
            .collect();
        let mut v = vec![0.0; self.edges.len()];
        for (g, kind) in self.edge_kind.iter().enumerate() {
            let slots = &self.edge_slots[g];
            let hz = || -> f64 {
                let z = slots.zeta.unwrap();
                self.hmat[g]
                    .iter()
                    .zip(&s[z..z + self.hmat[g].len()])
                    .map(|(a, b)| a * b)
                    .sum()
            };
            let kappa = slots.kappa.map_or(0.0, |k| s[k]);
            v[g] = match *kind {
                EdgeKind::Plain => 0.0,
                EdgeKind::Full { .. } => hz() + kappa * varrho[g],
                EdgeKind::Adaptive { .. } => kappa * varrho[g],
                EdgeKind::InternalModel { gain } => hz() + gain * varrho[g],
                EdgeKind::Static { gain } => gain * varrho[g],
                EdgeKind::Dynamic { .. } => s[slots.eta.unwrap()] + varrho[g] + kappa * varrho[g],
            };
            // Edge states.
            match *kind {
                EdgeKind::Full { .. } | EdgeKind::InternalModel { .. } => {
                    let z = slots.zeta.unwrap();
                    let m = self.hmat[g].len();
                    let f = self.stacked_field(&s[z..z + m]);
                    for c in 0..m {
                        ds[z + c] = f[c] + self.hmat[g][c] * varrho[g];
                    }
                }
                EdgeKind::Dynamic { lag, .. } => {
                    let e = slots.eta.unwrap();
                    ds[e] = if lag { -s[e] + varrho[g] } else { varrho[g] };
                }
                _ => {}
            }
            let delta = match *kind {
                EdgeKind::Full { delta } | EdgeKind::Adaptive { delta } => Some(delta),
                EdgeKind::Dynamic { adaptive, .. } => adaptive,
                _ => None,
            };
            if let (Some(k), Some(delta)) = (slots.kappa, delta) {
                ds[k] = delta * varrho[g] * varrho[g];
            }
            if !matches!(kind, EdgeKind::Plain) {
                out.push((format!("edge{}.v", g + 1), v[g]));
                out.push((format!("edge{}.varrho", g + 1), varrho[g]));
            }
        }
        // u = -(B ⊗ I) v plus the node controller's part.
        let sign = if self.flip == Flip::EdgeInput {
            1.0
        } else {
            -1.0
        };
        for i in 0..n {
            let slots = &self.nodes[i];
            let r = self.exos[i].as_ref().map(Exo::r);
            let r_xi = |xi: usize| -> f64 {
                r.as_ref()
                    .unwrap()
                    .iter()
                    .enumerate()
                    .map(|(c, rc)| rc * s[xi + c])
                    .sum()
            };
            let node_part = match self.node_ctl[i] {
                NodeCtl::None => 0.0,
                NodeCtl::Full { .. } => -r_xi(slots.xi.unwrap()) + s[slots.k.unwrap()] * rho[i],
                NodeCtl::Adaptive { .. } => s[slots.k.unwrap()] * rho[i],
                NodeCtl::InternalModel { gain } => -r_xi(slots.xi.unwrap()) + gain * rho[i],
                NodeCtl::Static { gain } => gain * rho[i],
            };
            let edge_part: f64 = (0..self.edges.len()).map(|g| self.b[i][g] * v[g]).sum();
            let u = node_part + sign * edge_part;
            let dim = self.plants[i].dim();
            let f = self.plants[i].field(&s[slots.x..slots.x + dim], u, d[i]);
            ds[slots.x..slots.x + dim].copy_from_slice(&f);
            if let Some(xi) = slots.xi {
                // ξ̇ = s_i(ξ) - R_iᵀ ρ_i.
                let e = self.exos[i].as_ref().unwrap();
                let f = e.field(&s[xi..xi + e.dim()]);
                for (c, rc) in e.r().into_iter().enumerate() {
                    ds[xi + c] = f[c] - rc * rho[i];
                }
            }
            if let Some(k) = slots.k {
                let gamma = match self.node_ctl[i] {
                    NodeCtl::Full { gamma } | NodeCtl::Adaptive { gamma } => gamma,
                    _ => unreachable!(),
                };
                ds[k] = gamma * rho[i] * rho[i];
            }
            if let (Some(e), Some(w)) = (&self.exos[i], slots.w) {
                let f = e.field(&s[w..w + e.dim()]);
                ds[w..w + e.dim()].copy_from_slice(&f);
                out.push((format!("exo{}.d", i + 1), d[i]));
            }
            out.push((format!("node{}.y", i + 1), y[i]));
            out.push((format!("node{}.u", i + 1), u));
            out.push((format!("node{}.rho", i + 1), rho[i]));
        }
        (ds, out)
    }

    /// One classical RK4 step of size `h`.
    pub fn step(&self, s: &[f64]) -> Vec<f64> {
        let h = self.h;
        let axpy = |a: &[f64], k: &[f64], c: f64| -> Vec<f64> {
            a.iter().zip(k).map(|(x, y)| x + c * y).collect()
        };
        let k1 = self.field(s).0;
        let k2 = self.field(&axpy(s, &k1, h / 2.0)).0;
        let k3 = self.field(&axpy(s, &k2, h / 2.0)).0;
        let k4 = self.field(&axpy(s, &k3, h)).0;
        (0..s.len())
            .map(|c| s[c] + h / 6.0 * (k1[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c]))
            .collect()
    }
}
