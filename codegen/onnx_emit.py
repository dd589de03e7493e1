"""ONNX graph -> fixed-size, allocation-free C99 for the Cortex-M4F (and bit-identical host builds).

``generate(onnx_model, name)`` reads the *ONNX graph* (never the torch module), plans it once
(codegen.onnx_plan) and returns ``{filename: text}``: ``tilt_nn_<name>.h``, ``tilt_nn_<name>.c`` and
``<name>_selftest.c`` (golden vectors from onnxruntime, codegen.onnx_export.golden). It writes nothing.
``manifest()`` gives the cost figures; building the C for the host and measuring it against
onnxruntime is codegen/onnx_measure.py's job.

Two kernels (``kernel=``): "fast" (the default, ``_FastEmitter``: bias-first fmaf chains, weights in
load order read by VLDM blocks on ARM, the LSTM fused per unit, the stores carrying the elementwise
ops after a dense layer, inline table tanh/sigmoid; its docstring has the details) and "reference"
(``_Emitter``, kept selectable so that its cost and error are measured beside the fast one's). Both
are fixed-order float32 C, bit-identical on x86-64 and the Cortex-M4F; they differ from each other
in the roundings. Semantics of the reference kernel's C (no FMA when built with the project's flags):
  * The graph is emitted op by op, *without algebraic folding*: the input scaling ``(x - mean) / std``
    stays a ``Sub`` and a true ``Div`` (not a multiply by 1/std), the output scaling a ``Mul`` and an
    ``Add``, exactly as in the graph.  So the C computes what onnxruntime computes on the same graph;
    the only differences left are the summation order inside a dot product (onnxruntime's MLAS
    kernels block and may use FMA) and the tanh/sigmoid implementations (tilt_math vs onnxruntime's),
    which is why the C-vs-onnxruntime agreement is a measured tolerance, not bit equality.
  * Dense layers (Gemm, MatMul): ``y[j] = ((w[j][0]*x[0] + w[j][1]*x[1]) + ...) + w[j][K-1]*x[K-1]``
    in index order, *then* ``+ bias[j]`` in a separate pass (as ``A*B + C``).  The weights are stored
    transposed (``w[k][j]``) and the outputs are computed in register blocks of DENSE_BLOCK = 16
    independent accumulators (``a_i = a_i + w[k][jb+i] * x[k]`` for k = 1..K-1, one walking row
    pointer).  Blocking only chooses which independent sums are in flight, never the order inside
    one sum, so gcc may pack a block into SSE registers on the host (it does: SLP, lane-wise
    mulps/addps) without changing any rounding, and the M4F keeps the 16 sums in S registers.  An
    order-changing reduction is never vectorised without -ffast-math / -fassociative-math, which the
    project never uses; the tests check that host and Cortex-M4F outputs are bit-identical.
  * Tanh and Sigmoid call tilt_tanhf / tilt_sigmoidf (firmware_c/tilt_math.h), never libm.
  * LSTM (ONNX gate order i, o, f, c; sequence length 1; forward; no peepholes): gates
    ``(x W^T + h R^T) + (Wb + Rb)``, ``c' = f*c + i*g``, ``h' = o*tanh(c')``.  When the graph proves
    that the initial state is zero (``initial_h``/``initial_c`` absent or constant zeros) and the
    sequence has length 1, ``h R^T = 0`` and ``f*c = 0`` exactly (R finite, sigmoid(f) finite), so
    the recurrent weights R and the forget-gate rows are left out of the C (a comment in the C says
    so).  When ``initial_h``/``initial_c`` are graph inputs (the stateful export) the full cell is
    emitted with ``h, c`` in a caller-provided ``tilt_nn_<name>_state_t``.

Generated C API (``<name>`` = ``c_ident(name)``, ``<NAME>`` its upper case):
  ``#define TILT_NN_<NAME>_IN n``, ``#define TILT_NN_<NAME>_OUT m``
  stateless: ``void tilt_nn_<name>_run(const float in[], float out[]);``
  stateful:  ``typedef struct { float h[TILT_NN_<NAME>_HIDDEN]; float c[...]; } tilt_nn_<name>_state_t;``
             ``void tilt_nn_<name>_reset(tilt_nn_<name>_state_t* const state);``
             ``void tilt_nn_<name>_step(tilt_nn_<name>_state_t* const state, const float in[], float out[]);``
``in`` and ``out`` must not overlap.  No heap, no VLAs, no recursion; the scratch arrays live on the
stack of the one function (their size is in the manifest).
"""
from __future__ import annotations

import json
import re

import numpy as np
import onnx

from codegen import onnx_export, runtime
from codegen.onnx_asm import ASM_GUARD, VLDM_FIRST, VLDM_MAX, load, regs, vldm
from codegen.filters import c_array, c_float, c_ident
from codegen.onnx_plan import Op, Plan, analyze, figures, model_and_bytes

DEFAULT_SELFTEST_N = 16
# Outputs per register block in a dense layer: 16 float accumulators fit the Cortex-M4F's 32
# S registers and four SSE registers on the host.
DENSE_BLOCK = 16


