//! Equation edges: a dynamic edge (paper §III-C, `η̇_g = ψ_g(η_g, ϱ_g)`, `v_g = φ_g(η_g, ϱ_g)`)
//! written as its equations in the topology and evaluated by the built-in edge element, so it
//! runs in both modes without a process of its own:
//!
//! ```toml
//! dynamics = { model = "equations", states = ["eta"], f = ["-a*eta + varrho"],
//!              v = "eta + varrho", params = { a = 1.0 }, x0 = [0.0] }
//! ```
//!
//! `f[k]` is `η̇_k` and `v` is `v_g`; both read the states, the parameters and `varrho`
//! (`varrho1 … varrhoq` with q outputs). There is no `t`: the paper's edges are time
//! invariant. The expressions are parsed once into trees (`crate::plants::expr`); the wire
//! carries their text and the agent parses the same text into the same trees. Whether the
//! edge is input strictly passive is not derived from arbitrary equations, so the theory
//! treats it as it treats a custom edge.

use crate::plants::expr::{self, Env, Expr, ExprError, Meaning, Var, suggestion};
use std::collections::BTreeMap;

/// `dynamics = { model = "equations", states, f, v, params, x0 }`.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeEquations {
    pub states: Vec<String>,
    /// The text of `f`, one per state.
    pub f_text: Vec<String>,
    /// The text of `v`, one per output channel.
    pub v_text: Vec<String>,
    pub params: BTreeMap<String, f64>,
    f: Vec<Expr>,
    v: Vec<Expr>,
}

/// Which expression a parse error is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EdgePart {
    F(usize),
    V(usize),
}

impl EdgeEquations {
    /// Parses the expressions against the names (q = the number of `v` expressions).
    pub fn build(
        states: Vec<String>,
        f_text: Vec<String>,
        v_text: Vec<String>,
        params: BTreeMap<String, f64>,
    ) -> Result<Self, (EdgePart, ExprError)> {
        let names = Names {
            states: &states,
            params: &params,
            q: v_text.len(),
        };
        let parse_all = |texts: &[String], part: fn(usize) -> EdgePart| {
            texts
                .iter()
                .enumerate()
                .map(|(k, text)| expr::parse(text, &|n| names.meaning(n)).map_err(|e| (part(k), e)))
                .collect::<Result<Vec<_>, _>>()
        };
        let v = parse_all(&v_text, EdgePart::V)?;
        let f = parse_all(&f_text, EdgePart::F)?;
        Ok(Self {
            states,
            f_text,
            v_text,
            params,
            f,
            v,
        })
    }

    /// The output dimension q.
    pub fn outputs(&self) -> usize {
        self.v.len()
    }

    /// `v_g` into `v` from the state and the same stage's `ϱ_g`.
    #[inline]
    pub fn output_q(&self, x: &[f64], varrho: &[f64], v: &mut [f64]) {
        let env = Env {
            x,
            u: varrho,
            d: &[],
            t: f64::NAN,
        };
        for (out, e) in v.iter_mut().zip(&self.v) {
            *out = e.eval(&env);
        }
    }

    /// `η̇_g` into `dx` from the state and `ϱ_g`.
    #[inline]
    pub fn derivative_q(&self, x: &[f64], varrho: &[f64], dx: &mut [f64]) {
        let env = Env {
            x,
            u: varrho,
            d: &[],
            t: f64::NAN,
        };
        for (out, e) in dx.iter_mut().zip(&self.f) {
            *out = e.eval(&env);
        }
    }

    /// How `coordinator check` names it.
    pub fn describe(&self) -> String {
        format!(
            "equations (states {}; v = {})",
            self.states.join(", "),
            self.v_text.join(", ")
        )
    }
}

/// The names an edge expression may use.
struct Names<'a> {
    states: &'a [String],
    params: &'a BTreeMap<String, f64>,
    q: usize,
}

