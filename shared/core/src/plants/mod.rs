//! Built-in plant families as modules. Each family is one module that owns everything about
//! it: its TOML form (a serde struct with spans), its defaults and checks, its equations, what
//! the theory knows of it (σ, a Lur'e form and storage matrix, or a σ the user states), the
//! words `coordinator check` uses for it, and its wire form (the JSON an agent receives).
//!
//! Adding a family is a module here implementing [`Family`] and one line in
//! [`for_each_plant_family!`]: the topology parser, the in-process reference, the built-in
//! agents, `check` and the protocol pick it up from that list (the runtime builds its wire enum
//! from the same macro), with no match to extend anywhere else. Every built-in plant is such
//! a family: the paper's Van der Pol, Chua and Lur'e plants as much as FitzHugh–Nagumo and
//! equation plants. Plants run by an agent of the user's (`custom`, `fmu`) are not: their
//! tables are checked in the topology module.

pub mod chua;
pub mod equations;
pub mod expr;
pub mod fitzhugh_nagumo;
pub mod lure;
pub mod phi;
pub mod van_der_pol;

use crate::models::Nonlinearity;
use crate::topology::TopologyError;
use crate::topology::draw::STREAM_PLANT;
use crate::topology::raw::{Num, RawInit, S};
use crate::topology::validate::{Checker, Want, join};
use std::fmt;
use std::ops::Range;

/// The registered families: `Variant = "model name" => type`. The one list a new family is
/// added to (at its end: the order is that of the model list in messages). `$callback` is a
/// macro taking this list (the core's [`Builtin`] enum and the runtime's wire enum are both
/// built from it).
#[macro_export]
macro_rules! for_each_plant_family {
    ($callback:ident) => {
        $callback! {
            VanDerPol = "van-der-pol" => $crate::plants::van_der_pol::VanDerPol,
            Chua = "chua" => $crate::plants::chua::Chua,
            Lure = "lure" => $crate::plants::lure::Lure,
            FitzHughNagumo = "fitzhugh-nagumo" => $crate::plants::fitzhugh_nagumo::FitzHughNagumo,
            Equations = "equations" => $crate::plants::equations::Equations,
        }
    };
}

/// How many of the registered families, from the first, are the paper's models: messages
/// list the plant models as these, then the agent-run `custom` and `fmu`, then the families
/// registered later, so that the list only ever grows at its end.
pub const PAPER_FAMILIES: usize = 3;

/// The Lur'e form `(A, B, C, φ)` of paper eq. (LureSystem), row-major, as
/// [`crate::models::Plant::lure_form`] returns it.
pub type LureForm = (Vec<f64>, Vec<f64>, Vec<f64>, Nonlinearity);

/// What the theory knows about a family's incremental passivity (paper eq. (Dissipation)).
#[derive(Clone, Debug, PartialEq)]
pub enum Passivity {
    /// A Lur'e system: σ follows from φ (`max(0, −min φ')`, proof of paper Prop. 5) and the
    /// storage matrix P (if known) is checked against `AᵀP + PA ≤ 0`, `PB = Cᵀ`.
    Lure {
        form: LureForm,
        storage: Option<Vec<f64>>,
    },
    /// σ as the topology states it (not verified), or unknown.
    Stated(Option<f64>),
}

/// Why a family's wire form was refused by an agent.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    #[error("{field}: expected {expected} entries, found {found}")]
    Length {
        field: &'static str,
        expected: usize,
        found: usize,
    },
    /// A vector or matrix of numbers whose length does not fit the dimensions it implies.
    #[error("{field}: expected {expected} numbers, found {found}")]
    Numbers {
        field: &'static str,
        expected: usize,
        found: usize,
    },
    #[error("{field}[{index}]: {source}")]
    Expression {
        field: &'static str,
        index: usize,
        source: expr::ExprError,
    },
}

