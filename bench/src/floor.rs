//! The bare barrier floors: the same number of processes doing the same barrier rounds as a
//! run, with no model work and no data plane. What a stage round costs beyond them is the
//! price of iceoryx2, the runtime and the models.
//!
//! - **same pattern** ([`Pattern::Broadcast`]): the run's own futex barrier, each round's
//!   group woken at once by the coordinator, every process decrementing `remaining`;
//! - **per-CPU chain** ([`Pattern::Chain`]): the coordinator wakes only the first process of
//!   each CPU (participants are pinned round-robin), and every process wakes the next one on
//!   its CPU before it reports done — the wake work spread over the CPUs instead of done by
//!   the coordinator alone. `bench` reports the stage against the lower of the two.

use std::time::{Duration, Instant};

use cosync_core::clock::{Clock, Round, SETUP_SEQ, Wake};
use cosync_core::method::Method;
use cosync_runtime::barrier::{BarrierClient, BarrierHost};
use cosync_runtime::plane::RoundWait;
use cosync_runtime::plane::{ControlHost, ControlPlane};

use crate::rundir::RunDir;
use crate::spawn::{Children, Launch};

/// Why a floor participant (`coordinator __floor-participant`) stopped; its stderr line has
/// no `error:` prefix, and losing its coordinator says nothing (bench notices).
#[derive(Debug, thiserror::Error)]
pub enum FloorParticipantError {
    #[error("floor participant: bad arguments")]
    BadArguments,
    #[error("floor participant: {0}")]
    Barrier(#[from] cosync_runtime::barrier::OpenError),
    /// A round that did not come (the coordinator is gone or stopped the run).
    #[error("")]
    Lost,
}

impl cosync_core::exit::ExitStatus for FloorParticipantError {
    fn exit_code(&self) -> u8 {
        match self {
            Self::BadArguments => cosync_core::exit::EXIT_BAD_INPUT,
            _ => cosync_core::exit::EXIT_FAILED,
        }
    }
}

/// Why a floor could not be measured.
#[derive(Debug, thiserror::Error)]
pub enum FloorError {
    #[error("run directory: {0}")]
    RunDir(#[source] std::io::Error),
    #[error("barrier: {0}")]
    Barrier(#[source] std::io::Error),
    /// Finding this executable or creating the logs folder.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error("spawn: {0}")]
    Spawn(#[source] std::io::Error),
    #[error("floor participants did not connect")]
    NotConnected,
    /// A stage whose round did not complete: how the wait ended instead.
    #[error("floor stage {stage}: {ended:?}")]
    Stage { stage: usize, ended: RoundWait },
}

/// How a floor's processes are woken.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Pattern {
    /// The run's pattern: the coordinator wakes a round's whole group.
    Broadcast,
    /// The coordinator wakes the first process on each CPU, each wakes the next on its CPU.
    Chain,
}

/// Result of one floor measurement.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Floor {
    pub pattern: Pattern,
    pub processes: usize,
    pub rounds: u64,
    pub rounds_per_s: f64,
    /// Stage latency percentiles (all rounds of one stage) in microseconds.
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

/// Main of a floor participant (`coordinator __floor-participant BARRIER SECRET INDEX STAGES
/// GROUP GROUPS [NEXT]`): it wakes once per stage, in round `group` of `groups`, like a run's
/// participant of that level. With `next` it is a link of a per-CPU chain: it sleeps on its
/// own word and wakes participant `next` (or nobody, when `next` is past the last one).
pub fn participant(
    barrier: &str,
    secret: &str,
    index: usize,
    stages: u64,
    group: usize,
    groups: usize,
    next: Option<usize>,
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
        let slice = Duration::from_millis(200);
        match next {
            None => {
                if client.wait_for(group, seq, slice, alive).is_err() {
                    return Err(FloorParticipantError::Lost);
                }
            }
            Some(next) => {
                if client.wait_chain(seq, slice, alive).is_err() {
                    return Err(FloorParticipantError::Lost);
                }
                client.pass_chain(next, seq);
            }
        }
        client.done(seq);
    }
    Ok(())
}

/// The rounds of `stages` stages of `groups` rounds each: the first rounds of a run's stage
/// clock, so that the floor numbers and wakes its commands exactly as a run does.
fn rounds(stages: u64, groups: usize) -> impl Iterator<Item = Round> {
    // The floor measures wake-ups, not a method: any tableau's clock numbers them alike.
    let method = Method::default();
    let steps = stages.div_ceil(u64::from(method.stages()));
    Clock::new(method, steps, groups as u32, 1.0)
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

/// The CPUs participants are pinned to round-robin (as `agent::pin_to_core` does; 1 when
/// they are not pinned).
fn cpus() -> usize {
    if std::env::var_os("COSYNC_NO_PIN").is_some() {
        return 1;
    }
    rustix::thread::sched_getaffinity(None)
        .map_or(1, |s| s.count() as usize)
        .max(1)
}

/// Per round (index r = round r + 1): the first participant on each CPU, and for every
/// participant the next one of its round on its CPU (`usize::MAX`: the last of its chain).
fn chains(
    group_of: &dyn Fn(usize) -> usize,
    processes: usize,
    groups: usize,
    cpus: usize,
) -> (Vec<Vec<usize>>, Vec<usize>) {
    let mut heads = vec![Vec::new(); groups];
    let mut next = vec![usize::MAX; processes];
    let mut last: Vec<Vec<Option<usize>>> = vec![vec![None; cpus]; groups];
    for i in 0..processes {
        let (g, c) = (group_of(i) - 1, i % cpus);
        match last[g][c] {
            None => heads[g].push(i),
            Some(prev) => next[prev] = i,
        }
        last[g][c] = Some(i);
    }
    (heads, next)
}

/// Spawns floor participants, `per_round[r]` of them woken in round r + 1 of every stage (the
/// run's wake pattern), woken as `pattern` says, and times `stages` stages; latencies are
/// per stage.
pub fn measure(per_round: &[usize], stages: u64, pattern: Pattern) -> Result<Floor, FloorError> {
    let processes: usize = per_round.iter().sum();
    let groups = per_round.len();
    let dir = RunDir::create().map_err(FloorError::RunDir)?;
    let result = (|| {
        let mut host = BarrierHost::create(&dir.dir.join("barrier"), processes, dir.secret)
            .map_err(FloorError::Barrier)?;
        let clock = Clock::new(Method::default(), 0, groups as u32, 1.0);
        host.send(clock.setup(), Wake::Everyone, processes as u32);
        let exe = std::env::current_exe()?;
        let mut children = Children::default();
        let logs = dir.dir.join("logs");
        std::fs::create_dir_all(&logs)?;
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
        let (heads, next) = chains(&group_of, processes, groups, cpus());
        for (i, &next) in next.iter().enumerate() {
            let mut args = vec![
                "__floor-participant".to_string(),
                host.path().display().to_string(),
                dir.secret_hex(),
                i.to_string(),
                stages.to_string(),
                group_of(i).to_string(),
                groups.to_string(),
            ];
            if pattern == Pattern::Chain {
                args.push(next.min(processes).to_string());
            }
            children
                .spawn(Launch {
                    name: &format!("floor{i}"),
                    describe: "floor participant".into(),
                    program: &exe,
                    arg0: None,
                    args: &args,
                    working_dir: None,
                    log_dir: &logs,
                    extra_env: false,
                })
                .map_err(FloorError::Spawn)?;
        }
        children.close_pipes();
        let deadline = Instant::now() + Duration::from_secs(30);
        if host.wait_round(deadline, Duration::from_millis(100), || true) != RoundWait::Done {
            return Err(FloorError::NotConnected);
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
            match pattern {
                Pattern::Broadcast => host.send(round.command(), round.wake(), count as u32),
                Pattern::Chain => host.release_chains(
                    round.command(),
                    &heads[round.round as usize - 1],
                    count as u32,
                ),
            }
            if count > 0 {
                let deadline = Instant::now() + Duration::from_secs(10);
                match host.wait_round(deadline, Duration::from_millis(100), || true) {
                    RoundWait::Done => {}
                    other => {
                        return Err(FloorError::Stage {
                            stage: lat.len(),
                            ended: other,
                        });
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
            pattern,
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
