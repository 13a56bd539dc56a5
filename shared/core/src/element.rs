//! A participant's dynamics as one object: the unit that runs in its own process in a
//! multi-process run and side by side with all others in the in-process reference. Both run
//! modes call exactly these methods with exactly the same inputs, which is what makes their
//! results identical bit for bit.
//!
//! A node is a [`PlantElement`] over any [`PlantModel`] and an edge element an
//! [`EdgeElement`] over any [`EdgeModel`]: the built-in models ([`Plant`], [`EdgeLaw`]) and a
//! user's `cosync::sdk` model are implementations of the same two traits, so the node coupling,
//! the node controller and `ϱ_g` around them are written once.

use crate::models::{DynamicEdge, EdgeController, Exosystem, NodeController, Plant};
use crate::network::NodeWiring;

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
    /// Whether the element has discrete events (an FMU plant with time, state or step
    /// events): a run with one steps attempt by attempt (docs/methods.md, "Events"), whatever
    /// its method.
    fn has_events(&self) -> bool {
        false
    }
    /// The element's next time event, if it has one (reported after each attempt; the whole
    /// network's earliest one ends a step).
    fn next_event_time(&self) -> Option<f64> {
        None
    }
    /// Event mode at `t` with the committed state `x` (the element's whole state): the element
    /// updates its discrete state until it settles and may change `x`. An error is the
    /// element's message (the run fails naming the participant).
    fn event(&mut self, _t: f64, _x: &mut [f64]) -> Result<(), EventError> {
        Ok(())
    }
    /// State events: after the last stage of an attempt from `(t0, x0)` (the committed state)
    /// to `(t1, x1)` (the proposed one), the estimated time in `(t0, t1]` where one of the
    /// element's event indicators changed sign, if one did.
    fn crossing(
        &mut self,
        _t0: f64,
        _x0: &[f64],
        _t1: f64,
        _x1: &[f64],
    ) -> Result<Option<f64>, EventError> {
        Ok(None)
    }
    /// The attempt [`Self::crossing`] last saw was accepted: its end is the next one's start.
    fn accepted(&mut self) {}
    /// Step events: the accepted step ended at `t` with the committed state `x` (the
    /// element's whole state); whether the element asks for event mode there (an FMU's
    /// `completedIntegratorStep` answering enterEventMode). Called after every accepted step
    /// of a run stepped attempt by attempt, before any event mode at `t`.
    fn step_completed(&mut self, _t: f64, _x: &[f64]) -> Result<bool, EventError> {
        Ok(false)
    }
    /// The nominal magnitude of each state (an FMU's nominals of its continuous states), the
    /// scale of the absolute tolerance in an adaptive method's error norm; `None` when every
    /// one is 1 (every model but an FMU that says otherwise). Read at the start and after
    /// every event mode.
    fn nominals(&self) -> Option<Vec<f64>> {
        None
    }
    /// The element's discrete state beyond its state vector (an FMU plant with events: its
    /// serialised FMU state and the event bookkeeping around it), for a checkpoint taken
    /// after an accepted step and its event mode; `Ok(None)`: the element has none (every
    /// element without events). `Err`: it has one it cannot save.
    fn discrete_state(&self) -> Result<Option<Vec<u8>>, DiscreteStateError> {
        Ok(None)
    }
    /// Restores what [`Self::discrete_state`] returned, right after the element was built for
    /// a resumed run (before its first stage).
    fn restore_discrete_state(&mut self, _bytes: &[u8]) -> Result<(), DiscreteStateError> {
        Err(DiscreteStateError::None)
    }
}

