//! Equation plants: a plant written as its equations in the topology, evaluated by the
//! built-in plant element (no process of its own, so it runs in both modes and with every
//! feature a built-in plant has):
//!
//! ```toml
//! plant = { model = "equations", states = ["x1", "x2"],
//!           f = ["x2", "-x1 + mu*(x2 - x2*x2*x2/3) + u + d"], y = "x2",
//!           params = { mu = 1.0 }, sigma = 1.0, x0 = [0.5, 0.0] }
//! ```
//!
//! `f[k]` is `ẋ_k` and may read the states, the parameters, `u`, `d` (`u1 … uq`, `d1 … dq`
//! with q outputs) and `t`; `y` (a string, or q strings) reads the states and parameters.
//! The expressions are parsed once into trees (`expr.rs`); the wire carries their text and
//! the agent parses the same text into the same trees. σ is what the topology states: the
//! theory cannot derive it from arbitrary equations.

use super::expr::{self, Env, Expr, ExprError, Meaning, Var, suggestion};
use super::{Bound, Cx, Family, Passivity, WireError};
use crate::topology::TopologyError;
use crate::topology::raw::{Num, RawInit, RawNames, S};
use std::collections::BTreeMap;

/// `plant = { model = "equations", states, f, y, params, sigma, x0 }`.
#[derive(Clone, Debug, PartialEq)]
pub struct Equations {
    pub states: Vec<String>,
    /// The text of `f`, one per state.
    pub f_text: Vec<String>,
    /// The text of `y`, one per output.
    pub y_text: Vec<String>,
    pub params: BTreeMap<String, f64>,
    /// σ as the topology states it.
    pub sigma: Option<f64>,
    f: Vec<Expr>,
    y: Vec<Expr>,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Raw {
    states: Option<S<Vec<S<String>>>>,
    f: Option<S<Vec<S<String>>>>,
    y: Option<S<RawNames>>,
    params: Option<S<BTreeMap<String, S<Num>>>>,
    sigma: Option<S<Num>>,
    x0: Option<S<RawInit>>,
}

/// The wire form: the equations' text (the agent parses it again) and the parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Wire {
    pub states: Vec<String>,
    pub f: Vec<String>,
    pub y: Vec<String>,
    pub params: BTreeMap<String, f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma: Option<f64>,
}

/// Which expression a parse error is in.
enum Part {
    F(usize),
    Y(usize),
}

impl Equations {
    /// Parses the expressions against the names.
    fn build(
        states: Vec<String>,
        f_text: Vec<String>,
        y_text: Vec<String>,
        params: BTreeMap<String, f64>,
        sigma: Option<f64>,
    ) -> Result<Self, (Part, ExprError)> {
        let q = y_text.len();
        let names = Names {
            states: &states,
            params: &params,
            q,
        };
        let y = y_text
            .iter()
            .enumerate()
            .map(|(k, text)| {
                expr::parse(text, &|n| names.meaning(n, false)).map_err(|e| (Part::Y(k), e))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let f = f_text
            .iter()
            .enumerate()
            .map(|(k, text)| {
                expr::parse(text, &|n| names.meaning(n, true)).map_err(|e| (Part::F(k), e))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            states,
            f_text,
            y_text,
            params,
            sigma,
            f,
            y,
        })
    }
}

/// The names an expression may use.
struct Names<'a> {
    states: &'a [String],
    params: &'a BTreeMap<String, f64>,
    q: usize,
}

impl Names<'_> {
    fn input(&self, name: &str, base: char) -> Option<usize> {
        if self.q == 1 {
            return (name.len() == 1 && name.starts_with(base)).then_some(0);
        }
        let k: usize = name.strip_prefix(base)?.parse().ok()?;
        (1..=self.q).contains(&k).then(|| k - 1)
    }

    fn signal_names(&self) -> Vec<String> {
        if self.q == 1 {
            vec!["u".into(), "d".into()]
        } else {
            (1..=self.q)
                .map(|k| format!("u{k}"))
                .chain((1..=self.q).map(|k| format!("d{k}")))
                .collect()
        }
    }

