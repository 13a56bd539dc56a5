//! The measuring probe of `coordinator bench`: what the multi-process step loop reports
//! through [`StageProbe`] becomes the stage durations, RSS samples, loop wall time, CPU time
//! and peak RSS that the bench tables (BENCHMARKS.md) and `--json` show. `coordinator run`
//! drives with [`crate::drive::NoProbe`] instead, so none of this is in its loop.

use std::time::Instant;

use crate::drive::StageProbe;

/// Measures a multi-process step loop: wall time, CPU time and peak RSS always; every
/// stage's duration with `timing`; the participants' total RSS every `rss_every` steps.
#[derive(Debug, Default)]
pub struct Measure {
    timing: bool,
    rss_every: Option<u64>,
    loop_start: Option<Instant>,
    cpu_at_start: f64,
    stage_start: Option<Instant>,
    stage_ns: Vec<u64>,
    rss_samples: Vec<(u64, u64)>,
}

/// What [`Measure`] measured.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Measured {
    /// Wall time of the stepping loop (after setup).
    pub loop_s: f64,
    /// Duration of every stage in ns (with `timing`).
    pub stage_ns: Vec<u64>,
    /// CPU seconds of the coordinator and every participant during the stepping loop.
    pub cpu_s: f64,
    /// Peak RSS (VmHWM) of every participant in kB, measured before exit.
    pub hwm_kb: Vec<u64>,
    /// PSS of every participant in kB at the end of the loop ([`crate::procfs::pss_kb`]).
    pub pss_kb: Vec<u64>,
    /// (step, total participant RSS in kB), with `rss_every`.
    pub rss_samples: Vec<(u64, u64)>,
}

impl Measure {
    /// `timing`: time every stage (bench's tables); `rss_every`: sample the participants'
    /// total RSS every this many steps (`bench --stress`).
    pub fn new(timing: bool, rss_every: Option<u64>) -> Self {
        Self {
            timing,
            rss_every,
            ..Self::default()
        }
    }

    /// Whether step `k` is one whose RSS is sampled.
    fn samples_rss_at(&self, k: u64) -> bool {
        self.rss_every.is_some_and(|e| k.is_multiple_of(e.max(1)))
    }
}

/// CPU seconds of `pids` and of the coordinator itself.
fn cpu_s(pids: impl Iterator<Item = u32>) -> f64 {
    pids.map(crate::procfs::cpu_s).sum::<f64>() + crate::procfs::cpu_s(std::process::id())
}

impl StageProbe for Measure {
    type Report = Measured;

    fn loop_started(&mut self, stages: u64, pids: impl Iterator<Item = u32> + Clone) {
        if self.timing {
            self.stage_ns = Vec::with_capacity(stages as usize);
        }
        self.loop_start = Some(Instant::now());
        self.cpu_at_start = cpu_s(pids);
    }

    fn stage_started(&mut self) {
        self.stage_start = self.timing.then(Instant::now);
    }

    fn stage_finished(&mut self) {
        if let Some(t) = self.stage_start {
            self.stage_ns.push(t.elapsed().as_nanos() as u64);
        }
    }

    fn step_finished(&mut self, k: u64, pids: impl Iterator<Item = u32> + Clone) {
        if self.samples_rss_at(k) {
            let rss = pids.map(|p| crate::procfs::status_kb(p, "VmRSS:")).sum();
            self.rss_samples.push((k, rss));
        }
    }

    fn loop_finished(&mut self, pids: impl Iterator<Item = u32> + Clone) -> Measured {
        let loop_s = self.loop_start.map_or(0.0, |t| t.elapsed().as_secs_f64());
        let hwm_kb = pids
            .clone()
            .map(|p| crate::procfs::status_kb(p, "VmHWM:"))
            .collect();
        let pss_kb = pids.clone().map(crate::procfs::pss_kb).collect();
        // CPU of the stepping loop only (the coordinator may have done other work before).
        let cpu_s = cpu_s(pids) - self.cpu_at_start;
        Measured {
            loop_s,
            stage_ns: std::mem::take(&mut self.stage_ns),
            cpu_s,
            hwm_kb,
            pss_kb,
            rss_samples: std::mem::take(&mut self.rss_samples),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The probe as the step loop calls it: `steps` steps of `stages` stages each.
    fn walk(probe: &mut Measure, steps: u64, stages: u32, pids: &[u32]) -> Measured {
        probe.loop_started(steps * stages as u64, pids.iter().copied());
        for k in 0..steps {
            for _ in 0..stages {
                probe.stage_started();
                probe.stage_finished();
            }
            probe.step_finished(k, pids.iter().copied());
        }
        probe.loop_finished(pids.iter().copied())
    }

    #[test]
    fn timing_records_one_duration_per_stage() {
        let me = std::process::id();
        let m = walk(&mut Measure::new(true, None), 5, 4, &[me]);
        assert_eq!(m.stage_ns.len(), 20);
        assert!(m.rss_samples.is_empty());
        assert_eq!(m.hwm_kb.len(), 1);
        assert!(m.hwm_kb[0] > 0, "VmHWM of this process");
        let pss = m.pss_kb[0];
        assert!(
            pss > 0 && pss <= crate::procfs::status_kb(me, "VmRSS:"),
            "PSS of this process ({pss} kB) is positive and at most its RSS"
        );
        assert!(m.loop_s >= 0.0 && m.cpu_s >= 0.0);
    }

    #[test]
    fn without_timing_no_stage_is_recorded() {
        let m = walk(&mut Measure::new(false, None), 3, 4, &[]);
        assert!(m.stage_ns.is_empty());
        assert!(m.hwm_kb.is_empty());
    }

    #[test]
    fn rss_is_sampled_every_n_steps_from_step_zero() {
        let me = std::process::id();
        let m = walk(&mut Measure::new(false, Some(3)), 10, 4, &[me, me]);
        let steps: Vec<u64> = m.rss_samples.iter().map(|&(k, _)| k).collect();
        assert_eq!(steps, vec![0, 3, 6, 9]);
        assert!(m.rss_samples.iter().all(|&(_, kb)| kb > 0));
        // Every 0 steps means every step (as `bench --stress` clamps it).
        let m = walk(&mut Measure::new(false, Some(0)), 3, 1, &[me]);
        assert_eq!(m.rss_samples.len(), 3);
    }

    #[test]
    fn proc_readers_see_this_process() {
        let me = std::process::id();
        assert!(
            crate::procfs::status_kb(me, "VmRSS") > 0,
            "VmRSS of this process"
        );
        assert_eq!(crate::procfs::status_kb(me, "NoSuchField"), 0);
        // Burn a little CPU so that the count is certainly above zero.
        let mut x = 0u64;
        for i in 0..2_000_000u64 {
            x = x.wrapping_mul(31).wrapping_add(i);
        }
        assert!(x != 1);
        assert!(crate::procfs::cpu_s(me) > 0.0);
        assert_eq!(crate::procfs::cpu_s(u32::MAX), 0.0);
    }
}
