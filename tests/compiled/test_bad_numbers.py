"""Bad numbers into the generated controller (the exact-model SMC, tests/shared_gen.py's export), through the SIL.

The contract (firmware_c/tilt_ctl_api.h): whatever the input, tilt_ctl_step writes a finite command,
w in [0, w_max], and a status in {TILT_OK 0, TILT_SATURATED 1, TILT_REJECTED_INPUT -1, TILT_SINGULAR -2};
a negative status comes with exactly the safe output (tilt_ctl_safe_output: hover w, zero beta, s 0).

* hypothesis over arbitrary float32 bit patterns (NaN with payloads, +-inf, subnormals, huge, -0)
  and arbitrary step numbers;
* the named cases: NaN / inf in each input, huge values, |theta| beyond the 85 deg envelope;
* a singular G G^T: the exact model's G(x) cannot be made singular from states inside the envelope
  (checked on a grid of attitudes, the smallest pivot stays far above TILT_CTL_PIVOT_MIN), so the
  law unit `tilt_smc_law` is driven directly via ctypes with singular G, and the glue
  (tilt_ctl.c) is built against a stub a(x), G(x) that returns a singular G, to check that the
  glue turns it into TILT_SINGULAR with the safe output.
"""
from __future__ import annotations

import ctypes
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tiltctl.common import toolchain
from hil.sil import FIRMWARE, SilController

STATUSES = {0, 1, -1, -2}
FP = ctypes.POINTER(ctypes.c_float)
TRAJ = {"amplitude": [0.5, 0.4, 0.3, 0.1, 0.1, 0.2], "frequency": [1.0, 2.0, 0.5, 3.0, 1.5, 0.7],
        "phase": [0.0, 0.1, 0.2, 0.3, 0.4, 0.5], "offset": [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]}


def _require(tool):
    if shutil.which(tool) is None:
        pytest.fail(f"{tool} is required by this test and is not on PATH", pytrace=False)


def exact_gen_dir() -> Path:
    from shared_gen import exact_gen
    return exact_gen()


def _define(name: str) -> float:
    text = (exact_gen_dir() / "tilt_ctl_model.h").read_text()
    m = re.search(rf"#define {name} ([-+0-9.eE]+)f", text)
    assert m, name
    return float(np.float32(m.group(1)))


@pytest.fixture(scope="module")
def ctl():
    _require("gcc")
    c = SilController(exact_gen_dir())
    assert c.init(TRAJ, 1e-3) == 0
    return c


@pytest.fixture(scope="module")
def limits():
    return {"w_max": _define("TILT_CTL_W_MAX"), "theta": _define("TILT_CTL_THETA_ENVELOPE"),
            "pivot_min": _define("TILT_CTL_PIVOT_MIN")}


def _check_contract(ctl, limits, k, x, xd):
    status, w, beta, s = ctl.step(k, x, xd)
    assert status in STATUSES, status
    for v in (w, beta, s):
        assert np.isfinite(v).all(), (status, w, beta, s)
    assert (w >= 0.0).all() and (w <= limits["w_max"]).all(), w
    if status < 0:
        sw, sb, ss = ctl.safe_output()
        for a, b in ((w, sw), (beta, sb), (s, ss)):
            assert np.array_equal(a.view(np.uint32), b.view(np.uint32))
    return status


# float32 values of every kind, half of them from raw bit patterns (NaN payloads, subnormals).
F32 = st.one_of(
    st.floats(width=32, allow_nan=True, allow_infinity=True, allow_subnormal=True),
    st.integers(0, 2 ** 32 - 1).map(lambda b: np.array([b], np.uint32).view(np.float32)[0]),
    st.sampled_from([0.0, -0.0, 1e-45, -1e-45, 1.17549435e-38, 3.4028235e38, -3.4028235e38, 1e20, -1e20]),
    st.floats(-4.0, 4.0, width=32))
VEC6 = st.lists(F32, min_size=6, max_size=6).map(lambda v: np.array(v, np.float32))