    /// What `name` is; `dynamics`: in `f` (inputs and time allowed) rather than `y`.
    fn meaning(&self, name: &str, dynamics: bool) -> Meaning {
        if let Some(k) = self.states.iter().position(|s| s == name) {
            return Meaning::Var(Var::State(k));
        }
        if let Some(v) = self.params.get(name) {
            return Meaning::Value(*v);
        }
        let signal = self
            .input(name, 'u')
            .map(Var::Input)
            .or_else(|| self.input(name, 'd').map(Var::Disturbance))
            .or((name == "t").then_some(Var::Time));
        match signal {
            Some(v) if dynamics => return Meaning::Var(v),
            Some(_) => {
                return Meaning::Unknown(format!(
                    "`{name}` cannot appear in `y`: an output reads the states and parameters only (y = h(x))"
                ));
            }
            None => {}
        }
        let quoted = |names: &mut dyn Iterator<Item = &str>| {
            names
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let states = quoted(&mut self.states.iter().map(String::as_str));
        let params = quoted(&mut self.params.keys().map(String::as_str));
        let mut expected = format!("a state ({states})");
        if !self.params.is_empty() {
            expected.push_str(&format!(", a parameter of `params` ({params})"));
        }
        let signals = self.signal_names();
        if dynamics {
            expected.push_str(&format!(
                ", {} or `t`",
                quoted(&mut signals.iter().map(String::as_str))
            ));
        } else if self.params.is_empty() {
            expected = format!("a state ({states})");
        }
        let mut known: Vec<&str> = self.states.iter().map(String::as_str).collect();
        known.extend(self.params.keys().map(String::as_str));
        if dynamics {
            known.extend(signals.iter().map(String::as_str));
            known.push("t");
        }
        known.extend(expr::FUNCTIONS.iter().copied());
        Meaning::Unknown(format!(
            "unknown name `{name}`: expected {expected}{}",
            suggestion(name, known.into_iter())
        ))
    }
}

/// `f` of an equation plant or edge: one expression per state, with its span.
pub(crate) fn derivatives(
    cx: &Cx<'_>,
    f: &Option<S<Vec<S<String>>>>,
    states: &[String],
) -> Result<Vec<(String, std::ops::Range<usize>)>, TopologyError> {
    let n = states.len();
    let Some(f_raw) = f else {
        return Err(cx.missing(
            "f",
            &format!("{n} expressions, the derivatives of {}", states.join(", ")),
        ));
    };
    if f_raw.get_ref().len() != n {
        return Err(cx.error(
            &f_raw.span(),
            cx.field("f"),
            format!(
                "expected {n} expression{} (one per state: {}), found {}",
                if n == 1 { "" } else { "s" },
                states.join(", "),
                f_raw.get_ref().len()
            ),
        ));
    }
    Ok(f_raw
        .get_ref()
        .iter()
        .map(|s| (s.get_ref().clone(), s.span()))
        .collect())
}

/// Why `name` cannot be a state or parameter name (for a plant with q outputs).
fn name_problem(name: &str, q: usize) -> Option<String> {
    if let Some(why) = expr::identifier_problem(name) {
        return Some(why);
    }
    let numbered = |base: &str| {
        name == base
            || name
                .strip_prefix(base)
                .is_some_and(|k| !k.is_empty() && k.chars().all(|c| c.is_ascii_digit()))
    };
    if ["u", "d", "t", "y"].contains(&name) || (q > 1 && (numbered("u") || numbered("d"))) {
        return Some(format!(
            "`{name}` is reserved (`u`, `d`, `t` are the input, disturbance and time; `y` the output)"
        ));
    }
    // The columns of a node are `node<i>.<state>` beside its controller's `xi<k>`, `k`, `k_<j>`.
    if numbered("xi")
        || name == "k"
        || name
            .strip_prefix("k_")
            .is_some_and(|k| k.parse::<usize>().is_ok())
    {
        return Some(format!(
            "`{name}` is a node controller's state name (`xi<k>`, `k`, `k_<j>`): expected another name"
        ));
    }
    None
}

impl Family for Equations {
    const KEYS: &'static [&'static str] = &["states", "f", "y", "params", "sigma", "x0"];
    type Raw = Raw;
    type Wire = Wire;

