//! What the fixed-step stage loop (`agent.rs`) and the attempt-by-attempt one
//! (`agent/adaptive.rs`) do alike in a round: take the inputs that are due, compute the
//! outputs or the stage derivative, check that every value is finite, publish, and write a
//! recorded stage 1's row. One code for both keeps their numbers the same.

use super::{AgentError, Runner, publish};
use crate::fault::Fault;
use crate::plane::{ControlPlane, DataPlane, Publish, Take};
use cosync_core::clock::{Command, Stage, Wake};
use cosync_core::element::Element;
use cosync_core::method::Workspace;
use cosync_core::reference::check_finite;

/// A participant's buffers of one stage: its gathered inputs, outputs and signals, the row a
/// recorded stage 1 publishes, and which ports are read in which round.
pub(super) struct StageIo {
    /// Ports read in the output round (feedthrough ones).
    early: Vec<Port>,
    /// Ports read in the derivative round (the rest; all of them without an output round).
    late: Vec<Port>,
    inbuf: Vec<f64>,
    outs: Vec<f64>,
    sigs: Vec<f64>,
    row: Vec<f64>,
    fault: Fault,
}

/// An input port and where its values go in the stage's gathered inputs, worked out once
/// (not per stage).
pub(super) struct Port {
    pub(super) index: usize,
    pub(super) values: std::ops::Range<usize>,
}

impl<C: ControlPlane, D: DataPlane> Runner<'_, C, D> {
    /// Zeroed buffers for a participant with `states` continuous states.
    pub(super) fn stage_io(&self, states: usize) -> StageIo {
        let plan = &self.start.plan;
        let ft = &self.hello.feedthrough;
        let (n_out, n_sig) = (self.hello.outputs.len(), self.hello.signals.len());
        let port_off: Vec<usize> = (self.inputs.iter())
            .scan(0, |acc, i| {
                let o = *acc;
                *acc += i.len();
                Some(o)
            })
            .collect();
        let is_ft = |port: &usize| ft.get(*port).copied().unwrap_or(false);
        let port = |index: usize| Port {
            index,
            values: port_off[index]..port_off[index] + self.inputs[index].len(),
        };
        let early: Vec<Port> = (0..self.inputs.len()).filter(is_ft).map(port).collect();
        let late: Vec<Port> = (0..self.inputs.len())
            .filter(|p| plan.output_round.is_none() || !is_ft(p))
            .map(port)
            .collect();
        StageIo {
            early,
            late,
            inbuf: vec![0.0; self.inputs.iter().map(|i| i.len()).sum()],
            outs: vec![0.0; n_out],
            sigs: vec![0.0; n_sig],
            row: vec![0.0; states + n_out + n_sig],
            fault: Fault::from_env(&self.hello.name),
        }
    }

    /// The outputs at stage `st` on the stage state `stage_x` from the inputs taken so far,
    /// checked and published tagged with `st`'s step and stage.
    #[inline]
    pub(super) fn publish_outputs<E: Element + ?Sized>(
        &self,
        io: &mut StageIo,
        element: &mut E,
        stage_x: &[f64],
        st: &Stage,
    ) -> Result<(), AgentError> {
        element.outputs(st.t, stage_x, &io.inbuf, &mut io.outs);
        finite(&io.outs, &self.hello.outputs, "", st)?;
        publish(&self.output, &io.fault, st.step, st.stage, &io.outs)
    }

    /// The output round of stage `st`: the feedthrough inputs, then the published outputs.
    #[inline]
    pub(super) fn output_round<E: Element + ?Sized>(
        &self,
        io: &mut StageIo,
        element: &mut E,
        stage_x: &[f64],
        st: &Stage,
    ) -> Result<(), AgentError> {
        self.take(st.step, st.stage, &io.early, &mut io.inbuf)?;
        self.publish_outputs(io, element, stage_x, st)
    }

    /// The derivative round of stage `st`: the other inputs, then the stage derivative into
    /// `ws`'s k of the stage (a row evaluation's into its scratch) and the signals, both
    /// checked; `recorded`, the row of the committed (or interpolated) state and this
    /// stage's outputs and signals is published for the step.
    #[inline]
    pub(super) fn derivative_round<E: Element + ?Sized>(
        &self,
        io: &mut StageIo,
        element: &mut E,
        ws: &mut Workspace,
        st: &Stage,
        recorded: bool,
    ) -> Result<(), AgentError> {
        let (k, s) = (st.step, st.stage);
        self.take(k, s, &io.late, &mut io.inbuf)?;
        let (x, ks) = ws.stage_and_derivative(s, st.row);
        element.derivative(st.t, x, &io.inbuf, ks, &mut io.sigs);
        finite(ks, &self.hello.states, "d/dt ", st)?;
        finite(&io.sigs, &self.hello.signals, "", st)?;
        if recorded {
            let n = ws.x.len();
            let n_out = io.outs.len();
            // A row evaluation records its interpolated state, a stage 1 the committed one.
            io.row[..n].copy_from_slice(if st.row { &ws.stage_x } else { &ws.x });
            io.row[n..n + n_out].copy_from_slice(&io.outs);
            io.row[n + n_out..].copy_from_slice(&io.sigs);
            self.record.publish(k, 1, &io.row)?;
        }
        Ok(())
    }

    /// The end of the run: waits for the exit command, closes the ports and says done.
    pub(super) fn finish(self, exit: Command) -> Result<(), AgentError> {
        self.wait(exit, Wake::Everyone)?;
        let Runner {
            control,
            output,
            record,
            inputs,
            _plane,
            ..
        } = self;
        drop((output, record, inputs, _plane));
        control.done(exit.seq);
        Ok(())
    }
}

/// `values` checked for finiteness: the common case, every value finite, is one inlined
/// pass; `check_finite` (which names the variable) runs only when a value is not.
#[inline]
fn finite(values: &[f64], names: &[String], what: &str, stage: &Stage) -> Result<(), AgentError> {
    if values.iter().all(|v| v.is_finite()) {
        return Ok(());
    }
    match check_finite(values, names, what) {
        Some((variable, value)) => Err(AgentError::NonFinite {
            variable,
            value,
            step: stage.step,
            stage: stage.stage,
            t: stage.t,
        }),
        None => Ok(()),
    }
}
