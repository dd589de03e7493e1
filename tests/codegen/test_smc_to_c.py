"""codegen.smc_to_c: the SMC law (tiltctl.smc.law_expr) as float32 C.

* the generated C compiles with the strict flags for the host and the Cortex-M4F, has no double
  instruction (.f64, __aeabi_d*) in the ARM object and no libm symbol (nm);
* golden comparison against the float64 CasADi law on a few thousand valid inputs (see
  ``test_golden_vs_float64`` for the tolerances and why they are what they are);
* singular G -> the pivot test fires; NaN input -> rejected and the safe output (through the glue);
* generation is byte-for-byte reproducible.
"""
from __future__ import annotations

import ctypes
import re
import shutil
import subprocess

import numpy as np
import pytest

from codegen import bundle, smc_to_c
from law_inputs import random_law_inputs
from tiltctl.common import toolchain
from tiltctl.vehicle import model, trajectory
from tiltctl.control import smc
from tiltctl.vehicle.params import NOMINAL

EPS32 = 2.0 ** -24          # unit roundoff of binary32
FP = ctypes.POINTER(ctypes.c_float)


def _write(files, d):
    for name, text in files.items():
        p = d / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return d


@pytest.fixture(scope="module")
def law_dir(tmp_path_factory):
    return _write(smc_to_c.generate_law(), tmp_path_factory.mktemp("law"))


def _c_library(d, name: str, n_args: int):
    """The generated ``name``.c in ``d`` with tilt_math.c as a host library, its function ``name``
    declared as taking ``n_args`` float pointers."""
    so = toolchain.compile_host_shared([d / f"{name}.c", toolchain.FIRMWARE / "tilt_math.c"],
                                       d / f"lib{name}.so", include_dirs=[d, toolchain.FIRMWARE])
    lib = ctypes.CDLL(str(so))
    getattr(lib, name).argtypes = [FP] * n_args
    getattr(lib, name).restype = None
    return lib


def _law_lib(d):
    return _c_library(d, "tilt_smc_law", 13)


@pytest.fixture(scope="module")
def law_lib(law_dir):
    return _law_lib(law_dir)


@pytest.fixture(scope="module", params=[smc.SLEW_DPS, 0.0], ids=["clip", "paper"])
def golden_law(request, tmp_path_factory):
    """(slew_dps, C library) of the "clip" slew-aware law and of the paper's (slew_dps = 0); the "ls"
    law's fit has its own conditioning and its own comparison (tests/test_slew_law.py)."""
    d = _write(smc_to_c.generate_law(slew_dps=request.param, allocation="clip"), tmp_path_factory.mktemp("golden"))
    return request.param, _law_lib(d)


def c_law(lib, xbar, xbar_dot, ref, a, g_rowmajor_6x8, beta_hat=(0.0,) * 4, dt=1e-3):
    """Call the C law; G is given as the usual (6, 8) numpy matrix and passed column-major.
    Returns w, beta, s, pivot, saturated, beta_next."""
    g_cm = np.asarray(g_rowmajor_6x8, dtype=np.float64).T.reshape(-1)     # G[r + 6c]
    ins = [np.ascontiguousarray(v, dtype=np.float32) for v in (xbar, xbar_dot, ref, a, g_cm, beta_hat, [dt])]
    outs = [np.zeros(n, np.float32) for n in (4, 4, 6, 1, 1, 4)]
    lib.tilt_smc_law(*[v.ctypes.data_as(FP) for v in ins + outs])
    return outs


# ---- compiles, float32 only --------------------------------------------------------------------

def test_compiles_strict_host_c99_c11(law_dir, tmp_path):
    for std in ("-std=c99", "-std=c11"):
        toolchain.run_compiler([toolchain.HOST_CC, "-O2", *toolchain.STRICT_WARNINGS, std, *toolchain.DETERMINISM,
                                f"-I{law_dir}", f"-I{toolchain.FIRMWARE}", "-c", str(law_dir / "tilt_smc_law.c"),
                                "-o", str(tmp_path / "law.o")])


