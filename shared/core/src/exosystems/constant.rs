//! `exosystem = { model = "constant", w0, channel }`: `ẇ = 0`, `d = w` (paper eq.
//! (VanDerPol_Disturbance), i = 1, 2), on one output channel.

use super::{Cx, Family};
use crate::models::Exosystem;
use crate::topology::TopologyError;
use crate::topology::raw::RawExosystem;

pub(crate) struct Constant;

impl Family for Constant {
    const MODEL: &'static str = "constant";

    /// `channel` exists only with q > 1 (so q = 1 messages name `w0` alone).
    fn keys(q: usize) -> &'static [&'static str] {
        if q > 1 { &["w0", "channel"] } else { &["w0"] }
    }

    fn check(raw: &RawExosystem, cx: &Cx<'_>) -> Result<Exosystem, TopologyError> {
        let channel = cx.channel(raw)?;
        Ok(Exosystem::constant().on_channel(cx.q, channel))
    }
}
