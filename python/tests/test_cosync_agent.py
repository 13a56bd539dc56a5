"""Unit tests of cosync_agent without a coordinator: the wire layout (docs/protocol.md §3-§5),
`Params`, the adapters' arithmetic and the configuration checks, each against the value the
Rust SDK gives for the same input (shared/sdk/src/sdk.rs tests and rustdoc example).

Run: python -m unittest discover -s python/tests (tests/agents.rs does, with $COSYNC_PYTHON).
"""

import ctypes
import json
import math
import os
import subprocess
import sys
import tempfile
import unittest

import cosync_agent
from cosync_agent import barrier, protocol, transport
from cosync_agent.method import Method, Workspace

#: Every method's `method` object of the start line, as the Rust wire writes it (the insta
#: snapshot shared/runtime/tests/wire.rs pins).
METHODS_SNAPSHOT = os.path.join(
    os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "runtime", "tests", "snapshots", "wire__methods.snap"
)


def wire_methods():
    with open(METHODS_SNAPSHOT) as f:
        body = f.read().split("---\n", 2)[2]
    return {m["name"]: m for m in (json.loads(line) for line in body.splitlines() if line.strip())}


class WireLayout(unittest.TestCase):
    def test_barrier_offsets_are_the_protocol_tables(self):
        self.assertEqual(barrier.MAGIC, 0x636F73796E630001)
        expected = {
            "OFF_MAGIC": 0, "OFF_SECRET": 8, "OFF_PARTICIPANTS": 24, "OFF_STOP": 28,
            "OFF_FAILED": 32, "OFF_CMD_OP": 36, "OFF_CMD_SEQ": 40, "OFF_CMD_STEP": 48,
            "OFF_CMD_STAGE": 56, "OFF_CMD_ROUND": 60, "OFF_REMAINING": 64, "OFF_GROUPS": 128,
            "GROUP_STRIDE": 64, "MAX_GROUPS": 16, "OFF_SLOTS": 1152, "SLOT_STRIDE": 64,
        }
        for name, value in expected.items():
            self.assertEqual(getattr(barrier, name), value, name)
        # The header ends where the last group's cache line ends.
        self.assertEqual(barrier.OFF_GROUPS + barrier.GROUP_STRIDE * barrier.MAX_GROUPS, barrier.OFF_SLOTS)

    def test_futex_wake_op_word(self):
        self.assertEqual(barrier.DECREMENT_AND_WAKE_AT_ONE, 0x10FFF001)

    def test_stage_header_is_24_bytes_without_padding(self):
        h = transport.StageHeader
        self.assertEqual(ctypes.sizeof(h), 24)
        self.assertEqual([h.run.offset, h.step.offset, h.stage.offset, h.source.offset], [0, 8, 16, 20])
        self.assertEqual(h.type_name(), "cosync_StageHeader_v1")

    def test_command_sequence(self):
        # setup 1, prime 2, then rounds; F = 2 rounds per stage.
        # With 4 stages (rk4): setup 1, prime 2, then rounds; F = 2 rounds per stage.
        self.assertEqual(protocol.round_seq(0, 1, 1, 2, 4), 3)
        self.assertEqual(protocol.round_seq(0, 1, 2, 2, 4), 4)
        self.assertEqual(protocol.round_seq(0, 2, 1, 2, 4), 5)
        self.assertEqual(protocol.round_seq(1, 1, 1, 2, 4), 11)
        # Two stages (heun): step 1 starts after 2 stages of 2 rounds.
        self.assertEqual(protocol.round_seq(1, 1, 1, 2, 2), 7)
        # Exit follows the last round of the final step's single stage.
        for stages in (1, 2, 3, 4):
            for steps, rounds in [(0, 1), (10, 1), (7, 3)]:
                self.assertEqual(
                    protocol.exit_seq(steps, rounds, stages), protocol.round_seq(steps, 1, rounds, rounds, stages) + 1
                )
        rk4 = Method(wire_methods()["rk4"])
        self.assertEqual(rk4.stage_time(3, 2, 0.1), (3.0 + 0.5) * 0.1)

    def test_rk4_workspace_is_classic_rk4(self):
        # x' = x from 1 with h = 0.1: one step is 1 + h + h^2/2 + h^3/6 + h^4/24.
        ws, h = Workspace([1.0], Method(wire_methods()["rk4"])), 0.1
        for s in range(1, 5):
            ws.k[s - 1] = [ws.stage_x[0]]
            ws.advance(s, h)
        self.assertAlmostEqual(ws.x[0], 1 + h + h * h / 2 + h ** 3 / 6 + h ** 4 / 24, places=15)
        self.assertEqual(ws.stage_x, ws.x)

    def test_every_method_multiplies_by_its_taylor_polynomial(self):
        # x' = x from 1: one step of an s-stage method of order p = s <= 4 is sum h^n / n!.
        h = 0.1
        methods = wire_methods()
        self.assertEqual(sorted(methods), ["euler", "heun", "rk3", "rk4"])
        for name, wire in methods.items():
            m = Method(wire)
            ws = Workspace([1.0], m)
            for s in range(1, m.stages + 1):
                ws.k[s - 1] = [ws.stage_x[0]]
                ws.advance(s, h)
            expected = sum(h ** n / math.factorial(n) for n in range(m.order + 1))
            self.assertAlmostEqual(ws.x[0], expected, places=15, msg=name)

    def test_a_method_that_is_not_a_tableau_is_refused(self):
        with self.assertRaises(cosync_agent.AgentError):
            Method({})
        bad = dict(wire_methods()["heun"], stages=3)
        with self.assertRaises(cosync_agent.AgentError):
            Method(bad)


