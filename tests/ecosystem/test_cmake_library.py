"""The exported controller as a CMake library (issue 17): `cmake -S <export folder>` builds the static
library tiltctl::tilt_ctl, and the rate-loop example (firmware_c/examples/rate_loop) links against
it for the host and the Cortex-M4F. The host build is run on the states a SIL flight saw and gives
the SIL's commands bit for bit; the float-ABI check accepts the M4F and the M7's double FPU and
refuses soft-float and x87 excess precision."""
import shutil
import struct
import subprocess

import numpy as np
import pytest

from codegen import cmake
from hil.plant_link import traj_dict
from tiltctl.app import cli, hil_run
from tiltctl.common.paths import FIRMWARE
from tiltctl.vehicle import trajectory
from tiltctl.vehicle.plant import Challenges

EXAMPLE = FIRMWARE / "examples" / "rate_loop"
M4F_TOOLCHAIN = FIRMWARE / "examples" / "cmake" / "arm-none-eabi-cortex-m4f.cmake"
STEPS = 300


def cmake_run(*args, cwd=None) -> subprocess.CompletedProcess:
    if shutil.which("cmake") is None:
        raise AssertionError("cmake not found on PATH (make setup installs it)")
    return subprocess.run(["cmake", *map(str, args)], capture_output=True, text=True, cwd=cwd)


def configure_and_build(src, build, *defs) -> subprocess.CompletedProcess:
    proc = cmake_run("-S", src, "-B", build, "-DCMAKE_BUILD_TYPE=Release", *defs)
    if proc.returncode == 0:
        proc = cmake_run("--build", build, "--parallel", "2")
    return proc


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """Two exported controllers: the exact-model one, and a (quick-trained) LSTM PDP with its nets."""
    d = tmp_path_factory.mktemp("cmake_ctl")
    assert cli.main(["export", "--exact", "--out", str(d / "exact"), "--no-progress"]) == 0
    assert cli.main(["collect", "--out", str(d / "data"), "--duration", "2", "--no-progress"]) == 0
    assert cli.main(["train", "pdp", "--arch", "lstm", "--data", str(d / "data"), "--out", str(d / "lstm-model"),
                     "--quick", "--max-epochs", "1", "--no-progress"]) == 0
    assert cli.main(["export", "--model", str(d / "lstm-model"), "--out", str(d / "lstm"), "--no-progress"]) == 0
    return {"exact": d / "exact", "lstm": d / "lstm"}


def test_the_export_writes_a_cmake_library_target(exported):
    text = (exported["lstm"] / "CMakeLists.txt").read_text()
    assert "add_library(tilt_ctl STATIC" in text and "add_library(tiltctl::tilt_ctl ALIAS tilt_ctl)" in text
    assert "-ffp-contract=off" in text and cmake.CHECK_FILE in text
    assert "tilt_nn_" in text                          # the nets' C is in the library
    assert (exported["lstm"] / cmake.CHECK_FILE).is_file()


def sil_flight(gen):
    """A short challenged SIL flight of the test trajectory: the trajectory, what the C saw and gave."""
    traj = trajectory.maneuver(5)
    spec = hil_run.HilSpec(target="sil", controller=hil_run.ControllerArtefact(gen=gen),
                           flight=hil_run.Flight(traj, STEPS * hil_run.DT, Challenges.parse(None, all_on=True), 1),
                           keep_result=True)
    return traj, hil_run.run(spec, progress_print=False)["_lockstep"]


def estimator_stream(traj, res) -> bytes:
    """The host board's stdin: the trajectory, the step count, then the states the SIL saw as a flight
    stack's estimator publishes them (NED, FRD; a sign flip is exact in float32)."""
    t = traj_dict(traj)
    head = np.concatenate([np.asarray(t[k], np.float32) for k in ("amplitude", "frequency", "phase", "offset")])
    flip = np.array([1, -1, -1], np.float32)
    x, xd = res.x_in.astype(np.float32), res.x_dot_in.astype(np.float32)
    est = np.concatenate([x[:, :3] * flip, xd[:, :3] * flip, x[:, 3:6] * flip, xd[:, 3:6] * flip], axis=1)
    return head.tobytes() + struct.pack("<I", res.steps) + est.astype("<f4").tobytes()


