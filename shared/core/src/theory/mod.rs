//! Which result of the paper covers a topology, and whether its hypotheses hold — decided
//! from the topology alone, without running anything (`coordinator check`, docs/check.md).
//!
//! Three typed steps, no text: [`facts`] reads off the graph (connectivity, λ2), σ of every
//! plant, `S + Sᵀ ≤ 0` of every exosystem (eq. (Exosystem_Dissipation)), the Lur'e
//! conditions `AᵀP + PA ≤ 0`, `PB = Cᵀ` when P is known, Prop. 2's complete graph
//! `a_ij = a` and `H = (B⁺ ⊗ I)R` (Lemma 3); [`classify`] maps the controllers to Theorem 1
//! (eq. (ContrAtNode)) and its reduced forms, Theorem 2 (eq. (ContrAtEdge)), Prop. 1/2,
//! Cor. 1/2 or Remark 1's baseline (or says why none applies); the [`Verdict`] lists every
//! [`Hypothesis`] of that result with its [`Status`] and the numbers it was decided on.
//! Every result also assumes bounded closed-loop solutions; that premise is a [`Warning`]
//! when the ISS argument for Lur'e plants (φ → ±∞, eventually increasing) does not give it.
//! `coordinator check` words all of it; `coordinator run` warns with it, and its metrics
//! take the Lyapunov function from [`Coverage::lyapunov`]. Pure: no IO.

mod facts;
mod hypothesis;
mod verdict;

#[cfg(test)]
mod tests;

pub use facts::{EdgeKind, ExosystemGroup, Facts, HMatrix, NodeCtl, PlantGroup, PlantModel};
pub use hypothesis::{
    Hypothesis, LureCheck, Members, NodeLawProblem, Status, StrongCoupling, lure_check,
};
pub use verdict::{
    Coverage, Covering, Form, Gain, LyapunovFunction, NotCovered, Verdict, classify,
};

use crate::topology::Topology;

/// A caution that is not a hypothesis of the verdict.
#[derive(Clone, Debug, PartialEq)]
pub enum Warning {
    /// φ of these nodes' plant is not eventually increasing with φ(τ) → ±∞: the paper's ISS
    /// argument does not guarantee the bounded solutions every result assumes.
    BoundednessNotGuaranteed { nodes: Vec<usize> },
}

/// What [`analyze`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct Analysis {
    pub facts: Facts,
    pub verdict: Verdict,
    pub warnings: Vec<Warning>,
}

impl Analysis {
    /// A result covers the configuration and all its hypotheses hold (`check` exit code 0).
    pub fn all_hold(&self) -> bool {
        self.verdict.holds()
    }
}

/// Analyses a validated topology (see the module doc).
pub fn analyze(topology: &Topology) -> Analysis {
    let facts = facts::facts(topology);
    let verdict = verdict::verdict(topology, &facts);
    let warnings = facts
        .plants
        .iter()
        .filter(|g| {
            matches!(
                g.model,
                PlantModel::BuiltIn {
                    eventually_increasing: false,
                    ..
                }
            )
        })
        .map(|g| Warning::BoundednessNotGuaranteed {
            nodes: g.nodes.clone(),
        })
        .collect();
    Analysis {
        facts,
        verdict,
        warnings,
    }
}
