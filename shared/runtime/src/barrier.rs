//! The control plane: a futex barrier in one shared-memory segment beside the iceoryx2 data
//! plane (~3× cheaper per round than iceoryx2 events: ARCHITECTURE.md, "Why these choices").
//!
//! It implements [`crate::plane`]'s `ControlHost` ([`BarrierHost`]) and `ControlPlane`
//! ([`BarrierClient`]). The coordinator issues the stage clock's numbered commands
//! ([`cosync_core::clock`]). Command `seq` goes to one wake group (a futex
//! word holding the low 32 bits of the latest seq issued to that group); a participant knows
//! from the schedule the seq of its next wake and sleeps until its group word reaches it,
//! then checks the command's tag against what it expects. Each woken participant decrements
//! `remaining` when done; the last one wakes the coordinator. Every wait has a timeout so that
//! a dead peer is noticed. Only this module and `transport` touch shared memory.

use std::fs::File;
use std::os::fd::AsFd;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use rustix::fs::{Mode, OFlags};
use rustix::mm::{MapFlags, ProtFlags};
use rustix::thread::futex;

/// Wake groups: one per round of a stage (index = round, 1-based) plus group 0 for
/// commands to everyone.
pub const MAX_GROUPS: usize = 16;
const MAGIC: u64 = 0x636f_7379_6e63_0001; // "cosync", layout version 1

pub use cosync_core::clock::{Command, Op, Wake};

use crate::plane::{ControlHost, ControlPlane, RoundWait, WaitEnd};
use cosync_core::step_control::Decision;

#[repr(C, align(64))]
struct Word(AtomicU32);

/// The `remaining` word's cache line, whose rest holds an adaptive run's decision (protocol
/// 2; docs/protocol.md §4): written by the coordinator before it issues the decide command,
/// read by participants after they are woken for it. Protocol 1 never touches it, so the
/// line is the 64-byte `Word` it always was for the Python package.
#[repr(C, align(64))]
struct RemainingLine {
    remaining: AtomicU32,
    /// Bit 0 accepted, bit 1 the next attempt's stage 1 is a row, bit 2 it is the final
    /// evaluation.
    decision_flags: AtomicU32,
    decision_row: AtomicU64,
    decision_t: AtomicU64,
    decision_h: AtomicU64,
    /// The blackboard plane's two-phase setup: participants that have yet to create their
    /// board, set by the coordinator before the start lines; 0 when it asks for no rendezvous
    /// (every reader then retries until its source's board exists).
    boards: AtomicU32,
}

#[repr(C)]
struct Header {
    magic: AtomicU64,
    secret: [AtomicU64; 2],
    participants: AtomicU32,
    /// Set by the coordinator to make every participant leave at its next wake.
    stop: AtomicU32,
    /// 1 + index of the first participant that failed, 0 if none.
    failed: AtomicU32,
    cmd_op: AtomicU32,
    cmd_seq: AtomicU64,
    cmd_step: AtomicU64,
    cmd_stage: AtomicU32,
    cmd_round: AtomicU32,
    remaining: RemainingLine,
    groups: [Word; MAX_GROUPS],
}

/// Per-participant slot, one cache line each.
#[repr(C, align(64))]
struct Slot {
    /// Seq of the last command this participant completed.
    done_seq: AtomicU64,
    pid: AtomicU32,
    /// The per-CPU chain-wake floor's own wake word (`coordinator bench`'s second floor, see
    /// [`BarrierHost::release_chains`]); no run uses it.
    chain: AtomicU32,
    /// An adaptive run's error report (protocol 2): the f64 bits of this participant's part
    /// of the error norm, written before it reports the last round of an attempt done.
    report: AtomicU64,
    /// A run stepped attempt by attempt: the f64 bits of this participant's next event time,
    /// written with its error report; 0 when it has none (an event at t = 0 never ends a step).
    next_event: AtomicU64,
    /// Beside it: the f64 bits of the participant's state-event estimate over the attempt
    /// (an event indicator changed sign), 0 when none.
    crossing: AtomicU64,
    /// A run stepped attempt by attempt: 1 when the participant's element asked for event
    /// mode at the end of the step just accepted (a step event), written before it reports
    /// the decide command done; 0 otherwise.
    step_event: AtomicU32,
}

