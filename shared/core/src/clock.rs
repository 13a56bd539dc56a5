//! The one stage clock: the sequence of lock-step commands of a run, derived from the
//! method (stages per step, stage times) and the schedule (rounds per stage, each
//! participant's [`Plan`]). The in-process reference walks its stages, the coordinator issues
//! its rounds, every participant waits for its own rounds, `check-agent` and the floor
//! benchmark script theirs; none of them writes the step/stage/round loop again.
//!
//! The sequence (docs/protocol.md §5): setup is seq 1 (to everyone), prime seq 2 (to the
//! group of the final round), then for every step k = 0..=steps and stage s (only s = 1 when
//! k = steps: the final evaluation, for the last record) the rounds r = 1..=F with consecutive
//! seqs, then exit (to everyone). The seq of a round is therefore the closed form
//! `3 + ((S·k + s − 1)·F + r − 1)` with S stages per step: participants in any language can
//! compute what they must see next, and stop with an error on anything else.

use crate::method::Method;
use crate::schedule::Plan;

/// What a command asks for (the barrier's `cmd_op` word holds these values).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Op {
    /// Connect every port, then report.
    Setup = 1,
    /// Level-0 participants publish their outputs of step 0, stage 1.
    Prime = 2,
    /// One round of one stage.
    Round = 3,
    /// Drop every port and exit.
    Exit = 4,
    /// Adaptive methods only, after the last stage of an attempt: apply the coordinator's
    /// [`crate::step_control::Decision`] (commit or drop the attempt), then level-0
    /// participants publish their outputs of the next attempt's stage 1 (as for prime).
    Decide = 5,
}

impl Op {
    /// The op of a `cmd_op` word, if it is one.
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            1 => Self::Setup,
            2 => Self::Prime,
            3 => Self::Round,
            4 => Self::Exit,
            5 => Self::Decide,
            _ => return None,
        })
    }
}

/// One command: its seq and its tag (step, stage, round; zero where they do not apply).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Command {
    pub seq: u64,
    pub op: Op,
    pub step: u64,
    pub stage: u32,
    pub round: u32,
}

/// Whom a command wakes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wake {
    /// Every wake group (setup, exit); participants wait for it on group 0.
    Everyone,
    /// The wake group of this round (1-based).
    Group(usize),
}

impl Wake {
    /// The group a participant waits on for a command with this wake.
    pub fn group(self) -> usize {
        match self {
            Self::Everyone => 0,
            Self::Group(g) => g,
        }
    }
}

/// Seq of the setup command.
pub const SETUP_SEQ: u64 = 1;
/// Seq of the prime command.
pub const PRIME_SEQ: u64 = 2;
/// Seq of the first round of the run.
const FIRST_ROUND_SEQ: u64 = 3;

/// The setup command, the same for every run: it is sent before the hellos decide the
/// schedule.
pub fn setup_command() -> Command {
    Command {
        seq: SETUP_SEQ,
        op: Op::Setup,
        step: 0,
        stage: 0,
        round: 0,
    }
}

/// One stage of the run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stage {
    /// Step k (0-based).
    pub step: u64,
    /// Stage s (1-based).
    pub stage: u32,
    /// `t = (k + c_s)·h`.
    pub t: f64,
    /// Stage 1 of step `steps`: only outputs, derivatives and the last record, no update.
    pub final_evaluation: bool,
    /// The last stage of its step (the last stage of the tableau, or the final evaluation).
    pub last_of_step: bool,
    /// A row evaluation between an accepted step's ends ([`Attempt::after`]): outputs and
    /// signals on the interpolated state, recorded; its derivative changes nothing.
    pub row: bool,
}

impl Stage {
    /// After this stage the participants report their error parts and events: the last
    /// stage of an attempted step (not of a final or row evaluation).
    pub fn reports(&self) -> bool {
        self.last_of_step && !self.final_evaluation && !self.row
    }

    /// This stage only evaluates (the final evaluation, a row): no stage state follows it.
    pub fn evaluates_only(&self) -> bool {
        self.final_evaluation || self.row
    }
}

