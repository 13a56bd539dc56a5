"""The stage loop every participant runs (docs/protocol.md §5, `cosync_runtime::agent::serve`): the
handshake, then setup, prime and every round of every stage of the run's method (the start
line's `method`, `method.Method`) in lock step, then exit.

`serve(config, element)` runs an *element*: any object with

    state_names(), output_names(), signal_names()  -> lists of str
    feedthrough()                                   -> list of bool, one per input port
    outputs(t, x, inputs)                           -> list of outputs
    derivative(t, x, inputs)                        -> (dx, signals)

and `config["participant"]["x0"]` the full initial state. `sdk.PlantAdapter` and
`sdk.EdgeAdapter` are such elements.
"""

import gc
import math
import os
import time

from . import protocol
from .barrier import Barrier, set_parent_death_signal
from .errors import AgentError
from .protocol import OP_EXIT, OP_PRIME, OP_ROUND, PRIME_SEQ, SETUP_SEQ
from .method import Method, Workspace
from .transport import Transport

#: Deliberate protocol faults, for testing that `coordinator check-agent` and the coordinator
#: detect them (as `COSYNC_FAULT` for the Rust agents); never used in a normal run:
#:   version      says protocol 2 in its hello
#:   dimension    declares an initial state one value shorter than its state
#:   crash        exits with code 3 before reading its configuration
#:   hang         stops answering at the first stage round (never reports done)
#:   stale        publishes its outputs after the first with the tag of step 0, stage 1
#:   feedthrough  declares no feedthrough, but waits for and reads the same stage's inputs to
#:                compute its output (y + 0.5 * sum of the inputs)
FAULTS = ("version", "dimension", "crash", "hang", "stale", "feedthrough")


def check_finite(values, names, what, step, stage, t):
    """Any non-finite value is an error naming the variable, step and time."""
    for name, v in zip(names, values):
        if not math.isfinite(v):
            raise AgentError("%s%s is %r at step %d (t = %r), stage %d" % (what, name, v, step, t, stage))


def _expect(cmd, seq, op, k=0, s=0, r=0):
    if cmd[1] != seq or cmd[0] != op or (op == OP_ROUND and cmd[2:] != (k, s, r)):
        raise AgentError(
            "protocol: expected op %d seq %d (step %d, stage %d, round %d), the coordinator sent op %d seq %d (step %d, stage %d, round %d)"
            % ((op, seq, k, s, r) + tuple(cmd))
        )


class Session:
    """What a running participant holds, so that a failure can be reported in the barrier."""

    def __init__(self):
        self.barrier = None

    def fail(self):
        if self.barrier is not None:
            self.barrier.fail()


