//! The data plane on iceoryx2: publish–subscribe here, the blackboard in [`blackboard`]. The
//! only module that knows iceoryx2. It implements [`crate::plane`]'s `DataPlane`
//! ([`Transport`], [`Blackboard`]), `Publish` ([`Output`], [`BoardOutput`]) and `Take`
//! ([`Input`], [`BoardInput`]).
//!
//! Every participant publishes its outputs on its own service `out/<name>` (one publisher,
//! one subscriber per reader); every participant publishes its recorded values on the shared
//! service `records` (one publisher per participant, the coordinator subscribes). Each
//! sample is a [`StageHeader`] plus `[f64]`. Services are sized from the topology, safe
//! overflow is off (a lost sample becomes a tag error, never silent), and the per-node
//! dead-node scans are off: the coordinator cleans up after dead nodes itself.

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

/// Header of every sample: whose run, which step and stage it belongs to.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("cosync_StageHeader_v1")]
#[repr(C)]
pub struct StageHeader {
    /// Random per-run id: a sample of another run is refused.
    pub run: u64,
    /// Step k (0-based).
    pub step: u64,
    /// Stage (1-based, up to the method's stages).
    pub stage: u32,
    /// Index of the publishing participant.
    pub source: u32,
}

type Svc = ipc::Service;

mod blackboard;
pub use blackboard::{Blackboard, BoardInput, BoardOutput};

use crate::plane::{DataError, DataPlane, Publish, ServiceSpec, Tag, Take};
use iceoryx2::node::{NodeCreationFailure, NodeListFailure};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::reader::{EntryHandleError, ReaderCreateError};
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::writer::{EntryHandleMutError, WriterCreateError};
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::service::builder::blackboard::{BlackboardCreateError, BlackboardOpenError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};

/// Failures of iceoryx2, each with iceoryx2's own (`Copy + Eq`) error value: callers match
/// variants, never message text. The message is iceoryx2's variant name, which is what users search for.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Iceoryx2Error {
    /// A name or path iceoryx2 does not accept (root path, prefix, node or service name).
    #[error("iceoryx2: {what}: {reason}")]
    Name { what: String, reason: String },
    #[error("iceoryx2: create node: {0:?}")]
    Node(NodeCreationFailure),
    #[error("iceoryx2: open service {service}: {error:?}")]
    Service {
        service: String,
        error: PublishSubscribeOpenOrCreateError,
    },
    #[error("iceoryx2: publisher on {service}: {error:?}")]
    Publisher {
        service: String,
        error: PublisherCreateError,
    },
    #[error("iceoryx2: subscriber on {service}: {error:?}")]
    Subscriber {
        service: String,
        error: SubscriberCreateError,
    },
    #[error("iceoryx2: loan: {0:?}")]
    Loan(LoanError),
    #[error("iceoryx2: send: {0:?}")]
    Send(SendError),
    #[error("iceoryx2: {what}: {error:?}")]
    Receive { what: String, error: ReceiveError },
    #[error("iceoryx2: list nodes: {0:?}")]
    ListNodes(NodeListFailure),
    #[error("iceoryx2: create blackboard {service}: {error:?}")]
    BoardCreate {
        service: String,
        error: BlackboardCreateError,
    },
    #[error("iceoryx2: open blackboard {service}: {error:?}")]
    BoardOpen {
        service: String,
        error: BlackboardOpenError,
    },
    #[error("iceoryx2: writer on {service}: {error:?}")]
    Writer {
        service: String,
        error: WriterCreateError,
    },
    #[error("iceoryx2: reader on {service}: {error:?}")]
    Reader {
        service: String,
        error: ReaderCreateError,
    },
    #[error("iceoryx2: entry of {service}: {error:?}")]
    WriteEntry {
        service: String,
        error: EntryHandleMutError,
    },
    #[error("iceoryx2: entry of {service}: {error:?}")]
    ReadEntry {
        service: String,
        error: EntryHandleError,
    },
    /// An output too long for the blackboard's largest entry.
    #[error(
        "{service}: {len} values do not fit a blackboard entry (at most {max}); use --data-plane pubsub"
    )]
    BoardCapacity {
        service: String,
        len: usize,
        max: usize,
    },
}

