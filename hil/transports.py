"""Byte transports to a target: the host firmware on a pty or a socket pair, QEMU's UART over TCP, QEMU's
emulator-only semihosting link over two FIFOs, a real serial port.

Every transport has the same small interface (``write(bytes)``, ``read(timeout) -> bytes``,
``close()``) and is a context manager. Processes are started in their own session (process group)
and killed as a group; every live transport is registered so that ``atexit`` and SIGINT/SIGTERM
handlers close it: no QEMU or firmware process outlives the Python that started it.
"""
from __future__ import annotations

import atexit
import os
import select
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
import time
import tty
import weakref
from pathlib import Path

from hil.errors import TargetError

_live: "weakref.WeakSet[Transport]" = weakref.WeakSet()
_handlers_installed = False
_lock = threading.Lock()


class TransportError(TargetError):
    """The target could not be started or the link broke."""


def close_all() -> None:
    """Close every live transport (atexit and signal handlers call this)."""
    for t in list(_live):
        try:
            t.close()
        except Exception:  # pragma: no cover - best effort at exit
            pass


def _on_signal(signum, frame):
    close_all()
    prev = _previous.get(signum)
    if callable(prev):
        prev(signum, frame)
    elif prev == signal.SIG_IGN:
        return
    else:
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)


_previous: dict = {}


def _install_handlers() -> None:
    global _handlers_installed
    with _lock:
        if _handlers_installed:
            return
        atexit.register(close_all)
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
                _previous[sig] = signal.getsignal(sig)
                signal.signal(sig, _on_signal)
        _handlers_installed = True


def _child_setup() -> None:
    """In the child before exec: die with the parent (Linux PR_SET_PDEATHSIG), so that even a
    SIGKILLed harness leaves no target process behind."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except Exception:  # pragma: no cover - non-Linux
        pass


def kill_group(proc: subprocess.Popen | None, grace: float = 1.0) -> int | None:
    """SIGTERM the process group, then SIGKILL after `grace` seconds; reap. Returns the exit code."""
    if proc is None:
        return None
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
        try:
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait(timeout=5)
    return proc.returncode


def read_shared(fh) -> str:
    """The whole content of a file a child process writes to, read without moving the offset the
    two share (pread), so the child's next write still lands at its end."""
    fd = fh.fileno()
    return os.pread(fd, os.fstat(fd).st_size, 0).decode(errors="replace")


def send_all(sock: socket.socket, data: bytes, what: str) -> None:
    """All of ``data`` on a socket kept non-blocking for reads: blocking just for the send, so a full
    buffer waits instead of raising; TransportError naming ``what`` on failure."""
    try:
        sock.setblocking(True)
        sock.sendall(data)
    except OSError as e:
        raise TransportError(f"{what} write failed: {e}") from e
    finally:
        sock.setblocking(False)


class Transport:
    """Base class: a byte link. Subclasses implement _write/_read/_close."""

    name = "transport"
    proc: subprocess.Popen | None = None

    def __init__(self) -> None:
        _install_handlers()
        _live.add(self)
        self._closed = False

    def write(self, data: bytes) -> None:
        raise NotImplementedError

    def read(self, timeout: float) -> bytes:
        """Bytes that arrived within `timeout` seconds (b'' if none)."""
        raise NotImplementedError

    def close(self) -> None:
        self._closed = True
        _live.discard(self)

    def wait(self, timeout: float = 5.0) -> int | None:
        """Wait for the target process to exit by itself; its return code (None if no process)."""
        if self.proc is None:
            return None
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


class TransportWrapper:
    """A transport around another one (a test's or a benchmark's instrument): the context and every
    attribute not overridden are the inner transport's."""

    def __init__(self, inner) -> None:
        self.inner = inner

    def __enter__(self):
        self.inner.__enter__()
        return self

    def __exit__(self, *exc):
        return self.inner.__exit__(*exc)

    def __getattr__(self, name):
        return getattr(self.inner, name)


