#!/usr/bin/env python3
"""A cosync node plant in Python: the FitzHugh–Nagumo neuron of examples/custom-plant.

It speaks the participant protocol of docs/protocol.md with nothing but the standard library
and the iceoryx2 Python binding (PyPI `iceoryx2==0.10.0`):

- the handshake: JSON lines on stdin/stdout (§2);
- the data plane: iceoryx2 publish-subscribe of `[f64]` slices with the 24-byte
  `cosync_StageHeader_v1` user header (§3);
- the control plane: the barrier segment, `mmap`ed, with the futex system call through
  ctypes (§4). Python has no atomic read-modify-write, so the decrement of `remaining` is
  done by the kernel with FUTEX_WAKE_OP, which also wakes the coordinator when the old value
  was 1.

The plant is wired like a built-in plant and runs the node controller the coordinator
configures (docs/sdk.md, "What a custom plant computes"), with the same operations in the
same order as the Rust agent (shared/src/sdk.rs, examples/custom-plant/src/lib.rs), so both
give the same numbers bit for bit: IEEE-754 double arithmetic is the same in both languages
and neither fuses multiply-adds.

`--fault NAME` (for the tests and `coordinator check-agent`) makes it misbehave on purpose:
  version      says protocol 2 in its hello
  dimension    declares an initial state one value shorter than its state
  crash        exits with code 3 before reading its configuration
  hang         stops answering at the first stage round (never reports done)
  stale        publishes its outputs after the first with the tag of step 0, stage 1
  feedthrough  declares no feedthrough, but reads the same stage's inputs to compute its
               output (y = v + 0.5 · Σ inputs)
"""

import ctypes
import gc
import json
import math
import mmap
import os
import sys
import time

PROTOCOL_VERSION = 1
FAULTS = ("version", "dimension", "crash", "hang", "stale", "feedthrough")

# ---------------------------------------------------------------------------------------------
# The model: exactly the expressions of examples/custom-plant/src/lib.rs.


class FitzHughNagumo:
    """v' = v - v^3/3 - w + I + u + d, w' = eps (v + a - b w), y = v; sigma = 1."""

    state_names = ["v", "w"]

    def __init__(self, params):
        known = {"a": 0.7, "b": 0.8, "eps": 0.08, "current": 0.5}
        unknown = sorted(set(params) - set(known))
        if unknown:
            raise AgentError(
                "params: unknown key%s %s (this model accepts: %s)"
                % (
                    "s" if len(unknown) > 1 else "",
                    ", ".join("`%s`" % k for k in unknown),
                    ", ".join(sorted(known)),
                )
            )
        values = {}
        for key, default in known.items():
            v = params.get(key, default)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise AgentError("params.%s: expected a finite number, found %r" % (key, v))
            values[key] = float(v)
        if values["eps"] <= 0.0:
            raise AgentError("params.eps: expected a number > 0, found %r" % values["eps"])
        if values["b"] < 0.0:
            raise AgentError("params.b: expected a number >= 0 (sigma = 1 needs it)")
        self.a, self.b, self.eps, self.current = (
            values["a"],
            values["b"],
            values["eps"],
            values["current"],
        )

    def initial_state(self):
        return [-1.0, 1.0]

    def output(self, x):
        return x[0]

    def derivative(self, t, x, u, d):
        v, w = x[0], x[1]
        return [
            v - v * v * v / 3.0 - w + self.current + u + d,
            self.eps * (v + self.a - self.b * w),
        ]


# ---------------------------------------------------------------------------------------------
# The node controller and its wiring: shared/src/sdk.rs (PlantAdapter), operation for
# operation, with shared/src/models/{node_controller,exosystem}.rs.


class AgentError(Exception):
    pass


def dot(a, b):
    acc = 0.0
    for x, y in zip(a, b):
        acc += x * y
    return acc


class Exosystem:
    def __init__(self, j):
        self.m, self.s, self.r = j["m"], [float(v) for v in j["s"]], [float(v) for v in j["r"]]

    def field(self, w):
        m = self.m
        return [dot(self.s[row * m : (row + 1) * m], w) for row in range(m)]

    def output(self, w):
        return dot(self.r, w)