impl From<Iceoryx2Error> for DataError {
    fn from(e: Iceoryx2Error) -> Self {
        DataError::Transport(Box::new(e))
    }
}

/// The data plane's errors (this transport's own failures are [`Iceoryx2Error`]s inside
/// [`DataError::Transport`]).
pub type TransportError = DataError;

fn name_error(what: String, e: impl std::fmt::Debug) -> DataError {
    Iceoryx2Error::Name {
        what,
        reason: format!("{e:?}"),
    }
    .into()
}

/// Where a run's iceoryx2 files live: its own root directory and file prefix, so runs never
/// see each other and a run's leftovers can be found and removed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RunLocation {
    /// Absolute directory (created owner-only by the coordinator).
    pub root: String,
    /// Prefix of every file iceoryx2 creates, e.g. `cosync_1a2b3c4d_`.
    pub prefix: String,
}

impl RunLocation {
    /// The iceoryx2 configuration of this run, dead-node scans off.
    pub fn config(&self) -> Result<Config, DataError> {
        let mut config = Config::default();
        let mut root = self.root.clone();
        if !root.ends_with('/') {
            root.push('/');
        }
        let path =
            Path::new(root.as_bytes()).map_err(|e| name_error(format!("root path {root}"), e))?;
        config.global.set_root_path(&path);
        config.global.prefix = FileName::new(self.prefix.as_bytes())
            .map_err(|e| name_error(format!("prefix {}", self.prefix), e))?;
        config.global.node.cleanup_dead_nodes_on_creation = false;
        config.global.node.cleanup_dead_nodes_on_destruction = false;
        config.global.service.cleanup_dead_nodes_on_open = false;
        // Creation under load can take long on two cores shared by hundreds of processes.
        config.global.creation_timeout = std::time::Duration::from_secs(10);
        Ok(config)
    }
}

/// How long a participant keeps trying to open a service another process is still creating.
const CREATION_PATIENCE: std::time::Duration = std::time::Duration::from_secs(30);

/// Whether an open-or-create failure is a race with a concurrent creator (worth retrying).
fn transient(e: &PublishSubscribeOpenOrCreateError) -> bool {
    use PublishSubscribeCreateError as Create;
    use PublishSubscribeOpenError as Open;
    use PublishSubscribeOpenOrCreateError as Either;
    matches!(
        e,
        Either::PublishSubscribeOpenError(
            Open::DoesNotExist | Open::ServiceInCorruptedState | Open::HangsInCreation
        ) | Either::PublishSubscribeCreateError(
            Create::ServiceInCorruptedState
                | Create::AlreadyExists
                | Create::IsBeingCreatedByAnotherInstance
                | Create::HangsInCreation
        )
    )
}

/// One process's connection to the data plane.
pub struct Transport {
    node: Node<Svc>,
    run: u64,
}

/// A publisher of stage-tagged `[f64]` samples.
pub struct Output {
    publisher: Publisher<Svc, [f64], StageHeader>,
    _service: PubSubFactory<Svc, [f64], StageHeader>,
    len: usize,
    run: u64,
    source: u32,
}

/// A subscriber to one source's samples.
pub struct Input {
    subscriber: Subscriber<Svc, [f64], StageHeader>,
    _service: PubSubFactory<Svc, [f64], StageHeader>,
    /// The source's participant name, for messages.
    pub source_name: String,
    pub len: usize,
    run: u64,
}

