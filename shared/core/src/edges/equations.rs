//! `dynamics = { model = "equations", states, f, v, params, x0 }`: an edge written as its
//! equations (`crate::models::edge_equations`). Its check gives every error the position of
//! the expression, and of the character inside it, that caused it; its wire form is the text
//! of its expressions, parsed again by the agent into the same trees. Whether such an edge is
//! input strictly passive is not derived from arbitrary equations.

use super::{Checked, Cx, Family};
use crate::models::edge_equations::{EdgePart, name_problem};
use crate::models::{DynamicEdge, EdgeEquations};
use crate::plants::WireError;
use crate::plants::equations::derivatives;
use crate::topology::TopologyError;
use crate::topology::draw::STREAM_EDGE;
use crate::topology::raw::RawNames;
use crate::topology::validate::Want;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::ops::Range;

pub struct Equations;

/// The wire form: the text of its expressions and its parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Wire {
    pub states: Vec<String>,
    pub f: Vec<String>,
    pub v: Vec<String>,
    pub params: BTreeMap<String, f64>,
}

impl Family for Equations {
    const MODEL: &'static str = "equations";
    const KEYS: &'static [&'static str] = &["states", "f", "v", "params", "x0"];
    type Data = Box<EdgeEquations>;
    type Wire = Wire;

    /// Names, the expressions parsed once with the position of any error, and `x0`.
    fn check(ecx: &Cx<'_>) -> Result<Checked<Self::Data>, TopologyError> {
        let (d, table, q) = (ecx.raw, &ecx.table, ecx.q);
        let cx = crate::plants::Cx {
            checker: ecx.checker,
            prefix: ecx.prefix,
            table: table.clone(),
            node: ecx.id,
            model: "equations",
        };
        let Some(states_raw) = &d.states else {
            return Err(cx.missing("states", "the edge's state names, e.g. `[\"eta\"]`"));
        };
        if states_raw.get_ref().is_empty() {
            return Err(cx.error(
                &states_raw.span(),
                cx.field("states"),
                "expected at least one state name, found none",
            ));
        }
        let v_items: Vec<(String, Range<usize>)> = match &d.v {
            None => {
                return Err(cx.missing(
                    "v",
                    "the edge's output v_g, an expression of the states and `varrho` such as `\"eta + varrho\"`",
                ));
            }
            Some(v) => match v.get_ref() {
                RawNames::One(s) => vec![(s.clone(), v.span())],
                RawNames::Many(items) => items
                    .iter()
                    .map(|s| (s.get_ref().clone(), s.span()))
                    .collect(),
            },
        };
        if v_items.len() != q {
            return Err(cx.error(
                &d.v.as_ref().map_or(table.clone(), |v| v.span()),
                cx.field("v"),
                format!(
                    "expected {q} output expression{} (the plants' output dimension q = {q}), found {}",
                    if q == 1 { "" } else { "s" },
                    v_items.len()
                ),
            ));
        }
        let mut params = BTreeMap::new();
        if let Some(p) = &d.params {
            for (name, v) in p.get_ref() {
                let field = format!("{}.{name}", cx.field("params"));
                if let Some(why) = name_problem(name) {
                    return Err(cx.error(&v.span(), field, why));
                }
                params.insert(
                    name.clone(),
                    ecx.checker
                        .opt_num(&Some(v.clone()), &field, Want::Finite, 0.0)?,
                );
            }
        }
        let mut states = Vec::new();
        for (k, s) in states_raw.get_ref().iter().enumerate() {
            let field = format!("{}[{}]", cx.field("states"), k + 1);
            let name = s.get_ref();
            if let Some(why) = name_problem(name) {
                return Err(cx.error(&s.span(), field, why));
            }
            if states.contains(name) || params.contains_key(name) {
                return Err(cx.error(
                    &s.span(),
                    field,
                    format!("`{name}` is named twice among the states and parameters (expected distinct names)"),
                ));
            }
            states.push(name.clone());
        }
        let n = states.len();
        let f_items = derivatives(&cx, &d.f, &states)?;
        let one_v = matches!(d.v.as_ref().map(|v| v.get_ref()), Some(RawNames::One(_)));
        let eq = EdgeEquations::build(
            states,
            f_items.iter().map(|(t, _)| t.clone()).collect(),
            v_items.iter().map(|(t, _)| t.clone()).collect(),
            params,
        )
        .map_err(|(part, e)| {
            let (field, (text, span)) = match part {
                EdgePart::F(k) => (format!("{}[{}]", cx.field("f"), k + 1), &f_items[k]),
                EdgePart::V(k) if one_v => (cx.field("v"), &v_items[k]),
                EdgePart::V(k) => (format!("{}[{}]", cx.field("v"), k + 1), &v_items[k]),
            };
            cx.error(&cx.inside(span, text, e.offset), field, e.to_string())
        })?;
        let Some(x0) = &d.x0 else {
            return Err(cx.missing(
                "x0",
                &format!("the initial state, {n} numbers or `{{ uniform = [lo, hi] }}`"),
            ));
        };
        let state0 = ecx.checker.init(
            x0,
            &ecx.field("x0"),
            n,
            "the number of the edge's `states`",
            STREAM_EDGE,
            ecx.id,
        )?;
        Ok(Checked {
            data: Box::new(eq),
            adaptive_delta: None,
            state0,
        })
    }

    fn state_names(e: &Self::Data, _: &DynamicEdge) -> Vec<String> {
        e.states.clone()
    }
    fn state_dim(e: &Self::Data, _: &DynamicEdge) -> usize {
        e.states.len()
    }
    #[inline]
    fn output(e: &Self::Data, _: &DynamicEdge, state: &[f64], varrho: f64) -> f64 {
        let mut v = [0.0];
        e.output_q(state, &[varrho], &mut v);
        v[0]
    }
    #[inline]
    fn output_q(e: &Self::Data, _: &DynamicEdge, state: &[f64], varrho: &[f64], v: &mut [f64]) {
        e.output_q(state, varrho, v);
    }
    #[inline]
    fn derivative(e: &Self::Data, _: &DynamicEdge, state: &[f64], varrho: f64, dstate: &mut [f64]) {
        e.derivative_q(state, &[varrho], dstate);
    }
    #[inline]
    fn derivative_q(
        e: &Self::Data,
        _: &DynamicEdge,
        state: &[f64],
        varrho: &[f64],
        dstate: &mut [f64],
    ) {
        e.derivative_q(state, varrho, dstate);
    }
    fn passive(_: &Self::Data) -> bool {
        false
    }
    fn describe(e: &Self::Data, _: &DynamicEdge) -> String {
        format!("dynamic {}", e.describe())
    }
    fn to_wire(e: &Self::Data) -> Wire {
        Wire {
            states: e.states.clone(),
            f: e.f_text.clone(),
            v: e.v_text.clone(),
            params: e.params.clone(),
        }
    }
    fn from_wire(w: Wire) -> Result<Self::Data, WireError> {
        if w.states.len() != w.f.len() {
            return Err(WireError::Numbers {
                field: "dynamics.equations.f",
                expected: w.states.len(),
                found: w.f.len(),
            });
        }
        EdgeEquations::build(w.states, w.f, w.v, w.params)
            .map(Box::new)
            .map_err(|(part, source)| {
                let (field, index) = match part {
                    EdgePart::F(k) => ("edge.dynamics.f", k),
                    EdgePart::V(k) => ("edge.dynamics.v", k),
                };
                WireError::Expression {
                    field,
                    index,
                    source,
                }
            })
    }
}
