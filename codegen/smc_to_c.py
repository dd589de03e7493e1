"""CasADi -> float32 C for the SMC law (and for the exact nominal model's a(x), G(x)).

One source of truth: the law is ``tiltctl.smc.law_expr``, the very expression the Python controller
evaluates in float64.  It is built once as an SX ``casadi.Function`` and handed to CasADi's own code
generator (all options in ``CASADI_OPTIONS``); the generated text is then made fit for the flight
controller by a *checked* list of rewrites (``_REWRITES``: each must match the number of times it
is expected to, or generation fails), and the result is verified (``check_float32_clean``): no libm
call, no ``double``, no literal without an ``f`` suffix, no unknown call, no heap.

Design choices (documented for the lead):

* **Gains and w_max are baked in as constants** (rounded to float32 by ``filters.c_float``), not
  passed as inputs.  A controller artefact is one trained model with one tuning; baking them in
  keeps the C API small (nothing to upload or get wrong at run time), lets the banner hash pin the
  tuning, and costs nothing in flexibility that the firmware needs (retuning = regenerating, which
  is also what the manifest records).  The float64 Python law evaluated with the same gains as
  inputs is the same expression graph (CasADi folds nothing but constant * constant).
* **Inputs and outputs** of the law: ``xbar[6], xbar_dot[6], ref[18], a[6], G[48], beta_hat[4], dt[1]``
  -> ``w[4], beta[4], s[6], pivot[1], saturated[1], beta_next[4]`` (saturated is 0.0f or 1.0f).
  beta_hat is the controller state of the slew-aware allocation (tiltctl.control.smc, ``slew_dps``
  compiled in; 0 = the paper's law, which ignores beta_hat and dt and gives beta_next = beta); the
  caller keeps it and stores beta_next once per step (firmware_c/tilt_ctl.c).
  ``G`` is CasADi's dense **column-major** 6x8 storage: ``G[r + 6*c] = G(r, c)``.  The PDP G-net
  emits row-major (``G_rm[8*r + c]``); the controller glue (codegen/bundle.py) converts explicitly.
* Library calls become the firmware's deterministic float32 routines (``LIBM_MAP``);
  ``fmin``/``fmax`` become inline code with C99 semantics (a NaN operand yields the other operand,
  as ``std::fmin`` does in CasADi's float64 evaluation, so the status logic sees the same values).
* Only the numeric kernel of CasADi's output is kept, behind a typed wrapper
  ``void <name>(const float x[..], ..., float out[..])``; CasADi's run-time introspection API
  (name_in, sparsity_in, work, checkout, ...) is dropped: the firmware does not need it, and it
  would not pass ``-Wextra`` (unused parameters) anyway.

Pure: ``generate_law(...)`` and ``generate_affine(...)`` return ``{filename: text}``.
"""
from __future__ import annotations

import dataclasses
import re

import casadi as ca
import numpy as np

from codegen import runtime
from codegen.filters import c_float, c_ident
from tiltctl.vehicle import model
from tiltctl.control import smc as smc_mod
from tiltctl.vehicle.params import NOMINAL, VehicleParams

# All CasADi code-generation options in one place (acados' AcadosCodeGenOptions).
CASADI_OPTIONS = {
    "casadi_real": "float",      # every scalar and work variable is binary32
    "casadi_int": "int32_t",     # fixed-width; only the (dropped) sparsity tables use it
    "with_header": False,        # our own header: include guard, extern "C", typed wrapper
    "with_export": False,        # no visibility macros
    "with_mem": False,
    "include_math": False,       # no <math.h>: the firmware's tilt_math.h instead
    "mex": False,
    "main": False,
    "cpp": False,
    "verbose": False,
    "codegen_scalars": False,
    "avoid_stack": False,        # scalars as locals (a00, a01, ...): fixed stack, no work array
    "indent": 4,
}

