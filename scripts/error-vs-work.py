#!/usr/bin/env python3
"""Error against work of the integration methods on fig2-left to t = 10 (docs/methods.md,
"Accuracy and work"): every method at a few step sizes or tolerances, in-process, each
against RK4 at h = 1e-4, written as a CSV and a log-log SVG.

    python3 scripts/error-vs-work.py [COORDINATOR] [OUT_DIR]

COORDINATOR defaults to target/release/coordinator, else target/debug/coordinator; OUT_DIR
to docs/figures/error-vs-work/. Python 3 standard library only, so the figure needs no
plotting package; the output has no timestamps and fixed-precision numbers, so a re-run with
the same coordinator gives the same bytes.

error = the largest absolute difference over every recorded column but `t` of the rows
every 0.1 against the reference's. work = stage evaluations of the whole network: stages x
attempted steps + 1 (the evaluation that records the last row), plus for an adaptive method
one row evaluation per row written from the continuous extension (a row strictly inside an
accepted step, not at its end). An adaptive method's last stage is counted in every attempt,
as the coordinator evaluates it (first-same-as-last is not reused)."""

import csv
import json
import math
import os
import subprocess
import sys
import tempfile

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
TOPOLOGY = "topologies/fig2-left.toml"
T_END = 10.0
ROW_DT = 0.1

STAGES = {"euler": 1, "heun": 2, "rk3": 3, "rk4": 4, "bs32": 4, "dopri5": 7}

# (label, method, extra --set options, settings). A fixed-step setting is h (0.1/h an
# integer, so the rows stay every 0.1); an adaptive one is rtol = atol.
SERIES = [
    ("euler", "euler", [], ["0.01", "0.005", "0.0025", "0.00125", "0.000625"]),
    ("heun", "heun", [], ["0.02", "0.01", "0.005", "0.0025", "0.00125"]),
    ("rk3", "rk3", [], ["0.05", "0.025", "0.01", "0.005", "0.0025"]),
    ("rk4", "rk4", [], ["0.05", "0.025", "0.01", "0.005", "0.0025"]),
    ("bs32", "bs32", [], ["1e-4", "1e-5", "1e-6", "1e-7", "1e-8"]),
    ("dopri5", "dopri5", [], ["1e-6", "1e-7", "1e-8", "1e-9", "1e-10"]),
    (
        "dopri5, dense_output=false",
        "dopri5",
        ["simulation.dense_output=false"],
        ["1e-6", "1e-7", "1e-8", "1e-9", "1e-10"],
    ),
]

# Okabe–Ito colours (distinguishable with colour-blindness) and one marker per series.
STYLE = {
    "euler": ("#E69F00", "circle", ""),
    "heun": ("#56B4E9", "square", ""),
    "rk3": ("#009E73", "triangle", ""),
    "rk4": ("#0072B2", "diamond", ""),
    "bs32": ("#CC79A7", "circle", ""),
    "dopri5": ("#D55E00", "square", ""),
    "dopri5, dense_output=false": ("#000000", "triangle", "5,3"),
}


class Failure(Exception):
    """A run that failed or an output that does not compare with the reference."""


def coordinator_path(argv):
    if len(argv) > 1:
        path = os.path.abspath(argv[1])
        if not os.access(path, os.X_OK) or os.path.isdir(path):
            raise Failure(f"{argv[1]}: not an executable coordinator")
        return path
    for kind in ("release", "debug"):
        path = os.path.join(ROOT, "target", kind, "coordinator")
        if os.path.exists(path):
            return path
    raise Failure("no coordinator in target/release or target/debug: build it or name it")


def run(coordinator, out, options):
    cmd = [coordinator, "run", TOPOLOGY, "--in-process", "-q", "--out", out] + options
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        raise Failure(f"{' '.join(cmd)}: exit {done.returncode}: {done.stderr.strip()}")


def read_rows(path):
    """The columns but `t` (the header may end with an empty name) and the rows as floats."""
    with open(path, newline="") as f:
        lines = list(csv.reader(f))
    header = lines[0]
    keep = [i for i, name in enumerate(header) if name != ""]
    if header[0] != "t":
        raise Failure(f"{path}: first column is {header[0]!r}, expected t")
    rows = [[float(line[i]) for i in keep] for line in lines[1:] if line]
    return [header[i] for i in keep], rows


def same_time(a, b):
    return abs(a - b) <= 1e-12 * max(1.0, abs(a), abs(b))


def max_error(reference, path):
    ref_header, ref_rows = reference
    header, rows = read_rows(path)
    if header != ref_header:
        raise Failure(f"{path}: columns differ from the reference's")
    if len(rows) != len(ref_rows):
        raise Failure(f"{path}: {len(rows)} rows, the reference has {len(ref_rows)}")
    error = 0.0
    for line, (row, ref) in enumerate(zip(rows, ref_rows), start=2):
        if not same_time(row[0], ref[0]):
            raise Failure(f"{path}:{line}: t = {row[0]!r}, the reference's is {ref[0]!r}")
        for value, expected in zip(row[1:], ref[1:]):
            error = max(error, abs(value - expected))
    return error, [row[0] for row in rows]