class ParamsLookups(unittest.TestCase):
    def test_defaults_types_and_unknown_keys(self):
        p = cosync_agent.Params({"a": 2, "name": "x", "on": True, "v": [1, 2.5]})
        self.assertEqual(p.f64_or("a", 0.7), 2.0)
        self.assertIsInstance(p.f64_or("a", 0.7), float)
        self.assertEqual(p.f64_or("b", 0.8), 0.8)
        self.assertEqual(p.string_or("name", "y"), "x")
        self.assertEqual(p.string("name"), "x")
        self.assertEqual(p.bool_or("on", False), True)
        self.assertEqual(p.vec_or("v", []), [1.0, 2.5])
        p.finish()

    def test_messages_are_the_rust_sdks(self):
        p = cosync_agent.Params({"mu": 2.0})
        p.positive_or("nu", 1.0)
        with self.assertRaises(cosync_agent.ConfigError) as e:
            p.finish()
        self.assertEqual(str(e.exception), "params: unknown key `mu` (this model accepts: nu)")
        with self.assertRaises(cosync_agent.ConfigError) as e:
            cosync_agent.Params({"nu": -1}).positive_or("nu", 1.0)
        self.assertEqual(str(e.exception), "params.nu: expected a number > 0, found -1")
        for bad in [True, "1", None, float("inf")]:
            with self.assertRaises(cosync_agent.ConfigError):
                cosync_agent.Params({"a": bad}).f64_or("a", 0.0)
        with self.assertRaises(cosync_agent.ConfigError) as e:
            cosync_agent.Params({"s": 3}).string_or("s", "")
        self.assertEqual(str(e.exception), "params.s: expected a string, found a number (3)")
        with self.assertRaises(cosync_agent.ConfigError) as e:
            cosync_agent.Params({"name": "fhn"}).bool_or("name", False)
        self.assertEqual(str(e.exception), 'params.name: expected a boolean (true or false), found a string ("fhn")')
        with self.assertRaises(cosync_agent.ConfigError) as e:
            cosync_agent.Params({}).string("missing")
        self.assertEqual(str(e.exception), "params.missing: missing: expected a string")
        with self.assertRaises(cosync_agent.ConfigError):
            cosync_agent.Params([1]).finish()
        cosync_agent.Params(None).finish()


class Integrator(cosync_agent.Plant):
    state_names = ["x1"]
    initial_state = [0.0]

    def output(self, x):
        return x[0]

    def derivative(self, t, x, u, d):
        return [u + d]


class Lag(cosync_agent.Edge):
    state_names = ["eta"]
    initial_state = [0.0]

    def __init__(self, params, ft=True):
        self.feedthrough = ft

    def output(self, x, varrho):
        return x[0] + varrho

    def derivative(self, t, x, varrho):
        return [-x[0] + varrho]


