"""Support for the HIL tests: the fake controller, its SIL library, the firmware builds, a plant.

Nothing here skips: a missing compiler, QEMU or pymavlink fails the test that needs it, loudly.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from hil.build import build_firmware
from hil.sil import SilController

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
FAKE = HERE / "fake_ctl"
REPORT = REPO / "build" / "hil" / "figures.json"

TRAJ = {"amplitude": [0.5, 0.4, 0.3, 0.1, 0.1, 0.2],
        "frequency": [1.0, 2.0, 0.5, 3.0, 1.5, 0.7],
        "phase": [0.0, 0.1, 0.2, 0.3, 0.4, 0.5],
        "offset": [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]}
DT = 0.001


def require_tool(tool: str) -> str:
    path = shutil.which(tool)
    if path is None:
        pytest.fail(f"{tool} is required by this test and is not on PATH (see the README's set-up)",
                    pytrace=False)
    return path


def record_figure(key: str, value) -> None:
    """Keep measured figures in build/hil/figures.json for the report."""
    REPORT.parent.mkdir(parents=True, exist_ok=True)
    data = json.loads(REPORT.read_text()) if REPORT.is_file() else {}
    data[key] = value
    REPORT.write_text(json.dumps(data, indent=2, sort_keys=True))


class DummyPlant:
    """A deterministic stand-in plant (float64 numpy), fed back as float32 measurements."""

    def __init__(self) -> None:
        self.x = np.zeros(6)
        self.xd = np.zeros(6)

    def __call__(self, k, out):
        acc = (out.w.astype(np.float64) - 600.0) * 1e-3
        a6 = np.array([acc[0], acc[1], acc[2], out.beta[0], out.beta[1], acc[3]], dtype=np.float64)
        self.xd = self.xd + DT * (a6 - 0.5 * self.xd)
        self.x = self.x + DT * self.xd
        return self.x.astype(np.float32), self.xd.astype(np.float32)


@pytest.fixture
def plant():
    return DummyPlant()


@pytest.fixture(scope="session")
def fake_gen_dir() -> Path:
    return FAKE


@pytest.fixture(scope="session")
def sil_ctl(fake_gen_dir):
    require_tool("gcc")
    return SilController(fake_gen_dir)


@pytest.fixture(scope="session")
def host_fw(fake_gen_dir) -> Path:
    require_tool("clang")
    require_tool("make")
    return build_firmware("host", fake_gen_dir)


@pytest.fixture(scope="session")
def m4f_elf(fake_gen_dir) -> Path:
    require_tool("arm-none-eabi-gcc")
    require_tool("make")
    return build_firmware("m4f", fake_gen_dir)


@pytest.fixture(scope="session")
def m4f_rt_elf(fake_gen_dir) -> Path:
    require_tool("arm-none-eabi-gcc")
    return build_firmware("m4f-rt", fake_gen_dir)


@pytest.fixture(scope="session")
def qemu() -> str:
    return require_tool("qemu-system-arm")


def sil_reference(sil_ctl, n_steps: int):
    from hil.sil import run_sil
    return run_sil(sil_ctl, TRAJ, DT, n_steps, DummyPlant(), np.zeros(6), np.zeros(6))
