//! The order of work inside one RK4 stage, derived from the participants' feedthrough
//! declarations (ARCHITECTURE.md, "The lock-step protocol").
//!
//! A participant's *level* is 0 when its outputs depend on its state only, else one more
//! than the highest level among the sources of its feedthrough inputs. A stage then has
//! `W + 1` rounds, W the highest level: in round `r ≤ W` the level-r participants publish
//! their outputs of the stage; in the final round `W + 1` everyone still owing a derivative
//! computes it, and level-0 participants immediately publish their next stage's outputs, so
//! that without feedthrough one wake-up per participant per stage suffices. A participant
//! of level ≥ 1 whose inputs all come from lower levels computes its derivative in its own
//! round and sleeps through the final one. A feedthrough cycle is an algebraic loop: refused.

/// The per-stage plan of one participant.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Plan {
    pub level: usize,
    /// Round (1-based) in which it publishes its outputs of the stage; `None` for level 0,
    /// which publishes them at the end of the previous stage.
    pub output_round: Option<usize>,
    /// Round in which it computes its stage derivative.
    pub derivative_round: usize,
}

impl Plan {
    /// The rounds in which this participant is woken, ascending, without allocating: the
    /// output round (if any) and the derivative round (if different).
    pub fn wake_round_pair(&self) -> [Option<usize>; 2] {
        match self.output_round {
            Some(o) if o == self.derivative_round => [Some(o), None],
            Some(o) if o < self.derivative_round => [Some(o), Some(self.derivative_round)],
            Some(o) => [Some(self.derivative_round), Some(o)],
            None => [Some(self.derivative_round), None],
        }
    }

    /// The rounds in which this participant is woken, ascending.
    pub fn wake_rounds(&self) -> Vec<usize> {
        let mut rounds: Vec<usize> = self.output_round.into_iter().collect();
        if !rounds.contains(&self.derivative_round) {
            rounds.push(self.derivative_round);
        }
        rounds
    }
}

/// The plan of a whole run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Schedule {
    pub plans: Vec<Plan>,
    /// Rounds per stage, `W + 1`.
    pub rounds: usize,
}

impl Schedule {
    /// Participants woken in round `r` (1-based).
    pub fn woken_in(&self, r: usize) -> Vec<usize> {
        (0..self.plans.len())
            .filter(|&p| self.plans[p].wake_rounds().contains(&r))
            .collect()
    }
}

#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("algebraic loop: the feedthrough declarations form the cycle {}", cycle.join(" -> "))]
pub struct AlgebraicLoop {
    /// Participant names along the cycle, the first repeated at the end.
    pub cycle: Vec<String>,
}

/// Computes the plan from, per participant, its input sources (participant indices) and
/// which of those ports are feedthrough.
pub fn plan(
    names: &[String],
    sources: &[Vec<usize>],
    feedthrough: &[Vec<bool>],
) -> Result<Schedule, AlgebraicLoop> {
    let n = sources.len();
    // 0 = unvisited, 1 = on the stack, 2 = done.
    let mut color = vec![0u8; n];
    let mut level = vec![0usize; n];
    let mut stack: Vec<usize> = Vec::new();
    for start in 0..n {
        visit(
            start,
            sources,
            feedthrough,
            &mut color,
            &mut level,
            &mut stack,
            names,
        )?;
    }
    let max_level = level.iter().copied().max().unwrap_or(0);
    let rounds = max_level + 1;
    let plans = (0..n)
        .map(|p| {
            let all_lower = sources[p].iter().all(|&s| level[s] < level[p]);
            let own = level[p];
            Plan {
                level: own,
                output_round: (own > 0).then_some(own),
                derivative_round: if own > 0 && all_lower { own } else { rounds },
            }
        })
        .collect();
    Ok(Schedule { plans, rounds })
}

fn visit(
    p: usize,
    sources: &[Vec<usize>],
    feedthrough: &[Vec<bool>],
    color: &mut [u8],
    level: &mut [usize],
    stack: &mut Vec<usize>,
    names: &[String],
) -> Result<(), AlgebraicLoop> {
    match color[p] {
        2 => return Ok(()),
        1 => {
            let from = stack.iter().position(|&q| q == p).unwrap_or(0);
            let mut cycle: Vec<String> = stack[from..].iter().map(|&q| names[q].clone()).collect();
            cycle.push(names[p].clone());
            return Err(AlgebraicLoop { cycle });
        }
        _ => {}
    }
    color[p] = 1;
    stack.push(p);
    let mut own = 0;
    for (port, &src) in sources[p].iter().enumerate() {
        if feedthrough[p].get(port).copied().unwrap_or(false) {
            visit(src, sources, feedthrough, color, level, stack, names)?;
            own = own.max(level[src] + 1);
        }
    }
    stack.pop();
    color[p] = 2;
    level[p] = own;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: usize) -> Vec<String> {
        (0..n).map(|k| format!("p{k}")).collect()
    }

    #[test]
    fn no_feedthrough_is_one_round() {
        let s = plan(
            &names(3),
            &[vec![1, 2], vec![0], vec![]],
            &[vec![false; 2], vec![false], vec![]],
        )
        .unwrap();
        assert_eq!(s.rounds, 1);
        assert!(s.plans.iter().all(|p| p.wake_rounds() == vec![1]));
    }

    #[test]
    fn edges_form_a_second_wave() {
        // Two plants (0, 1) read edge 2; edge 2 reads both plants with feedthrough.
        let s = plan(
            &names(3),
            &[vec![2], vec![2], vec![0, 1]],
            &[vec![false], vec![false], vec![true, true]],
        )
        .unwrap();
        assert_eq!(s.rounds, 2);
        assert_eq!(
            s.plans[2],
            Plan {
                level: 1,
                output_round: Some(1),
                derivative_round: 1
            }
        );
        assert_eq!(s.plans[0].wake_rounds(), vec![2]);
        assert_eq!(s.woken_in(1), vec![2]);
        assert_eq!(s.woken_in(2), vec![0, 1]);
    }

    #[test]
    fn feedthrough_from_a_higher_level_defers_the_derivative() {
        // 1 reads 0 with feedthrough (level 1) and 2 without; 2 reads 1 with feedthrough (level 2).
        let s = plan(
            &names(3),
            &[vec![], vec![0, 2], vec![1]],
            &[vec![], vec![true, false], vec![true]],
        )
        .unwrap();
        assert_eq!(s.rounds, 3);
        assert_eq!(s.plans[1].wake_rounds(), vec![1, 3]);
        assert_eq!(s.plans[2].wake_rounds(), vec![2]);
    }

    #[test]
    fn a_cycle_is_refused_and_named() {
        let err = plan(
            &names(3),
            &[vec![1], vec![2], vec![0]],
            &[vec![true], vec![true], vec![true]],
        )
        .unwrap_err();
        assert_eq!(err.cycle.first(), err.cycle.last());
        assert_eq!(err.cycle.len(), 4);
        assert!(err.to_string().contains("p0 -> p1 -> p2 -> p0"), "{err}");
    }
}
