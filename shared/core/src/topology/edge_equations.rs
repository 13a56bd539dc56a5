//! The check of an equation edge (`dynamics = { model = "equations", … }`): names, the
//! expressions parsed once with the position of any error, and the initial state.

use super::draw::STREAM_EDGE;
use super::raw::{RawDynamics, RawNames};
use super::spec::EdgeSpec;
use super::validate::{Checker, R, Want, join};
use crate::models::edge_equations::{EdgePart, name_problem};
use crate::models::{DynamicEdge, EdgeDynamics, EdgeEquations};
use crate::plants::Cx;
use crate::plants::equations::derivatives;
use std::collections::BTreeMap;
use std::ops::Range;

impl Checker<'_> {
    pub(super) fn edge_equations(
        &self,
        d: &RawDynamics,
        table: &Range<usize>,
        prefix: &str,
        id: usize,
        q: usize,
    ) -> R<EdgeSpec> {
        let cx = Cx {
            checker: self,
            prefix,
            table: table.clone(),
            node: id,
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
                    self.opt_num(&Some(v.clone()), &field, Want::Finite, 0.0)?,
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
        let state0 = self.init(
            x0,
            &join(prefix, "x0"),
            n,
            "the number of the edge's `states`",
            STREAM_EDGE,
            id,
        )?;
        Ok(EdgeSpec::Dynamic {
            model: DynamicEdge {
                dynamics: EdgeDynamics::Equations(Box::new(eq)),
                adaptive_delta: None,
                q,
            },
            state0,
        })
    }
}
