"""Write your own node plant or edge element as a small class, and one call to `run_plant`
or `run_edge` does everything else (the Python counterpart of `cosync::sdk`).

A plant is a subclass of `Plant` with `state_names`, `initial_state`, `output(x)` and
`derivative(t, x, u, d)`; its constructor takes the topology's `params` table as a `Params`.
The adapter runs the node controller the coordinator configures around it (see `control`),
so the node's controller, exosystem and edges keep working with it, with the Rust adapter's
arithmetic, bit for bit.
"""

import sys
import traceback

from . import protocol
from .control import NodeCoupling
from .errors import AgentError, ConfigError
from .params import Params
from .stage_loop import FAULTS, Session, serve


def _channels(base, q):
    """`[base]` for q = 1, else `base1 .. baseq` (Rust `element::channel_names`)."""
    return [base] if q == 1 else ["%s%d" % (base, c) for c in range(1, q + 1)]


def _attr(obj, name):
    """A model's declaration: an attribute, a property, or a method without arguments."""
    value = getattr(obj, name)
    return value() if callable(value) else value


class Plant:
    """A node plant, paper eq. (System): `x' = f(t, x, u, d)`, `y = h(x)`, with scalar input
    u, disturbance d and output y.

    Declare (as class attributes, or properties when they depend on the parameters):

    - `state_names`: names of the state components (columns `node<i>.<name>`), distinct from
      the controller's (`xi1`..., `k`, `k_1`...);
    - `initial_state`: the state used when the topology gives no `x0` (as many values);
    - `sigma`: the shortage of passivity of eq. (Dissipation), if known. It is sent in the
      hello, as the Rust SDK's `Plant::sigma()`: a topology `sigma` that states another value
      is refused (Theorem 1's adaptive gains need none, static coupling needs
      `gain * lambda2 > sigma`).

    Override `__init__(self, params)` to read the topology's `params` table (a `Params`:
    `params.f64_or("a", 0.7)`, `positive_or`, `vec_or`, `string_or`, `string`,
    `bool_or`, `get`; keys not read are refused after it returns). The methods
    must be pure functions of their arguments, so that a run is reproducible.
    """

    state_names = ()
    initial_state = ()
    sigma = None
    # The output dimension q: with q > 1, override `output_q` and `derivative_q`
    # (and the topology gives `outputs = q`); with q = 1 only `output`/`derivative` are called.
    outputs = 1

    def __init__(self, params):
        pass

    def output_q(self, x):
        """`y = h(x)` as a list of q values (q = 1: `[output(x)]`)."""
        return [self.output(x)]

    def derivative_q(self, t, x, u, d):
        """`f(t, x, u, d)` with u, d lists of q values (q = 1: `derivative(t, x, u[0], d[0])`)."""
        return self.derivative(t, x, u[0], d[0])

    def output(self, x):
        """`y = h(x)`, from the plant state only (no direct feedthrough)."""
        raise NotImplementedError("%s.output(x)" % type(self).__name__)

    def derivative(self, t, x, u, d):
        """`f(t, x, u, d)`, as many values as `x`. u is the node controller's output minus the
        edges' `sum_g b_ig v_g`; d is the exosystem's output, 0 without one."""
        raise NotImplementedError("%s.derivative(t, x, u, d)" % type(self).__name__)


class Edge:
    """An edge element, driven by `varrho_g = b_ig y_i + b_jg y_j` (eq. (CouplingAtEdge)) and
    publishing `v_g`.

    Declare `state_names` (columns `edge<g>.<name>`; may be empty), `initial_state` and
    `feedthrough`: whether `output` reads `varrho` within the same stage. Without feedthrough,
    `output` is called with `varrho = nan`, so a model that reads it anyway is caught at once
    (a non-finite output stops the run, naming it)."""

    state_names = ()
    initial_state = ()
    feedthrough = False

    def __init__(self, params):
        pass

    def output(self, x, varrho):
        """`v_g` from the edge state and, with feedthrough, the same stage's varrho."""
        raise NotImplementedError("%s.output(x, varrho)" % type(self).__name__)

    def derivative(self, t, x, varrho):
        """The state derivative, from varrho of the same stage."""
        raise NotImplementedError("%s.derivative(t, x, varrho)" % type(self).__name__)


