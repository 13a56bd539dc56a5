"""cosync from Python: load, check, run and sweep co-simulations of networks of dynamical
systems, get the trajectory as NumPy arrays, and write node plants and edge elements in
Python that run on cosync's Rust participant loop.

    import cosync
    s = cosync.load("topologies/fig2-left.toml", set={"simulation.t_end": 20})
    print(cosync.check(s))
    r = cosync.run(s, in_process=True)
    r.t, r["node1.y"], r.summary["sync_error_final"]

Everything is the Rust code of the `coordinator` (the package is its crates compiled into
one extension module), so a run from Python writes and computes what `coordinator run`
does, bit for bit.
"""

from __future__ import annotations

import csv
import json
import os
import sys
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Union

from . import _native
from ._native import BUILD_ID, Error, InputError, Params, Scenario

__version__ = _native.__version__

__all__ = [
    "BUILD_ID",
    "CheckReport",
    "ConfigError",
    "Edge",
    "Error",
    "Hypothesis",
    "InputError",
    "Interrupted",
    "Params",
    "Plant",
    "RunResult",
    "Scenario",
    "SweepResult",
    "check",
    "load",
    "read_results",
    "run",
    "serve_edge",
    "serve_plant",
    "sweep",
]

# Built-in participants of a multi-process run start as this interpreter running
# `cosync._agent` (the coordinator would start itself; here this process is Python), unless
# COSYNC_BIN_DIR holds the separate agent executables of the same build.
_native.set_agent_launcher(sys.executable, ["-m", "cosync._agent"])


class ConfigError(ValueError):
    """Raise it (or any ValueError) from a model's constructor to refuse its `params`: the
    agent exits with code 2 and the message, as the Rust SDK's `ParamsError` does."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C stopped a run at a step boundary; `result` holds what it recorded (its summary
    says `interrupted`, and its results directory is complete up to that step)."""

    def __init__(self, result: "RunResult"):
        super().__init__("the run was interrupted at a step boundary")
        self.result = result


# --- scenarios -------------------------------------------------------------------------


def _toml_value(value: Any) -> str:
    """A Python value as the TOML text after `=` of a `--set`; a str is that text itself."""
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value) if isinstance(value, float) else str(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) if not isinstance(v, str) else json.dumps(v) for v in value) + "]"
    if hasattr(value, "item"):  # a NumPy scalar
        return _toml_value(value.item())
    raise InputError("set: cannot write %r as a TOML value" % (value,))


def _sets(set: Union[None, Mapping[str, Any], Iterable[str]]) -> List[str]:
    if set is None:
        return []
    if isinstance(set, Mapping):
        return ["%s=%s" % (k, _toml_value(v)) for k, v in set.items()]
    if isinstance(set, str):
        return [set]
    return [str(s) for s in set]


def _looks_like_toml(text: str) -> bool:
    return "\n" in text or ("=" in text and not os.path.exists(text))


def load(
    topology: Union[None, str, os.PathLike, Scenario] = None,
    set: Union[None, Mapping[str, Any], Iterable[str]] = None,
    seed: Optional[int] = None,
) -> Scenario:
    """A validated topology with overrides applied.

    `topology` is a file path, a topology's TOML text, a `Scenario` (to add overrides), or
    None for the paper's Fig. 2 left (what `coordinator run` runs without a file). `set`
    applies `--set` overrides, as `{"simulation.t_end": 20, "node[2].plant.nu": 1.5}` or
    `["simulation.t_end=20"]` (a str value is the text after `=`, as on the command line);
    `seed` is `--seed`. Raises `InputError` naming file, line and field on bad input.
    """
    sets = _sets(set)
    if isinstance(topology, Scenario):
        return topology.with_overrides(sets, seed)
    if topology is None:
        return _native.load_file(None, sets, seed)
    if isinstance(topology, str) and _looks_like_toml(topology):
        return _native.load_text(topology, "<toml>", sets, seed)
    return _native.load_file(os.fspath(topology), sets, seed)


