//! Step-size control of the adaptive methods (`bs32`, `dopri5`): the settings a topology
//! gives, and the one [`Controller`] that decides, after every attempted step, whether it is
//! accepted and which step comes next. The in-process reference and the multi-process
//! coordinator both call it with the same error sum, so both modes take the same steps.
//!
//! The error norm is the weighted RMS over every state of every participant,
//!
//! ```text
//! err = sqrt( (1/n) Σ_p Σ_i ( e_i / (atol + rtol · max(|x_i|, |x̃_i|)) )² )
//! ```
//!
//! with `e = h Σ_j (b_j − b̂_j) K_j` ([`crate::method::Workspace::error_part`] is one
//! participant's inner sum). The outer sum runs over participants in index order, whatever
//! process or host computed each part, so the norm does not depend on how the network is
//! split. The step-size rule is the standard one of Hairer, Nørsett and Wanner (*Solving
//! Ordinary Differential Equations I*, §II.4): `h_new = h · min(FACTOR_MAX, max(FACTOR_MIN,
//! SAFETY · err^(−1/(q+1))))` with q the lower order of the pair, and no growth on the step
//! after a rejection.
//!
//! Rows stay on the uniform grid of the fixed-step methods (`k·h`, `h` the topology's step,
//! `k` a multiple of `record_every`), so trajectory.csv's `t` column is the one `rk4` writes.
//! With dense output (the default, [`StepControl::dense`]) the steps do not care where the
//! rows are: after an accepted step the coordinator names each row time strictly inside it
//! ([`Controller::rows_inside`]), and every participant records there from the method's
//! continuous extension ([`crate::method::Dense`]). Without it, and for the rows a checkpoint
//! is taken at ([`StepControl::land_every`]), a step never passes the row's time: it is
//! shortened to end exactly there, and the row is the state the method computed at it.

use crate::method::Method;
use crate::record::{is_recorded, step_time};

/// Safety factor of the step-size rule.
pub const SAFETY: f64 = 0.9;
/// The smallest factor a step may shrink by.
pub const FACTOR_MIN: f64 = 0.2;
/// The largest factor a step may grow by.
pub const FACTOR_MAX: f64 = 5.0;

/// `[simulation]` settings of an adaptive method.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepControl {
    /// Relative tolerance (`rtol`).
    pub rtol: f64,
    /// Absolute tolerance (`atol`).
    pub atol: f64,
    /// The first attempted step (`h0`; the topology's `h` unless written).
    pub h0: f64,
    /// No step is larger (`h_max`; `t_end` unless written).
    pub h_max: f64,
    /// A run whose step would have to be smaller fails (`h_min`; 1e-12 unless written).
    pub h_min: f64,
    /// Rows between step ends come from the continuous extension (`dense_output`, default
    /// true); false: every step ends on every row.
    pub dense: bool,
    /// With dense output, steps still end exactly on every multiple of this many grid steps
    /// (a run's `--checkpoint-every`: a checkpoint holds a state the method computed, not an
    /// interpolated one). Part of what the run computes, so a checkpoint carries it.
    pub land_every: Option<u64>,
}

impl StepControl {
    /// The settings of a run that wrote none: rtol = atol = 1e-6, the first step `h`, no step
    /// larger than the horizon, none smaller than 1e-12.
    pub fn defaults(h: f64, t_end: f64) -> Self {
        Self {
            rtol: 1e-6,
            atol: 1e-6,
            h0: h,
            h_max: t_end.max(h),
            h_min: 1e-12,
            dense: true,
            land_every: None,
        }
    }
}

/// The grid rows are written on: the topology's `h`, `record_every` and step count.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    pub h: f64,
    pub record_every: u64,
    pub steps: u64,
}

impl Grid {
    /// The next recorded step after `k`.
    pub fn next_recorded(&self, k: u64) -> u64 {
        let mut next = (k / self.record_every + 1) * self.record_every;
        if next > self.steps {
            next = self.steps;
        }
        debug_assert!(is_recorded(next, self.record_every, self.steps));
        next
    }
}

