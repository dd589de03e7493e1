"""The ARM inline assembly the fast net kernel (codegen/onnx_emit.py) writes into its C: VLDM loads of
weights and inputs into fixed S registers, under ``#if TILT_NN_VLDM`` (GCC on an ARM FPU), with the
plain C loads beside them for every other compiler and target (the same values either way)."""
from __future__ import annotations

VLDM_FIRST = 16          # VLDM loads into s16..s31 (callee-saved: the kernels' own calls keep them)
VLDM_MAX = 16
ASM_GUARD = "#if defined(__GNUC__) && defined(__arm__) && defined(__ARM_FP)"   # TILT_NN_VLDM


def vldm(ptr: str, first: int, n: int, names: list[str], mem: str | None = None, writeback: bool = True) -> str:
    """VLDM of n floats at ptr into s<first>..: with writeback (ptr += n in the instruction), or
    without (the caller advances ptr in C: in a loop whose body needs the pointer's register
    elsewhere, gcc then adds to the pointer once instead of moving it in and out)."""
    outs = ", ".join(f'"=t"({r})' for r in names)
    ins = f'"m"(*(const float (*)[{n}]){mem})' if mem else ""
    if writeback:
        return f'__asm__("vldmia %0!, {{s{first}-s{first + n - 1}}}" : "+r"({ptr}), {outs}{" : " + ins if ins else ""});'
    ins = ", ".join(x for x in (f'"r"({ptr})', ins) if x)
    return f'__asm__("vldmia %{len(names)}, {{s{first}-s{first + n - 1}}}" : {outs} : {ins});'


def regs(names: list[str], first: int, ind: str) -> list[str]:
    return [f'{ind}register float {r} __asm__("s{first + i}");' for i, r in enumerate(names)]


def load(ptr: str, n: int, dst: list[str], ind: str, asm: bool = True, writeback: bool = True) -> list[str]:
    """dst[i] = ptr[i], ptr += n: one VLDM on ARM (when n fits s16..s31), C loads elsewhere.
    The weights are const arrays nothing writes, so the asm needs no memory input for them."""
    c_path = [f"{ind}const float {d} = {ptr}[{i}];" for i, d in enumerate(dst)] + [f"{ind}{ptr} += {n};"]
    if not asm or n > VLDM_MAX:
        return c_path
    names = [f"r{i}" for i in range(n)]
    return ["#if TILT_NN_VLDM", f"{ind}{vldm(ptr, VLDM_FIRST, n, names, writeback=writeback)}",
            *([] if writeback else [f"{ind}{ptr} += {n};"]),
            *[f"{ind}const float {d} = r{i};" for i, d in enumerate(dst)], "#else", *c_path, "#endif"]
