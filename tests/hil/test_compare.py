"""The bit-for-bit comparator."""
from __future__ import annotations

import numpy as np
import pytest

from hil.compare import compare_bits


def test_identical_runs_are_bit_exact():
    a = np.random.default_rng(0).standard_normal((100, 8)).astype(np.float32)
    r = compare_bits(a, a.copy())
    assert r["bit_exact"] and r["mismatches"] == 0 and r["first"] is None


def test_reports_first_mismatch_with_hex_bits():
    a = np.zeros((5, 8), np.float32)
    b = a.copy()
    b[3, 6] = np.nextafter(np.float32(0), np.float32(1))
    b[4, 0] = 1.0
    r = compare_bits(a, b)
    assert not r["bit_exact"] and r["mismatches"] == 2
    assert r["first"] == {"step": 3, "field": "beta2", "a": 0.0, "b": float(b[3, 6]),
                          "a_hex": "0x00000000", "b_hex": "0x00000001"}


def test_signed_zero_and_nan_payloads_are_compared_by_bits():
    a = np.array([[0.0], [np.nan]], np.float32)
    b = np.array([[-0.0], [np.nan]], np.float32)
    r = compare_bits(a, b)
    assert r["mismatches"] == 1 and r["first"]["b_hex"] == "0x80000000"
    c = np.frombuffer(np.array([0x7FC00000, 0x7FC00001], np.uint32).tobytes(), np.float32).reshape(2, 1)
    d = np.frombuffer(np.array([0x7FC00000, 0x7FC00000], np.uint32).tobytes(), np.float32).reshape(2, 1)
    assert compare_bits(c, d)["mismatches"] == 1


def test_length_difference_is_not_bit_exact():
    a = np.zeros((5, 8), np.float32)
    r = compare_bits(a, a[:4])
    assert r["mismatches"] == 0 and not r["bit_exact"] and r["steps_compared"] == 4


def _run(n=6, status=0):
    return {"w": np.full((n, 4), 640.0, np.float32), "beta": np.zeros((n, 4), np.float32),
            "status": np.full(n, status, np.int8)}


def test_runs_compare_the_status_of_every_step():
    """Same w and beta, one status differs: not bit exact, and the first mismatch names the field."""
    from hil.compare import compare_runs
    a, b = _run(), _run()
    assert compare_runs(a, b)["bit_exact"]
    b["status"][4] = 1                       # saturated instead of ok
    r = compare_runs(a, b)
    assert not r["bit_exact"] and r["mismatches"] == 1
    assert r["first"] == {"step": 4, "field": "status", "a": 0, "b": 1, "a_hex": "0x00000000",
                          "b_hex": "0x00000001"}
    c = _run(status=-1)                      # a negative status keeps its sign in the report
    assert compare_runs(a, c)["first"]["b"] == -1


def test_compare_step_sees_a_status_only_difference():
    """The check the soak makes at every step: the whole command, the status included. Equal bits:
    None; the same w and beta with another status (flagged outside the envelope, the safe output):
    the status, by value and bits; a w or beta one ulp off: that field."""
    from hil.compare import compare_step
    w, beta = np.full(4, 640.0, np.float32), np.linspace(-0.1, 0.2, 4).astype(np.float32)
    assert compare_step(7, (w, beta, 0), (w.copy(), beta.copy(), 0)) is None
    assert compare_step(7, (w, beta, 2), (w, beta, 2)) is None
    for a, b in ((0, 2), (2, -4), (-4, 2), (0, 1)):
        assert compare_step(9, (w, beta, a), (w, beta, b)) == {
            "step": 9, "field": "status", "a": a, "b": b, "a_hex": f"0x{a & 0xFFFFFFFF:08x}",
            "b_hex": f"0x{b & 0xFFFFFFFF:08x}"}
    for i, field in ((0, "w0"), (3, "w3")):
        w2 = w.copy()
        w2[i] = np.nextafter(w2[i], np.float32(np.inf))
        r = compare_step(3, (w, beta, 0), (w2, beta, 0))
        assert r["field"] == field and r["step"] == 3 and r["b"] == float(w2[i])
    b2 = beta.copy()
    b2[3] = -b2[3]
    assert compare_step(4, (w, beta, 5), (w, b2, 6))["field"] == "beta3"   # the first field in order


def test_envelope_counts_against_the_targets_own_count():
    """The steps flagged outside (flying on: 2, the safe output: -4; no other status), their fraction,
    and the target's TILT_STATUS count less the one before the run; no target count: no match."""
    from types import SimpleNamespace
    from hil.compare import envelope_counts
    status = np.array([0, 2, -4, 1, -1, 2, 3, -3, 2, 0], np.int8)
    sil = envelope_counts(SimpleNamespace(status=status))
    assert sil == {"outside_envelope_steps": 4, "outside_envelope_fraction": 0.4, "outside_envelope_target": None,
                   "outside_envelope_match": None}
    run = SimpleNamespace(status=status, link_status={"outside_envelope": 11},
                          recoveries={"target_before": {"outside_envelope": 7}})
    assert envelope_counts(run)["outside_envelope_target"] == 4 and envelope_counts(run)["outside_envelope_match"] is True
    run.recoveries = {"target_before": {"outside_envelope": 6}}
    assert envelope_counts(run)["outside_envelope_match"] is False
    run.recoveries = {}                                   # no count before the run: counted from 0
    assert (envelope_counts(run)["outside_envelope_target"], envelope_counts(run)["outside_envelope_match"]) == (11, False)
    run.link_status = {"outside_envelope": 4}
    assert envelope_counts(run)["outside_envelope_match"] is True
    empty = envelope_counts(SimpleNamespace(status=np.zeros(0, np.int8)))
    assert empty["outside_envelope_steps"] == 0 and empty["outside_envelope_fraction"] == 0.0


def test_one_dimensional_and_other_widths_name_their_fields():
    """A 1-D array is one field per step (f0); arrays of another width than 8 name theirs f0, f1, ...
    (here fewer steps than fields); the fields given name them."""
    a = np.zeros(5, np.float32)
    b = a.copy()
    b[3] = 1.0
    r = compare_bits(a, b)
    assert r["mismatches"] == 1 and r["first"]["field"] == "f0" and r["first"]["step"] == 3 and r["shape_a"] == [5, 1]
    c, d = np.zeros((2, 3), np.float32), np.zeros((2, 3), np.float32)
    d[1, 2] = -0.0
    assert compare_bits(c, d)["first"]["field"] == "f2"
    assert compare_bits(c, d, fields=["x", "y", "z"])["first"]["field"] == "z"
    with pytest.raises(ValueError, match="field counts differ"):
        compare_bits(c, np.zeros((2, 4), np.float32))
