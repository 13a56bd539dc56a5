#!/usr/bin/env python3
"""The 4-node FitzHugh–Nagumo network with Python plants (examples/python-agent) against the
same network with the Rust SDK plant (examples/custom-plant), in one invocation: each run
alternately, multi-process and in-process, with the steps per second of each run's
summary.json, and a check that both give the same trajectory bytes (BENCHMARKS.md).

    cargo build --release -p custom-plant
    target/venv-cosync/bin/python scripts/bench-python-plants.py [--repeat 3] [--steps 10000]

Needs the `cosync` package in this Python (pip install ./python); `custom-plant` is taken
from target/release (COSYNC_BIN_DIR)."""

import argparse
import datetime
import os
import statistics
import sys
import tempfile

import cosync

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--steps", type=int, default=10000)
    args = ap.parse_args()
    os.environ.setdefault("COSYNC_BIN_DIR", os.path.join(ROOT, "target", "release"))
    os.environ["COSYNC_PYTHON"] = sys.executable
    nets = {
        "rust": os.path.join(ROOT, "examples", "custom-plant", "topology.toml"),
        "python": os.path.join(ROOT, "examples", "python-agent", "topology.toml"),
    }
    rates = {(n, m): [] for n in nets for m in ("multi-process", "in-process")}
    # The machine's state, for BENCHMARKS.md: rates on a shared machine move with its load.
    print("%s, nproc %d, load average %s, cosync %s from %s" % (
        datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        os.cpu_count(), " ".join("%.2f" % x for x in os.getloadavg()),
        cosync.__version__, os.path.dirname(cosync.__file__)))
    with tempfile.TemporaryDirectory() as d:
        for k in range(args.repeat):
            for mode in ("multi-process", "in-process"):
                files = {}
                for name, path in nets.items():
                    out = os.path.join(d, "%s-%s-%d" % (name, mode, k))
                    r = cosync.run(path, in_process=mode == "in-process", out=out, steps=args.steps)
                    rates[(name, mode)].append(r.summary["steps_per_s"])
                    with open(os.path.join(out, "trajectory.csv"), "rb") as f:
                        files[name] = f.read()
                assert files["rust"] == files["python"], "the Python and Rust networks differ (%s)" % mode
    print("steps = %d, %d runs each, trajectories byte-identical in both modes; load average after: %s" % (
        args.steps, args.repeat, " ".join("%.2f" % x for x in os.getloadavg())))
    for mode in ("multi-process", "in-process"):
        rs = statistics.median(rates[("rust", mode)])
        py = statistics.median(rates[("python", mode)])
        print("%-14s Rust SDK plant %8.0f steps/s   Python plant %8.0f steps/s   ratio %.2f   (runs: %s | %s)" % (
            mode, rs, py, py / rs,
            ", ".join("%.0f" % x for x in rates[("rust", mode)]),
            ", ".join("%.0f" % x for x in rates[("python", mode)])))


if __name__ == "__main__":
    main()