impl Transport {
    /// Creates this process's iceoryx2 node (signal handling left to cosync).
    pub fn new(location: &RunLocation, node_name: &str, run: u64) -> Result<Self, DataError> {
        Self::with_config(location.config()?, node_name, run)
    }

    /// A participant's node: as [`Transport::new`], but its subscribers keep no room for
    /// expired connections. iceoryx2 sizes each subscriber's connection table as the service's
    /// publishers plus `subscriber_expired_connection_buffer` (default 128, about 3.6 kB
    /// each), allocated and touched at creation: 460 kB per input, most of a participant's
    /// private memory and about a fifth of its setup (BENCHMARKS.md §7, 1,024 participants).
    /// A participant's sources live as long as the run, and one that dies fails the run, so
    /// their samples never outlive their connection. The coordinator keeps the default: its
    /// records subscriber may still read a dead participant's last row.
    pub fn participant(
        location: &RunLocation,
        node_name: &str,
        run: u64,
    ) -> Result<Self, DataError> {
        let mut config = location.config()?;
        // At least the services' `subscriber_max_borrowed_samples` (1), or iceoryx2 warns.
        config
            .defaults
            .publish_subscribe
            .subscriber_expired_connection_buffer = 1;
        Self::with_config(config, node_name, run)
    }

    fn with_config(config: Config, node_name: &str, run: u64) -> Result<Self, DataError> {
        let name = NodeName::new(node_name)
            .map_err(|e| name_error(format!("node name {node_name}"), e))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(Iceoryx2Error::Node)?;
        Ok(Self { node, run })
    }

    fn service(
        &self,
        spec: &ServiceSpec,
    ) -> Result<PubSubFactory<Svc, [f64], StageHeader>, DataError> {
        let name = ServiceName::new(&spec.name)
            .map_err(|e| name_error(format!("service name {}", spec.name), e))?;
        // With hundreds of processes on two cores, the process creating a service can be
        // descheduled mid-creation for longer than iceoryx2 waits; an opener then sees a
        // service that does not exist yet (or is still being created). Retry until
        // `CREATION_PATIENCE` has passed instead of failing the run.
        let deadline = std::time::Instant::now() + CREATION_PATIENCE;
        loop {
            let result = self
                .node
                .service_builder(&name)
                .publish_subscribe::<[f64]>()
                .user_header::<StageHeader>()
                .enable_safe_overflow(false)
                .history_size(0)
                .subscriber_max_buffer_size(spec.buffer)
                .subscriber_max_borrowed_samples(1)
                .max_publishers(spec.max_publishers)
                .max_subscribers(spec.max_subscribers)
                .max_nodes(spec.max_publishers + spec.max_subscribers)
                .open_or_create();
            match result {
                Ok(service) => return Ok(service),
                Err(e) if std::time::Instant::now() < deadline && transient(&e) => {
                    std::thread::sleep(std::time::Duration::from_millis(5));
                }
                Err(error) => {
                    return Err(Iceoryx2Error::Service {
                        service: spec.name.clone(),
                        error,
                    }
                    .into());
                }
            }
        }
    }
}

impl DataPlane for Transport {
    type Publisher = Output;
    type Subscriber = Input;
    type RecordPublisher = Output;
    type RecordSubscriber = Input;

