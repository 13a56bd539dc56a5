"""The node controller a custom plant runs at its node, and the node coupling: the equations
of `shared/core/src/element.rs` (`NodeCoupling`) and `shared/core/src/models/{node_controller,
exosystem}.rs`, operation for operation, so that the numbers agree with the Rust agents bit
for bit.

    rho_i = sum_j a_ij (y_j - y_i)                      (eq. (CouplingAtNode))
    u_i   = controller(xi_i, k_i, rho_i) - sum_g b_ig v_g  (eqs. (ContrAtNode), (OutputCouplingAtEdges))
"""

from .errors import ConfigError


def dot(a, b):
    """sum_i a_i b_i, accumulated from 0.0 left to right."""
    acc = 0.0
    for x, y in zip(a, b):
        acc += x * y
    return acc


class Exosystem:
    """`w' = S w`, `d = R w` (an `Exosystem` of the wiring: m, S row-major, R)."""

    def __init__(self, j):
        self.m = int(j["m"])
        self.s = [float(v) for v in j["s"]]
        self.r = [float(v) for v in j["r"]]

    def field(self, w):
        m = self.m
        return [dot(self.s[row * m : (row + 1) * m], w) for row in range(m)]

    def output(self, w):
        return dot(self.r, w)

    def output_into(self, w, q):
        """`d = R w` for R q x m: row c of R times w, per channel."""
        m = self.m
        return [dot(self.r[c * m : (c + 1) * m], w) for c in range(q)]

    def sub_rt(self, rho, dxi):
        """`dxi -= R^T rho` for rho in R^q, each sum started from its first term (Rust
        `Exosystem::sub_rt`)."""
        m = self.m
        for k in range(m):
            acc = self.r[k] * rho[0]
            for c in range(1, len(rho)):
                acc += self.r[c * m + k] * rho[c]
            dxi[k] -= acc


class NodeController:
    """Theorem 1 and its reduced forms (`law = "theorem1"`), or Remark 1's edge-wise adaptive
    baseline (`law = "edge-wise-adaptive"`), as the `control` of a `NodeWiring`."""

    def __init__(self, j, neighbors):
        self.law = j.get("law")
        im = j.get("internal_model")
        self.im = Exosystem(im) if im is not None else None
        if self.law == "theorem1":
            self.mode = j["mode"]
            self.gamma, self.gain = float(j["gamma"]), float(j["gain"])
            self.adaptive = self.mode in ("full", "adaptive")
            has_im = self.mode in ("full", "internal-model")
            self.m = self.im.m if (has_im and self.im is not None) else 0
            self.names = ["xi%d" % k for k in range(1, self.m + 1)]
            if self.adaptive:
                self.names.append("k")
        elif self.law == "edge-wise-adaptive":
            self.gamma = float(j["gamma"])
            self.m = self.im.m if self.im is not None else 0
            self.names = ["xi%d" % k for k in range(1, self.m + 1)]
            self.names += ["k_%d" % k for k in range(1, neighbors + 1)]
        else:
            raise ConfigError("unknown node control law %r (is the coordinator newer than this agent?)" % self.law)


