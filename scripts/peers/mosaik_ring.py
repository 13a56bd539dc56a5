#!/usr/bin/env python3
"""The Van der Pol ring of `coordinator bench --graph ring --control static` in mosaik 3: one
simulator process per node (started by mosaik's `cmd` starter, talking to the scenario over
TCP), RK4 inside each simulator with the neighbours' outputs held over the step (zero-order
hold), one exchange per step through mosaik's scheduler (time-shifted connections: step k
reads the outputs its neighbours gave at the end of step k − 1, i.e. y(k); `initial_data` is
y(0)).

    mosaik_ring.py run --n 16 --steps 1000 [--out DIR]   # prints one JSON line
    mosaik_ring.py sim ADDR                              # one simulator (mosaik starts it)

`run` checks every node's final state against the same monolithic zero-order-hold RK4 as
helics_ring.py (same arithmetic, same order: bit-identical) and prints steps/s, setup time,
exchanges/s and CPU per wall second as JSON. Used by scripts/bench-peers.sh.
"""
import argparse
import json
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from helics_ring import coupling, monolithic, neighbours, output, rk4_zoh, x0_of  # noqa: E402

META = {
    "api_version": "3.0",
    "type": "time-based",
    "models": {"Node": {"public": True, "params": ["i", "n", "out"], "attrs": ["y", "u_in"]}},
}


def quiet():
    """mosaik logs every simulator start at INFO (loguru): warnings and errors only."""
    from loguru import logger

    logger.remove()
    logger.add(sys.stderr, level="WARNING")


def simulator():
    import mosaik_api_v3

    quiet()

    class NodeSim(mosaik_api_v3.Simulator):
        """One ring node: state x, output y = x2; `u_in` holds the neighbours' outputs."""

        def __init__(self):
            super().__init__(META)
            self.cpu0 = None

        def init(self, sid, time_resolution, **params):
            return self.meta

        def create(self, num, model, i, n, out):
            self.i, self.n, self.out = i, n, out
            self.x = x0_of(n)[i]
            self.order = {f"Node-{j}.node{j}": k for k, j in enumerate(neighbours(i, n))}
            return [{"eid": f"node{i}", "type": model}]

        def step(self, time_, inputs, max_advance):
            if self.cpu0 is None:
                self.cpu0 = time.process_time()
                self.t_first = time.time()
            got = inputs[f"node{self.i}"]["u_in"]
            # The neighbours in helics_ring.py's order, so that the sum is the same sum.
            ys = [v for _, v in sorted(got.items(), key=lambda kv: self.order[kv[0]])]
            self.x = rk4_zoh(self.x, coupling(output(self.x), ys))
            return time_ + 1

        def get_data(self, outputs):
            return {f"node{self.i}": {"y": output(self.x)}}

        def finalize(self):
            with open(os.path.join(self.out, f"node{self.i}.json"), "w") as fh:
                json.dump({"x": [repr(v) for v in self.x], "t_first": self.t_first,
                           "t_end": time.time(), "cpu_s": time.process_time() - self.cpu0}, fh)

    mosaik_api_v3.start_simulation(NodeSim(), "cosync's Van der Pol ring node")


def run(args):
    import mosaik
    import mosaik_api_v3

    quiet()
    out = args.out or tempfile.mkdtemp(prefix="mosaik-ring-")
    os.makedirs(out, exist_ok=True)
    n = args.n
    t0 = time.time()
    me = os.path.abspath(__file__)
    config = {"Node": {"cmd": f"{sys.executable} {me} sim --log-level warning %(addr)s"}}
    world = mosaik.World(config, time_resolution=0.01, skip_greetings=True)
    nodes = []
    for i in range(n):
        sim = world.start("Node", sim_id=f"Node-{i}")
        nodes.append(sim.Node(i=i, n=n, out=out))
    x0 = x0_of(n)
    for i in range(n):
        for j in neighbours(i, n):
            world.connect(nodes[j], nodes[i], ("y", "u_in"), time_shifted=True,
                          initial_data={"y": output(x0[j])})
    setup_s = time.time() - t0
    cpu0 = time.process_time()
    world.run(until=args.steps, print_progress=False)
    scenario_cpu = time.process_time() - cpu0
    res = [json.load(open(os.path.join(out, f"node{i}.json"))) for i in range(n)]
    loop_s = max(r["t_end"] for r in res) - min(r["t_first"] for r in res)
    final = [[float(v) for v in r["x"]] for r in res]
    ref = monolithic(n, args.steps)
    diff = max(abs(a - b) for xi, ri in zip(final, ref) for a, b in zip(xi, ri))
    cpu = sum(r["cpu_s"] for r in res) + scenario_cpu
    print(json.dumps({
        "peer": f"mosaik {__import__('importlib.metadata').metadata.version('mosaik')} "
                f"(api {mosaik_api_v3.__version__})",
        "n": n, "steps": args.steps, "setup_s": setup_s,
        "steps_per_s": args.steps / loop_s, "exchanges_per_step": 1,
        "exchanges_per_s": args.steps / loop_s, "cpu_s_per_wall_s": cpu / loop_s,
        "max_abs_diff_vs_monolithic_zoh": diff, "identical": diff == 0.0}))


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "sim":
        # mosaik's starter: `sim ADDR`; mosaik_api_v3 parses argv itself.
        del sys.argv[1]
        simulator()
        return
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--n", type=int, required=True)
    r.add_argument("--steps", type=int, default=1000)
    r.add_argument("--out")
    run(p.parse_args())


if __name__ == "__main__":
    main()
