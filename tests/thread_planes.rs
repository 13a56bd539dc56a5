//! The plane traits are the whole seam between the participant loop and its transport: a
//! second implementation of both planes, threads and channels in this one process (no shared
//! memory, no futex, no iceoryx2), runs the participant loop every agent executable runs
//! (`cosync_runtime::agent::run_on`, which `serve` calls after its handshake) on fig2-left and
//! gives bit for bit the trajectory of `coordinator run` over the futex barrier and iceoryx2.

use std::collections::HashMap;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use cosync_core::clock::{Clock, Command, Wake};
use cosync_core::method::Method;
use cosync_core::network::Network;
use cosync_core::step_control::Decision;
use cosync_runtime::plane::{
    ControlHost, ControlPlane, DataError, DataPlane, DataPlaneKind, Publish, RoundWait,
    ServiceSpec, Tag, Take, WaitEnd,
};
use cosync_runtime::protocol::{AgentConfig, PROTOCOL_VERSION, RunInfo};
use cosync_runtime::transport::RunLocation;

use crate::util::{arg, read_csv, run_ok, topology};

/// The control plane's shared state: the latest command of each wake group, how many of
/// the woken have still to report it, and whether someone failed or everyone must stop.
#[derive(Default)]
struct Board {
    latest: HashMap<usize, Command>,
    current: u64,
    remaining: u32,
    done_by: Vec<u64>,
    failed: Option<usize>,
    stop: bool,
    /// Adaptive runs: each member's last error report, and the decision they read.
    reports: Vec<f64>,
    next_events: Vec<(Option<f64>, Option<f64>)>,
    step_events: Vec<bool>,
    decision: Option<Decision>,
}

#[derive(Clone, Default)]
struct Control(Arc<(Mutex<Board>, Condvar)>);

/// A participant's end: its index and the shared board.
struct Member {
    control: Control,
    index: usize,
}

impl ControlPlane for Member {
    fn wait_for<E>(
        &self,
        group: usize,
        seq: u64,
        slice: Duration,
        mut alive: impl FnMut() -> Result<(), E>,
    ) -> Result<Command, WaitEnd<E>> {
        let (lock, news) = &*self.control.0;
        let mut board = lock.lock().unwrap();
        loop {
            if board.stop {
                return Err(WaitEnd::Stopped);
            }
            if let Some(cmd) = board.latest.get(&group).filter(|c| c.seq >= seq) {
                return Ok(*cmd);
            }
            let (b, timeout) = news.wait_timeout(board, slice).unwrap();
            board = b;
            if timeout.timed_out() {
                alive().map_err(WaitEnd::Abandoned)?;
            }
        }
    }

    fn done(&self, seq: u64) {
        let (lock, news) = &*self.control.0;
        let mut board = lock.lock().unwrap();
        board.done_by[self.index] = seq;
        if seq == board.current {
            board.remaining -= 1;
        }
        news.notify_all();
    }

    fn fail(&self) {
        let (lock, news) = &*self.control.0;
        lock.lock().unwrap().failed = Some(self.index);
        news.notify_all();
    }

    fn report(&self, part: f64) {
        let mut board = self.control.0.0.lock().unwrap();
        if board.reports.len() <= self.index {
            board.reports.resize(self.index + 1, 0.0);
        }
        board.reports[self.index] = part;
    }

    fn report_event(&self, next: Option<f64>, crossing: Option<f64>) {
        let mut board = self.control.0.0.lock().unwrap();
        if board.next_events.len() <= self.index {
            board.next_events.resize(self.index + 1, (None, None));
        }
        board.next_events[self.index] = (next, crossing);
    }

    fn report_step_event(&self, step_event: bool) {
        let mut board = self.control.0.0.lock().unwrap();
        if board.step_events.len() <= self.index {
            board.step_events.resize(self.index + 1, false);
        }
        board.step_events[self.index] = step_event;
    }

    fn decision(&self) -> Decision {
        self.control
            .0
            .0
            .lock()
            .unwrap()
            .decision
            .expect("a decide command comes after its decision")
    }
}

impl ControlHost for Control {
    fn decide(&mut self, decision: &Decision) {
        self.0.0.lock().unwrap().decision = Some(*decision);
    }

    fn reports(&self, out: &mut [f64]) {
        let board = self.0.0.lock().unwrap();
        for (k, o) in out.iter_mut().enumerate() {
            *o = board.reports.get(k).copied().unwrap_or(0.0);
        }
    }

    fn next_events(&self, next: &mut [Option<f64>], crossing: &mut [Option<f64>]) {
        let board = self.0.0.lock().unwrap();
        for (k, (n, c)) in next.iter_mut().zip(crossing.iter_mut()).enumerate() {
            (*n, *c) = board.next_events.get(k).copied().unwrap_or((None, None));
        }
    }

    fn step_events(&self, out: &mut [bool]) {
        let board = self.0.0.lock().unwrap();
        for (k, o) in out.iter_mut().enumerate() {
            *o = board.step_events.get(k).copied().unwrap_or(false);
        }
    }

