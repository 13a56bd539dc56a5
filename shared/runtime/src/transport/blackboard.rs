//! The blackboard data plane: every participant's outputs in one iceoryx2 blackboard of its
//! own (`out/<name>`, one writer, a reader per consumer), records still on publish–subscribe.
//!
//! Lock step needs no queue: a reader wants the value its source wrote for the stage it is in,
//! and the barrier already orders every write of a round before every read of a later round.
//! A blackboard entry is a cell written with a copy and one atomic, read with a copy and a
//! compare-exchange: no allocation, no queue to scan, no connection walk per sample.
//!
//! **Two entries per output, chosen by the publication's number.** Publication n (1, 2, … in
//! the order the participant publishes) goes to entry n mod 2 with its number and tag. A
//! participant publishes once per stage: the value of stage g either in the last round of stage
//! g − 1 (level 0: right after its derivative; the prime for the first) or in its output round
//! of stage g. Every read of it happens in a round of stage g after that write. Publication
//! n + 1 (stage g + 1) may be written in the same round as those reads, but lands in the other
//! entry; publication n + 2, the next to use this entry, is written no earlier than the last
//! round of stage g + 1, after the coordinator saw every round of stage g complete. The
//! barrier's release (a participant's done) → acquire (the coordinator's wait) → release (its
//! next command) → acquire (the wake) chain makes every read of n happen before that write.
//! So no value is overwritten while a reader of it can still read it.
//!
//! A reader counts the publications it took (each port is read exactly once per stage) and
//! accepts only publication n tagged with the expected run, step and stage: a repeated or
//! dropped publication shows up as a wrong number or tag, as a queue's would.

use std::cell::Cell;
use std::time::{Duration, Instant};

use iceoryx2::port::reader::{EntryHandle, Reader};
use iceoryx2::port::writer::{EntryHandleMut, Writer};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::blackboard::PortFactory as BoardFactory;

use super::{CREATION_PATIENCE, Iceoryx2Error, Input, Output, RunLocation, Svc, Transport};
use crate::plane::{DataError, DataPlane, Publish, ServiceSpec, Tag, Take};

/// The entries' keys: 0 and 1, by publication parity.
type Key = u64;

/// Words before the values in an entry: run, publication number, step, stage | source << 32,
/// value count. Values follow as f64 bits.
const HEADER: usize = 5;

/// A participant's node on the blackboard plane (its records go through [`Transport`]).
pub struct Blackboard {
    transport: Transport,
}

impl Blackboard {
    /// A node that reads participants' boards without being one (`check-agent`), as
    /// [`Transport::new`].
    pub fn new(location: &RunLocation, node_name: &str, run: u64) -> Result<Self, DataError> {
        Ok(Self {
            transport: Transport::new(location, node_name, run)?,
        })
    }

    /// A participant's node (as [`Transport::participant`]).
    pub fn participant(
        location: &RunLocation,
        node_name: &str,
        run: u64,
    ) -> Result<Self, DataError> {
        Ok(Self {
            transport: Transport::participant(location, node_name, run)?,
        })
    }
}