/// One built-in plant family.
pub trait Family: Clone + fmt::Debug + PartialEq + Sized {
    /// The keys its TOML table takes besides `model`, in the order messages list them (the
    /// fields of [`Family::Raw`]).
    const KEYS: &'static [&'static str];
    /// Whether the family shares its key names with the other families that do and with the
    /// agent-run models (`custom`, `fmu`), as the paper's models do: their tables then name
    /// each other's keys (`nu` in a `chua` table) as parameters that do not apply, pointing
    /// at the value, rather than as unknown keys (the parser sets those keys aside before
    /// reading [`Family::Raw`]).
    const SHARES_KEYS: bool = false;
    /// The TOML form: a serde struct of spanned optional fields with
    /// `#[serde(deny_unknown_fields)]` (an unknown key is then reported with [`Family::KEYS`]).
    type Raw: serde::de::DeserializeOwned + fmt::Debug;
    /// The wire form, in protocol 1's JSON beside `"model"`.
    type Wire: serde::Serialize + serde::de::DeserializeOwned + Clone + fmt::Debug + PartialEq;

    /// Validates the TOML form, filling defaults: the plant and its initial state.
    fn check(raw: &Self::Raw, cx: &Cx<'_>) -> Result<(Self, Vec<f64>), TopologyError>;
    /// Names of the state components (columns `node<i>.<name>`).
    fn state_names(&self) -> Vec<String>;
    /// The state dimension n.
    fn state_dim(&self) -> usize {
        self.state_names().len()
    }
    /// The output dimension q.
    fn outputs(&self) -> usize {
        1
    }
    /// `y = h(x)` into `y` (length q).
    fn output_q(&self, x: &[f64], y: &mut [f64]);
    /// `ẋ = f(t, x, u, d)` into `dx`, `u` and `d` of length q.
    fn derivative_q(&self, t: f64, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]);
    fn passivity(&self) -> Passivity;
    /// σ when the theory knows or the topology states it: by default from
    /// [`Family::passivity`].
    fn sigma(&self) -> Option<f64> {
        match self.passivity() {
            Passivity::Lure { form, .. } => Some(form.3.sigma()),
            Passivity::Stated(s) => s,
        }
    }
    /// How `coordinator check` names it, e.g. `fitzhugh-nagumo (a = 0.7, …)`.
    fn describe(&self) -> String;
    fn to_wire(&self) -> Self::Wire;
    fn from_wire(wire: Self::Wire) -> Result<Self, WireError>;
}

macro_rules! define_builtin {
    ($($variant:ident = $name:literal => $ty:ty),* $(,)?) => {
        /// A plant of a registered family ([`for_each_plant_family!`]).
        #[derive(Clone, Debug, PartialEq)]
        pub enum Builtin {
            $($variant($ty)),*
        }

        /// The model names of the registered families, in registration order.
        pub const MODELS: &[&str] = &[$($name),*];

        /// The keys of the family `model` (a registered name), if it shares them
        /// ([`Family::SHARES_KEYS`]).
        pub(crate) fn shared_keys_of(model: &str) -> Option<&'static [&'static str]> {
            match model {
                $($name if <$ty as Family>::SHARES_KEYS => Some(<$ty as Family>::KEYS),)*
                _ => None,
            }
        }

        /// `key` as a key of a family that shares its keys, if it is one.
        pub(crate) fn shared_key(key: &str) -> Option<&'static str> {
            [$(<$ty as Family>::SHARES_KEYS.then_some(<$ty as Family>::KEYS)),*]
                .into_iter()
                .flatten()
                .flat_map(|keys| keys.iter().copied())
                .find(|k| *k == key)
        }

        /// A family's TOML form, read by the parser's second pass.
        #[derive(Debug)]
        pub(crate) enum RawFamily {
            $($variant(Box<<$ty as Family>::Raw>)),*
        }

        impl RawFamily {
            /// Deserializes the plant table of `model` (a registered name) from the document.
            pub(crate) fn read(
                model: &str,
                table: toml::Spanned<toml::de::DeTable<'_>>,
            ) -> Option<Result<Self, toml::de::Error>> {
                use serde::Deserialize;
                match model {
                    $($name => Some(
                        <$ty as Family>::Raw::deserialize(toml::de::Deserializer::from(table))
                            .map(|r| Self::$variant(Box::new(r))),
                    ),)*
                    _ => None,
                }
            }

            pub(crate) fn keys(&self) -> &'static [&'static str] {
                match self {
                    $(Self::$variant(_) => <$ty as Family>::KEYS),*
                }
            }

            pub(crate) fn check(&self, cx: &Cx<'_>) -> Result<(Builtin, Vec<f64>), TopologyError> {
                match self {
                    $(Self::$variant(raw) => {
                        let (p, x0) = <$ty as Family>::check(raw, cx)?;
                        Ok((Builtin::$variant(p), x0))
                    }),*
                }
            }
        }

        impl Builtin {
            /// The model name (`model = "…"`).
            pub fn model(&self) -> &'static str {
                match self {
                    $(Self::$variant(_) => $name),*
                }
            }
            pub fn state_names(&self) -> Vec<String> {
                match self {
                    $(Self::$variant(p) => p.state_names()),*
                }
            }
            pub fn state_dim(&self) -> usize {
                match self {
                    $(Self::$variant(p) => p.state_dim()),*
                }
            }
            /// σ when the theory knows or the topology states it.
            pub fn sigma(&self) -> Option<f64> {
                match self {
                    $(Self::$variant(p) => p.sigma()),*
                }
            }
            #[inline]
            pub fn outputs(&self) -> usize {
                match self {
                    $(Self::$variant(p) => p.outputs()),*
                }
            }
            // Always inlined, the two below: a participant calls them every stage, and as a
            // call of its own the dispatch over every family costs more than the model it
            // reaches (a Van der Pol output: 26 instructions for one copy). Inlining moves
            // code, never an operation: the numbers are the same.
            #[inline(always)]
            pub fn output_q(&self, x: &[f64], y: &mut [f64]) {
                match self {
                    $(Self::$variant(p) => p.output_q(x, y)),*
                }
            }
            #[inline(always)]
            pub fn derivative_q(&self, t: f64, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]) {
                match self {
                    $(Self::$variant(p) => p.derivative_q(t, x, u, d, dx)),*
                }
            }
            pub fn passivity(&self) -> Passivity {
                match self {
                    $(Self::$variant(p) => p.passivity()),*
                }
            }
            pub fn describe(&self) -> String {
                match self {
                    $(Self::$variant(p) => p.describe()),*
                }
            }
        }
    };
}

