#!/usr/bin/env python3
"""The Van der Pol ring of `coordinator bench --graph ring --control static` as HELICS
federates: one federate process per node plus one broker, RK4 inside each federate with the
neighbours' outputs held over the step (zero-order hold), one exchange per step.

    helics_ring.py run --n 16 --steps 1000 [--core zmq] [--out DIR]   # prints one JSON line
    helics_ring.py fed --i I --n N --steps S --out DIR --core zmq      # one federate (internal)

`run` starts the broker and the N federates, waits for them, checks every federate's final
state against a monolithic zero-order-hold RK4 of the same scheme (same arithmetic, same
order: the result must be bit-identical) and prints steps/s, setup time, exchanges/s and CPU
per wall second as JSON. Used by scripts/bench-peers.sh.
"""
import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import time

H = 0.01
NU = 1.0
GAIN = 1.0
WEIGHT = 1.0


def x0_of(n, seed=1):
    rng = random.Random(seed)
    return [[rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0)] for _ in range(n)]


def neighbours(i, n):
    return [(i - 1) % n, (i + 1) % n] if n > 2 else [1 - i]


def output(x):
    # cosync's built-in Van der Pol: y = x2.
    return x[1]


def f(x, u):
    x1, x2 = x
    return (x2, -x1 + NU * (x2 - x2 * x2 * x2 / 3.0) + u)


def rk4_zoh(x, u, h=H):
    """One classic RK4 step of one node with its input u held over the step."""
    k1 = f(x, u)
    k2 = f((x[0] + h / 2 * k1[0], x[1] + h / 2 * k1[1]), u)
    k3 = f((x[0] + h / 2 * k2[0], x[1] + h / 2 * k2[1]), u)
    k4 = f((x[0] + h * k3[0], x[1] + h * k3[1]), u)
    return [x[j] + h / 6 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]) for j in range(2)]


def coupling(yi, ys):
    u = 0.0
    for yj in ys:
        u += GAIN * WEIGHT * (yj - yi)
    return u


def monolithic(n, steps):
    """The whole ring in one loop, zero-order hold: every node sees its neighbours' outputs
    of the step's start, exactly what one exchange per step gives."""
    x = x0_of(n)
    for _ in range(steps):
        y = [output(xi) for xi in x]
        x = [rk4_zoh(x[i], coupling(y[i], [y[j] for j in neighbours(i, n)])) for i in range(n)]
    return x


def federate(args):
    import helics as h

    i, n = args.i, args.n
    t_start = time.time()
    fi = h.helicsCreateFederateInfo()
    h.helicsFederateInfoSetCoreTypeFromString(fi, args.core)
    # A generous connection timeout: on a loaded 2-core machine 64 federates starting at once
    # take seconds to register.
    h.helicsFederateInfoSetCoreInitString(
        fi, f"--federates=1 --broker_address={args.broker}")
    h.helicsFederateInfoSetTimeProperty(fi, h.HELICS_PROPERTY_TIME_PERIOD, 1.0)
    h.helicsFederateInfoSetFlagOption(fi, h.HELICS_FLAG_UNINTERRUPTIBLE, True)
    h.helicsFederateInfoSetIntegerProperty(fi, h.HELICS_PROPERTY_INT_LOG_LEVEL, -1)
    fed = h.helicsCreateValueFederate(f"node{i}", fi)
    pub = h.helicsFederateRegisterGlobalTypePublication(fed, f"node{i}/y", "double", "")
    subs = [h.helicsFederateRegisterSubscription(fed, f"node{j}/y", "") for j in neighbours(i, n)]
    x = x0_of(n)[i]
    h.helicsFederateEnterInitializingMode(fed)
    h.helicsPublicationPublishDouble(pub, output(x))
    h.helicsFederateEnterExecutingMode(fed)
    t_exec = time.time()
    open(os.path.join(args.out, f"ready{i}"), "w").close()
    cpu0 = time.process_time()
    # Time is counted in steps (period 1): granted time k holds the outputs of step k.
    for k in range(args.steps):
        ys = [h.helicsInputGetDouble(s) for s in subs]
        x = rk4_zoh(x, coupling(output(x), ys))
        h.helicsPublicationPublishDouble(pub, output(x))
        h.helicsFederateRequestTime(fed, float(k + 1))
    t_end = time.time()
    cpu = time.process_time() - cpu0
    h.helicsFederateDisconnect(fed)
    h.helicsFederateFree(fed)
    with open(os.path.join(args.out, f"node{i}.json"), "w") as fh:
        json.dump({"x": [repr(v) for v in x], "t_start": t_start, "t_exec": t_exec,
                   "t_end": t_end, "cpu_s": cpu}, fh)


