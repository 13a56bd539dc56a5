"""The run's integration method, as the start line sends it (docs/methods.md): a Butcher
tableau whose rows are integer numerators over a common denominator, the form of
`shared/core/src/method.rs`. A step from the committed state X:

    K_1 = F(t_k, X),  K_i = F(t_k + c_i h, X + (h / den_i) sum_j num_ij K_j)
    X+  = X + (h / den_b) sum_j num_bj K_j

evaluated per state component, left to right, terms with a zero numerator left out, in the
Rust code's operation order (IEEE-754 doubles, no fused multiply-add), so that the numbers
agree bit for bit for every method. Nothing here knows a stage count.
"""

from .errors import AgentError


class Method:
    """A tableau from the start line's `method` object."""

    def __init__(self, wire):
        try:
            self.name = str(wire["name"])
            self.order = int(wire["order"])
            self.stages = int(wire["stages"])
            c = [(int(n), int(d)) for n, d in wire["c"]]
            rows = list(wire["a"]) + [wire["b"]]
            self.rows = [
                (float(int(row["den"])), [(j, float(int(n))) for j, n in enumerate(row["num"]) if int(n) != 0])
                for row in rows
            ]
            lengths = [len(row["num"]) for row in rows]
        except (KeyError, TypeError, ValueError) as e:
            raise AgentError("start line: method is not a tableau: %r (%s)" % (wire, e))
        expected = list(range(1, self.stages)) + [self.stages]
        if self.stages < 1 or len(c) != self.stages or lengths != expected or any(d == 0 for _, d in c):
            raise AgentError("start line: method %r: its rows do not fit %d stages" % (self.name, self.stages))
        self.offsets = [float(n) / float(d) for n, d in c]

    def stage_time(self, k, s, h):
        """`t = (k + c_s) h`, in the Rust agent's operation order."""
        return (float(k) + self.offsets[s - 1]) * h

    def next_stage(self, k, s):
        """The (step, stage) after stage s of step k."""
        return (k, s + 1) if s < self.stages else (k + 1, 1)


def _combine(terms, k, i):
    """num_1 K_1[i] + num_2 K_2[i] + ... over the nonzero terms, left to right."""
    if not terms:
        return 0.0
    j, n = terms[0]
    acc = n * k[j][i]
    for j, n in terms[1:]:
        acc += n * k[j][i]
    return acc


class Workspace:
    """The committed state `x`, the current stage state `stage_x`, the stage derivatives `k`."""

    def __init__(self, x0, method):
        self.method = method
        self.x = [float(v) for v in x0]
        self.stage_x = list(self.x)
        self.k = [[0.0] * len(self.x) for _ in range(method.stages)]

    def advance(self, stage, h):
        """After `k[stage - 1]` is set: form the state of stage `stage + 1`, or commit after the
        last stage (the stage state is then the new committed state)."""
        den, terms = self.method.rows[stage - 1]
        c = h / den
        k = self.k
        if stage < self.method.stages:
            self.stage_x = [xi + c * _combine(terms, k, i) for i, xi in enumerate(self.x)]
        else:
            self.x = [xi + c * _combine(terms, k, i) for i, xi in enumerate(self.x)]
            self.stage_x = list(self.x)
