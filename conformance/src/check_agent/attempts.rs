//! The scripted coordinator of an adaptive method (protocol 2, docs/protocol.md §5a): the
//! script, not a step-size controller, decides every attempt, so that it always contains a
//! rejected one. Grid step 1 (step 0 of a one-step run) is first attempted with the full step
//! and rejected, then taken in two halves; every other grid step is one accepted attempt;
//! then the final evaluation at `t_end`. Between attempts check-agent reads the agent's error
//! part from its barrier slot, writes the decision into the barrier header and sends the
//! decide command, as a run's coordinator does.
//!
//! [`error_parts_in_process`] walks the same script on an element in this process with the
//! workspace's own `error_part`, so a test can hold an agent's reports against it.

use cosync_core::clock::{Attempt, Command, Wake};
use cosync_core::element::{
    EdgeElement, EdgeModel, Element, PlantElement, PlantModel, WiringError,
};
use cosync_core::method::{Method, Workspace};
use cosync_core::step_control::{Decision, StepControl};

use cosync_runtime::barrier::BarrierHost;
use cosync_runtime::plane::{ControlHost, DataPlane};

use super::{Agent, CheckError, H, Ports, node_wiring, scripted_input, wait};

/// What an agent got wrong in the attempts of an adaptive run.
#[derive(Debug, thiserror::Error)]
pub enum AttemptsError {
    #[error(
        "the error part the agent reported after attempt {attempt} is {part}; expected a finite number ≥ 0 (its states' share of the squared error norm, docs/protocol.md §5a)"
    )]
    ErrorPart { attempt: u64, part: f64 },
    #[error(
        "the output of attempt {retry}, stage 1 is {got:?}, that of the rejected attempt {rejected} was {rejected_output:?}: both start from the same state at the same time, so the agent did not drop the rejected attempt's state"
    )]
    Retry {
        rejected: u64,
        retry: u64,
        rejected_output: Vec<f64>,
        got: Vec<f64>,
    },
}

/// One attempt of the script and what the script decides after it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scripted {
    pub t: f64,
    pub h: f64,
    pub accepted: bool,
    /// The grid step whose row the next attempt's stage 1 writes.
    pub record: Option<u64>,
}

/// The script's tolerances: the defaults a run without `rtol`/`atol` has.
pub fn control(steps: u64) -> StepControl {
    StepControl::defaults(H, grid_time(steps))
}

fn grid_time(k: u64) -> f64 {
    k as f64 * H
}

/// The attempts of a scripted run of `steps` grid steps of h = 0.01, before its final
/// evaluation at `t_end`.
pub fn scripted(steps: u64) -> Vec<Scripted> {
    let rejected_at = if steps >= 2 { 1 } else { 0 };
    let mut out = Vec::new();
    for k in 0..steps {
        let (t, next) = (grid_time(k), Some(k + 1));
        if k == rejected_at {
            let half = H / 2.0;
            out.push(Scripted {
                t,
                h: H,
                accepted: false,
                record: None,
            });
            out.push(Scripted {
                t,
                h: half,
                accepted: true,
                record: None,
            });
            out.push(Scripted {
                t: t + half,
                h: grid_time(k + 1) - (t + half),
                accepted: true,
                record: next,
            });
        } else {
            out.push(Scripted {
                t,
                h: H,
                accepted: true,
                record: next,
            });
        }
    }
    out
}

/// The script's attempts as the clock's, the final evaluation last.
pub(super) fn clock_attempts(method: Method, rounds: u32, steps: u64) -> Vec<Attempt> {
    let list = scripted(steps);
    let mut a = match list.first() {
        Some(first) => Attempt::first(method, rounds, first.t, first.h, false),
        None => Attempt::first(method, rounds, 0.0, H, true),
    };
    let mut out = vec![a];
    for i in 0..list.len() {
        let d = decision(&list, i, steps);
        a = a.next(d.t, d.h, d.final_evaluation);
        out.push(a);
    }
    out
}