    fn check(raw: &Raw, cx: &Cx<'_>) -> Result<(Self, Vec<f64>), TopologyError> {
        let Some(states_raw) = &raw.states else {
            return Err(cx.missing("states", "the state names, e.g. `[\"x1\", \"x2\"]`"));
        };
        if states_raw.get_ref().is_empty() {
            return Err(cx.error(
                &states_raw.span(),
                cx.field("states"),
                "expected at least one state name, found none",
            ));
        }
        let y_items: Vec<(String, std::ops::Range<usize>)> = match &raw.y {
            None => {
                return Err(cx.missing(
                    "y",
                    "the output, an expression of the states such as `\"x1\"` (or q of them)",
                ));
            }
            Some(y) => match y.get_ref() {
                RawNames::One(s) => vec![(s.clone(), y.span())],
                RawNames::Many(items) if items.is_empty() => {
                    return Err(cx.error(
                        &y.span(),
                        cx.field("y"),
                        "expected at least one output expression, found none",
                    ));
                }
                RawNames::Many(items) => items
                    .iter()
                    .map(|s| (s.get_ref().clone(), s.span()))
                    .collect(),
            },
        };
        let q = y_items.len();
        let mut params = BTreeMap::new();
        if let Some(p) = &raw.params {
            for (name, v) in p.get_ref() {
                let field = format!("{}.{name}", cx.field("params"));
                if let Some(why) = name_problem(name, q) {
                    return Err(cx.error(&v.span(), field, why));
                }
                params.insert(
                    name.clone(),
                    cx.number(
                        &Some(v.clone()),
                        &format!("params.{name}"),
                        Bound::Finite,
                        0.0,
                    )?,
                );
            }
        }
        let mut states = Vec::new();
        for (k, s) in states_raw.get_ref().iter().enumerate() {
            let field = format!("{}[{}]", cx.field("states"), k + 1);
            let name = s.get_ref();
            if let Some(why) = name_problem(name, q) {
                return Err(cx.error(&s.span(), field, why));
            }
            if states.contains(name) {
                return Err(cx.error(
                    &s.span(),
                    field,
                    format!("state `{name}` is named twice (expected distinct names)"),
                ));
            }
            if params.contains_key(name) {
                return Err(cx.error(
                    &s.span(),
                    field,
                    format!("`{name}` is both a state and a parameter (expected distinct names)"),
                ));
            }
            states.push(name.clone());
        }
        let n = states.len();
        let f_items = derivatives(cx, &raw.f, &states)?;
        let sigma = match &raw.sigma {
            Some(v) => Some(cx.number(&Some(v.clone()), "sigma", Bound::Finite, 0.0)?),
            None => None,
        };
        let plant = Self::build(
            states,
            f_items.iter().map(|(t, _)| t.clone()).collect(),
            y_items.iter().map(|(t, _)| t.clone()).collect(),
            params,
            sigma,
        )
        .map_err(|(part, e)| {
            let (field, (text, span)) = match part {
                Part::F(k) => (format!("{}[{}]", cx.field("f"), k + 1), &f_items[k]),
                Part::Y(k)
                    if matches!(raw.y.as_ref().map(|y| y.get_ref()), Some(RawNames::One(_))) =>
                {
                    (cx.field("y"), &y_items[k])
                }
                Part::Y(k) => (format!("{}[{}]", cx.field("y"), k + 1), &y_items[k]),
            };
            cx.error(&cx.inside(span, text, e.offset), field, e.to_string())
        })?;
        let x0 = cx.x0(&raw.x0, n)?;
        Ok((plant, x0))
    }

    fn state_names(&self) -> Vec<String> {
        self.states.clone()
    }

    fn outputs(&self) -> usize {
        self.y.len()
    }

    #[inline]
    fn output_q(&self, x: &[f64], y: &mut [f64]) {
        let env = Env {
            x,
            u: &[],
            d: &[],
            t: f64::NAN,
        };
        for (out, e) in y.iter_mut().zip(&self.y) {
            *out = e.eval(&env);
        }
    }