def wiring(control=None, disturbed=True, a=(), b=(), control_x0=()):
    return {"control": control, "disturbed": disturbed, "neighbor_weights": list(a), "edge_b": list(b), "control_x0": list(control_x0)}


class Adapters(unittest.TestCase):
    def test_plant_adapter_is_the_rustdoc_example(self):
        # A disturbed node with one incident edge element (b = 0.5) and no controller.
        node = cosync_agent.PlantAdapter(Integrator(None), wiring(b=[0.5]))
        self.assertEqual(node.state_names(), ["x1"])
        self.assertEqual(node.signal_names(), ["u"])
        self.assertEqual(node.feedthrough(), [False, False])
        # d = 2, v_1 = 4: u = -0.5 * 4 = -2 and x' = u + d = 0.
        dx, signals = node.derivative(0.0, [1.0], [2.0, 4.0])
        self.assertEqual((dx[0], signals[0]), (0.0, -2.0))

    def test_plant_adapter_runs_theorem_1(self):
        im = {"m": 1, "s": [0.0], "r": [1.0]}
        control = {"law": "theorem1", "mode": "full", "gamma": 2.0, "gain": 0.0, "internal_model": im}
        node = cosync_agent.PlantAdapter(Integrator(None), wiring(control, a=[0.5], control_x0=[0.0, 0.0]))
        self.assertEqual(node.state_names(), ["x1", "xi1", "k"])
        self.assertEqual(node.signal_names(), ["u", "rho"])
        # x = 1, xi = 0.25, k = 3; d = 0.5, y_2 = 2: rho = 0.5 (2 - 1) = 0.5,
        # u = -xi + k rho = 1.25, xi' = 0 - 1 * rho, k' = gamma rho^2.
        dx, signals = node.derivative(0.0, [1.0, 0.25, 3.0], [0.5, 2.0])
        self.assertEqual(dx, [1.25 + 0.5, -0.5, 2.0 * 0.5 * 0.5])
        self.assertEqual(signals, [1.25, 0.5])

    def test_edge_adapter_forms_varrho_and_hides_it_without_feedthrough(self):
        honest = cosync_agent.EdgeAdapter(Lag(None, True), (-0.5, 0.5))
        self.assertEqual(honest.outputs(0.0, [1.0], [2.0, 4.0]), [2.0])
        self.assertEqual(honest.derivative(0.0, [1.0], [2.0, 4.0]), ([0.0], [1.0]))
        liar = cosync_agent.EdgeAdapter(Lag(None, False), (-0.5, 0.5))
        self.assertTrue(math.isnan(liar.outputs(0.0, [1.0], [2.0, 4.0])[0]))
        self.assertEqual(liar.feedthrough(), [False, False])


def config(kind, element, inputs, x0=()):
    return {
        "protocol": 1,
        "run": {"id": "0000000000000001", "secret": "0" * 32, "location": {"root": "/tmp", "prefix": "x_"},
                "barrier": "/nonexistent", "coordinator_pid": 1, "wait_slice_s": 0.2},
        "index": 0,
        "participant": {"name": "node1", "kind": kind, "id": 1, "element": element, "x0": list(x0), "inputs": inputs},
        "h": 0.01, "steps": 10, "record_every": 1,
    }


def custom(params=None, feedthrough=False, node=None, edge=None):
    e = {"element": "custom", "command": "./agent", "args": [], "working_dir": None, "params": params or {},
         "feedthrough": feedthrough, "x0": None, "location": {}}
    if node is not None:
        e["node"] = node
    if edge is not None:
        e["edge"] = edge
    return e


