"""The lockstep loop: the plant (Python) waits for step k's command before it integrates step k.

    with PtyTransport([fw]) as t:
        res = run_lockstep(t, traj, dt, 2000, plant_step, x0, x_dot0, tlog_path="run.tlog")

Protocol (see firmware_c/tilt_fw.h): wait for the target's HEARTBEAT, upload TILT_TRAJ and wait for
TILT_TRAJ_ACK, then for k = 0..n-1 send TILT_STEP_IN(k, x, x_dot) and wait for TILT_STEP_OUT(k).
On a timeout the same TILT_STEP_IN is sent again (bounded retries): the target answers a repeat from
its cache without re-running the controller, so a retry never changes the results. Frames that are
not the answer (another step, or a failsafe report with status -10) are counted as stale and dropped.

Recovery from a damaged link (see hil/faults.py for the injection and the accounting rule): before a
resend the host flushes any half-received frame from its parser (counted in bad_frames: nothing
else can still be in flight in lockstep) and sends `resync_bytes` zero bytes ahead of the frame, so
that a truncated frame in the target's parser is completed (and fails its CRC) instead of
swallowing the resend. The result's `recoveries` dict has the resends, discarded outputs, host bad
frames and the target's counters (TILT_STATUS before and after the loop).
"""
from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from hil import protocol
from hil.compare import envelope_counts
from hil.errors import TargetError, tail
from tiltctl.common.tlog import TlogWriter

FAILSAFE = -10


class LockstepError(TargetError):
    """The target did not answer within the retries, or answered something impossible."""


@dataclass
class StepOut:
    step: int
    w: np.ndarray        # (4,) float32, exact wire bits
    beta: np.ndarray     # (4,) float32
    status: int
    cost: int
    s: np.ndarray | None = None  # (6,) float32, SIL only (not on the wire)


PlantStep = Callable[[int, StepOut], tuple]


@dataclass
class LockstepResult:
    target: str
    steps: int
    w: np.ndarray
    beta: np.ndarray
    status: np.ndarray
    cost: np.ndarray
    x_in: np.ndarray
    x_dot_in: np.ndarray
    wall_s: float
    retries: int = 0
    stale: int = 0
    bad_frames: int = 0
    recoveries: dict = field(default_factory=dict)
    cost_unit: int | None = None
    ack: dict | None = None
    link_status: dict | None = None
    extra: dict = field(default_factory=dict)

    @property
    def steps_per_s(self) -> float:
        return self.steps / self.wall_s if self.wall_s > 0 else float("inf")

    def summary(self) -> dict:
        c = self.cost.astype(np.float64)
        return {"target": self.target, "steps": self.steps, "wall_s": self.wall_s, **envelope_counts(self),
                "steps_per_s": self.steps_per_s, "retries": self.retries, "stale": self.stale,
                "bad_frames": self.bad_frames, "recoveries": self.recoveries, "cost_unit": self.cost_unit,
                "cost_max": int(c.max()) if c.size else None,
                "cost_median": float(np.median(c)) if c.size else None,
                "cost_p99": float(np.percentile(c, 99)) if c.size else None,
                "round_trip_ms_median": (float(np.median(self.extra["step_latency_s"])) * 1e3
                                         if "step_latency_s" in self.extra else None),
                "link_status": self.link_status}


def msg_dict(msg) -> dict:
    d = msg.to_dict()
    d.pop("mavpackettype", None)
    return d