/// The entry sizes, in words: an output takes the smallest that holds its header and values.
/// Each is its own value type (iceoryx2 blackboards hold fixed-size values).
macro_rules! widths {
    ($($variant:ident = $w:literal),+) => {
        /// A writer's two entry handles, of one width.
        enum Writes {
            $($variant([EntryHandleMut<Svc, Key, [u64; $w]>; 2]),)+
        }
        /// A reader's two entry handles, of one width.
        enum Reads {
            $($variant([EntryHandle<Svc, Key, [u64; $w]>; 2]),)+
        }
        /// The largest value count an entry holds.
        const MAX_VALUES: usize = max_width() - HEADER;
        const fn max_width() -> usize {
            let mut m = 0;
            $(if $w > m { m = $w; })+
            m
        }

        fn create_board(
            transport: &Transport,
            spec: &ServiceSpec,
            name: &ServiceName,
        ) -> Result<(BoardFactory<Svc, Key>, Writer<Svc, Key>, Writes), DataError> {
            let words = HEADER + spec.len;
            $(if words <= $w {
                let service = transport
                    .node
                    .service_builder(name)
                    .blackboard_creator::<Key>()
                    .max_readers(spec.max_subscribers.max(1))
                    .max_nodes(spec.max_subscribers.max(1) + 1)
                    .add::<[u64; $w]>(0, [0; $w])
                    .add::<[u64; $w]>(1, [0; $w])
                    .create()
                    .map_err(|error| Iceoryx2Error::BoardCreate { service: spec.name.clone(), error })?;
                let writer = service.writer_builder().create().map_err(|error| {
                    Iceoryx2Error::Writer { service: spec.name.clone(), error }
                })?;
                let entry = |key: Key| {
                    writer.entry::<[u64; $w]>(&key).map_err(|error| Iceoryx2Error::WriteEntry {
                        service: spec.name.clone(),
                        error,
                    })
                };
                let entries = [entry(0)?, entry(1)?];
                return Ok((service, writer, Writes::$variant(entries)));
            })+
            Err(too_long(spec))
        }

        fn open_board(
            transport: &Transport,
            spec: &ServiceSpec,
            name: &ServiceName,
        ) -> Result<(BoardFactory<Svc, Key>, Reader<Svc, Key>, Reads), DataError> {
            let words = HEADER + spec.len;
            $(if words <= $w {
                let service = open_service(transport, spec, name)?;
                let reader = service.reader_builder().create().map_err(|error| {
                    Iceoryx2Error::Reader { service: spec.name.clone(), error }
                })?;
                let entry = |key: Key| {
                    reader.entry::<[u64; $w]>(&key).map_err(|error| Iceoryx2Error::ReadEntry {
                        service: spec.name.clone(),
                        error,
                    })
                };
                let entries = [entry(0)?, entry(1)?];
                return Ok((service, reader, Reads::$variant(entries)));
            })+
            Err(too_long(spec))
        }

        impl Writes {
            #[inline]
            fn write(&self, serial: u64, header: [u64; HEADER], values: &[f64]) {
                match self {
                    $(Self::$variant(e) => e[(serial & 1) as usize].update_with_copy(fill::<$w>(header, values)),)+
                }
            }
        }

        impl Reads {
            /// Calls `f` with the words of the entry publication `serial` belongs in (always
            /// inlined, as [`Take::take`] that calls it on every stage).
            #[inline(always)]
            fn read<T>(&self, serial: u64, f: impl FnOnce(&[u64]) -> T) -> T {
                match self {
                    $(Self::$variant(e) => f(&*e[(serial & 1) as usize].get()),)+
                }
            }
        }
    };
}

widths!(W8 = 8, W16 = 16, W64 = 64, W256 = 256);

fn too_long(spec: &ServiceSpec) -> DataError {
    Iceoryx2Error::BoardCapacity {
        service: spec.name.clone(),
        len: spec.len,
        max: MAX_VALUES,
    }
    .into()
}

/// An entry's words: the header, then the values' bits, then zeros.
#[inline]
fn fill<const W: usize>(header: [u64; HEADER], values: &[f64]) -> [u64; W] {
    let mut words = [0u64; W];
    words[..HEADER].copy_from_slice(&header);
    for (w, v) in words[HEADER..].iter_mut().zip(values) {
        *w = v.to_bits();
    }
    words
}

/// Opens a board another participant creates, retrying while it does not exist yet (its
/// creator may not have reached its setup).
fn open_service(
    transport: &Transport,
    spec: &ServiceSpec,
    name: &ServiceName,
) -> Result<BoardFactory<Svc, Key>, DataError> {
    use iceoryx2::service::builder::blackboard::BlackboardOpenError as Open;
    let deadline = Instant::now() + CREATION_PATIENCE;
    let mut pause = Duration::from_micros(200);
    loop {
        match transport
            .node
            .service_builder(name)
            .blackboard_opener::<Key>()
            .open()
        {
            Ok(service) => return Ok(service),
            Err(
                Open::DoesNotExist
                | Open::ServiceInCorruptedState
                | Open::HangsInCreation
                | Open::IsMarkedForDestruction,
            ) if Instant::now() < deadline => {
                std::thread::sleep(pause);
                pause = (pause * 2).min(Duration::from_millis(5));
            }
            Err(error) => {
                return Err(Iceoryx2Error::BoardOpen {
                    service: spec.name.clone(),
                    error,
                }
                .into());
            }
        }
    }
}

fn service_name(spec: &ServiceSpec) -> Result<ServiceName, DataError> {
    ServiceName::new(&spec.name)
        .map_err(|e| super::name_error(format!("service name {}", spec.name), e))
}

