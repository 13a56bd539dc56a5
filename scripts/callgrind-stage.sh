#!/usr/bin/env bash
# Instructions per stage of one participant and of the coordinator (load-independent, unlike
# wall time): a static N-node Van der Pol ring run for STEPS_A and STEPS_B steps under
# `valgrind --tool=callgrind`; the difference of the totals ÷ the difference of the stages is
# the cost of one stage (setup cancels). The participant is measured through a wrapper
# directory in COSYNC_BIN_DIR that starts the first plant-agent under callgrind and the rest
# as they are. BENCHMARKS.md §7.
#
#   cargo build --profile profiling     # release code with line tables, into target/profiling/
#   scripts/callgrind-stage.sh [BIN_DIR] [N] [STEPS_A] [STEPS_B]   # defaults target/profiling 16 200 1200
# (the release profile has no debug info, so callgrind_annotate could not map a release build's
# instructions to source lines; the totals are the same for both)
#   DATA_PLANE=pubsub scripts/callgrind-stage.sh                   # the other data plane
set -euo pipefail
bin=$(realpath "${1:-target/profiling}")
n=${2:-16} a=${3:-200} b=${4:-1200}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 - "$n" > "$work/ring.toml" <<'PY'
import sys
n = int(sys.argv[1])
edges = ",\n".join(f"  {{ from = {i}, to = {i % n + 1}, weight = 1.0 }}" for i in range(1, n + 1))
print(f'''name = "callgrind-ring-{n}"
[simulation]
h = 0.01
t_end = 10.0
record_every = 100000
seed = 1
stage_timeout_s = 600.0

[graph]
nodes = {n}
edges = [
{edges}
]

[node_defaults]
plant = {{ model = "van-der-pol", nu = 1.0, x0 = {{ uniform = [-3.0, 3.0] }} }}
controller = {{ mode = "static", gain = 1.0 }}''')
PY
mkdir -p "$work/wrap"
for agent in plant-agent exosystem-agent edge-agent; do
  cat > "$work/wrap/$agent" <<EOS
#!/usr/bin/env bash
if [[ "\${1:-}" != --build-id ]] && mkdir "\$CG_LOCK" 2>/dev/null; then
  exec valgrind --tool=callgrind --callgrind-out-file="\$CG_OUT" -q "$bin/$agent" "\$@"
fi
exec "$bin/$agent" "\$@"
EOS
  chmod +x "$work/wrap/$agent"
done
plane=(${DATA_PLANE:+--data-plane "$DATA_PLANE"})
total() { grep -m1 '^summary:' "$1" | awk '{print $2}'; }
for steps in "$a" "$b"; do
  CG_LOCK=$work/lock-$steps CG_OUT=$work/participant-$steps COSYNC_BIN_DIR=$work/wrap \
    "$bin/coordinator" run "$work/ring.toml" --steps "$steps" --out "$work/out-p-$steps" -q "${plane[@]}"
  valgrind --tool=callgrind --callgrind-out-file="$work/coordinator-$steps" -q \
    "$bin/coordinator" run "$work/ring.toml" --steps "$steps" --out "$work/out-c-$steps" -q "${plane[@]}"
done
stages=$(( (b - a) * 4 ))
for who in participant coordinator; do
  x=$(total "$work/$who-$a") y=$(total "$work/$who-$b")
  echo "$who: $(( (y - x) / stages )) instructions per stage ($x at $a steps, $y at $b steps, N = $n)"
done
if [[ -n ${KEEP:-} ]]; then mkdir -p "$KEEP" && cp "$work"/participant-* "$work"/coordinator-* "$KEEP"/; fi