    #[inline]
    fn derivative_q(&self, t: f64, x: &[f64], u: &[f64], d: &[f64], dx: &mut [f64]) {
        let env = Env { x, u, d, t };
        for (out, e) in dx.iter_mut().zip(&self.f) {
            *out = e.eval(&env);
        }
    }

    fn passivity(&self) -> Passivity {
        Passivity::Stated(self.sigma)
    }

    fn describe(&self) -> String {
        format!(
            "equations (states {}; y = {})",
            self.states.join(", "),
            self.y_text.join(", ")
        )
    }

    fn to_wire(&self) -> Wire {
        Wire {
            states: self.states.clone(),
            f: self.f_text.clone(),
            y: self.y_text.clone(),
            params: self.params.clone(),
            sigma: self.sigma,
        }
    }

    fn from_wire(w: Wire) -> Result<Self, WireError> {
        if w.f.len() != w.states.len() {
            return Err(WireError::Length {
                field: "plant.f",
                expected: w.states.len(),
                found: w.f.len(),
            });
        }
        Self::build(w.states, w.f, w.y, w.params, w.sigma).map_err(|(part, source)| {
            let (field, index) = match part {
                Part::F(k) => ("plant.f", k),
                Part::Y(k) => ("plant.y", k),
            };
            WireError::Expression {
                field,
                index,
                source,
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::Plant;

    fn vdp(f2: &str) -> Equations {
        let mut params = BTreeMap::new();
        params.insert("mu".to_string(), 1.3);
        Equations::build(
            vec!["x1".into(), "x2".into()],
            vec!["x2".into(), f2.into()],
            vec!["x2".into()],
            params,
            Some(1.3),
        )
        .map_err(|(_, e)| e)
        .unwrap()
    }

    #[test]
    fn van_der_pol_as_equations_is_the_built_in_bit_for_bit() {
        let eq = vdp("-x1 + mu*(x2 - x2*x2*x2/3) + u + d");
        let builtin = Plant::van_der_pol(1.3);
        for (x, u, d) in [([0.4, -1.7], 0.5, 0.25), ([2.1, 0.3], -0.1, 0.0)] {
            let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
            eq.derivative_q(0.0, &x, &[u], &[d], &mut a);
            builtin.derivative(&x, u, d, &mut b);
            assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
            let mut y = [0.0];
            eq.output_q(&x, &mut y);
            assert_eq!(y[0], builtin.output(&x));
        }
    }

    #[test]
    fn the_wire_form_rebuilds_the_same_plant() {
        let eq = vdp("-x1 + mu*(x2 - x2^3/3) + u + d + sin(t)");
        let back = Equations::from_wire(eq.to_wire()).unwrap();
        assert_eq!(back, eq);
        let mut w = eq.to_wire();
        w.f[1] = "x1 +".into();
        let e = Equations::from_wire(w).unwrap_err();
        assert!(
            e.to_string().starts_with("plant.f[1]: expected a number"),
            "{e}"
        );
    }

    #[test]
    fn names_are_resolved_with_the_output_dimension() {
        let names = Names {
            states: &["x".to_string()],
            params: &BTreeMap::new(),
            q: 2,
        };
        assert!(matches!(
            names.meaning("u2", true),
            Meaning::Var(Var::Input(1))
        ));
        assert!(matches!(
            names.meaning("d1", true),
            Meaning::Var(Var::Disturbance(0))
        ));
        let Meaning::Unknown(m) = names.meaning("u3", true) else {
            panic!("u3 is not an input of a q = 2 plant")
        };
        assert!(m.contains("`u1`, `u2`, `d1`, `d2` or `t`"), "{m}");
        let Meaning::Unknown(m) = names.meaning("t", false) else {
            panic!("t is not allowed in y")
        };
        assert!(m.contains("cannot appear in `y`"), "{m}");
        assert!(name_problem("xi1", 1).is_some() && name_problem("sin", 1).is_some());
        assert!(name_problem("u1", 1).is_none() && name_problem("u1", 2).is_some());
        assert!(name_problem("theta", 1).is_none());
    }
}