/// A participant's output: its board's writer.
pub struct BoardOutput {
    // Field order is drop order: entry handles, then the writer, then the service.
    entries: Writes,
    _writer: Writer<Svc, Key>,
    _service: BoardFactory<Svc, Key>,
    published: Cell<u64>,
    len: usize,
    run: u64,
    source: u32,
    name: String,
}

/// A reader of one source's board.
pub struct BoardInput {
    entries: Reads,
    _reader: Reader<Svc, Key>,
    _service: BoardFactory<Svc, Key>,
    taken: Cell<u64>,
    source_name: String,
    len: usize,
    run: u64,
}

impl DataPlane for Blackboard {
    type Publisher = BoardOutput;
    type Subscriber = BoardInput;
    type RecordPublisher = Output;
    type RecordSubscriber = Input;

    fn publisher(&self, spec: &ServiceSpec, source: u32) -> Result<BoardOutput, DataError> {
        let name = service_name(spec)?;
        let (service, writer, entries) = create_board(&self.transport, spec, &name)?;
        Ok(BoardOutput {
            entries,
            _writer: writer,
            _service: service,
            published: Cell::new(0),
            len: spec.len,
            run: self.transport.run,
            source,
            name: spec.name.clone(),
        })
    }

    fn subscriber(&self, spec: &ServiceSpec, source_name: &str) -> Result<BoardInput, DataError> {
        let name = service_name(spec)?;
        let (service, reader, entries) = open_board(&self.transport, spec, &name)?;
        Ok(BoardInput {
            entries,
            _reader: reader,
            _service: service,
            taken: Cell::new(0),
            source_name: source_name.to_string(),
            len: spec.len,
            run: self.transport.run,
        })
    }

    fn record_publisher(&self, spec: &ServiceSpec, source: u32) -> Result<Output, DataError> {
        self.transport.record_publisher(spec, source)
    }

    fn record_subscriber(&self, spec: &ServiceSpec) -> Result<Input, DataError> {
        self.transport.record_subscriber(spec)
    }
}

impl Publish for BoardOutput {
    #[inline]
    fn publish(&self, step: u64, stage: u32, values: &[f64]) -> Result<(), DataError> {
        if values.len() != self.len {
            return Err(DataError::WrongLength {
                source_name: self.name.clone(),
                got: values.len(),
                expected: self.len,
            });
        }
        let serial = self.published.get() + 1;
        self.published.set(serial);
        let header = [
            self.run,
            serial,
            step,
            u64::from(stage) | u64::from(self.source) << 32,
            self.len as u64,
        ];
        self.entries.write(serial, header, values);
        Ok(())
    }
}

impl BoardInput {
    /// Looks at the entry of publication `serial`: `None` while it still holds the publication
    /// two before (or nothing), else the number and tag of what it holds (`serial` or, after a
    /// skipped or repeated publication, a later one), its values copied into `out`.
    #[inline]
    fn look(&self, serial: u64, out: &mut [f64]) -> Result<Option<(u64, Tag)>, DataError> {
        self.entries.read(serial, |w| {
            let got = w[1];
            if got < serial {
                return Ok(None);
            }
            let tag = Tag {
                run: w[0],
                step: w[2],
                stage: w[3] as u32,
                source: (w[3] >> 32) as u32,
            };
            let len = w[4] as usize;
            if len != out.len() {
                return Err(DataError::WrongLength {
                    source_name: self.source_name.clone(),
                    got: len,
                    expected: out.len(),
                });
            }
            for (o, v) in out.iter_mut().zip(&w[HEADER..HEADER + len]) {
                *o = f64::from_bits(*v);
            }
            Ok(Some((got, tag)))
        })
    }

    fn wrong_tag(&self, step: u64, stage: u32, tag: Tag) -> DataError {
        DataError::WrongTag {
            source_name: self.source_name.clone(),
            run: self.run,
            step,
            stage,
            got_run: tag.run,
            got_step: tag.step,
            got_stage: tag.stage,
        }
    }
}

impl Take for BoardInput {
    fn len(&self) -> usize {
        self.len
    }

    fn source_name(&self) -> &str {
        &self.source_name
    }