for_each_plant_family!(define_builtin);

/// A parameter as `coordinator check` writes it: up to six decimals, trailing zeros
/// dropped; tiny values in e-notation.
pub fn short_number(x: f64) -> String {
    if x.is_infinite() {
        return if x > 0.0 { "∞".into() } else { "-∞".into() };
    }
    if x == 0.0 {
        return "0".into();
    }
    if x.abs() < 1e-4 {
        return format!("{x:.1e}");
    }
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

/// What a family's check works with: the table's place in the file and the validator's
/// number, initial-state and error helpers, so that its messages read as every other's.
pub struct Cx<'a> {
    pub(crate) checker: &'a Checker<'a>,
    /// Dotted path of the plant table, e.g. `node[2].plant`.
    pub(crate) prefix: &'a str,
    /// Span of the plant table.
    pub(crate) table: Range<usize>,
    pub(crate) node: usize,
    pub(crate) model: &'a str,
}

/// How a number is constrained (the validator's wording).
#[derive(Clone, Copy)]
pub enum Bound {
    Finite,
    Positive,
    NonNegative,
}

impl Bound {
    fn want(self) -> Want {
        match self {
            Bound::Finite => Want::Finite,
            Bound::Positive => Want::Positive,
            Bound::NonNegative => Want::NonNegative,
        }
    }
}

impl Cx<'_> {
    /// The dotted path of one of the table's keys.
    pub(crate) fn field(&self, key: &str) -> String {
        join(self.prefix, key)
    }

    /// An optional number with its default.
    pub(crate) fn number(
        &self,
        v: &Option<S<Num>>,
        key: &str,
        bound: Bound,
        default: f64,
    ) -> Result<f64, TopologyError> {
        self.checker
            .opt_num(v, &self.field(key), bound.want(), default)
    }

    /// An error at `span` about `field` (a dotted path).
    pub(crate) fn error(
        &self,
        span: &Range<usize>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> TopologyError {
        self.checker.err(span, field, message)
    }

    /// `missing `key`: expected …`, at the table.
    pub(crate) fn missing(&self, key: &str, expected: &str) -> TopologyError {
        self.checker
            .missing(&self.table, self.field(key), key, expected)
    }

    /// The initial state `x0` of an `n`-state plant: explicit numbers or drawn from the seed.
    pub(crate) fn x0(&self, v: &Option<S<RawInit>>, n: usize) -> Result<Vec<f64>, TopologyError> {
        let Some(x0) = v else {
            return Err(self.missing(
                "x0",
                &format!("the initial state, {n} numbers or `{{ uniform = [lo, hi] }}`"),
            ));
        };
        self.checker.init(
            x0,
            &self.field("x0"),
            n,
            &format!("the state dimension of plant model `{}`", self.model),
            STREAM_PLANT,
            self.node,
        )
    }

    /// The span of byte `offset` inside the TOML string value at `span`: its own character
    /// when the string is written without escapes on one line, else the string's start.
    pub(crate) fn inside(&self, span: &Range<usize>, value: &str, offset: usize) -> Range<usize> {
        let source = self.checker.ix.source();
        let quoted = source.get(span.clone()).unwrap_or("");
        let body = quoted
            .strip_prefix(['"', '\''])
            .and_then(|s| s.strip_suffix(['"', '\'']));
        if body == Some(value) {
            let at = span.start + 1 + offset.min(value.len());
            at..at + 1
        } else {
            span.clone()
        }
    }
}
