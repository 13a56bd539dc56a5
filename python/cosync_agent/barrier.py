"""The participant's side of the barrier segment: docs/protocol.md §4, mirroring
`shared/runtime/src/barrier.rs` (`BarrierClient`).

The segment is a file, `mmap`ed shared and read-write. On x86-64 aligned 4- and 8-byte loads
and stores are atomic with acquire/release ordering, which is all the plain fields need.
Python has no atomic read-modify-write, so the decrement of `remaining` is done by the kernel
with FUTEX_WAKE_OP, which also wakes the coordinator when the old value was 1.
"""

import ctypes
import mmap
import os
import platform

from .errors import AgentError

#: `"cosync"`, layout version 1.
MAGIC = 0x636F73796E630001

# Header fields (`Header`, #[repr(C)]): offsets in bytes.
OFF_MAGIC = 0
OFF_SECRET = 8
OFF_PARTICIPANTS = 24
OFF_STOP = 28
OFF_FAILED = 32
OFF_CMD_OP = 36
OFF_CMD_SEQ = 40
OFF_CMD_STEP = 48
OFF_CMD_STAGE = 56
OFF_CMD_ROUND = 60
#: `remaining` sits on its own 64-byte line (the coordinator's futex word).
OFF_REMAINING = 64
#: `groups[g]` at 128 + 64 g: one futex word per wake group.
OFF_GROUPS, GROUP_STRIDE, MAX_GROUPS = 128, 64, 16
#: Slot i (`done_seq: u64`, `pid: u32`) at 1152 + 64 i; 1152 is the header's size.
OFF_SLOTS, SLOT_STRIDE = 1152, 64
HEADER_SIZE = OFF_SLOTS

# futex(2).
SYS_FUTEX = {"x86_64": 202, "aarch64": 98}.get(platform.machine())
FUTEX_WAIT, FUTEX_WAKE, FUTEX_WAKE_OP = 0, 1, 5
FUTEX_OP_ADD, FUTEX_OP_CMP_EQ = 1, 0


def futex_op(op, oparg, cmp, cmparg):
    """FUTEX_OP(op, oparg, cmp, cmparg) of futex(2): oparg and cmparg are 12-bit fields."""
    return (op << 28) | (cmp << 24) | ((oparg & 0xFFF) << 12) | (cmparg & 0xFFF)


#: `*uaddr2 += -1`; wake uaddr2 if the old value was 1 (= 0x10fff001).
DECREMENT_AND_WAKE_AT_ONE = futex_op(FUTEX_OP_ADD, -1, FUTEX_OP_CMP_EQ, 1)

_libc = ctypes.CDLL(None, use_errno=True)
_libc.syscall.restype = ctypes.c_long


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def _futex(addr, op, val, timeout_or_val2=None, addr2=None, val3=0):
    if SYS_FUTEX is None:
        raise AgentError("futex: no system call number known for %s" % platform.machine())
    return _libc.syscall(
        ctypes.c_long(SYS_FUTEX),
        ctypes.c_void_p(addr),
        ctypes.c_long(op),
        ctypes.c_long(val),
        timeout_or_val2,
        ctypes.c_void_p(addr2),
        ctypes.c_long(val3),
    )


def set_parent_death_signal():
    """PR_SET_PDEATHSIG(SIGKILL): die with the coordinator (protocol §1)."""
    _libc.prctl(1, 9)


class Barrier:
    """The barrier segment at `path`, opened as participant `index` of the run whose secret
    words are `secret` (two ints)."""

    def __init__(self, path, secret, index):
        fd = os.open(path, os.O_RDWR | os.O_CLOEXEC)
        try:
            size = os.fstat(fd).st_size
            if size < HEADER_SIZE:
                raise AgentError("the barrier %s belongs to another run (too small)" % path)
            self._mm = mmap.mmap(fd, size, mmap.MAP_SHARED, mmap.PROT_READ | mmap.PROT_WRITE)
        finally:
            os.close(fd)
        self.base = ctypes.addressof(ctypes.c_char.from_buffer(self._mm))
        self.participants = (size - HEADER_SIZE) // SLOT_STRIDE
        if self.u64(OFF_MAGIC) != MAGIC or (
            self.u64(OFF_SECRET),
            self.u64(OFF_SECRET + 8),
        ) != tuple(secret):
            raise AgentError("the barrier %s belongs to another run (secret mismatch)" % path)
        if index >= self.participants:
            raise AgentError(
                "participant index %d is outside the run's %d participants" % (index, self.participants)
            )
        self.index = index
        self.slot = OFF_SLOTS + SLOT_STRIDE * index
        ctypes.c_uint32.from_address(self.base + self.slot + 8).value = os.getpid()

    def u32(self, off):
        return ctypes.c_uint32.from_address(self.base + off).value

    def u64(self, off):
        return ctypes.c_uint64.from_address(self.base + off).value

    def command(self):
        """The current command: (op, seq, step, stage, round)."""
        return (
            self.u32(OFF_CMD_OP),
            self.u64(OFF_CMD_SEQ),
            self.u64(OFF_CMD_STEP),
            self.u32(OFF_CMD_STAGE),
            self.u32(OFF_CMD_ROUND),
        )

    def wait_for(self, group, seq, slice_s, alive):
        """The command `seq` once issued to `group`, or None when told to stop. `alive()` is
        called between waits of at most `slice_s` seconds and raises to abandon the wait."""
        off = OFF_GROUPS + GROUP_STRIDE * group
        ts = _Timespec(int(slice_s), int((slice_s % 1.0) * 1e9))
        while True:
            if self.u32(OFF_STOP) != 0:
                return None
            current = self.u32(off)
            if ((current - seq) & 0xFFFFFFFF) < 0x80000000:
                # The coordinator's stop sets `stop`, then bumps every group word: a word
                # seen bumped may be that bump, not a command. The flag tells them apart.
                if self.u32(OFF_STOP) != 0:
                    return None
                return self.command()
            alive()
            # EAGAIN (changed), EINTR and ETIMEDOUT all mean: look again.
            _futex(self.base + off, FUTEX_WAIT, current, ctypes.byref(ts))

    def done(self, seq):
        """Reports command `seq` done: `done_seq = seq`, then `remaining -= 1` and a wake of
        the coordinator if this was the last participant, in one system call."""
        ctypes.c_uint64.from_address(self.base + self.slot).value = seq
        remaining = self.base + OFF_REMAINING
        if _futex(remaining, FUTEX_WAKE_OP, 0, ctypes.c_void_p(1), remaining, DECREMENT_AND_WAKE_AT_ONE) < 0:
            raise AgentError("futex(FUTEX_WAKE_OP) failed: %s" % os.strerror(ctypes.get_errno()))

    def fail(self):
        """Marks this participant as failed and wakes the coordinator."""
        failed = ctypes.c_uint32.from_address(self.base + OFF_FAILED)
        # No compare-exchange in Python: a race between two failing participants can only
        # change which of them is named first.
        if failed.value == 0:
            failed.value = self.index + 1
        _futex(self.base + OFF_REMAINING, FUTEX_WAKE, 1)
