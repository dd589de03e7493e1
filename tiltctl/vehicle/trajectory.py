"""Reference trajectories: per axis of x_bar = [X, Y, Z, phi, theta, psi],
x_d,i(t) = offset_i + A_i sin(nu_i t + phase_i), with analytic first and second derivatives.

The paper's five maneuvers (Table "Amplitudes and frequencies") are built in; a user trajectory
comes from a JSON file (format in README.md, "Trajectory files").
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from tiltctl.common.fileio import read_json

AXES = ("X", "Y", "Z", "phi", "theta", "psi")
ANGLE_AXES = ("phi", "theta", "psi")
AXIS_FIELDS = ("amplitude", "frequency", "phase", "offset")


class TrajectoryError(ValueError):
    """A trajectory file or value is invalid; the message names the field."""


@dataclasses.dataclass(frozen=True)
class Sinusoid:
    """Six per-axis sinusoids; amplitudes/offsets in m and rad, frequencies in rad/s, phases in rad."""

    amplitude: tuple[float, ...]
    frequency: tuple[float, ...]
    phase: tuple[float, ...] = (0.0,) * 6
    offset: tuple[float, ...] = (0.0,) * 6
    name: str = "custom"

    def __post_init__(self):
        for f in AXIS_FIELDS:
            vals = getattr(self, f)
            if len(vals) != 6 or not all(math.isfinite(float(v)) for v in vals):
                raise TrajectoryError(f"{f}: expected 6 finite numbers, found {vals!r}")

    def arrays(self):
        return tuple(np.asarray(getattr(self, f), dtype=float) for f in AXIS_FIELDS)

    def evaluate(self, t) -> np.ndarray:
        """[x_d (6), x_d_dot (6), x_d_ddot (6)] at time(s) t: shape (18,) or (len(t), 18)."""
        amp, nu, ph, off = self.arrays()
        tt = np.asarray(t, dtype=float)[..., None]
        arg = nu * tt + ph
        s, c = np.sin(arg), np.cos(arg)
        out = np.concatenate([off + amp * s, amp * nu * c, -amp * nu * nu * s], axis=-1)
        return out

    def to_dict(self) -> dict:
        axes = {ax: {f: float(getattr(self, f)[i]) for f in AXIS_FIELDS} for i, ax in enumerate(AXES)}
        return {"name": self.name, "units": "SI, angles in degrees", "axes": _to_degrees(axes)}


def _to_degrees(axes: dict) -> dict:
    out = {}
    for ax, spec in axes.items():
        spec = dict(spec)
        if ax in ANGLE_AXES:
            spec["amplitude"] = math.degrees(spec["amplitude"])
            spec["offset"] = math.degrees(spec["offset"])
        spec["phase"] = math.degrees(spec["phase"])
        out[ax] = spec
    return out


# The paper's table: amplitudes (m, and degrees for the angles) and frequencies (rad/s).
_PAPER = {
    1: ((3, 3, 3, 30, 30, 360), (0.3, 0.4, 0.1, 0.4, 0.3, 0.2)),
    2: ((3, 4, 5, 25, 30, 360), (0.4, 0.35, 0.25, 0.3, 0.2, 0.1)),
    3: ((5, 5, 5, 25, 25, 360), (0.3, 0.2, 0.1, 0.15, 0.35, 0.15)),
    4: ((4, 3.5, 4, 30, 30, 360), (0.4, 0.3, 0.15, 0.4, 0.2, 0.3)),
    5: ((3, 3, 4, 30, 30, 360), (0.5, 0.3, 0.2, 0.2, 0.4, 0.2)),
}
MANEUVER_USAGE = {1: "train", 2: "train", 3: "train", 4: "validation", 5: "test"}


def maneuver(n: int) -> Sinusoid:
    """The paper's maneuver n (1..5)."""
    if n not in _PAPER:
        raise TrajectoryError(f"maneuver: expected 1..5, found {n!r}")
    amp, nu = _PAPER[n]
    amp = tuple(float(a) if i < 3 else math.radians(a) for i, a in enumerate(amp))
    return Sinusoid(amp, tuple(map(float, nu)), name=f"maneuver {n}")


def load(path) -> Sinusoid:
    """Read a trajectory JSON file; every problem is named by its field."""
    return from_dict(read_json(path, "trajectory file", TrajectoryError), source=str(path))


