"""Classic RK4 with a fixed step, per state component, as `shared/core/src/rk4.rs`:

    K1 = F(X), K2 = F(X + h/2 K1), K3 = F(X + h/2 K2), K4 = F(X + h K3)
    X+ = X + h/6 (K1 + 2 K2 + 2 K3 + K4)

in the Rust code's operation order (IEEE-754 doubles, no fused multiply-add), so that the
numbers agree bit for bit.
"""


class Workspace:
    """The committed state `x`, the current stage state `stage_x`, the stage derivatives `k`."""

    def __init__(self, x0):
        self.x = [float(v) for v in x0]
        self.stage_x = list(self.x)
        self.k = [[0.0] * len(self.x) for _ in range(4)]

    def advance(self, stage, h):
        """After `k[stage - 1]` is set: form the state of stage `stage + 1`, or commit after
        stage 4 (the stage state is then the new committed state)."""
        if stage < 4:
            c = h / 2.0 if stage + 1 in (2, 3) else h
            prev = self.k[stage - 1]
            self.stage_x = [xi + c * ki for xi, ki in zip(self.x, prev)]
        else:
            c = h / 6.0
            k0, k1, k2, k3 = self.k
            self.x = [xi + c * (k0[i] + 2.0 * k1[i] + 2.0 * k2[i] + k3[i]) for i, xi in enumerate(self.x)]
            self.stage_x = list(self.x)