class PtyTransport(Transport):
    """Spawn `cmd` (the host firmware) with its stdin/stdout on a raw pty."""

    name = "pty"

    def __init__(self, cmd: list[str], stderr_path: Path | None = None) -> None:
        super().__init__()
        master, slave = os.openpty()
        tty.setraw(slave)
        tty.setraw(master)
        self._master = master
        # The firmware's stderr is kept (a file, or an anonymous temporary one): it is the target's
        # last output when it dies (hil.errors.TargetError).
        self._stderr = open(stderr_path, "w+b") if stderr_path else tempfile.TemporaryFile()
        try:
            self.proc = subprocess.Popen(cmd, stdin=slave, stdout=slave, stderr=self._stderr,
                                         start_new_session=True, close_fds=True,
                                         preexec_fn=_child_setup)
        finally:
            os.close(slave)

    def write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            try:
                n = os.write(self._master, view)
            except OSError as e:
                raise TransportError(f"pty write failed: {e}") from e
            view = view[n:]

    def read(self, timeout: float) -> bytes:
        r, _, _ = select.select([self._master], [], [], max(0.0, timeout))
        if not r:
            return b""
        try:
            return os.read(self._master, 65536)
        except OSError:  # EIO: the child side closed
            time.sleep(min(timeout, 0.01))
            return b""

    def log_text(self) -> str:
        """What the firmware wrote to stderr so far."""
        return "" if self._stderr.closed else read_shared(self._stderr)

    def close(self) -> None:
        if self._closed:
            return
        super().close()
        kill_group(self.proc)
        try:
            os.close(self._master)
        except OSError:
            pass
        self._stderr.close()


class SocketTransport(Transport):
    """Spawn the host firmware on one end of a Unix stream socket pair (``--fd N``), the other end
    here. The pty's alternative for the real-time mode: a pty hands its bytes to the reader through
    a kernel worker thread (the tty flip buffer), an ordinary-priority task that waits behind the
    machine's load even when harness and firmware run SCHED_FIFO; a socket wakes the reader
    directly."""

    name = "socket"

    def __init__(self, cmd: list[str], stderr_path: Path | None = None) -> None:
        super().__init__()
        mine, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        self._sock = mine
        self._stderr = open(stderr_path, "w+b") if stderr_path else tempfile.TemporaryFile()
        try:
            self.proc = subprocess.Popen([*cmd, "--fd", str(theirs.fileno())], pass_fds=[theirs.fileno()],
                                         stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                         stderr=self._stderr, start_new_session=True, preexec_fn=_child_setup)
        finally:
            theirs.close()
        self._sock.setblocking(False)

    def write(self, data: bytes) -> None:
        send_all(self._sock, data, "socket")

    def read(self, timeout: float) -> bytes:
        r, _, _ = select.select([self._sock], [], [], max(0.0, timeout))
        if not r:
            return b""
        try:
            data = self._sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:
            data = b""
        if not data:  # the firmware closed its end (it exited)
            time.sleep(min(timeout, 0.01))
        return data

    def log_text(self) -> str:
        return "" if self._stderr.closed else read_shared(self._stderr)

    def close(self) -> None:
        if self._closed:
            return
        super().close()
        self._sock.close()
        kill_group(self.proc)
        self._stderr.close()


QEMU = "qemu-system-arm"
# -icount: one guest instruction is 2^7 ns of virtual time, no alignment to the host clock; sleep=off
# (lockstep: the guest's idle time costs nothing, its clock stands still while it waits) or sleep=on
# (the real-time mode: the guest's clock follows the wall clock). Every QEMU run of the project uses one.
QEMU_ICOUNT = "shift=7,align=off,sleep=off"
QEMU_RT_ICOUNT = "shift=7,align=off,sleep=on"


