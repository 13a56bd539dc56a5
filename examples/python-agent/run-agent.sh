#!/bin/sh
# Starts fitzhugh_nagumo.py (or, with `--fault NAME`, faulty_agent.py) with the Python named by
# $COSYNC_PYTHON (one where `pip install ./python` installed cosync, e.g. a
# venv's bin/python), else with `python3` from PATH. `exec`, so that the coordinator's child is
# the agent itself (its pid, its signals, its exit status). Works from any directory.
here=$(dirname "$0")
script=fitzhugh_nagumo.py
if [ "$1" = "--fault" ]; then
  script=faulty_agent.py
fi
if [ -z "$COSYNC_PYTHON" ] && ! python3 -c 'import cosync' 2>/dev/null; then
  # Without COSYNC_PYTHON, say what to set rather than let Python fail on the import.
  echo "$script: error: COSYNC_PYTHON is not set and python3 ($(command -v python3 || echo 'not on PATH')) cannot import cosync; set COSYNC_PYTHON to a Python where \`pip install ./python\` installed it, e.g. \`python3 -m venv target/venv-cosync && target/venv-cosync/bin/pip install ./python && export COSYNC_PYTHON=\$PWD/target/venv-cosync/bin/python\` (docs/sdk.md)" >&2
  exit 2
fi
exec "${COSYNC_PYTHON:-python3}" "$here/$script" "$@"
