//! `run --checkpoint-every N` and `run --resume FILE`: the files of
//! [`cosync_core::checkpoint`]. A checkpoint is made from the recorded row of its step, which
//! holds every participant's full state in both run modes (so taking one costs the run
//! nothing but the write); it is written to a temporary file in the results folder, synced
//! and renamed into place, so a killed run never leaves half a checkpoint under its name.

use std::io::Write;
use std::path::{Path, PathBuf};

use cosync_core::checkpoint::{
    Checkpoint, CheckpointError, DiscreteFile, computation_hash, discrete_file_name, fnv1a,
};
use cosync_core::event::Schedule;
use cosync_core::network::ParticipantConfig;
use cosync_core::record::Layout;
use cosync_core::reference::Resume;

/// Largest checkpoint file read (a state vector per participant is far below it).
const MAX_BYTES: u64 = 1 << 30;

/// Why a checkpoint cannot be resumed (exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum ResumeError {
    #[error("--resume {}: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("--resume {}: {source}", path.display())]
    Format {
        path: PathBuf,
        source: CheckpointError,
    },
    #[error(
        "--resume {}: the checkpoint is of another run (topology `{theirs}`, hash {their_hash:016x}; this run's is {our_hash:016x}): resume it with the topology, --seed and --set it was taken with",
        path.display()
    )]
    OtherRun {
        path: PathBuf,
        theirs: String,
        their_hash: u64,
        our_hash: u64,
    },
    #[error("--resume {}: {why}", path.display())]
    Misfit { path: PathBuf, why: String },
    /// A discrete-state file the checkpoint names is missing, unreadable or not the one it
    /// was written with.
    #[error(
        "--resume {}: {}: {why}; expected the file written with the checkpoint, unchanged, beside it",
        checkpoint.display(),
        file.display()
    )]
    DiscreteFile {
        checkpoint: PathBuf,
        file: PathBuf,
        why: DiscreteWhy,
    },
}

/// What is wrong with a discrete-state file of a checkpoint.
#[derive(Debug, thiserror::Error)]
pub enum DiscreteWhy {
    #[error("{0}")]
    Read(std::io::Error),
    #[error(
        "its FNV-1a 64 is {got:016x}, the checkpoint says {expected:016x} (the file was changed or replaced)"
    )]
    Changed { got: u64, expected: u64 },
    #[error(
        "the checkpoint names it for participant {participant}, which is not one of this run's {count} participants"
    )]
    NoParticipant { participant: String, count: usize },
    #[error("the checkpoint names it with a path, not a file name beside it")]
    NotAName,
}

/// Reads `path` and checks it belongs to this run; the states to continue from.
pub fn load(
    path: &Path,
    participants: &[ParticipantConfig],
    events: &Schedule,
    params: &cosync_core::reference::RunParams,
) -> Result<Resume, ResumeError> {
    let (h, method, steps) = (params.h, params.method, params.steps);
    // A FIFO or device is refused at once: neither blocks nor reads without end.
    let bytes =
        cosync_files::read_regular(path, MAX_BYTES).map_err(|source| ResumeError::Read {
            path: path.to_path_buf(),
            source,
        })?;
    let c = Checkpoint::decode(&bytes).map_err(|source| ResumeError::Format {
        path: path.to_path_buf(),
        source,
    })?;
    // Steps of a dense-output run end on the checkpoint rows of the run that wrote it: the
    // resumed run lands where that one did, whatever its own --checkpoint-every.
    let mut landing = *params;
    if let (Some(control), Some(stepping)) = (&mut landing.control, &c.stepping) {
        control.land_every = stepping.land_every;
    }
    let ours = computation_hash(participants, events, &landing);
    if c.topology_hash != ours || c.h_bits != h.to_bits() {
        return Err(ResumeError::OtherRun {
            path: path.to_path_buf(),
            theirs: c.topology.clone(),
            their_hash: c.topology_hash,
            our_hash: ours,
        });
    }
    let misfit = |why: String| ResumeError::Misfit {
        path: path.to_path_buf(),
        why,
    };
    if c.step >= steps {
        return Err(misfit(format!(
            "the checkpoint is at step {}, and this run ends at step {steps}: give --steps more than {}",
            c.step, c.step
        )));
    }
    if method.is_adaptive() && c.stepping.is_none() {
        return Err(misfit(format!(
            "method `{}` resumes from a checkpoint with its step-size controller's state (format version {}), this one has none",
            method.name(),
            cosync_core::checkpoint::VERSION
        )));
    }
    if c.states.len() != participants.len() {
        return Err(misfit(format!(
            "{} participants in the checkpoint, {} in the run",
            c.states.len(),
            participants.len()
        )));
    }
    let mut states = Vec::with_capacity(participants.len());
    for ((name, x), p) in c.states.into_iter().zip(participants) {
        let expected = p
            .element
            .build()
            .map_or(p.x0.len(), |e| e.state_names().len());
        if name != p.name || (expected != 0 && expected != x.len()) {
            return Err(misfit(format!(
                "participant {name} with {} states does not fit {} with {expected}",
                x.len(),
                p.name
            )));
        }
        states.push(x);
    }
    let discrete = discrete_states(path, &c.discrete, participants)?;
    Ok(Resume {
        step: c.step,
        states,
        stepping: c.stepping,
        discrete,
    })
}