# libm function -> the firmware's float32 routine (tilt_math.h).  Anything else is an error.
LIBM_MAP = {
    "sqrt": "tilt_sqrtf",
    "tanh": "tilt_tanhf_table_inline",   # the table kernel (tilt_math.h): a third of tilt_tanhf's cost
    "atan2": "tilt_atan2f",
    "exp": "tilt_expf",
    "sin": "tilt_sinf",
    "cos": "tilt_cosf",
    "fabs": "tilt_fabsf",
}
# CasADi's own helpers -> their float32 versions in tilt_math.h (hand-written, reviewed as C).
HELPER_MAP = {
    "casadi_sq": "tilt_sqf",
    "casadi_fmin": "tilt_fminf",
    "casadi_fmax": "tilt_fmaxf",
}
# Every identifier that may be called in the finished text.
ALLOWED_CALLS = frozenset(LIBM_MAP.values()) | frozenset(HELPER_MAP.values()) | {"tilt_sincosf"}
# Identifiers that must never survive (libm in double and float forms, heap, I/O).
_LIBM_NAMES = ("sqrt cbrt exp exp2 expm1 log log2 log10 log1p pow sin cos tan asin acos atan atan2 "
               "sinh cosh tanh asinh acosh atanh fabs fmin fmax fmod floor ceil round trunc erf "
               "erfc hypot copysign sign").split()
FORBIDDEN_IDENTIFIERS = frozenset(_LIBM_NAMES + [n + "f" for n in _LIBM_NAMES] + [n + "l" for n in _LIBM_NAMES]
                                  + ["double", "malloc", "calloc", "realloc", "free", "printf", "INFINITY",
                                     "NAN", "HUGE_VAL", "math"])

class CodegenError(RuntimeError):
    """CasADi's output did not have the expected shape, or the rewritten C is not float32-clean."""


@dataclasses.dataclass(frozen=True)
class Rewrite:
    """One checked text rewrite: ``pattern`` (regex) must match between ``min_count`` and
    ``max_count`` times (None = unbounded)."""

    name: str
    pattern: str
    repl: object
    min_count: int = 1
    max_count: int | None = None


def _literal(m: re.Match) -> str:
    return c_float(float(m.group(0)))


