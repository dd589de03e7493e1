"""Bit-for-bit comparison of two runs' outputs.

The arrays are (steps x fields) float32; what is compared is the uint32 bit pattern of every value,
so -0.0 != +0.0 and two NaNs are equal only with the same payload. No tolerance anywhere.
"""
from __future__ import annotations

import numpy as np

OUTPUT_FIELDS = tuple([f"w{i}" for i in range(4)] + [f"beta{i}" for i in range(4)])


def as_bits(a) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(a, dtype=np.float32))
    return arr.view(np.uint32)


def compare_bits(a, b, fields=None, max_listed: int = 10) -> dict:
    """Compare two (steps x fields) float32 arrays bit for bit.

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
    names = list(fields) if fields is not None else (
        list(OUTPUT_FIELDS) if ba.shape[1] == len(OUTPUT_FIELDS) else [f"f{i}" for i in range(ba.shape[1])])
    diff = ba[:n] != bb[:n]
    steps, cols = np.nonzero(diff)
    fa, fb = ba.view(np.float32), bb.view(np.float32)
    listed = []
    for s, c in zip(steps[:max_listed], cols[:max_listed]):
        listed.append({"step": int(s), "field": names[c], "a": float(fa[s, c]), "b": float(fb[s, c]),
                       "a_hex": f"0x{int(ba[s, c]):08x}", "b_hex": f"0x{int(bb[s, c]):08x}"})
    mism = int(diff.sum())
    return {"bit_exact": mism == 0 and ba.shape[0] == bb.shape[0], "mismatches": mism,
            "steps_compared": int(n), "shape_a": list(ba.shape), "shape_b": list(bb.shape),
            "first": listed[0] if listed else None, "listed": listed}


def outputs_matrix(result) -> np.ndarray:
    """(steps x 8) float32: w0..w3, beta0..beta3 of a run (LockstepResult or dict with w, beta)."""
    w = np.asarray(result["w"] if isinstance(result, dict) else result.w, dtype=np.float32)
    beta = np.asarray(result["beta"] if isinstance(result, dict) else result.beta, dtype=np.float32)
    return np.concatenate([w, beta], axis=1)


def compare_runs(a, b) -> dict:
    """compare_bits on the actuator commands of two runs."""
    return compare_bits(outputs_matrix(a), outputs_matrix(b), OUTPUT_FIELDS)
