"""Flight logs in the formats flight stacks write (issue 17): PX4 ULog, ArduPilot DataFlash and MAVLink
.tlog. Frame and unit conversions against known values and the vehicle model; the resampling rule;
the writers read back by the libraries (pyulog, pymavlink's DFReader); `tiltctl train pdp --logs`;
damaged and foreign logs through the CLI (one line, exit 2)."""
import json
import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from damage import damage, damaged

from tiltctl.app import cli
from tiltctl.learning.logs import common as logs_common
from tiltctl.learning.logs import dataflash, flights, formats, mapping, resample, ulog
from tiltctl.vehicle import model

DEG = math.pi / 180
FORMATS = ("tlog", "ulg", "bin")


# ---- frames and units ----------------------------------------------------------------------------

def axis_quat(axis: int, angle: float) -> np.ndarray:
    q = np.zeros(4)
    q[0], q[1 + axis] = math.cos(angle / 2), math.sin(angle / 2)
    return q


def qmul(a, b) -> np.ndarray:
    """Hamilton product [w, x, y, z] (written out here, independent of mapping.py)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


@pytest.mark.parametrize("q, euler_deg", [
    ([1, 0, 0, 0], (0, 0, 0)),
    ([math.cos(15 * DEG), math.sin(15 * DEG), 0, 0], (30, 0, 0)),          # roll 30
    ([math.cos(10 * DEG), 0, math.sin(10 * DEG), 0], (0, 20, 0)),          # pitch 20
    ([math.sqrt(0.5), 0, 0, math.sqrt(0.5)], (0, 0, 90)),                   # yaw 90: facing east in NED
    ([0, 0, 0, 1], (0, 0, 180)),                                            # yaw 180 (the (-pi, pi] end)
    ([-math.sqrt(0.5), 0, 0, math.sqrt(0.5)], (0, 0, -90)),                 # -q: the same rotation as q
])
def test_quaternion_to_zyx_euler_known_values(q, euler_deg):
    assert np.allclose(mapping.quat_to_euler(np.array(q, float)), np.radians(euler_deg), atol=1e-12)


def test_quaternion_to_euler_is_the_zyx_rotation_of_the_model():
    """q = qz(yaw) qy(pitch) qx(roll) -> (roll, pitch, yaw), and its matrix is model.rotation's."""
    rng = np.random.default_rng(0)
    for _ in range(50):
        eta = np.r_[rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)]
        q = qmul(qmul(axis_quat(2, eta[2]), axis_quat(1, eta[1])), axis_quat(0, eta[0]))
        assert np.allclose(mapping.quat_to_euler(q * 3.0), eta, atol=1e-9)      # normalised first
        assert np.allclose(mapping.euler_to_quat(eta), q if q[0] >= 0 else -q, atol=1e-12)


def test_ned_frd_to_z_up_flu():
    assert np.array_equal(mapping.ned_to_ours(np.array([1.0, 2.0, 3.0])), [1.0, -2.0, -3.0])  # 3 m down = Z -3
    # facing east (NED yaw +90) is facing -Y in our Z-up, Y-left frame; nose up (NED pitch +) is theta < 0
    assert np.allclose(mapping.euler_ned_to_ours(np.radians([10, 20, 90])), np.radians([10, -20, -90]))
    rng = np.random.default_rng(1)
    T = np.diag([1.0, -1.0, -1.0])
    for _ in range(50):          # R_ours = T R_NED T: the Euler map is the rotation seen from the flipped frames
        eta_ned = np.r_[rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)]
        r_ned = np.array(ca.DM(model.rotation(ca.DM(eta_ned))))
        r_ours = np.array(ca.DM(model.rotation(ca.DM(mapping.euler_ned_to_ours(eta_ned)))))
        assert np.allclose(r_ours, T @ r_ned @ T, atol=1e-12)


def test_body_rates_and_euler_rates_use_the_models_w():
    assert np.allclose(mapping.body_rates_to_euler_rates(np.radians([90.0, 0, 0]), np.array([0.0, 1.0, 0.0])),
                       [0, 0, 1], atol=1e-12)       # rolled 90 deg: a body pitch rate is a yaw rate
    rng = np.random.default_rng(2)
    for _ in range(50):
        eta, eta_dot = np.r_[rng.uniform(-1, 1, 2), rng.uniform(-3, 3)], rng.uniform(-2, 2, 3)
        w = np.array(ca.DM(model.euler_rate_matrix(ca.DM(eta))))
        omega = mapping.euler_rates_to_body_rates(eta, eta_dot)
        assert np.allclose(omega, w @ eta_dot, atol=1e-12)
        assert np.allclose(mapping.body_rates_to_euler_rates(eta, omega), eta_dot, atol=1e-12)