def test_arm_object_has_no_double_and_no_libm(law_dir, tmp_path):
    toolchain.require(toolchain.ARM_CC)
    obj = toolchain.compile_arm_object(law_dir / "tilt_smc_law.c", tmp_path / "law_arm.o",
                                       include_dirs=[law_dir, toolchain.FIRMWARE])
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", str(obj)], capture_output=True, text=True, check=True).stdout
    mnemonics = [ln.split("\t")[2] for ln in dis.splitlines() if ln.count("\t") >= 2]
    assert mnemonics, "no instructions disassembled"
    assert not [m for m in mnemonics if ".f64" in m], "double-precision instruction in the law"
    nm = subprocess.run(["arm-none-eabi-nm", str(obj)], capture_output=True, text=True, check=True).stdout
    undefined = {ln.split()[-1] for ln in nm.splitlines() if ln.split()[-2:-1] == ["U"]}
    # cos: slew-aware ("clip"), sincos: the "ls" fit's tilts; tanh: the inline table kernel (its rows,
    # its tilt_tanhf edge path)
    assert undefined <= {"tilt_sqrtf", "tilt_tanhf", "tilt_tanh_rows_", "tilt_atan2f", "tilt_cosf",
                         "tilt_sincosf"}, undefined
    assert not any(s.startswith("__aeabi_d") for s in undefined)
    # no malloc, no recursion: the law is one straight-line kernel plus a wrapper
    assert "malloc" not in nm


def test_host_object_has_no_libm_symbol(law_dir, tmp_path):
    obj = tmp_path / "law.o"
    toolchain.run_compiler([toolchain.HOST_CC, "-O2", *toolchain.STRICT_WARNINGS, *toolchain.DETERMINISM,
                            f"-I{law_dir}", f"-I{toolchain.FIRMWARE}", "-c", str(law_dir / "tilt_smc_law.c"),
                            "-o", str(obj)])
    nm = subprocess.run(["nm", str(obj)], capture_output=True, text=True, check=True).stdout
    undefined = {ln.split()[-1] for ln in nm.splitlines() if ln.split()[-2:-1] == ["U"]}
    # cos: slew-aware ("clip"), sincos: the "ls" fit's tilts; tanh: the inline table kernel (its rows,
    # its tilt_tanhf edge path); fmaf: the table tanh's (exactly rounded, IEEE 754; a libm call without
    # -mfma, the FMA instruction with it)
    assert undefined <= {"tilt_sqrtf", "tilt_tanhf", "tilt_tanh_rows_", "tilt_atan2f", "tilt_cosf", "tilt_sincosf",
                         "fmaf"}, undefined


def test_text_is_float32_clean_and_checker_catches_regressions():
    files = smc_to_c.generate_law()
    c = files["tilt_smc_law.c"]
    assert "AUTOGENERATED — DO NOT EDIT" in c and "casadi: " in c and "spec sha256: " in c
    assert not re.search(r"\b(double|sqrt|tanh|atan2|fmin|fmax|malloc)\b", smc_to_c._strip_comments(c))
    assert re.search(r"=1\.5f;|=1\.50*f;", c), "gains baked in as float literals"
    for bad in ("x = sqrt(y);", "x = 1.5;", "x = 2.*y;", "double z;", "x = fmaxf(a, b);", "p = malloc(4);"):
        with pytest.raises(smc_to_c.CodegenError):
            smc_to_c.check_float32_clean(bad, allowed_calls=smc_to_c.ALLOWED_CALLS)
    smc_to_c.check_float32_clean("x = 1.5f * tilt_sqrtf(y);")


def test_checked_rewrite_fails_on_unexpected_count():
    with pytest.raises(smc_to_c.CodegenError, match="matched 0 times"):
        smc_to_c._apply("a=b;", [smc_to_c.Rewrite("x", r"nothing", "y", 1)])


def test_generation_is_reproducible():
    assert smc_to_c.generate_law() == smc_to_c.generate_law()
    a = bundle.generate(bundle.exact_spec())
    b = bundle.generate(bundle.exact_spec())
    assert a[0] == b[0] and a[1] == b[1]
    other = smc_to_c.generate_law(smc.Gains(lam=(2.0, 1.5, 1.3, 22.0, 22.0, 10.0)))
    assert other["tilt_smc_law.c"] != smc_to_c.generate_law()["tilt_smc_law.c"]


# ---- golden comparison against the float64 law ---------------------------------------------------

