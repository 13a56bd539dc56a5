//! A participant's dynamics as one object: the unit that runs in its own process in a
//! multi-process run and side by side with all others in the in-process reference. Both run
//! modes call exactly these methods with exactly the same inputs, which is what makes their
//! results identical bit for bit.

use crate::models::{DynamicEdge, EdgeController, Exosystem, NodeController, Plant};

/// The dynamics of one participant: `ẋ = f(t, x, in)`, `out = g(t, x, in_ft)`.
///
/// Inputs arrive as one flat slice: the outputs of the participant's input sources,
/// concatenated in the order of its configuration's `inputs`.
pub trait Element {
    /// Names of the state components, e.g. `x1`, `xi1`, `k` (column names in results).
    fn state_names(&self) -> Vec<String>;
    /// Names of the published outputs, e.g. `y`, `d`, `v`.
    fn output_names(&self) -> Vec<String>;
    /// Names of extra recorded signals computed with the derivative, e.g. `u`, `rho`.
    fn signal_names(&self) -> Vec<String>;
    /// For each input port, whether the outputs depend on it in the same stage (direct
    /// feedthrough). The coordinator orders each stage in waves from these declarations.
    fn feedthrough(&self) -> Vec<bool>;
    /// Outputs at stage state `x`; may read only the feedthrough inputs.
    fn outputs(&mut self, t: f64, x: &[f64], inputs: &[f64], out: &mut [f64]);
    /// Stage derivative `dx` and the recorded signals, from all inputs of the same stage.
    fn derivative(
        &mut self,
        t: f64,
        x: &[f64],
        inputs: &[f64],
        dx: &mut [f64],
        signals: &mut [f64],
    );
    /// A plant's shortage of passivity σ of eq. (Dissipation), when the model states it
    /// (sent in the hello, so that a run can compare it with the topology's `sigma`).
    fn sigma(&self) -> Option<f64> {
        None
    }
}

/// The node controller a plant process runs beside its plant.
#[derive(Clone, Debug, PartialEq)]
pub enum NodeControl {
    /// Theorem 1 and its reduced forms (paper eq. (ContrAtNode)).
    Theorem1(NodeController),
    /// Remark 1's baseline: one adaptive gain per neighbour,
    /// `ρ_i = Σ_j k_ij a_ij (y_j - y_i)`, `k̇_ij = γ (y_i - y_j)²`, `u_i = [-R_i ξ_i] + ρ_i`.
    EdgeWiseAdaptive {
        gamma: f64,
        internal_model: Option<Exosystem>,
    },
}

/// A node: plant (paper eq. (System)) plus optional node controller, with its wiring.
///
/// Input layout: `[d_i]` if disturbed, then `y_j` of every neighbour in ascending j if the
/// controller needs ρ_i, then `v_g` of every incident edge element in ascending g.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantElement {
    pub plant: Plant,
    pub control: Option<NodeControl>,
    pub disturbed: bool,
    /// `a_ij` of the neighbours whose outputs are inputs (ascending j).
    pub neighbor_weights: Vec<f64>,
    /// `b_ig` of the incident edge elements whose outputs are inputs (ascending g).
    pub edge_b: Vec<f64>,
}

impl PlantElement {
    fn n(&self) -> usize {
        self.plant.state_dim()
    }

    fn im_dim(&self) -> usize {
        match &self.control {
            Some(NodeControl::Theorem1(c)) => c.state_dim() - usize::from(c.mode.is_adaptive()),
            Some(NodeControl::EdgeWiseAdaptive { internal_model, .. }) => {
                internal_model.as_ref().map_or(0, |e| e.m)
            }
            None => 0,
        }
    }
}

impl Element for PlantElement {
    fn state_names(&self) -> Vec<String> {
        let mut names = self.plant.state_names();
        match &self.control {
            Some(NodeControl::Theorem1(c)) => names.extend(c.state_names()),
            Some(NodeControl::EdgeWiseAdaptive { .. }) => {
                names.extend((1..=self.im_dim()).map(|k| format!("xi{k}")));
                names.extend((0..self.neighbor_weights.len()).map(|k| format!("k_{}", k + 1)));
            }
            None => {}
        }
        names
    }

