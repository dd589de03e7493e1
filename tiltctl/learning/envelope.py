"""The validity envelope of a trained PDP: the range of each net's inputs over its training split.

A PDP is right where its training data were and may be wrong elsewhere (issue 12: the paper's five
curves cover little of the 12-state space). Training records, per net and per input, the smallest and
largest value the net saw in training, in the net's own input units (the a-net's [phi, theta, psi,
phi_dot, theta_dot, psi_dot]; the G-net's [phi, theta, psi] or, in the "wrap" mode, [phi, theta,
sin psi, cos psi]). A state is *outside* when any checked input of either net leaves its [lo, hi].

An input the net is built not to depend on (the a-net's psi: nets.A_IGNORED_INPUTS) is recorded but
not checked: leaving its range cannot take the net off its data.

model.json carries ``"envelope"``::

    {"version": 1, "split": "train", "n_samples": N, "input_mode": "wrap",
     "nets": {"a": {"inputs": ["phi", ...], "lo": [...], "hi": [...], "checked": [true, ...]},
              "G": {...}}}

The C (codegen.bundle, firmware_c/tilt_ctl.c) compares float32 inputs with float32 bounds rounded
outward (``Envelope.bounds32``: lo down, hi up, so every training sample is inside in float32 too);
``Envelope.outside`` compares the float64 inputs with the same float32 bounds, so at the same state the
two agree on every identity input, and on a sin/cos input except within a float32 rounding of a bound.
Model directories from before this module have no envelope: ``from_meta`` returns None (the export
then compiles no check and says so in its manifest).
"""
from __future__ import annotations

import math

import numpy as np

from tiltctl.learning.nets import A_IGNORED_INPUTS, input_features, input_map
from tiltctl.vehicle.model import STATE_NAMES

VERSION = 1
IGNORED = {"a": tuple(A_IGNORED_INPUTS), "G": ()}


class EnvelopeError(ValueError):
    """model.json's envelope is malformed (wrong lengths, non-finite or crossed bounds)."""


def input_names(which: str, mode: str) -> list[str]:
    """The names of the ``which`` net's inputs: "phi", "sin(psi)", ..."""
    return [STATE_NAMES[i] if t == "id" else f"{t}({STATE_NAMES[i]})" for i, t in input_map(which, mode)]


def record(features: dict, mode: str) -> dict:
    """The envelope of training inputs ``features`` {"a": (N, n_a), "G": (N, n_g)} (the nets' physical
    inputs over the training split, nets.input_features), as model.json stores it."""
    nets, n = {}, None
    for which in ("a", "G"):
        f = np.asarray(features[which], dtype=np.float64)
        if f.ndim != 2 or f.shape[0] == 0 or not np.isfinite(f).all():
            raise EnvelopeError(f"envelope of the {which}-net: expected finite (N > 0, inputs) training inputs, "
                                f"found shape {f.shape}")
        n = f.shape[0]
        nets[which] = {"inputs": input_names(which, mode), "lo": [float(v) for v in f.min(axis=0)],
                       "hi": [float(v) for v in f.max(axis=0)],
                       "checked": [i not in IGNORED[which] for i in range(f.shape[1])]}
    return {"version": VERSION, "split": "train", "n_samples": int(n), "input_mode": mode, "nets": nets}


def _f32_down(v: float) -> float:
    f = np.float32(v)
    return float(np.nextafter(f, np.float32(-np.inf)) if float(f) > v else f)


def _f32_up(v: float) -> float:
    f = np.float32(v)
    return float(np.nextafter(f, np.float32(np.inf)) if float(f) < v else f)