def test_yaw_is_unwrapped_and_pwm_maps_back():
    wrapped = np.radians([170.0, 179.0, -179.0, -170.0, 10.0])
    assert np.allclose(np.degrees(mapping.unwrap_angle(wrapped)), [170, 179, 181, 190, 370])
    assert np.allclose(mapping.unwrap_angle(np.radians([350.0, 355.0])), np.radians([-10.0, -5.0]))  # ATT's 0..360
    omap = mapping.OutputMap()
    u = np.array([[0.0, 600.0, 1200.0, 900.0, -math.pi / 2, 0.0, math.pi / 2, 0.3]])
    assert np.allclose(omap.to_pwm(u), [[1000, 1500, 2000, 1750, 1000, 1500, 2000, 1500 + 0.3 / math.pi * 1000]])
    assert np.allclose(omap.from_pwm(omap.to_pwm(u)), u)
    with pytest.raises(ValueError, match="PWM ranges"):
        mapping.OutputMap(pwm_min=(2000.0,) * 8)


# ---- the resampling rule -------------------------------------------------------------------------

def test_states_are_interpolated_commands_held_onto_the_attitude_clock():
    clock = np.arange(0.0, 1.0, 0.01)                       # 100 Hz attitude
    pos_t = np.arange(0.0, 1.0001, 0.04)                    # 25 Hz position: a linear ramp
    cmd_t = np.arange(0.005, 1.0, 0.02)                     # 50 Hz commands, offset by half a tick
    t, v = resample.onto_clock(clock, clock[:, None], {"pos": (pos_t, 2.0 * pos_t)}, {"u": (cmd_t, cmd_t)})
    assert np.allclose(v["pos"][:, 0], 2.0 * t)                         # linear: interpolated exactly
    j = np.searchsorted(cmd_t, t, side="right") - 1                       # the last command at or before
    assert np.array_equal(v["u"][:, 0], cmd_t[j])
    assert t[0] == 0.01                                                   # no command before 0.005: dropped
    assert len(t) == len(clock) - 1


def test_a_dropout_is_never_bridged_and_cuts_segments():
    clock = np.arange(0.0, 2.0, 0.01)
    pos_t = np.r_[np.arange(0.0, 0.8, 0.02), np.arange(1.2, 2.0, 0.02)]   # 0.4 s without position
    t, _ = resample.onto_clock(clock, clock[:, None], {"pos": (pos_t, pos_t)}, {})
    assert not np.any((t > 0.78 + 1e-9) & (t < 1.2 - 1e-9))             # gap > 3 median intervals: dropped
    segs = resample.segments(t)
    assert len(segs) == 2 and t[segs[0][-1]] < 0.8 <= 1.2 <= t[segs[1][0]]


def test_samples_are_ordered_and_the_last_of_equal_timestamps_kept():
    t, v = resample.clean_times(np.array([0.2, 0.1, 0.1, np.nan, 0.3]), np.array([2.0, 1.0, 1.5, 9.0, 3.0]), "x")
    assert np.array_equal(t, [0.1, 0.2, 0.3]) and np.array_equal(v, [1.5, 2.0, 3.0])
    with pytest.raises(resample.ResampleError, match="overlap"):
        resample.onto_clock(np.arange(0, 1, 0.01), np.zeros(100), {"pos": (np.arange(5, 6, 0.01), np.zeros(100))}, {})


# ---- writers, read back by the libraries ---------------------------------------------------------

@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """Three short simulated flights of the attitude controller, written in every format."""
    res = flights.fly(flights=3, duration=3.0)
    return res, flights.write_all(res, tmp_path_factory.mktemp("logs"), FORMATS)