def _scenario(topology: Union[None, str, os.PathLike, Scenario], set=None, seed=None) -> Scenario:
    if isinstance(topology, Scenario) and set is None and seed is None:
        return topology
    return load(topology, set=set, seed=seed)


# --- check -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Hypothesis:
    """One hypothesis of the covering result: `name` (e.g. `StrongCoupling`), `status`
    (`"holds"`, `"fails"` or `"unknown"`), and `why` when it does not hold."""

    name: str
    status: str
    why: Optional[str] = None

    @property
    def holds(self) -> bool:
        return self.status == "holds"


@dataclass(frozen=True)
class CheckReport:
    """What `check` found: the covering `result` of the paper (e.g. `Theorem 1 (full
    form)`), every `hypotheses` entry, `all_hold`, λ2, σ, and `text`, the report `coordinator
    check` prints (`str(report)`)."""

    result: str
    all_hold: bool
    hypotheses: List[Hypothesis]
    lambda2: float
    sigma: Optional[float]
    text: str

    def __str__(self) -> str:
        return self.text

    @property
    def failing(self) -> List[Hypothesis]:
        return [h for h in self.hypotheses if not h.holds]


def check(topology: Union[None, str, os.PathLike, Scenario] = None, set=None, seed=None) -> CheckReport:
    """Checks a topology against the paper's hypotheses without running it (`coordinator
    check`)."""
    d = _native.check(_scenario(topology, set, seed))
    return CheckReport(
        result=d["result"],
        all_hold=d["all_hold"],
        hypotheses=[Hypothesis(n, s, w) for n, s, w in d["hypotheses"]],
        lambda2=d["lambda2"],
        sigma=d["sigma"],
        text=d["text"],
    )


# --- results ---------------------------------------------------------------------------