class _Emitter:
    def __init__(self, plan: Plan, name: str, upper: str):
        self.p = plan
        self.name = name
        self.U = f"TILT_NN_{upper}"
        self.macros: list[tuple[str, int, str]] = []
        self.n_op = 0
        self.stateful = plan.state_h is not None
        self.tanh, self.sigmoid = "tilt_tanhf", "tilt_sigmoidf"

    def cexpr(self, buf: str) -> str:
        if buf == self.p.in_buf:
            return "in"
        if buf == "out":
            return "out"
        if buf == self.p.state_h:
            return "state->h"
        if buf == self.p.state_c:
            return "state->c"
        return buf

    def size_macro(self, tag: str, value: int, doc: str) -> str:
        name = f"{self.U}_{tag}"
        if name not in [m[0] for m in self.macros]:
            self.macros.append((name, int(value), doc))
        return name

    def buf_macro(self, buf: str) -> str:
        if buf == "out":
            return f"{self.U}_OUT"
        if buf == self.p.in_buf:
            return f"{self.U}_IN"
        if buf in (self.p.state_h, self.p.state_c):
            return f"{self.U}_HIDDEN"
        return self.size_macro(f"{buf.upper()}_N", self.p.bufsize[buf], f"scratch {buf}")

    def operand(self, o, idx: str) -> str:
        kind, val = o
        if kind == "buf":
            return f"{self.cexpr(val)}[{idx}]"
        if kind == "arr":
            return f"{val}[{idx}]"
        return c_float(val)

    def dense(self, op: Op) -> list[str]:
        """y = W x (+ b), register-blocked: BLOCK outputs at a time in local accumulators, k in
        index order.  Per output j the sum is ((w[0][j]*x[0] + w[1][j]*x[1]) + ...) (+ b[j]): the
        blocking only chooses which independent outputs are in flight, never the order of a sum."""
        a = op.attrs
        tag = a["w"].upper()[3:]
        kk = self.size_macro(f"{tag}_K", a["k"], f"{a['w']}: inputs")
        nn = self.size_macro(f"{tag}_N", a["n"], f"{a['w']}: outputs")
        y, x, w = self.cexpr(op.out), self.cexpr(op.reads[0]), a["w"]
        b = a.get("bias")
        n_full, rem = divmod(a["n"], DENSE_BLOCK)
        L = [f"    /* {op.node}: {y} = W x{' + b' if b else ''}, {a['k']} -> {a['n']}; each sum in index "
             f"order{', then + b' if b else ''} */"]

        def block(j0: str, width: int, ind: str) -> list[str]:
            out = [f"{ind}float a{i} = {w}[0][{j0}{i}] * {x}[0];" for i in range(width)]
            if a["k"] == 1:
                out += [f"{ind}{y}[{j0}{i}] = a{i};" for i in range(width)]
                return out
            out.append(f"{ind}for (int32_t k = 1; k < {kk}; ++k) {{")
            # One walking row pointer: on the M4F the 16 loads then use immediate offsets from a
            # single base register (indexing w[k][jb + i] made gcc keep 16 column pointers and
            # spill them), and gcc's SLP vectoriser still packs the block on the host (measured).
            out[-1:-1] = [f"{ind}const float* wp = &{w}[1][{j0}0];"]
            out.append(f"{ind}    const float xk = {x}[k];")
            out += [f"{ind}    a{i} = a{i} + wp[{i}] * xk;" for i in range(width)]
            out.append(f"{ind}    wp += {nn};")
            out.append(f"{ind}}}")
            out += [f"{ind}{y}[{j0}{i}] = a{i};" for i in range(width)]
            return out

        if n_full:
            blk = self.size_macro("BLOCK", DENSE_BLOCK, "outputs per register block of a dense layer")
            L.append(f"    for (int32_t jb = 0; jb < (({nn} / {blk}) * {blk}); jb += {blk}) {{")
            L += block("jb + ", DENSE_BLOCK, "        ")
            L.append("    }")
        if rem:
            L.append(f"    {{   /* the last {nn} % {DENSE_BLOCK} = {rem} outputs */")
            L += block(f"{DENSE_BLOCK * n_full} + " if n_full else "", rem, "        ")
            L.append("    }")
        if b:
            # A separate pass, not "a_i + b" in the block's stores: gcc 12's SLP vectoriser gives up
            # on the block when the stores carry the add (measured), and this loop vectorises.
            L += [f"    for (int32_t j = 0; j < {nn}; ++j) {{",
                  f"        {y}[j] = {y}[j] + {b}[j];",
                  "    }"]
        return L

    def body(self) -> list[str]:
        L: list[str] = []
        for op in self.p.ops:
            L += self.op_lines(op)
            L.append("")
        return L

    def op_lines(self, op: Op) -> list[str]:
        """The C of one planned op, as the reference kernel emits it."""
        L: list[str] = []
        k = op.kind
        a = op.attrs
        if k == "dense":
            L += self.dense(op)
        elif k == "bin":
            n = self.buf_macro(op.out)
            y = self.cexpr(op.out)
            L += [f"    /* {op.node} */",
                  f"    for (int32_t j = 0; j < {n}; ++j) {{",
                  f"        {y}[j] = {self.operand(a['a'], 'j')} {a['sym']} {self.operand(a['b'], 'j')};",
                  "    }"]
        elif k == "unary":
            n = self.buf_macro(op.out)
            y, x = self.cexpr(op.out), self.cexpr(op.reads[0])
            expr = {"tanh": f"{self.tanh}({x}[j])", "sigmoid": f"{self.sigmoid}({x}[j])",
                    "relu": f"(({x}[j] > 0.0f) ? {x}[j] : 0.0f)"}[a["fn"]]
            L += [f"    /* {op.node} */",
                  f"    for (int32_t j = 0; j < {n}; ++j) {{",
                  f"        {y}[j] = {expr};",
                  "    }"]
        elif k == "copy":
            n = self.buf_macro(op.out)
            L += [f"    /* {op.node}: copy */",
                  f"    for (int32_t j = 0; j < {n}; ++j) {{",
                  f"        {self.cexpr(op.out)}[j] = {self.cexpr(op.reads[0])}[j];",
                  "    }"]
        elif k == "lstm_ff":
            H = self.size_macro("HIDDEN", a["h"], "LSTM hidden size")
            g, h = self.cexpr(a["g"]), self.cexpr(op.out)
            c = self.cexpr(a["c"]) if a["c"] else None
            L += [f"    /* {op.node}, sequence length 1, zero initial state.",
                  "     * Proof that R and the forget gate cannot affect the output: initial_h and",
                  "     * initial_c are absent or constant zeros and the sequence has length 1, so",
                  f"     * h0 R^T = 0 (R, {a['r_shape'][0]}x{a['r_shape'][1]}, is finite) and f*c0 = 0",
                  "     * (sigmoid(f) is finite): c = i*g and h = o*tanh(c).  R, the forget-gate rows",
                  "     * of W and the forget-gate bias are therefore left out of this file",
                  f"     * ({a['omitted']} floats).  (c = i*g differs from f*c0 + i*g only in the sign",
                  "     * of an exact zero.)  Gate rows in g: i, c (cell input), o. */",
                  f"    for (int32_t j = 0; j < {H}; ++j) {{",
                  f"        const float gi = {self.sigmoid}({g}[j]);",
                  f"        const float gc = {self.tanh}({g}[{H} + j]);",
                  f"        const float go = {self.sigmoid}({g}[(2 * {H}) + j]);",
                  "        const float cj = gi * gc;"]
            if c:
                L.append(f"        {c}[j] = cj;")
            L += [f"        {h}[j] = go * {self.tanh}(cj);",
                  "    }"]
        elif k == "lstm_full":
            H = self.size_macro("HIDDEN", a["h"], "LSTM hidden size")
            gx, gh, b = self.cexpr(a["gx"]), self.cexpr(a["gh"]), a["b"]
            hb, cb = self.cexpr(a["hbuf"]), self.cexpr(a["cbuf"])
            G = self.size_macro("GATES", 4 * a["h"], "4 * hidden")
            L += [f"    /* {op.node}: full cell, state carried in *state.",
                  "     * gates = (x W^T + h R^T) + (Wb + Rb), ONNX gate order i, o, f, c. */",
                  f"    for (int32_t j = 0; j < {G}; ++j) {{",
                  f"        {gx}[j] = ({gx}[j] + {gh}[j]) + {b}[j];",
                  "    }",
                  f"    for (int32_t j = 0; j < {H}; ++j) {{",
                  f"        const float gi = {self.sigmoid}({gx}[j]);",
                  f"        const float go = {self.sigmoid}({gx}[{H} + j]);",
                  f"        const float gf = {self.sigmoid}({gx}[(2 * {H}) + j]);",
                  f"        const float gc = {self.tanh}({gx}[(3 * {H}) + j]);",
                  f"        const float cj = (gf * {cb}[j]) + (gi * gc);",
                  f"        {cb}[j] = cj;",
                  f"        {hb}[j] = go * {self.tanh}(cj);",
                  "    }"]
        else:  # pragma: no cover
            raise AssertionError(k)
        return L

    def scratch_decls(self) -> list[str]:
        out = []
        for buf, n in self.p.bufsize.items():
            if buf in (self.p.in_buf, self.p.state_h, self.p.state_c, "out"):
                continue
            out.append(f"    float {buf}[{self.buf_macro(buf)}];")
        return out

    def const_decls(self) -> list[str]:
        out = []
        for key, arr in self.p.consts.items():
            dims = "".join(f"[{d}]" for d in arr.shape) if key[3] in ("w", "r") else f"[{arr.size}]"
            out += [f"static const float {key}{dims} = {c_array(arr)};", ""]
        return out