class Link:
    """A transport plus the dialect's parser, with every frame recorded to an optional .tlog."""

    def __init__(self, transport, tlog_path: Path | None = None) -> None:
        self.transport = transport
        self.mav = protocol.new_mav()
        self.mod = protocol.load_dialect()
        self.tlog = TlogWriter(tlog_path) if tlog_path else None
        self._pending: deque = deque()
        self._rx = bytearray()
        self.bad_log: deque = deque(maxlen=32)   # the last bad byte runs, for diagnosis
        self.last_messages: deque = deque(maxlen=6)  # the last good frames, for a failed target
        self.board_messages: list[str] = []      # STATUSTEXT from the target (a board's boot report)
        self.bad_frames = 0
        self.received = 0
        self.sent = 0

    def send(self, frame: bytes) -> None:
        if self.tlog:
            self.tlog.write(frame)
        self.transport.write(frame)
        self.sent += 1

    def recv(self, timeout: float):
        """The next good message, or None if none arrived within `timeout` seconds."""
        if self._pending:
            return self._pending.popleft()
        deadline = time.monotonic() + timeout
        while True:
            data = self.transport.read(max(0.0, deadline - time.monotonic()))
            if data:
                self._rx += data
                self._parse()
                if self._pending:
                    return self._pending.popleft()
            if time.monotonic() >= deadline:
                return None

    def _decode(self, start: int, n: int):
        try:
            m = self.mav.decode(bytearray(self._rx[start:start + n]))
        except Exception:  # pymavlink raises MAVError (bad CRC, unknown id) and struct errors
            return None
        # An id outside the dialect has no CRC_EXTRA, so pymavlink cannot check its CRC and returns
        # UNKNOWN_<id> for any bytes: noise, never a good frame (a false start byte in a bad frame).
        if m is None or m.get_type() == "BAD_DATA" or m.get_type().startswith("UNKNOWN_"):
            return None
        return m

    def _parse(self, final: bool = False) -> None:
        """Cut self._rx into frames (MAVLink v2 only). Bytes that do not form a good frame are one
        bad frame per run: stray bytes before a start byte, or a frame that fails its CRC. After a
        bad frame the parser resynchronises at the first later start byte that begins a good
        complete frame (a truncated frame followed by a good one costs one bad frame, not two).

        A start byte inside a bad frame's bytes may claim more bytes than have arrived: the parser
        then waits, as it may be the start of a good frame. ``final`` (a flush at a step timeout:
        nothing more is coming) stops waiting: what cannot begin a good frame now is bad, and the
        good frames behind it are still decoded."""
        buf = self._rx
        while buf:
            if buf[0] != 0xFD:
                j = buf.find(b"\xfd")
                if j < 0:
                    if not final:
                        return      # stray bytes wait for a start byte (or a flush)
                    j = len(buf)
                self._bad(j)
                continue
            n = 12 + buf[1] + (13 if buf[2] & 0x01 else 0) if len(buf) >= 3 else None
            complete = n is not None and len(buf) >= n
            if complete:
                m = self._decode(0, n)
                if m is not None:
                    del buf[:n]
                    if self.tlog:
                        self.tlog.write(bytes(m.get_msgbuf()))
                    self.received += 1
                    self._pending.append(m)
                    self.last_messages.append(_summary(m))
                    if m.get_type() == "STATUSTEXT" and len(self.board_messages) < 64:
                        self.board_messages.append(_text(m))
                    continue
            elif not final:
                return              # the frame may still be arriving
            cut = self._resync_point(n if complete else len(buf), final)
            if cut is None:
                return              # a later start byte may still begin a good frame
            self._bad(cut)

    def _resync_point(self, limit: int, final: bool) -> int | None:
        """Where the bad frame at the start of the buffer ends: the first start byte in [1, limit)
        that begins a good complete frame, else ``limit``; None while a candidate cannot be judged
        yet (too few bytes) and more may come (not ``final``)."""
        buf = self._rx
        waiting = False
        p = buf.find(b"\xfd", 1, limit)
        while p > 0:
            if len(buf) - p >= 3:
                pn = 12 + buf[p + 1] + (13 if buf[p + 2] & 0x01 else 0)
                if len(buf) - p >= pn:
                    if self._decode(p, pn) is not None:
                        return p
                else:
                    waiting = True
            else:
                waiting = True
            p = buf.find(b"\xfd", p + 1, limit)
        return None if (waiting and not final) else limit

    def _bad(self, n: int) -> None:
        self.bad_log.append(bytes(self._rx[:n]))
        del self._rx[:n]
        self.bad_frames += 1

    def flush_partial(self, grace: float = 0.05) -> int:
        """Resolve what the parser still holds at a step timeout; the bad frames it held (counted in
        bad_frames). Good frames behind a bad one are still decoded (and kept for recv).

        A frame whose start has arrived but not its end is first given ``grace`` seconds to complete:
        on a loaded host a good reply can straddle the step timeout, and dropping it would count a
        bad frame that no fault caused (it then arrives as a late reply and is discarded instead)."""
        deadline = time.monotonic() + grace
        while self._rx and self._rx[0] == 0xFD and time.monotonic() < deadline:
            data = self.transport.read(max(0.0, deadline - time.monotonic()))
            if data:
                self._rx += data
                self._parse()
        before = self.bad_frames
        self._parse(final=True)
        return self.bad_frames - before

    def wait_for(self, msg_type: str, timeout: float, pred=None, on_other=None):
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            m = self.recv(left)
            if m is None:
                return None
            if m.get_type() == msg_type and (pred is None or pred(m)):
                return m
            if on_other is not None:
                on_other(m)

    def request_status(self, timeout: float = 2.0, on_other=None) -> dict | None:
        self.send(protocol.pack_request_status(self.mav))
        m = self.wait_for("TILT_STATUS", timeout, on_other=on_other)
        return msg_dict(m) if m is not None else None

    def shutdown(self) -> None:
        """Ask the firmware to exit (status 0)."""
        self.send(protocol.pack_shutdown(self.mav))

    def close(self) -> None:
        if self.tlog:
            self.tlog.close()