class QemuTransport(Transport):
    """QEMU (``machine``, ``cpu``: a board of hil/boards.py, mps2-an386 by default) running `elf`, its
    first UART (mps2: UART0, netduinoplus2: USART1) connected to a TCP socket we listen on.

    Python listens first and QEMU connects (``-serial tcp:127.0.0.1:PORT,nodelay=on``), so nothing
    the firmware sends at boot is lost. ``-icount shift=7,align=off,sleep=off`` makes one instruction
    128 ns of virtual time (mps2's SysTick: exactly 3.2 ticks); semihosting is on so the firmware can exit with a status.

    Reads busy-wait for up to ``spin_s`` before they block in select: QEMU hands input to the guest
    one byte per main-loop iteration, and it iterates faster while the host CPU is kept busy
    (TARGET.md: a 1.3 ms round trip busy, 8-12 ms idle). Measured on the LSTM lockstep flight,
    2 cores: 166 steps/s blocking, 560 spinning. ``spin_s=0`` blocks at once.
    """

    name = "qemu"

    def __init__(self, elf: Path, icount: str | None = QEMU_ICOUNT,
                 machine: str = "mps2-an386", cpu: str = "cortex-m4", log_path: Path | None = None,
                 connect_timeout: float = 10.0, extra: list[str] | None = None,
                 spin_s: float = 0.02) -> None:
        super().__init__()
        self.spin_s = spin_s
        if shutil.which(QEMU) is None:
            raise TransportError(f"{QEMU} not found on PATH (apt-get install qemu-system-arm)")
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.bind(("127.0.0.1", 0))
        self._listener.listen(1)
        port = self._listener.getsockname()[1]
        self.cmd = [QEMU, "-M", machine, "-cpu", cpu, "-kernel", str(elf),
                    "-display", "none", "-monitor", "none", "-nodefaults", "-nic", "none",
                    "-serial", f"tcp:127.0.0.1:{port},nodelay=on",
                    "-semihosting-config", "enable=on,target=native"]
        if icount:
            self.cmd += ["-icount", icount]
        self.cmd += list(extra or [])
        self.log_path = Path(log_path) if log_path else None
        # QEMU's stdout/stderr (semihosting text, fault reports) are always kept: the target's last
        # output when it dies (hil.errors.TargetError).
        self._log = open(self.log_path, "w+b") if self.log_path else tempfile.TemporaryFile()
        self.proc = subprocess.Popen(self.cmd, stdin=subprocess.DEVNULL, stdout=self._log,
                                     stderr=self._log, start_new_session=True, close_fds=True,
                                     preexec_fn=_child_setup)
        self._listener.settimeout(0.1)
        deadline = time.monotonic() + connect_timeout
        self._sock = None
        while self._sock is None:
            try:
                self._sock, _ = self._listener.accept()
            except socket.timeout:
                if self.proc.poll() is not None:
                    self.close()
                    raise TransportError(f"QEMU exited ({self.proc.returncode}) before connecting: "
                                         f"{' '.join(self.cmd)}\n{self.log_text()}")
                if time.monotonic() > deadline:
                    self.close()
                    raise TransportError("QEMU did not connect to the UART socket")
        self._listener.close()
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sock.setblocking(False)

    def log_text(self) -> str:
        if self._log.closed:
            return self.log_path.read_text(errors="replace") if self.log_path and self.log_path.is_file() else ""
        return read_shared(self._log)

    def write(self, data: bytes) -> None:
        send_all(self._sock, data, "QEMU socket")

    def _recv(self, timeout: float) -> bytes | None:
        """What the socket holds now: bytes, b"" once QEMU has gone (after a short pause, so callers
        polling a dead link do not spin), or None when nothing has arrived yet."""
        try:
            data = self._sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return None
        except OSError:
            return b""
        if not data:  # QEMU closed the connection (it exited)
            time.sleep(min(timeout, 0.01))
        return data

    def read(self, timeout: float) -> bytes:
        start = time.monotonic()
        spin_until = start + min(timeout, self.spin_s)
        while True:                                  # spin (at least one try), then block
            data = self._recv(timeout)
            if data is not None:
                return data
            if time.monotonic() >= spin_until:
                break
        r, _, _ = select.select([self._sock], [], [], max(0.0, timeout - (time.monotonic() - start)))
        if not r:
            return b""
        data = self._recv(timeout)
        return b"" if data is None else data

    def close(self) -> None:
        if self._closed:
            return
        super().close()
        for s in (getattr(self, "_sock", None), getattr(self, "_listener", None)):
            if s is not None:
                try:
                    s.close()
                except OSError:
                    pass
        kill_group(self.proc)
        self._log.close()


