#!/usr/bin/env bash
# cosync and its peers on the same Van der Pol ring, in ONE invocation (BENCHMARKS.md, peers):
# HELICS (from PyPI, into a venv) with one federate process per node plus a broker, and mosaik
# (PyPI) with one simulator process per node plus the scenario process, RK4 inside each
# federate/simulator, one exchange per step; then cosync's `coordinator bench` on the same ring
# (static coupling, h = 0.01, 4 exchanges per step: one per RK4 stage). HELICS's and mosaik's
# final states are checked against a monolithic zero-order-hold RK4 of the same scheme
# (scripts/peers/helics_ring.py, mosaik_ring.py), cosync's against its in-process reference
# (bench's `same`).
#
#   scripts/bench-peers.sh [N_LIST] [STEPS]        # defaults: "16 64" 1000
#   VENV=target/venv-peers HELICS_VERSION=3.6.1 MOSAIK_VERSION=3.3.3 PEERS="helics mosaik" \
#     COORDINATOR=target/release/coordinator scripts/bench-peers.sh
set -euo pipefail
cd "$(dirname "$0")/.."
ns=${1:-16 64}
steps=${2:-1000}
venv=${VENV:-target/venv-peers}
coordinator=${COORDINATOR:-target/release/coordinator}
version=${HELICS_VERSION:-3.6.1}
mosaik_version=${MOSAIK_VERSION:-3.3.3}
peers=${PEERS:-helics mosaik}
if [[ ! -x $venv/bin/python ]]; then
  python3 -m venv "$venv"
fi
if [[ " $peers " == *" helics "* ]] && ! "$venv/bin/python" -c "import helics" 2>/dev/null; then
  "$venv/bin/pip" install -q "helics==$version"
fi
if [[ " $peers " == *" mosaik "* ]] && ! "$venv/bin/python" -c "import mosaik" 2>/dev/null; then
  "$venv/bin/pip" install -q "mosaik==$mosaik_version"
fi
if [[ ! -x $coordinator ]]; then
  cargo build --release
fi
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
echo "$(date -u +%Y-%m-%dT%H:%MZ) $(git rev-parse --short HEAD) $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores, $(uname -sr)"
for n in $ns; do
  for peer in $peers; do
    "$venv/bin/python" "scripts/peers/${peer}_ring.py" run --n "$n" --steps "$steps" > "$out/$peer-$n.json"
  done
  "$coordinator" bench --graph ring --control static --n "$n" --steps "$steps" --repeats 1 \
    --no-floor --json "$out/cosync-$n.json" > "$out/cosync-$n.txt"
done
"$venv/bin/python" - "$out" "$ns" "$peers" <<'PY'
import json, os, sys
out, ns, peers = sys.argv[1], sys.argv[2].split(), sys.argv[3].split()
print("| peer | N | processes | setup_s | steps/s | exchanges/step | exchanges/s | cpu/s | final state check |")
print("|---|---|---|---|---|---|---|---|---|")
for n in ns:
    for peer in peers:
        h = json.load(open(os.path.join(out, f"{peer}-{n}.json")))
        print(f"| {h['peer']} | {n} | {int(n) + 1} | {h['setup_s']:.2f} | {h['steps_per_s']:.0f} | 1 | "
              f"{h['exchanges_per_s']:.0f} | {h['cpu_s_per_wall_s']:.2f} | "
              f"{'identical to monolithic ZOH RK4' if h['identical'] else 'DIFFERS by %g' % h['max_abs_diff_vs_monolithic_zoh']} |")
    c = json.load(open(os.path.join(out, f"cosync-{n}.json")))["cases"][0]
    print(f"| cosync | {n} | {c['participants'] + 1} | {c['setup_s']:.2f} | {c['multi_steps_per_s']:.0f} | 4 | "
          f"{4 * c['multi_steps_per_s']:.0f} | {c['cpu_s_per_wall_s']:.2f} | "
          f"{'identical to in-process' if c['identical_to_in_process'] else 'DIFFERS'} |")
PY