class NodeController:
    """Theorem 1 and its reduced forms, or Remark 1's edge-wise adaptive baseline."""

    def __init__(self, j, neighbors):
        self.law = j["law"]
        im = j.get("internal_model")
        self.im = Exosystem(im) if im is not None else None
        if self.law == "theorem1":
            self.mode = j["mode"]
            self.gamma, self.gain = float(j["gamma"]), float(j["gain"])
            self.adaptive = self.mode in ("full", "adaptive")
            has_im = self.mode in ("full", "internal-model")
            self.m = self.im.m if (has_im and self.im is not None) else 0
            self.names = ["xi%d" % k for k in range(1, self.m + 1)]
            if self.adaptive:
                self.names.append("k")
        elif self.law == "edge-wise-adaptive":
            self.gamma = float(j["gamma"])
            self.m = self.im.m if self.im is not None else 0
            self.names = ["xi%d" % k for k in range(1, self.m + 1)]
            self.names += ["k_%d" % k for k in range(1, neighbors + 1)]
        else:
            raise AgentError("unknown node control law %r" % self.law)


class Node:
    """The plant with its node controller and wiring (input ports: [d], y_j..., v_g...)."""

    def __init__(self, plant, wiring):
        self.plant = plant
        self.n = len(plant.state_names)
        self.disturbed = bool(wiring["disturbed"])
        self.a = [float(v) for v in wiring["neighbor_weights"]]
        self.b = [float(v) for v in wiring["edge_b"]]
        c = wiring.get("control")
        self.control = NodeController(c, len(self.a)) if c is not None else None
        self.control_x0 = [float(v) for v in wiring["control_x0"]]
        names = self.control.names if self.control else []
        if len(self.control_x0) != len(names):
            raise AgentError(
                "the node controller has %d states but its initial state has %d values"
                % (len(names), len(self.control_x0))
            )
        self.state_names = plant.state_names + names
        self.signal_names = ["u", "rho"] if self.control else ["u"]
        self.ports = int(self.disturbed) + len(self.a) + len(self.b)

    def output(self, x):
        return self.plant.output(x[: self.n])

    def derivative(self, t, x, inputs):
        """Returns (dx, signals)."""
        n = self.n
        xp, xc = x[:n], x[n:]
        y = self.plant.output(xp)
        d_off = int(self.disturbed)
        d = inputs[0] if self.disturbed else 0.0
        neighbors = inputs[d_off : d_off + len(self.a)]
        edge_v = inputs[d_off + len(self.a) :]

        edge_sum = 0.0
        for b, v in zip(self.b, edge_v):
            edge_sum += b * v

        rho = 0.0
        dxc = [0.0] * len(xc)
        c = self.control
        if c is None:
            u_control = 0.0
        elif c.law == "theorem1":
            for a, yj in zip(self.a, neighbors):
                rho += a * (yj - y)
            m = c.m
            if c.im is not None and m > 0:
                dxc[:m] = c.im.field(xc[:m])
                for i in range(m):
                    dxc[i] -= c.im.r[i] * rho
            if c.adaptive:
                dxc[m] = c.gamma * rho * rho
            feedforward = -c.im.output(xc[:m]) if (c.im is not None and m > 0) else 0.0
            coupling = xc[m] * rho if c.adaptive else c.gain * rho
            u_control = feedforward + coupling
        else:
            m = c.m
            xi, k = xc[:m], xc[m:]
            for idx, (a, yj) in enumerate(zip(self.a, neighbors)):
                rho += k[idx] * a * (yj - y)
                diff = y - yj
                dxc[m + idx] = c.gamma * (diff * diff)
            if c.im is not None and m > 0:
                dxc[:m] = c.im.field(xi)
                for i in range(m):
                    dxc[i] -= c.im.r[i] * rho
                u_control = -c.im.output(xi) + rho
            else:
                u_control = rho
        u = u_control - edge_sum
        dx = self.plant.derivative(t, xp, u, d) + dxc
        signals = [u, rho] if c is not None else [u]
        return dx, signals


# ---------------------------------------------------------------------------------------------
# Classic RK4, per component, as shared/src/rk4.rs.

STAGE_TIME = (0.0, 0.5, 0.5, 1.0)