/// What the controller decided after an attempt: everyone applies it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decision {
    /// The attempt's result becomes the committed state; otherwise it is dropped.
    pub accepted: bool,
    /// The next attempt's stage 1 is the row of this grid step.
    pub record: Option<u64>,
    /// The next attempt is the final evaluation (stage 1 of `t_end`, for the last row).
    pub final_evaluation: bool,
    /// The next attempt's start time and step. For a row evaluation (`interpolated`): the
    /// row's time and the length of the accepted step it lies in.
    pub t: f64,
    pub h: f64,
    /// The next attempt is a row evaluation at `t` inside the accepted step (grid step
    /// `record`), from the continuous extension; the step's acceptance (event mode, scheduled
    /// changes) waits for the first decision that is not one.
    pub interpolated: bool,
}

/// One attempted step of an adaptive run, as the controller decided it (a row of steps.csv).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Attempted {
    /// The attempt's start time and step.
    pub t: f64,
    pub h: f64,
    /// Its weighted RMS error norm (accepted when at most 1).
    pub error: f64,
    pub accepted: bool,
}

/// Counters of a finished adaptive run, for summary.json.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepStats {
    pub accepted: u64,
    pub rejected: u64,
    pub h_smallest: f64,
    pub h_largest: f64,
}

/// The step would have to be smaller than `h_min`.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error(
    "the step size fell below h_min = {h_min} at t = {t} (the error estimate wants h = {h}); loosen rtol/atol or lower h_min"
)]
pub struct StepTooSmall {
    pub t: f64,
    pub h: f64,
    pub h_min: f64,
}

/// How close to a step's end an event counts as at that end: a relative 1e-12 (at least
/// 1e-12 absolute), far below any step and far above the rounding of `t + h`, so that an event
/// on a grid time ends the step on the grid and no sliver of a step is left before or after it.
pub fn event_tolerance(t: f64) -> f64 {
    1e-12 * t.abs().max(1.0)
}

/// How closely a state event (an event indicator's sign change) is located: a step whose
/// crossing estimate lies within a relative 1e-10 of its end ends at the event.
pub fn locate_tolerance(t: f64) -> f64 {
    1e-10 * t.abs().max(1.0)
}

/// Whether an element whose next event time is `next` has its event at the end `t` of an
/// accepted attempt. Participants and the coordinator decide it with this one predicate on
/// the same numbers (the reported time and the decision's `t`), so they agree bit for bit.
/// The event time itself is the element's: event mode runs at exactly the time it asked for
/// (FMI's time events), which differs from `t` by the tolerance at most.
pub fn event_due(next: Option<f64>, t: f64) -> Option<f64> {
    next.filter(|&e| e <= t + event_tolerance(t))
}

/// The earliest of the participants' next event times, a min-reduction (so it does not depend
/// on the order or the split of the participants).
pub fn earliest(times: impl IntoIterator<Item = Option<f64>>) -> Option<f64> {
    times
        .into_iter()
        .flatten()
        .fold(None, |m: Option<f64>, e| Some(m.map_or(e, |m| m.min(e))))
}

/// The controller of one run stepped attempt by attempt: an adaptive method's, or a fixed-step
/// method's when an element has events (then every attempt is accepted, each is one grid
/// step, and a step with an event in it is cut there and finished by a second attempt).
#[derive(Clone, Debug)]
pub struct Controller {
    control: StepControl,
    grid: Grid,
    /// A fixed-step method: no error estimate, steps of the grid's `h`.
    fixed: bool,
    /// `1 / (q + 1)`, q the embedded order.
    exponent: f64,
    /// Start of the current attempt.
    t: f64,
    /// Step of the current attempt.
    h: f64,
    /// The step the error estimate asks for (the attempt's may be shorter, to end on the grid).
    wanted: f64,
    /// The grid step the current attempt ends on, if it does.
    lands_on: Option<u64>,
    /// The event time the current attempt ends at, if it does (and not on the grid).
    at_event: Option<f64>,
    /// The grid step the next attempt landing on the grid ends on: the next row's for an
    /// adaptive method, the next step for a fixed one.
    target: u64,
    /// The earliest next event time the participants reported.
    next_event: Option<f64>,
    /// A state event's estimated time the next attempt ends at (located by rejecting and
    /// shortening the step).
    crossing_at: Option<f64>,
    /// A state event is known to lie before this time (the end of an attempt that saw it).
    bracket: Option<f64>,
    after_reject: bool,
    stats: StepStats,
    /// The weighted RMS error norm of the last attempt decided (0 for a fixed-step method).
    last_error: f64,
    /// Grid steps with scheduled events (`[[event]]`), ascending: a step ends exactly on each.
    event_steps: Vec<u64>,
    /// Rows between step ends are interpolated (an adaptive method with dense output).
    dense: bool,
}

