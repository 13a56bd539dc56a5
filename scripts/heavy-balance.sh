#!/usr/bin/env bash
# CPU balance of a compute-heavy ring (BENCHMARKS.md §7): a ring of Lur'e plants with the
# state dimensions DIMS (one per node, comma-separated; the A matrix of `bench --control heavy`)
# run by BIN_DIR/coordinator for STEPS steps. FROM_S after the last participant started and
# WINDOW_S later it reads every
# participant's CPU time (/proc/<pid>/schedstat) and allowed CPUs, then prints each
# participant's CPU ms over the window, the CPU it ran on, and the sum per CPU — the balance
# the placement achieved (runner/src/cpu_placement.rs re-pins by measured cost after step 12).
# CPU time is what each participant computed, so the balance is readable under load too.
#
#   scripts/heavy-balance.sh [BIN_DIR] [DIMS] [STEPS] [FROM_S] [WINDOW_S]
#   scripts/heavy-balance.sh target/release 300,300,300,300,300,300,300,300 3000
#   scripts/heavy-balance.sh target/release 300,100,300,100,300,100,300,100 3000
set -euo pipefail
bin=$(realpath "${1:-target/release}")
dims=${2:-300,100,300,100,300,100,300,100}
steps=${3:-3000} from=${4:-1.5} window=${5:-2.0}
work=$(mktemp -d)
coord=
cleanup() { [[ -n $coord ]] && kill "$coord" 2>/dev/null; wait 2>/dev/null; rm -rf "$work"; }
trap cleanup EXIT
python3 - "$dims" "$steps" > "$work/heavy.toml" <<'PY'
import sys
dims = [int(d) for d in sys.argv[1].split(",")]
steps = int(sys.argv[2])
n = len(dims)
def plant(d):
    rows = []
    for r in range(d):
        row = []
        for c in range(d):
            if r == c: v = -0.01
            elif c == r + 1: v = 1.0
            elif r == c + 1: v = -1.0
            elif (r * 31 + c * 17) % 7 == 0: v = 0.01 if r < c else -0.01
            else: v = 0.0
            row.append(repr(v))
        rows.append("[" + ", ".join(row) + "]")
    e1 = ", ".join("1.0" if k == 0 else "0.0" for k in range(d))
    return (f'{{ model = "lure", a = [{", ".join(rows)}], b = [{e1}], c = [{e1}], '
            f'phi = {{ kind = "cubic", c3 = 0.3333333333333333, c1 = -1.0 }}, '
            f'x0 = {{ uniform = [-1.0, 1.0] }} }}')
print(f'name = "heavy-balance-{n}"\n[simulation]\nh = 0.01\nt_end = {steps * 0.01}\n'
      f'record_every = {steps}\nseed = 1\nstage_timeout_s = 60.0\n')
print(f"[graph]\nnodes = {n}\nedges = [")
for i in range(1, n + 1):
    print(f"  {{ from = {i}, to = {i % n + 1}, weight = 1.0 }},")
print(']\n\n[node_defaults]\ncontroller = { mode = "static", gain = 1.0 }\n')
for i, d in enumerate(dims, 1):
    print(f"[[node]]\nid = {i}\nplant = {plant(d)}\n")
PY
"$bin/coordinator" run "$work/heavy.toml" --steps "$steps" --out "$work/out" -q &
coord=$!
n=$(( $(tr -cd , <<< "$dims" | wc -c) + 1 ))
until (( $(ps -o pid= --ppid "$coord" | wc -l) >= n )); do
  kill -0 "$coord" 2>/dev/null || { echo "the run ended before its $n participants started" >&2; exit 1; }
  sleep 0.1
done
sleep "$from"
sample() {
  for pid in $(ps -o pid= --ppid "$coord"); do
    [[ -r /proc/$pid/schedstat ]] || continue
    printf '%s %s %s %s\n' "$pid" "$(awk '{print $1}' /proc/"$pid"/schedstat)" \
      "$(awk '/^Cpus_allowed_list/{print $2}' /proc/"$pid"/status)" \
      "$(tr '\0' ' ' < /proc/"$pid"/cmdline | awk '{print $1}' | xargs basename)"
  done
}
sample > "$work/a"
sleep "$window"
sample > "$work/b"
wait "$coord" && coord=
python3 - "$work/a" "$work/b" "$dims" <<'PY'
import sys
a = {l.split()[0]: l.split() for l in open(sys.argv[1])}
b = [l.split() for l in open(sys.argv[2])]
dims = sys.argv[3].split(",")
per_cpu = {}
print("participant  dim  cpu  cpu_ms")
for i, (pid, ns, cpus, exe) in enumerate(sorted(b, key=lambda r: int(r[0]))):
    ms = (int(ns) - int(a[pid][1])) / 1e6 if pid in a else float("nan")
    d = dims[i] if i < len(dims) else "?"
    print(f"{i + 1:>11}  {d:>3}  {cpus:>3}  {ms:8.1f}")
    per_cpu[cpus] = per_cpu.get(cpus, 0.0) + ms
loads = list(per_cpu.values())
print("per CPU:", ", ".join(f"{c}: {v:.1f} ms" for c, v in sorted(per_cpu.items())),
      f"| busiest ÷ mean = {max(loads) / (sum(loads) / len(loads)):.3f}")
PY