def test_golden_vs_float64(golden_law):
    """C (float32) vs the float64 CasADi law on the *same* float32-rounded inputs, so that only the
    arithmetic differs.  Tolerances, from the conditioning of each output (eps = 2^-24):

    * w (relative): v = Gs^T (Gs Gs^T)^-1 ws with the row-equilibrated Gram matrix of condition
      ~1e2 (asserted below); a backward-stable Cholesky solve gives |dv|/|v| ~ cond * c * eps with
      c a small multiple of the ~100 operations, and w = |v_pair|^(1/2) halves it.  Measured max
      ~53 eps over 3000 inputs; bound 200 eps.
    * beta (absolute, rad): atan2 of a pair of v whose error is relative to |v| (all 8), not to the
      pair, so the natural measure is |d beta| * w_n^2 / max_m w_m^2; measured ~9 eps, bound 40 eps.
    * s (absolute): s = (x_dot - x_d_dot) + lambda (x - x_d) is a sum that can cancel: bounded by a
      few ulp of the sum of the magnitudes; measured ~2 eps, bound 8 eps.
    * pivot (relative): measured ~9 eps, bound 32 eps.
    * saturated: identical except within 100 eps of the limit (then a rounding can flip it).
    The slew-aware law runs from beta_hat = the paper's beta + U(+-2 slew dt), so that about half of
    the tilts are limited (asserted); a limited beta is beta_hat +- reach, a few ulp; w^2 is v
    projected on (sin, cos) beta, so w and beta_next keep the bounds above.
    """
    slew, lib = golden_law
    n = 3000
    xs, refs, a, g = random_law_inputs(n)
    law = smc_to_c.law_function(smc.Gains(), NOMINAL.w_max, slew, allocation="clip")
    paper = smc_to_c.law_function(smc.Gains(), NOMINAL.w_max, 0.0)
    reach = np.radians(slew) * 1e-3
    rng = np.random.default_rng(11)
    r32 = lambda v: np.asarray(v, np.float32).astype(np.float64)   # noqa: E731
    x, r, a32, g32 = r32(xs), r32(refs), r32(a), r32(g)
    g_h = np.hstack(list(g32))                            # the mapped call takes the 6x8 G's side by side
    args = (x[:, :6].T, x[:, 6:].T, r.T, a32.T, g_h)
    beta_paper = np.asarray(paper.map(n)(*args, np.zeros((4, n)), 1e-3)[1]).T
    bh = r32(beta_paper + rng.uniform(-2, 2, (n, 4)) * reach)
    dt = float(np.float32(1e-3))
    want = dict(zip(("w", "beta", "s", "pivot", "sat", "next"),
                    (np.asarray(o).T for o in law.map(n)(*args, bh.T, dt))))
    got = {k: np.zeros_like(v) for k, v in want.items()}
    for i in range(n):
        for k, oc in zip(got, c_law(lib, x[i, :6], x[i, 6:], r[i], a32[i], g32[i], bh[i], dt)):
            got[k][i] = oc
    limited = int(np.sum(np.abs(want["beta"] - beta_paper) > 1e-12))
    packed = smc.packed_law_function(None, None if slew == 0 else reach, allocation="clip").map(n)
    wmax_raw = np.asarray(packed(x.T, r.T, smc.Gains().vector(), 1e9, bh.T, a32.T, g_h)).T[:, smc.PACK["w"]].max(axis=1)
    gs = g32 / np.linalg.norm(g32, axis=2, keepdims=True)
    conds = np.linalg.cond(gs @ gs.transpose(0, 2, 1))
    if slew > 0:
        assert 0.2 < limited / (4 * n) < 0.8, limited / (4 * n)
        np.testing.assert_array_less(np.abs(got["next"] - got["beta"]), 4 * EPS32 * (1 + np.abs(got["beta"])))
    else:
        assert limited == 0
        np.testing.assert_array_equal(got["next"], got["beta"])
    assert conds.max() < 1e3, f"row-scaled Gram condition {conds.max():.3g}: the tolerances below assume ~1e2"
    w_rel = np.abs(got["w"] - want["w"]) / want["w"]
    assert w_rel.max() < 200 * EPS32, w_rel.max() / EPS32
    db = np.abs(got["beta"] - want["beta"])
    db = np.minimum(db, 2 * np.pi - db)
    w2 = want["w"] ** 2
    beta_norm = db * w2 / w2.max(axis=1, keepdims=True)
    assert beta_norm.max() < 40 * EPS32, beta_norm.max() / EPS32
    lam = np.array(smc.Gains().lam)
    s_scale = np.abs(xs[:, 6:]) + np.abs(refs[:, 6:12]) + lam * (np.abs(xs[:, :6]) + np.abs(refs[:, :6]))
    s_err = np.abs(got["s"] - want["s"]) / s_scale
    assert s_err.max() < 8 * EPS32, s_err.max() / EPS32
    p_rel = np.abs(got["pivot"] - want["pivot"]) / want["pivot"]
    assert p_rel.max() < 32 * EPS32, p_rel.max() / EPS32
    near = np.abs(wmax_raw / NOMINAL.w_max - 1.0) < 100 * EPS32
    assert np.array_equal(got["sat"][~near], want["sat"][~near])
    assert 0 < want["sat"].sum() < n, "the sample should contain saturated and unsaturated inputs"


