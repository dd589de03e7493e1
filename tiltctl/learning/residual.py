"""The residual PDP's base: the nominal model that the nets correct (issue 25).

A residual PDP learns only what the nominal model gets wrong: a = a_nom(x) + da(x) and
G = G_nom(x) + dG(x), where a_nom, G_nom are tiltctl.vehicle.model's affine form at the base
parameters (the controller's own nominal vehicle) and da, dG are the nets. The nets then start at the
nominal SMC (zero output layer, nets.make_pdp), learn from the measured accelerations of the vehicle's
flights (training.train_pdp, targets="residual"), and in C the nominal model is compiled in beside
them as in the exact controller (codegen.bundle).

model.json records the base as {"residual": {"base": <VehicleParams.to_dict()>}}; ``base_params``
reads it back (None for a PDP that learns a and G whole).
"""
from __future__ import annotations

import functools

import numpy as np

from tiltctl.vehicle import model
from tiltctl.vehicle.params import NOMINAL, VehicleParams


class ResidualError(ValueError):
    """A model's residual record that names no usable base model."""


def record(base: VehicleParams = NOMINAL) -> dict:
    """model.json's "residual" entry for nets that correct ``base``."""
    return {"base": base.to_dict(),
            "meaning": "a = a_base(x) + a-net, G = G_base(x) + G-net (tiltctl.vehicle.model at these parameters)"}


def base_params(meta: dict) -> VehicleParams | None:
    """The base model of a PDP's model.json, or None when the nets learn a and G whole."""
    rec = (meta or {}).get("residual")
    if rec is None:
        return None
    try:
        return VehicleParams(**rec["base"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ResidualError(f"residual.base: expected the base vehicle's parameters "
                            f"({', '.join(NOMINAL.to_dict())}), found {rec!r} ({exc})") from None


@functools.lru_cache(maxsize=64)
def _mapped(layout: str, n: int):
    """The model's affine form mapped over n states (built once per batch size: a control loop asks
    for the same n every step)."""
    return model.functions(layout)["affine"].map(n)


def base_affine(x: np.ndarray, base: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """(a_base (N, 6), G_base (N, 6, 8)) at the states x (N, 12), float64, for any state (no envelope
    check: a residual's data may lie beyond the design envelope)."""
    x = np.asarray(x, dtype=np.float64)
    n = x.shape[0]
    a, g = _mapped(base.layout, n)(x.T, base.vector())
    return np.asarray(a).T, np.asarray(g).reshape(6, n, 8).transpose(1, 0, 2)


def accel(a: np.ndarray, g: np.ndarray, v: np.ndarray) -> np.ndarray:
    """x_bar_ddot = a + G v, row by row (N, 6)."""
    return np.asarray(a) + np.einsum("nkj,nj->nk", g, np.asarray(v))


__all__ = ["ResidualError", "record", "base_params", "base_affine", "accel"]