def _summary(m) -> str:
    """One received message in a few words (for a failed target's last output)."""
    kind = m.get_type()
    step = getattr(m, "step", None)
    status = getattr(m, "status", None)
    return kind + (f"(step {step}, status {status})" if step is not None else "")


def _text(m) -> str:
    """A STATUSTEXT's text (pymavlink gives str or bytes, NUL-padded)."""
    t = m.text
    if isinstance(t, (bytes, bytearray)):
        t = t.decode("ascii", errors="replace")
    return t.split("\0", 1)[0]


def _check_alive(transport) -> None:
    proc = getattr(transport, "proc", None)
    if proc is not None and proc.poll() is not None:
        log = transport.log_text() if hasattr(transport, "log_text") else ""
        raise LockstepError(f"the target exited with status {proc.returncode}", output=tail(log))


def decode_step_out(msg) -> StepOut:
    r = protocol.decode_raw(msg)
    return StepOut(step=int(r["step"]), w=np.array(r["w"], dtype=np.float32),
                   beta=np.array(r["beta"], dtype=np.float32), status=int(r["status"]),
                   cost=int(r["cost"]))


# TILT_TRAJ_ACK statuses other than tilt_ctl_init's own (firmware_c/tilt_fw.h, INVARIANTS.md rule 8).
TRAJ_ACK_STATUS = {-11: "the firmware's plausibility check refused it: dt, frequency * dt or the "
                        "amplitudes outside the controller's limits (TILT_FW_TRAJ_IMPLAUSIBLE)",
                   -3: "tilt_ctl_init refused it: a non-finite value, a negative frequency or dt <= 0"}


def upload_trajectory(link: Link, traj: dict, dt: float, timeout_ms: int = 0,
                      boot_timeout: float = 10.0, timeout: float = 1.0, retries: int = 5) -> dict:
    """Wait for the target's HEARTBEAT, send TILT_TRAJ, return TILT_TRAJ_ACK as a dict."""
    # The firmware announces itself at boot; if that was missed (a board already running, a second
    # run on the same link), ask for a HEARTBEAT (MAV_CMD_REQUEST_MESSAGE 0) until one comes.
    deadline = time.monotonic() + boot_timeout
    hb = link.wait_for("HEARTBEAT", min(0.5, boot_timeout), pred=lambda m: m.get_srcSystem() == 1)
    while hb is None and time.monotonic() < deadline:
        link.send(protocol.pack_request_heartbeat(link.mav))
        hb = link.wait_for("HEARTBEAT", min(0.5, max(0.0, deadline - time.monotonic())),
                           pred=lambda m: m.get_srcSystem() == 1)
    if hb is None:
        raise LockstepError(f"no HEARTBEAT from the target within {boot_timeout} s")
    frame = protocol.pack_traj(link.mav, traj, dt, timeout_ms=timeout_ms)
    for _ in range(retries + 1):
        link.send(frame)
        ack = link.wait_for("TILT_TRAJ_ACK", timeout)
        if ack is not None:
            d = msg_dict(ack)
            if d["status"] != 0:
                raise LockstepError(f"target rejected the trajectory: TILT_TRAJ_ACK status {d['status']} "
                                    f"({TRAJ_ACK_STATUS.get(d['status'], 'tilt_ctl_init refused it')})")
            return d
    raise LockstepError("no TILT_TRAJ_ACK")