def test_column_major_g(law_lib):
    """A G that is not symmetric under the row/column mix-up: the C must read G[r + 6c]."""
    xs, refs, a, g = random_law_inputs(5, seed=3)
    law = smc_to_c.law_function(smc.Gains(), NOMINAL.w_max)
    for i in range(5):
        w, beta, *_ = c_law(law_lib, xs[i, :6], xs[i, 6:], refs[i], a[i], g[i])
        ref = law(xs[i, :6], xs[i, 6:], refs[i], a[i], g[i], np.zeros(4), 1e-3)
        np.testing.assert_allclose(w, np.asarray(ref[0]).ravel(), rtol=1e-4)
        # the mix-up: row-major bytes handed over as if column-major (c_law transposes its argument)
        wrong = np.asarray(g[i]).reshape(-1).reshape(8, 6).T
        w_wrong, *_ = c_law(law_lib, xs[i, :6], xs[i, 6:], refs[i], a[i], wrong)
        assert not np.allclose(w_wrong, w, rtol=1e-3)


def test_singular_g_gives_small_pivot(law_lib):
    xs, refs, a, g = random_law_inputs(4, seed=1)
    law = smc_to_c.law_function(smc.Gains(), NOMINAL.w_max)
    for i, row in enumerate((0, 2, 3, 5)):
        gi = g[i].copy()
        gi[row] = 0.0
        *_, pivot, _sat = c_law(law_lib, xs[i, :6], xs[i, 6:], refs[i], a[i], gi)
        ref_pivot = float(law(xs[i, :6], xs[i, 6:], refs[i], a[i], gi, np.zeros(4), 1e-3)[3])
        assert ref_pivot < smc.PIVOT_MIN and pivot[0] < smc.PIVOT_MIN
    # two identical rows: rank deficient
    gi = g[0].copy()
    gi[4] = gi[3]
    *_, pivot, _ = c_law(law_lib, xs[0, :6], xs[0, 6:], refs[0], a[0], gi)
    assert pivot[0] < smc.PIVOT_MIN


# ---- statuses through the glue (exact-model controller) -------------------------------------------

@pytest.fixture(scope="module")
def exact_ctl(tmp_path_factory):
    from hil.sil import SilController
    d = tmp_path_factory.mktemp("exact")
    files, man = bundle.generate(bundle.exact_spec())
    _write(files, d)
    so = toolchain.compile_host_shared([d / f for f in man["c_sources"]]
                                       + [toolchain.FIRMWARE / f for f in man["runtime"]["sources"]],
                                       d / "libctl.so", include_dirs=[d, toolchain.FIRMWARE])
    return SilController(d, lib_path=so)


def _traj(n=1):
    tr = trajectory.maneuver(n)
    return {f: np.asarray(getattr(tr, f)) for f in ("amplitude", "frequency", "phase", "offset")}


