"""Build the HIL firmware through firmware_c/Makefile (the one build entry) and return its path.

    build_firmware("host", gen_dir)  -> build/fw/<key>/host/tiltfw-host
    build_firmware("m4f", gen_dir)   -> build/fw/<key>/m4f/tiltfw.elf (f405: .bin, .hex beside it)

Bare-metal builds (firmware_c/Makefile's BOARDS): m4f, m4f-rt (QEMU mps2-an386), m7 (mps2-an500),
f405 (the STM32F405 flash image), f405-qemu (the same for QEMU's netduinoplus2), and each QEMU
board's lockstep build with the emulator-only semihosting link: m4f-semihost, m7-semihost,
f405-semihost; hil/boards.py maps the tiltctl target names onto them.

<key> hashes the controller folder's path and the names of its C files, so each GEN_DIR gets its
own build tree, and a re-export that adds or drops a source gets a fresh one (make's dependency
files of the old tree would name a source that is gone); make rebuilds what changed. Missing
tools raise ToolchainError (never a silent skip).

The MAVLink C headers are generated once per dialect and pymavlink (``mavlink_dir()``: the hash of
firmware_c/proto/tiltctl.xml, the pymavlink definitions it includes and pymavlink's place, as
hil/protocol.py keys its own) into build/fw/mavlink/<hash>/, under a lock, and every build tree
includes them from there (the Makefile's MAVDIR): mavgen took about 1 s of every fresh build tree.

The host firmware is built by clang (tiltctl.common.toolchain.HOST_FIRMWARE_CC) while SIL is built by
gcc (HOST_CC): the host's bit-exact verdict then crosses compilers as well as the link.

The host build gets ``-mfma`` (HOST_EXTRA) when the CPU has the FMA instructions (host_fma_flags):
the fast net kernels' fmaf is then one vfmadd instead of a libm call. fmaf is exactly rounded either
way, so the bits are the same (the host-vs-SIL/M4F bit tests prove it); -ffp-contract=off stays, so
nothing else is fused. A caller's own HOST_EXTRA replaces it.
"""
from __future__ import annotations

import hashlib
import shutil
import subprocess
import sys
from pathlib import Path

from hil.errors import TargetError
from tiltctl.common.paths import FIRMWARE, build_path
from tiltctl.common.toolchain import HOST_FIRMWARE_CC

ARM_BUILDS = ("m4f", "m4f-rt", "m4f-semihost", "m7", "m7-semihost", "f405", "f405-qemu", "f405-semihost")
ARM_TOOLS = ["make", "arm-none-eabi-gcc", "arm-none-eabi-objcopy"]
TOOLS = {"host": ["make", HOST_FIRMWARE_CC], **{b: ARM_TOOLS for b in ARM_BUILDS}}
OUTPUT = {"host": Path("host") / "tiltfw-host", **{b: Path(b) / "tiltfw.elf" for b in ARM_BUILDS}}


class BuildError(TargetError):
    pass


def host_fma_flags() -> list[str]:
    """["-mfma"] when this x86-64 CPU has FMA (the "fma" flag of /proc/cpuinfo), else []."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return []
    flags = next((ln.split(":", 1)[1].split() for ln in text.splitlines() if ln.startswith("flags")), [])
    return ["-mfma"] if "fma" in flags else []


def build_dir_for(gen_dir: Path) -> Path:
    gen_dir = Path(gen_dir).resolve()
    sources = sorted(p.name for p in gen_dir.glob("*.c"))
    key = hashlib.sha256("\n".join([str(gen_dir), *sources, HOST_FIRMWARE_CC]).encode()).hexdigest()[:12]
    return build_path("fw", key)


def mavlink_dir() -> Path:
    """The generated MAVLink C headers shared by every build tree (generated here when missing or
    older than the dialect; the board builds then only read them)."""
    from hil.protocol import _digest, file_lock
    mdir = build_path("fw", "mavlink", _digest())
    with file_lock(mdir.parent / f"{mdir.name}.lock"):
        cmd = ["make", "-s", "-C", str(FIRMWARE), "mavlink", f"MAVDIR={mdir}", f"MAVGEN={sys.executable}"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"{' '.join(cmd)} failed:\n{proc.stdout}\n{proc.stderr}")
    return mdir


def build_firmware(target: str, gen_dir: Path, build_dir: Path | None = None,
                   make_vars: dict[str, str] | None = None) -> Path:
    if target not in OUTPUT:
        raise ValueError(f"target must be one of {sorted(OUTPUT)}, got {target!r}")
    for tool in TOOLS[target]:
        if shutil.which(tool) is None:
            raise BuildError(f"{tool} not found on PATH: needed to build the {target} firmware")
    bdir = Path(build_dir) if build_dir else build_dir_for(gen_dir)
    if target == "host":
        make_vars = {"HOST_CC": HOST_FIRMWARE_CC, "HOST_EXTRA": " ".join(host_fma_flags()), **(make_vars or {})}
    cmd = ["make", "-C", str(FIRMWARE), target, f"GEN_DIR={Path(gen_dir).resolve()}",
           f"BUILD_DIR={bdir}", f"MAVGEN={sys.executable}", f"MAVDIR={mavlink_dir()}",
           *[f"{k}={v}" for k, v in (make_vars or {}).items()]]
    from hil.protocol import file_lock
    with file_lock(bdir / ".lock"):  # parallel test runs share the build tree
        proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"{' '.join(cmd)} failed:\n{proc.stdout}\n{proc.stderr}")
    out = bdir / OUTPUT[target]
    if not out.is_file():
        raise BuildError(f"{out} was not produced")
    return out
