"""The PDP data sets: flights of the exact-model SMC logged at 10 Hz, in one of two designs.

* ``collect_envelope`` (the default, issue 12): many short flights on random trajectories drawn from
  the paper's envelope (tiltctl.vehicle.trajectory.Envelope), half of them on the challenged plant,
  split by flight (``EnvelopeDesign``: 50 flights x 20 s = 10,000 samples, the paper's budget).  Nets
  trained on the paper's five curves diverge on most random trajectories of the same envelope (79 and
  65 of 100 for the MLP and the LSTM); trained on this design, none of 100 (nominal or challenged).
* ``collect`` (``--design paper``): the paper's five maneuvers, described below.

Either flies a vehicle (``--vehicle``; meta["vehicle"], the nominal one by default): the labels a and
G stay the nominal model's, "xbar_ddot" is what that vehicle measured.

Format (version 1): a directory with ``dataset.npz`` (arrays, one row per logged sample) and
``dataset.json`` (metadata: format version, field list with shapes and units, vehicle parameters,
controller, challenges and seeds, sample counts per maneuver and split, code version).

The paper flies each maneuver for 200 s with a 0.1 s log step ("10,000 samples"), but its table's
per-maneuver counts (2000, 5000, 1000, 1000, 1000) cannot come from 200 s at 0.1 s (2000 each).  We
keep all 2000 samples of every maneuver: 10,000 in total, the paper's total; maneuvers 1-3 are the
training split (6000), 4 validation (2000), 5 test (2000).  The PDP training then uses every other
training sample ("half the number of data points").
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path

import numpy as np

from tiltctl import __version__
from tiltctl.vehicle import model, sim, trajectory
from tiltctl.vehicle.params import NOMINAL
from tiltctl.vehicle.plant import Challenges
from tiltctl.vehicle.vehicles import NOMINAL_VEHICLE

FORMAT_VERSION = 1
FIELDS = {   # name: (shape per sample, unit/meaning)
    "t": ((), "s, time of the sample within its flight"),
    "maneuver": ((), "maneuver number 1..5"),
    "x": ((12,), "state [X Y Z phi theta psi, rates] (m, rad, m/s, rad/s)"),
    "xd": ((6,), "reference x_bar_d"),
    "xd_dot": ((6,), "reference rate"),
    "xd_ddot": ((6,), "reference acceleration"),
    "u": ((8,), "commands [w1..w4 rad/s, beta1..beta4 rad]"),
    "v": ((8,), "virtual inputs of the commands [w^2 sin beta, w^2 cos beta]"),
    "xbar_ddot": ((6,), "true x_bar_ddot of the plant under the applied commands"),
    "a": ((6,), "exact a(x) of the nominal model"),
    "G": ((6, 8), "exact G(x) of the nominal model"),
}
SPLITS = ("train", "validation", "test")
# The paper design flies the paper's experiment: the paper's law, no slew plan in the allocation
# (tiltctl.control.smc). Under the slew-aware law the same maneuvers fly other rates, and the MLP
# a-net trained on them missed the paper's test MAE (issue 25 part 6: the reproduce data stage's
# 200 s maneuvers, default training, a-net test MAE 0.0297 under the slew-aware law and 0.0121 under
# this one, against the paper's 0.0155).
PAPER_DESIGN_SLEW = 0.0


class DatasetError(ValueError):
    """A data set file is missing, of another version or incomplete; the message says what to do."""


@dataclasses.dataclass
class Dataset:
    arrays: dict
    meta: dict

    @property
    def splits(self) -> dict:
        out = {}
        for split in SPLITS:
            mans = [m for m, use in self.meta["usage"].items() if use == split]
            mask = np.isin(self.arrays["maneuver"], [int(m) for m in mans])
            out[split] = {k: v[mask] for k, v in self.arrays.items()}
        return out


def _log_parts(parts: dict, flight: int, lg: dict) -> None:
    """Append one flight's log (sim.FlightResult.log) to the data set's columns."""
    n = len(lg["t"])
    a, g = model.affine(lg["x"])
    parts["t"].append(lg["t"])
    parts["maneuver"].append(np.full(n, flight))
    parts["x"].append(lg["x"])
    parts["xd"].append(lg["ref"][:, :6])
    parts["xd_dot"].append(lg["ref"][:, 6:12])
    parts["xd_ddot"].append(lg["ref"][:, 12:])
    parts["u"].append(lg["u"])
    parts["v"].append(model.virtual_inputs(lg["u"]))
    parts["xbar_ddot"].append(lg["xbar_ddot"])
    parts["a"].append(a)
    parts["G"].append(g)


def vehicle_record(vehicle) -> dict:
    """meta["vehicle"]: the vehicle the flights flew (the nominal one when None)."""
    return (vehicle or NOMINAL_VEHICLE).record()


def from_vehicle(meta: dict) -> bool:
    """Whether a data set's flights flew another vehicle than the nominal model (its a and G labels,
    the nominal model's, are then not the truth: train on the measured accelerations)."""
    v = meta.get("vehicle")
    return v is not None and v.get("params") != NOMINAL.to_dict()