/// One round of one stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Round {
    pub seq: u64,
    pub stage: Stage,
    /// Round r (1-based) of the stage.
    pub round: u32,
    /// The last round of its stage.
    pub last_of_stage: bool,
}

impl Round {
    /// The command the coordinator issues for this round.
    pub fn command(&self) -> Command {
        Command {
            seq: self.seq,
            op: Op::Round,
            step: self.stage.step,
            stage: self.stage.stage,
            round: self.round,
        }
    }

    /// The wake group of this round.
    pub fn wake(&self) -> Wake {
        Wake::Group(self.round as usize)
    }
}

/// The iterator of [`Clock::stages`].
#[derive(Clone, Debug)]
pub struct Stages {
    clock: Clock,
    /// (step, stage) of the next stage, `None` after the final evaluation.
    next: Option<(u64, u32)>,
}

impl Iterator for Stages {
    type Item = Stage;

    #[inline]
    fn next(&mut self) -> Option<Stage> {
        let (step, stage) = self.next?;
        let s = self.clock.stage(step, stage);
        self.next = if s.final_evaluation {
            None
        } else if stage < self.clock.stages {
            Some((step, stage + 1))
        } else {
            Some((step + 1, 1))
        };
        Some(s)
    }
}

/// The iterator of [`Clock::rounds_of`]: per stage, the participant's wake rounds in order.
#[derive(Clone, Debug)]
pub struct ParticipantRounds {
    clock: Clock,
    /// The wake rounds (1-based, ascending), `count` of them.
    wake: [u32; 2],
    count: usize,
    /// Index into `wake` of the next round to yield.
    next: usize,
    /// The stage of the next round, `None` after the final evaluation.
    stage: Option<Stage>,
    /// The stage's position in the run (0 for the first): its rounds' seqs follow from it.
    stage_index: u64,
}

impl ParticipantRounds {
    /// The stage of the next round it yields (`None` after the final evaluation): after the
    /// last wake round of a stage, [`Clock::next_stage`] of that stage, already formed.
    #[inline]
    pub fn upcoming(&self) -> Option<Stage> {
        self.stage
    }
}

impl Iterator for ParticipantRounds {
    type Item = Round;

    // Always inlined into the participant's stage loop, which calls it once per wake.
    #[inline(always)]
    fn next(&mut self) -> Option<Round> {
        let stage = self.stage?;
        let r = self.wake[self.next];
        let rounds = self.clock.rounds;
        let round = Round {
            seq: FIRST_ROUND_SEQ + self.stage_index * u64::from(rounds) + u64::from(r - 1),
            stage,
            round: r,
            last_of_stage: r == rounds,
        };
        self.next += 1;
        if self.next == self.count {
            self.next = 0;
            self.stage = self.clock.next_stage(&stage);
            self.stage_index += 1;
        }
        Some(round)
    }
}

/// The most stages a method has (Dormand–Prince's seven).
const MAX_STAGES: usize = 7;

/// The stage clock of one run: `steps` steps of `h` with `rounds` rounds per stage.
#[derive(Clone, Copy, Debug)]
pub struct Clock {
    method: Method,
    /// The method's stages per step.
    stages: u32,
    steps: u64,
    rounds: u32,
    h: f64,
    /// The first step of the run: 0, or the step a resumed run continues from.
    first: u64,
    /// `c_s` of stage s at `offsets[s - 1]` ([`Method::offset`], the same division), looked
    /// up once here: every participant forms its next stage's time on its hot path.
    offsets: [f64; MAX_STAGES],
}

impl Clock {
    /// The same run continued from step `first` (a checkpoint's): its stages start at
    /// stage 1 of step `first`, the prime is tagged with it, and the seqs still count from 3
    /// (the closed form of [`Self::round_seq`] with `k - first` for `k`).
    pub fn starting_at(mut self, first: u64) -> Self {
        assert!(first <= self.steps, "a run resumes inside its steps");
        self.first = first;
        self
    }

    /// The first step of the run (0 unless resumed).
    pub fn first_step(&self) -> u64 {
        self.first
    }