/// Why an element's discrete state could not be saved or restored (a resume from a
/// checkpoint of a run in which an FMU has events, docs/checkpoints.md).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DiscreteStateError {
    /// The model keeps a discrete state it cannot serialise: `missing` says what it lacks.
    #[error(
        "{model} has events and cannot serialise its state (its modelDescription.xml does not declare {missing}), so a checkpoint cannot hold its discrete state; expected an FMU that declares it, or a run without --resume"
    )]
    Unsupported {
        model: String,
        missing: &'static str,
    },
    /// A call into the model failed.
    #[error("{model}: {function} returned {status}")]
    Call {
        model: String,
        function: &'static str,
        status: String,
    },
    /// The saved bytes are not a state of this model.
    #[error("{model}: the saved discrete state is not one of this model ({why})")]
    Malformed { model: String, why: &'static str },
    /// A state given to an element that has none.
    #[error("the element has no discrete state to restore")]
    None,
}

/// Why an element's event handling failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EventError {
    /// A call into the element's model failed: the model (an FMU's path), the function and
    /// the status it returned.
    #[error("{model}: {function} returned {status}")]
    Call {
        model: String,
        function: &'static str,
        status: String,
    },
    /// The model asked to end the simulation at its event.
    #[error("{model}: the model asked to terminate the simulation at its event at t = {t}")]
    Terminate { model: String, t: f64 },
    /// The model gave a state nominal that is not a positive finite number (it scales the
    /// absolute tolerance, so it must be one).
    #[error(
        "{model}: the nominal of continuous state {state} is {value} after its event at t = {t}; expected a positive finite number"
    )]
    Nominal {
        model: String,
        state: usize,
        value: f64,
        t: f64,
    },
}

/// What a node plant computes, paper eq. (System): `ẋ = f(t, x, u, d)`, `y = h(x)`, with
/// scalar input `u`, disturbance `d` and output `y`. The built-in [`Plant`]s implement it, and
/// so does every `cosync::sdk` plant (`cosync::sdk::PlantModel` is this trait); a
/// [`PlantElement`] runs the node coupling and controller around it.
///
/// The methods take `&self`: a stage evaluation must be a pure function of its arguments, so
/// that a run is reproducible and agrees with any other implementation of the same
/// equations. Arithmetic is the model's; cosync runs the run's method (`[simulation] method`,
/// classic RK4 by default) with its fixed step around it.
pub trait PlantModel {
    /// Names of the state components, e.g. `x1`, `x2` (columns `node<i>.<name>` of the
    /// results). They must be distinct from the controller's (`xi1`…, `k`, `k_1`…).
    fn state_names(&self) -> Vec<String>;
    /// The initial state used when the topology gives no `x0` (same length as the names).
    fn initial_state(&self) -> Vec<f64>;
    /// Output `y = h(x)`, from the plant state only.
    fn output(&self, x: &[f64]) -> f64;
    /// `ẋ = f(t, x, u, d)` into `dx` (as long as `x`). `u` is the node controller's output
    /// minus the edges' `Σ_g b_ig v_g`; `d` is the exosystem's output, 0 without one.
    fn derivative(&self, t: f64, x: &[f64], u: f64, d: f64, dx: &mut [f64]);
    /// The shortage of passivity σ of eq. (Dissipation), if known: the plant is
    /// incrementally output-feedback passive, `Ṡ ≤ σ |Δy|² + Δy Δu` for some storage S.
    /// Theorem 1's adaptive gains need no value of σ, static coupling needs `gain · λ2 > σ`.
    /// It does not change the run: it is sent in the hello, `check-agent` prints it, and a
    /// run whose topology states another `sigma` for a custom plant is refused.
    /// `coordinator check` starts no agent and reads σ from the topology's `sigma` key.
    fn sigma(&self) -> Option<f64> {
        None
    }
    /// The output dimension q (`y, u, d ∈ ℝ^q`; paper eq. (System) with every coupling
    /// `⊗ I_q`). 1 unless the model overrides it together with [`PlantModel::output_q`] and
    /// [`PlantModel::derivative_q`]; with q = 1 only the scalar methods are called.
    fn outputs(&self) -> usize {
        1
    }
    /// `y = h(x) ∈ ℝ^q` into `y` (length q); q = 1 calls [`PlantModel::output`].
    fn output_q(&self, x: &[f64], y: &mut [f64]) {
        y[0] = self.output(x);
    }
    /// `ẋ = f(t, x, u, d)` with `u, d ∈ ℝ^q`; q = 1 calls [`PlantModel::derivative`].
    fn derivative_q(&self, t: f64, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]) {
        self.derivative(t, x, u[0], d[0], dx);
    }
    /// Whether the model has discrete events ([`Element::has_events`]); false for a purely
    /// continuous model, which is every model unless it says otherwise.
    fn has_events(&self) -> bool {
        false
    }
    /// The model's next time event ([`Element::next_event_time`]).
    fn next_event_time(&self) -> Option<f64> {
        None
    }
    /// Event mode at `t` with the plant state `x` ([`Element::event`]).
    fn event(&self, _t: f64, _x: &mut [f64]) -> Result<(), EventError> {
        Ok(())
    }
    /// A state event's estimated time over an attempt ([`Element::crossing`]), plant states.
    fn crossing(
        &self,
        _t0: f64,
        _x0: &[f64],
        _t1: f64,
        _x1: &[f64],
    ) -> Result<Option<f64>, EventError> {
        Ok(None)
    }
    /// [`Element::accepted`].
    fn accepted(&self) {}
    /// [`Element::step_completed`], plant states.
    fn step_completed(&self, _t: f64, _x: &[f64]) -> Result<bool, EventError> {
        Ok(false)
    }
    /// [`Element::nominals`] of the plant states.
    fn nominals(&self) -> Option<Vec<f64>> {
        None
    }
    /// [`Element::discrete_state`]: none unless the model says otherwise.
    fn discrete_state(&self) -> Result<Option<Vec<u8>>, DiscreteStateError> {
        Ok(None)
    }
    /// [`Element::restore_discrete_state`].
    fn restore_discrete_state(&self, _bytes: &[u8]) -> Result<(), DiscreteStateError> {
        Err(DiscreteStateError::None)
    }
}

