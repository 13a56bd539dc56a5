//! Built-in dynamic-edge families as modules (paper §III-C: `η̇_g = ψ_g(η_g, ϱ_g)`,
//! `v_g = φ_g(η_g, ϱ_g)`, `u_i = -Σ_g b_ig v_g`). Each family is one module that owns its
//! TOML check (defaults, messages), its equations, what the theory knows of it, the words
//! `coordinator check` uses for it and its wire form (the JSON an agent receives).
//!
//! Adding a family is a module here implementing [`Family`] and one line in
//! [`for_each_edge_family!`]: the topology parser, the in-process reference, the built-in edge
//! agents, `check` and the protocol pick it up from that list (the runtime builds its wire enum
//! from the same macro). The families share one table struct (`topology::raw::RawDynamics`, a
//! field per key name) so that a key of another family "does not apply" (pointing at its
//! value) rather than being unknown: a family with keys of its own adds them there.
//! Edge controllers (Theorem 2) and custom edges are not families: they are checked in the
//! topology module.

pub mod equations;
pub mod integrator;
pub mod lag;
pub mod passive;

use crate::models::DynamicEdge;
use crate::plants::WireError;
use crate::topology::TopologyError;
use crate::topology::raw::RawDynamics;
use crate::topology::validate::{Checker, join};
use std::fmt;
use std::ops::Range;

/// The registered families: `Variant = "model name" => type`, or
/// `Variant(binding: Data => Wire) = "model name" => type` for a family whose value carries
/// data (its [`Family::Data`] and [`Family::Wire`], written out because a macro cannot name
/// them per entry); a family without data is a bare variant (`"lag"` on the wire). The one
/// list a new family is added to, at its end (the order of the model list in messages).
/// `$callback` is a macro taking this list ([`EdgeDynamics`] and the runtime's wire enum are
/// both built from it).
#[macro_export]
macro_rules! for_each_edge_family {
    ($callback:ident) => {
        $callback! {
            Integrator = "integrator" => $crate::edges::integrator::Integrator,
            Lag = "lag" => $crate::edges::lag::Lag,
            Equations(equations: Box<$crate::models::EdgeEquations> => $crate::edges::equations::Wire)
                = "equations" => $crate::edges::equations::Equations,
        }
    };
}

/// The data of an entry of [`for_each_edge_family!`] as a family's functions take it: the
/// bound value, or `&()` for a family without data.
#[doc(hidden)]
#[macro_export]
macro_rules! edge_family_data {
    () => {
        &()
    };
    ($data:ident) => {
        $data
    };
}

/// One built-in dynamic-edge family. Its functions take the family's own data and the edge
/// (for `adaptive_delta` and `q`, which every family sees).
pub trait Family {
    /// `model = "…"`.
    const MODEL: &'static str;
    /// The keys its table takes besides `model`, in the order messages list them.
    const KEYS: &'static [&'static str];
    /// What a value of the family carries (`()` for none).
    type Data: Clone + fmt::Debug + PartialEq;
    /// Its wire form, in protocol 1's JSON (`()` for a family without data: a bare name).
    type Wire: serde::Serialize + serde::de::DeserializeOwned + Clone + fmt::Debug + PartialEq;

    /// Validates the table (keys of the other families already refused), filling defaults:
    /// the family's data, the adaptive term's δ_g if any, and the initial state.
    fn check(cx: &Cx<'_>) -> Result<Checked<Self::Data>, TopologyError>;
    /// Names of the state components (columns `edge<g>.<name>`).
    fn state_names(data: &Self::Data, edge: &DynamicEdge) -> Vec<String>;
    fn state_dim(data: &Self::Data, edge: &DynamicEdge) -> usize {
        Self::state_names(data, edge).len()
    }
    /// `v_g` for q = 1.
    fn output(data: &Self::Data, edge: &DynamicEdge, state: &[f64], varrho: f64) -> f64;
    /// `v_g ∈ ℝ^q` into `v`.
    fn output_q(
        data: &Self::Data,
        edge: &DynamicEdge,
        state: &[f64],
        varrho: &[f64],
        v: &mut [f64],
    );
    /// The state derivative for q = 1.
    fn derivative(
        data: &Self::Data,
        edge: &DynamicEdge,
        state: &[f64],
        varrho: f64,
        dstate: &mut [f64],
    );
    /// The state derivative for `ϱ_g ∈ ℝ^q`.
    fn derivative_q(
        data: &Self::Data,
        edge: &DynamicEdge,
        state: &[f64],
        varrho: &[f64],
        dstate: &mut [f64],
    );
    /// Whether the edge is known to be input strictly passive (paper Prop. 1), so that the
    /// theory's verdicts cover it.
    fn passive(data: &Self::Data) -> bool;
    /// How `coordinator check` names it, e.g. `dynamic lag (input strictly passive, …)`.
    fn describe(data: &Self::Data, edge: &DynamicEdge) -> String;
    fn to_wire(data: &Self::Data) -> Self::Wire;
    fn from_wire(wire: Self::Wire) -> Result<Self::Data, WireError>;
}

