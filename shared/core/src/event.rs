//! Scheduled events as a run applies them: at the boundary before step `step`'s first stage,
//! a participant's element may be replaced (a removed edge, a changed parameter: the element
//! rebuilt from the interval's configuration) and state components set or kicked. The
//! in-process reference and every participant process call [`apply`] at the same boundary,
//! so both run modes stay identical bit for bit. Built by `runner/src/events.rs`.

use crate::element::{Element, EventError};
use crate::network::ElementConfig;
use crate::topology::StateOp;

/// One participant's changes at one step boundary.
#[derive(Clone, Debug, PartialEq)]
pub struct Change {
    /// The step before whose first stage the change applies (t = step · h).
    pub step: u64,
    /// The element from now on (same shape, inputs and feedthrough as before).
    pub element: Option<ElementConfig>,
    /// State components (index into the participant's state) and what happens to them.
    pub state: Vec<(usize, StateOp)>,
}

/// The changes of every participant of a run, by participant index, each in step order.
pub type Schedule = Vec<Vec<Change>>;

/// Applies `change` to a participant: its element replaced when the change has one, its state
/// `x` (and the stage state, equal to it at a step boundary) changed.
pub fn apply(change: &Change, element: &mut Switchable<'_>, x: &mut [f64], stage_x: &mut [f64]) {
    if let Some(config) = &change.element
        && let Some(new) = config.build()
    {
        element.replace(new);
    }
    apply_state(&change.state, x);
    stage_x.copy_from_slice(x);
}

/// `set-state` on a state vector.
pub fn apply_state(ops: &[(usize, StateOp)], x: &mut [f64]) {
    for &(k, op) in ops {
        if let Some(v) = x.get_mut(k) {
            match op {
                StateOp::Set(value) => *v = value,
                StateOp::Add(delta) => *v += delta,
            }
        }
    }
}

/// The element a participant computes with: the one it started with, or the one the last
/// event installed.
pub struct Switchable<'a> {
    base: &'a mut dyn Element,
    replaced: Option<Box<dyn Element>>,
}

impl<'a> Switchable<'a> {
    pub fn new(base: &'a mut dyn Element) -> Self {
        Self {
            base,
            replaced: None,
        }
    }

    pub fn replace(&mut self, element: Box<dyn Element>) {
        self.replaced = Some(element);
    }

    #[inline]
    fn get(&mut self) -> &mut dyn Element {
        match &mut self.replaced {
            Some(e) => e.as_mut(),
            None => &mut *self.base,
        }
    }

    #[inline]
    fn get_ref(&self) -> &dyn Element {
        match &self.replaced {
            Some(e) => e.as_ref(),
            None => &*self.base,
        }
    }
}

impl Element for Switchable<'_> {
    fn state_names(&self) -> Vec<String> {
        self.get_ref().state_names()
    }
    fn output_names(&self) -> Vec<String> {
        self.get_ref().output_names()
    }
    fn signal_names(&self) -> Vec<String> {
        self.get_ref().signal_names()
    }
    fn feedthrough(&self) -> Vec<bool> {
        self.get_ref().feedthrough()
    }
    #[inline]
    fn outputs(&mut self, t: f64, x: &[f64], inputs: &[f64], out: &mut [f64]) {
        self.get().outputs(t, x, inputs, out);
    }
    #[inline]
    fn derivative(
        &mut self,
        t: f64,
        x: &[f64],
        inputs: &[f64],
        dx: &mut [f64],
        signals: &mut [f64],
    ) {
        self.get().derivative(t, x, inputs, dx, signals);
    }
    fn sigma(&self) -> Option<f64> {
        self.get_ref().sigma()
    }
    fn has_events(&self) -> bool {
        self.get_ref().has_events()
    }
    fn next_event_time(&self) -> Option<f64> {
        self.get_ref().next_event_time()
    }
    fn event(&mut self, t: f64, x: &mut [f64]) -> Result<(), EventError> {
        self.get().event(t, x)
    }
    fn crossing(
        &mut self,
        t0: f64,
        x0: &[f64],
        t1: f64,
        x1: &[f64],
    ) -> Result<Option<f64>, EventError> {
        self.get().crossing(t0, x0, t1, x1)
    }
    fn accepted(&mut self) {
        self.get().accepted();
    }
    fn step_completed(&mut self, t: f64, x: &[f64]) -> Result<bool, EventError> {
        self.get().step_completed(t, x)
    }
    fn nominals(&self) -> Option<Vec<f64>> {
        self.get_ref().nominals()
    }
    fn discrete_state(&self) -> Result<Option<Vec<u8>>, crate::element::DiscreteStateError> {
        self.get_ref().discrete_state()
    }
    fn restore_discrete_state(
        &mut self,
        bytes: &[u8],
    ) -> Result<(), crate::element::DiscreteStateError> {
        self.get().restore_discrete_state(bytes)
    }
}

/// A participant's changes still to come, applied as the run reaches their steps.
pub struct Pending<'c> {
    changes: &'c [Change],
    next: usize,
}

impl<'c> Pending<'c> {
    pub fn new(changes: &'c [Change]) -> Self {
        Self { changes, next: 0 }
    }

    /// A run resumed at step `first`: the element changes up to it are applied (the state
    /// already has its changes), the rest stay pending.
    pub fn resume_at(&mut self, first: u64, element: &mut Switchable<'_>) {
        while let Some(c) = self.changes.get(self.next)
            && c.step <= first
        {
            if let Some(config) = &c.element
                && let Some(new) = config.build()
            {
                element.replace(new);
            }
            self.next += 1;
        }
    }

    /// The step of the next change still to come.
    pub fn next_step(&self) -> Option<u64> {
        self.changes.get(self.next).map(|c| c.step)
    }

    /// Applies the changes of `step` (called at the boundary before its first stage).
    #[inline]
    pub fn at(
        &mut self,
        step: u64,
        element: &mut Switchable<'_>,
        x: &mut [f64],
        stage_x: &mut [f64],
    ) {
        while let Some(c) = self.changes.get(self.next)
            && c.step == step
        {
            apply(c, element, x, stage_x);
            self.next += 1;
        }
    }
}