/// The script's attempts, their rounds as a run's coordinator sends them: the error part read
/// from the agent's barrier slot after an attempt's last stage, the script's decision written
/// into the barrier header, the decide command; the exit command after the final evaluation.
pub(super) fn walk<D: DataPlane>(
    ports: &mut Ports<'_, D>,
    barrier: &mut BarrierHost,
    agent: &mut Agent,
    rounds: u32,
) -> Result<Command, CheckError> {
    let (script, plan) = (ports.script, ports.plan);
    let (timeout, steps) = (script.timeout, script.steps);
    let list = scripted(steps);
    let level0 = plan.level == 0;
    let mut attempt = clock_attempts(script.method, rounds, steps)[0];
    let (prime, wake) = attempt.prime();
    barrier.send(prime, wake, u32::from(level0));
    if level0 {
        wait(barrier, agent, timeout, "attempt 0 (priming its outputs)")?;
        ports.take_output(0, 1)?;
    }
    let wake = plan.wake_rounds();
    let mut stage_index = 0;
    let mut record = Some(0);
    let mut parts = [0.0; 3];
    for i in 0.. {
        for round in attempt.rounds() {
            let st = round.stage;
            let (k, s, r) = (st.step, st.stage, round.round);
            if r == 1 {
                stage_index += 1;
                ports.publish_upto(stage_index)?;
            }
            let woken = wake.contains(&(r as usize));
            barrier.send(round.command(), round.wake(), u32::from(woken));
            if woken {
                wait(
                    barrier,
                    agent,
                    timeout,
                    &format!(
                        "attempt {k}, stage {s}, round {r} (t = {}, h = {})",
                        cosync_core::record::human_time(st.t),
                        attempt.h
                    ),
                )?;
                if plan.output_round == Some(r as usize) {
                    ports.take_output(k, s)?;
                }
                if level0 && plan.derivative_round == r as usize && !st.last_of_step {
                    ports.take_output(k, s + 1)?;
                }
            }
            if s == 1 && round.last_of_stage && record.is_some() {
                ports.take_record(k)?;
            }
        }
        if attempt.final_evaluation {
            break;
        }
        barrier.reports(&mut parts);
        let part = parts[0];
        if !(part.is_finite() && part >= 0.0) {
            return Err(CheckError::Attempts(AttemptsError::ErrorPart {
                attempt: attempt.step,
                part,
            }));
        }
        ports.seen.errors.push((attempt.step, part));
        let d = decision(&list, i, steps);
        barrier.decide(&d);
        let decide = attempt.decide();
        barrier.send(decide, Wake::Everyone, 1);
        let verdict = if d.accepted { "accepted" } else { "rejected" };
        wait(
            barrier,
            agent,
            timeout,
            &format!(
                "the decide command after attempt {} ({verdict})",
                attempt.step
            ),
        )?;
        record = d.record;
        attempt = attempt.next(d.t, d.h, d.final_evaluation);
        if level0 {
            ports.take_output(attempt.step, 1)?;
        }
    }
    retried(&ports.seen.outputs, &list)?;
    Ok(attempt.exit())
}

/// The report's line of the attempts: what the script decided and the error part the agent
/// reported after each attempt (shortest round-trip decimals, so the bits can be compared).
pub(super) fn report_line(script: &super::Script, errors: &[(u64, f64)]) -> String {
    let list = scripted(script.steps);
    let rejected = list.iter().position(|a| !a.accepted);
    let parts: Vec<String> = errors.iter().map(|(_, e)| format!("{e:?}")).collect();
    format!(
        "attempts: {} attempts of {} decided by the script{}; the decide commands answered; error parts [{}]",
        list.len(),
        script.method.name(),
        rejected.map_or_else(String::new, |r| format!(
            " (attempt {r} rejected, retried from the same state with h = {})",
            list[r + 1].h
        )),
        parts.join(", ")
    )
}

/// The retry of the rejected attempt starts from the state the rejected one started from, at
/// its time: its stage 1 output must be the rejected attempt's, bit for bit.
fn retried(outputs: &[(u64, u32, Vec<f64>)], list: &[Scripted]) -> Result<(), CheckError> {
    let Some(rejected) = list.iter().position(|a| !a.accepted) else {
        return Ok(());
    };
    let (rejected, retry) = (rejected as u64, rejected as u64 + 1);
    let stage1 = |k: u64| {
        outputs
            .iter()
            .find(|(ok, os, _)| *ok == k && *os == 1)
            .map(|o| o.2.clone())
    };
    if let (Some(a), Some(b)) = (stage1(rejected), stage1(retry))
        && !super::bits_equal(&a, &b)
    {
        return Err(CheckError::Attempts(AttemptsError::Retry {
            rejected,
            retry,
            rejected_output: a,
            got: b,
        }));
    }
    Ok(())
}

