"""The generated controller also builds warning-free with clang (which warns on more than gcc, e.g.
unused static functions), for the host and for the Cortex-M4F target triple."""
import shutil
import subprocess

import pytest

from shared_gen import exact_gen
from tiltctl.common.toolchain import FIRMWARE, STRICT_WARNINGS


@pytest.mark.parametrize("target", [[], ["--target=thumbv7em-none-eabihf", "-mcpu=cortex-m4", "-mfloat-abi=hard",
                                         "-mfpu=fpv4-sp-d16", "-ffreestanding"]])
def test_generated_c_is_clang_clean(target, tmp_path):
    if shutil.which("clang") is None:
        pytest.fail("clang is required (make setup installs it)", pytrace=False)
    gen = exact_gen()
    for src in sorted(gen.glob("*.c")):
        cmd = ["clang", *target, *STRICT_WARNINGS, "-ffp-contract=off", "-fno-math-errno", "-O2",
               f"-I{gen}", f"-I{FIRMWARE}", "-c", str(src), "-o", str(tmp_path / (src.stem + ".o"))]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        assert proc.returncode == 0, f"{src.name}:\n{proc.stderr}"