    /// `rounds` is the schedule's rounds per stage (at least 1).
    pub fn new(method: Method, steps: u64, rounds: u32, h: f64) -> Self {
        assert!(rounds >= 1, "a stage has at least one round");
        let stages = method.stages();
        assert!(
            stages as usize <= MAX_STAGES,
            "a method has at most {MAX_STAGES} stages"
        );
        Self {
            method,
            stages,
            steps,
            rounds,
            h,
            first: 0,
            offsets: std::array::from_fn(|i| {
                if i < stages as usize {
                    method.offset(i as u32 + 1)
                } else {
                    0.0
                }
            }),
        }
    }

    pub fn method(&self) -> Method {
        self.method
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Rounds per stage.
    pub fn rounds_per_stage(&self) -> u32 {
        self.rounds
    }

    /// Stage `stage` of step `step`.
    #[inline]
    pub fn stage(&self, step: u64, stage: u32) -> Stage {
        let final_evaluation = step == self.steps;
        Stage {
            step,
            stage,
            // `Method::stage_time`'s expression with the offset looked up: the same bits.
            t: (step as f64 + self.offsets[stage as usize - 1]) * self.h,
            final_evaluation,
            last_of_step: final_evaluation || stage == self.stages,
            row: false,
        }
    }

    /// Stages in the run: every stage of every step, then the final evaluation.
    pub fn stage_count(&self) -> u64 {
        (self.steps - self.first) * u64::from(self.stages) + 1
    }

    /// The stage after `s`, `None` after the final evaluation.
    #[inline]
    pub fn next_stage(&self, s: &Stage) -> Option<Stage> {
        if s.final_evaluation {
            None
        } else if s.stage < self.stages {
            Some(self.stage(s.step, s.stage + 1))
        } else {
            Some(self.stage(s.step + 1, 1))
        }
    }

    /// Every stage of the run in order, ending with the final evaluation.
    pub fn stages(&self) -> Stages {
        Stages {
            clock: *self,
            next: Some((self.first, 1)),
        }
    }

    /// Every round of the run in order, with consecutive seqs from 3.
    pub fn rounds(&self) -> impl Iterator<Item = Round> + use<> {
        let rounds = self.rounds;
        self.stages().enumerate().flat_map(move |(i, stage)| {
            let first = FIRST_ROUND_SEQ + i as u64 * u64::from(rounds);
            (1..=rounds).map(move |r| Round {
                seq: first + u64::from(r - 1),
                stage,
                round: r,
                last_of_stage: r == rounds,
            })
        })
    }

    /// The rounds in which a participant with `plan` is woken (its output round, then its
    /// derivative round if different), in order: the rounds of [`Self::rounds`] it takes part
    /// in, computed directly rather than filtered from all of them, because every participant
    /// walks this sequence once per stage on its hot path.
    pub fn rounds_of(&self, plan: &Plan) -> ParticipantRounds {
        let mut wake = [0u32; 2];
        let mut count = 0;
        for r in plan.wake_round_pair().into_iter().flatten() {
            wake[count] = r as u32;
            count += 1;
        }
        ParticipantRounds {
            clock: *self,
            wake,
            count,
            next: 0,
            stage: (count > 0).then(|| self.stage(self.first, 1)),
            stage_index: 0,
        }
    }

    /// Seq of round `round` of stage `stage` of step `step` (the closed form of
    /// [`Self::rounds`]).
    pub fn round_seq(&self, step: u64, stage: u32, round: u32) -> u64 {
        let stages = u64::from(self.stages);
        FIRST_ROUND_SEQ
            + (((step - self.first) * stages + u64::from(stage - 1)) * u64::from(self.rounds)
                + u64::from(round - 1))
    }

    /// The setup command ([`setup_command`]).
    pub fn setup(&self) -> Command {
        setup_command()
    }

    /// The prime command (tagged step 0, stage 1: the outputs it asks for); it wakes the
    /// group of the final round, where level-0 participants wait.
    pub fn prime(&self) -> (Command, Wake) {
        let cmd = Command {
            seq: PRIME_SEQ,
            op: Op::Prime,
            step: self.first,
            stage: 1,
            round: 0,
        };
        (cmd, Wake::Group(self.rounds as usize))
    }

    /// The exit command: the first seq after the final evaluation, tagged with the step
    /// count.
    pub fn exit(&self) -> Command {
        let final_evaluation = self.stage(self.steps, 1);
        Command {
            seq: self.round_seq(final_evaluation.step, final_evaluation.stage, self.rounds) + 1,
            op: Op::Exit,
            step: self.steps,
            stage: 0,
            round: 0,
        }
    }

    /// The whole run's commands in order, each with whom it wakes.
    pub fn commands(&self) -> impl Iterator<Item = (Command, Wake)> + use<> {
        let (setup, prime, exit) = (self.setup(), self.prime(), self.exit());
        std::iter::once((setup, Wake::Everyone))
            .chain(std::iter::once(prime))
            .chain(self.rounds().map(|r| (r.command(), r.wake())))
            .chain(std::iter::once((exit, Wake::Everyone)))
    }
}

/// One attempted step of an adaptive run: its stages at `t + c_s·h` (only stage 1 for the
/// final evaluation), each in the schedule's rounds with consecutive seqs, then the decide
/// command to everyone. Attempts are numbered from 0 whether accepted or rejected, and their
/// number is the step of every tag, so tags never repeat. The attempt after one is
/// [`Attempt::next`] with the coordinator's decision; the seqs go on consecutively (the seq
/// of a round is no closed form here: participants count, as the coordinator does).
#[derive(Clone, Copy, Debug)]
pub struct Attempt {
    method: Method,
    stages: u32,
    rounds: u32,
    /// The attempt's number (the tags' step).
    pub step: u64,
    /// Its start time and step.
    pub t: f64,
    pub h: f64,
    /// Stage 1 at `t_end`: outputs, derivatives and the last row, then exit.
    pub final_evaluation: bool,
    /// A row evaluation at `t` between the ends of the accepted step before it (one stage on
    /// the interpolated state, then a decide; its `h` is that step's).
    pub row: bool,
    first_seq: u64,
}

impl Attempt {
    /// The first attempt, after setup and prime (tagged step 0 as the prime is).
    pub fn first(method: Method, rounds: u32, t: f64, h: f64, final_evaluation: bool) -> Self {
        assert!(rounds >= 1, "a stage has at least one round");
        Self {
            method,
            stages: method.stages(),
            rounds,
            step: 0,
            t,
            h,
            final_evaluation,
            row: false,
            first_seq: FIRST_ROUND_SEQ,
        }
    }

