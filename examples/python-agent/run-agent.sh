#!/bin/sh
# Starts agent.py with the Python named by $COSYNC_PYTHON (one with PyPI `iceoryx2==0.10.0`
# installed, e.g. a venv's bin/python), else with `python3` from PATH. `exec`, so that the
# coordinator's child is the agent itself (its pid, its signals, its exit status).
here=$(dirname "$0")
exec "${COSYNC_PYTHON:-python3}" "$here/agent.py" "$@"