class Workspace:
    def __init__(self, x0):
        self.x = list(x0)
        self.stage_x = list(x0)
        self.k = [[0.0] * len(x0) for _ in range(4)]

    def advance(self, stage, h):
        if stage < 4:
            c = h / 2.0 if stage + 1 in (2, 3) else h
            prev = self.k[stage - 1]
            self.stage_x = [xi + c * ki for xi, ki in zip(self.x, prev)]
        else:
            c = h / 6.0
            k0, k1, k2, k3 = self.k
            self.x = [
                xi + c * (k0[i] + 2.0 * k1[i] + 2.0 * k2[i] + k3[i])
                for i, xi in enumerate(self.x)
            ]
            self.stage_x = list(self.x)


# ---------------------------------------------------------------------------------------------
# The control plane: docs/protocol.md §4.

libc = ctypes.CDLL(None, use_errno=True)
libc.syscall.restype = ctypes.c_long
SYS_FUTEX = 202  # x86_64
FUTEX_WAIT, FUTEX_WAKE, FUTEX_WAKE_OP = 0, 1, 5
FUTEX_OP_ADD, FUTEX_OP_CMP_EQ = 1, 0
# *uaddr2 += -1 (oparg is a 12-bit two's-complement field); wake uaddr2 if the old value was 1.
DECREMENT_AND_WAKE_AT_ONE = (FUTEX_OP_ADD << 28) | (FUTEX_OP_CMP_EQ << 24) | ((-1 & 0xFFF) << 12) | 1
MAGIC = 0x636F73796E630001
OFF_MAGIC, OFF_SECRET, OFF_PARTICIPANTS, OFF_STOP, OFF_FAILED = 0, 8, 24, 28, 32
OFF_CMD_OP, OFF_CMD_SEQ, OFF_CMD_STEP, OFF_CMD_STAGE, OFF_CMD_ROUND = 36, 40, 48, 56, 60
OFF_REMAINING, OFF_GROUPS, GROUP_STRIDE, OFF_SLOTS, SLOT_STRIDE = 64, 128, 64, 1152, 64
OP_SETUP, OP_PRIME, OP_ROUND, OP_EXIT = 1, 2, 3, 4


class Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def futex(addr, op, val, timeout_or_val2=None, addr2=None, val3=0):
    return libc.syscall(
        ctypes.c_long(SYS_FUTEX),
        ctypes.c_void_p(addr),
        ctypes.c_long(op),
        ctypes.c_long(val),
        timeout_or_val2,
        ctypes.c_void_p(addr2),
        ctypes.c_long(val3),
    )


class Barrier:
    """The participant's side of the barrier segment. On x86-64 aligned loads and stores are
    atomic with acquire/release ordering, which is all the plain fields need; the two
    read-modify-writes go through the kernel (FUTEX_WAKE_OP) or are first-come checks."""

    def __init__(self, path, secret, index):
        fd = os.open(path, os.O_RDWR | os.O_CLOEXEC)
        try:
            size = os.fstat(fd).st_size
            if size < OFF_SLOTS:
                raise AgentError("the barrier %s belongs to another run (too small)" % path)
            self.mm = mmap.mmap(fd, size, mmap.MAP_SHARED, mmap.PROT_READ | mmap.PROT_WRITE)
        finally:
            os.close(fd)
        self.base = ctypes.addressof(ctypes.c_char.from_buffer(self.mm))
        participants = (size - OFF_SLOTS) // SLOT_STRIDE
        if self.u64(OFF_MAGIC) != MAGIC or (
            self.u64(OFF_SECRET),
            self.u64(OFF_SECRET + 8),
        ) != tuple(secret):
            raise AgentError("the barrier %s belongs to another run (secret mismatch)" % path)
        if index >= participants:
            raise AgentError(
                "participant index %d is outside the run's %d participants" % (index, participants)
            )
        self.index = index
        self.slot = OFF_SLOTS + SLOT_STRIDE * index
        ctypes.c_uint32.from_address(self.base + self.slot + 8).value = os.getpid()

    def u32(self, off):
        return ctypes.c_uint32.from_address(self.base + off).value

    def u64(self, off):
        return ctypes.c_uint64.from_address(self.base + off).value

    def command(self):
        return (
            self.u32(OFF_CMD_OP),
            self.u64(OFF_CMD_SEQ),
            self.u64(OFF_CMD_STEP),
            self.u32(OFF_CMD_STAGE),
            self.u32(OFF_CMD_ROUND),
        )

    def wait_for(self, group, seq, slice_s, alive):
        """The command `seq` once issued to `group`, or None when told to stop."""
        off = OFF_GROUPS + GROUP_STRIDE * group
        ts = Timespec(int(slice_s), int((slice_s % 1.0) * 1e9))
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
            futex(self.base + off, FUTEX_WAIT, current, ctypes.byref(ts))

    def done(self, seq):
        ctypes.c_uint64.from_address(self.base + self.slot).value = seq
        remaining = self.base + OFF_REMAINING
        # Atomically: old = remaining; remaining = old - 1; if old == 1: wake one waiter.
        if futex(remaining, FUTEX_WAKE_OP, 0, ctypes.c_void_p(1), remaining, DECREMENT_AND_WAKE_AT_ONE) < 0:
            raise AgentError("futex(FUTEX_WAKE_OP) failed: %s" % os.strerror(ctypes.get_errno()))

    def fail(self):
        failed = ctypes.c_uint32.from_address(self.base + OFF_FAILED)
        # No compare-exchange in Python: a race between two failing participants can only
        # change which of them is named first.
        if failed.value == 0:
            failed.value = self.index + 1
        futex(self.base + OFF_REMAINING, FUTEX_WAKE, 1)


