"""The PDP networks as CasADi expressions (float64), built from the torch modules' weights.

Used where the design world wants the nets inside a compiled function: the neural SMC's fused step
(a-hat and G-hat inlined into the law, one call per control step) and the learned-model simulator
(RK4 on x_bar_ddot = a-hat + G-hat v).  The tests check them against torch to rounding.
Only the stateless (length-1, zero state) LSTM of the paper can be inlined; the stateful variant runs
through torch (tiltctl.learning.pdp_source.PDPSource).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from tiltctl.learning.nets import PDPLSTM, PDPMLP, input_map
from tiltctl.vehicle import model
from tiltctl.vehicle.params import NOMINAL


def _dm(t) -> ca.DM:
    return ca.DM(t.detach().double().cpu().numpy())


def _sigmoid(z):
    return 1.0 / (1.0 + ca.exp(-z))


def net_expr(net, x):
    """Physical in -> physical out, as an SX expression of the column x."""
    z = (x - _dm(net.x_mean)) / _dm(net.x_std)
    if isinstance(net, PDPMLP):
        for layer in net.layers[:-1]:
            z = ca.tanh(ca.mtimes(_dm(layer.weight), z) + _dm(layer.bias))
        last = net.layers[-1]
        z = ca.mtimes(_dm(last.weight), z) + _dm(last.bias)
    elif isinstance(net, PDPLSTM):
        hsz = net.lstm.hidden_size
        gates = ca.mtimes(_dm(net.lstm.weight_ih), z) + _dm(net.lstm.bias)   # h0 = 0: no recurrent term
        i, g, o = gates[0:hsz], gates[2 * hsz:3 * hsz], gates[3 * hsz:4 * hsz]   # c0 = 0: no forget term
        c = _sigmoid(i) * ca.tanh(g)
        h = _sigmoid(o) * ca.tanh(c)
        z = ca.mtimes(_dm(net.head.weight), h) + _dm(net.head.bias)
    else:
        raise TypeError(f"not a PDP network: {type(net).__name__}")
    return z * _dm(net.y_std) + _dm(net.y_mean)


def net_inputs_expr(which: str, net, x):
    """The net's physical inputs from the 12-state x (nets.input_map of its input mode)."""
    fn = {"id": lambda v: v, "sin": ca.sin, "cos": ca.cos}
    return ca.vertcat(*[fn[t](x[i]) for i, t in input_map(which, getattr(net, "input_mode", "paper"))])


def pdp_affine_expr(net_a, net_g, x, base=None):
    """(a_hat (6), G_hat (6x8)) from the 12-state x; the G-net's 48 outputs are G row by row.
    ``base`` (VehicleParams, a residual PDP: tiltctl.learning.residual): the nets' outputs are added
    to that model's a(x), G(x)."""
    a = net_expr(net_a, net_inputs_expr("a", net_a, x))
    g = ca.reshape(net_expr(net_g, net_inputs_expr("G", net_g, x)), 8, 6).T
    if base is not None:
        a_b, g_b = model.functions(base.layout)["affine"](x, ca.DM(base.vector()))
        a, g = a_b + a, g_b + g
    return a, g


class SymbolicPDPSource:
    """A dynamics source for the SMC whose a-hat and G-hat are inlined into the compiled law
    (``base``: a residual PDP's base model, added to the nets' outputs)."""

    def __init__(self, net_a, net_g, name: str = "pdp", base=None):
        self.name = name
        self.params = NOMINAL
        self.base = base
        x = ca.SX.sym("x", 12)
        a, g = pdp_affine_expr(net_a, net_g, x, base)
        self._fn = ca.Function("pdp_affine", [x], [a, g])
        self._a, self._g = net_a, net_g
        self._maps = {}

    def symbolic(self, x):
        return self._fn(x)

    def reset(self, batch: int = 1) -> None:
        pass

    def affine(self, x: np.ndarray):
        b = x.shape[0]
        fn = self._maps.get(b) or self._maps.setdefault(b, self._fn.map(b))
        a, g = fn(x.T)
        return np.asarray(a).T, np.asarray(g).reshape(6, b, 8).transpose(1, 0, 2)