    /// The first look succeeds whenever the protocol is followed (the barrier wakes a reader
    /// only after its sources wrote); only a miss waits. Always inlined into the stage loop,
    /// which reads every input port once per stage: its call cost more than the look itself.
    #[inline(always)]
    fn take(
        &self,
        step: u64,
        stage: u32,
        out: &mut [f64],
        within: Duration,
    ) -> Result<(), DataError> {
        let serial = self.taken.get() + 1;
        if self.take_due(serial, step, stage, out) {
            self.taken.set(serial);
            return Ok(());
        }
        self.take_slow(serial, step, stage, out, within)
    }

    fn take_any(&self, out: &mut Vec<f64>, within: Duration) -> Result<Option<Tag>, DataError> {
        let serial = self.taken.get() + 1;
        out.resize(self.len, 0.0);
        let found = crate::plane::wait_until(Instant::now() + within, || self.look(serial, out))?;
        Ok(found.map(|(got, tag)| {
            self.taken.set(got);
            tag
        }))
    }
}

impl BoardInput {
    /// The common case of [`Take::take`] in one pass over the entry: it holds publication
    /// `serial` of this run, tagged (step, stage), with `out.len()` values, which are copied
    /// into `out`. False for anything else (not yet written, a wrong number, tag or length);
    /// [`Self::take_slow`] then waits or says which.
    #[inline]
    fn take_due(&self, serial: u64, step: u64, stage: u32, out: &mut [f64]) -> bool {
        self.entries.read(serial, |w| {
            let due = w[1] == serial
                && w[2] == step
                && w[3] as u32 == stage
                && w[0] == self.run
                && w[4] == out.len() as u64;
            if due {
                for (o, v) in out.iter_mut().zip(&w[HEADER..]) {
                    *o = f64::from_bits(*v);
                }
            }
            due
        })
    }