# Applied, in order, to the body of CasADi's casadi_f0 (the numeric kernel).
_NUM = r"-?(?:\d+\.\d*(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+|\.\d+(?:[eE][+-]?\d+)?)"
_REWRITES = (
    Rewrite("type", r"\bcasadi_real\b", "float"),
    # arg[i]? arg[i][j] : 0  ->  arg[i][j]   (the wrapper always passes every input)
    Rewrite("input read", r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0", r"arg[\1][\2]"),
    # if (res[i]!=0) res[i][j]=a;  ->  res[i][j]=a;   (the wrapper always passes every output)
    Rewrite("output write", r"if \(res\[(\d+)\]!=0\) res\[\1\]\[(\d+)\]=", r"res[\1][\2]=", 1),
    # comparison results (0/1 ints in C) assigned to float variables
    Rewrite("comparison", r"=\((a\d+)(<=|<|>=|>|==|!=)(a\d+)\);", r"=((\1\2\3) ? 1.0f : 0.0f);", 0),
    # libm and helper calls
    *(Rewrite(f"call {k}", rf"(?<![\w.]){k}\(", f"{v}(", 0) for k, v in {**LIBM_MAP, **HELPER_MAP}.items()),
    # literals: CasADi prints %.17g-style doubles ("1.5000000000000000e+00", "50.", "-2.")
    Rewrite("literal", rf"(?<=[=(*/+,-])(?<![\w.]){_NUM}(?![\w.])", _literal, 0),
)


_TRIG_CALL = re.compile(r"^(\s*)(a\d+)=tilt_(sin|cos)f\((a\d+)\);$")
_ASSIGNED = re.compile(r"^\s*(a\d+)=")


def _pair_sincos(body: str) -> str:
    """sin and cos of the same value (the model's Euler angles) from one tilt_sincosf, whose
    reduction is done once and whose results are tilt_sinf's and tilt_cosf's bit for bit: at the
    first call ``tilt_sincosf(aX, &aS, &tilt_cosN);``, at its partner ``aC=tilt_cosN;`` (a fresh
    local, since CasADi reuses its work variables in between). A pair is formed only when aX is
    not assigned between the two calls (the first call's own result included)."""
    lines = body.split("\n")
    paired, n = set(), 0
    for i, ln in enumerate(lines):
        m = _TRIG_CALL.match(ln)
        if m is None or i in paired:
            continue
        ind, dst, fn, arg = m.groups()
        if dst == arg:
            continue
        other = "cos" if fn == "sin" else "sin"
        for j in range(i + 1, len(lines)):
            mj = _TRIG_CALL.match(lines[j])
            if mj is not None and mj.group(3) == other and mj.group(4) == arg and j not in paired:
                tmp = f"tilt_{other}{n}"
                outs = (f"&{dst}", f"&{tmp}") if fn == "sin" else (f"&{tmp}", f"&{dst}")
                lines[i] = f"{ind}tilt_sincosf({arg}, {outs[0]}, {outs[1]});"
                lines[j] = f"{mj.group(1)}{mj.group(2)}={tmp};"
                paired.update((i, j))
                n += 1
                break
            ma = _ASSIGNED.match(lines[j])
            if ma is not None and ma.group(1) == arg:
                break
    if n == 0:
        return body
    temps = [f"tilt_{k}{i}" for i in range(n) for k in ("sin", "cos") if f"tilt_{k}{i}" in "\n".join(lines)]
    return f"    float {', '.join(temps)};\n" + "\n".join(lines)


def _apply(text: str, rewrites) -> str:
    for rw in rewrites:
        text, n = re.subn(rw.pattern, rw.repl, text)
        if n < rw.min_count or (rw.max_count is not None and n > rw.max_count):
            raise CodegenError(f"rewrite {rw.name!r}: pattern {rw.pattern!r} matched {n} times, expected "
                               f"{rw.min_count}..{rw.max_count if rw.max_count is not None else 'inf'}")
    return text


def _strip_comments(text: str) -> str:
    return re.sub(r"/\*.*?\*/", " ", re.sub(r"//[^\n]*", " ", text), flags=re.S)


def check_float32_clean(text: str, *, allowed_calls=ALLOWED_CALLS) -> None:
    """Raise CodegenError if C ``text`` (comments ignored) calls anything outside ``allowed_calls``
    (C keywords excepted), names a forbidden identifier, or has a floating literal without ``f``."""
    code = _strip_comments(text)
    code = re.sub(r'"(?:\\.|[^"\\])*"', '""', code)          # string literals
    code = re.sub(r"^\s*#.*$", "", code, flags=re.M)          # preprocessor lines
    problems = []
    for ident in sorted(set(re.findall(r"\b[A-Za-z_]\w*\b", code)) & FORBIDDEN_IDENTIFIERS):
        problems.append(f"forbidden identifier {ident!r}")
    keywords = {"if", "for", "while", "return", "sizeof", "switch"}
    calls = set(re.findall(r"\b([A-Za-z_]\w*)\s*\(", code))
    for c in sorted(calls - set(allowed_calls) - keywords):
        problems.append(f"call to {c!r} is not in the allowed list")
    for lit in re.findall(r"(?<![\w.])(?:\d+\.\d*(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+|\.\d+(?:[eE][+-]?\d+)?)[fF]?(?![\w.])",
                          code):
        if not lit.lower().endswith("f"):
            problems.append(f"double literal {lit!r}")
    if problems:
        raise CodegenError("generated C is not float32-clean: " + "; ".join(sorted(set(problems))[:20]))


def _kernel(fn: ca.Function) -> str:
    """CasADi's generated kernel for ``fn`` (the body of casadi_f0), float32-rewritten."""
    cg = ca.CodeGenerator(fn.name(), dict(CASADI_OPTIONS))
    cg.add(fn)
    raw = cg.dump()
    m = re.search(r"^static int casadi_f0\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
                  r"casadi_real\* w, int mem\) \{\n(.*?)^\}\n", raw, flags=re.S | re.M)
    if m is None:
        raise CodegenError(f"{fn.name()}: casadi_f0 not found in CasADi's output (CasADi version change?)")
    body = m.group(1)
    if re.search(r"\b(iw|w|mem)\b", body):
        raise CodegenError(f"{fn.name()}: the kernel uses a work array (iw/w/mem); only scalar code is supported")
    helpers = set(re.findall(r"\b(casadi_\w+)\(", body)) - set(HELPER_MAP)
    if helpers:
        raise CodegenError(f"{fn.name()}: CasADi helper(s) {sorted(helpers)} have no float32 mapping")
    if re.search(r"\bmem\b|\breturn [^0]", body):
        raise CodegenError(f"{fn.name()}: unexpected kernel shape")
    body = re.sub(r"^    return 0;\n", "", body, flags=re.M)
    # CasADi declares its scalars 12 a line; keep its text, rewritten, with one indentation.
    body = _pair_sincos(re.sub(r"^[ \t]+", "    ", _apply(body, _REWRITES), flags=re.M))
    return body


def banner(title: str, spec: dict, extra_lines=()) -> str:
    """The generated files' one banner (codegen.runtime), over this function's spec."""
    return runtime.banner(title, runtime.sha256(spec), extra_lines)


def _io(fn: ca.Function):
    ins = [(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    outs = [(fn.name_out(i), fn.sparsity_out(i)) for i in range(fn.n_out())]
    for name, sp in ins + outs:
        if not sp.is_dense():
            raise CodegenError(f"{fn.name()}: {name} is not dense ({sp.nnz()} of {sp.numel()} entries); densify it")
    return [(n, sp.numel(), sp.shape) for n, sp in ins], [(n, sp.numel(), sp.shape) for n, sp in outs]


def generate_function(fn: ca.Function, c_name: str, *, title: str, doc: str, spec: dict,
                      extra_includes=()) -> dict[str, str]:
    """{c_name.h, c_name.c} for an SX Function with dense inputs/outputs:
    ``void c_name(const float in0[n0], ..., float out0[m0], ...)``."""
    if c_ident(c_name) != c_name:
        raise ValueError(f"c_name: {c_name!r} is not a lower-case C identifier")
    ins, outs = _io(fn)
    kernel = _kernel(fn)
    up = c_name.upper()
    guard = f"{up}_H_INCLUDED"
    spec = {**spec, "function": c_name, "generator_rev": runtime.GENERATOR_REV}
    params = [f"const float {c_ident(n)}[{up}_{c_ident(n).upper()}_NUMEL]" for n, _, _ in ins]
    params += [f"float {c_ident(n)}[{up}_{c_ident(n).upper()}_NUMEL]" for n, _, _ in outs]
    sig = f"void {c_name}(" + (",\n" + " " * (len(c_name) + 6)).join(params) + ")"
    macros = []
    for kind, lst in (("input", ins), ("output", outs)):
        for n, numel, shape in lst:
            layout = f" ({shape[0]}x{shape[1]}, column-major: [r + {shape[0]}*c])" if shape[1] > 1 else ""
            macros.append(f"#define {up}_{c_ident(n).upper()}_NUMEL {numel}  /* {kind} {n}{layout} */")
    h = "".join([
        banner(f"{c_name}.h — {title}", spec),
        f"#ifndef {guard}\n#define {guard}\n\n",
        "#ifdef __cplusplus\nextern \"C\" {\n#endif\n\n",
        "\n".join(macros), "\n\n",
        "/*\n" + "".join(f" * {ln}".rstrip() + "\n" for ln in doc.strip().splitlines()) + " */\n",
        sig, ";\n\n",
        "#ifdef __cplusplus\n}\n#endif\n",
        f"#endif /* {guard} */\n",
    ])
    n_in, n_out = len(ins), len(outs)
    arg_list = ", ".join(c_ident(n) for n, _, _ in ins)
    res_list = ", ".join(c_ident(n) for n, _, _ in outs)
    c = "".join([
        banner(f"{c_name}.c — {title}", spec,
               ["Numeric kernel: CasADi's code generator (casadi_f0), float32-rewritten by codegen/smc_to_c.py."]),
        f'#include "{c_name}.h"\n\n#include <stdint.h>\n\n#include "tilt_math.h"\n',
        *[f'#include "{inc}"\n' for inc in extra_includes],
        "\n", runtime.abi_checks("tilt_math.h"),
        "#if defined(__FAST_MATH__)\n#error \"never build the control path with -ffast-math\"\n#endif\n",
        "/* C99 static assertion: a negative array size stops the build. */\n",
        f"typedef char {c_name}_float_is_binary32_[(sizeof(float) == 4u) ? 1 : -1];\n\n",
        f"static void {c_name}_kernel_(const float* const* const arg, float* const* const res)\n{{\n",
        kernel,
        "}\n\n",
        sig, "\n{\n",
        f"    const float* const arg[{n_in}] = {{{arg_list}}};\n",
        f"    float* const res[{n_out}] = {{{res_list}}};\n",
        f"    {c_name}_kernel_(arg, res);\n",
        "}\n",
    ])
    own = ALLOWED_CALLS | {c_name, f"{c_name}_kernel_"}
    check_float32_clean(c, allowed_calls=own)
    check_float32_clean(h, allowed_calls=own)
    return {f"{c_name}.h": h, f"{c_name}.c": c}


# ---- the SMC law ------------------------------------------------------------------------------

LAW_NAME = "tilt_smc_law"
LAW_INPUTS = ("xbar", "xbar_dot", "ref", "a", "G", "beta_hat", "dt")
LAW_OUTPUTS = ("w", "beta", "s", "pivot", "saturated", "beta_next")


def slew_rad_s(slew_dps: float) -> float:
    """The slew rate compiled into the law (rad/s); the same float32 constant in tilt_ctl_model.h."""
    smc_mod.slew_reach(slew_dps, 1.0)          # validates
    return float(np.radians(slew_dps))


def law_function(gains: smc_mod.Gains, w_max: float, slew_dps: float = smc_mod.SLEW_DPS, *,
                 cse: bool = True, allocation: str = smc_mod.ALLOCATION) -> ca.Function:
    """The law of tiltctl.smc.law_expr with gains, w_max and the slew rate as constants:
    (xbar[6], xbar_dot[6], ref[18], a[6], G[6x8], beta_hat[4], dt) ->
    (w[4], beta[4], s[6], pivot, saturated, beta_next[4]); the allocation's reach is slew * dt,
    ``allocation`` the slew-aware allocation ("clip" or "ls": tiltctl.control.smc; the header's banner
    names a law other than "clip" in its spec line, its doc text is the same for both).
    ``cse``: CasADi's common subexpression elimination (merges structurally equal nodes only, so
    the float32 C computes the same operations on the same operands: the same bits, fewer of them)."""
    if not (np.isfinite(w_max) and w_max > 0):
        raise ValueError(f"w_max: expected a finite positive rotor speed (rad/s), found {w_max!r}")
    xbar, xbar_dot = ca.SX.sym("xbar", 6), ca.SX.sym("xbar_dot", 6)
    ref, a, g_mat = ca.SX.sym("ref", 18), ca.SX.sym("a", 6), ca.SX.sym("G", 6, 8)
    beta_hat, dt = ca.SX.sym("beta_hat", 4), ca.SX.sym("dt")
    reach = slew_rad_s(slew_dps) * dt if slew_dps > 0 else None
    w, beta, s, _v, pivot, saturated, beta_next = smc_mod.law_expr(
        xbar, xbar_dot, ref, a, g_mat, ca.DM(gains.vector()), float(w_max), beta_hat, reach, allocation)
    outs = [ca.densify(o) for o in (w, beta, s, pivot, saturated, beta_next)]
    return ca.Function(LAW_NAME, [xbar, xbar_dot, ref, a, g_mat, beta_hat, dt], outs, list(LAW_INPUTS),
                       list(LAW_OUTPUTS), {"cse": cse})


_LAW_DOC = """\
The sliding-mode control law (tiltctl.smc.law_expr), float32. Gains and w_max are compiled in.
  xbar, xbar_dot: measured x_bar = [X Y Z phi theta psi] (m, rad) and its rates
  ref:            [x_d (6), x_d_dot (6), x_d_ddot (6)]
  a, G:           x_bar_ddot = a + G v; G 6x8 COLUMN-MAJOR: G[r + 6*c] = G(r, c)
  w, beta:        rotor speeds (rad/s, clipped to w_max) and hedral angles (rad)
  s:              sliding surface; pivot: smallest Cholesky pivot of the row-scaled G G^T
  saturated:      1.0f when a raw rotor speed exceeded w_max, else 0.0f
  beta_hat, dt:   the controller's servo-angle estimate (state) and the control period (s)
  beta_next:      beta_hat after this step's command (store it when the command is flown)
{allocation}
No status logic here: the caller checks pivot and finiteness (firmware_c/tilt_ctl.c).
Cost: straight-line code, no loops, no calls except tilt_math's ({calls});
stack: the kernel's float locals."""
_ALLOCATION_DOC = {
    None: "The paper's allocation (slew_dps 0): beta and w from the minimum-norm v directly.",
    "clip": "Slew-aware allocation \"clip\" (slew_dps > 0, compiled in): beta within beta_hat +- slew*dt, w^2\n"
            "the desired rotor force along it, one rotor at a time.",
    "ls": "Slew-aware allocation \"ls\" (slew_dps > 0, compiled in): beta within beta_hat +- slew*dt, the four\n"
          "w^2 fitted together (weighted least squares, one 4x4 Cholesky) to the wrench along those tilts.",
}
_LAW_CALLS = (("tanh", "OP_TANH"), ("atan2", "OP_ATAN2"), ("sqrt", "OP_SQRT"), ("sin", "OP_SIN"), ("cos", "OP_COS"))


def _law_doc(fn: ca.Function, slew_dps: float, allocation: str) -> str:
    """The header's doc for this law: its allocation and its tilt_math calls, counted in the CasADi
    function's own instructions (before the C's sin/cos pairing), not in its text."""
    ops = [fn.instruction_id(k) for k in range(fn.n_instructions())]
    calls = ", ".join(f"{n} {name}" for name, op in _LAW_CALLS if (n := ops.count(getattr(ca, op))))
    return _LAW_DOC.format(allocation=_ALLOCATION_DOC[allocation if slew_dps > 0 else None], calls=calls)


def law_spec(gains: smc_mod.Gains, w_max: float, slew_dps: float = smc_mod.SLEW_DPS,
             allocation: str = smc_mod.ALLOCATION) -> dict:
    """The law's banner spec; the allocation is named only when it is not "clip" (issue 12's law, whose
    exports keep their hash), and only with a slew limit (the paper's law has none)."""
    spec = {"kind": "smc_law", "gains": gains.vector().tolist(), "w_max": float(w_max),
            "slew_dps": float(slew_dps), "casadi": ca.__version__}
    if slew_dps > 0 and allocation != "clip":
        spec["allocation"] = allocation
        spec["ls_row_weights"] = list(smc_mod.LS_ROW_WEIGHTS)
    return spec


def generate_law(gains: smc_mod.Gains | None = None, w_max: float | None = None, *,
                 params: VehicleParams = NOMINAL, slew_dps: float = smc_mod.SLEW_DPS,
                 allocation: str = smc_mod.ALLOCATION) -> dict[str, str]:
    """{tilt_smc_law.h, tilt_smc_law.c}: the law with ``gains`` (default smc.Gains()), ``w_max``
    (default params.w_max), ``slew_dps`` (default smc.SLEW_DPS; 0 = the paper's law) and the
    slew-aware ``allocation`` (default smc.ALLOCATION) baked in."""
    gains = gains or smc_mod.Gains()
    w_max = params.w_max if w_max is None else w_max
    fn = law_function(gains, w_max, slew_dps, allocation=allocation)
    return generate_function(fn, LAW_NAME, title="SMC law (float32)", doc=_law_doc(fn, slew_dps, allocation),
                             spec=law_spec(gains, w_max, slew_dps, allocation))


# ---- the exact nominal model a(x), G(x) -------------------------------------------------------

AFFINE_NAME = "tilt_model_affine"


def affine_function(params: VehicleParams = NOMINAL, *, cse: bool = True) -> ca.Function:
    """tiltctl.model's affine(x, p) with the parameters as constants: x[12] -> a[6], G[6x8]
    (``cse``: as in law_function; it also leaves each angle's sin and cos once, paired by
    _pair_sincos)."""
    x = ca.SX.sym("x", model.NX)
    a, g_mat = model.functions(params.layout)["affine"](x, ca.DM(params.vector()))
    return ca.Function(AFFINE_NAME, [x], [ca.densify(a), ca.densify(g_mat)], ["x"], ["a", "G"], {"cse": cse})


_AFFINE_DOC = """\
The nominal model's affine form x_bar_ddot = a(x) + G(x) v (tiltctl.model 'affine'), float32, with
the vehicle parameters compiled in. x = [x_bar (6), x_bar_dot (6)].
G 6x8 COLUMN-MAJOR: G[r + 6*c] = G(r, c) (the layout tilt_smc_law takes)."""


def generate_affine(params: VehicleParams = NOMINAL) -> dict[str, str]:
    """{tilt_model_affine.h, .c}: the exact nominal a(x), G(x)."""
    fn = affine_function(params)
    spec = {"kind": "affine", "params": params.to_dict(), "casadi": ca.__version__}
    return generate_function(fn, AFFINE_NAME, title="nominal model a(x), G(x) (float32)", doc=_AFFINE_DOC,
                             spec=spec)