// The byte layout of docs/protocol.md §4, which an agent in another language hard-codes
// (OFF_* constants): a field moved here fails the build, not a Python agent at run time.
const _: () = {
    use std::mem::{offset_of, size_of};
    assert!(offset_of!(Header, magic) == 0);
    assert!(offset_of!(Header, secret) == 8);
    assert!(offset_of!(Header, participants) == 24);
    assert!(offset_of!(Header, stop) == 28);
    assert!(offset_of!(Header, failed) == 32);
    assert!(offset_of!(Header, cmd_op) == 36);
    assert!(offset_of!(Header, cmd_seq) == 40);
    assert!(offset_of!(Header, cmd_step) == 48);
    assert!(offset_of!(Header, cmd_stage) == 56);
    assert!(offset_of!(Header, cmd_round) == 60);
    assert!(offset_of!(Header, remaining) == 64);
    assert!(offset_of!(Header, groups) == 128);
    assert!(size_of::<RemainingLine>() == 64);
    assert!(offset_of!(RemainingLine, decision_flags) == 4);
    assert!(offset_of!(RemainingLine, decision_row) == 8);
    assert!(offset_of!(RemainingLine, decision_t) == 16);
    assert!(offset_of!(RemainingLine, decision_h) == 24);
    assert!(offset_of!(RemainingLine, boards) == 32);
    assert!(size_of::<RemainingLine>() == 64);
    assert!(offset_of!(Slot, report) == 16);
    assert!(offset_of!(Slot, next_event) == 24);
    assert!(offset_of!(Slot, crossing) == 32);
    assert!(offset_of!(Slot, step_event) == 40);
    assert!(size_of::<Word>() == 64);
    assert!(MAX_GROUPS == 16);
    assert!(size_of::<Header>() == 1152);
    assert!(offset_of!(Slot, done_seq) == 0);
    assert!(offset_of!(Slot, pid) == 8);
    assert!(offset_of!(Slot, chain) == 12);
    assert!(size_of::<Slot>() == 64);
    assert!(MAGIC == 0x636f_7379_6e63_0001);
    assert!(Op::Setup as u32 == 1 && Op::Prime as u32 == 2);
    assert!(Op::Round as u32 == 3 && Op::Exit as u32 == 4);
    assert!(Op::Decide as u32 == 5);
};

/// A mapped barrier segment.
struct Segment {
    ptr: *mut u8,
    len: usize,
    participants: usize,
}

// SAFETY: the segment holds only atomics; all access goes through them.
unsafe impl Send for Segment {}
unsafe impl Sync for Segment {}

impl Segment {
    fn size(participants: usize) -> usize {
        std::mem::size_of::<Header>() + participants * std::mem::size_of::<Slot>()
    }

    fn map(file: &File, participants: usize) -> std::io::Result<Self> {
        let len = Self::size(participants);
        // SAFETY: a fresh shared mapping of a file we hold open; never aliased as non-atomic.
        let ptr = unsafe {
            rustix::mm::mmap(
                std::ptr::null_mut(),
                len,
                ProtFlags::READ | ProtFlags::WRITE,
                MapFlags::SHARED,
                file.as_fd(),
                0,
            )?
        };
        Ok(Self {
            ptr: ptr.cast(),
            len,
            participants,
        })
    }

    fn header(&self) -> &Header {
        // SAFETY: the mapping is at least size_of::<Header>() long and page aligned.
        unsafe { &*(self.ptr as *const Header) }
    }

    fn slot(&self, i: usize) -> &Slot {
        assert!(i < self.participants);
        // SAFETY: in bounds by the assertion; Slot is 64-byte aligned and the header is a
        // multiple of 64 bytes long.
        unsafe {
            &*(self
                .ptr
                .add(std::mem::size_of::<Header>() + i * std::mem::size_of::<Slot>())
                as *const Slot)
        }
    }
}

impl Drop for Segment {
    fn drop(&mut self) {
        // SAFETY: unmapping exactly what map() mapped.
        let _ = unsafe { rustix::mm::munmap(self.ptr.cast(), self.len) };
    }
}

