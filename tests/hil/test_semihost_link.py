"""Each QEMU board's emulator-only byte path (m4f-semihost, m7-semihost, f405-semihost: two host
FIFOs through semihosting SYS_READ / SYS_WRITE, firmware_c/boards/semihost_link.c;
hil/transports.py QemuSemihostTransport) against its UART path: the same answers and the same
counted instructions per step, the end of the link, and which path each run takes."""
from __future__ import annotations

import time

import numpy as np
import pytest

from hil.boards import BOARDS
from hil.build import build_firmware
from hil.compare import compare_runs
from hil.lockstep import run_lockstep
from hil.targets import board_link
from hil.transports import QEMU_ICOUNT as ICOUNT, QemuSemihostTransport, QemuTransport
from hil_support import DT, TRAJ, DummyPlant, require_tool, sil_reference



def _elf(build: str, gen_dir):
    require_tool("arm-none-eabi-gcc")
    return build_firmware(build, gen_dir)


def _fly(transport_cls, board, elf, n, tmp_path, name):
    with transport_cls(elf, icount=ICOUNT, machine=board.machine, cpu=board.cpu,
                       log_path=tmp_path / f"{name}.log") as t:
        res = run_lockstep(t, TRAJ, DT, n, DummyPlant(), np.zeros(6), np.zeros(6), shutdown=True)
        code = t.wait(10.0)
        log = t.log_text()
    return res, code, log


@pytest.mark.parametrize("target", list(BOARDS))
def test_semihost_link_bit_exact_with_the_uart_path_s_instruction_counts(target, fake_gen_dir, sil_ctl, qemu,
                                                                         tmp_path):
    board = BOARDS[target]
    n = 400
    sil = sil_reference(sil_ctl, n)
    semi, code, log = _fly(QemuSemihostTransport, board, _elf(board.semihost_build, fake_gen_dir), n, tmp_path,
                           "semi")
    assert code == 0, log                      # SYS_EXIT_EXTENDED after the shutdown command
    cmp = compare_runs(sil, semi)
    assert cmp["bit_exact"], cmp["first"]
    assert semi.cost_unit == 1 and semi.cost.min() > 0
    # every frame the host sent arrived whole: the trajectory, n steps, the status request, and the resends
    # of steps whose answer came later than the step timeout (a loaded machine), which the host counts
    assert semi.link_status["frames_ok"] == n + 2 + semi.retries and semi.link_status["parse_errors"] == 0
    uart, code_u, log_u = _fly(QemuTransport, board, _elf(board.qemu_build, fake_gen_dir), n, tmp_path, "uart")
    assert code_u == 0, log_u
    assert compare_runs(sil, uart)["bit_exact"] and compare_runs(uart, semi)["bit_exact"]
    # the byte path is outside the measured step: every step's counted instructions are the UART's
    assert np.array_equal(uart.cost, semi.cost), "per-step instructions differ between the byte paths"
    print(f"{target} lockstep: semihosting link {semi.steps_per_s:.0f} steps/s, UART {uart.steps_per_s:.0f} steps/s")


@pytest.mark.parametrize("target", list(BOARDS))
def test_semihost_link_end_of_input_exits_the_firmware(target, fake_gen_dir, qemu, tmp_path):
    """Closing the host's end of the FIFOs is the end of the firmware's input (TILT_BOARD_EOF): it
    exits 0 by itself (QEMU holds its big lock while the guest waits in SYS_READ, so a SIGTERM
    alone could not stop it)."""
    board = BOARDS[target]
    t = QemuSemihostTransport(_elf(board.semihost_build, fake_gen_dir), icount=ICOUNT, machine=board.machine,
                              cpu=board.cpu, log_path=tmp_path / "eof.log")
    res = run_lockstep(t, TRAJ, DT, 5, DummyPlant(), np.zeros(6), np.zeros(6))
    assert res.steps == 5 and t.proc.poll() is None
    start = time.monotonic()
    t.close()
    assert t.proc.returncode == 0, t.log_text()
    assert time.monotonic() - start < 0.9       # before kill_group's 1 s grace: the firmware exited itself


def test_link_choice():
    for target in ("m4f", "m7", "f405"):
        assert board_link(target, None, False) == "semihost", target
        assert board_link(target, "uart", False) == "uart", target
        assert board_link(target, None, True) == "uart", target   # the real-time mode needs the read timeout
    assert board_link("host", None, False) == "pty" and board_link("host", "socket", True) == "socket"
    assert board_link("sil", None, False) is None
    for bad in (("m4f", "semihost", True), ("m7", "semihost", True), ("f405", "semihost", True),
                ("host", "uart", False), ("sil", "pty", False), ("m4f", "tcp", False), ("serial", "semihost", False)):
        with pytest.raises(ValueError):
            board_link(*bad)