def serve(config, element, fault=None, session=None):
    """Runs the participant of `config` with `element` to the end. Returns normally when the
    run ended (or the coordinator stopped it); raises `AgentError` when it failed."""
    session = session if session is not None else Session()
    run = config["run"]
    p = config["participant"]
    coordinator = run["coordinator_pid"]
    set_parent_death_signal()

    def alive():
        if os.getppid() != coordinator:
            raise AgentError("the coordinator is gone: parent is pid %d, not %d" % (os.getppid(), coordinator))

    alive()
    states = element.state_names()
    output_names = element.output_names()
    signal_names = element.signal_names()
    ft = element.feedthrough()
    x0 = [float(v) for v in p["x0"]]
    hello = protocol.hello(config, states, signal_names, ft, x0, output_names)
    # A plant's own σ, checked by the coordinator against the topology's (edges have none).
    own_sigma = getattr(element, "sigma", None)
    sigma = own_sigma() if callable(own_sigma) else None
    if sigma is not None:
        hello["sigma"] = sigma
    if fault == "version":
        hello["protocol"] = 2
    if fault == "dimension":
        hello["x0"] = x0[:-1]
    protocol.write_line(hello)
    start = protocol.read_line("start line")
    method = Method(start.get("method", {}))
    stages = method.stages

    index = config["index"]
    barrier = Barrier(run["barrier"], protocol.secret_words(run["secret"]), index)
    session.barrier = barrier
    tp = Transport(run["location"], "%s-%d" % (p["name"], os.getpid()), int(run["id"], 16))
    output = tp.output(start["output"], index)
    records = tp.output(start["records"], index)
    inputs = [tp.input(w["service"], w["source"]) for w in start["inputs"]]
    barrier.done(SETUP_SEQ)

    h, steps, every = float(config["h"]), config["steps"], config["record_every"]
    # A run resumed from a checkpoint (docs/protocol.md §2): x0 is the state at step k0, the
    # clock starts at stage 1 of step k0 and the seqs count from 3 with k - k0 for k.
    k0 = int(config.get("first_step", 0))
    plan, rounds = start["plan"], start["rounds"]
    level, output_round, derivative_round = plan["level"], plan["output_round"], plan["derivative_round"]
    wake = [output_round] if output_round is not None else []
    if derivative_round not in wake:
        wake.append(derivative_round)
    slice_s = max(float(run["wait_slice_s"]), 0.01)
    ws = Workspace(x0, method)
    offsets = []
    off = 0
    for i in inputs:
        offsets.append(off)
        off += i.len
    inbuf = [0.0] * off
    outs = [0.0] * len(output_names)
    taken_early = False

    def take(k, s, ports, wait=None):
        for port in ports:
            i, o = inputs[port], offsets[port]
            inbuf[o : o + i.len] = i.take(k, s, wait)

    all_ports = range(len(inputs))
    ft_ports = [port for port in all_ports if port < len(ft) and ft[port]]
    rest_ports = [port for port in all_ports if not (output_round is not None and port in ft_ports)]

    def publish_outputs(k, s, t):
        nonlocal outs, taken_early
        values = list(element.outputs(t, ws.stage_x, inbuf))
        if fault == "feedthrough":
            # The lie: the outputs read the same stage's inputs, waiting for them.
            take(k, s, all_ports, wait=lambda: (alive(), time.sleep(0.0005)))
            taken_early = True
            values = [v + 0.5 * sum(inbuf) for v in values]
        if len(values) != len(output_names):
            raise AgentError("outputs() returned %d values, expected %d" % (len(values), len(output_names)))
        check_finite(values, output_names, "", k, s, t)
        tag = (0, 1) if (fault == "stale" and (k, s) != (0, 1)) else (k, s)
        output.publish(tag[0], tag[1], values)
        outs = values

    if level == 0:
        cmd = barrier.wait_for(rounds, PRIME_SEQ, slice_s, alive)
        if cmd is None:
            return
        _expect(cmd, PRIME_SEQ, OP_PRIME)
        publish_outputs(k0, 1, method.stage_time(k0, 1, h))
        barrier.done(PRIME_SEQ)

    for k in range(k0, steps + 1):
        last = k == steps
        for s in range(1, stages + 1):
            if last and s > 1:
                break
            t = method.stage_time(k, s, h)
            for r in wake:
                seq = protocol.round_seq(k - k0, s, r, rounds, stages)
                cmd = barrier.wait_for(r, seq, slice_s, alive)
                if cmd is None:
                    return
                _expect(cmd, seq, OP_ROUND, k, s, r)
                if fault == "hang":
                    while True:  # never reports done; the coordinator's stage timeout names it
                        alive()
                        time.sleep(slice_s)
                if r == output_round:
                    take(k, s, ft_ports)
                    publish_outputs(k, s, t)
                if r == derivative_round:
                    if not taken_early:
                        take(k, s, rest_ports)
                    taken_early = False
                    dx, signals = element.derivative(t, ws.stage_x, inbuf)
                    dx, signals = list(dx), list(signals)
                    if len(dx) != len(states) or len(signals) != len(signal_names):
                        raise AgentError(
                            "derivative() returned %d derivatives and %d signals, expected %d and %d"
                            % (len(dx), len(signals), len(states), len(signal_names))
                        )
                    ws.k[s - 1] = dx
                    check_finite(dx, states, "d/dt ", k, s, t)
                    check_finite(signals, signal_names, "", k, s, t)
                    if s == 1 and protocol.is_recorded(k, every, steps):
                        records.publish(k, 1, ws.x + outs + signals)
                    if not last:
                        ws.advance(s, h)
                        if level == 0:
                            nk, ns = method.next_stage(k, s)
                            publish_outputs(nk, ns, method.stage_time(nk, ns, h))
                barrier.done(seq)

    seq = protocol.exit_seq(steps - k0, rounds, stages)
    cmd = barrier.wait_for(0, seq, slice_s, alive)
    if cmd is not None:
        _expect(cmd, seq, OP_EXIT)
    # Ports first, then the node, then acknowledge.
    del output, records, inputs[:]
    tp.close()
    del tp
    gc.collect()
    barrier.done(seq)
