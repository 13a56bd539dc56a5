#!/bin/sh
# Starts fitzhugh_nagumo.py (or, with `--fault NAME`, faulty_agent.py) with the Python named by
# $COSYNC_PYTHON (one where `pip install ./python` installed cosync_agent and iceoryx2, e.g. a
# venv's bin/python), else with `python3` from PATH. `exec`, so that the coordinator's child is
# the agent itself (its pid, its signals, its exit status). Works from any directory.
here=$(dirname "$0")
script=fitzhugh_nagumo.py
if [ "$1" = "--fault" ]; then
  script=faulty_agent.py
fi
exec "${COSYNC_PYTHON:-python3}" "$here/$script" "$@"