def actuation_error_flights(meta: dict) -> list[int] | None:
    """The flights of a data set that flew with actuation errors, whose logged commands (and so v) are
    not the applied ones: the envelope design's challenged flights; None when every flight did (a
    paper-design set collected with them); [] for none (or flight logs, which record no challenges)."""
    if "challenged_flights" in meta:
        return list(meta["challenged_flights"])
    return None if "actuation-error" in meta.get("challenges", []) else []


def collect(controller, duration: float = 200.0, log_dt: float = 0.1, challenges: Challenges = Challenges(),
            seed: int = 1, dt: float = 1e-3, progress: bool = False, controller_name: str = "smc") -> Dataset:
    """Fly the five maneuvers (one batch) and log every ``log_dt`` seconds (on challenges.vehicle)."""
    log_every = int(round(log_dt / dt))
    mans = [1, 2, 3, 4, 5]
    results, wall = sim.simulate(controller, [trajectory.maneuver(m) for m in mans], [seed] * 5, duration,
                                 challenges, dt=dt, log_every=log_every, progress=progress)
    parts = {k: [] for k in FIELDS}
    for m, r in zip(mans, results):
        if r.diverged:
            raise RuntimeError(f"maneuver {m} diverged at t = {r.t_diverge:.2f} s while collecting data")
        _log_parts(parts, m, r.log)
    arrays = {k: np.concatenate(v) for k, v in parts.items()}
    arrays["maneuver"] = arrays["maneuver"].astype(np.int64)
    counts = {str(m): int(np.sum(arrays["maneuver"] == m)) for m in mans}
    meta = {
        "format_version": FORMAT_VERSION, "tiltctl_version": __version__,
        "fields": {k: {"shape": list(s), "unit": u} for k, (s, u) in FIELDS.items()},
        "params": NOMINAL.to_dict(), "vehicle": vehicle_record(challenges.vehicle),
        "controller": controller_name, "slew_dps": getattr(controller, "slew_dps", None),
        "challenges": challenges.names,
        "seed": seed, "duration_s": duration, "log_dt_s": log_dt, "control_dt_s": dt,
        "usage": {str(m): trajectory.MANEUVER_USAGE[m] for m in mans},
        "samples_per_maneuver": counts,
        "samples_per_split": {s: sum(c for m, c in counts.items() if trajectory.MANEUVER_USAGE[int(m)] == s)
                              for s in SPLITS},
        "tt_mae_per_maneuver": {str(m): r.tt_mae for m, r in zip(mans, results)},
        "collect_wall_s": wall, "design": {"kind": "paper"},
    }
    meta["content_sha256"] = content_hash(arrays)
    return Dataset(arrays, meta)


