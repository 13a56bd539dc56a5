//! Placing participants on CPUs by measured cost (issue #15). Participants pin themselves
//! round-robin by index when they start (`cosync_runtime::agent::pin_to_core`), which balances
//! the CPUs only when every participant costs the same. The coordinator measures each
//! participant's CPU time over a window of early steps and re-pins them greedily (longest
//! first, each on the CPU with the least load so far), once. Placement never changes a
//! result: the arithmetic of every participant is the same wherever it runs.
//! `COSYNC_NO_PIN=1` turns it off with the pinning.

/// The CPUs this process may use, or `None` when there is nothing to balance.
fn cpus() -> Option<Vec<usize>> {
    if std::env::var_os("COSYNC_NO_PIN").is_some() {
        return None;
    }
    let allowed = rustix::thread::sched_getaffinity(None).ok()?;
    let cpus: Vec<usize> = (0..rustix::thread::CpuSet::MAX_CPU)
        .filter(|&c| allowed.is_set(c))
        .collect();
    (cpus.len() >= 2).then_some(cpus)
}

/// The greedy assignment: participant `i` with cost `costs[i]` goes to index `plan[i]` of
/// `cpus` CPUs. Equal costs give the round-robin placement (`i % cpus`).
pub fn plan(costs: &[f64], cpus: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..costs.len()).collect();
    // Longest first; ties in index order, so that equal costs keep round-robin.
    order.sort_by(|&a, &b| costs[b].total_cmp(&costs[a]).then(a.cmp(&b)));
    let mut load = vec![0.0f64; cpus.max(1)];
    let mut plan = vec![0; costs.len()];
    for (rank, i) in order.into_iter().enumerate() {
        let least = (0..load.len())
            .min_by(|&a, &b| load[a].total_cmp(&load[b]).then(a.cmp(&b)))
            .unwrap_or(0);
        // Equal loads: the round-robin CPU of this rank.
        let cpu = if load.iter().all(|&l| l == load[least]) {
            rank % load.len()
        } else {
            least
        };
        load[cpu] += costs[i];
        plan[i] = cpu;
    }
    plan
}

/// The load of the busiest CPU when participant `i` runs on CPU `placement[i]`.
pub fn busiest(costs: &[f64], placement: &[usize], cpus: usize) -> f64 {
    let mut load = vec![0.0f64; cpus.max(1)];
    for (&c, &cpu) in costs.iter().zip(placement) {
        load[cpu] += c;
    }
    load.into_iter().fold(0.0, f64::max)
}

/// Measures the participants between [`Placement::start`] and [`Placement::apply`].
#[derive(Debug, Default)]
pub struct Placement {
    at_start: Vec<f64>,
}

/// The measuring window: from the end of this step …
const WINDOW_FROM: u64 = 2;
/// … for this many steps. Runs shorter than a few windows are left as they are.
const WINDOW_STEPS: u64 = 10;

impl Placement {
    /// Called after every step of a run of `steps` steps: opens and closes the window.
    pub fn step_finished(&mut self, k: u64, steps: u64, pids: impl Iterator<Item = u32>) {
        if steps < 5 * (WINDOW_FROM + WINDOW_STEPS) {
            return;
        }
        if k == WINDOW_FROM {
            self.start(pids);
        } else if k == WINDOW_FROM + WINDOW_STEPS {
            let pids: Vec<u32> = pids.collect();
            self.apply(&pids);
        }
    }

    /// The start of the measuring window.
    pub fn start(&mut self, pids: impl Iterator<Item = u32>) {
        self.at_start = pids.map(crate::procfs::cpu_s).collect();
    }

    /// The end of the window: re-pins every participant by the CPU time it used since
    /// [`Placement::start`]. Returns the CPU index chosen for each (empty when nothing
    /// was balanced).
    pub fn apply(&mut self, pids: &[u32]) -> Vec<usize> {
        let Some(cpus) = cpus() else {
            return Vec::new();
        };
        if self.at_start.len() != pids.len() {
            return Vec::new();
        }
        let costs: Vec<f64> = pids
            .iter()
            .zip(&self.at_start)
            .map(|(&p, &s)| (crate::procfs::cpu_s(p) - s).max(0.0))
            .collect();
        let plan = plan(&costs, cpus.len());
        // Re-pinned only when it pays: the round-robin placement's busiest CPU carries
        // clearly more than the plan's (equal participants stay where they are).
        let round_robin: Vec<usize> = (0..costs.len()).map(|i| i % cpus.len()).collect();
        if busiest(&costs, &round_robin, cpus.len()) <= 1.1 * busiest(&costs, &plan, cpus.len()) {
            return Vec::new();
        }
        for (&pid, &c) in pids.iter().zip(&plan) {
            let mut one = rustix::thread::CpuSet::new();
            one.set(cpus[c]);
            if let Some(pid) = rustix::process::Pid::from_raw(pid as i32) {
                let _ = rustix::thread::sched_setaffinity(Some(pid), &one);
            }
        }
        plan
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_costs_keep_round_robin() {
        assert_eq!(plan(&[1.0; 6], 2), vec![0, 1, 0, 1, 0, 1]);
        assert_eq!(plan(&[0.0; 5], 3), vec![0, 1, 2, 0, 1]);
    }

    #[test]
    fn unequal_costs_are_balanced_longest_first() {
        // Round-robin would put 4 + 4 on CPU 0 and 1 + 1 on CPU 1.
        let p = plan(&[4.0, 1.0, 4.0, 1.0], 2);
        assert_eq!(busiest(&[4.0, 1.0, 4.0, 1.0], &[0, 1, 0, 1], 2), 8.0);
        assert_eq!(busiest(&[4.0, 1.0, 4.0, 1.0], &p, 2), 5.0);
        let load = |c| {
            [4.0, 1.0, 4.0, 1.0]
                .iter()
                .zip(&p)
                .filter(|&(_, &cpu)| cpu == c)
                .map(|(x, _)| x)
                .sum::<f64>()
        };
        assert_eq!(load(0), 5.0);
        assert_eq!(load(1), 5.0);
    }
}