    fn output_names(&self) -> Vec<String> {
        vec!["y".into()]
    }

    fn signal_names(&self) -> Vec<String> {
        let mut names = vec!["u".to_string()];
        if self.control.is_some() {
            names.push("rho".into());
        }
        names
    }

    fn feedthrough(&self) -> Vec<bool> {
        let ports = usize::from(self.disturbed) + self.neighbor_weights.len() + self.edge_b.len();
        vec![false; ports]
    }

    fn outputs(&mut self, _t: f64, x: &[f64], _inputs: &[f64], out: &mut [f64]) {
        out[0] = self.plant.output(&x[..self.n()]);
    }

    fn derivative(
        &mut self,
        _t: f64,
        x: &[f64],
        inputs: &[f64],
        dx: &mut [f64],
        signals: &mut [f64],
    ) {
        let n = self.n();
        let (xp, xc) = x.split_at(n);
        let (dxp, dxc) = dx.split_at_mut(n);
        let y = self.plant.output(xp);
        let coupling = NodeCoupling {
            control: self.control.as_ref(),
            im_dim: self.im_dim(),
            disturbed: self.disturbed,
            neighbor_weights: &self.neighbor_weights,
            edge_b: &self.edge_b,
        };
        let node = coupling.evaluate(y, inputs, xc, dxc);
        self.plant.derivative(xp, node.u, node.d, dxp);
        node.write_signals(signals);
    }
}

/// The node side of a plant process, shared by built-in and custom plants so both compute the
/// same numbers in the same order: from the node's inputs (layout of [`PlantElement`]), the
/// plant output `y` and the controller state, the plant input `u_i`, the disturbance `d_i`,
/// `ρ_i` and the controller state derivative.
pub struct NodeCoupling<'a> {
    pub control: Option<&'a NodeControl>,
    /// Internal-model dimension of the controller state (ξ).
    pub im_dim: usize,
    pub disturbed: bool,
    pub neighbor_weights: &'a [f64],
    pub edge_b: &'a [f64],
}

/// What [`NodeCoupling::evaluate`] computes.
pub struct NodeInput {
    pub u: f64,
    pub d: f64,
    /// `Some(ρ_i)` when a node controller exists.
    pub rho: Option<f64>,
}

impl NodeInput {
    /// Signals `[u]` or `[u, rho]`, as [`PlantElement::signal_names`] names them.
    #[inline]
    pub fn write_signals(&self, signals: &mut [f64]) {
        signals[0] = self.u;
        if let Some(rho) = self.rho {
            signals[1] = rho;
        }
    }
}

impl NodeCoupling<'_> {
    #[inline]
    pub fn evaluate(&self, y: f64, inputs: &[f64], xc: &[f64], dxc: &mut [f64]) -> NodeInput {
        let d_off = usize::from(self.disturbed);
        let d = if self.disturbed { inputs[0] } else { 0.0 };
        let neighbors = &inputs[d_off..d_off + self.neighbor_weights.len()];
        let edge_v = &inputs[d_off + self.neighbor_weights.len()..];

        // u_edges = Σ_g b_ig v_g, entering as u_i = … - Σ_g b_ig v_g (eq. (OutputCouplingAtEdges)).
        let mut edge_sum = 0.0;
        for (b, v) in self.edge_b.iter().zip(edge_v) {
            edge_sum += b * v;
        }

        let mut rho = 0.0;
        let u_control = match self.control {
            None => 0.0,
            Some(NodeControl::Theorem1(c)) => {
                // ρ_i = Σ_j a_ij (y_j - y_i), eq. (CouplingAtNode).
                for (a, yj) in self.neighbor_weights.iter().zip(neighbors) {
                    rho += a * (yj - y);
                }
                c.derivative(xc, rho, dxc);
                c.output(xc, rho)
            }
            Some(NodeControl::EdgeWiseAdaptive {
                gamma,
                internal_model,
            }) => {
                let m = self.im_dim;
                let (xi, k) = xc.split_at(m);
                let (dxi, dk) = dxc.split_at_mut(m);
                for (idx, (a, yj)) in self.neighbor_weights.iter().zip(neighbors).enumerate() {
                    rho += k[idx] * a * (yj - y);
                    let diff = y - yj;
                    dk[idx] = gamma * (diff * diff);
                }
                match internal_model {
                    Some(im) if m > 0 => {
                        im.field(xi, dxi);
                        for (dz, r) in dxi.iter_mut().zip(&im.r) {
                            *dz -= r * rho;
                        }
                        -im.output(xi) + rho
                    }
                    _ => rho,
                }
            }
        };
        NodeInput {
            u: u_control - edge_sum,
            d,
            rho: self.control.is_some().then_some(rho),
        }
    }
}