    /// [`Take::take`] when the entry does not hold the due publication at the first look:
    /// waits while it holds an older one, then refuses a wrong number, tag or length.
    #[cold]
    #[inline(never)]
    fn take_slow(
        &self,
        serial: u64,
        step: u64,
        stage: u32,
        out: &mut [f64],
        within: Duration,
    ) -> Result<(), DataError> {
        let found = match self.look(serial, out)? {
            Some(found) => found,
            None => crate::plane::wait_until(Instant::now() + within, || self.look(serial, out))?
                .ok_or_else(|| DataError::Missing {
                source_name: self.source_name.clone(),
                step,
                stage,
            })?,
        };
        let (got, tag) = found;
        let due = tag.run == self.run && tag.step == step && tag.stage == stage;
        if due && got == serial {
            self.taken.set(serial);
            Ok(())
        } else if due {
            Err(DataError::OutOfOrder {
                source_name: self.source_name.clone(),
                step,
                stage,
                expected: serial,
                got,
            })
        } else {
            Err(self.wrong_tag(step, stage, tag))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn location(tag: &str) -> (tempfile::TempDir, RunLocation) {
        let dir = tempfile::tempdir_in("/dev/shm").unwrap();
        let location = RunLocation {
            root: dir.path().display().to_string(),
            prefix: format!("cosync_bb{tag}{:08x}_", std::process::id()),
        };
        (dir, location)
    }

    fn remove(location: &RunLocation) {
        for e in std::fs::read_dir("/dev/shm").unwrap().flatten() {
            if e.file_name()
                .to_string_lossy()
                .starts_with(&location.prefix)
            {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }

    fn spec(len: usize) -> ServiceSpec {
        ServiceSpec {
            name: "out/a".into(),
            len,
            max_publishers: 1,
            max_subscribers: 1,
            buffer: 0,
        }
    }

    /// The next publication lands in the other entry: a reader of the previous stage still
    /// reads the previous value while its source has already written the next (a level-0
    /// source does so in the round its readers read), and then reads the next one.
    #[test]
    fn a_reader_gets_each_publication_in_order_while_the_next_is_written() {
        let (_dir, location) = location("o");
        let plane = Blackboard::participant(&location, "a", 7).unwrap();
        let out = plane.publisher(&spec(3), 2).unwrap();
        let input = plane.subscriber(&spec(3), "a").unwrap();
        let mut got = [0.0; 3];
        let miss = input.take(0, 1, &mut got, Duration::from_millis(1));
        out.publish(0, 1, &[1.0, 2.0, 3.0]).unwrap();
        out.publish(0, 2, &[4.0, 5.0, 6.0]).unwrap();
        let first = input.take(0, 1, &mut got, Duration::ZERO).map(|()| got);
        let second = input.take(0, 2, &mut got, Duration::ZERO).map(|()| got);
        let mut any = Vec::new();
        out.publish(0, 3, &[7.0, 8.0, 9.0]).unwrap();
        let tag = input.take_any(&mut any, Duration::ZERO);
        drop((out, input, plane));
        remove(&location);
        assert!(
            matches!(
                miss,
                Err(DataError::Missing {
                    step: 0,
                    stage: 1,
                    ..
                })
            ),
            "{miss:?}"
        );
        assert_eq!(first.unwrap(), [1.0, 2.0, 3.0]);
        assert_eq!(second.unwrap(), [4.0, 5.0, 6.0]);
        let tag = tag.unwrap().unwrap();
        assert_eq!((tag.run, tag.step, tag.stage, tag.source), (7, 0, 3, 2));
        assert_eq!(any, [7.0, 8.0, 9.0]);
    }

    /// A repeated publication and a skipped one are found, as a queue's reader finds them.
    #[test]
    fn repeated_and_skipped_publications_are_refused() {
        let (_dir, location) = location("r");
        let plane = Blackboard::participant(&location, "a", 7).unwrap();
        let out = plane.publisher(&spec(1), 0).unwrap();
        let input = plane.subscriber(&spec(1), "a").unwrap();
        let mut got = [0.0];
        // Repeated: (0, 1) twice, then (0, 2); the reader of (0, 2) finds (0, 1) again.
        out.publish(0, 1, &[1.0]).unwrap();
        out.publish(0, 1, &[1.0]).unwrap();
        let once = input.take(0, 1, &mut got, Duration::ZERO);
        let again = input.take(0, 2, &mut got, Duration::ZERO);
        // Skipped: (0, 1) never published; its reader finds (0, 2) where it belongs.
        let b = ServiceSpec {
            name: "out/b".into(),
            ..spec(1)
        };
        let (skipping, behind) = (
            plane.publisher(&b, 1).unwrap(),
            plane.subscriber(&b, "b").unwrap(),
        );
        skipping.publish(0, 2, &[2.0]).unwrap();
        let skipped = behind.take(0, 1, &mut got, Duration::ZERO);
        drop((out, input, skipping, behind, plane));
        remove(&location);
        assert!(once.is_ok(), "{once:?}");
        assert!(
            matches!(
                again,
                Err(DataError::WrongTag {
                    step: 0,
                    stage: 2,
                    got_step: 0,
                    got_stage: 1,
                    ..
                })
            ),
            "{again:?}"
        );
        assert!(
            matches!(
                skipped,
                Err(DataError::WrongTag {
                    step: 0,
                    stage: 1,
                    got_step: 0,
                    got_stage: 2,
                    ..
                })
            ),
            "{skipped:?}"
        );
    }

    /// Every word of the tag is compared on the first look: an entry of another run, with
    /// the due number, step and stage, is refused by its run, every time it is looked at.
    #[test]
    fn a_publication_of_another_run_is_refused_by_its_run() {
        let (_dir, location) = location("x");
        let writer = Blackboard::participant(&location, "a", 7).unwrap();
        let reader = Blackboard::participant(&location, "b", 8).unwrap();
        let out = writer.publisher(&spec(2), 0).unwrap();
        let input = reader.subscriber(&spec(2), "a").unwrap();
        out.publish(3, 2, &[1.0, 2.0]).unwrap();
        let mut got = [0.0; 2];
        let other = input.take(3, 2, &mut got, Duration::ZERO);
        let again = input.take(3, 2, &mut got, Duration::ZERO);
        drop((out, input, writer, reader));
        remove(&location);
        for refused in [other, again] {
            assert!(
                matches!(
                    refused,
                    Err(DataError::WrongTag {
                        run: 8,
                        got_run: 7,
                        step: 3,
                        stage: 2,
                        got_step: 3,
                        got_stage: 2,
                        ..
                    })
                ),
                "{refused:?}"
            );
        }
    }

    #[test]
    fn an_output_too_long_for_an_entry_is_refused_by_name() {
        let (_dir, location) = location("l");
        let plane = Blackboard::participant(&location, "a", 7).unwrap();
        let err = plane.publisher(&spec(MAX_VALUES + 1), 0).err();
        drop(plane);
        remove(&location);
        let err = err.expect("too long");
        assert!(
            err.to_string().contains("do not fit a blackboard entry"),
            "{err}"
        );
    }
}