class Envelope:
    """The checked box of both nets; ``outside(x12)`` flags the states a net was not trained on."""

    def __init__(self, data: dict):
        self.data = check(data)
        self.mode = data["input_mode"]
        self.bounds32 = {w: ([_f32_down(v) for v in data["nets"][w]["lo"]], [_f32_up(v) for v in data["nets"][w]["hi"]])
                         for w in ("a", "G")}
        self.checked = {w: np.array(data["nets"][w]["checked"], dtype=bool) for w in ("a", "G")}

    @classmethod
    def from_meta(cls, meta: dict) -> "Envelope | None":
        """The envelope of a model.json, or None for a model trained before envelopes were recorded."""
        data = (meta or {}).get("envelope")
        return None if data is None else cls(data)

    def _inputs(self, w: str, x12: np.ndarray):
        """The ``w`` net's inputs at states ``x12`` (float64) and its float32 bounds lo, hi."""
        lo, hi = (np.array(b) for b in self.bounds32[w])
        return input_features(w, self.mode, x12), lo, hi

    def outside_inputs(self, x12) -> dict:
        """{net: (B, n_in) bool}: which checked input of which net is outside its bounds."""
        x12 = np.atleast_2d(np.asarray(x12, dtype=np.float64))
        out = {}
        for w in ("a", "G"):
            f, lo, hi = self._inputs(w, x12)
            with np.errstate(invalid="ignore"):
                out[w] = ~((f >= lo) & (f <= hi)) & self.checked[w]
        return out

    def near_bound(self, x12, rel: float = 2.0 ** -21) -> np.ndarray:
        """(B,) bool: a checked input lies within ``rel`` x max(|bound|, 1) of one of its bounds (default
        16 float32 ulps at 1): where float32 rounding of the input (the C's sin/cos) may flip the flag."""
        x12 = np.atleast_2d(np.asarray(x12, dtype=np.float64))
        near = np.zeros(x12.shape[0], dtype=bool)
        for w in ("a", "G"):
            f, lo, hi = self._inputs(w, x12)
            for b in (lo, hi):
                near |= ((np.abs(f - b) <= rel * np.maximum(np.abs(b), 1.0)) & self.checked[w]).any(axis=1)
        return near

    def excursions(self, x12) -> list[dict]:
        """Which inputs take states ``x12`` outside: per checked input that leaves its bounds at least
        once, the steps it is out on (a step can count for several inputs), the steps below its lo and
        above its hi, the farthest past a bound (in the input's units) and the bounds; most steps first."""
        x12 = np.atleast_2d(np.asarray(x12, dtype=np.float64))
        rows = []
        for w in ("a", "G"):
            f, lo, hi = self._inputs(w, x12)
            with np.errstate(invalid="ignore"):
                below, above = (f < lo) & self.checked[w], (f > hi) & self.checked[w]
            past = np.where(below, lo - f, 0.0) + np.where(above, f - hi, 0.0)
            for i, name in enumerate(self.data["nets"][w]["inputs"]):
                n = int((below[:, i] | above[:, i]).sum())
                if n:
                    rows.append({"net": w, "input": name, "steps": n, "below": int(below[:, i].sum()),
                                 "above": int(above[:, i].sum()), "max_past": float(np.nanmax(past[:, i])),
                                 "lo": float(lo[i]), "hi": float(hi[i])})
        return sorted(rows, key=lambda r: -r["steps"])

    def outside(self, x12) -> np.ndarray:
        """(B,) bool: the state is outside the envelope (any checked input of either net). A non-finite
        state is outside too (the controller rejects it before it asks)."""
        o = self.outside_inputs(x12)
        return o["a"].any(axis=1) | o["G"].any(axis=1)


def _float32_range(v) -> bool:
    """A number (not a bool) a float32 holds without overflow."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(min(max(v, -1e39), 1e39))) \
        and abs(v) < 3.4e38


def check(data) -> dict:
    """``data`` if it is a well-formed envelope, else EnvelopeError naming the field."""
    if not isinstance(data, dict) or data.get("version") != VERSION:
        raise EnvelopeError(f"envelope: expected version {VERSION}, found "
                            f"{data.get('version') if isinstance(data, dict) else type(data).__name__!r}")
    mode = data.get("input_mode")
    nets = data.get("nets")
    if not isinstance(nets, dict):
        raise EnvelopeError("envelope.nets: expected an object with the a- and G-net's bounds")
    for w in ("a", "G"):
        try:
            n = len(input_map(w, mode))
        except ValueError as exc:
            raise EnvelopeError(f"envelope.input_mode: {exc}") from None
        e = nets.get(w)
        if not isinstance(e, dict):
            raise EnvelopeError(f"envelope.nets.{w}: missing")
        for key in ("lo", "hi", "checked"):
            v = e.get(key)
            if not isinstance(v, list) or len(v) != n:
                raise EnvelopeError(f"envelope.nets.{w}.{key}: expected {n} values, found {v!r}")
        if not all(isinstance(v, bool) for v in e["checked"]):
            raise EnvelopeError(f"envelope.nets.{w}.checked: expected true/false per input")
        for k, (lo, hi) in enumerate(zip(e["lo"], e["hi"])):
            if not (_float32_range(lo) and _float32_range(hi) and lo <= hi):
                raise EnvelopeError(f"envelope.nets.{w} input {k}: expected finite float32 bounds lo <= hi, "
                                    f"found [{lo!r}, {hi!r}]")
    return data


__all__ = ["Envelope", "EnvelopeError", "record", "check", "input_names", "VERSION"]