@pytest.mark.parametrize("which", ["exact", "lstm"])
def test_the_example_on_the_host_gives_the_sil_commands_bit_for_bit(exported, tmp_path, which):
    build = tmp_path / "host"
    proc = configure_and_build(EXAMPLE, build, f"-DTILTCTL_CONTROLLER_DIR={exported[which]}")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    traj, res = sil_flight(exported[which])
    run = subprocess.run([str(build / "rate_loop")], input=estimator_stream(traj, res), capture_output=True,
                         timeout=60)
    assert run.returncode == 0, run.stderr
    rec = np.frombuffer(run.stdout, dtype=np.dtype([("status", "<i4"), ("w", "<f4", 4), ("beta", "<f4", 4)]))
    assert len(rec) == res.steps == STEPS
    assert np.array_equal(rec["status"], res.status.astype(np.int32))
    assert np.array_equal(rec["w"].view(np.uint32), res.w.astype(np.float32).view(np.uint32))
    assert np.array_equal(rec["beta"].view(np.uint32), res.beta.astype(np.float32).view(np.uint32))
    # a real flight: the rotors spin (the "ls" law may stop one for the start's first steps, while
    # the tilts it needs are out of the servos' reach)
    assert (rec["w"].max(axis=1) > 0).all() and (rec["w"] > 0).mean() > 0.9
    assert f"{STEPS} steps" in run.stderr.decode()


def test_the_example_builds_for_the_cortex_m4f(exported, tmp_path):
    build = tmp_path / "m4f"
    proc = configure_and_build(EXAMPLE, build, f"-DTILTCTL_CONTROLLER_DIR={exported['lstm']}",
                               f"-DCMAKE_TOOLCHAIN_FILE={M4F_TOOLCHAIN}")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    elf = build / "rate_loop.elf"
    attrs = subprocess.run(["arm-none-eabi-readelf", "-A", str(elf)], capture_output=True, text=True).stdout
    assert "Tag_CPU_arch: v7E-M" in attrs and "Tag_FP_arch: VFPv4-D16" in attrs, attrs       # M4F, FPv4
    assert "Tag_ABI_VFP_args: VFP registers" in attrs, attrs                                 # hard-float ABI
    syms = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True).stdout
    assert " T tilt_ctl_step" in syms and " T rate_loop_tick" in syms and " T SysTick_Handler" in syms


def library_configure(exported, tmp_path, name, cflags, toolchain=M4F_TOOLCHAIN):
    """Configure and build the library alone; ``cflags`` replace the toolchain file's CPU flags."""
    defs = [f"-DCMAKE_C_FLAGS={cflags}"] + ([f"-DCMAKE_TOOLCHAIN_FILE={toolchain}"] if toolchain else [])
    return configure_and_build(exported["exact"], tmp_path / name, *defs)


def test_a_callers_fast_math_flag_is_overridden(exported, tmp_path):
    """-ffast-math in the flight stack's flags comes before the library's -fno-fast-math, so the
    library (and the check compiled into it, which #errors on __FAST_MATH__) builds without it."""
    proc = library_configure(exported, tmp_path, "fast", "-ffast-math", None)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    flags = (tmp_path / "fast" / "CMakeFiles" / "tilt_ctl.dir" / "flags.make").read_text()
    assert flags.index("-ffast-math") < flags.index("-fno-fast-math") < flags.index("-ffp-contract=off")


@pytest.mark.parametrize("name, cflags", [
    ("m7", "-mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard"),      # a double-precision FPU
    ("softfp", "-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=softfp"),   # FPU arithmetic, integer-register calls
])
def test_the_float_abi_check_accepts_a_double_fpu_and_softfp(exported, tmp_path, name, cflags):
    """Cortex-M7 (FPv5-D16): float stays binary32, no excess precision: the library builds; so does
    the M4F's FPU with the softfp calling convention."""
    proc = library_configure(exported, tmp_path, name, cflags)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert (tmp_path / name / "libtilt_ctl.a").is_file()


@pytest.mark.parametrize("name, cflags, toolchain, why", [
    ("soft", "-mcpu=cortex-m4 -mfloat-abi=soft", M4F_TOOLCHAIN, "tiltctl: soft-float build"),
    ("x87", "-mfpmath=387", None, "tiltctl: float expressions would be evaluated in excess precision"),
])
def test_the_float_abi_check_refuses_at_configure_time(exported, tmp_path, name, cflags, toolchain, why):
    proc = library_configure(exported, tmp_path, name, cflags, toolchain)
    assert proc.returncode != 0
    assert why in proc.stderr, proc.stderr[-2000:]
    assert not (tmp_path / name / "libtilt_ctl.a").exists()
