//! `exosystem = { model = "harmonic", omega, w0, channel }`: a harmonic of frequency ω,
//! `S = [0 ω; −ω 0]`, `R = [1 0]` (paper eq. (VanDerPol_Disturbance)), on one output channel.

use super::{Cx, Family};
use crate::models::Exosystem;
use crate::topology::TopologyError;
use crate::topology::raw::RawExosystem;
use crate::topology::validate::Want;

pub(crate) struct Harmonic;

impl Family for Harmonic {
    const MODEL: &'static str = "harmonic";

    /// `channel` exists only with q > 1.
    fn keys(q: usize) -> &'static [&'static str] {
        if q > 1 {
            &["omega", "w0", "channel"]
        } else {
            &["omega", "w0"]
        }
    }

    /// ω is required and must not be 0 (that is `constant`'s S with m = 2).
    fn check(raw: &RawExosystem, cx: &Cx<'_>) -> Result<Exosystem, TopologyError> {
        let channel = cx.channel(raw)?;
        let Some(omega) = &raw.omega else {
            return Err(cx.missing("omega", "the frequency, a finite number != 0"));
        };
        let omega = cx.checker.num(omega, &cx.field("omega"), Want::NonZero)?;
        Ok(Exosystem::harmonic(omega).on_channel(cx.q, channel))
    }
}