/// The decision after the script's attempt `i`.
pub(super) fn decision(list: &[Scripted], i: usize, steps: u64) -> Decision {
    let s = list[i];
    match list.get(i + 1) {
        Some(next) => Decision {
            accepted: s.accepted,
            record: s.record,
            final_evaluation: false,
            t: next.t,
            h: next.h,
            interpolated: false,
        },
        None => Decision {
            accepted: s.accepted,
            record: Some(steps),
            final_evaluation: true,
            t: grid_time(steps),
            h: 0.0,
            interpolated: false,
        },
    }
}

/// The element a node-plant check-agent run describes, built in this process with `model`:
/// the script's wiring (an exosystem, one neighbour, a Theorem 1 controller) and the initial
/// state an agent of `model` declares (the model's, then the controller's zeros).
pub fn scripted_plant<P: PlantModel>(model: P) -> Result<(PlantElement<P>, Vec<f64>), WiringError> {
    let wiring = node_wiring();
    let mut x0 = model.initial_state();
    x0.extend(&wiring.control_x0);
    Ok((PlantElement::new(model, wiring)?, x0))
}

/// The element an edge check-agent run (`--edge`) describes, built in this process with
/// `law`: between node1 and node2 (b = (-0.5, 0.5)), from the law's initial state.
pub fn scripted_edge<M: EdgeModel>(law: M) -> Result<(EdgeElement<M>, Vec<f64>), WiringError> {
    let x0 = law.initial_state();
    Ok((EdgeElement::new(law, super::EDGE_B)?, x0))
}

/// The error part an agent of `element` (initial state `x0`) reports after each attempt of
/// the script with `method`, computed here: the same inputs at the same stage times, the
/// stages through [`Workspace`], [`Workspace::error_part`] with the script's tolerances, the
/// rejected attempt dropped.
pub fn error_parts_in_process(
    element: &mut dyn Element,
    x0: &[f64],
    method: Method,
    steps: u64,
) -> Vec<f64> {
    let control = control(steps);
    let mut ws = Workspace::new(method, x0);
    ws.set_nominals(element.nominals());
    let mut outs = vec![0.0; element.output_names().len()];
    let mut sigs = vec![0.0; element.signal_names().len()];
    let mut parts = Vec::new();
    for a in scripted(steps) {
        for s in 1..=method.stages() {
            let t = a.t + method.offset(s) * a.h;
            let inputs = [scripted_input(0, t), scripted_input(1, t)];
            element.outputs(t, &ws.stage_x, &inputs, &mut outs);
            element.derivative(
                t,
                &ws.stage_x,
                &inputs,
                &mut ws.k[s as usize - 1],
                &mut sigs,
            );
            if s < method.stages() {
                ws.advance(s, a.h);
            } else {
                ws.propose(a.h);
                parts.push(ws.error_part(a.h, control.rtol, control.atol));
            }
        }
        if a.accepted {
            ws.accept();
            element.accepted();
        } else {
            ws.reject();
        }
    }
    parts
}

#[cfg(test)]
mod tests {
    use super::*;
    use cosync_core::step_control::{Controller, Grid};

    #[test]
    fn the_script_rejects_one_attempt_and_ends_on_the_grid() {
        let list = scripted(3);
        assert_eq!(list.len(), 5);
        assert_eq!(list.iter().filter(|a| !a.accepted).count(), 1);
        let a = clock_attempts(Method::Dopri5, 1, 3);
        assert_eq!(a.len(), 6);
        let last = a.last().unwrap();
        assert!(last.final_evaluation);
        assert_eq!(last.t, 3.0 * H);
        // The retry starts where the rejected attempt did, with half its step.
        assert_eq!((a[2].t, a[2].h), (a[1].t, a[1].h / 2.0));
        assert_eq!(a[3].t + a[3].h, 2.0 * H);
    }

    #[test]
    fn an_agent_plans_the_scripts_first_attempt_itself() {
        // The agent gets no first_h: its own controller must plan (0, h).
        for method in [Method::Bs32, Method::Dopri5] {
            let grid = Grid {
                h: H,
                record_every: 1,
                steps: 3,
            };
            let c = Controller::new(method, control(3), grid, 0);
            assert_eq!(c.attempt(), (0.0, H), "{method:?}");
        }
    }
}