/// Names `base` (q = 1) or `base1 … baseq`: the column names of a q-vector quantity.
pub fn channel_names(base: &str, q: usize) -> Vec<String> {
    if q == 1 {
        vec![base.to_string()]
    } else {
        (1..=q).map(|c| format!("{base}{c}")).collect()
    }
}

/// A stack buffer of `len` zeros for the hot path (heap only beyond 32 values).
macro_rules! scratch {
    ($name:ident, $len:expr) => {
        let mut stack = [0.0_f64; 32];
        let mut heap;
        let len = $len;
        let $name: &mut [f64] = if len <= stack.len() {
            &mut stack[..len]
        } else {
            heap = vec![0.0; len];
            &mut heap
        };
    };
}

/// The built-in plants: the same expressions as [`Plant::output`] and [`Plant::derivative`]
/// (which take no `t`: the paper's plants are autonomous).
impl PlantModel for Plant {
    fn state_names(&self) -> Vec<String> {
        Plant::state_names(self)
    }
    /// The origin. Never used by a run: a built-in plant's initial state is always in the
    /// topology (given, or drawn from the seed; docs/topology.md).
    fn initial_state(&self) -> Vec<f64> {
        vec![0.0; self.state_dim()]
    }
    // Always inlined: a participant asks for the output twice a stage (published, and in
    // the coupling), and a call of its own cost more than the copy it makes.
    #[inline(always)]
    fn output(&self, x: &[f64]) -> f64 {
        Plant::output(self, x)
    }
    #[inline]
    fn derivative(&self, t: f64, x: &[f64], u: f64, d: f64, dx: &mut [f64]) {
        self.builtin().derivative_q(t, x, &[u], &[d], dx)
    }
    #[inline]
    fn outputs(&self) -> usize {
        Plant::outputs(self)
    }
    #[inline]
    fn output_q(&self, x: &[f64], y: &mut [f64]) {
        self.output_into(x, y);
    }
    #[inline]
    fn derivative_q(&self, t: f64, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]) {
        Plant::derivative_at(self, t, x, u, d, dx);
    }
    // No `sigma`: a built-in plant's σ is the topology's own (cosync_core::theory computes it
    // from the model), so its hello carries none, exactly as protocol 1 has always had it.
}