def test_nan_input_rejected_with_safe_output(exact_ctl):
    assert exact_ctl.init(_traj(), 1e-3) == 0
    safe_w, safe_b, safe_s = exact_ctl.safe_output()
    assert np.all(safe_w == np.float32(NOMINAL.w_hover)) and not safe_b.any() and not safe_s.any()
    x, xd = np.zeros(6), np.zeros(6)
    st, w, b, s = exact_ctl.step(0, x, xd)
    assert st in (0, 1)
    for k, (bad_x, bad_xd) in enumerate([(np.r_[np.nan, 0, 0, 0, 0, 0], xd), (x, np.r_[0, 0, np.inf, 0, 0, 0]),
                                          (np.r_[0, 0, 0, 0, np.radians(86.0), 0], xd),
                                          (np.r_[0, 0, 0, 0, -np.inf, 0], xd)]):
        st, w, b, s = exact_ctl.step(k + 1, bad_x, bad_xd)
        assert st == smc.STATUS_REJECTED
        assert np.array_equal(w, safe_w) and np.array_equal(b, safe_b) and np.array_equal(s, safe_s)
    st, *_ = exact_ctl.step(10, np.r_[0, 0, 0, 0, np.radians(84.9), 0], xd)
    assert st in (smc.STATUS_OK, smc.STATUS_SATURATED, smc.STATUS_SINGULAR)
    # the envelope edge: the C threshold is the largest float32 <= THETA_ENVELOPE, so a float32 theta
    # gets the verdict SMC.command gives it
    edge = np.float32(bundle._f32_floor(model.THETA_ENVELOPE))
    above = np.nextafter(edge, np.float32(np.inf))
    assert float(edge) <= model.THETA_ENVELOPE < float(above)
    for th, want_rejected in ((edge, False), (-edge, False), (above, True), (-above, True)):
        st, *_ = exact_ctl.step(11, np.r_[0, 0, 0, 0, th, 0], xd)
        assert (st == smc.STATUS_REJECTED) == want_rejected, (th, st)


def test_statuses_match_python_smc(exact_ctl):
    """Same status as SMC.command on random states, including saturating and rejected ones (each from
    a reset: beta_hat at its initial value, as in each row of the Python batch)."""
    rng = np.random.default_rng(7)
    tr = trajectory.maneuver(2)
    traj = {f: np.asarray(getattr(tr, f)) for f in ("amplitude", "frequency", "phase", "offset")}
    assert exact_ctl.init(traj, 1e-3) == 0
    py = smc.SMC()
    n = 400
    ks = rng.integers(0, 60000, n)
    ref = np.stack([tr.evaluate(np.float32(np.float32(k) * np.float32(1e-3))) for k in ks])
    x = np.concatenate([ref[:, :6] + rng.normal(0, [1, 1, 1, .5, .5, .5], (n, 6)),
                        ref[:, 6:12] + rng.normal(0, 3.0, (n, 6))], axis=1)
    x[::37, 4] = np.radians(88.0)
    x[::41, 2] = np.nan
    u, status, _ = py.command(x.astype(np.float32).astype(float), ref)
    got = []
    for i, k in enumerate(ks):
        exact_ctl.reset()
        got.append(exact_ctl.step(int(k), x[i, :6], x[i, 6:])[0])
    got = np.array(got)
    assert set(status) >= {smc.STATUS_OK, smc.STATUS_SATURATED, smc.STATUS_REJECTED}
    agree = got == status
    # fixed seed: deterministic; a state within a few ulp of w_max or PIVOT_MIN could flip, none does
    assert agree.all(), (np.flatnonzero(~agree), got[~agree], status[~agree])


def test_beta_hat_is_state_reset_and_slew_limited_in_c(exact_ctl):
    """The C keeps beta_hat in tilt_ctl_t: consecutive commands move each tilt by at most slew*dt;
    tilt_ctl_reset (and init) bring it back to the initial angle, so a step after a reset is the same,
    bit for bit, as the first; the safe output moves it back towards zero tilt by the same rule."""
    tr = trajectory.maneuver(5)
    assert exact_ctl.init(_traj(5), 1e-3) == 0
    x, xd = np.zeros(6), np.zeros(6)
    x[5] = 0.3                                     # a yaw error: the law asks for tilts at once
    first = exact_ctl.step(0, x, xd)
    reach = np.float32(np.radians(smc.SLEW_DPS)) * np.float32(1e-3)
    prev = first[2]
    assert np.all(np.abs(prev) <= reach * (1 + 1e-6)) and np.any(np.abs(prev) > 0.5 * reach)
    for k in range(1, 60):
        st, w, b, s = exact_ctl.step(k, x, xd)
        assert np.all(np.abs(b.astype(np.float64) - prev) <= reach * (1 + 1e-5)), k
        prev = b
    assert np.abs(prev).max() > 20 * reach
    st, *_ = exact_ctl.step(60, np.r_[np.nan, 0, 0, 0, 0, 0], xd)     # safe output: beta_hat -> 0 by reach
    assert st == smc.STATUS_REJECTED
    st, w, b, s = exact_ctl.step(61, x, xd)
    py = smc.SMC()
    py.reset(1)
    for k in range(60):
        py.command(np.r_[x, xd][None].astype(np.float32).astype(float), tr.evaluate(np.float32(np.float32(k) * np.float32(1e-3)))[None])
    py.command(np.r_[np.nan, np.zeros(11)][None], np.zeros((1, 18)))
    u_py, *_ = py.command(np.r_[x, xd][None], tr.evaluate(np.float32(np.float32(61) * np.float32(1e-3)))[None])
    np.testing.assert_allclose(b, u_py[0, 4:], atol=1e-5)
    exact_ctl.reset()
    again = exact_ctl.step(0, x, xd)
    assert all(np.array_equal(np.asarray(p1), np.asarray(p2)) for p1, p2 in zip(first, again))
    assert exact_ctl.init(_traj(5), 1e-3) == 0
    assert all(np.array_equal(np.asarray(p1), np.asarray(p2)) for p1, p2 in zip(first, exact_ctl.step(0, x, xd)))