    fn publisher(&self, spec: &ServiceSpec, source: u32) -> Result<Output, DataError> {
        let service = self.service(spec)?;
        // A full reader queue cannot happen when the protocol is followed (a reader takes
        // every sample of a stage before the next one is published); should it happen, the
        // sample is dropped and the reader sees the gap as a tag error (`Take::take`) instead
        // of the publisher spinning. It also keeps iceoryx2's delivery on its direct
        // `try_send` path, without the retry loop's wrapper (BENCHMARKS.md §7).
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(spec.len.max(1))
            .max_loaned_samples(1)
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|error| Iceoryx2Error::Publisher {
                service: spec.name.clone(),
                error,
            })?;
        Ok(Output {
            publisher,
            _service: service,
            len: spec.len,
            run: self.run,
            source,
        })
    }

    fn subscriber(&self, spec: &ServiceSpec, source_name: &str) -> Result<Input, DataError> {
        let service = self.service(spec)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(spec.buffer)
            .create()
            .map_err(|error| Iceoryx2Error::Subscriber {
                service: spec.name.clone(),
                error,
            })?;
        Ok(Input {
            subscriber,
            _service: service,
            source_name: source_name.to_string(),
            len: spec.len,
            run: self.run,
        })
    }

    fn record_publisher(&self, spec: &ServiceSpec, source: u32) -> Result<Output, DataError> {
        self.publisher(spec, source)
    }

    fn record_subscriber(&self, spec: &ServiceSpec) -> Result<Input, DataError> {
        self.subscriber(spec, "records")
    }
}

impl Publish for Output {
    #[inline]
    fn publish(&self, step: u64, stage: u32, values: &[f64]) -> Result<(), DataError> {
        let mut sample = self
            .publisher
            .loan_slice_uninit(self.len)
            .map_err(Iceoryx2Error::Loan)?;
        *sample.user_header_mut() = StageHeader {
            run: self.run,
            step,
            stage,
            source: self.source,
        };
        let sample = sample.write_from_slice(values);
        sample.send().map_err(Iceoryx2Error::Send)?;
        Ok(())
    }
}

impl Input {
    /// One receive: `None` when no sample is there.
    #[inline]
    fn receive(
        &self,
        what: impl FnOnce() -> String,
    ) -> Result<Option<iceoryx2::sample::Sample<Svc, [f64], StageHeader>>, DataError> {
        self.subscriber.receive().map_err(|error| {
            Iceoryx2Error::Receive {
                what: what(),
                error,
            }
            .into()
        })
    }

    /// Checks a received sample's tag and length and copies it into `out`.
    #[inline]
    fn accept(
        &self,
        sample: &iceoryx2::sample::Sample<Svc, [f64], StageHeader>,
        step: u64,
        stage: u32,
        out: &mut [f64],
    ) -> Result<(), DataError> {
        let h = sample.user_header();
        if h.run != self.run || h.step != step || h.stage != stage {
            return Err(DataError::WrongTag {
                source_name: self.source_name.clone(),
                run: self.run,
                step,
                stage,
                got_run: h.run,
                got_step: h.step,
                got_stage: h.stage,
            });
        }
        let payload = sample.payload();
        if payload.len() != out.len() {
            return Err(DataError::WrongLength {
                source_name: self.source_name.clone(),
                got: payload.len(),
                expected: out.len(),
            });
        }
        out.copy_from_slice(payload);
        Ok(())
    }
}

impl Take for Input {
    fn len(&self) -> usize {
        self.len
    }

    fn source_name(&self) -> &str {
        &self.source_name
    }

    /// The first receive succeeds whenever the protocol is followed (the barrier wakes a
    /// reader only after its sources published); only a miss waits.
    #[inline]
    fn take(
        &self,
        step: u64,
        stage: u32,
        out: &mut [f64],
        within: std::time::Duration,
    ) -> Result<(), DataError> {
        let what = || format!("receive from {}", self.source_name);
        let sample = match self.receive(what)? {
            Some(sample) => sample,
            None => {
                crate::plane::wait_until(std::time::Instant::now() + within, || self.receive(what))?
                    .ok_or_else(|| DataError::Missing {
                        source_name: self.source_name.clone(),
                        step,
                        stage,
                    })?
            }
        };
        self.accept(&sample, step, stage, out)
    }