/// What an edge element computes: driven by `ϱ_g = b_ig y_i + b_jg y_j` (eq.
/// (CouplingAtEdge)), it publishes `v_g`. The built-in [`EdgeLaw`]s implement it, and so
/// does every `cosync::sdk` edge (`cosync::sdk::EdgeModel` is this trait); an
/// [`EdgeElement`] forms `ϱ_g` around it.
pub trait EdgeModel {
    /// Names of the state components (columns `edge<g>.<name>`; may be empty).
    fn state_names(&self) -> Vec<String>;
    /// The initial state used when the topology gives no `x0`.
    fn initial_state(&self) -> Vec<f64>;
    /// Whether [`EdgeModel::output`] reads `varrho` (direct feedthrough). When false,
    /// `output` is called with `varrho = NaN`, so that a model that reads it anyway is caught
    /// at once (a non-finite output stops the run, naming it).
    fn feedthrough(&self) -> bool;
    /// `v_g` from the edge state and, with feedthrough, the same stage's `ϱ_g`.
    fn output(&self, x: &[f64], varrho: f64) -> f64;
    /// The state derivative from `ϱ_g` of the same stage.
    fn derivative(&self, t: f64, x: &[f64], varrho: f64, dx: &mut [f64]);
    /// The output dimension q (`ϱ_g, v_g ∈ ℝ^q`); 1 unless overridden together with
    /// [`EdgeModel::output_q`] and [`EdgeModel::derivative_q`].
    fn outputs(&self) -> usize {
        1
    }
    /// `v_g ∈ ℝ^q` into `v`; q = 1 calls [`EdgeModel::output`].
    fn output_q(&self, x: &[f64], varrho: &[f64], v: &mut [f64]) {
        v[0] = self.output(x, varrho[0]);
    }
    /// The state derivative from `ϱ_g ∈ ℝ^q`; q = 1 calls [`EdgeModel::derivative`].
    fn derivative_q(&self, t: f64, x: &[f64], varrho: &[f64], dx: &mut [f64]) {
        self.derivative(t, x, varrho[0], dx);
    }
}

/// Why a model and its wiring do not fit together (caught before a run starts).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum WiringError {
    #[error("the {what} names {names} states but its initial state has {values} values")]
    InitialState {
        /// `plant` or `edge`.
        what: &'static str,
        names: usize,
        values: usize,
    },
    #[error("the node controller has {states} states but its initial state has {values} values")]
    ControllerState { states: usize, values: usize },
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
/// controller needs ρ_i, then `v_g` of every incident edge element in ascending g; each of
/// them q values (the plant's [`PlantModel::outputs`]); then the `extra_inputs` signals that
/// blocks add to `u_i` (`[[connection]] to = "node<i>.u"`, q = 1), in connection order.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantElement<P = Plant> {
    pub plant: P,
    pub control: Option<NodeControl>,
    pub disturbed: bool,
    /// `a_ij` of the neighbours whose outputs are inputs (ascending j).
    pub neighbor_weights: Vec<f64>,
    /// `b_ig` of the incident edge elements whose outputs are inputs (ascending g).
    pub edge_b: Vec<f64>,
    /// Trailing input ports added to `u_i` (0 without blocks driving the node).
    pub extra_inputs: usize,
}