@dataclass
class RunResult:
    """A run's results: `summary` (summary.json's keys and values), `status`, the trajectory
    as NumPy arrays (`t`, `steps`, `values` with one column per name of `columns[1:]`),
    `out` (the results directory, or None), and the `messages` (warnings, notes) the run
    printed. `result["node1.y"]` is one column; `to_pandas()` a DataFrame indexed by t."""

    summary: Dict[str, Any]
    columns: List[str]
    t: Any
    steps: Any
    values: Any
    out: Optional[str] = None
    messages: List[str] = field(default_factory=list)

    @property
    def status(self) -> str:
        return self.summary.get("status", "")

    def __getitem__(self, column: str):
        if column == "t":
            return self.t
        try:
            k = self.columns.index(column, 1)
        except ValueError:
            raise KeyError("%s: not a column (the columns are %s)" % (column, ", ".join(self.columns))) from None
        return self.values[:, k - 1]

    def names(self, pattern: str = "") -> List[str]:
        """The columns after `t` whose name contains `pattern` (`names(".y")`)."""
        return [c for c in self.columns[1:] if pattern in c]

    def to_pandas(self):
        """The trajectory as a pandas DataFrame (index `t`); needs pandas installed."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("RunResult.to_pandas() needs pandas: pip install pandas") from e
        df = pd.DataFrame(self.values, columns=self.columns[1:])
        df.index = pd.Index(self.t, name="t")
        return df


def _result(d: Dict[str, Any]) -> RunResult:
    return RunResult(
        summary=d["summary"],
        columns=list(d["columns"]),
        t=d["t"],
        steps=d["steps"],
        values=d["values"],
        out=d["out"],
        messages=list(d["messages"]),
    )


def run(
    topology: Union[None, str, os.PathLike, Scenario] = None,
    in_process: bool = False,
    out: Union[None, str, os.PathLike] = None,
    progress: Optional[Callable[[int, float, int], None]] = None,
    *,
    set=None,
    seed: Optional[int] = None,
    steps: Optional[int] = None,
    record_every: Optional[int] = None,
    stage_timeout: Optional[float] = None,
    checkpoint_every: Optional[int] = None,
    resume: Union[None, str, os.PathLike] = None,
    plot: bool = False,
) -> RunResult:
    """Runs a topology as `coordinator run` does and returns its `RunResult`.

    `in_process=True` integrates the whole network in this process (the reference; with
    Python or Rust custom plants, inside their agent's process), else one process per
    participant in lock step. `out` is the results directory (trajectory.csv,
    summary.json, logs/ as `coordinator run --out` writes them); None writes none. The
    trajectory is returned in memory either way. `progress(step, t, steps)` is called at
    every recorded row. Python's interpreter lock is released while the run goes. Ctrl-C
    stops the run at the next step boundary and raises `Interrupted` (its `result` holds what
    was recorded). A run that fails raises `Error` (exit code 1); bad input `InputError`.
    """
    scenario = _scenario(topology, set, seed)
    d = _native.run(
        scenario,
        in_process=in_process,
        out=None if out is None else os.fspath(out),
        progress=progress,
        steps=steps,
        record_every=record_every,
        stage_timeout=stage_timeout,
        checkpoint_every=checkpoint_every,
        resume=None if resume is None else os.fspath(resume),
        plot=plot,
    )
    result = _result(d)
    raised = d["raised"]
    if raised is not None:
        if isinstance(raised, KeyboardInterrupt):
            raise Interrupted(result) from raised
        raise raised
    if result.status == "failed":
        err = Error("%s (the run failed after %s steps)" % ((result.summary.get("error") or "the run failed"), result.summary.get("steps_completed")))
        err.exit_code = 1
        err.result = result
        raise err
    if result.status == "interrupted":
        raise Interrupted(result)
    return result


def _float(text: str) -> float:
    return float(text) if text != "" else float("nan")


def read_results(directory: Union[str, os.PathLike]) -> RunResult:
    """The results of an earlier run from its directory (trajectory.csv and summary.json,
    as `coordinator run --out DIR` or `run(out=DIR)` wrote them), as a `RunResult`."""
    import numpy as np

    directory = os.fspath(directory)
    with open(os.path.join(directory, "summary.json"), encoding="utf-8") as f:
        summary = json.load(f)
    path = os.path.join(directory, "trajectory.csv")
    with open(path, newline="", encoding="utf-8") as f:
        rows = csv.reader(f)
        columns = next(rows, None)
        if not columns or columns[0] != "t":
            raise InputError("%s: expected a header starting with t" % path)
        # Python's float() reads every shortest-form f64 of the file back exactly.
        data = [[_float(v) for v in row] for row in rows if row]
    table = np.array(data, dtype=float).reshape(len(data), len(columns))
    h = summary.get("h") or 0.0
    steps = np.rint(table[:, 0] / h).astype(np.uint64) if h else np.zeros(len(data), dtype=np.uint64)
    return RunResult(summary=summary, columns=columns, t=table[:, 0].copy(), steps=steps, values=table[:, 1:].copy(), out=directory)


@dataclass(frozen=True)
class SweepResult:
    """A sweep's `csv` (sweep.csv: one row per case, its parameters and metrics), its counts,
    and `table()`, sweep.csv's rows as dicts."""

    csv: str
    cases: int
    failed: int
    already_done: int

    def table(self) -> List[Dict[str, str]]:
        with open(self.csv, newline="", encoding="utf-8") as f:
            return list(csv.DictReader(f))

    def to_pandas(self):
        import pandas as pd

        return pd.read_csv(self.csv)


def sweep(
    topology: Union[str, os.PathLike],
    set: Union[Mapping[str, Any], Iterable[str]],
    out: Union[str, os.PathLike],
    *,
    seeds: Union[None, str, Sequence[int]] = None,
    jobs: int = 1,
    in_process: bool = False,
    steps: Optional[int] = None,
) -> SweepResult:
    """`coordinator sweep`: the cartesian product of the values of `set` (`{"key.path":
    [v1, v2]}` or `"KEY.PATH=A..B:N"` texts), each case a run into `out/<case>`, and
    `out/sweep.csv`. Cases run in this process (multi-process cases still start their
    participants), `jobs` at a time."""
    if isinstance(set, Mapping):
        texts = []
        for k, v in set.items():
            if isinstance(v, str):
                texts.append("%s=%s" % (k, v))
            else:
                texts.append("%s=%s" % (k, ",".join(_toml_value(x) for x in v)))
    else:
        texts = _sets(set)
    if seeds is not None and not isinstance(seeds, str):
        seeds = ",".join(str(int(s)) for s in seeds)
    csv_path, cases, failed, done = _native.sweep(
        os.fspath(topology), texts, os.fspath(out), seeds=seeds, jobs=jobs, in_process=in_process, steps=steps
    )
    return SweepResult(csv=csv_path, cases=cases, failed=failed, already_done=done)


# --- models ----------------------------------------------------------------------------


class Plant:
    """A node plant in Python, paper eq. (System): `x' = f(t, x, u, d)`, `y = h(x)`.

    Declare, as class attributes or properties:

    - `state_names`: the state components' names (columns `node<i>.<name>`);
    - `initial_state`: used when the topology gives no `x0` (None: zeros);
    - `sigma`: the shortage of passivity of eq. (Dissipation), if known (sent in the hello;
      a topology `sigma` that says otherwise is refused);
    - `outputs`: q, the output dimension (default 1).

    Define `f(t, x, u, d)` (a sequence of `len(x)` floats; with q = 1, `u` and `d` are
    floats, else lists of q) and `h(x)` (a float, or q floats). `x` is a list of floats.
    `h` must be a function of `x` alone: within a stage, a second `h` of the same state (bit
    for bit) reuses the first answer instead of calling Python again.
    `__init__(self, params)` reads the topology's `params` table (a `cosync.Params`); keys it
    does not read are refused. cosync runs the node controller, the coupling and the run's
    integration method around the model, in Rust: the same code as for a Rust SDK plant, so
    the same equations computed in the same order give the same numbers bit for bit.
    """

    state_names: Sequence[str] = ()
    initial_state: Optional[Sequence[float]] = None
    sigma: Optional[float] = None
    outputs: int = 1

    def __init__(self, params: Optional[Params] = None):
        pass

    def f(self, t, x, u, d):
        raise NotImplementedError("%s.f(t, x, u, d)" % type(self).__name__)

    def h(self, x):
        raise NotImplementedError("%s.h(x)" % type(self).__name__)


class Edge:
    """An edge element in Python, driven by `varrho = b_ig y_i + b_jg y_j` (eq.
    (CouplingAtEdge)) and publishing `v = h(x, varrho)`; `x' = f(t, x, varrho)`.

    Declare `state_names` (may be empty), `initial_state` and `feedthrough` (whether `h`
    reads `varrho` within a stage; without it `h` gets NaN, so a model that reads it anyway
    is caught). `outputs` is q (default 1: `varrho` a float)."""

    state_names: Sequence[str] = ()
    initial_state: Optional[Sequence[float]] = None
    feedthrough: bool = False
    outputs: int = 1

    def __init__(self, params: Optional[Params] = None):
        pass

    def f(self, t, x, varrho):
        raise NotImplementedError("%s.f(t, x, varrho)" % type(self).__name__)

    def h(self, x, varrho):
        raise NotImplementedError("%s.h(x, varrho)" % type(self).__name__)


def serve_plant(factory: Callable[[Params], Plant]) -> None:
    """The whole `main` of a plant agent written in Python: `factory(params)` builds the
    model (your `Plant` subclass). The coordinator starts the script (a topology's
    `command`/`args`) and writes its configuration on stdin; the Rust participant loop runs
    it, multi-process or — the whole network in this process — for `run --in-process`.
    Exits the process: 0 when the run ended normally, 1 when it failed, 2 when the
    configuration does not fit (the reason on stderr, where the coordinator quotes it)."""
    sys.stdout.flush()
    sys.exit(_native.serve_plant(factory))


def serve_edge(factory: Callable[[Params], Edge]) -> None:
    """The whole `main` of an edge agent written in Python; see `serve_plant`. Custom edges
    run multi-process only."""
    sys.stdout.flush()
    sys.exit(_native.serve_edge(factory))
