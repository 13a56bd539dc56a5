//! `coordinator run --in-process` when the topology has custom plants.
//!
//! Only the custom plants' executable knows their equations, so the whole network runs in
//! that one process: the coordinator starts it once with an in-process request
//! ([`cosync_runtime::in_process`]) instead of an agent configuration; the agent (any
//! `cosync::sdk::run_plant` main) builds every participant's element — its plant at its
//! nodes, the built-in elements elsewhere — runs the same in-process reference as a built-in
//! in-process run and streams the recorded rows back, every f64 as its bits. The coordinator
//! writes them through its usual sink, so `trajectory.csv` is the file a multi-process run
//! writes, byte for byte.
//!
//! Chosen over loading the plant into the coordinator (a Rust plant has no stable ABI to be
//! loaded by, and a plugin would have to be built with the coordinator's exact compiler) and
//! over a second, in-process-only transport: the agent already holds the one copy of the
//! element code the reference runs, so nothing is duplicated.
//!
//! Refused as bad input (exit code 2) before anything is written: custom edges (an SDK
//! executable is a plant or an edge, never both), custom plants from different commands (or
//! the same command with other `args` / `working_dir`), and an executable that does not
//! answer the request (not an agent on `cosync::sdk::run_plant` or the Python package's
//! `cosync.serve_plant`, which runs the same SDK code, or one built without in-process runs).

use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

use cosync_core::network::{ElementConfig, Network, ParticipantKind};
use cosync_core::record::{Layout, RecordSink};
use cosync_core::reference::{ProcessError, RunError, RunParams};
use cosync_core::topology::CustomAgent;
use cosync_runtime::in_process::{Reply, Request};

use crate::find::Lookup;

/// How long the agent may take to build the network and answer with the record layout.
const START_TIMEOUT: Duration = Duration::from_secs(30);

/// The custom plants' agent, started and answering: it is computing the run.
pub struct Server {
    child: Guard,
    /// Where the agent extracts FMUs: removed after the agent is reaped (fields drop in
    /// order), whether it finished, hung or crashed.
    _extract: tempfile::TempDir,
    stdin: Option<ChildStdin>,
    lines: mpsc::Receiver<Result<String, std::io::Error>>,
    stderr: Arc<Mutex<String>>,
    layout: Layout,
    /// `node[1].plant.command` (`custom-plant`), for messages.
    shown: String,
}

/// Kills and reaps the agent on every exit path.
struct Guard(Child);

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Why an in-process run of custom plants cannot start (bad input, exit code 2); each message
/// names the field to change.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The owner-only directory the custom plants' FMUs are extracted to.
    #[error("{shown}: creating a temporary directory: {error}")]
    TempDir {
        shown: String,
        error: std::io::Error,
    },
    #[error(
        "{at}: `{command}` is a custom edge element: `--in-process` runs custom plants only (in their own executable), custom edges run multi-process only; expected a run without --in-process"
    )]
    CustomEdge { at: String, command: String },
    #[error(transparent)]
    Command(#[from] crate::find::CommandError),
    #[error(
        "{at}: `{shown}` is another executable than {first_location}: {first_field} (`{first_shown}`): `--in-process` runs the network inside the one cosync::sdk executable of its custom plants, so every custom plant must have the same command, args and working_dir; expected the same as {first_field}, or a run without --in-process"
    )]
    Different {
        at: String,
        shown: String,
        first_location: String,
        first_field: String,
        first_shown: String,
    },
    #[error("{shown}: cannot start {}: {source}", path.display())]
    Spawn {
        shown: String,
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{shown}: its pipes could not be opened")]
    Pipes { shown: String },
    /// The agent refused the network before its first row: why.
    #[error(
        "{shown}: `--in-process` runs the network inside this executable, which refused it: {error}"
    )]
    Refused { shown: String, error: Box<RunError> },
    /// The executable did not answer with the record layout: `answer` says what it did,
    /// `stderr` is the tail of what it printed.
    #[error(
        "{shown}: `--in-process` with custom plants runs the network inside their executable, and {answer}; expected an agent on cosync::sdk::run_plant or Python's cosync.serve_plant of this cosync version (another program runs only multi-process: run without --in-process){stderr}"
    )]
    NoLayout {
        shown: String,
        answer: String,
        stderr: String,
    },
}

/// One custom agent as the coordinator would start it.
#[derive(PartialEq)]
struct Launch {
    path: PathBuf,
    args: Vec<String>,
    working_dir: Option<String>,
}