/// What a family's check returns.
pub struct Checked<D> {
    pub data: D,
    /// δ_g of Cor. 1 / Cor. 2, when the family adds the adaptive term.
    pub adaptive_delta: Option<f64>,
    pub state0: Vec<f64>,
}

/// What a family's check works with: the table, its place in the file, the network's output
/// dimension q and the validator's helpers, so that its messages read as every other's.
pub struct Cx<'a> {
    pub(crate) checker: &'a Checker<'a>,
    pub(crate) raw: &'a RawDynamics,
    /// Dotted path of the dynamics table, e.g. `edge[2].dynamics`.
    pub(crate) prefix: &'a str,
    /// Span of the dynamics table.
    pub(crate) table: Range<usize>,
    /// The edge's number g (1-based).
    pub(crate) id: usize,
    /// The plants' output dimension q.
    pub(crate) q: usize,
}

impl Cx<'_> {
    /// The dotted path of one of the table's keys.
    pub(crate) fn field(&self, key: &str) -> String {
        join(self.prefix, key)
    }
}

macro_rules! define_dynamics {
    ($($variant:ident $(($data:ident: $dty:ty => $wty:ty))? = $name:literal => $ty:ty),* $(,)?) => {
        /// The dynamics of a dynamic edge: one variant per registered family
        /// ([`for_each_edge_family!`]).
        #[derive(Clone, Debug, PartialEq)]
        pub enum EdgeDynamics {
            $($variant $(($dty))?),*
        }

        /// The model names of the registered families, in registration order.
        pub const MODELS: &[&str] = &[$($name),*];

        /// The keys of every family, in registration order, with the family taking each.
        const ALL_KEYS: &[(&str, &[&str])] = &[$(($name, <$ty as Family>::KEYS)),*];

        /// Checks the table of `model` (a registered name) with its family.
        pub(crate) fn check(model: &str, cx: &Cx<'_>) -> Result<(EdgeDynamics, Option<f64>, Vec<f64>), TopologyError> {
            match model {
                $($name => {
                    let c = <$ty as Family>::check(cx)?;
                    Ok((EdgeDynamics::$variant $(({ let $data = c.data; $data }))?, c.adaptive_delta, c.state0))
                })*
                _ => unreachable!("`{model}` was chosen from MODELS"),
            }
        }

        impl EdgeDynamics {
            /// The model name (`model = "…"`).
            pub fn model(&self) -> &'static str {
                match self {
                    $(Self::$variant $(($data))? => { $(let _ = $data;)? $name }),*
                }
            }
            pub(crate) fn state_names(&self, e: &DynamicEdge) -> Vec<String> {
                match self {
                    $(Self::$variant $(($data))? => <$ty as Family>::state_names($crate::edge_family_data!($($data)?), e)),*
                }
            }
            pub(crate) fn state_dim(&self, e: &DynamicEdge) -> usize {
                match self {
                    $(Self::$variant $(($data))? => <$ty as Family>::state_dim($crate::edge_family_data!($($data)?), e)),*
                }
            }
            #[inline]
            pub(crate) fn output(&self, e: &DynamicEdge, state: &[f64], varrho: f64) -> f64 {
                match self {
                    $(Self::$variant $(($data))? => <$ty as Family>::output($crate::edge_family_data!($($data)?), e, state, varrho)),*
                }
            }
            #[inline]
            pub(crate) fn output_q(&self, e: &DynamicEdge, state: &[f64], varrho: &[f64], v: &mut [f64]) {
                match self {
                    $(Self::$variant $(($data))? => <$ty as Family>::output_q($crate::edge_family_data!($($data)?), e, state, varrho, v)),*
                }
            }
            #[inline]
            pub(crate) fn derivative(&self, e: &DynamicEdge, state: &[f64], varrho: f64, dstate: &mut [f64]) {
                match self {
                    $(Self::$variant $(($data))? => <$ty as Family>::derivative($crate::edge_family_data!($($data)?), e, state, varrho, dstate)),*
                }
            }
            #[inline]
            pub(crate) fn derivative_q(&self, e: &DynamicEdge, state: &[f64], varrho: &[f64], dstate: &mut [f64]) {
                match self {
                    $(Self::$variant $(($data))? => <$ty as Family>::derivative_q($crate::edge_family_data!($($data)?), e, state, varrho, dstate)),*
                }
            }
            /// Whether the edge is known to be input strictly passive (paper Prop. 1).
            pub fn passive(&self) -> bool {
                match self {
                    $(Self::$variant $(($data))? => <$ty as Family>::passive($crate::edge_family_data!($($data)?))),*
                }
            }
            pub(crate) fn describe(&self, e: &DynamicEdge) -> String {
                match self {
                    $(Self::$variant $(($data))? => <$ty as Family>::describe($crate::edge_family_data!($($data)?), e)),*
                }
            }
        }
    };
}