    fn take_any(
        &self,
        out: &mut Vec<f64>,
        within: std::time::Duration,
    ) -> Result<Option<Tag>, DataError> {
        let what = || "receive records".to_string();
        let sample = match self.receive(what)? {
            Some(sample) => Some(sample),
            None => {
                crate::plane::wait_until(std::time::Instant::now() + within, || self.receive(what))?
            }
        };
        Ok(sample.map(|sample| {
            let h = *sample.user_header();
            out.clear();
            out.extend_from_slice(sample.payload());
            Tag {
                run: h.run,
                step: h.step,
                stage: h.stage,
                source: h.source,
            }
        }))
    }
}

/// Where iceoryx2 puts its POSIX shared-memory segments (`shm_open` names) on Linux.
const SHM_DIR: &str = "/dev/shm";

/// Takes the group and other permission bits off every file of this run in `/dev/shm`
/// (`<prefix>*`); returns how many it changed. iceoryx2 0.10 creates every
/// segment owner-only except one, its per-prefix node counter `<prefix>…node.<version>.global_mgmt`,
/// which it makes readable and writable by everyone (`enable_global_access`). The coordinator
/// calls this right after creating its own node, the first node of a run, so that the segment is
/// owner-only before any participant connects. Only regular files are touched, never through a
/// symbolic link; a file of the run that is not a regular file of this user (something another
/// user planted under the run's prefix) is an error, and the run does not go on with it.
pub fn restrict_permissions(location: &RunLocation) -> std::io::Result<usize> {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    let uid = rustix::process::getuid().as_raw();
    let mut changed = 0;
    for e in std::fs::read_dir(SHM_DIR)?.flatten() {
        if !e
            .file_name()
            .as_encoded_bytes()
            .starts_with(location.prefix.as_bytes())
        {
            continue;
        }
        let Ok(meta) = std::fs::symlink_metadata(e.path()) else {
            continue;
        };
        if !meta.is_file() || meta.uid() != uid {
            return Err(std::io::Error::other(format!(
                "{} is not a regular file owned by uid {uid} (owner uid {}): refusing to use it",
                e.path().display(),
                meta.uid()
            )));
        }
        if meta.mode() & 0o077 != 0 {
            std::fs::set_permissions(
                e.path(),
                std::fs::Permissions::from_mode(meta.mode() & 0o700),
            )?;
            changed += 1;
        }
    }
    Ok(changed)
}

/// iceoryx2 0.10's per-prefix node counter: `<prefix><sha1 of the Rust type name
/// "iceoryx2::node::global_management_segment::State"><_node><.0_10_0.global_mgmt>`, a
/// `{ version: u64, node_counter: u32 }` (16 bytes) whose version word is the package version
/// `major << 32 | minor << 16 | patch`. iceoryx2 pins at `=0.10.0`; the test below checks that a
/// node of this iceoryx2 uses exactly the segment [`create_node_counter`] made.
const NODE_COUNTER_NAME: &str = "9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt";
const NODE_COUNTER_VERSION: u64 = 10 << 16;
const NODE_COUNTER_LEN: u64 = 16;

/// Creates iceoryx2's node counter of this run owner-only (0600) before any iceoryx2 node
/// exists. iceoryx2 0.10 creates it itself with `enable_global_access`, i.e. `fchmod` 0666 —
/// whatever the umask — and [`restrict_permissions`] could take those bits off only afterwards:
/// in that window another local user could open it read-write and keep the descriptor, then
/// reset the counter and make later nodes fail with `UnableToGenerateUniqueNodeId`. A counter
/// that already exists is opened by iceoryx2 as it is, so no world-accessible file of the run
/// ever exists. Built as iceoryx2 builds it: write-only (not yet readable = not initialised)
/// until the version word is written, then readable and writable by the owner.
/// Returns the open file; its path is `SHM_DIR/<prefix>NODE_COUNTER_NAME`.
pub fn create_node_counter(location: &RunLocation) -> std::io::Result<std::fs::File> {
    use rustix::fs::{Mode, OFlags};
    let path =
        std::path::PathBuf::from(SHM_DIR).join(format!("{}{NODE_COUNTER_NAME}", location.prefix));
    let fd = rustix::fs::open(
        &path,
        OFlags::CREATE | OFlags::EXCL | OFlags::RDWR | OFlags::CLOEXEC | OFlags::NOFOLLOW,
        Mode::WUSR,
    )?;
    let file = std::fs::File::from(fd);
    file.set_len(NODE_COUNTER_LEN)?;
    std::os::unix::fs::FileExt::write_all_at(&file, &NODE_COUNTER_VERSION.to_ne_bytes(), 0)?;
    rustix::fs::fchmod(&file, Mode::RUSR | Mode::WUSR)?;
    Ok(file)
}

