#!/usr/bin/env bash
# Reproduces every number and figure of REPRODUCTION.md.
#
#   scripts/reproduce.sh [OUT]        (OUT defaults to results/reproduce)
#   COORDINATOR=target/debug/coordinator scripts/reproduce.sh   (use an existing build)
#
# For each topologies/*.toml it runs the scenario in-process (bit-identical to the
# multi-process run, which tests/runs.rs and tests/paper.rs check) with the horizon below,
# draws its figures with `coordinator plot`, and copies the PNGs to docs/figures/<scenario>/.
# Numbers are in OUT/<scenario>/summary.json; V(t) in OUT/<scenario>/lyapunov.csv.
# Takes about a minute with a release build.
set -euo pipefail

cd "$(dirname "$0")/.."
out="${1:-results/reproduce}"
# COORDINATOR=path/to/coordinator uses that build instead of building a release one.
coordinator="${COORDINATOR:-}"
if [ -z "$coordinator" ]; then
    cargo build --release --quiet --bins
    coordinator=target/release/coordinator
fi

# Horizon in steps of h = 0.01 (every scenario file uses h = 0.01): t_end = steps · h.
steps_for() {
    case "$1" in
        fig2-left) echo 25000 ;;          # 250 s
        fig2-right) echo 40000 ;;         # 400 s
        fig3-left) echo 12000 ;;          # 120 s
        fig3-right) echo 25000 ;;         # 250 s
        cor1) echo 15000 ;;               # 150 s
        cor2) echo 25000 ;;               # 250 s
        baseline-* | remark1) echo 30000 ;; # 300 s
        chua-network) echo 30000 ;;       # 300 s
        lure-example) echo 15000 ;;       # 150 s
        *) echo "" ;;                     # the file's own t_end
    esac
}

for topo in topologies/*.toml; do
    name="$(basename "$topo" .toml)"
    dir="$out/$name"
    steps="$(steps_for "$name")"
    args=(run "$topo" --in-process --out "$dir")
    if [ -n "$steps" ]; then
        args+=(--steps "$steps")
    fi
    "$coordinator" "${args[@]}"
    "$coordinator" plot "$dir"
    mkdir -p "docs/figures/$name"
    rm -f "docs/figures/$name"/*.png
    cp "$dir"/plots/*.png "docs/figures/$name/"
done
echo "summaries in $out/*/summary.json, figures in docs/figures/"
