//! The bare barrier floor: the same number of processes doing the same barrier rounds as a
//! run, on the same futex barrier, with no model work and no data plane. What a stage round
//! costs beyond this is the price of iceoryx2 and the models.

use std::time::{Duration, Instant};

use cosync_core::clock::{Clock, Round, SETUP_SEQ, Wake};
use cosync_core::integrator::Integrator;
use cosync_core::rk4::Rk4;
use cosync_runtime::barrier::{BarrierClient, BarrierHost, RoundWait};
use cosync_runtime::plane::{ControlHost, ControlPlane};

use crate::error::FloorParticipantError;
use crate::rundir::RunDir;
use crate::spawn::{Children, Launch};

/// Result of one floor measurement.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Floor {
    pub processes: usize,
    pub rounds: u64,
    pub rounds_per_s: f64,
    /// Stage latency percentiles (all rounds of one stage) in microseconds.
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

/// Main of a floor participant (`coordinator __floor-participant BARRIER SECRET INDEX STAGES
/// GROUP GROUPS`): it wakes once per stage, in round `group` of `groups`, like a run's
/// participant of that level.
pub fn participant(
    barrier: &str,
    secret: &str,
    index: usize,
    stages: u64,
    group: usize,
    groups: usize,
) -> Result<(), FloorParticipantError> {
    let word = |s: &str| u64::from_str_radix(s, 16).unwrap_or(0);
    if secret.len() != 32 || group == 0 || group > groups {
        return Err(FloorParticipantError::BadArguments);
    }
    let secret = [word(&secret[..16]), word(&secret[16..])];
    let _ = rustix::process::set_parent_process_death_signal(Some(rustix::process::Signal::KILL));
    // Same placement as a run's participants, so the floor is the same rounds minus the work.
    cosync_runtime::agent::pin_to_core(index);
    let client = BarrierClient::open(std::path::Path::new(barrier), secret, index)?;
    client.done(SETUP_SEQ);
    let parent = rustix::process::getppid();
    for round in rounds(stages, groups).filter(|r| r.round as usize == group) {
        let seq = round.seq;
        let alive = || {
            if rustix::process::getppid() == parent {
                Ok(())
            } else {
                Err("coordinator gone".to_string())
            }
        };
        if client
            .wait_for(group, seq, Duration::from_millis(200), alive)
            .is_err()
        {
            return Err(FloorParticipantError::Lost);
        }
        client.done(seq);
    }
    Ok(())
}

/// The rounds of `stages` stages of `groups` rounds each: the first rounds of a run's stage
/// clock, so that the floor numbers and wakes its commands exactly as a run does.
fn rounds(stages: u64, groups: usize) -> impl Iterator<Item = Round> {
    let steps = stages.div_ceil(u64::from(Rk4.stages()));
    Clock::new(Rk4, steps, groups as u32, 1.0)
        .rounds()
        .take((stages * groups as u64) as usize)
}

/// Percentile (0..=1) of sorted durations in microseconds.
pub fn percentile(sorted_ns: &[u64], q: f64) -> f64 {
    if sorted_ns.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted_ns.len() - 1) as f64 * q).round() as usize;
    sorted_ns[i] as f64 / 1e3
}

/// Spawns floor participants, `per_round[r]` of them woken in round r + 1 of every stage (the
/// run's wake pattern), and times `stages` stages; latencies are per stage.
pub fn measure(per_round: &[usize], stages: u64) -> Result<Floor, String> {
    let processes: usize = per_round.iter().sum();
    let groups = per_round.len();
    let dir = RunDir::create().map_err(|e| format!("run directory: {e}"))?;
    let result = (|| {
        let mut host = BarrierHost::create(&dir.dir.join("barrier"), processes, dir.secret)
            .map_err(|e| format!("barrier: {e}"))?;
        let clock = Clock::new(Rk4, 0, groups as u32, 1.0);
        host.send(clock.setup(), Wake::Everyone, processes as u32);
        let exe = std::env::current_exe().map_err(|e| e.to_string())?;
        let mut children = Children::default();
        let logs = dir.dir.join("logs");
        std::fs::create_dir_all(&logs).map_err(|e| e.to_string())?;
        let group_of = |i: usize| {
            let mut acc = 0;
            for (g, &c) in per_round.iter().enumerate() {
                acc += c;
                if i < acc {
                    return g + 1;
                }
            }
            groups
        };
        for i in 0..processes {
            let args = vec![
                "__floor-participant".to_string(),
                host.path().display().to_string(),
                dir.secret_hex(),
                i.to_string(),
                stages.to_string(),
                group_of(i).to_string(),
                groups.to_string(),
            ];
            children
                .spawn(Launch {
                    name: &format!("floor{i}"),
                    describe: "floor participant".into(),
                    program: &exe,
                    arg0: None,
                    args: &args,
                    working_dir: None,
                    log_dir: &logs,
                })
                .map_err(|e| format!("spawn: {e}"))?;
        }
        children.close_pipes();
        let deadline = Instant::now() + Duration::from_secs(30);
        if host.wait_round(deadline, Duration::from_millis(100), || true) != RoundWait::Done {
            return Err("floor participants did not connect".into());
        }
        // Nobody primes: the floor has no outputs.
        let (prime, wake) = clock.prime();
        host.send(prime, wake, 0);
        let mut lat = Vec::with_capacity(stages as usize);
        let start = Instant::now();
        let mut stage_start = start;
        for round in rounds(stages, groups) {
            if round.round == 1 {
                stage_start = Instant::now();
            }
            let count = per_round[round.round as usize - 1];
            host.send(round.command(), round.wake(), count as u32);
            if count > 0 {
                let deadline = Instant::now() + Duration::from_secs(10);
                match host.wait_round(deadline, Duration::from_millis(100), || true) {
                    RoundWait::Done => {}
                    other => {
                        return Err(format!("floor stage {}: {other:?}", lat.len()));
                    }
                }
            }
            if round.last_of_stage {
                lat.push(stage_start.elapsed().as_nanos() as u64);
            }
        }
        let wall = start.elapsed().as_secs_f64();
        children.reap(Instant::now() + Duration::from_secs(5));
        lat.sort_unstable();
        let rounds = stages * groups as u64;
        Ok(Floor {
            processes,
            rounds,
            rounds_per_s: rounds as f64 / wall,
            p50_us: percentile(&lat, 0.5),
            p99_us: percentile(&lat, 0.99),
            max_us: percentile(&lat, 1.0),
        })
    })();
    dir.remove();
    result
}