def read_attempts(path):
    with open(path, newline="") as f:
        return [(float(r["t"]), float(r["h"]), r["accepted"] == "1") for r in csv.DictReader(f)]


def row_evaluations(times, attempts):
    """Rows written from a step's continuous extension: strictly inside an accepted step."""
    steps = [(t, t + h) for t, h, accepted in attempts if accepted]
    count = 0
    for t in times:
        if any(same_time(end, t) for _, end in steps):
            continue
        if any(start < t < end for start, end in steps):
            count += 1
    return count


def measure(coordinator, tmp, reference):
    results = []
    for label, method, extra, settings in SERIES:
        for setting in settings:
            out = os.path.join(tmp, f"{len(results)}")
            options = ["--set", f"simulation.method={method}"]
            for option in extra:
                options += ["--set", option]
            if method in ("bs32", "dopri5"):
                options += ["--steps", "1000"]
                options += ["--set", f"simulation.rtol={setting}"]
                options += ["--set", f"simulation.atol={setting}"]
                name = f"tol={setting}"
            else:
                h = float(setting)
                steps = round(T_END / h)
                every = round(ROW_DT / h)
                if not same_time(steps * h, T_END) or not same_time(every * h, ROW_DT):
                    raise Failure(f"{label}: h = {setting} does not divide 0.1")
                options += ["--steps", str(steps), "--set", f"simulation.h={setting}"]
                options += ["--set", f"simulation.record_every={every}"]
                name = f"h={setting}"
            run(coordinator, out, options)
            error, times = max_error(reference, os.path.join(out, "trajectory.csv"))
            if method in ("bs32", "dopri5"):
                attempts = read_attempts(os.path.join(out, "steps.csv"))
                accepted = sum(1 for a in attempts if a[2])
                rejected = len(attempts) - accepted
                with open(os.path.join(out, "summary.json")) as f:
                    counts = json.load(f)["adaptive"]
                if (counts["accepted_steps"], counts["rejected_steps"]) != (accepted, rejected):
                    raise Failure(f"{label} {name}: steps.csv and summary.json disagree")
                work = STAGES[method] * len(attempts) + 1 + row_evaluations(times, attempts)
            else:
                accepted, rejected = steps, 0
                work = STAGES[method] * steps + 1
            results.append((label, name, work, error, accepted, rejected))
    return results


def write_csv(path, results):
    with open(path, "w", newline="") as f:
        out = csv.writer(f, lineterminator="\n")
        out.writerow(["method", "setting", "evaluations", "error", "accepted", "rejected"])
        for label, name, work, error, accepted, rejected in results:
            out.writerow([label, name, work, f"{error:.3e}", accepted, rejected])


SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def decade(k):
    return "10" + str(k).translate(SUPERSCRIPT)


def marker(shape, x, y, colour, hollow):
    fill = "white" if hollow else colour
    style = f'fill="{fill}" stroke="{colour}" stroke-width="1.5"'
    r = 4.0
    if shape == "circle":
        return f'<circle cx="{x:.2f}" cy="{y:.2f}" r="{r:.2f}" {style}/>'
    if shape == "square":
        return f'<rect x="{x - r:.2f}" y="{y - r:.2f}" width="{2 * r:.2f}" height="{2 * r:.2f}" {style}/>'
    if shape == "triangle":
        points = [(x, y - 1.2 * r), (x - 1.1 * r, y + 0.8 * r), (x + 1.1 * r, y + 0.8 * r)]
    else:
        points = [(x, y - 1.3 * r), (x - r, y), (x, y + 1.3 * r), (x + r, y)]
    text = " ".join(f"{px:.2f},{py:.2f}" for px, py in points)
    return f'<polygon points="{text}" {style}/>'