# ---------------------------------------------------------------------------------------------
# The data plane: docs/protocol.md §3.


class StageHeaderBase(ctypes.Structure):
    """`cosync_StageHeader_v1`: #[repr(C)] run u64, step u64, stage u32, source u32."""

    _fields_ = [
        ("run", ctypes.c_uint64),
        ("step", ctypes.c_uint64),
        ("stage", ctypes.c_uint32),
        ("source", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name():
        return "cosync_StageHeader_v1"


class Transport:
    """This process's iceoryx2 node; `output` and `input` open ports on it."""

    def __init__(self, location, node_name, run_id):
        import iceoryx2 as iox2

        self.iox2, self.run_id = iox2, run_id
        config = iox2.config.default()
        g = config.global_cfg
        root = location["root"]
        g.root_path = iox2.Path.new(root if root.endswith("/") else root + "/")
        g.prefix = iox2.FileName.new(location["prefix"])
        g.node.cleanup_dead_nodes_on_creation = False
        g.node.cleanup_dead_nodes_on_destruction = False
        g.service.cleanup_dead_nodes_on_open = False
        self.node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(node_name))
            .config(config)
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )

    def service(self, spec):
        iox2 = self.iox2
        return (
            self.node.service_builder(iox2.ServiceName.new(spec["name"]))
            .publish_subscribe(iox2.Slice[ctypes.c_double])
            .user_header(StageHeaderBase)
            .enable_safe_overflow(False)
            .history_size(0)
            .subscriber_max_buffer_size(spec["buffer"])
            .subscriber_max_borrowed_samples(1)
            .max_publishers(spec["max_publishers"])
            .max_subscribers(spec["max_subscribers"])
            .max_nodes(spec["max_publishers"] + spec["max_subscribers"])
            .open_or_create()
        )

    def output(self, spec, source):
        return Output(self, spec, source)

    def input(self, spec, source_name):
        return Input(self, spec, source_name)


class Output:
    def __init__(self, transport, spec, source):
        self.service = transport.service(spec)
        self.publisher = (
            self.service.publisher_builder()
            .initial_max_slice_len(max(spec["len"], 1))
            .max_loaned_samples(1)
            .create()
        )
        self.len, self.source, self.run_id = spec["len"], source, transport.run_id

    def publish(self, step, stage, values):
        if len(values) != self.len:
            raise AgentError("publishing %d values, the service takes %d" % (len(values), self.len))
        sample = self.publisher.loan_slice_uninit(self.len)
        h = sample.user_header().contents
        h.run, h.step, h.stage, h.source = self.run_id, step, stage, self.source
        if self.len:
            data = (ctypes.c_double * self.len)(*values)
            ctypes.memmove(sample.payload_ptr, data, 8 * self.len)
        sample.assume_init().send()