class QemuSemihostTransport(Transport):
    """QEMU (``machine``, ``cpu``: a board of hil/boards.py, mps2-an386 by default) running the board's
    semihosting-link build (m4f-semihost, m7-semihost, f405-semihost): the link is two FIFOs in
    QEMU's working directory (a fresh temporary one), ``tilt-link.in`` (host -> guest) and
    ``tilt-link.out`` (guest -> host), which the guest reads and writes with semihosting SYS_READ /
    SYS_WRITE: a whole frame per trap. An emulator-only byte path: QEMU's UART models take one
    received byte per main-loop pass, which is most of a lockstep step on the UART link
    (QemuTransport).

    Both FIFOs are opened here O_RDWR (Linux: never blocks, and neither does the guest's open, as
    each FIFO then has both ends), before QEMU starts, so nothing the firmware sends at boot is lost.
    A guest blocked in SYS_READ holds QEMU's big lock: QEMU cannot act on SIGTERM then. ``close``
    therefore closes the FIFOs first: the guest's read then sees the end of its input
    (TILT_BOARD_EOF) and the firmware exits 0; kill_group follows as the backstop. Because this end
    holds a reader of its own input FIFO, a dead QEMU gives no EPIPE: writes that stay blocked for
    ``write_timeout`` s raise TransportError, and the lockstep's liveness check (the process's exit
    status) sees the death at the next step timeout.

    Reads spin for up to ``spin_s`` before they block in select, as QemuTransport's do: the reply
    comes within tens of microseconds, and a blocking wait adds a scheduler wake-up to every step.
    """

    name = "qemu"
    IN, OUT = "tilt-link.in", "tilt-link.out"

    def __init__(self, elf: Path, icount: str | None = QEMU_ICOUNT,
                 machine: str = "mps2-an386", cpu: str = "cortex-m4", log_path: Path | None = None,
                 extra: list[str] | None = None, spin_s: float = 0.02, write_timeout: float = 2.0) -> None:
        super().__init__()
        self.spin_s = spin_s
        self.write_timeout = write_timeout
        if shutil.which(QEMU) is None:
            raise TransportError(f"{QEMU} not found on PATH (apt-get install qemu-system-arm)")
        self._dir = tempfile.TemporaryDirectory(prefix="tilt-link-")
        d = Path(self._dir.name)
        os.mkfifo(d / self.IN, 0o600)
        os.mkfifo(d / self.OUT, 0o600)
        self._to_guest = os.open(d / self.IN, os.O_RDWR | os.O_NONBLOCK)
        self._from_guest = os.open(d / self.OUT, os.O_RDWR | os.O_NONBLOCK)
        # the UART stays connected to nothing: the link is the FIFOs; faults report via semihosting
        self.cmd = [QEMU, "-M", machine, "-cpu", cpu, "-kernel", str(Path(elf).resolve()),
                    "-display", "none", "-monitor", "none", "-nodefaults", "-nic", "none",
                    "-serial", "null", "-semihosting-config", "enable=on,target=native"]
        if icount:
            self.cmd += ["-icount", icount]
        self.cmd += list(extra or [])
        self.log_path = Path(log_path).resolve() if log_path else None
        self._log = open(self.log_path, "w+b") if self.log_path else tempfile.TemporaryFile()
        self.proc = subprocess.Popen(self.cmd, stdin=subprocess.DEVNULL, stdout=self._log,
                                     stderr=self._log, start_new_session=True, close_fds=True,
                                     cwd=d, preexec_fn=_child_setup)

    def log_text(self) -> str:
        if self._log.closed:
            return self.log_path.read_text(errors="replace") if self.log_path and self.log_path.is_file() else ""
        return read_shared(self._log)

    def write(self, data: bytes) -> None:
        view = memoryview(data)
        deadline = time.monotonic() + self.write_timeout
        while view:
            try:
                view = view[os.write(self._to_guest, view):]
                continue
            except BlockingIOError:
                pass
            except OSError as e:
                raise TransportError(f"semihosting link write failed: {e}") from e
            left = deadline - time.monotonic()
            if left <= 0 or self.proc.poll() is not None:
                raise TransportError("semihosting link: the guest stopped reading (FIFO full)"
                                     + (f"; QEMU exited ({self.proc.returncode})" if self.proc.poll() is not None else ""))
            select.select([], [self._to_guest], [], min(left, 0.05))

    def _recv(self) -> bytes | None:
        try:
            return os.read(self._from_guest, 65536)
        except (BlockingIOError, InterruptedError):
            return None

    def read(self, timeout: float) -> bytes:
        start = time.monotonic()
        spin_until = start + min(timeout, self.spin_s)
        while True:                                  # spin (at least one try), then block
            data = self._recv()
            if data is not None:
                return data
            if time.monotonic() >= spin_until:
                break
        r, _, _ = select.select([self._from_guest], [], [], max(0.0, timeout - (time.monotonic() - start)))
        if not r:
            return b""
        data = self._recv()
        return b"" if data is None else data

    def close(self) -> None:
        if self._closed:
            return
        super().close()
        for fd in (self._to_guest, self._from_guest):   # the guest's SYS_READ sees its end of file
            try:
                os.close(fd)
            except OSError:
                pass
        if self.proc is not None and self.proc.poll() is None:
            try:
                self.proc.wait(timeout=1.0)             # the firmware exits 0 on the end of its input
            except subprocess.TimeoutExpired:
                pass
        kill_group(self.proc)
        self._log.close()
        self._dir.cleanup()


class SerialTransport(Transport):
    """A real board on a serial port (pyserial), e.g. SerialTransport('/dev/ttyACM0', 921600)."""

    name = "serial"

    def __init__(self, port: str, baud: int = 921600) -> None:
        super().__init__()
        import serial  # pyserial
        self._ser = serial.Serial(port, baudrate=baud, timeout=0, write_timeout=1.0)

    def write(self, data: bytes) -> None:
        self._ser.write(data)

    def read(self, timeout: float) -> bytes:
        deadline = time.monotonic() + timeout
        while True:
            n = self._ser.in_waiting
            if n:
                return self._ser.read(n)
            if time.monotonic() >= deadline:
                return b""
            time.sleep(0.0002)

    def close(self) -> None:
        if self._closed:
            return
        super().close()
        self._ser.close()