class PlantAdapter:
    """A `Plant` with the node controller and wiring of its node: the element a custom plant
    agent runs (`cosync::sdk::PlantElement`). Usable without a coordinator, for unit tests
    of a model."""

    def __init__(self, plant, wiring):
        self.plant = plant
        self.plant_names = [str(n) for n in _attr(plant, "state_names")]
        own = [float(v) for v in _attr(plant, "initial_state")]
        if len(own) != len(self.plant_names):
            raise ConfigError(
                "the plant names %d states but its initial state has %d values" % (len(self.plant_names), len(own))
            )
        self.plant_x0 = own
        self.n = len(self.plant_names)
        self.q = int(_attr(plant, "outputs"))
        self.coupling = NodeCoupling(wiring)

    def sigma(self):
        """The plant's own σ, sent in the hello (the coordinator refuses a topology `sigma`
        that contradicts it, as for the Rust SDK's `Plant::sigma()`); `None` when unknown."""
        value = _attr(self.plant, "sigma")
        return None if value is None else float(value)

    def ports(self):
        """Input ports: `[d]`, neighbours, incident edge elements."""
        return self.coupling.ports

    def initial_state(self):
        """The full initial state `[plant, controller]` from the plant's own."""
        return self.plant_x0 + self.coupling.control_x0

    def state_names(self):
        return self.plant_names + self.coupling.state_names

    def output_names(self):
        return _channels("y", self.q)

    def signal_names(self):
        if self.q == 1:
            return list(self.coupling.signal_names)
        names = _channels("u", self.q)
        if self.coupling.control is not None:
            names += _channels("rho", self.q)
        return names

    def feedthrough(self):
        return [False] * self.ports()

    def outputs(self, t, x, inputs):
        if self.q > 1:
            return [float(v) for v in self.plant.output_q(x[: self.n])]
        return [self.plant.output(x[: self.n])]

    def derivative(self, t, x, inputs):
        """(dx, signals): the plant's and the controller's derivative, `[u]` or `[u, rho]`
        (q > 1: `u1..uq`, `rho1..rhoq`)."""
        n = self.n
        xp = x[:n]
        if self.q > 1:
            y = [float(v) for v in self.plant.output_q(xp)]
            u, d, rho, dxc = self.coupling.evaluate_q(y, inputs, x[n:])
            dxp = list(self.plant.derivative_q(t, xp, u, d))
            if len(dxp) != n:
                raise AgentError(
                    "%s.derivative_q returned %d values for %d states" % (type(self.plant).__name__, len(dxp), n)
                )
            return dxp + dxc, (u if self.coupling.control is None else u + rho)
        y = self.plant.output(xp)
        u, d, rho, dxc = self.coupling.evaluate(y, inputs, x[n:])
        dxp = list(self.plant.derivative(t, xp, u, d))
        if len(dxp) != n:
            raise AgentError("%s.derivative returned %d values for %d states" % (type(self.plant).__name__, len(dxp), n))
        return dxp + dxc, ([u] if rho is None else [u, rho])