def test_bad_arguments(exact_ctl):
    traj = _traj()
    traj["frequency"] = traj["frequency"].copy()
    traj["frequency"][0] = -1.0
    assert exact_ctl.init(traj, 1e-3) == -3
    st, w, *_ = exact_ctl.step(0, np.zeros(6), np.zeros(6))      # not initialised -> safe output
    assert st == -3 and np.all(w == np.float32(NOMINAL.w_hover))
    assert exact_ctl.init(_traj(), 0.0) == -3
    assert exact_ctl.init(_traj(), float("nan")) == -3
    assert exact_ctl.init(_traj(), 1e-3) == 0


def test_law_instruction_count_reported(law_dir, tmp_path, capsys):
    """Instructions per law evaluation on the host (callgrind), for the report; the only assertion
    is a loose sanity bound (the Cortex-M4F budget is checked by the budget tool, not here)."""
    if shutil.which("valgrind") is None:
        pytest.fail("valgrind is required (make setup installs it)", pytrace=False)
    main = tmp_path / "bench.c"
    main.write_text(
        '#include "tilt_smc_law.h"\n'
        "int main(void)\n{\n"
        "    float xb[6] = {0.1f, 0.2f, 0.3f, 0.05f, 0.04f, 0.3f}, xd[6] = {0.0f};\n"
        "    float ref[18] = {0.0f}, a[6] = {0.0f, 0.0f, -9.81f, 0.0f, 0.0f, 0.0f}, g[48] = {0.0f};\n"
        "    float w[4], b[4], s[6], p, sat, bh[4] = {0.0f}, dt = 1e-3f, bn[4];\n"
        "    for (int i = 0; i < 48; ++i) {\n        g[i] = (float)(i % 7) * 1e-5f + ((i % 6) == (i / 6) % 6 ? 1e-4f : 0.0f);\n    }\n"
        "    tilt_smc_law(xb, xd, ref, a, g, bh, &dt, w, b, s, &p, &sat, bn);\n"
        "    return (w[0] > -1.0f) ? 0 : 1;\n}\n")
    exe = toolchain.compile_host_exe([main, law_dir / "tilt_smc_law.c", toolchain.FIRMWARE / "tilt_math.c"],
                                     tmp_path / "bench", include_dirs=[law_dir, toolchain.FIRMWARE])
    out = tmp_path / "cg.out"
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", "--toggle-collect=tilt_smc_law",
                    str(exe)], capture_output=True, check=True)
    ann = subprocess.run(["callgrind_annotate", "--inclusive=yes", str(out)], capture_output=True, text=True,
                         check=True).stdout
    m = re.search(r"^\s*([\d,]+)\s.*PROGRAM TOTALS", ann, flags=re.M)
    assert m, ann[:2000]
    ir = int(m.group(1).replace(",", ""))
    with capsys.disabled():
        print(f"\n[tilt_smc_law host instructions per call (callgrind Ir, -O2): {ir}]")
    assert 500 < ir < 50000


# ---- common subexpressions: the same bits, fewer operations ---------------------------------------

def _affine_lib(d):
    return _c_library(d, "tilt_model_affine", 3)