impl<P: PlantModel> PlantElement<P> {
    /// A plant at the node `wiring` describes, after checking that the model's and the
    /// controller's initial states have the lengths their names say. (`wiring.control_x0` is
    /// not kept: the initial state travels in the participant's configuration.)
    pub fn new(plant: P, wiring: NodeWiring) -> Result<Self, WiringError> {
        let (names, values) = (plant.state_names().len(), plant.initial_state().len());
        if names != values {
            return Err(WiringError::InitialState {
                what: "plant",
                names,
                values,
            });
        }
        let element = Self {
            plant,
            control: wiring.control,
            disturbed: wiring.disturbed,
            neighbor_weights: wiring.neighbor_weights,
            edge_b: wiring.edge_b,
            extra_inputs: wiring.extra_inputs,
        };
        let states = element.control_dim();
        if wiring.control_x0.len() != states {
            return Err(WiringError::ControllerState {
                states,
                values: wiring.control_x0.len(),
            });
        }
        Ok(element)
    }

    /// Input ports: `[d]`, neighbours, incident edge elements, the blocks' added inputs.
    pub fn ports(&self) -> usize {
        usize::from(self.disturbed)
            + self.neighbor_weights.len()
            + self.edge_b.len()
            + self.extra_inputs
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

    /// The controller's state dimension: the state is `[plant, controller]`, so the plant's
    /// is the rest (no call into the model, which may build its names to count them).
    #[inline]
    fn control_dim(&self) -> usize {
        match &self.control {
            Some(NodeControl::Theorem1(c)) => c.state_dim(),
            Some(NodeControl::EdgeWiseAdaptive { .. }) => {
                self.im_dim() + self.neighbor_weights.len()
            }
            None => 0,
        }
    }

    /// [`Self::control_dim`] and [`Self::im_dim`] from one look at the controller: the
    /// derivative needs both every stage.
    #[inline]
    fn control_dims(&self) -> (usize, usize) {
        match &self.control {
            Some(NodeControl::Theorem1(c)) => {
                let m = c.m();
                (m + usize::from(c.mode.is_adaptive()), m)
            }
            Some(NodeControl::EdgeWiseAdaptive { internal_model, .. }) => {
                let m = internal_model.as_ref().map_or(0, |e| e.m);
                (m + self.neighbor_weights.len(), m)
            }
            None => (0, 0),
        }
    }

    /// The plant's state dimension, for a full state `x` of this element.
    #[inline]
    fn n(&self, x: &[f64]) -> usize {
        x.len() - self.control_dim()
    }
}

impl<P: PlantModel> Element for PlantElement<P> {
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
        channel_names("y", self.plant.outputs())
    }

    fn signal_names(&self) -> Vec<String> {
        let q = self.plant.outputs();
        let mut names = channel_names("u", q);
        if self.control.is_some() {
            names.extend(channel_names("rho", q));
        }
        names
    }

    fn feedthrough(&self) -> Vec<bool> {
        vec![false; self.ports()]
    }

    fn outputs(&mut self, _t: f64, x: &[f64], _inputs: &[f64], out: &mut [f64]) {
        let xp = &x[..self.n(x)];
        if out.len() == 1 {
            out[0] = self.plant.output(xp);
        } else {
            self.plant.output_q(xp, out);
        }
    }

    fn sigma(&self) -> Option<f64> {
        self.plant.sigma()
    }

    fn has_events(&self) -> bool {
        self.plant.has_events()
    }

    fn next_event_time(&self) -> Option<f64> {
        self.plant.next_event_time()
    }

    fn event(&mut self, t: f64, x: &mut [f64]) -> Result<(), EventError> {
        let n = self.n(x);
        self.plant.event(t, &mut x[..n])
    }

    fn crossing(
        &mut self,
        t0: f64,
        x0: &[f64],
        t1: f64,
        x1: &[f64],
    ) -> Result<Option<f64>, EventError> {
        let n = self.n(x0);
        self.plant.crossing(t0, &x0[..n], t1, &x1[..n])
    }

    fn accepted(&mut self) {
        self.plant.accepted();
    }

