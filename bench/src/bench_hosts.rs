//! `coordinator bench --cross-host`: the cost of crossing hosts. Starts a host
//! daemon on loopback (a fresh key, a free port), then measures split fig2-left (nodes 3–4 on
//! the daemon) and a 64-node ring split in halves (2 × 32), each against the same network run
//! on one host in the same invocation: stage latency, steps/s, records identical to the
//! in-process run.

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use cosync_core::network::Network;
use cosync_core::reference::{self, RunParams};
use cosync_core::topology::{HostSpec, Location, Placement, Topology};

use crate::bench::{BenchError, CrossHostError};
use crate::bench::{BenchOptions, Control, GraphKind, HashSink};
use crate::drive;
use crate::error::Outcome;
use crate::floor::percentile;
use crate::probe::Measure;

/// The loopback daemon; killed (and its directory removed) on drop.
struct Daemon {
    child: Child,
    dir: PathBuf,
    endpoint: String,
    key: PathBuf,
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn start_daemon() -> Result<Daemon, CrossHostError> {
    let dir = std::env::temp_dir().join(format!("cosync-bench-hosts-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir)?;
    let key = dir.join("b.key");
    crate::remote::Key::generate(&key)?;
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())?
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let exe = std::env::current_exe()?;
    let child = Command::new(exe)
        .args(["host", "--listen", &endpoint, "--name", "b", "--key-file"])
        .arg(&key)
        .arg("--log-dir")
        .arg(dir.join("logs"))
        .env("COSYNC_LOG", "error")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()?;
    let daemon = Daemon {
        child,
        dir,
        endpoint,
        key,
    };
    let deadline = Instant::now() + Duration::from_secs(20);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        if Instant::now() > deadline {
            return Err(CrossHostError::NoDaemon);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    Ok(daemon)
}

/// One network, run on one host and split.
#[derive(Debug, serde::Serialize)]
pub struct CrossResult {
    pub name: String,
    pub participants: usize,
    pub remote_participants: usize,
    pub local_stage_p50_us: f64,
    pub split_stage_p50_us: f64,
    pub split_stage_p99_us: f64,
    pub local_steps_per_s: f64,
    pub split_steps_per_s: f64,
    /// Split minus local stage p50: what crossing hosts costs per stage.
    pub crossing_cost_per_stage_us: f64,
    pub identical_to_in_process: bool,
}

fn measure(
    network: &Network,
    params: RunParams,
    remote: Vec<Option<drive::RemoteAgent>>,
    reference_hash: (u64, u64),
) -> Result<(f64, f64, f64, bool), CrossHostError> {
    let opts = drive::Options {
        agents: crate::find::Lookup::from_env(),
        log_dir: std::env::temp_dir().join(format!("cosync-bench-logs-{}", std::process::id())),
        stage_timeout: Duration::from_secs(30),
        progress: false,
        quiet: true,
        remote,
        events: Vec::new(),
        first_step: 0,
        stepping: None,
        discrete: Vec::new(),
        checkpoint: None,
        cancel: None,
        removed_dead_runs: None,
        data_plane: cosync_runtime::plane::DataPlaneKind::PubSub,
    };
    let mut sink = HashSink::default();
    let (_, m) = drive::run_probed(network, params, &opts, &mut sink, Measure::new(true, None))?;
    let mut ns = m.stage_ns;
    ns.sort_unstable();
    Ok((
        percentile(&ns, 0.5),
        percentile(&ns, 0.99),
        params.steps as f64 / m.loop_s,
        (sink.hash, sink.rows) == reference_hash,
    ))
}

/// `coordinator bench --cross-host`: the networks run on this host and split across a
/// loopback host daemon.
pub fn main(args: &BenchOptions) -> Result<Outcome, BenchError> {
    cross_host(args).map_err(BenchError::from)
}

fn cross_host(args: &BenchOptions) -> Result<Outcome, CrossHostError> {
    let daemon = start_daemon()?;
    let host = HostSpec {
        name: "b".into(),
        connect: daemon.endpoint.clone(),
        key_file: daemon.key.display().to_string(),
        location: Location::default(),
    };
    let fig2 = cosync_core::topology::parse(crate::load::DEFAULT_TOPOLOGY, "fig2-left", None)?;
    let ring_n = args.cross_host_ring as usize;
    let ring_text = crate::bench::generate(
        GraphKind::Ring,
        ring_n,
        Control::Static,
        args.degree,
        args.seed,
        args.heavy_dim,
        args.steps,
    )?;
    let ring = cosync_core::topology::parse(&ring_text, "ring", None)?;
    let place = |t: &Topology, on_b: &dyn Fn(usize) -> bool| {
        let mut t = t.clone();
        let n = t.nodes.len();
        t.placement = Placement {
            hosts: vec![host.clone()],
            node_host: (0..n).map(|i| on_b(i).then_some(0)).collect(),
            edge_host: t
                .graph
                .edges
                .iter()
                .map(|e| (on_b(e.i) && on_b(e.j)).then_some(0))
                .collect(),
        };
        t
    };
    let cases = [
        (
            "fig2-left, nodes 3-4 on b".to_string(),
            place(&fig2, &|i| i >= 2),
        ),
        (
            format!("ring-{ring_n}, nodes {}-{ring_n} on b", ring_n / 2 + 1),
            place(&ring, &|i| i >= ring_n / 2),
        ),
    ];
    let params = RunParams {
        h: 0.01,
        steps: args.steps,
        record_every: 10,
        method: Default::default(),
        control: None,
    };
    let mut results = Vec::new();
    for (name, topology) in &cases {
        let network = Network::build(topology);
        eprintln!(
            "running {name} ({} participants) ...",
            network.participants.len()
        );
        let mut reference_sink = HashSink::default();
        let stop = std::sync::atomic::AtomicBool::new(false);
        reference::run(&network.participants, params, &mut reference_sink, &stop)?;
        let hash = (reference_sink.hash, reference_sink.rows);
        let remote = crate::placement::remote_agents(topology, &network);
        let remote_n = remote.iter().filter(|r| r.is_some()).count();
        let mut local = Vec::new();
        let mut split = Vec::new();
        // Interleaved, so that both see the same machine load.
        for _ in 0..args.repeats.max(1) {
            local.push(measure(&network, params, Vec::new(), hash)?);
            split.push(measure(&network, params, remote.clone(), hash)?);
        }
        let med = |v: &[(f64, f64, f64, bool)], f: fn(&(f64, f64, f64, bool)) -> f64| {
            let mut x: Vec<f64> = v.iter().map(f).collect();
            x.sort_by(f64::total_cmp);
            x[x.len() / 2]
        };
        let (lp, sp) = (med(&local, |r| r.0), med(&split, |r| r.0));
        results.push(CrossResult {
            name: name.to_string(),
            participants: network.participants.len(),
            remote_participants: remote_n,
            local_stage_p50_us: lp,
            split_stage_p50_us: sp,
            split_stage_p99_us: med(&split, |r| r.1),
            local_steps_per_s: med(&local, |r| r.2),
            split_steps_per_s: med(&split, |r| r.2),
            crossing_cost_per_stage_us: sp - lp,
            identical_to_in_process: local.iter().chain(&split).all(|r| r.3),
        });
    }
    drop(daemon);
    let mut out = String::from(
        "case                        | P  | on b | stage p50 local µs | split µs | split p99 µs | steps/s local | split | crossing µs/stage | identical\n",
    );
    for r in &results {
        out.push_str(&format!(
            "{:<27} | {:>2} | {:>4} | {:>18.1} | {:>8.1} | {:>12.1} | {:>13.0} | {:>5.0} | {:>17.1} | {}\n",
            r.name,
            r.participants,
            r.remote_participants,
            r.local_stage_p50_us,
            r.split_stage_p50_us,
            r.split_stage_p99_us,
            r.local_steps_per_s,
            r.split_steps_per_s,
            r.crossing_cost_per_stage_us,
            if r.identical_to_in_process { "yes" } else { "NO" }
        ));
    }
    if let Some(path) = &args.json {
        let doc = serde_json::json!({ "machine": crate::bench::machine(), "cross_host": results });
        crate::output::write_atomic(path, (doc.to_string() + "\n").as_bytes())?;
    }
    print!("{out}");
    // A case whose records differ from the in-process run's says so in the table: exit 1.
    Ok(Outcome::Code(u8::from(
        !results.iter().all(|r| r.identical_to_in_process),
    )))
}