class ConfigurationChecks(unittest.TestCase):
    def refused(self, f, *args):
        with self.assertRaises(cosync_agent.ConfigError) as e:
            f(*args)
        return str(e.exception)

    def test_plant_element(self):
        control = {"law": "theorem1", "mode": "adaptive", "gamma": 1.0, "gain": 0.0, "internal_model": None}
        w = wiring(control, a=[0.5], control_x0=[0.25])
        served, adapter = cosync_agent.plant_element(config("plant", custom(node=w), [1, 2]), Integrator)
        self.assertEqual(served["participant"]["x0"], [0.0, 0.25])
        self.assertEqual(adapter.state_names(), ["x1", "k"])
        pe = cosync_agent.plant_element
        self.assertIn("feedthrough = true", self.refused(pe, config("plant", custom(node=w, feedthrough=True), [1, 2]), Integrator))
        # x0 counts the plant's own states only (the controller's k is appended by cosync).
        self.assertEqual(self.refused(pe, config("plant", custom(node=w), [1, 2], x0=[1.0, 2.0, 0.25]), Integrator),
                         "node[1].plant.x0: expected 1 number (the state `x1` of this plant), found 2")
        located = custom(node=w)
        located["location"] = {"file": "t.toml", "line": 16, "column": 39}
        self.assertEqual(self.refused(pe, config("plant", located, [1, 2], x0=[0.25]), Integrator),
                         "t.toml:16:39: node[1].plant.x0: expected 1 number (the state `x1` of this plant), found 0")
        self.assertIn("2 input ports", self.refused(pe, config("plant", custom(node=w), [1]), Integrator))
        self.assertEqual(self.refused(pe, config("edge", custom(node=w), [1, 2]), Integrator),
                         "this executable runs plant participants; the configuration is for an edge")
        self.assertEqual(self.refused(pe, config("plant", custom(params={"mu": 1}, node=w), [1, 2]), Integrator),
                         "params: unknown key `mu` (this model accepts: none)")

    def test_edge_element(self):
        cfg = lambda ft: config("edge", custom(feedthrough=ft, edge={"b": [-0.5, 0.5]}), [0, 1])
        _, adapter = cosync_agent.edge_element(cfg(True), Lag)
        self.assertEqual(adapter.feedthrough(), [True, True])
        self.assertIn("set `feedthrough = true`", self.refused(cosync_agent.edge_element, cfg(False), Lag))


PLANT = """
import sys
import cosync_agent

class Integrator(cosync_agent.Plant):
    state_names = ["x1"]
    initial_state = [0.0]

    def __init__(self, params):
        self.gain = params.positive_or("gain", 1.0)

    def output(self, x):
        return x[0]

    def derivative(self, t, x, u, d):
        return [self.gain * (u + d)]

cosync_agent.run_plant(Integrator, fault=sys.argv[1] if len(sys.argv) > 1 else None)
"""


class EntryPoint(unittest.TestCase):
    """`run_plant` as a process: what a configuration that does not fit makes it say and exit
    with, before any barrier or iceoryx2 service is touched."""

    def run_agent(self, stdin, *args):
        with tempfile.TemporaryDirectory() as d:
            script = os.path.join(d, "plant.py")
            with open(script, "w") as f:
                f.write(PLANT)
            done = subprocess.run(
                [sys.executable, script] + list(args), input=stdin, capture_output=True, text=True, timeout=60
            )
        return done.returncode, done.stdout, done.stderr

    def test_refusals_exit_2_with_the_reason(self):
        w = wiring()
        cases = [
            (json.dumps({"protocol": 2}), "error: the coordinator speaks protocol 2, this agent 1"),
            ("not json", "error: the configuration is not valid JSON"),
            (json.dumps(config("edge", custom(edge={"b": [1, -1]}), [0, 1])),
             "node1: error: this executable runs plant participants; the configuration is for an edge"),
            (json.dumps(config("plant", custom(params={"gain": -2}, node=w), [0])),
             "node1: error: params.gain: expected a number > 0, found -2"),
            (json.dumps(config("plant", custom(params={"gian": 2}, node=w), [0])),
             "node1: error: params: unknown key `gian` (this model accepts: gain)"),
        ]
        for stdin, message in cases:
            code, stdout, stderr = self.run_agent(stdin + "\n")
            self.assertEqual(code, 2, stderr)
            self.assertIn(message, stderr)
            self.assertEqual(stdout, "", "nothing on the protocol channel")

    def test_crash_fault_and_unknown_fault(self):
        code, _, stderr = self.run_agent("", "crash")
        self.assertEqual(code, 3)
        self.assertIn("crashing at start", stderr)
        code, _, stderr = self.run_agent("", "nonsense")
        self.assertEqual(code, 2)
        self.assertIn("unknown fault 'nonsense'", stderr)


if __name__ == "__main__":
    unittest.main()
