"""Bit-for-bit comparison of two runs' outputs: the whole command of every step.

What is compared is the 32-bit pattern of every field: the float32 rotor speeds w0..w3 and hedral
angles beta0..beta3 (so -0.0 != +0.0 and two NaNs are equal only with the same payload) and the
step's status (tilt_status_t, an int32). No tolerance anywhere. The first mismatch in step order
names its step and field.

The validity envelope's flag is part of the status (TILT_OUTSIDE_ENVELOPE 2, TILT_OUTSIDE_ENVELOPE_SAFE
-4: firmware_c/tilt_ctl_api.h), so a step flagged on one side and not on the other is a mismatch like
any other. ``envelope_counts`` counts the flagged steps of a run and checks them against the firmware's
own counter (TILT_STATUS.outside_envelope).
"""
from __future__ import annotations

import numpy as np

FLOAT_FIELDS = tuple([f"w{i}" for i in range(4)] + [f"beta{i}" for i in range(4)])
OUTPUT_FIELDS = FLOAT_FIELDS + ("status",)
OUTSIDE_STATUSES = (2, -4)      # TILT_OUTSIDE_ENVELOPE (flying on), TILT_OUTSIDE_ENVELOPE_SAFE


def as_bits(a) -> np.ndarray:
    """The uint32 bit patterns of ``a``: uint32 arrays as they are, anything else as float32."""
    arr = np.asarray(a)
    if arr.dtype == np.uint32:
        return np.ascontiguousarray(arr)
    return np.ascontiguousarray(arr, dtype=np.float32).view(np.uint32)


def _value(bits: int, field: str):
    """A field's value from its bit pattern: the status as an integer, the rest as float32."""
    if field == "status":
        return int(np.uint32(bits).view(np.int32))
    return float(np.uint32(bits).view(np.float32))


def compare_bits(a, b, fields=None, max_listed: int = 10) -> dict:
    """Compare two (steps x fields) arrays bit for bit (float32 values, or uint32 bit patterns).

    Returns {bit_exact, mismatches, steps_compared, shape_a, shape_b, first, listed} where first is
    None or {step, field, a, b, a_hex, b_hex} for the first mismatch in step order, and listed holds
    up to max_listed mismatches in the same form. Arrays of different shapes compare on their common
    steps and are never bit_exact.
    """
    ba, bb = as_bits(a), as_bits(b)
    if ba.ndim == 1:
        ba = ba[:, None]
    if bb.ndim == 1:
        bb = bb[:, None]
    if ba.shape[1] != bb.shape[1]:
        raise ValueError(f"field counts differ: {ba.shape} vs {bb.shape}")
    n = min(ba.shape[0], bb.shape[0])
    if fields is not None:
        names = list(fields)
    elif ba.shape[1] == len(FLOAT_FIELDS):
        names = list(FLOAT_FIELDS)
    else:
        names = [f"f{i}" for i in range(ba.shape[1])]
    diff = ba[:n] != bb[:n]
    steps, cols = np.nonzero(diff)
    listed = []
    for s, c in zip(steps[:max_listed], cols[:max_listed]):
        listed.append({"step": int(s), "field": names[c], "a": _value(ba[s, c], names[c]),
                       "b": _value(bb[s, c], names[c]),
                       "a_hex": f"0x{int(ba[s, c]):08x}", "b_hex": f"0x{int(bb[s, c]):08x}"})
    mism = int(diff.sum())
    return {"bit_exact": mism == 0 and ba.shape[0] == bb.shape[0], "mismatches": mism,
            "steps_compared": int(n), "shape_a": list(ba.shape), "shape_b": list(bb.shape),
            "first": listed[0] if listed else None, "listed": listed}


def _field(result, name):
    return result[name] if isinstance(result, dict) else getattr(result, name)


def outputs_matrix(result) -> np.ndarray:
    """(steps x 9) uint32: the bits of w0..w3, beta0..beta3 and the status of every step of a run
    (a LockstepResult, or a dict with w, beta, status)."""
    w = as_bits(np.asarray(_field(result, "w"), dtype=np.float32))
    beta = as_bits(np.asarray(_field(result, "beta"), dtype=np.float32))
    status = np.asarray(_field(result, "status")).astype(np.int32).view(np.uint32)
    return np.concatenate([w, beta, status[:, None]], axis=1)


def command_bits(w, beta, status) -> np.ndarray:
    """One step's whole command as 9 uint32 bit patterns (the row outputs_matrix has for it)."""
    return np.concatenate([as_bits(np.asarray(w, np.float32)), as_bits(np.asarray(beta, np.float32)),
                           np.asarray([status], np.int32).view(np.uint32)])


def compare_step(step: int, a, b) -> dict | None:
    """One step's commands ``a`` and ``b`` (each (w, beta, status)) bit for bit, for checks made as the
    flight goes (tiltctl soak keeps no per-step record): None when equal, else the first mismatching
    field in compare_bits' form, at ``step``."""
    ba, bb = command_bits(*a), command_bits(*b)
    if np.array_equal(ba, bb):
        return None
    first = compare_bits(ba[None, :], bb[None, :], OUTPUT_FIELDS, max_listed=1)["first"]
    return {**first, "step": int(step)}


def compare_runs(a, b) -> dict:
    """compare_bits on the whole command of every step of two runs: w, beta and status."""
    return compare_bits(outputs_matrix(a), outputs_matrix(b), OUTPUT_FIELDS)


def envelope_counts(result) -> dict:
    """The steps of a run (a LockstepResult) whose status says the state was outside the training
    envelope, their fraction, and the target's own count of them (TILT_STATUS.outside_envelope after
    the run, less the one before it when there is one; None for the in-process SIL, which has no
    firmware) with ``outside_envelope_match``: the two counts agree (None when there is no target count)."""
    status = np.asarray(_field(result, "status")).astype(np.int32)
    n = int(np.isin(status, OUTSIDE_STATUSES).sum())
    after = getattr(result, "link_status", None) or {}
    before = (getattr(result, "recoveries", None) or {}).get("target_before") or {}
    target = None
    if "outside_envelope" in after:
        target = int(after["outside_envelope"]) - int(before.get("outside_envelope", 0))
    return {"outside_envelope_steps": n, "outside_envelope_fraction": n / len(status) if len(status) else 0.0,
            "outside_envelope_target": target, "outside_envelope_match": None if target is None else target == n}