@dataclasses.dataclass(frozen=True)
class EnvelopeDesign:
    """An identification design that covers the trajectory envelope.

    ``flights`` random trajectories (Envelope.draw(flights, draw_seed)) of ``duration`` s each, logged
    every ``log_dt`` s: flights * duration / log_dt samples (default 50 x 20 s at 10 Hz = 10,000, the
    paper's budget).  Every ``challenged_every``-th flight flies the challenged plant (its own seed,
    draw_seed + flight index), the others the nominal one, so the states include disturbed ones.
    Whole flights go to the splits (interleaved, 80 / 10 / 10 %), so validation and test are
    trajectories the nets never saw.  The "maneuver" column holds the flight number (1..flights),
    meta["usage"] its split.  The evaluation (tiltctl evaluate) draws with other seeds (0 by default).

    The first ``corners`` training flights fly the envelope's corner (Envelope.draw's ``corners``:
    every amplitude and frequency at the top of its range; with challenged_every 2, one nominal and
    one challenged; None: 2, or every training flight when there are fewer). Uniform draws never reach the top: without them the training box (the PDP's
    validity envelope) stopped about 0.5 deg short of the 30 deg roll and pitch amplitudes, and the
    paper's test maneuver, which flies them, was flagged outside on its peaks."""

    flights: int = 50
    duration: float = 20.0
    log_dt: float = 0.1
    draw_seed: int = 1000
    challenged_every: int = 2
    split: tuple = (0.8, 0.1, 0.1)
    corners: int | None = None

    def __post_init__(self):
        if not (isinstance(self.flights, int) and self.flights >= 3):
            raise ValueError(f"flights: expected an integer >= 3 (one per split at least), found {self.flights!r}")
        n_train = len(self.corner_candidates())
        if self.corners is None:
            object.__setattr__(self, "corners", min(2, n_train))
        if not (isinstance(self.corners, int) and 0 <= self.corners <= n_train):
            raise ValueError(f"corners: expected an integer from 0 to the {n_train} training flights, "
                             f"found {self.corners!r}")
        if not (self.duration > 0 and self.log_dt > 0 and self.duration >= self.log_dt):
            raise ValueError(f"duration, log_dt: expected positive seconds, duration >= log_dt, found "
                             f"{self.duration!r}, {self.log_dt!r}")

    @property
    def samples(self) -> int:
        return self.flights * int(round(self.duration / self.log_dt))

    def corner_candidates(self) -> list[int]:
        return [i for i in range(self.flights) if split_of(i, self.flights, self.split) == "train"]

    def corner_flights(self) -> list[int]:
        """The flights (0-based) that fly the envelope's corner: the first ``corners`` training ones."""
        return self.corner_candidates()[:self.corners]


def split_of(i: int, n: int, fractions) -> str:
    """Flight i of n -> its split, interleaved so that every split spreads over the draw."""
    n_val, n_test = max(1, round(fractions[1] * n)), max(1, round(fractions[2] * n))
    step_v, step_t = n / n_val, n / n_test
    val = {int(k * step_v + step_v / 3) for k in range(n_val)}
    test = {int(k * step_t + 2 * step_t / 3) for k in range(n_test)} - val
    return "validation" if i in val else "test" if i in test else "train"


def collect_envelope(controller, design: EnvelopeDesign = EnvelopeDesign(), envelope=None, dt: float = 1e-3,
                     progress: bool = False, controller_name: str = "smc", vehicle=None) -> Dataset:
    """Fly ``design`` (nominal flights in one batch, challenged ones in another) and log them;
    ``vehicle`` (tiltctl.vehicle.vehicles.Vehicle): the vehicle every flight flies (None: nominal)."""
    envelope = envelope or trajectory.PAPER_ENVELOPE
    trajs = envelope.draw(design.flights, design.draw_seed, corners=design.corner_flights())
    log_every = int(round(design.log_dt / dt))
    challenged = [design.challenged_every > 0 and i % design.challenged_every == design.challenged_every - 1
                  for i in range(design.flights)]
    parts = {k: [] for k in FIELDS}
    tt, wall = {}, 0.0
    for flag in (False, True):
        idx = [i for i, c in enumerate(challenged) if c == flag]
        if not idx:
            continue
        res, w = sim.simulate(controller, [trajs[i] for i in idx], [design.draw_seed + i for i in idx],
                              design.duration, Challenges.parse(None, all_on=flag, vehicle=vehicle), dt=dt,
                              log_every=log_every,
                              progress=progress)
        wall += w
        for i, r in zip(idx, res):
            if r.diverged:
                raise RuntimeError(f"flight {i + 1} ({r.trajectory}) diverged at t = {r.t_diverge:.2f} s "
                                   "while collecting data")
            tt[str(i + 1)] = r.tt_mae
            _log_parts(parts, i + 1, r.log)
    order = np.argsort(np.concatenate(parts["maneuver"]), kind="stable")
    arrays = {k: np.concatenate(v)[order] for k, v in parts.items()}
    arrays["maneuver"] = arrays["maneuver"].astype(np.int64)
    usage = {str(i + 1): split_of(i, design.flights, design.split) for i in range(design.flights)}
    counts = {m: int(np.sum(arrays["maneuver"] == int(m))) for m in usage}
    meta = {
        "format_version": FORMAT_VERSION, "tiltctl_version": __version__,
        "fields": {k: {"shape": list(s), "unit": u} for k, (s, u) in FIELDS.items()},
        "params": NOMINAL.to_dict(), "vehicle": vehicle_record(vehicle), "controller": controller_name,
        "slew_dps": getattr(controller, "slew_dps", None),   # the collecting SMC's allocation (0: the paper's law)
        "design": {**dataclasses.asdict(design), "kind": "envelope"}, "envelope": envelope.to_dict(),
        "challenges": Challenges.parse(None, all_on=True).names,
        "challenged_flights": [i + 1 for i, c in enumerate(challenged) if c],
        "corner_flights": [i + 1 for i in design.corner_flights()],
        "seed": design.draw_seed, "duration_s": design.duration, "log_dt_s": design.log_dt, "control_dt_s": dt,
        "usage": usage, "samples_per_maneuver": counts,
        "samples_per_split": {s: sum(c for m, c in counts.items() if usage[m] == s) for s in SPLITS},
        "tt_mae_per_maneuver": tt, "collect_wall_s": wall,
    }
    meta["content_sha256"] = content_hash(arrays)
    return Dataset(arrays, meta)