for_each_edge_family!(define_dynamics);

/// The first key given in the table that belongs to another family than `model`, with its
/// span, as the topology's check refuses it ("does not apply").
pub(crate) fn foreign_key(model: &str, raw: &RawDynamics) -> Option<(&'static str, Range<usize>)> {
    let own = ALL_KEYS
        .iter()
        .find(|(m, _)| *m == model)
        .map_or(&[][..], |(_, keys)| *keys);
    let given = raw.present();
    ALL_KEYS
        .iter()
        .filter(|(m, _)| *m != model)
        .flat_map(|(_, keys)| keys.iter().copied())
        .filter(|k| !own.contains(k))
        .find_map(|k| {
            given
                .iter()
                .find(|(g, _)| *g == k)
                .map(|(g, s)| (*g, s.clone()))
        })
}

/// The keys family `model` takes, as messages list them: `` `eta0`, `adaptive` ``.
pub(crate) fn keys_of(model: &str) -> String {
    ALL_KEYS
        .iter()
        .find(|(m, _)| *m == model)
        .map_or(&[][..], |(_, keys)| *keys)
        .iter()
        .map(|k| format!("`{k}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use crate::topology::parse;

    /// The message for a two-node topology whose one edge has the dynamics table `dynamics`.
    fn message(dynamics: &str) -> String {
        let text = format!(
            "[simulation]\nh = 0.01\nt_end = 1.0\n[graph]\nnodes = 2\nedges = [{{ from = 1, to = 2 }}]\n[node_defaults]\nplant = {{ model = \"van-der-pol\", x0 = [0.1, 0] }}\n[edge_defaults]\ndynamics = {dynamics}\n"
        );
        parse(&text, "t.toml", None).unwrap_err().to_string()
    }

    #[test]
    fn a_key_of_another_family_does_not_apply_and_names_the_own_keys() {
        let m = message("{ model = \"lag\", eta0 = [0], v = \"eta\" }");
        assert!(
            m.contains("edge_defaults.dynamics.v: `v` does not apply to edge dynamics model `lag` (it takes `eta0`, `adaptive`)"),
            "{m}"
        );
        let m = message(
            "{ model = \"equations\", states = [\"eta\"], f = [\"varrho\"], v = \"eta\", x0 = [0], adaptive = { delta = 1 } }",
        );
        assert!(
            m.contains("edge_defaults.dynamics.adaptive: `adaptive` does not apply to edge dynamics model `equations` (it takes `states`, `f`, `v`, `params`, `x0`)"),
            "{m}"
        );
        let m = message("{ model = \"integrator\" }");
        assert!(m.contains("missing `eta0`"), "{m}");
        let m = message("{ model = \"spring\", eta0 = [0] }");
        assert!(m.contains("`integrator`, `lag`, `equations`"), "{m}");
    }
}
