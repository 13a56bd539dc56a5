#!/usr/bin/env python3
"""The FitzHugh–Nagumo neuron of examples/custom-plant as a cosync node plant in Python.

    v' = v - v^3/3 - w + I + u + d,   w' = eps (v + a - b w),   y = v,   sigma = 1

The same expressions in the same order as the Rust model (examples/custom-plant/src/lib.rs),
so the two agents give the same numbers bit for bit.
"""

import cosync


class FitzHughNagumo(cosync.Plant):
    state_names = ["v", "w"]
    initial_state = [-1.0, 1.0]  # used when the topology gives no x0
    sigma = 1.0  # shortage of passivity, eq. (Dissipation); needs b >= 0

    def __init__(self, params):
        self.a = params.f64_or("a", 0.7)
        self.b = params.f64_or("b", 0.8)
        self.eps = params.positive_or("eps", 0.08)
        self.current = params.f64_or("current", 0.5)
        if self.b < 0.0:
            raise cosync.ConfigError("params.b: expected a number >= 0 (sigma = 1 needs it), found %r" % self.b)

    def h(self, x):
        return x[0]

    def f(self, t, x, u, d):
        v, w = x[0], x[1]
        return [v - v * v * v / 3.0 - w + self.current + u + d, self.eps * (v + self.a - self.b * w)]


if __name__ == "__main__":
    cosync.serve_plant(FitzHughNagumo)
