"""The handshake and the command sequence of docs/protocol.md §2 and §5.

The handshake is one JSON document per line: the coordinator's configuration (stdin line 1),
this participant's hello (stdout line 1), the coordinator's start line (stdin line 2). Mirrors
`shared/runtime/src/protocol.rs`.
"""

import json
import sys

from .errors import AgentError, ConfigError

#: The protocol version this package speaks (`cosync_runtime::protocol::PROTOCOL_VERSION`).
PROTOCOL_VERSION = 1

#: Barrier command ops (`cosync_runtime::barrier::Op`).
OP_SETUP, OP_PRIME, OP_ROUND, OP_EXIT = 1, 2, 3, 4

#: Sequence numbers of the setup and prime commands.
SETUP_SEQ, PRIME_SEQ = 1, 2


def round_seq(k, s, r, rounds, stages):
    """The seq of round r of stage s of step k, with S = `stages` stages per step (the start
    line's `method.stages`): `3 + ((S k + s - 1) F + r - 1)`."""
    return 3 + ((k * stages + (s - 1)) * rounds + (r - 1))


def exit_seq(steps, rounds, stages):
    """The seq of the exit command: `3 + (S steps + 1) F`."""
    return 3 + (stages * steps + 1) * rounds


def is_recorded(k, every, steps):
    """Step k is written to the results: every `record_every`-th step and the last."""
    return k % every == 0 or k == steps


def read_line(what, stream=None):
    """The next JSON line of stdin (or `stream`)."""
    line = (stream or sys.stdin).readline()
    if not line:
        raise AgentError("stdin closed before the %s" % what)
    try:
        return json.loads(line)
    except ValueError as e:
        raise AgentError("the %s is not valid JSON: %s" % (what, e))


def write_line(obj, stream=None):
    """One JSON line on stdout (or `stream`), flushed."""
    out = stream or sys.stdout
    out.write(json.dumps(obj) + "\n")
    out.flush()


def read_config(stream=None):
    """The configuration (stdin line 1), its protocol version checked."""
    try:
        config = read_line("configuration", stream)
    except AgentError as e:
        raise ConfigError(str(e))
    if not isinstance(config, dict) or config.get("protocol") != PROTOCOL_VERSION:
        got = config.get("protocol") if isinstance(config, dict) else config
        raise ConfigError("the coordinator speaks protocol %r, this agent %d" % (got, PROTOCOL_VERSION))
    return config


def secret_words(secret):
    """The run secret's two u64 words (hex digits 0-15 and 16-31)."""
    if len(secret) != 32:
        raise AgentError("the run secret %r is not 32 hex digits" % secret)
    return int(secret[:16], 16), int(secret[16:], 16)


def hello(config, states, signals, feedthrough, x0, outputs=("y",)):
    """The hello document of a participant with these names and declarations."""
    return {
        "protocol": PROTOCOL_VERSION,
        "secret": config["run"]["secret"],
        "name": config["participant"]["name"],
        "states": list(states),
        "outputs": list(outputs),
        "signals": list(signals),
        "feedthrough": [bool(f) for f in feedthrough],
        "x0": [float(v) for v in x0],
    }