    /// The prime command of an adaptive run: [`Clock::prime`]'s, tagged attempt 0.
    pub fn prime(&self) -> (Command, Wake) {
        let cmd = Command {
            seq: PRIME_SEQ,
            op: Op::Prime,
            step: 0,
            stage: 1,
            round: 0,
        };
        (cmd, Wake::Group(self.rounds as usize))
    }

    fn stage_count(&self) -> u32 {
        if self.final_evaluation || self.row {
            1
        } else {
            self.stages
        }
    }

    /// Stage `stage` of this attempt, at `t + c_s·h`.
    #[inline]
    pub fn stage(&self, stage: u32) -> Stage {
        Stage {
            step: self.step,
            stage,
            t: self.t + self.method.offset(stage) * self.h,
            final_evaluation: self.final_evaluation,
            last_of_step: stage == self.stage_count(),
            row: self.row,
        }
    }

    /// Its stages in order.
    pub fn stages(&self) -> impl Iterator<Item = Stage> + use<> {
        let a = *self;
        (1..=a.stage_count()).map(move |s| a.stage(s))
    }

    /// Its rounds in order, with consecutive seqs.
    pub fn rounds(&self) -> impl Iterator<Item = Round> + use<> {
        let a = *self;
        let rounds = a.rounds;
        a.stages().enumerate().flat_map(move |(i, stage)| {
            let first = a.first_seq + i as u64 * u64::from(rounds);
            (1..=rounds).map(move |r| Round {
                seq: first + u64::from(r - 1),
                stage,
                round: r,
                last_of_stage: r == rounds,
            })
        })
    }