def _without_cse(monkeypatch, generate, which):
    """generate() as before issue 14: CasADi's cse option off in ``which`` (law_function or
    affine_function) and no sin/cos pairing."""
    real = getattr(smc_to_c, which)
    with monkeypatch.context() as m:
        m.setattr(smc_to_c, which, lambda *a, **k: real(*a, **{**k, "cse": False}))
        m.setattr(smc_to_c, "_pair_sincos", lambda body: body)
        return generate()


@pytest.mark.parametrize("allocation", smc.ALLOCATIONS)
def test_cse_keeps_every_bit_of_the_law_and_the_model(allocation, monkeypatch, tmp_path):
    """CasADi's cse merges structurally equal nodes only and _pair_sincos uses tilt_sincosf (tilt_sinf's and
    tilt_cosf's bits): the C with them gives bit for bit the outputs of the C without them, on random inputs
    (valid and wild), with fewer statements ("clip": its duplicated nodes) or trig calls ("ls": its tilts'
    sin and cos paired)."""
    rng = np.random.default_rng(14)
    generate = lambda: smc_to_c.generate_law(allocation=allocation)      # noqa: E731
    new_c = generate()["tilt_smc_law.c"]
    law_new = _law_lib(_write(generate(), tmp_path / "law_cse"))
    old_files = _without_cse(monkeypatch, generate, "law_function")
    law_old = _law_lib(_write(old_files, tmp_path / "law_plain"))
    old_c = old_files["tilt_smc_law.c"]
    trig = lambda c: len(re.findall(r"tilt_(sin|cos|sincos)f\(", c))      # noqa: E731
    assert new_c.count(";") <= old_c.count(";") and trig(new_c) <= trig(old_c)
    assert new_c.count(";") < old_c.count(";") or trig(new_c) < trig(old_c)
    for k in range(400):
        scale = 1.0 if k % 2 else 30.0
        args = (rng.normal(0, scale, 6), rng.normal(0, scale, 6), rng.normal(0, scale, 18), rng.normal(0, scale, 6),
                rng.normal(0, 1e-5 * scale, (6, 8)), rng.normal(0, 0.3, 4))
        a, b = c_law(law_new, *args), c_law(law_old, *args)
        assert all(np.array_equal(x.view(np.uint32), y.view(np.uint32)) for x, y in zip(a, b)), k
    aff_files = smc_to_c.generate_affine()
    aff_old_files = _without_cse(monkeypatch, smc_to_c.generate_affine, "affine_function")
    c_new, c_old = aff_files["tilt_model_affine.c"], aff_old_files["tilt_model_affine.c"]
    assert c_new.count("tilt_sincosf(") == 3 and not re.search(r"tilt_(sin|cos)f\(", c_new)
    assert len(re.findall(r"tilt_(sin|cos)f\(", c_old)) == 14
    new, old = _affine_lib(_write(aff_files, tmp_path / "aff_cse")), _affine_lib(_write(aff_old_files, tmp_path / "aff_plain"))
    for k in range(2000):
        x = np.ascontiguousarray(rng.normal(0, 1.0 if k % 2 else 40.0, 12), dtype=np.float32)
        outs = [[np.zeros(6, np.float32), np.zeros(48, np.float32)] for _ in range(2)]
        for lib, (a, g) in zip((new, old), outs):
            lib.tilt_model_affine(x.ctypes.data_as(FP), a.ctypes.data_as(FP), g.ctypes.data_as(FP))
        assert all(np.array_equal(p.view(np.uint32), q.view(np.uint32)) for p, q in zip(*outs)), k


def test_pair_sincos_only_pairs_an_unchanged_argument():
    body = ("    a01=tilt_sinf(a00);\n    a00=(a00+a02);\n    a03=tilt_cosf(a00);\n"     # a00 reassigned: no pair
            "    a04=tilt_cosf(a05);\n    a06=(a04*a05);\n    a05=tilt_sinf(a05);\n"      # cos first, then sin
            "    a07=tilt_sinf(a07);\n    a08=tilt_cosf(a07);")                          # sin overwrote its argument
    out = smc_to_c._pair_sincos(body)
    assert "a01=tilt_sinf(a00);" in out and "a03=tilt_cosf(a00);" in out
    assert "tilt_sincosf(a05, &tilt_sin0, &a04);" in out and "a05=tilt_sin0;" in out
    assert "a07=tilt_sinf(a07);" in out and "a08=tilt_cosf(a07);" in out
    assert out.startswith("    float tilt_sin0;\n")
