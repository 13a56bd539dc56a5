#!/usr/bin/env bash
# Compares two coordinator builds in ONE invocation, interleaved, so that the machine's noise
# hits both alike: before, after, before, after, … ROUNDS times each, every round one
# `coordinator bench … --repeats 1 --json`, then the median of each figure per case and the
# ratio after ÷ before. Used for BENCHMARKS.md's before/after tables.
#
#   scripts/bench-compare.sh BEFORE_BIN AFTER_BIN [ROUNDS] -- BENCH_ARGS…
#   scripts/bench-compare.sh /tmp/old/coordinator target/release/coordinator 5 -- \
#       --graph ring --control static --n 16,64,128 --steps 1000
set -euo pipefail
before=$1 after=$2
shift 2
rounds=5
if [[ $# -gt 0 && $1 != -- ]]; then rounds=$1; shift; fi
[[ ${1:-} == -- ]] && shift
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for i in $(seq 1 "$rounds"); do
  for label in before after; do
    bin=$before; [[ $label == after ]] && bin=$after
    "$bin" bench "$@" --repeats 1 --json "$out/$label-$i.json" > "$out/$label-$i.txt"
  done
done
python3 - "$out" "$rounds" <<'PY'
import json, statistics, sys, os
out, rounds = sys.argv[1], int(sys.argv[2])
keys = [("setup_s", "setup_s"), ("multi_steps_per_s", "multi/s"), ("stage_p50_us", "p50_us"),
        ("stage_over_floor", "stg/flr")]
runs = {lab: [json.load(open(os.path.join(out, f"{lab}-{i}.json"))) for i in range(1, rounds + 1)]
        for lab in ("before", "after")}
print(f"medians of {rounds} interleaved rounds; ratio = after / before")
print("| case | " + " | ".join(f"{n} before | {n} after | ratio" for _, n in keys) + " | same |")
print("|---|" + "---|---|---|" * len(keys) + "---|")
cases = [c["name"] for c in runs["before"][0]["cases"]]
for name in cases:
    cells, same = [], True
    for key, _ in keys:
        med = {}
        for lab in ("before", "after"):
            vals = []
            for doc in runs[lab]:
                for c in doc["cases"]:
                    if c["name"] == name:
                        same &= c["identical_to_in_process"]
                        if c.get(key) is not None:
                            vals.append(c[key])
            med[lab] = statistics.median(vals) if vals else float("nan")
        ratio = med["after"] / med["before"] if med["before"] else float("nan")
        cells.append(f"{med['before']:.4g} | {med['after']:.4g} | {ratio:.3f}")
    print(f"| {name} | " + " | ".join(cells) + f" | {'yes' if same else 'NO'} |")
PY