# ---------------------------------------------------------------------------------------------
# The fast kernel: the same graph, fewer instructions (issue 14)
# ---------------------------------------------------------------------------------------------

KERNELS = ("fast", "reference")
DEFAULT_KERNEL = "fast"
FAST_BLOCK = 8           # outputs per block of a wide dense layer: 8 sums + 2 x 8 weights in S registers
FAST_X_STEP = 4          # inputs per iteration of a wide layer's loop: one VLDM of 4, two of 16 weights
FAST_X_STEP_PLAIN = 8    # the same for a layer whose stores fold no activation: one VLDM of 8, four of 16
FAST_ROW_MAX_K = 7       # up to this many inputs a dense layer goes output by output, x in registers
# The LSTM's gate rows times the tables' scales (i, o: 16, c: 32; exact), taken by the scaled kernels
# tilt_*_table{16,32}_inline: the same bits as unscaled gates (tests/codegen/test_onnx_c.py).
LSTM_GATE_PRESCALE = True
LSTM_GATE_SCALES = (16.0, 32.0, 16.0)     # gates i, c, o


def _folded(op: Op) -> str:
    """An op folded into a dense layer's stores, named without the "node '...' (Op)" form that
    hil/profile.py reads as the start of a new op's lines (the stores count as the dense layer's)."""
    return op.node.replace("node ", "", 1)