/// What a controller carries from one step boundary to the rest of the run: the part of its
/// state a checkpoint holds, so that a run resumed at a grid step takes the steps the
/// uninterrupted run took from there. Its start time is the step's, its next attempt is
/// planned from these on resume exactly as after the accepted step that landed there.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Carried {
    /// The step the error estimate asks for.
    pub wanted: f64,
    /// The last decided attempt was rejected (no growth on the next accepted one).
    pub after_reject: bool,
    /// The weighted RMS error norm of the last decided attempt.
    pub last_error: f64,
    pub accepted: u64,
    pub rejected: u64,
    pub h_smallest: f64,
    pub h_largest: f64,
    /// The earliest next event time the participants reported.
    pub next_event: Option<f64>,
    /// A state event's estimate the next attempt ends at, and the bound of its search.
    pub crossing_at: Option<f64>,
    pub bracket: Option<f64>,
    /// The run's [`StepControl::land_every`]: a run resumed from this state lands where the
    /// uninterrupted one did.
    pub land_every: Option<u64>,
}

impl Controller {
    /// The controller of a run of `method` from grid step `first` (0, or a checkpoint's).
    pub fn new(method: Method, control: StepControl, grid: Grid, first: u64) -> Self {
        let q = method
            .tableau()
            .embedded
            .map_or(method.order(), |e| e.order);
        let fixed = !method.is_adaptive();
        let mut c = Self {
            control,
            grid,
            fixed,
            exponent: 1.0 / f64::from(q + 1),
            t: step_time(first, grid.h),
            h: 0.0,
            wanted: if fixed {
                grid.h
            } else {
                control.h0.clamp(control.h_min, control.h_max)
            },
            lands_on: None,
            at_event: None,
            target: 0,
            next_event: None,
            crossing_at: None,
            bracket: None,
            after_reject: false,
            stats: StepStats {
                accepted: 0,
                rejected: 0,
                h_smallest: f64::INFINITY,
                h_largest: 0.0,
            },
            last_error: 0.0,
            event_steps: Vec::new(),
            dense: !fixed && control.dense,
        };
        c.target = c.next_target(first);
        c.plan();
        c
    }

    /// The same controller whose steps also end exactly on each grid step of `steps` (the
    /// steps of scheduled events; any order, duplicates allowed), replanned from its start.
    pub fn with_event_steps(mut self, steps: impl IntoIterator<Item = u64>) -> Self {
        let mut steps: Vec<u64> = steps.into_iter().collect();
        steps.sort_unstable();
        steps.dedup();
        self.event_steps = steps;
        let first = (self.t / self.grid.h).round() as u64;
        self.target = self.next_target(first);
        self.plan();
        self
    }

    /// What [`Self::resume`] continues from, at the grid step this controller's last
    /// accepted attempt landed on.
    pub fn carried(&self) -> Carried {
        Carried {
            wanted: self.wanted,
            after_reject: self.after_reject,
            last_error: self.last_error,
            accepted: self.stats.accepted,
            rejected: self.stats.rejected,
            h_smallest: self.stats.h_smallest,
            h_largest: self.stats.h_largest,
            next_event: self.next_event,
            crossing_at: self.crossing_at,
            bracket: self.bracket,
            land_every: self.control.land_every,
        }
    }

    /// The controller at grid step `first` of a run resumed there with what the checkpoint
    /// `carried`: planned as after the accepted attempt that landed on `first`.
    pub fn resume(mut self, first: u64, carried: &Carried) -> Self {
        self.t = step_time(first, self.grid.h);
        self.wanted = carried.wanted;
        self.after_reject = carried.after_reject;
        self.last_error = carried.last_error;
        self.stats = StepStats {
            accepted: carried.accepted,
            rejected: carried.rejected,
            h_smallest: carried.h_smallest,
            h_largest: carried.h_largest,
        };
        self.next_event = carried.next_event;
        self.crossing_at = carried.crossing_at;
        self.bracket = carried.bracket;
        self.control.land_every = carried.land_every;
        self.target = self.next_target(first);
        self.plan();
        self
    }

    /// The current attempt's start time and step.
    pub fn attempt(&self) -> (f64, f64) {
        (self.t, self.h)
    }

