"""ONNX -> C (codegen/onnx_plan.py, onnx_emit.py, onnx_measure.py): strict host and Cortex-M4F builds, C vs onnxruntime on 1000
random inputs, the generated self-test (also under ASan/UBSan), SpecError on graphs it cannot emit,
the zero-state LSTM reduction, the stateful LSTM API, and byte-for-byte reproducible output."""
import doctest
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper, numpy_helper

from codegen import filters, onnx_emit, onnx_export, onnx_measure, onnx_plan, runtime
from tiltctl.common import toolchain
from codegen.spec import SpecError
from random_nets import inputs_for, make_net
from tiltctl.app.benchmarks import math_bench

NETS = [("mlp", "a"), ("mlp", "G"), ("lstm", "a"), ("lstm", "G")]
N_CHECK = 1000
# Measured C-vs-onnxruntime max abs error on these nets: <= 8.4e-7 for outputs of order 10, i.e.
# a few float32 ulps of the output scale.  The bound asserted below is relative to that scale.
C_ORT_REL = 2e-6
# Stateful LSTM over a 1000-step sequence: the per-step differences are carried in (h, c); measured
# max 3.8e-5 for LSTM-G (outputs of order 10), bounded rather than growing over the sequence.
C_ORT_REL_STATEFUL = 1e-5

def _require(tool: str) -> None:
    """A missing tool fails the test loudly (make setup installs them); it is never skipped."""
    if shutil.which(tool) is None:
        pytest.fail(f"{tool} is required (make setup installs it)", pytrace=False)


class Built:
    def __init__(self, arch, which, stateful, workdir, kernel=onnx_emit.DEFAULT_KERNEL):
        self.kernel = kernel
        self.net = make_net(arch, which)
        self.name = f"{arch}_{which}" + ("_s" if stateful else "")
        self.ident = self.name.lower()
        self.stateful = stateful
        self.data = onnx_export.export(self.net, stateful=stateful)
        self.xs = inputs_for(self.net, N_CHECK)
        self.files = onnx_emit.generate(self.data, self.name, selftest_inputs=self.xs[:32], kernel=kernel)
        self.dir = workdir
        onnx_measure.write_files(self.files, workdir)
        self.host = onnx_measure.load_host_net(self.data, self.name, workdir / "lib", files=self.files)
        self.c = self.files[f"tilt_nn_{self.ident}.c"]
        self.h = self.files[f"tilt_nn_{self.ident}.h"]
        self.selftest = self.files[f"{self.ident}_selftest.c"]
        m = re.search(r"#define SELFTEST_TOL (\S+)f", self.selftest)
        self.tol = float(m.group(1))


ALL = [(a, w, False, k) for k in onnx_emit.KERNELS for a, w in NETS] + \
    [("lstm", w, True, k) for k in onnx_emit.KERNELS for w in ("a", "G")]


# The G-nets of each kind and kernel: the emitter's code paths of every net (dense, LSTM, stateful
# LSTM, both kernels) at the largest sizes; the slow whole-program checks (sanitizers, the self-test's
# failing path, the measuring helper) run on these and not again on the a-nets' smaller copies.
G_NETS = [p for p in ALL if p[1] == "G"]
_BUILT: dict = {}


def _ids(p):
    return f"{p[0]}_{p[1]}" + ("_stateful" if p[2] else "") + f"-{p[3]}"


def _built(param, tmp_path_factory):
    if param not in _BUILT:                  # one build per net for both fixtures
        arch, which, stateful, kernel = param
        _BUILT[param] = Built(arch, which, stateful,
                              tmp_path_factory.mktemp(f"{arch}_{which}_{int(stateful)}_{kernel}"), kernel)
    return _BUILT[param]


@pytest.fixture(scope="module", params=ALL, ids=_ids)
def built(request, tmp_path_factory):
    return _built(request.param, tmp_path_factory)


@pytest.fixture(scope="module", params=G_NETS, ids=_ids)
def built_g(request, tmp_path_factory):
    return _built(request.param, tmp_path_factory)


# ---------------------------------------------------------------- compile ----------------------

def test_host_build_is_strict_clean(built, tmp_path):
    # load_host_net already compiled with STRICT_WARNINGS (-Werror, C99); also C11 and the header alone
    for std in ("-std=c11",):
        toolchain.run_compiler([toolchain.HOST_CC, "-O2", *toolchain.STRICT_WARNINGS, std,
                                *toolchain.DETERMINISM, f"-I{built.dir}", f"-I{toolchain.FIRMWARE}",
                                "-c", str(built.dir / f"tilt_nn_{built.ident}.c"), "-o",
                                str(tmp_path / f"n{std[-2:]}.o")])
    (tmp_path / "only_header.c").write_text(f'#include "tilt_nn_{built.ident}.h"\nint tilt_x_(void);\n'
                                            "int tilt_x_(void) { return 0; }\n")
    toolchain.run_compiler([toolchain.HOST_CC, *toolchain.STRICT_WARNINGS, f"-I{built.dir}", "-c",
                            str(tmp_path / "only_header.c"), "-o", str(tmp_path / "h.o")])