def content_hash(arrays: dict) -> str:
    h = hashlib.sha256()
    for k in sorted(arrays):
        h.update(k.encode())
        h.update(np.ascontiguousarray(arrays[k]).tobytes())
    return h.hexdigest()


def save(ds: Dataset, out_dir) -> Path:
    """Write atomically (temporary names, then rename) so an interrupted run leaves no corrupt set."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tmp_npz = out / f".dataset.npz.tmp{os.getpid()}"
    with open(tmp_npz, "wb") as fh:
        np.savez_compressed(fh, **ds.arrays)
    tmp_json = out / f".dataset.json.tmp{os.getpid()}"
    tmp_json.write_text(json.dumps(ds.meta, indent=1))
    os.replace(tmp_npz, out / "dataset.npz")
    os.replace(tmp_json, out / "dataset.json")
    return out


def load(path) -> Dataset:
    """Read a data set directory; a missing file, another format version or a missing field is an
    error naming the file and what to do."""
    path = Path(path)
    meta_file, npz_file = path / "dataset.json", path / "dataset.npz"
    hint = "run `tiltctl collect --out DIR` to make one"
    if not path.is_dir():
        raise DatasetError(f"{path}: no such data set directory; {hint}")
    for f in (meta_file, npz_file):
        if not f.is_file():
            raise DatasetError(f"{f}: missing; {hint}")
    try:
        meta = json.loads(meta_file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{meta_file}: not valid JSON ({exc}); {hint}") from None
    version = meta.get("format_version") if isinstance(meta, dict) else None
    if version != FORMAT_VERSION:
        raise DatasetError(f"{meta_file}: format version {version!r}, this tiltctl reads version "
                           f"{FORMAT_VERSION}; re-collect the data with this version ({hint})")
    for key in ("usage", "params"):
        if key not in meta:
            raise DatasetError(f"{meta_file}: field '{key}' missing; {hint}")
    try:
        with np.load(npz_file, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:   # zipfile/pickle/OSError variants: all mean a corrupt file
        raise DatasetError(f"{npz_file}: cannot be read ({exc.__class__.__name__}: {exc}); {hint}") from None
    missing = [k for k in FIELDS if k not in arrays]
    if missing:
        raise DatasetError(f"{npz_file}: field(s) {', '.join(missing)} missing; {hint}")
    n = len(arrays["t"])
    for k, (shape, _) in FIELDS.items():
        if arrays[k].shape != (n, *shape):
            raise DatasetError(f"{npz_file}: field '{k}' has shape {arrays[k].shape}, expected {(n, *shape)}")
    return Dataset(arrays, meta)
