"""The C compilers the project drives, with its quality flags, in one place.

Every compile goes through ``run_compiler`` (argument lists, never a shell, no chdir), so a failure
shows the exact command and the compiler's message.
"""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path
from tiltctl.common.paths import FIRMWARE, REPO  # noqa: F401 - re-exported for the toolchain's callers


# Determinism: no FMA contraction, no fast-math, C99 (which turns contraction off in gcc as well).
DETERMINISM = ["-ffp-contract=off", "-fno-fast-math", "-fno-math-errno"]
STRICT_WARNINGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion",
                   "-Wdouble-promotion", "-Wfloat-equal", "-Wswitch-enum"]
HOST_CC = "gcc"                 # SIL and every in-process build
# The host firmware (firmware_c/Makefile's HOST_CC, hil/build.py) is built by the other compiler, so that
# every host-vs-SIL bit-exact verdict crosses compilers, not only the link.
HOST_FIRMWARE_CC = "clang"
ARM_CC = "arm-none-eabi-gcc"
ARM_CPU = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]


class ToolchainError(RuntimeError):
    """A compiler is missing or a compile failed; the message says which and why."""


def require(tool: str) -> str:
    path = shutil.which(tool)
    if path is None:
        raise ToolchainError(f"{tool} not found on PATH; run the README's set-up (make setup) to install it")
    return path


def run_compiler(cmd: list[str]) -> subprocess.CompletedProcess:
    require(cmd[0])
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise ToolchainError(f"compile failed ({' '.join(map(str, cmd))}):\n{proc.stderr}")
    return proc


def compile_host_shared(sources, out: Path, include_dirs=(), extra_flags=(), opt="-O2") -> Path:
    """Build a host shared library (for ctypes) with the strict flags."""
    out = Path(out)
    cmd = [HOST_CC, opt, "-fPIC", "-shared", *STRICT_WARNINGS, *DETERMINISM, *extra_flags,
           *[f"-I{d}" for d in include_dirs], *map(str, sources), "-o", str(out), "-lm"]
    run_compiler(cmd)
    return out


def compile_host_exe(sources, out: Path, include_dirs=(), extra_flags=(), opt="-O2") -> Path:
    out = Path(out)
    cmd = [HOST_CC, opt, *STRICT_WARNINGS, *DETERMINISM, *extra_flags,
           *[f"-I{d}" for d in include_dirs], *map(str, sources), "-o", str(out), "-lm"]
    run_compiler(cmd)
    return out


def compile_arm_object(source: Path, out: Path, include_dirs=(), extra_flags=(), opt="-O2") -> Path:
    """Compile one translation unit for the Cortex-M4F (hard-float ABI)."""
    out = Path(out)
    cmd = [ARM_CC, *ARM_CPU, opt, "-ffunction-sections", "-fdata-sections", *STRICT_WARNINGS,
           *DETERMINISM, *extra_flags, *[f"-I{d}" for d in include_dirs], "-c", str(source), "-o", str(out)]
    run_compiler(cmd)
    return out
