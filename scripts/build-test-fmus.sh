#!/usr/bin/env bash
# Builds cosync's test FMUs from tests/fmus/ into target/fmus/ (or $1): the Van der Pol plant
# as FMI 2.0 and 3.0 Model Exchange (vdp2.fmu, vdp3.fmu) and as FMI 2.0 Co-Simulation
# (vdp2cs.fmu), the q = 2 Lur'e plant as FMI 2.0 and 3.0 Model Exchange (lure2.fmu,
# lure3.fmu; tests/fmus/lure2.c), Van der Pol with time events (timed2.fmu, timed3.fmu), with a relay (relay2.fmu,
# relay3.fmu), with a step-event relay (hyst2.fmu, hyst3.fmu; these six can get, set and serialise their FMU state), relay2's model without FMU state (relaynostate2.fmu) and with nominals (nominal2.fmu,
# nominal3.fmu), the models of FMUs as blocks (tests/fmus/blocks.c: source, gain, lag, sensor as
# FMI 2.0 and 3.0 Model Exchange and FMI 2.0 Co-Simulation, lag also FMI 3.0 Co-Simulation),
# plus the malformed FMUs of the bad-input tests (tests/fmus/package.py).
# Compiled with -O2 -ffp-contract=off (no fused multiply-add, no fast-math), so that the C
# derivative rounds exactly as the built-in plant's Rust does. Needs cc and python3.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${1:-$root/target/fmus}"
mkdir -p "$out/build"
cc="${CC:-cc}"
build() { # name, guid, flags... (source tests/fmus/$src.c, default vdp)
  local name="$1" guid="$2"
  shift 2
  "$cc" -std=c99 -O2 -ffp-contract=off -fno-fast-math -fPIC -shared -fvisibility=hidden \
    -Wall -Wextra -Werror -DGUID="\"$guid\"" "$@" -o "$out/build/$name.so" "$root/tests/fmus/${src:-vdp}.c" -lm
}
build vdp2 "{cosync-vdp2-0001}"
build vdp3 "{cosync-vdp3-0001}" -DFMI3
build vdp2cs "{cosync-vdp2cs-0001}" -DCS
# The q = 2 Lur'e plant of topologies/mimo-theorem1.toml, FMI 2.0 and 3.0 ME.
src=lure2 build lure2 "{cosync-lure2-0001}"
src=lure2 build lure3 "{cosync-lure3-0001}" -DFMI3
# Van der Pol with time events (a scheduled bias), FMI 2.0 and 3.0 ME.
build timed2 "{cosync-timed2-0001}" -DTIME_EVENTS
build timed3 "{cosync-timed3-0001}" -DFMI3 -DTIME_EVENTS
# Van der Pol with a relay (state events), FMI 2.0 and 3.0 ME.
build relay2 "{cosync-relay2-0001}" -DSTATE_EVENTS
build relay3 "{cosync-relay3-0001}" -DFMI3 -DSTATE_EVENTS
# Van der Pol with a hysteresis relay switched at step events, FMI 2.0 and 3.0 ME.
build hyst2 "{cosync-hyst2-0001}" -DSTEP_EVENTS
build hyst3 "{cosync-hyst3-0001}" -DFMI3 -DSTEP_EVENTS
# relay2 without FMU state get/set/serialise (a resume of its run is refused).
build relaynostate2 "{cosync-relaynostate2-0001}" -DSTATE_EVENTS -DNO_FMU_STATE
# timed2's model with nominals other than 1 (4, then 0.25 from the first time event).
build nominal2 "{cosync-nominal2-0001}" -DTIME_EVENTS -DNOMINALS
build nominal3 "{cosync-nominal3-0001}" -DFMI3 -DTIME_EVENTS -DNOMINALS
# A nominal of 0 (bad input).
build badnominal2 "{cosync-badnominal2-0001}" -DBAD_NOMINAL
# Hostile variants of vdp2 (tests/hostile.rs): a load that hangs, an instantiation that crashes.
build vdp2hang "{cosync-vdp2-0001}" -DHANG_ON_LOAD
build vdp2segv "{cosync-vdp2-0001}" -DSEGV_IN_INSTANTIATE
# FMUs as blocks (tests/fmus/blocks.c), one model per flag.
for model in source gain lag sensor; do
  flag="-D$(echo "$model" | tr a-z A-Z)"
  src=blocks build "${model}2" "{cosync-${model}2-0001}" "$flag"
  src=blocks build "${model}3" "{cosync-${model}3-0001}" "$flag" -DFMI3
  src=blocks build "${model}2cs" "{cosync-${model}2cs-0001}" "$flag" -DCS
done
src=blocks build lag3cs "{cosync-lag3cs-0001}" -DLAG -DFMI3 -DCS
python3 "$root/tests/fmus/package.py" "$out"
