#!/usr/bin/env python3
"""fitzhugh_nagumo.py misbehaving on purpose, for the tests and for seeing what `coordinator
check-agent` and `coordinator run` say: `faulty_agent.py --fault NAME` with NAME one of

- `crash`: exits with code 3 before reading its configuration;
- `raise`: its f raises ZeroDivisionError from the second step on;
- `hang`: its h never returns from the first stage;
- `dimension`: its f returns one value for its two states;
- `params`: refuses its parameters (ConfigError).

The protocol itself (handshake, barrier, tags) is the Rust participant loop's, so the faults
a Python agent can have are its model's."""

import sys
import time

import cosync
from fitzhugh_nagumo import FitzHughNagumo

FAULTS = ("crash", "raise", "hang", "dimension", "params")


class Faulty(FitzHughNagumo):
    fault = ""

    def __init__(self, params):
        super().__init__(params)
        if self.fault == "params":
            raise cosync.ConfigError("params: refused on purpose (--fault params)")

    def h(self, x):
        if self.fault == "hang":
            while True:
                time.sleep(3600)
        return super().h(x)

    def f(self, t, x, u, d):
        if self.fault == "raise" and t > 0.015:
            return 1.0 / 0.0
        if self.fault == "dimension":
            return super().f(t, x, u, d)[:1]
        return super().f(t, x, u, d)


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] != "--fault" or sys.argv[2] not in FAULTS:
        print("usage: faulty_agent.py --fault %s" % "|".join(FAULTS), file=sys.stderr)
        sys.exit(2)
    if sys.argv[2] == "crash":
        print("faulty_agent.py: crashing at start, as asked (--fault crash)", file=sys.stderr)
        sys.exit(3)
    Faulty.fault = sys.argv[2]
    cosync.serve_plant(Faulty)
