#!/usr/bin/env python3
"""fitzhugh_nagumo.py with a deliberate protocol fault, for the tests and for seeing what
`coordinator check-agent` and `coordinator run` say: `faulty_agent.py --fault NAME` with NAME
one of cosync_agent.FAULTS (version, dimension, crash, hang, stale, feedthrough)."""

import sys

import cosync_agent
from fitzhugh_nagumo import FitzHughNagumo

if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] != "--fault":
        print("usage: faulty_agent.py --fault %s" % "|".join(cosync_agent.FAULTS), file=sys.stderr)
        sys.exit(2)
    cosync_agent.run_plant(FitzHughNagumo, fault=sys.argv[2])