    fn send(&mut self, cmd: Command, wake: Wake, count: u32) {
        let (lock, news) = &*self.0;
        let mut board = lock.lock().unwrap();
        board.latest.insert(wake.group(), cmd);
        board.current = cmd.seq;
        board.remaining = count;
        news.notify_all();
    }

    fn wait_round(
        &self,
        deadline: Instant,
        slice: Duration,
        mut poll: impl FnMut() -> bool,
    ) -> RoundWait {
        let (lock, news) = &*self.0;
        let mut board = lock.lock().unwrap();
        loop {
            if let Some(i) = board.failed {
                return RoundWait::Failed(i);
            }
            if board.remaining == 0 {
                return RoundWait::Done;
            }
            let now = Instant::now();
            if now >= deadline {
                return RoundWait::TimedOut(board.remaining);
            }
            board = news
                .wait_timeout(board, slice.min(deadline - now))
                .unwrap()
                .0;
            if !poll() {
                return RoundWait::Interrupted;
            }
        }
    }

    fn lagging(&self, seq: u64) -> Vec<usize> {
        let board = self.0.0.lock().unwrap();
        (0..board.done_by.len())
            .filter(|&i| board.done_by[i] < seq)
            .collect()
    }

    fn stop_all(&self) {
        let (lock, news) = &*self.0;
        lock.lock().unwrap().stop = true;
        news.notify_all();
    }
}

type Sample = (Tag, Vec<f64>);

/// The data plane: per service name, a channel to each of its subscribers. Every subscriber
/// exists before anything is published (each participant opens its ports before it reports
/// setup done, and the first publication is the prime).
#[derive(Clone, Default)]
struct Channels {
    services: Arc<Mutex<HashMap<String, Vec<Sender<Sample>>>>>,
    run: u64,
}

struct Out {
    channels: Channels,
    service: String,
    source: u32,
}

struct In {
    rx: Receiver<Sample>,
    source_name: String,
    len: usize,
    run: u64,
}

impl DataPlane for Channels {
    type Publisher = Out;
    type Subscriber = In;
    type RecordPublisher = Out;
    type RecordSubscriber = In;

    fn publisher(&self, spec: &ServiceSpec, source: u32) -> Result<Out, DataError> {
        Ok(Out {
            channels: self.clone(),
            service: spec.name.clone(),
            source,
        })
    }

    fn subscriber(&self, spec: &ServiceSpec, source_name: &str) -> Result<In, DataError> {
        let (tx, rx) = channel();
        let mut services = self.services.lock().unwrap();
        services.entry(spec.name.clone()).or_default().push(tx);
        Ok(In {
            rx,
            source_name: source_name.to_string(),
            len: spec.len,
            run: self.run,
        })
    }

    fn record_publisher(&self, spec: &ServiceSpec, source: u32) -> Result<Out, DataError> {
        self.publisher(spec, source)
    }

    fn record_subscriber(&self, spec: &ServiceSpec) -> Result<In, DataError> {
        self.subscriber(spec, "records")
    }
}

impl Publish for Out {
    fn publish(&self, step: u64, stage: u32, values: &[f64]) -> Result<(), DataError> {
        let tag = Tag {
            run: self.channels.run,
            step,
            stage,
            source: self.source,
        };
        let services = self.channels.services.lock().unwrap();
        for tx in services.get(&self.service).into_iter().flatten() {
            // A reader that left (its thread ended) no longer needs the sample.
            let _ = tx.send((tag, values.to_vec()));
        }
        Ok(())
    }
}

impl Take for In {
    fn len(&self) -> usize {
        self.len
    }

    fn source_name(&self) -> &str {
        &self.source_name
    }

    fn take(
        &self,
        step: u64,
        stage: u32,
        out: &mut [f64],
        within: Duration,
    ) -> Result<(), DataError> {
        let (tag, values) = self
            .rx
            .recv_timeout(within)
            .map_err(|_| DataError::Missing {
                source_name: self.source_name.clone(),
                step,
                stage,
            })?;
        if tag.run != self.run || tag.step != step || tag.stage != stage {
            return Err(DataError::WrongTag {
                source_name: self.source_name.clone(),
                run: self.run,
                step,
                stage,
                got_run: tag.run,
                got_step: tag.step,
                got_stage: tag.stage,
            });
        }
        out.copy_from_slice(&values);
        Ok(())
    }

    fn take_any(&self, out: &mut Vec<f64>, within: Duration) -> Result<Option<Tag>, DataError> {
        Ok(self.rx.recv_timeout(within).ok().map(|(tag, values)| {
            *out = values;
            tag
        }))
    }
}

const RUN: u64 = 0x0123_4567_89ab_cdef;
const STEPS: u64 = 120;
const PATIENCE: Duration = Duration::from_secs(60);