/// The bytes of each participant's discrete-state file the checkpoint at `path` names (in
/// the checkpoint's directory), each checked against its hash; `None` for the others.
fn discrete_states(
    path: &Path,
    files: &[DiscreteFile],
    participants: &[ParticipantConfig],
) -> Result<Vec<Option<Vec<u8>>>, ResumeError> {
    let mut out = vec![
        None;
        if files.is_empty() {
            0
        } else {
            participants.len()
        }
    ];
    let dir = path.parent().unwrap_or(Path::new("."));
    for f in files {
        let file = dir.join(&f.file);
        let bad = |why| ResumeError::DiscreteFile {
            checkpoint: path.to_path_buf(),
            file: file.clone(),
            why,
        };
        if Path::new(&f.file).file_name() != Some(std::ffi::OsStr::new(&f.file)) {
            return Err(bad(DiscreteWhy::NotAName));
        }
        let Some(p) = participants.iter().position(|p| p.name == f.participant) else {
            return Err(bad(DiscreteWhy::NoParticipant {
                participant: f.participant.clone(),
                count: participants.len(),
            }));
        };
        let bytes =
            cosync_files::read_regular(&file, MAX_BYTES).map_err(|e| bad(DiscreteWhy::Read(e)))?;
        let got = fnv1a(&bytes);
        if got != f.fnv {
            return Err(bad(DiscreteWhy::Changed {
                got,
                expected: f.fnv,
            }));
        }
        out[p] = Some(bytes);
    }
    Ok(out)
}

/// Writes `checkpoint-<step>.bin` every `every` steps from the recorded rows.
pub struct Writer {
    dir: PathBuf,
    every: u64,
    /// No checkpoint at the run's first step (it is the one resumed from).
    first: u64,
    steps: u64,
    hash: u64,
    topology: String,
    h: f64,
    /// Per participant: name, offset of its state in a row, state length.
    slots: Vec<(String, usize, usize)>,
    /// The checkpoints written, in order.
    pub written: Vec<PathBuf>,
    /// A run stepped attempt by attempt: its controller's state past the row of this step.
    carried: Option<(u64, cosync_core::step_control::Carried)>,
    /// The discrete-state files written for the checkpoint of this step (an in-process run
    /// hands the elements' states to the sink; participants of a multi-process run write
    /// their own files, found beside the checkpoint).
    discrete: Vec<(u64, DiscreteFile)>,
}

impl Writer {
    /// `hash`: [`computation_hash`] of the run (as planned, before a resume's states).
    pub fn new(
        dir: &Path,
        every: u64,
        first: u64,
        steps: u64,
        hash: u64,
        h: f64,
        topology: &str,
    ) -> Self {
        Self {
            dir: dir.to_path_buf(),
            every,
            first,
            steps,
            hash,
            topology: topology.to_string(),
            h,
            slots: Vec::new(),
            written: Vec::new(),
            carried: None,
            discrete: Vec::new(),
        }
    }

