"""The dialect generates (C and Python) and round-trips through pymavlink bit for bit."""
from __future__ import annotations

import struct

import numpy as np

from hil import protocol


def test_dialect_generates_c_and_python(tmp_path):
    out = protocol.generate_c(tmp_path / "mavlink")
    for name in ("tilt_traj", "tilt_traj_ack", "tilt_step_in", "tilt_step_out", "tilt_status"):
        assert (out / "tiltctl" / f"mavlink_msg_{name}.h").is_file()
    assert (out / "common" / "common.h").is_file()
    mod = protocol.load_dialect()
    assert mod.MAVLINK_MSG_ID_TILT_STEP_IN == 42502
    assert mod.MAVLINK_MSG_ID_HEARTBEAT == 0  # common.xml is included


def test_frame_sizes_fit_921600_baud_at_1khz():
    sizes = protocol.frame_sizes()
    assert sizes["TILT_STEP_IN"] == {"payload": 52, "frame": 64}
    assert sizes["TILT_STEP_OUT"] == {"payload": 41, "frame": 53}
    budget = protocol.link_budget(921600, 1000.0)
    assert budget["fits"], budget
    assert budget["bytes_per_period_each_way"] == 92.16


def _special_floats(rng, n):
    bits = rng.integers(0, 2**32, size=n, dtype=np.uint64).astype(np.uint32)
    specials = np.array([0x00000000, 0x80000000, 0x7F800000, 0xFF800000, 0x00000001, 0x807FFFFF,
                         0x7FC00000, 0x7FC12345, 0xFFFFFFFF, 0x3F800000, 0x7F7FFFFF], dtype=np.uint32)
    bits[: len(specials)] = specials
    # Python's struct goes through a double: a signalling NaN would be quieted there (not on the
    # wire), so random signalling NaNs are made quiet; quiet NaN payloads must survive.
    is_nan = ((bits >> 23) & 0xFF) == 0xFF
    is_nan &= (bits & 0x7FFFFF) != 0
    bits[is_nan] |= 0x00400000
    return bits.view(np.float32)


def test_round_trip_bit_exact_including_nan_payloads():
    rng = np.random.default_rng(1)
    tx, rx = protocol.new_mav(255, 190), protocol.new_mav(1, 1)
    for k in range(200):
        vals = _special_floats(rng, 12) if k else _special_floats(rng, 12)
        rng.shuffle(vals)
        frame = protocol.pack_step_in(tx, 4_000_000_000 + k, vals[:6], vals[6:])
        msgs = rx.parse_buffer(frame)
        assert len(msgs) == 1 and msgs[0].get_type() == "TILT_STEP_IN"
        raw = protocol.decode_raw(msgs[0])
        assert int(raw["step"]) == 4_000_000_000 + k
        assert np.array_equal(raw["x"].view(np.uint32), vals[:6].view(np.uint32))
        assert np.array_equal(raw["x_dot"].view(np.uint32), vals[6:].view(np.uint32))
        # the decoded Python floats carry the same bits too
        back = np.array(msgs[0].x + msgs[0].x_dot, dtype=np.float32)
        assert np.array_equal(back.view(np.uint32), vals.view(np.uint32))


def test_step_out_decoded_from_raw_wire_bytes():
    tx, rx = protocol.new_mav(1, 1), protocol.new_mav()
    w = np.array([1.5, -0.0, np.inf, 600.0], np.float32)
    beta = np.frombuffer(struct.pack("<4I", 0x7FC00001, 0x00000001, 0x80000000, 0x3E99999A), np.float32)
    msg = tx.tilt_step_out_encode(7, [float(v) for v in w], [float(v) for v in beta], 12345, -10)
    frame = msg.pack(tx)
    m = rx.parse_buffer(frame)[0]
    r = protocol.decode_raw(m)
    assert r["step"] == 7 and r["cost"] == 12345 and r["status"] == -10
    assert np.array_equal(r["w"].view(np.uint32), w.view(np.uint32))
    assert np.array_equal(r["beta"].view(np.uint32), beta.view(np.uint32))


def test_trailing_zero_truncation_is_refilled():
    tx, rx = protocol.new_mav(), protocol.new_mav()
    frame = protocol.pack_step_in(tx, 3, np.ones(6), np.zeros(6))
    assert len(frame) < 64  # MAVLink v2 trims trailing zero bytes
    r = protocol.decode_raw(rx.parse_buffer(frame)[0])
    assert np.array_equal(r["x_dot"], np.zeros(6, np.float32))


def test_bad_crc_is_rejected_by_pymavlink():
    tx, rx = protocol.new_mav(), protocol.new_mav()
    frame = bytearray(protocol.pack_step_in(tx, 3, np.ones(6), np.ones(6)))
    frame[20] ^= 0x40
    msgs = rx.parse_buffer(bytes(frame)) or []
    assert all(m.get_type() == "BAD_DATA" for m in msgs)