class Input:
    def __init__(self, transport, spec, source_name):
        self.service = transport.service(spec)
        self.subscriber = self.service.subscriber_builder().buffer_size(spec["buffer"]).create()
        self.len, self.source_name, self.run_id = spec["len"], source_name, transport.run_id

    def take(self, step, stage, wait=None):
        """The next sample's values; it must be tagged (step, stage). With `wait`, a callable,
        polls until a sample arrives (the feedthrough fault)."""
        sample = self.subscriber.receive()
        while sample is None and wait is not None:
            wait()
            sample = self.subscriber.receive()
        if sample is None:
            raise AgentError("no sample from %s for step %d, stage %d" % (self.source_name, step, stage))
        try:
            h = sample.user_header().contents
            if (h.run, h.step, h.stage) != (self.run_id, step, stage):
                raise AgentError(
                    "stale or foreign sample from %s: expected run %016x step %d stage %d, got run %016x step %d stage %d"
                    % (self.source_name, self.run_id, step, stage, h.run, h.step, h.stage)
                )
            # The binding's payload().len() counts bytes: the element count is in the header.
            count = sample.header.number_of_elements
            if count != self.len:
                raise AgentError("sample from %s has %d values, expected %d" % (self.source_name, count, self.len))
            return list((ctypes.c_double * count).from_address(sample.payload_ptr))
        finally:
            sample.delete()


# ---------------------------------------------------------------------------------------------
# The participant.


def read_line(what):
    line = sys.stdin.readline()
    if not line:
        raise AgentError("stdin closed before the %s" % what)
    try:
        return json.loads(line)
    except ValueError as e:
        raise AgentError("the %s is not valid JSON: %s" % (what, e))


def write_line(obj):
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


def round_seq(k, s, r, rounds):
    return 3 + ((k * 4 + (s - 1)) * rounds + (r - 1))


def check_finite(values, names, what, step, stage, t):
    for name, v in zip(names, values):
        if not math.isfinite(v):
            raise AgentError("%s%s is %r at step %d (t = %r), stage %d" % (what, name, v, step, t, stage))