    /// The weighted RMS error norm of the attempt [`Self::decide`] last decided on.
    pub fn last_error(&self) -> f64 {
        self.last_error
    }

    /// The counters so far (`h_smallest`/`h_largest` of accepted steps).
    pub fn stats(&self) -> StepStats {
        self.stats
    }

    /// The grid step after `k` an attempt must not pass: the next row's (the next step for
    /// a fixed-step method) or the next scheduled event's, whichever comes first.
    fn next_target(&self, k: u64) -> u64 {
        let grid = if self.fixed {
            (k + 1).min(self.grid.steps)
        } else if self.dense {
            match self.control.land_every {
                Some(every) => ((k / every + 1) * every).min(self.grid.steps),
                None => self.grid.steps,
            }
        } else {
            self.grid.next_recorded(k)
        };
        let i = self.event_steps.partition_point(|&e| e <= k);
        self.event_steps.get(i).map_or(grid, |&e| e.min(grid))
    }

    /// The next attempt's step: the wanted one, or shorter to end on the next grid time (a
    /// step within 1e-9 of it is stretched there, so no sliver of a step follows) or at the
    /// earliest event before it.
    fn plan(&mut self) {
        let end = step_time(self.target, self.grid.h);
        self.at_event = None;
        if let Some(e) = earliest([self.next_event, self.crossing_at, self.bracket])
            && e > self.t + event_tolerance(self.t)
            && e < end - event_tolerance(end)
        {
            let left = e - self.t;
            if self.wanted >= left * (1.0 - 1e-9) {
                self.h = left;
                self.at_event = Some(e);
            } else {
                self.h = self.wanted;
            }
            self.lands_on = None;
            return;
        }
        let left = end - self.t;
        if self.fixed && self.target > 0 && self.t == step_time(self.target - 1, self.grid.h) {
            // A whole grid step, with the grid's own h: the stage times of a fixed-step run.
            self.h = self.grid.h;
            self.lands_on = Some(self.target);
        } else if self.wanted >= left * (1.0 - 1e-9) {
            self.h = left;
            self.lands_on = Some(self.target);
        } else {
            self.h = self.wanted;
            self.lands_on = None;
        }
    }

