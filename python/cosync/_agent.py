"""`python -m cosync._agent KIND`: a built-in participant (plant, exosystem, edge or block) of a
multi-process run started from Python, running the Rust agent (`coordinator __agent KIND`)."""

import sys

from ._native import agent_main

if __name__ == "__main__":
    sys.exit(agent_main(sys.argv[1] if len(sys.argv) > 1 else ""))