    /// The rounds in which a participant with `plan` is woken.
    pub fn rounds_of(&self, plan: &Plan) -> impl Iterator<Item = Round> + use<> {
        let (output, derivative) = (plan.output_round, plan.derivative_round);
        self.rounds().filter(move |r| {
            let r = r.round as usize;
            output == Some(r) || derivative == r
        })
    }

    /// The seq after the attempt's last round.
    fn end_seq(&self) -> u64 {
        self.first_seq + u64::from(self.stage_count()) * u64::from(self.rounds)
    }

    /// The decide command after this (not final) attempt, to everyone, tagged with the next
    /// attempt's number.
    pub fn decide(&self) -> Command {
        Command {
            seq: self.end_seq(),
            op: Op::Decide,
            step: self.step + 1,
            stage: 1,
            round: 0,
        }
    }

    /// The attempt after this one, from its decision.
    pub fn next(&self, t: f64, h: f64, final_evaluation: bool) -> Self {
        Self {
            step: self.step + 1,
            t,
            h,
            final_evaluation,
            row: false,
            first_seq: self.end_seq() + 1,
            ..*self
        }
    }

    /// The attempt the decision `d` after this one names: a row evaluation at `d.t` when
    /// `d.interpolated`, else the next attempted step (or the final evaluation).
    pub fn after(&self, d: &crate::step_control::Decision) -> Self {
        Self {
            row: d.interpolated,
            ..self.next(d.t, d.h, d.final_evaluation)
        }
    }