    /// Decides on the current attempt from `sum`, the sum over participants (in index order)
    /// of their [`crate::method::Workspace::error_part`], `n`, the number of states, and
    /// `next_event`, the [`earliest`] next event time the participants reported with it. An
    /// attempt that passes an event it was not planned to end at (an event update set it
    /// after the plan) is rejected and redone up to the event. `crossing` is the earliest
    /// state-event estimate the participants reported (an event indicator changed sign over
    /// the attempt): unless it lies within [`locate_tolerance`] of the attempt's end, the
    /// attempt is rejected and the next one ends at the estimate (regula falsi on the step,
    /// the crossing bracketed by this end), so the event is located by rejecting and
    /// shortening the step; an accepted attempt with a crossing ends at its state event. A
    /// fixed-step method accepts every other attempt.
    pub fn decide(
        &mut self,
        sum: f64,
        n: usize,
        next_event: Option<f64>,
        crossing: Option<f64>,
    ) -> Result<Decision, StepTooSmall> {
        let err = if self.fixed || n == 0 {
            0.0
        } else {
            (sum / n as f64).sqrt()
        };
        self.last_error = err;
        let shrink = |err: f64| {
            if err.is_nan() {
                FACTOR_MIN
            } else {
                SAFETY * err.powf(-self.exponent)
            }
        };
        let h = self.h;
        let end = self.t + h;
        let passed = next_event.is_some_and(|e| {
            e > self.t + event_tolerance(self.t) && e < end - event_tolerance(end)
        });
        self.next_event = next_event;
        let located = crossing.is_some_and(|c| end - c <= locate_tolerance(end));
        let unlocated = crossing.is_some() && !located;
        if err <= 1.0 && !passed && !unlocated {
            let mut factor = if err == 0.0 {
                FACTOR_MAX
            } else {
                shrink(err).clamp(FACTOR_MIN, FACTOR_MAX)
            };
            if self.after_reject {
                factor = factor.min(1.0);
            }
            self.stats.accepted += 1;
            self.stats.h_smallest = self.stats.h_smallest.min(h);
            self.stats.h_largest = self.stats.h_largest.max(h);
            self.after_reject = false;
            // A step shortened to end on the grid or at an event says little about the step
            // wanted after it.
            if !self.fixed {
                let proposed = h * factor;
                self.wanted = if self.lands_on.is_some() || self.at_event.is_some() {
                    self.wanted.max(proposed)
                } else {
                    proposed
                }
                .clamp(self.control.h_min, self.control.h_max);
            }
            let lands_on = self.lands_on;
            match (lands_on, self.at_event) {
                (Some(k), _) => {
                    self.t = step_time(k, self.grid.h);
                    if k < self.grid.steps {
                        self.target = self.next_target(k);
                    }
                }
                (None, Some(e)) => self.t = e,
                (None, None) => self.t += h,
            }
            self.crossing_at = None;
            if located || (self.bracket).is_some_and(|b| b <= self.t + event_tolerance(self.t)) {
                self.bracket = None;
            }
            let final_evaluation = lands_on == Some(self.grid.steps);
            if !final_evaluation {
                self.plan();
            }
            // A step that ends at an event which is exactly a row's time ends on that row too
            // (it is no row evaluation inside the step: its end is the next stage 1).
            let on_grid = lands_on.or_else(|| {
                let k = (self.t / self.grid.h).round();
                (k >= 0.0 && step_time(k as u64, self.grid.h) == self.t).then_some(k as u64)
            });
            Ok(Decision {
                accepted: true,
                record: on_grid
                    .filter(|&k| is_recorded(k, self.grid.record_every, self.grid.steps)),
                final_evaluation,
                t: self.t,
                h: self.h,
                interpolated: false,
            })
        } else {
            self.stats.rejected += 1;
            if err.is_nan() || err > 1.0 {
                self.after_reject = true;
                let wanted = h * shrink(err).clamp(FACTOR_MIN, 1.0);
                if wanted < self.control.h_min {
                    return Err(StepTooSmall {
                        t: self.t,
                        h: wanted,
                        h_min: self.control.h_min,
                    });
                }
                self.wanted = wanted.min(self.control.h_max);
            }
            if let Some(c) = crossing {
                self.bracket = Some(end);
                // At least a tolerance past the start, so every attempt makes progress.
                self.crossing_at = unlocated.then(|| c.max(self.t + locate_tolerance(self.t)));
            }
            self.plan();
            Ok(Decision {
                accepted: false,
                record: None,
                final_evaluation: false,
                t: self.t,
                h: self.h,
                interpolated: false,
            })
        }
    }

