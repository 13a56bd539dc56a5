//! What the fixed-step reference ([`crate::reference`]) and the attempt-by-attempt one
//! ([`crate::reference_adaptive`]) do alike at every stage: the outputs in level order, then
//! every derivative, each checked for finiteness, and the row a recorded stage 1 writes. One
//! code for both keeps their numbers (and their order of operations) the same.

use crate::clock::Stage;
use crate::element::Element;
use crate::method::Workspace;
use crate::network::ParticipantConfig;
use crate::record::Layout;
use crate::reference::{RunError, check_finite, gather, shapes};

/// The record layout of `elements`, the rounds of each stage and the participants in the
/// order of their levels (a stage's outputs are computed in this order).
pub(crate) fn plan(
    participants: &[ParticipantConfig],
    elements: &[Box<dyn Element>],
) -> Result<(Layout, u32, Vec<usize>), RunError> {
    let layout = Layout::new(shapes(participants, elements));
    let feedthrough: Vec<Vec<bool>> = elements.iter().map(|e| e.feedthrough()).collect();
    let sched = crate::network::schedule(participants, &feedthrough)?;
    let mut by_level: Vec<usize> = (0..participants.len()).collect();
    by_level.sort_by_key(|&p| sched.plans[p].level);
    Ok((layout, sched.rounds as u32, by_level))
}

/// Every participant's outputs, signals and gathered inputs of the current stage, and the
/// row they are recorded in.
pub(crate) struct Buffers {
    pub(crate) outs: Vec<Vec<f64>>,
    pub(crate) sigs: Vec<Vec<f64>>,
    pub(crate) inbuf: Vec<Vec<f64>>,
    pub(crate) row: Vec<f64>,
}

impl Buffers {
    /// Zeros in the shapes of `layout` (inputs: the outputs of each participant's sources).
    pub(crate) fn new(participants: &[ParticipantConfig], layout: &Layout) -> Self {
        let outs: Vec<Vec<f64>> = (layout.shapes.iter())
            .map(|s| vec![0.0; s.outputs.len()])
            .collect();
        let sigs = (layout.shapes.iter())
            .map(|s| vec![0.0; s.signals.len()])
            .collect();
        let inbuf = (participants.iter())
            .map(|p| vec![0.0; p.inputs.iter().map(|&s| outs[s].len()).sum()])
            .collect();
        Self {
            outs,
            sigs,
            inbuf,
            row: vec![0.0; layout.width],
        }
    }

    /// Stage `st` of every participant: the outputs in `by_level` order (so feedthrough
    /// outputs see their inputs of the same stage), then every derivative into its `k`; the
    /// first value that is not finite stops the run, naming participant, variable and stage.
    pub(crate) fn evaluate(
        &mut self,
        participants: &[ParticipantConfig],
        elements: &mut [Box<dyn Element>],
        ws: &mut [Workspace],
        layout: &Layout,
        by_level: &[usize],
        st: &Stage,
    ) -> Result<(), RunError> {
        let (stage, t) = (st.stage, st.t);
        let fail = |p: usize, (variable, value): (String, f64)| RunError::NonFinite {
            participant: participants[p].name.clone(),
            variable,
            value,
            step: st.step,
            stage: stage as usize,
            t,
        };
        let Self {
            outs, sigs, inbuf, ..
        } = self;
        for &p in by_level {
            gather(&participants[p].inputs, outs, &mut inbuf[p]);
            elements[p].outputs(t, &ws[p].stage_x, &inbuf[p], &mut outs[p]);
            if let Some(bad) = check_finite(&outs[p], &layout.shapes[p].outputs, "") {
                return Err(fail(p, bad));
            }
        }
        for p in 0..participants.len() {
            gather(&participants[p].inputs, outs, &mut inbuf[p]);
            let w = &mut ws[p];
            let (x, ks) = w.stage_and_derivative(stage, st.row);
            elements[p].derivative(t, x, &inbuf[p], ks, &mut sigs[p]);
            if let Some(bad) = check_finite(ks, &layout.shapes[p].states, "d/dt ") {
                return Err(fail(p, bad));
            }
            if let Some(bad) = check_finite(&sigs[p], &layout.shapes[p].signals, "") {
                return Err(fail(p, bad));
            }
        }
        Ok(())
    }

    /// The row of the committed states and this stage's outputs and signals (a stage 1's
    /// values are its step's row); of the interpolated states for a row evaluation (`row`).
    pub(crate) fn row(&mut self, layout: &Layout, ws: &[Workspace], row: bool) -> &[f64] {
        for (p, w) in ws.iter().enumerate() {
            let off = layout.offsets[p];
            let x = if row { &w.stage_x } else { &w.x };
            let (o, s) = (&self.outs[p], &self.sigs[p]);
            self.row[off..off + x.len()].copy_from_slice(x);
            self.row[off + x.len()..off + x.len() + o.len()].copy_from_slice(o);
            self.row[off + x.len() + o.len()..off + x.len() + o.len() + s.len()].copy_from_slice(s);
        }
        &self.row
    }
}
