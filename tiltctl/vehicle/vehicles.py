"""The vehicle a plant flies: a file, a named vehicle or a seeded family, as one ``Vehicle``.

The controller's own model stays the nominal one (tiltctl.vehicle.params.NOMINAL) unless a command
says otherwise; a vehicle only changes the truth the plant integrates. Three ways to name one:

* a JSON file of VehicleParams fields (``--vehicle FILE``), e.g. ``{"m": 1.1, "Ixx": 0.012, "e": 0.03}``:
  a field left out keeps its nominal value; an unknown field, or a value that is not a finite
  positive number (e: finite; layout: "+" or "x"), is refused with the field's name;
* a name: ``nominal``; ``paper`` (the paper's parameter changes, MODEL.md 7c: m +5 %, J +20 %, kf and
  km -10 %, a CG offset of 0.06 m); ``paper-x<S>`` those changes at scale S (nominal + S (paper -
  nominal) on every parameter, the robustness grid's "model error" axis), e.g. ``paper-x2``;
* a family (``--vehicles N --spread P``): vehicle k of seed s draws every physical parameter
  uniformly within +-P % of nominal and a CG offset e in [-P/100 l, +P/100 l], in a fixed order.
"""
from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np

from tiltctl.vehicle.params import LAYOUTS, NOMINAL, VehicleParams, challenged

FIELDS = ("m", "l", "e", "Ixx", "Iyy", "Izz", "kf", "km", "g", "w_max", "layout")
SPREAD_FIELDS = ("m", "l", "Ixx", "Iyy", "Izz", "kf", "km")      # drawn within +-P % (g, w_max stay)
_PAPER_SCALE = re.compile(r"^paper-x(\d+(?:\.\d+)?)$")


class VehicleError(ValueError):
    """A vehicle file or name that cannot be used; the message names the file and the field."""


@dataclasses.dataclass(frozen=True)
class Vehicle:
    """A named set of true parameters (``source``: the file, the name or the family it came from)."""

    name: str
    params: VehicleParams
    source: str

    def record(self) -> dict:
        """What a result or a model.json keeps of it."""
        return {"name": self.name, "source": self.source, "params": self.params.to_dict()}


NOMINAL_VEHICLE = Vehicle("nominal", NOMINAL, "nominal")


def paper_scaled(scale: float, nominal: VehicleParams = NOMINAL) -> VehicleParams:
    """The paper's parameter changes at ``scale`` (0: nominal, 1: the paper's), on every parameter."""
    if not (math.isfinite(scale) and scale >= 0):
        raise VehicleError(f"paper-x<S>: expected a scale S >= 0, found {scale!r}")
    full = challenged(nominal)
    changes = {f: getattr(nominal, f) + scale * (getattr(full, f) - getattr(nominal, f))
               for f in VehicleParams.VECTOR_FIELDS}
    try:
        return nominal.replace(**changes)
    except ValueError as exc:
        raise VehicleError(f"paper-x{scale:g}: {exc}") from None


def named(name: str) -> Vehicle:
    """``nominal``, ``paper`` or ``paper-x<S>``."""
    if name == "nominal":
        return NOMINAL_VEHICLE
    if name == "paper":
        return Vehicle("paper", paper_scaled(1.0), "paper")
    m = _PAPER_SCALE.match(name)
    if m:
        return Vehicle(name, paper_scaled(float(m.group(1))), name)
    raise VehicleError(f"vehicle {name!r}: not a file, and not a named vehicle (nominal, paper, paper-x<S>)")


def from_dict(doc, where: str) -> VehicleParams:
    """VehicleParams from a JSON object; errors name ``where`` and the field."""
    if not isinstance(doc, dict):
        raise VehicleError(f"{where}: expected a JSON object of vehicle parameters, found {type(doc).__name__}")
    unknown = sorted(set(doc) - set(FIELDS))
    if unknown:
        raise VehicleError(f"{where}: unknown field {unknown[0]!r} (fields: {', '.join(FIELDS)})")
    for key, val in doc.items():
        if key == "layout":
            if val not in LAYOUTS:
                raise VehicleError(f"{where}: field 'layout': expected one of {LAYOUTS}, found {val!r}")
        elif isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
            raise VehicleError(f"{where}: field {key!r}: expected a finite number, found {val!r}")
        elif key != "e" and val <= 0:
            raise VehicleError(f"{where}: field {key!r}: expected a number > 0, found {val!r}")
    return NOMINAL.replace(**{k: (v if k == "layout" else float(v)) for k, v in doc.items()})


def load(path) -> Vehicle:
    """A vehicle file (JSON object of VehicleParams fields)."""
    from tiltctl.common.fileio import read_json
    p = Path(path)
    doc = read_json(p, "vehicle file", VehicleError)
    if isinstance(doc, dict) and "params" in doc and set(doc) <= {"name", "source", "params"}:
        doc = doc["params"]                           # a Vehicle.record() written back is a vehicle file too
    return Vehicle(p.stem, from_dict(doc, str(p)), str(p))


def resolve(text: str) -> Vehicle:
    """``--vehicle TEXT``: a file when one exists at that path (or it ends in .json), else a name."""
    if text.endswith(".json") or Path(text).is_file():
        return load(text)
    return named(text)


def family(n: int, spread_pct: float, seed: int = 0, nominal: VehicleParams = NOMINAL) -> list[Vehicle]:
    """``n`` vehicles within +-spread_pct % of nominal (and a CG offset), vehicle k from the seed's
    stream in a fixed order: the same seed gives the same family, and vehicle k does not depend on n."""
    if not (isinstance(n, int) and n >= 1):
        raise VehicleError(f"--vehicles: expected a whole number >= 1, found {n!r}")
    if not (math.isfinite(spread_pct) and 0 <= spread_pct < 100):
        raise VehicleError(f"--spread: expected a percentage in [0, 100), found {spread_pct!r}")
    out = []
    p = spread_pct / 100.0
    for k in range(n):
        rng = np.random.default_rng([seed, k])
        rel = rng.uniform(-p, p, len(SPREAD_FIELDS))
        changes = {f: getattr(nominal, f) * (1.0 + r) for f, r in zip(SPREAD_FIELDS, rel)}
        changes["e"] = float(rng.uniform(-p, p)) * nominal.l
        out.append(Vehicle(f"family{seed}-{k}", nominal.replace(**changes),
                           f"family(seed={seed}, spread={spread_pct:g} %)"))
    return out


def write(vehicle: Vehicle, path) -> Path:
    """A vehicle file that ``load`` reads back to the same parameters."""
    from tiltctl.common.fileio import write_atomic
    doc = {f: getattr(vehicle.params, f) for f in FIELDS}
    return write_atomic(Path(path), json.dumps(doc, indent=2) + "\n")
