"""The learned model as a simulator: x_bar_ddot = a_hat(x) + G_hat(x) v from a trained PDP, integrated
like the true plant (RK4, 4 substeps, exact actuators, the same challenges on the actuators and the
same rotor-speed limit).  Parameter changes and wind belong to the true plant and have no meaning
here (a learned model has whatever the logs had baked in)."""
from __future__ import annotations

import casadi as ca

from tiltctl.vehicle import model
from tiltctl.learning.casadi_nets import pdp_affine_expr
from tiltctl.vehicle.params import NOMINAL
from tiltctl.vehicle.plant import Challenges, Plant, rk4_step_function


def affine_accel_function(affine_expr) -> ca.Function:
    """accel(x, u, p, f_ext) = a(x) + G(x) v(u) for ``affine_expr(x) -> (a (6), G (6x8))`` given as
    CasADi expressions: the learned model's, or (tests) the exact model's."""
    x, u = ca.SX.sym("x", 12), ca.SX.sym("u", 8)
    p, f_ext = ca.SX.sym("p", model.NP), ca.SX.sym("f_ext", 3)
    a, g = affine_expr(x)
    w, beta = u[:4], u[4:]
    v = ca.vertcat(w ** 2 * ca.sin(beta), w ** 2 * ca.cos(beta))
    # p and f_ext are accepted for the common step signature and ignored (0 * p keeps them inputs).
    return ca.Function("affine_accel", [x, u, p, f_ext], [a + ca.mtimes(g, v) + 0 * ca.sum1(p) + 0 * ca.sum1(f_ext)])


def learned_accel_function(net_a, net_g, base=None) -> ca.Function:
    return affine_accel_function(lambda x: pdp_affine_expr(net_a, net_g, x, base))


class LearnedPlant(Plant):
    def __init__(self, net_a, net_g, challenges: Challenges, seeds, dt: float = 1e-3, substeps: int = 4,
                 accel: ca.Function | None = None, base=None):
        """The learned model of (net_a, net_g) as a plant (``base``: a residual PDP's base model,
        tiltctl.learning.residual.base_params of its meta); ``accel`` (tests) replaces the nets'
        acceleration function (affine_accel_function of another model)."""
        if challenges.params or challenges.wind:
            raise ValueError("--plant learned: the params and wind challenges belong to the true plant; "
                             "the learned model can take motor-lag, servo-rate and actuation-error only")
        accel = accel or learned_accel_function(net_a, net_g, base)
        super().__init__(challenges, seeds, NOMINAL, dt, substeps,
                         step_fn=rk4_step_function(accel, substeps, inline=False))
