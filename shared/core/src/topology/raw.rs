//! The raw serde form of a topology file: everything optional and spanned, so that the
//! validator (not serde) decides what is missing and can point at every value it rejects.
//! Model sub-tables whose models are checked here are flat (all parameters of those
//! models) for the same reason; a registered plant family's table is its own struct
//! (`crate::plants`).

use serde::Deserialize;
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use std::fmt;
use toml::Spanned;

pub(crate) type S<T> = Spanned<T>;
pub(crate) type Vector = S<Vec<S<Num>>>;
pub(crate) type Matrix = S<Vec<S<Vec<S<Num>>>>>;

/// A TOML integer or float, as f64 (so `h = 1` works).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Num(pub f64);

impl<'de> Deserialize<'de> for Num {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Num;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number")
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Num, E> {
                Ok(Num(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Num, E> {
                Ok(Num(v as f64))
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Num, E> {
                Ok(Num(v))
            }
            fn visit_i128<E: de::Error>(self, v: i128) -> Result<Num, E> {
                Err(out_of_range(
                    v,
                    ", or a float such as 1e20 for a larger number",
                ))
            }
            fn visit_u128<E: de::Error>(self, v: u128) -> Result<Num, E> {
                Err(out_of_range(
                    v,
                    ", or a float such as 1e20 for a larger number",
                ))
            }
        }
        d.deserialize_any(V)
    }
}

/// A vector (`[1, 2]`) or a matrix (`[[1, 0], [0, 1]]`), for keys whose vector form is the
/// q = 1 case of a matrix (Lur'e `b`, `c`, exosystem `r`).
pub(crate) type VecOrMat = S<Vec<S<NumOrRow>>>;

/// One entry of a [`VecOrMat`]: a number, or a row of numbers.
#[derive(Clone, Debug)]
pub(crate) enum NumOrRow {
    Num(Num),
    Row(Vec<S<Num>>),
}

impl<'de> Deserialize<'de> for NumOrRow {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = NumOrRow;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number")
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<NumOrRow, E> {
                Ok(NumOrRow::Num(Num(v as f64)))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<NumOrRow, E> {
                Ok(NumOrRow::Num(Num(v as f64)))
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<NumOrRow, E> {
                Ok(NumOrRow::Num(Num(v)))
            }
            fn visit_i128<E: de::Error>(self, v: i128) -> Result<NumOrRow, E> {
                Err(out_of_range(
                    v,
                    ", or a float such as 1e20 for a larger number",
                ))
            }
            fn visit_u128<E: de::Error>(self, v: u128) -> Result<NumOrRow, E> {
                Err(out_of_range(
                    v,
                    ", or a float such as 1e20 for a larger number",
                ))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<NumOrRow, A::Error> {
                let mut row = Vec::new();
                while let Some(x) = seq.next_element::<S<Num>>()? {
                    row.push(x);
                }
                Ok(NumOrRow::Row(row))
            }
        }
        d.deserialize_any(V)
    }
}

/// A TOML integer (floats are rejected: a count of `1.5` is a mistake).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Int(pub i64);

impl<'de> Deserialize<'de> for Int {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Int;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an integer")
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Int, E> {
                Ok(Int(v))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Int, E> {
                i64::try_from(v).map(Int).map_err(|_| out_of_range(v, ""))
            }
            fn visit_i128<E: de::Error>(self, v: i128) -> Result<Int, E> {
                Err(out_of_range(v, ""))
            }
            fn visit_u128<E: de::Error>(self, v: u128) -> Result<Int, E> {
                Err(out_of_range(v, ""))
            }
        }
        d.deserialize_any(V)
    }
}

/// A TOML integer outside the 64-bit range (TOML integers are 64-bit; the toml crate hands
/// larger ones over as i128). `or` extends the "expected" part.
fn out_of_range<E: de::Error>(v: impl fmt::Display, or: &str) -> E {
    E::custom(format!(
        "expected an integer between {} and {}{or}, found {v}",
        i64::MIN,
        i64::MAX
    ))
}

/// A variable name (q = 1) or an array of q names, one per output channel (FMU plants'
/// `input`, `output`, `disturbance`).
#[derive(Debug)]
pub(crate) enum RawNames {
    One(String),
    Many(Vec<S<String>>),
}

impl<'de> Deserialize<'de> for RawNames {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawNames;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a string or an array of strings")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<RawNames, E> {
                Ok(RawNames::One(v.to_string()))
            }
            fn visit_string<E: de::Error>(self, v: String) -> Result<RawNames, E> {
                Ok(RawNames::One(v))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RawNames, A::Error> {
                let mut out = Vec::new();
                while let Some(v) = seq.next_element::<S<String>>()? {
                    out.push(v);
                }
                Ok(RawNames::Many(out))
            }
        }
        d.deserialize_any(V)
    }
}