    /// The rows strictly inside the accepted attempt from `t0` over `h` (the attempt
    /// [`Self::decide`] just accepted), in time order: each a decision for a row evaluation
    /// there. None unless rows are interpolated; a row exactly at the step's end is its next
    /// attempt's stage 1 as without dense output.
    pub fn rows_inside(&self, t0: f64, h: f64) -> impl Iterator<Item = Decision> + use<> {
        let (grid, end) = (self.grid, t0 + h);
        // The row after grid step k (past the last one: none).
        let after = move |k: u64| {
            if k >= grid.steps {
                u64::MAX
            } else {
                grid.next_recorded(k)
            }
        };
        let mut k = if self.dense {
            // A row at or just before t0 (rounding can put k·h on either side), then past it.
            let mut k =
                ((t0 / grid.h).floor().max(0.0) as u64 / grid.record_every) * grid.record_every;
            while k <= grid.steps && step_time(k, grid.h) <= t0 {
                k = after(k);
            }
            k
        } else {
            u64::MAX
        };
        std::iter::from_fn(move || {
            if k > grid.steps || step_time(k, grid.h) >= end {
                return None;
            }
            let d = Decision {
                accepted: true,
                record: Some(k),
                final_evaluation: false,
                t: step_time(k, grid.h),
                h,
                interpolated: true,
            };
            k = after(k);
            Some(d)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dopri5 controller on 100 steps of 0.01 with a row every 10 steps, landing on every
    /// row (no dense output).
    fn controller(h0: f64) -> Controller {
        dense_controller(h0, false, None)
    }

    fn dense_controller(h0: f64, dense: bool, land_every: Option<u64>) -> Controller {
        let control = StepControl {
            rtol: 1e-6,
            atol: 1e-6,
            h0,
            h_max: 1.0,
            h_min: 1e-9,
            dense,
            land_every,
        };
        let grid = Grid {
            h: 0.01,
            record_every: 10,
            steps: 100,
        };
        Controller::new(Method::Dopri5, control, grid, 0)
    }

    /// With dense output the steps pass rows (ending only on the landing rows and at
    /// `t_end`), and every row is written once: interpolated strictly inside a step, or at
    /// the stage 1 of the attempt a step landed on.
    #[test]
    fn dense_output_names_every_row_once_and_lands_only_where_asked() {
        for land_every in [None, Some(40)] {
            let mut c = dense_controller(0.023, true, land_every);
            let mut rows = vec![0];
            let mut ends = vec![];
            for error in [0.3, 0.01, 0.5, 0.001].iter().cycle() {
                let (t0, h) = c.attempt();
                let d = c
                    .decide(error * error * 4.0, 4, None, None)
                    .expect("accepted");
                assert!(d.accepted);
                for row in c.rows_inside(t0, h) {
                    let k = row.record.unwrap();
                    assert!(row.interpolated && row.t > t0 && row.t < t0 + h, "{row:?}");
                    assert_eq!((row.t, row.h), (step_time(k, 0.01), h));
                    rows.push(k);
                }
                ends.push(d.t);
                rows.extend(d.record);
                if d.final_evaluation {
                    break;
                }
            }
            assert_eq!(rows, (0..=10).map(|j| j * 10).collect::<Vec<_>>());
            for k in [40u64, 80] {
                let t = step_time(k, 0.01);
                assert_eq!(ends.contains(&t), land_every.is_some(), "{k} {ends:?}");
            }
            // Steps far longer than a row: most rows are interpolated.
            assert!(ends.len() < 10, "{ends:?}");
        }
    }

    #[test]
    fn steps_land_on_every_recorded_time_and_end_at_t_end() {
        let mut c = controller(0.03);
        let mut rows = vec![0];
        loop {
            let d = c.decide(0.0, 4, None, None).expect("accepted");
            if let Some(k) = d.record {
                rows.push(k);
                assert_eq!(d.t, step_time(k, 0.01));
            }
            if d.final_evaluation {
                break;
            }
        }
        assert_eq!(rows, (0..=10).map(|j| j * 10).collect::<Vec<_>>());
    }

    #[test]
    fn a_large_error_rejects_and_shrinks_the_step_then_growth_waits_a_step() {
        let mut c = controller(0.05);
        let (t, h) = c.attempt();
        let d = c
            .decide(4.0 * 100.0, 4, None, None)
            .expect("not below h_min");
        assert!(!d.accepted);
        assert_eq!(d.t, t);
        assert!(d.h < h && d.h >= FACTOR_MIN * h);
        let d2 = c.decide(0.0, 4, None, None).expect("accepted");
        assert!(d2.accepted);
        assert!(c.attempt().1 <= d.h, "no growth right after a rejection");
        assert_eq!(c.stats().rejected, 1);
        assert_eq!(c.stats().accepted, 1);
    }

    #[test]
    fn a_step_below_h_min_fails() {
        let mut c = controller(2e-9);
        assert!(c.decide(f64::NAN, 1, None, None).is_err());
    }

    /// A fixed-step method with a time event inside step 12: the step that passes it is
    /// rejected, redone up to the event, finished by a second attempt, and the grid resumes.
    #[test]
    fn a_fixed_step_run_cuts_the_step_with_an_event_and_resumes_on_the_grid() {
        let grid = Grid {
            h: 0.1,
            record_every: 5,
            steps: 20,
        };
        let mut c = Controller::new(Method::Rk4, StepControl::defaults(0.1, 2.0), grid, 0);
        let event = Some(1.234);
        let mut ends = vec![];
        let mut rows = vec![];
        loop {
            let (t, h) = c.attempt();
            // The event is first known at the end of the attempt that passes it.
            let d = (c.decide(0.0, 2, event.filter(|&e| e > t && t > 1.15), None)).expect("fixed");
            if d.accepted {
                ends.push(d.t);
                assert!(h == 0.1 || (t - 1.234).abs() < 1e-15 || (t + h - 1.234).abs() < 1e-15);
            }
            rows.extend(d.record);
            if d.final_evaluation {
                break;
            }
        }
        assert_eq!(rows, vec![5, 10, 15, 20]);
        assert!(ends.contains(&1.234));
        assert!(ends.contains(&step_time(13, 0.1)));
        assert_eq!(ends.len(), 21);
        assert_eq!(c.stats().rejected, 1);
        assert_eq!(event_due(event, 1.234), Some(1.234));
        assert_eq!(event_due(event, 1.2), None);
    }

    /// An event within the tolerance of a grid time ends that grid step: no sliver of a step.
    #[test]
    fn an_event_on_a_grid_time_lands_on_the_grid() {
        let grid = Grid {
            h: 0.1,
            record_every: 1,
            steps: 10,
        };
        let mut c = Controller::new(Method::Rk4, StepControl::defaults(0.1, 1.0), grid, 0);
        let e = Some(0.3 + 1e-14);
        loop {
            let (t, _) = c.attempt();
            let d = c
                .decide(0.0, 1, e.filter(|&e| e > t + 1e-9), None)
                .expect("fixed");
            assert!(d.accepted);
            if d.t == step_time(3, 0.1) {
                assert_eq!(event_due(e, d.t), e);
            }
            if d.final_evaluation {
                break;
            }
        }
        assert_eq!(c.stats().accepted, 10);
        assert_eq!(earliest([None, Some(2.0), Some(1.0)]), Some(1.0));
        assert_eq!(earliest([None, None]), None);
    }

    /// A state event of z(t) = (t − 0.73)·(1 + t) (convex, so linear interpolation
    /// underestimates) with h = 0.1: located by rejecting and shortening the step, ending an
    /// accepted step within the tolerance of the root; the grid resumes after it.
    #[test]
    fn a_state_event_is_located_by_rejecting_and_shortening_the_step() {
        let grid = Grid {
            h: 0.1,
            record_every: 1,
            steps: 10,
        };
        let mut c = Controller::new(Method::Rk4, StepControl::defaults(0.1, 1.0), grid, 0);
        let z = |t: f64| (t - 0.73) * (1.0 + t);
        let mut fired = vec![];
        let mut ends = vec![];
        loop {
            let (t, h) = c.attempt();
            let (z0, z1) = (z(t), z(t + h));
            let crossing =
                (fired.is_empty() && (z0 < 0.0) != (z1 < 0.0)).then(|| t + h * z0 / (z0 - z1));
            let d = c.decide(0.0, 1, None, crossing).expect("fixed");
            if d.accepted {
                ends.push(d.t);
                if crossing.is_some() {
                    fired.push(d.t);
                }
            }
            if d.final_evaluation {
                break;
            }
        }
        assert_eq!(fired.len(), 1);
        assert!((fired[0] - 0.73).abs() < 1e-9, "located at {}", fired[0]);
        assert!(c.stats().rejected >= 1 && c.stats().rejected < 20);
        assert!(ends.contains(&step_time(8, 0.1)) && ends.last() == Some(&step_time(10, 0.1)));
    }

    /// A scheduled event's step ends a step exactly (not a row here); a controller resumed
    /// at a row from what it carried there decides as the uninterrupted one did.
    #[test]
    fn event_steps_end_a_step_and_a_resumed_controller_continues_identically() {
        // An error norm of a fifth-order local error whose scale varies with t: some steps
        // are rejected.
        let error = |t: f64, h: f64| (h / (0.02 * (1.5 + (10.0 * t).sin()))).powi(5);
        let run = |c: &mut Controller, upto: Option<u64>| {
            let mut trace = vec![];
            loop {
                let (t, h) = c.attempt();
                let e = error(t, h);
                let d = c
                    .decide(e * e * 4.0, 4, None, None)
                    .expect("not below h_min");
                trace.push((t.to_bits(), h.to_bits(), d.accepted));
                if d.final_evaluation || (upto.is_some() && d.record == upto) {
                    return trace;
                }
            }
        };
        let fresh = || controller(0.05).with_event_steps([37, 37, 12]);
        let mut whole = fresh();
        let all = run(&mut whole, None);
        assert!(whole.stats().rejected > 0 && whole.stats().accepted > 10);
        for k in [12u64, 37] {
            let te = step_time(k, 0.01);
            assert!(
                all.iter().any(|a| f64::from_bits(a.0) == te),
                "no step at {te}"
            );
        }
        let mut first = fresh();
        let head = run(&mut first, Some(50));
        let mut resumed = fresh().resume(50, &first.carried());
        let tail = run(&mut resumed, None);
        assert_eq!([head, tail].concat(), all);
        assert_eq!(resumed.stats(), whole.stats());
    }
}