/// An exosystem process (paper eq. (Exosystem)): publishes `d_i = R_i w_i`, read only by plant i.
#[derive(Clone, Debug, PartialEq)]
pub struct ExosystemElement {
    pub model: Exosystem,
}

impl Element for ExosystemElement {
    fn state_names(&self) -> Vec<String> {
        (1..=self.model.m).map(|k| format!("w{k}")).collect()
    }
    fn output_names(&self) -> Vec<String> {
        vec!["d".into()]
    }
    fn signal_names(&self) -> Vec<String> {
        Vec::new()
    }
    fn feedthrough(&self) -> Vec<bool> {
        Vec::new()
    }
    fn outputs(&mut self, _t: f64, x: &[f64], _inputs: &[f64], out: &mut [f64]) {
        out[0] = self.model.output(x);
    }
    fn derivative(&mut self, _t: f64, x: &[f64], _inputs: &[f64], dx: &mut [f64], _s: &mut [f64]) {
        self.model.field(x, dx);
    }
}

/// What runs on an edge: a Theorem 2 controller or a dynamic edge.
#[derive(Clone, Debug, PartialEq)]
pub enum EdgeLaw {
    Controller(EdgeController),
    Dynamic(DynamicEdge),
}

/// An edge process. Inputs `[y_i, y_j]` of its endpoints (i the tail); it forms
/// `ϱ_g = b_ig y_i + b_jg y_j` (eq. (CouplingAtEdge)) and publishes `v_g`, which has direct
/// feedthrough from both inputs.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeElement {
    pub law: EdgeLaw,
    /// `(b_ig, b_jg)`.
    pub b: (f64, f64),
}

/// `ϱ_g = b_ig y_i + b_jg y_j` (eq. (CouplingAtEdge)) from an edge's inputs `[y_i, y_j]`: the
/// one place built-in and custom edges form it, so both compute the same bits.
#[inline]
pub fn varrho(b: (f64, f64), inputs: &[f64]) -> f64 {
    b.0 * inputs[0] + b.1 * inputs[1]
}

impl EdgeElement {
    #[inline]
    fn varrho(&self, inputs: &[f64]) -> f64 {
        varrho(self.b, inputs)
    }
}

impl Element for EdgeElement {
    fn state_names(&self) -> Vec<String> {
        match &self.law {
            EdgeLaw::Controller(c) => c.state_names(),
            EdgeLaw::Dynamic(d) => d.state_names(),
        }
    }
    fn output_names(&self) -> Vec<String> {
        vec!["v".into()]
    }
    fn signal_names(&self) -> Vec<String> {
        vec!["varrho".into()]
    }
    fn feedthrough(&self) -> Vec<bool> {
        vec![true, true]
    }
    fn outputs(&mut self, _t: f64, x: &[f64], inputs: &[f64], out: &mut [f64]) {
        let varrho = self.varrho(inputs);
        out[0] = match &self.law {
            EdgeLaw::Controller(c) => c.output(x, varrho),
            EdgeLaw::Dynamic(d) => d.output(x, varrho),
        };
    }
    fn derivative(
        &mut self,
        _t: f64,
        x: &[f64],
        inputs: &[f64],
        dx: &mut [f64],
        signals: &mut [f64],
    ) {
        let varrho = self.varrho(inputs);
        match &self.law {
            EdgeLaw::Controller(c) => c.derivative(x, varrho, dx),
            EdgeLaw::Dynamic(d) => d.derivative(x, varrho, dx),
        }
        signals[0] = varrho;
    }
}