def test_arm_build_has_no_double_instructions(built, tmp_path):
    _require(toolchain.ARM_CC)
    obj = toolchain.compile_arm_object(built.dir / f"tilt_nn_{built.ident}.c", tmp_path / "net.o",
                                       include_dirs=[built.dir, toolchain.FIRMWARE])
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", str(obj)], capture_output=True, text=True,
                         check=True).stdout
    assert ("vmul.f32" in dis and "vadd.f32" in dis) if built.kernel == "reference" else "vfma.f32" in dis
    assert ".f64" not in dis
    assert "__aeabi_d" not in dis           # no soft-double helpers either
    assert "vfms" not in dis and "bl\tfmaf" not in dis and "<fmaf>" not in dis
    if built.kernel == "reference":
        assert "vfma" not in dis
    else:                                   # the explicit fmaf became VFMA.F32, the loads VLDM blocks
        assert "vfma.f32" in dis and "vldmia" in dis


def test_generated_c_builds_for_the_cortex_m7(built, tmp_path):
    """The M7 board's FPU (FPv5, 16 D registers = 32 S registers): the same asm must assemble."""
    _require(toolchain.ARM_CC)
    cpu = ["-mcpu=cortex-m7", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv5-d16"]
    toolchain.run_compiler([toolchain.ARM_CC, *cpu, "-O2", *toolchain.STRICT_WARNINGS, *toolchain.DETERMINISM,
                            f"-I{built.dir}", f"-I{toolchain.FIRMWARE}", "-c",
                            str(built.dir / f"tilt_nn_{built.ident}.c"), "-o", str(tmp_path / "m7.o")])
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", str(tmp_path / "m7.o")], capture_output=True,
                         text=True, check=True).stdout
    assert ".f64" not in dis
    if built.kernel == "fast":
        assert "vfma.f32" in dis and "vldmia" in dis


def test_cortex_m4f_output_bits_equal_the_host_build(built, tmp_path):
    """The project's core promise: the same generated C gives the same float32 bits on x86-64 and
    on the Cortex-M4F (QEMU mps2-an386), here over 100 vectors (consecutive steps if stateful)."""
    _require(toolchain.ARM_CC)
    _require("qemu-system-arm")
    from tiltctl.app.benchmarks import nn_bench
    xs = built.xs[:100]
    if built.stateful:
        built.host.reset()
    host = built.host(xs)
    res = nn_bench.arm_check(built.files, built.name, xs, host, tmp_path, stateful=built.stateful)
    print(f"{built.name}: {res}")
    assert res["mismatches"] == 0
    assert res["instr_per_inference"] > 0


# ---------------------------------------------------------------- numbers ----------------------

def test_c_matches_onnxruntime_on_1000_inputs(built):
    if built.stateful:
        built.host.reset()
    got = built.host(built.xs)
    ref = onnx_export.golden(built.data, onnx_plan.analyze(built.data), built.xs)
    err = float(np.max(np.abs(got.astype(np.float64) - ref)))
    scale = max(1.0, float(np.max(np.abs(ref))))
    print(f"{built.name}: max |C - onnxruntime| = {err:.3g} (output scale {scale:.3g}, "
          f"self-test tolerance {built.tol:.3g})")
    assert np.all(np.isfinite(got))
    assert err <= (C_ORT_REL_STATEFUL if built.stateful else C_ORT_REL) * scale
    if not built.stateful:
        assert err <= built.tol
    else:                                   # the self-test's 32 steps stay within its tolerance
        assert float(np.max(np.abs(got[:32].astype(np.float64) - ref[:32]))) <= built.tol


# ---- the C-vs-onnxruntime tolerance, derived from the activation kernels' ulp bounds -------------

U32 = 2.0 ** -24
# Max error in ulp of each kernel's activations over every float32 input that matters (exhaustive runs;
# asserted by tests/compiled/test_tilt_math.py): the fast kernel's table kernels, the reference
# kernel's tilt_tanhf / tilt_sigmoidf (tilt_math.h).
ACT_ULP = {"fast": {"tanh": math_bench.TABLE_MAX_ULP["tilt_tanhf_table"],
                    "sigmoid": math_bench.TABLE_MAX_ULP["tilt_sigmoidf_table"]},
           "reference": {"tanh": 1.33, "sigmoid": 2.48}}