/// Drives the clock on the thread planes as the coordinator does on the barrier: setup,
/// prime, every round to the woken participants, exit; then the records as rows by step.
fn run_on_threads(
    network: &Network,
    method: Method,
    steps: u64,
    h: f64,
    every: u64,
) -> Vec<(u64, Vec<f64>)> {
    let n = network.participants.len();
    let mut control = Control::default();
    control.0.0.lock().unwrap().done_by = vec![0; n];
    let data = Channels {
        run: RUN,
        ..Channels::default()
    };
    let configs: Vec<AgentConfig> = network
        .participants
        .iter()
        .enumerate()
        .map(|(index, p)| AgentConfig {
            protocol: PROTOCOL_VERSION,
            run: RunInfo {
                id: format!("{RUN:016x}"),
                secret: "00".repeat(16),
                location: RunLocation {
                    root: String::new(),
                    prefix: String::new(),
                },
                barrier: String::new(),
                coordinator_pid: rustix::process::getppid()
                    .map_or(0, |p| p.as_raw_nonzero().get() as u32),
                wait_slice_s: 0.2,
            },
            index,
            participant: p.clone(),
            h,
            steps,
            record_every: every,
            events: Vec::new(),
            first_step: 0,
            first_h: None,
            discrete_state: None,
            checkpoint: None,
            control: None,
        })
        .collect();
    let hellos: Vec<_> = configs
        .iter()
        .map(|c| {
            let element = c.participant.element.build().expect("a built-in element");
            cosync_runtime::agent::hello(c, &*element)
        })
        .collect();
    let ft: Vec<Vec<bool>> = hellos.iter().map(|h| h.feedthrough.clone()).collect();
    let sched = cosync_core::network::schedule(&network.participants, &ft).unwrap();
    let starts = cosync_runtime::protocol::start_lines(
        network,
        &hellos,
        &sched,
        method,
        DataPlaneKind::PubSub,
    );
    let records = data.record_subscriber(&starts.records).unwrap();
    let clock = Clock::new(method, steps, sched.rounds as u32, h);
    control.send(clock.setup(), Wake::Everyone, n as u32);
    let wait = |control: &Control, what: &str| {
        let got = control.wait_round(Instant::now() + PATIENCE, Duration::from_millis(50), || {
            true
        });
        assert_eq!(got, RoundWait::Done, "{what}");
    };
    std::thread::scope(|scope| {
        for ((config, hello), start) in configs.iter().zip(hellos).zip(&starts.lines) {
            let member = Member {
                control: control.clone(),
                index: config.index,
            };
            let data = data.clone();
            scope.spawn(move || {
                let mut element = config.participant.element.build().unwrap();
                cosync_runtime::protocol::check_start(start, &config.participant).unwrap();
                cosync_runtime::agent::run_on(config, start, hello, member, data, element.as_mut())
                    .unwrap_or_else(|e| panic!("{}: {e}", config.participant.name));
            });
        }
        wait(&control, "setup");
        let level0 = sched.plans.iter().filter(|p| p.level == 0).count();
        let (prime, wake) = clock.prime();
        control.send(prime, wake, level0 as u32);
        wait(&control, "prime");
        for round in clock.rounds() {
            let woken = sched.woken_in(round.round as usize).len();
            control.send(round.command(), round.wake(), woken as u32);
            wait(&control, "a round");
        }
        control.send(clock.exit(), Wake::Everyone, n as u32);
        wait(&control, "exit");
    });
    let mut rows: std::collections::BTreeMap<u64, Vec<Vec<f64>>> = Default::default();
    let mut buf = Vec::new();
    while let Some(tag) = records.take_any(&mut buf, Duration::ZERO).unwrap() {
        let row = rows.entry(tag.step).or_insert_with(|| vec![Vec::new(); n]);
        row[tag.source as usize] = buf.clone();
    }
    rows.into_iter()
        .map(|(k, parts)| (k, parts.concat()))
        .collect()
}

#[test]
fn the_participant_loop_on_thread_planes_gives_the_bytes_of_the_iceoryx2_run() {
    let path = topology("fig2-left");
    let text = std::fs::read_to_string(&path).unwrap();
    let topo = cosync_core::topology::parse(&text, "fig2-left.toml", None).unwrap();
    let network = Network::build(&topo);
    let every = topo.simulation.record_every;
    let rows = run_on_threads(
        &network,
        topo.simulation.method,
        STEPS,
        topo.simulation.h,
        every,
    );

    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let steps = STEPS.to_string();
    run_ok(&[
        "run",
        arg(&path),
        "--steps",
        &steps,
        "--out",
        arg(&out),
        "-q",
    ]);
    let (header, csv) = read_csv(&out);
    assert_eq!(rows.len(), csv.len(), "rows");
    assert!(rows.len() > 2, "a run of {STEPS} steps records rows");
    for ((k, row), line) in rows.iter().zip(&csv) {
        assert_eq!(row.len() + 1, header.len(), "columns of step {k}");
        // The CSV writes t as the exact decimal k·h (output.rs), not k·h's float.
        let t = cosync_core::record::step_time(*k, topo.simulation.h);
        assert!(
            (t - line[0]).abs() < 1e-9,
            "t of step {k}: {t} vs {}",
            line[0]
        );
        for (c, (a, b)) in row.iter().zip(&line[1..]).enumerate() {
            assert_eq!(
                a.to_bits(),
                b.to_bits(),
                "step {k}, column {}: threads {a}, iceoryx2 {b}",
                header[c + 1]
            );
        }
    }
}