    /// The exit command after the final evaluation.
    pub fn exit(&self) -> Command {
        Command {
            seq: self.end_seq(),
            op: Op::Exit,
            step: self.step,
            stage: 0,
            round: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The formula of protocol 1 as it was written before the clock existed (docs/protocol.md
    /// §5; the Python package computes the same): the clock must not change a number.
    fn protocol1_round_seq(k: u64, s: u32, r: u32, rounds: u32) -> u64 {
        3 + ((k * 4 + u64::from(s - 1)) * u64::from(rounds) + u64::from(r - 1))
    }

    #[test]
    fn seqs_equal_protocol_1_for_several_plans() {
        for rounds in 1..=5u32 {
            for steps in [0u64, 1, 2, 7] {
                let clock = Clock::new(Method::default(), steps, rounds, 0.01);
                let cmds: Vec<(Command, Wake)> = clock.commands().collect();
                // Seqs are consecutive from 1.
                for (i, (c, _)) in cmds.iter().enumerate() {
                    assert_eq!(c.seq, i as u64 + 1, "rounds {rounds}, steps {steps}: {c:?}");
                }
                assert_eq!(cmds[0].0.op, Op::Setup);
                assert_eq!(cmds[1], (clock.prime().0, Wake::Group(rounds as usize)));
                let rounds_seen: Vec<Round> = clock.rounds().collect();
                assert_eq!(clock.stages().count() as u64, clock.stage_count());
                assert_eq!(
                    rounds_seen.len() as u64,
                    (4 * steps + 1) * u64::from(rounds)
                );
                for r in &rounds_seen {
                    let (k, s) = (r.stage.step, r.stage.stage);
                    assert_eq!(r.seq, protocol1_round_seq(k, s, r.round, rounds));
                    assert_eq!(r.seq, clock.round_seq(k, s, r.round));
                    assert_eq!(r.last_of_stage, r.round == rounds);
                }
                // Exit: `round_seq(steps, 2, 1)` in protocol 1.
                let exit = cmds.last().unwrap().0;
                assert_eq!(exit.op, Op::Exit);
                assert_eq!(exit.seq, protocol1_round_seq(steps, 2, 1, rounds));
                assert_eq!(exit, clock.exit());
            }
        }
    }

    /// The closed form with S = the method's stages, for every method.
    #[test]
    fn seqs_follow_the_closed_form_for_every_stage_count() {
        for method in Method::ALL {
            let s_count = u64::from(method.stages());
            for rounds in 1..=3u32 {
                let clock = Clock::new(method, 3, rounds, 0.01);
                let mut n = 0;
                for r in clock.rounds() {
                    let (k, s) = (r.stage.step, u64::from(r.stage.stage));
                    let want =
                        3 + ((s_count * k + s - 1) * u64::from(rounds) + u64::from(r.round) - 1);
                    assert_eq!(r.seq, want, "{method:?}");
                    assert_eq!(
                        r.stage.t,
                        method.stage_time(r.stage.step, r.stage.stage, 0.01)
                    );
                    n += 1;
                }
                assert_eq!(n, (s_count * 3 + 1) * u64::from(rounds), "{method:?}");
                assert_eq!(clock.exit().seq, 3 + (s_count * 3 + 1) * u64::from(rounds));
            }
        }
    }

    /// After the last wake round of a stage, `upcoming` is the clock's next stage (the
    /// participant loop takes it instead of forming it again); inside a stage it is the stage.
    #[test]
    fn upcoming_is_the_next_stage_after_a_stages_last_wake() {
        let clock = Clock::new(Method::Rk4, 3, 3, 0.01);
        for (output_round, derivative_round) in [(None, 2), (Some(1), 3), (Some(3), 3)] {
            let plan = Plan {
                level: 1,
                output_round,
                derivative_round,
            };
            let mut rounds = clock.rounds_of(&plan);
            let mut seen = 0;
            while let Some(round) = rounds.next() {
                let last = round.round as usize == derivative_round.max(output_round.unwrap_or(0));
                let want = if last {
                    clock.next_stage(&round.stage)
                } else {
                    Some(round.stage)
                };
                assert_eq!(rounds.upcoming(), want, "{plan:?} {round:?}");
                seen += 1;
            }
            assert_eq!(seen, 13 * plan.wake_rounds().len(), "{plan:?}");
        }
    }

    /// The clock's stage times, from offsets it looks up once, are `Method::stage_time`'s
    /// bits for every method, at steps and step sizes whose products round.
    #[test]
    fn stage_times_are_the_methods_bits() {
        for method in Method::ALL {
            for h in [0.01, 1.0 / 3.0, 7e-5] {
                let clock = Clock::new(method, 1_000_003, 2, h);
                for step in [0, 1, 17, 999_999, 1_000_003] {
                    for stage in 1..=method.stages() {
                        let t = clock.stage(step, stage).t;
                        let want = method.stage_time(step, stage, h);
                        assert_eq!(t.to_bits(), want.to_bits(), "{method:?} {h} {step} {stage}");
                    }
                }
            }
        }
    }

    #[test]
    fn stages_walk_every_step_then_the_final_evaluation() {
        let h = 0.1;
        let clock = Clock::new(Method::default(), 2, 1, h);
        let stages: Vec<Stage> = clock.stages().collect();
        let tags: Vec<(u64, u32)> = stages.iter().map(|s| (s.step, s.stage)).collect();
        assert_eq!(
            tags,
            vec![
                (0, 1),
                (0, 2),
                (0, 3),
                (0, 4),
                (1, 1),
                (1, 2),
                (1, 3),
                (1, 4),
                (2, 1)
            ]
        );
        // t = (k + c_s)·h, computed as the stage loops always did.
        let c = [0.0, 0.5, 0.5, 1.0];
        for s in &stages {
            let expected = (s.step as f64 + c[s.stage as usize - 1]) * h;
            assert_eq!(s.t.to_bits(), expected.to_bits());
        }
        let last: Vec<bool> = stages.iter().map(|s| s.last_of_step).collect();
        assert_eq!(
            last,
            vec![false, false, false, true, false, false, false, true, true]
        );
        assert!(stages[..8].iter().all(|s| !s.final_evaluation));
        assert!(stages[8].final_evaluation);
        assert_eq!(clock.next_stage(&stages[8]), None);
    }

    /// The direct iterator yields exactly the rounds of the whole sequence the plan takes
    /// part in, for every shape of plan, method, and a resumed run.
    #[test]
    fn a_participants_rounds_are_the_runs_rounds_it_takes_part_in() {
        for method in [Method::Rk4, Method::Euler, Method::Heun] {
            for first in [0, 2] {
                let clock = Clock::new(method, 4, 3, 0.01).starting_at(first);
                for output_round in [None, Some(1), Some(2), Some(3)] {
                    for derivative_round in 1..=3 {
                        let plan = Plan {
                            level: 1,
                            output_round,
                            derivative_round,
                        };
                        let wakes = plan.wake_rounds();
                        let filtered: Vec<Round> = clock
                            .rounds()
                            .filter(|r| wakes.contains(&(r.round as usize)))
                            .collect();
                        let direct: Vec<Round> = clock.rounds_of(&plan).collect();
                        assert_eq!(direct, filtered, "{method:?} from {first}, {plan:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn a_participant_wakes_in_its_output_and_derivative_rounds_only() {
        let clock = Clock::new(Method::default(), 1, 3, 0.01);
        let plan = Plan {
            level: 1,
            output_round: Some(1),
            derivative_round: 3,
        };
        let mine: Vec<(u64, u32, u32)> = clock
            .rounds_of(&plan)
            .map(|r| (r.stage.step, r.stage.stage, r.round))
            .collect();
        assert_eq!(mine.len(), 5 * 2);
        assert_eq!(&mine[..4], &[(0, 1, 1), (0, 1, 3), (0, 2, 1), (0, 2, 3)]);
        let level0 = Plan {
            level: 0,
            output_round: None,
            derivative_round: 3,
        };
        assert!(clock.rounds_of(&level0).all(|r| r.round == 3));
        let own_round = Plan {
            level: 2,
            output_round: Some(2),
            derivative_round: 2,
        };
        assert_eq!(clock.rounds_of(&own_round).count(), 5);
    }

    #[test]
    fn wakes_name_the_groups_participants_wait_on() {
        let clock = Clock::new(Method::default(), 3, 2, 0.01);
        for (cmd, wake) in clock.commands() {
            let group = match cmd.op {
                Op::Setup | Op::Exit | Op::Decide => 0,
                Op::Prime => 2,
                Op::Round => cmd.round as usize,
            };
            assert_eq!(wake.group(), group, "{cmd:?}");
        }
        for v in 1..=5 {
            assert_eq!(Op::from_u32(v).map(|o| o as u32), Some(v));
        }
        assert_eq!(Op::from_u32(6), None);
    }

    /// Attempts: seqs consecutive from 3 through every attempt's rounds and decide commands
    /// to the exit, stage times `t + c_s·h`, tags numbering the attempts.
    #[test]
    fn attempts_count_seqs_through_their_rounds_and_decisions() {
        let method = Method::Dopri5;
        let rounds = 2;
        let a0 = Attempt::first(method, rounds, 0.0, 0.1, false);
        assert_eq!(a0.prime().0.seq, PRIME_SEQ);
        let mut seqs: Vec<u64> = a0.rounds().map(|r| r.seq).collect();
        assert_eq!(seqs.len() as u32, method.stages() * rounds);
        let d = a0.decide();
        assert_eq!((d.op, d.step), (Op::Decide, 1));
        seqs.push(d.seq);
        let a1 = a0.next(0.1, 0.05, false);
        seqs.extend(a1.rounds().map(|r| r.seq));
        seqs.push(a1.decide().seq);
        let last = a1.next(0.15, 0.0, true);
        assert_eq!(last.stages().count(), 1);
        seqs.extend(last.rounds().map(|r| r.seq));
        seqs.push(last.exit().seq);
        let expected: Vec<u64> = (3..3 + seqs.len() as u64).collect();
        assert_eq!(seqs, expected);
        assert_eq!(a1.stage(2).t, 0.1 + 0.2 * 0.05);
        assert!(a1.rounds().all(|r| r.stage.step == 1));
    }
}