def _gamma(n: int) -> float:
    return n * U32 / (1.0 - n * U32)


def _act_err(v, ulps: float):
    """<= ulps ulp(v): ulp(v) <= 2^-23 |v| for a normal float, 2^-149 below."""
    return ulps * (2.0 ** -23 * np.abs(v) + 2.0 ** -149)


def error_bound(model: onnx.ModelProto, xs: np.ndarray, act_ulp: dict):
    """(exact, bound): the stateless PDP graph (Sub, Div, then Gemm+Tanh layers or a zero-state LSTM
    and a Gemm head, then Mul, Add) evaluated exactly (float64 on its float32 constants), and a
    first-order bound on |C - exact| per output: every float32 operation rounds once (<= u relative;
    a dot product of n terms, bias included, with either kernel's order and fusing: <= gamma_n sum|terms|,
    Higham 3.1), each activation adds its kernel's ulp bound, errors propagate through |W|, tanh' <= 1,
    sigmoid' <= 1/4 and the products' operands. The C-vs-onnxruntime tolerance follows by the triangle
    inequality: |C - ort| <= bound + |ort - exact|."""
    w = {t.name: numpy_helper.to_array(t).astype(np.float64) for t in model.graph.initializer}
    nodes = {n.op_type: n for n in model.graph.node}
    x = xs.astype(np.float64)
    sub, div = nodes["Sub"], nodes["Div"]
    z = (x - w[sub.input[1]]) / w[div.input[1]]
    dz = 2.0 * U32 * np.abs(z)
    tanh_b, sig_b = act_ulp["tanh"], act_ulp["sigmoid"]
    gemms = [n for n in model.graph.node if n.op_type == "Gemm"]
    if "LSTM" in nodes:
        lstm = nodes["LSTM"]
        W, B = w[lstm.input[1]][0], w[lstm.input[3]][0]          # (4H, I) gates i, o, f, c; (8H,)
        H, K = W.shape[0] // 4, W.shape[1]
        b = B[:4 * H] + B[4 * H:]
        g = z @ W.T + b
        dg = dz @ np.abs(W.T) + _gamma(K + 1) * (np.abs(z) @ np.abs(W.T) + np.abs(b)) + U32 * np.abs(b)
        (gi, go, _gf, gc), (di, do, _df, dc) = np.split(g, 4, axis=1), np.split(dg, 4, axis=1)
        si, so, tc = 1.0 / (1.0 + np.exp(-gi)), 1.0 / (1.0 + np.exp(-go)), np.tanh(gc)
        dsi, dso, dtc = di / 4 + _act_err(si, sig_b), do / 4 + _act_err(so, sig_b), dc + _act_err(tc, tanh_b)
        cc = si * tc
        dcc = np.abs(si) * dtc + np.abs(tc) * dsi + U32 * np.abs(cc)
        tcc = np.tanh(cc)
        dtcc = dcc + _act_err(tcc, tanh_b)
        z = so * tcc
        dz = np.abs(so) * dtcc + np.abs(tcc) * dso + U32 * np.abs(z)
    for k, gm in enumerate(gemms):
        Wk, bk = w[gm.input[1]], w[gm.input[2]]                   # (N, K) (transB), (N,)
        y = z @ Wk.T + bk
        dy = dz @ np.abs(Wk.T) + _gamma(Wk.shape[1] + 1) * (np.abs(z) @ np.abs(Wk.T) + np.abs(bk))
        if k < len(gemms) - 1:                                     # the MLP's hidden layers: tanh
            z = np.tanh(y)
            dz = dy + _act_err(z, tanh_b)
        else:
            z, dz = y, dy
    s, m = w[nodes["Mul"].input[1]], w[nodes["Add"].input[1]]
    out = z * s + m
    return out, (1.0 + 1e-6) * (np.abs(s) * dz + U32 * np.abs(z * s) + U32 * np.abs(out))


def test_c_within_the_error_bound_derived_from_the_activations_ulp(built):
    """|C - exact| <= error_bound and |C - onnxruntime| <= error_bound + |onnxruntime - exact|, output by
    output, on 1000 inputs of each stateless net and kernel: the tolerance follows from the kernels'
    measured ulp bounds (ACT_ULP), it is not fitted to the C."""
    if built.stateful:
        return                      # a carried (h, c): the one-step bound does not apply (C_ORT_REL_STATEFUL)
    model = onnx.load_from_string(built.data) if isinstance(built.data, bytes) else built.data
    exact, bound = error_bound(model, built.xs, ACT_ULP[built.kernel])
    got = built.host(built.xs).astype(np.float64)
    ort = onnx_export.golden(built.data, onnx_plan.analyze(built.data), built.xs).astype(np.float64)
    err = np.abs(got - exact)
    print(f"{built.name}/{built.kernel}: max |C - exact| / bound = {float(np.max(err / bound)):.3g}, "
          f"max |C - ort| = {float(np.max(np.abs(got - ort))):.3g}, max bound = {float(np.max(bound)):.3g}")
    assert np.all(err <= bound)
    assert np.all(np.abs(got - ort) <= bound + np.abs(ort - exact))