class EdgeAdapter:
    """An `Edge` with its incidence entries `b = (b_ig, b_jg)`: the element a custom edge
    agent runs (`cosync::sdk::EdgeElement`)."""

    def __init__(self, edge, b):
        self.edge = edge
        self.names = [str(n) for n in _attr(edge, "state_names")]
        self.own_x0 = [float(v) for v in _attr(edge, "initial_state")]
        if len(self.own_x0) != len(self.names):
            raise ConfigError(
                "the edge names %d states but its initial state has %d values" % (len(self.names), len(self.own_x0))
            )
        self.has_feedthrough = bool(_attr(edge, "feedthrough"))
        self.b = (float(b[0]), float(b[1]))

    def varrho(self, inputs):
        """`b_ig y_i + b_jg y_j` (`cosync_core::element::varrho`)."""
        return self.b[0] * inputs[0] + self.b[1] * inputs[1]

    def initial_state(self):
        return list(self.own_x0)

    def state_names(self):
        return list(self.names)

    def output_names(self):
        return ["v"]

    def signal_names(self):
        return ["varrho"]

    def feedthrough(self):
        return [self.has_feedthrough] * 2

    def outputs(self, t, x, inputs):
        varrho = self.varrho(inputs) if self.has_feedthrough else float("nan")
        return [self.edge.output(x, varrho)]

    def derivative(self, t, x, inputs):
        varrho = self.varrho(inputs)
        dx = list(self.edge.derivative(t, x, varrho))
        if len(dx) != len(self.names):
            raise AgentError("%s.derivative returned %d values for %d states" % (type(self.edge).__name__, len(dx), len(self.names)))
        return dx, [varrho]


def _custom_element(config, kind):
    p = config["participant"]
    if p["kind"] != kind:
        raise ConfigError(
            "this executable runs %s participants; the configuration is for %s %s"
            % (kind, "a" if p["kind"] == "plant" else "an", p["kind"])
        )
    element = p["element"]
    if not isinstance(element, dict) or element.get("element") != "custom":
        raise ConfigError("the configuration is for a built-in model, not a custom agent")
    return element


def _build(factory, params):
    p = Params(params)
    model = factory(p)
    p.finish()
    return model


def _x0_field(config):
    """The topology field of a custom participant's x0 (`node[2].plant.x0`,
    `edge[3].custom.x0`) and what it is, from the participant's name."""
    p = config["participant"]
    name, kind = p["name"], p["kind"]
    for prefix, field, whose in (("node", "node[%s].plant.x0", "plant"), ("edge", "edge[%s].custom.x0", "edge")):
        digits = name[len(prefix) :]
        if name.startswith(prefix) and digits.isdigit() and kind == whose:
            return field % digits, whose
    return "x0", "edge" if kind == "edge" else "plant"


def _initial_state(config, names, extra, own):
    """The configuration's initial state, else the model's. `names` are the model's own
    states; `extra` states (a node controller's, which cosync appends) follow them. A wrong
    length is reported against the topology field the user wrote, counting the model's own
    states only (the Rust SDK's message)."""
    given = config["participant"]["x0"]
    if not given:
        return own
    written = max(len(given) - extra, 0)
    if len(given) < extra or written != len(names):
        n = len(names)
        field, whose = _x0_field(config)
        loc = config["participant"]["element"].get("location") or {}
        where = "%s:%s:%s: " % (loc["file"], loc.get("line"), loc.get("column")) if loc.get("file") else ""
        raise ConfigError(
            "%s%s: expected %d number%s (the state%s %s of this %s), found %d"
            % (where, field, n, "" if n == 1 else "s", "" if n == 1 else "s", ", ".join("`%s`" % s for s in names), whose, written)
        )
    return [float(v) for v in given]


def plant_element(config, factory):
    """The custom plant of `config`, built with `factory(params)`: (config with the full
    initial state filled in, element)."""
    custom = _custom_element(config, "plant")
    wiring = custom.get("node")
    if wiring is None:
        raise ConfigError("the configuration carries no node wiring (is the coordinator older than this agent?)")
    if custom.get("feedthrough"):
        raise ConfigError(
            "the topology declares feedthrough = true, but a cosync_agent plant's output depends on its state only: remove `feedthrough` (or set it to false)"
        )
    adapter = PlantAdapter(_build(factory, custom.get("params")), wiring)
    if adapter.ports() != len(config["participant"]["inputs"]):
        raise ConfigError(
            "the wiring describes %d input ports but the configuration lists %d"
            % (adapter.ports(), len(config["participant"]["inputs"]))
        )
    extra = len(adapter.state_names()) - len(adapter.plant_names)
    return _with_x0(config, _initial_state(config, adapter.plant_names, extra, adapter.initial_state())), adapter


