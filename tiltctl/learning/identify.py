"""The vehicle learnt from its own flights: the model's physical parameters fitted to what was measured.

The PDP nets learn a(x) and G(x) free-form; on a vehicle that is the nominal model with other numbers
(mass, inertia, rotor constants, a CG offset) the measured accelerations pin those numbers down
directly. ``identify`` fits kf, km, e, Ixx, Iyy and Izz (m, l and g fixed: only the ratios kf/m,
kf l/J, km/J, e kf/J act on the accelerations, so m and l are not identifiable and keep their nominal
values) to x_bar_ddot = a(x; p) + G(x; p) v by Gauss-Newton on the model's own CasADi expression,
each axis weighted by 1 / its spread, with a small pull towards nominal. The fitted parameters fly
as the exact SMC told them (``--model-params FILE``) and export to C through the exact model's own
generator (``tiltctl export --exact --model-params FILE``), so their C is the exact controller's C:
bit-exact on every board as the exact model is.

Data: the flights of a data set that flew without actuation errors (those bias the applied commands
against the logged ones, and v is computed from the logged ones), i.e. the envelope design's nominal
flights (``meta["challenged_flights"]`` left out) or a ``--design paper`` set collected without
``--challenged``. Measured (a study of issue 25): on the paper's vehicle, 400 samples of the nominal
SMC's flights recover kf/m, e and J to the truth and fly like the oracle.
"""
from __future__ import annotations

import dataclasses
import functools

import casadi as ca
import numpy as np

from tiltctl.learning import dataset
from tiltctl.vehicle import model
from tiltctl.vehicle.params import NOMINAL, VehicleParams

FREE = ("e", "Ixx", "Iyy", "Izz", "kf", "km")         # fitted; m, l, g stay nominal
PULL = 1e-4                                             # ridge towards nominal, in relative units


class IdentifyError(ValueError):
    """Data that cannot identify the vehicle (too few samples, or accelerations missing)."""


@dataclasses.dataclass(frozen=True)
class Identified:
    params: VehicleParams
    samples: int
    iterations: int
    rms_residual: list            # per axis, after the fit, in the data's units
    rms_residual_nominal: list    # the same for the nominal model


@functools.lru_cache(maxsize=None)
def _predictor(layout: str) -> ca.Function:
    """pred(x, v, p) -> (x_bar_ddot = a + G v, its jacobian in p), mapped over samples by the caller."""
    x, v, p = ca.SX.sym("x", model.NX), ca.SX.sym("v", model.NV), ca.SX.sym("p", model.NP)
    a, g = model.functions(layout)["affine"](x, p)
    pred = a + ca.mtimes(g, v)
    return ca.Function("pred", [x, v, p], [pred, ca.jacobian(pred, p)])


def identification_samples(ds) -> dict:
    """The samples of a data set that can identify the vehicle: every flight that flew without
    actuation errors (the envelope design's nominal flights; a paper-design set without challenges)."""
    meta, arrays = ds.meta, ds.arrays
    drop = dataset.actuation_error_flights(meta)
    if drop is None:
        raise IdentifyError("the data set's flights all flew with actuation errors: collect without "
                            "--challenged (or the envelope design, whose nominal flights identify)")
    keep = ~np.isin(arrays["maneuver"], drop)
    out = {k: arrays[k][keep] for k in ("x", "v", "xbar_ddot")}
    good = np.isfinite(out["x"]).all(1) & np.isfinite(out["v"]).all(1) & np.isfinite(out["xbar_ddot"]).all(1)
    out = {k: v[good] for k, v in out.items()}
    if len(out["x"]) < 50:
        raise IdentifyError(f"{len(out['x'])} usable samples: at least 50 are needed")
    return out


def identify(ds, nominal: VehicleParams = NOMINAL, iterations: int = 30) -> Identified:
    """Fit FREE to the data set's measured accelerations (see the module docstring)."""
    d = identification_samples(ds)
    n = len(d["x"])
    fn = _predictor(nominal.layout).map(n)
    fields = list(nominal.VECTOR_FIELDS)
    free = [fields.index(f) for f in FREE]
    p0 = nominal.vector()
    scale = np.abs(p0)
    scale[fields.index("e")] = nominal.l                 # e is 0 at nominal: relative to the arm
    wk = 1.0 / np.maximum(d["xbar_ddot"].std(0), 1e-9)
    p = p0.copy()

    def residual(pv):
        pred, jac = fn(d["x"].T, d["v"].T, pv)
        return (d["xbar_ddot"] - np.asarray(pred).T), np.asarray(jac).reshape(6, n, model.NP).transpose(1, 0, 2)
    res0, _ = residual(p0)
    it = 0
    for it in range(1, iterations + 1):
        res, jac = residual(p)
        a = (jac[:, :, free] * scale[free] * wk[None, :, None]).reshape(-1, len(free))
        b = (res * wk).reshape(-1)
        q = (p[free] - p0[free]) / scale[free]
        step = np.linalg.solve(a.T @ a / n + PULL * np.eye(len(free)), a.T @ b / n - PULL * q)
        p[free] += step * scale[free]
        if np.abs(step).max() < 1e-9:
            break
    res, _ = residual(p)
    try:
        fitted = nominal.replace(**{f: float(p[i]) for i, f in enumerate(fields)})
    except ValueError as exc:
        raise IdentifyError(f"the fit left the physical range ({exc}): the data do not identify the vehicle") from None
    return Identified(fitted, n, it, [float(v) for v in np.sqrt((res ** 2).mean(0))],
                      [float(v) for v in np.sqrt((res0 ** 2).mean(0))])