def test_measure_helper_agrees(built_g, tmp_path):
    built = built_g
    err = onnx_measure.measure_c_vs_ort(built.data, built.name, built.xs[:200], tmp_path)
    assert err <= built.tol
    m = onnx_emit.manifest(built.data, built.name, max_abs_err_c_vs_ort=err)
    assert m["max_abs_err_c_vs_ort"] == err


def _host_objects(built) -> list:
    """The net's C and tilt_math.c compiled once per net (compile_host_exe's flags) for the
    self-tests built without extra flags: the passing one and the one with a wrong golden value."""
    if not hasattr(built, "objects"):
        built.objects = []
        for src in (built.dir / f"tilt_nn_{built.ident}.c", toolchain.FIRMWARE / "tilt_math.c"):
            obj = built.dir / "obj" / f"{src.stem}.o"
            obj.parent.mkdir(exist_ok=True)
            toolchain.run_compiler([toolchain.HOST_CC, "-O2", *toolchain.STRICT_WARNINGS, *toolchain.DETERMINISM,
                                    f"-I{built.dir}", f"-I{toolchain.FIRMWARE}", "-c", str(src), "-o", str(obj)])
            built.objects.append(obj)
    return built.objects


def _build_selftest(built, out, extra=(), selftest=None, opt="-O2"):
    """The self-test executable; without ``extra`` flags it links the net's shared objects."""
    main = selftest or built.dir / f"{built.ident}_selftest.c"
    if not extra:
        return toolchain.compile_host_exe([main, *_host_objects(built)], out,
                                          include_dirs=[Path(main).parent, toolchain.FIRMWARE])
    return toolchain.compile_host_exe([main, built.dir / f"tilt_nn_{built.ident}.c",
                                       toolchain.FIRMWARE / "tilt_math.c"], out,
                                      include_dirs=[built.dir, toolchain.FIRMWARE], extra_flags=extra, opt=opt)


def test_selftest_passes(built, tmp_path):
    exe = _build_selftest(built, tmp_path / "selftest")
    assert subprocess.run([str(exe)]).returncode == 0