    fn step_completed(&mut self, t: f64, x: &[f64]) -> Result<bool, EventError> {
        let n = self.n(x);
        self.plant.step_completed(t, &x[..n])
    }

    /// The plant's nominals, then 1 for every controller state.
    fn nominals(&self) -> Option<Vec<f64>> {
        let mut nominal = self.plant.nominals()?;
        nominal.resize(nominal.len() + self.control_dim(), 1.0);
        Some(nominal)
    }

    fn discrete_state(&self) -> Result<Option<Vec<u8>>, DiscreteStateError> {
        self.plant.discrete_state()
    }

    fn restore_discrete_state(&mut self, bytes: &[u8]) -> Result<(), DiscreteStateError> {
        self.plant.restore_discrete_state(bytes)
    }

    fn derivative(
        &mut self,
        t: f64,
        x: &[f64],
        inputs: &[f64],
        dx: &mut [f64],
        signals: &mut [f64],
    ) {
        let (control_dim, im_dim) = self.control_dims();
        let n = x.len() - control_dim;
        let (xp, xc) = x.split_at(n);
        let (dxp, dxc) = dx.split_at_mut(n);
        let coupling = NodeCoupling {
            control: self.control.as_ref(),
            im_dim,
            disturbed: self.disturbed,
            neighbor_weights: &self.neighbor_weights,
            edge_b: &self.edge_b,
        };
        let q = self.plant.outputs();
        if q == 1 {
            let y = self.plant.output(xp);
            let mut node = coupling.evaluate(y, inputs, xc, dxc);
            if self.extra_inputs > 0 {
                // u_i + the blocks' signals, in connection order.
                for v in &inputs[inputs.len() - self.extra_inputs..] {
                    node.u += v;
                }
            }
            self.plant.derivative(t, xp, node.u, node.d, dxp);
            node.write_signals(signals);
            return;
        }
        scratch!(buf, 4 * q);
        let (y, rest) = buf.split_at_mut(q);
        let (u, rest) = rest.split_at_mut(q);
        let (d, rho) = rest.split_at_mut(q);
        self.plant.output_q(xp, y);
        coupling.evaluate_q(y, inputs, xc, dxc, u, d, rho);
        self.plant.derivative_q(t, xp, u, d, dxp);
        signals[..q].copy_from_slice(u);
        if self.control.is_some() {
            signals[q..2 * q].copy_from_slice(rho);
        }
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

impl NodeCoupling<'_> {
    /// [`NodeCoupling::evaluate`] for `y_i ∈ ℝ^q` (q > 1), every input q values: writes
    /// `u_i = u_control - (Σ_g b_ig v_g)` (eq. (OutputCouplingAtEdges) with `⊗ I_q`), `d_i`
    /// and `ρ_i = Σ_j a_ij (y_j - y_i)` (eq. (CouplingAtNode), `ρ = -(L ⊗ I_q) y`; zeros
    /// without a controller), and the controller state derivative.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn evaluate_q(
        &self,
        y: &[f64],
        inputs: &[f64],
        xc: &[f64],
        dxc: &mut [f64],
        u: &mut [f64],
        d: &mut [f64],
        rho: &mut [f64],
    ) {
        let q = y.len();
        let d_off = if self.disturbed { q } else { 0 };
        if self.disturbed {
            d.copy_from_slice(&inputs[..q]);
        } else {
            d.fill(0.0);
        }
        let nb = self.neighbor_weights.len();
        let neighbors = &inputs[d_off..d_off + nb * q];
        let edge_v = &inputs[d_off + nb * q..];
        rho.fill(0.0);
        match self.control {
            None => u.fill(0.0),
            Some(NodeControl::Theorem1(c)) => {
                for (j, a) in self.neighbor_weights.iter().enumerate() {
                    let yj = &neighbors[j * q..(j + 1) * q];
                    for ch in 0..q {
                        rho[ch] += a * (yj[ch] - y[ch]);
                    }
                }
                c.derivative_q(xc, rho, dxc);
                c.output_q(xc, rho, u);
            }
            Some(NodeControl::EdgeWiseAdaptive {
                gamma,
                internal_model,
            }) => {
                // Remark 1 with q-vectors: ρ_i = Σ_j k_ij a_ij (y_j - y_i),
                // k̇_ij = γ ‖y_i - y_j‖².
                let m = self.im_dim;
                let (xi, k) = xc.split_at(m);
                let (dxi, dk) = dxc.split_at_mut(m);
                for (idx, a) in self.neighbor_weights.iter().enumerate() {
                    let yj = &neighbors[idx * q..(idx + 1) * q];
                    let mut norm2 = 0.0;
                    for ch in 0..q {
                        rho[ch] += k[idx] * a * (yj[ch] - y[ch]);
                        let diff = y[ch] - yj[ch];
                        norm2 += diff * diff;
                    }
                    dk[idx] = gamma * norm2;
                }
                match internal_model {
                    Some(im) if m > 0 => {
                        im.field(xi, dxi);
                        im.sub_rt(rho, dxi);
                        im.output_into(xi, u);
                        for (uc, rc) in u.iter_mut().zip(rho.iter()) {
                            *uc = -*uc + rc;
                        }
                    }
                    _ => u.copy_from_slice(rho),
                }
            }
        }
        // u_i = u_control - Σ_g b_ig v_g, channel by channel.
        for (ch, uc) in u.iter_mut().enumerate() {
            let mut edge_sum = 0.0;
            for (g, b) in self.edge_b.iter().enumerate() {
                edge_sum += b * edge_v[g * q + ch];
            }
            *uc -= edge_sum;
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
        channel_names("d", self.model.q())
    }
    fn signal_names(&self) -> Vec<String> {
        Vec::new()
    }
    fn feedthrough(&self) -> Vec<bool> {
        Vec::new()
    }
    fn outputs(&mut self, _t: f64, x: &[f64], _inputs: &[f64], out: &mut [f64]) {
        if out.len() == 1 {
            out[0] = self.model.output(x);
        } else {
            self.model.output_into(x, out);
        }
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

/// The built-in edge laws: the expressions of the models, with `ϱ_g` read in the same
/// stage (every built-in edge element declares feedthrough from both endpoints).
impl EdgeModel for EdgeLaw {
    fn state_names(&self) -> Vec<String> {
        match self {
            Self::Controller(c) => c.state_names(),
            Self::Dynamic(d) => d.state_names(),
        }
    }
    /// The origin. Never used by a run: a built-in edge's initial state is always in the
    /// topology.
    fn initial_state(&self) -> Vec<f64> {
        vec![0.0; EdgeModel::state_names(self).len()]
    }
    #[inline]
    fn feedthrough(&self) -> bool {
        true
    }
    #[inline]
    fn output(&self, x: &[f64], varrho: f64) -> f64 {
        match self {
            Self::Controller(c) => c.output(x, varrho),
            Self::Dynamic(d) => d.output(x, varrho),
        }
    }
    #[inline]
    fn derivative(&self, _t: f64, x: &[f64], varrho: f64, dx: &mut [f64]) {
        match self {
            Self::Controller(c) => c.derivative(x, varrho, dx),
            Self::Dynamic(d) => d.derivative(x, varrho, dx),
        }
    }
    fn outputs(&self) -> usize {
        match self {
            Self::Controller(c) => c.q.max(1),
            Self::Dynamic(d) => d.q.max(1),
        }
    }
    #[inline]
    fn output_q(&self, x: &[f64], varrho: &[f64], v: &mut [f64]) {
        match self {
            Self::Controller(c) => c.output_q(x, varrho, v),
            Self::Dynamic(d) => d.output_q(x, varrho, v),
        }
    }
    #[inline]
    fn derivative_q(&self, _t: f64, x: &[f64], varrho: &[f64], dx: &mut [f64]) {
        match self {
            Self::Controller(c) => c.derivative_q(x, varrho, dx),
            Self::Dynamic(d) => d.derivative_q(x, varrho, dx),
        }
    }
}

/// An edge process. Inputs `[y_i, y_j]` of its endpoints (i the tail; q values each); it forms
/// `ϱ_g = b_ig y_i + b_jg y_j` (eq. (CouplingAtEdge)) and publishes `v_g`, with direct
/// feedthrough from both inputs when the model declares it (every built-in law does).
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeElement<M = EdgeLaw> {
    pub law: M,
    /// `(b_ig, b_jg)`.
    pub b: (f64, f64),
}

/// `ϱ_g = b_ig y_i + b_jg y_j` (eq. (CouplingAtEdge)) from an edge's inputs `[y_i, y_j]`: the
/// one place every edge element forms it.
#[inline]
pub fn varrho(b: (f64, f64), inputs: &[f64]) -> f64 {
    b.0 * inputs[0] + b.1 * inputs[1]
}

/// `ϱ_g = (b_ig y_i + b_jg y_j) ∈ ℝ^q` (eq. (CouplingAtEdge), `ϱ = (Bᵀ ⊗ I_q) y`) from an
/// edge's inputs `[y_i (q); y_j (q)]`, into `out` (length q).
#[inline]
pub fn varrho_q(b: (f64, f64), inputs: &[f64], out: &mut [f64]) {
    let q = out.len();
    for (c, o) in out.iter_mut().enumerate() {
        *o = b.0 * inputs[c] + b.1 * inputs[q + c];
    }
}

impl<M: EdgeModel> EdgeElement<M> {
    /// An edge element with incidence entries `b = (b_ig, b_jg)`, after checking that the
    /// model's initial state has as many values as it names states.
    pub fn new(law: M, b: (f64, f64)) -> Result<Self, WiringError> {
        let (names, values) = (law.state_names().len(), law.initial_state().len());
        if names != values {
            return Err(WiringError::InitialState {
                what: "edge",
                names,
                values,
            });
        }
        Ok(Self { law, b })
    }

    #[inline]
    fn varrho(&self, inputs: &[f64]) -> f64 {
        varrho(self.b, inputs)
    }
}

impl<M: EdgeModel> Element for EdgeElement<M> {
    fn state_names(&self) -> Vec<String> {
        self.law.state_names()
    }
    fn output_names(&self) -> Vec<String> {
        channel_names("v", self.law.outputs())
    }
    fn signal_names(&self) -> Vec<String> {
        channel_names("varrho", self.law.outputs())
    }
    fn feedthrough(&self) -> Vec<bool> {
        vec![self.law.feedthrough(); 2]
    }
    fn outputs(&mut self, _t: f64, x: &[f64], inputs: &[f64], out: &mut [f64]) {
        let q = out.len();
        if q > 1 {
            scratch!(varrho, q);
            if self.law.feedthrough() {
                varrho_q(self.b, inputs, varrho);
            } else {
                varrho.fill(f64::NAN);
            }
            self.law.output_q(x, varrho, out);
            return;
        }
        let varrho = if self.law.feedthrough() {
            self.varrho(inputs)
        } else {
            f64::NAN
        };
        out[0] = self.law.output(x, varrho);
    }
    fn derivative(
        &mut self,
        t: f64,
        x: &[f64],
        inputs: &[f64],
        dx: &mut [f64],
        signals: &mut [f64],
    ) {
        let q = signals.len();
        if q > 1 {
            varrho_q(self.b, inputs, signals);
            self.law.derivative_q(t, x, signals, dx);
            return;
        }
        let varrho = self.varrho(inputs);
        self.law.derivative(t, x, varrho, dx);
        signals[0] = varrho;
    }
}
