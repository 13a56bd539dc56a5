//! `coordinator bench`: generated (or given) topologies run multi-process, in-process and as a
//! bare barrier floor in one invocation; reports setup time, steps/s, stage latency
//! percentiles, CPU per wall second, peak RSS, and the ratios. `--stress` runs one long case
//! and checks it against the in-process reference and that RSS stays flat.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use cosync_core::network::Network;
use cosync_core::record::{Layout, RecordSink, SinkError};
use cosync_core::reference::{self, RunParams};
use cosync_runtime::plane::DataPlaneKind;
use serde::Serialize;

use crate::drive;
use crate::error::Outcome;
use crate::floor::{self, percentile};
use crate::probe::Measure;

/// Why `bench` stopped: bad input (exit code 2: a case that cannot be generated, a topology
/// file that cannot be read) or a run of a case that failed (exit code 1).
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error(transparent)]
    Generate(#[from] GenerateError),
    #[error(transparent)]
    Load(#[from] crate::load::LoadError),
    #[error(transparent)]
    Topology(#[from] cosync_core::topology::TopologyError),
    /// A case failed; `case` is its name.
    #[error("{case}: {source}")]
    Case { case: String, source: CaseError },
    /// `--stress`: the in-process reference failed.
    #[error("in-process reference: {0}")]
    Reference(cosync_core::reference::RunError),
    /// `--stress`: the multi-process run failed.
    #[error(transparent)]
    Drive(drive::DriveError),
    #[error("{}: {source}", path.display())]
    Json {
        path: PathBuf,
        source: std::io::Error,
    },
    /// `--cross-host` of a coordinator built without the multi-host layer.
    #[error("bench --cross-host needs a coordinator built with --features multi-host")]
    NoMultiHost,
    /// `--cross-host`: the loopback host, or a run across it, failed.
    #[error("bench --cross-host: {0}")]
    CrossHost(#[from] CrossHostError),
}

/// What stopped `bench --cross-host` (exit code 2, as a refused run).
#[derive(Debug, thiserror::Error)]
pub enum CrossHostError {
    #[error(transparent)]
    Io(#[from] std::io::Error),
    #[cfg(feature = "multi-host")]
    #[error(transparent)]
    Key(#[from] cosync_multihost::remote::KeyError),
    #[error("the loopback host daemon did not start listening")]
    NoDaemon,
    #[error(transparent)]
    Topology(#[from] cosync_core::topology::TopologyError),
    #[error(transparent)]
    Generate(#[from] GenerateError),
    #[error(transparent)]
    Reference(#[from] cosync_core::reference::RunError),
    #[error(transparent)]
    Drive(#[from] drive::DriveError),
}

impl BenchError {
    /// Bad input: nothing was measured.
    pub fn is_bad_input(&self) -> bool {
        matches!(self, Self::Generate(_) | Self::Load(_) | Self::Topology(_))
    }
}

impl cosync_core::exit::ExitStatus for BenchError {
    fn exit_code(&self) -> u8 {
        match self {
            Self::NoMultiHost | Self::CrossHost(_) => cosync_core::exit::EXIT_BAD_INPUT,
            e if e.is_bad_input() => cosync_core::exit::EXIT_BAD_INPUT,
            _ => cosync_core::exit::EXIT_FAILED,
        }
    }
}

/// A generated case that cannot exist.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GenerateError {
    #[error("benchmarks need at least 2 nodes")]
    TooFewNodes,
    #[error("no {d}-regular graph on {n} nodes (need 0 < d < n and n·d even)")]
    NoRegularGraph { d: usize, n: usize },
    #[error("could not draw a connected {d}-regular graph on {n} nodes")]
    NotConnected { d: usize, n: usize },
    /// Another parameter the graph family refuses.
    #[error(transparent)]
    Graph(cosync_core::graph::generate::GenerateError),
}

/// Why one case could not be measured.
#[derive(Debug, thiserror::Error)]
pub enum CaseError {
    #[error(transparent)]
    Reference(#[from] cosync_core::reference::RunError),
    #[error(transparent)]
    Drive(#[from] drive::DriveError),
    #[error(transparent)]
    Loop(#[from] cosync_core::schedule::AlgebraicLoop),
    /// The bare barrier floor.
    #[error(transparent)]
    Floor(#[from] floor::FloorError),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum GraphKind {
    Ring,
    Complete,
    Star,
    /// Random regular graph of `--degree`, seeded by `--seed`.
    Regular,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Control {
    /// Static diffusive node coupling `u = ρ` (one round per stage).
    Static,
    /// Theorem 1 node controllers with exosystems.
    Theorem1,
    /// Theorem 2 edge controllers with exosystems (two rounds per stage).
    Theorem2,
    /// Integrator dynamic edges (two rounds per stage).
    Dynamic,
    /// Compute-heavy Lur'e plants with `--heavy-dim` states and static coupling.
    Heavy,
}

/// What `coordinator bench` measures (its options).
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Benchmark this topology file instead of generated ones.
    pub topology: Option<PathBuf>,
    pub graph: Vec<GraphKind>,
    /// Numbers of nodes, comma-separated.
    pub n: Vec<usize>,
    pub control: Vec<Control>,
    /// Steps per run (h = 0.01).
    pub steps: u64,
    /// Repetitions of each measurement; medians are reported.
    pub repeats: usize,
    pub degree: usize,
    pub seed: u64,
    /// State dimension of the `heavy` plants.
    pub heavy_dim: usize,
    /// Also write the results as JSON here.
    pub json: Option<PathBuf>,
    /// One long run: records checked against the in-process run, RSS sampled.
    pub stress: bool,
    /// Skip the bare barrier floor.
    pub no_floor: bool,
    /// The cross-host case instead (feature `multi-host`): split fig2-left and a 2 × 32-node
    /// ring over a loopback host daemon, side by side with the single-host runs.
    pub cross_host: bool,
    /// The data planes to measure: each case runs on each, interleaved repeat by repeat (one
    /// in-process reference and floor per case).
    pub data_plane: Vec<DataPlaneKind>,
    /// Nodes of the cross-host ring (half of them on the other host).
    pub cross_host_ring: u64,
}

/// Builds the TOML text of a generated benchmark topology.
pub fn generate(
    graph: GraphKind,
    n: usize,
    control: Control,
    degree: usize,
    seed: u64,
    heavy_dim: usize,
    steps: u64,
) -> Result<String, GenerateError> {
    if n < 2 {
        return Err(GenerateError::TooFewNodes);
    }
    use cosync_core::graph::generate::{self, Family};
    // The topology's generators (0-based), written 1-based below.
    let edges: Vec<(usize, usize)> = match graph {
        GraphKind::Ring => generate::ring(n),
        GraphKind::Complete => generate::complete(n),
        GraphKind::Star => Family::Star.edges(n, seed).map_err(GenerateError::Graph)?,
        GraphKind::Regular => generate::random_regular(n, degree, seed).map_err(|e| match e {
            generate::GenerateError::NoRegularGraph { d, n } => {
                GenerateError::NoRegularGraph { d, n }
            }
            generate::GenerateError::RegularNotConnected { d, n } => {
                GenerateError::NotConnected { d, n }
            }
            other => GenerateError::Graph(other),
        })?,
    };
    let mut t = String::new();
    let _ = writeln!(
        t,
        "name = \"bench-{graph:?}-{n}-{control:?}\"\n[simulation]\nh = 0.01\nt_end = {}\nrecord_every = {steps}\nseed = {seed}\nstage_timeout_s = 30.0\n",
        steps as f64 * 0.01
    );
    let _ = writeln!(t, "[graph]\nnodes = {n}\nedges = [");
    // Dense graphs get weight 4/n so that the largest Laplacian eigenvalue stays near 4 and
    // h = 0.01 stays inside RK4's stability region whatever n (adaptive gains grow with ρ²).
    let weight = match graph {
        GraphKind::Complete | GraphKind::Star => 4.0 / n as f64,
        GraphKind::Ring | GraphKind::Regular => 1.0,
    };
    for (i, j) in &edges {
        let (i, j) = (i + 1, j + 1);
        let _ = writeln!(t, "  {{ from = {i}, to = {j}, weight = {weight:?} }},");
    }
    let _ = writeln!(t, "]\n\n[node_defaults]");
    let vdp = "plant = { model = \"van-der-pol\", nu = 1.0, x0 = { uniform = [-3.0, 3.0] } }";
    match control {
        Control::Static => {
            let _ = writeln!(t, "{vdp}\ncontroller = {{ mode = \"static\", gain = 1.0 }}");
        }
        Control::Theorem1 | Control::Theorem2 => {
            let _ = writeln!(
                t,
                "{vdp}\nexosystem = {{ model = \"harmonic\", omega = 1.0, w0 = {{ uniform = [-3.0, 3.0] }} }}"
            );
            if control == Control::Theorem1 {
                let _ = writeln!(t, "controller = {{ mode = \"full\", gamma = 1.0 }}");
            } else {
                let _ = writeln!(
                    t,
                    "\n[edge_defaults]\ncontroller = {{ mode = \"full\", delta = 1.0 }}"
                );
            }
        }
        Control::Dynamic => {
            let _ = writeln!(
                t,
                "{vdp}\n\n[edge_defaults]\ndynamics = {{ model = \"integrator\", eta0 = {{ uniform = [-3.0, 3.0] }} }}"
            );
        }
        Control::Heavy => {
            // A passive linear part (A + Aᵀ = -0.02 I, P = I, B = C = e1) with a Van der Pol-like φ.
            let d = heavy_dim.max(2);
            let mut a = String::from("[");
            for r in 0..d {
                a.push('[');
                for c in 0..d {
                    let v = if r == c {
                        -0.01
                    } else if c == r + 1 {
                        1.0
                    } else if r == c + 1 {
                        -1.0
                    } else if (r * 31 + c * 17) % 7 == 0 {
                        if r < c { 0.01 } else { -0.01 }
                    } else {
                        0.0
                    };
                    let _ = write!(a, "{v:?}{}", if c + 1 < d { ", " } else { "" });
                }
                a.push_str(if r + 1 < d { "], " } else { "]" });
            }
            a.push(']');
            let e1: Vec<String> = (0..d)
                .map(|k| if k == 0 { "1.0".into() } else { "0.0".into() })
                .collect();
            let _ = writeln!(
                t,
                "plant = {{ model = \"lure\", a = {a}, b = [{b}], c = [{b}], phi = {{ kind = \"cubic\", c3 = 0.3333333333333333, c1 = -1.0 }}, x0 = {{ uniform = [-1.0, 1.0] }} }}\ncontroller = {{ mode = \"static\", gain = 1.0 }}",
                b = e1.join(", ")
            );
        }
    }
    Ok(t)
}

/// A sink that keeps a hash of every row (to compare runs) and nothing else.
#[derive(Default)]
pub struct HashSink {
    pub hash: u64,
    pub rows: u64,
}

impl RecordSink for HashSink {
    fn begin(&mut self, _layout: &Layout) -> Result<(), SinkError> {
        self.hash = 0xcbf2_9ce4_8422_2325;
        Ok(())
    }
    fn record(&mut self, step: u64, t: f64, values: &[f64]) -> Result<(), SinkError> {
        for v in std::iter::once(step as f64)
            .chain(std::iter::once(t))
            .chain(values.iter().copied())
        {
            for b in v.to_bits().to_le_bytes() {
                self.hash ^= u64::from(b);
                self.hash = self.hash.wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
        self.rows += 1;
        Ok(())
    }
}

/// One case's measurements (medians over the repeats).
#[derive(Debug, Serialize)]
pub struct CaseResult {
    pub name: String,
    /// The plane the participants' outputs used (the one asked for, or publish–subscribe).
    pub data_plane: &'static str,
    pub participants: usize,
    pub rounds_per_stage: u32,
    pub steps: u64,
    pub setup_s: f64,
    pub multi_steps_per_s: f64,
    pub in_process_steps_per_s: f64,
    pub stage_p50_us: f64,
    pub stage_p99_us: f64,
    pub stage_max_us: f64,
    pub floor: Option<floor::Floor>,
    /// Multi-process stage median ÷ floor stage median (same processes, same wake pattern).
    pub stage_over_floor: Option<f64>,
    /// The per-CPU chain-wake floor (floor.rs): same processes, each waking the next on its CPU.
    pub chain_floor: Option<floor::Floor>,
    /// Multi-process stage median ÷ the lower of the two floors' medians.
    pub stage_over_lower_floor: Option<f64>,
    pub multi_over_in_process: f64,
    pub cpu_s_per_wall_s: f64,
    pub peak_rss_participant_kb: u64,
    pub peak_rss_total_kb: u64,
    /// The participants' PSS at the end of the loop: the memory they take together
    /// (RSS counts the shared binary and libc in every process).
    pub pss_total_kb: u64,
    /// Where the setup went, phase by phase (the repeat with the median `setup_s`).
    pub setup_phases: drive::SetupPhases,
    pub identical_to_in_process: bool,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

fn options(data_plane: DataPlaneKind) -> drive::Options {
    let log_dir = std::env::temp_dir().join(format!("cosync-bench-logs-{}", std::process::id()));
    drive::Options {
        agents: crate::find::Lookup::from_env(),
        log_dir,
        stage_timeout: Duration::from_secs(30),
        progress: false,
        quiet: false,
        events: Vec::new(),
        first_step: 0,
        stepping: None,
        discrete: Vec::new(),
        checkpoint: None,
        data_plane,
        remote: Vec::new(),
        cancel: None,
        removed_dead_runs: None,
    }
}

fn run_case(
    name: &str,
    network: &Network,
    params: RunParams,
    repeats: usize,
    with_floor: bool,
    planes: &[DataPlaneKind],
) -> Result<Vec<CaseResult>, CaseError> {
    let mut runs: Vec<PlaneRuns> = planes.iter().map(|_| PlaneRuns::default()).collect();
    let mut inproc = Vec::new();
    let stop = std::sync::atomic::AtomicBool::new(false);
    for _ in 0..repeats.max(1) {
        let mut reference_sink = HashSink::default();
        let t = Instant::now();
        reference::run(&network.participants, params, &mut reference_sink, &stop)?;
        inproc.push(params.steps as f64 / t.elapsed().as_secs_f64());
        // The planes one after the other within a repeat, so that a change of the machine's
        // load over the invocation falls on all of them alike.
        for (&plane, r) in planes.iter().zip(&mut runs) {
            let mut sink = HashSink::default();
            let (o, m) = drive::run_probed(
                network,
                params,
                &options(plane),
                &mut sink,
                Measure::new(true, None),
            )?;
            r.setup.push(o.setup_s);
            r.phases.push((o.setup_s, o.setup_phases));
            r.multi.push(params.steps as f64 / m.loop_s);
            r.cpu.push(m.cpu_s / m.loop_s);
            r.stage_ns.extend_from_slice(&m.stage_ns);
            r.hwm_max = r.hwm_max.max(m.hwm_kb.iter().copied().max().unwrap_or(0));
            r.hwm_total = r.hwm_total.max(m.hwm_kb.iter().sum());
            r.pss_total = r.pss_total.max(m.pss_kb.iter().sum());
            r.identical &= sink.hash == reference_sink.hash && sink.rows == reference_sink.rows;
            r.rounds = o.rounds_per_stage;
            r.used = o.data_plane;
        }
    }
    let participants = network.participants.len();
    let per_round = wake_pattern(network)?;
    // The median of the repeats of a floor.
    let floor_of = |pattern| -> Result<Option<floor::Floor>, CaseError> {
        if !with_floor {
            return Ok(None);
        }
        let mut runs: Vec<floor::Floor> = (0..repeats.max(1))
            .map(|_| {
                floor::measure(
                    &per_round,
                    params.steps * u64::from(params.method.stages()),
                    pattern,
                )
            })
            .collect::<Result<_, _>>()
            .map_err(CaseError::Floor)?;
        runs.sort_by(|a, b| a.p50_us.total_cmp(&b.p50_us));
        Ok(Some(runs.swap_remove(runs.len() / 2)))
    };
    let floor = floor_of(floor::Pattern::Broadcast)?;
    let chain_floor = floor_of(floor::Pattern::Chain)?;
    let lower = floor
        .iter()
        .chain(chain_floor.iter())
        .map(|f| f.p50_us)
        .min_by(f64::total_cmp);
    let inproc_sps = median(inproc);
    Ok(runs
        .into_iter()
        .map(|mut r| {
            r.stage_ns.sort_unstable();
            r.phases.sort_by(|a, b| a.0.total_cmp(&b.0));
            let setup_phases = r
                .phases
                .get(r.phases.len() / 2)
                .map(|p| p.1)
                .unwrap_or_default();
            let stage_p50 = percentile(&r.stage_ns, 0.5);
            let multi_sps = median(r.multi);
            CaseResult {
                name: if planes.len() > 1 {
                    format!("{name} {}", r.used)
                } else {
                    name.to_string()
                },
                data_plane: r.used.name(),
                participants,
                rounds_per_stage: r.rounds,
                steps: params.steps,
                setup_s: median(r.setup),
                multi_steps_per_s: multi_sps,
                in_process_steps_per_s: inproc_sps,
                stage_p50_us: stage_p50,
                stage_p99_us: percentile(&r.stage_ns, 0.99),
                stage_max_us: percentile(&r.stage_ns, 1.0),
                stage_over_floor: floor.as_ref().map(|f| stage_p50 / f.p50_us),
                floor: floor.clone(),
                stage_over_lower_floor: lower.map(|l| stage_p50 / l),
                chain_floor: chain_floor.clone(),
                multi_over_in_process: multi_sps / inproc_sps,
                cpu_s_per_wall_s: median(r.cpu),
                peak_rss_participant_kb: r.hwm_max,
                peak_rss_total_kb: r.hwm_total,
                pss_total_kb: r.pss_total,
                setup_phases,
                identical_to_in_process: r.identical,
            }
        })
        .collect())
}

/// One plane's measurements of a case, over the repeats.
struct PlaneRuns {
    setup: Vec<f64>,
    multi: Vec<f64>,
    stage_ns: Vec<u64>,
    cpu: Vec<f64>,
    hwm_max: u64,
    hwm_total: u64,
    pss_total: u64,
    phases: Vec<(f64, drive::SetupPhases)>,
    identical: bool,
    rounds: u32,
    used: DataPlaneKind,
}

impl Default for PlaneRuns {
    fn default() -> Self {
        Self {
            setup: Vec::new(),
            multi: Vec::new(),
            stage_ns: Vec::new(),
            cpu: Vec::new(),
            hwm_max: 0,
            hwm_total: 0,
            pss_total: 0,
            phases: Vec::new(),
            identical: true,
            rounds: 1,
            used: DataPlaneKind::default(),
        }
    }
}

/// How many participants the run wakes in each round of a stage (with built-in models each
/// wakes once per stage), so the floor wakes the same numbers.
fn wake_pattern(network: &Network) -> Result<Vec<usize>, cosync_core::schedule::AlgebraicLoop> {
    let sched = drive::precheck(network)?;
    Ok((1..=sched.rounds)
        .map(|r| sched.woken_in(r).len())
        .collect())
}

/// The machine line: CPU, cores, kernel, git revision, date.
pub fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let uname = rustix::system::uname();
    let kernel = uname.release().to_string_lossy().into_owned();
    let rev = std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map_or_else(
            || "unknown".into(),
            |o| String::from_utf8_lossy(&o.stdout).trim().to_string(),
        );
    format!("machine: {cpu}, {cores} cores, Linux {kernel}, git {rev}")
}

/// Least-squares fit of seconds per step against participants: (slope µs/participant,
/// intercept µs, R²).
pub fn linear_fit(points: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
    let sxx: f64 = points.iter().map(|(x, _)| (x - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    let syy: f64 = points.iter().map(|(_, y)| (y - my).powi(2)).sum();
    if sxx == 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let r2 = if syy == 0.0 {
        1.0
    } else {
        sxy * sxy / (sxx * syy)
    };
    Some((slope, my - slope * mx, r2))
}

fn table(results: &[CaseResult]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<28} {:>4} {:>3} {:>7} {:>9} {:>10} {:>8} {:>8} {:>9} {:>9} {:>8} {:>7} {:>7} {:>7} {:>6} {:>8} {:>9} {:>9} {:>5}",
        "case",
        "P",
        "rnd",
        "setup_s",
        "multi/s",
        "inproc/s",
        "p50_us",
        "p99_us",
        "max_us",
        "floor_us",
        "chain_us",
        "stg/flr",
        "stg/low",
        "mp/ip",
        "cpu/s",
        "rss_kB",
        "rss_tot",
        "pss_tot",
        "same"
    );
    for r in results {
        let _ = writeln!(
            s,
            "{:<28} {:>4} {:>3} {:>7.3} {:>9.0} {:>10.0} {:>8.1} {:>8.1} {:>9.1} {:>9} {:>8} {:>7} {:>7} {:>7.3} {:>6.2} {:>8} {:>9} {:>9} {:>5}",
            r.name,
            r.participants,
            r.rounds_per_stage,
            r.setup_s,
            r.multi_steps_per_s,
            r.in_process_steps_per_s,
            r.stage_p50_us,
            r.stage_p99_us,
            r.stage_max_us,
            r.floor
                .as_ref()
                .map_or("-".into(), |f| format!("{:.1}", f.p50_us)),
            r.chain_floor
                .as_ref()
                .map_or("-".into(), |f| format!("{:.1}", f.p50_us)),
            r.stage_over_floor.map_or("-".into(), |x| format!("{x:.2}")),
            r.stage_over_lower_floor
                .map_or("-".into(), |x| format!("{x:.2}")),
            r.multi_over_in_process,
            r.cpu_s_per_wall_s,
            r.peak_rss_participant_kb,
            r.peak_rss_total_kb,
            r.pss_total_kb,
            if r.identical_to_in_process {
                "yes"
            } else {
                "NO"
            }
        );
    }
    let _ = writeln!(s, "setup phases (s): spawn / hellos / connect / prime");
    for r in results {
        let p = &r.setup_phases;
        let _ = writeln!(
            s,
            "{:<28} {:.3} / {:.3} / {:.3} / {:.3}",
            r.name, p.spawn_s, p.hello_s, p.connect_s, p.prime_s
        );
    }
    s
}

/// `coordinator bench` on one machine (`--cross-host`: [`crate::main`]).
pub fn main(args: BenchOptions) -> Result<Outcome, BenchError> {
    println!("{}", machine());
    if args.stress {
        return Ok(Outcome::Code(stress(&args)?));
    }
    let mut cases: Vec<(String, String)> = Vec::new();
    if let Some(path) = &args.topology {
        // Read as every topology file is (load.rs: size limit, regular files, UTF-8).
        let source = crate::load::Source::read(Some(path), None).map_err(BenchError::from)?;
        cases.push((source.name, source.text));
    } else {
        for &g in &args.graph {
            for &c in &args.control {
                for &n in &args.n {
                    let t = generate(g, n, c, args.degree, args.seed, args.heavy_dim, args.steps)
                        .map_err(BenchError::from)?;
                    cases.push((format!("{g:?}-{c:?}-{n}").to_lowercase(), t));
                }
            }
        }
    }
    let mut results = Vec::new();
    for (name, text) in &cases {
        let topology = cosync_core::topology::parse(text, name, None).map_err(BenchError::from)?;
        let params = RunParams {
            h: topology.simulation.h,
            steps: if args.topology.is_some() {
                topology.simulation.steps
            } else {
                args.steps
            },
            record_every: if args.topology.is_some() {
                topology.simulation.record_every
            } else {
                args.steps
            },
            method: topology.simulation.method,
            control: topology.simulation.control,
        };
        let network = Network::build(&topology);
        eprintln!(
            "running {name} ({} participants) ...",
            network.participants.len()
        );
        let planes: Vec<DataPlaneKind> = args.data_plane.clone();
        let r = run_case(
            name,
            &network,
            params,
            args.repeats,
            !args.no_floor,
            &planes,
        )
        .map_err(|source| BenchError::Case {
            case: name.clone(),
            source,
        })?;
        results.extend(r);
    }
    print!("{}", table(&results));
    let points: Vec<(f64, f64)> = results
        .iter()
        .map(|r| (r.participants as f64, 1e6 / r.multi_steps_per_s))
        .collect();
    let fit = linear_fit(&points);
    if let Some((slope, intercept, r2)) = fit {
        println!("fit: µs per step = {slope:.2} × P + {intercept:.1}  (R² = {r2:.4})");
    }
    if let Some(path) = &args.json {
        let doc = serde_json::json!({
            "machine": machine(),
            "date": std::process::Command::new("date").arg("-u").arg("+%Y-%m-%dT%H:%M:%SZ").output().ok().map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string()),
            "cases": results,
            "fit_us_per_step_vs_participants": fit.map(|(s, i, r2)| serde_json::json!({"slope": s, "intercept": i, "r2": r2})),
        });
        crate::output::write_atomic(
            path,
            (serde_json::to_string_pretty(&doc).unwrap_or_default() + "\n").as_bytes(),
        )
        .map_err(|source| BenchError::Json {
            path: path.clone(),
            source,
        })?;
    }
    // A case whose records differ from the in-process run's says so in the table: exit 1.
    Ok(Outcome::Code(u8::from(
        !results.iter().all(|r| r.identical_to_in_process),
    )))
}

/// `--stress`: the exit code is 1 when the records differ or RSS grew by 5 % or more.
fn stress(args: &BenchOptions) -> Result<u8, BenchError> {
    let n = args.n.first().copied().unwrap_or(128);
    let graph = args.graph.first().copied().unwrap_or(GraphKind::Ring);
    let control = args.control.first().copied().unwrap_or(Control::Static);
    let every = (args.steps / 100).max(1);
    let text = generate(
        graph,
        n,
        control,
        args.degree,
        args.seed,
        args.heavy_dim,
        args.steps,
    )?;
    let topology = cosync_core::topology::parse(&text, "stress", None)?;
    let network = Network::build(&topology);
    let params = RunParams {
        h: topology.simulation.h,
        steps: args.steps,
        record_every: every,
        method: topology.simulation.method,
        control: topology.simulation.control,
    };
    let stop = std::sync::atomic::AtomicBool::new(false);
    let mut reference_sink = HashSink::default();
    reference::run(&network.participants, params, &mut reference_sink, &stop)
        .map_err(BenchError::Reference)?;
    let mut sink = HashSink::default();
    let t = Instant::now();
    let (_, o) = drive::run_probed(
        &network,
        params,
        &options(args.data_plane.first().copied().unwrap_or_default()),
        &mut sink,
        Measure::new(false, Some((args.steps / 20).max(1))),
    )
    .map_err(BenchError::Drive)?;
    let wall = t.elapsed().as_secs_f64();
    let same = sink.hash == reference_sink.hash && sink.rows == reference_sink.rows;
    let rss: Vec<u64> = o.rss_samples.iter().map(|(_, kb)| *kb).collect();
    let (first, last) = (
        rss.first().copied().unwrap_or(0),
        rss.last().copied().unwrap_or(0),
    );
    let (lo, hi) = (
        rss.iter().copied().min().unwrap_or(0),
        rss.iter().copied().max().unwrap_or(0),
    );
    let growth = if first > 0 {
        (last as f64 - first as f64) / first as f64
    } else {
        0.0
    };
    println!(
        "stress: {graph:?} N = {n}, {control:?}, {} participants, {} steps in {wall:.1} s ({:.0} steps/s)",
        network.participants.len(),
        args.steps,
        args.steps as f64 / o.loop_s
    );
    println!(
        "every sample tag checked by its reader; {} records compared with the in-process run: {}",
        sink.rows,
        if same { "identical" } else { "DIFFERENT" }
    );
    println!(
        "total RSS of the participants: first {first} kB, last {last} kB, min {lo} kB, max {hi} kB over {} samples (growth {:+.2}%)",
        rss.len(),
        growth * 100.0
    );
    if let Some(path) = &args.json {
        let doc = serde_json::json!({"machine": machine(), "n": n, "steps": args.steps, "wall_s": wall, "identical": same, "rss_samples_kb": o.rss_samples});
        let _ = crate::output::write_atomic(
            path,
            (serde_json::to_string_pretty(&doc).unwrap_or_default() + "\n").as_bytes(),
        );
    }
    Ok(u8::from(!(same && growth < 0.05)))
}
