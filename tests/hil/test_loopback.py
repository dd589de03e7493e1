"""Loopback of the firmware's parser and replies (tests/hil/loopback.c), under ASan and UBSan."""
from __future__ import annotations

import subprocess
from pathlib import Path

from tiltctl.common.toolchain import run_compiler
from hil import protocol

from hil_support import FAKE, REPO, require_tool


def test_firmware_loopback_sanitized(tmp_path):
    require_tool("gcc")
    inc = protocol.generate_c(tmp_path / "mavlink")
    exe = tmp_path / "loopback"
    run_compiler(["gcc", "-g", "-O1", "-std=c99", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off",
                  "-fno-math-errno", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                  f"-I{FAKE}", f"-I{REPO / 'firmware_c'}", f"-I{inc}",
                  str(Path(__file__).parent / "loopback.c"), str(REPO / "firmware_c" / "tilt_fw.c"),
                  str(FAKE / "tilt_ctl.c"), "-o", str(exe)])
    proc = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "loopback OK" in proc.stdout


STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion", "-Wdouble-promotion",
          "-Wfloat-equal", "-Wswitch-enum", "-ffp-contract=off", "-fno-math-errno", "-O2"]
ARM = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]


def test_firmware_sources_clean_under_strict_warnings(tmp_path):
    """Our C (not mavlink's, whose warnings tilt_mavlink.h confines) passes STYLE.md's strict set
    with gcc for the host and arm-none-eabi-gcc for the M4F (also C11)."""
    require_tool("gcc")
    require_tool("arm-none-eabi-gcc")
    inc = protocol.generate_c(tmp_path / "mavlink")
    fw = REPO / "firmware_c"
    incs = [f"-I{FAKE}", f"-I{fw}", f"-I{inc}", f"-I{fw / 'boards' / 'mps2-an386'}", f"-I{fw / 'boards'}"]
    for std in ("-std=c99", "-std=c11"):
        flags = [f for f in STRICT if not f.startswith("-std")] + [std]
        for src in (fw / "tilt_fw.c", fw / "boards" / "host" / "board_host.c", FAKE / "tilt_ctl.c"):
            run_compiler(["gcc", *flags, *incs, "-c", str(src), "-o", str(tmp_path / "x.o")])
        for src in (fw / "tilt_fw.c", fw / "boards" / "mps2-an386" / "board_mps2.c",
                    fw / "boards" / "mps2-an386" / "startup.c", fw / "boards" / "mps2-an386" / "uart_mps2.c",
                    fw / "boards" / "cortex_m.c", fw / "boards" / "semihost.c", FAKE / "tilt_ctl.c"):
            run_compiler(["arm-none-eabi-gcc", *ARM, *flags, *incs, "-c", str(src), "-o", str(tmp_path / "y.o")])


def test_runtime_and_generated_c_clean_under_strict_warnings(tmp_path):
    """The runtime (tilt_ctl.c, tilt_traj.c, tilt_math.c) and every generated file of a controller
    build under the same strict set, C99 and C11, for the host (gcc, clang) and the M4F."""
    require_tool("gcc")
    require_tool("clang")
    require_tool("arm-none-eabi-gcc")
    from tiltctl.common.paths import RUNTIME_SOURCES
    from shared_gen import exact_gen
    gen = exact_gen()
    fw = REPO / "firmware_c"
    srcs = [*sorted(gen.glob("*.c")), *[fw / f for f in RUNTIME_SOURCES]]
    for std in ("-std=c99", "-std=c11"):
        flags = [f for f in STRICT if not f.startswith("-std")] + [std]
        for cc in (["gcc"], ["clang"], ["arm-none-eabi-gcc", *ARM]):
            for src in srcs:
                run_compiler([*cc, *flags, f"-I{gen}", f"-I{fw}", "-c", str(src), "-o", str(tmp_path / "z.o")])