/// Removes what dead iceoryx2 nodes of this run left behind; returns how many were dead.
pub fn remove_dead_nodes(location: &RunLocation) -> Result<usize, DataError> {
    let config = location.config()?;
    let mut dead = 0;
    Node::<Svc>::list(&config, |state| {
        if let NodeState::<Svc>::Dead(view) = state {
            dead += 1;
            let _ = view.try_remove_stale_resources();
        }
        CallbackProgression::Continue
    })
    .map_err(Iceoryx2Error::ListNodes)?;
    Ok(dead)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    /// The node counter made by `create_node_counter` is the one iceoryx2 uses: after two
    /// nodes it has counted two, it is still owner-only, and it is the only one of the prefix.
    #[test]
    fn iceoryx2_counts_nodes_in_the_owner_only_counter_made_before_it() {
        let dir = tempfile::tempdir_in(SHM_DIR).unwrap();
        let prefix = format!("cosync_ctr{:08x}_", std::process::id());
        let location = RunLocation {
            root: dir.path().display().to_string(),
            prefix: prefix.clone(),
        };
        let _file = create_node_counter(&location).unwrap();
        let path = std::path::PathBuf::from(SHM_DIR).join(format!("{prefix}{NODE_COUNTER_NAME}"));
        let a = Transport::new(&location, "a", 1);
        let b = Transport::new(&location, "b", 1);
        let bytes = std::fs::read(&path).unwrap();
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        let counters: Vec<String> = std::fs::read_dir(SHM_DIR)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(&prefix) && n.ends_with(".global_mgmt"))
            .collect();
        drop((a, b));
        for e in std::fs::read_dir(SHM_DIR).unwrap().flatten() {
            if e.file_name().to_string_lossy().starts_with(&prefix) {
                let _ = std::fs::remove_file(e.path());
            }
        }
        assert_eq!(counters.len(), 1, "{counters:?}");
        assert_eq!(mode, 0o600);
        let counted = u32::from_ne_bytes(bytes[8..12].try_into().unwrap());
        assert_eq!(counted, 2, "{bytes:?}");
    }

    #[test]
    fn restrict_permissions_makes_the_runs_files_owner_only_and_refuses_strangers() {
        let prefix = format!("cosync_test{:08x}_", std::process::id());
        let location = RunLocation {
            root: "/nonexistent".into(),
            prefix: prefix.clone(),
        };
        let file = std::path::PathBuf::from(SHM_DIR).join(format!("{prefix}counter"));
        let link = std::path::PathBuf::from(SHM_DIR).join(format!("{prefix}link"));
        std::fs::write(&file, b"x").unwrap();
        std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o666)).unwrap();
        let changed = restrict_permissions(&location);
        let mode = std::fs::metadata(&file).unwrap().permissions().mode() & 0o777;
        std::os::unix::fs::symlink(&file, &link).unwrap();
        let with_link = restrict_permissions(&location);
        let _ = std::fs::remove_file(&link);
        let _ = std::fs::remove_file(&file);
        assert_eq!(changed.unwrap(), 1);
        assert_eq!(mode, 0o600);
        let err = with_link.expect_err("a symbolic link under the prefix is refused");
        assert!(err.to_string().contains("is not a regular file"), "{err}");
    }
}