def _fma_chain(bias: str, terms: list[tuple[str, str]]) -> str:
    """fmaf(wK, xK, ... fmaf(w0, x0, b)): bias first, one rounding per multiply-accumulate."""
    e = bias
    for w, x in terms:
        e = f"fmaf({w}, {x}, {e})"
    return e


class _FastEmitter(_Emitter):
    """The fast kernel (``kernel="fast"``): per output or per LSTM unit one bias-first fmaf chain
    (fmaf is exactly rounded, IEEE 754: VFMA.F32 on the M4F, libm's or the FMA instruction on the
    host, the same bits), weights stored in load order and loaded by VLDM blocks on ARM (C loads
    elsewhere), the elementwise ops after a dense layer folded into its stores (Mul then Add: one
    fmaf), the LSTM's gates and cell fused per unit, tanh/sigmoid by tilt_math.h's inline table kernels
    (activation_tables.TABLE_MAX_ULP). Another function of the graph than the reference kernel's (other
    sums' order and roundings), bit-identical on every target."""

    def __init__(self, plan: Plan, name: str, upper: str):
        super().__init__(plan, name, upper)
        self.tanh, self.sigmoid = "tilt_tanhf_table_inline", "tilt_sigmoidf_table_inline"
        self.prescale = LSTM_GATE_PRESCALE
        self.packed: list[tuple[str, str, np.ndarray]] = []     # (array, size macro, floats)
        self.used: set[str] = set()

    def pack(self, tag: str, data, doc: str) -> tuple[str, str]:
        name = f"nn_f{len(self.packed)}"
        arr = np.asarray(data, np.float32).reshape(-1)
        macro = self.size_macro(f"F{len(self.packed)}_N", arr.size, f"{name}: {doc}")
        self.packed.append((name, macro, arr))
        return name, macro

    def const_decls(self) -> list[str]:
        live = {key for key in self.p.consts if any(re.search(rf"\b{key}\b", ln) for ln in self.lines)}
        out = []
        for key, arr in self.p.consts.items():
            if key in live:
                out += [f"static const float {key}[{arr.size}] = {c_array(arr.reshape(-1))};", ""]
        for name, macro, arr in self.packed:
            out += [f"static const float {name}[{macro}] = {c_array(arr)};", ""]
        return out

    def scratch_decls(self) -> list[str]:
        return [d for d in super().scratch_decls() if re.search(r"float (\w+)\[", d).group(1) in self.used]

    # -- the graph: fused where a pattern fits, otherwise the reference op ----------------------
    def body(self) -> list[str]:
        ops, L, i = self.p.ops, [], 0
        while i < len(ops):
            op = ops[i]
            nxt = ops[i + 1] if i + 1 < len(ops) else None
            if op.kind == "dense" and nxt is not None and nxt.kind == "lstm_ff" and nxt.attrs["g"] == op.out \
                    and not any(op.out in later.reads for later in ops[i + 2:]):
                L += self.lstm_unit(op, nxt)
                i += 2
            elif op.kind == "dense":
                chain, dst, i = self.epilogue_chain(i)
                L += self.dense_fast(op, chain, dst)
            else:
                L += self.op_lines(op)
                self.used.update((op.out, *op.reads))
                i += 1
            L.append("")
        self.lines = L
        return L

    def epilogue_chain(self, i: int):
        """The elementwise ops after dense op i that only transform its output (one buffer operand,
        the other a constant), each reading a value nothing later needs: folded into the stores."""
        ops, chain, j = self.p.ops, [], i + 1
        cur = ops[i].out
        while j < len(ops):
            op = ops[j]
            if op.kind not in ("bin", "unary") or op.reads != (cur,):
                break
            if op.kind == "bin" and [op.attrs["a"][0], op.attrs["b"][0]].count("buf") != 1:
                break
            if op.out != cur and any(cur in later.reads for later in ops[j + 1:]):
                break
            chain.append(op)
            cur, j = op.out, j + 1
        return chain, cur, j

    def scale_offset(self, chain, n: int):
        """(scale[n], offset[n]) when ``chain`` is a Mul then an Add of constant arrays, else None."""
        if len(chain) != 2 or any(c.kind != "bin" for c in chain) or [c.attrs["sym"] for c in chain] != ["*", "+"]:
            return None
        others = [c.attrs["b"] if c.attrs["a"][0] == "buf" else c.attrs["a"] for c in chain]
        if any(o[0] != "arr" or o[1] not in self.p.consts or self.p.consts[o[1]].size != n for o in others):
            return None
        return [np.asarray(self.p.consts[o[1]], np.float32).reshape(-1) for o in others]

    def epilogue(self, chain, v: str, idx: str, ind: str) -> list[str]:
        """Statements applying ``chain`` to the float variable ``v`` of output ``idx``."""
        out, n = [], 0
        while n < len(chain):
            op, a = chain[n], chain[n].attrs
            if op.kind == "unary":
                fn = a["fn"]
                out.append(f"{ind}{v} = ((({v}) > 0.0f) ? ({v}) : 0.0f);" if fn == "relu" else
                           f"{ind}{v} = {self.tanh if fn == 'tanh' else self.sigmoid}({v});")
                n += 1
                continue
            other = a["b"] if a["a"][0] == "buf" else a["a"]
            nb = chain[n + 1] if n + 1 < len(chain) else None
            if a["sym"] == "*" and nb is not None and nb.kind == "bin" and nb.attrs["sym"] == "+":
                add = nb.attrs["b"] if nb.attrs["a"][0] == "buf" else nb.attrs["a"]
                out.append(f"{ind}{v} = fmaf({v}, {self.operand(other, idx)}, {self.operand(add, idx)});"
                           f"   /* {_folded(op)}, {_folded(nb)} */")
                n += 2
                continue
            lhs, rhs = (v, self.operand(other, idx)) if a["a"][0] == "buf" else (self.operand(other, idx), v)
            out.append(f"{ind}{v} = {lhs} {a['sym']} {rhs};   /* {_folded(op)} */")
            n += 1
        return out

    def dense_fast(self, op: Op, chain, dst: str) -> list[str]:
        a = op.attrs
        K, N = a["k"], a["n"]
        W = self.p.consts[a["w"]]                                   # (K, N)
        b = self.p.consts[a["bias"]] if a.get("bias") else np.zeros(N, np.float32)
        x, y = self.cexpr(op.reads[0]), self.cexpr(dst)
        self.used.update((op.reads[0], dst))
        nn = self.buf_macro(dst) if dst != "out" else f"{self.U}_OUT"
        folded = "".join(f", then {_folded(c)}" for c in chain)
        if K <= FAST_ROW_MAX_K:
            rows = np.concatenate([b[:, None], W.T], axis=1)         # (N, 1 + K): b_j, w_j[0..K-1]
            arr, _ = self.pack("w", rows, f"{op.node}: per output b, w[0..{K - 1}]")
            L = [f"    {{   /* {op.node}: {y} = W x + b, {K} -> {N}, output by output: bias-first fmaf chain, "
                 f"x in registers{folded} */",
                 f"        const float* w = {arr};",
                 *[f"        const float x{k} = {x}[{k}];" for k in range(K)],
                 "#if TILT_NN_VLDM", *regs([f"r{i}" for i in range(K + 1)], VLDM_FIRST, "        "), "#endif",
                 f"        for (int32_t j = 0; j < {nn}; ++j) {{",
                 *load("w", K + 1, [f"u{i}" for i in range(K + 1)], "            "),
                 f"            float v = {_fma_chain('u0', [(f'u{k + 1}', f'x{k}') for k in range(K)])};",
                 *self.epilogue(chain, "v", "j", "            "),
                 f"            {y}[j] = v;", "        }", "    }"]
            return L
        # wide layer: blocks of FAST_BLOCK outputs {b[B], W[k][B] for each k}, k in index order
        scaled = self.scale_offset(chain, N)
        data, blocks, scale_at = [], [], []
        for j0 in range(0, N, FAST_BLOCK):
            B = min(FAST_BLOCK, N - j0)
            blocks.append((j0, B))
            data += [b[j0:j0 + B], W[:, j0:j0 + B].reshape(-1)]
            if scaled is not None:        # its scaling after its weights; the C path reads it by index
                scale_at.append(sum(len(v) for v in data))
                data += [scaled[0][j0:j0 + B], scaled[1][j0:j0 + B]]
        arr, _ = self.pack("w", np.concatenate(data), f"{op.node}: per block of {FAST_BLOCK} outputs b[], W[k][]"
                           + (", then its scale[] and offset[]" if scaled is not None else ""))
        kk = self.size_macro(f"{a['w'].upper()[3:]}_K", K, f"{op.node}: inputs")
        L = [f"    {{   /* {op.node}: {y} = W x + b, {K} -> {N}, in blocks of {FAST_BLOCK} outputs, "
             f"bias-first fmaf chains{folded} */",
             f"        const float* w = {arr};"]
        # inputs per iteration (one VLDM): 8 unless the stores fold an activation (measured: spills)
        step = FAST_X_STEP_PLAIN if not any(c.kind == "unary" for c in chain) else FAST_X_STEP
        S = step if K >= step else (FAST_X_STEP if K >= FAST_X_STEP else 2)
        xq = [f"q{q}" for q in range(S)]
        for bi, (j0, B) in enumerate(blocks):
            acc = [f"a{i}" for i in range(B)]
            L += [f"        {{   /* outputs {j0}..{j0 + B - 1} */",
                  f"            const float* xp = {x};",
                  *[f"            float a{i} = w[{i}];" for i in range(B)],
                  f"            w += {B};",
                  "#if TILT_NN_VLDM",
                  *regs([f"r{i}" for i in range(2 * B)], VLDM_FIRST, "            "),
                  *regs(xq, VLDM_FIRST - S, "            "),
                  "#endif",
                  f"            for (int32_t k = 0; k < ({kk} / {S}); ++k) {{",
                  "#if TILT_NN_VLDM",
                  # xp's floats may have been written by C in this function: the "m" input orders them
                  f"                {vldm('xp', VLDM_FIRST - S, S, xq, mem='xp')}"]
            for p0 in range(0, S, 2):
                L += [f"                {vldm('w', VLDM_FIRST, 2 * B, [f'r{i}' for i in range(2 * B)])}",
                      *[f"                {acc[i]} = fmaf(r{i}, {xq[p0]}, {acc[i]});" for i in range(B)],
                      *[f"                {acc[i]} = fmaf(r{B + i}, {xq[p0 + 1]}, {acc[i]});" for i in range(B)]]
            L += ["#else", *[f"                const float x{q} = xp[{q}];" for q in range(S)]]
            for q in range(S):
                L += [f"                {acc[i]} = fmaf(w[{q * B + i}], x{q}, {acc[i]});" for i in range(B)]
            L += [f"                w += {S * B};", f"                xp += {S};", "#endif", "            }"]
            for _ in range(K % S):
                L += ["            {   /* an input left over by the loop */", "                const float xl = xp[0];",
                      *[f"                {acc[i]} = fmaf(w[{i}], xl, {acc[i]});" for i in range(B)],
                      f"                w += {B};", "                xp += 1;", "            }"]
            if scaled is not None:            # y = acc * scale + offset, the constants by one VLDM
                L += ["#if TILT_NN_VLDM", f"            {vldm('w', VLDM_FIRST, 2 * B, [f'r{i}' for i in range(2 * B)])}",
                      *[f"            {y}[{j0 + i}] = fmaf({acc[i]}, r{i}, r{B + i});   /* {folded[2:]} */" for i in range(B)],
                      "#else",
                      # constant indices (gcc folds them, and vectorises the block with -mfma)
                      *[f"            {y}[{j0 + i}] = fmaf({acc[i]}, {arr}[{scale_at[bi] + i}], {arr}[{scale_at[bi] + B + i}]);"
                        for i in range(B)], f"            w += {2 * B};", "#endif"]
            else:
                for i in range(B):
                    L += [f"            {{", f"                float v = {acc[i]};",
                          *self.epilogue(chain, "v", str(j0 + i), "                "),
                          f"                {y}[{j0 + i}] = v;", "            }"]
            L.append("        }")
        L.append("    }")
        return L

    def lstm_unit(self, dense: Op, cell: Op) -> list[str]:
        """The zero-state LSTM (see the reference kernel's proof) unit by unit: its three gate rows
        {b_i, w_i[K], b_c, w_c[K], b_o, w_o[K]} in load order, three fmaf chains, the cell at once."""
        a, c = dense.attrs, cell.attrs
        K, H = a["k"], c["h"]
        W, b = self.p.consts[a["w"]], self.p.consts[a["bias"]]       # (K, 3H) columns i, c, o; (3H,)
        scales = LSTM_GATE_SCALES if self.prescale else (1.0, 1.0, 1.0)
        unit = []
        for j in range(H):
            for g in range(3):
                col = g * H + j
                unit += [np.float32(scales[g]) * np.float32(v) for v in (b[col], *W[:, col])]
        arr, _ = self.pack("g", unit, f"{cell.node}: per unit b_i, w_i[{K}], b_c, w_c[{K}], b_o, w_o[{K}]" + (" (times 16, 32, 16)" if self.prescale else ""))
        hm = self.size_macro("HIDDEN", H, "LSTM hidden size")
        x, h = self.cexpr(dense.reads[0]), self.cexpr(cell.out)
        cb = self.cexpr(c["c"]) if c["c"] else None
        self.used.update((dense.reads[0], cell.out, *([c["c"]] if c["c"] else [])))
        G = 3 * (K + 1)
        whole = G <= VLDM_MAX
        nreg = G if whole else K + 1
        L = [f"    /* {cell.node}, sequence length 1, zero initial state: R, the forget-gate rows of W and",
             f"     * the forget-gate bias cannot affect the output ({c['omitted']} floats left out; the proof is in",
             "     * the reference kernel's text: h0 R^T = 0 and f*c0 = 0). Unit by unit: its gates i, c, o",
             "     * as bias-first fmaf chains of x (in registers), then c = i*g and h = o*tanh(c). */",
             "    {",
             f"        const float* g = {arr};",
             *[f"        const float x{k} = {x}[{k}];" for k in range(K)]]
        if nreg <= VLDM_MAX:
            L += ["#if TILT_NN_VLDM", *regs([f"r{i}" for i in range(nreg)], VLDM_FIRST, "        "), "#endif"]
        L.append(f"        for (int32_t j = 0; j < {hm}; ++j) {{")
        names = [[f"u{gi}_{e}" for e in range(K + 1)] for gi in range(3)]
        if whole:
            L += load("g", G, [n for gate in names for n in gate], "            ", writeback=False)
        else:
            for gi in range(3):
                L += load("g", K + 1, names[gi], "            ", asm=K + 1 <= VLDM_MAX)
        L.append(f"            /* {cell.node} gates i, c, o: W x + b */")
        for gi, z in enumerate(("zi", "zc", "zo")):
            L.append(f"            const float {z} = {_fma_chain(names[gi][0], [(names[gi][k + 1], f'x{k}') for k in range(K)])};")
        if self.prescale:   # zi, zo: 16 x, zc: 32 x (in the rows); c comes as 32 c from the x32 tanh rows
            L += [f"            /* {cell.node} cell: c = i*g, h = o*tanh(c); zi, zo: 16 x, zc: 32 x, cj32: 32 c */",
                  "            const float cj32 = tilt_sigmoidf_table16_inline(zi) * tilt_tanhf_table32x32_inline(zc);",
                  *([f"            {cb}[j] = cj32 * 0.03125f;"] if cb else []),
                  f"            {h}[j] = tilt_sigmoidf_table16_inline(zo) * tilt_tanhf_table32_inline(cj32);",
                  "        }", "    }"]
            return L
        L += [f"            /* {cell.node} cell: c = i*g, h = o*tanh(c) */",
              f"            const float cj = {self.sigmoid}(zi) * {self.tanh}(zc);",
              *([f"            {cb}[j] = cj;"] if cb else []),
              f"            {h}[j] = {self.sigmoid}(zo) * {self.tanh}(cj);",
              "        }", "    }"]
        return L