def test_pyulog_reads_back_what_was_written(flown):
    from pyulog import ULog
    res, paths = flown
    log = res[0].log
    u = ULog(str(paths["ulg"][0]))
    assert not u.file_corruption
    topics = {d.name: d.data for d in u.data_list}
    assert set(topics) == set(ulog.TOPICS)
    assert u.initial_parameters["MAV_TYPE"] == 2 and u.msg_info_dict["sys_name"] == "PX4"
    att = topics["vehicle_attitude"]
    assert np.array_equal(att["timestamp"], np.round(log["t"] * 1e6).astype(np.uint64))
    q = np.stack([att[f"q[{i}]"] for i in range(4)], axis=1)
    assert np.array_equal(q, mapping.euler_to_quat(mapping.euler_ours_to_ned(log["x"][:, 3:6])).astype(np.float32))
    lpos = topics["vehicle_local_position"]
    assert len(lpos["timestamp"]) == (len(log["t"]) + 1) // 2                        # 50 Hz
    assert np.array_equal(lpos["z"], (-log["x"][::2, 2]).astype(np.float32))        # NED down = -Z
    out = topics["actuator_outputs"]
    assert np.array_equal(out["output[0]"], mapping.OutputMap().to_pwm(log["u"])[:, 0].astype(np.float32))