fn field(agent: &CustomAgent) -> &str {
    if agent.field.is_empty() {
        "command"
    } else {
        &agent.field
    }
}

/// The one executable that serves every custom participant of `network`, or why there is
/// none; `Ok(None)` when the network has no custom participant.
fn the_executable(
    network: &Network,
    lookup: &Lookup,
) -> Result<Option<(Launch, String)>, StartError> {
    let mut first: Option<(Launch, &CustomAgent)> = None;
    for p in &network.participants {
        let ElementConfig::Custom(c) = &p.element else {
            continue;
        };
        let at = format!("{}: {}", c.location, field(c));
        // FMU blocks run in `fmu-agent`, as FMU plants do.
        if p.kind == ParticipantKind::Edge {
            return Err(StartError::CustomEdge {
                at,
                command: c.command.clone(),
            });
        }
        let launch = Launch {
            path: lookup.custom(c)?,
            args: c.args.clone(),
            working_dir: c.working_dir.clone(),
        };
        match &first {
            None => first = Some((launch, c)),
            Some((one, c1)) if *one != launch => {
                return Err(StartError::Different {
                    at,
                    shown: shown(c),
                    first_location: c1.location.to_string(),
                    first_field: field(c1).to_string(),
                    first_shown: shown(c1),
                });
            }
            Some(_) => {}
        }
    }
    Ok(first.map(|(launch, c)| {
        let shown = format!("{}: {} (`{}`)", c.location, field(c), c.command);
        (launch, shown)
    }))
}

/// `custom-plant --flag`: the command and its args, as written.
fn shown(c: &CustomAgent) -> String {
    std::iter::once(c.command.as_str())
        .chain(c.args.iter().map(String::as_str))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Starts the custom plants' agent on the whole network and waits for its record layout.
/// `Ok(None)`: no custom participant, the coordinator runs the reference itself. `Err`: bad
/// input (exit code 2), with the field to change.
pub fn start(
    network: &Network,
    params: RunParams,
    events: &cosync_core::event::Schedule,
    checkpoints: (Option<&cosync_core::reference::Resume>, Option<u64>),
    lookup: &Lookup,
) -> Result<Option<Server>, StartError> {
    let Some((launch, shown)) = the_executable(network, lookup)? else {
        return Ok(None);
    };
    let extract = {
        use std::os::unix::fs::PermissionsExt;
        tempfile::Builder::new()
            .prefix("cosync-run-")
            .permissions(std::fs::Permissions::from_mode(0o700))
            .tempdir()
            .map_err(|error| StartError::TempDir {
                shown: shown.clone(),
                error,
            })?
    };
    let mut cmd = Command::new(&launch.path);
    cmd.env(crate::spawn::FMU_EXTRACT_DIR_ENV, extract.path())
        .args(&launch.args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0);
    if let Some(dir) = &launch.working_dir {
        cmd.current_dir(dir);
    }
    let mut child = cmd.spawn().map_err(|source| StartError::Spawn {
        shown: shown.clone(),
        path: launch.path.clone(),
        source,
    })?;
    let (Some(mut stdin), Some(stdout), Some(mut err)) =
        (child.stdin.take(), child.stdout.take(), child.stderr.take())
    else {
        return Err(StartError::Pipes { shown });
    };
    let child = Guard(child);
    let stderr = Arc::new(Mutex::new(String::new()));
    let collected = Arc::clone(&stderr);
    std::thread::spawn(move || {
        let mut text = String::new();
        let _ = err.read_to_string(&mut text);
        if let Ok(mut s) = collected.lock() {
            *s = text;
        }
    });
    let (send, lines) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            if send.send(line).is_err() {
                break;
            }
        }
    });
    let request = Request::new(&network.participants, params)
        .with_events(events.clone())
        .with_checkpoints(checkpoints.0.cloned(), checkpoints.1);
    let text = request.to_line();
    // An agent that exits at once closes the pipe: reported below, with its stderr.
    let _ = writeln!(stdin, "{text}").and_then(|()| stdin.flush());
    let mut server = Server {
        child,
        _extract: extract,
        stdin: Some(stdin),
        lines,
        stderr,
        layout: Layout::new(Vec::new()),
        shown,
    };
    let first = server.lines.recv_timeout(START_TIMEOUT);
    let answer = match first {
        Ok(Ok(line)) => match Reply::from_line(&line) {
            Ok(Reply::Begin { shapes }) => {
                server.layout = Layout::new(shapes);
                return Ok(Some(server));
            }
            Ok(Reply::End(end)) => match end.into_result() {
                // Bad input it found before the first row (a discrete state it cannot
                // restore, an algebraic loop): its own message.
                Err(e) => {
                    return Err(StartError::Refused {
                        shown: server.shown.clone(),
                        error: Box::new(e),
                    });
                }
                Ok(_) => "it ended the run before it began".to_string(),
            },
            _ => {
                let start: String = line.chars().take(120).collect();
                format!("it answered {start:?}… instead of the record layout")
            }
        },
        Ok(Err(e)) => format!("reading its answer: {e}"),
        Err(mpsc::RecvTimeoutError::Timeout) => {
            format!("it did not answer within {} s", START_TIMEOUT.as_secs())
        }
        Err(mpsc::RecvTimeoutError::Disconnected) => server.ended(),
    };
    Err(StartError::NoLayout {
        stderr: server.stderr_tail(),
        shown: server.shown.clone(),
        answer,
    })
}

