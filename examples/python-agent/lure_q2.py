#!/usr/bin/env python3
"""The built-in Lur'e plant with q = 2 outputs as a cosync node plant in Python:

    x' = A x + B (-phi(C x) + u + d),  y = C x,  phi(tau) = c3 tau^3 + c1 tau per channel,

B n x 2 and C 2 x n (row-major lists), with the defaults of topologies/mimo-theorem1.toml. The
same expressions in the same order as the built-in (shared/core/src/models/plant.rs,
`derivative_q`) and the Rust SDK example (examples/custom-plant, `LureQ2`), so all three give
the same numbers bit for bit.
"""

import cosync

A = [0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 2.0, 0.0, -0.5, -2.0, 0.0]
B = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]
C = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]


def dot(a, b):
    acc = 0.0
    for x, y in zip(a, b):
        acc += x * y
    return acc


class LureQ2(cosync.Plant):
    outputs = 2
    sigma = 1.0

    def __init__(self, params):
        self.a = params.vec_or("a", A)
        self.b = params.vec_or("b", B)
        self.c = params.vec_or("c", C)
        self.c3 = params.f64_or("c3", 0.3333333333333333)
        self.c1 = params.f64_or("c1", -1.0)
        self.n = len(self.b) // 2
        if self.n == 0 or len(self.a) != self.n * self.n or len(self.c) != 2 * self.n:
            raise cosync.ConfigError("params: expected a n x n, b n x 2, c 2 x n numbers")
        self.state_names = ["x%d" % k for k in range(1, self.n + 1)]
        self.initial_state = [0.0] * self.n

    def h(self, x):
        n = self.n
        return [dot(self.c[k * n : (k + 1) * n], x) for k in range(2)]

    def f(self, t, x, u, d):
        n = self.n
        drive = []
        for k in range(2):
            tau = dot(self.c[k * n : (k + 1) * n], x)
            drive.append(-(self.c3 * tau * tau * tau + self.c1 * tau) + u[k] + d[k])
        dx = []
        for r in range(n):
            acc = self.b[r * 2] * drive[0]
            acc += self.b[r * 2 + 1] * drive[1]
            dx.append(dot(self.a[r * n : (r + 1) * n], x) + acc)
        return dx


if __name__ == "__main__":
    cosync.serve_plant(LureQ2)