def run_lockstep(transport, traj: dict, dt: float, n_steps: int, plant_step: PlantStep, x0, x_dot0,
                 *, step_timeout: float = 0.5, max_retries: int = 5, timeout_ms: int = 0,
                 boot_timeout: float = 10.0, tlog_path: Path | None = None, target: str | None = None,
                 link: Link | None = None, progress: Callable[[int], None] | None = None,
                 shutdown: bool = False, resync_bytes: int = 280,
                 status_before: bool | None = None, record: bool = True) -> LockstepResult:
    """Drive `n_steps` lockstep steps over `transport`; see the module docstring.

    status_before (default: when the transport injects faults) asks for a TILT_STATUS before the
    first step, so that the target's counters can be taken as differences. record=False keeps only
    the last step in the result's arrays (a soak: the caller checks each step in plant_step)."""
    own_link = link is None
    link = link or Link(transport, tlog_path)
    faulty = hasattr(transport, "injected_counts")
    if status_before is None:
        status_before = faulty
    filler = bytes(max(0, int(resync_bytes)))
    filler_bytes = 0
    bad0 = link.bad_frames
    try:
        ack = upload_trajectory(link, traj, dt, timeout_ms=timeout_ms, boot_timeout=boot_timeout)
        st0 = link.request_status() if status_before else None
        n_rec = n_steps if record else 1
        w = np.zeros((n_rec, 4), np.float32)
        beta = np.zeros((n_rec, 4), np.float32)
        status = np.zeros(n_rec, np.int8)
        cost = np.zeros(n_rec, np.uint32)
        xs = np.zeros((n_rec, 6), np.float32)
        xds = np.zeros((n_rec, 6), np.float32)
        x = np.asarray(x0, np.float32).copy()
        xd = np.asarray(x_dot0, np.float32).copy()
        retries = stale = 0
        failsafe_frames: list[StepOut] = []
        latency = np.zeros(n_rec)
        t0 = time.perf_counter()
        for k in range(n_steps):
            i = k if record else 0
            xs[i], xds[i] = x, xd
            frame = protocol.pack_step_in(link.mav, k, x, xd)
            out = None
            t_send = time.perf_counter()
            for attempt in range(max_retries + 1):
                if attempt:
                    retries += 1
                    link.flush_partial(grace=min(0.5 * step_timeout, 0.25))
                    if filler:
                        transport.write(filler)
                        filler_bytes += len(filler)
                link.send(frame)
                deadline = time.monotonic() + step_timeout
                while out is None:
                    m = link.wait_for("TILT_STEP_OUT", deadline - time.monotonic())
                    if m is None:
                        break
                    so = decode_step_out(m)
                    if so.step == k and so.status != FAILSAFE:
                        out = so
                    else:
                        stale += 1
                        if so.status == FAILSAFE:
                            failsafe_frames.append(so)
                if out is not None:
                    break
                _check_alive(transport)
            if out is None:
                raise LockstepError(f"step {k}: no TILT_STEP_OUT after {max_retries} retries")
            latency[i] = time.perf_counter() - t_send
            w[i], beta[i], status[i], cost[i] = out.w, out.beta, out.status, out.cost
            x, xd = plant_step(k, out)
            x = np.asarray(x, np.float32)
            xd = np.asarray(xd, np.float32)
            if progress is not None:
                progress(k)
        wall = time.perf_counter() - t0
        if hasattr(transport, "release_all"):
            transport.release_all()
        late = [0]

        def _late(m):
            if m.get_type() == "TILT_STEP_OUT":
                late[0] += 1
        st = link.request_status(on_other=_late)
        stale += late[0]
        bad = link.bad_frames - bad0
        rec = {"resends": retries, "discarded": stale, "discarded_after_loop": late[0],
               "failsafe_frames": len(failsafe_frames), "host_bad_frames": bad,
               "filler_bytes": filler_bytes, "target_before": st0, "target_after": st}
        if faulty:
            rec["injected"] = transport.injected_counts()
        if shutdown:
            link.shutdown()
        return LockstepResult(target=target or getattr(transport, "name", "link"), steps=n_steps, w=w,
                              beta=beta, status=status, cost=cost, x_in=xs, x_dot_in=xds, wall_s=wall,
                              retries=retries, stale=stale, bad_frames=bad, recoveries=rec,
                              cost_unit=ack.get("cost_unit"), ack=ack, link_status=st,
                              extra={"failsafe_frames": failsafe_frames, "step_latency_s": latency,
                                     "status_before": st0, "filler_bytes": filler_bytes,
                                     "board_messages": list(link.board_messages)})
    finally:
        if own_link:
            link.close()
