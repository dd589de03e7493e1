"""Gains files: the SMC's gains as a small JSON file, to retune a trained controller without retraining.

    {"lambda": [1.5, 1.5, 1.3, 22, 22, 10],     per axis X, Y, Z, phi, theta, psi
     "K":      [2.2, 2.2, 8, 170, 170, 45],
     "sigma":  [50, 50, 30, 3, 3, 2],
     "w_max":  1200,                            optional: the rotor-speed limit of the law (rad/s)
     "slew_dps": 150,                           optional: the servo slew rate the allocation knows (deg/s;
                                                0 = the paper's law; default smc.SLEW_DPS)
     "allocation": "ls"}                        optional: the slew-aware allocation, "clip" (issue 12)
                                                or "ls" (issue 26); default smc.ALLOCATION

``tiltctl simulate --gains FILE`` flies them at MIL and ``tiltctl export --gains FILE`` compiles them
into the C (manifest.json records them and the file's hash; the banner's spec hash covers them), so
what was tuned in simulation is what is exported. Every problem is reported with the field it is in:
unknown or missing fields, a list that is not 6 numbers, a number that is not finite and positive,
a w_max that cannot hold a hover or exceeds the vehicle's rotor limit, a slew rate that is negative,
an allocation that is not one of smc.ALLOCATIONS.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path

from tiltctl.common.fileio import read_json_bytes
from tiltctl.control.smc import ALLOCATION, ALLOCATIONS, SLEW_DPS, Gains
from tiltctl.vehicle.params import NOMINAL, VehicleParams

AXES = ("X", "Y", "Z", "phi", "theta", "psi")
FIELDS = {"lambda": "lam", "K": "K", "sigma": "sigma"}     # file field -> Gains attribute
OPTIONAL = ("w_max", "slew_dps", "allocation")


class GainsFileError(ValueError):
    """A gains file that cannot be used; the message names the file and the field."""


@dataclasses.dataclass(frozen=True)
class GainsFile:
    gains: Gains
    w_max: float | None          # None: the vehicle's own limit
    slew_dps: float | None       # None: the allocation's default (smc.SLEW_DPS)
    sha256: str                  # of the file's bytes
    path: str
    allocation: str | None = None    # None: the default slew-aware allocation (smc.ALLOCATION)

    def params(self, base: VehicleParams = NOMINAL) -> VehicleParams:
        """The vehicle parameters the controller is built with: ``base`` with this file's w_max."""
        return base if self.w_max is None else base.replace(w_max=self.w_max)

    def slew(self) -> float:
        """The servo slew rate (deg/s) the allocation is built with: this file's, or the default."""
        return SLEW_DPS if self.slew_dps is None else self.slew_dps

    def alloc(self) -> str:
        """The slew-aware allocation the law is built with: this file's, or the default."""
        return ALLOCATION if self.allocation is None else self.allocation

    def record(self) -> dict:
        """What manifests and results record of it."""
        rec = {"path": self.path, "sha256": self.sha256, "lambda": list(self.gains.lam), "K": list(self.gains.K),
               "sigma": list(self.gains.sigma), "w_max": self.w_max,
               "slew_dps": self.slew()}
        if self.allocation is not None:
            rec["allocation"] = self.allocation
        return rec


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def slew_problem(slew) -> str | None:
    """What is wrong with a ``slew_dps`` field's value (None: a servo slew rate >= 0 in deg/s); the
    gains file's and the controllers file's field alike."""
    if _is_number(slew) and math.isfinite(slew) and slew >= 0:
        return None
    return (f"field 'slew_dps': expected a servo slew rate >= 0 in deg/s (0: the paper's law), "
            f"found {json.dumps(slew)[:20]}")


def allocation_problem(allocation) -> str | None:
    """What is wrong with an ``allocation`` field's value (None: one of smc.ALLOCATIONS)."""
    if isinstance(allocation, str) and allocation in ALLOCATIONS:
        return None
    return (f"field 'allocation': expected one of {', '.join(map(json.dumps, ALLOCATIONS))}, "
            f"found {json.dumps(allocation)[:20]}")


def parse(obj, where: str = "gains file",
          params: VehicleParams = NOMINAL) -> tuple[Gains, float | None, float | None]:
    """(Gains, w_max or None, slew_dps or None) from the decoded JSON; GainsFileError listing every problem."""
    if not isinstance(obj, dict):
        raise GainsFileError(f"{where}: expected a JSON object with fields {', '.join(FIELDS)}, found "
                             f"{type(obj).__name__}")
    problems = [f"unknown field {k!r} (fields: {', '.join([*FIELDS, *OPTIONAL])})"
                for k in obj if k not in FIELDS and k not in OPTIONAL]
    values = {}
    for field, attr in FIELDS.items():
        v = obj.get(field)
        if v is None:
            problems.append(f"field {field!r}: missing (6 numbers, per axis {', '.join(AXES)})")
        elif not isinstance(v, list) or len(v) != 6:
            problems.append(f"field {field!r}: expected a list of 6 numbers (per axis {', '.join(AXES)}), found "
                            f"{json.dumps(v)[:60]}")
        else:
            bad = [f"{AXES[i]} = {json.dumps(x)[:20]}" for i, x in enumerate(v)
                   if not (_is_number(x) and math.isfinite(x) and x > 0)]
            if bad:
                problems.append(f"field {field!r}: every gain must be a finite number > 0, found {'; '.join(bad)}")
            else:
                values[attr] = tuple(float(x) for x in v)
    w_max = obj.get("w_max")
    if w_max is not None:
        if not (_is_number(w_max) and math.isfinite(w_max)):
            problems.append(f"field 'w_max': expected a rotor speed in rad/s, found {json.dumps(w_max)[:20]}")
        elif not params.w_hover < w_max <= params.w_max:
            problems.append(f"field 'w_max': expected a rotor speed above hover ({params.w_hover:.1f} rad/s) and at "
                            f"most the vehicle's limit ({params.w_max:g} rad/s), found {w_max:g}")
        else:
            w_max = float(w_max)
    slew = obj.get("slew_dps")
    if slew is not None:
        if slew_problem(slew):
            problems.append(slew_problem(slew))
        else:
            slew = float(slew)
    if obj.get("allocation") is not None and allocation_problem(obj["allocation"]):
        problems.append(allocation_problem(obj["allocation"]))
    if problems:
        raise GainsFileError(f"{where}: " + "; ".join(problems))
    return Gains(**values), w_max, slew


def load(path, params: VehicleParams = NOMINAL) -> GainsFile:
    """Read and check a gains file."""
    path = Path(path)
    obj, data = read_json_bytes(path, "gains file", GainsFileError)
    gains, w_max, slew = parse(obj, str(path), params)
    return GainsFile(gains, w_max, slew, hashlib.sha256(data).hexdigest(), str(path), obj.get("allocation"))


def dumps(gains: Gains, w_max: float | None = None, slew_dps: float | None = None,
          allocation: str | None = None) -> str:
    """A gains file's text for ``gains`` (and ``w_max``, ``slew_dps``, ``allocation``)."""
    obj = {"lambda": list(gains.lam), "K": list(gains.K), "sigma": list(gains.sigma)}
    if w_max is not None:
        obj["w_max"] = w_max
    if slew_dps is not None:
        obj["slew_dps"] = slew_dps
    if allocation is not None:
        obj["allocation"] = allocation
    return json.dumps(obj, indent=1) + "\n"
