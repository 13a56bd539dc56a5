//! What the paper's passive LTI edges (§V: integrator and first-order lag) share: the table
//! `{ model, eta0, adaptive = { delta, kappa0 } }`, the state `[η (q); κ (if adaptive)]` with
//! the same edge on every output channel, `v = η + ϱ` (+ `κ ϱ` with the adaptive term of
//! Cor. 1 / Cor. 2, `κ̇ = δ ϱᵀϱ`), and Prop. 1's storage `Ψ = ½ η²`. A family of this kind
//! is its `ψ` alone.

use super::{Checked, Cx};
use crate::models::DynamicEdge;
use crate::plants::short_number;
use crate::topology::TopologyError;
use crate::topology::draw::STREAM_EDGE;
use crate::topology::validate::{Want, join};

/// The keys a passive LTI edge takes.
pub const KEYS: &[&str] = &["eta0", "adaptive"];

/// `eta0` (η ∈ ℝ^q) and the optional adaptive term.
pub(crate) fn check(cx: &Cx<'_>) -> Result<Checked<()>, TopologyError> {
    let (checker, d, q) = (cx.checker, cx.raw, cx.q);
    let Some(eta0) = &d.eta0 else {
        return Err(checker.missing(
            &cx.table,
            cx.field("eta0"),
            "eta0",
            "the initial η, `[number]` or `{ uniform = [lo, hi] }`",
        ));
    };
    let what = if q == 1 {
        "η is scalar".to_string()
    } else {
        format!("η ∈ ℝ^q, q = {q}, the plants' output dimension")
    };
    let mut state0 = checker.init(eta0, &cx.field("eta0"), q, &what, STREAM_EDGE, cx.id)?;
    let adaptive_delta = match &d.adaptive {
        None => None,
        Some(a) => {
            let ap = cx.field("adaptive");
            let a = a.get_ref();
            let delta = checker.opt_num(&a.delta, &join(&ap, "delta"), Want::Positive, 1.0)?;
            state0.push(checker.opt_num(&a.kappa0, &join(&ap, "kappa0"), Want::Finite, 0.0)?);
            Some(delta)
        }
    };
    Ok(Checked {
        data: (),
        adaptive_delta,
        state0,
    })
}

/// `eta` (q = 1) or `eta1`, …, `etaq`, then `kappa` with the adaptive term.
pub fn state_names(edge: &DynamicEdge) -> Vec<String> {
    let mut names = if edge.q <= 1 {
        vec!["eta".to_string()]
    } else {
        (1..=edge.q).map(|k| format!("eta{k}")).collect()
    };
    if edge.adaptive_delta.is_some() {
        names.push("kappa".into());
    }
    names
}

pub fn state_dim(edge: &DynamicEdge) -> usize {
    edge.q.max(1) + usize::from(edge.adaptive_delta.is_some())
}

/// `v_g = η_g + ϱ_g` (+ `κ_g ϱ_g`): direct feedthrough from ϱ_g.
#[inline]
pub fn output(edge: &DynamicEdge, state: &[f64], varrho: f64) -> f64 {
    let v1 = state[0] + varrho;
    match edge.adaptive_delta {
        Some(_) => v1 + state[1] * varrho,
        None => v1,
    }
}

/// `v_g ∈ ℝ^q` into `v`: channel c is `η_c + ϱ_c` (+ `κ ϱ_c`).
#[inline]
pub fn output_q(edge: &DynamicEdge, state: &[f64], varrho: &[f64], v: &mut [f64]) {
    let q = varrho.len();
    for (c, (out, r)) in v.iter_mut().zip(varrho).enumerate() {
        let v1 = state[c] + r;
        *out = match edge.adaptive_delta {
            Some(_) => v1 + state[q] * r,
            None => v1,
        };
    }
}

/// `η̇ = ψ(η, ϱ)`, `κ̇ = δ ϱ²`.
#[inline]
pub fn derivative(
    psi: impl Fn(f64, f64) -> f64,
    edge: &DynamicEdge,
    state: &[f64],
    varrho: f64,
    dstate: &mut [f64],
) {
    dstate[0] = psi(state[0], varrho);
    if let Some(delta) = edge.adaptive_delta {
        dstate[1] = delta * varrho * varrho;
    }
}

/// `η̇_c = ψ(η_c, ϱ_c)` per channel, `κ̇ = δ ϱᵀϱ`.
#[inline]
pub fn derivative_q(
    psi: impl Fn(f64, f64) -> f64,
    edge: &DynamicEdge,
    state: &[f64],
    varrho: &[f64],
    dstate: &mut [f64],
) {
    if varrho.len() == 1 {
        derivative(psi, edge, state, varrho[0], dstate);
        return;
    }
    let q = varrho.len();
    for c in 0..q {
        dstate[c] = psi(state[c], varrho[c]);
    }
    if let Some(delta) = edge.adaptive_delta {
        let mut ss = 0.0;
        for r in varrho {
            ss += r * r;
        }
        dstate[q] = delta * ss;
    }
}

/// `dynamic <model>[ + adaptive κ (δ = …)] (input strictly passive, Ψ_g = ½η_g²)`.
pub fn describe(model: &str, edge: &DynamicEdge) -> String {
    let adaptive = edge.adaptive_delta.map_or(String::new(), |d| {
        format!(" + adaptive κ (δ = {})", short_number(d))
    });
    format!("dynamic {model}{adaptive} (input strictly passive, Ψ_g = ½η_g²)")
}

/// Implements [`super::Family`] for a passive LTI edge given by its `ψ`.
macro_rules! passive_family {
    ($ty:ident, $model:literal, $psi:expr) => {
        impl $crate::edges::Family for $ty {
            const MODEL: &'static str = $model;
            const KEYS: &'static [&'static str] = $crate::edges::passive::KEYS;
            type Data = ();
            type Wire = ();

            fn check(
                cx: &$crate::edges::Cx<'_>,
            ) -> Result<$crate::edges::Checked<()>, $crate::topology::TopologyError> {
                $crate::edges::passive::check(cx)
            }
            fn state_names(_: &(), edge: &DynamicEdge) -> Vec<String> {
                $crate::edges::passive::state_names(edge)
            }
            fn state_dim(_: &(), edge: &DynamicEdge) -> usize {
                $crate::edges::passive::state_dim(edge)
            }
            #[inline]
            fn output(_: &(), edge: &DynamicEdge, state: &[f64], varrho: f64) -> f64 {
                $crate::edges::passive::output(edge, state, varrho)
            }
            #[inline]
            fn output_q(_: &(), edge: &DynamicEdge, state: &[f64], varrho: &[f64], v: &mut [f64]) {
                $crate::edges::passive::output_q(edge, state, varrho, v)
            }
            #[inline]
            fn derivative(
                _: &(),
                edge: &DynamicEdge,
                state: &[f64],
                varrho: f64,
                dstate: &mut [f64],
            ) {
                $crate::edges::passive::derivative($psi, edge, state, varrho, dstate)
            }
            #[inline]
            fn derivative_q(
                _: &(),
                edge: &DynamicEdge,
                state: &[f64],
                varrho: &[f64],
                dstate: &mut [f64],
            ) {
                $crate::edges::passive::derivative_q($psi, edge, state, varrho, dstate)
            }
            fn passive(_: &()) -> bool {
                true
            }
            fn describe(_: &(), edge: &DynamicEdge) -> String {
                $crate::edges::passive::describe($model, edge)
            }
            fn to_wire(_: &()) {}
            fn from_wire(_: ()) -> Result<(), $crate::plants::WireError> {
                Ok(())
            }
        }
    };
}
pub(crate) use passive_family;