def from_dict(doc, source: str = "trajectory") -> Sinusoid:
    problems = []
    if not isinstance(doc, dict):
        raise TrajectoryError(f"{source}: expected a JSON object with an 'axes' field")
    unknown = set(doc) - {"name", "units", "axes"}
    if unknown:
        problems.append(f"unknown top-level field(s) {sorted(unknown)}; allowed: name, units, axes")
    units = doc.get("units", "SI, angles in degrees")
    if units not in ("SI, angles in degrees", "SI, angles in radians"):
        problems.append(f"units: expected 'SI, angles in degrees' or 'SI, angles in radians', found {units!r}")
    deg = units != "SI, angles in radians"
    axes = doc.get("axes")
    if not isinstance(axes, dict):
        problems.append("axes: expected an object with keys " + ", ".join(AXES))
        axes = {}
    for ax in set(axes) - set(AXES):
        problems.append(f"axes.{ax}: unknown axis; expected one of {', '.join(AXES)}")
    values = {f: [0.0] * 6 for f in AXIS_FIELDS}
    for i, ax in enumerate(AXES):
        spec = axes.get(ax, {})
        if not isinstance(spec, dict):
            problems.append(f"axes.{ax}: expected an object with amplitude, frequency, phase, offset")
            continue
        for key in set(spec) - set(AXIS_FIELDS):
            problems.append(f"axes.{ax}.{key}: unknown field; allowed: {', '.join(AXIS_FIELDS)}")
        for f in AXIS_FIELDS:
            val = spec.get(f, 0.0)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
                problems.append(f"axes.{ax}.{f}: expected a finite number, found {val!r}")
                continue
            if f == "frequency" and val < 0:
                problems.append(f"axes.{ax}.frequency: expected >= 0 rad/s, found {val}")
            conv = deg and (f == "phase" or (ax in ANGLE_AXES and f in ("amplitude", "offset")))
            values[f][i] = math.radians(val) if conv else float(val)
        if ax in ("phi", "theta"):
            reach = abs(values["offset"][i]) + abs(values["amplitude"][i])
            if reach >= math.radians(85.0):
                problems.append(f"axes.{ax}: |offset| + |amplitude| = {math.degrees(reach):.1f} deg reaches the "
                                "Euler singularity envelope (85 deg)")
    if problems:
        raise TrajectoryError(f"{source}: " + "; ".join(problems))
    return Sinusoid(*(tuple(values[f]) for f in AXIS_FIELDS), name=str(doc.get("name", source)))


# ---- random trajectories from an envelope (issue 12) --------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Envelope:
    """Ranges that random trajectories are drawn from; the defaults are the paper's table's ranges.

    Per axis i (X, Y, Z in m; phi, theta, psi in degrees): |amplitude_i| ~ U[amplitude[i]], with a
    random sign when ``signed`` (the envelope is symmetric: a sign flip is a phase of 180 deg);
    frequency_i ~ U[frequency] (rad/s, one range for all axes); phase_i ~ U[phase] (degrees);
    offset_i ~ U[offset[i]]. With phase and offset 0 (the default) the reference starts at the
    origin, as the paper's maneuvers do, and with velocity (the sinusoids' derivative at t = 0)."""

    amplitude: tuple = ((2.0, 5.0), (2.0, 5.0), (2.0, 5.0), (15.0, 30.0), (15.0, 30.0), (90.0, 360.0))
    frequency: tuple = (0.1, 0.5)
    phase: tuple = (0.0, 0.0)
    offset: tuple = ((0.0, 0.0),) * 6
    signed: bool = True

    def __post_init__(self):
        ranges = [*self.amplitude, self.frequency, self.phase, *self.offset]
        if len(self.amplitude) != 6 or len(self.offset) != 6:
            raise TrajectoryError("envelope: amplitude and offset need one [lo, hi] range per axis (6)")
        for r in ranges:
            if len(r) != 2 or not all(math.isfinite(float(v)) for v in r) or r[0] > r[1]:
                raise TrajectoryError(f"envelope: expected [lo, hi] ranges of finite numbers, lo <= hi, found {r!r}")
        if self.frequency[0] < 0 or any(lo < 0 for lo, _ in self.amplitude):
            raise TrajectoryError("envelope: amplitude and frequency ranges must be >= 0")

    def draw(self, n: int, seed: int = 0, corners=()) -> list[Sinusoid]:
        """n trajectories, the same for the same (n, seed); the k-th does not depend on n. The k-th for
        k in ``corners`` flies the envelope's corner: every |amplitude| and frequency at the top of its
        range (signs and phases drawn as usual), which uniform draws come near but never reach; the
        others are the same with or without ``corners``."""
        rng = np.random.default_rng([seed, 0x454E56])          # "ENV": the draw's own stream
        corners = set(corners)
        out = []
        for k in range(n):
            amp = np.array([rng.uniform(*r) for r in self.amplitude])
            nu = rng.uniform(*self.frequency, 6)
            if k in corners:
                amp, nu = np.array([hi for _, hi in self.amplitude]), np.full(6, self.frequency[1])
            sign = rng.choice([-1.0, 1.0], 6) if self.signed else np.ones(6)
            ph = np.radians(rng.uniform(*self.phase, 6))
            off = np.array([rng.uniform(*r) for r in self.offset])
            amp = amp * sign
            amp[3:], off[3:] = np.radians(amp[3:]), np.radians(off[3:])
            out.append(Sinusoid(tuple(amp), tuple(nu), tuple(ph), tuple(off),
                                name=f"{'corner' if k in corners else 'random'} {seed}:{k}"))
        return out

    def to_dict(self) -> dict:
        return {k: (list(map(list, v)) if k in ("amplitude", "offset") else list(v) if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, doc, source: str = "envelope") -> "Envelope":
        if not isinstance(doc, dict) or set(doc) - {f.name for f in dataclasses.fields(cls)}:
            raise TrajectoryError(f"{source}: expected an object with some of amplitude, frequency, phase, "
                                  f"offset, signed")
        try:
            kw = {k: (tuple(tuple(map(float, r)) for r in v) if k in ("amplitude", "offset")
                      else bool(v) if k == "signed" else tuple(map(float, v))) for k, v in doc.items()}
        except (TypeError, ValueError) as exc:
            raise TrajectoryError(f"{source}: {exc}") from None
        return cls(**kw)

    @classmethod
    def load(cls, path) -> "Envelope":
        return cls.from_dict(read_json(path, "envelope file", TrajectoryError), str(path))


PAPER_ENVELOPE = Envelope()