def edge_element(config, factory):
    """The custom edge element of `config`, built with `factory(params)`."""
    custom = _custom_element(config, "edge")
    wiring = custom.get("edge")
    if wiring is None:
        raise ConfigError("the configuration carries no edge wiring (is the coordinator older than this agent?)")
    adapter = EdgeAdapter(_build(factory, custom.get("params")), wiring["b"])
    declared = bool(custom.get("feedthrough"))
    if adapter.has_feedthrough != declared:
        raise ConfigError(
            "the topology declares feedthrough = %s, but this edge's output %s varrho within a stage: set `feedthrough = %s`"
            % (
                str(declared).lower(),
                "depends on" if adapter.has_feedthrough else "does not depend on",
                str(adapter.has_feedthrough).lower(),
            )
        )
    if len(config["participant"]["inputs"]) != 2:
        raise ConfigError("an edge element has 2 inputs, the configuration lists %d" % len(config["participant"]["inputs"]))
    return _with_x0(config, _initial_state(config, adapter.state_names(), 0, adapter.initial_state())), adapter


def _with_x0(config, x0):
    config = dict(config)
    config["participant"] = dict(config["participant"], x0=x0)
    return config


def serve_plant(config, factory, fault=None, session=None):
    """Builds the plant and runs the participant to the end (what `run_plant` does, without
    reading stdin for the configuration or exiting)."""
    config, element = plant_element(config, factory)
    serve(config, element, fault, session)


def serve_edge(config, factory, fault=None, session=None):
    """Builds the edge model and runs the participant to the end."""
    config, element = edge_element(config, factory)
    serve(config, element, fault, session)


def run_plant(factory, fault=None):
    """The whole main of a custom plant agent: reads the configuration from stdin, builds the
    plant with `factory(params)` (your `Plant` subclass; raise `ConfigError` or `ValueError`
    to refuse the parameters), runs the participant and exits: code 0 when the run ended
    normally, 1 when it failed, 2 when the configuration does not fit. Errors are printed on
    stderr as `<name>: error: <reason>`, where the coordinator shows them. `fault` (one of
    `FAULTS`) is for testing protocol checkers only."""
    sys.exit(_main(serve_plant, factory, fault))


def run_edge(factory, fault=None):
    """The whole main of a custom edge agent; see `run_plant`."""
    sys.exit(_main(serve_edge, factory, fault))


def _main(serve_kind, factory, fault):
    program = sys.argv[0] if sys.argv and sys.argv[0] else "agent"
    if fault is not None and fault not in FAULTS:
        print("%s: unknown fault %r (one of %s)" % (program, fault, ", ".join(FAULTS)), file=sys.stderr)
        return 2
    if fault == "crash":
        print("%s: crashing at start, as asked (--fault crash)" % program, file=sys.stderr)
        return 3
    if sys.stdin.isatty():
        print(
            "%s: a cosync agent: the coordinator starts it from a topology file; to try it alone, run `coordinator check-agent -- %s`"
            % (program, program),
            file=sys.stderr,
        )
        return 2
    try:
        config = protocol.read_config()
    except AgentError as e:
        print("%s: error: %s" % (program, e), file=sys.stderr)
        return 2
    if "in_process" in config:
        # `run --in-process` asks a custom plant's executable to integrate the whole network
        # itself; only the Rust SDK's executables can.
        print(
            "%s: error: a Python agent cannot serve `run --in-process` (only agents built on the Rust SDK can); run this topology without --in-process"
            % program,
            file=sys.stderr,
        )
        return 2
    name = config.get("participant", {}).get("name", program)
    session = Session()
    try:
        serve_kind(config, factory, fault, session)
        return 0
    except Exception as e:  # noqa: BLE001 - every failure is reported the same way
        if isinstance(e, AgentError):
            what, code = str(e), e.exit_code
        elif isinstance(e, ValueError) and session.barrier is None:
            # A model refusing its parameters (before the handshake).
            what, code = str(e), 2
        else:
            traceback.print_exc(file=sys.stderr)
            what, code = "%s: %s" % (type(e).__name__, e), 1
        print("%s: error: %s" % (name, what), file=sys.stderr)
        session.fail()
        return code