def test_dfreader_reads_back_what_was_written(flown):
    from pymavlink import DFReader
    res, paths = flown
    log = res[0].log
    r = DFReader.DFReader_binary(str(paths["bin"][0]), zero_time_base=True)
    got = {k: [] for k in ("ATT", "IMU", "XKF1", "RCOU")}
    while (m := r.recv_match(type=list(got))) is not None:
        got[m.get_type()].append(m)
    assert r.mav_type == 2 and r.params["SERVO1_MIN"] == 1000
    assert [len(v) for v in got.values()] == [len(log["t"]), len(log["t"]), (len(log["t"]) + 3) // 4, len(log["t"])]
    att = got["ATT"]
    assert [m.TimeUS for m in att] == list(np.round(log["t"] * 1e6).astype(int))
    roll_ned = np.degrees(log["x"][:, 3]).astype(np.float32)
    assert np.array_equal(np.array([m.Roll for m in att], np.float32), roll_ned)
    pitch = np.array([m.Pitch for m in att], np.float32)
    assert np.array_equal(pitch, np.degrees(-log["x"][:, 4]).astype(np.float32))     # NED pitch = -theta
    pwm = np.round(mapping.OutputMap().to_pwm(log["u"]))
    assert [m.C5 for m in got["RCOU"]] == list(pwm[:, 4].astype(int))
    assert np.allclose([m.PD for m in got["XKF1"]], -log["x"][::4, 2], atol=1e-6)


@pytest.mark.parametrize("fmt, x_tol, u_tol", [
    ("tlog", 1e-6, 1e-4),        # float32 on the wire
    ("ulg", 2e-3, 1e-4),         # + position at 50 Hz, interpolated
    ("bin", 4e-3, 0.61),         # + position at 25 Hz; outputs as whole microseconds (0.6 rad/s per us)
])
def test_every_reader_gives_back_the_simulated_flight(flown, fmt, x_tol, u_tol):
    res, paths = flown
    log = res[0].log
    f = formats.read(paths[fmt][0])
    assert f.fmt == fmt and formats.detect(paths[fmt][0]) == fmt
    i = np.searchsorted(log["t"], f.t - 1e-9)
    assert np.allclose(log["t"][i], f.t) and len(f.t) >= len(log["t"]) - 3
    assert np.abs(f.x - log["x"][i]).max() <= x_tol
    assert np.abs(f.u - log["u"][i]).max() <= u_tol


def train_logs(files, out, capsys, *extra) -> tuple[int, str, str]:
    code = cli.main(["train", "pdp", "--arch", "lstm", "--logs", *map(str, files), "--out", str(out), "--quick",
                     "--max-epochs", "1", "--no-progress", "--json", *extra])
    o, err = capsys.readouterr()
    return code, o, err


@pytest.mark.parametrize("fmt", FORMATS)
def test_train_pdp_from_logs_of_each_format(flown, tmp_path, capsys, fmt):
    _, paths = flown
    code, o, err = train_logs(paths[fmt], tmp_path / "m", capsys)
    assert code == 0, err
    doc = json.loads(o.strip().splitlines()[-1].replace("NaN", "null"))
    assert doc["targets"] == "residual" and doc["log_formats"] == [fmt]
    assert doc["logs"] == {"train": [str(p) for p in paths[fmt][:-1]], "validation": [str(paths[fmt][-1])],
                           "test": [str(paths[fmt][-1])]}
    assert np.isfinite(doc["mae"]["accel"]["validation"]["mae"])
    assert json.loads((tmp_path / "m" / "model.json").read_text())["config"]["targets"] == "residual"


def test_train_pdp_from_logs_evaluates_on_a_data_sets_test_split(flown, tmp_path, capsys):
    """--data DIR: the test split is that data set's (maneuver 5, exact a and G), not a log."""
    _, paths = flown
    assert cli.main(["collect", "--design", "paper", "--out", str(tmp_path / "data"), "--duration", "1",
                     "--no-progress"]) == 0
    capsys.readouterr()
    code, o, err = train_logs(paths["ulg"], tmp_path / "m", capsys, "--data", str(tmp_path / "data"))
    assert code == 0, err
    doc = json.loads(o.strip().splitlines()[-1].replace("NaN", "null"))
    assert "test" not in doc["logs"] and doc["n_samples"]["test"] == 10        # 1 s of maneuver 5 at 10 Hz
    assert np.isfinite(doc["mae"]["a"]["test"]["mae"])                           # exact labels: a real MAE


# ---- damaged and foreign logs: one line, exit 2 --------------------------------------------------

def one_line_error(code, err, *needles):
    lines = [ln for ln in err.strip().splitlines() if ln]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in lines[0], lines[0]


def foreign_ulog(path, log):
    return ulog.write(path, log, params={"MAV_TYPE": 1})                     # a fixed-wing


def foreign_bin(path, log):
    return dataflash.write(path, log, firmware="ArduPlane V4.5.7")


def foreign_tlog(path, log):
    from tiltctl.learning.logs import tlog
    tlog.write(path, log)
    data = path.read_bytes()
    from pymavlink.dialects.v20 import common
    mav = common.MAVLink(None, srcSystem=1, srcComponent=1)
    hb = mav.heartbeat_encode(2, 0, 0, 0, 4).pack(mav)
    plane = common.MAVLink(None, srcSystem=1, srcComponent=1).heartbeat_encode(1, 0, 0, 0, 4)
    path.write_bytes(data.replace(hb, plane.pack(common.MAVLink(None, srcSystem=1, srcComponent=1)), 1))
    return path


@pytest.mark.parametrize("fmt, writer", [("ulg", foreign_ulog), ("bin", foreign_bin), ("tlog", foreign_tlog)])
def test_a_log_of_another_vehicle_is_refused(flown, tmp_path, capsys, fmt, writer):
    res, paths = flown
    bad = writer(tmp_path / f"plane.{fmt}", res[0].log)
    one_line_error(*train_logs([bad, paths[fmt][1]], tmp_path / "m", capsys)[::2], str(bad), "wrong vehicle",
                   "fixed wing")
    assert not (tmp_path / "m").exists()


def drop_topic(fmt, src, dst):
    """The log without its actuator outputs (PX4 actuator_outputs, ArduPilot RCOU, ACTUATOR_OUTPUT_STATUS)."""
    if fmt == "ulg":
        saved = dict(ulog.TOPICS)
        del ulog.TOPICS["actuator_outputs"]
        try:
            ulog.write(dst, src)
        finally:
            ulog.TOPICS.clear()
            ulog.TOPICS.update(saved)
    elif fmt == "bin":
        data = bytearray(dataflash.write(dst, src).read_bytes())
        rcou = dataflash.MESSAGES["RCOU"][0]
        n = dataflash._dtype("RCOU").itemsize
        out, i = bytearray(), 0
        body_start = data.find(dataflash.HEAD + bytes([dataflash.MESSAGES["ATT"][0]]))
        out += data[:body_start]
        i = body_start
        while i < len(data):          # every record starts with the head, type id: drop RCOU's
            kind = data[i + 2]
            size = n if kind == rcou else next(dataflash._dtype(k).itemsize for k, v in dataflash.MESSAGES.items()
                                               if v[0] == kind)
            if kind != rcou:
                out += data[i:i + size]
            i += size
        dst.write_bytes(bytes(out))
    else:
        from tiltctl.learning.logs import tlog
        n = len(src["t"])
        tlog.write(dst, {**src, "u": np.full((n, 8), np.nan)})
        from pymavlink import mavutil
        conn = mavutil.mavlink_connection(str(dst), dialect="common")
        keep = []
        while (m := conn.recv_match()) is not None:
            if m.get_type() != "ACTUATOR_OUTPUT_STATUS":
                keep.append(m)
        conn.close()
        from tiltctl.common.tlog import TlogWriter
        with TlogWriter(dst) as w:
            for m in keep:
                w.write(m.get_msgbuf(), m._timestamp)
    return dst


@pytest.mark.parametrize("fmt, topic", [("ulg", "actuator_outputs"), ("bin", "RCOU"),
                                        ("tlog", "ACTUATOR_OUTPUT_STATUS")])
def test_a_log_without_the_actuator_outputs_is_refused(flown, tmp_path, capsys, fmt, topic):
    res, paths = flown
    bad = drop_topic(fmt, res[0].log, tmp_path / f"no_outputs.{fmt}")
    one_line_error(*train_logs([bad, paths[fmt][1]], tmp_path / "m", capsys)[::2], str(bad), topic)


@pytest.mark.parametrize("fmt", FORMATS)
def test_a_log_cut_before_its_data_is_refused_and_one_cut_in_flight_is_read(flown, tmp_path, capsys, fmt):
    """A log cut inside its definitions has no flight in it: refused. A log cut mid-flight (the power
    went) is what flight stacks leave behind: its complete records are read."""
    res, paths = flown
    data = paths[fmt][0].read_bytes()
    cut = tmp_path / f"cut.{fmt}"
    cut.write_bytes(data[:120 if fmt == "tlog" else 300])
    one_line_error(*train_logs([cut, paths[fmt][1]], tmp_path / "m", capsys)[::2], str(cut),
                   "no flight data" if fmt != "tlog" else "ATTITUDE messages")
    cut.write_bytes(data[: len(data) // 2 + 7])
    f = formats.read(cut)
    assert 0.3 * len(res[0].log["t"]) < len(f.t) < 0.7 * len(res[0].log["t"])


def test_not_a_log_missing_files_and_too_few_logs(flown, tmp_path, capsys):
    _, paths = flown
    junk = tmp_path / "photo.ulg"
    junk.write_bytes(bytes(range(256)) * 40)
    one_line_error(*train_logs([junk, paths["ulg"][1]], tmp_path / "m", capsys)[::2], str(junk), "not a flight log")
    one_line_error(*train_logs([tmp_path / "nope.bin", paths["bin"][1]], tmp_path / "m", capsys)[::2],
                   "no such flight log")
    one_line_error(*train_logs([paths["bin"][1]], tmp_path / "m", capsys)[::2], "at least 2 flight logs")
    code = cli.main(["train", "pdp", "--arch", "lstm", "--logs", *map(str, paths["bin"]), "--targets", "labels"])
    one_line_error(code, capsys.readouterr().err, "--targets residual or structured")


# ---- damaged bytes: a LogError or a flight, never another exception --------------------------------

_LOGS = {}


def one_second_logs(tmp_dir):
    """One simulated second in every format (built once per session)."""
    if not _LOGS:
        res = flights.fly(flights=1, duration=1.0)
        _LOGS.update({k: v[0].read_bytes() for k, v in flights.write_all(res, tmp_dir, FORMATS).items()})
    return _LOGS


@settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(fmt=st.sampled_from(FORMATS), damages=damage)
def test_damaged_bytes_give_a_log_error_or_a_flight(tmp_path, fmt, damages):
    data = one_second_logs(tmp_path)[fmt]
    f = tmp_path / f"damaged.{fmt}"
    f.write_bytes(damaged(data, damages))
    try:
        log = formats.read(f)
    except logs_common.LogError as exc:
        assert str(f) in str(exc) and "\n" not in str(exc)
    else:
        assert log.x.shape[1] == 12 and log.u.shape[1] == 8 and len(log.t) == len(log.x) >= 3


@pytest.mark.parametrize("fmt", FORMATS)
def test_a_log_cut_anywhere_gives_a_log_error_or_a_flight(tmp_path, fmt):
    """Every cut in the definitions and the first samples (every 37th byte of the first 3 KB), then
    every 5 % of the file."""
    data = one_second_logs(tmp_path)[fmt]
    f = tmp_path / f"cut.{fmt}"
    for n in sorted({*range(0, min(3000, len(data)), 37), *(len(data) * k // 20 for k in range(1, 20))}):
        f.write_bytes(data[:n])
        try:
            log = formats.read(f)
        except logs_common.LogError as exc:
            assert str(f) in str(exc) and "\n" not in str(exc), (n, exc)
        else:
            assert len(log.t) == len(log.x) >= 3, n