impl Names<'_> {
    fn input(&self, name: &str) -> Option<usize> {
        if self.q == 1 {
            return (name == "varrho").then_some(0);
        }
        let k: usize = name.strip_prefix("varrho")?.parse().ok()?;
        (1..=self.q).contains(&k).then(|| k - 1)
    }

    fn input_names(&self) -> Vec<String> {
        if self.q == 1 {
            vec!["varrho".into()]
        } else {
            (1..=self.q).map(|k| format!("varrho{k}")).collect()
        }
    }

    fn meaning(&self, name: &str) -> Meaning {
        if let Some(k) = self.states.iter().position(|s| s == name) {
            return Meaning::Var(Var::State(k));
        }
        if let Some(v) = self.params.get(name) {
            return Meaning::Value(*v);
        }
        if let Some(k) = self.input(name) {
            return Meaning::Var(Var::Input(k));
        }
        let quoted = |names: &mut dyn Iterator<Item = &str>| {
            names
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let inputs = self.input_names();
        let mut expected = format!(
            "a state ({})",
            quoted(&mut self.states.iter().map(String::as_str))
        );
        if !self.params.is_empty() {
            expected.push_str(&format!(
                ", a parameter of `params` ({})",
                quoted(&mut self.params.keys().map(String::as_str))
            ));
        }
        expected.push_str(&format!(
            " or {}",
            quoted(&mut inputs.iter().map(String::as_str))
        ));
        let why_t = if name == "t" {
            " (an edge's equations do not read the time)"
        } else {
            ""
        };
        let mut known: Vec<&str> = self.states.iter().map(String::as_str).collect();
        known.extend(self.params.keys().map(String::as_str));
        known.extend(inputs.iter().map(String::as_str));
        known.extend(expr::FUNCTIONS.iter().copied());
        Meaning::Unknown(format!(
            "unknown name `{name}`{why_t}: expected {expected}{}",
            suggestion(name, known.into_iter())
        ))
    }
}

/// Why `name` cannot be a state or parameter name of an equation edge.
pub fn name_problem(name: &str) -> Option<String> {
    if let Some(why) = expr::identifier_problem(name) {
        return Some(why);
    }
    let reserved = ["v", "t"].contains(&name)
        || name
            .strip_prefix("varrho")
            .is_some_and(|k| k.chars().all(|c| c.is_ascii_digit()))
        || name
            .strip_prefix('v')
            .is_some_and(|k| !k.is_empty() && k.chars().all(|c| c.is_ascii_digit()));
    reserved.then(|| {
        format!(
            "`{name}` is reserved (`varrho` is the edge's input ϱ_g, `v` its output, `t` the time)"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::{DynamicEdge, EdgeDynamics};

    #[test]
    fn a_lag_as_equations_is_the_built_in_bit_for_bit() {
        let eq = EdgeEquations::build(
            vec!["eta".into()],
            vec!["-eta + varrho".into()],
            vec!["eta + varrho".into()],
            BTreeMap::new(),
        )
        .unwrap();
        let lag = DynamicEdge {
            dynamics: EdgeDynamics::Lag,
            adaptive_delta: None,
            q: 1,
        };
        for (eta, rho) in [(0.4, -1.7), (2.1, 0.3), (-0.7, 1e-3)] {
            let (mut a, mut b) = ([0.0], [0.0]);
            eq.derivative_q(&[eta], &[rho], &mut a);
            lag.derivative(&[eta], rho, &mut b);
            assert_eq!(a[0].to_bits(), b[0].to_bits());
            let mut v = [0.0];
            eq.output_q(&[eta], &[rho], &mut v);
            assert_eq!(v[0].to_bits(), lag.output(&[eta], rho).to_bits());
        }
    }

    #[test]
    fn unknown_names_and_time_are_refused_with_the_column() {
        let (part, e) = EdgeEquations::build(
            vec!["eta".into()],
            vec!["-eta + rho".into()],
            vec!["eta".into()],
            BTreeMap::new(),
        )
        .unwrap_err();
        assert_eq!(part, EdgePart::F(0));
        assert_eq!(e.column, 8, "{e}");
        assert!(e.message.contains("`varrho`"), "{e}");
        let (_, e) = EdgeEquations::build(
            vec!["eta".into()],
            vec!["t".into()],
            vec!["eta".into()],
            BTreeMap::new(),
        )
        .unwrap_err();
        assert!(e.message.contains("do not read the time"), "{e}");
        assert!(name_problem("varrho").is_some() && name_problem("v2").is_some());
        assert!(name_problem("eta").is_none() && name_problem("vel").is_none());
    }
}