    /// Whether a checkpoint is taken from the row of `step`.
    pub fn wants(&self, step: u64) -> bool {
        step > self.first && step <= self.steps && step.is_multiple_of(self.every)
    }

    /// Participant `participant`'s discrete state at the row of `step`, told before that
    /// row: written into its file beside the checkpoint (temporary file, synced, renamed).
    pub fn discrete_state(
        &mut self,
        step: u64,
        participant: usize,
        bytes: &[u8],
    ) -> std::io::Result<()> {
        if !self.wants(step) {
            return Ok(());
        }
        let Some((name, _, _)) = self.slots.get(participant) else {
            return Ok(());
        };
        let file = discrete_file_name(step, name);
        write_atomically(&self.dir.join(&file), bytes)?;
        self.discrete.push((
            step,
            DiscreteFile {
                participant: name.clone(),
                file,
                fnv: fnv1a(bytes),
            },
        ));
        Ok(())
    }

    /// The discrete-state files of the checkpoint at `step`: those told for it, and those
    /// a participant wrote beside it (each read to hash it).
    fn discrete_files(&mut self, step: u64) -> std::io::Result<Vec<DiscreteFile>> {
        let mut told: Vec<DiscreteFile> = std::mem::take(&mut self.discrete)
            .into_iter()
            .filter(|(at, _)| *at == step)
            .map(|(_, f)| f)
            .collect();
        let mut out = Vec::new();
        for (name, _, _) in &self.slots {
            if let Some(i) = told.iter().position(|f| &f.participant == name) {
                out.push(told.swap_remove(i));
                continue;
            }
            let file = discrete_file_name(step, name);
            match std::fs::read(self.dir.join(&file)) {
                Ok(bytes) => out.push(DiscreteFile {
                    participant: name.clone(),
                    file,
                    fnv: fnv1a(&bytes),
                }),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(e),
            }
        }
        Ok(out)
    }

    /// The results folder the checkpoints go to.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    pub fn begin(&mut self, layout: &Layout) {
        self.slots = layout
            .shapes
            .iter()
            .zip(&layout.offsets)
            .map(|(s, &o)| (s.name.clone(), o, s.states.len()))
            .collect();
        self.remove_stale();
    }

    /// Discrete-state files an earlier run left in the folder for the steps this run
    /// checkpoints: a checkpoint lists the files beside it, so one of them must be this run's.
    fn remove_stale(&self) {
        let Ok(entries) = std::fs::read_dir(&self.dir) else {
            return;
        };
        for e in entries.flatten() {
            let name = e.file_name();
            let Some(step) = name
                .to_str()
                .and_then(|n| n.strip_prefix("checkpoint-"))
                .filter(|n| n.ends_with(".fmustate"))
                .and_then(|n| n.split_once('.'))
                .and_then(|(k, _)| k.parse::<u64>().ok())
            else {
                continue;
            };
            if self.wants(step) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }

    /// What the controller carries past the row of `step`, told before that row.
    pub fn carried(&mut self, step: u64, carried: &cosync_core::step_control::Carried) {
        self.carried = Some((step, *carried));
    }

    /// The row of `step`: a checkpoint when the step is one.
    pub fn row(&mut self, step: u64, row: &[f64]) -> std::io::Result<()> {
        if !self.wants(step) {
            return Ok(());
        }
        let discrete = self.discrete_files(step)?;
        let c = Checkpoint {
            topology_hash: self.hash,
            topology: self.topology.clone(),
            step,
            h_bits: self.h.to_bits(),
            states: self
                .slots
                .iter()
                .map(|(name, o, n)| (name.clone(), row[*o..*o + *n].to_vec()))
                .collect(),
            stepping: (self.carried).filter(|(at, _)| *at == step).map(|(_, c)| c),
            discrete,
        };
        let path = self.dir.join(format!("checkpoint-{step}.bin"));
        write_atomically(&path, &c.encode())?;
        self.written.push(path);
        Ok(())
    }
}

/// `bytes` into `path` through a temporary file beside it, synced, then renamed.
fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut tmp = tempfile::NamedTempFile::new_in(dir)?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}
