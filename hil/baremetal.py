"""Bare-metal programs on an emulated board: build one through firmware_c/Makefile (the board's
start-up, the firmware's flags and link; the program's sources define main) and run it under QEMU
with semihosting. The one helper the math and net benchmarks and their tests use for on-target figures.

    elf = build_program("math_cost", [Path("cost.c")], extra_flags=["-Wno-conversion"])
    text = run_program(elf, icount=True)       # what the program printed (tilt_semihost_write0)
    elf7 = build_program("math_cost", [...], board="m7"); run_program(elf7, board="m7")

``board`` is a key of hil.boards.BOARDS (default ``m4f``, QEMU mps2-an386); the program is built
with that board's QEMU image (``f405``: the netduinoplus2 link). Under ``icount=True``
(``-icount shift=7,align=off,sleep=off``) one guest instruction is 128 ns of virtual time: on the
mps2 boards exactly 3.2 ticks of SysTick (CLKSOURCE=1, 25 MHz), on the f405 21.504 ticks (a fixed
168 MHz in QEMU), so a program can time itself in instructions (TARGET.md).
"""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from hil.boards import BOARDS
from hil.build import BuildError
from hil.errors import TargetError, tail
from hil.transports import QEMU_ICOUNT as ICOUNT  # the lockstep runs' setting
from tiltctl.common.paths import FIRMWARE, build_path

QEMU = "qemu-system-arm"


def _board(board: str):
    if board not in BOARDS:
        raise ValueError(f"board must be one of {sorted(BOARDS)}, got {board!r}")
    return BOARDS[board]


def build_program(name: str, sources, *, extra_flags=(), opt: str = "-O2", build_dir: Path | None = None,
                  board: str = "m4f") -> Path:
    """The ELF of a bare-metal program: ``sources`` (absolute paths; one defines ``int main(void)``)
    with the board's start-up, UART, semihosting and tilt_math.c, built by ``make program``."""
    build = _board(board).qemu_build
    for tool in ("make", "arm-none-eabi-gcc"):
        if shutil.which(tool) is None:
            raise BuildError(f"{tool} not found on PATH: needed to build the bare-metal program {name!r}")
    bdir = Path(build_dir) if build_dir else build_path("program-builds")
    srcs = " ".join(str(Path(s).resolve()) for s in sources)
    cmd = ["make", "-C", str(FIRMWARE), "program", f"BUILD_DIR={bdir}", f"PROGRAM_NAME={name}",
           f"PROGRAM_SRCS={srcs}", f"PROGRAM_EXTRA={' '.join(extra_flags)}", f"PROGRAM_OPT={opt}",
           f"PROGRAM_BOARD={build}", f"MAVGEN={sys.executable}"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"{' '.join(cmd)} failed:\n{proc.stdout}\n{proc.stderr}")
    elf = bdir / "program" / build / name / f"{name}.elf"
    if not elf.is_file():
        raise BuildError(f"{elf} was not produced")
    return elf


def run_program(elf: Path, *, icount: bool = False, timeout: float = 120.0, board: str = "m4f") -> str:
    """Run a program ELF on the board's QEMU machine until it exits (semihosting); what it printed.
    A non-zero exit status (its main's, or a fault's) is a TargetError with that output."""
    if shutil.which(QEMU) is None:
        raise TargetError(f"{QEMU} not found on PATH (apt-get install qemu-system-arm)")
    b = _board(board)
    cmd = [QEMU, "-M", b.machine, "-cpu", b.cpu, "-display", "none", "-monitor", "none", "-serial", "none",
           "-semihosting-config", "enable=on,target=native", "-kernel", str(elf)]
    if icount:
        cmd += ["-icount", ICOUNT]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        raise TargetError(f"{' '.join(cmd)}: no exit within {timeout:g} s", output=tail(str(exc.stdout or ""))) from None
    out = proc.stdout + proc.stderr
    if proc.returncode != 0:
        raise TargetError(f"{' '.join(cmd)} exited with status {proc.returncode}", output=tail(out))
    return out