def write_svg(path, results):
    width, height = 700, 480
    left, right, top, bottom = 78, 520, 44, 420
    xs = [r[2] for r in results]
    ys = [r[3] for r in results]
    x0, x1 = math.floor(math.log10(min(xs))), math.ceil(math.log10(max(xs)))
    y0, y1 = math.floor(math.log10(min(ys))), math.ceil(math.log10(max(ys)))

    def px(v):
        return left + (math.log10(v) - x0) / (x1 - x0) * (right - left)

    def py(v):
        return bottom - (math.log10(v) - y0) / (y1 - y0) * (bottom - top)

    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
        f'viewBox="0 0 {width} {height}" font-family="DejaVu Sans, Helvetica, Arial, sans-serif">',
        f'<rect width="{width}" height="{height}" fill="white"/>',
        f'<text x="{(left + right) / 2:.2f}" y="24" font-size="16" text-anchor="middle">'
        "fig2-left to t = 10: error against work</text>",
    ]
    # Grid and ticks at decades, minor ticks at 2..9 of each decade.
    for k in range(x0, x1 + 1):
        x = px(10.0**k)
        out.append(f'<line x1="{x:.2f}" y1="{top}" x2="{x:.2f}" y2="{bottom}" stroke="#dddddd"/>')
        out.append(f'<line x1="{x:.2f}" y1="{bottom}" x2="{x:.2f}" y2="{bottom + 6}" stroke="black"/>')
        out.append(
            f'<text x="{x:.2f}" y="{bottom + 22}" font-size="13" text-anchor="middle">{decade(k)}</text>'
        )
        for m in range(2, 10) if k < x1 else []:
            x = px(m * 10.0**k)
            out.append(f'<line x1="{x:.2f}" y1="{bottom}" x2="{x:.2f}" y2="{bottom + 3}" stroke="black"/>')
    for k in range(y0, y1 + 1):
        y = py(10.0**k)
        out.append(f'<line x1="{left}" y1="{y:.2f}" x2="{right}" y2="{y:.2f}" stroke="#dddddd"/>')
        out.append(f'<line x1="{left - 6}" y1="{y:.2f}" x2="{left}" y2="{y:.2f}" stroke="black"/>')
        out.append(
            f'<text x="{left - 9}" y="{y + 4.5:.2f}" font-size="13" text-anchor="end">{decade(k)}</text>'
        )
    out.append(
        f'<rect x="{left}" y="{top}" width="{right - left}" height="{bottom - top}" '
        'fill="none" stroke="black"/>'
    )
    out.append(
        f'<text x="{(left + right) / 2:.2f}" y="{bottom + 44}" font-size="14" text-anchor="middle">'
        "stage evaluations</text>"
    )
    out.append(
        f'<text x="18" y="{(top + bottom) / 2:.2f}" font-size="14" text-anchor="middle" '
        f'transform="rotate(-90 18 {(top + bottom) / 2:.2f})">'
        "max error against RK4, h = 10⁻⁴</text>"
    )
    # One polyline and its markers per series, and the legend on the right.
    labels = [s[0] for s in SERIES]
    for i, label in enumerate(labels):
        colour, shape, dash = STYLE[label]
        points = [(px(r[2]), py(r[3])) for r in results if r[0] == label]
        dashes = f' stroke-dasharray="{dash}"' if dash else ""
        text = " ".join(f"{x:.2f},{y:.2f}" for x, y in points)
        out.append(f'<polyline points="{text}" fill="none" stroke="{colour}" stroke-width="1.8"{dashes}/>')
        out.extend(marker(shape, x, y, colour, bool(dash)) for x, y in points)
        ly = top + 14 + 24 * i
        lx = right + 14
        out.append(
            f'<line x1="{lx}" y1="{ly}" x2="{lx + 28}" y2="{ly}" stroke="{colour}" stroke-width="1.8"{dashes}/>'
        )
        out.append(marker(shape, lx + 14, ly, colour, bool(dash)))
        # A long label goes on two lines (after its comma) to stay inside the 700 px.
        lines = label.replace(", ", ",\n").split("\n")
        spans = "".join(
            f'<tspan x="{lx + 36}" dy="{0 if j == 0 else 15}">{line}</tspan>'
            for j, line in enumerate(lines)
        )
        out.append(f'<text x="{lx + 36}" y="{ly + 4.5}" font-size="12">{spans}</text>')
    out.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


def main(argv):
    coordinator = coordinator_path(argv)
    out_dir = argv[2] if len(argv) > 2 else os.path.join(ROOT, "docs", "figures", "error-vs-work")
    os.makedirs(out_dir, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="error-vs-work-") as tmp:
        ref = os.path.join(tmp, "ref")
        run(coordinator, ref, ["--steps", "100000", "--set", "simulation.h=0.0001",
                               "--set", "simulation.record_every=1000"])
        reference = read_rows(os.path.join(ref, "trajectory.csv"))
        results = measure(coordinator, tmp, reference)
    write_csv(os.path.join(out_dir, "error-vs-work.csv"), results)
    write_svg(os.path.join(out_dir, "error-vs-work.svg"), results)
    print(f"{'method':<28} {'setting':<11} {'evaluations':>11} {'error':>10} {'acc':>6} {'rej':>4}")
    for label, name, work, error, accepted, rejected in results:
        print(f"{label:<28} {name:<11} {work:>11} {error:>10.3e} {accepted:>6} {rejected:>4}")
    print(f"wrote {out_dir}/error-vs-work.csv and error-vs-work.svg")


if __name__ == "__main__":
    try:
        main(sys.argv)
    except (Failure, OSError, ValueError, KeyError) as e:
        print(f"error-vs-work: {e}", file=sys.stderr)
        sys.exit(2)