def serve(config, fault, state):
    run = config["run"]
    p = config["participant"]
    state["name"] = p["name"]
    coordinator = run["coordinator_pid"]
    libc.prctl(1, 9)  # PR_SET_PDEATHSIG, SIGKILL

    def alive():
        if os.getppid() != coordinator:
            raise AgentError("the coordinator is gone: parent is pid %d, not %d" % (os.getppid(), coordinator))

    alive()
    if p["kind"] != "plant":
        raise AgentError("this agent runs plant participants, not %s ones" % p["kind"])
    element = p["element"]
    if element.get("element") != "custom" or element.get("node") is None:
        raise AgentError("the configuration carries no custom node wiring")
    if element.get("feedthrough"):
        raise AgentError("the topology declares feedthrough = true, but this plant's output depends on its state only")
    node = Node(FitzHughNagumo(element.get("params") or {}), element["node"])
    if node.ports != len(p["inputs"]):
        raise AgentError("the wiring describes %d input ports but the configuration lists %d" % (node.ports, len(p["inputs"])))
    x0 = [float(v) for v in p["x0"]] if p["x0"] else node.plant.initial_state() + node.control_x0
    if len(x0) != len(node.state_names):
        raise AgentError("the topology's x0 has %d values, this agent's state has %d" % (len(x0), len(node.state_names)))

    hello = {
        "protocol": 2 if fault == "version" else PROTOCOL_VERSION,
        "secret": run["secret"],
        "name": p["name"],
        "states": node.state_names,
        "outputs": ["y"],
        "signals": node.signal_names,
        "feedthrough": [False] * node.ports,
        "x0": x0[:-1] if fault == "dimension" else x0,
    }
    write_line(hello)
    start = read_line("start line")

    secret = run["secret"]
    barrier = Barrier(run["barrier"], (int(secret[:16], 16), int(secret[16:], 16)), config["index"])
    state["barrier"] = barrier
    run_id = int(run["id"], 16)
    tp = Transport(run["location"], "%s-%d" % (p["name"], os.getpid()), run_id)
    output = tp.output(start["output"], config["index"])
    records = tp.output(start["records"], config["index"])
    inputs = [tp.input(w["service"], w["source"]) for w in start["inputs"]]
    barrier.done(1)  # setup

    h, steps, every = float(config["h"]), config["steps"], config["record_every"]
    plan, rounds = start["plan"], start["rounds"]
    if plan["level"] != 0 or plan["output_round"] is not None:
        raise AgentError("a plant without feedthrough must be at level 0, the plan says %r" % plan)
    slice_s = max(float(run["wait_slice_s"]), 0.01)
    ws = Workspace(x0)
    inbuf = [0.0] * sum(i.len for i in inputs)
    taken_early = False

    def expect(cmd, seq, op, k=0, s=0, r=0):
        if cmd[1] != seq or cmd[0] != op or (op == OP_ROUND and cmd[2:] != (k, s, r)):
            raise AgentError(
                "protocol: expected op %d seq %d (step %d, stage %d, round %d), the coordinator sent op %d seq %d (step %d, stage %d, round %d)"
                % ((op, seq, k, s, r) + cmd)
            )

    def take_all(k, s, wait=None):
        off = 0
        for i in inputs:
            inbuf[off : off + i.len] = i.take(k, s, wait)
            off += i.len

    def outputs(k, s, t):
        nonlocal taken_early
        y = node.output(ws.stage_x)
        if fault == "feedthrough":
            # The lie: the output reads the same stage's inputs, waiting for them.
            take_all(k, s, wait=lambda: (alive(), time.sleep(0.0005)))
            taken_early = True
            y = y + 0.5 * sum(inbuf)
        check_finite([y], ["y"], "", k, s, t)
        tag = (0, 1) if (fault == "stale" and (k, s) != (0, 1)) else (k, s)
        output.publish(tag[0], tag[1], [y])
        return y

    cmd = barrier.wait_for(rounds, 2, slice_s, alive)
    if cmd is None:
        return
    expect(cmd, 2, OP_PRIME)
    y = outputs(0, 1, 0.0)
    barrier.done(2)

    for k in range(steps + 1):
        last = k == steps
        for s in range(1, 5):
            if last and s > 1:
                break
            t = (float(k) + STAGE_TIME[s - 1]) * h
            r = plan["derivative_round"]
            seq = round_seq(k, s, r, rounds)
            cmd = barrier.wait_for(r, seq, slice_s, alive)
            if cmd is None:
                return
            expect(cmd, seq, OP_ROUND, k, s, r)
            if fault == "hang":
                while True:  # never reports done; the coordinator's stage timeout names it
                    alive()
                    time.sleep(slice_s)
            if not taken_early:
                take_all(k, s)
            taken_early = False
            dx, signals = node.derivative(t, ws.stage_x, inbuf)
            ws.k[s - 1] = dx
            check_finite(dx, node.state_names, "d/dt ", k, s, t)
            check_finite(signals, node.signal_names, "", k, s, t)
            if s == 1 and (k % every == 0 or k == steps):
                records.publish(k, 1, ws.x + [y] + signals)
            if not last:
                ws.advance(s, h)
                nk, ns = (k, s + 1) if s < 4 else (k + 1, 1)
                y = outputs(nk, ns, (float(nk) + STAGE_TIME[ns - 1]) * h)
            barrier.done(seq)

    exit_seq = round_seq(steps, 2, 1, rounds)
    cmd = barrier.wait_for(0, exit_seq, slice_s, alive)
    if cmd is not None:
        expect(cmd, exit_seq, OP_EXIT)
    # Ports first, then the node, then acknowledge.
    del output, records, inputs
    tp.node = None
    del tp
    gc.collect()
    barrier.done(exit_seq)


def main(argv):
    fault = None
    if len(argv) >= 2 and argv[0] == "--fault":
        fault = argv[1]
    elif argv:
        print("usage: agent.py [--fault %s]" % "|".join(FAULTS), file=sys.stderr)
        return 2
    if fault is not None and fault not in FAULTS:
        print("agent.py: unknown fault %r (one of %s)" % (fault, ", ".join(FAULTS)), file=sys.stderr)
        return 2
    if fault == "crash":
        print("agent.py: crashing at start, as asked (--fault crash)", file=sys.stderr)
        return 3
    if sys.stdin.isatty():
        print("agent.py: a cosync agent: the coordinator starts it from a topology file; to try it alone, run `coordinator check-agent -- %s`" % sys.argv[0], file=sys.stderr)
        return 2
    state = {"name": "agent.py"}
    try:
        config = read_line("configuration")
        if config.get("protocol") != PROTOCOL_VERSION:
            raise AgentError("coordinator speaks protocol %r, this agent %d" % (config.get("protocol"), PROTOCOL_VERSION))
        serve(config, fault, state)
        return 0
    except Exception as e:  # noqa: BLE001 - every failure is reported the same way
        what = str(e) if isinstance(e, AgentError) else "%s: %s" % (type(e).__name__, e)
        print("%s: error: %s" % (state["name"], what), file=sys.stderr)
        if "barrier" in state:
            state["barrier"].fail()
        return 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