def proc_cpu_s(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except OSError:
        return 0.0


def run(args):
    out = args.out or tempfile.mkdtemp(prefix="helics-ring-")
    os.makedirs(out, exist_ok=True)
    port = 23400 + os.getpid() % 1000
    broker_addr = f"tcp://127.0.0.1:{port}"
    bindir = os.path.dirname(sys.executable)
    t0 = time.time()
    broker = subprocess.Popen(
        [os.path.join(bindir, "helics_broker"), f"--federates={args.n}", f"--coretype={args.core}",
         f"--local_interface=tcp://127.0.0.1", f"--port={port}", "--loglevel=error"],
        stdout=subprocess.DEVNULL, stderr=open(os.path.join(out, "broker.log"), "w"))
    feds = [subprocess.Popen(
        [sys.executable, __file__, "fed", "--i", str(i), "--n", str(args.n), "--steps",
         str(args.steps), "--out", out, "--core", args.core, "--broker", broker_addr],
        stdout=subprocess.DEVNULL, stderr=open(os.path.join(out, f"node{i}.log"), "w"))
        for i in range(args.n)]
    try:
        # The broker's CPU is counted over the stepping loop only: from the moment every
        # federate is executing (each leaves a ready file) to its end (a broker that exited is
        # a zombie until waited for, and its times are still readable).
        while sum(os.path.exists(os.path.join(out, f"ready{i}")) for i in range(args.n)) < args.n:
            bad = [i for i, p in enumerate(feds) if p.poll() not in (None, 0)]
            if bad:
                # The others would wait for them forever (the broker expects n federates).
                sys.exit(f"helics federates {bad} failed before executing; logs in {out}")
            time.sleep(0.005)
        broker_cpu0 = proc_cpu_s(broker.pid)
        codes = [p.wait(timeout=args.timeout) for p in feds]
        broker_cpu = proc_cpu_s(broker.pid) - broker_cpu0
        broker.wait(timeout=30)
    finally:
        # Nothing outlives the run, whatever happened to it.
        for p in feds + [broker]:
            if p.poll() is None:
                p.kill()
                p.wait()
    if any(codes):
        bad = [i for i, c in enumerate(codes) if c]
        sys.exit(f"helics federates {bad} failed; logs in {out}")
    res = [json.load(open(os.path.join(out, f"node{i}.json"))) for i in range(args.n)]
    exec_at = max(r["t_exec"] for r in res)
    loop_start = min(r["t_exec"] for r in res)
    loop_end = max(r["t_end"] for r in res)
    loop_s = loop_end - loop_start
    final = [[float(v) for v in r["x"]] for r in res]
    ref = monolithic(args.n, args.steps)
    diff = max(abs(a - b) for xi, ri in zip(final, ref) for a, b in zip(xi, ri))
    cpu = sum(r["cpu_s"] for r in res) + broker_cpu
    print(json.dumps({
        "peer": f"helics {__import__('helics').helicsGetVersion().split()[0]} ({args.core})",
        "n": args.n, "steps": args.steps, "setup_s": exec_at - t0,
        "steps_per_s": args.steps / loop_s, "exchanges_per_step": 1,
        "exchanges_per_s": args.steps / loop_s, "cpu_s_per_wall_s": cpu / loop_s,
        "max_abs_diff_vs_monolithic_zoh": diff, "identical": diff == 0.0}))


def main():
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--n", type=int, required=True)
    r.add_argument("--steps", type=int, default=1000)
    r.add_argument("--core", default="zmq")
    r.add_argument("--out")
    r.add_argument("--timeout", type=float, default=1800)
    fe = sub.add_parser("fed")
    for a in ("--i", "--n", "--steps"):
        fe.add_argument(a, type=int, required=True)
    fe.add_argument("--out", required=True)
    fe.add_argument("--core", default="zmq")
    fe.add_argument("--broker", required=True)
    args = p.parse_args()
    (run if args.cmd == "run" else federate)(args)


if __name__ == "__main__":
    main()