impl Server {
    /// Writes the run's rows to `sink` as the agent computes them; what
    /// [`cosync_core::reference::run`] returns for a built-in network. Setting `stop` closes
    /// the agent's stdin, which asks it to stop at the next step boundary.
    pub fn run(mut self, sink: &mut dyn RecordSink, stop: &AtomicBool) -> Result<u64, RunError> {
        sink.begin(&self.layout).map_err(RunError::Sink)?;
        let mut values = Vec::with_capacity(self.layout.width);
        loop {
            let line = match self.lines.recv_timeout(Duration::from_millis(50)) {
                Ok(Ok(line)) => line,
                Ok(Err(e)) => {
                    return Err(RunError::Process(ProcessError::Read {
                        shown: self.shown.clone(),
                        source: std::sync::Arc::new(e),
                    }));
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if stop.load(Ordering::Relaxed) {
                        self.stdin = None;
                    }
                    continue;
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(RunError::Process(ProcessError::Stopped {
                        ended: self.ended(),
                        stderr_tail: self.stderr_tail(),
                        shown: self.shown.clone(),
                    }));
                }
            };
            match Reply::from_line(&line) {
                Ok(Reply::Row {
                    step,
                    t,
                    values: row,
                }) => {
                    values.clear();
                    values.extend(row);
                    if values.len() != self.layout.width {
                        return Err(RunError::Process(ProcessError::RowWidth {
                            shown: self.shown.clone(),
                            step,
                            got: values.len(),
                            expected: self.layout.width,
                        }));
                    }
                    sink.record(step, t, &values).map_err(RunError::Sink)?;
                }
                Ok(Reply::Event { t, participant }) => sink.element_event(t, participant),
                Ok(Reply::Attempt(a)) => sink.attempt(&a),
                Ok(Reply::Steps(s)) => sink.step_stats(&s),
                Ok(Reply::Carried { step, carried }) => sink.carried(step, &carried),
                Ok(Reply::State {
                    step,
                    participant,
                    bytes,
                }) => sink
                    .discrete_state(step, participant, &bytes)
                    .map_err(RunError::Sink)?,
                Ok(Reply::End(end)) => return end.into_result(),
                _ => {
                    return Err(RunError::Process(ProcessError::Unexpected {
                        shown: self.shown.clone(),
                        line,
                    }));
                }
            }
        }
    }

    /// How the agent ended, once its stdout is closed (waits for it up to a few seconds).
    fn ended(&mut self) -> String {
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            match self.child.0.try_wait() {
                Ok(Some(status)) => {
                    return match status.code() {
                        Some(code) => format!("it exited with code {code}"),
                        None => format!("it was killed ({status})"),
                    };
                }
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(10));
                }
                _ => return "it closed its stdout".to_string(),
            }
        }
    }

    /// `its stderr ends with: …` (the last lines) on lines of their own, or nothing. Waits briefly for the
    /// reader of a process that has just exited.
    fn stderr_tail(&self) -> String {
        let deadline = Instant::now() + Duration::from_millis(500);
        loop {
            let text = self.stderr.lock().map(|s| s.clone()).unwrap_or_default();
            if !text.is_empty() || Instant::now() >= deadline {
                let lines: Vec<&str> = text.lines().collect();
                let tail = lines[lines.len().saturating_sub(8)..].join("\n    ");
                return if tail.is_empty() {
                    String::new()
                } else {
                    format!("\n  its stderr ends with:\n    {tail}")
                };
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}