/// An initial state: explicit numbers, or `{ uniform = [lo, hi] }` drawn from the seed.
#[derive(Debug)]
pub(crate) enum RawInit {
    Explicit(Vec<S<Num>>),
    Uniform(Vector),
    /// `{}`: the validator says what is missing.
    Empty,
}

impl<'de> Deserialize<'de> for RawInit {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawInit;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an array of numbers or a table `{ uniform = [lo, hi] }`")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RawInit, A::Error> {
                let mut out = Vec::new();
                while let Some(v) = seq.next_element::<S<Num>>()? {
                    out.push(v);
                }
                Ok(RawInit::Explicit(out))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<RawInit, A::Error> {
                let mut uniform = None;
                while let Some(key) = map.next_key::<String>()? {
                    if key != "uniform" {
                        return Err(de::Error::unknown_field(&key, &["uniform"]));
                    }
                    if uniform.is_some() {
                        return Err(de::Error::duplicate_field("uniform"));
                    }
                    uniform = Some(map.next_value::<Vector>()?);
                }
                Ok(uniform.map_or(RawInit::Empty, RawInit::Uniform))
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTopology {
    pub name: Option<S<String>>,
    pub description: Option<S<String>>,
    pub simulation: Option<S<RawSimulation>>,
    pub graph: Option<S<RawGraph>>,
    pub node_defaults: Option<S<RawNodeParts>>,
    pub node: Option<Vec<S<RawNode>>>,
    pub edge_defaults: Option<S<RawEdgeParts>>,
    pub edge: Option<Vec<S<RawEdge>>>,
    /// `[[event]]`: scheduled changes during the run (events.rs).
    pub event: Option<Vec<S<RawEvent>>>,
    pub hosts: Option<S<std::collections::BTreeMap<String, S<RawHost>>>>,
    /// `[[block]]` and `[[connection]]`: blocks wired to each other and to the network
    /// (topology/blocks.rs).
    pub block: Option<Vec<S<RawBlock>>>,
    pub connection: Option<Vec<S<RawConnection>>>,
}

/// One `[[event]]` entry (validated in events.rs).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawEvent {
    pub t: Option<S<Num>>,
    pub action: Option<S<String>>,
    pub edge: Option<S<Int>>,
    pub key: Option<S<String>>,
    pub value: Option<S<Num>>,
    pub participant: Option<S<String>>,
    pub state: Option<S<String>>,
    pub add: Option<S<Num>>,
}

/// One entry of `[hosts]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawHost {
    pub connect: Option<S<String>>,
    pub key_file: Option<S<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSimulation {
    pub h: Option<S<Num>>,
    pub t_end: Option<S<Num>>,
    pub record_every: Option<S<Int>>,
    pub seed: Option<S<Int>>,
    pub output_dir: Option<S<String>>,
    pub stage_timeout_s: Option<S<Num>>,
    pub method: Option<S<String>>,
    /// The step-size control of an adaptive method (cosync_core::step_control).
    pub rtol: Option<S<Num>>,
    pub atol: Option<S<Num>>,
    pub h_max: Option<S<Num>>,
    pub h_min: Option<S<Num>>,
    /// Rows between an adaptive method's step ends from its continuous extension.
    pub dense_output: Option<S<bool>>,
    /// The rows' interval as a time (a multiple of `h`), instead of `record_every`.
    pub record_dt: Option<S<Num>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawGraph {
    pub nodes: Option<S<Int>>,
    pub edges: Option<S<Vec<S<RawEdgeDef>>>>,
    pub incidence: Option<Matrix>,
    pub incidence_scale: Option<S<Num>>,
    /// A generated graph instead of `edges`/`incidence` (graph_check.rs), with its
    /// parameters, edge weight and seed.
    pub generator: Option<S<String>>,
    pub p: Option<S<Num>>,
    pub k: Option<S<Int>>,
    pub m: Option<S<Int>>,
    pub rows: Option<S<Int>>,
    pub cols: Option<S<Int>>,
    pub weight: Option<S<RawWeight>>,
    pub seed: Option<S<Int>>,
}

/// A generated graph's edge weight: one number, or `{ uniform = [lo, hi] }` drawn per edge.
#[derive(Debug)]
pub(crate) enum RawWeight {
    Num(Num),
    Uniform(Vector),
    /// `{}`: the validator says what is missing.
    Empty,
}

impl<'de> Deserialize<'de> for RawWeight {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawWeight;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number or a table `{ uniform = [lo, hi] }`")
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<RawWeight, E> {
                Ok(RawWeight::Num(Num(v as f64)))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<RawWeight, E> {
                Ok(RawWeight::Num(Num(v as f64)))
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<RawWeight, E> {
                Ok(RawWeight::Num(Num(v)))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<RawWeight, A::Error> {
                let mut uniform = None;
                while let Some(key) = map.next_key::<String>()? {
                    if key != "uniform" {
                        return Err(de::Error::unknown_field(&key, &["uniform"]));
                    }
                    if uniform.is_some() {
                        return Err(de::Error::duplicate_field("uniform"));
                    }
                    uniform = Some(map.next_value::<Vector>()?);
                }
                Ok(uniform.map_or(RawWeight::Empty, RawWeight::Uniform))
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawEdgeDef {
    pub from: Option<S<Int>>,
    pub to: Option<S<Int>>,
    pub weight: Option<S<Num>>,
}

/// `[node_defaults]`, and the parts of a `[[node]]` entry.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawNodeParts {
    pub host: Option<S<String>>,
    pub plant: Option<S<RawPlant>>,
    pub exosystem: Option<S<RawExosystem>>,
    pub controller: Option<S<RawNodeController>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawNode {
    pub host: Option<S<String>>,
    pub id: Option<S<Int>>,
    pub plant: Option<S<RawPlant>>,
    pub exosystem: Option<S<RawExosystem>>,
    pub controller: Option<S<RawNodeController>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawEdgeParts {
    pub host: Option<S<String>>,
    pub controller: Option<S<RawEdgeController>>,
    pub dynamics: Option<S<RawDynamics>>,
    pub custom: Option<S<RawCustom>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawEdge {
    pub host: Option<S<String>>,
    pub id: Option<S<Int>>,
    pub controller: Option<S<RawEdgeController>>,
    pub dynamics: Option<S<RawDynamics>>,
    pub custom: Option<S<RawCustom>>,
}

/// Present optional parameters of a flat model table, as `(name, value span)`.
pub(crate) type Present = Vec<(&'static str, std::ops::Range<usize>)>;

/// Lists the `Some` fields among the given ones (for "does not apply" checks).
macro_rules! present {
    ($self:ident: $($field:ident),* $(,)?) => {{
        let mut out: Present = Vec::new();
        $(if let Some(v) = &$self.$field { out.push((stringify!($field), v.span())); })*
        out
    }};
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPlant {
    pub model: Option<S<String>>,
    pub command: Option<S<String>>,
    pub args: Option<S<Vec<S<String>>>>,
    pub working_dir: Option<S<String>>,
    pub params: Option<S<toml::Value>>,
    pub feedthrough: Option<S<bool>>,
    pub sigma: Option<S<Num>>,
    pub x0: Option<S<RawInit>>,
    // `model = "fmu"` (topology/fmu.rs).
    pub path: Option<S<String>>,
    pub input: Option<S<RawNames>>,
    pub output: Option<S<RawNames>>,
    pub disturbance: Option<S<RawNames>>,
    pub parameters: Option<S<toml::Value>>,
    pub events: Option<S<String>>,
    /// A custom plant's output dimension q.
    pub outputs: Option<S<Int>>,
    /// A registered family's own TOML form (`crate::plants`): its table holds only `model`
    /// when serde reads this struct, and the family's struct is read from the document in a
    /// second pass (topology/families.rs).
    #[serde(skip)]
    pub family: Option<crate::plants::RawFamily>,
    /// Keys of other plant models written in this table, set aside before serde reads it
    /// (topology/families.rs), so that the model's check names them as not applying.
    #[serde(skip)]
    pub foreign: Present,
}

impl RawPlant {
    pub(crate) fn present(&self) -> Present {
        let mut out = present!(self: command, args, working_dir, params, feedthrough, sigma, x0,
            path, input, output, disturbance, parameters, events, outputs);
        out.extend(self.foreign.iter().cloned());
        out
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawExosystem {
    pub model: Option<S<String>>,
    pub omega: Option<S<Num>>,
    pub s: Option<Matrix>,
    pub r: Option<VecOrMat>,
    pub w0: Option<S<RawInit>>,
    /// Which output channel (1-based) a `constant` or `harmonic` exosystem disturbs (q > 1).
    pub channel: Option<S<Int>>,
}

impl RawExosystem {
    pub(crate) fn present(&self) -> Present {
        present!(self: omega, s, r, w0, channel)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawNodeController {
    pub mode: Option<S<String>>,
    pub gamma: Option<S<Num>>,
    pub gain: Option<S<Num>>,
    pub internal_model: Option<S<bool>>,
    pub xi0: Option<S<RawInit>>,
    pub k0: Option<S<Num>>,
}

impl RawNodeController {
    pub(crate) fn present(&self) -> Present {
        present!(self: gamma, gain, internal_model, xi0, k0)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawEdgeController {
    pub mode: Option<S<String>>,
    pub delta: Option<S<Num>>,
    pub gain: Option<S<Num>>,
    pub zeta0: Option<S<RawInit>>,
    pub kappa0: Option<S<Num>>,
}

impl RawEdgeController {
    pub(crate) fn present(&self) -> Present {
        present!(self: delta, gain, zeta0, kappa0)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
/// A dynamic edge's table: the keys of every family of `crate::edges` (the families share
/// it so that a key of another family does not apply rather than being unknown).
pub(crate) struct RawDynamics {
    pub model: Option<S<String>>,
    pub eta0: Option<S<RawInit>>,
    pub adaptive: Option<S<RawAdaptive>>,
    /// `model = "equations"` only: its states, `η̇`, `v`, parameters and initial state.
    pub states: Option<S<Vec<S<String>>>>,
    pub f: Option<S<Vec<S<String>>>>,
    pub v: Option<S<RawNames>>,
    pub params: Option<S<std::collections::BTreeMap<String, S<Num>>>>,
    pub x0: Option<S<RawInit>>,
}

impl RawDynamics {
    /// The keys given besides `model` (every family's keys are fields here).
    pub(crate) fn present(&self) -> Present {
        present!(self: eta0, adaptive, states, f, v, params, x0)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawAdaptive {
    pub delta: Option<S<Num>>,
    pub kappa0: Option<S<Num>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawCustom {
    pub command: Option<S<String>>,
    pub args: Option<S<Vec<S<String>>>>,
    pub working_dir: Option<S<String>>,
    pub params: Option<S<toml::Value>>,
    pub feedthrough: Option<S<bool>>,
    pub x0: Option<S<RawInit>>,
}

/// One `[[block]]` entry: the keys of every block kind (topology/blocks.rs checks which
/// apply to the entry's `kind`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawBlock {
    pub name: Option<S<String>>,
    pub kind: Option<S<String>>,
    pub k: Option<S<Num>>,
    pub weights: Option<Vector>,
    pub lo: Option<S<Num>>,
    pub hi: Option<S<Num>>,
    pub tau: Option<S<Num>>,
    pub steps: Option<S<Int>>,
    pub initial: Option<S<Num>>,
    pub at: Option<S<Num>>,
    pub before: Option<S<Num>>,
    pub after: Option<S<Num>>,
    pub amplitude: Option<S<Num>>,
    pub omega: Option<S<Num>>,
    pub phase: Option<S<Num>>,
    pub offset: Option<S<Num>>,
    pub t: Option<Vector>,
    pub y: Option<Vector>,
    pub x0: Option<Vector>,
    /// `kind = "fmu"` (topology/fmu_block.rs).
    pub path: Option<S<String>>,
    pub inputs: Option<S<Vec<S<String>>>>,
    pub outputs: Option<S<Vec<S<String>>>>,
    pub parameters: Option<S<toml::Value>>,
}

impl RawBlock {
    pub(crate) fn present(&self) -> Present {
        present!(self: k, weights, lo, hi, tau, steps, initial, at, before, after, amplitude,
            omega, phase, offset, t, y, x0, path, inputs, outputs, parameters)
    }
}

/// One `[[connection]]`: `from = "a.y"`, `to = "b.u"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawConnection {
    pub from: Option<S<String>>,
    pub to: Option<S<String>>,
}