/// Sleeps while `word == current`, at most `timeout`; true when the timeout passed.
fn wait_word(word: &AtomicU32, current: u32, timeout: Duration) -> bool {
    let ts = rustix::time::Timespec {
        tv_sec: timeout.as_secs() as i64,
        tv_nsec: timeout.subsec_nanos() as i64,
    };
    // EAGAIN (value changed), EINTR and ETIMEDOUT all mean: look again.
    matches!(
        futex::wait(word, futex::Flags::empty(), current, Some(&ts)),
        Err(rustix::io::Errno::TIMEDOUT)
    )
}

fn wake_word(word: &AtomicU32, count: u32) {
    let _ = futex::wake(word, futex::Flags::empty(), count);
}

/// Whether the 32-bit group word has reached `seq` (wrapping comparison).
fn reached(word: u32, seq: u64) -> bool {
    (word.wrapping_sub(seq as u32) as i32) >= 0
}

/// The coordinator's side.
pub struct BarrierHost {
    seg: std::sync::Arc<Segment>,
    path: PathBuf,
    seq: u64,
}

impl BarrierHost {
    /// Creates the segment at `path` (which must not exist), readable by the owner only.
    pub fn create(path: &Path, participants: usize, secret: [u64; 2]) -> std::io::Result<Self> {
        let fd = rustix::fs::open(
            path,
            OFlags::CREATE | OFlags::EXCL | OFlags::RDWR | OFlags::CLOEXEC,
            Mode::RUSR | Mode::WUSR,
        )?;
        let file = File::from(fd);
        file.set_len(Segment::size(participants) as u64)?;
        let seg = Segment::map(&file, participants)?;
        let h = seg.header();
        h.secret[0].store(secret[0], Ordering::Relaxed);
        h.secret[1].store(secret[1], Ordering::Relaxed);
        h.participants.store(participants as u32, Ordering::Relaxed);
        h.magic.store(MAGIC, Ordering::Release);
        Ok(Self {
            seg: std::sync::Arc::new(seg),
            path: path.to_path_buf(),
            seq: 0,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Seq of the last command issued.
    pub fn seq(&self) -> u64 {
        self.seq
    }

    /// Issues the next seq to `group`, expecting `count` participants to complete it (a
    /// scripted command outside a run's clock, as tests write them).
    pub fn issue(
        &mut self,
        group: usize,
        count: u32,
        op: Op,
        step: u64,
        stage: u32,
        round: u32,
    ) -> u64 {
        let seq = self.seq + 1;
        let cmd = Command {
            seq,
            op,
            step,
            stage,
            round,
        };
        self.send(cmd, Wake::Group(group), count);
        seq
    }

    /// Issues the next seq to every group at once.
    pub fn issue_all(&mut self, count: u32, op: Op, step: u64) -> u64 {
        let seq = self.seq + 1;
        let cmd = Command {
            seq,
            op,
            step,
            stage: 0,
            round: 0,
        };
        self.send(cmd, Wake::Everyone, count);
        seq
    }

    /// The per-CPU chain-wake floor's release (bench only, no run uses it): issues `cmd`
    /// expecting `count` completions and wakes only the first participant of each chain
    /// (`heads`); each woken one passes the wake on ([`BarrierClient::pass_chain`]).
    pub fn release_chains(&mut self, cmd: Command, heads: &[usize], count: u32) {
        self.seq = cmd.seq;
        let h = self.seg.header();
        h.cmd_op.store(cmd.op as u32, Ordering::Relaxed);
        h.cmd_seq.store(cmd.seq, Ordering::Relaxed);
        h.remaining.remaining.store(count, Ordering::Release);
        for &i in heads {
            let word = &self.seg.slot(i).chain;
            word.store(cmd.seq as u32, Ordering::Release);
            wake_word(word, 1);
        }
    }

    /// A handle that wakes the coordinator's wait from another thread (signal handler, child
    /// watcher), so that it looks at its flags at once.
    pub fn nudger(&self) -> Nudger {
        Nudger(self.seg.clone())
    }

    /// The pid a participant reported when it connected (0 if it never did).
    pub fn pid(&self, i: usize) -> u32 {
        self.seg.slot(i).pid.load(Ordering::Relaxed)
    }
}

impl Drop for BarrierHost {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Wakes a coordinator blocked in [`BarrierHost::wait_round`].
#[derive(Clone)]
pub struct Nudger(std::sync::Arc<Segment>);

impl Nudger {
    pub fn nudge(&self) {
        wake_word(&self.0.header().remaining.remaining, i32::MAX as u32);
    }
}

/// A participant's side.
pub struct BarrierClient {
    seg: Segment,
    index: usize,
}

/// Errors opening a barrier as a participant.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    #[error("cannot open the run's barrier {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("the barrier {path} belongs to another run (secret mismatch)")]
    WrongRun { path: String },
    #[error("participant index {index} is outside the run's {participants} participants")]
    Index { index: usize, participants: usize },
}

impl BarrierClient {
    /// Opens the run's segment and checks that it carries this run's secret.
    pub fn open(path: &Path, secret: [u64; 2], index: usize) -> Result<Self, OpenError> {
        let io = |source| OpenError::Io {
            path: path.display().to_string(),
            source,
        };
        let fd = rustix::fs::open(path, OFlags::RDWR | OFlags::CLOEXEC, Mode::empty())
            .map_err(|e| io(e.into()))?;
        let file = File::from(fd);
        let len = file.metadata().map_err(io)?.len() as usize;
        let header = std::mem::size_of::<Header>();
        if len < header {
            return Err(OpenError::WrongRun {
                path: path.display().to_string(),
            });
        }
        let participants = (len - header) / std::mem::size_of::<Slot>();
        let seg = Segment::map(&file, participants).map_err(io)?;
        let h = seg.header();
        if h.magic.load(Ordering::Acquire) != MAGIC
            || h.secret[0].load(Ordering::Relaxed) != secret[0]
            || h.secret[1].load(Ordering::Relaxed) != secret[1]
        {
            return Err(OpenError::WrongRun {
                path: path.display().to_string(),
            });
        }
        if index >= participants {
            return Err(OpenError::Index {
                index,
                participants,
            });
        }
        seg.slot(index)
            .pid
            .store(std::process::id(), Ordering::Relaxed);
        Ok(Self { seg, index })
    }
}

impl BarrierClient {
    /// The chain-wake floor's wait: sleeps until this participant's own chain word reaches
    /// `seq`, calling `alive` whenever `slice` passed without news.
    pub fn wait_chain<E>(
        &self,
        seq: u64,
        slice: Duration,
        mut alive: impl FnMut() -> Result<(), E>,
    ) -> Result<(), WaitEnd<E>> {
        let h = self.seg.header();
        let word = &self.seg.slot(self.index).chain;
        loop {
            if h.stop.load(Ordering::Acquire) != 0 {
                return Err(WaitEnd::Stopped);
            }
            let current = word.load(Ordering::Acquire);
            if reached(current, seq) {
                return Ok(());
            }
            if wait_word(word, current, slice) {
                alive().map_err(WaitEnd::Abandoned)?;
            }
        }
    }

    /// The chain-wake floor: wakes participant `next` (the next one on this CPU) for `seq`.
    pub fn pass_chain(&self, next: usize, seq: u64) {
        if next < self.seg.participants {
            let word = &self.seg.slot(next).chain;
            word.store(seq as u32, Ordering::Release);
            wake_word(word, 1);
        }
    }
}

impl ControlPlane for BarrierClient {
    /// Sleeps until command `seq` has been issued to `group`, calling `alive` at least every
    /// `slice`; returns the command as issued.
    fn wait_for<E>(
        &self,
        group: usize,
        seq: u64,
        slice: Duration,
        mut alive: impl FnMut() -> Result<(), E>,
    ) -> Result<Command, WaitEnd<E>> {
        let h = self.seg.header();
        let word = &h.groups[group].0;
        loop {
            if h.stop.load(Ordering::Acquire) != 0 {
                return Err(WaitEnd::Stopped);
            }
            let current = word.load(Ordering::Acquire);
            if reached(current, seq) {
                // `stop_all` sets the flag, then bumps every word: a word seen bumped here may
                // be that bump, not a command. Looking at the flag again tells them apart.
                if h.stop.load(Ordering::Acquire) != 0 {
                    return Err(WaitEnd::Stopped);
                }
                let op = Op::from_u32(h.cmd_op.load(Ordering::Relaxed)).unwrap_or(Op::Exit);
                return Ok(Command {
                    seq: h.cmd_seq.load(Ordering::Relaxed),
                    op,
                    step: h.cmd_step.load(Ordering::Relaxed),
                    stage: h.cmd_stage.load(Ordering::Relaxed),
                    round: h.cmd_round.load(Ordering::Relaxed),
                });
            }
            // Liveness is checked only when a whole slice passed without news: no system
            // call beyond the futex itself on the hot path.
            if wait_word(word, current, slice) {
                alive().map_err(WaitEnd::Abandoned)?;
            }
        }
    }

    /// Reports command `seq` complete.
    #[inline]
    fn done(&self, seq: u64) {
        let h = self.seg.header();
        self.seg
            .slot(self.index)
            .done_seq
            .store(seq, Ordering::Release);
        if h.remaining.remaining.fetch_sub(1, Ordering::AcqRel) == 1 {
            wake_word(&h.remaining.remaining, 1);
        }
    }

    fn report(&self, part: f64) {
        (self.seg.slot(self.index).report).store(part.to_bits(), Ordering::Relaxed);
    }

    fn report_event(&self, next: Option<f64>, crossing: Option<f64>) {
        let slot = self.seg.slot(self.index);
        (slot.next_event).store(next.map_or(0, f64::to_bits), Ordering::Relaxed);
        (slot.crossing).store(crossing.map_or(0, f64::to_bits), Ordering::Relaxed);
    }

    fn report_step_event(&self, step_event: bool) {
        (self.seg.slot(self.index).step_event).store(u32::from(step_event), Ordering::Relaxed);
    }

    fn decision(&self) -> Decision {
        let line = &self.seg.header().remaining;
        let flags = line.decision_flags.load(Ordering::Relaxed);
        Decision {
            accepted: flags & 1 != 0,
            record: (flags & 2 != 0).then(|| line.decision_row.load(Ordering::Relaxed)),
            final_evaluation: flags & 4 != 0,
            t: f64::from_bits(line.decision_t.load(Ordering::Relaxed)),
            h: f64::from_bits(line.decision_h.load(Ordering::Relaxed)),
            interpolated: flags & 8 != 0,
        }
    }

    /// Counts this participant's board as created and, when the coordinator asked for the
    /// rendezvous, sleeps until every board is (at most `patience`): the boards' readers then
    /// open at the first try instead of retrying while a neighbour's board does not exist yet.
    fn boards_created<E>(
        &self,
        slice: Duration,
        patience: Duration,
        mut alive: impl FnMut() -> Result<(), E>,
    ) -> Result<(), WaitEnd<E>> {
        let deadline = Instant::now() + patience;
        let h = self.seg.header();
        let word = &h.remaining.boards;
        if word.load(Ordering::Acquire) == 0 {
            return Ok(());
        }
        if word.fetch_sub(1, Ordering::AcqRel) == 1 {
            wake_word(word, i32::MAX as u32);
            return Ok(());
        }
        loop {
            if h.stop.load(Ordering::Acquire) != 0 {
                return Err(WaitEnd::Stopped);
            }
            let current = word.load(Ordering::Acquire);
            let left = deadline.saturating_duration_since(Instant::now());
            // Past the patience (a participant that never counts itself, as one built on an
            // older runtime): go on, the readers retry until the boards exist.
            if current == 0 || left.is_zero() {
                return Ok(());
            }
            if wait_word(word, current, slice.min(left)) {
                alive().map_err(WaitEnd::Abandoned)?;
            }
        }
    }

    /// Reports a failure: the coordinator wakes at once and reads the reason from stderr.
    fn fail(&self) {
        let h = self.seg.header();
        let _ = h.failed.compare_exchange(
            0,
            self.index as u32 + 1,
            Ordering::AcqRel,
            Ordering::Acquire,
        );
        wake_word(&h.remaining.remaining, 1);
    }
}

impl ControlHost for BarrierHost {
    /// Each of `count` participants creates its board and waits until all `count` have,
    /// before it opens the boards it reads (docs/protocol.md §5b). Written before the start
    /// lines, so a participant reads it after it read its own.
    fn expect_boards(&mut self, count: u32) {
        self.seg
            .header()
            .remaining
            .boards
            .store(count, Ordering::Release);
    }

    /// Issues `cmd` (the stage clock's next command) to the participants `wake` names,
    /// expecting `count` of them to complete it.
    #[inline]
    fn send(&mut self, cmd: Command, wake: Wake, count: u32) {
        debug_assert!(cmd.seq > self.seq, "{cmd:?} after seq {}", self.seq);
        self.seq = cmd.seq;
        let h = self.seg.header();
        h.cmd_op.store(cmd.op as u32, Ordering::Relaxed);
        h.cmd_seq.store(cmd.seq, Ordering::Relaxed);
        h.cmd_step.store(cmd.step, Ordering::Relaxed);
        h.cmd_stage.store(cmd.stage, Ordering::Relaxed);
        h.cmd_round.store(cmd.round, Ordering::Relaxed);
        h.remaining.remaining.store(count, Ordering::Release);
        match wake {
            Wake::Group(group) => {
                let word = &h.groups[group].0;
                word.store(cmd.seq as u32, Ordering::Release);
                if count > 0 {
                    wake_word(word, i32::MAX as u32);
                }
            }
            Wake::Everyone => {
                for g in &h.groups {
                    g.0.store(cmd.seq as u32, Ordering::Release);
                    wake_word(&g.0, i32::MAX as u32);
                }
            }
        }
    }

    /// Waits until the current command is complete, a participant fails, `poll` returns false
    /// (called at least every `slice`), or `deadline` passes.
    fn wait_round(
        &self,
        deadline: Instant,
        slice: Duration,
        mut poll: impl FnMut() -> bool,
    ) -> RoundWait {
        let h = self.seg.header();
        loop {
            let left = h.remaining.remaining.load(Ordering::Acquire);
            if left == 0 {
                return RoundWait::Done;
            }
            let failed = h.failed.load(Ordering::Acquire);
            if failed != 0 {
                return RoundWait::Failed(failed as usize - 1);
            }
            if !poll() {
                return RoundWait::Interrupted;
            }
            let now = Instant::now();
            if now >= deadline {
                return RoundWait::TimedOut(left);
            }
            wait_word(&h.remaining.remaining, left, slice.min(deadline - now));
        }
    }

    fn decide(&mut self, d: &Decision) {
        let line = &self.seg.header().remaining;
        let flags = u32::from(d.accepted)
            | (u32::from(d.record.is_some()) << 1)
            | (u32::from(d.final_evaluation) << 2)
            | (u32::from(d.interpolated) << 3);
        line.decision_flags.store(flags, Ordering::Relaxed);
        line.decision_row
            .store(d.record.unwrap_or(0), Ordering::Relaxed);
        line.decision_t.store(d.t.to_bits(), Ordering::Relaxed);
        line.decision_h.store(d.h.to_bits(), Ordering::Relaxed);
    }

    fn reports(&self, out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = f64::from_bits(self.seg.slot(i).report.load(Ordering::Acquire));
        }
    }

    fn next_events(&self, next: &mut [Option<f64>], crossing: &mut [Option<f64>]) {
        let read = |bits: u64| (bits != 0).then(|| f64::from_bits(bits));
        for (i, (n, c)) in next.iter_mut().zip(crossing.iter_mut()).enumerate() {
            let slot = self.seg.slot(i);
            *n = read(slot.next_event.load(Ordering::Acquire));
            *c = read(slot.crossing.load(Ordering::Acquire));
        }
    }

    fn step_events(&self, out: &mut [bool]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.seg.slot(i).step_event.load(Ordering::Acquire) != 0;
        }
    }

    /// Participants that have not completed command `seq`.
    fn lagging(&self, seq: u64) -> Vec<usize> {
        (0..self.seg.participants)
            .filter(|&i| self.seg.slot(i).done_seq.load(Ordering::Acquire) < seq)
            .collect()
    }

    /// Tells everyone to leave at their next wake and wakes every group.
    fn stop_all(&self) {
        let h = self.seg.header();
        h.stop.store(1, Ordering::Release);
        for g in &h.groups {
            g.0.fetch_add(0x4000_0000, Ordering::AcqRel);
            wake_word(&g.0, i32::MAX as u32);
        }
        // Participants waiting for the other boards look at the flag when woken.
        wake_word(&h.remaining.boards, i32::MAX as u32);
    }
}
