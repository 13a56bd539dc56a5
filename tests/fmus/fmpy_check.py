"""FMPy's view of cosync's test FMUs (tests/fmu.rs and tests/fmu_events.rs, `needs_python_fmpy_…`).

Usage: fmpy_check.py FMU_DIR OUT_CSV [--events | --step-events].

Without --events: validates vdp2.fmu, vdp3.fmu, vdp2cs.fmu and the q = 2 Lur'e FMUs lure2.fmu
and lure3.fmu with fmpy.validation.validate_fmu (exit 1 listing the problems), then simulates
vdp2.fmu and vdp3.fmu as Model Exchange open-loop (u = d = 0) from their start values to t = 10
with FMPy's CVode at relative tolerance 1e-10, output every 0.01, and writes t,y2,y3 to OUT_CSV.

With --events: the same for the time-event FMUs timed2.fmu and timed3.fmu (Van der Pol with a
scheduled bias) and the state-event FMUs relay2.fmu and relay3.fmu (Van der Pol with a relay)
to t = 3.99, written as fmu,t,y rows (FMPy writes each event's time twice, before and after
it, so the runs' rows differ in number).

With --step-events: the same for hyst2.fmu and hyst3.fmu (Van der Pol with a hysteresis relay
switched at step events), output every 0.03: FMPy calls completedIntegratorStep at every
output point, which is where its step events happen, as cosync's happen at the end of its
steps of h = 0.03.
"""

import sys

import fmpy
from fmpy.validation import validate_fmu

fmus, out = sys.argv[1], sys.argv[2]
events = "--events" in sys.argv[3:]
step_events = "--step-events" in sys.argv[3:]
interval = 0.01
if events:
    checked = ["timed2.fmu", "timed3.fmu", "relay2.fmu", "relay3.fmu"]
    simulated, stop = checked, 3.99
elif step_events:
    checked = ["hyst2.fmu", "hyst3.fmu"]
    simulated, stop, interval = checked, 3.99, 0.03
    events = True
else:
    checked = ["vdp2.fmu", "vdp3.fmu", "vdp2cs.fmu", "lure2.fmu", "lure3.fmu"]
    simulated, stop = ["vdp2.fmu", "vdp3.fmu"], 10.0
bad = False
for name in checked:
    problems = validate_fmu(f"{fmus}/{name}")
    print(f"fmpy {fmpy.__version__}: {name}: {len(problems)} problem(s)")
    for p in problems:
        print(f"  {p}")
        bad = True
if bad:
    sys.exit(1)
runs = [
    fmpy.simulate_fmu(
        f"{fmus}/{name}",
        fmi_type="ModelExchange",
        stop_time=stop,
        output_interval=interval,
        solver="CVode",
        relative_tolerance=1e-10,
        output=["y"],
    )
    for name in simulated
]
with open(out, "w") as f:
    if events:
        f.write("fmu,t,y\n")
        for name, run in zip(simulated, runs):
            for row in run:
                f.write(f"{name},{float(row['time'])!r},{float(row['y'])!r}\n")
    else:
        f.write("t,y2,y3\n")
        for a, b in zip(*runs):
            f.write(f"{float(a['time'])!r},{float(a['y'])!r},{float(b['y'])!r}\n")