class NodeCoupling:
    """The wiring of a node (`NodeWiring`): its controller, whether it is disturbed, the
    weights a_ij of its neighbours and the incidence entries b_ig of its edge elements.
    Input ports: `[d]` if disturbed, `y_j` of every neighbour, `v_g` of every edge."""

    def __init__(self, wiring):
        self.disturbed = bool(wiring["disturbed"])
        self.a = [float(v) for v in wiring["neighbor_weights"]]
        self.b = [float(v) for v in wiring["edge_b"]]
        c = wiring.get("control")
        self.control = NodeController(c, len(self.a)) if c is not None else None
        self.control_x0 = [float(v) for v in wiring["control_x0"]]
        self.state_names = self.control.names if self.control else []
        if len(self.control_x0) != len(self.state_names):
            raise ConfigError(
                "the node controller has %d states but its initial state has %d values"
                % (len(self.state_names), len(self.control_x0))
            )
        self.signal_names = ["u", "rho"] if self.control else ["u"]
        self.ports = int(self.disturbed) + len(self.a) + len(self.b)

    def evaluate(self, y, inputs, xc):
        """(u, d, rho or None, dxc) at plant output y, inputs and controller state xc."""
        d_off = int(self.disturbed)
        d = inputs[0] if self.disturbed else 0.0
        neighbors = inputs[d_off : d_off + len(self.a)]
        edge_v = inputs[d_off + len(self.a) :]

        edge_sum = 0.0
        for b, v in zip(self.b, edge_v):
            edge_sum += b * v

        rho = 0.0
        dxc = [0.0] * len(xc)
        c = self.control
        if c is None:
            u_control = 0.0
        elif c.law == "theorem1":
            for a, yj in zip(self.a, neighbors):
                rho += a * (yj - y)
            m = c.m
            if c.im is not None and m > 0:
                dxc[:m] = c.im.field(xc[:m])
                for i in range(m):
                    dxc[i] -= c.im.r[i] * rho
            if c.adaptive:
                dxc[m] = c.gamma * rho * rho
            feedforward = -c.im.output(xc[:m]) if (c.im is not None and m > 0) else 0.0
            coupling = xc[m] * rho if c.adaptive else c.gain * rho
            u_control = feedforward + coupling
        else:
            m = c.m
            xi, k = xc[:m], xc[m:]
            for idx, (a, yj) in enumerate(zip(self.a, neighbors)):
                rho += k[idx] * a * (yj - y)
                diff = y - yj
                dxc[m + idx] = c.gamma * (diff * diff)
            if c.im is not None and m > 0:
                dxc[:m] = c.im.field(xi)
                for i in range(m):
                    dxc[i] -= c.im.r[i] * rho
                u_control = -c.im.output(xi) + rho
            else:
                u_control = rho
        return u_control - edge_sum, d, (rho if c is not None else None), dxc

    def evaluate_q(self, y, inputs, xc):
        """`evaluate` for y in R^q, q > 1 (Rust `NodeCoupling::evaluate_q`): every
        input port carries q values. Returns (u, d, rho, dxc), u, d, rho lists of q values
        (rho zeros without a controller)."""
        q = len(y)
        d_off = q if self.disturbed else 0
        d = list(inputs[:q]) if self.disturbed else [0.0] * q
        nb = len(self.a)
        neighbors = inputs[d_off : d_off + nb * q]
        edge_v = inputs[d_off + nb * q :]
        rho = [0.0] * q
        dxc = [0.0] * len(xc)
        c = self.control
        if c is None:
            u = [0.0] * q
        elif c.law == "theorem1":
            for j, a in enumerate(self.a):
                yj = neighbors[j * q : (j + 1) * q]
                for ch in range(q):
                    rho[ch] += a * (yj[ch] - y[ch])
            m = c.m
            if c.im is not None and m > 0:
                dxc[:m] = c.im.field(xc[:m])
                c.im.sub_rt(rho, dxc)
            if c.adaptive:
                dxc[m] = c.gamma * dot(rho, rho)
            u = []
            for ch in range(q):
                if c.im is not None and m > 0:
                    feedforward = -dot(c.im.r[ch * m : (ch + 1) * m], xc[:m])
                else:
                    feedforward = 0.0
                coupling = xc[m] * rho[ch] if c.adaptive else c.gain * rho[ch]
                u.append(feedforward + coupling)
        else:
            m = c.m
            xi, k = xc[:m], xc[m:]
            for idx, a in enumerate(self.a):
                yj = neighbors[idx * q : (idx + 1) * q]
                norm2 = 0.0
                for ch in range(q):
                    rho[ch] += k[idx] * a * (yj[ch] - y[ch])
                    diff = y[ch] - yj[ch]
                    norm2 += diff * diff
                dxc[m + idx] = c.gamma * norm2
            if c.im is not None and m > 0:
                dxc[:m] = c.im.field(xi)
                c.im.sub_rt(rho, dxc)
                u = [-v + r for v, r in zip(c.im.output_into(xi, q), rho)]
            else:
                u = list(rho)
        for ch in range(q):
            edge_sum = 0.0
            for g, b in enumerate(self.b):
                edge_sum += b * edge_v[g * q + ch]
            u[ch] -= edge_sum
        return u, d, rho, dxc