def test_selftest_passes_under_sanitizers(built_g, tmp_path):
    built = built_g
    # -O0: the sanitizers check every access as written (nothing optimised away), at a fifth of -O2's
    # compile time on the big generated nets
    exe = _build_selftest(built, tmp_path / "selftest_san",
                          ["-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                           "-fno-omit-frame-pointer"], opt="-O0")
    proc = subprocess.run([str(exe)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_selftest_fails_on_a_wrong_golden_value(built_g, tmp_path):
    built = built_g
    text = built.selftest
    start = text.index("selftest_out[SELFTEST_N]")
    m = re.compile(r"(-?\d[\d.e+-]*)f").search(text, text.index("{", start))
    bad = text[:m.start()] + repr(float(m.group(1)) + 1.0) + "f" + text[m.end():]
    d = tmp_path / "bad"
    onnx_measure.write_files({**built.files, f"{built.ident}_selftest.c": bad}, d)
    exe = _build_selftest(built, d / "st", selftest=d / f"{built.ident}_selftest.c")
    assert subprocess.run([str(exe)]).returncode == 1      # vector 0 fails


# ---------------------------------------------------------------- text -------------------------

def test_output_is_reproducible_and_stamped(built):
    again = onnx_emit.generate(built.data, built.name, selftest_inputs=built.xs[:32], kernel=built.kernel)
    assert again == built.files
    import hashlib
    sha = hashlib.sha256(built.data).hexdigest()
    for text in built.files.values():
        assert text.startswith("/*\n") and "AUTOGENERATED — DO NOT EDIT" in text.split("*/")[0]
        assert sha in text and runtime.generator_version() in text
        assert not re.search(r"20\d\d-\d\d-\d\d|\d\d:\d\d:\d\d", text)     # no timestamps


def test_no_heap_no_stdio_no_libm(built):
    for text in built.files.values():
        assert not re.search(r"\b(malloc|calloc|realloc|free|printf|fprintf|puts)\b", text)
    code = re.sub(r"/\*.*?\*/", "", built.c, flags=re.S)          # comments may say tanh(c)
    assert not re.search(r"\b(expf|tanhf|exp|tanh|sinf|logf)\s*\(", code)
    assert "#include <math.h>" not in built.c and "double" not in built.c


def test_api_and_sizes_are_macros(built):
    U = f"TILT_NN_{built.ident.upper()}"
    assert f"#define {U}_IN {built.net.n_in} " in built.h
    assert f"#define {U}_OUT {built.net.n_out} " in built.h
    assert f"#ifndef {U}_H_INCLUDED" in built.h and 'extern "C"' in built.h
    fn = f"tilt_nn_{built.ident}"
    if built.stateful:
        H = built.net.lstm.hidden_size
        assert f"#define {U}_HIDDEN {H} " in built.h
        assert f"float h[{U}_HIDDEN];" in built.h and f"float c[{U}_HIDDEN];" in built.h
        assert f"}} {fn}_state_t;" in built.h
        assert f"void {fn}_reset({fn}_state_t* const state);" in built.h
        assert f"void {fn}_step({fn}_state_t* const state, const float in[], float out[]);" in built.h
    else:
        assert f"void {fn}_run(const float in[], float out[]);" in built.h
    # every array and loop bound in the .c is a macro, no VLA: each local array size is a macro
    for decl in re.findall(r"^\s+float \w+\[([^\]]+)\];", built.c, re.M):
        assert re.fullmatch(r"TILT_NN_\w+", decl), decl
    for bound in re.findall(r"; \w+ < ([^;]+);", built.c):
        assert "TILT_NN_" in bound, bound
    assert "#if TILT_MATH_ABI != 1" in built.c


def test_weights_are_9_digit_float_literals(built):
    arrays = re.findall(r"static const float \w+(?:\[\w+\])+ = \{(.*?)\};", built.c, re.S)
    assert arrays
    for body in arrays:
        for lit in re.findall(r"[-+\d.e]+f?", body.replace("{", " ").replace("}", " ").replace(",", " ")):
            assert lit.endswith("f"), lit
            assert len(re.sub(r"e.*|[-.f]", "", lit).lstrip("0") or "0") <= 9, lit


def test_weights_round_trip_exactly(built):
    """The float32 initializers of the graph appear bit-exactly in the C (9 digits round-trip)."""
    model = onnx.load_from_string(built.data)
    head = [t for t in model.graph.initializer if t.name == ("head.weight" if hasattr(built.net, "lstm")
                                                             else "layers.0.weight")][0]
    w = numpy_helper.to_array(head)
    lits = {np.float32(float(s[:-1])) for s in re.findall(r"-?\d\.\d*(?:e[-+]\d+)?f", built.c)}
    assert all(np.float32(v) in lits for v in w.reshape(-1)[:50])


# ---------------------------------------------------------------- LSTM reduction ---------------

@pytest.mark.parametrize("which", ["a", "G"])
def test_zero_state_lstm_drops_R_and_the_forget_gate(which):
    net = make_net("lstm", which)
    data = onnx_export.export(net)
    name = f"lstm_{which}"
    c = onnx_emit.generate(data, name, kernel="reference")[f"tilt_nn_lstm_{which.lower()}.c"]
    H, I, O = net.lstm.hidden_size, net.n_in, net.n_out
    U = f"TILT_NN_LSTM_{which.upper()}"
    assert "nn_r" not in c                                   # no recurrent weight array
    assert f"#define {U}_W0_N {3 * H} " in c                 # gates i, c, o only
    assert f"#define {U}_W0_K {I} " in c
    assert "R and the forget gate cannot affect the output" in c
    assert "tilt_sigmoidf" in c and c.count("tilt_sigmoidf(") == 2 and c.count("tilt_tanhf(") == 2
    assert "gf" not in re.findall(r"\b\w+\b", c)             # no forget-gate variable
    m = onnx_emit.manifest(data, name)
    assert m["macs"] == 3 * H * I + H * O
    n_floats = sum(len(re.findall(r"-?\d[\d.e+-]*f\b", body))
                   for body in re.findall(r"static const float \w+(?:\[\w+\])+ = \{(.*?)\};", c, re.S))
    assert n_floats == m["params_emitted"]
    assert m["params_emitted"] == 3 * H * I + 3 * H + H * O + O + 2 * I + 2 * O
    assert m["onnx_float_params"] - m["params_emitted"] >= 4 * H * H + H * I + H
    if which == "G":
        assert m["macs"] == 3648
    # the fast kernel: the same floats (packed in load order), no R, the cell fused per unit
    fast = onnx_emit.generate(data, name, kernel="fast")[f"tilt_nn_lstm_{which.lower()}.c"]
    assert "nn_r" not in fast and f"{4 * H * H + H * I + H} floats left out" in fast
    assert fast.count("tilt_sigmoidf_table16_inline(") == 2 and fast.count("tilt_tanhf_table32x32_inline(") == 1
    assert fast.count("tilt_tanhf_table32_inline(") == 1        # tanh(c) of c scaled by 32
    assert "gf" not in re.findall(r"\b\w+\b", fast)
    assert sum(len(re.findall(r"-?\d[\d.e+-]*f\b", body))
               for body in re.findall(r"static const float \w+(?:\[\w+\])+ = \{(.*?)\};", fast, re.S)) \
        == m["params_emitted"]


@pytest.mark.parametrize("which", ["a", "G"])
def test_prescaled_lstm_gates_give_the_same_bits(which, tmp_path, monkeypatch):
    """The fast LSTM's gate rows times 16, 32, 16 (onnx_emit.LSTM_GATE_PRESCALE) give bit for bit the
    outputs of the unscaled rows with the unscaled table kernels, on 4000 inputs (1000 of them 30x wider
    than the training data, saturating the gates)."""
    net = make_net("lstm", which)
    data = onnx_export.export(net)
    xs = inputs_for(net, 3000, seed=5)
    xs = np.concatenate([xs, 30.0 * inputs_for(net, 1000, seed=6)]).astype(np.float32)
    scaled = onnx_emit.generate(data, f"lstm_{which}")
    monkeypatch.setattr(onnx_emit, "LSTM_GATE_PRESCALE", False)
    plain = onnx_emit.generate(data, f"lstm_{which}")
    assert "table16" in scaled[f"tilt_nn_lstm_{which.lower()}.c"] and "table16" not in plain[f"tilt_nn_lstm_{which.lower()}.c"]
    got = onnx_measure.load_host_net(data, f"lstm_{which}", tmp_path / "s", files=scaled)(xs)
    want = onnx_measure.load_host_net(data, f"lstm_{which}", tmp_path / "p", files=plain)(xs)
    assert np.array_equal(got.view(np.uint32), want.view(np.uint32))


@pytest.mark.parametrize("arch", ["mlp", "lstm"])
def test_wide_layer_input_step_keeps_the_bits(arch, tmp_path, monkeypatch):
    """A wide layer's loop over 8 inputs per iteration (onnx_emit.FAST_X_STEP_PLAIN) or 4 adds the same
    products in the same order: the same bits, on 4000 inputs."""
    net = make_net(arch, "G")
    data = onnx_export.export(net)
    xs = np.concatenate([inputs_for(net, 3000, seed=7), 20.0 * inputs_for(net, 1000, seed=8)]).astype(np.float32)
    eight = onnx_emit.generate(data, f"{arch}_g")
    monkeypatch.setattr(onnx_emit, "FAST_X_STEP_PLAIN", 4)
    four = onnx_emit.generate(data, f"{arch}_g")
    assert eight != four
    got = onnx_measure.load_host_net(data, f"{arch}_g", tmp_path / "8", files=eight)(xs)
    want = onnx_measure.load_host_net(data, f"{arch}_g", tmp_path / "4", files=four)(xs)
    assert np.array_equal(got.view(np.uint32), want.view(np.uint32))


@pytest.mark.parametrize("arch", ["mlp", "lstm"])
def test_packed_output_scaling_keeps_the_bits(arch, tmp_path, monkeypatch):
    """The output scaling's constants packed after each block's weights (one VLDM on the M4F,
    _FastEmitter.scale_offset) or read from their own arrays: the same fmaf, the same bits."""
    net = make_net(arch, "G")
    data = onnx_export.export(net)
    xs = np.concatenate([inputs_for(net, 3000, seed=9), 20.0 * inputs_for(net, 1000, seed=10)]).astype(np.float32)
    packed = onnx_emit.generate(data, f"{arch}_g")
    assert "then its scale[] and offset[]" in packed[f"{arch}_g".join(("tilt_nn_", ".c"))]
    monkeypatch.setattr(onnx_emit._FastEmitter, "scale_offset", lambda self, chain, n: None)
    plain = onnx_emit.generate(data, f"{arch}_g")
    got = onnx_measure.load_host_net(data, f"{arch}_g", tmp_path / "p", files=packed)(xs)
    want = onnx_measure.load_host_net(data, f"{arch}_g", tmp_path / "q", files=plain)(xs)
    assert np.array_equal(got.view(np.uint32), want.view(np.uint32))


def test_stateful_reset_restarts_the_sequence(tmp_path):
    b = Built("lstm", "a", True, tmp_path)
    b.host.reset()
    first = b.host(b.xs[:5])
    b.host.reset()
    again = b.host(b.xs[:5])
    np.testing.assert_array_equal(first, again)
    # the first step from reset equals the stateless C to within the tolerance
    stateless = Built("lstm", "a", False, tmp_path / "sl")
    np.testing.assert_allclose(first[:1], stateless.host(b.xs[:1]), atol=b.tol, rtol=0)
    assert "nn_r0" in Built("lstm", "a", True, tmp_path / "ref", "reference").c   # the stateful cell keeps R
    assert b.c.count("static const float nn_f") == 3        # fast: x W^T, h R^T, the head, packed


# ---------------------------------------------------------------- SpecError --------------------

def _model(nodes, inputs, outputs, inits=(), opset=17):
    g = helper.make_graph(nodes, "g", inputs, outputs, initializer=list(inits))
    return helper.make_model(g, opset_imports=[helper.make_opsetid("", opset)])


def _f(name, shape, dt=TensorProto.FLOAT):
    return helper.make_tensor_value_info(name, dt, shape)


def test_unsupported_ops_are_all_reported_by_node():
    w = numpy_helper.from_array(np.ones((4, 4), np.float32), "w")
    nodes = [helper.make_node("Softmax", ["x"], ["s"], name="soft0"),
             helper.make_node("Gemm", ["s", "w"], ["g"], name="fc0", transB=1),
             helper.make_node("Erf", ["x"], ["e"], name="erf1"),
             helper.make_node("Add", ["g", "e"], ["y"], name="add0")]
    m = _model(nodes, [_f("x", [1, 4])], [_f("y", [1, 4])], [w])
    with pytest.raises(SpecError) as ei:
        onnx_emit.generate(m, "bad")
    msg = str(ei.value)
    assert "node 'soft0' (Softmax): unsupported operator" in msg
    assert "node 'erf1' (Erf): unsupported operator" in msg
    assert len(ei.value.problems) == 2                     # downstream nodes are not re-reported
    assert isinstance(ei.value, ValueError)


def test_dynamic_shape_is_reported_with_the_node():
    w = numpy_helper.from_array(np.ones((3, 4), np.float32), "w")
    m = _model([helper.make_node("Gemm", ["x", "w"], ["y"], name="fc_dyn", transB=1)],
               [_f("x", ["batch", 4])], [_f("y", ["batch", 3])], [w])
    with pytest.raises(SpecError, match=r"node 'fc_dyn' \(Gemm\): graph input 'x' has a dynamic shape"):
        onnx_emit.generate(m, "dyn")


def test_double_dtype_is_reported_with_the_node():
    w = numpy_helper.from_array(np.ones((3, 4), np.float64), "w64")
    m = _model([helper.make_node("Gemm", ["x", "w64"], ["y"], name="fc64", transB=1)],
               [_f("x", [1, 4])], [_f("y", [1, 3])], [w])
    with pytest.raises(SpecError, match=r"node 'fc64' \(Gemm\): constant input 'w64' has dtype float64"):
        onnx_emit.generate(m, "dbl")
    m2 = _model([helper.make_node("Relu", ["x"], ["y"], name="relu64")],
                [_f("x", [1, 4], TensorProto.DOUBLE)], [_f("y", [1, 4], TensorProto.DOUBLE)])
    with pytest.raises(SpecError, match=r"node 'relu64' \(Relu\): graph input 'x' has dtype DOUBLE"):
        onnx_emit.generate(m2, "dbl2")


def test_unsupported_lstm_attributes_are_reported():
    net = make_net("lstm", "a")
    model = onnx.load_from_string(onnx_export.export(net))
    (lstm,) = [n for n in model.graph.node if n.op_type == "LSTM"]
    lstm.attribute.append(helper.make_attribute("clip", 3.0))
    lstm.attribute.append(helper.make_attribute("direction", "reverse"))
    with pytest.raises(SpecError) as ei:
        onnx_emit.generate(model, "lstm_bad")
    msg = str(ei.value)
    assert f"node '{lstm.name}' (LSTM)" in msg and "clip" in msg and "reverse" in msg


def test_nonzero_initial_state_constant_is_rejected():
    net = make_net("lstm", "a")
    model = onnx.load_from_string(onnx_export.export(net))
    for t in model.graph.initializer:
        if t.name == "h0":
            t.CopyFrom(numpy_helper.from_array(np.full((1, 1, 16), 0.5, np.float32), "h0"))
    with pytest.raises(SpecError, match=r"\(LSTM\): initial_h .* nonzero constant"):
        onnx_emit.generate(model, "lstm_h0")


# ---------------------------------------------------------------- other supported ops ----------

def test_generic_ops_graph_matches_onnxruntime(tmp_path):
    rng = np.random.default_rng(3)
    W1 = numpy_helper.from_array(rng.standard_normal((4, 20)).astype(np.float32), "W1")
    b1 = numpy_helper.from_array(rng.standard_normal(20).astype(np.float32), "b1")
    W2 = numpy_helper.from_array(rng.standard_normal((20, 5)).astype(np.float32), "W2")
    b2 = numpy_helper.from_array(rng.standard_normal((1, 5)).astype(np.float32), "b2")
    two = numpy_helper.from_array(np.array(2.0, np.float32), "two")
    ax = numpy_helper.from_array(np.array([0], np.int64), "ax")
    shp = numpy_helper.from_array(np.array([1, -1], np.int64), "shp")
    nodes = [helper.make_node("MatMul", ["x", "W1"], ["m"], name="mm"),
             helper.make_node("Add", ["b1", "m"], ["a"], name="bias"),
             helper.make_node("Relu", ["a"], ["r"], name="relu"),
             helper.make_node("Unsqueeze", ["r", "ax"], ["u"], name="unsq"),
             helper.make_node("Squeeze", ["u", "ax"], ["q"], name="sq"),
             helper.make_node("Sigmoid", ["q"], ["s"], name="sig"),
             helper.make_node("Sub", ["s", "r"], ["d"], name="both_runtime"),
             helper.make_node("Flatten", ["d"], ["f"], name="flat"),
             helper.make_node("Reshape", ["f", "shp"], ["f2"], name="resh"),
             helper.make_node("Gemm", ["f2", "W2", "b2"], ["g"], name="fc"),
             helper.make_node("Div", ["g", "two"], ["t"], name="half"),
             helper.make_node("Tanh", ["t"], ["th"], name="tanh"),
             helper.make_node("Identity", ["th"], ["y"], name="id")]
    m = _model(nodes, [_f("x", [1, 4])], [_f("y", [1, 5])], [W1, b1, W2, b2, two, ax, shp])
    onnx.checker.check_model(m, full_check=True)
    data = m.SerializeToString(deterministic=True)
    xs = rng.standard_normal((500, 4)).astype(np.float32)
    err = onnx_measure.measure_c_vs_ort(data, "generic", xs, tmp_path)
    assert err <= 4e-6, err          # measured 1.0e-6 (pre-activation values of order 10)
    files = onnx_emit.generate(data, "generic")
    c = files["tilt_nn_generic.c"]
    assert "/ 2.0f" in c                                    # Div kept as a division, scalar literal


def test_single_input_dense_layer(tmp_path):
    """K = 1: the dense block has no k loop (no pointer past the weight array)."""
    W = numpy_helper.from_array(np.array([[0.5], [-2.0], [3.0]], np.float32), "W")
    b = numpy_helper.from_array(np.array([0.1, 0.2, 0.3], np.float32), "b")
    m = _model([helper.make_node("Gemm", ["x", "W", "b"], ["y"], name="fc1", transB=1)],
               [_f("x", [1, 1])], [_f("y", [1, 3])], [W, b])
    data = m.SerializeToString(deterministic=True)
    xs = np.linspace(-3, 3, 50, dtype=np.float32).reshape(-1, 1)
    assert onnx_measure.measure_c_vs_ort(data, "one_in", xs, tmp_path) <= 1e-6
    assert "for (int32_t k" not in onnx_emit.generate(data, "one_in")["tilt_nn_one_in.c"]


def test_bad_selftest_arguments():
    data = onnx_export.export(make_net("mlp", "a"))
    with pytest.raises(ValueError, match="selftest_inputs"):
        onnx_emit.generate(data, "x", selftest_inputs=np.zeros((4, 5)))
    with pytest.raises(ValueError, match="tolerance"):
        onnx_emit.generate(data, "x", tolerance=0.0)


def test_manifest_figures():
    net = make_net("mlp", "G")
    m = onnx_emit.manifest(onnx_export.export(net), "mlp_G")
    assert m["macs"] == 3 * 128 + 128 * 64 + 64 * 48
    assert m["activations"] == 128 + 64
    assert m["params_emitted"] == 11888 + 2 * 3 + 2 * 48          # paper count + scaling arrays
    assert m["flash_weight_bytes"] == 4 * m["params_emitted"]
    assert m["ram_state_bytes"] == 0 and 0 < m["ram_scratch_bytes"] <= 4 * (3 + 128 + 64 + 48 + 128)
    json_text = onnx_emit.manifest_json(m)
    assert '"macs": 11648' in json_text


def test_filters_doctests():
    res = doctest.testmod(filters)
    assert res.failed == 0 and res.attempted >= 10