def _banner(what: str, sha: str, model: onnx.ModelProto) -> str:
    opset = ", ".join(f"{o.domain or 'ai.onnx'} {o.version}" for o in model.opset_import)
    producer = f"{model.producer_name} {model.producer_version}".strip() or "unknown"
    return runtime.banner(what, sha, [f"source: ONNX model (sha256 above), producer {producer}, opset {opset}"])


def default_tolerance(golden: np.ndarray) -> float:
    """Per-net self-test tolerance when the caller gives none: 1e-5 * max(1, max |y|) (the measured
    C-vs-onnxruntime error of the PDP nets is below 1e-6 relative to the output scale; see the
    manifest and tests)."""
    return float(1e-5 * max(1.0, float(np.max(np.abs(golden))) if golden.size else 1.0))


def generate(onnx_model, name: str, *, selftest_inputs=None, tolerance=None, plan: Plan | None = None,
             kernel: str = DEFAULT_KERNEL) -> dict[str, str]:
    """C sources for ``onnx_model`` (bytes, ModelProto or path): ``{filename: text}``, writes nothing.

    ``selftest_inputs`` (N, n_in): inputs of the self-test (physical units; default 16 deterministic
    uniform(-1, 1) rows); their golden outputs come from onnxruntime on the same bytes. For a
    stateful graph the rows are consecutive steps from the reset state. ``tolerance``: max abs error
    the self-test accepts (default ``default_tolerance``). ``kernel``: "fast" (``_FastEmitter``) or
    "reference" (``_Emitter``, the module docstring's semantics). Raises SpecError for any graph it
    cannot emit, listing every problem with the node's name and op_type."""
    if kernel not in KERNELS:
        raise ValueError(f"kernel: expected one of {KERNELS}, found {kernel!r}")
    model, data = model_and_bytes(onnx_model)
    plan = plan or analyze(model)
    sha = runtime.sha256(data)
    ident = c_ident(name)
    upper = ident.upper()
    em = (_FastEmitter if kernel == "fast" else _Emitter)(plan, ident, upper)
    U = em.U
    body = em.body()
    scratch = em.scratch_decls()
    fn = f"tilt_nn_{ident}"
    hdr = f"tilt_nn_{ident}.h"
    guard = f"TILT_NN_{upper}_H_INCLUDED"
    stateful = em.stateful
    fig = figures(plan)

    # ---------------- header ----------------
    H = [_banner(f"Network {name!r}: physical inputs -> physical outputs, float32.", sha, model),
         f"#ifndef {guard}", f"#define {guard}", "", "#include <stdint.h>", "",
         "#ifdef __cplusplus", 'extern "C" {', "#endif", "",
         f"#define {U}_IN {plan.in_size}   /* input vector length */",
         f"#define {U}_OUT {plan.out_size}   /* output vector length */", "",
         f"/* Cost per call: {fig['macs']} multiply-accumulates, {fig['activations']} tilt_tanhf/tilt_sigmoidf",
         f" * calls, {fig['ram_scratch_bytes']} bytes of scratch arrays on the stack; "
         f"{fig['flash_weight_bytes']} bytes of weights in flash. */"]
    if stateful:
        H += [f"#define {U}_HIDDEN {plan.hidden}   /* LSTM hidden size */", "",
              "/* Recurrent state carried between steps: h and c of the LSTM (ONNX Y_h, Y_c). */",
              "typedef struct {",
              f"    float h[{U}_HIDDEN];",
              f"    float c[{U}_HIDDEN];",
              f"}} {fn}_state_t;", "",
              "/* Zero the state (h = c = 0): the state of a fresh sequence. */",
              f"void {fn}_reset({fn}_state_t* const state);", "",
              f"/* One step: in[{U}_IN] -> out[{U}_OUT], updating *state. Fixed cost, no allocation;",
              " * in and out must not overlap each other or *state. */",
              f"void {fn}_step({fn}_state_t* const state, const float in[], float out[]);"]
    else:
        H += ["",
              f"/* One inference: in[{U}_IN] (physical units) -> out[{U}_OUT] (physical units).",
              " * Fixed cost, no allocation, no static state (reentrant); in and out must not overlap. */",
              f"void {fn}_run(const float in[], float out[]);"]
    H += ["", "#ifdef __cplusplus", "}", "#endif", "", f"#endif /* {guard} */", ""]

    # ---------------- source ----------------
    C = [_banner(f"Network {name!r}: implementation (see {hdr} for the API), kernel {kernel!r}.", sha, model),
         f'#include "{hdr}"', '#include "tilt_math.h"', "",
         runtime.abi_checks("tilt_math.h"),
         f"typedef char {fn}_float_is_32bit_[(sizeof(float) == 4u) ? 1 : -1];", ""]
    if kernel == "fast":
        C += ["/* C99 <math.h>'s fmaf, exactly rounded (IEEE 754): VFMA.F32 on the M4F, the FMA instruction or",
              " * libm's on the host; -ffp-contract=off still keeps every other multiply and add apart. */",
              "float fmaf(float x, float y, float z);", "",
              "/* The weights are loaded by VLDM blocks where GCC targets an ARM FPU, by C elsewhere. */",
              ASM_GUARD, "#define TILT_NN_VLDM 1", "#else", "#define TILT_NN_VLDM 0", "#endif", ""]
    macro_at = len(C)
    C += em.const_decls()
    if stateful:
        C += [f"void {fn}_reset({fn}_state_t* const state)", "{",
              f"    for (int32_t j = 0; j < {U}_HIDDEN; ++j) {{",
              "        state->h[j] = 0.0f;", "        state->c[j] = 0.0f;", "    }", "}", "",
              f"void {fn}_step({fn}_state_t* const state, const float in[], float out[])", "{"]
    else:
        C += [f"void {fn}_run(const float in[], float out[])", "{"]
    C += scratch
    if scratch:
        C.append("")
    while body and body[-1] == "":
        body.pop()
    C += body
    C += ["}", ""]
    macro_lines = ["/* Sizes (compile-time constants). */"]
    for mname, val, doc in em.macros:
        macro_lines.append(f"#define {mname} {val}   /* {doc} */")
    C[macro_at:macro_at] = macro_lines + [""]
    # const array dims -> macros where known (weights declared with literal dims are also fine,
    # but use the K/N macros for readability)
    src = "\n".join(C)
    for key in plan.consts:
        tag = key.upper()[3:]
        km, nm = f"{U}_{tag}_K", f"{U}_{tag}_N"
        if km in src and nm in src:
            arr = plan.consts[key]
            src = src.replace(f"static const float {key}[{arr.shape[0]}][{arr.shape[1]}]",
                              f"static const float {key}[{km}][{nm}]")

    # ---------------- self-test ----------------
    if selftest_inputs is None:
        rng = np.random.default_rng(0)
        selftest_inputs = rng.uniform(-1.0, 1.0, (DEFAULT_SELFTEST_N, plan.in_size))
    xs = np.asarray(selftest_inputs, dtype=np.float32)
    if xs.ndim == 1:
        xs = xs.reshape(1, -1)
    if xs.ndim != 2 or xs.shape[1] != plan.in_size or xs.shape[0] == 0:
        raise ValueError(f"selftest_inputs: expected shape (N >= 1, {plan.in_size}), found {np.shape(selftest_inputs)}")
    if not np.all(np.isfinite(xs)):
        raise ValueError("selftest_inputs: NaN or infinity")
    golden = onnx_export.golden(data, plan, xs)
    tol = default_tolerance(golden) if tolerance is None else float(tolerance)
    if not (np.isfinite(tol) and tol > 0):
        raise ValueError(f"tolerance: expected a positive finite number, found {tolerance!r}")
    import onnxruntime
    S = [_banner(f"Self-test of network {name!r}: golden vectors from onnxruntime "
                 f"{onnxruntime.__version__}.", sha, model),
         f'#include "{hdr}"', "", "#include <stdint.h>", "",
         f"#define SELFTEST_N {xs.shape[0]}",
         f"#define SELFTEST_TOL {c_float(tol)}   /* max abs error accepted, per output */", "",
         f"static const float selftest_in[SELFTEST_N][{U}_IN] = {c_array(xs)};", "",
         f"static const float selftest_out[SELFTEST_N][{U}_OUT] = {c_array(golden)};", "",
         "/* Returns 0 when every output is within SELFTEST_TOL of onnxruntime's (NaN fails),",
         " * otherwise 1 + the index of the first failing vector (capped at 255). */",
         "int main(void)", "{"]
    if stateful:
        S += [f"    {fn}_state_t state;", f"    {fn}_reset(&state);"]
    S += ["    for (int32_t i = 0; i < SELFTEST_N; ++i) {",
          f"        float y[{U}_OUT];"]
    S += [f"        {fn}_step(&state, selftest_in[i], y);" if stateful else
          f"        {fn}_run(selftest_in[i], y);"]
    S += [f"        for (int32_t j = 0; j < {U}_OUT; ++j) {{",
          "            const float d = y[j] - selftest_out[i][j];",
          "            if (!((d <= SELFTEST_TOL) && (d >= -SELFTEST_TOL))) {",
          "                return (i < 254) ? (int)(i + 1) : 255;",
          "            }",
          "        }",
          "    }",
          "    return 0;", "}", ""]
    return {hdr: "\n".join(H), f"tilt_nn_{ident}.c": src, f"{ident}_selftest.c": "\n".join(S)}


def manifest(onnx_model, name: str, *, max_abs_err_c_vs_ort=None, plan: Plan | None = None) -> dict:
    """Cost figures of the C that ``generate`` emits for ``onnx_model``.

    macs: multiply-accumulates per inference actually executed (dense layers); activations: calls
    of tilt_tanhf/tilt_sigmoidf; params_emitted: floats stored in flash (weights, biases, scaling
    arrays); onnx_float_params: float elements in the ONNX initializers (R and the forget gate
    included); flash_weight_bytes = 4 * params_emitted; ram_state_bytes: the caller's state struct;
    ram_scratch_bytes: the stack arrays of the run/step function (locals only, not the call frame);
    max_abs_err_c_vs_ort: as measured by the caller (measure_c_vs_ort), None if not given."""
    model, data = model_and_bytes(onnx_model)
    plan = plan or analyze(model)
    return {"name": name, "sha256": runtime.sha256(data), "generator": runtime.generator_version(),
            **figures(plan), "max_abs_err_c_vs_ort": max_abs_err_c_vs_ort}


def manifest_json(m: dict) -> str:
    return json.dumps(m, indent=2, sort_keys=True) + "\n"