@settings(max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(k=st.integers(0, 2 ** 32 - 1), x=VEC6, xd=VEC6)
def test_any_float32_input_gives_a_defined_finite_output(ctl, limits, k, x, xd):
    _check_contract(ctl, limits, k, x, xd)


@settings(max_examples=500, deadline=None)
@given(x=st.lists(st.floats(-0.5, 0.5, width=32), min_size=6, max_size=6),
       xd=st.lists(st.floats(-2.0, 2.0, width=32), min_size=6, max_size=6),
       k=st.integers(0, 100000), i=st.integers(0, 11), bad=st.sampled_from([np.nan, np.inf, -np.inf, 3e38]))
def test_one_bad_component_in_a_sane_state(ctl, limits, x, xd, k, i, bad):
    x, xd = np.array(x, np.float32), np.array(xd, np.float32)
    (x if i < 6 else xd)[i % 6] = bad
    status = _check_contract(ctl, limits, k, x, xd)
    if not np.isfinite(bad):
        assert status == -1


def test_named_bad_numbers(ctl, limits):
    z = np.zeros(6, np.float32)
    nan_payload = np.array([0x7FC0DEAD], np.uint32).view(np.float32)[0]
    snan = np.array([0x7F800001], np.uint32).view(np.float32)[0]
    for bad in (np.nan, -np.nan, nan_payload, snan, np.inf, -np.inf):
        for i in range(12):
            x, xd = z.copy(), z.copy()
            (x if i < 6 else xd)[i % 6] = bad
            assert _check_contract(ctl, limits, 5, x, xd) == -1
    for huge in (1e30, -1e30, 3.4028235e38):
        for i in range(12):
            x, xd = z.copy(), z.copy()
            (x if i < 6 else xd)[i % 6] = huge
            _check_contract(ctl, limits, 5, x, xd)
    # a sane state is OK or saturated
    assert _check_contract(ctl, limits, 0, np.array([0, 0, 1, 0, 0, 0], np.float32), z) in (0, 1)


def test_sliding_surface_is_finite_for_huge_inputs(ctl, limits):
    """A huge finite state (outside model.STATE_LIMITS) is rejected, so s never overflows to inf."""
    x = np.zeros(6, np.float32)
    x[2] = 3.4028235e38
    status, w, beta, s = ctl.step(0, x, np.zeros(6, np.float32))
    assert np.isfinite(w).all() and np.isfinite(beta).all()
    assert np.isfinite(s).all() or status < 0, (status, s)


def test_euler_singularity_beyond_85_degrees_is_rejected(ctl, limits):
    env = limits["theta"]
    assert abs(np.degrees(env) - 85.0) < 1e-4
    z = np.zeros(6, np.float32)
    inside = np.nextafter(np.float32(env), np.float32(0))
    beyond = [np.nextafter(np.float32(env), np.float32(10)), np.float32(np.radians(86)),
              np.float32(np.pi / 2), np.float32(-np.pi / 2), np.float32(3.0), np.float32(-1e9)]
    for th in beyond:
        x = z.copy()
        x[4] = th
        assert _check_contract(ctl, limits, 3, x, z) == -1, th
    for th in (env, -env, inside):
        x = z.copy()
        x[4] = th
        assert _check_contract(ctl, limits, 3, x, z) in STATUSES - {-1}


# -- singular G ---------------------------------------------------------------------------------

STUB_AFFINE = r"""
#include "tilt_model_affine.h"
/* Test stub: a(x) = 0 and a G(x) chosen by x[0] (the test's selector), x[1] the scale. */
void tilt_model_affine(const float x[12], float a[6], float g[48])
{
    for (int i = 0; i < 6; ++i) { a[i] = 0.0f; }
    for (int i = 0; i < 48; ++i) { g[i] = 0.0f; }
    const int mode = (int)x[0];
    if (mode == 1) {              /* rank 1: every column the same */
        for (int c = 0; c < 8; ++c) { for (int r = 0; r < 6; ++r) { g[r + 6 * c] = x[1] * (float)(r + 1); } }
    } else if (mode == 2) {       /* row 5 zero: rank 5 */
        for (int c = 0; c < 8; ++c) { for (int r = 0; r < 5; ++r) { g[r + 6 * c] = (float)((r + c) % 3 + 1) * x[1]; } }
    } else if (mode == 3) {       /* tiny: G G^T ~ 1e-30 */
        for (int c = 0; c < 8; ++c) { for (int r = 0; r < 6; ++r) { g[r + 6 * c] = (r == c) ? 1e-15f : 0.0f; } }
    }
}
"""


@pytest.fixture(scope="module")
def law_lib(tmp_path_factory):
    """tilt_smc_law + tilt_model_affine of the exact export, for direct calls."""
    _require("gcc")
    gen = exact_gen_dir()
    out = tmp_path_factory.mktemp("law") / "liblaw.so"
    toolchain.compile_host_shared([gen / "tilt_smc_law.c", gen / "tilt_model_affine.c", FIRMWARE / "tilt_math.c"],
                                  out, include_dirs=[gen, FIRMWARE])
    lib = ctypes.CDLL(str(out))
    lib.tilt_smc_law.restype = None
    lib.tilt_smc_law.argtypes = [FP] * 13
    lib.tilt_model_affine.restype = None
    lib.tilt_model_affine.argtypes = [FP] * 3
    return lib


def _p(a):
    return a.ctypes.data_as(FP)


def _law(lib, x, xd, ref, a, g):
    w, beta, s = np.zeros(4, np.float32), np.zeros(4, np.float32), np.zeros(6, np.float32)
    pivot, sat = np.zeros(1, np.float32), np.zeros(1, np.float32)
    beta_hat, dt, beta_next = np.zeros(4, np.float32), np.full(1, 1e-3, np.float32), np.zeros(4, np.float32)
    lib.tilt_smc_law(_p(x), _p(xd), _p(ref), _p(a), _p(g), _p(beta_hat), _p(dt), _p(w), _p(beta), _p(s), _p(pivot),
                     _p(sat), _p(beta_next))
    return w, beta, s, float(pivot[0]), float(sat[0])


def test_exact_model_g_is_never_singular_inside_the_envelope(law_lib, limits):
    """Why the glue cannot be forced singular from states: over attitudes up to the envelope the
    smallest Cholesky pivot of the row-scaled G G^T stays orders of magnitude above the threshold."""
    z6 = np.zeros(6, np.float32)
    ref = np.zeros(18, np.float32)
    env = limits["theta"]
    pivots = []
    for phi in np.linspace(-3.1, 3.1, 9):
        for th in np.linspace(-env, env, 9):
            for psi in np.linspace(-3.1, 3.1, 5):
                x12 = np.zeros(12, np.float32)
                x12[3:6] = phi, th, psi
                a, g = np.zeros(6, np.float32), np.zeros(48, np.float32)
                law_lib.tilt_model_affine(_p(x12), _p(a), _p(g))
                *_, pivot, _ = _law(law_lib, x12[:6].copy(), z6.copy(), ref, a, g)
                pivots.append(pivot)
    assert min(pivots) > 100 * limits["pivot_min"], min(pivots)


def test_law_reports_a_singular_g_through_its_pivot(law_lib, limits):
    z6 = np.zeros(6, np.float32)
    ref = np.zeros(18, np.float32)
    a = np.zeros(6, np.float32)
    cases = {"zero": np.zeros(48, np.float32),
             "rank1": np.tile(np.arange(1, 7, dtype=np.float32), 8),
             "row_zero": np.concatenate([np.r_[np.ones(5, np.float32), 0.0]] * 8).astype(np.float32),
             "nan": np.full(48, np.nan, np.float32)}
    for name, g in cases.items():
        w, beta, s, pivot, _ = _law(law_lib, z6.copy(), z6.copy(), ref, a, g)
        assert not (pivot >= limits["pivot_min"]), (name, pivot)   # NaN or tiny: the glue's test


@pytest.fixture(scope="module")
def singular_ctl(tmp_path_factory):
    """The real status rules (firmware_c/tilt_ctl.c) and the exact export's model unit and law, linked
    with a stub a(x), G(x) (in place of the exact model) that returns a singular G on demand."""
    _require("gcc")
    gen = exact_gen_dir()
    d = tmp_path_factory.mktemp("singular")
    stub = d / "stub_affine.c"
    stub.write_text(STUB_AFFINE)
    srcs = [gen / "tilt_ctl_model.c", gen / "tilt_smc_law.c", stub,
            *[FIRMWARE / f for f in ("tilt_ctl.c", "tilt_traj.c", "tilt_math.c")]]
    lib = toolchain.compile_host_shared(srcs, d / "libsingular.so", include_dirs=[gen, FIRMWARE],
                                        extra_flags=["-Wno-conversion"])
    c = SilController(gen, lib_path=lib)
    assert c.init(TRAJ, 1e-3) == 0
    return c


@pytest.mark.parametrize("mode,scale", [(0, 1.0), (1, 1.0), (1, 1e3), (2, 1.0)])
def test_glue_turns_a_singular_g_into_status_singular(singular_ctl, limits, mode, scale):
    x = np.zeros(6, np.float32)
    x[0], x[1] = mode, scale
    status = _check_contract(singular_ctl, limits, 1, x, np.zeros(6, np.float32))
    assert status == -2


def test_glue_tiny_but_well_conditioned_g_is_not_singular(singular_ctl, limits):
    """G = 1e-15 * [I 0]: G G^T ~ 1e-30, but the pivot is taken on the row-scaled matrix, so this
    is not singular; the huge virtual input saturates the rotors instead (finite, clipped)."""
    x = np.zeros(6, np.float32)
    x[0] = 3
    assert _check_contract(singular_ctl, limits, 1, x, np.zeros(6, np.float32)) in (0, 1)
